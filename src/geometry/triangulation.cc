#include "geometry/triangulation.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <opencv2/calib3d.hpp>
#include <string>

#include "util/check.h"

namespace reefmesh {
namespace {

Eigen::Vector3d ToEigen(const cv::Vec3d& v) { return {v[0], v[1], v[2]}; }
cv::Vec3d ToCv(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }

// Reprojection residuals of both views in original (distorted) pixels and their Jacobian with
// respect to the point in the left frame. projectPoints' Jacobian with respect to its translation
// is the Jacobian with respect to the point (left: p(X + t); right: p(R X + T), times R).
double Residuals(const StereoRig& rig, const cv::Point2d& left_px, const cv::Point2d& right_px,
                 const Eigen::Vector3d& X, Eigen::Vector4d* r, Eigen::Matrix<double, 4, 3>* J) {
  const StereoCalibration& c = rig.calibration();
  const cv::Vec3d Xc = ToCv(X);
  const cv::Vec3d Yc = rig.RightFromLeft(Xc);
  std::vector<cv::Point2d> pl, pr;
  cv::Mat jl, jr;
  const std::vector<cv::Vec3d> origin = {cv::Vec3d(0, 0, 0)};
  cv::projectPoints(origin, cv::Vec3d(0, 0, 0), Xc, c.K1, DistortionCoefficients(c.D1), pl, jl);
  cv::projectPoints(origin, cv::Vec3d(0, 0, 0), Yc, c.K2, DistortionCoefficients(c.D2), pr, jr);
  (*r) << pl[0].x - left_px.x, pl[0].y - left_px.y, pr[0].x - right_px.x, pr[0].y - right_px.y;
  if (J) {
    Eigen::Matrix<double, 2, 3> dl, dr;
    for (int i = 0; i < 2; ++i) {
      for (int j = 0; j < 3; ++j) {
        dl(i, j) = jl.at<double>(i, 3 + j);
        dr(i, j) = jr.at<double>(i, 3 + j);
      }
    }
    Eigen::Matrix3d R;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) R(i, j) = c.R(i, j);
    }
    J->topRows<2>() = dl;
    J->bottomRows<2>() = dr * R;
  }
  return r->squaredNorm();
}

// Gauss-Newton on both reprojection errors; a step that does not lower the cost ends it.
Eigen::Vector3d RefinePoint(const StereoRig& rig, const cv::Point2d& left_px,
                            const cv::Point2d& right_px, Eigen::Vector3d X,
                            const TriangulationOptions& options) {
  Eigen::Vector4d r;
  Eigen::Matrix<double, 4, 3> J;
  double cost = Residuals(rig, left_px, right_px, X, &r, &J);
  for (int it = 0; it < options.max_iterations; ++it) {
    const Eigen::Matrix3d H = J.transpose() * J;
    const Eigen::Vector3d step = H.ldlt().solve(-J.transpose() * r);
    if (!step.allFinite()) break;
    const Eigen::Vector3d candidate = X + step;
    if (!(candidate.z() > 0) || !(rig.RightFromLeft(ToCv(candidate))[2] > 0)) break;
    Eigen::Vector4d r_new;
    Eigen::Matrix<double, 4, 3> J_new;
    const double cost_new = Residuals(rig, left_px, right_px, candidate, &r_new, &J_new);
    if (!(cost_new <= cost)) break;
    X = candidate;
    cost = cost_new;
    r = r_new;
    J = J_new;
    if (step.norm() <= options.relative_step_tolerance * std::abs(X.z())) break;
  }
  return X;
}

double AngleDeg(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  // atan2 of |a x b| and a.b stays accurate for tiny angles, unlike acos.
  return std::atan2(a.cross(b).norm(), a.dot(b)) * 180.0 / M_PI;
}

}  // namespace

Status TriangulationOptions::Check() const {
  return FirstError({
      CheckAtLeast("max_iterations", max_iterations, 1),
      CheckPositive("relative_step_tolerance", relative_step_tolerance),
      CheckPositive("max_depth_m", max_depth_m),
      CheckRange("min_parallax_deg", min_parallax_deg, 0.0, 180.0),
      CheckPositive("max_reprojection_error_px", max_reprojection_error_px),
  });
}

