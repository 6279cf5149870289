#pragma once
// Registration of one map segment to another from the stretch of the dive they share, for a dive
// split across nodes (`reefmesh run --segment`, `reefmesh merge`): the two runs shared no state,
// so each has its own world frame (the left camera of its first pair), and the transform between
// them must come from their overlap alone.
//
// Inputs are the registered pairs of both segments in the overlapping time range: their map
// inputs (keypoints, descriptors, each keypoint's 3D point in its left camera) and their poses in
// their segment's world. Left-image descriptors of every later pair are matched (Lowe ratio) to
// those of the nearest earlier pairs in time. Two estimators of earlier_from_later:
//   rigid_3d: each match is a pair of 3D points (both metric, from the stereo baseline, so no
//             scale); RANSAC over 3-point rigid fits, then least squares (Kabsch) on the inliers,
//             re-selected a few times.
//   pnp:      each match is a later keypoint (pixel) against an earlier 3D point; PnP + RANSAC
//             per later pair gives hypotheses, the best is refined over the inliers of all pairs
//             (Levenberg-Marquardt on the reprojection error, Ceres).
// No threads, no I/O; deterministic (seeded sampling).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <span>
#include <vector>

#include "io/calibration.h"
#include "sfm/pair_observation.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

enum class SegmentAlignmentMethod { kRigid3d, kPnp };
constexpr std::array<EnumName<SegmentAlignmentMethod>, 2> kSegmentAlignmentMethodNames{{
    {SegmentAlignmentMethod::kRigid3d, "rigid_3d"},
    {SegmentAlignmentMethod::kPnp, "pnp"},
}};
constexpr std::span<const EnumName<SegmentAlignmentMethod>> EnumNames(SegmentAlignmentMethod) {
  return kSegmentAlignmentMethodNames;
}

struct SegmentAlignmentOptions {
  // rigid_3d (3D-3D RANSAC + least squares) or pnp (later keypoints against earlier 3D points).
  SegmentAlignmentMethod method = SegmentAlignmentMethod::kRigid3d;
  // Lowe ratio of descriptor matches between a later pair and an earlier pair, in (0, 1].
  double ratio = 0.8;
  // Each later overlap pair is matched with this many earlier overlap pairs, nearest in time.
  int pairs_per_pair = 2;
  // rigid_3d: a match is an inlier when its two points lie within this fraction of their depth
  // of each other after the fit (stereo depth error grows with depth; as map.registration's
  // max_track_disagreement).
  double inlier_depth_fraction = 0.03;
  // pnp: inlier threshold, original left pixels.
  double ransac_threshold_px = 2.0;
  // RANSAC hypotheses (rigid_3d: over all matches; pnp: per later pair), seeded.
  int ransac_iterations = 2000;
  // rigid_3d: rounds of inlier re-selection and least squares after RANSAC.
  int refine_rounds = 3;
  // Fewer inliers than this: the join fails (the later segment stays in its own frame).
  int min_inliers = 30;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("method", method);
    v("ratio", ratio);
    v("pairs_per_pair", pairs_per_pair);
    v("inlier_depth_fraction", inlier_depth_fraction);
    v("ransac_threshold_px", ransac_threshold_px);
    v("ransac_iterations", ransac_iterations);
    v("refine_rounds", refine_rounds);
    v("min_inliers", min_inliers);
  }
};

// A registered pair of a segment: its map input and its pose in that segment's world.
struct PosedPair {
  const PairObservation* observation = nullptr;
  Eigen::Isometry3d world_from_left = Eigen::Isometry3d::Identity();
};

enum class SegmentAlignmentStatus {
  kOk,
  kNoOverlap,      // one side has no registered pair in the overlap
  kTooFewMatches,  // fewer descriptor matches than min_inliers
  kTooFewInliers,  // the robust fit kept fewer than min_inliers
};
constexpr std::array<EnumName<SegmentAlignmentStatus>, 4> kSegmentAlignmentStatusNames{{
    {SegmentAlignmentStatus::kOk, "ok"},
    {SegmentAlignmentStatus::kNoOverlap, "no_overlap"},
    {SegmentAlignmentStatus::kTooFewMatches, "too_few_matches"},
    {SegmentAlignmentStatus::kTooFewInliers, "too_few_inliers"},
}};
constexpr std::span<const EnumName<SegmentAlignmentStatus>> EnumNames(SegmentAlignmentStatus) {
  return kSegmentAlignmentStatusNames;
}

struct SegmentAlignment {
  SegmentAlignmentStatus status = SegmentAlignmentStatus::kNoOverlap;
  // Maps points of the later segment's world into the earlier segment's world (identity unless
  // status is kOk).
  Eigen::Isometry3d earlier_from_later = Eigen::Isometry3d::Identity();
  int pairs_earlier = 0, pairs_later = 0;  // overlap pairs given
  int pair_matchings = 0;                  // (later, earlier) pairs whose descriptors were matched
  int matches = 0;                         // descriptor matches used by the estimator
  int inliers = 0;
  // RMS distance between the inliers' two 3D points after the fit, metres (for pnp, over the
  // inliers whose later 3D point lies within the rigid_3d inlier threshold).
  double rms_m = 0;
  double rms_px = 0;  // pnp: RMS reprojection error of the inliers (0 for rigid_3d)
};

// Registers `later` to `earlier` (both: the segments' registered pairs in their common time
// range). calibration: the left camera (K1, D1) for pnp. Throws InputError for options failing
// Check() or descriptors of different types; a failed join is a status, not an exception.
SegmentAlignment AlignSegments(std::span<const PosedPair> earlier, std::span<const PosedPair> later,
                               const StereoCalibration& calibration,
                               const SegmentAlignmentOptions& options);

// Least-squares rigid transform (rotation and translation, no scale: Kabsch / Umeyama) with
// target ~ T * source over the given indices (all when empty). Needs 3 non-collinear points.
Eigen::Isometry3d FitRigidLeastSquares(std::span<const Eigen::Vector3d> target,
                                       std::span<const Eigen::Vector3d> source,
                                       std::span<const int> indices = {});

struct RigidFit {
  bool ok = false;  // at least 3 inliers
  Eigen::Isometry3d target_from_source = Eigen::Isometry3d::Identity();
  std::vector<int> inliers;  // indices into the matches, ascending
  double rms_m = 0;          // RMS |target - T * source| over the inliers
};

// RANSAC over 3-point fits (seeded), then least squares on the inliers re-selected
// refine_rounds times. Match k is an inlier when |target_k - T * source_k| <= threshold_m[k].
RigidFit FitRigidRansac(std::span<const Eigen::Vector3d> target,
                        std::span<const Eigen::Vector3d> source,
                        std::span<const double> threshold_m, int iterations, int refine_rounds,
                        uint32_t seed);

}  // namespace reefmesh
