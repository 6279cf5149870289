#include "run_command.h"

#include <malloc.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <tbb/flow_graph.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "dive_source.h"
#include "geometry/dense_stereo.h"
#include "geometry/motion_stereo.h"
#include "io/dive_gt.h"
#include "io/image_io.h"
#include "io/ply.h"
#include "map_outputs.h"
#include "pair_checkpoint.h"
#include "pair_command.h"
#include "progress.h"
#include "reefmesh/version.h"
#include "thread_limit.h"
#include "util/atomic_file.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

// Set by the signal handler; read by the graph's source. Lock-free atomics are async-signal-safe.
std::atomic<bool> g_interrupt_requested{false};

extern "C" void OnInterruptSignal(int) { g_interrupt_requested.store(true); }

double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return usage.ru_maxrss / 1024.0;  // Linux reports kilobytes
}

const char* kCsvHeader =
    "pair_index,left_frame,right_frame,left_time_s,sharpness_left,sharpness_right,overlap_prev,"
    "status,matches,points,keypoints_left,keypoints_right,after_outlier_rule,after_filters,"
    "mesh_faces,segment,registration,landmark_matches,inliers";

// What the sink needs of a reconstructed pair (images are dropped as early as possible).
struct PairOutcome {
  int64_t pair_index = 0;
  nlohmann::json row;             // the pairs.csv row, also pairs/<i>/row.json
  nlohmann::json stats;           // pairs/<i>/stats.json (empty when resumed)
  std::vector<PlyVertex> points;  // valid points in the pair's left camera frame
  PairObservation observation;    // the map's input (also pairs/<i>/map_input.bin)
  PairRegistration registration;  // set by the map stage
  PairTimings timings;
  double dense_ms = 0;
  bool resumed = false;
};

std::string PairDir(const std::string& out_dir, int64_t index) {
  return (fs::path(out_dir) / "pairs" / std::to_string(index)).string();
}

std::string CsvLine(const nlohmann::json& r) {
  std::ostringstream s;
  s << r["pair_index"] << ',' << r["left_frame"] << ',' << r["right_frame"] << ','
    << r["left_time_s"].get<double>() << ',' << r["sharpness_left"].get<double>() << ','
    << r["sharpness_right"].get<double>() << ',' << r["overlap_prev"].get<double>() << ','
    << r["status"].get<std::string>() << ',' << r["matches"] << ',' << r["points"] << ','
    << r["keypoints_left"] << ',' << r["keypoints_right"] << ',' << r["after_outlier_rule"] << ','
    << r["after_filters"] << ',' << r["mesh_faces"] << ',' << r["segment"] << ','
    << r["registration"].get<std::string>() << ',' << r["landmark_matches"] << ',' << r["inliers"];
  return s.str();
}

nlohmann::json RowFor(const StereoPairItem& item) {
  return {{"pair_index", item.pair_index},
          {"left_frame", item.left_frame},
          {"right_frame", item.right_frame},
          {"left_time_s", item.left_time_s},
          {"sharpness_left", item.selection.sharpness_left},
          {"sharpness_right", item.selection.sharpness_right},
          {"overlap_prev", item.selection.overlap_prev}};
}

// A finished pair from an earlier run of the same dive, if its row matches this selection.
std::optional<nlohmann::json> ResumedRow(const std::string& out_dir, const StereoPairItem& item) {
  const fs::path row_path = fs::path(PairDir(out_dir, item.pair_index)) / "row.json";
  std::ifstream in(row_path);
  if (!in) return std::nullopt;
  try {
    nlohmann::json row = nlohmann::json::parse(in);
    if (row.at("left_frame") == item.left_frame && row.at("right_frame") == item.right_frame)
      return row;
  } catch (const std::exception&) {
  }
  return std::nullopt;  // unreadable or from other inputs: recompute
}

