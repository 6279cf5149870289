#include "sfm/map_builder.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <functional>
#include <iostream>
#include <limits>
#include <map>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>
#include <thread>

#include "geometry/motion_stereo.h"
#include "geometry/triangulation.h"
#include "io/calibration.h"
#include "util/status.h"

namespace reefmesh {
namespace {

// The bundled sample dive's rig: 960x540, f = 753 px, 15 cm baseline, real lens distortion.
StereoCalibration SampleCalibration() {
  return ReadStereoCalibration(std::string(REEFMESH_TEST_DATA_DIR) +
                               "/../../videos/sample/calib.yaml");
}

// A gently wavy floor about 2 m below (along +z of) the first camera: heights vary by +-6 cm.
double FloorZ(double x, double y) {
  return 2.0 + 0.04 * std::sin(2 * M_PI * x / 0.8) * std::cos(2 * M_PI * y / 1.1) +
         0.02 * std::sin(2 * M_PI * (x + y) / 0.37);
}

// Ground truth in the style of COLMAP's synthetic scenes: points with unique descriptors and
// camera poses along a straight transect (0.3 m steps in x, a little sway and rotation).
struct Scene {
  std::vector<Eigen::Vector3d> points;
  cv::Mat descriptors;  // CV_32F, one 128-vector per point, like SIFT
  std::vector<Eigen::Isometry3d> world_from_left;
};

double along_y_or(bool along_image_y, double if_along_y, double if_along_x) {
  return along_image_y ? if_along_y : if_along_x;
}

// `along_image_y`: the transect runs along the cameras' y axis (image up/down, as in the sample
// dive) instead of x, so the strip only the left camera sees stays beside the track.
Scene MakeScene(int num_pairs, bool along_image_y = false) {
  Scene s;
  std::mt19937 rng(1);
  const double along_max = 0.3 * (num_pairs - 1) + 1.6;
  std::uniform_real_distribution<double> ux(-1.6, along_y_or(along_image_y, 1.6, along_max)),
      uy(-1.0, along_y_or(along_image_y, along_max, 1.0));
  for (int i = 0; i < 5000; ++i) {
    const double x = ux(rng), y = uy(rng);
    s.points.emplace_back(x, y, FloorZ(x, y));
  }
  s.descriptors.create(static_cast<int>(s.points.size()), 128, CV_32F);
  cv::RNG(2).fill(s.descriptors, cv::RNG::UNIFORM, 0.0, 1.0);
  for (int k = 0; k < num_pairs; ++k) {
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    pose.linear() = (Eigen::AngleAxisd(0.02 * std::sin(1.3 * k + 0.2), Eigen::Vector3d::UnitZ()) *
                     Eigen::AngleAxisd(0.015 * std::cos(0.7 * k), Eigen::Vector3d::UnitX()) *
                     Eigen::AngleAxisd(0.01 * std::sin(0.9 * k + 1.0), Eigen::Vector3d::UnitY()))
                        .toRotationMatrix();
    pose.translation() =
        Eigen::Vector3d(0.3 * k, 0.02 * std::sin(0.8 * k), 0.01 * std::cos(1.1 * k));
    if (along_image_y) std::swap(pose.translation().x(), pose.translation().y());
    s.world_from_left.push_back(pose);
  }
  return s;
}

struct Observation {
  PairObservation pair;
  std::vector<int> scene_point_of_keypoint;  // ground truth of each keypoint
};

// What the per-pair stage would produce for pose k: every floor point seen by the left camera is a
// keypoint (pixel noise `noise_px`, descriptor noise), those seen by both cameras are
// triangulated from noisy pixels. `fresh_descriptors`: unrelated random descriptors instead.
Observation Observe(const StereoRig& rig, const Scene& scene, int k, double noise_px,
                    bool fresh_descriptors = false) {
  std::mt19937 rng(100 + k);
  std::normal_distribution<double> pixel_noise(0.0, 1.0);
  std::uniform_real_distribution<float> response(0.01f, 0.1f);
  const StereoCalibration& c = rig.calibration();
  const Eigen::Isometry3d left_from_world = scene.world_from_left[k].inverse();
  std::vector<cv::Vec3d> in_left;
  std::vector<int> ids;
  for (size_t i = 0; i < scene.points.size(); ++i) {
    const Eigen::Vector3d p = left_from_world * scene.points[i];
    // Well inside the range where the lens model is monotonic (no folded projections).
    if (p.z() < 0.5 || std::abs(p.x() / p.z()) > 0.9 || std::abs(p.y() / p.z()) > 0.6) continue;
    in_left.emplace_back(p.x(), p.y(), p.z());
    ids.push_back(static_cast<int>(i));
  }
  const std::vector<cv::Point2d> left = rig.ProjectLeft(in_left), right = rig.ProjectRight(in_left);
  auto inside = [&](const cv::Point2d& q) {
    return q.x >= 2 && q.y >= 2 && q.x <= c.image_width - 3 && q.y <= c.image_height - 3;
  };
  cv::Mat descriptor_noise(1, 128, CV_32F);
  cv::RNG desc_rng(200 + k);
  Observation o;
  PairObservation& pair = o.pair;
  pair.pair_index = k;
  pair.left_frame = 30 * k;
  pair.left_time_s = k;
  std::vector<cv::Point2d> stereo_left, stereo_right;
  std::vector<int> stereo_keypoint;
  std::vector<cv::Mat> rows;
  for (size_t j = 0; j < in_left.size(); ++j) {
    if (!inside(left[j])) continue;
    const int kp = static_cast<int>(pair.keypoints_px.size());
    const cv::Point2f l(static_cast<float>(left[j].x + noise_px * pixel_noise(rng)),
                        static_cast<float>(left[j].y + noise_px * pixel_noise(rng)));
    pair.keypoints_px.push_back(l);
    pair.keypoint_response.push_back(response(rng));
    pair.keypoint_colors.emplace_back(ids[j] % 256, (ids[j] / 256) % 256, 128);
    desc_rng.fill(descriptor_noise, cv::RNG::NORMAL, 0.0, 0.01);
    if (fresh_descriptors) {
      cv::Mat fresh(1, 128, CV_32F);
      desc_rng.fill(fresh, cv::RNG::UNIFORM, 0.0, 1.0);
      rows.push_back(fresh);
    } else {
      rows.push_back(scene.descriptors.row(ids[j]) + descriptor_noise);
    }
    o.scene_point_of_keypoint.push_back(ids[j]);
    if (inside(right[j])) {
      stereo_left.emplace_back(l.x, l.y);
      stereo_right.emplace_back(right[j].x + noise_px * pixel_noise(rng),
                                right[j].y + noise_px * pixel_noise(rng));
      stereo_keypoint.push_back(kp);
    }
  }
  cv::vconcat(rows, pair.keypoint_descriptors);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  pair.keypoint_in_left.assign(pair.keypoints_px.size(), cv::Vec3f(nan, nan, nan));
  const TriangulationResult t = Triangulate(rig, stereo_left, stereo_right, TriangulationOptions{});
  for (size_t i = 0; i < t.points.size(); ++i) {
    if (t.points[i].status != PointStatus::kValid) continue;
    const int kp = stereo_keypoint[i];
    pair.left_px.push_back(stereo_left[i]);
    pair.right_px.push_back(stereo_right[i]);
    pair.point_in_left.push_back(t.points[i].point_in_left);
    pair.colors.push_back(pair.keypoint_colors[kp]);
    pair.point_keypoint.push_back(kp);
    pair.keypoint_in_left[kp] = cv::Vec3f(t.points[i].point_in_left);
  }
  return o;
}

std::vector<Observation> ObserveAll(const StereoRig& rig, const Scene& scene, double noise_px) {
  std::vector<Observation> out;
  for (int k = 0; k < static_cast<int>(scene.world_from_left.size()); ++k)
    out.push_back(Observe(rig, scene, k, noise_px));
  return out;
}

struct MapRun {
  std::unique_ptr<MapBuilder> builder;
  std::vector<PairRegistration> results;
};

MapRun Feed(const StereoRig& rig, const std::vector<Observation>& observations,
            const MapOptions& options = {}) {
  MapRun run;
  run.builder = std::make_unique<MapBuilder>(rig, options);
  for (const Observation& o : observations) run.results.push_back(run.builder->AddPair(o.pair));
  run.builder->Finish();
  return run;
}

struct PoseErrors {
  double worst_position_m = 0, worst_angle_deg = 0;
};

// Estimated world_from_left of each pair of segment 0 against the truth relative to pair 0.
PoseErrors PoseErrorsOf(const MapSegment& segment, const Scene& scene) {
  PoseErrors e;
  for (const MapPair& p : segment.pairs) {
    const Eigen::Isometry3d truth =
        scene.world_from_left[0].inverse() * scene.world_from_left[p.pair_index];
    e.worst_position_m = std::max(e.worst_position_m,
                                  (p.world_from_left.translation() - truth.translation()).norm());
    const double angle =
        Eigen::AngleAxisd(p.world_from_left.linear().transpose() * truth.linear()).angle();
    e.worst_angle_deg = std::max(e.worst_angle_deg, angle * 180 / M_PI);
  }
  return e;
}

struct PointErrors {
  double landmark_mean_m = 0;  // finished landmarks against their true points
  double vertex_mean_m = 0;    // mesh vertices against the true floor (vertical distance)
  int impure_tracks = 0;       // landmarks whose observations are of different true points
  size_t landmarks = 0, vertices = 0;
};

PointErrors PointErrorsOf(const MapSegment& segment, const Scene& scene,
                          const std::vector<Observation>& observations) {
  PointErrors e;
  const Eigen::Isometry3d true_from_map = scene.world_from_left[0];
  for (const MapPoint& p : segment.points) {
    std::set<int> truth;
    for (const auto& [slot, kp] : p.track) {
      const int64_t pair = segment.pairs[slot].pair_index;
      truth.insert(observations[pair].scene_point_of_keypoint[kp]);
    }
    if (truth.size() != 1) ++e.impure_tracks;
    const double err = (true_from_map * p.point_in_world - scene.points[*truth.begin()]).norm();
    e.landmark_mean_m += err;
  }
  e.landmarks = segment.points.size();
  if (e.landmarks > 0) e.landmark_mean_m /= static_cast<double>(e.landmarks);
  const FusedMesh mesh = segment.surface->Mesh();
  for (const Eigen::Vector3d& v : mesh.vertices) {
    const Eigen::Vector3d t = true_from_map * v;
    e.vertex_mean_m += std::abs(t.z() - FloorZ(t.x(), t.y()));
  }
  e.vertices = mesh.vertices.size();
  if (e.vertices > 0) e.vertex_mean_m /= static_cast<double>(e.vertices);
  return e;
}

class MapBuilderTest : public ::testing::Test {
 protected:
  MapBuilderTest() : rig_(SampleCalibration()), scene_(MakeScene(8)) {}
  StereoRig rig_;
  Scene scene_;
};

TEST_F(MapBuilderTest, NoiseFreeTransectRegistersEveryPairWithTheTruePoses) {
  const std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.0);
  for (const Observation& o : obs) ASSERT_GT(o.pair.size(), 800u);
  const MapRun run = Feed(rig_, obs);
  ASSERT_EQ(run.builder->num_segments(), 1);
  EXPECT_EQ(run.results[0].status, RegistrationStatus::kOrigin);
  for (size_t k = 0; k < run.results.size(); ++k) {
    EXPECT_EQ(run.results[k].segment, 0);
    if (k > 0) {
      EXPECT_EQ(run.results[k].status, RegistrationStatus::kRegistered) << "pair " << k;
      EXPECT_GT(run.results[k].inliers, 500) << "pair " << k;
      EXPECT_GT(run.results[k].track_joins, 500) << "pair " << k;
    }
  }
  const MapSegment& segment = run.builder->segment(0);
  ASSERT_EQ(segment.pairs.size(), obs.size());
  for (size_t k = 0; k < segment.pairs.size(); ++k) {
    EXPECT_EQ(segment.pairs[k].pair_index, static_cast<int64_t>(k));
    EXPECT_TRUE(segment.pairs[k].final);
  }
  EXPECT_TRUE(segment.pairs[0].world_from_left.isApprox(Eigen::Isometry3d::Identity()));
  const PoseErrors pose = PoseErrorsOf(segment, scene_);
  const PointErrors points = PointErrorsOf(segment, scene_, obs);
  std::cout << "noise-free: worst pose error " << pose.worst_position_m * 1000 << " mm, "
            << pose.worst_angle_deg << " deg; landmarks " << points.landmarks << " mean error "
            << points.landmark_mean_m * 1000 << " mm; vertices " << points.vertices
            << " mean floor distance " << points.vertex_mean_m * 1000 << " mm\n";
  EXPECT_LT(pose.worst_position_m, 0.001);
  EXPECT_LT(pose.worst_angle_deg, 0.01);
  EXPECT_EQ(points.impure_tracks, 0);
  EXPECT_LT(points.landmark_mean_m, 0.001);
  EXPECT_GT(points.landmarks, 3000u);
}

// Guided matching (seed pose from the strongest keypoints, then each keypoint against the
// landmarks projected near it) registers like the exhaustive search; a seed too small for a pose
// falls back to the exhaustive search.
TEST_F(MapBuilderTest, GuidedRegistrationAgreesWithTheExhaustiveSearch) {
  const std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.5);
  MapOptions exhaustive_options;
  exhaustive_options.registration.guided_seed_keypoints = 0;
  MapOptions guided_options;
  guided_options.registration.guided_seed_keypoints = 300;
  MapOptions tiny_seed_options;
  tiny_seed_options.registration.guided_seed_keypoints = 10;  // below min_inliers (20)
  const MapRun exhaustive = Feed(rig_, obs, exhaustive_options);
  const MapRun guided = Feed(rig_, obs, guided_options);
  const MapRun fallback = Feed(rig_, obs, tiny_seed_options);
  for (const MapRun* run : {&exhaustive, &guided, &fallback}) {
    ASSERT_EQ(run->builder->num_segments(), 1);
    ASSERT_EQ(run->builder->segment(0).pairs.size(), obs.size());
  }
  for (size_t k = 1; k < obs.size(); ++k) {
    ASSERT_GT(obs[k].pair.keypoints_px.size(), 300u);
    EXPECT_FALSE(exhaustive.results[k].guided);
    EXPECT_TRUE(guided.results[k].guided) << "pair " << k;
    EXPECT_FALSE(fallback.results[k].guided) << "pair " << k;
    EXPECT_EQ(fallback.results[k].inliers, exhaustive.results[k].inliers) << "pair " << k;
    EXPECT_GE(guided.results[k].inliers, 0.8 * exhaustive.results[k].inliers) << "pair " << k;
  }
  const PoseErrors e_exhaustive = PoseErrorsOf(exhaustive.builder->segment(0), scene_);
  const PoseErrors e_guided = PoseErrorsOf(guided.builder->segment(0), scene_);
  std::cout << "worst pose error: exhaustive " << e_exhaustive.worst_position_m * 1000
            << " mm, guided " << e_guided.worst_position_m * 1000 << " mm\n";
  EXPECT_LT(e_guided.worst_position_m, 1.5 * e_exhaustive.worst_position_m + 0.0005);
  EXPECT_EQ(PointErrorsOf(guided.builder->segment(0), scene_, obs).impure_tracks, 0);
}

