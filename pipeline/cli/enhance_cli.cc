// `reefmesh enhance` flags.
#include "cli/command.h"
#include "enhance_command.h"
#include "util/status.h"

namespace reefmesh {
namespace {

struct EnhanceFlags {
  ConfigFlags config;
  EnhanceCommandArgs args;
  // Numbers stay text here: the config loader parses and checks them like any --set value.
  std::string method, distribution, tiles, range, alpha, clip_limit, nbins;
};

}  // namespace

Command RegisterEnhanceCommand(CLI::App& app) {
  auto f = std::make_shared<EnhanceFlags>();
  CLI::App* cmd = app.add_subcommand(
      "enhance",
      "Enhance one image (CLAHE as MATLAB adapthisteq, histogram equalisation, stretch). Colour "
      "images are enhanced on the lightness only: CIE L*a*b*, L scaled to [0, 1] by L/100, "
      "chroma kept, as MATLAB's documentation does. Flags left out take MATLAB's defaults "
      "(uniform, ClipLimit 0.01, NumTiles 8x8, NBins 256, Range full).");
  cmd->add_option("--in", f->args.in_path, "Input image (grey or colour, 8 or 16 bit)")->required();
  cmd->add_option("--out", f->args.out_path, "Output image; format from the extension")->required();
  cmd->add_option("--method", f->method, "none|he|stretch|clahe (default clahe)");
  cmd->add_option("--distribution", f->distribution,
                  "uniform|exponential|rayleigh (default uniform)");
  cmd->add_option("--alpha", f->alpha,
                  "Distribution parameter for exponential/rayleigh (default 0.4)")
      ->check(CLI::Number);
  cmd->add_option("--clip-limit", f->clip_limit, "Contrast limit in [0, 1] (default 0.01)")
      ->check(CLI::Number);
  cmd->add_option("--tiles", f->tiles, "Tile grid ROWSxCOLS, MATLAB NumTiles order (default 8x8)");
  cmd->add_option("--nbins", f->nbins, "Histogram bins (default 256)")->check(CLI::Number);
  cmd->add_option("--range", f->range, "full|original output range (default full)");
  f->config.Add(cmd);

  return {cmd, [cmd, f] {
            std::vector<std::string> sets = f->config.overrides;
            AddFlagOverride(cmd, "--method", "enhance.method", f->method, sets);
            AddFlagOverride(cmd, "--distribution", "enhance.clahe.distribution", f->distribution,
                            sets);
            AddFlagOverride(cmd, "--alpha", "enhance.clahe.alpha", f->alpha, sets);
            AddFlagOverride(cmd, "--clip-limit", "enhance.clahe.clip_limit", f->clip_limit, sets);
            if (cmd->count("--tiles") > 0) {
              sets.push_back("enhance.clahe.num_tiles=" + ParseTilesFlag(f->tiles));
            }
            AddFlagOverride(cmd, "--nbins", "enhance.clahe.nbins", f->nbins, sets);
            AddFlagOverride(cmd, "--range", "enhance.clahe.range", f->range, sets);
            RunEnhanceCommand(f->args, LoadConfig(f->config.config_path, sets));
          }};
}

}  // namespace reefmesh
