#include "sfm/map_builder.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <numbers>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/features2d.hpp>
#include <optional>
#include <set>
#include <tuple>

#include "geometry/dense_stereo.h"
#include "sfm/pnp_pose.h"
#include "util/check.h"

namespace reefmesh {
namespace {

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

Eigen::Vector3d ToEigen(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }

// cam_from_world as angle-axis (3) and translation (3), the parameter block of a pose.
using PoseParams = std::array<double, 6>;

PoseParams ParamsFromWorldFromCam(const Eigen::Isometry3d& world_from_cam) {
  const Eigen::Isometry3d cam_from_world = world_from_cam.inverse();
  const Eigen::AngleAxisd aa(cam_from_world.linear());
  const Eigen::Vector3d r = aa.angle() * aa.axis();
  const Eigen::Vector3d t = cam_from_world.translation();
  return {r[0], r[1], r[2], t[0], t[1], t[2]};
}

Eigen::Isometry3d WorldFromCamFromParams(const PoseParams& p) {
  const Eigen::Vector3d r(p[0], p[1], p[2]);
  const double angle = r.norm();
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  if (angle > 0) cam_from_world.linear() = Eigen::AngleAxisd(angle, r / angle).toRotationMatrix();
  cam_from_world.translation() = Eigen::Vector3d(p[3], p[4], p[5]);
  return cam_from_world.inverse();
}

// Reprojection error of a landmark in both cameras of a pair, in pixels (normalized undistorted
// coordinates scaled by each camera's focal length); the rig (right_from_left) is fixed.
struct StereoReprojectionCost {
  StereoReprojectionCost(const Eigen::Vector2d& left, const Eigen::Vector2d& right,
                         const Eigen::Matrix3d& right_from_left_r,
                         const Eigen::Vector3d& right_from_left_t, double focal_left_px,
                         double focal_right_px)
      : left_(left),
        right_(right),
        r_(right_from_left_r),
        t_(right_from_left_t),
        fl_(focal_left_px),
        fr_(focal_right_px) {}

  template <typename T>
  bool operator()(const T* cam_from_world, const T* point_in_world, T* residual) const {
    T p[3];
    ceres::AngleAxisRotatePoint(cam_from_world, point_in_world, p);
    for (int k = 0; k < 3; ++k) p[k] += cam_from_world[3 + k];
    residual[0] = fl_ * (p[0] / p[2] - left_.x());
    residual[1] = fl_ * (p[1] / p[2] - left_.y());
    T q[3];
    for (int k = 0; k < 3; ++k) q[k] = r_(k, 0) * p[0] + r_(k, 1) * p[1] + r_(k, 2) * p[2] + t_[k];
    residual[2] = fr_ * (q[0] / q[2] - right_.x());
    residual[3] = fr_ * (q[1] / q[2] - right_.y());
    return true;
  }

  Eigen::Vector2d left_, right_;
  Eigen::Matrix3d r_;
  Eigen::Vector3d t_;
  double fl_, fr_;
};

// Reprojection error of a landmark in the left camera only (a keypoint without a stereo match).
struct MonoReprojectionCost {
  MonoReprojectionCost(const Eigen::Vector2d& left, double focal_left_px)
      : left_(left), fl_(focal_left_px) {}

  template <typename T>
  bool operator()(const T* cam_from_world, const T* point_in_world, T* residual) const {
    T p[3];
    ceres::AngleAxisRotatePoint(cam_from_world, point_in_world, p);
    for (int k = 0; k < 3; ++k) p[k] += cam_from_world[3 + k];
    residual[0] = fl_ * (p[0] / p[2] - left_.x());
    residual[1] = fl_ * (p[1] / p[2] - left_.y());
    return true;
  }

