#pragma once
// Stereo calibration files (OpenCV FileStorage, YAML or XML).
//
// Keys: image_width, image_height, K1, D1, K2, D2, R, T. Convention of cv::stereoCalibrate:
// X_right = R * X_left + T, T in metres. D holds k1 k2 p1 p2 [k3 [k4 k5 k6]]. Also accepted on
// reading: M1 / M2 for K1 / K2 and image_size: [w, h].

#include <string>
#include <vector>

#include <opencv2/core/matx.hpp>

#include "util/status.h"

namespace reefmesh {

struct StereoCalibration {
  int image_width = 0;
  int image_height = 0;
  cv::Matx33d K1 = cv::Matx33d::eye();  // left intrinsics
  std::vector<double> D1;               // left distortion (4, 5 or 8 coefficients)
  cv::Matx33d K2 = cv::Matx33d::eye();  // right intrinsics
  std::vector<double> D2;               // right distortion
  cv::Matx33d R = cv::Matx33d::eye();   // right_from_left rotation
  cv::Vec3d T{0, 0, 0};                 // right_from_left translation, metres
  double rms_px = -1.0;                 // calibration RMS reprojection error, < 0 when unknown

  double baseline_m() const;
};

// Validates shapes and values: positive image size and focal lengths, finite values, 4/5/8
// distortion coefficients, R a rotation (orthonormal to 1e-6, det +1), non-zero baseline.
Status ValidateStereoCalibration(const StereoCalibration& calib);

// Reads and validates a calibration file. Throws InputError naming the file and the key.
StereoCalibration ReadStereoCalibration(const std::string& path);

// Writes a calibration atomically; YAML for .yaml/.yml, XML for .xml.
void WriteStereoCalibration(const std::string& path, const StereoCalibration& calib);

}  // namespace reefmesh
