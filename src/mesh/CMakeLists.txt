reefmesh_layer(mesh
  SOURCES delaunay_surface.cc
  DEPS reefmesh_geometry reefmesh_util CGAL::CGAL Eigen3::Eigen)
