reefmesh_layer(geometry
  SOURCES stereo_rig.cc triangulation.cc subpixel.cc vertical_alignment.cc propagation.cc plane_smoothing.cc match_filter.cc dense_stereo.cc motion_stereo.cc
  DEPS reefmesh_io reefmesh_util opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen)
