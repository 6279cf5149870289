#include "calib/chessboard.h"

#include <gtest/gtest.h>

#include "calib_test_util.h"
#include "io/image_io.h"

namespace reefmesh {
namespace {

using testing::kChessboardDir;
using testing::SampleBoard;

TEST(ChessboardTest, BoardPointsAreRowMajorInMetres) {
  const std::vector<cv::Point3f> p = BoardPoints(SampleBoard());
  ASSERT_EQ(p.size(), 54u);
  EXPECT_FLOAT_EQ(p[1].x, 0.025f);
  EXPECT_FLOAT_EQ(p[1].y, 0.0f);
  EXPECT_FLOAT_EQ(p[9].x, 0.0f);
  EXPECT_FLOAT_EQ(p[9].y, 0.025f);
  EXPECT_FLOAT_EQ(p[53].x, 8 * 0.025f);
  EXPECT_FLOAT_EQ(p[53].y, 5 * 0.025f);
}

TEST(ChessboardTest, BothDetectorsFindTheSampleBoardAndAgree) {
  const cv::Mat image = ReadImage(kChessboardDir + "/left01.jpg");
  CornerOptions sb, classic;
  sb.detector = CornerDetector::kSectorBased;
  classic.detector = CornerDetector::kClassic;
  const auto a = DetectChessboard(image, SampleBoard(), sb);
  const auto b = DetectChessboard(image, SampleBoard(), classic);
  ASSERT_TRUE(a.has_value());
  ASSERT_TRUE(b.has_value());
  ASSERT_EQ(a->size(), 54u);
  // Same numbering (or reversed), same places to a fraction of a pixel.
  const bool reversed = cv::norm((*a)[0] - (*b)[0]) > cv::norm((*a)[0] - (*b)[53]);
  double worst = 0, sum = 0;
  for (size_t i = 0; i < 54; ++i) {
    const double d = cv::norm((*a)[i] - (*b)[reversed ? 53 - i : i]);
    worst = std::max(worst, d);
    sum += d;
  }
  EXPECT_LT(sum / 54, 0.3);
  EXPECT_LT(worst, 1.5);
}

TEST(ChessboardTest, WrongBoardSizeIsNotFound) {
  BoardOptions board = SampleBoard();
  board.cols = 8;
  board.rows = 7;
  EXPECT_FALSE(DetectChessboard(ReadImage(kChessboardDir + "/left01.jpg"), board, {}).has_value());
  EXPECT_FALSE(DetectChessboard(cv::Mat(480, 640, CV_8UC1, cv::Scalar(90)), SampleBoard(), {}));
}

TEST(ChessboardTest, BlurWidensTheEdges) {
  const cv::Mat image = ReadImage(kChessboardDir + "/left02.jpg");
  const auto corners = DetectChessboard(image, SampleBoard(), {});
  ASSERT_TRUE(corners);
  cv::Mat blurred;
  cv::GaussianBlur(image, blurred, cv::Size(0, 0), 3.0);
  EXPECT_GT(ChessboardEdgeWidthPx(blurred, SampleBoard(), *corners),
            1.5 * ChessboardEdgeWidthPx(image, SampleBoard(), *corners));
}

TEST(ChessboardTest, PoseSignatureFollowsTheBoard) {
  const BoardOptions board = SampleBoard();
  BoardCorners corners;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) corners.emplace_back(100 + 10 * c, 200 + 10 * r);
  }
  const BoardPoseSignature s = ComputeBoardPoseSignature(corners, board, {400, 400});
  EXPECT_NEAR(s[0], 140.0 / 400, 1e-6);
  EXPECT_NEAR(s[1], 225.0 / 400, 1e-6);
  EXPECT_NEAR(s[2], std::sqrt(80.0 * 50.0 / (400 * 400)), 1e-6);
  EXPECT_NEAR(s[3], 0.0, 1e-6);  // fronto-parallel: opposite sides equal
  EXPECT_NEAR(s[4], 0.0, 1e-6);
}

TEST(ChessboardTest, OptionsCheckNamesTheKey) {
  BoardOptions board = SampleBoard();
  board.rows = 9;
  EXPECT_NE(board.Check().message().find("cols = rows = 9"), std::string::npos);
  board = SampleBoard();
  board.square_m = 0;
  EXPECT_NE(board.Check().message().find("square_m = 0"), std::string::npos);
  EXPECT_THROW(DetectChessboard(ReadImage(kChessboardDir + "/left01.jpg"), board, {}), InputError);
  EXPECT_THROW(DetectChessboard(cv::Mat(), SampleBoard(), {}), InputError);
}

}  // namespace
}  // namespace reefmesh
