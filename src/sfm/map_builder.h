#pragma once
// One growing, metric map of a dive from its stereo pairs, in selection order.
//
// Each new pair is registered to the map: its left-image descriptors are matched to the
// landmarks seen in the last pairs, and PnP + RANSAC on those 2D-3D matches (refined by
// Levenberg-Marquardt) gives its pose; the stereo baseline fixes the scale, so the track is
// metric. Matched points join the landmarks' tracks, the others become new landmarks. A windowed
// bundle adjustment (Ceres, robust loss, the rig fixed) then refines the last pairs' poses and
// their landmarks. A pair leaving the window has its final pose: its dense points, the motion-
// stereo points of its left image against the next pair's (which also cover the strip the right
// camera never sees) and the landmarks nobody in the window sees any more are fused into the
// segment's height map and dropped, so memory grows with the area mapped only.
//
// When a pair cannot be registered (no overlap, blur), the current segment is closed and the
// pair starts a new segment in its own frame. World frame of segment k: the left camera of its
// first pair (OpenCV axes, metres). No threads, no I/O: the flow graph's map stage calls AddPair.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <deque>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "geometry/motion_stereo.h"
#include "geometry/stereo_rig.h"
#include "mesh/height_map.h"
#include "sfm/pair_observation.h"
#include "sfm/segment_join.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

struct RegistrationOptions {
  // Register against the landmarks seen in the last this many registered pairs (turbid pairs lie
  // 4-10 frames apart, so a new pair still overlaps the 5th before it: longer tracks).
  int window_pairs = 5;
  // Lowe ratio of descriptor matches between the new pair's points and the landmarks.
  double ratio = 0.8;
  // A pair with fewer valid points is not added to the map.
  int min_points = 10;
  // Fewer PnP inliers than this: the pair cannot be registered.
  int min_inliers = 20;
  // Up to this many consecutive pairs that cannot be registered are skipped (left out of the
  // map) while the next pair tries the same map; one more and tracking is lost: that pair starts
  // a new segment. A blurred instant or a burst of snow then costs a pair, not a segment.
  int max_skipped_pairs = 2;
  // RANSAC inlier threshold, original left pixels.
  double ransac_threshold_px = 2.0;
  // RANSAC iteration limit (seeded, so runs repeat exactly).
  int ransac_iterations = 1000;
  // RANSAC confidence in (0, 1).
  double ransac_confidence = 0.999;
  // An inlier joins the landmark's track only if the pair's own 3D point (stereo or dense) lies
  // within this fraction of its depth from the landmark (guards tracks against repeated texture).
  double max_track_disagreement = 0.03;
  // Keypoints with a dense depth (no stereo match) that become landmarks, per pair, strongest
  // first: they give registration many more 2D-3D matches than the stereo points alone.
  int max_dense_landmarks = 1500;
  // Guided matching: the strongest this many keypoints are matched to the newest pair's landmarks
  // first, and the pose they give predicts where each landmark appears; every keypoint is then
  // compared only with the landmarks projected near it. 0, or no seed pose: every keypoint against
  // every landmark (keypoints x landmarks descriptor distances, the slowest stage of a run).
  int guided_seed_keypoints = 1500;
  // Radius around a landmark's predicted position searched for its keypoint, pixels (> 0).
  double guided_radius_px = 4.0;
  // A guided match's descriptor distance must be at most this quantile of the seed inliers'
  // distances, in [0, 1] (the ratio test cannot judge a keypoint with a single candidate).
  double guided_distance_quantile = 1.0;
  // When no pose is found, the matching is tried once more guided by the pose predicted at
  // constant velocity from the two newest pairs, comparing each keypoint with the landmarks
  // projected within this radius, pixels: in turbid water the strongest keypoints are mostly marine
  // snow, so neither the seed nor all-against-all matching finds the floor. 0 turns it off.
  double fallback_radius_px = 40;
  // When that finds no pose either (after a gap of a second: the prediction misses by tens of
  // pixels, and a 40 px radius lets marine snow and repeated texture win the ratio test), and the
  // window holds two pairs for a velocity, the prediction is shifted over a grid of steps of this
  // radius, pixels, and the shift with the most matches within it is kept. 0 turns this rescue off.
  double rescue_radius_px = 8;
  // The rescue's shifts go up to this many pixels either way in x and y.
  double rescue_search_px = 40;
  // A pose of the fallback or the rescue is refused when fewer than min_depth_points of its
  // inliers have a depth of their own, or fewer than this fraction of those put their landmark
  // within max_track_disagreement of it: the matches then fit a wrong pose (snow, repeated
  // texture), which would bend the map. 0 turns the check off.
  double min_depth_agreement = 0.8;
  // See min_depth_agreement.
  int min_depth_points = 10;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("window_pairs", window_pairs);
    v("ratio", ratio);
    v("min_points", min_points);
    v("min_inliers", min_inliers);
    v("max_skipped_pairs", max_skipped_pairs);
    v("ransac_threshold_px", ransac_threshold_px);
    v("ransac_iterations", ransac_iterations);
    v("ransac_confidence", ransac_confidence);
    v("max_track_disagreement", max_track_disagreement);
    v("max_dense_landmarks", max_dense_landmarks);
    v("guided_seed_keypoints", guided_seed_keypoints);
    v("guided_radius_px", guided_radius_px);
    v("guided_distance_quantile", guided_distance_quantile);
    v("fallback_radius_px", fallback_radius_px);
    v("rescue_radius_px", rescue_radius_px);
    v("rescue_search_px", rescue_search_px);
    v("min_depth_agreement", min_depth_agreement);
    v("min_depth_points", min_depth_points);
  }
};

