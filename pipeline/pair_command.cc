#include "pair_command.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <opencv2/imgproc.hpp>

#include "io/image_io.h"
#include "io/ply.h"
#include "reefmesh/version.h"
#include "util/atomic_file.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

cv::Mat ToBgr8(const cv::Mat& image) {
  cv::Mat out = image;
  if (out.depth() == CV_16U) out.convertTo(out, CV_8U, 1.0 / 257.0);
  if (out.channels() == 1) cv::cvtColor(out, out, cv::COLOR_GRAY2BGR);
  return out;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

nlohmann::json PairStatsJson(const PairResult& r) {
  nlohmann::json j;
  j["status"] = EnumToString(r.status);
  j["keypoints"] = {{"left", r.left.keypoints.size()}, {"right", r.right.keypoints.size()}};
  j["snow"] = {{"removed", r.snow_removed}, {"retried", r.snow_retried}};
  const VerticalAlignment& va = r.vertical_alignment;
  j["vertical_alignment"] = {{"status", EnumToString(va.status)},
                             {"candidates", va.candidates},
                             {"inliers", va.inliers},
                             {"offset_at_origin_px", va.row_offset.at_origin_px},
                             {"offset_per_x", va.row_offset.per_x},
                             {"offset_per_y", va.row_offset.per_y},
                             {"max_abs_offset_px", va.max_abs_offset_px},
                             {"residual_px", va.residual_px}};
  nlohmann::json stages = nlohmann::json::array();
  stages.push_back({{"name", "nearest"}, {"remaining", r.matching.counts.nearest}});
  stages.push_back({{"name", "ratio_test"}, {"remaining", r.matching.counts.after_ratio}});
  stages.push_back({{"name", "cross_check"}, {"remaining", r.matching.counts.after_cross}});
  stages.push_back({{"name", "outlier_rule"}, {"remaining", r.outlier_rule.kept.size()}});
  for (const FilterStage& s : r.filters.stages) {
    stages.push_back({{"name", s.name}, {"remaining", s.remaining}});
  }
  j["matches"] = {{"matched", r.matching.matches.size()},
                  {"after_outlier_rule", r.outlier_rule.kept.size()},
                  {"outlier_rule_mu", r.outlier_rule.mu},
                  {"after_filters", r.filters.num_kept()},
                  {"stages", stages}};
  if (!r.filters.subpixel.empty()) {
    // Why the sub-pixel stage dropped what it dropped: on hazy pairs it is the stage that loses
    // most, and the reasons call for different options.
    nlohmann::json subpixel = nlohmann::json::object();
    for (const auto& entry : EnumNames(SubpixelStatus{})) {
      if (entry.value == SubpixelStatus::kRefined) continue;
      int n = 0;
      for (size_t i = 0; i < r.filters.subpixel.size(); ++i) {
        n += r.filters.status[i] == MatchStatus::kSubpixel &&
             r.filters.subpixel[i].status == entry.value;
      }
      subpixel[entry.name] = n;
    }
    j["matches"]["subpixel_dropped"] = subpixel;
  }
  nlohmann::json rejected = nlohmann::json::object();
  for (const auto& entry : EnumNames(SubpixelStatus{})) {
    rejected[entry.value == SubpixelStatus::kRefined ? "off_prediction" : entry.name] =
        r.propagation.rejected[static_cast<size_t>(entry.value)];
  }
  j["propagation"] = {{"corners", r.propagation.corners},
                      {"predicted", r.propagation.predicted},
                      {"sgbm_predicted", r.propagation.sgbm_predicted},
                      {"sgbm_matches", r.propagation.sgbm_matches},
                      {"not_unique", r.propagation.not_unique},
                      {"rejected", rejected},
                      {"matches", r.propagation.matches.size()}};
  nlohmann::json smoothing = nlohmann::json::object();
  for (const auto& entry : EnumNames(SmoothingStatus{})) {
    smoothing[entry.name] = r.plane_smoothing.count(entry.value);
  }
  j["plane_smoothing"] = smoothing;
  nlohmann::json by_status = nlohmann::json::object();
  std::vector<double> errors;
  for (const auto& entry : EnumNames(PointStatus{})) {
    by_status[entry.name] = r.triangulation.count(entry.value);
  }
  std::vector<double> depths;
  for (const TriangulatedPoint& p : r.triangulation.points) {
    if (p.status != PointStatus::kValid) continue;
    errors.push_back(p.reprojection_error_px);
    depths.push_back(p.point_in_left[2]);
  }
  j["points"] = {{"triangulated", r.triangulation.points.size()},
                 {"valid", r.num_valid_points()},
                 {"by_status", by_status},
                 {"median_reprojection_error_px", Median(errors)},
                 {"median_depth_m", Median(depths)}};
  j["mesh"] = {{"faces", r.mesh.faces.size()},
               {"delaunay_triangles", r.mesh.num_delaunay_triangles},
               {"dropped_long_edge", r.mesh.dropped_long_edge},
               {"dropped_relative_edge", r.mesh.dropped_relative_edge},
               {"dropped_steep", r.mesh.dropped_steep}};
  const PairTimings& t = r.timings;
  j["time_ms"] = {{"enhance", t.enhance_ms},
                  {"detect", t.detect_ms},
                  {"match", t.match_ms},
                  {"filter", t.filter_ms},
                  {"propagate", t.propagate_ms},
                  {"smooth", t.smooth_ms},
                  {"triangulate", t.triangulate_ms},
                  {"mesh", t.mesh_ms}};
  return j;
}

cv::Mat DrawPairMatches(const cv::Mat& left, const cv::Mat& right, const PairResult& r) {
  const cv::Mat l = ToBgr8(left), rt = ToBgr8(right);
  cv::Mat canvas(std::max(l.rows, rt.rows), l.cols + rt.cols, CV_8UC3, cv::Scalar::all(0));
  l.copyTo(canvas(cv::Rect(0, 0, l.cols, l.rows)));
  rt.copyTo(canvas(cv::Rect(l.cols, 0, rt.cols, rt.rows)));
  std::vector<bool> kept(r.matching.matches.size(), false);
  if (r.status == PairStatus::kUncalibrated) {
    for (int k : r.filters.kept_indices()) kept[r.filtered_match[k]] = true;
  } else {
    for (size_t i = 0; i < r.triangulated_match.size(); ++i) {
      if (r.triangulation.points[i].status == PointStatus::kValid)
        if (r.triangulated_match[i] >= 0) kept[r.triangulated_match[i]] = true;
    }
  }
  const cv::Point2f offset(static_cast<float>(l.cols), 0.f);
  // Dropped first so that kept matches stay visible on top.
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t i = 0; i < r.matching.matches.size(); ++i) {
      if (kept[i] != (pass == 1)) continue;
      const cv::DMatch& m = r.matching.matches[i];
      const cv::Scalar color = kept[i] ? cv::Scalar(0, 220, 0) : cv::Scalar(0, 0, 230);
      cv::line(canvas, r.left.keypoints[m.queryIdx].pt, r.right.keypoints[m.trainIdx].pt + offset,
               color, 1, cv::LINE_AA);
    }
  }
  return canvas;
}

