#include "map_outputs.h"

#include <filesystem>
#include <map>

#include "io/colmap_model.h"
#include "io/dive_gt.h"
#include "io/image_io.h"
#include "io/ply.h"
#include "mesh/preview.h"
#include "mesh/reef_metrics.h"
#include "util/atomic_file.h"

namespace reefmesh {
namespace fs = std::filesystem;
namespace {

std::vector<PlyVertex> MeshVertices(const FusedMesh& mesh) {
  std::vector<PlyVertex> v;
  v.reserve(mesh.vertices.size());
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Eigen::Vector3d& p = mesh.vertices[i];
    const cv::Vec3b c = mesh.colors[i];
    v.push_back({static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()), c[2], c[1], c[0],
                 0.f});
  }
  return v;
}

std::vector<TrajectoryPose> Trajectory(const MapSegment& segment) {
  std::vector<TrajectoryPose> poses;
  for (const MapPair& p : segment.pairs) {
    TrajectoryPose t;
    t.left_frame = static_cast<int>(p.left_frame);
    t.timestamp_s = p.left_time_s;
    const Eigen::Matrix4d e = p.world_from_left.matrix();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) t.recon_from_left(r, c) = e(r, c);
    poses.push_back(t);
  }
  return poses;
}

void WriteMesh(const fs::path& dir, const FusedMesh& mesh) {
  std::vector<PlyFace> faces(mesh.faces.begin(), mesh.faces.end());
  WriteMeshPly((dir / "mesh.ply").string(), MeshVertices(mesh), faces);
}

// Both cameras of every pair, the finished landmarks and their tracks. 2D observations of
// landmarks that were not kept (dense keypoints seen once) are left out.
void WriteColmap(const fs::path& dir, const MapSegment& segment, const StereoCalibration& c) {
  fs::create_directories(dir);
  std::vector<ColmapCamera> cameras{
      ColmapCameraFromCalibration(1, c.K1, c.D1, c.image_width, c.image_height),
      ColmapCameraFromCalibration(2, c.K2, c.D2, c.image_width, c.image_height)};
  std::map<int64_t, const MapPoint*> points_by_id;
  for (const MapPoint& p : segment.points) points_by_id[p.id] = &p;
  Eigen::Isometry3d right_from_left = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 3; ++i) {
    right_from_left.translation()[i] = c.T[i];
    for (int j = 0; j < 3; ++j) right_from_left.linear()(i, j) = c.R(i, j);
  }
  std::vector<ColmapImage> images;
  // (slot, keypoint) -> point2d index in the left / right image of that pair.
  std::vector<std::map<int, int>> left_index(segment.pairs.size()), right_index(segment.pairs.size());
  for (size_t slot = 0; slot < segment.pairs.size(); ++slot) {
    const MapPair& pair = segment.pairs[slot];
    const MapPairImages& obs = segment.images[slot];
    const Eigen::Isometry3d left_from_world = pair.world_from_left.inverse();
    for (int cam = 0; cam < 2; ++cam) {
      ColmapImage im;
      im.image_id = static_cast<int>(2 * slot + 1 + cam);
      im.camera_id = cam + 1;
      im.name = "pair_" + std::to_string(pair.pair_index) + (cam == 0 ? "_left.png" : "_right.png");
      const Eigen::Isometry3d cam_from_world = cam == 0 ? left_from_world : right_from_left * left_from_world;
      im.cam_from_world_rotation = Eigen::Quaterniond(cam_from_world.linear());
      im.cam_from_world_translation = cam_from_world.translation();
      const auto& px = cam == 0 ? obs.left_px : obs.right_px;
      const auto& ids = cam == 0 ? obs.left_point_ids : obs.right_point_ids;
      const auto& kps = cam == 0 ? obs.left_keypoint : obs.right_keypoint;
      auto& index = cam == 0 ? left_index[slot] : right_index[slot];
      for (size_t k = 0; k < px.size(); ++k) {
        if (!points_by_id.count(ids[k])) continue;
        index[kps[k]] = static_cast<int>(im.points2d.size());
        im.points2d.emplace_back(px[k].x(), px[k].y());
        im.point3d_ids.push_back(ids[k]);
      }
      images.push_back(std::move(im));
    }
  }
  std::vector<ColmapPoint> points;
  for (const MapPoint& p : segment.points) {
    ColmapPoint cp;
    cp.point3d_id = p.id + 1;  // COLMAP ids start at 1
    cp.xyz = p.point_in_world;
    cp.r = p.color[2];
    cp.g = p.color[1];
    cp.b = p.color[0];
    cp.error_px = p.error_px;
    for (const auto& [slot, kp] : p.track) {
      if (auto it = left_index[slot].find(kp); it != left_index[slot].end())
        cp.track.emplace_back(2 * slot + 1, it->second);
      if (auto it = right_index[slot].find(kp); it != right_index[slot].end())
        cp.track.emplace_back(2 * slot + 2, it->second);
    }
    if (!cp.track.empty()) points.push_back(std::move(cp));
  }
  for (ColmapImage& im : images)
    for (int64_t& id : im.point3d_ids) ++id;
  WriteColmapTextModel(dir.string(), cameras, images, points);
}

}  // namespace

