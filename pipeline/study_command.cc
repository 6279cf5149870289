#include "study_command.h"

#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core/utility.hpp>
#include <optional>
#include <set>
#include <sstream>

#include "geometry/stereo_rig.h"
#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/image_io.h"
#include "progress.h"
#include "reconstruct/pair_reconstruction.h"
#include "thread_limit.h"
#include "util/atomic_file.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

// Splits one CSV line; double quotes protect commas and "" is a quote.
std::vector<std::string> SplitCsvLine(const std::string& line) {
  std::vector<std::string> cells(1);
  bool quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cells.back() += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        cells.back() += c;
      }
    } else if (c == '"') {
      quoted = true;
    } else if (c == ',') {
      cells.emplace_back();
    } else {
      cells.back() += c;
    }
  }
  for (std::string& cell : cells) {
    const size_t b = cell.find_first_not_of(" \t\r");
    const size_t e = cell.find_last_not_of(" \t\r");
    cell = b == std::string::npos ? "" : cell.substr(b, e - b + 1);
  }
  return cells;
}

std::optional<double> ParseNumber(const std::string& text) {
  try {
    size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size() && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

std::string Resolve(const fs::path& base, const std::string& path) {
  if (path.empty()) return "";
  const fs::path p(path);
  return (p.is_absolute() ? p : base / p).lexically_normal().string();
}

const std::set<std::string> kImageExtensions = {".png", ".jpg", ".jpeg", ".ppm", ".pgm",
                                                ".pnm", ".tif", ".tiff", ".bmp", ".webp"};

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

std::vector<StudyPair> ReadStudyList(const std::string& list_path) {
  std::ifstream in(list_path);
  if (!in) throw InputError("--pairs " + list_path + ": cannot open the list");
  const fs::path base = fs::path(list_path).parent_path();
  std::string line;
  int line_no = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    header = SplitCsvLine(line);
    break;
  }
  const std::string where = list_path + ": ";
  if (header.empty())
    throw InputError(where + "empty list: expected a header row name,left,right,...");
  const std::vector<std::string> known = {"name", "left",    "right",   "calib",
                                          "gt",   "gt_kind", "gt_scale"};
  std::map<std::string, size_t> column;
  std::vector<std::string> problems;
  for (size_t i = 0; i < header.size(); ++i) {
    if (std::find(known.begin(), known.end(), header[i]) == known.end()) {
      problems.push_back("header: unknown column '" + header[i] +
                         "' (columns: name,left,right,calib,gt,gt_kind,gt_scale)");
    } else if (!column.emplace(header[i], i).second) {
      problems.push_back("header: column '" + header[i] + "' appears twice");
    }
  }
  for (const char* required : {"name", "left", "right"}) {
    if (!column.count(required))
      problems.push_back(std::string("header: missing column '") + required + "'");
  }
  if (!problems.empty()) throw InputError(where + problems.front());

  std::vector<StudyPair> pairs;
  std::set<std::string> names;
  std::map<std::string, std::vector<GtPose>> poses_of_dive;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> cells = SplitCsvLine(line);
    const std::string at = "line " + std::to_string(line_no) + ": ";
    if (cells.size() != header.size()) {
      problems.push_back(at + std::to_string(cells.size()) + " cells but the header has " +
                         std::to_string(header.size()));
      continue;
    }
    auto cell = [&](const char* name) {
      const auto it = column.find(name);
      return it == column.end() ? std::string() : cells[it->second];
    };
    StudyPair p;
    p.name = cell("name");
    const std::string at_name = at + (p.name.empty() ? "" : "pair " + p.name + ": ");
    for (const char* required : {"name", "left", "right"}) {
      if (cell(required).empty()) problems.push_back(at + "empty '" + required + "' cell");
    }
    if (!p.name.empty() && !names.insert(p.name).second)
      problems.push_back(at_name + "duplicate name");
    p.left = Resolve(base, cell("left"));
    p.right = Resolve(base, cell("right"));
    p.calib = Resolve(base, cell("calib"));
    p.gt = Resolve(base, cell("gt"));
    for (const auto& [what, path] :
         {std::pair{"left", p.left}, {"right", p.right}, {"calib", p.calib}, {"gt", p.gt}}) {
      if (!path.empty() && !fs::exists(path))
        problems.push_back(at_name + what + " " + path + " does not exist");
    }
    const std::string kind_text = cell("gt_kind");
    if (!kind_text.empty()) {
      const std::optional<GroundTruthKind> kind = EnumFromString<GroundTruthKind>(kind_text);
      if (!kind || *kind == GroundTruthKind::kNone) {
        problems.push_back(at_name + "gt_kind '" + kind_text +
                           "': expected disparity, depth or synthetic");
      } else {
        p.gt_kind = *kind;
      }
    }
    if (kind_text.empty() && !p.gt.empty()) {
      problems.push_back(at_name + "gt given without gt_kind");
    }
    if (!kind_text.empty() && p.gt.empty())
      problems.push_back(at_name + "gt_kind given without gt");
    const std::string scale_text = cell("gt_scale");
    if (!scale_text.empty()) {
      const std::optional<double> scale = ParseNumber(scale_text);
      if (!scale) {
        problems.push_back(at_name + "gt_scale '" + scale_text + "' is not a number");
      } else {
        p.gt_scale = *scale;
      }
    }
    if (p.gt_kind == GroundTruthKind::kSynthetic) {
      if (scale_text.empty() || p.gt_scale < 0 || p.gt_scale != std::floor(p.gt_scale)) {
        problems.push_back(at_name + "gt_scale '" + scale_text +
                           "': a synthetic dive needs the left frame index (an integer >= 0)");
      }
      if (p.calib.empty()) p.calib = (fs::path(p.gt) / "calib.yaml").string();
      if (fs::is_directory(p.gt)) {
        for (const char* f : {"scene.yaml", "gt_poses.csv", "calib.yaml"}) {
          if (!fs::exists(fs::path(p.gt) / f))
            problems.push_back(at_name + "synthetic dive " + p.gt + " has no " + f);
        }
        try {
          if (!poses_of_dive.count(p.gt))
            poses_of_dive[p.gt] = ReadGtPoses((fs::path(p.gt) / "gt_poses.csv").string());
          const auto& poses = poses_of_dive[p.gt];
          const int frame = static_cast<int>(p.gt_scale);
          if (std::none_of(poses.begin(), poses.end(),
                           [&](const GtPose& g) { return g.left_frame == frame; })) {
            problems.push_back(at_name + "left frame " + std::to_string(frame) + " is not in " +
                               p.gt + "/gt_poses.csv");
          }
        } catch (const InputError& e) {
          problems.push_back(at_name + e.what());
        }
      } else if (fs::exists(p.gt)) {
        problems.push_back(at_name + "gt " + p.gt + ": a synthetic dive is a folder");
      }
    } else if (p.gt_kind != GroundTruthKind::kNone && !(p.gt_scale > 0)) {
      problems.push_back(at_name + "gt_scale must be > 0");
    }
    if (p.gt_kind == GroundTruthKind::kDisparity && p.calib.empty()) {
      problems.push_back(at_name +
                         "disparity ground truth needs a calibration (focal length and baseline)");
    }
    if (!p.calib.empty() && fs::exists(p.calib)) {
      try {
        CheckCalibrationForGeometry(ReadStereoCalibration(p.calib));
      } catch (const InputError& e) {
        problems.push_back(at_name + e.what());
      }
    }
    pairs.push_back(std::move(p));
  }
  if (!problems.empty()) {
    std::string text = where + std::to_string(problems.size()) + " problem(s) in the list:";
    for (const std::string& s : problems) text += "\n  " + s;
    throw InputError(text);
  }
  if (pairs.empty()) throw InputError(where + "the list has a header but no pairs");
  return pairs;
}