// Without bundle adjustment a landmark keeps the position of its first pair's triangulation;
// with it, the landmarks seen by several pairs are refined over all their observations.
TEST_F(MapBuilderTest, BundleAdjustmentLowersThePointError) {
  // Points whose first triangulation is poor fail the registration gates and then stay
  // single-pair landmarks that no adjustment refines, so the gain shrinks as the noise grows:
  // 5% is required at 0.5 px, 40% at 0.25 px.
  for (const auto& [noise_px, max_ratio] : {std::pair{0.5, 0.95}, std::pair{0.25, 0.6}}) {
    SCOPED_TRACE(noise_px);
    const std::vector<Observation> obs = ObserveAll(rig_, scene_, noise_px);
    MapOptions off;
    off.bundle_adjustment.enabled = false;
    const MapRun with_ba = Feed(rig_, obs), without_ba = Feed(rig_, obs, off);
    for (const MapRun* run : {&with_ba, &without_ba}) {
      ASSERT_EQ(run->builder->num_segments(), 1);
      ASSERT_EQ(run->builder->segment(0).pairs.size(), obs.size());
    }
    const PointErrors on = PointErrorsOf(with_ba.builder->segment(0), scene_, obs);
    const PointErrors no = PointErrorsOf(without_ba.builder->segment(0), scene_, obs);
    const PoseErrors pose_on = PoseErrorsOf(with_ba.builder->segment(0), scene_);
    const PoseErrors pose_off = PoseErrorsOf(without_ba.builder->segment(0), scene_);
    std::cout << noise_px << " px noise, BA on / off: landmark mean error "
              << on.landmark_mean_m * 1000 << " / " << no.landmark_mean_m * 1000 << " mm ("
              << on.landmarks << " / " << no.landmarks << " landmarks), vertex mean floor distance "
              << on.vertex_mean_m * 1000 << " / " << no.vertex_mean_m * 1000
              << " mm, worst pose error " << pose_on.worst_position_m * 1000 << " / "
              << pose_off.worst_position_m * 1000 << " mm, " << pose_on.worst_angle_deg << " / "
              << pose_off.worst_angle_deg << " deg\n";
    EXPECT_EQ(on.impure_tracks, 0);
    EXPECT_LT(on.landmark_mean_m, max_ratio * no.landmark_mean_m);
    EXPECT_LT(on.vertex_mean_m, max_ratio * no.vertex_mean_m);
    EXPECT_LT(pose_on.worst_position_m, 0.5 * pose_off.worst_position_m);
    EXPECT_LT(pose_on.worst_position_m, 0.005);
    EXPECT_LT(pose_on.worst_angle_deg, 0.1);
  }
}

