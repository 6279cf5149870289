#pragma once
// Chessboard targets: the board model, corner detection with sub-pixel refinement, sharpness and
// a pose signature used to pick varied views.
//
// The board is described as OpenCV's patternSize: inner corners, columns first (9x6 for OpenCV's
// samples). Board points lie in the board's z = 0 plane, in metres, row-major from the first
// detected corner: (c * square_m, r * square_m, 0).

#include <array>
#include <opencv2/core.hpp>
#include <optional>
#include <span>
#include <vector>

#include "util/enum.h"
#include "util/status.h"

namespace reefmesh {

struct BoardOptions {
  // Inner corners along a row of the board (OpenCV patternSize.width), >= 3.
  int cols = 9;
  // Inner corners along a column of the board (OpenCV patternSize.height), >= 3, != cols.
  int rows = 6;
  // Side of one square in metres.
  double square_m = 0.025;

  Status Check() const;
  cv::Size pattern_size() const { return {cols, rows}; }
  int corner_count() const { return cols * rows; }
  template <typename V>
  void Visit(V& v) {
    v("cols", cols);
    v("rows", rows);
    v("square_m", square_m);
  }
};

// Corner detector: the classic quad detector refined with cornerSubPix, or OpenCV's sector-based
// detector (findChessboardCornersSB), which finds more boards in blurred or noisy images but
// is slower and, on sharp synthetic views, biased by ~0.1 px (0.5% in focal length, measured
// by tests/calib/stereo_calibrate_test.cc).
enum class CornerDetector { kSectorBased, kClassic };
constexpr std::array<EnumName<CornerDetector>, 2> kCornerDetectorNames{{
    {CornerDetector::kSectorBased, "sector_based"},
    {CornerDetector::kClassic, "classic"},
}};
constexpr std::span<const EnumName<CornerDetector>> EnumNames(CornerDetector) {
  return kCornerDetectorNames;
}

struct CornerOptions {
  // Which OpenCV detector finds the board.
  CornerDetector detector = CornerDetector::kClassic;
  // Sector-based detector: upsample the image for accuracy (CALIB_CB_ACCURACY); slower.
  bool accuracy_upsampling = true;
  // Sector-based detector: exhaustive search (CALIB_CB_EXHAUSTIVE); finds more boards, slower.
  bool exhaustive = false;
  // Classic detector: cornerSubPix half window in pixels (5 gives an 11x11 window).
  int subpix_half_window_px = 5;
  // Classic detector: cornerSubPix iteration limit.
  int subpix_max_iterations = 30;
  // Classic detector: cornerSubPix stops when a corner moves less than this (pixels).
  double subpix_epsilon_px = 1e-3;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("detector", detector);
    v("accuracy_upsampling", accuracy_upsampling);
    v("exhaustive", exhaustive);
    v("subpix_half_window_px", subpix_half_window_px);
    v("subpix_max_iterations", subpix_max_iterations);
    v("subpix_epsilon_px", subpix_epsilon_px);
  }
};

// Board corners of one image: board.corner_count() points, row-major, in original pixels.
using BoardCorners = std::vector<cv::Point2f>;

// The board corners in the board frame (metres, z = 0), in detection order.
std::vector<cv::Point3f> BoardPoints(const BoardOptions& board);

// Finds the board in a grey or colour 8-bit image; nullopt when it is not found. Throws
// InputError for an empty image or options that fail Check().
std::optional<BoardCorners> DetectChessboard(const cv::Mat& image, const BoardOptions& board,
                                             const CornerOptions& options);

// Mean width in pixels of the black-white edges of a found board (cv::estimateChessboardSharpness):
// about 1 to 2.5 for a sharp board, larger when blurred.
double ChessboardEdgeWidthPx(const cv::Mat& image, const BoardOptions& board,
                             const BoardCorners& corners);

// Where and how the board sits in an image, each entry roughly in [0, 1] or [-1, 1]: centre x and
// y over the image size, apparent size (sqrt of the outer quad's area over the image area), and
// two tilts (log ratios of opposite quad sides). Views far apart in this space constrain the
// calibration differently.
using BoardPoseSignature = std::array<double, 5>;
BoardPoseSignature ComputeBoardPoseSignature(const BoardCorners& corners, const BoardOptions& board,
                                             cv::Size image_size);

}  // namespace reefmesh