std::vector<StudyPair> FindStudyPairs(const std::string& folder) {
  std::vector<fs::path> folders = {fs::path(folder)};
  for (const auto& e : fs::directory_iterator(folder)) {
    if (e.is_directory()) folders.push_back(e.path());
  }
  std::sort(folders.begin() + 1, folders.end());
  std::vector<StudyPair> pairs;
  std::vector<std::string> problems;
  for (const fs::path& dir : folders) {
    std::map<std::string, fs::path> images;  // stem -> file
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.is_regular_file() && kImageExtensions.count(Lower(e.path().extension().string()))) {
        images.emplace(e.path().stem().string(), e.path());
      }
    }
    const std::string prefix = dir == fs::path(folder) ? "" : dir.filename().string();
    const std::string calib = fs::exists(dir / "calib.yaml") ? (dir / "calib.yaml").string() : "";
    auto add = [&](const std::string& name, const fs::path& l, const fs::path& r) {
      pairs.push_back({name, l.string(), r.string(), calib, GroundTruthKind::kNone, "", 1});
    };
    for (const auto& [l, r] : {std::pair{"imL", "imR"}, {"im0", "im1"}}) {
      if (images.count(l) && images.count(r))
        add(prefix.empty() ? fs::path(folder).filename().string() : prefix, images[l], images[r]);
    }
    for (const auto& [stem, path] : images) {
      for (const auto& [ls, rs] : {std::pair{"_L", "_R"}, {"_left", "_right"}}) {
        const std::string suffix = ls;
        if (stem.size() <= suffix.size() ||
            stem.compare(stem.size() - suffix.size(), suffix.size(), suffix) != 0)
          continue;
        const std::string name = stem.substr(0, stem.size() - suffix.size());
        const auto right = images.find(name + rs);
        if (right == images.end()) {
          problems.push_back(path.string() + " has no right image " + name + rs + ".*");
          continue;
        }
        add(prefix.empty() ? name : prefix + "/" + name, path, right->second);
      }
    }
  }
  if (!problems.empty()) {
    std::string text = "--pairs " + folder + ":";
    for (const std::string& s : problems) text += "\n  " + s;
    throw InputError(text);
  }
  if (pairs.empty()) {
    throw InputError(
        "--pairs " + folder +
        ": no stereo pairs found (expected <name>_L/_R, <name>_left/_right, imL/imR or "
        "im0/im1 images in the folder or its subfolders)");
  }
  return pairs;
}

