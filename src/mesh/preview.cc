#include "mesh/preview.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {

constexpr double kDegToRad = M_PI / 180.0;
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kFontScale = 0.45;

cv::Scalar ToScalar(const cv::Vec3b& bgr) { return cv::Scalar(bgr[0], bgr[1], bgr[2]); }

void CheckFaces(const std::vector<Eigen::Vector3d>& vertices,
                const std::vector<std::array<int, 3>>& faces) {
  const int n = static_cast<int>(vertices.size());
  for (size_t f = 0; f < faces.size(); ++f) {
    for (int k : faces[f]) {
      if (k < 0 || k >= n) {
        throw InputError("RenderPreview: face " + std::to_string(f) + " has vertex index " +
                         std::to_string(k) + "; there are " + std::to_string(n) + " vertices");
      }
    }
  }
}

// Largest 1, 2 or 5 times a power of ten that is <= x (x > 0).
double NiceLengthBelow(double x) {
  const double p = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {5.0, 2.0, 1.0}) {
    if (m * p <= x) return m * p;
  }
  return p;
}

std::string FormatMetres(double m) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g m", m);
  return buf;
}

std::string FormatHeight(double m) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%+.2f m", m);
  return buf;
}

double Percentile(std::vector<double> values, double percent) {
  const size_t k =
      static_cast<size_t>(std::llround(percent / 100.0 * static_cast<double>(values.size() - 1)));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

cv::Mat EmptyImage(const PreviewOptions& options) {
  cv::Mat image(std::min(options.max_side_px, 160), std::min(options.max_side_px, 480), CV_8UC3,
                ToScalar(options.background_bgr));
  cv::putText(image, "empty mesh: no surface to show", {10, image.rows / 2}, kFont, kFontScale,
              ToScalar(options.text_bgr), 1, cv::LINE_AA);
  return image;
}

}  // namespace

Status PreviewOptions::Check() const {
  Status s = FirstError({
      CheckRange("max_side_px", max_side_px, 100, 20000),
      CheckRange("margin_px", margin_px, 0, 500),
      CheckRange("legend_band_px", legend_band_px, 0, 500),
      CheckRange("colormap", colormap, 0, 21),
      CheckRange("height_percentile_low", height_percentile_low, 0.0, 100.0),
      CheckRange("height_percentile_high", height_percentile_high, 0.0, 100.0),
      CheckRange("hillshade_strength", hillshade_strength, 0.0, 1.0),
      CheckRange("sun_azimuth_deg", sun_azimuth_deg, -360.0, 360.0),
      CheckRange("sun_altitude_deg", sun_altitude_deg, 1.0, 90.0),
      CheckRange("track_thickness_px", track_thickness_px, 1, 50),
      CheckRange("start_radius_px", start_radius_px, 0, 100),
  });
  if (!s.ok()) return s;
  if (!(height_percentile_low < height_percentile_high)) {
    return Status::Invalid(
        "height_percentile_low = " + FormatValue(height_percentile_low) +
        ": must be < height_percentile_high = " + FormatValue(height_percentile_high));
  }
  if (max_side_px - 2 * margin_px - legend_band_px < 50) {
    return Status::Invalid("max_side_px = " + FormatValue(max_side_px) +
                           ": must leave at least 50 px for the map after 2 * margin_px + "
                           "legend_band_px = " +
                           FormatValue(2 * margin_px + legend_band_px));
  }
  return Status::Ok();
}

PreviewLayout ComputePreviewLayout(const std::vector<Eigen::Vector3d>& vertices,
                                   const std::vector<std::array<int, 3>>& faces,
                                   const SeafloorPlane& plane,
                                   const std::vector<Eigen::Vector3d>& track_in_world,
                                   const PreviewOptions& options) {
  options.Check().WithPrefix("preview.").ThrowIfInvalid();
  CheckFaces(vertices, faces);
  PreviewLayout layout;
  double u_lo = std::numeric_limits<double>::infinity(), u_hi = -u_lo, v_lo = u_lo, v_hi = -u_lo;
  auto extend = [&](const Eigen::Vector3d& p) {
    if (!p.allFinite()) return;
    const Eigen::Vector3d q = plane.ToPlane(p);
    u_lo = std::min(u_lo, q.x());
    u_hi = std::max(u_hi, q.x());
    v_lo = std::min(v_lo, q.y());
    v_hi = std::max(v_hi, q.y());
  };
  for (const auto& f : faces) {
    for (int k : f) extend(vertices[k]);
  }
  if (!(u_lo <= u_hi)) return layout;  // no faces with finite vertices
  for (const Eigen::Vector3d& c : track_in_world) extend(c);

  const int avail_w = options.max_side_px - 2 * options.margin_px;
  const int avail_h = options.max_side_px - 2 * options.margin_px - options.legend_band_px;
  const double extent_u = std::max(u_hi - u_lo, 1e-6), extent_v = std::max(v_hi - v_lo, 1e-6);
  layout.metres_per_px = std::max(extent_u / avail_w, extent_v / avail_h);
  layout.map_width_px =
      std::min(avail_w, static_cast<int>(std::ceil(extent_u / layout.metres_per_px)));
  layout.map_height_px =
      std::min(avail_h, static_cast<int>(std::ceil(extent_v / layout.metres_per_px)));
  layout.map_width_px = std::max(layout.map_width_px, 1);
  layout.map_height_px = std::max(layout.map_height_px, 1);
  // Wide enough for the scale bar and legend even for a narrow strip of seafloor.
  layout.width_px =
      std::max(layout.map_width_px + 2 * options.margin_px, std::min(options.max_side_px, 400));
  layout.height_px = layout.map_height_px + 2 * options.margin_px + options.legend_band_px;
  layout.map_x0 = (layout.width_px - layout.map_width_px) / 2;
  layout.map_y0 = options.margin_px;
  layout.u_min_m = u_lo;
  layout.v_max_m = v_hi;
  return layout;
}

