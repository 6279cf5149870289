namespace reefmesh {}  // placeholder until the layer lands
