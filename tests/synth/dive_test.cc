// Whole dives through RenderDive (pipeline/synth_command.h): determinism, the blur list, and the
// turbid preset defeating raw-frame SIFT. Lives with the synth tests because it tests the layer's
// output; it links the pipeline library for the parallel renderer.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <string>

#include "io/calibration.h"
#include "io/dive_gt.h"
#include "synth/camera.h"
#include "synth_command.h"
#include "temp_root.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

const char* const kGroundTruthFiles[] = {
    "calib.yaml",        "gt_poses.csv",    "gt_poses_right.csv",
    "offset_frames.txt", "blur_frames.csv", "gt_height.f32",
    "gt_surface.ply",    "scene.yaml",      "gt_trajectory_left.txt"};

fs::path FreshDir(const std::string& name) {
  // ctest runs test cases as parallel processes: the pid keeps their folders apart.
  const fs::path dir = testing::ProcessTempRoot("reefmesh_synth") / name;
  fs::remove_all(dir);
  return dir;
}

std::string ReadBytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::vector<cv::Mat> DecodeAll(const fs::path& p) {
  cv::VideoCapture cap(p.string());
  std::vector<cv::Mat> frames;
  cv::Mat f;
  while (cap.read(f)) frames.push_back(f.clone());
  return frames;
}

double Sharpness(const cv::Mat& bgr) {
  cv::Mat grey, lap;
  cv::cvtColor(bgr, grey, cv::COLOR_BGR2GRAY);
  cv::GaussianBlur(grey, grey, cv::Size(5, 5), 1.0);  // sensor noise would hide the blur
  cv::Laplacian(grey, lap, CV_64F);
  cv::Scalar mean, sd;
  cv::meanStdDev(lap, mean, sd);
  return sd[0] * sd[0];
}

// A short tiny dive (the preset later stages use in their tests), rendered once per process.
const fs::path& TinyDive(int which) {
  static const fs::path dirs[2] = {FreshDir("tiny_a"), FreshDir("tiny_b")};
  static bool done[2] = {false, false};
  if (!done[which]) {
    SynthOptions o = SynthPresetOptions(SynthPreset::kTiny);
    o.duration_s = 1.5;
    o.seed = 42;
    RenderDive(o, dirs[which].string());
    done[which] = true;
  }
  return dirs[which];
}

TEST(DiveTest, TinyDiveWritesEveryFile) {
  const fs::path& dir = TinyDive(0);
  for (const char* f : kGroundTruthFiles) EXPECT_TRUE(fs::exists(dir / f)) << f;
  for (const char* f : {"left.mp4", "right.mp4", "render_stats.json"}) {
    EXPECT_TRUE(fs::exists(dir / f)) << f;
  }
  const SynthOptions o = SynthPresetOptions(SynthPreset::kTiny);
  EXPECT_EQ(DecodeAll(dir / "left.mp4").size(), 45u);
  EXPECT_EQ(DecodeAll(dir / "right.mp4").size(), static_cast<size_t>(45 - o.right_offset_frames));
  const StereoCalibration calib = ReadStereoCalibration((dir / "calib.yaml").string());
  EXPECT_EQ(calib.image_width, 320);
  EXPECT_NEAR(calib.baseline_m(), o.camera.baseline_m, 0.01);
}

// Two separate `reefmesh synth` processes (as a user runs it): within one process FFmpeg's first
// file with audio can differ from later ones (see io/video_writer.h).
TEST(DiveTest, SameSeedGivesIdenticalFilesAcrossRuns) {
  const fs::path a = FreshDir("cli_a"), b = FreshDir("cli_b");
  for (const fs::path& dir : {a, b}) {
    const std::string cmd = std::string(REEFMESH_BINARY) +
                            " synth --preset tiny --duration 1 --seed 9 --out " + dir.string() +
                            " > " + dir.string() + ".log 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << ReadBytes(dir.string() + ".log");
  }
  std::vector<const char*> files(std::begin(kGroundTruthFiles), std::end(kGroundTruthFiles));
  files.push_back("left.mp4");
  files.push_back("right.mp4");
  for (const char* f : files) {
    const std::string x = ReadBytes(a / f), y = ReadBytes(b / f);
    EXPECT_FALSE(x.empty()) << f;
    EXPECT_TRUE(x == y) << f << " differs";
  }
  const std::vector<cv::Mat> fa = DecodeAll(a / "left.mp4"), fb = DecodeAll(b / "left.mp4");
  ASSERT_EQ(fa.size(), 30u);
  ASSERT_EQ(fb.size(), 30u);
  EXPECT_EQ(cv::norm(fa[0], fb[0], cv::NORM_INF), 0.0);
}

