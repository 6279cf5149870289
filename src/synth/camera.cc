#include "synth/camera.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synth/noise.h"

namespace reefmesh::synth {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

enum Stream : uint64_t { kWander = 31, kShake = 32, kBlur = 33 };

Eigen::Matrix3d Rx(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
}
Eigen::Matrix3d Ry(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix();
}
Eigen::Matrix3d Rz(double a) {
  return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix();
}

CameraModel MakeCamera(int width, int height, double f, const std::vector<double>& offset,
                       const std::vector<double>& dist) {
  CameraModel c;
  c.width = width;
  c.height = height;
  c.fx = c.fy = f;
  c.cx = (width - 1) / 2.0 + offset[0];
  c.cy = (height - 1) / 2.0 + offset[1];
  std::copy_n(dist.begin(), 5, c.dist.begin());
  return c;
}

}  // namespace

Eigen::Vector2d CameraModel::DistortNormalized(const Eigen::Vector2d& xy) const {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]));
  const double xd = x * radial + 2 * dist[2] * x * y + dist[3] * (r2 + 2 * x * x);
  const double yd = y * radial + dist[2] * (r2 + 2 * y * y) + 2 * dist[3] * x * y;
  return {fx * xd + cx, fy * yd + cy};
}

Eigen::Vector2d CameraModel::Project(const Eigen::Vector3d& p) const {
  return DistortNormalized(Eigen::Vector2d(p.x() / p.z(), p.y() / p.z()));
}

Eigen::Vector2d CameraModel::UndistortPixel(const Eigen::Vector2d& pixel) const {
  Eigen::Vector2d xy((pixel.x() - cx) / fx, (pixel.y() - cy) / fy);
  constexpr double kStep = 1e-7;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector2d residual = DistortNormalized(xy) - pixel;
    if (residual.norm() < 1e-10) break;
    Eigen::Matrix2d J;
    for (int k = 0; k < 2; ++k) {
      Eigen::Vector2d e = Eigen::Vector2d::Zero();
      e[k] = kStep;
      J.col(k) = (DistortNormalized(xy + e) - DistortNormalized(xy - e)) / (2 * kStep);
    }
    xy -= J.lu().solve(residual);
  }
  return xy;
}

StereoRigModel MakeStereoRig(const SynthCameraOptions& o) {
  StereoRigModel rig;
  const double f = (o.width / 2.0) / std::tan(o.hfov_deg * kDegToRad / 2.0);
  rig.left = MakeCamera(o.width, o.height, f, o.principal_offset_px, o.distortion_left);
  rig.right = MakeCamera(o.width, o.height, f * o.right_focal_scale, o.right_principal_offset_px,
                         o.distortion_right);
  const Eigen::Matrix3d R = Rz(o.rig_rotation_deg[2] * kDegToRad) *
                            Ry(o.rig_rotation_deg[1] * kDegToRad) *
                            Rx(o.rig_rotation_deg[0] * kDegToRad);
  const Eigen::Vector3d right_centre_in_left(o.baseline_m, o.rig_offset_m[0], o.rig_offset_m[1]);
  rig.right_from_left.linear() = R;
  rig.right_from_left.translation() = -R * right_centre_in_left;
  return rig;
}

StereoCalibration ToCalibration(const StereoRigModel& rig) {
  StereoCalibration c;
  c.image_width = rig.left.width;
  c.image_height = rig.left.height;
  auto k = [](const CameraModel& m) { return cv::Matx33d(m.fx, 0, m.cx, 0, m.fy, m.cy, 0, 0, 1); };
  c.K1 = k(rig.left);
  c.K2 = k(rig.right);
  c.D1.assign(rig.left.dist.begin(), rig.left.dist.end());
  c.D2.assign(rig.right.dist.begin(), rig.right.dist.end());
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) c.R(i, j) = rig.right_from_left.linear()(i, j);
    c.T[i] = rig.right_from_left.translation()[i];
  }
  return c;
}

std::vector<double> PixelRays(const CameraModel& camera) {
  std::vector<double> rays(2 * static_cast<size_t>(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const Eigen::Vector2d xy = camera.UndistortPixel(Eigen::Vector2d(u, v));
      const size_t i = 2 * (static_cast<size_t>(v) * camera.width + u);
      rays[i] = xy.x();
      rays[i + 1] = xy.y();
    }
  }
  return rays;
}

