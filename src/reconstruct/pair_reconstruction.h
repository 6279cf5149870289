#pragma once
// The paper's method on one stereo pair, end to end: enhancement, features, matching, the
// paper's mean-distance rule, geometric filters with sub-pixel refinement, triangulation and the
// 2.5D Delaunay surface. No I/O and no threads: `reefmesh pair`, the study and the whole-dive
// flow graph all call ReconstructPair.

#include <array>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>
#include <vector>

#include "enhance/enhance.h"
#include "features/detect.h"
#include "features/match.h"
#include "features/outlier_rule.h"
#include "geometry/match_filter.h"
#include "geometry/plane_smoothing.h"
#include "geometry/propagation.h"
#include "geometry/stereo_rig.h"
#include "geometry/triangulation.h"
#include "geometry/vertical_alignment.h"
#include "io/calibration.h"
#include "mesh/delaunay_surface.h"
#include "util/enum.h"

namespace reefmesh {

// Every per-pair stage's options. The configuration file has one section per field.
struct PairOptions {
  // Contrast enhancement of the images features are detected on.
  EnhanceOptions enhance;
  // Keypoint detector and descriptor.
  FeatureOptions features;
  // Descriptor matching.
  MatchOptions match;
  // The paper's rule: drop matches whose distance exceeds the mean.
  OutlierRuleOptions outlier_rule;
  // Geometric filters (calibrated) or fundamental-matrix RANSAC (uncalibrated).
  GeometricFilterOptions filters;
  // Corner matches propagated from the filtered matches (calibrated, with sub-pixel refinement).
  PropagationOptions propagation;
  // Refined disparities on locally flat patches averaged with their neighbours' plane
  // (calibrated, with sub-pixel refinement).
  PlaneSmoothingOptions plane_smoothing;
  // Stereo rectification and point undistortion.
  RectificationOptions rectification;
  // Triangulation and per-point acceptance.
  TriangulationOptions triangulate;
  // 2.5D Delaunay surface.
  MeshOptions mesh;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enhance", enhance);
    v("features", features);
    v("match", match);
    v("outlier_rule", outlier_rule);
    v("filters", filters);
    v("propagation", propagation);
    v("plane_smoothing", plane_smoothing);
    v("rectification", rectification);
    v("triangulate", triangulate);
    v("mesh", mesh);
  }
};

// Outcome of one pair.
enum class PairStatus {
  kOk,             // metric points (and a surface) were made
  kUncalibrated,   // no calibration: matches only, no metric output
  kNoMatches,      // no match survived matching and filtering
  kNoValidPoints,  // matches survived but no triangulated point is valid
};
constexpr std::array<EnumName<PairStatus>, 4> kPairStatusNames{{
    {PairStatus::kOk, "ok"},
    {PairStatus::kUncalibrated, "uncalibrated"},
    {PairStatus::kNoMatches, "no_matches"},
    {PairStatus::kNoValidPoints, "no_valid_points"},
}};
constexpr std::span<const EnumName<PairStatus>> EnumNames(PairStatus) { return kPairStatusNames; }

// Wall time per stage, milliseconds.
struct PairTimings {
  double enhance_ms = 0, detect_ms = 0, match_ms = 0, filter_ms = 0, propagate_ms = 0,
         smooth_ms = 0, triangulate_ms = 0, mesh_ms = 0;
};

struct PairResult {
  PairStatus status = PairStatus::kNoMatches;
  Features left, right;
  MatchResult matching;             // after ratio test / cross check
  OutlierRuleResult outlier_rule;   // the paper's rule over matching.matches
  std::vector<int> filtered_match;  // index into matching.matches of each filter input
  // The rectification's residual vertical misalignment, fitted to the rule's survivors and
  // removed before the filters (calibrated pairs).
  VerticalAlignment vertical_alignment;
  GeometricFilterResult filters;  // over the rule's survivors
  // Index into matching.matches of each triangulated point; -1 for a propagated one.
  std::vector<int> triangulated_match;
  PropagationResult propagation;      // corner matches added after the filters
  PlaneSmoothingResult plane_smoothing;  // of every triangulated point's disparity; empty if off
  std::vector<cv::Point2d> left_px;   // left image position of each triangulated point
  std::vector<cv::Point2d> right_px;  // right image position (refined) of each point
  TriangulationResult triangulation;  // one per filter survivor
  std::vector<cv::Vec3b> colors;      // BGR colour of each point, from the original left image
  SurfaceMesh mesh;                   // faces index the triangulated points
  PairTimings timings;
  bool snow_removed = false;  // found on images with marine snow suppressed (enhance.snow)
  // The enhanced grey images the features were found on (ReconstructPair only), for later
  // stages that match the same images (dense and motion stereo).
  cv::Mat left_enhanced, right_enhanced;
  bool snow_retried = false;  // snow auto: reconstructed a second time, with the other setting

  int num_valid_points() const { return triangulation.count(PointStatus::kValid); }
  // Valid points of descriptor matches (not propagated): what registration can use.
  int num_valid_matched_points() const;
};

// Reconstructs one pair. `left` and `right` are the original images (grey or BGR, 8 or 16 bit);
// features are detected on their enhanced grey versions, colours come from the original left.
// With `calibration` null only matching, the paper's rule and F-RANSAC run. Throws InputError
// when the images differ in size from each other or from the calibration (naming both sizes),
// or for options that fail Check().
// `rectifier`: the rectification maps of `calibration` with options.rectification, built once
// by a caller that reconstructs many pairs of one rig; null builds them for this pair.
PairResult ReconstructPair(const cv::Mat& left, const cv::Mat& right,
                           const StereoCalibration* calibration, const PairOptions& options,
                           const PairRectifier* rectifier = nullptr);

// The stages of ReconstructPair, for callers that reuse enhancement and detection across runs
// (the study detects once per image, enhancement and detector and matches many times).

// Throws InputError when the images are empty, differ in size from each other or from the
// calibration (naming both sizes).
void CheckPairImages(const cv::Mat& left, const cv::Mat& right,
                     const StereoCalibration* calibration);

// Everything after detection: matching, the paper's rule, geometric filters (sub-pixel refinement
// on `left_gray` / `right_gray`: the enhanced grey images when filters.subpixel.on_enhanced, else
// the grey 8-bit originals from ToGray8), triangulation and the surface. `left` and `right` are
// the original images (colours). Fills every timing but enhance_ms and detect_ms.
// ReconstructPair = ToGray8 + Enhance + DetectFeatures + this.
// `left_enhanced` / `right_enhanced`: the enhanced grey images, which propagation matches on
// when propagation.on_enhanced (empty: on left_gray / right_gray).
PairResult ReconstructFromFeatures(const cv::Mat& left, const cv::Mat& right,
                                   const cv::Mat& left_gray, const cv::Mat& right_gray,
                                   Features left_features, Features right_features,
                                   const StereoCalibration* calibration, const PairOptions& options,
                                   const PairRectifier* rectifier = nullptr,
                                   const cv::Mat& left_enhanced = {},
                                   const cv::Mat& right_enhanced = {});

// Grey 8-bit version of an enhanced image, as the detectors take it.
cv::Mat ToGray8(const cv::Mat& image);

}  // namespace reefmesh
