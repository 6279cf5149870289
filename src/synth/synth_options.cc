#include "synth/synth_options.h"

#include <cmath>

#include "util/check.h"

namespace reefmesh {
namespace {

Status CheckSize(const char* key, const std::vector<double>& v, size_t n) {
  if (v.size() != n) {
    return Status::Invalid(std::string(key) + " has " + std::to_string(v.size()) +
                           " values: must have " + std::to_string(n));
  }
  for (double x : v) {
    if (!std::isfinite(x)) return Status::Invalid(std::string(key) + ": values must be finite");
  }
  return Status::Ok();
}

Status CheckNonNegative(const char* key, const std::vector<double>& v, size_t n) {
  Status s = CheckSize(key, v, n);
  if (!s.ok()) return s;
  for (double x : v) {
    if (x < 0) return Status::Invalid(std::string(key) + " = " + FormatValue(x) + ": must be >= 0");
  }
  return Status::Ok();
}

Status CheckOrdered(const char* lo_key, double lo, const char* hi_key, double hi) {
  if (lo > hi) {
    return Status::Invalid(std::string(lo_key) + " = " + FormatValue(lo) +
                           ": must be <= " + hi_key + " = " + FormatValue(hi));
  }
  return Status::Ok();
}

}  // namespace

Status SynthCameraOptions::Check() const {
  Status s =
      FirstError({CheckRange("width", width, 16, 8192), CheckRange("height", height, 16, 8192),
                  CheckRange("hfov_deg", hfov_deg, 10.0, 120.0),
                  CheckSize("principal_offset_px", principal_offset_px, 2),
                  CheckSize("distortion_left", distortion_left, 5),
                  CheckRange("right_focal_scale", right_focal_scale, 0.8, 1.25),
                  CheckSize("right_principal_offset_px", right_principal_offset_px, 2),
                  CheckSize("distortion_right", distortion_right, 5),
                  CheckRange("baseline_m", baseline_m, 0.01, 2.0),
                  CheckSize("rig_rotation_deg", rig_rotation_deg, 3),
                  CheckSize("rig_offset_m", rig_offset_m, 2)});
  if (!s.ok()) return s;
  if (width % 2 || height % 2) {
    return Status::Invalid("width x height = " + std::to_string(width) + "x" +
                           std::to_string(height) + ": must both be even");
  }
  return Status::Ok();
}

Status SynthTrajectoryOptions::Check() const {
  return FirstError({CheckRange("altitude_m", altitude_m, 0.3, 20.0),
                     CheckRange("speed_mps", speed_mps, 0.0, 5.0),
                     CheckRange("forward_tilt_deg", forward_tilt_deg, -30.0, 30.0),
                     CheckRange("altitude_wander_m", altitude_wander_m, 0.0, 0.4 * altitude_m),
                     CheckRange("lateral_wander_m", lateral_wander_m, 0.0, 10.0),
                     CheckRange("speed_wander_fraction", speed_wander_fraction, 0.0, 0.9),
                     CheckRange("yaw_wander_deg", yaw_wander_deg, 0.0, 45.0),
                     CheckRange("pitch_wander_deg", pitch_wander_deg, 0.0, 20.0),
                     CheckRange("roll_wander_deg", roll_wander_deg, 0.0, 20.0),
                     CheckPositive("wander_period_s", wander_period_s),
                     CheckRange("shake_rotation_deg", shake_rotation_deg, 0.0, 5.0),
                     CheckRange("shake_translation_m", shake_translation_m, 0.0, 0.1),
                     CheckRange("shake_frequency_hz", shake_frequency_hz, 0.1, 30.0)});
}

Status SynthSeafloorOptions::Check() const {
  return FirstError({CheckRange("grid_spacing_m", grid_spacing_m, 0.001, 0.1),
                     CheckRange("texel_m", texel_m, 0.0005, 0.05),
                     CheckRange("margin_m", margin_m, 0.0, 10.0),
                     CheckRange("relief_m", relief_m, 0.0, 2.0),
                     CheckPositive("relief_wavelength_m", relief_wavelength_m),
                     CheckRange("coral_per_m2", coral_per_m2, 0.0, 10.0),
                     CheckRange("coral_height_min_m", coral_height_min_m, 0.0, 3.0),
                     CheckRange("coral_height_max_m", coral_height_max_m, 0.0, 3.0),
                     CheckOrdered("coral_height_min_m", coral_height_min_m, "coral_height_max_m",
                                  coral_height_max_m),
                     CheckRange("coral_radius_min_m", coral_radius_min_m, 0.01, 5.0),
                     CheckRange("coral_radius_max_m", coral_radius_max_m, 0.01, 5.0),
                     CheckOrdered("coral_radius_min_m", coral_radius_min_m, "coral_radius_max_m",
                                  coral_radius_max_m),
                     CheckRange("boulder_per_m2", boulder_per_m2, 0.0, 10.0),
                     CheckRange("boulder_height_min_m", boulder_height_min_m, 0.0, 3.0),
                     CheckRange("boulder_height_max_m", boulder_height_max_m, 0.0, 3.0),
                     CheckOrdered("boulder_height_min_m", boulder_height_min_m,
                                  "boulder_height_max_m", boulder_height_max_m),
                     CheckRange("boulder_radius_min_m", boulder_radius_min_m, 0.01, 5.0),
                     CheckRange("boulder_radius_max_m", boulder_radius_max_m, 0.01, 5.0),
                     CheckOrdered("boulder_radius_min_m", boulder_radius_min_m,
                                  "boulder_radius_max_m", boulder_radius_max_m),
                     CheckRange("ripple_amplitude_m", ripple_amplitude_m, 0.0, 0.2),
                     CheckPositive("ripple_wavelength_m", ripple_wavelength_m),
                     CheckRange("texture_octaves", texture_octaves, 1, 16),
                     CheckRange("spots_per_m2", spots_per_m2, 0.0, 10000.0),
                     CheckPositive("spot_radius_m", spot_radius_m),
                     CheckPositive("branch_scale_m", branch_scale_m),
                     CheckRange("texture_contrast", texture_contrast, 0.0, 1.0)});
}

Status SynthWaterOptions::Check() const {
  return FirstError(
      {CheckNonNegative("attenuation_per_m", attenuation_per_m, 3),
       CheckNonNegative("backscatter", backscatter, 3),
       CheckNonNegative("backscatter_per_m", backscatter_per_m, 3),
       CheckNonNegative("ambient", ambient, 3),
       CheckRange("lamp_offset_m", lamp_offset_m, 0.0, 2.0),
       CheckRange("lamp_intensity", lamp_intensity, 0.0, 1000.0),
       CheckRange("lamp_cone_exponent", lamp_cone_exponent, 0.0, 100.0),
       CheckRange("lamp_toe_in_deg", lamp_toe_in_deg, -45.0, 45.0),
       CheckRange("vignetting_power", vignetting_power, 0.0, 20.0),
       CheckRange("snow_per_m3", snow_per_m3, 0.0, 20000.0),
       CheckPositive("snow_radius_m", snow_radius_m),
       CheckRange("snow_brightness", snow_brightness, 0.0, 100.0),
       CheckRange("snow_defocus_px_per_dioptre", snow_defocus_px_per_dioptre, 0.0, 100.0),
       CheckPositive("snow_focus_m", snow_focus_m),
       CheckRange("snow_drift_mps", snow_drift_mps, 0.0, 2.0)});
}

Status SynthSensorOptions::Check() const {
  return FirstError(
      {CheckPositive("exposure", exposure), CheckRange("shot_noise", shot_noise, 0.0, 1.0),
       CheckRange("read_noise", read_noise, 0.0, 1.0), CheckRange("gamma", gamma, 0.2, 5.0)});
}

Status SynthBlurOptions::Check() const {
  return FirstError({CheckRange("stretches", stretches, 0, 1000),
                     CheckRange("stretch_frames", stretch_frames, 1, 100000),
                     CheckRange("exposure_s", exposure_s, 0.0, 1.0),
                     CheckRange("subframes", subframes, 8, 256),
                     CheckRange("jerk_deg_per_s", jerk_deg_per_s, 0.0, 360.0)});
}

Status SynthAudioOptions::Check() const {
  Status s =
      FirstError({CheckRange("sample_rate_hz", sample_rate_hz, 8000, 96000),
                  CheckRange("bitrate_bps", bitrate_bps, 8000, 512000),
                  CheckRange("click_rate_hz", click_rate_hz, 0.0, 100.0),
                  CheckRange("click_amplitude", click_amplitude, 0.0, 1.0),
                  CheckPositive("click_decay_s", click_decay_s), CheckNonNegative("gain", gain, 2),
                  CheckNonNegative("ambient_noise", ambient_noise, 2)});
  return s;
}

Status SynthVideoOptions::Check() const {
  return FirstError({CheckRange("crf", crf, 0, 51),
                     CheckRange("encoder_threads", encoder_threads, 1, 64),
                     CheckRange("gop_frames", gop_frames, 1, 10000)});
}

Status SynthGroundTruthOptions::Check() const {
  return CheckRange("mesh_step_cells", mesh_step_cells, 1, 100);
}

int SynthOptions::left_frame_count() const {
  return static_cast<int>(std::lround(duration_s * fps));
}

// The right video ends at the same instant as the left one.
int SynthOptions::right_frame_count() const { return left_frame_count() - right_offset_frames; }

Status SynthOptions::Check() const {
  Status s =
      FirstError({CheckRange("duration_s", duration_s, 0.1, 3600.0), CheckRange("fps", fps, 1, 240),
                  CheckRange("right_offset_frames", right_offset_frames, -100000, 100000)});
  if (!s.ok()) return s;
  if (right_frame_count() < 1) {
    return Status::Invalid("right_offset_frames = " + std::to_string(right_offset_frames) +
                           ": must be below the left frame count " +
                           std::to_string(left_frame_count()));
  }
  if (audio.enabled && audio.sample_rate_hz % fps != 0) {
    return Status::Invalid("audio.sample_rate_hz = " + std::to_string(audio.sample_rate_hz) +
                           ": must be a multiple of fps = " + std::to_string(fps) +
                           " (the right track is shifted by whole samples)");
  }
  for (const auto& [prefix, status] :
       {std::pair{"camera.", camera.Check()}, std::pair{"trajectory.", trajectory.Check()},
        std::pair{"seafloor.", seafloor.Check()}, std::pair{"water.", water.Check()},
        std::pair{"sensor.", sensor.Check()}, std::pair{"blur.", blur.Check()},
        std::pair{"audio.", audio.Check()}, std::pair{"video.", video.Check()},
        std::pair{"ground_truth.", ground_truth.Check()}}) {
    if (!status.ok()) return status.WithPrefix(prefix);
  }
  if (blur.stretches * (blur.stretch_frames + 1) > left_frame_count()) {
    return Status::Invalid(
        "blur.stretches = " + std::to_string(blur.stretches) +
        ": that many stretches of blur.stretch_frames = " + std::to_string(blur.stretch_frames) +
        " do not fit in " + std::to_string(left_frame_count()) + " frames");
  }
  return Status::Ok();
}

SynthOptions SynthPresetOptions(SynthPreset preset) {
  SynthOptions o;
  switch (preset) {
    case SynthPreset::kClear:
      o.preset = "clear";
      break;
    case SynthPreset::kTurbid:
      // Green coastal water: strong attenuation and backscatter that leave the seafloor barely
      // visible, snow, dimmer lamps and so more sensor noise.
      o.preset = "turbid";
      o.water.attenuation_per_m = {0.6, 0.3, 0.32};
      o.water.backscatter = {0.04, 0.18, 0.15};
      o.water.backscatter_per_m = {0.6, 0.6, 0.6};
      o.water.ambient = {0.02, 0.06, 0.05};
      o.water.lamp_intensity = 1.6;
      o.water.snow_per_m3 = 300.0;
      o.water.snow_brightness = 0.7;
      o.sensor.shot_noise = 0.003;
      o.sensor.read_noise = 0.02;
      break;
    case SynthPreset::kTiny:
      // For unit tests of later stages: a few seconds at 320x240, coarse texture to match.
      o.preset = "tiny";
      o.duration_s = 2.5;
      o.right_offset_frames = 4;
      o.camera.width = 320;
      o.camera.height = 240;
      o.camera.principal_offset_px = {1.5, -1.0};
      o.camera.right_principal_offset_px = {-1.25, 1.0};
      o.seafloor.texel_m = 0.006;
      o.seafloor.grid_spacing_m = 0.01;
      o.seafloor.ripple_wavelength_m = 0.15;
      o.seafloor.texture_octaves = 7;
      o.blur.stretches = 1;
      o.blur.stretch_frames = 8;
      o.ground_truth.mesh_step_cells = 1;
      break;
  }
  return o;
}

}  // namespace reefmesh
