#pragma once
// Options of the synthetic stereo dive renderer (`reefmesh synth`), one struct per part of the
// model, and the named presets. Lengths in metres, angles in degrees, times in seconds; the world
// frame is metric with z up, the mean seafloor at z = 0 and the transect along +x.

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

struct SynthCameraOptions {
  // Image size in pixels (even, for yuv420p).
  int width = 1280;
  int height = 720;
  // Horizontal field of view of the pinhole part of the left camera, degrees.
  double hfov_deg = 65.0;
  // Principal point offset of the left camera from the image centre, pixels [x, y].
  std::vector<double> principal_offset_px = {6.5, -4.0};
  // Left distortion k1 k2 p1 p2 k3 (OpenCV); the videos are rendered through it.
  std::vector<double> distortion_left = {-0.12, 0.045, 0.0006, -0.0004, -0.008};
  // Right camera: focal length relative to the left, principal point offset and distortion.
  double right_focal_scale = 1.004;
  std::vector<double> right_principal_offset_px = {-5.0, 3.5};
  std::vector<double> distortion_right = {-0.115, 0.040, -0.0005, 0.0003, -0.006};
  // Stereo baseline along the left camera's x axis, metres.
  double baseline_m = 0.15;
  // Small misalignment of the right camera: rotation [rx, ry, rz] (degrees, right_from_left)
  // and translation offsets [dy, dz] (metres) added to T.
  std::vector<double> rig_rotation_deg = {0.4, -0.8, 0.25};
  std::vector<double> rig_offset_m = {0.002, -0.003};

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("width", width);
    v("height", height);
    v("hfov_deg", hfov_deg);
    v("principal_offset_px", principal_offset_px);
    v("distortion_left", distortion_left);
    v("right_focal_scale", right_focal_scale);
    v("right_principal_offset_px", right_principal_offset_px);
    v("distortion_right", distortion_right);
    v("baseline_m", baseline_m);
    v("rig_rotation_deg", rig_rotation_deg);
    v("rig_offset_m", rig_offset_m);
  }
};

struct SynthTrajectoryOptions {
  // Mean altitude of the left camera above the mean seafloor (z = 0), metres.
  double altitude_m = 2.0;
  // Mean speed along +x, metres per second.
  double speed_mps = 0.4;
  // Camera tilt from nadir towards the direction of travel, degrees (0 = straight down).
  double forward_tilt_deg = 8.0;
  // Slow wander amplitudes (smooth sums of sines): altitude, cross-track position, speed
  // fraction, yaw, pitch, roll.
  double altitude_wander_m = 0.2;
  double lateral_wander_m = 0.25;
  double speed_wander_fraction = 0.15;
  double yaw_wander_deg = 6.0;
  double pitch_wander_deg = 3.0;
  double roll_wander_deg = 4.0;
  // Period of the slowest wander component, seconds (others are faster, up to 3x).
  double wander_period_s = 14.0;
  // Camera shake: rotation and translation amplitudes, and its centre frequency.
  double shake_rotation_deg = 0.15;
  double shake_translation_m = 0.002;
  double shake_frequency_hz = 4.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("altitude_m", altitude_m);
    v("speed_mps", speed_mps);
    v("forward_tilt_deg", forward_tilt_deg);
    v("altitude_wander_m", altitude_wander_m);
    v("lateral_wander_m", lateral_wander_m);
    v("speed_wander_fraction", speed_wander_fraction);
    v("yaw_wander_deg", yaw_wander_deg);
    v("pitch_wander_deg", pitch_wander_deg);
    v("roll_wander_deg", roll_wander_deg);
    v("wander_period_s", wander_period_s);
    v("shake_rotation_deg", shake_rotation_deg);
    v("shake_translation_m", shake_translation_m);
    v("shake_frequency_hz", shake_frequency_hz);
  }
};