// The map's input from a reconstructed pair: its valid points with image positions and left
// descriptors, and dense points when enabled.
PairObservation ObservationFor(const StereoPairItem& item, const PairResult& r) {
  PairObservation obs;
  obs.pair_index = item.pair_index;
  obs.left_frame = item.left_frame;
  obs.left_time_s = item.left_time_s;
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    // Registration needs each point's descriptor, which propagated points lack.
    if (p.status != PointStatus::kValid || r.triangulated_match[i] < 0) continue;
    obs.left_px.push_back(r.left_px[i]);
    obs.right_px.push_back(r.right_px[i]);
    obs.point_in_left.push_back(p.point_in_left);
    obs.colors.push_back(r.colors[i]);
    obs.point_keypoint.push_back(r.matching.matches[r.triangulated_match[i]].queryIdx);
  }
  for (const cv::KeyPoint& k : r.left.keypoints) {
    obs.keypoints_px.push_back(k.pt);
    obs.keypoint_response.push_back(k.response);
    const cv::Point px(std::clamp(cvRound(k.pt.x), 0, item.left.cols - 1),
                       std::clamp(cvRound(k.pt.y), 0, item.left.rows - 1));
    obs.keypoint_colors.push_back(item.left.type() == CV_8UC3 ? item.left.at<cv::Vec3b>(px)
                                  : item.left.type() == CV_8UC1
                                      ? cv::Vec3b::all(item.left.at<uchar>(px))
                                      : cv::Vec3b::all(128));
  }
  obs.keypoint_descriptors = r.left.descriptors;
  return obs;
}

// Writes DIR/pairs.csv (atomically) with one line per row so far.
void WritePairsCsv(const std::string& out_dir, const std::vector<nlohmann::json>& rows) {
  std::string csv = std::string(kCsvHeader) + "\n";
  for (const auto& r : rows) csv += CsvLine(r) + "\n";
  WriteTextAtomically((fs::path(out_dir) / "pairs.csv").string(), csv);
}

std::string CheckpointPath(const std::string& out_dir, int64_t index) {
  return PairDir(out_dir, index) + "/map_input.bin";
}

// Dense matchers: one for clear pairs, one for pairs reconstructed with snow suppressed.
struct DenseMatchers {
  std::unique_ptr<DenseStereo> clear, snow;
};

