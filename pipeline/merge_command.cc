#include "merge_command.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>

#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/ply.h"
#include "map_outputs.h"
#include "pair_checkpoint.h"
#include "reefmesh/version.h"
#include "sfm/segment_alignment.h"
#include "util/atomic_file.h"

namespace reefmesh {
namespace fs = std::filesystem;
namespace {

constexpr double kInfinity = std::numeric_limits<double>::infinity();

// One segment run as merge reads it from its folder.
struct SegmentRun {
  std::string dir;
  double start_s = 0;                  // segment start on the left clock (0: a whole run)
  double covered_until_s = kInfinity;  // END + overlap (infinite: to the end of the dive)
  nlohmann::json segment;              // run.json "segment" (null for a whole run)
  std::string left_input, calib_path;
  int map_segments = 1;                      // a run that lost tracking has more
  std::vector<TrajectoryPose> trajectory;    // the run's main map, in order
  std::map<int64_t, int64_t> pair_of_frame;  // left frame -> pair index (pairs.csv)

  double first_time_s() const { return trajectory.front().timestamp_s.value_or(0); }
  double last_time_s() const { return trajectory.back().timestamp_s.value_or(0); }
  std::string CheckpointPath(int64_t left_frame) const {
    const auto it = pair_of_frame.find(left_frame);
    if (it == pair_of_frame.end()) {
      throw InputError(dir + ": trajectory frame " + std::to_string(left_frame) +
                       " is not in pairs.csv");
    }
    return (fs::path(dir) / "pairs" / std::to_string(it->second) / "map_input.bin").string();
  }
};

Eigen::Isometry3d ToIsometry(const cv::Matx44d& m) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = m(r, c);
    t.translation()[r] = m(r, 3);
  }
  return t;
}

cv::Matx44d ToMatx(const Eigen::Isometry3d& t) {
  cv::Matx44d m = cv::Matx44d::eye();
  const Eigen::Matrix4d e = t.matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) m(r, c) = e(r, c);
  return m;
}

nlohmann::json MatrixJson(const Eigen::Isometry3d& t) {
  nlohmann::json rows = nlohmann::json::array();
  const Eigen::Matrix4d e = t.matrix();
  for (int r = 0; r < 4; ++r) rows.push_back({e(r, 0), e(r, 1), e(r, 2), e(r, 3)});
  return rows;
}

std::vector<std::string> SplitCsv(const std::string& line) {
  std::vector<std::string> fields;
  std::stringstream s(line);
  for (std::string f; std::getline(s, f, ',');) fields.push_back(f);
  return fields;
}

// pair_index and left_frame of every row of pairs.csv.
std::map<int64_t, int64_t> ReadPairFrames(const fs::path& csv) {
  std::ifstream in(csv);
  if (!in) throw InputError(csv.string() + ": missing (not a reefmesh run folder?)");
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = SplitCsv(line);
  const auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end()) throw InputError(csv.string() + ": no column " + name);
    return static_cast<size_t>(it - header.begin());
  };
  const size_t pair_col = column("pair_index"), frame_col = column("left_frame");
  std::map<int64_t, int64_t> pairs;
  for (int row = 2; std::getline(in, line); ++row) {
    const std::vector<std::string> f = SplitCsv(line);
    try {
      pairs[std::stoll(f.at(frame_col))] = std::stoll(f.at(pair_col));
    } catch (const std::exception&) {
      throw InputError(csv.string() + ":" + std::to_string(row) + ": bad row");
    }
  }
  return pairs;
}

SegmentRun ReadSegmentRun(const std::string& dir) {
  SegmentRun run;
  run.dir = dir;
  const fs::path run_json = fs::path(dir) / "run.json";
  std::ifstream in(run_json);
  if (!in) throw InputError(run_json.string() + ": missing (not a finished reefmesh run folder?)");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
    if (j.value("status", "") != "complete") {
      throw InputError(run_json.string() + ": the run is not complete (status " +
                       j.value("status", "?") + "); finish it first (run the same command again)");
    }
    run.segment = j.value("segment", nlohmann::json());
    if (run.segment.is_object()) {
      run.start_s = run.segment.at("start_s").get<double>();
      const nlohmann::json& until = run.segment.at("covered_until_s");
      run.covered_until_s = until.is_null() ? kInfinity : until.get<double>();
    }
    run.left_input = j.at("inputs").at("left").dump();
    run.calib_path = j.at("inputs").at("calib").get<std::string>();
    run.map_segments = static_cast<int>(j.at("map").at("segments").size());
  } catch (const nlohmann::json::exception& e) {
    throw InputError(run_json.string() + ": unreadable run record (" + e.what() + ")");
  }
  const fs::path trajectory = fs::path(dir) / "trajectory.txt";
  if (!fs::exists(trajectory))
    throw InputError(trajectory.string() + ": missing (the run mapped no pair)");
  run.trajectory = ReadTrajectory(trajectory.string());
  for (const TrajectoryPose& p : run.trajectory) {
    if (!p.left_frame || !p.timestamp_s) {
      throw InputError(trajectory.string() +
                       ": every line needs a left frame index and a timestamp");
    }
  }
  run.pair_of_frame = ReadPairFrames(fs::path(dir) / "pairs.csv");
  return run;
}

