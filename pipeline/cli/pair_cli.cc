// `reefmesh pair` flags.
#include "cli/command.h"
#include "pair_command.h"
#include "util/status.h"

namespace reefmesh {
namespace {

struct PairFlags {
  ConfigFlags config;
  PairCommandArgs args;
  std::string enhance, features, match, outlier, subpixel, distribution;
};

}  // namespace

Command RegisterPairCommand(CLI::App& app) {
  auto f = std::make_shared<PairFlags>();
  CLI::App* cmd = app.add_subcommand(
      "pair",
      "Reconstruct one stereo pair: enhancement, features, matching, the paper's mean-distance "
      "rule, geometric filters, triangulation and a 2.5D Delaunay surface. Writes points.ply, "
      "mesh.ply (metres, left camera frame, OpenCV axes), matches.png and stats.json into --out. "
      "Without --calib only matches.png and stats.json are written.");
  cmd->add_option("--left", f->args.left_path, "Left image")->required();
  cmd->add_option("--right", f->args.right_path, "Right image")->required();
  cmd->add_option("--calib", f->args.calib_path, "Stereo calibration (YAML or XML)");
  cmd->add_option("--out", f->args.out_dir, "Output folder (created)")->required();
  cmd->add_option("--enhance", f->enhance, "none|he|stretch|clahe (enhance.method)");
  cmd->add_option("--distribution", f->distribution,
                  "CLAHE distribution uniform|exponential|rayleigh (enhance.clahe.distribution)");
  cmd->add_option("--features", f->features, "sift|orb|akaze|brisk (features.type)");
  cmd->add_option("--match", f->match, "brute_force|flann (match.matcher)");
  cmd->add_option("--outlier-rule", f->outlier,
                  "The paper's mean rule on: off|descriptor|pixel (outlier_rule.distance)");
  cmd->add_option("--subpixel", f->subpixel, "true|false: sub-pixel disparity refinement "
                                             "(filters.subpixel.enabled)");
  f->config.Add(cmd);

  return {cmd, [cmd, f] {
            std::vector<std::string> sets = f->config.overrides;
            AddFlagOverride(cmd, "--enhance", "enhance.method", f->enhance, sets);
            AddFlagOverride(cmd, "--distribution", "enhance.clahe.distribution", f->distribution, sets);
            AddFlagOverride(cmd, "--features", "features.type", f->features, sets);
            AddFlagOverride(cmd, "--match", "match.matcher", f->match, sets);
            AddFlagOverride(cmd, "--outlier-rule", "outlier_rule.distance", f->outlier, sets);
            AddFlagOverride(cmd, "--subpixel", "filters.subpixel.enabled", f->subpixel, sets);
            const PairStatus status = RunPairCommand(f->args, LoadConfig(f->config.config_path, sets));
            if (status == PairStatus::kNoMatches) {
              throw ProcessingError("no match survived matching and filtering; see " +
                                    f->args.out_dir + "/stats.json and matches.png");
            }
            if (status == PairStatus::kNoValidPoints) {
              throw ProcessingError("matches survived but no triangulated point is valid; see " +
                                    f->args.out_dir + "/stats.json");
            }
          }};
}

}  // namespace reefmesh
