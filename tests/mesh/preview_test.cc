#include "mesh/preview.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <string>

namespace reefmesh {
namespace {

struct Mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> faces;
};

// World points (x, y, -height(x, y)) on an nx x ny grid over [0, width] x [0, depth].
Mesh HeightMesh(double width_m, double depth_m, int nx, int ny,
                const std::function<double(double, double)>& height) {
  Mesh mesh;
  for (int j = 0; j <= ny; ++j) {
    for (int i = 0; i <= nx; ++i) {
      const double x = width_m * i / nx, y = depth_m * j / ny;
      mesh.vertices.emplace_back(x, y, -height(x, y));
    }
  }
  auto id = [nx](int i, int j) { return j * (nx + 1) + i; };
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      mesh.faces.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      mesh.faces.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return mesh;
}

// z = 0 seen from above (cameras at negative z): u = x, v = -y, height = -z.
SeafloorPlane ZPlane() {
  SeafloorPlane plane;
  plane.normal = -Eigen::Vector3d::UnitZ();
  plane.u_axis = Eigen::Vector3d::UnitX();
  plane.v_axis = plane.normal.cross(plane.u_axis);
  return plane;
}

// Camera centres 2 m above the floor along world y = 1 (v = -1), x from 0.5 to 3.5.
std::vector<Eigen::Vector3d> Track() {
  std::vector<Eigen::Vector3d> track;
  for (int i = 0; i <= 30; ++i) track.emplace_back(0.5 + 0.1 * i, 1.0, -2.0);
  return track;
}

// Index of the colour table entry nearest to `bgr`.
int NearestEntry(const cv::Mat& lut, const cv::Vec3b& bgr) {
  int best = -1;
  double best_d = 1e9;
  for (int i = 0; i < lut.rows; ++i) {
    const cv::Vec3b c = lut.at<cv::Vec3b>(i);
    const double d = cv::norm(cv::Vec3d(c) - cv::Vec3d(bgr));
    if (d < best_d) best_d = d, best = i;
  }
  return best;
}

cv::Vec3b At(const cv::Mat& image, const cv::Point2d& p) {
  return image.at<cv::Vec3b>(static_cast<int>(std::floor(p.y)), static_cast<int>(std::floor(p.x)));
}

TEST(PreviewTest, RampColoursIncreaseWithHeight) {
  const Mesh ramp = HeightMesh(4, 2, 40, 20, [](double x, double) { return 0.2 * x; });
  PreviewOptions options;
  options.max_side_px = 400;
  options.hillshade_strength = 0;  // pure height colours
  const PreviewLayout layout =
      ComputePreviewLayout(ramp.vertices, ramp.faces, ZPlane(), Track(), options);
  const cv::Mat image = RenderPreview(ramp.vertices, ramp.faces, ZPlane(), Track(), options);
  ASSERT_EQ(image.type(), CV_8UC3);
  EXPECT_EQ(image.cols, layout.width_px);
  EXPECT_EQ(image.rows, layout.height_px);
  EXPECT_LE(image.cols, 400);
  EXPECT_LE(image.rows, 400);

  const cv::Mat lut = PreviewHeightColours(options);
  int previous = -1, first = -1, last = -1, samples = 0;
  for (double u = 0.05; u < 3.96; u += 0.05, ++samples) {
    const int entry = NearestEntry(lut, At(image, layout.PixelOf(u, -0.5)));
    if (first < 0) first = entry;
    EXPECT_GE(entry, previous - 1) << "u = " << u;  // one entry of slack for near-equal colours
    previous = std::max(previous, entry);
    last = entry;
  }
  EXPECT_GT(samples, 70);
  EXPECT_LT(first, 15);  // the lowest heights get the first colours...
  EXPECT_GT(last, 240);  // ...and the highest the last

  // No holes: every pixel centre inside the ramp is painted (none lost on shared edges).
  int holes = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const double u = layout.u_min_m + (x + 0.5 - layout.map_x0) * layout.metres_per_px;
      const double v = layout.v_max_m - (y + 0.5 - layout.map_y0) * layout.metres_per_px;
      if (u > 0.02 && u < 3.98 && v > -1.98 && v < -0.02) {
        holes += image.at<cv::Vec3b>(y, x) == options.background_bgr;
      }
    }
  }
  EXPECT_EQ(holes, 0);
}

