// Runs the reefmesh executable end to end: exit codes and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

struct CommandResult {
  int code;
  std::string output;  // stdout and stderr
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

const std::string kImage = std::string(REEFMESH_TEST_DATA_DIR) + "/euvp/1.jpg";
const std::string kGrey =
    std::string(REEFMESH_TEST_DATA_DIR) + "/clahe/inputs/uw_turbid_641x479.png";

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_cli_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(CliTest, HelpAndVersion) {
  CommandResult r = Reefmesh("--help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("enhance"), std::string::npos);
  r = Reefmesh("enhance --help");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("L*a*b*"), std::string::npos);  // says how colour is handled
  r = Reefmesh("--version");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.output.find("reefmesh "), std::string::npos);
  EXPECT_EQ(Reefmesh("").code, 2);  // a subcommand is required
}

TEST(CliTest, EnhanceWritesOutputMatchingTheLibrary) {
  const fs::path dir = FreshDir("ok");
  const std::string out = (dir / "out.png").string();
  const CommandResult r =
      Reefmesh("enhance --in " + kGrey + " --out " + out +
               " --distribution rayleigh --alpha 0.4 --tiles 8x8 --clip-limit 0.01");
  ASSERT_EQ(r.code, 0) << r.output;
  const cv::Mat written = cv::imread(out, cv::IMREAD_UNCHANGED);
  const cv::Mat ref =
      cv::imread(std::string(REEFMESH_TEST_DATA_DIR) +
                     "/clahe/outputs/c21_uw_turbid_641x479_ray_a0.4_cl0.01_t8x8_nb256_full.png",
                 cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(written.empty());
  EXPECT_EQ(cv::norm(written, ref, cv::NORM_INF), 0.0);
  // No temporary left beside the output.
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(CliTest, ColourImageKeepsThreeChannels) {
  const fs::path dir = FreshDir("colour");
  const CommandResult r = Reefmesh("enhance --in " + kImage + " --out " + (dir / "c.png").string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(cv::imread((dir / "c.png").string(), cv::IMREAD_UNCHANGED).channels(), 3);
}

TEST(CliTest, UserErrorsExitTwoAndNameTheProblem) {
  const fs::path dir = FreshDir("errors");
  const std::string out = " --out " + (dir / "o.png").string();
  CommandResult r = Reefmesh("enhance --in /nonexistent/in.png" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("/nonexistent/in.png"), std::string::npos) << r.output;

  const std::string garbage = (dir / "garbage.png").string();
  std::ofstream(garbage) << "this is not a png";
  r = Reefmesh("enhance --in " + garbage + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find(garbage), std::string::npos) << r.output;

  r = Reefmesh("enhance --in " + kGrey + out + " --clip-limit 1.5");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("clip_limit = 1.5"), std::string::npos) << r.output;

  r = Reefmesh("enhance --in " + kGrey + out + " --method sharpen");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("none|he|stretch|clahe"), std::string::npos) << r.output;

  r = Reefmesh("enhance --in " + kGrey + out + " --tiles 8y8");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--tiles 8y8"), std::string::npos) << r.output;

  r = Reefmesh("enhance --in " + kGrey + out + " --alpha abc");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("--alpha"), std::string::npos) << r.output;

  r = Reefmesh("enhance --in " + kGrey + out + " --set enhance.clahe.bins=3");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("enhance.clahe.bins"), std::string::npos) << r.output;

  r = Reefmesh("frobnicate --in " + kGrey);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("unknown command 'frobnicate'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("enhance"), std::string::npos) << r.output;  // the commands listed

  r = Reefmesh("enhance --in " + kGrey + " --out " + (dir / "o.unknownext").string());
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.output.find("unknownext"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(dir / "o.png"));
}

TEST(CliTest, FailedWriteExitsOneAndLeavesNoFile) {
  const fs::path dir = FreshDir("readonly");
  const fs::path target = dir / "missing_subdir" / "o.png";
  const CommandResult r = Reefmesh("enhance --in " + kGrey + " --out " + target.string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(target.string()), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(target));
}

}  // namespace
}  // namespace reefmesh
