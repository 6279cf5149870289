#include "io/calibration.h"

// Placeholder replaced by the calibration implementation.
namespace reefmesh {
double StereoCalibration::baseline_m() const { return cv::norm(T); }
}  // namespace reefmesh