  Eigen::Vector2d left_;
  double fl_;
};

// A ratio-tested 2D-3D candidate: left keypoint and landmark (index into the registration's
// landmark list).
struct LandmarkMatch {
  int keypoint = 0;
  int landmark = 0;
  float distance = 0;
};

// Hamming for binary descriptors (ORB, AKAZE, BRISK), L2 for float ones (SIFT).
int DescriptorNorm(const cv::Mat& descriptors) {
  return descriptors.depth() == CV_8U ? cv::NORM_HAMMING : cv::NORM_L2;
}

// The nearest train row of each query row (brute force) that passes Lowe's ratio test, in query
// order.
std::vector<cv::DMatch> RatioTestedMatches(const cv::Mat& query, const cv::Mat& train,
                                           double ratio) {
  cv::BFMatcher matcher(DescriptorNorm(train));
  std::vector<std::vector<cv::DMatch>> knn;
  matcher.knnMatch(query, train, knn, 2);
  std::vector<cv::DMatch> kept;
  for (const auto& m : knn) {
    if (m.empty()) continue;
    if (m.size() == 2 && m[0].distance >= ratio * m[1].distance) continue;
    kept.push_back(m[0]);
  }
  return kept;
}

// Matches of query rows to train rows among the candidates that lie within `max_distance_px`
// of the query's epipolar line: `essential` maps a normalised train point to the line in the
// query image (l = E x_train); `scale_px` converts normalised distances to pixels. Lowe ratio
// among the candidates (a single candidate passes), then each train row kept for its best query.
std::vector<cv::DMatch> EpipolarGuidedMatches(const cv::Mat& query, const cv::Mat& train,
                                              const std::vector<Eigen::Vector2d>& query_normalized,
                                              const std::vector<Eigen::Vector2d>& train_normalized,
                                              const Eigen::Matrix3d& essential, double scale_px,
                                              double max_distance_px, double ratio) {
  const int norm = DescriptorNorm(train);
  std::vector<Eigen::Vector3d> lines(train_normalized.size());
  for (size_t j = 0; j < train_normalized.size(); ++j) {
    const Eigen::Vector3d l = essential * train_normalized[j].homogeneous();
    const double n = l.head<2>().norm();
    lines[j] = n > 0 ? Eigen::Vector3d(l / n) : Eigen::Vector3d::Zero();
  }
  const double max_distance = max_distance_px / scale_px;
  std::vector<cv::DMatch> best_of_train(train_normalized.size(), cv::DMatch(-1, -1, 0.f));
  for (size_t i = 0; i < query_normalized.size(); ++i) {
    const Eigen::Vector3d x = query_normalized[i].homogeneous();
    double d1 = std::numeric_limits<double>::infinity(), d2 = d1;
    int j1 = -1;
    for (size_t j = 0; j < lines.size(); ++j) {
      if (lines[j].isZero() || std::abs(lines[j].dot(x)) > max_distance) continue;
      const double d =
          cv::norm(query.row(static_cast<int>(i)), train.row(static_cast<int>(j)), norm);
      if (d < d1) {
        d2 = d1;
        d1 = d;
        j1 = static_cast<int>(j);
      } else if (d < d2) {
        d2 = d;
      }
    }
    if (j1 < 0 || (std::isfinite(d2) && d1 >= ratio * d2)) continue;
    cv::DMatch& b = best_of_train[j1];
    if (b.queryIdx < 0 || d1 < b.distance)
      b = cv::DMatch(static_cast<int>(i), j1, static_cast<float>(d1));
  }
  std::vector<cv::DMatch> kept;
  for (const cv::DMatch& m : best_of_train)
    if (m.queryIdx >= 0) kept.push_back(m);
  std::sort(kept.begin(), kept.end(),
            [](const cv::DMatch& a, const cv::DMatch& b) { return a.queryIdx < b.queryIdx; });
  return kept;
}

// Brute-force nearest landmarks of the keypoints `keypoints` (rows of `descriptors`), Lowe
// ratio test, in keypoint order.
std::vector<LandmarkMatch> MatchToLandmarks(const cv::Mat& descriptors,
                                            const std::vector<int>& keypoints, const cv::Mat& train,
                                            double ratio) {
  cv::Mat query(static_cast<int>(keypoints.size()), descriptors.cols, descriptors.type());
  for (size_t i = 0; i < keypoints.size(); ++i) {
    descriptors.row(keypoints[i]).copyTo(query.row(static_cast<int>(i)));
  }
  std::vector<LandmarkMatch> matches;
  for (const cv::DMatch& m : RatioTestedMatches(query, train, ratio)) {
    matches.push_back({keypoints[m.queryIdx], m.trainIdx, m.distance});
  }
  return matches;
}

// Guided matching: each keypoint against the landmarks whose projection under the predicted
// pose (rvec, tvec: cam_from_world), moved by `shift_px`, lies within `radius_px`; ratio test
// among those, and the best descriptor distance at most `max_distance`. In keypoint order.
std::vector<LandmarkMatch> GuidedLandmarkMatches(
    const std::vector<cv::Point2f>& keypoints_px, const cv::Mat& descriptors,
    const std::vector<cv::Point3d>& landmarks, const cv::Mat& train, int norm, const cv::Mat& rvec,
    const cv::Mat& tvec, const cv::Mat& k, const cv::Mat& dist, cv::Size image_size,
    double radius_px, double ratio, double max_distance, const cv::Point2d& shift_px = {0, 0}) {
  cv::Mat rotation;
  cv::Rodrigues(rvec, rotation);
  const cv::Matx33d r(rotation);
  const cv::Vec3d t(tvec);
  std::vector<cv::Point3d> front;
  std::vector<int> front_index;
  for (size_t j = 0; j < landmarks.size(); ++j) {
    const cv::Vec3d x = r * cv::Vec3d(landmarks[j]) + t;
    if (x[2] <= 0) continue;
    front.push_back(landmarks[j]);
    front_index.push_back(static_cast<int>(j));
  }
  std::vector<LandmarkMatch> matches;
  if (front.empty()) return matches;
  std::vector<cv::Point2d> projected;
  cv::projectPoints(front, rvec, tvec, k, dist, projected);
  for (cv::Point2d& p : projected) p += shift_px;
  // Buckets of radius_px: a keypoint's candidates are in its bucket and the 8 around it.
  const int cols = static_cast<int>(std::ceil(image_size.width / radius_px)) + 1;
  const int rows = static_cast<int>(std::ceil(image_size.height / radius_px)) + 1;
  std::vector<std::vector<int>> buckets(static_cast<size_t>(cols) * rows);
  for (size_t i = 0; i < projected.size(); ++i) {
    const cv::Point2d& p = projected[i];
    if (!(p.x >= -radius_px && p.y >= -radius_px && p.x < image_size.width + radius_px &&
          p.y < image_size.height + radius_px)) {
      continue;
    }
    const int bx = std::clamp(static_cast<int>(std::floor(p.x / radius_px)), 0, cols - 1);
    const int by = std::clamp(static_cast<int>(std::floor(p.y / radius_px)), 0, rows - 1);
    buckets[static_cast<size_t>(by) * cols + bx].push_back(static_cast<int>(i));
  }
  const double radius_sq = radius_px * radius_px;
  for (size_t q = 0; q < keypoints_px.size(); ++q) {
    const cv::Point2f& kp = keypoints_px[q];
    const int bx = static_cast<int>(std::floor(kp.x / radius_px));
    const int by = static_cast<int>(std::floor(kp.y / radius_px));
    double best = std::numeric_limits<double>::infinity(), second = best;
    int best_landmark = -1;
    for (int y = std::max(by - 1, 0); y <= std::min(by + 1, rows - 1); ++y) {
      for (int x = std::max(bx - 1, 0); x <= std::min(bx + 1, cols - 1); ++x) {
        for (int i : buckets[static_cast<size_t>(y) * cols + x]) {
          const double dx = projected[i].x - kp.x, dy = projected[i].y - kp.y;
          if (dx * dx + dy * dy > radius_sq) continue;
          const int j = front_index[i];
          const double d = cv::norm(descriptors.row(static_cast<int>(q)), train.row(j), norm);
          if (d < best) {
            second = best;
            best = d;
            best_landmark = j;
          } else if (d < second) {
            second = d;
          }
        }
      }
    }
    if (best_landmark < 0 || best > max_distance) continue;
    if (std::isfinite(second) && best >= ratio * second) continue;
    matches.push_back({static_cast<int>(q), best_landmark, static_cast<float>(best)});
  }
  return matches;
}

// PnP + RANSAC (EPnP minimal solver, seeded) on 2D-3D matches, then Levenberg-Marquardt on the
// inliers. False when RANSAC fails or keeps fewer than `min_inliers`.
bool SolvePose(const std::vector<cv::Point3d>& object, const std::vector<cv::Point2d>& image,
               const cv::Mat& k, const cv::Mat& dist, const RegistrationOptions& o, cv::Mat* rvec,
               cv::Mat* tvec, cv::Mat* inliers) {
  if (static_cast<int>(object.size()) < o.min_inliers) return false;
  const bool ok = cv::solvePnPRansac(object, image, k, dist, *rvec, *tvec, false,
                                     o.ransac_iterations, static_cast<float>(o.ransac_threshold_px),
                                     o.ransac_confidence, *inliers, cv::SOLVEPNP_EPNP);
  if (!ok) *inliers = cv::Mat();
  if (!ok || inliers->rows < o.min_inliers) return false;
  std::vector<cv::Point3d> in_object;
  std::vector<cv::Point2d> in_image;
  for (int i = 0; i < inliers->rows; ++i) {
    in_object.push_back(object[inliers->at<int>(i)]);
    in_image.push_back(image[inliers->at<int>(i)]);
  }
  cv::solvePnPRefineLM(in_object, in_image, k, dist, *rvec, *tvec);
  return true;
}

}  // namespace

Status RegistrationOptions::Check() const {
  return FirstError(
      {CheckAtLeast("window_pairs", window_pairs, 1), CheckRange("ratio", ratio, 0.0, 1.0),
       CheckAtLeast("min_points", min_points, 4), CheckAtLeast("min_inliers", min_inliers, 4),
       CheckRange("fallback_radius_px", fallback_radius_px, 0.0, 10000.0),
       CheckRange("rescue_radius_px", rescue_radius_px, 0.0, 10000.0),
       CheckRange("rescue_search_px", rescue_search_px, 0.0, 10000.0),
       CheckRange("min_depth_agreement", min_depth_agreement, 0.0, 1.0),
       CheckAtLeast("min_depth_points", min_depth_points, 0),
       CheckAtLeast("max_skipped_pairs", max_skipped_pairs, 0),
       CheckPositive("ransac_threshold_px", ransac_threshold_px),
       CheckAtLeast("ransac_iterations", ransac_iterations, 1),
       CheckRange("ransac_confidence", ransac_confidence, 0.5, 0.999999),
       CheckPositive("max_track_disagreement", max_track_disagreement),
       CheckAtLeast("max_dense_landmarks", max_dense_landmarks, 0),
       CheckAtLeast("guided_seed_keypoints", guided_seed_keypoints, 0),
       CheckPositive("guided_radius_px", guided_radius_px),
       CheckRange("guided_distance_quantile", guided_distance_quantile, 0.0, 1.0)});
}

Status TwoViewOptions::Check() const {
  return FirstError({CheckRange("ratio", ratio, 0.0, 1.0),
                     CheckAtLeast("max_epipolar_px", max_epipolar_px, 0.0),
                     CheckRange("min_parallax_deg", min_parallax_deg, 0.0, 90.0),
                     CheckPositive("max_error_px", max_error_px)});
}

Status BundleAdjustmentOptions::Check() const {
  return FirstError({CheckAtLeast("window_pairs", window_pairs, 2),
                     CheckAtLeast("max_iterations", max_iterations, 1),
                     CheckPositive("huber_px", huber_px),
                     CheckPositive("max_landmark_depth_m", max_landmark_depth_m)});
}

Status MapOptions::Check() const {
  return FirstError(
      {registration.Check().WithPrefix("registration."), two_view.Check().WithPrefix("two_view."),
       bundle_adjustment.Check().WithPrefix("bundle_adjustment."),
       fusion.Check().WithPrefix("fusion."), motion_stereo.Check().WithPrefix("motion_stereo."),
       join.Check().WithPrefix("join."), CheckPositive("landmark_weight", landmark_weight),
       CheckAtLeast("dense_weight", dense_weight, 0.0)});
}

struct MapBuilder::Window {
  struct Pair {
    int slot = 0;  // in the segment's pairs
    PoseParams cam_from_world{};
    std::vector<Eigen::Vector2d> left_normalized;   // per keypoint
    std::vector<int> point_of_keypoint;             // stereo point of each keypoint, -1: none
    std::vector<Eigen::Vector2d> right_normalized;  // per stereo point
    // Per keypoint: the right-camera projection of its dense depth (no stereo match), NaN where
    // there is none; empty unless bundle_adjustment.dense_depth_residuals.
    std::vector<Eigen::Vector2d> dense_right_normalized;
    std::vector<Eigen::Vector2f> left_px, right_px;  // per keypoint / per stereo point
    std::vector<int64_t> landmark_of_keypoint;       // -1: none
    std::vector<cv::Vec3f> dense_in_left;
    std::vector<cv::Vec3b> dense_colors;
    // Motion-stereo images (empty when off) and the depth range of the pair's points, metres.
    cv::Mat motion_gray, motion_color;
    double min_depth_m = 0, max_depth_m = 0;
    // Keypoints with no depth of their own and their descriptors: two-view candidates.
    std::vector<int> depthless_keypoints;
    cv::Mat depthless_descriptors;
  };
  struct Landmark {
    Eigen::Vector3d point_in_world;
    cv::Mat descriptor;  // of the latest observation, so appearance changes are followed
    cv::Vec3b color;
    std::vector<std::pair<int, int>> track;  // (slot, keypoint)
    int last_slot = 0;
    bool stereo = false;  // some observation is a stereo point (depth known from the rig)
  };
  std::deque<Pair> pairs;
  // The last retired pairs' motion-stereo images and poses, newest first: partners behind a
  // pair (a segment's last pairs have none ahead).
  std::deque<MotionPartner> retired;
  std::map<int64_t, Landmark> landmarks;  // ordered by id: deterministic iteration
  int64_t next_id = 0;

