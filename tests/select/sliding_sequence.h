#pragma once
// Synthetic stereo "dives" for selector tests: crops of a large random texture seen by a camera
// that slides along x with sinusoidal lateral, yaw and altitude (scale) wander, so the true
// frame-to-frame transform, hence the true overlap, is known exactly. The right image is the
// same crop shifted by a baseline. Per-frame degradations: Gaussian blur, haze (contrast
// towards mid grey), black frames, frozen frames (the previous frame repeated), shakes (an extra
// camera displacement, without blur).

#include <cmath>
#include <cstdint>
#include <map>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "select/pair_selector.h"

namespace reefmesh::testing {

struct SequenceSpec {
  int frames = 160;
  cv::Size size{320, 240};
  double fps = 30;
  double speed_px = 6;            // forward motion per frame along world x
  double lateral_px = 12;         // amplitude of the sideways wander
  double yaw_rad = 0.08;          // amplitude of the yaw wander
  double scale_amplitude = 0.04;  // altitude wander, as a relative scale change
  double baseline_px = 24;        // right camera offset along the camera x axis
  double noise_sigma = 1;         // sensor noise, grey levels
  uint64_t seed = 7;
  // Per-frame degradations (frame index -> value).
  std::map<int, double> blur_left_sigma, blur_right_sigma;
  std::map<int, double> contrast;                  // 1 = clear water; missing = 1
  std::map<int, cv::Point2d> shake_px;             // extra camera displacement (a jerk)
  std::vector<std::pair<int, int>> black, frozen;  // inclusive frame ranges
};

inline bool InRanges(const std::vector<std::pair<int, int>>& ranges, int f) {
  for (const auto& [a, b] : ranges) {
    if (f >= a && f <= b) return true;
  }
  return false;
}

class SlidingSequence {
 public:
  explicit SlidingSequence(SequenceSpec spec) : spec_(std::move(spec)) {
    const int world_w = static_cast<int>(spec_.frames * spec_.speed_px) + 3 * spec_.size.width;
    const int world_h = 3 * spec_.size.height;
    cv::RNG rng(spec_.seed);
    cv::Mat acc(world_h, world_w, CV_32F, cv::Scalar(0));
    // Multi-scale noise: texture at every scale the tracker and the Laplacian look at.
    for (int cell : {2, 4, 8, 16, 32}) {
      cv::Mat coarse(world_h / cell + 2, world_w / cell + 2, CV_32F);
      rng.fill(coarse, cv::RNG::UNIFORM, -1.0, 1.0);
      cv::Mat up;
      cv::resize(coarse, up, cv::Size(), cell, cell, cv::INTER_CUBIC);
      acc += up(cv::Rect(0, 0, world_w, world_h));
    }
    cv::normalize(acc, acc, 40, 215, cv::NORM_MINMAX);
    acc.convertTo(world_, CV_8U);
    // Blobs ("coral heads") give corners with clear edges.
    for (int i = 0; i < world_w * world_h / 1500; ++i) {
      cv::circle(world_, cv::Point(rng.uniform(0, world_w), rng.uniform(0, world_h)),
                 rng.uniform(2, 9), cv::Scalar(rng.uniform(20, 235)), cv::FILLED, cv::LINE_AA);
    }
  }

  int frames() const { return spec_.frames; }

  // Output pixel -> world pixel for camera frame f (offset along the camera x axis).
  cv::Matx33d CameraToWorld(int f, double offset_px = 0) const {
    const double t = f / spec_.fps;
    const double theta = spec_.yaw_rad * std::sin(2 * M_PI * 0.13 * t);
    const double s = 1 + spec_.scale_amplitude * std::sin(2 * M_PI * 0.09 * t + 1);
    const double cx = 1.5 * spec_.size.width + spec_.speed_px * f;
    const double cy = world_.rows / 2.0 + spec_.lateral_px * std::sin(2 * M_PI * 0.2 * t);
    const auto shake = spec_.shake_px.find(f);
    const cv::Point2d jerk = shake == spec_.shake_px.end() ? cv::Point2d() : shake->second;
    const double c = std::cos(theta) * s, sn = std::sin(theta) * s;
    const double hx = spec_.size.width / 2.0, hy = spec_.size.height / 2.0;
    // world = centre + s R (p - half + offset)
    const double ox = -hx + offset_px, oy = -hy;
    return cv::Matx33d(c, -sn, cx + jerk.x + c * ox - sn * oy,  //
                       sn, c, cy + jerk.y + sn * ox + c * oy,   //
                       0, 0, 1);
  }

