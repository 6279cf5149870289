reefmesh_layer(util
  SOURCES atomic_file.cc html.cc options_io.cc
  DEPS yaml-cpp nlohmann_json::nlohmann_json spdlog::spdlog)
