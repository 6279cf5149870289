#include "synth/render.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "synth/noise.h"

namespace reefmesh::synth {
namespace {

enum Stream : uint64_t { kSnow = 41, kSnowDrift = 42 };

constexpr double kDegToRad = std::numbers::pi / 180.0;
// Snow cells are cubes of this size, metres; each holds a Poisson number of particles.
constexpr double kSnowCellM = 0.5;
// Particles nearer than this to the lens are not drawn (they would fill the frame).
constexpr double kSnowMinRangeM = 0.15;

Eigen::Array3d ToArray(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

// exp(-rate * distance) per channel, in single precision: the exponentials were a tenth of the
// render time in double, and the 8-bit output does not need more.
Eigen::Array3d Attenuate(const Eigen::Array3d& rate_per_m, double distance_m) {
  const float d = static_cast<float>(distance_m);
  return Eigen::Array3d(std::exp(static_cast<float>(-rate_per_m[0]) * d),
                        std::exp(static_cast<float>(-rate_per_m[1]) * d),
                        std::exp(static_cast<float>(-rate_per_m[2]) * d));
}

// x^p by multiplication when p is a small whole number (the presets' cone and vignetting
// exponents are 3): std::pow was a tenth of the render time.
double Power(double x, double p) {
  constexpr int kMaxMultiplied = 8;
  const int n = static_cast<int>(p);
  if (n != p || n < 0 || n > kMaxMultiplied) return std::pow(x, p);
  double r = 1.0;
  for (int i = 0; i < n; ++i) r *= x;
  return r;
}

struct Lamp {
  Eigen::Vector3d position, direction;
};

std::array<Lamp, 2> Lamps(const SynthWaterOptions& w, const Eigen::Isometry3d& world_from_left,
                          double baseline_centre_x_m) {
  std::array<Lamp, 2> lamps;
  const double toe = w.lamp_toe_in_deg * kDegToRad;
  for (int i = 0; i < 2; ++i) {
    const double side = i == 0 ? -1.0 : 1.0;
    const Eigen::Vector3d pos(baseline_centre_x_m + side * w.lamp_offset_m, 0, 0);
    const Eigen::Vector3d dir(-side * std::sin(toe), 0, std::cos(toe));
    lamps[i] = {world_from_left * pos, world_from_left.linear() * dir};
  }
  return lamps;
}

// Irradiance from both lamps at `point` (per channel, attenuated on the way), towards `normal`
// (or unoriented when normal is zero).
Eigen::Array3d LampIrradiance(const SynthWaterOptions& w, const std::array<Lamp, 2>& lamps,
                              const Eigen::Array3d& attenuation, const Eigen::Vector3d& point,
                              const Eigen::Vector3d& normal) {
  Eigen::Array3d e = Eigen::Array3d::Zero();
  for (const Lamp& lamp : lamps) {
    const Eigen::Vector3d l = lamp.position - point;
    const double dist = l.norm();
    const double cone = -l.dot(lamp.direction) / dist;
    if (cone <= 0) continue;
    const double facing = normal.isZero() ? 1.0 : std::max(0.0, normal.dot(l) / dist);
    e += w.lamp_intensity * Power(cone, w.lamp_cone_exponent) * facing / (dist * dist) *
         Attenuate(attenuation, dist);
  }
  return e;
}

}  // namespace

void RenderRadianceRows(const Scene& scene, const CameraModel& camera,
                        const std::vector<double>& rays, std::span<const ViewPose> poses,
                        int row_begin, int row_end, cv::Mat& radiance) {
  const SynthWaterOptions& w = scene.water;
  const Eigen::Array3d attenuation = ToArray(w.attenuation_per_m);
  const Eigen::Array3d backscatter = ToArray(w.backscatter);
  const Eigen::Array3d backscatter_rate = ToArray(w.backscatter_per_m);
  const Eigen::Array3d ambient = ToArray(w.ambient);
  std::vector<std::array<Lamp, 2>> lamps;
  for (const ViewPose& p : poses) lamps.push_back(Lamps(w, p.world_from_left, 0.0));
  const double inv_poses = 1.0 / static_cast<double>(poses.size());
  // Column strips of kStripPixels: an image row runs across texture and grid rows (image x is
  // cross-track), so the rows of a strip reuse the cache lines the strip's first row loaded.
  constexpr int kStripPixels = 32;
  for (int u_begin = 0; u_begin < camera.width; u_begin += kStripPixels) {
    const int u_end = std::min(u_begin + kStripPixels, camera.width);
    for (int v = row_begin; v < row_end; ++v) {
      cv::Vec3f* out = radiance.ptr<cv::Vec3f>(v);
      for (int u = u_begin; u < u_end; ++u) {
        const size_t i = 2 * (static_cast<size_t>(v) * camera.width + u);
        const Eigen::Vector3d ray_in_camera(rays[i], rays[i + 1], 1.0);
        const double cos_axis = 1.0 / ray_in_camera.norm();
        Eigen::Array3d sum = Eigen::Array3d::Zero();
        for (size_t k = 0; k < poses.size(); ++k) {
          const Eigen::Isometry3d& pose = poses[k].world_from_camera;
          const Eigen::Vector3d dir = pose.linear() * ray_in_camera * cos_axis;
          const std::optional<RayHit> hit = IntersectRay(*scene.heights, pose.translation(), dir);
          if (!hit) {
            sum += backscatter;  // open water
            continue;
          }
          const Eigen::Vector3d& p = hit->point_m;
          const Eigen::Vector3d n = scene.heights->Normal(p.x(), p.y());
          const Eigen::Vector3f a = scene.albedo->Sample(p.x(), p.y());
          const Eigen::Array3d irradiance = LampIrradiance(w, lamps[k], attenuation, p, n) +
                                            ambient * (0.55 + 0.45 * std::max(0.0, n.z()));
          const double range = hit->t;
          sum += a.cast<double>().array() * irradiance * Attenuate(attenuation, range) +
                 backscatter * (1.0 - Attenuate(backscatter_rate, range));
        }
        const Eigen::Array3d r = sum * inv_poses * Power(cos_axis, w.vignetting_power);
        out[u] =
            cv::Vec3f(static_cast<float>(r[0]), static_cast<float>(r[1]), static_cast<float>(r[2]));
      }
    }
  }
}

std::vector<SnowSplat> MarineSnow(const Scene& scene, const CameraModel& camera,
                                  const ViewPose& pose, double time_s) {
  std::vector<SnowSplat> out;
  const SynthWaterOptions& w = scene.water;
  if (w.snow_per_m3 <= 0) return out;
  const HeightGrid& grid = *scene.heights;
  const Eigen::Vector3d centre = pose.world_from_camera.translation();
  // Footprint of the view on the lowest seafloor level, from the image corners.
  Eigen::AlignedBox3d box;
  box.extend(centre);
  for (double u : {0.0, camera.width - 1.0}) {
    for (double v : {0.0, camera.height - 1.0}) {
      const Eigen::Vector2d xy = camera.UndistortPixel(Eigen::Vector2d(u, v));
      const Eigen::Vector3d dir =
          pose.world_from_camera.linear() * Eigen::Vector3d(xy.x(), xy.y(), 1.0);
      if (dir.z() >= 0) continue;
      box.extend(centre + dir * ((grid.min_z_m - centre.z()) / dir.z()));
    }
  }
  // Drift: the water moves at snow_drift_mps in a direction fixed by the seed.
  const double drift_angle = 2 * std::numbers::pi * HashUnit(scene.seed, kSnowDrift);
  const Eigen::Vector3d drift = w.snow_drift_mps * time_s *
                                Eigen::Vector3d(std::cos(drift_angle), std::sin(drift_angle), -0.2);
  const Eigen::Vector3d lo = box.min() - drift, hi = box.max() - drift;
  const Eigen::Array3d attenuation = ToArray(w.attenuation_per_m);
  const std::array<Lamp, 2> lamps = Lamps(w, pose.world_from_left, 0.0);
  const Eigen::Isometry3d camera_from_world = pose.world_from_camera.inverse();
  const double cell_volume = kSnowCellM * kSnowCellM * kSnowCellM;
  for (int64_t k = static_cast<int64_t>(std::floor(lo.z() / kSnowCellM));
       k <= static_cast<int64_t>(std::floor(hi.z() / kSnowCellM)); ++k) {
    for (int64_t j = static_cast<int64_t>(std::floor(lo.y() / kSnowCellM));
         j <= static_cast<int64_t>(std::floor(hi.y() / kSnowCellM)); ++j) {
      for (int64_t i = static_cast<int64_t>(std::floor(lo.x() / kSnowCellM));
           i <= static_cast<int64_t>(std::floor(hi.x() / kSnowCellM)); ++i) {
        Rng rng(Hash(scene.seed ^ kSnow, i, j, k));
        const int64_t n = rng.Poisson(w.snow_per_m3 * cell_volume);
        for (int64_t p = 0; p < n; ++p) {
          const Eigen::Vector3d at =
              Eigen::Vector3d((i + rng.Uniform()) * kSnowCellM, (j + rng.Uniform()) * kSnowCellM,
                              (k + rng.Uniform()) * kSnowCellM) +
              drift;
          const double radius_m = w.snow_radius_m * (0.3 + 1.4 * rng.Uniform());
          const double h = grid.Height(at.x(), at.y());
          if (!(at.z() > h)) continue;  // buried or off the grid
          const Eigen::Vector3d in_camera = camera_from_world * at;
          if (in_camera.z() < kSnowMinRangeM) continue;
          const Eigen::Vector2d uv = camera.Project(in_camera);
          const double radius_px = radius_m * camera.fx / in_camera.z();
          const double defocus_px =
              w.snow_defocus_px_per_dioptre * std::abs(1.0 / in_camera.z() - 1.0 / w.snow_focus_m);
          const double sigma = std::sqrt(radius_px * radius_px + defocus_px * defocus_px + 0.25);
          if (uv.x() < -3 * sigma || uv.y() < -3 * sigma || uv.x() > camera.width + 3 * sigma ||
              uv.y() > camera.height + 3 * sigma) {
            continue;
          }
          const double range = in_camera.norm();
          const Eigen::Array3d lit =
              LampIrradiance(w, lamps, attenuation, at, Eigen::Vector3d::Zero()) *
              (-attenuation * range).exp() * w.snow_brightness;
          // Energy spreads with the blur: peak falls as (radius / sigma)^2.
          const double spread = std::min(1.0, (radius_px * radius_px + 0.25) / (sigma * sigma));
          SnowSplat s;
          s.u = uv.x();
          s.v = uv.y();
          s.sigma_px = sigma;
          s.radiance = (lit * spread).cast<float>().matrix();
          out.push_back(s);
        }
      }
    }
  }
  return out;
}

void AddSnowRows(std::span<const SnowSplat> snow, int row_begin, int row_end, cv::Mat& radiance) {
  for (const SnowSplat& s : snow) {
    const double reach = 3 * s.sigma_px;
    const int v0 = std::max(row_begin, static_cast<int>(std::floor(s.v - reach)));
    const int v1 = std::min(row_end - 1, static_cast<int>(std::ceil(s.v + reach)));
    if (v0 > v1) continue;
    const int u0 = std::max(0, static_cast<int>(std::floor(s.u - reach)));
    const int u1 = std::min(radiance.cols - 1, static_cast<int>(std::ceil(s.u + reach)));
    const double inv = -0.5 / (s.sigma_px * s.sigma_px);
    for (int v = v0; v <= v1; ++v) {
      cv::Vec3f* row = radiance.ptr<cv::Vec3f>(v);
      for (int u = u0; u <= u1; ++u) {
        const float g =
            static_cast<float>(std::exp(((u - s.u) * (u - s.u) + (v - s.v) * (v - s.v)) * inv));
        for (int c = 0; c < 3; ++c) row[u][c] += g * s.radiance[c];
      }
    }
  }
}

void SensorRows(const Scene& scene, const cv::Mat& radiance, uint64_t noise_key, int row_begin,
                int row_end, cv::Mat& bgr) {
  const SynthSensorOptions& s = scene.sensor;
  // Gamma and quantisation through a table over [0, 1].
  constexpr int kLutSize = 4096;
  std::array<uint8_t, kLutSize + 1> lut;
  for (int i = 0; i <= kLutSize; ++i) {
    lut[i] = static_cast<uint8_t>(
        std::lround(255.0 * std::pow(static_cast<double>(i) / kLutSize, 1.0 / s.gamma)));
  }
  for (int v = row_begin; v < row_end; ++v) {
    const cv::Vec3f* in = radiance.ptr<cv::Vec3f>(v);
    cv::Vec3b* out = bgr.ptr<cv::Vec3b>(v);
    for (int u = 0; u < radiance.cols; ++u) {
      const int64_t pixel = static_cast<int64_t>(v) * radiance.cols + u;
      for (int c = 0; c < 3; ++c) {
        const double signal = std::max(0.0, s.exposure * in[u][c]);
        const double sigma = std::sqrt(s.shot_noise * signal + s.read_noise * s.read_noise);
        const double value =
            std::clamp(signal + sigma * HashGaussFast(noise_key, pixel, c), 0.0, 1.0);
        out[u][2 - c] = lut[static_cast<int>(value * kLutSize + 0.5)];
      }
    }
  }
}

}  // namespace reefmesh::synth
