// `reefmesh run` and `reefmesh extract` flags.
#include "cli/command.h"
#include "io/video_reader.h"
#include "run_command.h"
#include "util/status.h"

namespace reefmesh {
namespace {

struct DiveFlags {
  ConfigFlags config;
  std::string left, right, calib, out, threads, offset, segment, segment_overlap;
  bool rectified = false;
  bool resume = false;

  void Add(CLI::App* cmd) {
    cmd->add_option("--left", left,
                    "Left video: a file, chapter files joined in order (a.MP4,b.MP4), or a text "
                    "file listing them")
        ->required();
    cmd->add_option("--right", right, "Right video, same forms as --left")->required();
    cmd->add_option("--calib", calib, "Stereo calibration (YAML or XML, from reefmesh calibrate)")
        ->required();
    cmd->add_option("--out", out, "Output folder (created; a rerun resumes it)")->required();
    cmd->add_option("--threads", threads, "Worker threads (run.threads; 0 = all cores)")->check(CLI::Number);
    cmd->add_option("--offset", offset,
                    "Right camera offset in frames (right frame j = left frame j + N); skips "
                    "automatic sync")
        ->check(CLI::Number);
    cmd->add_option("--segment", segment,
                    "Only this part of the dive, START:END in seconds on the left video's clock "
                    "(START: = to the end), plus --segment-overlap seconds after END; frame "
                    "indices stay those of the whole dive. Join the parts with reefmesh merge");
    cmd->add_option("--segment-overlap", segment_overlap,
                    "Seconds a segment runs on past END (run.segment_overlap_s)")
        ->check(CLI::NonNegativeNumber);
    config.Add(cmd);
  }
  RunCommandArgs Args() const {
    RunCommandArgs args{ParseChapterList(left), ParseChapterList(right), calib, out, std::nullopt};
    if (!segment.empty()) args.segment = ParseSegmentSpec(segment);
    return args;
  }
  Config LoadWithFlags(const CLI::App* cmd) const {
    std::vector<std::string> sets = config.overrides;
    AddFlagOverride(cmd, "--threads", "run.threads", threads, sets);
    AddFlagOverride(cmd, "--segment-overlap", "run.segment_overlap_s", segment_overlap, sets);
    if (cmd->count("--offset") > 0) {
      sets.push_back("sync.method=fixed");
      sets.push_back("sync.fixed_offset_frames=" + offset);
    }
    return LoadConfig(config.config_path, sets);
  }
};

}  // namespace

Command RegisterRunCommand(CLI::App& app) {
  auto f = std::make_shared<DiveFlags>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "Reconstruct a whole stereo dive: decode both videos, synchronise them (audio, else "
      "visual), select stereo pairs by sharpness and overlap, and reconstruct every pair in a "
      "parallel flow graph that builds one map. Writes into --out: mesh.ply, points.ply, "
      "trajectory.txt, colmap/, metrics.csv, preview.png, pairs.csv, pairs/<index>/ (each "
      "finished pair, with its resume checkpoint), run.json and run.log. Ctrl-C finishes the "
      "pairs in flight and stops; running the same command again resumes.");
  f->Add(cmd);
  cmd->add_flag("--resume", f->resume,
                "Resume an interrupted run (also the default: finished pairs in --out are kept)");
  return {cmd, [cmd, f] {
            const Config config = f->LoadWithFlags(cmd);
            InstallInterruptHandlers();
            if (RunDive(f->Args(), config) == RunStatus::kInterrupted) {
              throw ProcessingError("interrupted: finished pairs are kept in " + f->out +
                                    "; run the same command again to resume");
            }
          }};
}

Command RegisterExtractCommand(CLI::App& app) {
  auto f = std::make_shared<DiveFlags>();
  CLI::App* cmd = app.add_subcommand(
      "extract",
      "Write the automatically selected stereo pairs of a dive as images (as recorded, or "
      "undistorted and rectified) with pairs.csv, for Metashape, COLMAP and other tools.");
  f->Add(cmd);
  cmd->add_flag("--rectified", f->rectified, "Undistort and rectify the pairs");
  return {cmd, [cmd, f] {
            const Config config = f->LoadWithFlags(cmd);
            InstallInterruptHandlers();
            ExtractPairs(f->Args(), config, f->rectified);
          }};
}

}  // namespace reefmesh