  Pair* Find(int slot) {
    if (pairs.empty() || slot < pairs.front().slot || slot > pairs.back().slot) return nullptr;
    return &pairs[slot - pairs.front().slot];
  }
};

MapBuilder::MapBuilder(const StereoRig& rig, const MapOptions& options)
    : rig_(rig), options_(options), window_(std::make_unique<Window>()) {
  options_.Check().WithPrefix("map.").ThrowIfInvalid();
}

MapBuilder::~MapBuilder() = default;

PairRegistration MapBuilder::AddPair(const PairObservation& pair) {
  PairRegistration result;
  if (static_cast<int>(pair.size()) < options_.registration.min_points) return result;
  const size_t keypoints = pair.keypoints_px.size();
  if (pair.point_keypoint.size() != pair.size() ||
      pair.keypoint_descriptors.rows != static_cast<int>(keypoints) ||
      pair.keypoint_response.size() != keypoints || pair.keypoint_colors.size() != keypoints ||
      (!pair.keypoint_in_left.empty() && pair.keypoint_in_left.size() != keypoints) ||
      pair.left_px.size() != pair.size() || pair.right_px.size() != pair.size() ||
      pair.colors.size() != pair.size() || pair.dense_colors.size() != pair.dense_in_left.size() ||
      std::any_of(pair.point_keypoint.begin(), pair.point_keypoint.end(),
                  [&](int k) { return k < 0 || k >= static_cast<int>(keypoints); })) {
    throw InputError("pair " + std::to_string(pair.pair_index) +
                     ": observation arrays differ in length");
  }
  if (segments_.empty()) {
    StartSegment(pair);
    result.status = RegistrationStatus::kOrigin;
    result.segment = 0;
    return result;
  }
  auto start = std::chrono::steady_clock::now();
  Eigen::Isometry3d world_from_left;
  std::vector<int64_t> landmark_of_keypoint;
  const bool registered = Register(pair, &world_from_left, &landmark_of_keypoint, &result);
  result.register_ms = MsSince(start);
  if (!registered && consecutive_skips_ < options_.registration.max_skipped_pairs) {
    ++consecutive_skips_;
    result.status = RegistrationStatus::kSkipped;
    return result;
  }
  consecutive_skips_ = 0;
  if (!registered) {
    start = std::chrono::steady_clock::now();
    StartSegment(pair);
    result.fusion_ms = MsSince(start);
    result.status = RegistrationStatus::kLost;
    result.segment = num_segments() - 1;
    return result;
  }
  AddToWindow(pair, world_from_left, landmark_of_keypoint, &result);
  start = std::chrono::steady_clock::now();
  if (options_.bundle_adjustment.enabled) Adjust();
  result.bundle_ms = MsSince(start);
  start = std::chrono::steady_clock::now();
  Retire(false);
  result.fusion_ms = MsSince(start);
  result.status = RegistrationStatus::kRegistered;
  result.segment = num_segments() - 1;
  return result;
}

void MapBuilder::StartSegment(const PairObservation& pair) {
  if (!segments_.empty()) Retire(true);
  window_ = std::make_unique<Window>();
  MapSegment& segment = segments_.emplace_back();
  std::vector<Eigen::Vector3d> points;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const cv::Vec3d& p : pair.point_in_left) {
    points.push_back(ToEigen(p));
    mean += points.back();
  }
  mean /= static_cast<double>(points.size());
  // The camera (origin) looks at the floor: the floor's normal points back along -mean.
  segment.surface = std::make_unique<HeightMap>(FitPlaneFrame(points, -mean), options_.fusion);
  AddToWindow(pair, Eigen::Isometry3d::Identity(),
              std::vector<int64_t>(pair.keypoints_px.size(), -1), nullptr);
}

Eigen::Isometry3d MapBuilder::PredictWorldFromLeft(int64_t left_frame) const {
  // Constant velocity: the newest pair's pose moved on by the motion between the two newest
  // pairs, scaled to the frames elapsed; the newest pose alone when the window holds one pair.
  const Window& w = *window_;
  const std::vector<MapPair>& segment_pairs = segments_.back().pairs;
  const Window::Pair& last = w.pairs.back();
  Eigen::Isometry3d predicted = WorldFromCamFromParams(last.cam_from_world);
  if (w.pairs.size() < 2) return predicted;
  const Window::Pair& before = w.pairs[w.pairs.size() - 2];
  const int64_t frame_last = segment_pairs[last.slot].left_frame;
  const int64_t frame_before = segment_pairs[before.slot].left_frame;
  if (frame_last <= frame_before) return predicted;
  const double f =
      static_cast<double>(left_frame - frame_last) / static_cast<double>(frame_last - frame_before);
  const Eigen::Isometry3d step =
      WorldFromCamFromParams(before.cam_from_world).inverse() * predicted;
  const Eigen::AngleAxisd turn(step.linear());
  Eigen::Isometry3d scaled = Eigen::Isometry3d::Identity();
  scaled.linear() = Eigen::AngleAxisd(turn.angle() * f, turn.axis()).toRotationMatrix();
  scaled.translation() = step.translation() * f;
  return predicted * scaled;
}

