// reefmesh: the command-line entry point. Thin: parses flags, loads the configuration and calls
// the commands in pipeline/. Exit codes: 0 success; 2 for anything the user can fix (usage,
// config, missing or invalid input); 1 for a failure while processing.

#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "config.h"
#include "enhance_command.h"
#include "reefmesh/version.h"
#include "util/status.h"

namespace reefmesh {
namespace {

constexpr int kExitOk = 0;
constexpr int kExitProcessing = 1;
constexpr int kExitUser = 2;

// Flags shared by every command that reads the configuration.
struct ConfigFlags {
  std::string config_path;
  std::vector<std::string> overrides;
  void Add(CLI::App* cmd) {
    cmd->add_option("--config", config_path, "YAML configuration (see config/default.yaml)")
        ->check(CLI::ExistingFile);
    cmd->add_option("--set", overrides, "Override one option, key=value (repeatable), e.g. "
                                        "--set enhance.clahe.alpha=0.5")
        ->take_all();
  }
};

// Converts "RxC" (MATLAB NumTiles order: rows first) into a YAML list "[R, C]".
std::string ParseTiles(const std::string& text) {
  const size_t x = text.find_first_of("xX");
  try {
    if (x != std::string::npos) {
      size_t used_r = 0, used_c = 0;
      const int r = std::stoi(text.substr(0, x), &used_r);
      const int c = std::stoi(text.substr(x + 1), &used_c);
      if (used_r == x && used_c == text.size() - x - 1) {
        return "[" + std::to_string(r) + ", " + std::to_string(c) + "]";
      }
    }
  } catch (const std::exception&) {
  }
  throw InputError("--tiles " + text + ": expected ROWSxCOLS, e.g. 8x8 (MATLAB NumTiles order)");
}

int Main(int argc, char** argv) {
  auto logger = spdlog::stderr_color_mt("reefmesh");
  spdlog::set_default_logger(logger);
  spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");

  CLI::App app{"reefmesh: 3D seafloor meshes from underwater stereo dive videos"};
  app.set_version_flag("--version", std::string("reefmesh ") + kVersion);
  app.require_subcommand(1);
  bool verbose = false;
  app.add_flag("-v,--verbose", verbose, "Log debug messages");

  // enhance
  ConfigFlags enhance_config;
  // Numbers stay text here: the config loader parses and checks them like any --set value.
  std::string in_path, out_path, method, distribution, tiles, range, alpha, clip_limit, nbins;
  CLI::App* enhance = app.add_subcommand(
      "enhance",
      "Enhance one image (CLAHE as MATLAB adapthisteq, histogram equalisation, stretch). Colour "
      "images are enhanced on the lightness only: CIE L*a*b*, L scaled to [0, 1] by L/100, "
      "chroma kept, as MATLAB's documentation does. Flags left out take MATLAB's defaults "
      "(uniform, ClipLimit 0.01, NumTiles 8x8, NBins 256, Range full).");
  enhance->add_option("--in", in_path, "Input image (grey or colour, 8 or 16 bit)")->required();
  enhance->add_option("--out", out_path, "Output image; format from the extension")->required();
  enhance->add_option("--method", method, "none|he|stretch|clahe (default clahe)");
  enhance->add_option("--distribution", distribution, "uniform|exponential|rayleigh (default uniform)");
  enhance->add_option("--alpha", alpha, "Distribution parameter for exponential/rayleigh (default 0.4)")
      ->check(CLI::Number);
  enhance->add_option("--clip-limit", clip_limit, "Contrast limit in [0, 1] (default 0.01)")
      ->check(CLI::Number);
  enhance->add_option("--tiles", tiles, "Tile grid ROWSxCOLS, MATLAB NumTiles order (default 8x8)");
  enhance->add_option("--nbins", nbins, "Histogram bins (default 256)")->check(CLI::Number);
  enhance->add_option("--range", range, "full|original output range (default full)");
  enhance_config.Add(enhance);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kExitOk : kExitUser;
  }
  if (verbose) spdlog::set_level(spdlog::level::debug);

  try {
    if (*enhance) {
      std::vector<std::string> sets = enhance_config.overrides;
      auto flag = [&](const char* name, const std::string& key, const std::string& value) {
        if (enhance->count(name) > 0) sets.push_back(key + "=" + value);
      };
      flag("--method", "enhance.method", method);
      flag("--distribution", "enhance.clahe.distribution", distribution);
      flag("--alpha", "enhance.clahe.alpha", alpha);
      flag("--clip-limit", "enhance.clahe.clip_limit", clip_limit);
      if (enhance->count("--tiles") > 0) sets.push_back("enhance.clahe.num_tiles=" + ParseTiles(tiles));
      flag("--nbins", "enhance.clahe.nbins", nbins);
      flag("--range", "enhance.clahe.range", range);
      const Config config = LoadConfig(enhance_config.config_path, sets);
      RunEnhanceCommand({in_path, out_path}, config);
    }
  } catch (const InputError& e) {
    spdlog::error("{}", e.what());
    return kExitUser;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return kExitProcessing;
  }
  return kExitOk;
}

}  // namespace
}  // namespace reefmesh

int main(int argc, char** argv) { return reefmesh::Main(argc, argv); }