void WritePairGeometry(const std::string& out_dir, const PairResult& r) {
  std::vector<PlyVertex> vertices;
  std::vector<int> vertex_of(r.triangulation.points.size(), -1);
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    if (p.status != PointStatus::kValid) continue;
    vertex_of[i] = static_cast<int>(vertices.size());
    const cv::Vec3b c = r.colors[i];
    vertices.push_back({static_cast<float>(p.point_in_left[0]),
                        static_cast<float>(p.point_in_left[1]),
                        static_cast<float>(p.point_in_left[2]), c[2], c[1], c[0],
                        static_cast<float>(p.reprojection_error_px)});
  }
  std::vector<PlyFace> faces;
  for (const auto& f : r.mesh.faces) {
    const PlyFace g{vertex_of[f[0]], vertex_of[f[1]], vertex_of[f[2]]};
    if (g[0] >= 0 && g[1] >= 0 && g[2] >= 0) faces.push_back(g);
  }
  WritePointsPly((fs::path(out_dir) / "points.ply").string(), vertices);
  WriteMeshPly((fs::path(out_dir) / "mesh.ply").string(), vertices, faces);
}

PairStatus RunPairCommand(const PairCommandArgs& args, const Config& config) {
  using Clock = std::chrono::steady_clock;
  const auto ms_since = [](Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  const Clock::time_point t_start = Clock::now();
  const cv::Mat left = ReadImage(args.left_path, "--left");
  const cv::Mat right = ReadImage(args.right_path, "--right");
  StereoCalibration calibration;
  const bool calibrated = !args.calib_path.empty();
  if (calibrated) calibration = ReadStereoCalibration(args.calib_path);

  const double read_ms = ms_since(t_start);
  std::error_code ec;
  fs::create_directories(args.out_dir, ec);
  if (ec)
    throw ProcessingError("cannot create output folder " + args.out_dir + ": " + ec.message());

  const PairResult result =
      ReconstructPair(left, right, calibrated ? &calibration : nullptr, config.pair);

  nlohmann::json stats = PairStatsJson(result);
  stats["software"] = {{"name", "reefmesh"}, {"version", kVersion}};
  stats["inputs"] = {
      {"left", args.left_path}, {"right", args.right_path}, {"calib", args.calib_path}};
  stats["image_size"] = {left.cols, left.rows};
  stats["options"] = ConfigToJson(config);

  const Clock::time_point t_write = Clock::now();
  if (calibrated && result.num_valid_points() > 0) WritePairGeometry(args.out_dir, result);
  WriteImage((fs::path(args.out_dir) / "matches.png").string(),
             DrawPairMatches(left, right, result));
  // From reading the images to the last output before stats.json (process start-up excluded).
  stats["time_ms"]["read"] = read_ms;
  stats["time_ms"]["write"] = ms_since(t_write);
  stats["time_ms"]["total"] = ms_since(t_start);
  WriteTextAtomically((fs::path(args.out_dir) / "stats.json").string(), stats.dump(2) + "\n");

  const auto& m = stats["matches"];
  spdlog::info("keypoints {} / {}, matches {}, after the paper's rule {}, after filters {}",
               result.left.keypoints.size(), result.right.keypoints.size(), m["matched"].get<int>(),
               m["after_outlier_rule"].get<int>(), m["after_filters"].get<int>());
  if (!calibrated) {
    spdlog::warn(
        "no --calib given: wrote matches.png and stats.json only; metric points and a "
        "mesh need a stereo calibration");
  } else if (result.num_valid_points() > 0) {
    spdlog::info("valid points {}, mesh faces {}; wrote {}/points.ply, mesh.ply",
                 result.num_valid_points(), result.mesh.faces.size(), args.out_dir);
  }
  return result.status;
}

}  // namespace reefmesh
