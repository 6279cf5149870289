#pragma once
// `reefmesh synth`: renders a synthetic stereo dive with exact ground truth into a folder.
//
// Output folder, in the renderer/scorer contract docs/dive_format.md (details in docs/synth.md):
//   left.mp4, right.mp4    H.264 yuv420p 30 fps, AAC mono audio unless audio.enabled = false
//   calib.yaml             stereo calibration (cv2.FileStorage YAML, X_right = R X_left + T)
//   gt_poses.csv           world_from_left 4x4 per left frame (left_frame,time_s,T00..T33)
//   gt_poses_right.csv     world_from_right at the instant of each left frame
//   offset_frames.txt      right frame j shows the instant of left frame j + offset
//   blur_frames.csv        camera,frame,left_frame of every motion-blurred frame
//   gt_height.f32          the exact height grid the renderer intersects (float32 LE)
//   gt_surface.ply         the same surface as a mesh (world frame)
//   gt_trajectory_left.txt world_from_left as `left_frame_index timestamp tx ty tz qx qy qz qw`
//   scene.yaml             height_grid mapping, preset, altitude, speed, FOV, overlap, all options
//   render_stats.json      timings and per-frame pixel hashes (timings differ between runs)
// Tests create tiny scenes with RenderDive(SynthPresetOptions(SynthPreset::kTiny), dir).

#include <string>
#include <vector>

#include "synth/synth_options.h"

namespace reefmesh {

// Preset (given, else the config's `preset` key, else clear), then the config file, then the
// overrides, then Check(). Throws InputError naming the key and value.
SynthOptions LoadSynthOptions(const std::string& preset_name, const std::string& config_path,
                              const std::vector<std::string>& overrides);

struct DiveSummary {
  int left_frames = 0, right_frames = 0, blurred_frames = 0;
  double setup_s = 0;            // seafloor, texture and ray tables
  double render_s = 0;           // rendering and encoding of all frames
  double seconds_per_frame = 0;  // render_s per stereo instant
};

// Renders the dive into `out_dir` (created if missing; files are replaced atomically). Parallel
// with oneTBB; the result does not depend on the thread count. Throws InputError for invalid
// options, ProcessingError when a write fails.
DiveSummary RenderDive(const SynthOptions& options, const std::string& out_dir);

}  // namespace reefmesh
