#include "calib/report.h"

#include <algorithm>
#include <cmath>
#include <iomanip>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "util/check.h"
#include "util/html.h"

namespace reefmesh {
namespace {

// Chart layout inside the SVG (pixels): margins for the axis labels.
constexpr int kChartMarginLeft = 56;
constexpr int kChartMarginRight = 64;  // the last slanted label runs past its bar
constexpr int kChartMarginBottom = 90;
constexpr int kChartMarginTop = 16;
// Head room above the largest bar so it does not touch the frame.
constexpr double kChartHeadroom = 1.1;
constexpr double kRadToDeg = 180.0 / CV_PI;
constexpr double kMetresToMm = 1000.0;

// Distinct colours for consecutive views (HSV hue steps of the golden angle).
cv::Scalar ViewColour(size_t i) {
  const double hue = std::fmod(i * 137.508, 360.0) / 2.0;  // OpenCV hue is 0..180
  cv::Mat hsv(1, 1, CV_8UC3, cv::Scalar(hue, 220, 200)), bgr;
  cv::cvtColor(hsv, bgr, cv::COLOR_HSV2BGR);
  const cv::Vec3b c = bgr.at<cv::Vec3b>(0, 0);
  return cv::Scalar(c[0], c[1], c[2]);
}

cv::Mat ToBgr(const cv::Mat& image) {
  cv::Mat out;
  if (image.channels() == 1) {
    cv::cvtColor(image, out, cv::COLOR_GRAY2BGR);
  } else if (image.channels() == 4) {
    cv::cvtColor(image, out, cv::COLOR_BGRA2BGR);
  } else {
    out = image;
  }
  return out;
}

std::string Fixed(double value, int digits) {
  std::ostringstream out;
  out << std::fixed << std::setprecision(digits) << value;
  return out.str();
}

std::string PngDataUri(const cv::Mat& image) {
  if (image.empty()) return "";
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png)) throw ProcessingError("cannot encode a report picture");
  return "data:image/png;base64," + Base64Encode(png);
}

nlohmann::json MatJson(const double* values, int rows, int cols) {
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < rows; ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (int c = 0; c < cols; ++c) row.push_back(values[r * cols + c]);
    m.push_back(row);
  }
  return m;
}

double RotationAngleDeg(const cv::Matx33d& R) {
  cv::Vec3d rvec;
  cv::Rodrigues(R, rvec);
  return cv::norm(rvec) * kRadToDeg;
}

