# Stereo rig calibration from chessboard views (reefmesh calibrate).
reefmesh_layer(calib
  SOURCES chessboard.cc stereo_calibrate.cc view_selection.cc report.cc
  DEPS reefmesh_geometry reefmesh_io reefmesh_util opencv_core opencv_imgproc opencv_imgcodecs
       opencv_calib3d nlohmann_json::nlohmann_json)
