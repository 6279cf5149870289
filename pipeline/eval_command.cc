#include "eval_command.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/image_io.h"
#include "io/ply.h"
#include "reefmesh/version.h"
#include "util/atomic_file.h"
#include "util/options_io.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

// Indentation of eval.json.
constexpr int kJsonIndent = 2;

std::string Required(const std::string& dir, const char* name) {
  const fs::path p = fs::path(dir) / name;
  std::error_code ec;
  if (!fs::exists(p, ec)) throw InputError("--gt " + dir + ": " + name + " not found");
  return p.string();
}

nlohmann::json Matrix(const Eigen::Matrix4d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

// NaN as null, so that the file stays valid JSON for every reader.
nlohmann::json Num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }

std::string Fmt(const char* format, double v) {
  if (!std::isfinite(v)) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

}  // namespace

nlohmann::json EvalReportToJson(const EvalReport& r, const EvalCommandArgs& args,
                                const EvalConfig& config) {
  nlohmann::json j;
  j["reefmesh_version"] = kVersion;
  j["inputs"] = {
      {"gt_dir", args.gt_dir},
      {"mesh", args.mesh_path},
      {"trajectory",
       args.trajectory_path.empty() ? nlohmann::json() : nlohmann::json(args.trajectory_path)}};
  j["align"] = EnumToString(config.eval.align);
  j["frame"] = {
      {"first_left_frame", r.first_left_frame},
      {"last_left_frame", r.last_left_frame},
      {"source", r.first_frame_assumed
                     ? "no trajectory: reconstruction assumed in the left camera frame of frame 0; "
                       "completeness over all ground-truth frames"
                     : "first trajectory pose"},
      {"world_from_reconstruction", Matrix(r.world_from_recon.matrix())},
  };
  if (!r.first_frame_assumed) {
    j["frame"]["first_pose_offset_mm"] = r.first_pose_offset_mm;
    j["frame"]["first_pose_rotation_deg"] = r.first_pose_rotation_deg;
  }
  if (r.icp) {
    j["icp"] = {{"iterations", r.icp->iterations},
                {"converged", r.icp->converged},
                {"scale", r.icp->world_from_recon.scale},
                {"pairs_used", r.icp->pairs_used},
                {"pair_rms_mm", Num(r.icp->pair_rms_mm)}};
  }
  const AccuracyStats& a = r.accuracy;
  j["accuracy"] = {
      {"vertex_count", a.vertex_count}, {"outside_footprint_count", a.outside_footprint_count},
      {"median_mm", Num(a.median_mm)},  {"p90_mm", Num(a.p90_mm)},
      {"max_mm", Num(a.max_mm)},        {"mean_mm", Num(a.mean_mm)},
      {"rms_mm", Num(a.rms_mm)},        {"mean_signed_mm", Num(a.mean_signed_mm)}};
  const CompletenessStats& c = r.completeness;
  j["completeness"] = {{"fraction", Num(c.fraction)},
                       {"seen_cells", c.seen_cells},
                       {"covered_cells", c.covered_cells},
                       {"total_cells", c.total_cells},
                       {"seen_area_m2", c.seen_area_m2},
                       {"covered_area_m2", c.covered_area_m2},
                       {"frames_used", c.frames_used},
                       {"cell_size_m", config.eval.completeness.cell_size_m},
                       {"coverage_radius_m", config.eval.completeness.coverage_radius_m}};
  if (r.trajectory) {
    const TrajectoryStats& t = *r.trajectory;
    j["trajectory"] = {{"pose_count", t.pose_count},
                       {"ate_rmse_mm", Num(t.ate_rmse_mm)},
                       {"ate_max_mm", Num(t.ate_max_mm)},
                       {"rotation_rmse_deg", Num(t.rotation_rmse_deg)},
                       {"end_error_mm", Num(t.end_error_mm)},
                       {"travelled_gt_m", Num(t.travelled_gt_m)},
                       {"travelled_est_m", Num(t.travelled_est_m)},
                       {"drift_pct", Num(t.drift_pct)},
                       {"scale_error_pct", Num(t.scale_error_pct)},
                       {"sim3_scale_error_pct", Num(t.sim3_scale_error_pct)},
                       {"sim3_ate_rmse_mm", Num(t.sim3_ate_rmse_mm)}};
  } else {
    j["trajectory"] = nullptr;
  }
  j["options"] = OptionsToJson(config.eval);
  return j;
}

