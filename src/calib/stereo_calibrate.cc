#include "calib/stereo_calibrate.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/calib3d.hpp>

#include "util/check.h"

namespace reefmesh {
namespace {

// MAD times this estimates the standard deviation of normally distributed errors.
constexpr double kMadToSigma = 1.4826;

int DistortionFlags(DistortionModel model) {
  switch (model) {
    case DistortionModel::kK1K2P1P2:
      return cv::CALIB_FIX_K3;
    case DistortionModel::kK1K2P1P2K3:
      return 0;
    case DistortionModel::kRational:
      return cv::CALIB_RATIONAL_MODEL;
  }
  return 0;
}

double Median(std::vector<double> values) {
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + mid, values.end());
  const double upper = values[mid];
  if (values.size() % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + mid));
}

std::vector<double> ToVector(const cv::Mat& m, int count) {
  cv::Mat d;
  m.convertTo(d, CV_64F);
  d = d.reshape(1, 1);
  std::vector<double> out(count, 0.0);
  for (int i = 0; i < std::min(count, d.cols); ++i) out[i] = d.at<double>(0, i);
  return out;
}

struct RoundResult {
  StereoCalibration calibration;
  double left_rms_px = 0, right_rms_px = 0;
  std::vector<ViewError> errors;
};

RoundResult CalibrateOnce(const std::vector<const StereoView*>& views, cv::Size image_size,
                          const std::vector<cv::Point3f>& board_points,
                          const SolverOptions& solver) {
  std::vector<std::vector<cv::Point3f>> object(views.size(), board_points);
  std::vector<std::vector<cv::Point2f>> left, right;
  for (const StereoView* v : views) {
    left.push_back(v->left);
    right.push_back(v->right);
  }
  const int flags = DistortionFlags(solver.distortion);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                  solver.max_iterations, solver.epsilon);
  RoundResult out;
  try {
    cv::Mat K1, D1, K2, D2, R, T, E, F, per_view;
    std::vector<cv::Mat> rvecs, tvecs;
    out.left_rms_px =
        cv::calibrateCamera(object, left, image_size, K1, D1, rvecs, tvecs, flags, criteria);
    out.right_rms_px =
        cv::calibrateCamera(object, right, image_size, K2, D2, rvecs, tvecs, flags, criteria);
    const int stereo_flags =
        flags | (solver.intrinsics == StereoIntrinsics::kFixed ? cv::CALIB_FIX_INTRINSIC
                                                               : cv::CALIB_USE_INTRINSIC_GUESS);
    const double rms = cv::stereoCalibrate(object, left, right, K1, D1, K2, D2, image_size, R, T, E,
                                           F, per_view, stereo_flags, criteria);
    const int n = DistortionCoefficientCount(solver.distortion);
    StereoCalibration& c = out.calibration;
    c.image_width = image_size.width;
    c.image_height = image_size.height;
    c.K1 = cv::Matx33d(K1);
    c.K2 = cv::Matx33d(K2);
    c.D1 = ToVector(D1, n);
    c.D2 = ToVector(D2, n);
    c.R = cv::Matx33d(R);
    c.T = cv::Vec3d(T);
    c.rms_px = rms;
    cv::Mat e;
    per_view.convertTo(e, CV_64F);
    for (size_t i = 0; i < views.size(); ++i) {
      const double l = e.at<double>(static_cast<int>(i), 0);
      const double r = e.at<double>(static_cast<int>(i), 1);
      // Both cameras see the same number of corners, so this is the RMS over the view's points.
      out.errors.push_back({views[i]->name, l, r, std::sqrt(0.5 * (l * l + r * r))});
    }
  } catch (const cv::Exception& e) {
    throw ProcessingError("stereo calibration failed: " + e.err);
  }
  return out;
}

}  // namespace

int DistortionCoefficientCount(DistortionModel model) {
  switch (model) {
    case DistortionModel::kK1K2P1P2:
      return 4;
    case DistortionModel::kK1K2P1P2K3:
      return 5;
    case DistortionModel::kRational:
      return 8;
  }
  return 5;
}

Status SolverOptions::Check() const {
  return FirstError({CheckAtLeast("min_views", min_views, 3),
                     CheckAtLeast("max_iterations", max_iterations, 1),
                     CheckPositive("epsilon", epsilon)});
}

