# Batches of dives (issue 9): finding dives on copied camera cards, the dives.yaml manifest.
reefmesh_layer(batch
  SOURCES card_scan.cc manifest.cc
  DEPS reefmesh_util yaml-cpp nlohmann_json::nlohmann_json)
