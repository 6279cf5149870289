reefmesh_layer(features
  SOURCES detect.cc match.cc opencv_sift.cc outlier_rule.cc
  DEPS reefmesh_enhance reefmesh_util opencv_core opencv_imgproc opencv_features2d opencv_flann)
