#pragma once
// Import of MATLAB stereo calibrations (Computer Vision Toolbox) from MAT-files, via libmatio.
//
// A stereoParameters object cannot be read outside MATLAB, so the file must hold what
// toStruct(stereoParams) returns:  s = toStruct(stereoParams); save('rig.mat', 's');
// MAT-file versions 5 / 7 (MATLAB's default) and 7.3 (HDF5) are read.
//
// MATLAB's conventions and their OpenCV equivalents (io/calibration.h):
//   CameraParametersN.IntrinsicMatrix  K' (row-vector convention); R2022b+ stores K as is
//   principal point                    1-based pixel centres: cx, cy minus 1
//   RadialDistortion [k1 k2 (k3)], TangentialDistortion [p1 p2]   D = k1 k2 p1 p2 (k3)
//   RotationOfCamera2, TranslationOfCamera2: x2_row = x1_row * R + t, so OpenCV's R is its
//                                      transpose and T = t' (both right_from_left)
//   WorldUnits ('mm', 'millimeters', 'cm', 'm', 'meters', 'in', 'inches')   T in metres
//   ImageSize [rows cols]              image_height, image_width

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "io/calibration.h"

namespace reefmesh {

// One camera as MATLAB stores it (after reading, before conversion).
struct MatlabCameraParameters {
  cv::Matx33d K = cv::Matx33d::eye();  // column-vector convention, principal point 1-based
  std::vector<double> radial;          // k1 k2 [k3]
  std::vector<double> tangential;      // p1 p2, or empty
  int image_rows = 0;
  int image_cols = 0;
};

struct MatlabStereoParameters {
  MatlabCameraParameters camera1, camera2;
  cv::Matx33d rotation_of_camera2 = cv::Matx33d::eye();  // row-vector convention
  cv::Vec3d translation_of_camera2{0, 0, 0};             // in world_units
  std::string world_units = "mm";
};

// Converts MATLAB's conventions to OpenCV's. Throws InputError (naming the MATLAB field) for a
// non-zero skew (OpenCV's model has none), unknown world units, different image sizes of the
// two cameras or a result that fails ValidateStereoCalibration.
StereoCalibration ConvertMatlabStereoParameters(const MatlabStereoParameters& params);

// Reads the struct variable `variable` (empty: the only struct variable with a
// CameraParameters1 field) of a MAT-file and converts it. Throws InputError naming the file
// and field: file missing or unreadable, variable missing or a MATLAB object (not toStruct'ed),
// field missing or of the wrong shape.
StereoCalibration ImportMatlabStereoParameters(const std::string& path,
                                               const std::string& variable = "");

// A real numeric 2-D variable of a MAT-file as a CV_64F matrix (rows x cols as in MATLAB).
// Throws InputError when it is missing or not a real numeric 2-D array.
cv::Mat ReadMatlabMatrix(const std::string& path, const std::string& variable);

}  // namespace reefmesh
