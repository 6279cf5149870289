#include "features/detect.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>

#include "features/match.h"
#include "stereo_eval.h"
#include "util/options_io.h"

namespace reefmesh {
namespace {

// Blurred uniform noise: blobs and corners at many scales, deterministic (fixed seed).
cv::Mat Texture(int rows, int cols, uint64_t seed = 7) {
  cv::Mat noise(rows, cols, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::Mat out;
  cv::GaussianBlur(noise, out, cv::Size(0, 0), 2.0);
  cv::normalize(out, out, 0, 255, cv::NORM_MINMAX);
  return out;
}

FeatureOptions OfType(FeatureType type) {
  FeatureOptions o;
  o.type = type;
  return o;
}

const FeatureType kAllTypes[] = {FeatureType::kSift, FeatureType::kOrb, FeatureType::kAkaze,
                                 FeatureType::kBrisk};

TEST(DetectFeaturesTest, EveryDetectorFindsKeypointsOnTextureAndNoneOnFlat) {
  const cv::Mat textured = Texture(240, 320);
  const cv::Mat flat(240, 320, CV_8UC1, cv::Scalar(128));
  for (FeatureType type : kAllTypes) {
    const Features t = DetectFeatures(textured, OfType(type));
    EXPECT_GE(t.keypoints.size(), 100u) << EnumToString(type);
    EXPECT_EQ(t.descriptors.rows, static_cast<int>(t.keypoints.size())) << EnumToString(type);
    for (const cv::KeyPoint& k : t.keypoints) {
      ASSERT_TRUE(k.pt.x >= -0.5f && k.pt.x < 320 && k.pt.y >= -0.5f && k.pt.y < 240)
          << EnumToString(type);
    }
    const Features f = DetectFeatures(flat, OfType(type));
    EXPECT_EQ(f.keypoints.size(), 0u) << EnumToString(type);
    EXPECT_EQ(f.descriptors.rows, 0) << EnumToString(type);
  }
}

TEST(DetectFeaturesTest, DescriptorTypesAndNorms) {
  const cv::Mat image = Texture(240, 320);
  struct Case {
    FeatureOptions options;
    int type, cols, norm;
  };
  FeatureOptions kaze = OfType(FeatureType::kAkaze);
  kaze.akaze.descriptor = AkazeDescriptor::kKaze;
  const Case cases[] = {
      {OfType(FeatureType::kSift), CV_32FC1, 128, cv::NORM_L2},
      {OfType(FeatureType::kOrb), CV_8UC1, 32, cv::NORM_HAMMING},
      {OfType(FeatureType::kAkaze), CV_8UC1, 61, cv::NORM_HAMMING},
      {kaze, CV_32FC1, 64, cv::NORM_L2},
      {OfType(FeatureType::kBrisk), CV_8UC1, 64, cv::NORM_HAMMING},
  };
  for (const Case& c : cases) {
    const Features f = DetectFeatures(image, c.options);
    ASSERT_FALSE(f.descriptors.empty()) << EnumToString(c.options.type);
    EXPECT_EQ(f.descriptors.type(), c.type) << EnumToString(c.options.type);
    EXPECT_EQ(f.descriptors.cols, c.cols) << EnumToString(c.options.type);
    EXPECT_EQ(DescriptorNorm(f.descriptors), c.norm) << EnumToString(c.options.type);
  }
  EXPECT_THROW(DescriptorNorm(cv::Mat(2, 8, CV_16UC1)), InputError);
}

TEST(DetectFeaturesTest, SiftDetectsAgainWithALowerThresholdOnlyWhenKeypointsAreScarce) {
  const cv::Mat image = Texture(240, 320);
  // The same texture at a tenth of its contrast, as haze leaves it.
  cv::Mat hazy;
  image.convertTo(hazy, CV_8U, 0.1, 115);
  FeatureOptions once;
  once.sift.min_keypoints_per_mpx = 0;
  const FeatureOptions retry;  // the defaults retry below 2000 keypoints per megapixel
  const double mpx = image.total() * 1e-6;
  const size_t clear_once = DetectFeatures(image, once).keypoints.size();
  ASSERT_GT(clear_once, retry.sift.min_keypoints_per_mpx * mpx);
  EXPECT_EQ(DetectFeatures(image, retry).keypoints.size(), clear_once);
  const size_t hazy_once = DetectFeatures(hazy, once).keypoints.size();
  ASSERT_LT(hazy_once, retry.sift.min_keypoints_per_mpx * mpx);
  FeatureOptions lower = once;
  lower.sift.contrast_threshold *= retry.sift.low_contrast_factor;
  const Features hazy_retry = DetectFeatures(hazy, retry);
  EXPECT_GT(hazy_retry.keypoints.size(), 2 * hazy_once);
  EXPECT_EQ(hazy_retry.keypoints.size(), DetectFeatures(hazy, lower).keypoints.size());
}

TEST(DetectFeaturesTest, SiftMaxFeaturesIsABudget) {
  const cv::Mat image = Texture(240, 320);
  const size_t all = DetectFeatures(image, OfType(FeatureType::kSift)).keypoints.size();
  ASSERT_GT(all, 200u);
  FeatureOptions o = OfType(FeatureType::kSift);
  o.sift.max_features = 100;
  const Features f = DetectFeatures(image, o);
  // OpenCV keeps ties at the cut, so the budget may be exceeded by a handful.
  EXPECT_GE(f.keypoints.size(), 100u);
  EXPECT_LE(f.keypoints.size(), 110u);
  o.sift.upsample = false;
  EXPECT_LE(DetectFeatures(image, o).keypoints.size(), 100u);
}

TEST(DetectFeaturesTest, SiftUpsamplesOnlyImagesUpToTheMegapixelLimit) {
  SiftOptions o;
  o.upsample_max_mpx = 0.4;
  EXPECT_TRUE(SiftUpsamples(o, cv::Size(450, 375)));   // Middlebury
  EXPECT_TRUE(SiftUpsamples(o, cv::Size(640, 480)));   // VGA, 0.307 Mpx
  EXPECT_FALSE(SiftUpsamples(o, cv::Size(960, 540)));  // 0.518 Mpx
  EXPECT_FALSE(SiftUpsamples(o, cv::Size(1280, 720)));
  o.upsample_max_mpx = 0.0;  // no limit
  EXPECT_TRUE(SiftUpsamples(o, cv::Size(3840, 2160)));
  o.upsample = false;
  EXPECT_FALSE(SiftUpsamples(o, cv::Size(450, 375)));

  // The limit applies to the detection image: above it, detection equals upsample=false.
  const cv::Mat image = Texture(240, 320);  // 0.077 Mpx
  FeatureOptions limited = OfType(FeatureType::kSift);
  limited.sift.upsample_max_mpx = 0.05;
  FeatureOptions plain = OfType(FeatureType::kSift);
  plain.sift.upsample = false;
  const Features a = DetectFeatures(image, limited);
  const Features b = DetectFeatures(image, plain);
  ASSERT_GT(a.keypoints.size(), 0u);
  ASSERT_EQ(a.keypoints.size(), b.keypoints.size());
  for (size_t i = 0; i < a.keypoints.size(); ++i) EXPECT_EQ(a.keypoints[i].pt, b.keypoints[i].pt);
  // Detecting at half size brings the same image under the limit, so the 2x octave returns.
  limited.sift.downscale = 2.0;
  limited.sift.upsample_max_mpx = 0.05;
  bool finest_octave = false;
  for (const cv::KeyPoint& k : DetectFeatures(image, limited).keypoints) {
    finest_octave |= (k.octave & 255) == 255;
  }
  EXPECT_TRUE(finest_octave);
}

TEST(DetectFeaturesTest, SiftWithoutUpsamplingDropsTheFinestOctave) {
  const cv::Mat image = Texture(240, 320);
  FeatureOptions o = OfType(FeatureType::kSift);
  const Features up = DetectFeatures(image, o);
  o.sift.upsample = false;
  const Features plain = DetectFeatures(image, o);
  ASSERT_GT(plain.keypoints.size(), 0u);
  EXPECT_LT(plain.keypoints.size(), up.keypoints.size());
  EXPECT_EQ(plain.descriptors.rows, static_cast<int>(plain.keypoints.size()));
  for (const cv::KeyPoint& k : plain.keypoints) EXPECT_NE(k.octave & 255, 255);
}

TEST(DetectFeaturesTest, SiftDownscaleReportsFullResolutionCoordinates) {
  // Features found at half resolution must land on the full-resolution features they match.
  const cv::Mat image = Texture(480, 640, 11);
  FeatureOptions full = OfType(FeatureType::kSift);
  FeatureOptions half = full;
  half.sift.downscale = 2.0;
  const Features a = DetectFeatures(image, full);
  const Features b = DetectFeatures(image, half);
  ASSERT_GT(b.keypoints.size(), 50u);
  EXPECT_LT(b.keypoints.size(), a.keypoints.size());
  const MatchResult r = MatchFeatures(b, a, MatchOptions{});
  ASSERT_GE(r.matches.size(), 30u);
  int close = 0;
  for (const cv::DMatch& m : r.matches) {
    const cv::Point2f d = b.keypoints[m.queryIdx].pt - a.keypoints[m.trainIdx].pt;
    if (std::hypot(d.x, d.y) <= 1.5) ++close;
  }
  EXPECT_GE(close, 0.9 * r.matches.size()) << close << " of " << r.matches.size();
}

TEST(DetectFeaturesTest, RejectsBadInput) {
  const FeatureOptions o;
  EXPECT_THROW(DetectFeatures(cv::Mat(), o), InputError);
  EXPECT_THROW(DetectFeatures(cv::Mat(64, 64, CV_8UC3, cv::Scalar::all(9)), o), InputError);
  EXPECT_THROW(DetectFeatures(cv::Mat(64, 64, CV_16UC1, cv::Scalar(9)), o), InputError);
  FeatureOptions bad;
  bad.sift.sigma = 0;
  EXPECT_THROW(DetectFeatures(Texture(64, 64), bad), InputError);
}

TEST(FeatureOptionsTest, CheckNamesKeyAndValue) {
  EXPECT_TRUE(FeatureOptions{}.Check().ok()) << FeatureOptions{}.Check().message();
  struct Case {
    void (*set)(FeatureOptions&);
    const char* expected;
  };
  const Case cases[] = {
      {[](FeatureOptions& o) { o.sift.contrast_threshold = -1; }, "sift.contrast_threshold = -1"},
      {[](FeatureOptions& o) { o.sift.max_features = -5; }, "sift.max_features = -5"},
      {[](FeatureOptions& o) { o.sift.downscale = 0.5; }, "sift.downscale = 0.5"},
      {[](FeatureOptions& o) { o.sift.octave_layers = 0; }, "sift.octave_layers = 0"},
      {[](FeatureOptions& o) { o.orb.scale_factor = 1.0; }, "orb.scale_factor = 1"},
      {[](FeatureOptions& o) { o.orb.max_features = 0; }, "orb.max_features = 0"},
      {[](FeatureOptions& o) { o.akaze.descriptor_channels = 4; }, "akaze.descriptor_channels = 4"},
      {[](FeatureOptions& o) { o.akaze.threshold = 0; }, "akaze.threshold = 0"},
      {[](FeatureOptions& o) { o.brisk.pattern_scale = -2; }, "brisk.pattern_scale = -2"},
  };
  for (const Case& c : cases) {
    FeatureOptions o;
    c.set(o);
    const Status s = o.Check();
    EXPECT_FALSE(s.ok()) << c.expected;
    EXPECT_NE(s.message().find(c.expected), std::string::npos) << s.message();
  }
}

TEST(FeatureOptionsTest, KeysAndYaml) {
  const auto keys = OptionKeys(FeatureOptions{});
  for (const char* k : {"type", "sift.downscale", "sift.upsample", "orb.score", "akaze.diffusivity",
                        "brisk.octaves"}) {
    EXPECT_NE(std::find(keys.begin(), keys.end(), k), keys.end()) << k;
  }
  FeatureOptions o;
  ReadOptions(YAML::Load("{type: akaze, sift: {downscale: 1.5}, akaze: {descriptor: kaze}}"), "",
              o);
  EXPECT_EQ(o.type, FeatureType::kAkaze);
  EXPECT_EQ(o.sift.downscale, 1.5);
  EXPECT_EQ(o.akaze.descriptor, AkazeDescriptor::kKaze);
  EXPECT_THROW(ReadOptions(YAML::Load("{sift: {octaves: 3}}"), "features", o), InputError);
}

// Measurement for docs/features.md: SIFT downscale and max_features budgets against matches and
// the share of correct matches (Middlebury, with CLAHE) and FLSea match counts. Prints a table;
// asserts only invariants that any sane setting meets. Timing is in features_benchmark.
TEST(SiftSpeedSettingsStudy, MatchesAndShareCorrect) {
  struct Setting {
    double downscale;
    int max_features;
  };
  const Setting settings[] = {{1, 0},      {1, 4000},   {1, 2000}, {1, 1000}, {1.5, 0},
                              {1.5, 2000}, {1.5, 1000}, {2, 0},    {2, 2000}, {2, 1000}};
  std::vector<testing::StereoPair> pairs = testing::MiddleburyPairs();
  pairs.push_back(testing::FlseaPair());
  struct Images {
    cv::Mat left, right, disparity;
  };
  std::vector<Images> images;
  for (const auto& p : pairs) {
    images.push_back({testing::LoadGrey(p.left, true), testing::LoadGrey(p.right, true),
                      p.disparity.empty() ? cv::Mat() : testing::LoadDisparity(p)});
    ASSERT_FALSE(images.back().left.empty()) << p.left;
    ASSERT_FALSE(images.back().right.empty()) << p.right;
  }
  std::printf(
      "| downscale | max_features | Middlebury matches | correct | share | FLSea keypoints L | "
      "FLSea matches |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  for (const Setting& s : settings) {
    FeatureOptions o;
    o.sift.downscale = s.downscale;
    o.sift.max_features = s.max_features;
    testing::Score total;
    int flsea_keypoints = 0, flsea_matches = 0;
    for (size_t i = 0; i < pairs.size(); ++i) {
      const Features l = DetectFeatures(images[i].left, o);
      const Features r = DetectFeatures(images[i].right, o);
      if (s.max_features > 0) {
        // OpenCV keeps ties at the cut: allow a little slack.
        EXPECT_LE(l.keypoints.size(), s.max_features * 1.05) << pairs[i].name;
      }
      const MatchResult m = MatchFeatures(l, r, MatchOptions{});
      if (pairs[i].disparity.empty()) {
        flsea_keypoints = static_cast<int>(l.keypoints.size());
        flsea_matches = static_cast<int>(m.matches.size());
        continue;
      }
      const testing::Score sc = testing::ScoreMatches(m.matches, l, r, images[i].disparity);
      total.matches += sc.matches;
      total.known += sc.known;
      total.correct += sc.correct;
    }
    std::printf("| %.1f | %d | %d | %d | %.1f%% |%d | %d |\n", s.downscale, s.max_features,
                total.matches, total.correct, 100.0 * total.share(), flsea_keypoints,
                flsea_matches);
    EXPECT_GE(total.matches, 200) << s.downscale << " " << s.max_features;
    // Sanity floors well below what any setting measured (docs/features.md).
    EXPECT_GE(total.share(), 0.7) << s.downscale << " " << s.max_features;
    EXPECT_GE(flsea_matches, 20) << s.downscale << " " << s.max_features;
  }
}

}  // namespace
}  // namespace reefmesh
