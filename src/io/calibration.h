#pragma once
// Stereo calibration files (OpenCV FileStorage, YAML or XML).
//
// Keys: image_width, image_height, K1, D1, K2, D2, R, T. Convention of cv::stereoCalibrate:
// X_right = R * X_left + T, T in metres. D holds k1 k2 p1 p2 [k3 [k4 k5 k6]]. Also accepted on
// reading: M1 / M2 for K1 / K2 and image_size: [w, h]. Optional: rms_px.
//
// Files written here are what Python's cv2.FileStorage writes: "%YAML:1.0" header and
// !!opencv-matrix nodes (or <opencv_storage> XML), readable by cv2.FileStorage(...).getNode().

#include <opencv2/core/matx.hpp>
#include <string>
#include <vector>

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

// Largest |(R^T R - I)_ij| accepted for a rotation matrix.
inline constexpr double kRotationTolerance = 1e-6;

// Validates shapes and values: positive image size and focal lengths, finite values, 4/5/8
// distortion coefficients, R a rotation (orthonormal to 1e-6, det +1), non-zero baseline.
// The message names the key ("R: det = -1: must be +1").
Status ValidateStereoCalibration(const StereoCalibration& calib);

// Reads and validates a calibration file (YAML, with or without the "%YAML:1.0" header, XML or
// JSON). Throws InputError naming the file and the key: file missing, empty or unparseable,
// key missing, wrong matrix shape, non-finite value, or a value ValidateStereoCalibration
// rejects.
StereoCalibration ReadStereoCalibration(const std::string& path);

// Writes a calibration atomically; YAML for .yaml/.yml, XML for .xml. D1 / D2 as 1xN, T as 3x1
// (the shapes cv2.stereoCalibrate returns); rms_px only when known. Throws InputError for
// another extension or a calibration that fails validation, ProcessingError when writing fails.
void WriteStereoCalibration(const std::string& path, const StereoCalibration& calib);

}  // namespace reefmesh