std::string EvalSummary(const EvalReport& r, const EvalCommandArgs& args,
                        const EvalConfig& config) {
  std::string s;
  s += "reefmesh eval  " + args.mesh_path + "  vs  " + args.gt_dir + "\n";
  s += "  frame       left frame " + std::to_string(r.first_left_frame) +
       (r.first_frame_assumed ? " (assumed: no trajectory)" : " (first trajectory pose)") +
       ", align " + EnumToString(config.eval.align) + "\n";
  if (r.icp) {
    s += "  icp         " + std::to_string(r.icp->iterations) + " iterations" +
         (r.icp->converged ? ", converged" : ", NOT converged") + ", scale " +
         Fmt("%.5f", r.icp->world_from_recon.scale) + ", pair rms " +
         Fmt("%.2f", r.icp->pair_rms_mm) + " mm\n";
  }
  const AccuracyStats& a = r.accuracy;
  s += "  accuracy    " + std::to_string(a.vertex_count) + " vertices: median " +
       Fmt("%.2f", a.median_mm) + " mm, p90 " + Fmt("%.2f", a.p90_mm) + " mm, max " +
       Fmt("%.2f", a.max_mm) + " mm, bias " + Fmt("%+.2f", a.mean_signed_mm) + " mm\n";
  const CompletenessStats& c = r.completeness;
  s += "  complete    " + Fmt("%.1f", c.fraction * 100) + " % of " + Fmt("%.3f", c.seen_area_m2) +
       " m2 seen (frames " + std::to_string(r.first_left_frame) + ".." +
       std::to_string(r.last_left_frame) + ", " + std::to_string(c.frames_used) + " used)\n";
  if (r.trajectory) {
    const TrajectoryStats& t = *r.trajectory;
    s += "  trajectory  " + std::to_string(t.pose_count) + " poses: ATE RMSE " +
         Fmt("%.2f", t.ate_rmse_mm) + " mm, drift " + Fmt("%.3f", t.drift_pct) +
         " %, scale error " + Fmt("%+.3f", t.scale_error_pct) + " %, rotation RMSE " +
         Fmt("%.3f", t.rotation_rmse_deg) + " deg\n";
  } else {
    s += "  trajectory  not given\n";
  }
  s += "  wrote       " + args.out_path + "\n";
  return s;
}

namespace {

// The completeness cells as an image, north (+y) up: black unseen, red a hole (seen, no vertex
// within the coverage radius), green covered.
cv::Mat CoverageImage(const CompletenessStats& c) {
  cv::Mat image(std::max(c.grid_ny, 1), std::max(c.grid_nx, 1), CV_8UC3, cv::Scalar::all(0));
  for (int j = 0; j < c.grid_ny; ++j) {
    for (int i = 0; i < c.grid_nx; ++i) {
      const CellCoverage state = c.cell_state[static_cast<size_t>(j) * c.grid_nx + i];
      cv::Vec3b& px = image.at<cv::Vec3b>(c.grid_ny - 1 - j, i);
      if (state == CellCoverage::kMissed) px = cv::Vec3b(0, 0, 230);
      if (state == CellCoverage::kCovered) px = cv::Vec3b(0, 190, 0);
    }
  }
  return image;
}

}  // namespace

EvalReport RunEvalCommand(const EvalCommandArgs& args, const EvalConfig& config) {
  std::error_code ec;
  if (!fs::is_directory(args.gt_dir, ec)) {
    throw InputError("--gt " + args.gt_dir + ": not a directory");
  }
  const HeightGrid grid = ReadHeightGrid(Required(args.gt_dir, "scene.yaml"));
  const std::vector<GtPose> gt_poses = ReadGtPoses(Required(args.gt_dir, "gt_poses.csv"));
  const StereoCalibration calibration = ReadStereoCalibration(Required(args.gt_dir, "calib.yaml"));
  const PlyData ply = ReadPly(args.mesh_path);
  std::vector<Eigen::Vector3d> vertices;
  vertices.reserve(ply.vertices.size());
  for (const PlyVertex& v : ply.vertices) vertices.emplace_back(v.x, v.y, v.z);
  if (vertices.empty()) spdlog::warn("{}: no vertices; accuracy is undefined", args.mesh_path);
  std::optional<std::vector<TrajectoryPose>> trajectory;
  if (!args.trajectory_path.empty()) trajectory = ReadTrajectory(args.trajectory_path);

  const EvalReport report = Evaluate(grid, gt_poses, calibration, vertices,
                                     trajectory ? &*trajectory : nullptr, config.eval);
  if (report.icp && !report.icp->converged) {
    spdlog::warn("icp did not converge in {} iterations", report.icp->iterations);
  }
  if (!args.coverage_path.empty())
    WriteImage(args.coverage_path, CoverageImage(report.completeness));
  WriteTextAtomically(args.out_path,
                      EvalReportToJson(report, args, config).dump(kJsonIndent) + "\n");
  std::cout << EvalSummary(report, args, config) << std::flush;
  return report;
}

}  // namespace reefmesh
