#pragma once
// The calibration report: pictures (board coverage per camera, a rectified pair with horizontal
// lines), report.json and a self-contained report.html (inline SVG chart, base64 PNG pictures).
// Everything here builds values in memory; pipeline/calibrate_command.cc writes the files.

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "calib/chessboard.h"
#include "calib/stereo_calibrate.h"
#include "geometry/stereo_rig.h"
#include "util/status.h"

namespace reefmesh {

struct ReportOptions {
  // Vertical distance between the horizontal lines drawn over the rectified pair (pixels).
  int line_spacing_px = 40;
  // Radius of the corner dots on the coverage pictures (pixels).
  int corner_radius_px = 3;
  // Width of the reprojection error chart in report.html (pixels).
  int chart_width_px = 1000;
  // Height of the reprojection error chart in report.html (pixels).
  int chart_height_px = 320;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("line_spacing_px", line_spacing_px);
    v("corner_radius_px", corner_radius_px);
    v("chart_width_px", chart_width_px);
    v("chart_height_px", chart_height_px);
  }
};

// Corners of every view drawn on a blank (white) image of the camera's size, one colour per view,
// the board's outer quad outlined: shows which parts of the image constrain the lens model.
cv::Mat DrawBoardCoverage(cv::Size image_size, const std::vector<BoardCorners>& views,
                          const BoardOptions& board, const ReportOptions& options);

// Left and right images rectified with the rig, side by side (BGR), with horizontal lines every
// options.line_spacing_px rows: matching features should sit on the same line.
cv::Mat DrawRectifiedPair(const StereoRig& rig, const cv::Mat& left, const cv::Mat& right,
                          const ReportOptions& options);

struct CalibrationReport {
  StereoCalibrationResult result;
  BoardOptions board;
  std::string left_source, right_source;  // what --left / --right named
  std::string date;                       // ISO 8601, UTC
  std::string software_version;
  double mean_rectified_dy_px = 0;  // MeanRectifiedRowErrorPx over the used views
  std::string rectified_view;       // name of the view shown rectified
  cv::Mat coverage_left, coverage_right, rectified_pair;  // BGR pictures
};

// report.json: the calibration, its errors per view, dropped views and the run's metadata.
nlohmann::json CalibrationReportJson(const CalibrationReport& report);

// report.html: one file that opens offline.
std::string CalibrationReportHtml(const CalibrationReport& report, const ReportOptions& options);

// Standard base64 (RFC 4648) of `bytes`, for data: URIs.
std::string Base64Encode(const std::vector<unsigned char>& bytes);

}  // namespace reefmesh
