#pragma once
// A tiny synthetic dive written with the project's writers: a bumpy 1.2 m x 1.2 m height grid, a
// downward-looking left camera 0.5 m above it moving 0.4 m along x, and a calibration.

#include <unistd.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/height_surface.h"
#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/ply.h"

namespace reefmesh::testing {

namespace fs = std::filesystem;

constexpr double kPi = 3.14159265358979323846;
constexpr double kFps = 30.0;
constexpr int kFrames = 21;
constexpr double kAltitudeM = 0.5;
constexpr double kTravelM = 0.4;

// Sinusoidal bumps (3 cm) on a 2 % slope, sampled every centimetre.
inline HeightGrid MakeGrid() {
  HeightGrid grid;
  grid.rows = grid.cols = 121;
  grid.origin_x_m = grid.origin_y_m = -0.6;
  grid.spacing_m = 0.01;
  for (int r = 0; r < grid.rows; ++r) {
    for (int c = 0; c < grid.cols; ++c) {
      const double x = grid.origin_x_m + c * grid.spacing_m,
                   y = grid.origin_y_m + r * grid.spacing_m;
      grid.height_m.push_back(static_cast<float>(
          0.03 * std::sin(2 * kPi * x / 0.5) * std::cos(2 * kPi * y / 0.6) + 0.02 * x));
    }
  }
  return grid;
}

inline StereoCalibration MakeCalibration() {
  StereoCalibration calib;
  calib.image_width = 320;
  calib.image_height = 240;
  calib.K1 = cv::Matx33d(250, 0, 160, 0, 250, 120, 0, 0, 1);
  calib.D1 = {-0.05, 0.01, 0, 0, 0};
  calib.K2 = calib.K1;
  calib.D2 = calib.D1;
  calib.T = cv::Vec3d(-0.1, 0, 0);
  return calib;
}

// Looking straight down: camera x = world x, camera y = world -y, camera z = world -z.
inline Eigen::Isometry3d TrueWorldFromLeft(int frame) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = Eigen::Vector3d(1, -1, -1).asDiagonal();
  T.translation() =
      Eigen::Vector3d(-kTravelM / 2 + kTravelM * frame / (kFrames - 1), 0, kAltitudeM);
  return T;
}

inline cv::Matx44d ToMatx(const Eigen::Matrix4d& m) {
  cv::Matx44d out;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out(r, c) = m(r, c);
  }
  return out;
}

struct SyntheticDive {
  fs::path dir;
  HeightGrid grid;
  StereoCalibration calib;
  std::vector<GtPose> poses;
};

inline fs::path FreshDir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("reefmesh_eval_" + std::to_string(getpid()) + "_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

inline SyntheticDive MakeSyntheticDive(const std::string& name) {
  SyntheticDive dive;
  dive.dir = FreshDir(name);
  dive.grid = MakeGrid();
  dive.calib = MakeCalibration();
  for (int f = 0; f < kFrames; ++f) {
    dive.poses.push_back({f, f / kFps, ToMatx(TrueWorldFromLeft(f).matrix())});
  }
  WriteHeightGrid((dive.dir / "scene.yaml").string(), (dive.dir / "gt_height.f32").string(),
                  dive.grid);
  WriteGtPoses((dive.dir / "gt_poses.csv").string(), dive.poses);
  WriteStereoCalibration((dive.dir / "calib.yaml").string(), dive.calib);
  return dive;
}

// Points of the (bilinear) true surface every `step_m`, starting half a step in so most lie
// inside cells, each moved `offset_m` along the surface's upward normal. World frame.
inline std::vector<Eigen::Vector3d> SampleSurface(const HeightGrid& grid, double step_m,
                                                  double offset_m) {
  const HeightSurface surface(grid, SurfaceOptions{});
  std::vector<Eigen::Vector3d> points;
  const double eps = grid.spacing_m * 1e-3;  // central differences inside one cell
  for (double y = surface.min_y() + step_m / 2; y < surface.max_y(); y += step_m) {
    for (double x = surface.min_x() + step_m / 2; x < surface.max_x(); x += step_m) {
      const double h = surface.HeightAt(x, y);
      const double hx = (surface.HeightAt(x + eps, y) - surface.HeightAt(x - eps, y)) / (2 * eps);
      const double hy = (surface.HeightAt(x, y + eps) - surface.HeightAt(x, y - eps)) / (2 * eps);
      const Eigen::Vector3d n = Eigen::Vector3d(-hx, -hy, 1).normalized();
      points.push_back(Eigen::Vector3d(x, y, h) + offset_m * n);
    }
  }
  return points;
}

// Writes world points as a PLY in the frame `recon_from_world`.
inline void WriteReconstruction(const std::string& path, const std::vector<Eigen::Vector3d>& world,
                                const Eigen::Isometry3d& recon_from_world) {
  std::vector<PlyVertex> vertices;
  for (const Eigen::Vector3d& p : world) {
    const Eigen::Vector3d q = recon_from_world * p;
    PlyVertex v;
    v.x = static_cast<float>(q.x());
    v.y = static_cast<float>(q.y());
    v.z = static_cast<float>(q.z());
    vertices.push_back(v);
  }
  WritePointsPly(path, vertices);
}

}  // namespace reefmesh::testing
