#pragma once
// The three-dive folder of the batch tests (tests/cli/batch_cli_test.cc, batch_slurm_test.cc): one
// tiny synthetic dive rendered (`reefmesh synth --preset tiny`) and copied twice, the third copy's
// left video cut to a few hundred bytes; its manifest and a first batch run (two dives at once).
// Made once per build of reefmesh in REEFMESH_TEST_CACHE_DIR and shared by every test process;
// each process works on its own copy (CopySharedTree).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "run_cli_helpers.h"

namespace reefmesh::testing {
namespace fs = std::filesystem;

// The corrupt dive's left video keeps this many bytes: the MP4 header only, no frames.
inline constexpr uintmax_t kCorruptBytes = 300;
inline const char* const kDives[] = {"site1_dive1", "site1_dive2", "site1_dive3"};

// summary.csv as name -> column -> value.
inline std::map<std::string, std::map<std::string, std::string>> ReadSummary(const fs::path& csv) {
  std::istringstream in(Slurp(csv));
  auto fields = [](const std::string& line) {
    std::vector<std::string> out;
    std::string cell;
    bool quoted = false;
    for (size_t i = 0; i < line.size(); ++i) {
      const char c = line[i];
      if (quoted && c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        cell += '"';
        ++i;
      } else if (c == '"') {
        quoted = !quoted;
      } else if (c == ',' && !quoted) {
        out.push_back(cell);
        cell.clear();
      } else {
        cell += c;
      }
    }
    out.push_back(cell);
    return out;
  };
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = fields(line);
  std::map<std::string, std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    const std::vector<std::string> cells = fields(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header.size() && i < cells.size(); ++i) row[header[i]] = cells[i];
    rows[row["name"]] = row;
  }
  return rows;
}

inline size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// The commands that make the shared dive folder; part of the cache stamp.
inline const std::string kSynthArgs =
    "synth --preset tiny --seed 3 --duration 3 --set blur.stretches=0";
inline const std::string kFirstRunArgs = " --jobs 2 --threads 1";

// The executable's identity (size and modification time): a rebuilt reefmesh renders again.
inline std::string CacheStamp() {
  const auto mtime = fs::last_write_time(REEFMESH_BINARY).time_since_epoch().count();
  return kSynthArgs + kFirstRunArgs + " " + std::to_string(kCorruptBytes) + " " +
         std::to_string(fs::file_size(REEFMESH_BINARY)) + " " + std::to_string(mtime);
}

// Makes, once per build of reefmesh, the three-dive card, its manifest and the first batch run
// in REEFMESH_TEST_CACHE_DIR/tree, with the scan's and the run's output beside it. ctest runs
// every test case in its own process (some at once): the cache is made under an exclusive
// flock, so the dive is rendered once, not once per case.
inline void MakeSharedTree() {
  const fs::path cache = REEFMESH_TEST_CACHE_DIR;
  fs::create_directories(cache);
  const int lock = ::open((cache / "lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  ASSERT_GE(lock, 0);
  ::flock(lock, LOCK_EX);  // blocks while another test process makes the tree
  const std::string stamp = CacheStamp();
  if (!fs::exists(cache / "stamp") || Slurp(cache / "stamp") != stamp) {
    fs::remove_all(cache / "tree");
    fs::remove(cache / "stamp");
    const fs::path card = cache / "tree" / "card";
    const fs::path dive1 = card / "site1" / "dive1";
    fs::create_directories(card / "site1");
    const testing::CommandResult synth = RunReefmesh(kSynthArgs + " --out " + dive1.string());
    ASSERT_EQ(synth.code, 0) << synth.output;
    // One render, copied: the third copy's left video keeps its first bytes only.
    fs::copy(dive1, card / "site1" / "dive2", fs::copy_options::recursive);
    fs::copy(dive1, card / "site1" / "dive3", fs::copy_options::recursive);
    fs::resize_file(card / "site1" / "dive3" / "left.mp4", kCorruptBytes);
    const fs::path manifest = cache / "tree" / "dives.yaml";
    const testing::CommandResult scan =
        RunReefmesh("batch scan " + card.string() + " --out " + manifest.string());
    const testing::CommandResult run =
        RunReefmesh("batch run " + manifest.string() + " --out " +
                    (cache / "tree" / "out").string() + kFirstRunArgs);
    const nlohmann::json results = {{"scan", {{"code", scan.code}, {"output", scan.output}}},
                                    {"run", {{"code", run.code}, {"output", run.output}}}};
    std::ofstream(cache / "results.json") << results.dump();
    std::ofstream(cache / "stamp") << stamp;
  }
  ::close(lock);
}

// Copies the shared tree into `dir`: dir/dives.yaml, dir/out (the first run's outputs) and
// dir/card (paths in the manifest are relative, so the copy is a batch of its own).
inline void CopySharedTree(const fs::path& dir) {
  fs::create_directories(dir);
  const fs::path tree = fs::path(REEFMESH_TEST_CACHE_DIR) / "tree";
  fs::copy(tree / "dives.yaml", dir / "dives.yaml");
  fs::copy(tree / "out", dir / "out", fs::copy_options::recursive);
  // The cards are only read: hard links where the file system allows them.
  std::error_code ec;
  fs::copy(tree / "card", dir / "card",
           fs::copy_options::recursive | fs::copy_options::create_hard_links, ec);
  if (ec) {
    fs::remove_all(dir / "card");
    fs::copy(tree / "card", dir / "card", fs::copy_options::recursive);
  }
}

}  // namespace reefmesh::testing
