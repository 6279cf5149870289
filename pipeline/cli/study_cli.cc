// `reefmesh study` flags.
#include "cli/command.h"
#include "study_command.h"
#include "util/status.h"

namespace reefmesh {
namespace {

struct StudyFlags {
  ConfigFlags config;
  StudyCommandArgs args;
  // Numbers stay text here: the config loader parses and checks them like any --set value.
  std::string tiles, alpha, clip_limit, nbins, range;
};

}  // namespace

Command RegisterStudyCommand(CLI::App& app) {
  auto f = std::make_shared<StudyFlags>();
  CLI::App* cmd = app.add_subcommand(
      "study",
      "The paper's study on a set of stereo pairs: the grid enhancement x features x stage "
      "(matched, "
      "after the paper's mean rule, after the geometric filters), with depth accuracy where ground "
      "truth exists. Writes results.csv, table1.md, table2.md (the paper's Tables 1 and 2) and "
      "report.html into --out. The other pipeline options come from --config/--set.");
  cmd->add_option("--pairs", f->args.pairs,
                  "LIST.csv (header name,left,right[,calib,gt,gt_kind,gt_scale]; paths relative to "
                  "it) or a folder of <name>_L/_R, <name>_left/_right, imL/imR or im0/im1 images")
      ->required();
  cmd->add_option("--out", f->args.out_dir, "Output folder (created)")->required();
  cmd->add_option("--enhance", f->args.enhancements,
                  "Enhancements, comma separated: none,he,stretch,clahe-uniform,clahe-exponential,"
                  "clahe-rayleigh (default all)")
      ->delimiter(',');
  cmd->add_option("--features", f->args.features,
                  "Detectors, comma separated: sift,orb,akaze,brisk (default all)")
      ->delimiter(',');
  cmd->add_option("--stages", f->args.stages,
                  "Stages reported, comma separated: matched,outlier_rule,filters (default all)")
      ->delimiter(',');
  cmd->add_option("--threads", f->args.threads, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--alpha", f->alpha, "CLAHE exponential/rayleigh parameter (enhance.clahe.alpha)")
      ->check(CLI::Number);
  cmd->add_option("--clip-limit", f->clip_limit,
                  "CLAHE contrast limit in [0, 1] (enhance.clahe.clip_limit)")
      ->check(CLI::Number);
  cmd->add_option("--tiles", f->tiles,
                  "CLAHE tile grid ROWSxCOLS, MATLAB NumTiles order (enhance.clahe.num_tiles)");
  cmd->add_option("--nbins", f->nbins, "CLAHE histogram bins (enhance.clahe.nbins)")
      ->check(CLI::Number);
  cmd->add_option("--range", f->range, "CLAHE output range full|original (enhance.clahe.range)");
  f->config.Add(cmd);

  return {cmd, [cmd, f] {
            std::vector<std::string> sets = f->config.overrides;
            AddFlagOverride(cmd, "--alpha", "enhance.clahe.alpha", f->alpha, sets);
            AddFlagOverride(cmd, "--clip-limit", "enhance.clahe.clip_limit", f->clip_limit, sets);
            if (cmd->count("--tiles") > 0)
              sets.push_back("enhance.clahe.num_tiles=" + ParseTilesFlag(f->tiles));
            AddFlagOverride(cmd, "--nbins", "enhance.clahe.nbins", f->nbins, sets);
            AddFlagOverride(cmd, "--range", "enhance.clahe.range", f->range, sets);
            RunStudyCommand(f->args, LoadConfig(f->config.config_path, sets));
          }};
}

}  // namespace reefmesh
