reefmesh_layer(enhance
  SOURCES clahe.cc enhance.cc
  DEPS reefmesh_util opencv_core opencv_imgproc)
