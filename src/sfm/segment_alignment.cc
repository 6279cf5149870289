#include "sfm/segment_alignment.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <random>

#include "geometry/stereo_rig.h"
#include "sfm/pnp_pose.h"
#include "util/check.h"

namespace reefmesh {
namespace {

// Seed of the RANSAC sampling: runs repeat exactly.
constexpr uint32_t kRansacSeed = 20240613;
// A 3-point sample whose triangle is thinner than this (twice its area over the squared longest
// side) is degenerate: nearly collinear points do not fix the rotation about their line.
constexpr double kMinSampleSpread = 0.01;
// PnP RANSAC confidence (the iteration count is bounded by the options).
constexpr double kPnpConfidence = 0.999;

bool Finite(const cv::Vec3f& p) {
  return std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2]);
}

// The keypoints of a pair usable on one side of a match, with their descriptor rows.
struct PairFeatures {
  std::vector<int> keypoints;  // indices into the observation's keypoints
  cv::Mat descriptors;         // their rows
};

PairFeatures Select(const PairObservation& obs, bool need_3d) {
  PairFeatures f;
  const size_t n = obs.keypoints_px.size();
  const bool has_3d = obs.keypoint_in_left.size() == n;
  std::vector<cv::Mat> rows;
  for (size_t k = 0; k < n && static_cast<int>(k) < obs.keypoint_descriptors.rows; ++k) {
    if (need_3d && (!has_3d || !Finite(obs.keypoint_in_left[k]))) continue;
    f.keypoints.push_back(static_cast<int>(k));
    rows.push_back(obs.keypoint_descriptors.row(static_cast<int>(k)));
  }
  if (!rows.empty()) cv::vconcat(rows, f.descriptors);
  return f;
}

struct KeypointMatch {
  int earlier_pair = 0, later_pair = 0;  // indices into the spans
  int earlier_keypoint = 0, later_keypoint = 0;
};

// Lowe-ratio matches of every later pair against its nearest earlier pairs in time.
std::vector<KeypointMatch> MatchOverlap(std::span<const PosedPair> earlier,
                                        std::span<const PosedPair> later, bool later_needs_3d,
                                        const SegmentAlignmentOptions& options,
                                        int* pair_matchings) {
  std::vector<PairFeatures> e_features, l_features;
  for (const PosedPair& p : earlier) e_features.push_back(Select(*p.observation, true));
  for (const PosedPair& p : later) l_features.push_back(Select(*p.observation, later_needs_3d));
  std::vector<KeypointMatch> matches;
  *pair_matchings = 0;
  for (size_t j = 0; j < later.size(); ++j) {
    if (l_features[j].descriptors.empty()) continue;
    std::vector<int> order(earlier.size());
    std::iota(order.begin(), order.end(), 0);
    const double t = later[j].observation->left_time_s;
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return std::abs(earlier[a].observation->left_time_s - t) <
             std::abs(earlier[b].observation->left_time_s - t);
    });
    if (static_cast<int>(order.size()) > options.pairs_per_pair)
      order.resize(options.pairs_per_pair);
    for (int i : order) {
      const cv::Mat& train = e_features[i].descriptors;
      const cv::Mat& query = l_features[j].descriptors;
      if (train.rows < 2) continue;
      if (train.type() != query.type())
        throw InputError("segment alignment: descriptor types differ between segments");
      cv::BFMatcher matcher(train.depth() == CV_8U ? cv::NORM_HAMMING : cv::NORM_L2);
      std::vector<std::vector<cv::DMatch>> knn;
      matcher.knnMatch(query, train, knn, 2);
      ++*pair_matchings;
      for (const auto& m : knn) {
        if (m.size() < 2 || m[0].distance >= options.ratio * m[1].distance) continue;
        matches.push_back({i, static_cast<int>(j), e_features[i].keypoints[m[0].trainIdx],
                           l_features[j].keypoints[m[0].queryIdx]});
      }
    }
  }
  return matches;
}

Eigen::Vector3d PointInWorld(const PosedPair& p, int keypoint) {
  const cv::Vec3f& q = p.observation->keypoint_in_left[keypoint];
  return p.world_from_left * Eigen::Vector3d(q[0], q[1], q[2]);
}

double DepthOf(const PosedPair& p, int keypoint) {
  return p.observation->keypoint_in_left[keypoint][2];
}

// Reprojection error (pixels, undistorted normalised coordinates scaled by the focal length) of
// an earlier world point in a later pair's left camera, the cameras related by later_from_earlier.
struct JoinReprojectionCost {
  JoinReprojectionCost(const Eigen::Vector3d& point_in_earlier,
                       const Eigen::Isometry3d& cam_from_later, const Eigen::Vector2d& normalized,
                       double focal_px)
      : point_(point_in_earlier),
        r_(cam_from_later.linear()),
        t_(cam_from_later.translation()),
        observed_(normalized),
        focal_(focal_px) {}

