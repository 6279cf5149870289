#include "io/image_io.h"

#include <filesystem>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "util/atomic_file.h"
#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

cv::Mat ReadImage(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(what + ": file not found: " + path);
  if (fs::is_directory(path, ec)) throw InputError(what + ": is a directory, not an image: " + path);
  if (fs::file_size(path, ec) == 0) throw InputError(what + ": file is empty: " + path);
  cv::Mat image;
  try {
    image = cv::imread(path, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  } catch (const cv::Exception& e) {
    throw InputError(what + ": cannot decode image " + path + ": " + e.what());
  }
  if (image.empty()) {
    throw InputError(what + ": cannot read image " + path +
                     " (unreadable or not an image format OpenCV decodes)");
  }
  if (image.channels() == 4) cv::cvtColor(image, image, cv::COLOR_BGRA2BGR);
  return image;
}

void WriteImage(const std::string& path, const cv::Mat& image) {
  const std::string ext = fs::path(path).extension().string();
  if (ext.empty() || !cv::haveImageWriter(path)) {
    throw InputError("cannot write an image with extension '" + ext + "': " + path +
                     " (use .png, .tif, .jpg, ...)");
  }
  WriteAtomically(path, [&](const std::string& tmp) {
    bool ok = false;
    try {
      ok = cv::imwrite(tmp, image);
    } catch (const cv::Exception& e) {
      throw ProcessingError(e.what());
    }
    if (!ok) throw ProcessingError("the image encoder failed");
  });
}

}  // namespace reefmesh