// Turbid water in miniature: only every 40th stereo point keeps its stereo match, the others a
// dense depth (here the same noisy triangulation, as SGBM would give). Adjusted in the left camera
// only, those observations leave the poses to the few stereo points; adjusted in both cameras
// (`dense_depth_residuals`) they constrain the poses as stereo points do.
TEST_F(MapBuilderTest, DenseDepthResidualsConstrainThePosesWhereStereoPointsAreFew) {
  std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.5);
  for (Observation& o : obs) {
    PairObservation& p = o.pair;
    PairObservation few = p;
    few.left_px.clear();
    few.right_px.clear();
    few.point_in_left.clear();
    few.colors.clear();
    few.point_keypoint.clear();
    for (size_t i = 0; i < p.size(); i += 40) {
      few.left_px.push_back(p.left_px[i]);
      few.right_px.push_back(p.right_px[i]);
      few.point_in_left.push_back(p.point_in_left[i]);
      few.colors.push_back(p.colors[i]);
      few.point_keypoint.push_back(p.point_keypoint[i]);
    }
    // keypoint_in_left keeps every triangulated depth: the others are now dense depths.
    p = std::move(few);
  }
  MapOptions off, on;
  off.bundle_adjustment.dense_depth_residuals = false;
  on.bundle_adjustment.dense_depth_residuals = true;
  // Registration against the last 3 pairs only: the default 5 pairs' longer tracks do part of
  // the dense residuals' work (worst position 1.9 against 2.5 mm there).
  off.registration.window_pairs = on.registration.window_pairs = 3;
  const MapRun with = Feed(rig_, obs, on), without = Feed(rig_, obs, off);
  for (const MapRun* run : {&with, &without}) {
    ASSERT_EQ(run->builder->num_segments(), 1);
    ASSERT_EQ(run->builder->segment(0).pairs.size(), obs.size());
  }
  const PoseErrors pose_on = PoseErrorsOf(with.builder->segment(0), scene_);
  const PoseErrors pose_off = PoseErrorsOf(without.builder->segment(0), scene_);
  std::cout << "stereo points 1 in 40, dense-depth residuals on / off: worst pose error "
            << pose_on.worst_position_m * 1000 << " / " << pose_off.worst_position_m * 1000
            << " mm, " << pose_on.worst_angle_deg << " / " << pose_off.worst_angle_deg << " deg\n";
  EXPECT_LT(pose_on.worst_position_m, 0.7 * pose_off.worst_position_m);
  EXPECT_LT(pose_on.worst_angle_deg, pose_off.worst_angle_deg);
}

