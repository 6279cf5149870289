reefmesh_layer(sync
  SOURCES sync.cc
  DEPS reefmesh_geometry reefmesh_features reefmesh_io nlohmann_json::nlohmann_json opencv_core opencv_imgproc)
