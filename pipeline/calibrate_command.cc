#include "calibrate_command.h"

#include <fnmatch.h>
#include <spdlog/spdlog.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <chrono>
#include <ctime>
#include <filesystem>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#include <optional>

#include "io/calibration.h"
#include "io/image_io.h"
#include "io/mat_import.h"
#include "io/video_reader.h"
#include "reefmesh/version.h"
#include "util/atomic_file.h"
#include "util/check.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

// Indentation of report.json.
constexpr int kJsonIndent = 2;
// Image files a folder input may hold (lower case).
const char* const kImageExtensions[] = {".png",  ".jpg", ".jpeg", ".bmp", ".tif",
                                        ".tiff", ".pgm", ".ppm",  ".webp"};

std::string NowUtcIso8601() {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

bool HasWildcard(const std::string& s) { return s.find_first_of("*?[") != std::string::npos; }

bool IsImageFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return std::find(std::begin(kImageExtensions), std::end(kImageExtensions), ext) !=
         std::end(kImageExtensions);
}

// Images of a folder, or of folder/pattern, sorted by name. Empty optional: not a folder input.
std::optional<std::vector<fs::path>> ListImages(const std::string& input, const char* flag) {
  std::error_code ec;
  fs::path dir = input;
  std::string pattern;
  if (HasWildcard(fs::path(input).filename().string())) {
    dir = fs::path(input).parent_path();
    if (dir.empty()) dir = ".";
    pattern = fs::path(input).filename().string();
  } else if (!fs::is_directory(dir, ec)) {
    return std::nullopt;
  }
  if (!fs::is_directory(dir, ec))
    throw InputError(std::string(flag) + " " + input + ": no such folder");
  std::vector<fs::path> files;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file() || !IsImageFile(entry.path())) continue;
    const std::string name = entry.path().filename().string();
    if (!pattern.empty() && fnmatch(pattern.c_str(), name.c_str(), 0) != 0) continue;
    files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) throw InputError(std::string(flag) + " " + input + ": no images found");
  return files;
}

std::string SizeText(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}
std::string BoardText(const BoardOptions& b) {
  return std::to_string(b.cols) + "x" + std::to_string(b.rows);
}

std::string JoinNames(const std::vector<std::string>& names) {
  std::string out;
  for (const auto& n : names) out += (out.empty() ? "" : ", ") + n;
  return out.empty() ? "none" : out;
}

// The views and the material for the report, from either kind of input.
struct CollectedViews {
  std::vector<StereoView> views;
  cv::Size image_size;
  int inputs = 0;
  int board_found = 0;
  cv::Mat report_left, report_right;  // one pair to show rectified
  std::string report_view;
};

