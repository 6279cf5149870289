// `reefmesh calibrate` through the executable: exit codes and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <filesystem>

#include "io/calibration.h"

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

const std::string kData = REEFMESH_TEST_DATA_DIR;
const std::string kSamplePair =
    " --left '" + kData + "/chessboard/left*.jpg' --right '" + kData + "/chessboard/right*.jpg'";

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_calibrate_cli_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

TEST(CalibrateCliTest, CalibratesTheSampleSet) {
  const fs::path dir = FreshDir("ok");
  const std::string out = (dir / "calib.yaml").string();
  const CommandResult r =
      Reefmesh("calibrate" + kSamplePair + " --board 9x6 --square 0.025 --out " + out);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NEAR(ReadStereoCalibration(out).baseline_m(), 0.0836, 0.02 * 0.0836);
  // The written file drives `pair` as it is, with no conversion.
  const fs::path pair_dir = dir / "pair";
  const CommandResult p =
      Reefmesh("pair --left " + kData + "/chessboard/left01.jpg --right " + kData +
               "/chessboard/right01.jpg --calib " + out + " --out " + pair_dir.string());
  ASSERT_EQ(p.code, 0) << p.output;
  EXPECT_TRUE(fs::exists(pair_dir / "points.ply"));
}

TEST(CalibrateCliTest, ImportsMatlab) {
  const fs::path dir = FreshDir("matlab");
  const std::string out = (dir / "calib.yaml").string();
  const CommandResult r =
      Reefmesh("calibrate --import-matlab " + kData + "/matlab/stereo_params_k.mat --out " + out);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_DOUBLE_EQ(ReadStereoCalibration(out).K2(1, 1), 1405.75);
}

TEST(CalibrateCliTest, UserErrorsExitTwoAndNameTheProblem) {
  const fs::path dir = FreshDir("errors");
  const std::string out = " --out " + (dir / "calib.yaml").string();
  struct Case {
    std::string args, message;
  };
  const Case cases[] = {
      {kSamplePair + " --board 9by6 --square 0.025" + out, "--board 9by6"},
      {kSamplePair + " --board 9x6" + out, "--square is required"},
      {kSamplePair + " --board 9x6 --square -1" + out, "board.square_m = -1"},
      {kSamplePair + " --board 9x6 --square 0.025 --distortion fisheye" + out, "solver.distortion"},
      // The wrong board: found nowhere, and the message says so per camera.
      {kSamplePair + " --board 7x5 --square 0.025" + out, "found in both images of only 0 of 13"},
      {" --import-matlab " + kData + "/matlab/stereo_params.mat --board 9x6" + out,
       "--board cannot be combined"},
      {" --import-matlab " + kData + "/matlab/missing.mat" + out, "no such MAT-file"},
  };
  for (const Case& c : cases) {
    const CommandResult r = Reefmesh("calibrate" + c.args);
    EXPECT_EQ(r.code, 2) << c.args << "\n" << r.output;
    EXPECT_NE(r.output.find(c.message), std::string::npos) << c.args << "\n" << r.output;
  }
  EXPECT_FALSE(fs::exists(dir / "calib.yaml"));
}

}  // namespace
}  // namespace reefmesh