// A landmark the adjustment moves beyond max_landmark_depth_m (or behind a camera) is dropped,
// not fused: with the limit below the floor's 2 m every adjusted landmark goes.
TEST_F(MapBuilderTest, AdjustedLandmarksBeyondTheDepthLimitAreDropped) {
  const std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.25);
  MapOptions near;
  near.bundle_adjustment.max_landmark_depth_m = 1.5;
  const MapRun defaults = Feed(rig_, obs), cut = Feed(rig_, obs, near);
  ASSERT_EQ(defaults.builder->num_segments(), 1);
  const MapSegment& all = defaults.builder->segment(0);
  // Without landmarks later pairs may lose tracking and start segments: count them all.
  size_t kept = 0;
  for (int k = 0; k < cut.builder->num_segments(); ++k)
    kept += cut.builder->segment(k).points.size();
  std::cout << "landmarks: " << all.points.size() << " with the 30 m limit, " << kept
            << " with 1.5 m\n";
  ASSERT_GT(all.points.size(), 1000u);
  EXPECT_LT(kept, all.points.size() / 10);
}

// The strip of the left image that the right camera never sees has no stereo depth; two
// consecutive left images triangulate it, with the registered poses as the baseline.
TEST_F(MapBuilderTest, TwoViewLandmarksFillTheStripTheRightCameraMisses) {
  const Scene scene = MakeScene(8, /*along_image_y=*/true);
  const std::vector<Observation> obs = ObserveAll(rig_, scene, 0.25);
  // True points that are a stereo point in no pair: only two-view triangulation can map them.
  std::set<int> stereo_points;
  for (const Observation& o : obs)
    for (int kp : o.pair.point_keypoint) stereo_points.insert(o.scene_point_of_keypoint[kp]);
  MapOptions off;
  off.two_view.enabled = false;
  const MapRun on_run = Feed(rig_, obs), off_run = Feed(rig_, obs, off);
  auto left_only = [&](const MapRun& run, double* mean_error_m) {
    const MapSegment& segment = run.builder->segment(0);
    int count = 0;
    double sum = 0;
    for (const MapPoint& p : segment.points) {
      const auto& [slot, kp] = p.track.front();
      const int truth = obs[segment.pairs[slot].pair_index].scene_point_of_keypoint[kp];
      if (stereo_points.count(truth)) continue;
      ++count;
      sum += (scene.world_from_left[0] * p.point_in_world - scene.points[truth]).norm();
    }
    *mean_error_m = count > 0 ? sum / count : 0;
    return count;
  };
  double error_on = 0, error_off = 0;
  const int mapped_on = left_only(on_run, &error_on), mapped_off = left_only(off_run, &error_off);
  int made = 0;
  for (const PairRegistration& r : on_run.results) made += r.two_view_landmarks;
  std::cout << "left-only points mapped: " << mapped_on << " (mean error " << error_on * 1000
            << " mm) with two-view landmarks, " << mapped_off << " without; " << made
            << " two-view landmarks made\n";
  EXPECT_EQ(mapped_off, 0);
  EXPECT_GT(mapped_on, 100);
  EXPECT_LT(error_on, 0.006);
  EXPECT_EQ(PointErrorsOf(on_run.builder->segment(0), scene, obs).impure_tracks, 0);
  EXPECT_LT(PoseErrorsOf(on_run.builder->segment(0), scene).worst_position_m, 0.005);
}

// Motion stereo looks past a neighbour whose motion is too short (pairs selected a few frames
// apart, as in turbid water) for the nearest pair that subtends min_parallax_deg, ahead or, for a
// segment's last pairs, behind. The transect's 0.3 m steps subtend 8.5 degrees at 2 m, two steps
// 16.7: at 12 degrees every neighbour is too close and every second pair suffices.
TEST_F(MapBuilderTest, MotionStereoPartnerIsTheNearestPairWhoseMotionSuffices) {
  std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.0);
  MapOptions options;
  options.motion_stereo.min_parallax_deg = 12;
  const cv::Size size = MotionStereoSize(rig_.image_size(), options.motion_stereo);
  cv::Mat texture(size, CV_8UC1);
  cv::RNG(5).fill(texture, cv::RNG::UNIFORM, 0, 256);
  for (Observation& o : obs) {
    o.pair.motion_gray = texture;
    o.pair.motion_color = texture;
  }
  const int num_pairs = static_cast<int>(obs.size());
  options.motion_stereo.partner_search_pairs = 1;
  const MapRun neighbours = Feed(rig_, obs, options);
  options.motion_stereo.partner_search_pairs = 2;
  const MapRun searched = Feed(rig_, obs, options);
  ASSERT_EQ(searched.builder->num_segments(), 1);
  ASSERT_EQ(searched.builder->segment(0).pairs.size(), obs.size());
  // Neighbours only: every pair's partner is short.
  EXPECT_EQ(neighbours.builder->motion_skipped(), num_pairs);
  // Two pairs either way: every pair finds one (the last two pairs look behind).
  EXPECT_EQ(searched.builder->motion_skipped(), 0);
  options.motion_stereo.min_parallax_deg = 20;  // three steps (24.2 degrees) would be needed
  const MapRun too_short = Feed(rig_, obs, options);
  EXPECT_EQ(too_short.builder->motion_skipped(), num_pairs);
}

// The motion stereo a segment's end runs for all its remaining pairs at once may run in parallel
// (MapBuilder::set_parallel_for): in any order, the map must be the same as the serial one's.
TEST_F(MapBuilderTest, ParallelMotionStereoAtTheEndGivesTheSameMap) {
  std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.3);
  MapOptions options;
  options.motion_stereo.min_parallax_deg = 2;
  const cv::Size size = MotionStereoSize(rig_.image_size(), options.motion_stereo);
  for (size_t k = 0; k < obs.size(); ++k) {
    cv::Mat texture(size, CV_8UC1);
    cv::RNG(static_cast<uint64_t>(5 + k)).fill(texture, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(texture, texture, cv::Size(0, 0), 2.0);
    obs[k].pair.motion_gray = texture;
    obs[k].pair.motion_color = texture;
  }
  const MapRun serial = Feed(rig_, obs, options);
  MapRun parallel;
  parallel.builder = std::make_unique<MapBuilder>(rig_, options);
  int calls = 0, bodies = 0;
  parallel.builder->set_parallel_for([&](int n, const std::function<void(int)>& body) {
    ++calls;
    bodies += n;
    std::vector<std::thread> threads;
    for (int i = n - 1; i >= 0; --i) threads.emplace_back([&body, i] { body(i); });
    for (std::thread& t : threads) t.join();
  });
  for (const Observation& o : obs) parallel.builder->AddPair(o.pair);
  parallel.builder->Finish();
  EXPECT_EQ(calls, 1);  // once, at the end
  const MapSegment &a = serial.builder->segment(0), &b = parallel.builder->segment(0);
  EXPECT_EQ(bodies, static_cast<int>(std::max(options.registration.window_pairs,
                                              options.bundle_adjustment.window_pairs)));
  EXPECT_GT(serial.builder->motion_points() + serial.builder->motion_disagreeing(), 0);
  EXPECT_EQ(parallel.builder->motion_points(), serial.builder->motion_points());
  EXPECT_EQ(parallel.builder->motion_disagreeing(), serial.builder->motion_disagreeing());
  EXPECT_EQ(parallel.builder->motion_skipped(), serial.builder->motion_skipped());
  const FusedMesh ma = a.surface->Mesh(), mb = b.surface->Mesh();
  EXPECT_EQ(ma.vertices, mb.vertices);
  EXPECT_EQ(ma.faces, mb.faces);
}