Status OutlierOptions::Check() const {
  return FirstError({CheckAtLeast("mad_k", mad_k, 0.0),
                     CheckAtLeast("median_factor", median_factor, 0.0),
                     CheckAtLeast("max_rounds", max_rounds, 0)});
}

StereoCalibrationResult CalibrateStereo(const std::vector<StereoView>& views, cv::Size image_size,
                                        const BoardOptions& board, const SolverOptions& solver,
                                        const OutlierOptions& outliers) {
  board.Check().WithPrefix("board.").ThrowIfInvalid();
  solver.Check().WithPrefix("solver.").ThrowIfInvalid();
  outliers.Check().WithPrefix("outliers.").ThrowIfInvalid();
  if (image_size.width <= 0 || image_size.height <= 0) {
    throw InputError("stereo calibration: image size " + std::to_string(image_size.width) + "x" +
                     std::to_string(image_size.height) + ": must be positive");
  }
  if (static_cast<int>(views.size()) < solver.min_views) {
    throw InputError("stereo calibration: " + std::to_string(views.size()) +
                     " views with the board in both cameras, need at least " +
                     std::to_string(solver.min_views) + " (solver.min_views)");
  }
  const size_t n = board.corner_count();
  for (const StereoView& v : views) {
    if (v.left.size() != n || v.right.size() != n) {
      throw InputError("view " + v.name + ": " + std::to_string(v.left.size()) + " left and " +
                       std::to_string(v.right.size()) + " right corners, the board " +
                       std::to_string(board.cols) + "x" + std::to_string(board.rows) + " has " +
                       std::to_string(n) +
                       ": boards of different size between cameras or a wrong --board");
    }
  }

  const std::vector<cv::Point3f> board_points = BoardPoints(board);
  std::vector<const StereoView*> used;
  for (const StereoView& v : views) used.push_back(&v);
  StereoCalibrationResult result;
  for (int round = 1;; ++round) {
    RoundResult r = CalibrateOnce(used, image_size, board_points, solver);
    result.rounds = round;
    result.calibration = r.calibration;
    result.left_rms_px = r.left_rms_px;
    result.right_rms_px = r.right_rms_px;
    result.views = r.errors;
    if (round > outliers.max_rounds) break;

    std::vector<double> rms;
    for (const ViewError& e : r.errors) rms.push_back(e.rms_px);
    const double median = Median(rms);
    std::vector<double> deviations;
    for (double e : rms) deviations.push_back(std::abs(e - median));
    const double sigma = kMadToSigma * Median(deviations);
    double threshold = 0;
    if (outliers.mad_k > 0) threshold = std::max(threshold, median + outliers.mad_k * sigma);
    if (outliers.median_factor > 0)
      threshold = std::max(threshold, outliers.median_factor * median);
    if (outliers.mad_k <= 0 && outliers.median_factor <= 0) break;

    // Worst first, never below min_views.
    std::vector<size_t> order(used.size());
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return rms[a] > rms[b]; });
    std::vector<bool> drop(used.size(), false);
    size_t remaining = used.size();
    for (size_t i : order) {
      if (rms[i] <= threshold || static_cast<int>(remaining) <= solver.min_views) break;
      drop[i] = true;
      --remaining;
      result.dropped.push_back({used[i]->name, rms[i], threshold, round});
    }
    if (remaining == used.size()) break;
    std::vector<const StereoView*> kept;
    for (size_t i = 0; i < used.size(); ++i) {
      if (!drop[i]) kept.push_back(used[i]);
    }
    used = kept;
  }
  if (Status s = ValidateStereoCalibration(result.calibration); !s.ok()) {
    throw ProcessingError("stereo calibration gave an invalid result: " + s.message());
  }
  return result;
}

double MeanRectifiedRowErrorPx(const StereoRig& rig, const std::vector<StereoView>& views) {
  double sum = 0;
  size_t count = 0;
  for (const StereoView& v : views) {
    const std::vector<cv::Point2d> l = rig.LeftToRectified(ToPoint2d(v.left));
    const std::vector<cv::Point2d> r = rig.RightToRectified(ToPoint2d(v.right));
    for (size_t i = 0; i < std::min(l.size(), r.size()); ++i) {
      sum += std::abs(l[i].y - r[i].y);
      ++count;
    }
  }
  return count == 0 ? 0.0 : sum / count;
}

}  // namespace reefmesh