  template <typename T>
  bool operator()(const T* later_from_earlier, T* residual) const {
    const T p[3] = {T(point_.x()), T(point_.y()), T(point_.z())};
    T q[3];
    ceres::AngleAxisRotatePoint(later_from_earlier, p, q);
    for (int k = 0; k < 3; ++k) q[k] += later_from_earlier[3 + k];
    T c[3];
    for (int k = 0; k < 3; ++k) c[k] = r_(k, 0) * q[0] + r_(k, 1) * q[1] + r_(k, 2) * q[2] + t_[k];
    residual[0] = focal_ * (c[0] / c[2] - observed_.x());
    residual[1] = focal_ * (c[1] / c[2] - observed_.y());
    return true;
  }

  Eigen::Vector3d point_;
  Eigen::Matrix3d r_;
  Eigen::Vector3d t_;
  Eigen::Vector2d observed_;
  double focal_;
};

std::array<double, 6> ParamsOf(const Eigen::Isometry3d& t) {
  const Eigen::AngleAxisd aa(t.linear());
  const Eigen::Vector3d r = aa.angle() * aa.axis();
  return {r[0], r[1], r[2], t.translation()[0], t.translation()[1], t.translation()[2]};
}

Eigen::Isometry3d IsometryOf(const std::array<double, 6>& p) {
  const Eigen::Vector3d r(p[0], p[1], p[2]);
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  if (r.norm() > 0) t.linear() = Eigen::AngleAxisd(r.norm(), r / r.norm()).toRotationMatrix();
  t.translation() = Eigen::Vector3d(p[3], p[4], p[5]);
  return t;
}

// RMS distance between the two 3D points of the inlier matches after the fit. PnP inliers are
// chosen by the later keypoints' pixels, not their 3D points: a later 3D point farther than the
// rigid inlier threshold (a wrong dense depth) is left out of the figure.
double RmsDistance(std::span<const PosedPair> earlier, std::span<const PosedPair> later,
                   const std::vector<KeypointMatch>& matches, const std::vector<int>& inliers,
                   const Eigen::Isometry3d& earlier_from_later, double inlier_depth_fraction) {
  double sum = 0;
  int n = 0;
  for (int k : inliers) {
    const KeypointMatch& m = matches[k];
    const PosedPair& l = later[m.later_pair];
    if (l.observation->keypoint_in_left.size() != l.observation->keypoints_px.size() ||
        !Finite(l.observation->keypoint_in_left[m.later_keypoint])) {
      continue;
    }
    const double d2 = (PointInWorld(earlier[m.earlier_pair], m.earlier_keypoint) -
                       earlier_from_later * PointInWorld(l, m.later_keypoint))
                          .squaredNorm();
    if (std::sqrt(d2) > inlier_depth_fraction * DepthOf(l, m.later_keypoint)) continue;
    sum += d2;
    ++n;
  }
  return n > 0 ? std::sqrt(sum / n) : 0.0;
}

SegmentAlignment AlignRigid(std::span<const PosedPair> earlier, std::span<const PosedPair> later,
                            const SegmentAlignmentOptions& options, SegmentAlignment result) {
  const std::vector<KeypointMatch> matches =
      MatchOverlap(earlier, later, true, options, &result.pair_matchings);
  result.matches = static_cast<int>(matches.size());
  if (result.matches < options.min_inliers) {
    result.status = SegmentAlignmentStatus::kTooFewMatches;
    return result;
  }
  std::vector<Eigen::Vector3d> target, source;
  std::vector<double> threshold;
  for (const KeypointMatch& m : matches) {
    const PosedPair& e = earlier[m.earlier_pair];
    const PosedPair& l = later[m.later_pair];
    target.push_back(PointInWorld(e, m.earlier_keypoint));
    source.push_back(PointInWorld(l, m.later_keypoint));
    threshold.push_back(options.inlier_depth_fraction *
                        std::max(DepthOf(e, m.earlier_keypoint), DepthOf(l, m.later_keypoint)));
  }
  const RigidFit fit = FitRigidRansac(target, source, threshold, options.ransac_iterations,
                                      options.refine_rounds, kRansacSeed);
  result.inliers = static_cast<int>(fit.inliers.size());
  if (!fit.ok || result.inliers < options.min_inliers) {
    result.status = SegmentAlignmentStatus::kTooFewInliers;
    return result;
  }
  result.status = SegmentAlignmentStatus::kOk;
  result.earlier_from_later = fit.target_from_source;
  result.rms_m = fit.rms_m;
  return result;
}