bool MapBuilder::Register(const PairObservation& pair, Eigen::Isometry3d* world_from_left,
                          std::vector<int64_t>* landmark_of_keypoint, PairRegistration* result) {
  Window& w = *window_;
  const int newest_slot = w.pairs.back().slot;
  const int oldest_slot = newest_slot - options_.registration.window_pairs + 1;
  std::vector<int64_t> ids;
  std::vector<cv::Mat> rows;
  std::vector<int> newest;  // landmarks (index in ids) the newest pair sees
  for (const auto& [id, l] : w.landmarks) {
    if (l.last_slot < oldest_slot) continue;
    if (!l.stereo && !options_.two_view.constrain_poses) continue;
    if (l.last_slot == newest_slot) newest.push_back(static_cast<int>(ids.size()));
    ids.push_back(id);
    rows.push_back(l.descriptor);
  }
  if (ids.size() < 4 || pair.keypoint_descriptors.empty()) return false;
  cv::Mat train;
  cv::vconcat(rows, train);
  if (train.type() != pair.keypoint_descriptors.type()) {
    throw InputError("pair " + std::to_string(pair.pair_index) +
                     ": descriptor type differs from the map's");
  }
  std::vector<cv::Point3d> landmarks;
  for (int64_t id : ids) {
    const Eigen::Vector3d& x = w.landmarks.at(id).point_in_world;
    landmarks.emplace_back(x.x(), x.y(), x.z());
  }
  const RegistrationOptions& o = options_.registration;
  const int norm = DescriptorNorm(train);
  const StereoCalibration& c = rig_.calibration();
  const cv::Mat k(c.K1), dist = DistortionCoefficients(c.D1);
  const int keypoints = static_cast<int>(pair.keypoints_px.size());
  // One keypoint per landmark (the first in keypoint order): the PnP input.
  std::vector<cv::Point3d> object;
  std::vector<cv::Point2d> image;
  std::vector<int> query;  // keypoint of each 2D-3D match
  std::vector<int64_t> match_id;
  std::vector<float> match_distance;
  auto take = [&](const std::vector<LandmarkMatch>& matches) {
    object.clear();
    image.clear();
    query.clear();
    match_id.clear();
    match_distance.clear();
    std::set<int> used;
    for (const LandmarkMatch& m : matches) {
      if (!used.insert(m.landmark).second) continue;
      object.push_back(landmarks[m.landmark]);
      const cv::Point2f& px = pair.keypoints_px[m.keypoint];
      image.emplace_back(px.x, px.y);
      query.push_back(m.keypoint);
      match_id.push_back(ids[m.landmark]);
      match_distance.push_back(m.distance);
    }
  };
  cv::Mat rvec, tvec, inliers;
  bool guided = false;
  if (o.guided_seed_keypoints > 0 && keypoints > o.guided_seed_keypoints &&
      static_cast<int>(newest.size()) >= o.min_inliers) {
    // Seed: the strongest keypoints against the newest pair's landmarks (the pair selection
    // keeps its overlap with the new one near the target) give a first pose.
    std::vector<int> seed(keypoints);
    std::iota(seed.begin(), seed.end(), 0);
    std::stable_sort(seed.begin(), seed.end(), [&](int a, int b) {
      return pair.keypoint_response[a] > pair.keypoint_response[b];
    });
    seed.resize(o.guided_seed_keypoints);
    std::sort(seed.begin(), seed.end());
    cv::Mat newest_train(static_cast<int>(newest.size()), train.cols, train.type());
    for (size_t i = 0; i < newest.size(); ++i) {
      train.row(newest[i]).copyTo(newest_train.row(static_cast<int>(i)));
    }
    std::vector<LandmarkMatch> seed_matches =
        MatchToLandmarks(pair.keypoint_descriptors, seed, newest_train, o.ratio);
    for (LandmarkMatch& m : seed_matches) m.landmark = newest[m.landmark];
    take(seed_matches);
    if (SolvePose(object, image, k, dist, o, &rvec, &tvec, &inliers)) {
      std::vector<float> inlier_distance;
      for (int i = 0; i < inliers.rows; ++i) {
        inlier_distance.push_back(match_distance[inliers.at<int>(i)]);
      }
      const size_t nth = std::min(
          inlier_distance.size() - 1,
          static_cast<size_t>(o.guided_distance_quantile * (inlier_distance.size() - 1) + 0.5));
      std::nth_element(inlier_distance.begin(), inlier_distance.begin() + nth,
                       inlier_distance.end());
      take(GuidedLandmarkMatches(pair.keypoints_px, pair.keypoint_descriptors, landmarks, train,
                                 norm, rvec, tvec, k, dist, cv::Size(c.image_width, c.image_height),
                                 o.guided_radius_px, o.ratio, inlier_distance[nth]));
      guided = true;
    }
  }
  if (!guided) {
    // Every left keypoint may see a landmark, triangulated in this pair or not.
    std::vector<int> all(keypoints);
    std::iota(all.begin(), all.end(), 0);
    take(MatchToLandmarks(pair.keypoint_descriptors, all, train, o.ratio));
  }
  result->landmark_matches = static_cast<int>(object.size());
  result->guided = guided;
  inliers = cv::Mat();
  bool solved = SolvePose(object, image, k, dist, o, &rvec, &tvec, &inliers);
  // The pose rvec / tvec give, and whether a keypoint's own 3D point (stereo or dense) lies
  // within max_track_disagreement of a landmark under it.
  auto world_from_left_of = [&]() {
    return Eigen::Isometry3d(CamFromWorldOfPnp(rvec, tvec).inverse());
  };
  auto agrees = [&](const cv::Vec3f& q, int64_t id, const Eigen::Isometry3d& pose) {
    const Eigen::Vector3d p(q[0], q[1], q[2]);
    return (pose * p - w.landmarks.at(id).point_in_world).norm() <=
           o.max_track_disagreement * p.z();
  };
  if (!solved) {
    const PoseParams predicted = ParamsFromWorldFromCam(PredictWorldFromLeft(pair.left_frame));
    const cv::Size image_size(c.image_width, c.image_height);
    auto guided_by_prediction = [&](double radius_px, const cv::Point2d& shift_px) {
      rvec = (cv::Mat_<double>(3, 1) << predicted[0], predicted[1], predicted[2]);
      tvec = (cv::Mat_<double>(3, 1) << predicted[3], predicted[4], predicted[5]);
      return GuidedLandmarkMatches(pair.keypoints_px, pair.keypoint_descriptors, landmarks, train,
                                   norm, rvec, tvec, k, dist, image_size, radius_px, o.ratio,
                                   std::numeric_limits<double>::infinity(), shift_px);
    };
    // A pose guided by the prediction is confirmed by the pair's own depths: where the inliers'
    // own 3D points put their landmarks elsewhere, or too few have one, the matches may fit a
    // wrong pose (snow, repeated texture), which would bend the map.
    auto confirmed = [&]() {
      if (pair.keypoint_in_left.empty() || o.min_depth_agreement <= 0) return true;
      const Eigen::Isometry3d pose = world_from_left_of();
      int with_depth = 0, agreeing = 0;
      for (int i = 0; i < inliers.rows; ++i) {
        const cv::Vec3f& q = pair.keypoint_in_left[query[inliers.at<int>(i)]];
        if (!std::isfinite(q[2])) continue;
        ++with_depth;
        agreeing += agrees(q, match_id[inliers.at<int>(i)], pose);
      }
      result->depth_agreement = with_depth > 0 ? static_cast<double>(agreeing) / with_depth : 0.0;
      return with_depth >= o.min_depth_points && result->depth_agreement >= o.min_depth_agreement;
    };
    if (o.fallback_radius_px > 0) {
      take(guided_by_prediction(o.fallback_radius_px, {0, 0}));
      inliers = cv::Mat();
      solved = SolvePose(object, image, k, dist, o, &rvec, &tvec, &inliers) && confirmed();
      if (solved) {
        result->landmark_matches = static_cast<int>(object.size());
        result->guided = true;
      }
    }
    // The rescue searches around a moving prediction: with one pair in the window there is no
    // velocity, and the miss is the whole step.
    if (!solved && o.rescue_radius_px > 0 && w.pairs.size() >= 2) {
      // The shift of the prediction with the most matches within the tight radius, the smallest
      // on ties (grid order from the centre out).
      const int steps = static_cast<int>(std::floor(o.rescue_search_px / o.rescue_radius_px));
      std::vector<cv::Point2d> shifts;
      for (int y = -steps; y <= steps; ++y) {
        for (int x = -steps; x <= steps; ++x) shifts.emplace_back(x, y);
      }
      std::stable_sort(shifts.begin(), shifts.end(),
                       [](const cv::Point2d& a, const cv::Point2d& b) {
                         return a.x * a.x + a.y * a.y < b.x * b.x + b.y * b.y;
                       });
      std::vector<LandmarkMatch> best;
      for (const cv::Point2d& shift : shifts) {
        std::vector<LandmarkMatch> matches =
            guided_by_prediction(o.rescue_radius_px, shift * o.rescue_radius_px);
        if (matches.size() > best.size()) best = std::move(matches);
      }
      take(best);
      inliers = cv::Mat();
      solved = SolvePose(object, image, k, dist, o, &rvec, &tvec, &inliers) && confirmed();
      if (solved) {
        result->landmark_matches = static_cast<int>(object.size());
        result->guided = true;
        result->rescued = true;
      }
    }
  }
  result->inliers = inliers.rows;
  if (!solved) return false;
  *world_from_left = world_from_left_of();
  landmark_of_keypoint->assign(pair.keypoints_px.size(), -1);
  for (int k = 0; k < inliers.rows; ++k) {
    const int kp = query[inliers.at<int>(k)];
    const int64_t id = match_id[inliers.at<int>(k)];
    // Join the track only where this pair's own 3D point agrees with the landmark.
    if (pair.keypoint_in_left.empty()) continue;
    const cv::Vec3f& q = pair.keypoint_in_left[kp];
    if (!std::isfinite(q[2])) {
      // No depth to compare: being a PnP inlier (reprojection within the threshold) is the check.
      if (options_.two_view.join_depthless_inliers) (*landmark_of_keypoint)[kp] = id;
      continue;
    }
    if (agrees(q, id, *world_from_left)) (*landmark_of_keypoint)[kp] = id;
  }
  return true;
}

