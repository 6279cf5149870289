#pragma once
// The pose of OpenCV's PnP solvers (rotation vector and translation, camera from world) as an
// Eigen isometry, for the map's registration and the segments' alignment.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

namespace reefmesh {

// cam_from_world of `rvec` / `tvec` (3x1 CV_64F, as cv::solvePnP* return them).
inline Eigen::Isometry3d CamFromWorldOfPnp(const cv::Mat& rvec, const cv::Mat& tvec) {
  cv::Mat rotation;
  cv::Rodrigues(rvec, rotation);
  Eigen::Matrix3d r;
  Eigen::Vector3d t;
  cv::cv2eigen(rotation, r);
  cv::cv2eigen(tvec, t);
  Eigen::Isometry3d cam_from_world = Eigen::Isometry3d::Identity();
  cam_from_world.linear() = r;
  cam_from_world.translation() = t;
  return cam_from_world;
}

}  // namespace reefmesh
