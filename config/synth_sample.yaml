# The sample dive in videos/sample/ (see videos/README.md): clear water, 12 s at 960x540,
# crf 26 so that both videos and the ground truth fit in 30 MB.
preset: clear
seed: 2024
duration_s: 12
right_offset_frames: 7
camera:
  width: 960
  height: 540
  principal_offset_px: [5.0, -3.0]
  right_principal_offset_px: [-4.0, 2.5]
seafloor:
  texel_m: 0.0025
  grid_spacing_m: 0.01
  ripple_wavelength_m: 0.12
video:
  crf: 26
ground_truth:
  mesh_step_cells: 3