void MapBuilder::AddToWindow(const PairObservation& pair, const Eigen::Isometry3d& world_from_left,
                             const std::vector<int64_t>& landmark_of_keypoint,
                             PairRegistration* result) {
  MapSegment& segment = segments_.back();
  Window& w = *window_;
  const int slot = static_cast<int>(segment.pairs.size());
  segment.pairs.push_back(
      {pair.pair_index, pair.left_frame, pair.left_time_s, world_from_left, false});
  segment.images.emplace_back();
  Window::Pair& wp = w.pairs.emplace_back();
  wp.slot = slot;
  wp.cam_from_world = ParamsFromWorldFromCam(world_from_left);
  const size_t keypoints = pair.keypoints_px.size();
  for (const cv::Point2d& n : rig_.NormalizeLeft(ToPoint2d(pair.keypoints_px)))
    wp.left_normalized.emplace_back(n.x, n.y);
  for (const cv::Point2d& n : rig_.NormalizeRight(pair.right_px))
    wp.right_normalized.emplace_back(n.x, n.y);
  for (const cv::Point2f& p : pair.keypoints_px) wp.left_px.emplace_back(p.x, p.y);
  for (const cv::Point2d& p : pair.right_px) wp.right_px.emplace_back(p.x, p.y);
  wp.point_of_keypoint.assign(keypoints, -1);
  for (size_t i = 0; i < pair.size(); ++i)
    wp.point_of_keypoint[pair.point_keypoint[i]] = static_cast<int>(i);
  wp.landmark_of_keypoint.assign(keypoints, -1);
  wp.dense_in_left = pair.dense_in_left;
  wp.dense_colors = pair.dense_colors;
  if (options_.bundle_adjustment.dense_depth_residuals && !pair.keypoint_in_left.empty()) {
    const StereoCalibration& c = rig_.calibration();
    const double nan = std::numeric_limits<double>::quiet_NaN();
    wp.dense_right_normalized.assign(keypoints, Eigen::Vector2d(nan, nan));
    for (size_t kp = 0; kp < keypoints; ++kp) {
      const cv::Vec3f& p = pair.keypoint_in_left[kp];
      if (wp.point_of_keypoint[kp] >= 0 || !std::isfinite(p[2])) continue;
      const cv::Vec3d q = c.R * cv::Vec3d(p[0], p[1], p[2]) + c.T;
      if (q[2] > 0) wp.dense_right_normalized[kp] = {q[0] / q[2], q[1] / q[2]};
    }
  }
  if (options_.motion_stereo.enabled) {
    wp.motion_gray = pair.motion_gray;
    wp.motion_color = pair.motion_color;
    // The 2nd to 98th percentile of the pair's depths bounds the motion-stereo search.
    std::vector<double> depths;
    for (const cv::Vec3d& p : pair.point_in_left) depths.push_back(p[2]);
    for (const cv::Vec3f& p : pair.dense_in_left) depths.push_back(p[2]);
    if (!depths.empty()) {
      std::tie(wp.min_depth_m, wp.max_depth_m) = DepthQuantiles(depths, 0.02, 0.98);
    }
  }

  auto add_observation = [&](int kp, int64_t id) {
    Window::Landmark& l = w.landmarks.at(id);
    l.track.emplace_back(slot, kp);
    l.last_slot = slot;
    l.stereo = l.stereo || wp.point_of_keypoint[kp] >= 0;
    l.descriptor = pair.keypoint_descriptors.row(kp).clone();
    wp.landmark_of_keypoint[kp] = id;
  };
  auto new_landmark = [&](int kp, const Eigen::Vector3d& point_in_left, const cv::Vec3b& color) {
    const int64_t id = w.next_id++;
    Window::Landmark& l = w.landmarks[id];
    l.point_in_world = world_from_left * point_in_left;
    l.color = color;
    add_observation(kp, id);
  };
  for (size_t kp = 0; kp < keypoints; ++kp) {
    if (landmark_of_keypoint[kp] >= 0) {
      add_observation(static_cast<int>(kp), landmark_of_keypoint[kp]);
      if (result) ++result->track_joins;
    }
  }
  // Stereo points not yet in a track become landmarks...
  for (size_t i = 0; i < pair.size(); ++i) {
    const int kp = pair.point_keypoint[i];
    if (wp.landmark_of_keypoint[kp] < 0)
      new_landmark(kp, ToEigen(pair.point_in_left[i]), pair.colors[i]);
  }
  // ...and so do the strongest keypoints with a dense depth (index order breaks ties).
  if (!pair.keypoint_in_left.empty() && options_.registration.max_dense_landmarks > 0) {
    std::vector<int> candidates;
    for (size_t kp = 0; kp < keypoints; ++kp) {
      if (wp.landmark_of_keypoint[kp] < 0 && std::isfinite(pair.keypoint_in_left[kp][2])) {
        candidates.push_back(static_cast<int>(kp));
      }
    }
    std::stable_sort(candidates.begin(), candidates.end(), [&](int a, int b) {
      return pair.keypoint_response[a] > pair.keypoint_response[b];
    });
    if (static_cast<int>(candidates.size()) > options_.registration.max_dense_landmarks) {
      candidates.resize(options_.registration.max_dense_landmarks);
    }
    for (int kp : candidates) {
      const cv::Vec3f& p = pair.keypoint_in_left[kp];
      new_landmark(kp, Eigen::Vector3d(p[0], p[1], p[2]), pair.keypoint_colors[kp]);
    }
  }
  if (options_.two_view.enabled && !pair.keypoint_in_left.empty())
    AddTwoViewLandmarks(pair, result);
}

