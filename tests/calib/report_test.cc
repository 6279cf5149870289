#include "calib/report.h"

#include <gtest/gtest.h>

#include "calib_test_util.h"
#include "io/image_io.h"

namespace reefmesh {
namespace {

TEST(ReportTest, Base64MatchesRfc4648Vectors) {
  const auto enc = [](const std::string& s) {
    return Base64Encode(std::vector<unsigned char>(s.begin(), s.end()));
  };
  EXPECT_EQ(enc(""), "");
  EXPECT_EQ(enc("f"), "Zg==");
  EXPECT_EQ(enc("fo"), "Zm8=");
  EXPECT_EQ(enc("foo"), "Zm9v");
  EXPECT_EQ(enc("foobar"), "Zm9vYmFy");
}

TEST(ReportTest, CoverageMarksTheCornersOnly) {
  const BoardOptions board = testing::SampleBoard();
  BoardCorners corners;
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) corners.emplace_back(100 + 20 * c, 100 + 20 * r);
  }
  const cv::Mat img = DrawBoardCoverage({640, 480}, {corners}, board, ReportOptions{});
  ASSERT_EQ(img.size(), cv::Size(640, 480));
  EXPECT_NE(img.at<cv::Vec3b>(100, 100), cv::Vec3b(255, 255, 255));
  EXPECT_EQ(img.at<cv::Vec3b>(400, 500), cv::Vec3b(255, 255, 255));
}

StereoCalibrationResult FakeResult() {
  StereoCalibrationResult r;
  StereoCalibration& c = r.calibration;
  c.image_width = 640;
  c.image_height = 480;
  c.K1 = c.K2 = cv::Matx33d(500, 0, 320, 0, 500, 240, 0, 0, 1);
  c.D1 = c.D2 = {0, 0, 0, 0, 0};
  c.T = {-0.1, 0, 0};
  c.rms_px = 0.3;
  r.views = {{"a<1>", 0.2, 0.3, 0.25}, {"b", 0.3, 0.4, 0.35}};
  r.dropped = {{"c", 2.5, 0.9, 1}};
  r.rounds = 2;
  return r;
}

TEST(ReportTest, HtmlIsSelfContainedAndJsonListsViews) {
  CalibrationReport report;
  report.result = FakeResult();
  report.board = testing::SampleBoard();
  report.coverage_left = report.coverage_right = cv::Mat(48, 64, CV_8UC3, cv::Scalar::all(255));
  const std::string html = CalibrationReportHtml(report, ReportOptions{});
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("data:image/png;base64,"), std::string::npos);
  EXPECT_NE(html.find("a&lt;1&gt;"), std::string::npos);  // names are escaped
  EXPECT_NE(html.find("c (dropped)"), std::string::npos);
  // Nothing is fetched: no external sources, links or scripts.
  EXPECT_EQ(html.find("src=\"http"), std::string::npos);
  EXPECT_EQ(html.find("href="), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  const nlohmann::json j = CalibrationReportJson(report);
  EXPECT_EQ(j["views"].size(), 2u);
  EXPECT_EQ(j["dropped_views"][0]["name"], "c");
  EXPECT_DOUBLE_EQ(j["baseline_m"].get<double>(), 0.1);
}

TEST(ReportTest, RectifiedPairHasBothImagesAndLines) {
  StereoCalibrationResult r = FakeResult();
  const StereoRig rig(r.calibration);
  const cv::Mat left = ReadImage(testing::kChessboardDir + "/left01.jpg");
  const cv::Mat right = ReadImage(testing::kChessboardDir + "/right01.jpg");
  ReportOptions options;
  const cv::Mat pair = DrawRectifiedPair(rig, left, right, options);
  ASSERT_EQ(pair.size(), cv::Size(1280, 480));
  EXPECT_EQ(pair.type(), CV_8UC3);
  EXPECT_EQ(pair.at<cv::Vec3b>(options.line_spacing_px / 2, 10), cv::Vec3b(0, 255, 0));
  EXPECT_THROW(DrawRectifiedPair(rig, left, cv::Mat(10, 10, CV_8UC1), options), InputError);
}

}  // namespace
}  // namespace reefmesh