Trajectory::Trajectory(const SynthOptions& options, uint64_t seed)
    : options_(options.trajectory), fps_(options.fps) {
  const SynthTrajectoryOptions& o = options_;
  Rng rng(Hash(seed, kWander));
  const double f0 = 1.0 / o.wander_period_s;
  // Three components from f0 to 3 f0 whose amplitudes add up to `amplitude`.
  auto waves = [&](double amplitude) {
    std::vector<Wave> w;
    const double weights[3] = {0.55, 0.3, 0.15};
    for (int i = 0; i < 3; ++i) {
      w.push_back({amplitude * weights[i], f0 * rng.Uniform(1.0 + i, 1.5 + i * 0.75),
                   rng.Uniform(0, 2 * std::numbers::pi)});
    }
    return w;
  };
  altitude_ = waves(o.altitude_wander_m);
  lateral_ = waves(o.lateral_wander_m);
  speed_ = waves(o.speed_wander_fraction);
  yaw_ = waves(o.yaw_wander_deg * kDegToRad);
  pitch_ = waves(o.pitch_wander_deg * kDegToRad);
  roll_ = waves(o.roll_wander_deg * kDegToRad);
  Rng shake_rng(Hash(seed, kShake));
  for (int k = 0; k < 6; ++k) {
    const double amplitude = k < 3 ? o.shake_rotation_deg * kDegToRad : o.shake_translation_m;
    for (int i = 0; i < 3; ++i) {
      shake_[k].push_back({amplitude / 3.0, o.shake_frequency_hz * shake_rng.Uniform(0.5, 1.8),
                           shake_rng.Uniform(0, 2 * std::numbers::pi)});
    }
  }
  forward_tilt_rad_ = o.forward_tilt_deg * kDegToRad;
  jerk_rad_per_s_ = options.blur.jerk_deg_per_s * kDegToRad;

  // Stretches: one in each of `stretches` equal slots of the video, at a random place.
  const int frames = options.left_frame_count();
  const int n = options.blur.stretches, len = options.blur.stretch_frames;
  Rng blur_rng(Hash(seed, kBlur));
  for (int i = 0; i < n; ++i) {
    const int slot_begin = frames * i / n, slot_end = frames * (i + 1) / n;
    const int room = slot_end - slot_begin - len;
    BlurStretch b;
    b.first_frame = slot_begin + static_cast<int>(blur_rng.Uniform() * std::max(room, 0));
    b.count = std::min(len, frames - b.first_frame);
    b.jerk_axis_angle = blur_rng.Uniform(0, 2 * std::numbers::pi);
    blur_.push_back(b);
  }
}

double Trajectory::Sum(const std::vector<Wave>& waves, double t) {
  double s = 0;
  for (const Wave& w : waves)
    s += w.amplitude * std::sin(2 * std::numbers::pi * w.frequency_hz * t + w.phase);
  return s;
}

bool Trajectory::IsBlurred(int left_frame) const {
  for (const BlurStretch& b : blur_) {
    if (left_frame >= b.first_frame && left_frame < b.first_frame + b.count) return true;
  }
  return false;
}

// A sin^2 bump of rotation across each stretch (half a frame of margin either side), whose peak
// angular rate is jerk_deg_per_s; zero outside, so the pose is continuous.
double Trajectory::JerkAngle(double t, double* axis_angle) const {
  for (const BlurStretch& b : blur_) {
    const double t0 = (b.first_frame - 0.5) / fps_, t1 = (b.first_frame + b.count - 0.5) / fps_;
    if (t > t0 && t < t1) {
      const double duration = t1 - t0;
      const double amplitude = jerk_rad_per_s_ * duration / std::numbers::pi;
      const double s = std::sin(std::numbers::pi * (t - t0) / duration);
      *axis_angle = b.jerk_axis_angle;
      return amplitude * s * s;
    }
  }
  return 0.0;
}

Eigen::Isometry3d Trajectory::WorldFromLeft(double t) const {
  const SynthTrajectoryOptions& o = options_;
  // Integral of speed * (1 + sum a sin(w t + p)) dt, zero at t = 0.
  double x = o.speed_mps * t;
  for (const Wave& w : speed_) {
    const double omega = 2 * std::numbers::pi * w.frequency_hz;
    x += o.speed_mps * w.amplitude / omega * (std::cos(w.phase) - std::cos(omega * t + w.phase));
  }
  Eigen::Vector3d position(x, Sum(lateral_, t), o.altitude_m + Sum(altitude_, t));
  for (int k = 0; k < 3; ++k) position[k] += Sum(shake_[3 + k], t);

  // Nominal nadir view: camera z down, image up (-y) along +x, camera x towards -y.
  Eigen::Matrix3d nadir;
  nadir.col(0) = Eigen::Vector3d(0, -1, 0);
  nadir.col(1) = Eigen::Vector3d(-1, 0, 0);
  nadir.col(2) = Eigen::Vector3d(0, 0, -1);
  Eigen::Matrix3d R =
      Rz(Sum(yaw_, t)) * nadir * Rx(forward_tilt_rad_ + Sum(pitch_, t)) * Ry(Sum(roll_, t));
  R = R * Rx(Sum(shake_[0], t)) * Ry(Sum(shake_[1], t)) * Rz(Sum(shake_[2], t));
  double axis_angle = 0;
  const double jerk = JerkAngle(t, &axis_angle);
  if (jerk != 0) {
    const Eigen::Vector3d axis(std::cos(axis_angle), std::sin(axis_angle), 0.0);
    R = R * Eigen::AngleAxisd(jerk, axis).toRotationMatrix();
  }
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  pose.linear() = R;
  pose.translation() = position;
  return pose;
}

}  // namespace reefmesh::synth
