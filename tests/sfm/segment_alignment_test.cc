#include "sfm/segment_alignment.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <random>

#include "geometry/stereo_rig.h"
#include "io/calibration.h"

namespace reefmesh {
namespace {

// The bundled sample dive's rig: 960x540, f = 753 px, 15 cm baseline, real lens distortion.
StereoCalibration SampleCalibration() {
  return ReadStereoCalibration(std::string(REEFMESH_TEST_DATA_DIR) +
                               "/../../videos/sample/calib.yaml");
}

double AngleDeg(const Eigen::Matrix3d& r) { return Eigen::AngleAxisd(r).angle() * 180.0 / M_PI; }

// A known transform between two segment frames: a few degrees and about a metre.
Eigen::Isometry3d TrueEarlierFromLater() {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = (Eigen::AngleAxisd(0.21, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(-0.05, Eigen::Vector3d::UnitX()) *
                Eigen::AngleAxisd(0.08, Eigen::Vector3d::UnitY()))
                   .toRotationMatrix();
  t.translation() = Eigen::Vector3d(0.93, -0.12, 0.04);
  return t;
}

// A seafloor about 2 m below the cameras (along +z), points with SIFT-like random descriptors.
struct Scene {
  std::vector<Eigen::Vector3d> points;
  cv::Mat descriptors;  // CV_32F, 128 per point
};

Scene MakeScene() {
  Scene s;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> ux(-1.5, 2.5), uy(-1.0, 1.0);
  for (int i = 0; i < 3000; ++i) {
    const double x = ux(rng), y = uy(rng);
    s.points.emplace_back(x, y,
                          2.0 + 0.1 * std::sin(2 * M_PI * x / 0.9) * std::cos(2 * M_PI * y / 1.3));
  }
  s.descriptors.create(static_cast<int>(s.points.size()), 128, CV_32F);
  cv::RNG(6).fill(s.descriptors, cv::RNG::UNIFORM, 0.0, 1.0);
  return s;
}

struct Noise {
  double pixel_px = 0.3;          // keypoint position
  double depth_fraction = 0.004;  // stereo depth error, relative (about 9 mm at 2 m for this rig)
  double outlier_fraction = 0.2;  // keypoints whose 3D point is wrong by 10-40 % of its depth
  double descriptor = 0.02;       // per-element descriptor noise
};

// What a run's checkpoint would hold for a pair whose true pose (in the earlier segment's world,
// the scene frame) is world_from_left: every point in view is a keypoint with a noisy pixel, a
// noisy 3D point in the left camera and a noisy descriptor.
PairObservation Observe(const Scene& scene, const StereoCalibration& c,
                        const Eigen::Isometry3d& world_from_left, double time_s, const Noise& noise,
                        uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  PairObservation obs;
  obs.left_time_s = time_s;
  const Eigen::Isometry3d left_from_world = world_from_left.inverse();
  std::vector<cv::Point3d> in_left;
  std::vector<int> ids;
  for (size_t i = 0; i < scene.points.size(); ++i) {
    const Eigen::Vector3d p = left_from_world * scene.points[i];
    if (p.z() < 0.5) continue;
    in_left.emplace_back(p.x(), p.y(), p.z());
    ids.push_back(static_cast<int>(i));
  }
  std::vector<cv::Point2d> px;
  cv::projectPoints(in_left, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), cv::Mat(c.K1),
                    DistortionCoefficients(c.D1), px);
  std::vector<cv::Mat> rows;
  for (size_t k = 0; k < px.size(); ++k) {
    if (px[k].x < 0 || px[k].y < 0 || px[k].x >= c.image_width || px[k].y >= c.image_height)
      continue;
    obs.keypoints_px.emplace_back(static_cast<float>(px[k].x + noise.pixel_px * gauss(rng)),
                                  static_cast<float>(px[k].y + noise.pixel_px * gauss(rng)));
    double scale = 1.0 + noise.depth_fraction * gauss(rng);  // along the viewing ray
    if (uniform(rng) < noise.outlier_fraction)
      scale = 1.0 + (uniform(rng) < 0.5 ? -1 : 1) * (0.1 + 0.3 * uniform(rng));
    const cv::Point3d& q = in_left[k];
    obs.keypoint_in_left.emplace_back(static_cast<float>(q.x * scale),
                                      static_cast<float>(q.y * scale),
                                      static_cast<float>(q.z * scale));
    cv::Mat d = scene.descriptors.row(ids[k]).clone();
    cv::Mat n(d.size(), CV_32F);
    cv::randn(n, 0.0, noise.descriptor);
    rows.push_back(d + n);
    obs.keypoint_response.push_back(1.0f);
    obs.keypoint_colors.emplace_back(128, 128, 128);
  }
  cv::vconcat(rows, obs.keypoint_descriptors);
  return obs;
}

// Three overlap pairs of each segment along a transect in x, the later ones in between the earlier
// ones; the later segment's poses are given in its own frame (true earlier_from_later applied).
struct TwoSegments {
  std::vector<PairObservation> earlier_obs, later_obs;
  std::vector<PosedPair> earlier, later;
};

TwoSegments MakeSegments(const StereoCalibration& c, const Noise& noise) {
  const Scene scene = MakeScene();
  TwoSegments s;
  const Eigen::Isometry3d later_from_earlier = TrueEarlierFromLater().inverse();
  std::vector<Eigen::Isometry3d> e_poses, l_poses;
  for (int k = 0; k < 3; ++k) {
    Eigen::Isometry3d e = Eigen::Isometry3d::Identity(), l = Eigen::Isometry3d::Identity();
    e.translation() = Eigen::Vector3d(0.3 * k, 0.02 * std::sin(k), 0);
    e.linear() = Eigen::AngleAxisd(0.03 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    l.translation() = Eigen::Vector3d(0.15 + 0.3 * k, -0.03 * std::cos(k), 0.02);
    l.linear() = Eigen::AngleAxisd(-0.02 * k, Eigen::Vector3d::UnitX()).toRotationMatrix();
    s.earlier_obs.push_back(Observe(scene, c, e, 10.0 + k, noise, 10 + k));
    s.later_obs.push_back(Observe(scene, c, l, 10.5 + k, noise, 20 + k));
    e_poses.push_back(e);
    l_poses.push_back(later_from_earlier * l);  // its pose in the later segment's own world
  }
  for (int k = 0; k < 3; ++k) {
    s.earlier.push_back({&s.earlier_obs[k], e_poses[k]});
    s.later.push_back({&s.later_obs[k], l_poses[k]});
  }
  return s;
}

void ExpectNear(const Eigen::Isometry3d& got, const Eigen::Isometry3d& want, double max_m,
                double max_deg) {
  EXPECT_LT((got.translation() - want.translation()).norm(), max_m)
      << "translation " << got.translation().transpose() << " want "
      << want.translation().transpose();
  EXPECT_LT(AngleDeg(got.linear().transpose() * want.linear()), max_deg);
}

TEST(FitRigidTest, LeastSquaresIsExactWithoutNoise) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::Vector3d> source, target;
  const Eigen::Isometry3d t = TrueEarlierFromLater();
  for (int i = 0; i < 20; ++i) {
    source.emplace_back(u(rng), u(rng), 2.0 + 0.2 * u(rng));
    target.push_back(t * source.back());
  }
  const Eigen::Isometry3d fit = FitRigidLeastSquares(target, source);
  ExpectNear(fit, t, 1e-9, 1e-7);
}

TEST(FitRigidTest, RansacRecoversTheTransformDespiteNoiseAndOutliers) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::normal_distribution<double> noise(0.0, 0.003);
  const Eigen::Isometry3d t = TrueEarlierFromLater();
  std::vector<Eigen::Vector3d> source, target;
  std::vector<double> threshold;
  std::vector<bool> outlier;
  for (int i = 0; i < 1000; ++i) {
    source.emplace_back(u(rng), u(rng), 2.0 + 0.2 * u(rng));
    Eigen::Vector3d p = t * source.back() + Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
    outlier.push_back(i % 3 == 0);  // a third of the matches are wrong
    if (outlier.back()) p += Eigen::Vector3d(u(rng), u(rng), u(rng)) * 0.5;
    target.push_back(p);
    threshold.push_back(0.012);
  }
  const RigidFit fit = FitRigidRansac(target, source, threshold, 500, 3, 7);
  ASSERT_TRUE(fit.ok);
  ExpectNear(fit.target_from_source, t, 0.001, 0.05);
  EXPECT_NEAR(fit.rms_m, 0.003 * std::sqrt(3.0), 0.001);
  int wrong = 0;
  for (int k : fit.inliers) wrong += outlier[k] ? 1 : 0;
  EXPECT_GT(fit.inliers.size(), 600u);
  EXPECT_LT(wrong, 10);  // an outlier lands within 12 mm only by chance
  // Too few matches for any fit.
  EXPECT_FALSE(FitRigidRansac(std::span(target).first(2), std::span(source).first(2),
                              std::span(threshold).first(2), 100, 3, 7)
                   .ok);
}

class AlignSegmentsTest : public ::testing::TestWithParam<SegmentAlignmentMethod> {};

TEST_P(AlignSegmentsTest, RecoversAKnownTransformFromNoisyOverlapPairsWithOutliers) {
  const StereoCalibration c = SampleCalibration();
  const TwoSegments s = MakeSegments(c, Noise{});
  SegmentAlignmentOptions options;
  options.method = GetParam();
  const SegmentAlignment a = AlignSegments(s.earlier, s.later, c, options);
  ASSERT_EQ(a.status, SegmentAlignmentStatus::kOk) << EnumToString(a.status);
  EXPECT_EQ(a.pairs_earlier, 3);
  EXPECT_EQ(a.pairs_later, 3);
  EXPECT_EQ(a.pair_matchings, 3 * options.pairs_per_pair);
  EXPECT_GT(a.matches, 500);
  EXPECT_GT(a.inliers, a.matches / 2);
  const Eigen::Isometry3d want = TrueEarlierFromLater();
  const double t_err_mm = 1e3 * (a.earlier_from_later.translation() - want.translation()).norm();
  const double r_err_deg = AngleDeg(a.earlier_from_later.linear().transpose() * want.linear());
  // The figure docs/segments.md quotes for rigid_3d vs pnp on this scene.
  std::cout << EnumToString(options.method) << ": translation error " << t_err_mm
            << " mm, rotation error " << r_err_deg << " deg, " << a.inliers << " of " << a.matches
            << " inliers, rms " << 1e3 * a.rms_m << " mm, " << a.rms_px << " px\n";
  // Expected from the noise: about 9 mm depth error per point over some 5000 inliers leaves a few
  // hundredths of a degree, which a 2 m lever to the frame origin turns into 1-2 mm.
  EXPECT_LT(t_err_mm, 3.0);
  EXPECT_LT(r_err_deg, 0.1);
  EXPECT_GT(a.rms_m, 0.0);
  EXPECT_LT(a.rms_m, 0.03);
}

TEST_P(AlignSegmentsTest, NoiseFreeOverlapGivesTheExactTransform) {
  const StereoCalibration c = SampleCalibration();
  Noise none;
  none.pixel_px = 0;
  none.depth_fraction = 0;
  none.outlier_fraction = 0;
  const TwoSegments s = MakeSegments(c, none);
  SegmentAlignmentOptions options;
  options.method = GetParam();
  const SegmentAlignment a = AlignSegments(s.earlier, s.later, c, options);
  ASSERT_EQ(a.status, SegmentAlignmentStatus::kOk);
  EXPECT_EQ(a.inliers, a.matches);
  ExpectNear(a.earlier_from_later, TrueEarlierFromLater(), 1e-5, 1e-4);  // float 3D points
}

TEST_P(AlignSegmentsTest, UnrelatedOverlapFailsInsteadOfGuessing) {
  const StereoCalibration c = SampleCalibration();
  TwoSegments s = MakeSegments(c, Noise{});
  // The later segment saw other texture: its descriptors have nothing to do with the earlier's.
  for (PairObservation& o : s.later_obs)
    cv::RNG(99).fill(o.keypoint_descriptors, cv::RNG::UNIFORM, 0.0, 1.0);
  SegmentAlignmentOptions options;
  options.method = GetParam();
  const SegmentAlignment a = AlignSegments(s.earlier, s.later, c, options);
  EXPECT_NE(a.status, SegmentAlignmentStatus::kOk);
  EXPECT_LT(a.inliers, options.min_inliers);
  EXPECT_TRUE(a.earlier_from_later.isApprox(Eigen::Isometry3d::Identity()));
}

TEST_P(AlignSegmentsTest, TooFewMatchesOrNoOverlapIsAStatus) {
  const StereoCalibration c = SampleCalibration();
  const TwoSegments s = MakeSegments(c, Noise{});
  SegmentAlignmentOptions options;
  options.method = GetParam();
  options.min_inliers = 1000000;  // more than the overlap can give
  const SegmentAlignment few = AlignSegments(s.earlier, s.later, c, options);
  EXPECT_EQ(few.status, SegmentAlignmentStatus::kTooFewMatches);
  options.min_inliers = SegmentAlignmentOptions{}.min_inliers;
  EXPECT_EQ(AlignSegments(s.earlier, {}, c, options).status, SegmentAlignmentStatus::kNoOverlap);
  EXPECT_EQ(AlignSegments({}, s.later, c, options).status, SegmentAlignmentStatus::kNoOverlap);
}

INSTANTIATE_TEST_SUITE_P(Methods, AlignSegmentsTest,
                         ::testing::Values(SegmentAlignmentMethod::kRigid3d,
                                           SegmentAlignmentMethod::kPnp),
                         [](const auto& info) { return EnumToString(info.param); });

TEST(SegmentAlignmentOptionsTest, CheckNamesKeyAndValue) {
  SegmentAlignmentOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.min_inliers = 2;
  EXPECT_NE(options.Check().message().find("min_inliers = 2"), std::string::npos)
      << options.Check().message();
  options = {};
  options.ratio = 0;
  EXPECT_NE(options.Check().message().find("ratio"), std::string::npos);
  EXPECT_THROW(AlignSegments({}, {}, StereoCalibration{}, options), InputError);
}

}  // namespace
}  // namespace reefmesh
