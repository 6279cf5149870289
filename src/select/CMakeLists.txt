reefmesh_layer(select
  SOURCES pair_selector.cc
  DEPS reefmesh_util opencv_core opencv_imgproc opencv_video opencv_calib3d nlohmann_json::nlohmann_json)
