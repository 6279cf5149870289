#pragma once
// Points binned on a square grid over an image, so that a query within one cell size looks at
// its 3x3 cells only (propagation's seeds, plane smoothing's neighbours).

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <vector>

namespace reefmesh {

// Points are in frame coordinates, `origin` apart from the image's; points off the image are
// binned into its border cells, NaN ones are not binned.
class PointGrid {
 public:
  PointGrid(cv::Size image, cv::Point2d origin, double cell) : origin_(origin), cell_(cell) {
    cols_ = static_cast<int>(std::ceil(image.width / cell)) + 1;
    rows_ = static_cast<int>(std::ceil(image.height / cell)) + 1;
    cells_.resize(static_cast<size_t>(cols_) * rows_);
  }
  void Add(const cv::Point2d& p, int index) {
    if (!(p.x + origin_.x >= 0 && p.y + origin_.y >= 0)) return;  // NaN or off the image
    cells_[Row(p.y) * cols_ + Col(p.x)].push_back(index);
  }
  // Calls f(index) for every point in the 3x3 cells around p (a superset of those within one
  // cell size of p).
  template <typename F>
  void ForNear(const cv::Point2d& p, F f) const {
    const int cx = Col(p.x), cy = Row(p.y);
    for (int gy = std::max(0, cy - 1); gy <= std::min(rows_ - 1, cy + 1); ++gy) {
      for (int gx = std::max(0, cx - 1); gx <= std::min(cols_ - 1, cx + 1); ++gx) {
        for (int i : cells_[gy * cols_ + gx]) f(i);
      }
    }
  }

 private:
  int Col(double x) const {
    return std::clamp(static_cast<int>((x + origin_.x) / cell_), 0, cols_ - 1);
  }
  int Row(double y) const {
    return std::clamp(static_cast<int>((y + origin_.y) / cell_), 0, rows_ - 1);
  }
  cv::Point2d origin_;
  double cell_;
  int cols_ = 0, rows_ = 0;
  std::vector<std::vector<int>> cells_;
};

}  // namespace reefmesh
