#include "calib/stereo_calibrate.h"

#include <gtest/gtest.h>

#include "calib_test_util.h"
#include "io/image_io.h"

namespace reefmesh {
namespace {

using testing::kChessboardDir;
using testing::kChessboardIds;
using testing::SampleBoard;

// Corners of OpenCV's 13 stereo pairs, detected once for all tests.
const std::vector<StereoView>& SampleViews() {
  static const std::vector<StereoView> views = [] {
    std::vector<StereoView> out;
    for (const std::string& id : kChessboardIds) {
      const auto l =
          DetectChessboard(ReadImage(kChessboardDir + "/left" + id + ".jpg"), SampleBoard(), {});
      const auto r =
          DetectChessboard(ReadImage(kChessboardDir + "/right" + id + ".jpg"), SampleBoard(), {});
      if (l && r) out.push_back({"pair" + id, *l, *r});
    }
    return out;
  }();
  return views;
}

const cv::Size kSampleSize(640, 480);

TEST(StereoCalibrateTest, OpenCvSampleSetMatchesPublishedFigures) {
  ASSERT_EQ(SampleViews().size(), 13u);  // the board is found in every pair
  const StereoCalibrationResult r =
      CalibrateStereo(SampleViews(), kSampleSize, SampleBoard(), SolverOptions{}, OutlierOptions{});
  const StereoCalibration& c = r.calibration;
  EXPECT_LT(c.rms_px, 0.5);
  for (double fx : {c.K1(0, 0), c.K2(0, 0)}) {
    EXPECT_GT(fx, 530.0);
    EXPECT_LT(fx, 545.0);
  }
  EXPECT_NEAR(c.baseline_m(), 0.0836, 0.02 * 0.0836);
  EXPECT_LT(c.T[0], 0.0);  // right camera to the right of the left one: X_right = X_left - b
  EXPECT_EQ(c.D1.size(), 5u);
  EXPECT_EQ(r.views.size() + r.dropped.size(), 13u);
  const StereoRig rig(c);
  EXPECT_LT(MeanRectifiedRowErrorPx(rig, SampleViews()), 0.5);
}

TEST(StereoCalibrateTest, FixedIntrinsicsAndModelsGiveValidRigs) {
  for (DistortionModel model :
       {DistortionModel::kK1K2P1P2, DistortionModel::kK1K2P1P2K3, DistortionModel::kRational}) {
    SolverOptions solver;
    solver.distortion = model;
    solver.intrinsics = StereoIntrinsics::kFixed;
    const StereoCalibrationResult r =
        CalibrateStereo(SampleViews(), kSampleSize, SampleBoard(), solver, OutlierOptions{});
    EXPECT_EQ(static_cast<int>(r.calibration.D1.size()), DistortionCoefficientCount(model));
    EXPECT_NEAR(r.calibration.baseline_m(), 0.0836, 0.02 * 0.0836) << EnumToString(model);
    EXPECT_LT(r.calibration.rms_px, 1.0) << EnumToString(model);
  }
}

TEST(StereoCalibrateTest, CorruptedViewIsDroppedAndListed) {
  std::vector<StereoView> views = SampleViews();
  // Shuffle the right corners of one view by a few pixels: no rig explains them.
  for (size_t i = 0; i < views[4].right.size(); ++i) {
    views[4].right[i].x += 4.0f * static_cast<float>(std::sin(i * 1.7));
    views[4].right[i].y += 4.0f * static_cast<float>(std::cos(i * 2.3));
  }
  const StereoCalibrationResult r =
      CalibrateStereo(views, kSampleSize, SampleBoard(), SolverOptions{}, OutlierOptions{});
  ASSERT_FALSE(r.dropped.empty());
  EXPECT_EQ(r.dropped[0].name, views[4].name);
  EXPECT_GT(r.dropped[0].rms_px, r.dropped[0].threshold_px);
  EXPECT_GE(r.rounds, 2);
  for (const ViewError& e : r.views) EXPECT_NE(e.name, views[4].name);
  EXPECT_LT(r.calibration.rms_px, 0.5);

  OutlierOptions keep_all;
  keep_all.max_rounds = 0;
  const StereoCalibrationResult kept =
      CalibrateStereo(views, kSampleSize, SampleBoard(), SolverOptions{}, keep_all);
  EXPECT_TRUE(kept.dropped.empty());
  EXPECT_EQ(kept.views.size(), views.size());
  EXPECT_GT(kept.calibration.rms_px, r.calibration.rms_px);
}

TEST(StereoCalibrateTest, RecoversASyntheticRig) {
  const cv::Size size(640, 480);
  const cv::Matx33d K(800, 0, 319.5, 0, 800, 239.5, 0, 0, 1);
  const cv::Matx33d R = testing::RotationFromEulerDeg(0.5, -1.5, 0.3);
  const cv::Vec3d T(-0.10, 0.002, 0.001);
  BoardOptions board;
  board.cols = 9;
  board.rows = 6;
  board.square_m = 0.015;
  const cv::Vec3d board_centre(4 * board.square_m, 2.5 * board.square_m, 0);
  std::vector<StereoView> views;
  int k = 0;
  for (double z : {0.5, 0.7}) {
    for (double rx : {-25.0, 0.0, 25.0}) {
      for (double ry : {-25.0, 25.0}) {
        for (double x : {0.02, 0.08}) {
          const cv::Matx33d Rb = testing::RotationFromEulerDeg(rx, ry, 5.0 * (k % 3 - 1));
          const cv::Vec3d centre(x, 0.02 * (k % 3 - 1), z);
          const cv::Vec3d tb = centre - Rb * board_centre;
          const cv::Matx33d Rr = R * Rb;
          const cv::Vec3d tr = R * tb + T;
          ++k;
          if (!testing::BoardInside(K, Rb, tb, size, board, 2) ||
              !testing::BoardInside(K, Rr, tr, size, board, 2)) {
            continue;
          }
          const auto l = DetectChessboard(testing::RenderBoard(K, Rb, tb, size, board), board, {});
          const auto r = DetectChessboard(testing::RenderBoard(K, Rr, tr, size, board), board, {});
          if (l && r) views.push_back({"view" + std::to_string(k), *l, *r});
        }
      }
    }
  }
  ASSERT_GE(views.size(), 10u);
  SolverOptions solver;
  solver.distortion = DistortionModel::kK1K2P1P2;
  const StereoCalibrationResult result =
      CalibrateStereo(views, size, board, solver, OutlierOptions{});
  const StereoCalibration& c = result.calibration;
  EXPECT_LT(c.rms_px, 0.1);
  for (const cv::Matx33d& Kc : {c.K1, c.K2}) {
    EXPECT_NEAR(Kc(0, 0), 800.0, 0.8);
    EXPECT_NEAR(Kc(1, 1), 800.0, 0.8);
  }
  EXPECT_NEAR(c.baseline_m(), cv::norm(T), 1e-3 * cv::norm(T));
  EXPECT_LT(cv::norm(cv::Mat(c.R), cv::Mat(R), cv::NORM_INF), 3e-3);
}

TEST(StereoCalibrateTest, TooFewViewsIsAnInputError) {
  const std::vector<StereoView> three(SampleViews().begin(), SampleViews().begin() + 3);
  try {
    CalibrateStereo(three, kSampleSize, SampleBoard(), SolverOptions{}, OutlierOptions{});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("3 views"), std::string::npos) << e.what();
  }
}

TEST(StereoCalibrateTest, BoardsOfDifferentSizeBetweenCamerasAreAnInputError) {
  std::vector<StereoView> views = SampleViews();
  views[2].right.resize(48);  // a 8x6 board in the right camera
  try {
    CalibrateStereo(views, kSampleSize, SampleBoard(), SolverOptions{}, OutlierOptions{});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(views[2].name), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("different size"), std::string::npos) << e.what();
  }
}

TEST(StereoCalibrateTest, OptionsCheckNamesTheKey) {
  SolverOptions solver;
  solver.min_views = 1;
  EXPECT_NE(solver.Check().message().find("min_views = 1"), std::string::npos);
  OutlierOptions outliers;
  outliers.mad_k = -1;
  EXPECT_NE(outliers.Check().message().find("mad_k = -1"), std::string::npos);
  EXPECT_THROW(CalibrateStereo(SampleViews(), kSampleSize, SampleBoard(), solver, OutlierOptions{}),
               InputError);
}

}  // namespace
}  // namespace reefmesh
