#pragma once
// Keypoint detection and description on one grey image: SIFT (the paper), ORB, AKAZE, BRISK,
// all through OpenCV's features2d.
//
// Input is a single-channel 8-bit image (the caller passes the enhanced grey image). Keypoint
// coordinates are always in the input image's pixel frame, also when SIFT detects on a
// downscaled copy.

#include <array>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class FeatureType { kSift, kOrb, kAkaze, kBrisk };
constexpr std::array<EnumName<FeatureType>, 4> kFeatureTypeNames{{
    {FeatureType::kSift, "sift"},
    {FeatureType::kOrb, "orb"},
    {FeatureType::kAkaze, "akaze"},
    {FeatureType::kBrisk, "brisk"},
}};
constexpr std::span<const EnumName<FeatureType>> EnumNames(FeatureType) {
  return kFeatureTypeNames;
}

struct SiftOptions {
  // Keep at most this many keypoints, the strongest by response; 0 keeps all.
  int max_features = 0;
  // Scale levels per octave (Lowe uses 3).
  int octave_layers = 3;
  // Minimum DoG contrast; larger values give fewer, stronger keypoints (> 0).
  double contrast_threshold = 0.04;
  // Maximum principal-curvature ratio; edge-like responses above it are dropped (> 0).
  double edge_threshold = 10.0;
  // Gaussian blur of the first octave's base image (> 0).
  double sigma = 1.6;
  // Build the first octave on a 2x upsampled image (Lowe, cv::SIFT); false starts at the input
  // resolution: about 4x less detection work, about half the keypoints.
  bool upsample = true;
  // ...but only for detection images of at most this many megapixels (0: any size). Small images
  // need the 2x octave's fine keypoints; 720p and larger have enough at their own resolution, and
  // there it quadruples detection time (docs/pair.md, "Session 15").
  double upsample_max_mpx = 0.4;
  // Detect on the image scaled by 1/downscale (>= 1) and map keypoints back to full-resolution
  // coordinates: the speed knob (SIFT time scales with the pixel count).
  double downscale = 1.0;
  // Haze and low light: an image giving fewer keypoints than this per megapixel (of the input
  // image) is detected again with contrast_threshold * low_contrast_factor; 0 never retries.
  double min_keypoints_per_mpx = 2000;
  // Factor on contrast_threshold for that second detection, in (0, 1].
  double low_contrast_factor = 0.25;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("max_features", max_features);
    v("octave_layers", octave_layers);
    v("contrast_threshold", contrast_threshold);
    v("edge_threshold", edge_threshold);
    v("sigma", sigma);
    v("upsample", upsample);
    v("upsample_max_mpx", upsample_max_mpx);
    v("downscale", downscale);
    v("min_keypoints_per_mpx", min_keypoints_per_mpx);
    v("low_contrast_factor", low_contrast_factor);
  }
};

// ORB corner score used to rank keypoints.
enum class OrbScore { kHarris, kFast };
constexpr std::array<EnumName<OrbScore>, 2> kOrbScoreNames{{
    {OrbScore::kHarris, "harris"},
    {OrbScore::kFast, "fast"},
}};
constexpr std::span<const EnumName<OrbScore>> EnumNames(OrbScore) { return kOrbScoreNames; }

// cv::ORB parameters. WTA_K is fixed at 2 so that descriptors are matched with plain Hamming.
struct OrbOptions {
  // Keep at most this many keypoints (> 0).
  int max_features = 5000;
  // Pyramid decimation ratio between levels (> 1).
  double scale_factor = 1.2;
  // Pyramid levels (>= 1).
  int levels = 8;
  // Border in pixels where no keypoints are detected; should match patch_size (>= 0).
  int edge_threshold = 31;
  // Pyramid level that holds the input image (>= 0).
  int first_level = 0;
  // Keypoint ranking score.
  OrbScore score = OrbScore::kHarris;
  // Size of the patch the oriented BRIEF descriptor samples (>= 2).
  int patch_size = 31;
  // FAST detector threshold (>= 0).
  int fast_threshold = 20;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("max_features", max_features);
    v("scale_factor", scale_factor);
    v("levels", levels);
    v("edge_threshold", edge_threshold);
    v("first_level", first_level);
    v("score", score);
    v("patch_size", patch_size);
    v("fast_threshold", fast_threshold);
  }
};

