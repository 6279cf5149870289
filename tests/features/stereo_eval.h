#pragma once
// Test support (not a test): the Middlebury pairs and FLSea pair in tests/data, and scoring of
// matches against Middlebury's ground-truth left disparity.

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "enhance/enhance.h"
#include "features/detect.h"

namespace reefmesh::testing {

struct StereoPair {
  std::string name;
  std::string left, right;  // image paths
  std::string disparity;    // ground-truth left disparity, "" if none
  double disparity_scale;   // stored value / scale = disparity in pixels; 0 = unknown
};

inline std::string DataDir() { return std::string(REEFMESH_TEST_DATA_DIR) + "/"; }

inline std::vector<StereoPair> MiddleburyPairs() {
  const std::string m = DataDir() + "middlebury/";
  return {
      {"tsukuba", m + "tsukuba/imL.png", m + "tsukuba/imR.png", m + "tsukuba/truedisp.pgm", 16},
      {"venus", m + "venus/im2.ppm", m + "venus/im6.ppm", m + "venus/disp2.pgm", 8},
      {"teddy", m + "teddy/imL.png", m + "teddy/imR.png", m + "teddy/disp2.png", 4},
      {"cones", m + "cones/imL.png", m + "cones/imR.png", m + "cones/disp2.png", 4},
  };
}

inline StereoPair FlseaPair() {
  const std::string f = DataDir() + "flsea/";
  return {"flsea", f + "flsea_01_000006_left.png", f + "flsea_01_000006_right.png", "", 0};
}

// Loads an image as grey and optionally enhances it with the default EnhanceOptions (CLAHE).
inline cv::Mat LoadGrey(const std::string& path, bool clahe) {
  const cv::Mat grey = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (grey.empty() || !clahe) return grey;
  return Enhance(grey, EnhanceOptions{});
}

// Ground-truth disparity in pixels (0 = unknown) as CV_64F.
inline cv::Mat LoadDisparity(const StereoPair& pair) {
  const cv::Mat raw = cv::imread(pair.disparity, cv::IMREAD_GRAYSCALE);
  cv::Mat d;
  if (!raw.empty()) raw.convertTo(d, CV_64F, 1.0 / pair.disparity_scale);
  return d;
}

// Ground-truth disparity at a sub-pixel position: bilinear where the four neighbours are known
// and agree within a pixel (no depth edge), else the nearest pixel; 0 when unknown. Whole-pixel
// ground truth (Tsukuba) is read at the nearest pixel only.
inline double GroundTruthDisparity(const cv::Mat& gt, const cv::Point2d& p, bool whole_pixels) {
  const int xn = static_cast<int>(std::lround(p.x)), yn = static_cast<int>(std::lround(p.y));
  if (gt.empty() || xn < 0 || yn < 0 || xn >= gt.cols || yn >= gt.rows) return 0;
  const double nearest = gt.at<double>(yn, xn);
  if (whole_pixels || nearest <= 0) return nearest;
  const int x0 = static_cast<int>(std::floor(p.x)), y0 = static_cast<int>(std::floor(p.y));
  if (x0 < 0 || y0 < 0 || x0 + 1 >= gt.cols || y0 + 1 >= gt.rows) return nearest;
  const double a = gt.at<double>(y0, x0), b = gt.at<double>(y0, x0 + 1);
  const double c = gt.at<double>(y0 + 1, x0), d = gt.at<double>(y0 + 1, x0 + 1);
  if (std::min({a, b, c, d}) <= 0 || std::max({a, b, c, d}) - std::min({a, b, c, d}) > 1.0) {
    return nearest;
  }
  const double fx = p.x - x0, fy = p.y - y0;
  return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy;
}

struct Score {
  int matches = 0;
  int known = 0;    // matches whose left keypoint has a ground-truth disparity
  int correct = 0;  // known and |x_l - x_r - gt| <= 1 px and |y_l - y_r| <= 1 px
  double share() const { return known > 0 ? static_cast<double>(correct) / known : 0.0; }
};

inline Score ScoreMatches(const std::vector<cv::DMatch>& matches, const Features& left,
                          const Features& right, const cv::Mat& disparity) {
  Score s;
  for (const cv::DMatch& m : matches) {
    ++s.matches;
    const cv::Point2f pl = left.keypoints[m.queryIdx].pt, pr = right.keypoints[m.trainIdx].pt;
    const int x = static_cast<int>(std::lround(pl.x)), y = static_cast<int>(std::lround(pl.y));
    if (disparity.empty() || x < 0 || y < 0 || x >= disparity.cols || y >= disparity.rows) continue;
    const double gt = disparity.at<double>(y, x);
    if (gt <= 0) continue;
    ++s.known;
    if (std::abs(pl.x - pr.x - gt) <= 1.0 && std::abs(pl.y - pr.y) <= 1.0) ++s.correct;
  }
  return s;
}

}  // namespace reefmesh::testing
