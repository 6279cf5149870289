#include "geometry/plane_smoothing.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numeric>
#include <random>

#include "util/status.h"

namespace reefmesh {
namespace {

// Points scattered over a 400x300 rectified frame with a true disparity field and Gaussian
// measurement noise of `noise_px`.
struct Scene {
  std::vector<cv::Point2d> left;
  std::vector<double> truth, measured;
};

Scene MakeScene(const std::function<double(double, double)>& disparity, int count, double noise_px,
                unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> ux(0, 400), uy(0, 300);
  std::normal_distribution<double> noise(0, noise_px);
  Scene s;
  for (int i = 0; i < count; ++i) {
    const double x = ux(rng), y = uy(rng);
    s.left.emplace_back(x, y);
    s.truth.push_back(disparity(x, y));
    s.measured.push_back(s.truth.back() + noise(rng));
  }
  return s;
}

double RmsError(const std::vector<double>& d, const std::vector<double>& truth) {
  double sum = 0;
  for (size_t i = 0; i < d.size(); ++i) sum += (d[i] - truth[i]) * (d[i] - truth[i]);
  return std::sqrt(sum / static_cast<double>(d.size()));
}

TEST(PlaneSmoothingTest, AveragesNoiseAwayOnASlantedPlane) {
  // 1500 points over 400x300 px: about 15 within 20 px of each.
  const Scene s =
      MakeScene([](double x, double y) { return 12.0 + 0.02 * x - 0.01 * y; }, 1500, 0.03, 1);
  const PlaneSmoothingResult r = SmoothDisparityPlanes(s.left, s.measured, {});
  ASSERT_EQ(r.disparity_px.size(), s.measured.size());
  EXPECT_GE(r.count(SmoothingStatus::kSmoothed), 1300);
  const double before = RmsError(s.measured, s.truth), after = RmsError(r.disparity_px, s.truth);
  EXPECT_NEAR(before, 0.03, 0.003);
  // With n neighbours the average keeps about 3 / (n + 3) of the noise's variance.
  EXPECT_LT(after, 0.6 * before);
}

TEST(PlaneSmoothingTest, LeavesReliefAlone) {
  // Ripples of 0.5 px amplitude and 30 px wavelength: no 20 px patch is flat to 0.05 px.
  const Scene s = MakeScene(
      [](double x, double y) { return 12.0 + 0.5 * std::sin(2 * M_PI * x / 30.0) + 0.001 * y; },
      1500, 0.01, 2);
  const PlaneSmoothingResult r = SmoothDisparityPlanes(s.left, s.measured, {});
  EXPECT_LE(r.count(SmoothingStatus::kSmoothed), 15);  // 1 %: the odd patch on a crest
  EXPECT_GE(r.count(SmoothingStatus::kRough), 1300);
  for (size_t i = 0; i < s.measured.size(); ++i) {
    if (r.status[i] != SmoothingStatus::kSmoothed) EXPECT_EQ(r.disparity_px[i], s.measured[i]);
  }
  EXPECT_LE(RmsError(r.disparity_px, s.truth), RmsError(s.measured, s.truth) * 1.05);
}

TEST(PlaneSmoothingTest, DoesNotPullPointsAcrossADepthStep) {
  // A foreground (disparity 20) left of x = 200 in front of a background (10): near the step a
  // point's neighbours come from both surfaces.
  const Scene s = MakeScene([](double x, double) { return x < 200 ? 20.0 : 10.0; }, 1500, 0.03, 3);
  const PlaneSmoothingResult r = SmoothDisparityPlanes(s.left, s.measured, {});
  double worst = 0;
  for (size_t i = 0; i < s.measured.size(); ++i) {
    worst = std::max(worst, std::abs(r.disparity_px[i] - s.truth[i]));
  }
  EXPECT_LT(worst, 0.15);  // 5 sigma of the noise; a point pulled across would be off by pixels
  EXPECT_GT(r.count(SmoothingStatus::kOffPlane) + r.count(SmoothingStatus::kRough), 0);
  EXPECT_LT(RmsError(r.disparity_px, s.truth), RmsError(s.measured, s.truth));
}

TEST(PlaneSmoothingTest, IsolatedPointsKeepTheirDisparity) {
  const std::vector<cv::Point2d> left = {{10, 10}, {100, 10}, {10, 100}, {100, 100}};
  const std::vector<double> d = {5.0, 5.1, 4.9, 5.3};
  const PlaneSmoothingResult r = SmoothDisparityPlanes(left, d, {});
  EXPECT_EQ(r.disparity_px, d);
  EXPECT_EQ(r.count(SmoothingStatus::kFewNeighbours), 4);
}

TEST(PlaneSmoothingTest, ResultDoesNotDependOnThePointsOrder) {
  const Scene s =
      MakeScene([](double x, double y) { return 8.0 + 0.01 * x + 0.02 * y; }, 800, 0.03, 4);
  std::vector<size_t> order(s.left.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), std::mt19937(5));
  std::vector<cv::Point2d> left;
  std::vector<double> d;
  for (size_t i : order) left.push_back(s.left[i]), d.push_back(s.measured[i]);
  const PlaneSmoothingResult a = SmoothDisparityPlanes(s.left, s.measured, {});
  const PlaneSmoothingResult b = SmoothDisparityPlanes(left, d, {});
  for (size_t k = 0; k < order.size(); ++k) {
    EXPECT_NEAR(b.disparity_px[k], a.disparity_px[order[k]], 1e-9);
    EXPECT_EQ(b.status[k], a.status[order[k]]);
  }
}

TEST(PlaneSmoothingTest, BadInputIsAnInputErrorNamingTheKey) {
  PlaneSmoothingOptions o;
  o.radius_px = 0;
  try {
    SmoothDisparityPlanes({{1, 1}}, {2.0}, o);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("plane_smoothing.radius_px"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(SmoothDisparityPlanes({{1, 1}, {2, 2}}, {2.0}, {}), InputError);
}

}  // namespace
}  // namespace reefmesh
