#pragma once
// Reading and writing images with errors that name the file.

#include <string>

#include <opencv2/core/mat.hpp>

namespace reefmesh {

// Reads an image as stored (grey stays grey, 16-bit stays 16-bit, colour is BGR; alpha is
// dropped). `what` names the input in messages ("--left"). Throws InputError when the file is
// missing, empty or not a decodable image.
cv::Mat ReadImage(const std::string& path, const std::string& what = "image");

// Writes an image atomically; the format follows the extension. Throws InputError for an
// extension OpenCV cannot write and ProcessingError when the write fails.
void WriteImage(const std::string& path, const cv::Mat& image);

}  // namespace reefmesh
