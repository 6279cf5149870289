#include "enhance_command.h"

#include <spdlog/spdlog.h>

#include "io/image_io.h"

namespace reefmesh {

void RunEnhanceCommand(const EnhanceCommandArgs& args, const Config& config) {
  const cv::Mat image = ReadImage(args.in_path, "--in");
  const cv::Mat enhanced = Enhance(image, config.pair.enhance);
  WriteImage(args.out_path, enhanced);
  spdlog::info("wrote {} ({}x{}, method {})", args.out_path, enhanced.cols, enhanced.rows,
               EnumToString(config.pair.enhance.method));
}

}  // namespace reefmesh
