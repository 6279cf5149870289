reefmesh_layer(reconstruct
  SOURCES pair_reconstruction.cc
  DEPS reefmesh_mesh reefmesh_geometry reefmesh_features reefmesh_enhance reefmesh_io reefmesh_util)
