#include "synth_command.h"

#include <spdlog/spdlog.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>
#include <tbb/task_group.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <optional>
#include <sstream>

#include "config.h"
#include "io/calibration.h"
#include "io/dive_gt.h"
#include "io/video_writer.h"
#include "synth/audio.h"
#include "synth/camera.h"
#include "synth/noise.h"
#include "synth/render.h"
#include "synth/seafloor.h"
#include "util/atomic_file.h"
#include "util/options_io.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using synth::ViewPose;

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
// Rows per parallel task: small enough to balance, large enough to amortise.
constexpr int kRowGrain = 8;
// Spacing of the boundary pixels whose rays bound the seafloor the views can see.
constexpr int kBoundaryStepPx = 16;

// FNV-1a of a frame's pixels: render_stats.json lists them so runs can be compared before encoding.
uint64_t FrameHash(const cv::Mat& m) {
  uint64_t h = 1469598103934665603ULL;
  for (int r = 0; r < m.rows; ++r) {
    const uint8_t* p = m.ptr<uint8_t>(r);
    for (size_t i = 0; i < m.cols * m.elemSize(); ++i) h = (h ^ p[i]) * 1099511628211ULL;
  }
  return h;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// "tx ty tz qx qy qz qw" of a camera-to-world pose, quaternion with qw >= 0.
std::string PoseText(const Eigen::Isometry3d& world_from_camera) {
  Eigen::Quaterniond q(world_from_camera.linear());
  q.normalize();
  if (q.w() < 0) q.coeffs() *= -1.0;
  const Eigen::Vector3d t = world_from_camera.translation();
  return Fixed(t.x(), 9) + " " + Fixed(t.y(), 9) + " " + Fixed(t.z(), 9) + " " + Fixed(q.x(), 12) +
         " " + Fixed(q.y(), 12) + " " + Fixed(q.z(), 12) + " " + Fixed(q.w(), 12);
}

YAML::Node JsonToYaml(const nlohmann::json& j) {
  YAML::Node n;
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) n[it.key()] = JsonToYaml(it.value());
  } else if (j.is_array()) {
    for (const auto& e : j) n.push_back(JsonToYaml(e));
  } else if (j.is_boolean()) {
    n = j.get<bool>();
  } else if (j.is_number_integer()) {
    n = j.get<int64_t>();
  } else if (j.is_number()) {
    n = j.get<double>();
  } else if (j.is_string()) {
    n = j.get<std::string>();
  }
  return n;
}

// Rig poses of the sub-frames of dive instant `instant` (one when sharp).
std::vector<Eigen::Isometry3d> InstantPoses(const SynthOptions& o,
                                            const synth::Trajectory& trajectory, int instant) {
  const double t = static_cast<double>(instant) / o.fps;
  if (!trajectory.IsBlurred(instant)) return {trajectory.WorldFromLeft(t)};
  std::vector<Eigen::Isometry3d> poses;
  for (int k = 0; k < o.blur.subframes; ++k) {
    const double dt = o.blur.exposure_s * ((k + 0.5) / o.blur.subframes - 0.5);
    poses.push_back(trajectory.WorldFromLeft(t + dt));
  }
  return poses;
}