TEST(PreviewTest, TrackAndStartHaveTheirColoursAndScaleIsMetric) {
  const Mesh ramp = HeightMesh(4, 2, 40, 20, [](double x, double) { return 0.2 * x; });
  PreviewOptions options;
  options.max_side_px = 500;
  const PreviewLayout layout =
      ComputePreviewLayout(ramp.vertices, ramp.faces, ZPlane(), Track(), options);
  const cv::Mat image = RenderPreview(ramp.vertices, ramp.faces, ZPlane(), Track(), options);
  for (double u : {1.0, 2.0, 3.0, 3.4}) {
    EXPECT_EQ(At(image, layout.PixelOf(u, -1.0)), options.track_bgr) << "u = " << u;
  }
  EXPECT_EQ(At(image, layout.PixelOf(0.5, -1.0)), options.start_bgr);
  // Off the track, the mesh.
  EXPECT_NE(At(image, layout.PixelOf(2.0, -0.5)), options.track_bgr);
  EXPECT_NE(At(image, layout.PixelOf(2.0, -0.5)), options.background_bgr);

  // Same metres per pixel in both axes: the 4 m x 2 m ramp covers twice as many pixels across
  // as down, counted on the image.
  const cv::Point2d centre = layout.PixelOf(2.0, -0.3);
  auto is_mesh = [&](int x, int y) {  // the track is drawn over the mesh
    return image.at<cv::Vec3b>(y, x) != options.background_bgr;
  };
  int across = 0, down = 0;
  for (int x = 0; x < image.cols; ++x) across += is_mesh(x, static_cast<int>(centre.y));
  for (int y = 0; y < layout.map_y0 + layout.map_height_px; ++y) {
    down += is_mesh(static_cast<int>(centre.x), y);
  }
  EXPECT_NEAR(across, 4.0 / layout.metres_per_px, 2.0);
  EXPECT_NEAR(down, 2.0 / layout.metres_per_px, 2.0);
  EXPECT_NEAR(static_cast<double>(across) / down, 2.0, 0.03);
}

TEST(PreviewTest, HillShadeLightsTheSlopeFacingTheSun) {
  // A ridge along v at u = 2; the default sun is up-left (azimuth 315 degrees), so the slope
  // facing -u is lit and its mirror image, at the same heights, is darker.
  const Mesh ridge =
      HeightMesh(4, 2, 40, 20, [](double x, double) { return 0.5 - 0.25 * std::abs(x - 2); });
  PreviewOptions options;
  options.max_side_px = 400;
  const PreviewLayout layout =
      ComputePreviewLayout(ridge.vertices, ridge.faces, ZPlane(), {}, options);
  const cv::Mat image = RenderPreview(ridge.vertices, ridge.faces, ZPlane(), {}, options);
  const cv::Vec3b lit = At(image, layout.PixelOf(1.5, -1.0));
  const cv::Vec3b dark = At(image, layout.PixelOf(2.5, -1.0));
  EXPECT_GT(lit[0] + lit[1] + lit[2], dark[0] + dark[1] + dark[2] + 30);
}

TEST(PreviewTest, RespectsTheSizeLimitAndWritesAPng) {
  // A reef-like bumpy ramp, taller than wide, for a look at the image.
  const Mesh reef = HeightMesh(3, 5, 90, 150, [](double x, double y) {
    return 0.1 * y + 0.08 * std::sin(4 * x) * std::cos(3 * y) + 0.03 * std::sin(11 * x + 7 * y);
  });
  std::vector<Eigen::Vector3d> track;
  for (int i = 0; i <= 40; ++i) {
    track.emplace_back(1.5 + 0.8 * std::sin(i * 0.15), 0.3 + 0.11 * i, -1.5);
  }
  for (int max_side : {300, 1200}) {
    PreviewOptions options;
    options.max_side_px = max_side;
    const cv::Mat image = RenderPreview(reef.vertices, reef.faces, ZPlane(), track, options);
    EXPECT_LE(image.cols, max_side);
    EXPECT_LE(image.rows, max_side);
    EXPECT_GE(std::max(image.cols, image.rows), max_side - 2);  // the map fills the limit
    if (max_side == 1200) {
      const std::string path =
          (std::filesystem::temp_directory_path() / "reefmesh_preview_test.png").string();
      EXPECT_TRUE(cv::imwrite(path, image)) << path;
    }
  }
}

TEST(PreviewTest, EmptyMeshGivesAnImageThatSaysSo) {
  PreviewOptions options;
  const cv::Mat image = RenderPreview({}, {}, ZPlane(), Track(), options);
  ASSERT_FALSE(image.empty());
  EXPECT_LE(std::max(image.cols, image.rows), options.max_side_px);
  cv::Mat differs;
  cv::compare(image.reshape(1), options.background_bgr[0], differs, cv::CMP_NE);
  EXPECT_GT(cv::countNonZero(differs), 50);  // the text
  // Vertices without faces are empty too.
  EXPECT_FALSE(RenderPreview({{0, 0, 0}, {1, 0, 0}}, {}, ZPlane(), {}, options).empty());
}

TEST(PreviewTest, BadOptionsAndFacesAreInputErrors) {
  PreviewOptions options;
  options.max_side_px = 10;
  try {
    RenderPreview({}, {}, ZPlane(), {}, options);
    FAIL() << "no exception";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("preview.max_side_px = 10"), std::string::npos)
        << e.what();
  }
  options = PreviewOptions{};
  options.height_percentile_low = 60;
  options.height_percentile_high = 40;
  EXPECT_NE(options.Check().message().find("height_percentile_low"), std::string::npos);
  EXPECT_TRUE(PreviewOptions{}.Check().ok());
  EXPECT_THROW(RenderPreview({{0, 0, 0}}, {{0, 1, 2}}, ZPlane(), {}, PreviewOptions{}), InputError);
}

}  // namespace
}  // namespace reefmesh