// Epipolar-guided two-view matching (map.two_view.max_epipolar_px) and two-view landmarks kept
// out of registration and adjustment (constrain_poses = false).
TEST_F(MapBuilderTest, GuidedTwoViewMatchingAndSurfaceOnlyTwoViewLandmarks) {
  const Scene scene = MakeScene(8, /*along_image_y=*/true);
  const std::vector<Observation> obs = ObserveAll(rig_, scene, 0.25);
  MapOptions guided;
  guided.two_view.max_epipolar_px = 2.0;
  MapOptions surface_only = guided;
  surface_only.two_view.constrain_poses = false;
  MapOptions off;
  off.two_view.enabled = false;
  const MapRun plain_run = Feed(rig_, obs), guided_run = Feed(rig_, obs, guided),
               surface_run = Feed(rig_, obs, surface_only), off_run = Feed(rig_, obs, off);
  auto made = [](const MapRun& run) {
    int n = 0;
    for (const PairRegistration& r : run.results) n += r.two_view_landmarks;
    return n;
  };
  // Exact keypoints: every true match lies on its epipolar line, so the band loses none of them.
  EXPECT_GE(made(guided_run), made(plain_run));
  EXPECT_GT(made(surface_run), 100);
  for (const MapRun* run : {&guided_run, &surface_run}) {
    EXPECT_EQ(PointErrorsOf(run->builder->segment(0), scene, obs).impure_tracks, 0);
    EXPECT_LT(PoseErrorsOf(run->builder->segment(0), scene).worst_position_m, 0.005);
  }
  // Kept out of registration and adjustment, two-view landmarks cannot move a pose.
  const MapSegment &surface = surface_run.builder->segment(0),
                   &without = off_run.builder->segment(0);
  ASSERT_EQ(surface.pairs.size(), without.pairs.size());
  for (size_t k = 0; k < surface.pairs.size(); ++k) {
    EXPECT_LT((surface.pairs[k].world_from_left.translation() -
               without.pairs[k].world_from_left.translation())
                  .norm(),
              1e-9)
        << "pair " << k;
  }
}

TEST_F(MapBuilderTest, SameInputsGiveBitIdenticalPoses) {
  const std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.5);
  const MapRun a = Feed(rig_, obs), b = Feed(rig_, obs);
  const MapSegment &sa = a.builder->segment(0), &sb = b.builder->segment(0);
  ASSERT_EQ(sa.pairs.size(), sb.pairs.size());
  for (size_t k = 0; k < sa.pairs.size(); ++k) {
    EXPECT_EQ(std::memcmp(sa.pairs[k].world_from_left.matrix().data(),
                          sb.pairs[k].world_from_left.matrix().data(), 16 * sizeof(double)),
              0)
        << "pair " << k;
  }
  ASSERT_EQ(sa.points.size(), sb.points.size());
  for (size_t i = 0; i < sa.points.size(); ++i) {
    ASSERT_EQ(sa.points[i].id, sb.points[i].id);
    ASSERT_EQ(sa.points[i].point_in_world, sb.points[i].point_in_world);
  }
  const FusedMesh ma = sa.surface->Mesh(), mb = sb.surface->Mesh();
  EXPECT_EQ(ma.vertices, mb.vertices);
  EXPECT_EQ(ma.faces, mb.faces);
}

TEST_F(MapBuilderTest, UnrelatedPairIsLostAndStartsANewSegment) {
  std::vector<Observation> obs;
  for (int k = 0; k < 3; ++k) obs.push_back(Observe(rig_, scene_, k, 0.0));
  obs.push_back(Observe(rig_, scene_, 3, 0.0, /*fresh_descriptors=*/true));
  MapOptions options;
  options.registration.max_skipped_pairs = 0;
  // Fresh descriptors on the true keypoints: the rescue, guided by position within 8 px, would
  // register them (rightly); these tests are about pairs that match nothing.
  options.registration.rescue_radius_px = 0;
  const MapRun run = Feed(rig_, obs, options);
  ASSERT_EQ(run.results.size(), 4u);
  EXPECT_EQ(run.results[2].status, RegistrationStatus::kRegistered);
  EXPECT_EQ(run.results[3].status, RegistrationStatus::kLost);
  EXPECT_EQ(run.results[3].segment, 1);
  EXPECT_LT(run.results[3].landmark_matches, 20);
  ASSERT_EQ(run.builder->num_segments(), 2);
  // The first segment keeps its pairs and their poses.
  const MapSegment& first = run.builder->segment(0);
  ASSERT_EQ(first.pairs.size(), 3u);
  EXPECT_LT(PoseErrorsOf(first, scene_).worst_position_m, 0.001);
  EXPECT_GT(first.points.size(), 1000u);
  // The lost pair is the origin of its own segment.
  const MapSegment& second = run.builder->segment(1);
  ASSERT_EQ(second.pairs.size(), 1u);
  EXPECT_EQ(second.pairs[0].pair_index, 3);
  EXPECT_TRUE(second.pairs[0].world_from_left.isApprox(Eigen::Isometry3d::Identity()));
}

TEST_F(MapBuilderTest, UnregisterablePairIsSkippedAndTheNextJoinsTheSameSegment) {
  // Pair 3 (a blurred instant, say) matches nothing in the map; pair 4 still overlaps pair 2.
  std::vector<Observation> obs;
  for (int k = 0; k < 6; ++k)
    obs.push_back(Observe(rig_, scene_, k, 0.0, /*fresh_descriptors=*/k == 3));
  MapOptions options;
  options.registration.rescue_radius_px = 0;  // as above
  const MapRun run = Feed(rig_, obs, options);
  ASSERT_EQ(run.results.size(), 6u);
  EXPECT_EQ(run.results[3].status, RegistrationStatus::kSkipped);
  EXPECT_EQ(run.results[3].segment, -1);
  EXPECT_EQ(run.results[4].status, RegistrationStatus::kRegistered);
  EXPECT_EQ(run.results[4].segment, 0);
  EXPECT_EQ(run.results[5].status, RegistrationStatus::kRegistered);
  ASSERT_EQ(run.builder->num_segments(), 1);
  const MapSegment& segment = run.builder->segment(0);
  ASSERT_EQ(segment.pairs.size(), 5u);
  EXPECT_EQ(segment.pairs[3].pair_index, 4);
  EXPECT_LT(PoseErrorsOf(segment, scene_).worst_position_m, 0.001);
}