PairOutcome Reconstruct(StereoPairItem item, const StereoCalibration& calib,
                        const PairRectifier& rectifier, const DenseMatchers& matchers,
                        const Config& config, const std::string& out_dir) {
  PairOutcome o;
  o.pair_index = item.pair_index;
  if (auto row = ResumedRow(out_dir, item)) {
    try {
      o.observation = ReadPairCheckpoint(CheckpointPath(out_dir, item.pair_index));
      o.row = *row;
      o.resumed = true;
      return o;
    } catch (const InputError&) {
      // A pair finished by an older version or a damaged checkpoint: recompute it.
    }
  }
  const PairResult r = ReconstructPair(item.left, item.right, &calib, config.pair, &rectifier);
  o.timings = r.timings;
  o.stats = PairStatsJson(r);
  o.row = RowFor(item);
  o.row["status"] = EnumToString(r.status);
  o.row["matches"] = r.matching.matches.size();
  o.row["points"] = r.num_valid_points();
  o.row["keypoints_left"] = r.left.keypoints.size();
  o.row["keypoints_right"] = r.right.keypoints.size();
  o.row["after_outlier_rule"] = r.outlier_rule.kept.size();
  o.row["after_filters"] = r.filters.num_kept();
  o.row["mesh_faces"] = r.mesh.faces.size();
  o.row["snow_removed"] = r.snow_removed;
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    if (p.status != PointStatus::kValid) continue;
    const cv::Vec3b c = r.colors[i];
    o.points.push_back({static_cast<float>(p.point_in_left[0]),
                        static_cast<float>(p.point_in_left[1]),
                        static_cast<float>(p.point_in_left[2]), c[2], c[1], c[0],
                        static_cast<float>(p.reprojection_error_px)});
  }
  o.observation = ObservationFor(item, r);
  const DenseStereo* dense = r.snow_removed ? matchers.snow.get() : matchers.clear.get();
  if (dense && r.status == PairStatus::kOk) {
    const auto start = std::chrono::steady_clock::now();
    // Dense and motion stereo match the images the pair's points came from (snow or not).
    const cv::Mat& left_enhanced = r.left_enhanced;
    std::vector<cv::Vec3d> points_in_left;
    for (const TriangulatedPoint& p : r.triangulation.points) {
      if (p.status == PointStatus::kValid) points_in_left.push_back(p.point_in_left);
    }
    const RowOffset row_offset =
        r.vertical_alignment.applied() ? r.vertical_alignment.row_offset : RowOffset{};
    const DensePoints d =
        dense->Compute(left_enhanced, r.right_enhanced, item.left, points_in_left, row_offset);
    if (config.map.motion_stereo.enabled) {
      // Small copies of the left image for the map's motion stereo against the next pair.
      const cv::Size size = MotionStereoSize(item.left.size(), config.map.motion_stereo);
      cv::resize(left_enhanced, o.observation.motion_gray, size, 0, 0, cv::INTER_AREA);
      cv::resize(item.left, o.observation.motion_color, size, 0, 0, cv::INTER_AREA);
    }
    o.observation.dense_in_left = d.points_in_left;
    o.row["dense_unsupported_px"] = d.unsupported_px;
    o.observation.dense_colors = d.colors;
    // Depth for every keypoint, so that registration can use all of them, not only the few that
    // survive stereo matching; the stereo points keep their own triangulation.
    o.observation.keypoint_in_left = dense->PointsAtLeftPixels(d, o.observation.keypoints_px);
    for (size_t i = 0; i < o.observation.size(); ++i) {
      o.observation.keypoint_in_left[o.observation.point_keypoint[i]] =
          cv::Vec3f(o.observation.point_in_left[i]);
    }
    o.dense_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  // Propagated points have no descriptor for registration; they join the fusion like dense ones
  // (six map dives: median 4.69 -> 4.66 mm, docs/pair.md).
  for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
    const TriangulatedPoint& p = r.triangulation.points[i];
    if (p.status != PointStatus::kValid || r.triangulated_match[i] >= 0) continue;
    o.observation.dense_in_left.push_back(cv::Vec3f(p.point_in_left));
    o.observation.dense_colors.push_back(r.colors[i]);
  }
  o.row["dense_points"] = o.observation.dense_in_left.size();
  return o;
}

void EnsureDir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw ProcessingError("cannot create folder " + dir.string() + ": " + ec.message());
}

// The left video time a run covers: the whole dive, or a segment with its overlap.
TimeSpan CoveredSpan(const RunCommandArgs& args, const Config& config) {
  if (!args.segment) return {};
  return {args.segment->start_s, args.segment->end_s + config.run.segment_overlap_s};
}

const char* SeekMethodName(SeekMethod m) {
  switch (m) {
    case SeekMethod::kNone:
      return "none";
    case SeekMethod::kKeyframe:
      return "keyframe";
    case SeekMethod::kDecode:
      return "decode";
  }
  return "?";
}

// run.json's record of a segment run (null for a whole dive), which `reefmesh merge` reads.
nlohmann::json SegmentJson(const RunCommandArgs& args, const Config& config,
                           const DiveSource& source) {
  if (!args.segment) return nullptr;
  const auto finite_or_null = [](double x) {
    return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr);
  };
  return {{"start_s", args.segment->start_s},
          {"end_s", finite_or_null(args.segment->end_s)},
          {"overlap_s", config.run.segment_overlap_s},
          {"covered_until_s", finite_or_null(source.span().end_s)},
          {"left_seek", SeekMethodName(source.left_seek())},
          {"right_seek", SeekMethodName(source.right_seek())}};
}

