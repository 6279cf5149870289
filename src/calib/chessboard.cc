#include "calib/chessboard.h"

#include <cmath>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "util/check.h"

namespace reefmesh {
namespace {

// OpenCV's detectors need at least 3 inner corners per side to tell the board from noise.
constexpr int kMinBoardCorners = 3;

cv::Mat ToGrey8(const cv::Mat& image) {
  if (image.empty()) throw InputError("chessboard detection: empty image");
  if (image.depth() != CV_8U) throw InputError("chessboard detection: expected an 8-bit image");
  if (image.channels() == 1) return image;
  cv::Mat grey;
  cv::cvtColor(image, grey, image.channels() == 4 ? cv::COLOR_BGRA2GRAY : cv::COLOR_BGR2GRAY);
  return grey;
}

}  // namespace

Status BoardOptions::Check() const {
  if (Status s = FirstError({CheckAtLeast("cols", cols, kMinBoardCorners),
                             CheckAtLeast("rows", rows, kMinBoardCorners),
                             CheckPositive("square_m", square_m)});
      !s.ok()) {
    return s;
  }
  if (cols == rows) {
    return Status::Invalid("cols = rows = " + std::to_string(cols) +
                           ": a square board has no defined orientation, so left and right "
                           "corners could be numbered differently; use a board with cols != rows");
  }
  return Status::Ok();
}

Status CornerOptions::Check() const {
  return FirstError({CheckAtLeast("subpix_half_window_px", subpix_half_window_px, 1),
                     CheckAtLeast("subpix_max_iterations", subpix_max_iterations, 1),
                     CheckPositive("subpix_epsilon_px", subpix_epsilon_px)});
}

std::vector<cv::Point3f> BoardPoints(const BoardOptions& board) {
  std::vector<cv::Point3f> points;
  points.reserve(board.corner_count());
  for (int r = 0; r < board.rows; ++r) {
    for (int c = 0; c < board.cols; ++c) {
      points.emplace_back(static_cast<float>(c * board.square_m),
                          static_cast<float>(r * board.square_m), 0.0f);
    }
  }
  return points;
}

std::optional<BoardCorners> DetectChessboard(const cv::Mat& image, const BoardOptions& board,
                                             const CornerOptions& options) {
  board.Check().WithPrefix("board.").ThrowIfInvalid();
  options.Check().WithPrefix("corners.").ThrowIfInvalid();
  const cv::Mat grey = ToGrey8(image);
  BoardCorners corners;
  bool found = false;
  if (options.detector == CornerDetector::kSectorBased) {
    int flags = cv::CALIB_CB_NORMALIZE_IMAGE;
    if (options.accuracy_upsampling) flags |= cv::CALIB_CB_ACCURACY;
    if (options.exhaustive) flags |= cv::CALIB_CB_EXHAUSTIVE;
    found = cv::findChessboardCornersSB(grey, board.pattern_size(), corners, flags);
  } else {
    found = cv::findChessboardCorners(
        grey, board.pattern_size(), corners,
        cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK);
    if (found) {
      const int w = options.subpix_half_window_px;
      cv::cornerSubPix(grey, corners, cv::Size(w, w), cv::Size(-1, -1),
                       cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                        options.subpix_max_iterations, options.subpix_epsilon_px));
    }
  }
  if (!found || static_cast<int>(corners.size()) != board.corner_count()) return std::nullopt;
  return corners;
}

double ChessboardEdgeWidthPx(const cv::Mat& image, const BoardOptions& board,
                             const BoardCorners& corners) {
  const cv::Scalar sharpness =
      cv::estimateChessboardSharpness(ToGrey8(image), board.pattern_size(), corners);
  return sharpness[0];
}

BoardPoseSignature ComputeBoardPoseSignature(const BoardCorners& corners, const BoardOptions& board,
                                             cv::Size image_size) {
  const int n = board.corner_count();
  if (static_cast<int>(corners.size()) != n || image_size.area() <= 0) {
    throw InputError("board pose: expected " + std::to_string(n) + " corners and an image size");
  }
  // Outer quad of the inner corners, in order around the board.
  const cv::Point2f tl = corners[0], tr = corners[board.cols - 1];
  const cv::Point2f br = corners[n - 1], bl = corners[n - board.cols];
  const std::vector<cv::Point2f> quad = {tl, tr, br, bl};
  const cv::Point2f centre = (tl + tr + br + bl) * 0.25f;
  const double area = std::abs(cv::contourArea(quad));
  const auto len = [](cv::Point2f a, cv::Point2f b) { return std::max(1e-6, cv::norm(a - b)); };
  return {centre.x / image_size.width, centre.y / image_size.height,
          std::sqrt(area / image_size.area()), std::log(len(tl, bl) / len(tr, br)),
          std::log(len(tl, tr) / len(bl, br))};
}

}  // namespace reefmesh