TEST_F(MapBuilderTest, OneMoreUnregisterablePairThanMaySkipStartsANewSegment) {
  std::vector<Observation> obs;
  for (int k = 0; k < 6; ++k)
    obs.push_back(Observe(rig_, scene_, k, 0.0, /*fresh_descriptors=*/k >= 2 && k <= 4));
  MapOptions options;
  options.registration.max_skipped_pairs = 2;
  options.registration.rescue_radius_px = 0;  // as above
  const MapRun run = Feed(rig_, obs, options);
  EXPECT_EQ(run.results[2].status, RegistrationStatus::kSkipped);
  EXPECT_EQ(run.results[3].status, RegistrationStatus::kSkipped);
  // The third in a row is lost and starts segment 1; pair 5 (the scene's descriptors again)
  // matches nothing of that segment's fresh ones and is skipped there.
  EXPECT_EQ(run.results[4].status, RegistrationStatus::kLost);
  EXPECT_EQ(run.results[4].segment, 1);
  EXPECT_EQ(run.results[5].status, RegistrationStatus::kSkipped);
  ASSERT_EQ(run.builder->num_segments(), 2);
  EXPECT_EQ(run.builder->segment(0).pairs.size(), 2u);
}

// Every registration refused (min_inliers out of reach), so each pair starts its own segment;
// joining at the end registers each segment's pair to the one before from their 3D points
// (sfm/segment_join.h) and puts the transect back together with the true poses.
TEST_F(MapBuilderTest, SegmentsLeftByLostTrackingAreJoinedWhereTheirEndsRegister) {
  const std::vector<Observation> obs = ObserveAll(rig_, scene_, 0.0);
  MapOptions options;
  options.registration.min_inliers = 1000000;
  options.registration.max_skipped_pairs = 0;
  const MapRun run = Feed(rig_, obs, options);
  ASSERT_EQ(run.builder->num_segments(), static_cast<int>(obs.size()));
  size_t vertices_before = 0;
  for (int k = 0; k < run.builder->num_segments(); ++k)
    vertices_before += run.builder->segment(k).surface->Mesh().vertices.size();
  std::vector<int> new_index;
  const std::vector<SegmentJoin> joins = run.builder->JoinSegments(
      [&](int64_t pair_index) { return obs.at(pair_index).pair; }, &new_index);
  ASSERT_EQ(joins.size(), obs.size() - 1);
  for (const SegmentJoin& j : joins) {
    EXPECT_TRUE(j.joined) << "segment " << j.later;
    EXPECT_EQ(j.later, j.earlier + 1);
    EXPECT_GT(j.alignment.inliers, 300);
  }
  EXPECT_EQ(new_index, std::vector<int>(obs.size(), 0));
  ASSERT_EQ(run.builder->num_segments(), 1);
  const MapSegment& segment = run.builder->segment(0);
  ASSERT_EQ(segment.pairs.size(), obs.size());
  for (size_t k = 0; k < segment.pairs.size(); ++k)
    EXPECT_EQ(segment.pairs[k].pair_index, static_cast<int64_t>(k));
  const PoseErrors pose = PoseErrorsOf(segment, scene_);
  EXPECT_LT(pose.worst_position_m, 0.001);
  EXPECT_LT(pose.worst_angle_deg, 0.01);
  ASSERT_EQ(segment.images.size(), obs.size());
  std::set<int64_t> ids;
  for (const MapPoint& p : segment.points) ids.insert(p.id);
  EXPECT_EQ(ids.size(), segment.points.size()) << "landmark ids unique across the joined segments";
  // Landmarks keep their observations' slots: every track's pairs see the same true point.
  const PointErrors points = PointErrorsOf(segment, scene_, obs);
  EXPECT_EQ(points.impure_tracks, 0);
  EXPECT_LT(points.landmark_mean_m, 0.001);
  // One surface where the segments' surfaces overlapped: fewer vertices than they had apart,
  // about as many as the run that registered every pair has, on the floor.
  const size_t registered_vertices =
      Feed(rig_, obs).builder->segment(0).surface->Mesh().vertices.size();
  std::cout << "joined: " << points.vertices << " vertices (apart " << vertices_before
            << ", registered run " << registered_vertices << "), mean floor distance "
            << points.vertex_mean_m * 1000 << " mm\n";
  EXPECT_LT(points.vertices, vertices_before);
  EXPECT_GT(points.vertices, registered_vertices * 8 / 10);
  EXPECT_LT(points.vertices, registered_vertices * 12 / 10);
  EXPECT_LT(points.vertex_mean_m, 0.002);
}

// A pair whose map input cannot be read back (a damaged checkpoint) leaves the breaks beside it
// unjoined, with the loader's message; the other breaks are joined as before.
TEST_F(MapBuilderTest, UnreadablePairLeavesItsBreaksUnjoinedAndTheOthersJoin) {
  std::vector<Observation> obs;
  for (int k = 0; k < 5; ++k) obs.push_back(Observe(rig_, scene_, k, 0.0));
  MapOptions options;
  options.registration.min_inliers = 1000000;
  options.registration.max_skipped_pairs = 0;
  const MapRun run = Feed(rig_, obs, options);
  ASSERT_EQ(run.builder->num_segments(), 5);
  std::vector<int> new_index;
  const std::vector<SegmentJoin> joins = run.builder->JoinSegments(
      [&](int64_t pair_index) {
        if (pair_index == 2) throw InputError("pair checkpoint 2 is truncated or corrupt");
        return obs.at(pair_index).pair;
      },
      &new_index);
  ASSERT_EQ(joins.size(), 4u);
  EXPECT_TRUE(joins[0].joined);
  EXPECT_TRUE(joins[0].error.empty());
  for (int k : {1, 2}) {
    EXPECT_FALSE(joins[k].joined) << "break " << k;
    EXPECT_NE(joins[k].error.find("pair checkpoint 2"), std::string::npos) << joins[k].error;
  }
  EXPECT_TRUE(joins[3].joined);
  EXPECT_EQ(new_index, (std::vector<int>{0, 0, 1, 2, 2}));
  ASSERT_EQ(run.builder->num_segments(), 3);
  EXPECT_EQ(run.builder->segment(2).pairs.size(), 2u);
}