// The seafloor every view can see: boundary rays of both cameras at every sub-frame, down to
// the lowest possible seafloor level, plus the margin.
synth::Extent SeenExtent(const SynthOptions& o, const synth::StereoRigModel& rig,
                         const synth::Trajectory& trajectory) {
  const double z_low = -(o.seafloor.relief_m + o.seafloor.ripple_amplitude_m) - o.seafloor.margin_m;
  std::vector<Eigen::Vector3d> boundary[2];
  for (int cam = 0; cam < 2; ++cam) {
    const synth::CameraModel& c = cam == 0 ? rig.left : rig.right;
    auto add = [&](double u, double v) {
      const Eigen::Vector2d xy = c.UndistortPixel(Eigen::Vector2d(u, v));
      boundary[cam].emplace_back(xy.x(), xy.y(), 1.0);
    };
    for (int u = 0; u < c.width; u += kBoundaryStepPx) {
      add(u, 0);
      add(u, c.height - 1);
    }
    for (int v = 0; v < c.height; v += kBoundaryStepPx) {
      add(0, v);
      add(c.width - 1, v);
    }
    add(c.width - 1, c.height - 1);
  }
  const Eigen::Isometry3d left_from_right = rig.right_from_left.inverse();
  synth::Extent e{1e300, -1e300, 1e300, -1e300};
  for (int i = 0; i < o.left_frame_count(); ++i) {
    for (const Eigen::Isometry3d& world_from_left : InstantPoses(o, trajectory, i)) {
      for (int cam = 0; cam < 2; ++cam) {
        const Eigen::Isometry3d pose =
            cam == 0 ? world_from_left : world_from_left * left_from_right;
        const Eigen::Vector3d c = pose.translation();
        for (const Eigen::Vector3d& ray : boundary[cam]) {
          const Eigen::Vector3d d = pose.linear() * ray;
          if (d.z() >= 0)
            throw InputError("trajectory: a camera looks above the horizon (tilt too large)");
          const Eigen::Vector3d p = c + d * ((z_low - c.z()) / d.z());
          for (const Eigen::Vector3d& q : {c, p}) {
            e.x_min_m = std::min(e.x_min_m, q.x());
            e.x_max_m = std::max(e.x_max_m, q.x());
            e.y_min_m = std::min(e.y_min_m, q.y());
            e.y_max_m = std::max(e.y_max_m, q.y());
          }
        }
      }
    }
  }
  const double m = o.seafloor.margin_m + 2 * o.seafloor.grid_spacing_m;
  return {e.x_min_m - m, e.x_max_m + m, e.y_min_m - m, e.y_max_m + m};
}

template <typename F>
void ParallelRows(int rows, F&& f) {
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, kRowGrain),
                    [&](const tbb::blocked_range<int>& r) { f(r.begin(), r.end()); });
}

void WriteSeafloorPly(const std::string& path, const synth::HeightGrid& g, int step) {
  const int cols = (g.cols - 1) / step + 1, rows = (g.rows - 1) / step + 1;
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << "ply\nformat binary_little_endian 1.0\ncomment reefmesh synth: true seafloor, world "
           "frame "
           "(z up, metres)\nelement vertex "
        << static_cast<int64_t>(cols) * rows
        << "\nproperty float x\nproperty float y\nproperty float z\nelement face "
        << 2 * static_cast<int64_t>(cols - 1) * (rows - 1)
        << "\nproperty list uchar int vertex_indices\nend_header\n";
    std::vector<char> buf;
    auto put = [&](const auto& v) {
      const char* p = reinterpret_cast<const char*>(&v);
      buf.insert(buf.end(), p, p + sizeof(v));
    };
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        put(static_cast<float>(g.origin_x_m + c * step * g.spacing_m));
        put(static_cast<float>(g.origin_y_m + r * step * g.spacing_m));
        put(static_cast<float>(g.At(c * step, r * step)));
      }
    }
    for (int r = 0; r + 1 < rows; ++r) {
      for (int c = 0; c + 1 < cols; ++c) {
        const int32_t i00 = r * cols + c, i10 = i00 + 1, i01 = i00 + cols, i11 = i01 + 1;
        for (const std::array<int32_t, 3>& f :
             {std::array<int32_t, 3>{i00, i10, i11}, {i00, i11, i01}}) {
          put(static_cast<uint8_t>(3));
          for (int32_t i : f) put(i);
        }
      }
    }
    out.write(buf.data(), static_cast<std::streamsize>(buf.size()));
    if (!out) throw ProcessingError("write failed");
  });
}

