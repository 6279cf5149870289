#pragma once
// A similarity transform X_to = scale * rotation * X_from + translation (rigid when scale = 1).

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace reefmesh {

struct Similarity3 {
  double scale = 1.0;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& p) const {
    return scale * (rotation * p) + translation;
  }
  Similarity3 operator*(const Similarity3& b) const {
    return {scale * b.scale, rotation * b.rotation,
            scale * (rotation * b.translation) + translation};
  }
  Eigen::Matrix4d matrix() const {
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = scale * rotation;
    m.topRightCorner<3, 1>() = translation;
    return m;
  }
  static Similarity3 FromRigid(const Eigen::Matrix4d& m) {
    return {1.0, m.topLeftCorner<3, 3>(), m.topRightCorner<3, 1>()};
  }
};

}  // namespace reefmesh