cv::Vec3d TriangulateLinear(const cv::Point2d& l, const cv::Point2d& r, const cv::Matx33d& R,
                            const cv::Vec3d& T) {
  // Rows u * P3 - P1 and v * P3 - P2 of P_left = [I | 0] and P_right = [R | T].
  Eigen::Matrix4d A;
  A << -1, 0, l.x, 0,  //
      0, -1, l.y, 0,   //
      r.x * R(2, 0) - R(0, 0), r.x * R(2, 1) - R(0, 1), r.x * R(2, 2) - R(0, 2),
      r.x * T[2] - T[0],  //
      r.y * R(2, 0) - R(1, 0), r.y * R(2, 1) - R(1, 1), r.y * R(2, 2) - R(1, 2), r.y * T[2] - T[1];
  const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  return {h[0] / h[3], h[1] / h[3], h[2] / h[3]};
}

TriangulationResult Triangulate(const StereoRig& rig, const std::vector<cv::Point2d>& left_px,
                                const std::vector<cv::Point2d>& right_px,
                                const TriangulationOptions& options) {
  options.Check().WithPrefix("triangulation.").ThrowIfInvalid();
  if (left_px.size() != right_px.size()) {
    throw InputError("Triangulate: " + std::to_string(left_px.size()) + " left and " +
                     std::to_string(right_px.size()) + " right points; need one per match");
  }
  const StereoCalibration& c = rig.calibration();
  const std::vector<cv::Point2d> left_n = rig.NormalizeLeft(left_px);
  const std::vector<cv::Point2d> right_n = rig.NormalizeRight(right_px);
  Eigen::Matrix3d R;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R(i, j) = c.R(i, j);
  }
  const Eigen::Vector3d T = ToEigen(c.T);
  const Eigen::Vector3d right_center_in_left = -R.transpose() * T;

  TriangulationResult result;
  result.points.resize(left_px.size());
  std::vector<cv::Vec3d> xs(left_px.size());
  for (size_t i = 0; i < left_px.size(); ++i) {
    Eigen::Vector3d X = ToEigen(TriangulateLinear(left_n[i], right_n[i], c.R, c.T));
    const bool in_front = X.allFinite() && X.z() > 0 && (R * X + T).z() > 0;
    if (options.refine && in_front) {
      X = RefinePoint(rig, left_px[i], right_px[i], X, options);
    }
    xs[i] = ToCv(X);
    result.points[i].point_in_left = xs[i];
  }
  const std::vector<cv::Point2d> left_proj = rig.ProjectLeft(xs);
  const std::vector<cv::Point2d> right_proj = rig.ProjectRight(xs);
  for (size_t i = 0; i < left_px.size(); ++i) {
    TriangulatedPoint& p = result.points[i];
    const Eigen::Vector3d X = ToEigen(p.point_in_left);
    p.parallax_deg = X.allFinite() ? AngleDeg(X, X - right_center_in_left) : 0.0;
    p.reprojection_error_px =
        std::max(cv::norm(left_proj[i] - left_px[i]), cv::norm(right_proj[i] - right_px[i]));
    if (!X.allFinite()) {
      // Parallel rays: the point is at infinity.
      p.status = PointStatus::kTooFar;
    } else if (!(X.z() > 0) || !((R * X + T).z() > 0)) {
      p.status = PointStatus::kBehindCamera;
    } else if (X.z() > options.max_depth_m) {
      p.status = PointStatus::kTooFar;
    } else if (p.parallax_deg < options.min_parallax_deg) {
      p.status = PointStatus::kLowParallax;
    } else if (!(p.reprojection_error_px <= options.max_reprojection_error_px)) {
      p.status = PointStatus::kHighReprojError;
    } else {
      p.status = PointStatus::kValid;
    }
    ++result.counts[static_cast<int>(p.status)];
  }
  return result;
}

TriangulationResult Triangulate(const StereoRig& rig, const std::vector<cv::Point2f>& left_px,
                                const std::vector<cv::Point2f>& right_px,
                                const TriangulationOptions& options) {
  return Triangulate(rig, ToPoint2d(left_px), ToPoint2d(right_px), options);
}

}  // namespace reefmesh