std::shared_ptr<spdlog::logger> OpenRunLog(const std::string& out_dir) {
  auto file =
      std::make_shared<spdlog::sinks::basic_file_sink_mt>((fs::path(out_dir) / "run.log").string());
  auto log = std::make_shared<spdlog::logger>("run", file);
  log->set_pattern("[%Y-%m-%d %H:%M:%S.%e] %l %v");
  log->flush_on(spdlog::level::info);
  return log;
}

}  // namespace

TimeSpan ParseSegmentSpec(const std::string& text) {
  const size_t colon = text.find(':');
  const auto fail = [&](const std::string& why) {
    return InputError("--segment " + text + ": " + why +
                      " (expected START:END or START:, seconds)");
  };
  if (colon == std::string::npos) throw fail("no ':'");
  const auto number = [&](const std::string& part) {
    size_t used = 0;
    double x = 0;
    try {
      x = std::stod(part, &used);
    } catch (const std::exception&) {
      throw fail("'" + part + "' is not a number");
    }
    if (used != part.size() || !std::isfinite(x)) throw fail("'" + part + "' is not a number");
    return x;
  };
  TimeSpan span;
  span.start_s = number(text.substr(0, colon));
  const std::string end = text.substr(colon + 1);
  if (!end.empty()) span.end_s = number(end);
  if (span.start_s < 0) throw fail("START must be >= 0");
  if (span.end_s <= span.start_s) throw fail("END must be greater than START");
  return span;
}

void InstallInterruptHandlers() {
  std::signal(SIGINT, OnInterruptSignal);
  std::signal(SIGTERM, OnInterruptSignal);
}

