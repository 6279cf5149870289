reefmesh_layer(mesh
  SOURCES delaunay_surface.cc height_map.cc
  DEPS reefmesh_geometry reefmesh_util CGAL::CGAL Eigen3::Eigen)
# Reef metrics on the seafloor plane and the preview image (metrics owner).
target_sources(reefmesh_mesh PRIVATE reef_metrics.cc preview.cc)
target_link_libraries(reefmesh_mesh PUBLIC nlohmann_json::nlohmann_json opencv_imgproc)
