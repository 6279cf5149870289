reefmesh_layer(io
  SOURCES image_io.cc calibration.cc ply.cc
  DEPS reefmesh_util opencv_core opencv_imgproc opencv_imgcodecs)
# Synthetic dive ground truth and trajectories (eval owner).
target_sources(reefmesh_io PRIVATE dive_gt.cc)
# Video decoding (sync owner).
target_sources(reefmesh_io PRIVATE video_reader.cc)
target_link_libraries(reefmesh_io PRIVATE PkgConfig::FFMPEG)
# MATLAB stereoParameters import (calibrate owner).
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
target_sources(reefmesh_io PRIVATE mat_import.cc)
target_link_libraries(reefmesh_io PRIVATE PkgConfig::MATIO)
# FFmpeg video encoding (synth layer's owner).
target_sources(reefmesh_io PRIVATE video_writer.cc)
target_link_libraries(reefmesh_io PRIVATE PkgConfig::FFMPEG)
# COLMAP text model export (metrics owner).
target_sources(reefmesh_io PRIVATE colmap_model.cc)
target_link_libraries(reefmesh_io PUBLIC Eigen3::Eigen)
