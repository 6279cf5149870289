#pragma once
// What the map needs of one reconstructed stereo pair: its valid triangulated points with their
// image positions and left descriptors (for registration and tracks), and optional dense points.
// Made in the parallel stage of the flow graph, consumed in order by the serial map stage, and
// checkpointed per pair so that a resumed run rebuilds the same map.
#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace reefmesh {

struct PairObservation {
  int64_t pair_index = 0;
  int64_t left_frame = 0;
  double left_time_s = 0;
  // One entry per valid triangulated point.
  std::vector<cv::Point2d> left_px;      // original (distorted) left pixels
  std::vector<cv::Point2d> right_px;     // original (distorted) right pixels
  std::vector<cv::Vec3d> point_in_left;  // metres, left camera frame of this pair
  std::vector<cv::Vec3b> colors;         // BGR
  std::vector<int> point_keypoint;       // the left keypoint of each point
  // Every left keypoint (original pixels) and its descriptor: registration matches all of them
  // to the map, not only the triangulated ones.
  std::vector<cv::Point2f> keypoints_px;
  std::vector<float> keypoint_response;    // detector response (strongest are kept as landmarks)
  std::vector<cv::Vec3b> keypoint_colors;  // BGR of the original left image at each keypoint
  cv::Mat keypoint_descriptors;
  // Each keypoint's point in the left camera frame: the stereo point for triangulated ones, the
  // dense depth for the others, NaN when neither exists. Empty: none known beyond the points.
  std::vector<cv::Vec3f> keypoint_in_left;
  // Dense (semi-global matching) points in the left camera frame; may be empty.
  std::vector<cv::Vec3f> dense_in_left;
  std::vector<cv::Vec3b> dense_colors;
  // The left image at the motion-stereo matching size (MotionStereoSize): enhanced grey to match
  // against the next pair's, and the original colours; empty when motion stereo is off.
  cv::Mat motion_gray;
  cv::Mat motion_color;

  size_t size() const { return point_in_left.size(); }
};

}  // namespace reefmesh