CollectedViews CollectFromFolders(const std::vector<fs::path>& left,
                                  const std::vector<fs::path>& right,
                                  const CalibrateOptions& options) {
  if (left.size() != right.size()) {
    throw InputError("--left has " + std::to_string(left.size()) + " images, --right " +
                     std::to_string(right.size()) +
                     ": images are paired by sorted name, so the "
                     "counts must match");
  }
  const size_t n = left.size();
  std::vector<cv::Size> sizes[2] = {std::vector<cv::Size>(n), std::vector<cv::Size>(n)};
  std::vector<std::optional<BoardCorners>> found[2] = {std::vector<std::optional<BoardCorners>>(n),
                                                       std::vector<std::optional<BoardCorners>>(n)};
  const std::vector<fs::path>* files[2] = {&left, &right};
  const char* flags[2] = {"--left", "--right"};
  tbb::parallel_for(size_t{0}, 2 * n, [&](size_t k) {
    const int cam = static_cast<int>(k / n);
    const size_t i = k % n;
    const cv::Mat image = ReadImage((*files[cam])[i].string(), flags[cam]);
    sizes[cam][i] = image.size();
    found[cam][i] = DetectChessboard(image, options.board, options.corners);
  });
  CollectedViews out;
  out.image_size = sizes[0][0];
  out.inputs = static_cast<int>(n);
  for (int cam = 0; cam < 2; ++cam) {
    for (size_t i = 0; i < n; ++i) {
      if (sizes[cam][i] != out.image_size) {
        throw InputError("images of different size: " + (*files[cam])[i].string() + " is " +
                         SizeText(sizes[cam][i]) + ", " + left[0].string() + " is " +
                         SizeText(out.image_size));
      }
    }
  }
  std::vector<std::string> both, left_only, right_only, neither;
  for (size_t i = 0; i < n; ++i) {
    const std::string name = left[i].filename().string() + "/" + right[i].filename().string();
    if (found[0][i] && found[1][i]) {
      both.push_back(name);
      out.views.push_back({name, *found[0][i], *found[1][i]});
    } else if (found[0][i]) {
      left_only.push_back(name);
    } else if (found[1][i]) {
      right_only.push_back(name);
    } else {
      neither.push_back(name);
    }
  }
  out.board_found = static_cast<int>(both.size());
  spdlog::info("board {} found in both images of {} of {} pairs", BoardText(options.board),
               both.size(), n);
  if (static_cast<int>(both.size()) < options.solver.min_views) {
    throw InputError("board " + BoardText(options.board) + " found in both images of only " +
                     std::to_string(both.size()) + " of " + std::to_string(n) +
                     " pairs, need at least " + std::to_string(options.solver.min_views) +
                     " (solver.min_views). Both: " + JoinNames(both) +
                     ". Left only: " + JoinNames(left_only) +
                     ". Right only: " + JoinNames(right_only) + ". Neither: " + JoinNames(neither) +
                     ". Check --board (inner corners, columns first) and the images.");
  }
  for (size_t i = 0; i < n; ++i) {
    if (found[0][i] && found[1][i]) {
      out.report_left = ReadImage(left[i].string(), "--left");
      out.report_right = ReadImage(right[i].string(), "--right");
      out.report_view = left[i].filename().string() + "/" + right[i].filename().string();
      break;
    }
  }
  return out;
}

cv::VideoCapture OpenVideo(const std::string& path, const char* flag) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    throw InputError(std::string(flag) + " " + path + ": no such folder or video file");
  }
  cv::VideoCapture cap(path);
  if (!cap.isOpened())
    throw InputError(std::string(flag) + " " + path + ": cannot decode as video");
  return cap;
}

// Skips `count` frames; false when the video ends first.
bool SkipFrames(cv::VideoCapture& cap, int count) {
  cv::Mat frame;
  for (int i = 0; i < count; ++i) {
    if (!cap.read(frame)) return false;
  }
  return true;
}

