#include "features/detect.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>

#include "features/opencv_sift.h"
#include "util/check.h"

namespace reefmesh {
namespace {

Features DetectWith(cv::Feature2D& detector, const cv::Mat& gray) {
  Features f;
  detector.detectAndCompute(gray, cv::noArray(), f.keypoints, f.descriptors);
  if (f.keypoints.empty()) f.descriptors = cv::Mat();
  return f;
}

// Scales a keypoint list detected on `image` back to the pixel frame of `gray`.
void ToInputPixels(const cv::Mat& gray, const cv::Mat& image, Features* f) {
  if (image.size() == gray.size()) return;
  // Pixel centres: small pixel x covers full-resolution [x*s, (x+1)*s), centre (x+0.5)*s-0.5.
  const double sx = static_cast<double>(gray.cols) / image.cols;
  const double sy = static_cast<double>(gray.rows) / image.rows;
  for (cv::KeyPoint& k : f->keypoints) {
    k.pt.x = static_cast<float>((k.pt.x + 0.5) * sx - 0.5);
    k.pt.y = static_cast<float>((k.pt.y + 0.5) * sy - 0.5);
    k.size = static_cast<float>(k.size * 0.5 * (sx + sy));
  }
}

}  // namespace

bool SiftUpsamples(const SiftOptions& o, cv::Size detection_size) {
  const double mpx = static_cast<double>(detection_size.area()) * 1e-6;
  return o.upsample && (o.upsample_max_mpx <= 0.0 || mpx <= o.upsample_max_mpx);
}

namespace {

Features DetectSift(const cv::Mat& gray, const SiftOptions& o) {
  cv::Mat image = gray;
  if (o.downscale > 1.0) {
    const cv::Size small(std::max(1, static_cast<int>(std::lround(gray.cols / o.downscale))),
                         std::max(1, static_cast<int>(std::lround(gray.rows / o.downscale))));
    // Area averaging is the anti-aliased decimation; SIFT's sigma then applies at the new scale.
    cv::resize(gray, image, small, 0, 0, cv::INTER_AREA);
  }
  // One scale space per thread, kept between calls: a dive's frames all have one size, so its
  // pyramids are allocated once per thread instead of once per image. Each thread owns its own;
  // a nested call on the same thread (a task taken while OpenCV's loops wait) gets a fresh one.
  thread_local SiftScaleSpace kept;
  thread_local bool kept_in_use = false;
  std::optional<SiftScaleSpace> nested;
  SiftScaleSpace& scale_space = kept_in_use ? nested.emplace() : kept;
  struct InUse {
    bool* flag;
    bool was;
    ~InUse() { *flag = was; }
  } in_use{&kept_in_use, kept_in_use};
  kept_in_use = true;
  scale_space.Build(image, o.octave_layers, o.sigma, SiftUpsamples(o, image.size()));
  Features f;
  scale_space.DetectAndCompute(o.max_features, o.contrast_threshold, o.edge_threshold, &f.keypoints,
                               &f.descriptors);
  const double wanted = o.min_keypoints_per_mpx * static_cast<double>(gray.total()) * 1e-6;
  if (static_cast<double>(f.keypoints.size()) < wanted) {
    // The retry changes only the detection threshold: the scale space is the same.
    scale_space.DetectAndCompute(o.max_features, o.contrast_threshold * o.low_contrast_factor,
                                 o.edge_threshold, &f.keypoints, &f.descriptors);
  }
  if (f.keypoints.empty()) f.descriptors = cv::Mat();
  ToInputPixels(gray, image, &f);
  return f;
}

Features DetectOrb(const cv::Mat& gray, const OrbOptions& o) {
  auto orb = cv::ORB::create(
      o.max_features, static_cast<float>(o.scale_factor), o.levels, o.edge_threshold, o.first_level,
      /*WTA_K=*/2, o.score == OrbScore::kHarris ? cv::ORB::HARRIS_SCORE : cv::ORB::FAST_SCORE,
      o.patch_size, o.fast_threshold);
  return DetectWith(*orb, gray);
}

Features DetectAkaze(const cv::Mat& gray, const AkazeOptions& o) {
  cv::AKAZE::DescriptorType descriptor = cv::AKAZE::DESCRIPTOR_MLDB;
  switch (o.descriptor) {
    case AkazeDescriptor::kMldb:
      descriptor = cv::AKAZE::DESCRIPTOR_MLDB;
      break;
    case AkazeDescriptor::kMldbUpright:
      descriptor = cv::AKAZE::DESCRIPTOR_MLDB_UPRIGHT;
      break;
    case AkazeDescriptor::kKaze:
      descriptor = cv::AKAZE::DESCRIPTOR_KAZE;
      break;
    case AkazeDescriptor::kKazeUpright:
      descriptor = cv::AKAZE::DESCRIPTOR_KAZE_UPRIGHT;
      break;
  }
  cv::KAZE::DiffusivityType diffusivity = cv::KAZE::DIFF_PM_G2;
  switch (o.diffusivity) {
    case AkazeDiffusivity::kPmG1:
      diffusivity = cv::KAZE::DIFF_PM_G1;
      break;
    case AkazeDiffusivity::kPmG2:
      diffusivity = cv::KAZE::DIFF_PM_G2;
      break;
    case AkazeDiffusivity::kWeickert:
      diffusivity = cv::KAZE::DIFF_WEICKERT;
      break;
    case AkazeDiffusivity::kCharbonnier:
      diffusivity = cv::KAZE::DIFF_CHARBONNIER;
      break;
  }
  auto akaze =
      cv::AKAZE::create(descriptor, o.descriptor_size, o.descriptor_channels,
                        static_cast<float>(o.threshold), o.octaves, o.octave_layers, diffusivity);
  return DetectWith(*akaze, gray);
}

Features DetectBrisk(const cv::Mat& gray, const BriskOptions& o) {
  auto brisk = cv::BRISK::create(o.threshold, o.octaves, static_cast<float>(o.pattern_scale));
  return DetectWith(*brisk, gray);
}

}  // namespace

Status SiftOptions::Check() const {
  return FirstError({
      CheckAtLeast("max_features", max_features, 0),
      CheckAtLeast("octave_layers", octave_layers, 1),
      CheckPositive("contrast_threshold", contrast_threshold),
      CheckPositive("edge_threshold", edge_threshold),
      CheckPositive("sigma", sigma),
      CheckAtLeast("upsample_max_mpx", upsample_max_mpx, 0.0),
      CheckRange("downscale", downscale, 1.0, 64.0),
      CheckAtLeast("min_keypoints_per_mpx", min_keypoints_per_mpx, 0.0),
      CheckRange("low_contrast_factor", low_contrast_factor, 1e-6, 1.0),
  });
}

Status OrbOptions::Check() const {
  if (!(scale_factor > 1.0) || !std::isfinite(scale_factor)) {
    return Status::Invalid("scale_factor = " + FormatValue(scale_factor) + ": must be > 1");
  }
  return FirstError({
      CheckPositive("max_features", max_features),
      CheckAtLeast("levels", levels, 1),
      CheckAtLeast("edge_threshold", edge_threshold, 0),
      CheckAtLeast("first_level", first_level, 0),
      CheckAtLeast("patch_size", patch_size, 2),
      CheckAtLeast("fast_threshold", fast_threshold, 0),
  });
}

Status AkazeOptions::Check() const {
  return FirstError({
      CheckAtLeast("descriptor_size", descriptor_size, 0),
      CheckRange("descriptor_channels", descriptor_channels, 1, 3),
      CheckPositive("threshold", threshold),
      CheckAtLeast("octaves", octaves, 1),
      CheckAtLeast("octave_layers", octave_layers, 1),
  });
}

Status BriskOptions::Check() const {
  return FirstError({
      CheckAtLeast("threshold", threshold, 0),
      CheckAtLeast("octaves", octaves, 0),
      CheckPositive("pattern_scale", pattern_scale),
  });
}

Status FeatureOptions::Check() const {
  return FirstError({
      sift.Check().WithPrefix("sift."),
      orb.Check().WithPrefix("orb."),
      akaze.Check().WithPrefix("akaze."),
      brisk.Check().WithPrefix("brisk."),
  });
}

Features DetectFeatures(const cv::Mat& gray, const FeatureOptions& options) {
  options.Check().ThrowIfInvalid();
  if (gray.empty()) throw InputError("cannot detect features on an empty image");
  if (gray.type() != CV_8UC1) {
    throw InputError("feature detection needs a single-channel 8-bit image, got type " +
                     cv::typeToString(gray.type()));
  }
  switch (options.type) {
    case FeatureType::kSift:
      return DetectSift(gray, options.sift);
    case FeatureType::kOrb:
      return DetectOrb(gray, options.orb);
    case FeatureType::kAkaze:
      return DetectAkaze(gray, options.akaze);
    case FeatureType::kBrisk:
      return DetectBrisk(gray, options.brisk);
  }
  throw InputError("type = " + EnumToString(options.type) + ": expected one of " +
                   EnumAllowed<FeatureType>());
}

int DescriptorNorm(const cv::Mat& descriptors) {
  switch (descriptors.depth()) {
    case CV_32F:
      return cv::NORM_L2;
    case CV_8U:
      return cv::NORM_HAMMING;
    default:
      throw InputError("descriptors of type " + cv::typeToString(descriptors.type()) +
                       " have no matching norm (expected CV_32F or CV_8U)");
  }
}

}  // namespace reefmesh