// A segment whose first pair shares nothing with the one before (another place) stays on its own,
// and so do the segments after it that do not register to it; off, nothing is joined.
TEST_F(MapBuilderTest, SegmentThatSharesNothingWithTheOneBeforeStaysOnItsOwn) {
  std::vector<Observation> obs;
  for (int k = 0; k < 6; ++k)
    obs.push_back(Observe(rig_, scene_, k, 0.0, /*fresh_descriptors=*/k >= 3));
  MapOptions options;
  options.registration.min_inliers = 1000000;
  options.registration.max_skipped_pairs = 0;
  auto load = [&](int64_t pair_index) { return obs.at(pair_index).pair; };
  const MapRun run = Feed(rig_, obs, options);
  std::vector<int> new_index;
  const std::vector<SegmentJoin> joins = run.builder->JoinSegments(load, &new_index);
  ASSERT_EQ(joins.size(), 5u);
  EXPECT_TRUE(joins[0].joined);
  EXPECT_TRUE(joins[1].joined);
  for (int k = 2; k < 5; ++k) {
    EXPECT_FALSE(joins[k].joined) << "segment " << joins[k].later;
    EXPECT_NE(joins[k].alignment.status, SegmentAlignmentStatus::kOk);
    EXPECT_TRUE(joins[k].alignment.earlier_from_later.isApprox(Eigen::Isometry3d::Identity()));
  }
  EXPECT_EQ(new_index, (std::vector<int>{0, 0, 0, 1, 2, 3}));
  ASSERT_EQ(run.builder->num_segments(), 4);
  EXPECT_EQ(run.builder->segment(0).pairs.size(), 3u);
  EXPECT_LT(PoseErrorsOf(run.builder->segment(0), scene_).worst_position_m, 0.001);
  EXPECT_EQ(run.builder->segment(1).pairs.at(0).pair_index, 3);

  options.join.enabled = false;
  const MapRun off = Feed(rig_, obs, options);
  EXPECT_TRUE(off.builder->JoinSegments(load, &new_index).empty());
  EXPECT_EQ(off.builder->num_segments(), 6);
  EXPECT_EQ(new_index, (std::vector<int>{0, 1, 2, 3, 4, 5}));
}

// Prepends a twin of every keypoint at `px` (its descriptor plus noise drawn from `rng`,
// `response`, white, no depth), so that the twins come first in keypoint order.
void PrependTwins(Observation* o, std::vector<cv::Point2f> px, float response, cv::RNG* rng) {
  PairObservation& pair = o->pair;
  const int n = static_cast<int>(px.size());
  cv::Mat noise(n, pair.keypoint_descriptors.cols, CV_32F);
  rng->fill(noise, cv::RNG::NORMAL, 0.0, 0.01);
  cv::Mat descriptors;
  cv::vconcat(pair.keypoint_descriptors + noise, pair.keypoint_descriptors, descriptors);
  pair.keypoint_descriptors = descriptors;
  // v = front + v.
  auto prepend = [](auto front, auto& v) {
    front.insert(front.end(), v.begin(), v.end());
    v = std::move(front);
  };
  prepend(std::move(px), pair.keypoints_px);
  prepend(std::vector<float>(n, response), pair.keypoint_response);
  prepend(std::vector<cv::Vec3b>(n, cv::Vec3b(255, 255, 255)), pair.keypoint_colors);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  prepend(std::vector<cv::Vec3f>(n, cv::Vec3f(nan, nan, nan)), pair.keypoint_in_left);
  for (int& kp : pair.point_keypoint) kp += n;
  prepend(std::vector<int>(o->scene_point_of_keypoint.begin(), o->scene_point_of_keypoint.end()),
          o->scene_point_of_keypoint);
}

// Marine snow, as registration meets it: every keypoint of the pair gets a twin at a random place
// in the image with the same descriptor (plus noise), a stronger response and no depth, ahead of
// it in keypoint order. The seed (strongest keypoints) then holds only snow, and the exhaustive
// search pairs each landmark with its snow twin first: no pose. The fallback, guided by the pose
// predicted at constant velocity, only compares keypoints near each landmark's predicted position.
void AddSnow(Observation* o, int image_width, int image_height) {
  cv::RNG rng(7 + static_cast<uint64_t>(o->pair.pair_index));
  std::vector<cv::Point2f> px;
  for (size_t i = 0; i < o->pair.keypoints_px.size(); ++i) {
    px.emplace_back(rng.uniform(2.0f, image_width - 3.0f), rng.uniform(2.0f, image_height - 3.0f));
  }
  PrependTwins(o, std::move(px), 1.0f, &rng);  // brighter than any floor keypoint (0.01-0.1)
}

TEST_F(MapBuilderTest, SnowTwinsDefeatMatchingUnlessTheFallbackSearchesNearThePrediction) {
  std::vector<Observation> obs;
  // Snow from pair 2 on: the velocity comes from the two pairs before.
  for (int k = 0; k < 6; ++k) {
    obs.push_back(Observe(rig_, scene_, k, 0.3));
    if (k > 1) {
      AddSnow(&obs.back(), rig_.calibration().image_width, rig_.calibration().image_height);
    }
  }
  MapOptions off;
  off.registration.fallback_radius_px = 0;
  off.registration.rescue_radius_px = 0;
  const MapRun without = Feed(rig_, obs, off);
  EXPECT_EQ(without.results[1].status, RegistrationStatus::kRegistered);
  EXPECT_EQ(without.results[2].status, RegistrationStatus::kSkipped);
  EXPECT_EQ(without.results[3].status, RegistrationStatus::kSkipped);
  EXPECT_EQ(without.results[4].status, RegistrationStatus::kLost);

  // Pairs 0.3 m apart at about 2 m (about 110 px of image motion): the constant-velocity
  // prediction is off by the small wander only.
  MapOptions on;
  on.registration.fallback_radius_px = 40;
  const MapRun with = Feed(rig_, obs, on);
  ASSERT_EQ(with.builder->num_segments(), 1);
  for (size_t k = 2; k < obs.size(); ++k) {
    EXPECT_EQ(with.results[k].status, RegistrationStatus::kRegistered) << "pair " << k;
    EXPECT_TRUE(with.results[k].guided) << "pair " << k;
    EXPECT_GT(with.results[k].inliers, 300) << "pair " << k;
  }
  ASSERT_EQ(with.builder->segment(0).pairs.size(), obs.size());
  EXPECT_LT(PoseErrorsOf(with.builder->segment(0), scene_).worst_position_m, 0.002);
}

// Marine snow next to the floor: every keypoint gets a twin `min_px` to `max_px` from it in a
// random direction (same descriptor plus noise, no depth), ahead of it in keypoint order, so any
// search radius that reaches the twin pairs the landmark with it first. Weaker than any floor
// keypoint, so the seed of guided matching never takes them.
void AddNearbySnow(Observation* o, double min_px, double max_px) {
  cv::RNG rng(11 + static_cast<uint64_t>(o->pair.pair_index));
  std::vector<cv::Point2f> px;
  for (const cv::Point2f& p : o->pair.keypoints_px) {
    const double angle = rng.uniform(0.0, 2 * M_PI), r = rng.uniform(min_px, max_px);
    px.push_back(p + cv::Point2f(static_cast<float>(r * std::cos(angle)),
                                 static_cast<float>(r * std::sin(angle))));
  }
  PrependTwins(o, std::move(px), 0.001f, &rng);
}

