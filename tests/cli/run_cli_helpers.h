#pragma once
// Helpers for tests that run the `reefmesh` executable as a subprocess (REEFMESH_BINARY, set by
// reefmesh_test in tests/CMakeLists.txt): run to completion, start in the background and signal,
// wait for a file, and compare the outputs of two `reefmesh run` output folders.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace reefmesh::testing {

struct CommandResult {
  int code = -1;       // exit code; -1 when killed by a signal
  std::string output;  // stdout and stderr
};

// Runs `env_prefix reefmesh args` through the shell (env_prefix: "NAME=value ..." or empty).
inline CommandResult RunReefmesh(const std::string& args, const std::string& env_prefix = "") {
  const std::string cmd = env_prefix + " " + std::string(REEFMESH_BINARY) + " " + args + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) return {};
  std::string out;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) out.append(buf.data(), n);
  const int status = pclose(pipe);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

// Starts `reefmesh args...` in the background with extra environment variables ("NAME=value"),
// stdout and stderr to log_path. Returns its pid (for kill and WaitForExit).
inline pid_t StartReefmesh(const std::vector<std::string>& args, const std::string& log_path,
                           const std::vector<std::string>& env = {}) {
  const pid_t pid = fork();
  if (pid != 0) return pid;
  // Child: only async-signal-safe work before exec, as the parent may have threads.
  FILE* log = std::fopen(log_path.c_str(), "w");
  if (log) {
    dup2(fileno(log), 1);
    dup2(fileno(log), 2);
  }
  for (const std::string& e : env) putenv(const_cast<char*>(e.c_str()));
  std::vector<char*> argv = {const_cast<char*>(REEFMESH_BINARY)};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execv(REEFMESH_BINARY, argv.data());
  _exit(127);
}

struct ExitStatus {
  bool exited = false;  // exited normally (else killed by term_signal)
  int code = -1;
  int term_signal = 0;
};

inline ExitStatus WaitForExit(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  ExitStatus s;
  s.exited = WIFEXITED(status);
  if (s.exited) s.code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) s.term_signal = WTERMSIG(status);
  return s;
}

// Polls for `path` every 10 ms for at most timeout_s (a bounded wait, not a timing).
inline bool WaitForFile(const std::filesystem::path& path, double timeout_s = 120) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (!std::filesystem::exists(path)) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return true;
}

inline std::string Slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline nlohmann::json ReadJson(const std::filesystem::path& p) {
  std::ifstream in(p);
  return nlohmann::json::parse(in);
}

// `reefmesh eval` of the mesh and trajectory in run output `out` against synthetic dive `dive`;
// returns eval.json (written into `out`).
inline nlohmann::json EvalRunOutputs(const std::filesystem::path& dive,
                                     const std::filesystem::path& out) {
  const CommandResult r = RunReefmesh(
      "eval --gt " + dive.string() + " --mesh " + (out / "mesh.ply").string() + " --trajectory " +
      (out / "trajectory.txt").string() + " --out " + (out / "eval.json").string());
  EXPECT_EQ(r.code, 0) << r.output;
  return ReadJson(out / "eval.json");
}

// Lines of pairs.csv after the header, without columns whose name ends in _ms or _s_wall
// (timings may differ between runs; pairs.csv has none today).
inline std::vector<std::string> PairsCsvRowsWithoutTimings(const std::filesystem::path& csv) {
  std::istringstream in(Slurp(csv));
  std::string line;
  std::getline(in, line);
  std::vector<bool> keep;
  std::stringstream header(line);
  for (std::string name; std::getline(header, name, ',');) {
    const bool timing = (name.size() > 3 && name.compare(name.size() - 3, 3, "_ms") == 0) ||
                        name.find("wall") != std::string::npos;
    keep.push_back(!timing);
  }
  std::vector<std::string> rows;
  while (std::getline(in, line)) {
    std::stringstream fields(line);
    std::string row, field;
    for (size_t i = 0; std::getline(fields, field, ','); ++i) {
      if (i >= keep.size() || keep[i]) row += field + ",";
    }
    rows.push_back(row);
  }
  return rows;
}

// TUM-like trajectory lines "left_frame t tx ty tz qx qy qz qw" (comments skipped).
inline std::vector<std::vector<double>> ReadTrajectory(const std::filesystem::path& path) {
  std::istringstream in(Slurp(path));
  std::vector<std::vector<double>> poses;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    std::vector<double> v;
    for (double x; fields >> x;) v.push_back(x);
    poses.push_back(v);
  }
  return poses;
}

// Vertex count from a PLY header ("element vertex N"), -1 when missing.
inline long long PlyVertexCount(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  for (std::string line; std::getline(in, line) && line.rfind("end_header", 0) != 0;) {
    if (line.rfind("element vertex ", 0) == 0) return std::stoll(line.substr(15));
  }
  return -1;
}

// The outputs that a resumed run must share with an uninterrupted one (issue 6): the same
// pairs.csv rows (frames, statuses, counts; timings ignored) and, whenever the uninterrupted run
// wrote them, trajectory.txt poses within 0.1 mm (same frames, rotations within 1e-6) and
// mesh.ply vertex counts within 1%. Timings and logs may differ.
inline void ExpectSameRunOutputs(const std::filesystem::path& uninterrupted,
                                 const std::filesystem::path& resumed) {
  namespace fs = std::filesystem;
  ASSERT_TRUE(fs::exists(uninterrupted / "pairs.csv"));
  ASSERT_TRUE(fs::exists(resumed / "pairs.csv"));
  EXPECT_EQ(PairsCsvRowsWithoutTimings(resumed / "pairs.csv"),
            PairsCsvRowsWithoutTimings(uninterrupted / "pairs.csv"));
  if (fs::exists(uninterrupted / "trajectory.txt")) {
    ASSERT_TRUE(fs::exists(resumed / "trajectory.txt"));
    const auto a = ReadTrajectory(uninterrupted / "trajectory.txt");
    const auto b = ReadTrajectory(resumed / "trajectory.txt");
    ASSERT_EQ(a.size(), b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      ASSERT_EQ(a[i].size(), 9u) << "trajectory line " << i;
      ASSERT_EQ(b[i].size(), 9u) << "trajectory line " << i;
      EXPECT_EQ(a[i][0], b[i][0]) << "trajectory line " << i;  // left frame index
      const double dist_m = std::hypot(a[i][2] - b[i][2], a[i][3] - b[i][3], a[i][4] - b[i][4]);
      EXPECT_LE(dist_m, 1e-4) << "trajectory line " << i;
      // q and -q are the same rotation.
      const double dot =
          a[i][5] * b[i][5] + a[i][6] * b[i][6] + a[i][7] * b[i][7] + a[i][8] * b[i][8];
      EXPECT_NEAR(std::abs(dot), 1.0, 1e-6) << "trajectory line " << i;
    }
  }
  if (fs::exists(uninterrupted / "mesh.ply")) {
    ASSERT_TRUE(fs::exists(resumed / "mesh.ply"));
    const long long a = PlyVertexCount(uninterrupted / "mesh.ply");
    const long long b = PlyVertexCount(resumed / "mesh.ply");
    ASSERT_GT(a, 0);
    EXPECT_LE(std::abs(a - b), 0.01 * a) << "mesh.ply vertices " << a << " vs " << b;
  }
}

}  // namespace reefmesh::testing