namespace {

struct Axis {
  std::string name;
  EnhanceOptions enhance;  // for enhancements
  FeatureType features = FeatureType::kSift;
};

std::vector<std::string> SelectAxis(const std::vector<std::string>& chosen,
                                    const std::vector<std::string>& all, const char* flag) {
  if (chosen.empty()) return all;
  for (const std::string& c : chosen) {
    if (std::find(all.begin(), all.end(), c) == all.end()) {
      std::string allowed;
      for (const std::string& a : all) allowed += (allowed.empty() ? "" : ", ") + a;
      throw InputError(std::string(flag) + " " + c + ": expected one of " + allowed);
    }
  }
  std::vector<std::string> out;  // canonical order, duplicates dropped
  for (const std::string& a : all) {
    if (std::find(chosen.begin(), chosen.end(), a) != chosen.end()) out.push_back(a);
  }
  return out;
}

EnhanceOptions EnhancementOptions(const std::string& name, EnhanceOptions base) {
  if (name == "none") base.method = EnhanceMethod::kNone;
  if (name == "he") base.method = EnhanceMethod::kHistEq;
  if (name == "stretch") base.method = EnhanceMethod::kStretch;
  if (name.rfind("clahe-", 0) == 0) {
    base.method = EnhanceMethod::kClahe;
    base.clahe.distribution = *EnumFromString<ClaheDistribution>(name.substr(6));
  }
  return base;
}

// A pair loaded for the grid.
struct LoadedPair {
  std::string failure;  // empty when loaded
  cv::Mat left, right, left_gray, right_gray;
  std::optional<StereoCalibration> calibration;
  std::unique_ptr<StereoRig> rig;
  DepthTruth truth;
};

void LoadPair(const StudyPair& p, const PairOptions& options, std::mutex& dive_mutex,
              std::map<std::string, std::shared_ptr<const HeightGrid>>& grids, LoadedPair& out) {
  try {
    out.left = ReadImage(p.left, "left image");
    out.right = ReadImage(p.right, "right image");
    if (!p.calib.empty()) out.calibration = ReadStereoCalibration(p.calib);
    CheckPairImages(out.left, out.right, out.calibration ? &*out.calibration : nullptr);
    // Snow removed here, once, when on (the study compares fixed settings, so auto is off
    // here): the enhancements and the sub-pixel stage all read these.
    const bool snow = options.enhance.snow.mode == SnowMode::kOn;
    out.left_gray = RemoveSnowIf(snow, ToGray8(out.left), options.enhance.snow);
    out.right_gray = RemoveSnowIf(snow, ToGray8(out.right), options.enhance.snow);
    if (out.calibration)
      out.rig = std::make_unique<StereoRig>(*out.calibration, options.rectification);
    if (p.gt_kind == GroundTruthKind::kDisparity) {
      out.truth = DepthTruth::FromDisparity(ReadDisparityMap(p.gt, p.gt_scale), *out.calibration);
    } else if (p.gt_kind == GroundTruthKind::kDepth) {
      out.truth = DepthTruth::FromDepth(ReadDepthMap(p.gt, p.gt_scale));
    } else if (p.gt_kind == GroundTruthKind::kSynthetic) {
      std::shared_ptr<const HeightGrid> grid;
      {
        // Several pairs of one dive share its (large) height grid.
        std::lock_guard<std::mutex> lock(dive_mutex);
        auto& g = grids[p.gt];
        if (!g)
          g = std::make_shared<const HeightGrid>(
              ReadHeightGrid((fs::path(p.gt) / "scene.yaml").string()));
        grid = g;
      }
      const int frame = static_cast<int>(p.gt_scale);
      const std::vector<GtPose> poses = ReadGtPoses((fs::path(p.gt) / "gt_poses.csv").string());
      const auto pose = std::find_if(poses.begin(), poses.end(),
                                     [&](const GtPose& g) { return g.left_frame == frame; });
      if (pose == poses.end())
        throw InputError("left frame " + std::to_string(frame) + " not in gt_poses.csv");
      out.truth = DepthTruth::FromSyntheticDive(*grid, pose->world_from_left, *out.calibration);
    }
    if (out.truth.empty() == false && !out.calibration)
      throw InputError("ground truth needs a calibration");
  } catch (const std::exception& e) {
    out.failure = e.what();
    out.left.release();
    out.right.release();
  }
}

// Depth of each match's triangulation (any status), for the stages before the filters.
DepthAccuracy ScoreMatches(const LoadedPair& p, const PairResult& r,
                           const std::vector<cv::DMatch>& matches, const PairOptions& options) {
  std::vector<cv::Point2d> left_px, right_px;
  for (const cv::DMatch& m : matches) {
    left_px.emplace_back(r.left.keypoints[m.queryIdx].pt);
    right_px.emplace_back(r.right.keypoints[m.trainIdx].pt);
  }
  std::vector<double> depth;
  if (!left_px.empty()) {
    const TriangulationResult t = Triangulate(*p.rig, left_px, right_px, options.triangulate);
    for (const TriangulatedPoint& q : t.points) depth.push_back(q.point_in_left[2]);
  }
  return ScoreDepths(left_px, depth, p.truth);
}

// One grid cell: detection on both enhanced images, then the pair functions; three rows.
std::array<StudyRow, 3> RunCell(const LoadedPair& p, const cv::Mat& left_enh,
                                const cv::Mat& right_enh, const PairOptions& options) {
  std::array<StudyRow, 3> rows;
  Features lf = DetectFeatures(left_enh, options.features);
  Features rf = DetectFeatures(right_enh, options.features);
  const StereoCalibration* calib = p.calibration ? &*p.calibration : nullptr;
  const bool on_enhanced = options.filters.subpixel.on_enhanced;
  const PairResult r = ReconstructFromFeatures(
      p.left, p.right, on_enhanced ? left_enh : p.left_gray, on_enhanced ? right_enh : p.right_gray,
      std::move(lf), std::move(rf), calib, options, nullptr, left_enh, right_enh);
  for (StudyRow& row : rows) {
    row.keypoints_left = static_cast<int>(r.left.keypoints.size());
    row.keypoints_right = static_cast<int>(r.right.keypoints.size());
    row.has_truth = calib != nullptr && !p.truth.empty();
  }
  rows[0].matches = static_cast<int>(r.matching.matches.size());
  rows[1].matches = static_cast<int>(r.outlier_rule.kept.size());
  rows[2].matches = r.filters.num_kept();
  if (calib != nullptr) {
    rows[0].accuracy = ScoreMatches(p, r, r.matching.matches, options);
    rows[1].accuracy = ScoreMatches(p, r, r.outlier_rule.kept, options);
    // After the filters: the valid points of the pipeline (refined right points).
    std::vector<cv::Point2d> left_px;
    std::vector<double> depth;
    for (size_t i = 0; i < r.triangulation.points.size(); ++i) {
      if (r.triangulation.points[i].status != PointStatus::kValid) continue;
      left_px.push_back(r.left_px[i]);
      depth.push_back(r.triangulation.points[i].point_in_left[2]);
    }
    rows[2].accuracy = ScoreDepths(left_px, depth, p.truth);
  }
  return rows;
}

}  // namespace

