reefmesh_layer(features
  SOURCES features.cc
  DEPS reefmesh_enhance reefmesh_util opencv_core opencv_features2d opencv_flann)