// Grouped bars (left, right) per used view, then the dropped views; dashed line at the RMS.
std::string ErrorChartSvg(const CalibrationReport& report, const ReportOptions& options) {
  const auto& views = report.result.views;
  const auto& dropped = report.result.dropped;
  const size_t slots = views.size() + dropped.size();
  double top = report.result.calibration.rms_px;
  for (const ViewError& v : views) top = std::max({top, v.left_px, v.right_px});
  for (const DroppedView& d : dropped) top = std::max(top, d.rms_px);
  top = std::max(top * kChartHeadroom, 1e-6);
  const int w = options.chart_width_px, h = options.chart_height_px;
  const double plot_w = w - kChartMarginLeft - kChartMarginRight,
               plot_h = h - kChartMarginTop - kChartMarginBottom;
  const double slot_w = plot_w / std::max<size_t>(slots, 1);
  const auto y_of = [&](double e) { return kChartMarginTop + plot_h * (1.0 - e / top); };

  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << w << "\" height=\"" << h
      << "\" font-family=\"sans-serif\" font-size=\"11\">\n";
  svg << "<rect x=\"0\" y=\"0\" width=\"" << w << "\" height=\"" << h << "\" fill=\"white\"/>\n";
  // Axis with five ticks.
  constexpr int kTicks = 5;
  for (int t = 0; t <= kTicks; ++t) {
    const double e = top * t / kTicks;
    const double y = y_of(e);
    svg << "<line x1=\"" << kChartMarginLeft << "\" x2=\"" << kChartMarginLeft + plot_w
        << "\" y1=\"" << y << "\" y2=\"" << y << "\" stroke=\"#ddd\"/>\n";
    svg << "<text x=\"" << kChartMarginLeft - 4 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">"
        << Fixed(e, 2) << "</text>\n";
  }
  svg << "<text x=\"12\" y=\"" << kChartMarginTop + plot_h / 2 << "\" transform=\"rotate(-90 12 "
      << kChartMarginTop + plot_h / 2 << ")\" text-anchor=\"middle\">RMS error (px)</text>\n";
  const auto label = [&](size_t slot, const std::string& name, const char* colour) {
    const double x = kChartMarginLeft + (slot + 0.5) * slot_w;
    const double y = kChartMarginTop + plot_h + 8;
    svg << "<text x=\"" << x << "\" y=\"" << y << "\" transform=\"rotate(60 " << x << " " << y
        << ")\" fill=\"" << colour << "\">" << HtmlEscape(name) << "</text>\n";
  };
  const auto bar = [&](double x, double width, double e, const char* colour,
                       const std::string& tip) {
    svg << "<rect x=\"" << x << "\" y=\"" << y_of(e) << "\" width=\"" << width << "\" height=\""
        << y_of(0) - y_of(e) << "\" fill=\"" << colour << "\"><title>" << HtmlEscape(tip)
        << "</title></rect>\n";
  };
  for (size_t i = 0; i < views.size(); ++i) {
    const double x0 = kChartMarginLeft + i * slot_w + 0.1 * slot_w;
    const double bw = 0.4 * slot_w;
    bar(x0, bw, views[i].left_px, "#1f77b4",
        views[i].name + " left " + Fixed(views[i].left_px, 3) + " px");
    bar(x0 + bw, bw, views[i].right_px, "#ff7f0e",
        views[i].name + " right " + Fixed(views[i].right_px, 3) + " px");
    label(i, views[i].name, "black");
  }
  for (size_t j = 0; j < dropped.size(); ++j) {
    const size_t slot = views.size() + j;
    bar(kChartMarginLeft + slot * slot_w + 0.1 * slot_w, 0.8 * slot_w, dropped[j].rms_px, "#d62728",
        dropped[j].name + " dropped in round " + std::to_string(dropped[j].round) + ": " +
            Fixed(dropped[j].rms_px, 3) + " px > " + Fixed(dropped[j].threshold_px, 3) + " px");
    label(slot, dropped[j].name + " (dropped)", "#d62728");
  }
  const double rms_y = y_of(report.result.calibration.rms_px);
  svg << "<line x1=\"" << kChartMarginLeft << "\" x2=\"" << kChartMarginLeft + plot_w << "\" y1=\""
      << rms_y << "\" y2=\"" << rms_y << "\" stroke=\"black\" stroke-dasharray=\"6 4\"/>\n";
  svg << "<text x=\"" << kChartMarginLeft + plot_w << "\" y=\"" << rms_y - 4
      << "\" text-anchor=\"end\">stereo RMS " << Fixed(report.result.calibration.rms_px, 3)
      << " px</text>\n";
  svg << "</svg>\n";
  return svg.str();
}

}  // namespace

Status ReportOptions::Check() const {
  return FirstError(
      {CheckAtLeast("line_spacing_px", line_spacing_px, 2),
       CheckAtLeast("corner_radius_px", corner_radius_px, 1),
       CheckAtLeast("chart_width_px", chart_width_px, 2 * (kChartMarginLeft + kChartMarginRight)),
       CheckAtLeast("chart_height_px", chart_height_px,
                    2 * (kChartMarginTop + kChartMarginBottom))});
}

cv::Mat DrawBoardCoverage(cv::Size image_size, const std::vector<BoardCorners>& views,
                          const BoardOptions& board, const ReportOptions& options) {
  cv::Mat canvas(image_size, CV_8UC3, cv::Scalar::all(255));
  const int n = board.corner_count();
  for (size_t i = 0; i < views.size(); ++i) {
    const BoardCorners& c = views[i];
    if (static_cast<int>(c.size()) != n) continue;
    const cv::Scalar colour = ViewColour(i);
    const std::vector<cv::Point> quad = {c[0], c[board.cols - 1], c[n - 1], c[n - board.cols]};
    cv::polylines(canvas, quad, /*isClosed=*/true, colour, 1, cv::LINE_AA);
    for (const cv::Point2f& p : c) {
      cv::circle(canvas, p, options.corner_radius_px, colour, cv::FILLED, cv::LINE_AA);
    }
  }
  cv::rectangle(canvas, cv::Rect(cv::Point(0, 0), image_size), cv::Scalar::all(0), 1);
  return canvas;
}