std::vector<StudyRow> RunStudyCommand(const StudyCommandArgs& args, const Config& config) {
  // Everything that can be wrong with the request is checked before any work.
  const std::vector<std::string> enhancements =
      SelectAxis(args.enhancements, kStudyEnhancements, "--enhance");
  const std::vector<std::string> features = SelectAxis(args.features, kStudyFeatures, "--features");
  const std::vector<std::string> stages = SelectAxis(args.stages, kStudyStages, "--stages");
  if (args.threads < 0)
    throw InputError("--threads " + std::to_string(args.threads) + ": must be >= 0");
  if (!fs::exists(args.pairs)) throw InputError("--pairs " + args.pairs + " does not exist");
  const std::vector<StudyPair> pairs =
      fs::is_directory(args.pairs) ? FindStudyPairs(args.pairs) : ReadStudyList(args.pairs);
  std::vector<PairOptions> feature_options;
  for (const std::string& f : features) {
    PairOptions o = config.pair;
    o.features.type = *EnumFromString<FeatureType>(f);
    o.Check().ThrowIfInvalid();
    feature_options.push_back(o);
  }
  std::vector<EnhanceOptions> enhance_options;
  for (const std::string& e : enhancements) {
    enhance_options.push_back(EnhancementOptions(e, config.pair.enhance));
    enhance_options.back().Check().ThrowIfInvalid();
    enhance_options.back().snow.mode = SnowMode::kOff;  // LoadPair removed it from the grey images
  }
  std::error_code ec;
  fs::create_directories(args.out_dir, ec);
  if (ec)
    throw ProcessingError("cannot create output folder " + args.out_dir + ": " + ec.message());

  const size_t np = pairs.size(), ne = enhancements.size(), nf = features.size();
  spdlog::info("study: {} pairs x {} enhancements x {} features x {} stages", np, ne, nf,
               stages.size());
  std::vector<LoadedPair> loaded(np);
  // cells[(pair * ne + e) * nf + f] holds the three stage rows of a cell.
  std::vector<std::array<StudyRow, 3>> cells(np * ne * nf);
  std::vector<std::string> cell_failure(np * ne * nf);
  const size_t total_cells = cells.size();
  std::atomic<size_t> done{0};
  std::mutex progress_mutex, dive_mutex;
  std::map<std::string, std::shared_ptr<const HeightGrid>> grids;
  ProgressReporter progress(static_cast<double>(total_cells), config.run.progress_interval_s,
                            "cells");

  const int threads = args.threads > 0 ? args.threads : tbb::this_task_arena::max_concurrency();
  const ThreadLimit thread_limit(threads);  // OpenCV's loops inside the grid's tasks too
  tbb::task_arena arena(threads);
  arena.execute([&] {
    tbb::parallel_for(size_t{0}, np, [&](size_t i) {
      LoadPair(pairs[i], config.pair, dive_mutex, grids, loaded[i]);
    });
    for (size_t i = 0; i < np; ++i) {
      if (!loaded[i].failure.empty()) {
        spdlog::warn("pair {}: {}", pairs[i].name, loaded[i].failure);
        done += ne * nf;
      }
    }
    // Enhancement once per image and enhancement; detection once per image, enhancement and
    // detector inside it.
    tbb::parallel_for(size_t{0}, np * ne, [&](size_t pe) {
      const LoadedPair& p = loaded[pe / ne];
      if (!p.failure.empty()) return;
      cv::Mat left_enh, right_enh;
      std::string failure;
      try {
        left_enh = Enhance(p.left_gray, enhance_options[pe % ne]);
        right_enh = Enhance(p.right_gray, enhance_options[pe % ne]);
      } catch (const std::exception& e) {
        failure = e.what();
      }
      tbb::parallel_for(size_t{0}, nf, [&](size_t f) {
        const size_t c = pe * nf + f;
        if (!failure.empty()) {
          cell_failure[c] = failure;
        } else {
          try {
            cells[c] = RunCell(p, left_enh, right_enh, feature_options[f]);
          } catch (const std::exception& e) {
            cell_failure[c] = e.what();
          }
        }
        const size_t n = ++done;
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress.Update(static_cast<double>(n), pairs[pe / ne].name);
      });
    });
  });
  progress.Finish("study: " + std::to_string(total_cells) + " cells done");

  std::vector<StudyRow> rows;
  for (size_t i = 0; i < np; ++i) {
    for (size_t e = 0; e < ne; ++e) {
      for (size_t f = 0; f < nf; ++f) {
        const size_t c = (i * ne + e) * nf + f;
        const std::string& failure =
            !loaded[i].failure.empty() ? loaded[i].failure : cell_failure[c];
        for (size_t s = 0; s < kStudyStages.size(); ++s) {
          if (std::find(stages.begin(), stages.end(), kStudyStages[s]) == stages.end()) continue;
          StudyRow row = failure.empty() ? cells[c][s] : StudyRow{};
          row.pair = pairs[i].name;
          row.enhancement = enhancements[e];
          row.features = features[f];
          row.stage = kStudyStages[s];
          row.failed = !failure.empty();
          row.reason = failure;
          rows.push_back(std::move(row));
        }
      }
    }
  }
  const fs::path out(args.out_dir);
  WriteTextAtomically((out / "results.csv").string(), StudyResultsCsv(rows));
  WriteTextAtomically((out / "table1.md").string(), StudyTable1Markdown(rows));
  WriteTextAtomically((out / "table2.md").string(), StudyTable2Markdown(rows));
  WriteTextAtomically((out / "report.html").string(),
                      StudyReportHtml(rows, "reefmesh study: " + args.pairs));
  size_t failed_pairs = 0;
  for (const LoadedPair& p : loaded) failed_pairs += p.failure.empty() ? 0 : 1;
  spdlog::info(
      "study: {} rows ({} pairs failed); wrote {}/results.csv, table1.md, table2.md, report.html",
      rows.size(), failed_pairs, args.out_dir);
  return rows;
}

}  // namespace reefmesh