std::string SceneYaml(const SynthOptions& o, const synth::StereoRigModel& rig,
                      const synth::HeightGrid& g, const synth::Trajectory& trajectory) {
  const synth::CameraModel& c = rig.left;
  const double hfov = 2 * std::atan(c.width / 2.0 / c.fx) * kRadToDeg;
  const double vfov = 2 * std::atan(c.height / 2.0 / c.fy) * kRadToDeg;
  const double across_m = o.trajectory.altitude_m * c.width / c.fx;  // image x: cross-track
  const double along_m = o.trajectory.altitude_m * c.height / c.fy;  // image y: along-track
  const double per_frame_m = o.trajectory.speed_mps / o.fps;
  const double baseline = rig.right_from_left.translation().norm();
  int blurred = 0;
  for (int i = 0; i < o.left_frame_count(); ++i) blurred += trajectory.IsBlurred(i);

  YAML::Emitter y;
  y.SetDoublePrecision(12);
  y << YAML::BeginMap;
  y << YAML::Key << "preset" << YAML::Value << o.preset;
  y << YAML::Key << "seed" << YAML::Value << o.seed;
  y << YAML::Key << "fps" << YAML::Value << o.fps;
  y << YAML::Key << "duration_s" << YAML::Value << o.duration_s;
  y << YAML::Key << "left_frames" << YAML::Value << o.left_frame_count();
  y << YAML::Key << "right_frames" << YAML::Value << o.right_frame_count();
  y << YAML::Key << "right_offset_frames" << YAML::Value << o.right_offset_frames;
  y << YAML::Key << "right_offset_note" << YAML::Value
    << "right frame j shows the instant of left frame j + right_offset_frames";
  y << YAML::Key << "audio" << YAML::Value << o.audio.enabled;
  y << YAML::Key << "blurred_instants" << YAML::Value << blurred;
  y << YAML::Key << "altitude_m" << YAML::Value << o.trajectory.altitude_m;
  y << YAML::Key << "speed_mps" << YAML::Value << o.trajectory.speed_mps;
  y << YAML::Key << "image_size" << YAML::Value << YAML::Flow << YAML::BeginSeq << c.width
    << c.height << YAML::EndSeq;
  y << YAML::Key << "hfov_deg" << YAML::Value << hfov;
  y << YAML::Key << "vfov_deg" << YAML::Value << vfov;
  y << YAML::Key << "baseline_m" << YAML::Value << baseline;
  y << YAML::Key << "footprint_at_altitude_m" << YAML::Value << YAML::Flow << YAML::BeginSeq
    << across_m << along_m << YAML::EndSeq;
  y << YAML::Key << "footprint_note" << YAML::Value
    << "[cross-track (image x), along-track (image y)] on flat ground at altitude_m, pinhole part";
  y << YAML::Key << "ground_sample_mm_per_px" << YAML::Value
    << 1000.0 * o.trajectory.altitude_m / c.fx;
  y << YAML::Key << "overlap" << YAML::Value << YAML::BeginMap;
  y << YAML::Key << "consecutive_frames" << YAML::Value
    << std::max(0.0, 1.0 - per_frame_m / along_m);
  y << YAML::Key << "one_second_apart" << YAML::Value
    << std::max(0.0, 1.0 - o.trajectory.speed_mps / along_m);
  y << YAML::Key << "stereo_left_right" << YAML::Value << std::max(0.0, 1.0 - baseline / across_m);
  y << YAML::EndMap;
  y << YAML::Key << "world_frame" << YAML::Value
    << "metres, z up, mean seafloor at z = 0, transect along +x; poses are camera-to-world with "
       "OpenCV camera axes (x right, y down, z forward)";
  y << YAML::Key << "height_grid" << YAML::Value << YAML::BeginMap;
  y << YAML::Key << "file" << YAML::Value << "gt_height.f32";
  y << YAML::Key << "rows" << YAML::Value << g.rows;
  y << YAML::Key << "cols" << YAML::Value << g.cols;
  y << YAML::Key << "origin_x_m" << YAML::Value << g.origin_x_m;
  y << YAML::Key << "origin_y_m" << YAML::Value << g.origin_y_m;
  y << YAML::Key << "spacing_m" << YAML::Value << g.spacing_m;
  y << YAML::Key << "min_z_m" << YAML::Value << g.min_z_m;
  y << YAML::Key << "max_z_m" << YAML::Value << g.max_z_m;
  y << YAML::Key << "note" << YAML::Value
    << "float32 little-endian, row-major; cell (r, c) is z at x = origin_x_m + c * spacing_m, "
       "y = origin_y_m + r * spacing_m; the surface is bilinear between samples";
  y << YAML::EndMap;
  y << YAML::Key << "options" << YAML::Value << JsonToYaml(OptionsToJson(o));
  y << YAML::EndMap;
  return std::string(y.c_str()) + "\n";
}

}  // namespace