cv::Mat DrawRectifiedPair(const StereoRig& rig, const cv::Mat& left, const cv::Mat& right,
                          const ReportOptions& options) {
  const StereoCalibration& c = rig.calibration();
  const cv::Size size = rig.image_size();
  if (left.size() != size || right.size() != size) {
    throw InputError("rectified pair: images must be " + std::to_string(size.width) + "x" +
                     std::to_string(size.height));
  }
  cv::Mat rect[2];
  const cv::Mat* images[2] = {&left, &right};
  const cv::Matx33d* K[2] = {&c.K1, &c.K2};
  const std::vector<double>* D[2] = {&c.D1, &c.D2};
  const cv::Matx33d* R[2] = {&rig.rect_from_left(), &rig.rect_from_right()};
  const cv::Matx34d* P[2] = {&rig.left_projection(), &rig.right_projection()};
  for (int k = 0; k < 2; ++k) {
    cv::Mat map_x, map_y;
    cv::initUndistortRectifyMap(cv::Mat(*K[k]), DistortionCoefficients(*D[k]), cv::Mat(*R[k]),
                                cv::Mat(*P[k]), size, CV_32FC1, map_x, map_y);
    cv::remap(ToBgr(*images[k]), rect[k], map_x, map_y, cv::INTER_LINEAR);
  }
  cv::Mat pair;
  cv::hconcat(rect[0], rect[1], pair);
  for (int y = options.line_spacing_px / 2; y < pair.rows; y += options.line_spacing_px) {
    cv::line(pair, {0, y}, {pair.cols - 1, y}, cv::Scalar(0, 255, 0), 1);
  }
  cv::line(pair, {size.width, 0}, {size.width, pair.rows - 1}, cv::Scalar(0, 0, 255), 1);
  return pair;
}

nlohmann::json CalibrationReportJson(const CalibrationReport& report) {
  const StereoCalibrationResult& r = report.result;
  const StereoCalibration& c = r.calibration;
  nlohmann::json j;
  j["software"] = "reefmesh";
  j["software_version"] = report.software_version;
  j["date"] = report.date;
  j["left_source"] = report.left_source;
  j["right_source"] = report.right_source;
  j["board"] = {{"cols", report.board.cols},
                {"rows", report.board.rows},
                {"square_m", report.board.square_m}};
  j["image_width"] = c.image_width;
  j["image_height"] = c.image_height;
  j["K1"] = MatJson(c.K1.val, 3, 3);
  j["D1"] = c.D1;
  j["K2"] = MatJson(c.K2.val, 3, 3);
  j["D2"] = c.D2;
  j["R"] = MatJson(c.R.val, 3, 3);
  j["T_m"] = {c.T[0], c.T[1], c.T[2]};
  j["baseline_m"] = c.baseline_m();
  j["rotation_deg"] = RotationAngleDeg(c.R);
  j["rms_px"] = c.rms_px;
  j["left_rms_px"] = r.left_rms_px;
  j["right_rms_px"] = r.right_rms_px;
  j["mean_rectified_dy_px"] = report.mean_rectified_dy_px;
  j["rounds"] = r.rounds;
  j["views"] = nlohmann::json::array();
  for (const ViewError& v : r.views) {
    j["views"].push_back(
        {{"name", v.name}, {"left_px", v.left_px}, {"right_px", v.right_px}, {"rms_px", v.rms_px}});
  }
  j["dropped_views"] = nlohmann::json::array();
  for (const DroppedView& d : r.dropped) {
    j["dropped_views"].push_back({{"name", d.name},
                                  {"rms_px", d.rms_px},
                                  {"threshold_px", d.threshold_px},
                                  {"round", d.round}});
  }
  return j;
}