TEST(DiveTest, SameSeedInOneProcessGivesIdenticalGroundTruthAndFirstFrame) {
  const fs::path& a = TinyDive(0);
  const fs::path& b = TinyDive(1);
  for (const char* f : kGroundTruthFiles) {
    EXPECT_TRUE(ReadBytes(a / f) == ReadBytes(b / f)) << f;
  }
  // The rendered frames (hashed before encoding) are identical. The encoded MP4s are not compared
  // within one process: the first file written with audio differs (cause not found yet);
  // separate processes give byte-identical videos (test above).
  auto frame_hashes = [](const fs::path& dir) {
    const std::string stats = ReadBytes(dir / "render_stats.json");
    const size_t begin = stats.find("\"left_frame_fnv1a\"");
    return begin == std::string::npos ? std::string()
                                      : stats.substr(begin, stats.find(']', begin) - begin);
  };
  EXPECT_FALSE(frame_hashes(a).empty());
  EXPECT_EQ(frame_hashes(a), frame_hashes(b));
  const std::vector<cv::Mat> fa = DecodeAll(a / "left.mp4"), fb = DecodeAll(b / "left.mp4");
  ASSERT_FALSE(fa.empty());
  ASSERT_EQ(fa.size(), fb.size());
}

TEST(DiveTest, BlurFramesAreListedForBothCameras) {
  const fs::path& dir = TinyDive(0);
  SynthOptions o = SynthPresetOptions(SynthPreset::kTiny);
  o.duration_s = 1.5;
  o.seed = 42;
  const synth::Trajectory trajectory(o, 42);
  std::istringstream csv(ReadBytes(dir / "blur_frames.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "camera,frame,left_frame");
  std::vector<int> left, right;
  while (std::getline(csv, line)) {
    std::istringstream row(line);
    std::string camera, frame, left_frame;
    std::getline(row, camera, ',');
    std::getline(row, frame, ',');
    std::getline(row, left_frame, ',');
    if (camera == "left") {
      EXPECT_EQ(frame, left_frame);
      left.push_back(std::stoi(left_frame));
    } else {
      EXPECT_EQ(camera, "right");
      EXPECT_EQ(std::stoi(frame), std::stoi(left_frame) - o.right_offset_frames);
      right.push_back(std::stoi(left_frame));
    }
  }
  std::vector<int> expected;
  for (int i = 0; i < o.left_frame_count(); ++i) {
    if (trajectory.IsBlurred(i)) expected.push_back(i);
  }
  EXPECT_EQ(left, expected);
  EXPECT_EQ(right, expected);  // the stretch lies where both cameras record
  EXPECT_EQ(left.size(), static_cast<size_t>(o.blur.stretches * o.blur.stretch_frames));
  EXPECT_EQ(ReadBytes(dir / "offset_frames.txt"), std::to_string(o.right_offset_frames) + "\n");
}

TEST(DiveTest, GroundTruthReadsWithTheScorersReaders) {
  const fs::path& dir = TinyDive(0);
  const HeightGrid grid = ReadHeightGrid((dir / "scene.yaml").string());
  EXPECT_GT(grid.rows * grid.cols, 10000);
  float lo = 1e9f, hi = -1e9f;
  for (float z : grid.height_m) {
    lo = std::min(lo, z);
    hi = std::max(hi, z);
  }
  EXPECT_GT(hi - lo, 0.1f);  // relief, in metres
  const std::vector<GtPose> left = ReadGtPoses((dir / "gt_poses.csv").string());
  const std::vector<GtPose> right = ReadGtPoses((dir / "gt_poses_right.csv").string());
  ASSERT_EQ(left.size(), 45u);
  ASSERT_EQ(right.size(), 45u);
  const StereoCalibration calib = ReadStereoCalibration((dir / "calib.yaml").string());
  cv::Matx44d right_from_left = cv::Matx44d::eye();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) right_from_left(r, c) = calib.R(r, c);
    right_from_left(r, 3) = calib.T[r];
  }
  for (size_t i = 0; i < left.size(); ++i) {
    const cv::Matx44d expect = left[i].world_from_left * right_from_left.inv();
    EXPECT_LT(cv::norm(expect - right[i].world_from_left, cv::NORM_INF), 1e-9);
    EXPECT_NEAR(left[i].time_s, i / 30.0, 1e-12);
    // The camera flies about altitude_m above the seafloor.
    EXPECT_NEAR(left[i].world_from_left(2, 3), 2.0, 0.4);
  }
}

