#pragma once
// Shared by the calib tests: OpenCV's stereo chessboard set and a renderer of chessboard views
// through a known rig.

#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "calib/chessboard.h"
#include "io/calibration.h"

namespace reefmesh::testing {

inline const std::string kChessboardDir = std::string(REEFMESH_TEST_DATA_DIR) + "/chessboard";
// OpenCV's sample set: left01..09, 11..14 (10 is missing upstream).
inline const std::vector<std::string> kChessboardIds = {"01", "02", "03", "04", "05", "06", "07",
                                                        "08", "09", "11", "12", "13", "14"};

inline BoardOptions SampleBoard() {
  BoardOptions b;
  b.cols = 9;
  b.rows = 6;
  b.square_m = 0.025;
  return b;
}

// A chessboard (board.cols+1 x board.rows+1 squares, one square of white margin) seen by a
// pinhole camera without distortion, on a mid-grey background, anti-aliased by rendering at
// `supersample` times the size and averaging down.
inline cv::Mat RenderBoard(const cv::Matx33d& K, const cv::Matx33d& cam_from_board_R,
                           const cv::Vec3d& cam_from_board_t, cv::Size size,
                           const BoardOptions& board, int supersample = 4) {
  const double s = supersample;
  // Hi-res pixel centre of a 1x pixel centre u is s * u + (s - 1) / 2.
  const cv::Matx33d hi(s, 0, (s - 1) / 2, 0, s, (s - 1) / 2, 0, 0, 1);
  const cv::Matx33d H =
      hi * K *
      cv::Matx33d(cam_from_board_R(0, 0), cam_from_board_R(0, 1), cam_from_board_t[0],
                  cam_from_board_R(1, 0), cam_from_board_R(1, 1), cam_from_board_t[1],
                  cam_from_board_R(2, 0), cam_from_board_R(2, 1), cam_from_board_t[2]);
  constexpr int kShift = 4;  // fillConvexPoly fractional bits
  const auto project = [&](double x, double y) {
    const cv::Vec3d p = H * cv::Vec3d(x, y, 1);
    return cv::Point(cvRound(p[0] / p[2] * (1 << kShift)), cvRound(p[1] / p[2] * (1 << kShift)));
  };
  const auto quad = [&](double x0, double y0, double x1, double y1) {
    return std::vector<cv::Point>{project(x0, y0), project(x1, y0), project(x1, y1),
                                  project(x0, y1)};
  };
  cv::Mat big(size.height * supersample, size.width * supersample, CV_8UC1, cv::Scalar(128));
  const double q = board.square_m;
  cv::fillConvexPoly(big, quad(-2 * q, -2 * q, (board.cols + 1) * q, (board.rows + 1) * q),
                     cv::Scalar(255), cv::LINE_8, kShift);
  for (int i = 0; i <= board.cols; ++i) {
    for (int j = 0; j <= board.rows; ++j) {
      if ((i + j) % 2 != 0) continue;
      cv::fillConvexPoly(big, quad((i - 1) * q, (j - 1) * q, i * q, j * q), cv::Scalar(0),
                         cv::LINE_8, kShift);
    }
  }
  cv::Mat out;
  cv::resize(big, out, size, 0, 0, cv::INTER_AREA);
  return out;
}

// True when the board and its margin project inside the image with `border_px` to spare.
inline bool BoardInside(const cv::Matx33d& K, const cv::Matx33d& R, const cv::Vec3d& t,
                        cv::Size size, const BoardOptions& board, double border_px) {
  const double q = board.square_m;
  for (double x : {-2 * q, (board.cols + 1) * q}) {
    for (double y : {-2 * q, (board.rows + 1) * q}) {
      const cv::Vec3d p = R * cv::Vec3d(x, y, 0) + t;
      if (p[2] <= 0) return false;
      const cv::Vec3d h = K * p;
      const double u = h[0] / h[2], v = h[1] / h[2];
      if (u < border_px || v < border_px || u > size.width - 1 - border_px ||
          v > size.height - 1 - border_px) {
        return false;
      }
    }
  }
  return true;
}

inline cv::Matx33d RotationFromEulerDeg(double rx, double ry, double rz) {
  cv::Matx33d R;
  cv::Rodrigues(cv::Vec3d(rx, 0, 0) * (CV_PI / 180), R);
  cv::Matx33d Ry, Rz;
  cv::Rodrigues(cv::Vec3d(0, ry, 0) * (CV_PI / 180), Ry);
  cv::Rodrigues(cv::Vec3d(0, 0, rz) * (CV_PI / 180), Rz);
  return Rz * Ry * R;
}

}  // namespace reefmesh::testing
