// `reefmesh synth` flags.
#include <spdlog/spdlog.h>

#include "cli/command.h"
#include "synth_command.h"

namespace reefmesh {
namespace {

struct SynthFlags {
  ConfigFlags config;
  std::string out_dir, preset;
  // Numbers stay text here: the config loader parses and checks them like any --set value.
  std::string seed, duration;
  bool no_audio = false;
};

}  // namespace

Command RegisterSynthCommand(CLI::App& app) {
  auto f = std::make_shared<SynthFlags>();
  CLI::App* cmd = app.add_subcommand(
      "synth",
      "Render a synthetic stereo dive over a procedural seafloor with exact ground truth: "
      "left.mp4, "
      "right.mp4 (H.264, AAC audio; the right camera starts right_offset_frames later), "
      "calib.yaml, "
      "gt_poses.csv, gt_poses_right.csv, offset_frames.txt, blur_frames.csv, gt_height.f32, "
      "gt_surface.ply, scene.yaml (docs/dive_format.md). Deterministic for a seed. See "
      "docs/synth.md.");
  cmd->add_option("--out", f->out_dir, "Output folder (created if missing)")->required();
  cmd->add_option(
      "--preset", f->preset,
      "clear|turbid|tiny starting options (default: the config's preset key, else clear)");
  cmd->add_option("--seed", f->seed, "Random seed (same seed, same dive)")->check(CLI::Number);
  cmd->add_option("--duration", f->duration, "Length of the left video, seconds")
      ->check(CLI::Number);
  cmd->add_flag("--no-audio", f->no_audio, "Write the videos without an audio track");
  f->config.Add(cmd);

  return {
      cmd, [cmd, f] {
        std::vector<std::string> sets = f->config.overrides;
        AddFlagOverride(cmd, "--seed", "seed", f->seed, sets);
        AddFlagOverride(cmd, "--duration", "duration_s", f->duration, sets);
        if (f->no_audio) sets.push_back("audio.enabled=false");
        const SynthOptions options = LoadSynthOptions(f->preset, f->config.config_path, sets);
        const DiveSummary s = RenderDive(options, f->out_dir);
        spdlog::info(
            "synth: wrote {} ({} left, {} right frames, {} blurred); {:.2f} s per stereo frame, "
            "{:.1f} s set-up",
            f->out_dir, s.left_frames, s.right_frames, s.blurred_frames, s.seconds_per_frame,
            s.setup_s);
      }};
}

}  // namespace reefmesh