// AKAZE descriptor: binary MLDB or float KAZE, each rotation-invariant or upright.
enum class AkazeDescriptor { kMldb, kMldbUpright, kKaze, kKazeUpright };
constexpr std::array<EnumName<AkazeDescriptor>, 4> kAkazeDescriptorNames{{
    {AkazeDescriptor::kMldb, "mldb"},
    {AkazeDescriptor::kMldbUpright, "mldb_upright"},
    {AkazeDescriptor::kKaze, "kaze"},
    {AkazeDescriptor::kKazeUpright, "kaze_upright"},
}};
constexpr std::span<const EnumName<AkazeDescriptor>> EnumNames(AkazeDescriptor) {
  return kAkazeDescriptorNames;
}

// Conductance function of the nonlinear diffusion.
enum class AkazeDiffusivity { kPmG1, kPmG2, kWeickert, kCharbonnier };
constexpr std::array<EnumName<AkazeDiffusivity>, 4> kAkazeDiffusivityNames{{
    {AkazeDiffusivity::kPmG1, "pm_g1"},
    {AkazeDiffusivity::kPmG2, "pm_g2"},
    {AkazeDiffusivity::kWeickert, "weickert"},
    {AkazeDiffusivity::kCharbonnier, "charbonnier"},
}};
constexpr std::span<const EnumName<AkazeDiffusivity>> EnumNames(AkazeDiffusivity) {
  return kAkazeDiffusivityNames;
}

// cv::AKAZE parameters.
struct AkazeOptions {
  // Descriptor kind.
  AkazeDescriptor descriptor = AkazeDescriptor::kMldb;
  // MLDB descriptor length in bits, 0 = full length (486 bits); ignored for KAZE (>= 0).
  int descriptor_size = 0;
  // MLDB channels: 1 intensity, 2 + gradient x, 3 + gradient y (1 to 3).
  int descriptor_channels = 3;
  // Detector response threshold (> 0).
  double threshold = 0.001;
  // Maximum octave evolution (>= 1).
  int octaves = 4;
  // Sublevels per octave (>= 1).
  int octave_layers = 4;
  // Diffusion conductance function.
  AkazeDiffusivity diffusivity = AkazeDiffusivity::kPmG2;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("descriptor", descriptor);
    v("descriptor_size", descriptor_size);
    v("descriptor_channels", descriptor_channels);
    v("threshold", threshold);
    v("octaves", octaves);
    v("octave_layers", octave_layers);
    v("diffusivity", diffusivity);
  }
};

// cv::BRISK parameters.
struct BriskOptions {
  // AGAST detection threshold (>= 0).
  int threshold = 30;
  // Detection octaves, 0 = single scale (>= 0).
  int octaves = 3;
  // Scale of the sampling pattern around a keypoint (> 0).
  double pattern_scale = 1.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("threshold", threshold);
    v("octaves", octaves);
    v("pattern_scale", pattern_scale);
  }
};

struct FeatureOptions {
  // Detector and descriptor: sift (the paper), orb, akaze, brisk.
  FeatureType type = FeatureType::kSift;
  // SIFT parameters (used when type is sift).
  SiftOptions sift;
  // ORB parameters (used when type is orb).
  OrbOptions orb;
  // AKAZE parameters (used when type is akaze).
  AkazeOptions akaze;
  // BRISK parameters (used when type is brisk).
  BriskOptions brisk;

  // Checks every section, not only the active one, so that a config is valid whatever the type.
  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("type", type);
    v("sift", sift);
    v("orb", orb);
    v("akaze", akaze);
    v("brisk", brisk);
  }
};

// Keypoints and their descriptors, one descriptor row per keypoint: CV_32F for SIFT and KAZE
// (matched with L2), CV_8U for ORB, BRISK and MLDB (matched with Hamming).
struct Features {
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
};

// Detects and describes keypoints on a single-channel CV_8U image. A flat image gives no
// keypoints (an empty result, not an error). Throws InputError for an empty image, another
// type, or options that fail Check().
Features DetectFeatures(const cv::Mat& gray, const FeatureOptions& options);

// Whether SIFT builds its first octave on a 2x upsampled image for a detection image (the input
// after `downscale`) of this size: `upsample`, limited by `upsample_max_mpx`.
bool SiftUpsamples(const SiftOptions& options, cv::Size detection_size);

// The norm that matches a descriptor matrix: NORM_L2 for CV_32F, NORM_HAMMING for CV_8U. Throws
// InputError for other depths.
int DescriptorNorm(const cv::Mat& descriptors);

}  // namespace reefmesh