TEST(DiveTest, BlurredFramesAreSofterThanTheSameInstantsSharp) {
  // The same short dive twice, with the blur exposure and with (almost) none: same poses, same
  // noise, so only the integration over sub-frame poses differs.
  std::vector<cv::Mat> frames[2];
  std::vector<int> blurred;
  for (int k = 0; k < 2; ++k) {
    SynthOptions o = SynthPresetOptions(SynthPreset::kTiny);
    o.duration_s = 0.5;
    o.blur.stretch_frames = 6;
    o.blur.jerk_deg_per_s = 90;  // a hard jolt: blur of several pixels even at 320x240
    o.video.crf = 12;            // so that compression does not mask it
    o.audio.enabled = false;
    if (k == 1) o.blur.exposure_s = 1e-6;
    const fs::path dir = FreshDir(k == 0 ? "blur_on" : "blur_off");
    RenderDive(o, dir.string());
    frames[k] = DecodeAll(dir / "left.mp4");
    if (k == 0) {
      const synth::Trajectory trajectory(o, static_cast<uint64_t>(o.seed));
      for (int i = 0; i < o.left_frame_count(); ++i) {
        if (trajectory.IsBlurred(i)) blurred.push_back(i);
      }
    }
  }
  ASSERT_EQ(blurred.size(), 6u);
  ASSERT_EQ(frames[0].size(), frames[1].size());
  for (int i : blurred) {
    EXPECT_LT(Sharpness(frames[0][i]), 0.8 * Sharpness(frames[1][i])) << "frame " << i;
  }
}

// Ratio-test SIFT matches (OpenCV SIFT, ratio 0.8) between the left and right frames of one
// instant.
int RawSiftMatches(const fs::path& dir) {
  const std::vector<cv::Mat> left = DecodeAll(dir / "left.mp4"),
                             right = DecodeAll(dir / "right.mp4");
  EXPECT_FALSE(left.empty());
  EXPECT_FALSE(right.empty());
  if (left.empty() || right.empty()) return 0;
  cv::Mat gl, gr;
  cv::cvtColor(left[0], gl, cv::COLOR_BGR2GRAY);
  cv::cvtColor(right[0], gr, cv::COLOR_BGR2GRAY);
  cv::Ptr<cv::SIFT> sift = cv::SIFT::create();
  std::vector<cv::KeyPoint> kl, kr;
  cv::Mat dl, dr;
  sift->detectAndCompute(gl, cv::noArray(), kl, dl);
  sift->detectAndCompute(gr, cv::noArray(), kr, dr);
  if (dl.empty() || dr.empty()) return 0;
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_L2).knnMatch(dl, dr, knn, 2);
  int good = 0;
  for (const auto& m : knn) good += m.size() == 2 && m[0].distance < 0.8f * m[1].distance;
  return good;
}

TEST(DiveTest, TurbidKeepsUnderAThirdOfTheClearSiftMatches) {
  int matches[2];
  for (int k = 0; k < 2; ++k) {
    SynthOptions o = SynthPresetOptions(k == 0 ? SynthPreset::kClear : SynthPreset::kTurbid);
    o.duration_s = 0.1;  // three instants; left frame 0 and right frame 0 are the same one
    o.right_offset_frames = 0;
    o.blur.stretches = 0;
    o.audio.enabled = false;
    o.camera.width = 640;
    o.camera.height = 480;
    o.camera.principal_offset_px = {3, -2};
    o.camera.right_principal_offset_px = {-2.5, 1.5};
    o.seafloor.texel_m = 0.004;  // about the pixel footprint at 640 px
    o.seafloor.grid_spacing_m = 0.01;
    o.ground_truth.mesh_step_cells = 8;
    const fs::path dir = FreshDir(k == 0 ? "sift_clear" : "sift_turbid");
    RenderDive(o, dir.string());
    matches[k] = RawSiftMatches(dir);
  }
  EXPECT_GT(matches[0], 300) << "clear water must give SIFT plenty to match";
  EXPECT_LT(3 * matches[1], matches[0]) << "clear " << matches[0] << ", turbid " << matches[1];
}

TEST(DiveTest, PresetAndOverridesLoad) {
  const SynthOptions o = LoadSynthOptions("turbid", "", {"seed=5", "camera.width=640"});
  EXPECT_EQ(o.preset, "turbid");
  EXPECT_EQ(o.seed, 5);
  EXPECT_EQ(o.camera.width, 640);
  EXPECT_GT(o.water.snow_per_m3, SynthOptions{}.water.snow_per_m3);
  EXPECT_THROW(LoadSynthOptions("murky", "", {}), InputError);
  try {
    LoadSynthOptions("", "", {"camera.width=641"});
    FAIL() << "odd width accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera.width"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace reefmesh
