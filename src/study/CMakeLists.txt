# Ground truth and scoring for the study (reefmesh study): depth at a left pixel from a disparity
# map, a depth map or a synthetic dive's height grid and pose.
reefmesh_layer(study
  SOURCES depth_truth.cc
  DEPS reefmesh_reconstruct reefmesh_synth reefmesh_geometry reefmesh_io reefmesh_util opencv_imgcodecs
       Eigen3::Eigen)
