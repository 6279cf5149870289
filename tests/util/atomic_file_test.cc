#include "util/atomic_file.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_atomic_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// A temporary of a dead writer (kill -9 mid-write) goes; one of a live process, and every other
// file, stays.
TEST(AtomicFileTest, StaleTemporariesOfDeadWritersAreRemoved) {
  const fs::path dir = FreshDir("stale");
  fs::create_directories(dir / "pairs" / "3");
  // 99999999 is above Linux's largest pid (4194304): no such process.
  const fs::path dead = dir / "pairs" / "3" / ".tmp-99999999-0-points.ply";
  const fs::path live = dir / (".tmp-" + std::to_string(getpid()) + "-1-run.json");
  const std::vector<fs::path> kept = {live, dir / "pairs" / "3" / "row.json",
                                      dir / ".tmp-notapid-x.txt", dir / ".tmp-12"};
  for (const fs::path& p : kept) std::ofstream(p) << "x";
  std::ofstream(dead) << "partial";
  EXPECT_EQ(RemoveStaleTemporaries(dir.string()), 1);
  EXPECT_FALSE(fs::exists(dead));
  for (const fs::path& p : kept) EXPECT_TRUE(fs::exists(p)) << p;
  EXPECT_EQ(RemoveStaleTemporaries((dir / "missing").string()), 0);
}

TEST(AtomicFileTest, WritesAndLeavesNoTemporary) {
  const fs::path dir = FreshDir("ok");
  WriteTextAtomically((dir / "a.txt").string(), "hello");
  std::ifstream in(dir / "a.txt");
  std::stringstream ss;
  ss << in.rdbuf();
  EXPECT_EQ(ss.str(), "hello");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 1);
}

TEST(AtomicFileTest, FailedWriteKeepsOldFileAndRemovesTemporary) {
  const fs::path dir = FreshDir("fail");
  const std::string target = (dir / "b.png").string();
  WriteTextAtomically(target, "old");
  std::string seen_tmp;
  EXPECT_THROW(WriteAtomically(target,
                               [&](const std::string& tmp) {
                                 seen_tmp = tmp;
                                 std::ofstream(tmp) << "partial";
                                 throw ProcessingError("disk full");
                               }),
               ProcessingError);
  EXPECT_EQ(fs::path(seen_tmp).extension(), ".png");  // writers that pick formats by extension work
  EXPECT_FALSE(fs::exists(seen_tmp));
  std::ifstream in(target);
  std::string text;
  in >> text;
  EXPECT_EQ(text, "old");
}

TEST(AtomicFileTest, MissingDirectoryIsAProcessingErrorNamingThePath) {
  try {
    WriteTextAtomically("/nonexistent_dir_reefmesh/x.txt", "x");
    FAIL();
  } catch (const ProcessingError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent_dir_reefmesh/x.txt"), std::string::npos);
  }
}

}  // namespace
}  // namespace reefmesh
