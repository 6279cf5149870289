#pragma once
// Image formation for the synthetic dive, split into row ranges so pipeline/ can parallelise:
//   radiance = albedo * (lamps + ambient) * exp(-c d) + B_inf * (1 - exp(-c_b d)),
// per channel, with d the range from the camera, two rig lamps with a cos^n cone and 1/r^2
// falloff (attenuated on the way in too), vignetting cos^n, marine snow splats, then sensor
// shot and read noise, gamma and 8-bit quantisation. Motion blur averages the radiance of
// several sub-frame poses.

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <opencv2/core/mat.hpp>
#include <span>
#include <vector>

#include "synth/camera.h"
#include "synth/seafloor.h"
#include "synth/synth_options.h"

namespace reefmesh::synth {

// What every view of the dive reads.
struct Scene {
  const HeightGrid* heights = nullptr;
  const AlbedoTexture* albedo = nullptr;
  SynthWaterOptions water;
  SynthSensorOptions sensor;
  uint64_t seed = 0;
};

// One instant of a view: the camera pose and the rig (left camera) pose, which carries the lamps.
struct ViewPose {
  Eigen::Isometry3d world_from_camera = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d world_from_left = Eigen::Isometry3d::Identity();
};

// Linear RGB radiance (CV_32FC3, channels R G B) of rows [row_begin, row_end), averaged over
// `poses` (one pose: a sharp frame; several: motion blur). `rays` from PixelRays(camera).
void RenderRadianceRows(const Scene& scene, const CameraModel& camera,
                        const std::vector<double>& rays, std::span<const ViewPose> poses,
                        int row_begin, int row_end, cv::Mat& radiance);

// A marine-snow particle as seen in one view: a Gaussian splat.
struct SnowSplat {
  double u = 0, v = 0, sigma_px = 0;
  Eigen::Vector3f radiance;  // peak linear radiance added
};
// Particles fixed in the water (drifting slowly), between the camera and the seafloor, that
// fall in the image at time `time_s`. The same particles appear in both cameras.
std::vector<SnowSplat> MarineSnow(const Scene& scene, const CameraModel& camera,
                                  const ViewPose& pose, double time_s);
void AddSnowRows(std::span<const SnowSplat> snow, int row_begin, int row_end, cv::Mat& radiance);

// Sensor: exposure, noise (seeded by `noise_key`, per pixel, so independent of the row split),
// gamma, quantisation. Writes CV_8UC3 BGR rows.
void SensorRows(const Scene& scene, const cv::Mat& radiance, uint64_t noise_key, int row_begin,
                int row_end, cv::Mat& bgr);

}  // namespace reefmesh::synth
