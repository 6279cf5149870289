// `reefmesh run` end to end on a tiny stereo dive with known geometry: a textured plane parallel
// to the image planes of a rectified rig (disparity 12 px, so depth = f * b / 12 = 1.25 m), the
// rig moving right and down. The videos are written with the FFmpeg libraries.
#include "run_command.h"

#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../sync/test_media.h"
#include "io/calibration.h"
#include "io/ply.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

constexpr int kWidth = 160, kHeight = 120, kFrames = 75, kDisparity = 12, kOffset = 3;
constexpr double kFocalPx = 150, kBaselineM = 0.1;

class RunDiveTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("run_" + std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    const cv::Mat texture = testing::RandomTexture(kWidth + 3 * kFrames + kDisparity + 3 * kOffset + 20,
                                                   kHeight + 2 * kFrames + 2 * kOffset + 20, 5, 2.0);
    std::vector<cv::Mat> left, right;
    for (int i = 0; i < kFrames; ++i) {
      // Left frame i shows instant i; right frame j shows instant j + kOffset.
      // The right camera sits to the right: its view of an instant is shifted by the disparity.
      left.push_back(texture(cv::Rect(3 * i, 2 * i, kWidth, kHeight)).clone());
      const int k = i + kOffset;
      right.push_back(texture(cv::Rect(3 * k + kDisparity, 2 * k, kWidth, kHeight)).clone());
    }
    testing::WriteTestVideo(Left(), left, {});
    testing::WriteTestVideo(Right(), right, {});
    StereoCalibration c;
    c.image_width = kWidth;
    c.image_height = kHeight;
    c.K1 = c.K2 = cv::Matx33d(kFocalPx, 0, 80, 0, kFocalPx, 60, 0, 0, 1);
    c.D1 = c.D2 = {0, 0, 0, 0, 0};
    c.T = cv::Vec3d(-kBaselineM, 0, 0);
    WriteStereoCalibration(Calib(), c);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string Left() const { return (dir_ / "left.mp4").string(); }
  std::string Right() const { return (dir_ / "right.mp4").string(); }
  std::string Calib() const { return (dir_ / "calib.yaml").string(); }
  RunCommandArgs Args(const std::string& out) const {
    return {{Left()}, {Right()}, Calib(), (dir_ / out).string(), std::nullopt};
  }
  static Config TinyConfig() {
    return LoadConfig("", {"select.analysis_width_px=160", "sync.max_offset_frames=8",
                           "sync.window_s=1.5", "sync.visual.features.sift.downscale=1",
                           "run.threads=2", "run.max_pairs_in_flight=2"});
  }
  static std::string Slurp(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  fs::path dir_;
};

TEST_F(RunDiveTest, ReconstructsEveryPairAtTheTrueDepth) {
  ASSERT_EQ(RunDive(Args("out"), TinyConfig()), RunStatus::kComplete);
  const fs::path out = dir_ / "out";
  const nlohmann::json run = nlohmann::json::parse(Slurp(out / "run.json"));
  EXPECT_EQ(run["status"], "complete");
  EXPECT_EQ(run["sync"]["offset_frames"], kOffset) << run["sync"].dump();
  const int pairs = run["counts"]["pairs"];
  EXPECT_GE(pairs, 3);
  std::istringstream csv(Slurp(out / "pairs.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("pair_index,left_frame,right_frame,left_time_s,", 0), 0u);
  int rows = 0;
  while (std::getline(csv, line)) {
    ++rows;
    EXPECT_NE(line.find(",ok,"), std::string::npos) << line;
  }
  EXPECT_EQ(rows, pairs);
  for (int i = 0; i < pairs; ++i) {
    const nlohmann::json row = nlohmann::json::parse(Slurp(out / "pairs" / std::to_string(i) / "row.json"));
    EXPECT_EQ(row["right_frame"].get<int>(), row["left_frame"].get<int>() - kOffset) << row.dump();
    const PlyData points = ReadPly((out / "pairs" / std::to_string(i) / "points.ply").string());
    ASSERT_GE(points.vertices.size(), 20u);
    std::vector<float> z;
    for (const PlyVertex& v : points.vertices) z.push_back(v.z);
    std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
    EXPECT_NEAR(z[z.size() / 2], kFocalPx * kBaselineM / kDisparity, 0.02) << "pair " << i;
  }
  EXPECT_GT(run["real_time_factor"].get<double>(), 0.0);
  EXPECT_GT(run["peak_rss_mb"].get<double>(), 0.0);
  EXPECT_TRUE(fs::exists(out / "run.log"));
}

TEST_F(RunDiveTest, RerunResumesAndGivesTheSameOutputs) {
  ASSERT_EQ(RunDive(Args("out"), TinyConfig()), RunStatus::kComplete);
  const fs::path out = dir_ / "out";
  const std::string first_csv = Slurp(out / "pairs.csv");
  // A run killed mid-way leaves some pairs unfinished: remove the last pair's marker.
  const int pairs = nlohmann::json::parse(Slurp(out / "run.json"))["counts"]["pairs"];
  fs::remove(out / "pairs" / std::to_string(pairs - 1) / "row.json");
  ASSERT_EQ(RunDive(Args("out"), TinyConfig()), RunStatus::kComplete);
  const nlohmann::json run = nlohmann::json::parse(Slurp(out / "run.json"));
  EXPECT_EQ(run["counts"]["resumed_pairs"].get<int>(), pairs - 1);
  EXPECT_EQ(Slurp(out / "pairs.csv"), first_csv);
}

TEST_F(RunDiveTest, FixedOffsetOverridesSync) {
  Config c = TinyConfig();
  c.sync.method = SyncMethod::kFixed;
  c.sync.fixed_offset_frames = kOffset;
  ASSERT_EQ(RunDive(Args("fixed"), c), RunStatus::kComplete);
  const nlohmann::json run = nlohmann::json::parse(Slurp(dir_ / "fixed" / "run.json"));
  EXPECT_EQ(run["sync"]["offset_frames"], kOffset);
}

TEST_F(RunDiveTest, BadInputsAreUserErrors) {
  RunCommandArgs args = Args("bad");
  args.left_chapters = {(dir_ / "missing.mp4").string()};
  EXPECT_THROW(RunDive(args, TinyConfig()), InputError);
  std::ofstream(dir_ / "empty.mp4").close();
  args.left_chapters = {(dir_ / "empty.mp4").string()};
  try {
    RunDive(args, TinyConfig());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("empty.mp4"), std::string::npos) << e.what();
  }
  StereoCalibration c = ReadStereoCalibration(Calib());
  c.image_width = 320;
  c.image_height = 240;
  WriteStereoCalibration((dir_ / "big.yaml").string(), c);
  args = Args("bad");
  args.calib_path = (dir_ / "big.yaml").string();
  try {
    RunDive(args, TinyConfig());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("320x240"), std::string::npos) << e.what();
  }
}

TEST_F(RunDiveTest, ExtractWritesSelectedPairsAsImages) {
  ExtractPairs(Args("extract"), TinyConfig(), /*rectified=*/true);
  const fs::path out = dir_ / "extract";
  EXPECT_TRUE(fs::exists(out / "pairs.csv"));
  EXPECT_TRUE(fs::exists(out / "pairs" / "0_left.png"));
  EXPECT_TRUE(fs::exists(out / "pairs" / "0_right.png"));
}

}  // namespace
}  // namespace reefmesh
