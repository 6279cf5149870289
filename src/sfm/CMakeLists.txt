# Registration of stereo pairs into one map, windowed bundle adjustment, fusion (reefmesh run);
# registration of map segments to each other from their overlap (reefmesh merge).
reefmesh_layer(sfm
  SOURCES map_builder.cc segment_alignment.cc segment_join.cc
  DEPS reefmesh_mesh reefmesh_geometry reefmesh_util Ceres::ceres opencv_calib3d opencv_features2d Eigen3::Eigen)
