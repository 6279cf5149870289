#include "geometry/propagation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "synthetic_rig.h"
#include "util/status.h"

namespace reefmesh {
namespace {

using testing::SinusoidTexture;

// Periodic in x with a period of 16 px: a disparity 16 px off correlates as well as the true one.
double PeriodicTexture(double x, double y) {
  constexpr double kTwoPi = 6.283185307179586;
  return 128 + 45 * std::sin(kTwoPi * x / 16 + 0.45 * y) +
         35 * std::sin(kTwoPi * x / 8 - 0.3 * y + 1.0) + 25 * std::sin(0.61 * y + 2.0);
}

// Rectified pair of a slanted textured plane with disparity d(x, y) = a + b x + c y at left pixel
// (x, y): right pixel x_r shows left pixel x_l = (x_r + a + c y) / (1 - b).
struct SlantedPlane {
  double a = 12, b = 0.03, c = 0.01;
  double (*texture)(double, double) = SinusoidTexture;
  double Disparity(const cv::Point2d& p) const { return a + b * p.x + c * p.y; }
  RectifiedPair Render(cv::Size size) const {
    RectifiedPair pair;
    pair.left = cv::Mat(size, CV_32F);
    pair.right = cv::Mat(size, CV_32F);
    for (int y = 0; y < size.height; ++y) {
      for (int x = 0; x < size.width; ++x) {
        pair.left.at<float>(y, x) = static_cast<float>(texture(x, y));
        pair.right.at<float>(y, x) = static_cast<float>(texture((x + a + c * y) / (1 - b), y));
      }
    }
    pair.ComputeSplineCoefficients();
    return pair;
  }
};

// Seeds on a grid over [x0, x1) x [y0, y1) with their true disparity.
void GridSeeds(const SlantedPlane& plane, int x0, int x1, int y0, int y1, int step,
               std::vector<cv::Point2d>& points, std::vector<double>& disparity) {
  for (int y = y0; y < y1; y += step) {
    for (int x = x0; x < x1; x += step) {
      points.emplace_back(x + 0.5, y + 0.25);
      disparity.push_back(plane.Disparity(points.back()));
    }
  }
}

TEST(PropagationTest, GrowsFromSeedsInOneCornerOverASlantedPlane) {
  const SlantedPlane plane;
  const RectifiedPair pair = plane.Render({320, 200});
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  GridSeeds(plane, 40, 100, 40, 100, 20, seeds, disparity);  // 9 seeds, top left only
  PropagationOptions options;
  options.rounds = 10;
  options.sgbm_prior = false;  // the seed planes alone
  const PropagationResult r = PropagateMatches(pair, seeds, disparity, options, {});
  ASSERT_GE(r.matches.size(), 100u) << "corners " << r.corners << ", predicted " << r.predicted;
  double farthest_px = 0;
  for (const PropagatedMatch& m : r.matches) {
    // Sub-pixel exact on the slanted plane, which one shifted window does not model.
    EXPECT_NEAR(m.disparity_px, plane.Disparity(m.left_rect), 0.05) << m.left_rect;
    EXPECT_GE(m.zncc, options.min_zncc);
    double nearest = 1e9;
    for (const cv::Point2d& s : seeds) nearest = std::min(nearest, cv::norm(s - m.left_rect));
    farthest_px = std::max(farthest_px, nearest);
  }
  // Matches seeded later rounds: some lie beyond the seeds' reach.
  EXPECT_GT(farthest_px, 2 * options.max_seed_distance_px);

  options.rounds = 1;
  const PropagationResult one = PropagateMatches(pair, seeds, disparity, options, {});
  EXPECT_LT(one.matches.size(), r.matches.size());
}

TEST(PropagationTest, WrongSeedsPropagateNothingWrong) {
  // A repeated pattern: descriptor matches one period off are plausible, and so is every corner
  // matched from a prediction near them. A wrong cluster smaller than seed_count must not
  // spread: its seeds never fit one plane with the good ones around them.
  SlantedPlane plane;
  plane.b = 0;
  plane.texture = PeriodicTexture;
  const RectifiedPair pair = plane.Render({320, 200});
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  GridSeeds(plane, 20, 300, 20, 180, 30, seeds, disparity);
  // Three neighbouring seeds (of a 10-column grid), one period off: with good seeds a row away
  // they would fit a plane 16 px / 30 px steep, over max_disparity_gradient.
  for (int k : {22, 23, 32}) disparity[k] += 16.0;
  auto count_wrong = [&](const PropagationOptions& options) {
    const PropagationResult r = PropagateMatches(pair, seeds, disparity, options, {});
    EXPECT_GT(r.matches.size(), 50u);
    int wrong = 0;
    for (const PropagatedMatch& m : r.matches) {
      wrong += std::abs(m.disparity_px - plane.Disparity(m.left_rect)) > 0.1;
    }
    return wrong;
  };
  EXPECT_EQ(count_wrong({}), 0);
}

TEST(PropagationTest, NoPredictionAcrossADepthStep) {
  // Seeds on two rows 20 px apart at disparities 10 and 20: each row alone is flat, and a plane
  // through both rises 0.5 px per pixel, a depth edge rather than a floor.
  SlantedPlane plane;
  plane.b = plane.c = 0;
  const RectifiedPair pair = plane.Render({320, 200});
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  for (int x = 20; x < 300; x += 12) {
    seeds.emplace_back(x, 90);
    disparity.push_back(10);
    seeds.emplace_back(x, 110);
    disparity.push_back(20);
  }
  PropagationOptions options;
  options.rounds = 1;
  options.max_seed_distance_px = 16;  // only corners between the two rows see seeds of both
  EXPECT_EQ(PropagateMatches(pair, seeds, disparity, options, {}).predicted, 0);
  options.max_disparity_gradient = 1.0;
  EXPECT_GT(PropagateMatches(pair, seeds, disparity, options, {}).predicted, 0);
}

// The distance from a point to its nearest seed, pixels.
double NearestSeedPx(const cv::Point2d& p, const std::vector<cv::Point2d>& seeds) {
  double nearest = 1e9;
  for (const cv::Point2d& s : seeds) nearest = std::min(nearest, cv::norm(s - p));
  return nearest;
}

TEST(PropagationTest, SemiGlobalPriorReachesCornersNoSeedPredicts) {
  const SlantedPlane plane;
  const RectifiedPair pair = plane.Render({320, 200});
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  GridSeeds(plane, 40, 100, 40, 100, 20, seeds, disparity);  // 9 seeds, top left only
  PropagationOptions options;
  options.rounds = 1;
  options.sgbm_prior = false;
  const PropagationResult planes = PropagateMatches(pair, seeds, disparity, options, {});
  for (const PropagatedMatch& m : planes.matches) {
    EXPECT_LE(NearestSeedPx(m.left_rect, seeds), options.max_seed_distance_px);
  }
  options.sgbm_prior = true;
  const PropagationResult r = PropagateMatches(pair, seeds, disparity, options, {});
  EXPECT_EQ(r.predicted, planes.predicted);
  ASSERT_GE(r.sgbm_matches, 200) << "sgbm predicted " << r.sgbm_predicted;
  EXPECT_EQ(r.matches.size(), planes.matches.size() + r.sgbm_matches);
  int far = 0;
  for (const PropagatedMatch& m : r.matches) {
    // The semi-global plane's slope shears the window; its error (a 1/16 px disparity
    // staircase) costs a few hundredths of a pixel.
    EXPECT_NEAR(m.disparity_px, plane.Disparity(m.left_rect), 0.08) << m.left_rect;
    far += NearestSeedPx(m.left_rect, seeds) > 3 * options.max_seed_distance_px;
  }
  EXPECT_GE(far, 100);
}

TEST(PropagationTest, SemiGlobalPriorLeavesDepthEdgesAlone) {
  // A square at disparity 22 in front of a wall at 10; seeds on both, away from the edges. Near
  // the square's sides the refinement window straddles two depths and the occluded strip has no
  // true match: no propagated point may come from there.
  const cv::Size size(320, 200);
  const cv::Rect square(120, 60, 90, 80);
  const double d_wall = 10, d_square = 22;
  auto truth = [&](const cv::Point2d& p) { return square.contains(p) ? d_square : d_wall; };
  // Each surface its own texture, as left pixels: the square's shifted against the wall's.
  auto texture = [&](double x, double y, bool front) {
    return front ? SinusoidTexture(x + 37.3, y + 11.1) : SinusoidTexture(x, y);
  };
  RectifiedPair pair;
  pair.left = cv::Mat(size, CV_32F);
  pair.right = cv::Mat(size, CV_32F);
  for (int y = 0; y < size.height; ++y) {
    for (int x = 0; x < size.width; ++x) {
      pair.left.at<float>(y, x) = static_cast<float>(texture(x, y, square.contains({x, y})));
      // The right pixel shows the square where the square's left pixel lies inside it.
      const bool front = square.contains(cv::Point(x + static_cast<int>(d_square), y));
      const double xl = x + (front ? d_square : d_wall);
      pair.right.at<float>(y, x) = static_cast<float>(texture(xl, y, front));
    }
  }
  pair.ComputeSplineCoefficients();
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  for (int y = 20; y < size.height - 20; y += 30) {
    for (int x = 30; x < size.width - 20; x += 30) {
      const cv::Point2d p(x + 0.5, y + 0.5);
      cv::Rect grown(square.x - 12, square.y - 12, square.width + 24, square.height + 24);
      cv::Rect inner(square.x + 12, square.y + 12, square.width - 24, square.height - 24);
      if (grown.contains(p) && !inner.contains(p)) continue;  // no seed near an edge
      seeds.push_back(p);
      disparity.push_back(truth(p));
    }
  }
  PropagationOptions options;
  options.rounds = 1;
  options.max_seed_distance_px = 10;  // few seed planes: the prior predicts most corners
  // Even without the left-right and centre-window checks.
  options.max_left_right_difference_px = -1;
  SubpixelOptions subpixel;
  subpixel.check_center_window = false;
  const PropagationResult r = PropagateMatches(pair, seeds, disparity, options, subpixel);
  ASSERT_GE(r.sgbm_matches, 100) << "sgbm predicted " << r.sgbm_predicted;
  int on_square = 0;
  for (const PropagatedMatch& m : r.matches) {
    // Wrong would be a pixel or more; a slope taken partly from the other surface shears the
    // window of a point next to an edge slightly wrong (0.14 px at most here).
    EXPECT_NEAR(m.disparity_px, truth(m.left_rect), 0.25) << m.left_rect;
    on_square += square.contains(m.left_rect);
  }
  EXPECT_GE(on_square, 20);
}

TEST(PropagationTest, CornersComeFromTheCornerImage) {
  // Corners are found in `corner_image` (the enhanced left image) and matched on the pair: a
  // corner image with four bright squares gives corners at their corners only.
  const SlantedPlane plane;
  const RectifiedPair pair = plane.Render({320, 200});
  std::vector<cv::Point2d> seeds;
  std::vector<double> disparity;
  GridSeeds(plane, 30, 300, 30, 180, 20, seeds, disparity);
  cv::Mat corner_image(pair.left.size(), CV_32F, cv::Scalar(0));
  const std::vector<cv::Rect> squares = {
      {62, 52, 20, 20}, {182, 52, 20, 20}, {62, 122, 20, 20}, {182, 122, 20, 20}};
  for (const cv::Rect& r : squares) corner_image(r).setTo(255);
  PropagationOptions options;
  options.sgbm_prior = false;
  const PropagationResult r = PropagateMatches(pair, seeds, disparity, options, {}, corner_image);
  EXPECT_GT(r.matches.size(), 0u);
  EXPECT_LE(r.corners, 16);
  for (const PropagatedMatch& m : r.matches) {
    bool at_a_square_corner = false;
    for (const cv::Rect& q : squares) {
      for (const cv::Point2d c :
           {cv::Point2d(q.x, q.y), cv::Point2d(q.br().x - 1, q.y), cv::Point2d(q.x, q.br().y - 1),
            cv::Point2d(q.br() - cv::Point(1, 1))}) {
        at_a_square_corner = at_a_square_corner || cv::norm(c - m.left_rect) <= 2;
      }
    }
    EXPECT_TRUE(at_a_square_corner) << m.left_rect;
    EXPECT_NEAR(m.disparity_px, plane.Disparity(m.left_rect), 0.05);
  }
  EXPECT_THROW(PropagateMatches(pair, seeds, disparity, options, {}, cv::Mat(10, 10, CV_32F)),
               InputError);
}

TEST(PropagationTest, TooFewSeedsGiveNothing) {
  const SlantedPlane plane;
  const RectifiedPair pair = plane.Render({160, 120});
  std::vector<cv::Point2d> seeds{{40, 40}, {60, 40}};
  std::vector<double> disparity{plane.Disparity(seeds[0]), plane.Disparity(seeds[1])};
  EXPECT_TRUE(PropagateMatches(pair, seeds, disparity, {}, {}).matches.empty());
}

TEST(PropagationTest, BadInputNamesTheProblem) {
  const RectifiedPair pair = SlantedPlane().Render({64, 48});
  PropagationOptions options;
  options.seed_count = 2;
  const Status s = options.Check();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("seed_count = 2"), std::string::npos) << s.message();
  EXPECT_THROW(PropagateMatches(pair, {{1, 1}}, {}, PropagationOptions{}, {}), InputError);
}

}  // namespace
}  // namespace reefmesh
