// `reefmesh calibrate` flags.
#include "calibrate_command.h"
#include "cli/command.h"
#include "config.h"
#include "util/status.h"

namespace reefmesh {
namespace {

// Converts "COLSxROWS" (OpenCV patternSize order: inner corners, columns first) into the two
// --set overrides of board.cols and board.rows.
void ParseBoard(const std::string& text, std::vector<std::string>& sets) {
  const size_t x = text.find_first_of("xX");
  try {
    if (x != std::string::npos) {
      size_t used_c = 0, used_r = 0;
      const int c = std::stoi(text.substr(0, x), &used_c);
      const int r = std::stoi(text.substr(x + 1), &used_r);
      if (used_c == x && used_r == text.size() - x - 1) {
        sets.push_back("board.cols=" + std::to_string(c));
        sets.push_back("board.rows=" + std::to_string(r));
        return;
      }
    }
  } catch (const std::exception&) {
  }
  throw InputError(
      "--board " + text +
      ": expected COLSxROWS inner corners, columns first, e.g. 9x6 (OpenCV patternSize)");
}

struct CalibrateFlags {
  ConfigFlags config;
  CalibrateCommandArgs args;
  ImportMatlabArgs matlab;
  // Numbers stay text here: the config loader parses and checks them like any --set value.
  std::string board, square, offset, max_views, distortion, intrinsics;
};

}  // namespace

Command RegisterCalibrateCommand(CLI::App& app) {
  auto f = std::make_shared<CalibrateFlags>();
  CLI::App* cmd = app.add_subcommand(
      "calibrate",
      "Calibrate the stereo rig from chessboard views: two image folders (paired by sorted name) "
      "or two videos (sharp, varied frames picked automatically), or import a MATLAB "
      "calibration (toStruct(stereoParams) saved in a MAT-file) with --import-matlab. Writes "
      "the calibration file read by every other command (X_right = R X_left + T, T in metres).");
  cmd->add_option(
      "--left", f->args.left,
      "Left camera: image folder, folder/pattern (quoted, e.g. 'dir/left*.jpg') or video");
  cmd->add_option("--right", f->args.right, "Right camera: same kind as --left");
  cmd->add_option("--board", f->board,
                  "Inner corners COLSxROWS, columns first as OpenCV's patternSize (9x6 for "
                  "OpenCV's samples)");
  cmd->add_option("--square", f->square, "Side of one square in metres (0.025 for 25 mm)")
      ->check(CLI::Number);
  cmd->add_option("--out", f->args.out_path, "Calibration file to write (.yaml, .yml or .xml)")
      ->required();
  cmd->add_option("--report", f->args.report_dir,
                  "Folder for report.json and report.html (errors per view, board coverage, "
                  "rectified pair)");
  cmd->add_option(
         "--offset", f->offset,
         "Videos: right frame j = left frame j + N, i.e. right frame j shows the instant of left "
         "frame j + N, as src/sync reports it (default 0)")
      ->check(CLI::Number);
  cmd->add_option("--max-views", f->max_views, "Videos: most views to calibrate with (default 30)")
      ->check(CLI::Number);
  cmd->add_option("--distortion", f->distortion,
                  "k1k2p1p2|k1k2p1p2k3|rational (default k1k2p1p2k3)");
  cmd->add_option("--intrinsics", f->intrinsics,
                  "fixed|refine: keep the per-camera intrinsics in the stereo solve or refine "
                  "them (default refine)");
  cmd->add_option("--import-matlab", f->matlab.mat_path,
                  "Convert a MATLAB stereo calibration instead: a MAT-file holding "
                  "toStruct(stereoParams)");
  cmd->add_option("--matlab-variable", f->matlab.variable,
                  "Struct variable in the MAT-file (default: the only one with CameraParameters1)");
  f->config.Add(cmd);

  return {cmd, [cmd, f] {
            if (!f->matlab.mat_path.empty()) {
              for (const char* flag : {"--left", "--right", "--board", "--square", "--report",
                                       "--offset", "--max-views", "--distortion", "--intrinsics"}) {
                if (cmd->count(flag) > 0) {
                  throw InputError(std::string(flag) + " cannot be combined with --import-matlab");
                }
              }
              f->matlab.out_path = f->args.out_path;
              RunImportMatlabCommand(f->matlab);
              return;
            }
            for (const char* flag : {"--left", "--right", "--board", "--square"}) {
              if (cmd->count(flag) == 0) {
                throw InputError(std::string(flag) +
                                 " is required (or --import-matlab FILE.mat); see "
                                 "reefmesh calibrate --help");
              }
            }
            std::vector<std::string> sets = f->config.overrides;
            ParseBoard(f->board, sets);
            AddFlagOverride(cmd, "--square", "board.square_m", f->square, sets);
            AddFlagOverride(cmd, "--offset", "video.offset_frames", f->offset, sets);
            if (cmd->count("--offset") > 0) sets.push_back("video.audio_sync=false");
            AddFlagOverride(cmd, "--max-views", "video.selection.max_views", f->max_views, sets);
            AddFlagOverride(cmd, "--distortion", "solver.distortion", f->distortion, sets);
            AddFlagOverride(cmd, "--intrinsics", "solver.intrinsics", f->intrinsics, sets);
            RunCalibrateCommand(
                f->args, LoadOptionsFromFiles<CalibrateOptions>(f->config.config_path, sets));
          }};
}

}  // namespace reefmesh
