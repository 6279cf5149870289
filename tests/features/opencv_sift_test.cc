#include "features/opencv_sift.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

namespace reefmesh {
namespace {

// A real 1280x720 underwater frame (tests/data/flsea/ORIGIN), grey.
cv::Mat FlseaLeft() {
  const cv::Mat image =
      cv::imread(std::string(REEFMESH_TEST_DATA_DIR) + "/flsea/flsea_01_000006_left.png",
                 cv::IMREAD_GRAYSCALE);
  EXPECT_FALSE(image.empty());
  return image;
}

struct Detection {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

// FLSea is hazy: at OpenCV's default contrast threshold it has few keypoints.
constexpr double kContrast = 0.01;

Detection Detect(SiftScaleSpace& space, const cv::Mat& gray, bool upsample,
                 double contrast = kContrast) {
  space.Build(gray, 3, 1.6, upsample);
  Detection d;
  space.DetectAndCompute(0, contrast, 10.0, &d.keypoints, &d.descriptors);
  return d;
}

// Counts the keypoints of `a` that have one in `b` within `tol_px`, with an angle within 1 degree
// and the same packed octave (octave, layer and sub-layer; only the octave when !exact); and the
// largest descriptor difference (L2; descriptors have norm 512) over those.
struct Agreement {
  int same = 0;
  double worst_descriptor = 0.0;
};
Agreement Compare(const Detection& a, const Detection& b, double tol_px, bool exact = true) {
  Agreement r;
  for (size_t i = 0; i < a.keypoints.size(); ++i) {
    const cv::KeyPoint& k = a.keypoints[i];
    for (size_t j = 0; j < b.keypoints.size(); ++j) {
      const cv::KeyPoint& m = b.keypoints[j];
      const int octave_mask = exact ? -1 : 255;
      if ((m.octave & octave_mask) != (k.octave & octave_mask) ||
          std::abs(m.pt.x - k.pt.x) > tol_px || std::abs(m.pt.y - k.pt.y) > tol_px)
        continue;
      const double dangle = std::abs(m.angle - k.angle);
      if (std::min(dangle, 360.0 - dangle) > 1.0) continue;
      ++r.same;
      r.worst_descriptor = std::max(
          r.worst_descriptor,
          cv::norm(a.descriptors.row(static_cast<int>(i)), b.descriptors.row(static_cast<int>(j))));
      break;
    }
  }
  return r;
}

TEST(SiftScaleSpaceTest, UpsampledGivesCvSiftKeypointsAndDescriptors) {
  // OpenCV's build may run AVX2/FMA kernels where ours are baseline SIMD: the same algorithm to
  // float rounding, so positions agree to 1e-3 px (after our 1/4 px correction of cv::SIFT's
  // upsampling offset) and descriptors to a few units in 512.
  cv::Mat gray;
  cv::resize(FlseaLeft(), gray, cv::Size(640, 360), 0, 0, cv::INTER_AREA);
  Detection cv_sift;
  cv::SIFT::create(0, 3, kContrast, 10.0, 1.6)
      ->detectAndCompute(gray, cv::noArray(), cv_sift.keypoints, cv_sift.descriptors);
  for (cv::KeyPoint& k : cv_sift.keypoints) k.pt -= cv::Point2f(0.25f, 0.25f);
  SiftScaleSpace space;
  const Detection ours = Detect(space, gray, /*upsample=*/true);
  ASSERT_GT(cv_sift.keypoints.size(), 300u);
  const double n = static_cast<double>(cv_sift.keypoints.size());
  EXPECT_NEAR(static_cast<double>(ours.keypoints.size()), n, 0.005 * n);
  const Agreement agree = Compare(ours, cv_sift, 1e-3);
  EXPECT_GE(agree.same, static_cast<int>(0.99 * n));
  EXPECT_LT(agree.worst_descriptor, 8.0);
  EXPECT_EQ(ours.descriptors.type(), CV_32F);
  EXPECT_EQ(ours.descriptors.cols, 128);
}

TEST(SiftScaleSpaceTest, ReusingTheObjectGivesTheSameResultAsAFreshOne) {
  const cv::Mat full = FlseaLeft();
  cv::Mat a, b;
  cv::resize(full, a, cv::Size(480, 270), 0, 0, cv::INTER_AREA);
  cv::resize(full(cv::Rect(200, 100, 960, 540)), b, cv::Size(480, 270), 0, 0, cv::INTER_AREA);
  SiftScaleSpace reused;
  Detect(reused, b, true);
  const size_t bytes_after_b = reused.bytes();
  const Detection again = Detect(reused, a, true);
  EXPECT_EQ(reused.bytes(), bytes_after_b);  // same size: no new pyramid
  SiftScaleSpace fresh;
  const Detection first = Detect(fresh, a, true);
  ASSERT_EQ(again.keypoints.size(), first.keypoints.size());
  for (size_t i = 0; i < first.keypoints.size(); ++i) {
    EXPECT_EQ(again.keypoints[i].pt, first.keypoints[i].pt);
    EXPECT_EQ(again.keypoints[i].octave, first.keypoints[i].octave);
  }
  EXPECT_EQ(cv::norm(again.descriptors, first.descriptors, cv::NORM_INF), 0.0);

  // A second detection on the same scale space with another threshold equals a rebuild.
  std::vector<cv::KeyPoint> low_kp;
  cv::Mat low_desc;
  reused.DetectAndCompute(0, kContrast / 4, 10.0, &low_kp, &low_desc);
  SiftScaleSpace rebuilt;
  const Detection low = Detect(rebuilt, a, true, kContrast / 4);
  EXPECT_GT(low_kp.size(), again.keypoints.size());
  ASSERT_EQ(low_kp.size(), low.keypoints.size());
  EXPECT_EQ(cv::norm(low_desc, low.descriptors, cv::NORM_INF), 0.0);

  // Another size rebuilds to that size.
  cv::Mat small;
  cv::resize(a, small, cv::Size(240, 136));
  Detect(reused, small, true);
  EXPECT_EQ(reused.input_size(), small.size());
  EXPECT_LT(reused.bytes(), bytes_after_b);
}

// A dark Gaussian blob of standard deviation `sigma_px` on a bright background.
cv::Mat Blob(cv::Size size, cv::Point2f centre, double sigma_px) {
  cv::Mat image(size, CV_8UC1);
  for (int y = 0; y < size.height; ++y)
    for (int x = 0; x < size.width; ++x) {
      const double r2 = (x - centre.x) * (x - centre.x) + (y - centre.y) * (y - centre.y);
      image.at<uint8_t>(y, x) =
          cv::saturate_cast<uint8_t>(220.0 - 180.0 * std::exp(-r2 / (2 * sigma_px * sigma_px)));
    }
  return image;
}

TEST(SiftScaleSpaceTest, BlobIsFoundAtItsCentreAndScaleWithAndWithoutUpsampling) {
  // A Gaussian blob of sigma s is a DoG extremum at scale sigma ~ s, i.e. keypoint size
  // (diameter 2 sigma) ~ 2 s, wherever the first octave starts.
  const cv::Point2f centre(101.3f, 77.6f);
  const double s = 6.0;
  const cv::Mat image = Blob(cv::Size(200, 160), centre, s);
  for (const bool upsample : {true, false}) {
    SCOPED_TRACE(upsample ? "upsampled" : "input resolution");
    SiftScaleSpace space;
    const Detection d = Detect(space, image, upsample);
    ASSERT_FALSE(d.keypoints.empty());
    const cv::KeyPoint* best = &d.keypoints[0];
    for (const cv::KeyPoint& k : d.keypoints)
      if (k.response > best->response) best = &k;
    // cv::SIFT 4.6 is 0.27 px off here (its upsampling offset).
    EXPECT_NEAR(best->pt.x, centre.x, 0.1);
    EXPECT_NEAR(best->pt.y, centre.y, 0.1);
    EXPECT_NEAR(best->size, 2.0 * s, 0.25 * 2.0 * s);
    if (!upsample) {
      for (const cv::KeyPoint& k : d.keypoints) EXPECT_NE(k.octave & 255, 255);
    }
  }
}

TEST(SiftScaleSpaceTest, InputResolutionBuildsAQuarterOfThePixels) {
  cv::Mat gray;
  cv::resize(FlseaLeft(), gray, cv::Size(640, 360), 0, 0, cv::INTER_AREA);
  SiftScaleSpace up, plain;
  const Detection with = Detect(up, gray, true);
  const Detection without = Detect(plain, gray, false);
  EXPECT_LT(plain.bytes() * 3, up.bytes());
  ASSERT_GT(without.keypoints.size(), 100u);
  EXPECT_LT(without.keypoints.size(), with.keypoints.size());
  // About half the keypoints found from octave 0 on (48 % here) are, within 0.5 px and 1 degree,
  // octave >= 0 keypoints of the upsampled run: the same scale space up to the first octave's
  // sampling, not the same image.
  int octave_zero_up = 0;
  for (const cv::KeyPoint& k : with.keypoints) octave_zero_up += (k.octave & 255) != 255;
  const Agreement agree = Compare(without, with, 0.5, /*exact=*/false);
  EXPECT_GE(agree.same, static_cast<int>(0.4 * without.keypoints.size()));
  EXPECT_GT(octave_zero_up, 0);
}

TEST(SiftScaleSpaceTest, TinyImageGivesNoKeypoints) {
  SiftScaleSpace space;
  const Detection d = Detect(space, cv::Mat(4, 4, CV_8UC1, cv::Scalar(9)), false);
  EXPECT_TRUE(d.keypoints.empty());
  EXPECT_EQ(d.descriptors.rows, 0);
}

}  // namespace
}  // namespace reefmesh