void WriteMapSnapshot(const std::string& dir, const MapSegment& segment) {
  if (segment.pairs.empty() || !segment.surface) return;
  WriteMesh(dir, segment.surface->Mesh());
  WriteTrajectory((fs::path(dir) / "trajectory.txt").string(), Trajectory(segment));
}

nlohmann::json WriteMapProducts(const std::string& dir_string, const MapProducts& products,
                                const Config& config) {
  const fs::path dir(dir_string);
  nlohmann::json summary;
  const FusedMesh& mesh = products.mesh;
  WriteMesh(dir, mesh);
  WritePointsPly((dir / "points.ply").string(), products.points);
  WriteTrajectory((dir / "trajectory.txt").string(), products.trajectory);

  std::vector<Eigen::Vector3d> track;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero(), cameras = Eigen::Vector3d::Zero();
  for (const TrajectoryPose& p : products.trajectory) {
    track.emplace_back(p.recon_from_left(0, 3), p.recon_from_left(1, 3), p.recon_from_left(2, 3));
    cameras += track.back();
  }
  if (!track.empty()) cameras /= static_cast<double>(track.size());
  summary["pairs"] = products.trajectory.size();
  summary["landmarks"] = products.points.size();
  summary["mesh_vertices"] = mesh.vertices.size();
  summary["mesh_faces"] = mesh.faces.size();
  const FusionStats& fusion = products.fusion;
  summary["fusion"] = {{"samples_accepted", fusion.samples_accepted},
                       {"samples_rejected", fusion.samples_rejected},
                       {"cells", fusion.cells},
                       {"bytes", fusion.bytes}};
  if (mesh.vertices.size() >= 3 && !mesh.faces.empty()) {
    for (const Eigen::Vector3d& v : mesh.vertices) centroid += v;
    centroid /= static_cast<double>(mesh.vertices.size());
    const SeafloorPlane plane = FitSeafloorPlane(mesh.vertices, cameras - centroid);
    const ReefMetrics metrics = ComputeReefMetrics(mesh.vertices, mesh.faces, plane, config.metrics);
    WriteTextAtomically((dir / "metrics.csv").string(), ReefMetricsCsv(metrics));
    summary["metrics"] = ReefMetricsSummaryJson(metrics);
    if (metrics.planar_area_m2 > 0) {
      summary["map_bytes_per_m2"] = static_cast<double>(fusion.bytes) / metrics.planar_area_m2;
    }
    WriteImage((dir / "preview.png").string(),
               RenderPreview(mesh.vertices, mesh.faces, plane, track, config.preview));
  }
  return summary;
}

nlohmann::json WriteMapOutputs(const std::string& dir_string, const MapSegment& segment,
                               const StereoCalibration& calibration, const Config& config) {
  if (segment.pairs.empty() || !segment.surface) return nlohmann::json();
  MapProducts products;
  products.mesh = segment.surface->Mesh();
  products.points.reserve(segment.points.size());
  for (const MapPoint& p : segment.points) {
    products.points.push_back({static_cast<float>(p.point_in_world.x()),
                               static_cast<float>(p.point_in_world.y()),
                               static_cast<float>(p.point_in_world.z()), p.color[2], p.color[1],
                               p.color[0], static_cast<float>(p.error_px)});
  }
  products.trajectory = Trajectory(segment);
  products.fusion = segment.surface->Stats();
  nlohmann::json summary = WriteMapProducts(dir_string, products, config);
  WriteColmap(fs::path(dir_string) / "colmap", segment, calibration);
  return summary;
}

}  // namespace reefmesh
