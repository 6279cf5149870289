#pragma once
// `reefmesh enhance`: one image in, one enhanced image out.

#include <string>

#include "config.h"

namespace reefmesh {

struct EnhanceCommandArgs {
  std::string in_path;   // input image
  std::string out_path;  // output image, written atomically
};

// Reads, enhances with config.enhance and writes. Throws InputError / ProcessingError.
void RunEnhanceCommand(const EnhanceCommandArgs& args, const Config& config);

}  // namespace reefmesh
