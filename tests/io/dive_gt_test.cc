#include "io/dive_gt.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

class DiveGtTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("reefmesh_dive_gt_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::string Write(const std::string& name, const std::string& text) const {
    std::ofstream(Path(name), std::ios::binary) << text;
    return Path(name);
  }
  // Expects an InputError whose message contains every one of `parts`.
  template <typename F>
  static void ExpectInputError(F&& f, std::initializer_list<std::string> parts) {
    try {
      f();
      ADD_FAILURE() << "no InputError";
    } catch (const InputError& e) {
      for (const std::string& p : parts)
        EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
    }
  }
  fs::path dir_;
};

HeightGrid SmallGrid() {
  HeightGrid g;
  g.rows = 3;
  g.cols = 4;
  g.origin_x_m = -1.5;
  g.origin_y_m = 2.25;
  g.spacing_m = 0.125;
  for (int i = 0; i < 12; ++i) g.height_m.push_back(0.1f * i - 0.3f);
  return g;
}

TEST_F(DiveGtTest, HeightGridRoundTrip) {
  const HeightGrid g = SmallGrid();
  WriteHeightGrid(Path("scene.yaml"), Path("gt_height.f32"), g);
  EXPECT_EQ(fs::file_size(Path("gt_height.f32")), 12u * 4);
  const HeightGrid r = ReadHeightGrid(Path("scene.yaml"));
  EXPECT_EQ(r.rows, 3);
  EXPECT_EQ(r.cols, 4);
  EXPECT_EQ(r.origin_x_m, -1.5);
  EXPECT_EQ(r.origin_y_m, 2.25);
  EXPECT_EQ(r.spacing_m, 0.125);
  EXPECT_EQ(r.height_m, g.height_m);
  EXPECT_FLOAT_EQ(r.at(2, 1), 0.1f * 9 - 0.3f);  // row-major
}

TEST_F(DiveGtTest, HeightGridIgnoresOtherSceneKeys) {
  const HeightGrid g = SmallGrid();
  WriteHeightGrid(Path("tmp.yaml"), Path("h.f32"), g);
  Write("scene.yaml",
        "seed: 7\nrenderer: {turbidity: 0.3}\nheight_grid: {file: h.f32, rows: 3, cols: 4, "
        "origin_x_m: -1.5, origin_y_m: 2.25, spacing_m: 0.125}\n");
  EXPECT_EQ(ReadHeightGrid(Path("scene.yaml")).height_m, g.height_m);
}

TEST_F(DiveGtTest, HeightGridErrorsNameFileAndKey) {
  const HeightGrid g = SmallGrid();
  WriteHeightGrid(Path("scene.yaml"), Path("h.f32"), g);
  ExpectInputError([&] { ReadHeightGrid(Path("missing.yaml")); }, {"missing.yaml"});
  Write("a.yaml", "height_grid: {file: h.f32, rows: 3, cols: 4, origin_x_m: 0, origin_y_m: 0}\n");
  ExpectInputError([&] { ReadHeightGrid(Path("a.yaml")); }, {"a.yaml", "spacing_m"});
  Write("b.yaml",
        "height_grid: {file: h.f32, rows: 4, cols: 4, origin_x_m: 0, origin_y_m: 0, spacing_m: "
        "0.1}\n");
  ExpectInputError([&] { ReadHeightGrid(Path("b.yaml")); }, {"h.f32", "48 bytes", "64"});
  Write("c.yaml",
        "height_grid: {file: h.f32, rows: 3, cols: 4, origin_x_m: 0, origin_y_m: 0, spacing_m: "
        "-1}\n");
  ExpectInputError([&] { ReadHeightGrid(Path("c.yaml")); }, {"spacing_m = -1"});
  Write("d.yaml",
        "height_grid: {file: nope.f32, rows: 3, cols: 4, origin_x_m: 0, origin_y_m: 0, spacing_m: "
        "1}\n");
  ExpectInputError([&] { ReadHeightGrid(Path("d.yaml")); }, {"nope.f32"});
  Write("e.yaml", "other: 1\n");
  ExpectInputError([&] { ReadHeightGrid(Path("e.yaml")); }, {"e.yaml", "height_grid"});
  Write("f.yaml",
        "height_grid: {file: h.f32, rows: 1, cols: 12, origin_x_m: 0, origin_y_m: 0, spacing_m: "
        "1}\n");
  ExpectInputError([&] { ReadHeightGrid(Path("f.yaml")); }, {"rows = 1"});
}

cv::Matx44d SomePose(double angle, double tx) {
  const double c = std::cos(angle), s = std::sin(angle);
  return cv::Matx44d(c, -s, 0, tx, s, c, 0, 0.5, 0, 0, 1, -1.25, 0, 0, 0, 1);
}

TEST_F(DiveGtTest, GtPosesRoundTripSortedByFrame) {
  std::vector<GtPose> poses = {{3, 0.1, SomePose(0.3, 1)}, {0, 0.0, SomePose(-0.2, 2)}};
  WriteGtPoses(Path("gt_poses.csv"), poses);
  const std::vector<GtPose> r = ReadGtPoses(Path("gt_poses.csv"));
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].left_frame, 0);
  EXPECT_EQ(r[1].left_frame, 3);
  EXPECT_EQ(r[1].time_s, 0.1);
  EXPECT_EQ(cv::norm(r[1].world_from_left - poses[0].world_from_left, cv::NORM_INF), 0.0);
}

