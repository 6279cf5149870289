reefmesh_layer(mesh
  SOURCES mesh.cc
  DEPS reefmesh_geometry reefmesh_util CGAL::CGAL Eigen3::Eigen)
