#pragma once
// Stereo calibration from chessboard views: per-camera calibration (cv::calibrateCamera), then
// cv::stereoCalibrate with the intrinsics fixed or refined, dropping views whose reprojection
// error is far above the rest, round after round.
//
// Conventions are those of io/calibration.h: X_right = R * X_left + T, T in metres (the board's
// square_m sets the scale).

#include <array>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

#include "calib/chessboard.h"
#include "geometry/stereo_rig.h"
#include "io/calibration.h"
#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

// Lens distortion model: OpenCV's k1 k2 p1 p2, with k3, or the rational model (k1..k6).
enum class DistortionModel { kK1K2P1P2, kK1K2P1P2K3, kRational };
constexpr std::array<EnumName<DistortionModel>, 3> kDistortionModelNames{{
    {DistortionModel::kK1K2P1P2, "k1k2p1p2"},
    {DistortionModel::kK1K2P1P2K3, "k1k2p1p2k3"},
    {DistortionModel::kRational, "rational"},
}};
constexpr std::span<const EnumName<DistortionModel>> EnumNames(DistortionModel) {
  return kDistortionModelNames;
}
// Number of coefficients the model writes to D1 / D2 (4, 5 or 8).
int DistortionCoefficientCount(DistortionModel model);

// What cv::stereoCalibrate does with the per-camera intrinsics.
enum class StereoIntrinsics { kFixed, kRefine };
constexpr std::array<EnumName<StereoIntrinsics>, 2> kStereoIntrinsicsNames{{
    {StereoIntrinsics::kFixed, "fixed"},
    {StereoIntrinsics::kRefine, "refine"},
}};
constexpr std::span<const EnumName<StereoIntrinsics>> EnumNames(StereoIntrinsics) {
  return kStereoIntrinsicsNames;
}

struct SolverOptions {
  // Lens distortion model of both cameras.
  DistortionModel distortion = DistortionModel::kK1K2P1P2K3;
  // Keep the per-camera intrinsics in the stereo step (fixed) or refine them jointly (refine).
  StereoIntrinsics intrinsics = StereoIntrinsics::kRefine;
  // Fewest views (board found in both cameras) a calibration may use.
  int min_views = 6;
  // Levenberg-Marquardt iteration limit of each OpenCV solve.
  int max_iterations = 100;
  // Levenberg-Marquardt stops when the relative parameter change falls below this.
  double epsilon = 1e-9;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("distortion", distortion);
    v("intrinsics", intrinsics);
    v("min_views", min_views);
    v("max_iterations", max_iterations);
    v("epsilon", epsilon);
  }
};

// A view is dropped when its stereo RMS error exceeds both median + mad_k * sigma (sigma =
// 1.4826 * MAD of the views' errors) and median_factor * median; the calibration is then run
// again without it, up to max_rounds times. The second rule keeps a set of uniformly good views
// intact when their spread is tiny.
struct OutlierOptions {
  // Robust z-score above which a view is an outlier (0 disables this rule).
  double mad_k = 5.0;
  // Ratio to the median error above which a view is an outlier (0 disables this rule).
  double median_factor = 2.0;
  // Rounds of dropping and recalibrating; 0 keeps every view.
  int max_rounds = 5;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("mad_k", mad_k);
    v("median_factor", median_factor);
    v("max_rounds", max_rounds);
  }
};

// One stereo view: the board's corners in both original images.
struct StereoView {
  std::string name;  // file names or frame index, for reports and messages
  BoardCorners left;
  BoardCorners right;
};

// Reprojection errors of one view after the stereo calibration (RMS over the board's corners).
struct ViewError {
  std::string name;
  double left_px = 0;
  double right_px = 0;
  double rms_px = 0;  // over both cameras
};

struct DroppedView {
  std::string name;
  double rms_px = 0;        // its error in the round that dropped it
  double threshold_px = 0;  // the outlier threshold of that round
  int round = 0;            // 1 for the first round
};

struct StereoCalibrationResult {
  StereoCalibration calibration;  // rms_px: the stereo RMS over the used views
  double left_rms_px = 0;         // per-camera calibration RMS of the used views
  double right_rms_px = 0;
  std::vector<ViewError> views;  // the used views, in input order
  std::vector<DroppedView> dropped;
  int rounds = 0;  // calibrations run
};

// Calibrates the rig. Throws InputError when fewer than solver.min_views views are given, when a
// view's corner count differs from the board's or between the cameras, or for invalid options;
// ProcessingError when OpenCV fails or the result is not a valid calibration.
StereoCalibrationResult CalibrateStereo(const std::vector<StereoView>& views, cv::Size image_size,
                                        const BoardOptions& board, const SolverOptions& solver,
                                        const OutlierOptions& outliers);

// Row misalignment after rectification: mean |y_left - y_right| in rectified pixels over every
// corner of `views`.
double MeanRectifiedRowErrorPx(const StereoRig& rig, const std::vector<StereoView>& views);

}  // namespace reefmesh