void MapBuilder::AddTwoViewLandmarks(const PairObservation& pair, PairRegistration* result) {
  Window& w = *window_;
  Window::Pair& wp = w.pairs.back();
  std::vector<cv::Mat> rows;
  for (size_t kp = 0; kp < pair.keypoints_px.size(); ++kp) {
    if (wp.landmark_of_keypoint[kp] >= 0 || std::isfinite(pair.keypoint_in_left[kp][2])) continue;
    wp.depthless_keypoints.push_back(static_cast<int>(kp));
    rows.push_back(pair.keypoint_descriptors.row(static_cast<int>(kp)));
  }
  if (rows.empty()) return;
  cv::vconcat(rows, wp.depthless_descriptors);
  if (w.pairs.size() < 2) return;
  Window::Pair& prev = w.pairs[w.pairs.size() - 2];
  if (prev.depthless_descriptors.empty() ||
      prev.depthless_descriptors.type() != wp.depthless_descriptors.type()) {
    return;
  }
  const Eigen::Isometry3d world_from_prev = WorldFromCamFromParams(prev.cam_from_world);
  const Eigen::Isometry3d prev_from_world = world_from_prev.inverse();
  const Eigen::Isometry3d world_from_new = WorldFromCamFromParams(wp.cam_from_world);
  const Eigen::Isometry3d new_from_world = world_from_new.inverse();
  const double focal_px = rig_.calibration().K1(0, 0);
  std::vector<cv::DMatch> matches;
  if (options_.two_view.max_epipolar_px > 0) {
    // x_new^T E x_prev = 0 with E = [t]x R, (R, t) = new_from_prev.
    const Eigen::Isometry3d new_from_prev = new_from_world * world_from_prev;
    const Eigen::Vector3d t = new_from_prev.translation();
    Eigen::Matrix3d t_cross;
    t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
    std::vector<Eigen::Vector2d> new_normalized, prev_normalized;
    for (int kp : wp.depthless_keypoints) new_normalized.push_back(wp.left_normalized[kp]);
    for (int kp : prev.depthless_keypoints) prev_normalized.push_back(prev.left_normalized[kp]);
    matches =
        EpipolarGuidedMatches(wp.depthless_descriptors, prev.depthless_descriptors, new_normalized,
                              prev_normalized, t_cross * new_from_prev.linear(), focal_px,
                              options_.two_view.max_epipolar_px, options_.two_view.ratio);
  } else {
    matches = RatioTestedMatches(wp.depthless_descriptors, prev.depthless_descriptors,
                                 options_.two_view.ratio);
  }
  const double min_cos = std::cos(options_.two_view.min_parallax_deg * std::numbers::pi / 180.0);
  const Eigen::Vector3d o1 = world_from_prev.translation(), o2 = world_from_new.translation();
  std::set<int> used_prev;
  const int64_t before = w.next_id;
  for (const cv::DMatch& m : matches) {
    const int kp_new = wp.depthless_keypoints[m.queryIdx];
    const int kp_prev = prev.depthless_keypoints[m.trainIdx];
    // The previous pair's keypoint may have become a landmark since (a track join).
    if (prev.landmark_of_keypoint[kp_prev] >= 0 || !used_prev.insert(kp_prev).second) continue;
    // Midpoint of the two lines of sight, in the world.
    const Eigen::Vector3d d1 =
        (world_from_prev.linear() * prev.left_normalized[kp_prev].homogeneous()).normalized();
    const Eigen::Vector3d d2 =
        (world_from_new.linear() * wp.left_normalized[kp_new].homogeneous()).normalized();
    const double b = d1.dot(d2);  // cosine of the parallax angle
    if (b > min_cos) continue;
    const Eigen::Vector3d r = o2 - o1;
    const double denom = 1 - b * b;
    const double s1 = (d1.dot(r) - b * d2.dot(r)) / denom, s2 = (b * d1.dot(r) - d2.dot(r)) / denom;
    if (s1 <= 0 || s2 <= 0) continue;  // behind a camera
    const Eigen::Vector3d x = 0.5 * ((o1 + s1 * d1) + (o2 + s2 * d2));
    const Eigen::Vector3d p1 = prev_from_world * x, p2 = new_from_world * x;
    if (p1.z() <= 0 || p2.z() <= 0) continue;
    const double e1 = focal_px * (p1.head<2>() / p1.z() - prev.left_normalized[kp_prev]).norm();
    const double e2 = focal_px * (p2.head<2>() / p2.z() - wp.left_normalized[kp_new]).norm();
    if (e1 > options_.two_view.max_error_px || e2 > options_.two_view.max_error_px) continue;
    const int64_t id = w.next_id++;
    Window::Landmark& l = w.landmarks[id];
    l.point_in_world = x;
    l.color = pair.keypoint_colors[kp_new];
    l.descriptor = pair.keypoint_descriptors.row(kp_new).clone();
    l.track = {{prev.slot, kp_prev}, {wp.slot, kp_new}};
    l.last_slot = wp.slot;
    prev.landmark_of_keypoint[kp_prev] = id;
    wp.landmark_of_keypoint[kp_new] = id;
  }
  if (result) result->two_view_landmarks = static_cast<int>(w.next_id - before);
}

void MapBuilder::Adjust() {
  Window& w = *window_;
  const StereoCalibration& c = rig_.calibration();
  Eigen::Matrix3d r_rl;
  Eigen::Vector3d t_rl;
  for (int i = 0; i < 3; ++i) {
    t_rl[i] = c.T[i];
    for (int j = 0; j < 3; ++j) r_rl(i, j) = c.R(i, j);
  }
  const double fl = c.K1(0, 0), fr = c.K2(0, 0);
  ceres::Problem::Options problem_options;
  problem_options.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  ceres::HuberLoss loss(options_.bundle_adjustment.huber_px);
  // Variable poses: the newest window_pairs - 1 pairs, never the segment's origin (the gauge).
  const int first_variable =
      std::max(1, w.pairs.back().slot - options_.bundle_adjustment.window_pairs + 2);
  std::map<int64_t, std::array<double, 3>> points;
  for (auto& [id, l] : w.landmarks) {
    // A landmark seen by one camera of one pair has no depth constraint: leave it out.
    int observations = 0;
    for (const auto& [slot, kp] : l.track) observations += w.Find(slot) ? 1 : 0;
    if (!l.stereo && (observations < 2 || !options_.two_view.constrain_poses)) continue;
    for (const auto& [slot, kp] : l.track) {
      Window::Pair* wp = w.Find(slot);
      if (!wp) continue;
      auto [it, inserted] = points.try_emplace(
          id,
          std::array<double, 3>{l.point_in_world.x(), l.point_in_world.y(), l.point_in_world.z()});
      const int i = wp->point_of_keypoint[kp];
      const Eigen::Vector2d* right = nullptr;
      if (i >= 0) {
        right = &wp->right_normalized[i];
      } else if (!wp->dense_right_normalized.empty() &&
                 std::isfinite(wp->dense_right_normalized[kp].x())) {
        right = &wp->dense_right_normalized[kp];
      }
      if (right) {
        auto* cost = new ceres::AutoDiffCostFunction<StereoReprojectionCost, 4, 6, 3>(
            new StereoReprojectionCost(wp->left_normalized[kp], *right, r_rl, t_rl, fl, fr));
        problem.AddResidualBlock(cost, &loss, wp->cam_from_world.data(), it->second.data());
      } else {
        auto* cost = new ceres::AutoDiffCostFunction<MonoReprojectionCost, 2, 6, 3>(
            new MonoReprojectionCost(wp->left_normalized[kp], fl));
        problem.AddResidualBlock(cost, &loss, wp->cam_from_world.data(), it->second.data());
      }
    }
  }
  bool any_variable = false;
  for (Window::Pair& wp : w.pairs) {
    if (!problem.HasParameterBlock(wp.cam_from_world.data())) continue;
    if (wp.slot < first_variable) {
      problem.SetParameterBlockConstant(wp.cam_from_world.data());
    } else {
      any_variable = true;
    }
  }
  if (!any_variable) return;
  ceres::Solver::Options solver;
  solver.linear_solver_type = ceres::DENSE_SCHUR;
  solver.max_num_iterations = options_.bundle_adjustment.max_iterations;
  solver.num_threads = 1;  // the map stage is serial; one thread keeps runs bit-identical
  solver.logging_type = ceres::SILENT;
  ceres::Solver::Summary summary;
  ceres::Solve(solver, &problem, &summary);
  if (!summary.IsSolutionUsable()) return;
  MapSegment& segment = segments_.back();
  for (Window::Pair& wp : w.pairs)
    segment.pairs[wp.slot].world_from_left = WorldFromCamFromParams(wp.cam_from_world);
  for (const auto& [id, p] : points) {
    Window::Landmark& l = w.landmarks.at(id);
    l.point_in_world = Eigen::Vector3d(p[0], p[1], p[2]);
    bool in_range = true;
    for (const auto& [slot, kp] : l.track) {
      const Window::Pair* wp = w.Find(slot);
      if (!wp) continue;
      const double z =
          (WorldFromCamFromParams(wp->cam_from_world).inverse() * l.point_in_world).z();
      if (!(z > 0 && z <= options_.bundle_adjustment.max_landmark_depth_m)) in_range = false;
    }
    if (in_range) continue;
    for (const auto& [slot, kp] : l.track) {
      if (Window::Pair* wp = w.Find(slot)) wp->landmark_of_keypoint[kp] = -1;
    }
    w.landmarks.erase(id);
  }
}

