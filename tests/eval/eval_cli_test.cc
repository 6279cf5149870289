// `reefmesh eval` end to end: exit codes, summary and eval.json.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "synthetic_dive.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

struct CommandResult {
  int code;
  std::string output;
};

CommandResult Reefmesh(const std::string& args) {
  const std::string cmd = std::string(REEFMESH_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

TEST(EvalCliTest, ScoresAndWritesJson) {
  const testing::SyntheticDive dive = testing::MakeSyntheticDive("cli");
  const std::string mesh = (dive.dir / "recon.ply").string();
  testing::WriteReconstruction(mesh, testing::SampleSurface(dive.grid, 0.01, 0.002),
                               testing::TrueWorldFromLeft(0).inverse());
  const std::string out = (dive.dir / "eval.json").string();
  const std::string base = "eval --gt " + dive.dir.string() + " --mesh " + mesh + " --out " + out;
  CommandResult r = Reefmesh(base + " --set eval.icp.max_iterations=5");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("accuracy"), std::string::npos) << r.output;
  nlohmann::json j = nlohmann::json::parse(std::ifstream(out));
  EXPECT_EQ(j["align"], "none");
  EXPECT_EQ(j["options"]["icp"]["max_iterations"], 5);
  EXPECT_NEAR(j["accuracy"]["median_mm"].get<double>(), 2.0, 0.2);

  // The coverage map: one pixel per completeness cell, green where covered.
  const std::string coverage = (dive.dir / "coverage.png").string();
  r = Reefmesh(base + " --coverage " + coverage);
  ASSERT_EQ(r.code, 0) << r.output;
  const cv::Mat map = cv::imread(coverage, cv::IMREAD_COLOR);
  ASSERT_FALSE(map.empty());
  j = nlohmann::json::parse(std::ifstream(out));
  int green = 0;
  for (int y = 0; y < map.rows; ++y)
    for (int x = 0; x < map.cols; ++x) green += map.at<cv::Vec3b>(y, x) == cv::Vec3b(0, 190, 0);
  EXPECT_EQ(map.total(), j["completeness"]["total_cells"].get<size_t>());
  EXPECT_EQ(green, j["completeness"]["covered_cells"].get<int>());

  // ICP moves the 2 mm offset away.
  r = Reefmesh(base + " --align icp");
  ASSERT_EQ(r.code, 0) << r.output;
  j = nlohmann::json::parse(std::ifstream(out));
  EXPECT_EQ(j["align"], "icp");
  EXPECT_TRUE(j["icp"]["converged"].get<bool>());
  EXPECT_LT(j["accuracy"]["median_mm"].get<double>(), 0.1);

  r = Reefmesh(base + " --align best");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("none|icp"), std::string::npos) << r.output;
  r = Reefmesh("eval --gt " + (dive.dir / "nope").string() + " --mesh " + mesh + " --out " + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("nope"), std::string::npos) << r.output;
  r = Reefmesh(base + " --set eval.completeness.coverage_radius_m=-1");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("eval.completeness.coverage_radius_m = -1"), std::string::npos)
      << r.output;
  fs::remove_all(dive.dir);
}

}  // namespace
}  // namespace reefmesh
