// `reefmesh merge` flags.
#include "cli/command.h"
#include "config.h"
#include "merge_command.h"

namespace reefmesh {
namespace {

struct MergeFlags {
  ConfigFlags config;
  MergeCommandArgs args;
};

}  // namespace

Command RegisterMergeCommand(CLI::App& app) {
  auto f = std::make_shared<MergeFlags>();
  CLI::App* cmd = app.add_subcommand(
      "merge",
      "Join the segment runs of one dive (reefmesh run --segment START:END, e.g. on several "
      "nodes) into one map: each segment is registered to the one before it from their overlap "
      "alone (descriptor matches of the overlap pairs' checkpoints, robust rigid fit), and one "
      "mesh.ply, points.ply, trajectory.txt, metrics.csv, preview.png and merge.json are written "
      "in the first segment's frame. A segment that cannot be joined stays in its own frame under "
      "--out/segments/<k>/. See docs/segments.md.");
  cmd->add_option("segments", f->args.segment_dirs,
                  "Output folders of the segment runs (any order)")
      ->required()
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--out", f->args.out_dir, "Output folder (created)")->required();
  cmd->add_option(
      "--calib", f->args.calib_path,
      "Stereo calibration for merge.alignment.method=pnp (default: the runs' own, from run.json)");
  f->config.Add(cmd);
  return {cmd,
          [f] { MergeSegments(f->args, LoadConfig(f->config.config_path, f->config.overrides)); }};
}

}  // namespace reefmesh
