// The renderer's geometry is the ground truth's: rays meet the bilinear grid surface exactly, and
// the camera model is OpenCV's.
#include "synth/seafloor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "synth/camera.h"

namespace reefmesh::synth {
namespace {

struct SmallScene {
  SynthOptions options;
  HeightGrid grid;
  StereoRigModel rig;
  SmallScene() {
    options.seafloor.grid_spacing_m = 0.01;
    options.seafloor.coral_per_m2 = 1.0;  // plenty of relief in a small patch
    const Extent extent{-2.5, 3.5, -2.5, 2.5};
    SeafloorModel model(options.seafloor, 7, extent);
    grid = MakeHeightGrid(extent, options.seafloor.grid_spacing_m);
    FillHeightRows(model, grid, 0, grid.rows);
    FillGradientRows(grid, 0, grid.rows);
    FinishHeightGrid(grid);
    options.camera.width = 320;
    options.camera.height = 240;
    rig = MakeStereoRig(options.camera);
  }
};

TEST(SeafloorTest, GridHasRelief) {
  const SmallScene s;
  EXPECT_GT(s.grid.max_z_m - s.grid.min_z_m, 0.2);  // coral heads stand out of the sand
  EXPECT_LT(s.grid.max_z_m, 1.5);
}

TEST(SeafloorTest, PixelRayMeetsTheSurfaceAtTheGridDepthAndNotBefore) {
  const SmallScene s;
  const Trajectory trajectory(s.options, 3);
  int hits = 0;
  for (double time_s : {0.0, 1.3, 2.7}) {
    const Eigen::Isometry3d world_from_left = trajectory.WorldFromLeft(time_s);
    const Eigen::Isometry3d left_from_world = world_from_left.inverse();
    for (int v = 0; v < 240; v += 17) {
      for (int u = 0; u < 320; u += 19) {
        const Eigen::Vector2d xy = s.rig.left.UndistortPixel(Eigen::Vector2d(u, v));
        const Eigen::Vector3d dir =
            (world_from_left.linear() * Eigen::Vector3d(xy.x(), xy.y(), 1)).normalized();
        const Eigen::Vector3d origin = world_from_left.translation();
        const auto hit = IntersectRay(s.grid, origin, dir);
        ASSERT_TRUE(hit.has_value()) << u << "," << v;
        ++hits;
        const Eigen::Vector3d& p = hit->point_m;
        // On the surface the grid defines...
        EXPECT_NEAR(p.z(), s.grid.Height(p.x(), p.y()), 1e-9);
        EXPECT_NEAR((p - origin).norm(), hit->t, 1e-9);
        // ...seen at that pixel through the distortion model...
        const Eigen::Vector2d uv = s.rig.left.Project(left_from_world * p);
        EXPECT_NEAR(uv.x(), u, 1e-6);
        EXPECT_NEAR(uv.y(), v, 1e-6);
        // ...and the first crossing: the ray is above the surface everywhere before it.
        for (double t = 0.0; t < hit->t - 1e-4; t += 0.002) {
          const Eigen::Vector3d q = origin + t * dir;
          ASSERT_GT(q.z(), s.grid.Height(q.x(), q.y())) << "earlier crossing at t = " << t;
        }
      }
    }
  }
  EXPECT_EQ(hits, 3 * 15 * 17);
}

TEST(SeafloorTest, MaxMipmapBoundsEveryCellOfItsSquares) {
  const SmallScene s;
  ASSERT_EQ(s.grid.max_levels.size(), HeightGrid::kMaxLevelShifts.size());
  for (const HeightGrid::MaxLevel& level : s.grid.max_levels) {
    for (int r = 0; r + 1 < s.grid.rows; ++r) {
      for (int c = 0; c + 1 < s.grid.cols; ++c) {
        const double cell_max = std::max(
            {s.grid.At(c, r), s.grid.At(c + 1, r), s.grid.At(c, r + 1), s.grid.At(c + 1, r + 1)});
        ASSERT_GE(level.Max(c, r), cell_max)
            << "shift " << level.shift << " cell " << c << "," << r;
      }
    }
  }
}

TEST(SeafloorTest, ObliqueAndGrazingRaysFindTheFirstCrossing) {
  // Rays far off nadir cross many squares of the max-mipmap above the surface before they hit:
  // every skip must be safe. The reference is a 1 mm march (the grid has 10 mm cells).
  const SmallScene s;
  uint64_t state = 12345;
  auto uniform = [&state] {  // a small LCG: the test needs no statistical quality
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double>(state >> 11) / static_cast<double>(1ULL << 53);
  };
  int hits = 0;
  for (int i = 0; i < 400; ++i) {
    const double azimuth = 2 * M_PI * uniform();
    const double off_nadir = (i % 2 == 0 ? 80.0 : 40.0) * uniform() * M_PI / 180.0;
    const Eigen::Vector3d dir(std::sin(off_nadir) * std::cos(azimuth),
                              std::sin(off_nadir) * std::sin(azimuth), -std::cos(off_nadir));
    const Eigen::Vector3d origin(-2 + 5 * uniform(), -2 + 4 * uniform(), 0.5 + 1.5 * uniform());
    const auto hit = IntersectRay(s.grid, origin, dir);
    double first = std::numeric_limits<double>::infinity();
    for (double t = 0.0; t < 10.0; t += 0.001) {
      const Eigen::Vector3d q = origin + t * dir;
      const double h = s.grid.Height(q.x(), q.y());
      if (std::isnan(h)) break;  // left the grid
      if (q.z() <= h) {
        first = t;
        break;
      }
    }
    if (!hit) {
      EXPECT_TRUE(std::isinf(first)) << "ray " << i << " missed a crossing at t = " << first;
      continue;
    }
    ++hits;
    EXPECT_NEAR(hit->point_m.z(), s.grid.Height(hit->point_m.x(), hit->point_m.y()), 1e-9);
    // The march finds the crossing up to one step late, never earlier than the exact hit.
    EXPECT_LE(hit->t, first + 1e-9) << "ray " << i;
    EXPECT_GT(hit->t, first - 0.001 - 1e-9) << "ray " << i;
  }
  EXPECT_GT(hits, 300);
}

TEST(SeafloorTest, RayLeavingTheGridOrPointingUpMisses) {
  const SmallScene s;
  EXPECT_FALSE(
      IntersectRay(s.grid, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(0, 0, 1)).has_value());
  EXPECT_FALSE(
      IntersectRay(s.grid, Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(1, 0, -0.01).normalized())
          .has_value());
}

TEST(SeafloorTest, AlbedoIsRichAndInRange) {
  SynthSeafloorOptions o;
  const SeafloorModel model(o, 5, Extent{0, 1, 0, 1});
  double sum = 0, sum2 = 0;
  int n = 0;
  for (double x = 0; x < 1; x += 0.0037) {
    for (double y = 0; y < 1; y += 0.0041) {
      const Eigen::Vector3f a = model.Albedo(x, y);
      ASSERT_GT(a.minCoeff(), 0.0f);
      ASSERT_LT(a.maxCoeff(), 1.0f);
      sum += a.mean();
      sum2 += a.mean() * a.mean();
      ++n;
    }
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  EXPECT_GT(sd / mean, 0.15);  // textured, not flat
}

}  // namespace
}  // namespace reefmesh::synth