  // True transform from left-image pixels of frame a to those of frame b.
  cv::Matx33d LeftAToB(int a, int b) const { return CameraToWorld(b).inv() * CameraToWorld(a); }
  double TrueOverlap(int a, int b) const {
    return WarpedRectangleOverlap(LeftAToB(a, b), spec_.size);
  }

  FrameObservation Frame(int f) {
    FrameObservation obs;
    obs.left_frame = f;
    obs.time_s = f / spec_.fps;
    if (InRanges(spec_.frozen, f) && f > 0) {
      obs.left_small = last_left_;
      obs.right_small = last_right_;
      return obs;
    }
    if (InRanges(spec_.black, f)) {
      obs.left_small = Noisy(cv::Mat(spec_.size, CV_8U, cv::Scalar(3)), f, 0);
      obs.right_small = Noisy(cv::Mat(spec_.size, CV_8U, cv::Scalar(3)), f, 1);
    } else {
      obs.left_small = Render(f, 0, Get(spec_.blur_left_sigma, f, 0), 0);
      obs.right_small = Render(f, spec_.baseline_px, Get(spec_.blur_right_sigma, f, 0), 1);
    }
    last_left_ = obs.left_small;
    last_right_ = obs.right_small;
    return obs;
  }

 private:
  static double Get(const std::map<int, double>& m, int f, double fallback) {
    auto it = m.find(f);
    return it == m.end() ? fallback : it->second;
  }

  cv::Mat Render(int f, double offset_px, double blur_sigma, int camera) const {
    const cv::Matx33d m = CameraToWorld(f, offset_px);
    const cv::Matx23d affine(m(0, 0), m(0, 1), m(0, 2), m(1, 0), m(1, 1), m(1, 2));
    cv::Mat image;
    cv::warpAffine(world_, image, affine, spec_.size, cv::INTER_LINEAR | cv::WARP_INVERSE_MAP,
                   cv::BORDER_REFLECT);
    if (blur_sigma > 0) cv::GaussianBlur(image, image, cv::Size(), blur_sigma);
    const double contrast = Get(spec_.contrast, f, 1.0);
    if (contrast != 1.0) image.convertTo(image, CV_8U, contrast, 128 * (1 - contrast));
    return Noisy(image, f, camera);
  }

  cv::Mat Noisy(const cv::Mat& image, int f, int camera) const {
    cv::Mat noise(image.size(), CV_32F);
    cv::RNG rng(spec_.seed * 1000003 + static_cast<uint64_t>(f) * 2 + camera);
    rng.fill(noise, cv::RNG::NORMAL, 0, spec_.noise_sigma);
    cv::Mat out;
    image.convertTo(out, CV_32F);
    out += noise;
    out.convertTo(out, CV_8U);
    return out;
  }

  SequenceSpec spec_;
  cv::Mat world_;
  cv::Mat last_left_, last_right_;
};

struct RunResult {
  std::vector<Selection> selections;
  std::vector<FrameFlag> flags;
  std::vector<int64_t> decided_at;  // frame whose Push returned each selection (-1: Finish)
  SelectStats stats;
};

inline RunResult RunSelector(SlidingSequence& sequence, const SelectOptions& options) {
  PairSelector selector(options);
  RunResult r;
  for (int f = 0; f < sequence.frames(); ++f) {
    for (const Selection& s : selector.Push(sequence.Frame(f))) {
      r.selections.push_back(s);
      r.decided_at.push_back(f);
    }
    r.flags.push_back(selector.last_flag());
  }
  for (const Selection& s : selector.Finish()) {
    r.selections.push_back(s);
    r.decided_at.push_back(-1);
  }
  r.stats = selector.stats();
  return r;
}

}  // namespace reefmesh::testing