// Landmarks from two consecutive left images, for keypoints without a stereo or dense depth: the
// strip of the left image the right camera never sees, and where semi-global matching fails. The
// motion between pairs is the baseline, so this strip gets points too.
struct TwoViewOptions {
  // Triangulate depthless keypoints matched between the newest two pairs' left images.
  bool enabled = true;
  // Lowe ratio of their descriptor matches.
  double ratio = 0.8;
  // Match each keypoint only against keypoints of the other image within this distance of its
  // epipolar line under the two registered poses, pixels (ratio test among those); 0 matches
  // against all depthless keypoints.
  double max_epipolar_px = 0.0;
  // Smallest angle between the two lines of sight, degrees (depth is ill-posed below it).
  double min_parallax_deg = 2.0;
  // Largest reprojection error in either image, pixels.
  double max_error_px = 1.5;
  // A depthless keypoint that is a PnP inlier of a landmark joins its track (adds a view).
  bool join_depthless_inliers = true;
  // Landmarks seen only by left cameras (no stereo point) take part in registration and bundle
  // adjustment; false keeps them for the surface only, so their weaker depth cannot pull poses.
  bool constrain_poses = true;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("ratio", ratio);
    v("max_epipolar_px", max_epipolar_px);
    v("min_parallax_deg", min_parallax_deg);
    v("max_error_px", max_error_px);
    v("join_depthless_inliers", join_depthless_inliers);
    v("constrain_poses", constrain_poses);
  }
};

struct BundleAdjustmentOptions {
  // Refine the last pairs' poses and landmarks after each registration.
  bool enabled = true;
  // Poses refined: the last this many registered pairs, of which the oldest stays fixed.
  int window_pairs = 8;
  // Levenberg-Marquardt iteration limit per adjustment.
  int max_iterations = 15;
  // Huber loss scale, pixels: observations beyond it count linearly, not quadratically.
  double huber_px = 1.0;
  // A landmark the adjustment moves behind a camera that sees it or farther than this from it is
  // dropped: a point whose rays are nearly parallel can run off along them (> 0).
  double max_landmark_depth_m = 30.0;
  // An observation whose keypoint has a dense (SGBM) depth but no stereo match is adjusted in
  // both cameras, its right position the dense point's projection, as a stereo point is; off:
  // in the left camera only, with no depth constraint.
  bool dense_depth_residuals = true;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("window_pairs", window_pairs);
    v("max_iterations", max_iterations);
    v("huber_px", huber_px);
    v("max_landmark_depth_m", max_landmark_depth_m);
    v("dense_depth_residuals", dense_depth_residuals);
  }
};

