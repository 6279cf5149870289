// `reefmesh pair` end to end: outputs, exit codes and messages.
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/calibration.h"
#include "io/ply.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

struct CommandResult {
  int code;
  std::string output;
};

CommandResult Reefmesh(const std::string& args) {
  FILE* pipe = popen((std::string(REEFMESH_BINARY) + " " + args + " 2>&1").c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

const std::string kVenus = std::string(REEFMESH_TEST_DATA_DIR) + "/middlebury/venus/";

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_pair_cli_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string WriteRig(const fs::path& dir, int width, int height) {
  StereoCalibration c;
  c.image_width = width;
  c.image_height = height;
  c.K1 = c.K2 = cv::Matx33d(800, 0, width / 2.0, 0, 800, height / 2.0, 0, 0, 1);
  c.D1 = c.D2 = {0, 0, 0, 0, 0};
  c.T = {-0.1, 0, 0};
  const std::string path = (dir / "calib.yaml").string();
  WriteStereoCalibration(path, c);
  return path;
}

nlohmann::json ReadJson(const fs::path& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

TEST(PairCliTest, CalibratedPairWritesPointsMeshMatchesAndStats) {
  const fs::path dir = FreshDir("ok");
  const std::string calib = WriteRig(dir, 434, 383);
  const fs::path out = dir / "out";
  const CommandResult r = Reefmesh("pair --left " + kVenus + "im2.ppm --right " + kVenus +
                                   "im6.ppm --calib " + calib + " --out " + out.string());
  ASSERT_EQ(r.code, 0) << r.output;
  const PlyData points = ReadPly((out / "points.ply").string());
  const PlyData mesh = ReadPly((out / "mesh.ply").string());
  EXPECT_GE(points.vertices.size(), 100u);
  EXPECT_EQ(mesh.vertices.size(), points.vertices.size());
  EXPECT_GT(mesh.faces.size(), points.vertices.size());
  EXPECT_TRUE(points.has_color);
  for (const PlyVertex& v : points.vertices) EXPECT_GT(v.z, 0.0f);
  const nlohmann::json stats = ReadJson(out / "stats.json");
  EXPECT_EQ(stats["status"], "ok");
  EXPECT_EQ(stats["points"]["valid"].get<size_t>(), points.vertices.size());
  EXPECT_GE(stats["matches"]["matched"].get<int>(), stats["matches"]["after_outlier_rule"].get<int>());
  EXPECT_EQ(stats["options"]["enhance"]["method"], "clahe");
  EXPECT_TRUE(stats["time_ms"].contains("detect"));
  // The total runs from reading the images to writing the outputs: it holds every stage.
  double stages_ms = 0;
  for (const char* k : {"read", "enhance", "detect", "match", "filter", "propagate", "smooth",
                        "triangulate", "mesh", "write"})
    stages_ms += stats["time_ms"][k].get<double>();
  EXPECT_GE(stats["time_ms"]["total"].get<double>(), stages_ms);
  EXPECT_FALSE(stats["software"]["version"].get<std::string>().empty());
  EXPECT_FALSE(cv::imread((out / "matches.png").string()).empty());
}

TEST(PairCliTest, WithoutCalibrationWritesMatchesAndStatsOnly) {
  const fs::path out = FreshDir("nocalib") / "out";
  const CommandResult r = Reefmesh("pair --left " + kVenus + "im2.ppm --right " + kVenus +
                                   "im6.ppm --out " + out.string() + " --enhance none");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("calibration"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(out / "matches.png"));
  EXPECT_TRUE(fs::exists(out / "stats.json"));
  EXPECT_FALSE(fs::exists(out / "points.ply"));
  EXPECT_EQ(ReadJson(out / "stats.json")["status"], "uncalibrated");
}

TEST(PairCliTest, ImageSizeDifferentFromCalibrationIsAUserError) {
  const fs::path dir = FreshDir("size");
  const std::string calib = WriteRig(dir, 640, 480);
  const CommandResult r = Reefmesh("pair --left " + kVenus + "im2.ppm --right " + kVenus +
                                   "im6.ppm --calib " + calib + " --out " + (dir / "o").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("434x383"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("640x480"), std::string::npos) << r.output;
}

TEST(PairCliTest, NoMatchGivesZerosAndNonZeroExit) {
  const fs::path dir = FreshDir("flat");
  const cv::Mat flat(240, 320, CV_8UC3, cv::Scalar(50, 90, 70));
  cv::imwrite((dir / "l.png").string(), flat);
  cv::imwrite((dir / "r.png").string(), flat);
  const std::string calib = WriteRig(dir, 320, 240);
  const CommandResult r = Reefmesh("pair --left " + (dir / "l.png").string() + " --right " +
                                   (dir / "r.png").string() + " --calib " + calib + " --out " +
                                   (dir / "o").string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("no match"), std::string::npos) << r.output;
  const nlohmann::json stats = ReadJson(dir / "o" / "stats.json");
  EXPECT_EQ(stats["status"], "no_matches");
  EXPECT_EQ(stats["points"]["valid"], 0);
  EXPECT_EQ(stats["matches"]["matched"], 0);
}

TEST(PairCliTest, BadInputsAreUserErrors) {
  const fs::path dir = FreshDir("bad");
  CommandResult r = Reefmesh("pair --left /nonexistent.png --right " + kVenus + "im6.ppm --out " +
                             (dir / "o").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("/nonexistent.png"), std::string::npos);
  std::ofstream(dir / "broken.yaml") << "%YAML:1.0\nimage_width: 434\n";
  r = Reefmesh("pair --left " + kVenus + "im2.ppm --right " + kVenus + "im6.ppm --calib " +
               (dir / "broken.yaml").string() + " --out " + (dir / "o").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("broken.yaml"), std::string::npos) << r.output;
  r = Reefmesh("pair --left " + kVenus + "im2.ppm --right " + kVenus + "im6.ppm --out " +
               (dir / "o").string() + " --features surf");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("sift|orb|akaze|brisk"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace reefmesh