// The registered pairs of a run whose time lies in [lo, hi], with their checkpoints.
struct OverlapPairs {
  std::vector<PairObservation> observations;
  std::vector<PosedPair> posed;
};

OverlapPairs LoadOverlap(const SegmentRun& run, double lo, double hi) {
  OverlapPairs o;
  std::vector<Eigen::Isometry3d> poses;
  for (const TrajectoryPose& p : run.trajectory) {
    if (*p.timestamp_s < lo - kSeekTimeTolerance_s || *p.timestamp_s > hi + kSeekTimeTolerance_s)
      continue;
    o.observations.push_back(ReadPairCheckpoint(run.CheckpointPath(*p.left_frame)));
    poses.push_back(ToIsometry(p.recon_from_left));
  }
  for (size_t i = 0; i < poses.size(); ++i) o.posed.push_back({&o.observations[i], poses[i]});
  return o;
}

nlohmann::json FiniteOrNull(double x) {
  return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
}

// One pair of the merged trajectory: which segment it comes from and its merged pose.
struct MergedPair {
  int segment = 0;
  TrajectoryPose pose;
};

// Fuses a group's surface into a new height map and writes its outputs.
nlohmann::json WriteGroup(const fs::path& dir, const std::vector<SegmentRun>& runs,
                          const std::vector<int>& members,
                          const std::vector<Eigen::Isometry3d>& world_from_segment,
                          const std::vector<MergedPair>& pairs, const Config& config) {
  fs::create_directories(dir);
  // Plane of the height map: as a run fits it, through the first pair's stereo points.
  const MergedPair& first = pairs.front();
  const PairObservation origin =
      ReadPairCheckpoint(runs[first.segment].CheckpointPath(*first.pose.left_frame));
  const Eigen::Isometry3d world_from_origin = ToIsometry(first.pose.recon_from_left);
  std::vector<Eigen::Vector3d> origin_points;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const cv::Vec3d& p : origin.point_in_left) {
    origin_points.push_back(world_from_origin * Eigen::Vector3d(p[0], p[1], p[2]));
    mean += origin_points.back();
  }
  if (origin_points.size() < 3) {
    throw InputError(runs[first.segment].dir +
                     ": the first pair has too few stereo points for a seafloor plane");
  }
  mean /= static_cast<double>(origin_points.size());
  HeightMap surface(FitPlaneFrame(origin_points, world_from_origin.translation() - mean),
                    config.map.fusion);

  if (config.merge.surface == MergeSurface::kPairPoints) {
    for (const MergedPair& m : pairs) {
      const PairObservation obs =
          ReadPairCheckpoint(runs[m.segment].CheckpointPath(*m.pose.left_frame));
      const Eigen::Isometry3d world_from_left = ToIsometry(m.pose.recon_from_left);
      for (size_t i = 0; i < obs.point_in_left.size(); ++i) {
        const cv::Vec3d& p = obs.point_in_left[i];
        surface.Add(world_from_left * Eigen::Vector3d(p[0], p[1], p[2]), obs.colors[i],
                    config.map.landmark_weight);
      }
      if (config.map.dense_weight > 0) {
        for (size_t i = 0; i < obs.dense_in_left.size(); ++i) {
          const cv::Vec3f& p = obs.dense_in_left[i];
          surface.Add(world_from_left * Eigen::Vector3d(p[0], p[1], p[2]), obs.dense_colors[i],
                      config.map.dense_weight);
        }
      }
    }
  } else {
    for (int k : members) {
      const PlyData mesh = ReadPly((fs::path(runs[k].dir) / "mesh.ply").string());
      for (const PlyVertex& v : mesh.vertices) {
        // Each vertex is one confirmed cell of its segment: one cell's weight keeps it a vertex.
        surface.Add(world_from_segment[k] * Eigen::Vector3d(v.x, v.y, v.z),
                    cv::Vec3b(v.b, v.g, v.r), config.map.fusion.min_cell_weight);
      }
    }
  }
  surface.UpdateMesh();

  MapProducts products;
  products.mesh = surface.Mesh();
  products.fusion = surface.Stats();
  for (const MergedPair& m : pairs) products.trajectory.push_back(m.pose);
  for (int k : members) {
    const fs::path points = fs::path(runs[k].dir) / "points.ply";
    if (!fs::exists(points)) continue;
    for (PlyVertex v : ReadPly(points.string()).vertices) {
      const Eigen::Vector3d p = world_from_segment[k] * Eigen::Vector3d(v.x, v.y, v.z);
      v.x = static_cast<float>(p.x());
      v.y = static_cast<float>(p.y());
      v.z = static_cast<float>(p.z());
      products.points.push_back(v);
    }
  }
  return WriteMapProducts(dir.string(), products, config);
}

}  // namespace