struct MapOptions {
  // Registration of each pair to the map.
  RegistrationOptions registration;
  // Landmarks triangulated from two consecutive left images.
  TwoViewOptions two_view;
  // Windowed bundle adjustment.
  BundleAdjustmentOptions bundle_adjustment;
  // Fusion of points into the height map and its mesh.
  FusionOptions fusion;
  // Dense points from each pair's left image and the next pair's, where stereo has none.
  MotionStereoOptions motion_stereo;
  // Joining the segments of a run after tracking was lost, at its end.
  SegmentJoinOptions join;
  // Fusion weight of a landmark per pair that saw it.
  double landmark_weight = 1.0;
  // Fusion weight of one dense (semi-global matching) point: a cell needs several agreeing dense
  // samples (or a landmark) to become a vertex, which filters stray SGBM matches.
  double dense_weight = 0.25;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("registration", registration);
    v("two_view", two_view);
    v("bundle_adjustment", bundle_adjustment);
    v("fusion", fusion);
    v("motion_stereo", motion_stereo);
    v("join", join);
    v("landmark_weight", landmark_weight);
    v("dense_weight", dense_weight);
  }
};

enum class RegistrationStatus {
  kOrigin,      // first pair of a segment: its left camera is the segment's world frame
  kRegistered,  // registered to the current segment
  kLost,        // could not be registered: it starts a new segment (as its origin)
  kNoPoints,    // too few valid points: not in the map
  kSkipped,     // could not be registered: not in the map, the next pair tries the same segment
};
constexpr std::array<EnumName<RegistrationStatus>, 5> kRegistrationStatusNames{{
    {RegistrationStatus::kOrigin, "origin"},
    {RegistrationStatus::kRegistered, "registered"},
    {RegistrationStatus::kLost, "lost"},
    {RegistrationStatus::kNoPoints, "no_points"},
    {RegistrationStatus::kSkipped, "skipped"},
}};
constexpr std::span<const EnumName<RegistrationStatus>> EnumNames(RegistrationStatus) {
  return kRegistrationStatusNames;
}

struct PairRegistration {
  RegistrationStatus status = RegistrationStatus::kNoPoints;
  int segment = -1;            // segment the pair is in, -1 when not in the map
  int landmark_matches = 0;    // descriptor matches to landmarks
  bool guided = false;         // they came from guided matching (else every pair of descriptors)
  int inliers = 0;             // PnP inliers
  bool rescued = false;        // registered by the rescue search (rescue_radius_px)
  double depth_agreement = 1;  // fallback, rescue: of the inliers with a depth, those agreeing
  int track_joins = 0;         // points that joined an existing landmark
  int two_view_landmarks = 0;  // landmarks triangulated from this and the previous left image
  double register_ms = 0, bundle_ms = 0, fusion_ms = 0;
};

// A registered pair of a segment.
struct MapPair {
  int64_t pair_index = 0;
  int64_t left_frame = 0;
  double left_time_s = 0;
  Eigen::Isometry3d world_from_left = Eigen::Isometry3d::Identity();
  bool final = false;  // left the bundle adjustment window: the pose no longer changes
};

// A finished landmark: refined position and its observations (for the COLMAP model).
struct MapPoint {
  int64_t id = 0;
  Eigen::Vector3d point_in_world = Eigen::Vector3d::Zero();
  cv::Vec3b color;
  double error_px = 0;  // mean reprojection error over its observations
  // (pair slot in the segment, left keypoint index in that pair); a keypoint that is one of the
  // pair's stereo points is seen in the right image too.
  std::vector<std::pair<int, int>> track;
};

// A pair's 2D observations of landmarks, kept for the COLMAP model once its pose is final.
struct MapPairImages {
  std::vector<Eigen::Vector2f> left_px;   // original pixels
  std::vector<int> left_keypoint;         // keypoint index of each left observation
  std::vector<int64_t> left_point_ids;    // its landmark
  std::vector<Eigen::Vector2f> right_px;  // the stereo points' right pixels
  std::vector<int> right_keypoint;        // keypoint index (left) of each right observation
  std::vector<int64_t> right_point_ids;
};