SynthOptions LoadSynthOptions(const std::string& preset_name, const std::string& config_path,
                              const std::vector<std::string>& overrides) {
  const YAML::Node root = LoadConfigTree(config_path, overrides);
  const std::string where = config_path.empty() ? "" : config_path + ": ";
  std::string name = preset_name;
  if (name.empty() && root && root.IsMap() && root["preset"] && root["preset"].IsScalar()) {
    name = root["preset"].Scalar();
  }
  if (name.empty()) name = "clear";
  const std::optional<SynthPreset> preset = EnumFromString<SynthPreset>(name);
  if (!preset)
    throw InputError("preset = " + name + ": expected one of " + EnumAllowed<SynthPreset>());
  SynthOptions options = SynthPresetOptions(*preset);
  try {
    ReadOptions(root, "", options);
  } catch (const InputError& e) {
    throw InputError(where + e.what());
  }
  options.preset = name;  // the preset actually used, whatever the file said
  const Status status = options.Check();
  if (!status.ok()) throw InputError(where + status.message());
  return options;
}

DiveSummary RenderDive(const SynthOptions& o, const std::string& out_dir) {
  o.Check().ThrowIfInvalid();
  const auto start = std::chrono::steady_clock::now();
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw ProcessingError(out_dir + ": cannot create the output folder: " + ec.message());
  const fs::path dir(out_dir);
  const uint64_t seed = static_cast<uint64_t>(o.seed);

  const synth::StereoRigModel rig = synth::MakeStereoRig(o.camera);
  const synth::Trajectory trajectory(o, seed);
  const synth::Extent extent = SeenExtent(o, rig, trajectory);
  const synth::SeafloorModel model(o.seafloor, seed, extent);
  synth::HeightGrid grid = synth::MakeHeightGrid(extent, o.seafloor.grid_spacing_m);
  ParallelRows(grid.rows, [&](int a, int b) { synth::FillHeightRows(model, grid, a, b); });
  ParallelRows(grid.rows, [&](int a, int b) { synth::FillGradientRows(grid, a, b); });
  synth::FinishHeightGrid(grid);
  synth::AlbedoTexture albedo = synth::MakeAlbedoTexture(extent, o.seafloor.texel_m);
  ParallelRows(albedo.rows, [&](int a, int b) { synth::FillAlbedoRows(model, albedo, a, b); });
  std::vector<double> rays[2];
  tbb::parallel_invoke([&] { rays[0] = synth::PixelRays(rig.left); },
                       [&] { rays[1] = synth::PixelRays(rig.right); });
  spdlog::info(
      "synth: seafloor {:.1f} x {:.1f} m ({} x {} heights, {} x {} texels), {} bumps, {:.1f} s",
      extent.x_max_m - extent.x_min_m, extent.y_max_m - extent.y_min_m, grid.cols, grid.rows,
      albedo.cols, albedo.rows, model.bumps().size(), Seconds(start));

  // Ground truth first (docs/dive_format.md): cheap, and a later stage can read it while the
  // videos render.
  WriteStereoCalibration((dir / "calib.yaml").string(), synth::ToCalibration(rig));
  const Eigen::Isometry3d left_from_right = rig.right_from_left.inverse();
  {
    const int frames = o.left_frame_count();
    std::vector<GtPose> left_poses, right_poses;
    std::string tum =
        "# reefmesh synth ground truth: world_from_left per left video frame (world: z up)\n"
        "# left_frame_index timestamp tx ty tz qx qy qz qw\n";
    auto to_cv = [](const Eigen::Isometry3d& pose) {
      cv::Matx44d m;
      for (int r = 0; r < 4; ++r) {
        for (int c = 0; c < 4; ++c) m(r, c) = pose.matrix()(r, c);
      }
      return m;
    };
    for (int i = 0; i < frames; ++i) {
      const double t = static_cast<double>(i) / o.fps;
      const Eigen::Isometry3d pose = trajectory.WorldFromLeft(t);
      left_poses.push_back({i, t, to_cv(pose)});
      right_poses.push_back({i, t, to_cv(pose * left_from_right)});
      tum += std::to_string(i) + " " + Fixed(t, 6) + " " + PoseText(pose) + "\n";
    }
    WriteGtPoses((dir / "gt_poses.csv").string(), left_poses);
    WriteGtPoses((dir / "gt_poses_right.csv").string(), right_poses);
    WriteTextAtomically((dir / "gt_trajectory_left.txt").string(), tum);
    WriteTextAtomically((dir / "offset_frames.txt").string(),
                        std::to_string(o.right_offset_frames) + "\n");
    // Both videos, each with its own frame index; blur belongs to instants, so it hits both.
    std::string blur = "camera,frame,left_frame\n";
    for (int cam = 0; cam < 2; ++cam) {
      for (int i = std::min(0, o.right_offset_frames); i < frames; ++i) {
        const int frame = cam == 0 ? i : i - o.right_offset_frames;
        const int count = cam == 0 ? frames : o.right_frame_count();
        if (frame < 0 || frame >= count || !trajectory.IsBlurred(i)) continue;
        blur += std::string(cam == 0 ? "left," : "right,") + std::to_string(frame) + "," +
                std::to_string(i) + "\n";
      }
    }
    WriteTextAtomically((dir / "blur_frames.csv").string(), blur);
  }
  WriteSeafloorPly((dir / "gt_surface.ply").string(), grid, o.ground_truth.mesh_step_cells);
  WriteAtomically((dir / "gt_height.f32").string(), [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    // float32 little-endian, row-major (x86 is little-endian).
    out.write(reinterpret_cast<const char*>(grid.z_m.data()),
              static_cast<std::streamsize>(grid.z_m.size() * sizeof(float)));
    if (!out) throw ProcessingError("write failed");
  });
  WriteTextAtomically((dir / "scene.yaml").string(), SceneYaml(o, rig, grid, trajectory));
  const double setup_s = Seconds(start);

  // Frames: each dive instant i is left frame i and right frame i - offset.
  VideoWriterOptions vw;
  vw.width = o.camera.width;
  vw.height = o.camera.height;
  vw.fps = o.fps;
  vw.crf = o.video.crf;
  vw.x264_preset = o.video.x264_preset;
  vw.encoder_threads = o.video.encoder_threads;
  vw.gop_frames = o.video.gop_frames;
  vw.audio = o.audio.enabled;
  vw.audio_sample_rate_hz = o.audio.sample_rate_hz;
  vw.audio_bitrate_bps = o.audio.bitrate_bps;
  VideoWriter writers[2] = {VideoWriter((dir / "left.mp4").string(), vw),
                            VideoWriter((dir / "right.mp4").string(), vw)};
  const std::vector<synth::Click> clicks = synth::MakeClicks(o.audio, seed, o.duration_s);
  const int samples_per_frame = o.audio.sample_rate_hz / o.fps;

  synth::Scene scene;
  scene.heights = &grid;
  scene.albedo = &albedo;
  scene.water = o.water;
  scene.sensor = o.sensor;
  scene.seed = seed;
  const int w = o.camera.width, h = o.camera.height;
  cv::Mat radiance[2] = {cv::Mat(h, w, CV_32FC3), cv::Mat(h, w, CV_32FC3)};
  // Two sets of output frames: one is encoded while the next is rendered.
  cv::Mat bgr[2][2];
  for (auto& set : bgr) {
    for (auto& m : set) m = cv::Mat(h, w, CV_8UC3);
  }
  std::vector<std::string> frame_hashes[2];
  tbb::task_group encoder;
  const auto render_start = std::chrono::steady_clock::now();
  const int frames = o.left_frame_count();
  const int first_instant = std::min(0, o.right_offset_frames);  // the right may start first
  for (int i = first_instant; i < frames; ++i) {
    const bool left_visible = i >= 0;
    const bool right_visible = i >= o.right_offset_frames;
    const int first_view = left_visible ? 0 : 1;
    const int views = right_visible ? 2 : 1;
    const double t = static_cast<double>(i) / o.fps;
    std::vector<ViewPose> poses[2];
    for (const Eigen::Isometry3d& world_from_left : InstantPoses(o, trajectory, i)) {
      poses[0].push_back({world_from_left, world_from_left});
      poses[1].push_back({world_from_left * left_from_right, world_from_left});
    }
    const ViewPose centre[2] = {
        {trajectory.WorldFromLeft(t), trajectory.WorldFromLeft(t)},
        {trajectory.WorldFromLeft(t) * left_from_right, trajectory.WorldFromLeft(t)}};
    std::vector<synth::SnowSplat> snow[2];
    tbb::parallel_invoke(
        [&] {
          if (left_visible) snow[0] = synth::MarineSnow(scene, rig.left, centre[0], t);
        },
        [&] {
          if (right_visible) snow[1] = synth::MarineSnow(scene, rig.right, centre[1], t);
        });
    cv::Mat* out = bgr[(i - first_instant) % 2];
    ParallelRows(views * h, [&](int a, int b) {
      for (int cam = first_view; cam < views; ++cam) {
        const int r0 = std::max(a - cam * h, 0), r1 = std::min(b - cam * h, h);
        if (r0 >= r1) continue;
        const synth::CameraModel& camera = cam == 0 ? rig.left : rig.right;
        synth::RenderRadianceRows(scene, camera, rays[cam], poses[cam], r0, r1, radiance[cam]);
        synth::AddSnowRows(snow[cam], r0, r1, radiance[cam]);
        const int frame_index = cam == 0 ? i : i - o.right_offset_frames;
        synth::SensorRows(scene, radiance[cam], synth::Hash(seed, 61 + cam, frame_index), r0, r1,
                          out[cam]);
      }
    });
    encoder.wait();  // the previous instant's frames are written, its buffers free
    encoder.run([&, i, out, left_visible, right_visible] {
      for (int cam = left_visible ? 0 : 1; cam < (right_visible ? 2 : 1); ++cam) {
        const int frame_index = cam == 0 ? i : i - o.right_offset_frames;
        char hex[17];
        std::snprintf(hex, sizeof(hex), "%016llx",
                      static_cast<unsigned long long>(FrameHash(out[cam])));
        frame_hashes[cam].push_back(hex);
        writers[cam].WriteFrame(out[cam]);
        if (o.audio.enabled) {
          std::vector<float> samples(samples_per_frame);
          const int64_t first_dive_sample =
              cam == 0 ? 0 : static_cast<int64_t>(o.right_offset_frames) * samples_per_frame;
          synth::RenderAudio(o.audio, clicks, seed, cam, first_dive_sample,
                             static_cast<int64_t>(frame_index) * samples_per_frame, samples);
          writers[cam].WriteAudio(samples);
        }
      }
    });
    const int done = i - first_instant + 1, total = frames - first_instant;
    if (done % (o.fps * 2) == 0 || done == total) {
      spdlog::info("synth: {}/{} instants, {:.2f} s per stereo frame", done, total,
                   Seconds(render_start) / done);
    }
  }
  encoder.wait();
  writers[0].Close();
  writers[1].Close();

  DiveSummary summary;
  summary.left_frames = frames;
  summary.right_frames = o.right_frame_count();
  for (int i = 0; i < frames; ++i) summary.blurred_frames += trajectory.IsBlurred(i);
  summary.setup_s = setup_s;
  summary.render_s = Seconds(render_start);
  summary.seconds_per_frame = summary.render_s / (frames - first_instant);
  nlohmann::json stats = {{"left_frames", summary.left_frames},
                          {"right_frames", summary.right_frames},
                          {"blurred_instants", summary.blurred_frames},
                          {"setup_s", summary.setup_s},
                          {"render_s", summary.render_s},
                          {"seconds_per_stereo_frame", summary.seconds_per_frame},
                          {"left_frame_fnv1a", frame_hashes[0]},
                          {"right_frame_fnv1a", frame_hashes[1]}};
  WriteTextAtomically((dir / "render_stats.json").string(), stats.dump(2) + "\n");
  return summary;
}

}  // namespace reefmesh