SegmentAlignment AlignPnp(std::span<const PosedPair> earlier, std::span<const PosedPair> later,
                          const StereoCalibration& calibration,
                          const SegmentAlignmentOptions& options, SegmentAlignment result) {
  const std::vector<KeypointMatch> matches =
      MatchOverlap(earlier, later, false, options, &result.pair_matchings);
  result.matches = static_cast<int>(matches.size());
  if (result.matches < options.min_inliers) {
    result.status = SegmentAlignmentStatus::kTooFewMatches;
    return result;
  }
  const cv::Mat K(calibration.K1);
  const cv::Mat dist = DistortionCoefficients(calibration.D1);
  const double focal = calibration.K1(0, 0);
  std::vector<Eigen::Vector3d> object;  // earlier world points
  std::vector<cv::Point2d> pixels;
  for (const KeypointMatch& m : matches) {
    object.push_back(PointInWorld(earlier[m.earlier_pair], m.earlier_keypoint));
    const cv::Point2f& px = later[m.later_pair].observation->keypoints_px[m.later_keypoint];
    pixels.emplace_back(px.x, px.y);
  }
  std::vector<cv::Point2d> normalized;
  cv::undistortPoints(pixels, normalized, K, dist);
  const auto error_px = [&](size_t k, const Eigen::Isometry3d& earlier_from_later) {
    const Eigen::Vector3d c = later[matches[k].later_pair].world_from_left.inverse() *
                              (earlier_from_later.inverse() * object[k]);
    if (c.z() <= 0) return std::numeric_limits<double>::infinity();
    return focal * (c.head<2>() / c.z() - Eigen::Vector2d(normalized[k].x, normalized[k].y)).norm();
  };
  const auto inliers_of = [&](const Eigen::Isometry3d& t) {
    std::vector<int> in;
    for (size_t k = 0; k < matches.size(); ++k) {
      if (error_px(k, t) <= options.ransac_threshold_px) in.push_back(static_cast<int>(k));
    }
    return in;
  };
  // Hypotheses: PnP + RANSAC per later pair; the one most matches of all pairs agree with wins.
  Eigen::Isometry3d best = Eigen::Isometry3d::Identity();
  std::vector<int> best_inliers;
  for (size_t j = 0; j < later.size(); ++j) {
    std::vector<cv::Point3d> obj;
    std::vector<cv::Point2d> img;
    for (size_t k = 0; k < matches.size(); ++k) {
      if (matches[k].later_pair != static_cast<int>(j)) continue;
      obj.emplace_back(object[k].x(), object[k].y(), object[k].z());
      img.push_back(pixels[k]);
    }
    if (static_cast<int>(obj.size()) < std::max(options.min_inliers / 2, 6)) continue;
    cv::Mat rvec, tvec, in;
    if (!cv::solvePnPRansac(obj, img, K, dist, rvec, tvec, false, options.ransac_iterations,
                            static_cast<float>(options.ransac_threshold_px), kPnpConfidence, in,
                            cv::SOLVEPNP_EPNP)) {
      continue;
    }
    const Eigen::Isometry3d cam_from_earlier = CamFromWorldOfPnp(rvec, tvec);
    const Eigen::Isometry3d hypothesis =
        cam_from_earlier.inverse() * later[j].world_from_left.inverse();
    std::vector<int> agreeing = inliers_of(hypothesis);
    if (agreeing.size() > best_inliers.size()) {
      best = hypothesis;
      best_inliers = std::move(agreeing);
    }
  }
  // Joint refinement over every later pair's inliers, re-selected after each round.
  for (int round = 0; round <= options.refine_rounds &&
                      static_cast<int>(best_inliers.size()) >= options.min_inliers;
       ++round) {
    std::array<double, 6> params = ParamsOf(best.inverse());
    ceres::Problem problem;
    for (int k : best_inliers) {
      auto* cost =
          new ceres::AutoDiffCostFunction<JoinReprojectionCost, 2, 6>(new JoinReprojectionCost(
              object[k], later[matches[k].later_pair].world_from_left.inverse(),
              Eigen::Vector2d(normalized[k].x, normalized[k].y), focal));
      problem.AddResidualBlock(cost, nullptr, params.data());
    }
    ceres::Solver::Options solver;
    solver.linear_solver_type = ceres::DENSE_QR;
    solver.num_threads = 1;
    solver.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(solver, &problem, &summary);
    if (!summary.IsSolutionUsable()) break;
    best = IsometryOf(params).inverse();
    best_inliers = inliers_of(best);
  }
  result.inliers = static_cast<int>(best_inliers.size());
  if (result.inliers < options.min_inliers) {
    result.status = SegmentAlignmentStatus::kTooFewInliers;
    return result;
  }
  double sum = 0;
  for (int k : best_inliers) sum += std::pow(error_px(k, best), 2);
  result.rms_px = std::sqrt(sum / best_inliers.size());
  result.rms_m =
      RmsDistance(earlier, later, matches, best_inliers, best, options.inlier_depth_fraction);
  result.status = SegmentAlignmentStatus::kOk;
  result.earlier_from_later = best;
  return result;
}

}  // namespace