struct MapSegment {
  std::vector<MapPair> pairs;          // registration order; slot = index here
  std::vector<MapPairImages> images;   // per slot, filled when the pair's pose is final
  std::vector<MapPoint> points;        // finished landmarks
  std::unique_ptr<HeightMap> surface;  // null until the segment has its first pair
};

class MapBuilder {
 public:
  // Throws InputError for options failing Check().
  MapBuilder(const StereoRig& rig, const MapOptions& options);
  ~MapBuilder();

  // Adds the next pair (pairs must come in selection order).
  PairRegistration AddPair(const PairObservation& pair);
  // Finalises every pose and fuses what is left in the windows.
  void Finish();
  // After Finish: joins each segment to the one before it where their ends register
  // (options.join, sfm/segment_join.h); `load` gives a pair's map input by pair index. Returns
  // one entry per break; new_index[k] is the segment that now holds old segment k.
  std::vector<SegmentJoin> JoinSegments(const PairObservationLoader& load,
                                        std::vector<int>* new_index);

  int num_segments() const { return static_cast<int>(segments_.size()); }
  const MapSegment& segment(int k) const { return segments_.at(k); }
  // Bytes held by the map (height maps and finished landmarks) and by the window state.
  size_t map_bytes() const;
  size_t window_bytes() const;
  // How work that is independent per item may run: body(i) for every i in [0, n), in any order
  // and on any thread, returning when all are done. Unset (the default), it runs in order on the
  // caller's thread; src/ has no threads, the pipeline passes its arena's parallel_for. Used for
  // the motion stereo of the pairs a segment's end retires at once, fused in order afterwards,
  // so the map is the same either way.
  using ParallelFor = std::function<void(int n, const std::function<void(int)>& body)>;
  void set_parallel_for(ParallelFor parallel_for) { parallel_for_ = std::move(parallel_for); }

  // Motion-stereo points fused so far, and pairs of views skipped (short motion, deep relief).
  int64_t motion_points() const { return motion_points_; }
  // Motion-stereo points not fused because they disagree with the stereo depth at their pixel.
  int64_t motion_disagreeing() const { return motion_disagreeing_; }
  int motion_skipped() const { return motion_skipped_; }

 private:
  struct Window;
  void StartSegment(const PairObservation& pair);
  // Left camera pose expected for a pair at `left_frame`, from the window's two newest pairs.
  Eigen::Isometry3d PredictWorldFromLeft(int64_t left_frame) const;
  bool Register(const PairObservation& pair, Eigen::Isometry3d* world_from_left,
                std::vector<int64_t>* landmark_of_keypoint, PairRegistration* result);
  void AddToWindow(const PairObservation& pair, const Eigen::Isometry3d& world_from_left,
                   const std::vector<int64_t>& landmark_of_keypoint, PairRegistration* result);
  void AddTwoViewLandmarks(const PairObservation& pair, PairRegistration* result);
  void Adjust();
  void Retire(bool all);
  // A partner view of a motion-stereo match: its left image and pose.
  struct MotionPartner {
    cv::Mat gray;
    std::array<double, 6> cam_from_world{};
  };
  // The partners of the window's pair `ref` (index in the window) when it retires, with `retired`
  // the pairs retired before it, newest first.
  std::vector<MotionPartner> MotionPartners(size_t ref,
                                            const std::deque<MotionPartner>& retired) const;
  // Motion stereo of the window's pair `ref` against each partner (no state changes).
  std::vector<MotionStereoPoints> ComputeMotionStereoOf(
      size_t ref, const std::vector<MotionPartner>& partners) const;
  // Fuses the motion-stereo points of the window's oldest pair: `precomputed` when given (from
  // ComputeMotionStereoOf for that pair), computed here otherwise.
  void FuseMotionStereo(const std::vector<MotionStereoPoints>* precomputed = nullptr);

  StereoRig rig_;
  MapOptions options_;
  std::vector<MapSegment> segments_;
  std::unique_ptr<Window> window_;  // landmarks and pairs of the current segment still in play
  int64_t motion_points_ = 0;
  int64_t motion_disagreeing_ = 0;
  int motion_skipped_ = 0;
  int consecutive_skips_ = 0;  // pairs skipped since the last registered one
  ParallelFor parallel_for_;
};

}  // namespace reefmesh
