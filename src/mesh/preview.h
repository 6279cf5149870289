#pragma once
// preview.png: a top view of the seafloor mesh along the plane normal (as seen from the cameras),
// coloured by height, hill-shaded from the face normals, with the camera track, a scale bar and
// a height legend, so that a user sees at a glance what a run produced.

#include <Eigen/Core>
#include <array>
#include <opencv2/core.hpp>
#include <vector>

#include "mesh/reef_metrics.h"
#include "util/status.h"

namespace reefmesh {

struct PreviewOptions {
  // Longest side of the whole image, pixels (the map keeps metres per pixel equal in both axes).
  int max_side_px = 1200;
  // Empty border around the map, pixels.
  int margin_px = 20;
  // Height of the band under the map for the scale bar and the height legend, pixels.
  int legend_band_px = 50;
  // OpenCV colormap id for height, cv::COLORMAP_* in [0, 21]; 20 is COLORMAP_TURBO.
  int colormap = 20;
  // Heights below / above these percentiles of the mesh's vertex heights get the end colours,
  // so that a few outliers do not wash out the colours; in [0, 100], low < high.
  double height_percentile_low = 1.0;
  double height_percentile_high = 99.0;
  // Weight of the hill shading in [0, 1]: 0 colours by height only.
  double hillshade_strength = 0.6;
  // Sun for the hill shading: azimuth from the map's up (+v) toward right (+u), and altitude
  // above the plane, degrees.
  double sun_azimuth_deg = 315.0;
  double sun_altitude_deg = 45.0;
  // Camera track line thickness and start marker radius, pixels.
  int track_thickness_px = 2;
  int start_radius_px = 6;
  // Colours (B, G, R); not configuration keys (not in Visit).
  cv::Vec3b track_bgr = {255, 0, 255};      // camera track
  cv::Vec3b start_bgr = {255, 255, 255};    // marker of the track's start
  cv::Vec3b background_bgr = {40, 40, 40};  // outside the mesh
  cv::Vec3b text_bgr = {235, 235, 235};     // scale bar, legend, labels

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("max_side_px", max_side_px);
    v("margin_px", margin_px);
    v("legend_band_px", legend_band_px);
    v("colormap", colormap);
    v("height_percentile_low", height_percentile_low);
    v("height_percentile_high", height_percentile_high);
    v("hillshade_strength", hillshade_strength);
    v("sun_azimuth_deg", sun_azimuth_deg);
    v("sun_altitude_deg", sun_altitude_deg);
    v("track_thickness_px", track_thickness_px);
    v("start_radius_px", start_radius_px);
  }
};

// Where the map lies in the preview image: pixel (x, y) of plane coordinates (u, v) is
// x = map_x0 + (u - u_min_m) / metres_per_px, y = map_y0 + (v_max_m - v) / metres_per_px
// (u to the right, v up).
struct PreviewLayout {
  int width_px = 0, height_px = 0;  // whole image
  int map_x0 = 0, map_y0 = 0;       // top-left of the map area
  int map_width_px = 0, map_height_px = 0;
  double metres_per_px = 0;
  double u_min_m = 0, v_max_m = 0;
  cv::Point2d PixelOf(double u_m, double v_m) const {
    return {map_x0 + (u_m - u_min_m) / metres_per_px, map_y0 + (v_max_m - v_m) / metres_per_px};
  }
};

// Layout for the mesh's vertices used by faces and the track (empty layout, metres_per_px 0, when
// there are no faces). Throws InputError for options that fail Check().
PreviewLayout ComputePreviewLayout(const std::vector<Eigen::Vector3d>& vertices,
                                   const std::vector<std::array<int, 3>>& faces,
                                   const SeafloorPlane& plane,
                                   const std::vector<Eigen::Vector3d>& track_in_world,
                                   const PreviewOptions& options);

// The colours of heights from low to high: a 256 x 1 BGR lookup table of options.colormap.
cv::Mat PreviewHeightColours(const PreviewOptions& options);

// Renders the preview (BGR, 8 bit, sides <= max_side_px). vertices are in the world frame
// (metres), faces index them, track_in_world are the camera centres in order. Without faces the
// image says "empty mesh" instead. Throws InputError for a face index out of range or options
// that fail Check().
cv::Mat RenderPreview(const std::vector<Eigen::Vector3d>& vertices,
                      const std::vector<std::array<int, 3>>& faces, const SeafloorPlane& plane,
                      const std::vector<Eigen::Vector3d>& track_in_world,
                      const PreviewOptions& options);

}  // namespace reefmesh
