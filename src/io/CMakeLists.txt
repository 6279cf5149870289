reefmesh_layer(io
  SOURCES image_io.cc calibration.cc ply.cc
  DEPS reefmesh_util opencv_core opencv_imgproc opencv_imgcodecs)
