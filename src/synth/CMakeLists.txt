reefmesh_layer(synth
  SOURCES synth_options.cc seafloor.cc camera.cc render.cc audio.cc
  DEPS reefmesh_io reefmesh_util Eigen3::Eigen opencv_core)
