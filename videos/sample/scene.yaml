preset: clear
seed: 2024
fps: 30
duration_s: 12
left_frames: 360
right_frames: 353
right_offset_frames: 7
right_offset_note: right frame j shows the instant of left frame j + right_offset_frames
audio: true
blurred_instants: 24
altitude_m: 2
speed_mps: 0.4
image_size: [960, 540]
hfov_deg: 65
vfov_deg: 39.4304868608
baseline_m: 0.150043327076
footprint_at_altitude_m: [2.54828104323, 1.43340808682]
footprint_note: "[cross-track (image x), along-track (image y)] on flat ground at altitude_m, pinhole part"
ground_sample_mm_per_px: 2.65445942003
overlap:
  consecutive_frames: 0.990698159543
  one_second_apart: 0.72094478629
  stereo_left_right: 0.941119788387
world_frame: metres, z up, mean seafloor at z = 0, transect along +x; poses are camera-to-world with OpenCV camera axes (x right, y down, z forward)
height_grid:
  file: gt_height.f32
  rows: 562
  cols: 797
  origin_x_m: -1.26
  origin_y_m: -2.89
  spacing_m: 0.01
  min_z_m: -0.0684768483
  max_z_m: 0.421827555
  note: float32 little-endian, row-major; cell (r, c) is z at x = origin_x_m + c * spacing_m, y = origin_y_m + r * spacing_m; the surface is bilinear between samples
options:
  audio:
    ambient_noise:
      - 0.02
      - 0.035000000000000003
    bitrate_bps: 64000
    click_amplitude: 0.5
    click_decay_s: 0.0030000000000000001
    click_rate_hz: 0.80000000000000004
    enabled: true
    gain:
      - 1
      - 0.69999999999999996
    sample_rate_hz: 48000
  blur:
    exposure_s: 0.033000000000000002
    jerk_deg_per_s: 20
    stretch_frames: 12
    stretches: 2
    subframes: 10
  camera:
    baseline_m: 0.14999999999999999
    distortion_left:
      - -0.12
      - 0.044999999999999998
      - 0.00059999999999999995
      - -0.00040000000000000002
      - -0.0080000000000000002
    distortion_right:
      - -0.115
      - 0.040000000000000001
      - -0.00050000000000000001
      - 0.00029999999999999997
      - -0.0060000000000000001
    height: 540
    hfov_deg: 65
    principal_offset_px:
      - 5
      - -3
    rig_offset_m:
      - 0.002
      - -0.0030000000000000001
    rig_rotation_deg:
      - 0.40000000000000002
      - -0.80000000000000004
      - 0.25
    right_focal_scale: 1.004
    right_principal_offset_px:
      - -4
      - 2.5
    width: 960
  duration_s: 12
  fps: 30
  ground_truth:
    mesh_step_cells: 3
  preset: clear
  right_offset_frames: 7
  seafloor:
    boulder_height_max_m: 0.20000000000000001
    boulder_height_min_m: 0.059999999999999998
    boulder_per_m2: 0.20000000000000001
    boulder_radius_max_m: 0.25
    boulder_radius_min_m: 0.080000000000000002
    branch_scale_m: 0.14999999999999999
    coral_height_max_m: 0.45000000000000001
    coral_height_min_m: 0.12
    coral_per_m2: 0.34999999999999998
    coral_radius_max_m: 0.5
    coral_radius_min_m: 0.14999999999999999
    grid_spacing_m: 0.01
    margin_m: 0.5
    relief_m: 0.12
    relief_wavelength_m: 2.5
    ripple_amplitude_m: 0.01
    ripple_wavelength_m: 0.12
    spot_radius_m: 0.012
    spots_per_m2: 150
    texel_m: 0.0025000000000000001
    texture_contrast: 0.84999999999999998
    texture_octaves: 10
  seed: 2024
  sensor:
    exposure: 2
    gamma: 2.2000000000000002
    read_noise: 0.0040000000000000001
    shot_noise: 0.00040000000000000002
  trajectory:
    altitude_m: 2
    altitude_wander_m: 0.20000000000000001
    forward_tilt_deg: 8
    lateral_wander_m: 0.25
    pitch_wander_deg: 3
    roll_wander_deg: 4
    shake_frequency_hz: 4
    shake_rotation_deg: 0.14999999999999999
    shake_translation_m: 0.002
    speed_mps: 0.40000000000000002
    speed_wander_fraction: 0.14999999999999999
    wander_period_s: 14
    yaw_wander_deg: 6
  video:
    crf: 26
    encoder_threads: 1
    gop_frames: 60
    x264_preset: medium
  water:
    ambient:
      - 0.059999999999999998
      - 0.13
      - 0.14999999999999999
    attenuation_per_m:
      - 0.29999999999999999
      - 0.074999999999999997
      - 0.065000000000000002
    backscatter:
      - 0.012
      - 0.050000000000000003
      - 0.065000000000000002
    backscatter_per_m:
      - 0.25
      - 0.20000000000000001
      - 0.20000000000000001
    lamp_cone_exponent: 3
    lamp_intensity: 2.5
    lamp_offset_m: 0.29999999999999999
    lamp_toe_in_deg: 4
    snow_brightness: 1.2
    snow_defocus_px_per_dioptre: 3
    snow_drift_mps: 0.029999999999999999
    snow_focus_m: 2
    snow_per_m3: 40
    snow_radius_m: 0.0015
    vignetting_power: 3
