# Scoring of reconstructions of synthetic dives against their ground truth (reefmesh eval).
reefmesh_layer(eval
  SOURCES height_surface.cc camera_model.cc accuracy.cc completeness.cc trajectory_error.cc icp.cc
          eval.cc
  DEPS reefmesh_io reefmesh_util opencv_core opencv_calib3d Eigen3::Eigen)
