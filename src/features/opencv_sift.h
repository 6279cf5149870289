#pragma once
// OpenCV 4.6's SIFT with its scale space held by the caller: see opencv_sift.cc for why it is
// vendored and what changed. With upsample true it gives cv::SIFT's keypoints and descriptors.

#include <cstddef>
#include <opencv2/core/mat.hpp>
#include <opencv2/core/types.hpp>
#include <vector>

namespace reefmesh {

// The Gaussian and difference-of-Gaussian pyramids of one image. Building the next image of the
// same size into the same object reuses the memory; one object serves one thread at a time.
class SiftScaleSpace {
 public:
  // Builds the scale space of a single-channel CV_8U image: octave_layers levels per octave (>= 1),
  // base blur sigma (> 0), the first octave on a 2x upsampled image when upsample is true (Lowe,
  // cv::SIFT) or at the input resolution (four times fewer pixels to filter and scan).
  void Build(const cv::Mat& gray, int octave_layers, double sigma, bool upsample);

  // Keypoints at the extrema of the last Build's scale space, in the input image's pixels, and
  // their 128-float descriptors (rows). max_features > 0 keeps the strongest; contrast and edge
  // thresholds as cv::SIFT's. An image too small for one octave gives none.
  void DetectAndCompute(int max_features, double contrast_threshold, double edge_threshold,
                        std::vector<cv::KeyPoint>* keypoints, cv::Mat* descriptors) const;

  // Size of the image of the last Build.
  cv::Size input_size() const { return input_size_; }
  // Bytes held by the pyramids and their scratch images.
  size_t bytes() const;

 private:
  int octave_layers_ = 3;
  double sigma_ = 1.6;
  int first_octave_ = -1;
  cv::Size input_size_;
  cv::Mat gray_float_;
  cv::Mat upsampled_;
  std::vector<cv::Mat> gauss_;
  std::vector<cv::Mat> dog_;
};

}  // namespace reefmesh
