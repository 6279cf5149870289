reefmesh_layer(geometry
  SOURCES geometry.cc
  DEPS reefmesh_features reefmesh_io reefmesh_util opencv_core opencv_calib3d Eigen3::Eigen)