RunStatus RunDive(const RunCommandArgs& args, const Config& config) {
  const auto wall_start = std::chrono::steady_clock::now();
  const int threads =
      config.run.threads > 0 ? config.run.threads : tbb::this_task_arena::max_concurrency();
  // Decoding, sync and every stage's OpenCV loops included.
  const ThreadLimit thread_limit(threads);
  const StereoCalibration calib = ReadStereoCalibration(args.calib_path);
  const TimeSpan covered = CoveredSpan(args, config);
  DiveSource source(args.left_chapters, args.right_chapters, calib, config.video, config.sync,
                    config.select, covered);
  EnsureDir(fs::path(args.out_dir) / "pairs");
  // A run killed mid-write (kill -9) leaves temporaries beside the files it was writing.
  const int stale_temporaries = RemoveStaleTemporaries(args.out_dir);
  auto log = OpenRunLog(args.out_dir);
  if (stale_temporaries > 0) {
    log->info("removed {} temporary files of an interrupted run", stale_temporaries);
  }
  log->info("reefmesh {} run: left {} right {} calib {}", kVersion, args.left_chapters.front(),
            args.right_chapters.front(), args.calib_path);
  if (args.segment) {
    log->info("segment: {}", SegmentJson(args, config, source).dump());
    spdlog::info(
        "segment {:.3f} s to {} (+{} s overlap); left reader seek: {}, right: {}", covered.start_s,
        std::isfinite(args.segment->end_s) ? std::to_string(args.segment->end_s) + " s" : "the end",
        config.run.segment_overlap_s, SeekMethodName(source.left_seek()),
        SeekMethodName(source.right_seek()));
  }
  log->info("sync: {}", source.sync().ToJson().dump());
  spdlog::info("sync: right camera offset {} frames ({}), confidence {:.2f}",
               source.sync().offset_frames, EnumToString(source.sync().method),
               source.sync().confidence);

  const StereoRig rig(calib, config.pair.rectification);
  const PairRectifier rectifier(rig);  // the sub-pixel stage's maps, shared by every pair
  DenseMatchers dense;
  if (config.dense.enabled) {
    dense.clear = std::make_unique<DenseStereo>(rig, config.dense);
    DenseStereoOptions snow = config.dense;
    snow.block_size = config.dense.snow_block_size;
    snow.uniqueness_ratio = config.dense.snow_uniqueness_ratio;
    snow.max_points_disagreement_px = config.dense.snow_max_points_disagreement_px;
    dense.snow = std::make_unique<DenseStereo>(rig, snow);
  }
  MapBuilder map(rig, config.map);
  double map_register_ms = 0, map_bundle_ms = 0, map_fusion_ms = 0, dense_ms = 0;
  std::map<std::string, int64_t> registration_counts;
  int64_t snow_removed_pairs = 0;  // pairs reconstructed with marine snow suppressed
  int64_t rescued_pairs = 0;       // registered by the rescue search (map.registration.rescue_*)
  const double duration_s = source.left_info().duration_s;
  const double span_start_s = std::max(0.0, covered.start_s);
  ProgressReporter progress(args.segment ? source.span_duration_s() : duration_s,
                            config.run.progress_interval_s);
  std::vector<nlohmann::json> rows;
  std::map<std::string, int64_t> status_counts;
  PairTimings total_time;
  int64_t resumed = 0, total_points = 0;
  g_interrupt_requested.store(false);
  bool interrupted = false;

  tbb::task_arena arena(threads);
  // The map's per-pair work that may run in parallel (a segment end's motion stereo), on this
  // run's threads.
  map.set_parallel_for([&arena](int n, const std::function<void(int)>& body) {
    arena.execute([&] { tbb::parallel_for(0, n, [&](int i) { body(i); }); });
  });
  arena.execute([&] {
    tbb::flow::graph g;
    tbb::flow::input_node<StereoPairItem> input(g, [&](tbb::flow_control& fc) -> StereoPairItem {
      if (g_interrupt_requested.load()) {
        interrupted = true;
        fc.stop();
        return {};
      }
      std::optional<StereoPairItem> item = source.Next();
      if (!item) {
        fc.stop();
        return {};
      }
      return std::move(*item);
    });
    tbb::flow::limiter_node<StereoPairItem> limiter(g, config.run.max_pairs_in_flight);
    tbb::flow::function_node<StereoPairItem, PairOutcome> reconstruct(
        g, tbb::flow::unlimited, [&](StereoPairItem item) {
          return Reconstruct(std::move(item), calib, rectifier, dense, config, args.out_dir);
        });
    tbb::flow::sequencer_node<PairOutcome> sequencer(
        g, [](const PairOutcome& o) { return static_cast<size_t>(o.pair_index); });
    // Registration, windowed bundle adjustment and fusion: serial and in pair order, in a node of
    // its own so that the sink's writes overlap with the next pair's adjustment.
    tbb::flow::function_node<PairOutcome, PairOutcome> map_stage(
        g, tbb::flow::serial, [&](PairOutcome o) {
          o.registration = map.AddPair(o.observation);
          return o;
        });
    tbb::flow::function_node<PairOutcome, tbb::flow::continue_msg> sink(
        g, tbb::flow::serial, [&](PairOutcome o) {
          const std::string dir = PairDir(args.out_dir, o.pair_index);
          o.row["segment"] = o.registration.segment;
          o.row["registration"] = EnumToString(o.registration.status);
          o.row["landmark_matches"] = o.registration.landmark_matches;
          o.row["inliers"] = o.registration.inliers;
          o.row["two_view_landmarks"] = o.registration.two_view_landmarks;
          if (!o.row.contains("dense_points"))
            o.row["dense_points"] = o.observation.dense_in_left.size();
          if (!o.resumed) {
            EnsureDir(dir);
            WriteTextAtomically(dir + "/stats.json", o.stats.dump(2) + "\n");
            if (config.run.write_pair_points && !o.points.empty())
              WritePointsPly(dir + "/points.ply", o.points);
            WritePairCheckpoint(CheckpointPath(args.out_dir, o.pair_index), o.observation);
            // row.json last: its presence marks the pair finished for a resume.
            WriteTextAtomically(dir + "/row.json", o.row.dump() + "\n");
          } else {
            ++resumed;
          }
          rows.push_back(o.row);
          ++status_counts[o.row["status"].get<std::string>()];
          total_points += o.row["points"].get<int64_t>();
          total_time.enhance_ms += o.timings.enhance_ms;
          total_time.detect_ms += o.timings.detect_ms;
          total_time.match_ms += o.timings.match_ms;
          total_time.filter_ms += o.timings.filter_ms;
          total_time.propagate_ms += o.timings.propagate_ms;
          total_time.smooth_ms += o.timings.smooth_ms;
          total_time.triangulate_ms += o.timings.triangulate_ms;
          total_time.mesh_ms += o.timings.mesh_ms;
          dense_ms += o.dense_ms;
          map_register_ms += o.registration.register_ms;
          map_bundle_ms += o.registration.bundle_ms;
          map_fusion_ms += o.registration.fusion_ms;
          ++registration_counts[o.row["registration"].get<std::string>()];
          if (o.row.value("snow_removed", false)) ++snow_removed_pairs;
          if (o.registration.rescued) {
            ++rescued_pairs;
            log->info(
                "pair {}: registered by the rescue search ({} inliers, {:.0f} % of those "
                "with a depth agree)",
                o.pair_index, o.registration.inliers, 100 * o.registration.depth_agreement);
          }
          if (config.run.snapshot_every_pairs > 0 &&
              rows.size() % config.run.snapshot_every_pairs == 0 && map.num_segments() > 0) {
            WriteMapSnapshot(args.out_dir, map.segment(0));
          }
          WritePairsCsv(args.out_dir, rows);
          log->info("pair {} left frame {} right frame {}: {} ({} points){}", o.pair_index,
                    o.row["left_frame"].get<int64_t>(), o.row["right_frame"].get<int64_t>(),
                    o.row["status"].get<std::string>(), o.row["points"].get<int64_t>(),
                    o.resumed ? ", resumed" : "");
          progress.Update(
              o.row["left_time_s"].get<double>() - span_start_s,
              std::to_string(rows.size()) + " pairs, " + std::to_string(total_points) + " points");
          if (config.run.release_memory_every_pairs > 0 &&
              rows.size() % config.run.release_memory_every_pairs == 0) {
            malloc_trim(0);  // glibc: returns free pages of every arena, not only the heap top
          }
          return tbb::flow::continue_msg();
        });
    tbb::flow::make_edge(input, limiter);
    tbb::flow::make_edge(limiter, reconstruct);
    tbb::flow::make_edge(reconstruct, sequencer);
    tbb::flow::make_edge(sequencer, map_stage);
    tbb::flow::make_edge(map_stage, sink);
    tbb::flow::make_edge(sink, limiter.decrementer());
    input.activate();
    g.wait_for_all();  // rethrows an exception from any node after cancelling the graph
  });

  // The map's final state: every pose final, the windows fused. Written also for an interrupted
  // run (a resume rebuilds it from the pair checkpoints).
  const auto finish_start = std::chrono::steady_clock::now();
  map.Finish();
  // Segments left by lost tracking whose ends register to the segment before are joined to it
  // (their pairs' map inputs from the checkpoints); pairs.csv then names the joined segment.
  nlohmann::json joins = nlohmann::json::array();
  if (map.num_segments() > 1) {
    const int segments_before = map.num_segments();
    std::vector<int> new_index;
    const std::vector<SegmentJoin> results = map.JoinSegments(
        [&](int64_t pair_index) {
          return ReadPairCheckpoint(CheckpointPath(args.out_dir, pair_index));
        },
        &new_index);
    for (const SegmentJoin& j : results) {
      const SegmentAlignment& a = j.alignment;
      if (!j.error.empty()) {
        log->warn("join of segment {} to {}: not tried: {}", j.later, j.earlier, j.error);
        spdlog::warn("segment {} not joined to {}: {}", j.later, j.earlier, j.error);
      } else {
        log->info("join of segment {} to {}: {} ({} matches, {} inliers, rms {:.2f} mm)", j.later,
                  j.earlier, EnumToString(a.status), a.matches, a.inliers, 1e3 * a.rms_m);
      }
      joins.push_back({{"earlier", j.earlier},
                       {"later", j.later},
                       {"joined", j.joined},
                       {"status", EnumToString(a.status)},
                       {"descriptor_matches", a.matches},
                       {"inliers", a.inliers},
                       {"rms_m", a.rms_m},
                       {"error", j.error}});
    }
    for (auto& r : rows) {
      const int k = r["segment"].get<int>();
      if (k >= 0 && k < static_cast<int>(new_index.size())) r["segment"] = new_index[k];
    }
    WritePairsCsv(args.out_dir, rows);
    spdlog::info("tracking was lost {} times; {} of the breaks joined again", segments_before - 1,
                 segments_before - map.num_segments());
  }
  nlohmann::json segments = nlohmann::json::array();
  for (int k = 0; k < map.num_segments(); ++k) {
    const MapSegment& segment = map.segment(k);
    const fs::path dir =
        k == 0 ? fs::path(args.out_dir) : fs::path(args.out_dir) / "segments" / std::to_string(k);
    EnsureDir(dir);
    nlohmann::json summary = WriteMapOutputs(dir.string(), segment, calib, config);
    summary["segment"] = k;
    summary["folder"] = k == 0 ? "." : "segments/" + std::to_string(k);
    summary["first_pair"] = segment.pairs.front().pair_index;
    summary["last_pair"] = segment.pairs.back().pair_index;
    segments.push_back(summary);
  }
  if (map.num_segments() > 1) {
    log->warn(
        "{} segments could not be joined to the first: 1..{} are under segments/ in their "
        "own frames",
        map.num_segments() - 1, map.num_segments() - 1);
    spdlog::warn(
        "{} segments after lost tracking could not be joined; the main outputs hold segment 0, the "
        "others are under {}/segments/",
        map.num_segments() - 1, args.out_dir);
  }
  const double finish_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - finish_start)
          .count();

  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  const RunStatus status = interrupted ? RunStatus::kInterrupted : RunStatus::kComplete;
  nlohmann::json run;
  run["status"] = interrupted ? "interrupted" : "complete";
  run["software"] = {{"name", "reefmesh"}, {"version", kVersion}};
  run["inputs"] = {
      {"left", args.left_chapters}, {"right", args.right_chapters}, {"calib", args.calib_path}};
  run["video"] = {{"width", source.left_info().width},
                  {"height", source.left_info().height},
                  {"fps", source.left_info().fps},
                  {"duration_s", duration_s},
                  {"frames_decoded", source.frames_decoded()},
                  {"left_corrupt_packets", source.left_info().corrupt_packets},
                  {"right_corrupt_packets", source.right_info().corrupt_packets},
                  {"left_has_audio", source.left_info().has_audio},
                  {"right_has_audio", source.right_info().has_audio}};
  run["sync"] = source.sync().ToJson();
  run["segment"] = SegmentJson(args, config, source);
  run["selection"] = source.select_stats().ToJson();
  run["counts"] = {{"pairs", rows.size()},
                   {"resumed_pairs", resumed},
                   {"points", total_points},
                   {"snow_removed", snow_removed_pairs},
                   {"by_status", status_counts}};
  run["time_ms"] = {{"enhance", total_time.enhance_ms},
                    {"detect", total_time.detect_ms},
                    {"match", total_time.match_ms},
                    {"filter", total_time.filter_ms},
                    {"propagate", total_time.propagate_ms},
                    {"smooth", total_time.smooth_ms},
                    {"triangulate", total_time.triangulate_ms},
                    {"mesh", total_time.mesh_ms},
                    {"dense", dense_ms},
                    {"map_register", map_register_ms},
                    {"map_bundle_adjustment", map_bundle_ms},
                    {"map_fusion", map_fusion_ms},
                    {"map_finish_and_write", finish_ms}};
  run["map"] = {
      {"segments", segments},
      {"registration", registration_counts},
      {"rescued_registrations", rescued_pairs},
      {"joins", joins},
      {"map_bytes", map.map_bytes()},
      {"motion_stereo_points", map.motion_points()},
      {"motion_stereo_skipped", map.motion_skipped()},
      {"motion_stereo_disagreeing", map.motion_disagreeing()},
      {"world_frame", "left camera of the first selected pair (segment 0), OpenCV axes, metres"}};
  run["wall_s"] = wall_s;
  run["threads"] = threads;
  const double decoded_s = std::max(0.0, source.decoded_time_s() - span_start_s);
  run["real_time_factor"] = wall_s > 0 ? decoded_s / wall_s : 0.0;
  run["peak_rss_mb"] = PeakRssMb();
  run["options"] = ConfigToJson(config);
  WriteTextAtomically((fs::path(args.out_dir) / "run.json").string(), run.dump(2) + "\n");
  progress.Finish("");
  log->info("{}: {} pairs, {} points, {:.1f} s wall, {:.2f}x real time",
            run["status"].get<std::string>(), rows.size(), total_points, wall_s,
            run["real_time_factor"].get<double>());
  spdlog::info("{}: {} pairs ({} resumed), {} points, {:.1f} s wall, {:.2f}x real time; wrote {}",
               run["status"].get<std::string>(), rows.size(), resumed, total_points, wall_s,
               run["real_time_factor"].get<double>(), args.out_dir);
  return status;
}

