#include "io/mat_import.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <opencv2/calib3d.hpp>

namespace reefmesh {
namespace {

const std::string kDir = std::string(REEFMESH_TEST_DATA_DIR) + "/matlab";

// Pixels predicted by OpenCV from the imported calibration for the fixture's check points,
// against the pixels Octave computed the MATLAB way (1-based, so minus 1).
void ExpectReprojectsLikeMatlab(const std::string& file) {
  const StereoCalibration c = ImportMatlabStereoParameters(kDir + "/" + file);
  EXPECT_EQ(c.image_width, 1920);
  EXPECT_EQ(c.image_height, 1080);
  const cv::Mat points_mm = ReadMatlabMatrix(kDir + "/" + file, "check_points_cam1_mm");
  ASSERT_EQ(points_mm.cols, 3);
  std::vector<cv::Point3d> points_m;
  for (int i = 0; i < points_mm.rows; ++i) {
    points_m.emplace_back(points_mm.at<double>(i, 0) * 1e-3, points_mm.at<double>(i, 1) * 1e-3,
                          points_mm.at<double>(i, 2) * 1e-3);
  }
  const cv::Mat expected[2] = {ReadMatlabMatrix(kDir + "/" + file, "check_pixels_cam1"),
                               ReadMatlabMatrix(kDir + "/" + file, "check_pixels_cam2")};
  cv::Vec3d rvec;
  cv::Rodrigues(c.R, rvec);
  const cv::Vec3d rvecs[2] = {cv::Vec3d(0, 0, 0), rvec};
  const cv::Vec3d tvecs[2] = {cv::Vec3d(0, 0, 0), c.T};
  const cv::Matx33d Ks[2] = {c.K1, c.K2};
  const std::vector<double> Ds[2] = {c.D1, c.D2};
  for (int cam = 0; cam < 2; ++cam) {
    std::vector<cv::Point2d> px;
    cv::projectPoints(points_m, rvecs[cam], tvecs[cam], Ks[cam], Ds[cam], px);
    ASSERT_EQ(static_cast<int>(px.size()), expected[cam].rows);
    for (size_t i = 0; i < px.size(); ++i) {
      EXPECT_NEAR(px[i].x, expected[cam].at<double>(i, 0) - 1.0, 1e-6)
          << file << " camera " << cam + 1;
      EXPECT_NEAR(px[i].y, expected[cam].at<double>(i, 1) - 1.0, 1e-6)
          << file << " camera " << cam + 1;
    }
  }
}

TEST(MatImportTest, IntrinsicMatrixLayoutReprojectsLikeMatlab) {
  ExpectReprojectsLikeMatlab("stereo_params.mat");
}

TEST(MatImportTest, KLayoutOfNewerMatlabReprojectsLikeMatlab) {
  ExpectReprojectsLikeMatlab("stereo_params_k.mat");
}

TEST(MatImportTest, ConvertsConventionsFieldByField) {
  const StereoCalibration c = ImportMatlabStereoParameters(kDir + "/stereo_params.mat");
  // Values written by make_fixture.m.
  EXPECT_DOUBLE_EQ(c.K1(0, 0), 1402.5);
  EXPECT_DOUBLE_EQ(c.K1(1, 1), 1398.25);
  EXPECT_DOUBLE_EQ(c.K1(0, 2), 959.5);
  EXPECT_DOUBLE_EQ(c.K1(1, 2), 539.25);
  EXPECT_DOUBLE_EQ(c.K2(0, 2), 954.75);
  ASSERT_EQ(c.D1.size(), 5u);  // three radial coefficients: k1 k2 p1 p2 k3
  EXPECT_DOUBLE_EQ(c.D1[0], -0.21);
  EXPECT_DOUBLE_EQ(c.D1[2], 0.0011);
  EXPECT_DOUBLE_EQ(c.D1[4], -0.012);
  ASSERT_EQ(c.D2.size(), 4u);  // two radial coefficients
  EXPECT_DOUBLE_EQ(c.D2[3], 0.0009);
  EXPECT_NEAR(c.T[0], -0.1205, 1e-12);
  EXPECT_NEAR(c.T[1], 0.00125, 1e-12);
  EXPECT_NEAR(c.baseline_m(), std::sqrt(120.5 * 120.5 + 1.25 * 1.25 + 2.5 * 2.5) * 1e-3, 1e-12);
}

TEST(MatImportTest, ConversionRejectsWhatOpenCvCannotRepresent) {
  MatlabStereoParameters p;
  p.camera1.K = p.camera2.K = cv::Matx33d(800, 0, 321, 0, 800, 241, 0, 0, 1);
  p.camera1.radial = p.camera2.radial = {0.0, 0.0};
  p.camera1.image_rows = p.camera2.image_rows = 480;
  p.camera1.image_cols = p.camera2.image_cols = 640;
  p.translation_of_camera2 = {-100, 0, 0};
  EXPECT_NEAR(ConvertMatlabStereoParameters(p).T[0], -0.1, 1e-15);
  p.world_units = "cm";
  EXPECT_NEAR(ConvertMatlabStereoParameters(p).T[0], -1.0, 1e-15);
  p.world_units = "furlongs";
  EXPECT_THROW(ConvertMatlabStereoParameters(p), InputError);
  p.world_units = "mm";
  p.camera2.K(0, 1) = 0.5;
  EXPECT_THROW(ConvertMatlabStereoParameters(p), InputError);
  p.camera2.K(0, 1) = 0.0;
  p.camera2.image_cols = 641;
  EXPECT_THROW(ConvertMatlabStereoParameters(p), InputError);
}

TEST(MatImportTest, BadFilesAreInputErrorsNamingTheProblem) {
  const auto message = [](const std::string& path, const std::string& variable = "") {
    try {
      ImportMatlabStereoParameters(path, variable);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(kDir + "/missing.mat").find("no such MAT-file"), std::string::npos);
  EXPECT_NE(message(kDir + "/make_fixture.m").find("not a MAT-file"), std::string::npos);
  EXPECT_NE(message(kDir + "/stereo_params.mat", "nope").find("no variable 'nope'"),
            std::string::npos);
  EXPECT_NE(message(kDir + "/stereo_params.mat", "check_pixels_cam1").find("not a struct"),
            std::string::npos);
  EXPECT_THROW(ReadMatlabMatrix(kDir + "/stereo_params.mat", "stereoParams"), InputError);
}

}  // namespace
}  // namespace reefmesh