struct SynthSeafloorOptions {
  // Height grid spacing, metres; the true surface is the bilinear interpolation of this grid.
  double grid_spacing_m = 0.005;
  // Albedo texture spacing, metres (about the pixel footprint or finer).
  double texel_m = 0.002;
  // Extra seafloor beyond the widest view of the camera, metres.
  double margin_m = 0.5;
  // Rolling relief: amplitude and wavelength of the low-frequency noise.
  double relief_m = 0.12;
  double relief_wavelength_m = 2.5;
  // Coral heads: density, height and radius ranges.
  double coral_per_m2 = 0.35;
  double coral_height_min_m = 0.12;
  double coral_height_max_m = 0.45;
  double coral_radius_min_m = 0.15;
  double coral_radius_max_m = 0.5;
  // Boulders: density, height and radius ranges.
  double boulder_per_m2 = 0.2;
  double boulder_height_min_m = 0.06;
  double boulder_height_max_m = 0.2;
  double boulder_radius_min_m = 0.08;
  double boulder_radius_max_m = 0.25;
  // Sand ripples: amplitude and wavelength.
  double ripple_amplitude_m = 0.01;
  double ripple_wavelength_m = 0.09;
  // Albedo: octaves of the multi-scale noise, spot density (per m^2) and mean spot radius,
  // branch (thin ridge) network scale and contrast in [0, 1].
  int texture_octaves = 10;
  double spots_per_m2 = 150.0;
  double spot_radius_m = 0.012;
  double branch_scale_m = 0.15;
  double texture_contrast = 0.85;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("grid_spacing_m", grid_spacing_m);
    v("texel_m", texel_m);
    v("margin_m", margin_m);
    v("relief_m", relief_m);
    v("relief_wavelength_m", relief_wavelength_m);
    v("coral_per_m2", coral_per_m2);
    v("coral_height_min_m", coral_height_min_m);
    v("coral_height_max_m", coral_height_max_m);
    v("coral_radius_min_m", coral_radius_min_m);
    v("coral_radius_max_m", coral_radius_max_m);
    v("boulder_per_m2", boulder_per_m2);
    v("boulder_height_min_m", boulder_height_min_m);
    v("boulder_height_max_m", boulder_height_max_m);
    v("boulder_radius_min_m", boulder_radius_min_m);
    v("boulder_radius_max_m", boulder_radius_max_m);
    v("ripple_amplitude_m", ripple_amplitude_m);
    v("ripple_wavelength_m", ripple_wavelength_m);
    v("texture_octaves", texture_octaves);
    v("spots_per_m2", spots_per_m2);
    v("spot_radius_m", spot_radius_m);
    v("branch_scale_m", branch_scale_m);
    v("texture_contrast", texture_contrast);
  }
};

struct SynthWaterOptions {
  // Per-channel attenuation coefficient [r, g, b], 1/m (red is lost first).
  std::vector<double> attenuation_per_m = {0.30, 0.075, 0.065};
  // Per-channel backscatter at infinite distance [r, g, b], linear radiance.
  std::vector<double> backscatter = {0.012, 0.05, 0.065};
  // Backscatter build-up coefficient [r, g, b], 1/m.
  std::vector<double> backscatter_per_m = {0.25, 0.2, 0.2};
  // Ambient down-welling light [r, g, b] on an upward-facing surface, linear radiance.
  std::vector<double> ambient = {0.06, 0.13, 0.15};
  // Two lamps beside the camera: lateral offset, intensity (radiance at 1 m on axis), cone
  // falloff exponent (cos^n) and the direction they are toed in, degrees.
  double lamp_offset_m = 0.3;
  double lamp_intensity = 2.5;
  double lamp_cone_exponent = 3.0;
  double lamp_toe_in_deg = 4.0;
  // Vignetting: cos^n of the angle off the optical axis.
  double vignetting_power = 3.0;
  // Marine snow: particles per m^3, mean radius, brightness relative to the lamp, defocus blur
  // (pixels of blur radius per dioptre away from the focus distance) and drift speed (m/s).
  double snow_per_m3 = 40.0;
  double snow_radius_m = 0.0015;
  double snow_brightness = 1.2;
  double snow_defocus_px_per_dioptre = 3.0;
  double snow_focus_m = 2.0;
  double snow_drift_mps = 0.03;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("attenuation_per_m", attenuation_per_m);
    v("backscatter", backscatter);
    v("backscatter_per_m", backscatter_per_m);
    v("ambient", ambient);
    v("lamp_offset_m", lamp_offset_m);
    v("lamp_intensity", lamp_intensity);
    v("lamp_cone_exponent", lamp_cone_exponent);
    v("lamp_toe_in_deg", lamp_toe_in_deg);
    v("vignetting_power", vignetting_power);
    v("snow_per_m3", snow_per_m3);
    v("snow_radius_m", snow_radius_m);
    v("snow_brightness", snow_brightness);
    v("snow_defocus_px_per_dioptre", snow_defocus_px_per_dioptre);
    v("snow_focus_m", snow_focus_m);
    v("snow_drift_mps", snow_drift_mps);
  }
};

struct SynthSensorOptions {
  // Exposure: linear radiance to [0, 1] sensor value.
  double exposure = 2.0;
  // Shot noise: variance per unit signal; read noise standard deviation (both in [0, 1] units).
  double shot_noise = 0.0004;
  double read_noise = 0.004;
  // Display gamma applied before 8-bit quantisation.
  double gamma = 2.2;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("exposure", exposure);
    v("shot_noise", shot_noise);
    v("read_noise", read_noise);
    v("gamma", gamma);
  }
};

