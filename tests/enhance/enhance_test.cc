#include "enhance/enhance.h"

#include <gtest/gtest.h>

#include <cmath>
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
  const cv::Mat in =
      cv::imread(kData + "/clahe/inputs/uw_turbid_641x479.png", cv::IMREAD_GRAYSCALE);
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
  for (int i = 0; i < 10000; ++i)
    in.at<uint8_t>(i / 100, i % 100) = static_cast<uint8_t>(100 + i % 51);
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

// A floor texture of dark dots and smooth shading, and the same with bright snow blobs.
struct SnowScene {
  cv::Mat floor, snowy, blob_mask;
};

SnowScene MakeSnowScene() {
  SnowScene s;
  s.floor = cv::Mat(240, 320, CV_8UC1);
  for (int y = 0; y < s.floor.rows; ++y)
    for (int x = 0; x < s.floor.cols; ++x)
      s.floor.at<uchar>(y, x) =
          static_cast<uchar>(110 + 30 * std::sin(x / 40.0) * std::cos(y / 50.0));
  cv::RNG rng(7);
  for (int i = 0; i < 120; ++i) {  // dark texture dots (snow is bright; these must stay)
    cv::circle(s.floor, {rng.uniform(0, 320), rng.uniform(0, 240)}, rng.uniform(2, 5),
               cv::Scalar(60), cv::FILLED, cv::LINE_AA);
  }
  cv::Mat snow(s.floor.size(), CV_32F, cv::Scalar(0));
  for (int i = 0; i < 60; ++i) {  // bright blobs of radius 1-4 px
    const cv::Point c(rng.uniform(10, 310), rng.uniform(10, 230));
    const double sigma = rng.uniform(1.0, 2.5);
    for (int y = c.y - 8; y <= c.y + 8; ++y)
      for (int x = c.x - 8; x <= c.x + 8; ++x)
        snow.at<float>(y, x) += static_cast<float>(
            120 * std::exp(-((x - c.x) * (x - c.x) + (y - c.y) * (y - c.y)) / (2 * sigma * sigma)));
  }
  cv::Mat floor_f, snowy_f;
  s.floor.convertTo(floor_f, CV_32F);
  snowy_f = floor_f + snow;
  snowy_f.convertTo(s.snowy, CV_8U);
  s.blob_mask = snow > 20;
  return s;
}

TEST(SnowTest, BrightBlobsAreFilledAndTheFloorIsKept) {
  const SnowScene scene = MakeSnowScene();
  SnowOptions o;
  o.denoise_sigma_px = 0;  // the snow alone (DenoiseSmoothsTheWholeImage has the rest)
  const cv::Mat out = RemoveSnow(scene.snowy, o);
  ASSERT_EQ(out.type(), scene.snowy.type());
  cv::Mat before, after;
  cv::absdiff(scene.snowy, scene.floor, before);
  cv::absdiff(out, scene.floor, after);
  // On the blobs the error to the snow-free floor drops several fold...
  const double on_before = cv::mean(before, scene.blob_mask)[0];
  const double on_after = cv::mean(after, scene.blob_mask)[0];
  EXPECT_LT(on_after, on_before / 4) << on_before << " -> " << on_after;
  // ...and away from them (beyond the mask's growth) the image is untouched, dark dots included.
  cv::Mat near_blob;
  cv::dilate(scene.blob_mask, near_blob, cv::Mat(), {-1, -1}, 12);
  cv::Mat far_diff;
  cv::absdiff(out, scene.snowy, far_diff);
  far_diff.setTo(0, near_blob);
  double worst = 0;
  cv::minMaxLoc(far_diff, nullptr, &worst);
  EXPECT_EQ(cv::countNonZero(far_diff), 0)
      << "worst " << worst << " of " << cv::countNonZero(scene.blob_mask);
  // A bright patch wider than radius_px is floor, not snow.
  cv::Mat patch = scene.floor.clone();
  cv::circle(patch, {160, 120}, 25, cv::Scalar(230), cv::FILLED);
  const cv::Mat patch_out = RemoveSnow(patch, o);
  EXPECT_EQ(patch_out.at<uchar>(120, 160), 230);
}

TEST(SnowTest, DenoiseSmoothsTheWholeImage) {
  const SnowScene scene = MakeSnowScene();
  cv::Mat noise(scene.floor.size(), CV_16S), noisy;
  cv::randn(noise, 0, 8);
  cv::add(scene.floor, noise, noisy, cv::noArray(), CV_8U);
  SnowOptions o;
  ASSERT_GT(o.denoise_sigma_px, 0);
  cv::Mat before, after;
  cv::absdiff(noisy, scene.floor, before);
  cv::absdiff(RemoveSnow(noisy, o), scene.floor, after);
  // Noise falls; the shading and the dots (a few pixels wide) stay.
  EXPECT_LT(cv::mean(after)[0], 0.6 * cv::mean(before)[0]);
}

TEST(SnowTest, EnhanceAppliesItOnlyWhenOn) {
  const SnowScene scene = MakeSnowScene();
  EnhanceOptions o;
  o.method = EnhanceMethod::kNone;
  o.snow.mode = SnowMode::kAuto;  // auto is the pair stage's decision: a lone image is unchanged
  EXPECT_EQ(cv::norm(Enhance(scene.snowy, o), scene.snowy, cv::NORM_INF), 0.0);
  o.snow.mode = SnowMode::kOn;
  EXPECT_EQ(cv::norm(Enhance(scene.snowy, o), RemoveSnow(scene.snowy, o.snow), cv::NORM_INF), 0.0);
  cv::Mat bgr;
  cv::cvtColor(scene.snowy, bgr, cv::COLOR_GRAY2BGR);
  EXPECT_GT(cv::norm(Enhance(bgr, o), bgr, cv::NORM_INF), 50.0);  // colour: on the lightness
}

TEST(SnowTest, BadOptionsNameTheKey) {
  EnhanceOptions o;
  o.snow.radius_px = 0;
  EXPECT_NE(o.Check().message().find("snow.radius_px"), std::string::npos) << o.Check().message();
  o = {};
  o.snow.min_contrast = 0;
  EXPECT_NE(o.Check().message().find("snow.min_contrast"), std::string::npos);
  o = {};
  o.snow.auto_max_point_fraction = 1.5;
  EXPECT_NE(o.Check().message().find("snow.auto_max_point_fraction"), std::string::npos);
  EXPECT_TRUE(EnhanceOptions{}.Check().ok());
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