CollectedViews CollectFromVideos(const std::string& left_path, const std::string& right_path,
                                 const CalibrateOptions& options) {
  cv::VideoCapture cap[2] = {OpenVideo(left_path, "--left"), OpenVideo(right_path, "--right")};
  int offset = options.video.offset_frames;
  if (options.video.audio_sync) {
    const int rate = options.video.sync.audio_sample_rate;
    const std::vector<float> left_audio = ReadAudioMono({left_path}, rate);
    const std::vector<float> right_audio = ReadAudioMono({right_path}, rate);
    if (!left_audio.empty() && !right_audio.empty()) {
      const double fps = cap[0].get(cv::CAP_PROP_FPS);
      const SyncResult sync =
          EstimateAudioSync(left_audio, right_audio, rate, fps, options.video.sync);
      offset = sync.offset_frames;
      spdlog::info("audio sync: right camera offset {} frames (confidence {:.2f}){}{}", offset,
                   sync.confidence, sync.note.empty() ? "" : ": ", sync.note);
    } else {
      spdlog::info("no audio in both videos: offset {} frames (set it with --offset)", offset);
    }
  }
  // Right frame j shows the instant of left frame j + offset (src/sync's convention): drop the
  // frames that have no partner.
  if (!SkipFrames(cap[offset >= 0 ? 0 : 1], std::abs(offset))) {
    throw InputError("--offset " + std::to_string(offset) + ": longer than the video");
  }
  std::vector<ViewCandidate> candidates;
  CollectedViews out;
  double best_edge_width = 0;
  int examined = 0, found_both = 0;
  cv::Mat frame[2];
  for (int j = 0;; ++j) {
    if (!cap[0].read(frame[0]) || !cap[1].read(frame[1])) break;
    if (j == 0) {
      out.image_size = frame[0].size();
      if (frame[1].size() != out.image_size) {
        throw InputError("images of different size: " + left_path + " frames are " +
                         SizeText(frame[0].size()) + ", " + right_path + " frames " +
                         SizeText(frame[1].size()));
      }
    }
    if (j % options.video.frame_step != 0) continue;
    ++examined;
    std::optional<BoardCorners> corners[2];
    tbb::parallel_invoke(
        [&] { corners[0] = DetectChessboard(frame[0], options.board, options.corners); },
        [&] { corners[1] = DetectChessboard(frame[1], options.board, options.corners); });
    if (!corners[0] || !corners[1]) continue;
    ++found_both;
    const double edge = std::max(ChessboardEdgeWidthPx(frame[0], options.board, *corners[0]),
                                 ChessboardEdgeWidthPx(frame[1], options.board, *corners[1]));
    char name[64];
    std::snprintf(name, sizeof(name), "frame %06d", j);
    candidates.push_back({{name, *corners[0], *corners[1]},
                          edge,
                          ComputeBoardPoseSignature(*corners[0], options.board, out.image_size)});
    if (out.report_left.empty() || edge < best_edge_width) {
      best_edge_width = edge;
      out.report_left = frame[0].clone();
      out.report_right = frame[1].clone();
      out.report_view = name;
    }
  }
  out.inputs = examined;
  out.board_found = found_both;
  const std::vector<size_t> chosen = SelectViews(candidates, options.video.selection);
  spdlog::info("examined {} stereo frames (every {}), board {} in both views of {}, picked {}",
               examined, options.video.frame_step, BoardText(options.board), found_both,
               chosen.size());
  if (static_cast<int>(chosen.size()) < options.solver.min_views) {
    throw InputError("board " + BoardText(options.board) + " found sharp in both videos in only " +
                     std::to_string(chosen.size()) + " views (found at all in " +
                     std::to_string(found_both) + " of " + std::to_string(examined) +
                     " examined frames of " + left_path + " and " + right_path +
                     "), need at least " + std::to_string(options.solver.min_views) +
                     " (solver.min_views). Check --board, --offset and "
                     "video.selection.max_edge_width_px.");
  }
  std::vector<size_t> order = chosen;
  std::sort(order.begin(), order.end());  // calibrate in time order
  for (size_t i : order) out.views.push_back(candidates[i].view);
  return out;
}

void AppendMetadata(const std::string& path, const CalibrationReport& report,
                    const CalibrateOptions& options) {
  try {
    cv::FileStorage fs(path, cv::FileStorage::APPEND);
    if (!fs.isOpened()) throw ProcessingError("cannot reopen " + path);
    fs << "software"
       << "reefmesh";
    fs << "software_version" << report.software_version;
    fs << "date" << report.date;
    fs << "board_cols" << report.board.cols;
    fs << "board_rows" << report.board.rows;
    fs << "square_m" << report.board.square_m;
    fs << "distortion_model" << EnumToString(options.solver.distortion);
    fs << "stereo_intrinsics" << EnumToString(options.solver.intrinsics);
    fs << "left_rms_px" << report.result.left_rms_px;
    fs << "right_rms_px" << report.result.right_rms_px;
    fs << "mean_rectified_dy_px" << report.mean_rectified_dy_px;
    fs << "views"
       << "[";
    for (const ViewError& v : report.result.views) {
      fs << "{"
         << "name" << v.name << "left_px" << v.left_px << "right_px" << v.right_px << "}";
    }
    fs << "]";
    fs << "dropped_views"
       << "[";
    for (const DroppedView& d : report.result.dropped) {
      fs << "{"
         << "name" << d.name << "rms_px" << d.rms_px << "threshold_px" << d.threshold_px << "round"
         << d.round << "}";
    }
    fs << "]";
    fs.release();
  } catch (const cv::Exception& e) {
    throw ProcessingError("cannot write metadata to " + path + ": " + e.err);
  }
}

void WriteReport(const std::string& dir, const CalibrationReport& report,
                 const ReportOptions& options) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir, ec)) throw ProcessingError("cannot create report folder " + dir);
  WriteTextAtomically((fs::path(dir) / "report.json").string(),
                      CalibrationReportJson(report).dump(kJsonIndent) + "\n");
  WriteTextAtomically((fs::path(dir) / "report.html").string(),
                      CalibrationReportHtml(report, options));
}

}  // namespace