struct SynthBlurOptions {
  // Number of blurred stretches, placed at random (from the seed) without overlap.
  int stretches = 2;
  // Length of each stretch, frames.
  int stretch_frames = 12;
  // Exposure time of a blurred frame, seconds, integrated over `subframes` poses.
  double exposure_s = 0.033;
  int subframes = 10;
  // Extra angular speed during a blurred stretch (a jerk of the rig), degrees per second.
  double jerk_deg_per_s = 20.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("stretches", stretches);
    v("stretch_frames", stretch_frames);
    v("exposure_s", exposure_s);
    v("subframes", subframes);
    v("jerk_deg_per_s", jerk_deg_per_s);
  }
};

struct SynthAudioOptions {
  // Whether the videos carry an audio track.
  bool enabled = true;
  int sample_rate_hz = 48000;
  int bitrate_bps = 64000;
  // Clicks: mean rate (Poisson), amplitude and decay time.
  double click_rate_hz = 0.8;
  double click_amplitude = 0.5;
  double click_decay_s = 0.003;
  // Per-camera gain of the clicks and ambient noise amplitude [left, right].
  std::vector<double> gain = {1.0, 0.7};
  std::vector<double> ambient_noise = {0.02, 0.035};

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("enabled", enabled);
    v("sample_rate_hz", sample_rate_hz);
    v("bitrate_bps", bitrate_bps);
    v("click_rate_hz", click_rate_hz);
    v("click_amplitude", click_amplitude);
    v("click_decay_s", click_decay_s);
    v("gain", gain);
    v("ambient_noise", ambient_noise);
  }
};

struct SynthVideoOptions {
  // x264 constant rate factor and speed preset.
  int crf = 20;
  std::string x264_preset = "medium";
  // Encoder threads (fixed, so files are reproducible).
  int encoder_threads = 1;
  // Keyframe interval, frames.
  int gop_frames = 60;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("crf", crf);
    v("x264_preset", x264_preset);
    v("encoder_threads", encoder_threads);
    v("gop_frames", gop_frames);
  }
};

struct SynthGroundTruthOptions {
  // Seafloor mesh (gt_surface.ply) vertex step, in height-grid cells (1 = the exact grid; the
  // exact surface is always in gt_height.f32).
  int mesh_step_cells = 2;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("mesh_step_cells", mesh_step_cells);
  }
};

struct SynthOptions {
  // Seed of every random choice; same seed and options give the same dive.
  int64_t seed = 1;
  // Name of the preset these options started from (informational, written to scene.yaml).
  std::string preset = "clear";
  // Length of the left video, seconds, and frame rate.
  double duration_s = 20.0;
  int fps = 30;
  // The right camera started this many frames after the left (negative: before): right frame j
  // shows the instant of left frame j + right_offset_frames. Both videos end at the same instant.
  int right_offset_frames = 7;
  SynthCameraOptions camera;
  SynthTrajectoryOptions trajectory;
  SynthSeafloorOptions seafloor;
  SynthWaterOptions water;
  SynthSensorOptions sensor;
  SynthBlurOptions blur;
  SynthAudioOptions audio;
  SynthVideoOptions video;
  SynthGroundTruthOptions ground_truth;

  int left_frame_count() const;
  int right_frame_count() const;
  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("seed", seed);
    v("preset", preset);
    v("duration_s", duration_s);
    v("fps", fps);
    v("right_offset_frames", right_offset_frames);
    v("camera", camera);
    v("trajectory", trajectory);
    v("seafloor", seafloor);
    v("water", water);
    v("sensor", sensor);
    v("blur", blur);
    v("audio", audio);
    v("video", video);
    v("ground_truth", ground_truth);
  }
};

// Named starting points: `clear` (good visibility), `turbid` (green coastal water, strong
// backscatter, snow and noise: raw-frame SIFT struggles) and `tiny` (clear, 320x240, 2.5 s, for
// unit tests of later stages; renders in seconds).
enum class SynthPreset { kClear, kTurbid, kTiny };
constexpr std::array<EnumName<SynthPreset>, 3> kSynthPresetNames{{
    {SynthPreset::kClear, "clear"},
    {SynthPreset::kTurbid, "turbid"},
    {SynthPreset::kTiny, "tiny"},
}};
constexpr std::span<const EnumName<SynthPreset>> EnumNames(SynthPreset) {
  return kSynthPresetNames;
}

SynthOptions SynthPresetOptions(SynthPreset preset);

}  // namespace reefmesh
