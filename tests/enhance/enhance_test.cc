#include "enhance/enhance.h"

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace reefmesh {
namespace {

const std::string kData = REEFMESH_TEST_DATA_DIR;

double StdDev(const cv::Mat& m) {
  cv::Scalar mean, sd;
  cv::meanStdDev(m, mean, sd);
  return sd[0];
}

TEST(EnhanceTest, GreyClaheIsTheClaheFunction) {
  const cv::Mat in = cv::imread(kData + "/clahe/inputs/uw_dark_600x360.png", cv::IMREAD_GRAYSCALE);
  EnhanceOptions o;
  EXPECT_EQ(cv::norm(Enhance(in, o), Clahe(in, o.clahe), cv::NORM_INF), 0.0);
}

TEST(EnhanceTest, NoneReturnsACopy) {
  const cv::Mat in = cv::imread(kData + "/euvp/1.jpg");
  EnhanceOptions o;
  o.method = EnhanceMethod::kNone;
  const cv::Mat out = Enhance(in, o);
  EXPECT_EQ(cv::norm(out, in, cv::NORM_INF), 0.0);
  EXPECT_NE(out.data, in.data);
}

TEST(EnhanceTest, HistogramEqualisationFlattensTheHistogram) {
  const cv::Mat in = cv::imread(kData + "/clahe/inputs/uw_turbid_641x479.png", cv::IMREAD_GRAYSCALE);
  const cv::Mat out = EqualizeHistogram(in);
  double lo, hi;
  cv::minMaxLoc(out, &lo, &hi);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 255);
  // Equalised output is near uniform: its standard deviation approaches 255/sqrt(12) = 73.6.
  EXPECT_NEAR(StdDev(out), 73.6, 3.0);
  // Monotone mapping: order of grey levels is preserved.
  for (int v = 0; v < 255; ++v) {
    cv::Mat a = (in == v), b = (in == v + 1);
    if (cv::countNonZero(a) == 0 || cv::countNonZero(b) == 0) continue;
    double va, vb;
    cv::minMaxLoc(out, nullptr, &va, nullptr, nullptr, a);
    cv::minMaxLoc(out, &vb, nullptr, nullptr, nullptr, b);
    EXPECT_LE(va, vb);
  }
}

TEST(EnhanceTest, StretchMapsPercentilesToTheFullRange) {
  cv::Mat in(100, 100, CV_8UC1);
  for (int i = 0; i < 10000; ++i) in.at<uint8_t>(i / 100, i % 100) = static_cast<uint8_t>(100 + i % 51);
  StretchOptions o;
  o.low_percent = 0;
  o.high_percent = 0;
  const cv::Mat out = StretchContrast(in, o);
  double lo, hi;
  cv::minMaxLoc(out, &lo, &hi);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 255);
  EXPECT_EQ(out.at<uint8_t>(0, 25), 128);  // 125 is the middle of [100, 150]: 127.5 rounds to 128
}

TEST(EnhanceTest, ColourKeepsChromaAndRaisesLightnessContrast) {
  const cv::Mat in = cv::imread(kData + "/euvp/10.jpg");
  ASSERT_EQ(in.channels(), 3);
  const cv::Mat out = Enhance(in, EnhanceOptions{});
  ASSERT_EQ(out.type(), in.type());
  cv::Mat lab_in, lab_out, f_in, f_out;
  in.convertTo(f_in, CV_32F, 1 / 255.0);
  out.convertTo(f_out, CV_32F, 1 / 255.0);
  cv::cvtColor(f_in, lab_in, cv::COLOR_BGR2Lab);
  cv::cvtColor(f_out, lab_out, cv::COLOR_BGR2Lab);
  std::vector<cv::Mat> a, b;
  cv::split(lab_in, a);
  cv::split(lab_out, b);
  EXPECT_GT(StdDev(b[0]), StdDev(a[0]));  // more lightness contrast
  // Chroma kept up to gamut clipping and 8-bit rounding.
  cv::Mat da, db;
  cv::absdiff(a[1], b[1], da);
  cv::absdiff(a[2], b[2], db);
  EXPECT_LT(cv::mean(da)[0], 2.0);
  EXPECT_LT(cv::mean(db)[0], 2.0);
  // The lightness channel is the CLAHE of L/100 on the double path.
  cv::Mat l01;
  a[0].convertTo(l01, CV_64F, 1 / 100.0);
  cv::Mat expected_l = Clahe(l01, ClaheOptions{});
  expected_l.convertTo(expected_l, CV_32F, 100.0);
  cv::Mat dl;
  cv::absdiff(expected_l, b[0], dl);
  EXPECT_LT(cv::mean(dl)[0], 1.0);
}

TEST(EnhanceTest, SixteenBitAndFloatSupported) {
  const cv::Mat in = cv::imread(kData + "/euvp/11.jpg");
  cv::Mat in16, in32;
  in.convertTo(in16, CV_16UC3, 257.0);
  in.convertTo(in32, CV_32FC3, 1 / 255.0);
  for (auto method : {EnhanceMethod::kHistEq, EnhanceMethod::kStretch, EnhanceMethod::kClahe}) {
    EnhanceOptions o;
    o.method = method;
    EXPECT_EQ(Enhance(in16, o).type(), CV_16UC3);
    EXPECT_EQ(Enhance(in32, o).type(), CV_32FC3);
  }
}

TEST(EnhanceTest, RejectsBadInputAndOptions) {
  EXPECT_THROW(Enhance(cv::Mat(), EnhanceOptions{}), InputError);
  EXPECT_THROW(Enhance(cv::Mat(8, 8, CV_8UC2, cv::Scalar(1, 2)), EnhanceOptions{}), InputError);
  EnhanceOptions o;
  o.stretch.low_percent = 70;
  EXPECT_EQ(o.Check().message(), "stretch.low_percent = 70: must be in [0, 50]");
}

}  // namespace
}  // namespace reefmesh