Status SegmentAlignmentOptions::Check() const {
  return FirstError({CheckRange("ratio", ratio, 1e-6, 1.0),
                     CheckAtLeast("pairs_per_pair", pairs_per_pair, 1),
                     CheckPositive("inlier_depth_fraction", inlier_depth_fraction),
                     CheckPositive("ransac_threshold_px", ransac_threshold_px),
                     CheckAtLeast("ransac_iterations", ransac_iterations, 1),
                     CheckAtLeast("refine_rounds", refine_rounds, 0),
                     CheckAtLeast("min_inliers", min_inliers, 3)});
}

Eigen::Isometry3d FitRigidLeastSquares(std::span<const Eigen::Vector3d> target,
                                       std::span<const Eigen::Vector3d> source,
                                       std::span<const int> indices) {
  const size_t n = indices.empty() ? target.size() : indices.size();
  Eigen::Matrix3Xd src(3, n), dst(3, n);
  for (size_t k = 0; k < n; ++k) {
    const size_t i = indices.empty() ? k : static_cast<size_t>(indices[k]);
    src.col(k) = source[i];
    dst.col(k) = target[i];
  }
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.matrix() = Eigen::umeyama(src, dst, /*with_scaling=*/false);
  return t;
}

RigidFit FitRigidRansac(std::span<const Eigen::Vector3d> target,
                        std::span<const Eigen::Vector3d> source,
                        std::span<const double> threshold_m, int iterations, int refine_rounds,
                        uint32_t seed) {
  RigidFit fit;
  const int n = static_cast<int>(target.size());
  if (n < 3 || source.size() != target.size() || threshold_m.size() != target.size()) return fit;
  const auto inliers_of = [&](const Eigen::Isometry3d& t) {
    std::vector<int> in;
    for (int k = 0; k < n; ++k) {
      if ((target[k] - t * source[k]).norm() <= threshold_m[k]) in.push_back(k);
    }
    return in;
  };
  std::mt19937 random(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  std::vector<int> best;
  for (int it = 0; it < iterations; ++it) {
    const std::array<int, 3> s{pick(random), pick(random), pick(random)};
    if (s[0] == s[1] || s[1] == s[2] || s[0] == s[2]) continue;
    const Eigen::Vector3d a = source[s[1]] - source[s[0]], b = source[s[2]] - source[s[0]];
    const double longest = std::max({a.squaredNorm(), b.squaredNorm(), (a - b).squaredNorm()});
    if (longest <= 0 || a.cross(b).norm() < kMinSampleSpread * longest) continue;
    const Eigen::Isometry3d t = FitRigidLeastSquares(target, source, s);
    std::vector<int> in = inliers_of(t);
    if (in.size() > best.size()) best = std::move(in);
  }
  if (best.size() < 3) return fit;
  Eigen::Isometry3d t = FitRigidLeastSquares(target, source, best);
  for (int round = 0; round < refine_rounds; ++round) {
    std::vector<int> in = inliers_of(t);
    if (in.size() < 3) break;
    const bool same = in == best;
    best = std::move(in);
    t = FitRigidLeastSquares(target, source, best);
    if (same) break;
  }
  fit.inliers = inliers_of(t);
  if (fit.inliers.size() < 3) return fit;
  double sum = 0;
  for (int k : fit.inliers) sum += (target[k] - t * source[k]).squaredNorm();
  fit.ok = true;
  fit.target_from_source = t;
  fit.rms_m = std::sqrt(sum / fit.inliers.size());
  return fit;
}

SegmentAlignment AlignSegments(std::span<const PosedPair> earlier, std::span<const PosedPair> later,
                               const StereoCalibration& calibration,
                               const SegmentAlignmentOptions& options) {
  options.Check().WithPrefix("merge.alignment.").ThrowIfInvalid();
  SegmentAlignment result;
  result.pairs_earlier = static_cast<int>(earlier.size());
  result.pairs_later = static_cast<int>(later.size());
  if (earlier.empty() || later.empty()) {
    result.status = SegmentAlignmentStatus::kNoOverlap;
    return result;
  }
  return options.method == SegmentAlignmentMethod::kPnp
             ? AlignPnp(earlier, later, calibration, options, result)
             : AlignRigid(earlier, later, options, result);
}

}  // namespace reefmesh