std::string CalibrationReportHtml(const CalibrationReport& report, const ReportOptions& options) {
  options.Check().WithPrefix("report.").ThrowIfInvalid();
  const StereoCalibrationResult& r = report.result;
  const StereoCalibration& c = r.calibration;
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
    << "<title>reefmesh stereo calibration</title>\n<style>"
    << "body{font-family:sans-serif;margin:20px;max-width:1200px}"
    << "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px "
       "8px;text-align:right}"
    << "th{background:#f3f3f3}td.l{text-align:left}img{max-width:100%;border:1px solid #999}"
    << ".pics{display:flex;gap:12px}.pics figure{margin:0;flex:1}"
    << "</style></head><body>\n";
  h << "<h1>Stereo calibration</h1>\n<p>reefmesh " << HtmlEscape(report.software_version) << ", "
    << HtmlEscape(report.date) << ". Left: <code>" << HtmlEscape(report.left_source)
    << "</code>, right: <code>" << HtmlEscape(report.right_source) << "</code>.</p>\n";
  h << "<table>\n"
    << "<tr><th>image</th><td>" << c.image_width << " x " << c.image_height << " px</td></tr>\n"
    << "<tr><th>board</th><td>" << report.board.cols << " x " << report.board.rows
    << " inner corners, square " << Fixed(report.board.square_m * kMetresToMm, 2)
    << " mm</td></tr>\n"
    << "<tr><th>views</th><td>" << r.views.size() << " used, " << r.dropped.size() << " dropped, "
    << r.rounds << " calibration round(s)</td></tr>\n"
    << "<tr><th>stereo RMS</th><td>" << Fixed(c.rms_px, 3) << " px</td></tr>\n"
    << "<tr><th>left / right RMS (per camera)</th><td>" << Fixed(r.left_rms_px, 3) << " / "
    << Fixed(r.right_rms_px, 3) << " px</td></tr>\n"
    << "<tr><th>baseline</th><td>" << Fixed(c.baseline_m() * kMetresToMm, 2)
    << " mm (T = " << Fixed(c.T[0] * kMetresToMm, 2) << ", " << Fixed(c.T[1] * kMetresToMm, 2)
    << ", " << Fixed(c.T[2] * kMetresToMm, 2) << " mm)</td></tr>\n"
    << "<tr><th>rotation between cameras</th><td>" << Fixed(RotationAngleDeg(c.R), 3)
    << " deg</td></tr>\n"
    << "<tr><th>rectified row error, mean |dy|</th><td>" << Fixed(report.mean_rectified_dy_px, 3)
    << " px</td></tr>\n</table>\n";
  h << "<h2>Intrinsics</h2>\n<table><tr><th></th><th>fx</th><th>fy</th><th>cx</th><th>cy</th>"
    << "<th class=\"l\">distortion</th></tr>\n";
  const auto intrinsics_row = [&](const char* name, const cv::Matx33d& K,
                                  const std::vector<double>& D) {
    h << "<tr><th>" << name << "</th><td>" << Fixed(K(0, 0), 2) << "</td><td>" << Fixed(K(1, 1), 2)
      << "</td><td>" << Fixed(K(0, 2), 2) << "</td><td>" << Fixed(K(1, 2), 2)
      << "</td><td class=\"l\">";
    for (size_t i = 0; i < D.size(); ++i) h << (i ? ", " : "") << Fixed(D[i], 5);
    h << "</td></tr>\n";
  };
  intrinsics_row("left", c.K1, c.D1);
  intrinsics_row("right", c.K2, c.D2);
  h << "</table>\n";
  h << "<h2>Reprojection error per view</h2>\n<p>Blue: left camera, orange: right camera, red: "
       "views dropped as outliers (error in the round that dropped them).</p>\n"
    << ErrorChartSvg(report, options);
  if (!r.dropped.empty()) {
    h << "<p>Dropped:</p><ul>\n";
    for (const DroppedView& d : r.dropped) {
      h << "<li>" << HtmlEscape(d.name) << ": " << Fixed(d.rms_px, 3) << " px &gt; threshold "
        << Fixed(d.threshold_px, 3) << " px (round " << d.round << ")</li>\n";
    }
    h << "</ul>\n";
  }
  h << "<h2>Board coverage</h2>\n<p>Corners of every used view; areas left white are not "
       "constrained by any view, so the lens model there is extrapolated.</p>\n"
    << "<div class=\"pics\"><figure><img alt=\"left coverage\" src=\""
    << PngDataUri(report.coverage_left) << "\"><figcaption>left camera</figcaption></figure>"
    << "<figure><img alt=\"right coverage\" src=\"" << PngDataUri(report.coverage_right)
    << "\"><figcaption>right camera</figcaption></figure></div>\n";
  if (!report.rectified_pair.empty()) {
    h << "<h2>Rectified pair</h2>\n<p>View <code>" << HtmlEscape(report.rectified_view)
      << "</code> rectified: a point must lie on the same green line in both images.</p>\n"
      << "<img alt=\"rectified pair\" src=\"" << PngDataUri(report.rectified_pair) << "\">\n";
  }
  h << "</body></html>\n";
  return h.str();
}

std::string Base64Encode(const std::vector<unsigned char>& bytes) {
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const uint32_t b0 = bytes[i];
    const uint32_t b1 = i + 1 < bytes.size() ? bytes[i + 1] : 0;
    const uint32_t b2 = i + 2 < bytes.size() ? bytes[i + 2] : 0;
    const uint32_t triple = (b0 << 16) | (b1 << 8) | b2;
    out += kAlphabet[(triple >> 18) & 63];
    out += kAlphabet[(triple >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(triple >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[triple & 63] : '=';
  }
  return out;
}

}  // namespace reefmesh