void ExtractPairs(const RunCommandArgs& args, const Config& config, bool rectified) {
  const StereoCalibration calib = ReadStereoCalibration(args.calib_path);
  DiveSource source(args.left_chapters, args.right_chapters, calib, config.video, config.sync,
                    config.select, CoveredSpan(args, config));
  EnsureDir(fs::path(args.out_dir) / "pairs");
  cv::Mat map_lx, map_ly, map_rx, map_ry;
  if (rectified) {
    const StereoRig rig(calib, config.pair.rectification);
    const cv::Size size(calib.image_width, calib.image_height);
    cv::initUndistortRectifyMap(cv::Mat(calib.K1), calib.D1, cv::Mat(rig.rect_from_left()),
                                cv::Mat(rig.left_projection()), size, CV_32FC1, map_lx, map_ly);
    cv::initUndistortRectifyMap(cv::Mat(calib.K2), calib.D2, cv::Mat(rig.rect_from_right()),
                                cv::Mat(rig.right_projection()), size, CV_32FC1, map_rx, map_ry);
  }
  std::string csv =
      "pair_index,left_frame,right_frame,left_time_s,sharpness_left,sharpness_right,"
      "overlap_prev,left_image,right_image\n";
  int64_t count = 0;
  while (std::optional<StereoPairItem> item = source.Next()) {
    if (g_interrupt_requested.load()) break;
    cv::Mat l = item->left, r = item->right;
    if (rectified) {
      cv::remap(item->left, l, map_lx, map_ly, cv::INTER_LINEAR);
      cv::remap(item->right, r, map_rx, map_ry, cv::INTER_LINEAR);
    }
    const std::string stem = "pairs/" + std::to_string(item->pair_index);
    WriteImage((fs::path(args.out_dir) / (stem + "_left.png")).string(), l);
    WriteImage((fs::path(args.out_dir) / (stem + "_right.png")).string(), r);
    const nlohmann::json row = RowFor(*item);
    std::ostringstream line;
    line << item->pair_index << ',' << item->left_frame << ',' << item->right_frame << ','
         << item->left_time_s << ',' << row["sharpness_left"].get<double>() << ','
         << row["sharpness_right"].get<double>() << ',' << row["overlap_prev"].get<double>() << ','
         << stem << "_left.png," << stem << "_right.png\n";
    csv += line.str();
    WriteTextAtomically((fs::path(args.out_dir) / "pairs.csv").string(), csv);
    ++count;
  }
  spdlog::info("extracted {} stereo pairs{} into {}", count, rectified ? " (rectified)" : "",
               args.out_dir);
}

}  // namespace reefmesh