// After a gap the constant-velocity prediction misses by tens of pixels, and snow twins lie
// within tens of pixels of the floor's keypoints (and, brighter, anywhere, which defeats the
// seed and the exhaustive search as above). Pairs 3 on come 6 frames late for the usual 0.3 m
// steps of 30 frames: the prediction from pairs 1 and 2 puts pair 3 6 cm too far, about 23 px at
// 2 m, so that its keypoints and their twins all lie within the fallback's 40 px.
std::vector<Observation> LateSnowyPairs(const StereoRig& rig, const Scene& scene) {
  std::vector<Observation> obs;
  for (int k = 0; k < 6; ++k) {
    obs.push_back(Observe(rig, scene, k, 0.3));
    if (k < 3) continue;
    obs.back().pair.left_frame += 6;
    AddNearbySnow(&obs.back(), 14, 17);
    AddSnow(&obs.back(), rig.calibration().image_width, rig.calibration().image_height);
  }
  return obs;
}

// Pair `k` registered within 2 mm of the truth.
bool RegisteredNearTheTruth(const MapRun& run, const Scene& scene, int k) {
  if (run.results[k].status != RegistrationStatus::kRegistered) return false;
  for (const MapPair& p : run.builder->segment(0).pairs) {
    if (p.pair_index != k) continue;
    const Eigen::Isometry3d truth = scene.world_from_left[0].inverse() * scene.world_from_left[k];
    return (p.world_from_left.translation() - truth.translation()).norm() < 0.002;
  }
  return false;
}

// The 40 px fallback takes the near twins (a pose of twins without depth, refused), a tight radius
// around the prediction misses the floor, and the tight radius searched over shifts of the
// prediction (the rescue) finds it.
TEST_F(MapBuilderTest, RescueSearchesShiftsOfAMissedPredictionWithATightRadius) {
  const std::vector<Observation> obs = LateSnowyPairs(rig_, scene_);
  MapOptions off;
  off.registration.rescue_radius_px = 0;
  EXPECT_FALSE(RegisteredNearTheTruth(Feed(rig_, obs, off), scene_, 3));
  MapOptions unshifted;
  unshifted.registration.rescue_search_px = 0;
  EXPECT_FALSE(RegisteredNearTheTruth(Feed(rig_, obs, unshifted), scene_, 3));

  const MapRun rescued = Feed(rig_, obs, MapOptions{});  // 8 px, shifts up to 40 px
  ASSERT_EQ(rescued.builder->num_segments(), 1);
  ASSERT_EQ(rescued.builder->segment(0).pairs.size(), obs.size());
  EXPECT_TRUE(RegisteredNearTheTruth(rescued, scene_, 3));
  EXPECT_TRUE(rescued.results[3].rescued);
  EXPECT_GT(rescued.results[3].inliers, 300);
  EXPECT_GT(rescued.results[3].depth_agreement, 0.9);
  for (size_t k = 3; k < obs.size(); ++k) {
    EXPECT_EQ(rescued.results[k].status, RegistrationStatus::kRegistered) << "pair " << k;
  }
  // Twins that still fall within 8 px cost the later pairs a little (2.9 mm measured).
  EXPECT_LT(PoseErrorsOf(rescued.builder->segment(0), scene_).worst_position_m, 0.005);
}

// A pose whose inliers' own depths put their landmarks elsewhere is refused: here pair 3's depths
// are 10 % too long (more than max_track_disagreement's 3 %), as if its matches fitted a wrong
// pose, so even the rescue's right pose is refused.
TEST_F(MapBuilderTest, RescuedPoseIsRefusedWhereThePairsOwnDepthsDisagree) {
  std::vector<Observation> obs = LateSnowyPairs(rig_, scene_);
  for (cv::Vec3f& p : obs[3].pair.keypoint_in_left) p *= 1.1f;
  const MapRun refused = Feed(rig_, obs, MapOptions{});
  EXPECT_EQ(refused.results[3].status, RegistrationStatus::kSkipped);
  EXPECT_LT(refused.results[3].depth_agreement, 0.5);
  // Unchecked, the fallback's pose of twins (no depths to check it) is taken, far from the truth.
  MapOptions unchecked;
  unchecked.registration.min_depth_agreement = 0;
  const MapRun accepted = Feed(rig_, obs, unchecked);
  EXPECT_EQ(accepted.results[3].status, RegistrationStatus::kRegistered);
  EXPECT_FALSE(accepted.results[3].rescued);
  EXPECT_FALSE(RegisteredNearTheTruth(accepted, scene_, 3));
}

TEST_F(MapBuilderTest, PairWithTooFewPointsIsNotInTheMap) {
  std::vector<Observation> obs;
  for (int k = 0; k < 3; ++k) obs.push_back(Observe(rig_, scene_, k, 0.0));
  // Pair 1 keeps only 9 stereo points (min_points = 10); its keypoints stay.
  PairObservation& few = obs[1].pair;
  few.left_px.resize(9);
  few.right_px.resize(9);
  few.point_in_left.resize(9);
  few.colors.resize(9);
  few.point_keypoint.resize(9);
  const MapRun run = Feed(rig_, obs);
  EXPECT_EQ(run.results[0].status, RegistrationStatus::kOrigin);
  EXPECT_EQ(run.results[1].status, RegistrationStatus::kNoPoints);
  EXPECT_EQ(run.results[1].segment, -1);
  // The next pair registers to the same segment.
  EXPECT_EQ(run.results[2].status, RegistrationStatus::kRegistered);
  ASSERT_EQ(run.builder->num_segments(), 1);
  const MapSegment& segment = run.builder->segment(0);
  ASSERT_EQ(segment.pairs.size(), 2u);
  EXPECT_EQ(segment.pairs[1].pair_index, 2);
  EXPECT_LT(PoseErrorsOf(segment, scene_).worst_position_m, 0.001);
}

TEST_F(MapBuilderTest, MismatchedArrayLengthsThrowInputError) {
  const Observation origin = Observe(rig_, scene_, 0, 0.0);
  const Observation next = Observe(rig_, scene_, 1, 0.0);
  MapBuilder builder(rig_, {});
  ASSERT_EQ(builder.AddPair(origin.pair).status, RegistrationStatus::kOrigin);
  auto expect_throw = [&](const PairObservation& broken, const char* what) {
    try {
      builder.AddPair(broken);
      ADD_FAILURE() << what << ": no exception";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("pair 1"), std::string::npos) << e.what();
    }
  };
  PairObservation p = next.pair;
  p.colors.pop_back();
  expect_throw(p, "colors");
  p = next.pair;
  p.right_px.pop_back();
  expect_throw(p, "right_px");
  p = next.pair;
  p.keypoint_response.pop_back();
  expect_throw(p, "keypoint_response");
  p = next.pair;
  p.keypoint_in_left.pop_back();
  expect_throw(p, "keypoint_in_left");
  p = next.pair;
  p.point_keypoint[0] = static_cast<int>(p.keypoints_px.size());
  expect_throw(p, "point_keypoint out of range");
  p = next.pair;
  p.dense_in_left.emplace_back(0, 0, 2);
  expect_throw(p, "dense_colors");
  // The failed calls left the map as it was: the intact pair still registers.
  EXPECT_EQ(builder.AddPair(next.pair).status, RegistrationStatus::kRegistered);
}

}  // namespace
}  // namespace reefmesh