namespace {

// Whether a window pair takes part in motion stereo at all.
bool HasMotionStereo(const MotionStereoOptions& o, const cv::Mat& motion_gray, double min_depth_m,
                     double max_depth_m) {
  return o.enabled && o.weight > 0 && !motion_gray.empty() && max_depth_m > min_depth_m &&
         min_depth_m > 0;
}

// Puts a retiring pair's motion-stereo view at the front of the partners behind (newest first),
// keeping as many as the partner search looks at.
template <typename Partner>
void PushRetired(std::deque<Partner>* retired, const cv::Mat& motion_gray,
                 const std::array<double, 6>& cam_from_world, const MotionStereoOptions& o) {
  if (motion_gray.empty()) return;
  retired->push_front({motion_gray, cam_from_world});
  if (retired->size() > static_cast<size_t>(o.partner_search_pairs)) retired->pop_back();
}

}  // namespace

void MapBuilder::Retire(bool all) {
  Window& w = *window_;
  MapSegment& segment = segments_.back();
  const StereoCalibration& c = rig_.calibration();
  const size_t keep = all ? 0
                          : static_cast<size_t>(std::max(options_.registration.window_pairs,
                                                         options_.bundle_adjustment.window_pairs));
  // Retiring every pair at once (a segment's end), their motion stereo (the heavy part, and
  // independent per pair: every pose is final) runs first, in parallel when allowed, each with
  // the partners it would have in the loop below; it is fused in order there.
  std::vector<std::vector<MotionStereoPoints>> precomputed;
  if (all && parallel_for_ && w.pairs.size() > 1) {
    const MotionStereoOptions& o = options_.motion_stereo;
    std::deque<MotionPartner> retired = w.retired;  // as the loop below will update it
    std::vector<std::vector<MotionPartner>> partners(w.pairs.size());
    for (size_t i = 0; i < w.pairs.size(); ++i) {
      const Window::Pair& p = w.pairs[i];
      if (HasMotionStereo(o, p.motion_gray, p.min_depth_m, p.max_depth_m))
        partners[i] = MotionPartners(i, retired);
      PushRetired(&retired, p.motion_gray, p.cam_from_world, o);
    }
    precomputed.resize(w.pairs.size());
    parallel_for_(static_cast<int>(w.pairs.size()), [&](int i) {
      precomputed[i] = ComputeMotionStereoOf(static_cast<size_t>(i), partners[i]);
    });
  }
  for (size_t retiring = 0; w.pairs.size() > keep; ++retiring) {
    Window::Pair& oldest = w.pairs.front();
    const Eigen::Isometry3d world_from_left = segment.pairs[oldest.slot].world_from_left;
    // Landmarks that no later pair sees are final now.
    for (auto it = w.landmarks.begin(); it != w.landmarks.end();) {
      Window::Landmark& l = it->second;
      if (l.last_slot > oldest.slot) {
        ++it;
        continue;
      }
      // A dense-depth keypoint seen by one pair only adds nothing the dense points do not.
      if (!l.stereo && l.track.size() < 2) {
        it = w.landmarks.erase(it);
        continue;
      }
      MapPoint point;
      point.id = it->first;
      point.point_in_world = l.point_in_world;
      point.color = l.color;
      point.track = l.track;
      double error_sum = 0;
      int error_count = 0;
      for (const auto& [slot, kp] : l.track) {
        const Window::Pair* wp = w.Find(slot);
        if (!wp) continue;
        const Eigen::Vector3d p =
            WorldFromCamFromParams(wp->cam_from_world).inverse() * l.point_in_world;
        error_sum += c.K1(0, 0) * (p.head<2>() / p.z() - wp->left_normalized[kp]).norm();
        ++error_count;
        const int i = wp->point_of_keypoint[kp];
        if (i < 0) continue;
        const cv::Vec3d q_cv = rig_.RightFromLeft(cv::Vec3d(p.x(), p.y(), p.z()));
        const Eigen::Vector3d q(q_cv[0], q_cv[1], q_cv[2]);
        error_sum += c.K2(0, 0) * (q.head<2>() / q.z() - wp->right_normalized[i]).norm();
        ++error_count;
      }
      point.error_px = error_count > 0 ? error_sum / error_count : 0.0;
      segment.surface->Add(point.point_in_world, point.color,
                           options_.landmark_weight * static_cast<double>(l.track.size()));
      segment.points.push_back(std::move(point));
      it = w.landmarks.erase(it);
    }
    FuseMotionStereo(precomputed.empty() ? nullptr : &precomputed[retiring]);
    if (options_.dense_weight > 0) {
      for (size_t i = 0; i < oldest.dense_in_left.size(); ++i) {
        const cv::Vec3f& p = oldest.dense_in_left[i];
        segment.surface->Add(world_from_left * Eigen::Vector3d(p[0], p[1], p[2]),
                             oldest.dense_colors[i], options_.dense_weight);
      }
    }
    // The pair's observations of landmarks that were kept, for the COLMAP model.
    MapPairImages& images = segment.images[oldest.slot];
    for (size_t kp = 0; kp < oldest.landmark_of_keypoint.size(); ++kp) {
      const int64_t id = oldest.landmark_of_keypoint[kp];
      if (id < 0) continue;
      images.left_px.push_back(oldest.left_px[kp]);
      images.left_keypoint.push_back(static_cast<int>(kp));
      images.left_point_ids.push_back(id);
      const int i = oldest.point_of_keypoint[kp];
      if (i < 0) continue;
      images.right_px.push_back(oldest.right_px[i]);
      images.right_keypoint.push_back(static_cast<int>(kp));
      images.right_point_ids.push_back(id);
    }
    segment.pairs[oldest.slot].final = true;
    PushRetired(&w.retired, oldest.motion_gray, oldest.cam_from_world, options_.motion_stereo);
    w.pairs.pop_front();
  }
  segment.surface->UpdateMesh();
}

