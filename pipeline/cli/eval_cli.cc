// `reefmesh eval` flags.
#include "cli/command.h"
#include "config.h"
#include "eval_command.h"

namespace reefmesh {
namespace {

struct EvalFlags {
  ConfigFlags config;
  EvalCommandArgs args;
  std::string align;  // text: the config loader parses and checks it like any --set value
};

}  // namespace

Command RegisterEvalCommand(CLI::App& app) {
  auto f = std::make_shared<EvalFlags>();
  CLI::App* cmd = app.add_subcommand(
      "eval",
      "Score a reconstruction of a synthetic dive against its ground truth: accuracy (vertex to "
      "true surface distance, mm), completeness (share of the surface seen by the left camera "
      "that has a vertex within 5 cm) and trajectory error (ATE, drift, scale). See docs/eval.md.");
  cmd->add_option("--gt", f->args.gt_dir,
                  "Synthetic dive directory (scene.yaml, gt_height.f32, gt_poses.csv, calib.yaml)")
      ->required();
  cmd->add_option("--mesh", f->args.mesh_path,
                  "Reconstruction PLY, metres, in the left camera frame of the first trajectory "
                  "pose (frame 0 without --trajectory)")
      ->required();
  cmd->add_option("--trajectory", f->args.trajectory_path,
                  "Trajectory: 'left_frame timestamp tx ty tz qx qy qz qw' or TUM 8 columns");
  cmd->add_option("--align", f->align,
                  "none (default: the first pose's true pose, no fitting) | icp (then ICP of the "
                  "vertices onto the true surface)");
  cmd->add_option("--out", f->args.out_path, "eval.json to write")->required();
  cmd->add_option("--coverage", f->args.coverage_path,
                  "Also write this PNG of the completeness cells (one pixel per cell, +y up): "
                  "green covered, red seen but not covered (holes), black not seen");
  f->config.Add(cmd);

  return {cmd, [cmd, f] {
            std::vector<std::string> sets = f->config.overrides;
            AddFlagOverride(cmd, "--align", "eval.align", f->align, sets);
            RunEvalCommand(f->args, LoadOptionsFromFiles<EvalConfig>(f->config.config_path, sets));
          }};
}

}  // namespace reefmesh