cv::Mat PreviewHeightColours(const PreviewOptions& options) {
  options.Check().WithPrefix("preview.").ThrowIfInvalid();
  cv::Mat ramp(256, 1, CV_8UC1);
  for (int i = 0; i < 256; ++i) ramp.at<uint8_t>(i) = static_cast<uint8_t>(i);
  cv::Mat lut;
  cv::applyColorMap(ramp, lut, options.colormap);
  return lut;
}

cv::Mat RenderPreview(const std::vector<Eigen::Vector3d>& vertices,
                      const std::vector<std::array<int, 3>>& faces, const SeafloorPlane& plane,
                      const std::vector<Eigen::Vector3d>& track_in_world,
                      const PreviewOptions& options) {
  const PreviewLayout layout =
      ComputePreviewLayout(vertices, faces, plane, track_in_world, options);
  if (layout.metres_per_px == 0) return EmptyImage(options);
  const cv::Mat lut = PreviewHeightColours(options);

  // Vertices in pixels and heights.
  std::vector<Eigen::Vector3d> px(vertices.size());
  std::vector<double> heights;
  std::vector<bool> used(vertices.size(), false);
  for (const auto& f : faces) {
    for (int k : f) used[k] = true;
  }
  for (size_t i = 0; i < vertices.size(); ++i) {
    if (!used[i] || !vertices[i].allFinite()) continue;
    const Eigen::Vector3d q = plane.ToPlane(vertices[i]);
    const cv::Point2d p = layout.PixelOf(q.x(), q.y());
    px[i] = {p.x, p.y, q.z()};
    heights.push_back(q.z());
  }
  double h_lo = Percentile(heights, options.height_percentile_low);
  double h_hi = Percentile(heights, options.height_percentile_high);
  if (!(h_hi - h_lo > 1e-9)) h_hi = h_lo + 1e-3;  // flat: every height gets the lowest colour

  // Shade per face from its normal in plane coordinates, sun from azimuth/altitude.
  const double az = options.sun_azimuth_deg * kDegToRad, alt = options.sun_altitude_deg * kDegToRad;
  const Eigen::Vector3d sun(std::sin(az) * std::cos(alt), std::cos(az) * std::cos(alt),
                            std::sin(alt));
  const double s = options.hillshade_strength;

  // Rasterise with a z-buffer on height: from the cameras the highest surface is seen.
  cv::Mat zbuf(layout.height_px, layout.width_px, CV_64F,
               cv::Scalar(-std::numeric_limits<double>::infinity()));
  cv::Mat shade(layout.height_px, layout.width_px, CV_32F, cv::Scalar(1.0f));
  const int x_lo = layout.map_x0, x_hi = layout.map_x0 + layout.map_width_px - 1;
  const int y_lo = layout.map_y0, y_hi = layout.map_y0 + layout.map_height_px - 1;
  for (const auto& f : faces) {
    const Eigen::Vector3d &a = px[f[0]], &b = px[f[1]], &c = px[f[2]];
    if (!used[f[0]] || !vertices[f[0]].allFinite() || !vertices[f[1]].allFinite() ||
        !vertices[f[2]].allFinite()) {
      continue;
    }
    const double area2 = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
    if (area2 == 0) continue;  // edge-on from above: covers no pixel
    // Normal from the plane coordinates (pixel y runs against v, so recompute in u, v, h).
    const Eigen::Vector3d qa = plane.ToPlane(vertices[f[0]]), qb = plane.ToPlane(vertices[f[1]]),
                          qc = plane.ToPlane(vertices[f[2]]);
    Eigen::Vector3d n = (qb - qa).cross(qc - qa);
    if (n.z() < 0) n = -n;
    const double lit = std::max(0.0, n.normalized().dot(sun));
    const float face_shade = static_cast<float>((1.0 - s) + s * lit);

    const int x0 = std::max(x_lo, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}))));
    const int x1 = std::min(x_hi, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}))));
    const int y0 = std::max(y_lo, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}))));
    const int y1 = std::min(y_hi, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}))));
    for (int y = y0; y <= y1; ++y) {
      double* z_row = zbuf.ptr<double>(y);
      float* shade_row = shade.ptr<float>(y);
      const double py = y + 0.5;
      for (int x = x0; x <= x1; ++x) {
        const double pxc = x + 0.5;
        // Barycentric weights of the pixel centre.
        const double w0 = ((b.x() - pxc) * (c.y() - py) - (b.y() - py) * (c.x() - pxc)) / area2;
        const double w1 = ((c.x() - pxc) * (a.y() - py) - (c.y() - py) * (a.x() - pxc)) / area2;
        const double w2 = 1.0 - w0 - w1;
        // A little slack so that pixel centres on a shared edge are not lost to rounding.
        if (w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9) continue;
        const double h = w0 * a.z() + w1 * b.z() + w2 * c.z();
        if (h > z_row[x]) {
          z_row[x] = h;
          shade_row[x] = face_shade;
        }
      }
    }
  }

  cv::Mat image(layout.height_px, layout.width_px, CV_8UC3, ToScalar(options.background_bgr));
  for (int y = y_lo; y <= y_hi; ++y) {
    const double* z_row = zbuf.ptr<double>(y);
    const float* shade_row = shade.ptr<float>(y);
    cv::Vec3b* out = image.ptr<cv::Vec3b>(y);
    for (int x = x_lo; x <= x_hi; ++x) {
      if (!std::isfinite(z_row[x])) continue;
      const double t = std::clamp((z_row[x] - h_lo) / (h_hi - h_lo), 0.0, 1.0);
      const cv::Vec3b colour = lut.at<cv::Vec3b>(static_cast<int>(std::lround(t * 255)));
      for (int k = 0; k < 3; ++k) out[x][k] = cv::saturate_cast<uint8_t>(colour[k] * shade_row[x]);
    }
  }

  // Camera track and its start.
  std::vector<cv::Point> track_px;
  for (const Eigen::Vector3d& c : track_in_world) {
    if (!c.allFinite()) continue;
    const Eigen::Vector3d q = plane.ToPlane(c);
    const cv::Point2d p = layout.PixelOf(q.x(), q.y());
    track_px.emplace_back(static_cast<int>(std::floor(p.x)), static_cast<int>(std::floor(p.y)));
  }
  if (track_px.size() >= 2) {
    cv::polylines(image, track_px, false, ToScalar(options.track_bgr), options.track_thickness_px,
                  cv::LINE_8);
  }
  if (!track_px.empty() && options.start_radius_px > 0) {
    cv::circle(image, track_px.front(), options.start_radius_px + 1, cv::Scalar(0, 0, 0), -1,
               cv::LINE_8);
    cv::circle(image, track_px.front(), options.start_radius_px, ToScalar(options.start_bgr), -1,
               cv::LINE_8);
  }

  // Legend band: scale bar on the left, height colours on the right.
  if (options.legend_band_px >= 30) {
    const cv::Scalar text = ToScalar(options.text_bgr);
    const int band_y = layout.map_y0 + layout.map_height_px + options.margin_px / 2;
    const int left = options.margin_px, right = layout.width_px - options.margin_px;
    const double bar_m = NiceLengthBelow(0.25 * (right - left) * layout.metres_per_px);
    const int bar_px = std::max(1, static_cast<int>(std::lround(bar_m / layout.metres_per_px)));
    const int bar_y = band_y + 10;
    cv::rectangle(image, {left, bar_y}, {left + bar_px, bar_y + 4}, text, -1);
    cv::line(image, {left, bar_y - 4}, {left, bar_y + 8}, text, 1);
    cv::line(image, {left + bar_px, bar_y - 4}, {left + bar_px, bar_y + 8}, text, 1);
    cv::putText(image, FormatMetres(bar_m), {left, bar_y + 26}, kFont, kFontScale, text, 1,
                cv::LINE_AA);

    const int legend_w = std::min(150, (right - left) / 3);
    const int legend_x = right - legend_w;
    for (int i = 0; i < legend_w; ++i) {
      const cv::Vec3b c = lut.at<cv::Vec3b>(i * 255 / std::max(1, legend_w - 1));
      cv::line(image, {legend_x + i, bar_y - 2}, {legend_x + i, bar_y + 8}, ToScalar(c), 1);
    }
    cv::putText(image, FormatHeight(h_lo), {legend_x, bar_y + 26}, kFont, kFontScale, text, 1,
                cv::LINE_AA);
    const std::string hi = FormatHeight(h_hi);
    int baseline = 0;
    const cv::Size hi_size = cv::getTextSize(hi, kFont, kFontScale, 1, &baseline);
    cv::putText(image, hi, {right - hi_size.width, bar_y + 26}, kFont, kFontScale, text, 1,
                cv::LINE_AA);
    const std::string title = "height";
    const cv::Size title_size = cv::getTextSize(title, kFont, kFontScale, 1, &baseline);
    cv::putText(image, title, {legend_x - title_size.width - 8, bar_y + 8}, kFont, kFontScale, text,
                1, cv::LINE_AA);
  }
  return image;
}

}  // namespace reefmesh