std::vector<MapBuilder::MotionPartner> MapBuilder::MotionPartners(
    size_t ref_index, const std::deque<MotionPartner>& retired) const {
  const MotionStereoOptions& o = options_.motion_stereo;
  const Window& w = *window_;
  const Window::Pair& ref = w.pairs[ref_index];
  // Partners: the nearest pair ahead whose motion suffices (of partner_search_pairs), and the
  // nearest such pair behind with both_neighbours or when none ahead does (a segment's last
  // pairs). With neither, the next pair (or the last one behind) is tried and reported short.
  const Eigen::Vector3d ref_centre = WorldFromCamFromParams(ref.cam_from_world).translation();
  const auto suffices = [&](const PoseParams& cam_from_world) {
    const double baseline_m =
        (WorldFromCamFromParams(cam_from_world).translation() - ref_centre).norm();
    return MotionBaselineSuffices(baseline_m, ref.min_depth_m, ref.max_depth_m, o);
  };
  std::optional<MotionPartner> ahead, behind, fallback;
  const size_t search = static_cast<size_t>(o.partner_search_pairs);
  for (size_t k = ref_index + 1; k < w.pairs.size() && k - ref_index <= search && !ahead; ++k) {
    const Window::Pair& p = w.pairs[k];
    if (p.motion_gray.empty()) continue;
    if (!fallback) fallback = MotionPartner{p.motion_gray, p.cam_from_world};
    if (suffices(p.cam_from_world)) ahead = MotionPartner{p.motion_gray, p.cam_from_world};
  }
  for (const MotionPartner& r : retired) {
    if (!fallback) fallback = r;
    if (suffices(r.cam_from_world)) {
      behind = r;
      break;
    }
  }
  std::vector<MotionPartner> partners;
  if (ahead) partners.push_back(*ahead);
  if (behind && (o.both_neighbours || !ahead)) partners.push_back(*behind);
  if (partners.empty() && fallback) partners.push_back(*fallback);
  return partners;
}

std::vector<MotionStereoPoints> MapBuilder::ComputeMotionStereoOf(
    size_t ref_index, const std::vector<MotionPartner>& partners) const {
  const Window::Pair& ref = window_->pairs[ref_index];
  const Eigen::Isometry3d world_from_ref = WorldFromCamFromParams(ref.cam_from_world);
  const StereoCalibration& c = rig_.calibration();
  std::vector<MotionStereoPoints> out;
  for (const MotionPartner& partner : partners) {
    const Eigen::Isometry3d other_from_ref =
        WorldFromCamFromParams(partner.cam_from_world).inverse() * world_from_ref;
    cv::Matx33d r;
    cv::Vec3d t;
    for (int i = 0; i < 3; ++i) {
      t[i] = other_from_ref.translation()(i);
      for (int j = 0; j < 3; ++j) r(i, j) = other_from_ref.linear()(i, j);
    }
    out.push_back(ComputeMotionStereo(ref.motion_gray, ref.motion_color, partner.gray, c.K1, c.D1,
                                      rig_.image_size(), r, t, ref.min_depth_m, ref.max_depth_m,
                                      options_.motion_stereo));
  }
  return out;
}

void MapBuilder::FuseMotionStereo(const std::vector<MotionStereoPoints>* precomputed) {
  const MotionStereoOptions& o = options_.motion_stereo;
  Window& w = *window_;
  if (w.pairs.empty()) return;
  const Window::Pair& ref = w.pairs[0];
  if (!HasMotionStereo(o, ref.motion_gray, ref.min_depth_m, ref.max_depth_m)) return;
  std::vector<MotionStereoPoints> computed;
  if (precomputed == nullptr) {
    computed = ComputeMotionStereoOf(0, MotionPartners(0, w.retired));
    precomputed = &computed;
  }
  // A motion-stereo point must agree with the reference's stereo dense points: a wrong match of
  // either is then not fused.
  const cv::Size size = ref.motion_gray.size();
  const double sx = static_cast<double>(size.width) / rig_.image_size().width;
  const double sy = static_cast<double>(size.height) / rig_.image_size().height;
  std::vector<cv::Point2f> stereo_px;
  std::vector<float> stereo_depth_m;
  if (!ref.dense_in_left.empty()) {
    const std::vector<cv::Point2d> px = rig_.ProjectLeft(
        std::vector<cv::Vec3d>(ref.dense_in_left.begin(), ref.dense_in_left.end()));
    for (size_t i = 0; i < px.size(); ++i) {
      // Pixel centres scale as (u + 0.5) s - 0.5.
      stereo_px.emplace_back(static_cast<float>((px[i].x + 0.5) * sx - 0.5),
                             static_cast<float>((px[i].y + 0.5) * sy - 0.5));
      stereo_depth_m.push_back(ref.dense_in_left[i][2]);
    }
  }
  const MotionStereoCheck check(stereo_px, stereo_depth_m, size, o);
  const Eigen::Isometry3d world_from_ref = WorldFromCamFromParams(ref.cam_from_world);
  MapSegment& segment = segments_.back();
  for (const MotionStereoPoints& m : *precomputed) {
    if (m.status != MotionStereoStatus::kOk) {
      ++motion_skipped_;
      continue;
    }
    for (size_t i = 0; i < m.points_in_ref.size(); ++i) {
      const cv::Vec3f& p = m.points_in_ref[i];
      const MotionPointStatus status = check.Check(m.ref_px[i], p[2]);
      if (status == MotionPointStatus::kStereoDisagrees ||
          status == MotionPointStatus::kSupportDisagrees)
        ++motion_disagreeing_;
      if (status != MotionPointStatus::kFused) continue;
      segment.surface->Add(world_from_ref * Eigen::Vector3d(p[0], p[1], p[2]), m.colors[i],
                           o.weight);
      ++motion_points_;
    }
  }
}

void MapBuilder::Finish() {
  if (!segments_.empty()) Retire(true);
}

std::vector<SegmentJoin> MapBuilder::JoinSegments(const PairObservationLoader& load,
                                                  std::vector<int>* new_index) {
  return reefmesh::JoinSegments(&segments_, load, rig_.calibration(), options_.join, new_index);
}

size_t MapBuilder::map_bytes() const {
  size_t bytes = 0;
  for (const MapSegment& s : segments_) {
    if (s.surface) bytes += s.surface->Stats().bytes;
    for (const MapPoint& p : s.points)
      bytes += sizeof(MapPoint) + p.track.size() * sizeof(std::pair<int, int>);
    for (const MapPairImages& im : s.images)
      bytes +=
          sizeof(MapPairImages) + (im.left_px.size() + im.right_px.size()) *
                                      (sizeof(Eigen::Vector2f) + sizeof(int) + sizeof(int64_t));
    bytes += s.pairs.size() * sizeof(MapPair);
  }
  return bytes;
}

size_t MapBuilder::window_bytes() const {
  size_t bytes = 0;
  for (const Window::Pair& p : window_->pairs)
    bytes += p.left_normalized.size() *
                 (2 * sizeof(double) + sizeof(Eigen::Vector2f) + sizeof(int) + sizeof(int64_t)) +
             p.right_normalized.size() * (2 * sizeof(double) + sizeof(Eigen::Vector2f)) +
             p.dense_in_left.size() * (sizeof(cv::Vec3f) + sizeof(cv::Vec3b)) +
             p.motion_gray.total() * p.motion_gray.elemSize() +
             p.motion_color.total() * p.motion_color.elemSize();
  for (const MotionPartner& r : window_->retired) bytes += r.gray.total() * r.gray.elemSize();
  for (const auto& [id, l] : window_->landmarks)
    bytes += sizeof(l) + l.descriptor.total() * l.descriptor.elemSize() +
             l.track.size() * sizeof(std::pair<int, int>);
  return bytes;
}

}  // namespace reefmesh