MergeSummary MergeSegments(const MergeCommandArgs& args, const Config& config) {
  const auto wall_start = std::chrono::steady_clock::now();
  if (args.segment_dirs.empty()) throw InputError("merge: no segment folders given");
  std::vector<SegmentRun> runs;
  for (const std::string& dir : args.segment_dirs) runs.push_back(ReadSegmentRun(dir));
  std::stable_sort(runs.begin(), runs.end(), [](const SegmentRun& a, const SegmentRun& b) {
    return a.start_s != b.start_s ? a.start_s < b.start_s : a.first_time_s() < b.first_time_s();
  });
  for (const SegmentRun& r : runs) {
    if (r.left_input != runs.front().left_input) {
      spdlog::warn("{} was run on other videos ({}) than {} ({})", r.dir, r.left_input,
                   runs.front().dir, runs.front().left_input);
    }
    if (r.map_segments > 1) {
      spdlog::warn(
          "{}: tracking was lost in that run; only its main map (not its segments/) is merged",
          r.dir);
    }
  }
  std::error_code ec;
  fs::create_directories(args.out_dir, ec);
  if (ec) throw ProcessingError("cannot create folder " + args.out_dir + ": " + ec.message());

  StereoCalibration calibration;
  if (config.merge.alignment.method == SegmentAlignmentMethod::kPnp) {
    calibration =
        ReadStereoCalibration(args.calib_path.empty() ? runs.front().calib_path : args.calib_path);
  }

  const int n = static_cast<int>(runs.size());
  std::vector<Eigen::Isometry3d> world_from_segment(n, Eigen::Isometry3d::Identity());
  std::vector<int> group(n, 0);
  std::vector<double> take_from(n, -kInfinity), take_until(n, kInfinity);  // each pair once
  nlohmann::json joins = nlohmann::json::array();
  MergeSummary summary;
  summary.segments = n;
  for (int k = 1; k < n; ++k) {
    const SegmentRun& earlier = runs[k - 1];
    const SegmentRun& later = runs[k];
    // The stretch both runs covered.
    const double lo = std::max(later.start_s, earlier.start_s);
    const double hi = std::min(earlier.covered_until_s, later.covered_until_s);
    const OverlapPairs e = LoadOverlap(earlier, lo, hi);
    const OverlapPairs l = LoadOverlap(later, lo, hi);
    const SegmentAlignment a = AlignSegments(e.posed, l.posed, calibration, config.merge.alignment);
    const bool joined = a.status == SegmentAlignmentStatus::kOk;
    // Cut in the middle of the overlap as the pairs span it.
    const double pairs_lo = std::max(lo, later.first_time_s());
    const double pairs_hi = std::min(hi, earlier.last_time_s());
    const double cut = 0.5 * (pairs_lo + pairs_hi);
    if (joined) {
      group[k] = group[k - 1];
      world_from_segment[k] = world_from_segment[k - 1] * a.earlier_from_later;
      take_until[k - 1] = cut;
      take_from[k] = cut;
    } else {
      group[k] = group[k - 1] + 1;
      ++summary.failed_joins;
      spdlog::warn(
          "segment {} ({}) could not be registered to segment {} ({}): {} ({} matches, {} inliers, "
          "{} "
          "needed); it stays in its own frame under {}/segments/",
          k, later.dir, k - 1, earlier.dir, EnumToString(a.status), a.matches, a.inliers,
          config.merge.alignment.min_inliers, args.out_dir);
    }
    spdlog::info(
        "join {} -> {}: overlap {:.2f}-{:.2f} s, {}+{} pairs, {} matches, {} inliers, rms {:.2f} "
        "mm: {}",
        k - 1, k, lo, std::isfinite(hi) ? hi : later.last_time_s(), a.pairs_earlier, a.pairs_later,
        a.matches, a.inliers, 1e3 * a.rms_m, EnumToString(a.status));
    joins.push_back({{"earlier", k - 1},
                     {"later", k},
                     {"status", EnumToString(a.status)},
                     {"joined", joined},
                     {"method", EnumToString(config.merge.alignment.method)},
                     {"overlap_start_s", lo},
                     {"overlap_end_s", FiniteOrNull(hi)},
                     {"cut_s", joined ? nlohmann::json(cut) : nlohmann::json(nullptr)},
                     {"pairs_earlier", a.pairs_earlier},
                     {"pairs_later", a.pairs_later},
                     {"pair_matchings", a.pair_matchings},
                     {"descriptor_matches", a.matches},
                     {"inliers", a.inliers},
                     {"rms_m", a.rms_m},
                     {"rms_px", a.rms_px},
                     {"earlier_from_later", MatrixJson(a.earlier_from_later)}});
  }
  summary.groups = group.back() + 1;

  nlohmann::json groups = nlohmann::json::array();
  for (int g = 0; g < summary.groups; ++g) {
    std::vector<int> members;
    for (int k = 0; k < n; ++k) {
      if (group[k] == g) members.push_back(k);
    }
    std::vector<MergedPair> pairs;
    for (int k : members) {
      for (const TrajectoryPose& p : runs[k].trajectory) {
        const double t = *p.timestamp_s;
        if (t < take_from[k] || t >= take_until[k]) continue;
        MergedPair m{k, p};
        m.pose.recon_from_left = ToMatx(world_from_segment[k] * ToIsometry(p.recon_from_left));
        pairs.push_back(m);
      }
    }
    std::stable_sort(pairs.begin(), pairs.end(), [](const MergedPair& a, const MergedPair& b) {
      return *a.pose.left_frame < *b.pose.left_frame;
    });
    const std::string folder = g == 0 ? "." : "segments/" + std::to_string(members.front());
    nlohmann::json s = WriteGroup(fs::path(args.out_dir) / folder, runs, members,
                                  world_from_segment, pairs, config);
    s["folder"] = folder;
    s["segments"] = members;
    s["frame"] = "left camera of the first pair of segment " + std::to_string(members.front()) +
                 " (" + runs[members.front()].dir + "), OpenCV axes, metres";
    groups.push_back(s);
  }

  nlohmann::json segments = nlohmann::json::array();
  for (int k = 0; k < n; ++k) {
    segments.push_back({{"dir", runs[k].dir},
                        {"segment", runs[k].segment},
                        {"pairs", runs[k].trajectory.size()},
                        {"first_time_s", runs[k].first_time_s()},
                        {"last_time_s", runs[k].last_time_s()},
                        {"group", group[k]},
                        {"world_from_segment", MatrixJson(world_from_segment[k])}});
  }
  nlohmann::json merge;
  merge["status"] = summary.failed_joins == 0 ? "complete" : "partial";
  merge["software"] = {{"name", "reefmesh"}, {"version", kVersion}};
  merge["segments"] = segments;
  merge["joins"] = joins;
  merge["groups"] = groups;
  merge["note"] =
      summary.failed_joins == 0
          ? "every segment is in the frame of segment 0"
          : "some joins failed: each group after the first is in its own frame under segments/<k>/";
  merge["wall_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  merge["options"] = ConfigToJson(config);
  WriteTextAtomically((fs::path(args.out_dir) / "merge.json").string(), merge.dump(2) + "\n");
  spdlog::info("merged {} segments into {} ({} group{}), {} pairs; wrote {}", n, args.out_dir,
               summary.groups, summary.groups == 1 ? "" : "s", groups[0].value("pairs", 0),
               args.out_dir);
  return summary;
}

}  // namespace reefmesh