Status CalibrateVideoOptions::Check() const {
  if (Status s = CheckAtLeast("frame_step", frame_step, 1); !s.ok()) return s;
  if (Status s = sync.Check().WithPrefix("sync."); !s.ok()) return s;
  return selection.Check().WithPrefix("selection.");
}

Status CalibrateOptions::Check() const {
  return FirstError({board.Check().WithPrefix("board."), corners.Check().WithPrefix("corners."),
                     solver.Check().WithPrefix("solver."), outliers.Check().WithPrefix("outliers."),
                     video.Check().WithPrefix("video."),
                     rectification.Check().WithPrefix("rectification."),
                     report.Check().WithPrefix("report.")});
}

CalibrateSummary RunCalibrateCommand(const CalibrateCommandArgs& args,
                                     const CalibrateOptions& options) {
  options.Check().ThrowIfInvalid();
  const std::optional<std::vector<fs::path>> left_images = ListImages(args.left, "--left");
  const std::optional<std::vector<fs::path>> right_images = ListImages(args.right, "--right");
  if (left_images.has_value() != right_images.has_value()) {
    throw InputError("--left " + args.left + " and --right " + args.right +
                     ": give two image folders or two videos");
  }
  const CollectedViews collected = left_images
                                       ? CollectFromFolders(*left_images, *right_images, options)
                                       : CollectFromVideos(args.left, args.right, options);

  CalibrationReport report;
  report.result = CalibrateStereo(collected.views, collected.image_size, options.board,
                                  options.solver, options.outliers);
  const StereoCalibration& calib = report.result.calibration;
  for (const DroppedView& d : report.result.dropped) {
    spdlog::warn("dropped view {}: RMS {:.3f} px > {:.3f} px (round {})", d.name, d.rms_px,
                 d.threshold_px, d.round);
  }
  std::vector<StereoView> used;
  for (const ViewError& e : report.result.views) {
    for (const StereoView& v : collected.views) {
      if (v.name == e.name) used.push_back(v);
    }
  }
  const StereoRig rig(calib, options.rectification);
  report.board = options.board;
  report.left_source = args.left;
  report.right_source = args.right;
  report.date = NowUtcIso8601();
  report.software_version = kVersion;
  report.mean_rectified_dy_px = MeanRectifiedRowErrorPx(rig, used);
  spdlog::info(
      "stereo RMS {:.3f} px (left {:.3f}, right {:.3f}) over {} views, fx {:.1f} / {:.1f} "
      "px, baseline {:.2f} mm, rectified mean |dy| {:.3f} px",
      calib.rms_px, report.result.left_rms_px, report.result.right_rms_px, used.size(),
      calib.K1(0, 0), calib.K2(0, 0), calib.baseline_m() * 1000.0, report.mean_rectified_dy_px);

  WriteAtomically(args.out_path, [&](const std::string& tmp) {
    WriteStereoCalibration(tmp, calib);
    AppendMetadata(tmp, report, options);
  });
  spdlog::info("wrote {}", args.out_path);

  if (!args.report_dir.empty()) {
    std::vector<BoardCorners> left_corners, right_corners;
    for (const StereoView& v : used) {
      left_corners.push_back(v.left);
      right_corners.push_back(v.right);
    }
    report.coverage_left =
        DrawBoardCoverage(collected.image_size, left_corners, options.board, options.report);
    report.coverage_right =
        DrawBoardCoverage(collected.image_size, right_corners, options.board, options.report);
    report.rectified_pair =
        DrawRectifiedPair(rig, collected.report_left, collected.report_right, options.report);
    report.rectified_view = collected.report_view;
    WriteReport(args.report_dir, report, options.report);
    spdlog::info("wrote {}/report.html and report.json", args.report_dir);
  }
  return {report.result, report.mean_rectified_dy_px, collected.inputs, collected.board_found};
}

StereoCalibration RunImportMatlabCommand(const ImportMatlabArgs& args) {
  const StereoCalibration calib = ImportMatlabStereoParameters(args.mat_path, args.variable);
  WriteStereoCalibration(args.out_path, calib);
  spdlog::info("imported {} -> {} ({}x{}, baseline {:.2f} mm)", args.mat_path, args.out_path,
               calib.image_width, calib.image_height, calib.baseline_m() * 1000.0);
  return calib;
}

}  // namespace reefmesh