TEST_F(DiveGtTest, GtPosesErrorsNameLine) {
  const std::string header =
      "left_frame,time_s,T00,T01,T02,T03,T10,T11,T12,T13,T20,T21,T22,T23,T30,T31,T32,T33\n";
  const std::string identity = "1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1";
  ExpectInputError([&] { ReadGtPoses(Write("a.csv", "frame,t\n0,0\n")); }, {"a.csv:1", "header"});
  ExpectInputError([&] { ReadGtPoses(Write("b.csv", header + "0,0," + identity + ",5\n")); },
                   {"b.csv:2", "19 columns"});
  ExpectInputError(
      [&] { ReadGtPoses(Write("c.csv", header + "0,0,2,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1\n")); },
      {"c.csv:2", "not a rotation"});
  ExpectInputError(
      [&] { ReadGtPoses(Write("d.csv", header + "0,0," + identity + "\n0,0," + identity + "\n")); },
      {"d.csv:3", "twice"});
  ExpectInputError([&] { ReadGtPoses(Write("e.csv", header + "0,abc," + identity + "\n")); },
                   {"e.csv:2", "time_s = abc"});
  ExpectInputError([&] { ReadGtPoses(Write("f.csv", header)); }, {"f.csv", "no poses"});
  ExpectInputError(
      [&] { ReadGtPoses(Write("g.csv", header + "0,0,1,0,0,0,0,1,0,0,0,0,1,0,0,0,1,1\n")); },
      {"g.csv:2", "bottom row"});
}

TEST_F(DiveGtTest, QuaternionRoundTrip) {
  const cv::Matx33d R = SomePose(2.9, 0).get_minor<3, 3>(0, 0);
  const cv::Vec4d q = QuaternionFromRotation(R);
  EXPECT_GE(q[3], 0);
  EXPECT_NEAR(cv::norm(q), 1.0, 1e-15);
  EXPECT_LT(cv::norm(RotationFromQuaternion(q[0], q[1], q[2], q[3]) - R, cv::NORM_INF), 1e-14);
  // 90 degrees about z: x -> y.
  const cv::Matx33d Rz = RotationFromQuaternion(0, 0, std::sqrt(0.5), std::sqrt(0.5));
  EXPECT_NEAR(Rz(1, 0), 1.0, 1e-15);
  EXPECT_NEAR(Rz(0, 1), -1.0, 1e-15);
}

TEST_F(DiveGtTest, TrajectoryNineColumnRoundTrip) {
  std::vector<TrajectoryPose> poses(2);
  poses[0].left_frame = 5;
  poses[0].timestamp_s = 5 / 30.0;
  poses[1].left_frame = 9;
  poses[1].timestamp_s = 0.3;
  poses[1].recon_from_left = SomePose(0.7, -0.25);
  WriteTrajectory(Path("t.txt"), poses);
  const std::vector<TrajectoryPose> r = ReadTrajectory(Path("t.txt"));
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(*r[0].left_frame, 5);
  EXPECT_EQ(*r[0].timestamp_s, 5 / 30.0);
  EXPECT_EQ(*r[1].left_frame, 9);
  EXPECT_LT(cv::norm(r[1].recon_from_left - poses[1].recon_from_left, cv::NORM_INF), 1e-14);
}

TEST_F(DiveGtTest, TumFirstColumnIntegerIsFrameDecimalIsTimestamp) {
  const std::vector<TrajectoryPose> r = ReadTrajectory(
      Write("t.txt",
            "# comment line\n\n12 1 2 3 0 0 0 2   # unnormalised quaternion\n0.4 0 0 0 0 0 0 1\n"
            "1e-1 0 0 0 0 0 0 1\n"));
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(*r[0].left_frame, 12);
  EXPECT_FALSE(r[0].timestamp_s);
  EXPECT_EQ(r[0].recon_from_left(1, 3), 2.0);
  EXPECT_EQ(r[0].recon_from_left(0, 0), 1.0);
  EXPECT_FALSE(r[1].left_frame);
  EXPECT_EQ(*r[1].timestamp_s, 0.4);
  EXPECT_EQ(*r[2].timestamp_s, 0.1);
}

TEST_F(DiveGtTest, TrajectoryErrorsNameLine) {
  ExpectInputError([&] { ReadTrajectory(Write("a.txt", "0 0 0 0 0 0 0 0 1\n1 2 3\n")); },
                   {"a.txt:2", "3 columns"});
  ExpectInputError([&] { ReadTrajectory(Write("b.txt", "0.5 0 0 0 0 0 0 1 0\n")); },
                   {"b.txt:1", "left_frame_index = 0.5"});
  ExpectInputError([&] { ReadTrajectory(Write("c.txt", "-3 0 0 0 0 0 0 1\n")); },
                   {"c.txt:1", "-3"});
  ExpectInputError([&] { ReadTrajectory(Write("d.txt", "0 0 0 0 0 0 0 0\n")); },
                   {"d.txt:1", "quaternion"});
  ExpectInputError([&] { ReadTrajectory(Write("e.txt", "0 0 x 0 0 0 0 1\n")); },
                   {"e.txt:1", "'x'"});
  ExpectInputError([&] { ReadTrajectory(Write("f.txt", "# nothing\n")); }, {"f.txt", "no poses"});
  ExpectInputError([&] { ReadTrajectory(Path("none.txt")); }, {"none.txt"});
}

}  // namespace
}  // namespace reefmesh
