// `reefmesh batch scan|run|summary` as a user runs them (the executable as a subprocess), on a
// folder of three tiny synthetic dives: one rendered (`reefmesh synth --preset tiny`) and copied
// twice, the third copy's left video cut to a few hundred bytes. The dives, their manifest and a
// first batch run (two dives at once) are made once per build and shared by every test process
// (MakeSharedTree); each process works on its own copy.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/file.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "batch/manifest.h"
#include "batch_cli_tree.h"
#include "run_cli_helpers.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using testing::CopySharedTree;
using testing::Count;
using testing::kDives;
using testing::MakeSharedTree;
using testing::ReadJson;
using testing::ReadSummary;
using testing::RunReefmesh;
using testing::Slurp;

const std::string kSlowRenames = "REEFMESH_TEST_RENAME_DELAY_MS=250";

fs::path SuiteDir() {
  return fs::temp_directory_path() / ("reefmesh_batch_cli_" + std::to_string(getpid()));
}
fs::path Card() { return SuiteDir() / "card"; }
fs::path ManifestPath() { return SuiteDir() / "dives.yaml"; }
fs::path Out() { return SuiteDir() / "out"; }

std::vector<std::string> Split(const std::string& args) {
  std::vector<std::string> out;
  std::istringstream in(args);
  for (std::string a; in >> a;) out.push_back(a);
  return out;
}

// Starts `reefmesh args` as the leader of a new process group (so that the test can kill the
// batch together with its dives), output to log_path.
pid_t StartInOwnProcessGroup(const std::vector<std::string>& args, const fs::path& log_path,
                             const std::vector<std::string>& env) {
  const pid_t pid = fork();
  if (pid == 0) {
    setpgid(0, 0);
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
  setpgid(pid, pid);  // also in the parent: whichever runs first, the group exists before a kill
  return pid;
}

// Blocks until no process holds the dive's lock (killed dives release it when they are gone).
void WaitUntilUnlocked(const fs::path& dive_out) {
  const int fd = ::open((dive_out / "batch.lock").c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  ::flock(fd, LOCK_EX);
  ::close(fd);
}

int FinishedPairs(const fs::path& dive_out) {
  int n = 0;
  if (!fs::exists(dive_out / "pairs")) return 0;
  for (const auto& e : fs::directory_iterator(dive_out / "pairs"))
    n += fs::exists(e.path() / "row.json");
  return n;
}

class BatchCliTest : public ::testing::Test {
 protected:
  // Each test process works on its own copy of the shared tree (paths in the manifest are
  // relative, so the copy is a batch of its own).
  static void SetUpTestSuite() {
    MakeSharedTree();
    fs::remove_all(SuiteDir());
    CopySharedTree(SuiteDir());
    const nlohmann::json results = ReadJson(fs::path(REEFMESH_TEST_CACHE_DIR) / "results.json");
    scan_ = new testing::CommandResult{results["scan"]["code"], results["scan"]["output"]};
    first_run_ = new testing::CommandResult{results["run"]["code"], results["run"]["output"]};
  }
  static void TearDownTestSuite() {
    fs::remove_all(SuiteDir());
    delete scan_;
    delete first_run_;
  }

  static testing::CommandResult* scan_;
  static testing::CommandResult* first_run_;
};
testing::CommandResult* BatchCliTest::scan_ = nullptr;
testing::CommandResult* BatchCliTest::first_run_ = nullptr;

TEST_F(BatchCliTest, ScanFindsTheThreeDivesWithCalibrationAndGroundTruth) {
  ASSERT_EQ(scan_->code, 0) << scan_->output;
  EXPECT_NE(scan_->output.find("scan: 3 dives, 0 unmatched"), std::string::npos) << scan_->output;
  const Manifest m = ReadManifest(ManifestPath());
  ASSERT_EQ(m.dives.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const DiveEntry& d = m.dives[i];
    const fs::path folder = Card() / "site1" / ("dive" + std::to_string(i + 1));
    EXPECT_EQ(d.name, kDives[i]);
    EXPECT_EQ(d.left, (std::vector<fs::path>{folder / "left.mp4"}));
    EXPECT_EQ(d.right, (std::vector<fs::path>{folder / "right.mp4"}));
    EXPECT_EQ(d.calib, folder / "calib.yaml");
    EXPECT_EQ(d.gt, folder);
    EXPECT_TRUE(d.warnings.empty());
  }
  EXPECT_TRUE(m.unmatched.empty());
  // Paths relative to the manifest's folder.
  EXPECT_NE(Slurp(ManifestPath()).find("card/site1/dive1/left.mp4"), std::string::npos);
  EXPECT_EQ(Slurp(ManifestPath()).find(REEFMESH_TEST_CACHE_DIR), std::string::npos);
}

TEST_F(BatchCliTest, RunFinishesTwoDivesMarksTheCorruptOneFailedAndExitsNonZero) {
  EXPECT_EQ(first_run_->code, 1) << first_run_->output;
  EXPECT_NE(first_run_->output.find(
                "batch: 2 done, 1 failed, 0 partial, 0 pending of 3 dives; 3 started"),
            std::string::npos)
      << first_run_->output;
  for (const char* name : {"site1_dive1", "site1_dive2"}) {
    const fs::path dir = Out() / name;
    EXPECT_EQ(ReadJson(dir / "run.json")["status"], "complete") << name;
    EXPECT_EQ(ReadJson(dir / "batch_dive.json")["state"], "done") << name;
    EXPECT_TRUE(fs::exists(dir / "eval.json")) << name;
    EXPECT_NE(Slurp(dir / "batch.log").find("reefmesh batch:"), std::string::npos);
  }
  // Copies of one dive: the same outputs.
  testing::ExpectSameRunOutputs(Out() / "site1_dive1", Out() / "site1_dive2");
  const nlohmann::json failed = ReadJson(Out() / "site1_dive3" / "batch_dive.json");
  EXPECT_EQ(failed["state"], "failed");
  EXPECT_EQ(failed["stage"], "run");
  const std::string reason = failed["reason"];
  EXPECT_NE(reason.find("left.mp4"), std::string::npos) << reason;
  EXPECT_FALSE(fs::exists(Out() / "site1_dive3" / "run.json"));

  const auto rows = ReadSummary(Out() / "summary.csv");
  ASSERT_EQ(rows.size(), 3u);
  for (const char* name : {"site1_dive1", "site1_dive2"}) {
    const auto& r = rows.at(name);
    EXPECT_EQ(r.at("status"), "done");
    EXPECT_EQ(r.at("reason"), "");
    EXPECT_EQ(r.at("pairs"),
              std::to_string(ReadJson(Out() / name / "run.json")["counts"]["pairs"].get<int>()));
    EXPECT_GT(std::stod(r.at("area_m2")), 0.0);
    EXPECT_GE(std::stod(r.at("rugosity")), 1.0);
    EXPECT_GT(std::stod(r.at("median_error_mm")), 0.0);
    EXPECT_GT(std::stod(r.at("completeness")), 0.0);
    EXPECT_FALSE(r.at("ate_rmse_mm").empty());
    EXPECT_GT(std::stod(r.at("video_duration_s")), 0.0);
    EXPECT_EQ(r.at("out"), name);
  }
  EXPECT_EQ(rows.at("site1_dive3").at("status"), "failed");
  EXPECT_EQ(rows.at("site1_dive3").at("reason"), reason);
  EXPECT_EQ(rows.at("site1_dive3").at("pairs"), "");
  const std::string html = Slurp(Out() / "summary.html");
  EXPECT_EQ(Count(html, "data:image/png;base64,"), 2u);
  EXPECT_EQ(Count(html, "<tr class=\"failed\">"), 1u);
  EXPECT_EQ(html.find("http"), std::string::npos);
}

TEST_F(BatchCliTest, RerunDoesNoWork) {
  std::map<std::string, std::string> before;
  for (const char* name : kDives) {
    for (const char* file : {"run.json", "batch.log", "batch_dive.json", "pairs.csv"}) {
      const fs::path p = Out() / name / file;
      if (fs::exists(p)) before[p.string()] = Slurp(p);
    }
  }
  ASSERT_FALSE(before.empty());
  const testing::CommandResult r = RunReefmesh("batch run " + ManifestPath().string() + " --out " +
                                               Out().string() + " --jobs 2");
  EXPECT_EQ(r.code, 1) << r.output;  // the failed dive still counts
  EXPECT_NE(r.output.find("site1_dive1: skipped, done"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("site1_dive2: skipped, done"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("site1_dive3: skipped, failed before"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--retry-failed"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("0 started"), std::string::npos) << r.output;
  for (const auto& [path, text] : before) EXPECT_EQ(Slurp(path), text) << path;
}

TEST_F(BatchCliTest, FailedDiveIsRetriedOnRequestOrWhenItsEntryChanges) {
  const fs::path out = SuiteDir() / "out_retry";
  const fs::path dir = out / "site1_dive3";
  const std::string only = " --out " + out.string() + " --dive site1_dive3";
  testing::CommandResult r = RunReefmesh("batch run " + ManifestPath().string() + only);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_EQ(Count(Slurp(dir / "batch.log"), "==== "), 1u);
  r = RunReefmesh("batch run " + ManifestPath().string() + only);
  EXPECT_NE(r.output.find("skipped, failed before"), std::string::npos) << r.output;
  EXPECT_EQ(Count(Slurp(dir / "batch.log"), "==== "), 1u);
  r = RunReefmesh("batch run " + ManifestPath().string() + only + " --retry-failed");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("retrying a failed dive (--retry-failed)"), std::string::npos)
      << r.output;
  EXPECT_EQ(Count(Slurp(dir / "batch.log"), "==== "), 2u);
  const std::string old_fingerprint = ReadJson(dir / "batch_dive.json")["fingerprint"];

  // The user edits the entry (here: a config override): retried without asking, afresh.
  Manifest m = ReadManifest(ManifestPath());
  m.dives[2].overrides = {"run.snapshot_every_pairs=0"};
  const fs::path changed = SuiteDir() / "dives_changed.yaml";
  WriteManifest(m, changed);
  r = RunReefmesh("batch run " + changed.string() + only);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("manifest entry changed since the last run"), std::string::npos)
      << r.output;
  EXPECT_NE(r.output.find("starting afresh"), std::string::npos) << r.output;
  const nlohmann::json record = ReadJson(dir / "batch_dive.json");
  EXPECT_EQ(record["state"], "failed");
  EXPECT_NE(record["fingerprint"].get<std::string>(), old_fingerprint);
  EXPECT_EQ(Count(Slurp(dir / "batch.log"), "==== "), 1u) << "old outputs removed";
}

TEST_F(BatchCliTest, MissingCalibrationOrBadSettingsFailBeforeAnyDiveStarts) {
  const fs::path dive1 = Card() / "site1" / "dive1";
  const fs::path manifest = SuiteDir() / "no_calib.yaml";
  Manifest m;
  DiveEntry d;
  d.name = "nocalib";
  d.left = {dive1 / "left.mp4"};
  d.right = {dive1 / "right.mp4"};
  m.dives = {d};
  WriteManifest(m, manifest);
  const fs::path out = SuiteDir() / "out_nocalib";
  testing::CommandResult r =
      RunReefmesh("batch run " + manifest.string() + " --out " + out.string());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("0 started"), std::string::npos) << r.output;
  const nlohmann::json record = ReadJson(out / "nocalib" / "batch_dive.json");
  EXPECT_EQ(record["state"], "failed");
  EXPECT_EQ(record["stage"], "precheck");
  EXPECT_NE(record["reason"].get<std::string>().find("no calibration"), std::string::npos);
  EXPECT_NE(Slurp(out / "nocalib" / "batch.log").find("not started"), std::string::npos);
  EXPECT_FALSE(fs::exists(out / "nocalib" / "run.json"));
  EXPECT_EQ(ReadSummary(out / "summary.csv").at("nocalib").at("status"), "failed");

  // A bad batch-wide override is refused up front (exit 2), and so is an unknown --dive.
  const fs::path out2 = SuiteDir() / "out_badset";
  r = RunReefmesh("batch run " + ManifestPath().string() + " --out " + out2.string() +
                  " --set select.nope=1");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("select.nope"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(out2 / "site1_dive1"));
  r = RunReefmesh("batch run " + ManifestPath().string() + " --out " + out2.string() +
                  " --dive nosuchdive");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("nosuchdive"), std::string::npos) << r.output;
}

TEST_F(BatchCliTest, KilledBatchThenRerunGivesTheSameOutputs) {
  const fs::path out = SuiteDir() / "out_kill";
  const fs::path dir = out / "site1_dive1";
  const std::string args = "batch run " + ManifestPath().string() + " --out " + out.string() +
                           " --dive site1_dive1 --threads 1";
  // Renames slowed (in the batch and, inherited, in its dive) so that the dive is mid-way.
  const pid_t pid = StartInOwnProcessGroup(Split(args), SuiteDir() / "kill.log",
                                           {"LD_PRELOAD=" REEFMESH_FAULT_SHIM, kSlowRenames});
  ASSERT_TRUE(testing::WaitForFile(dir / "pairs" / "0" / "row.json"))
      << Slurp(SuiteDir() / "kill.log");
  ::kill(-pid, SIGKILL);  // the batch and its dive
  const testing::ExitStatus killed = testing::WaitForExit(pid);
  EXPECT_EQ(killed.term_signal, SIGKILL);
  WaitUntilUnlocked(dir);
  EXPECT_EQ(ReadJson(dir / "batch_dive.json")["state"], "running");
  const int finished = FinishedPairs(dir);
  const int pairs = ReadJson(Out() / "site1_dive1" / "run.json")["counts"]["pairs"];
  ASSERT_LT(finished, pairs) << "the dive ended before the kill: nothing to resume";

  const testing::CommandResult r = RunReefmesh(args);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("site1_dive1: resuming"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("batch: 1 done, 0 failed, 0 partial, 0 pending of 1 dives"),
            std::string::npos)
      << r.output;
  const nlohmann::json run = ReadJson(dir / "run.json");
  EXPECT_EQ(run["status"], "complete");
  EXPECT_EQ(run["counts"]["resumed_pairs"].get<int>(), finished);
  EXPECT_EQ(ReadJson(dir / "batch_dive.json")["state"], "done");
  EXPECT_TRUE(fs::exists(dir / "eval.json"));
  testing::ExpectSameRunOutputs(Out() / "site1_dive1", dir);
  // The summary lists every dive of the manifest: the two not selected are pending.
  const auto rows = ReadSummary(out / "summary.csv");
  EXPECT_EQ(rows.at("site1_dive1").at("status"), "done");
  EXPECT_EQ(rows.at("site1_dive2").at("status"), "pending");

  // Stopped after the run but before its eval: a rerun scores it without running it again.
  fs::remove(dir / "eval.json");
  const std::string run_json = Slurp(dir / "run.json");
  const testing::CommandResult again = RunReefmesh(args);
  EXPECT_EQ(again.code, 0) << again.output;
  EXPECT_NE(again.output.find("site1_dive1: run already complete"), std::string::npos)
      << again.output;
  EXPECT_NE(again.output.find("0 started"), std::string::npos) << again.output;
  EXPECT_TRUE(fs::exists(dir / "eval.json"));
  EXPECT_EQ(Slurp(dir / "run.json"), run_json);
}

TEST_F(BatchCliTest, SigtermIsForwardedToTheRunningDive) {
  const fs::path out = SuiteDir() / "out_term";
  const fs::path dir = out / "site1_dive2";
  const pid_t pid = testing::StartReefmesh(
      // One pair in flight: the source still has pairs to hand out when the signal comes.
      Split("batch run " + ManifestPath().string() + " --out " + out.string() +
            " --dive site1_dive2 --threads 1 --set run.max_pairs_in_flight=1"),
      (SuiteDir() / "term.log").string(), {"LD_PRELOAD=" REEFMESH_FAULT_SHIM, kSlowRenames});
  ASSERT_TRUE(testing::WaitForFile(dir / "pairs" / "0" / "row.json"))
      << Slurp(SuiteDir() / "term.log");
  ::kill(pid, SIGTERM);  // the batch only: it passes the signal on
  const testing::ExitStatus stopped = testing::WaitForExit(pid);
  EXPECT_TRUE(stopped.exited);
  EXPECT_EQ(stopped.code, 1);
  const std::string log = Slurp(SuiteDir() / "term.log");
  EXPECT_NE(log.find("forwarded to 1 running subprocesses"), std::string::npos) << log;
  EXPECT_NE(log.find("interrupted"), std::string::npos) << log;
  EXPECT_EQ(ReadJson(dir / "batch_dive.json")["state"], "interrupted");
  EXPECT_EQ(ReadJson(dir / "run.json")["status"], "interrupted");
  EXPECT_EQ(ReadSummary(out / "summary.csv").at("site1_dive2").at("status"), "partial");
}

TEST_F(BatchCliTest, SummaryCommandOnlyReadsAndWritesTheSameSummary) {
  const std::string csv = Slurp(Out() / "summary.csv");
  fs::remove(Out() / "summary.csv");
  fs::remove(Out() / "summary.html");
  const testing::CommandResult r =
      RunReefmesh("batch summary " + ManifestPath().string() + " --out " + Out().string());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("summary: 2 done, 1 failed, 0 partial, 0 pending of 3 dives"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(Slurp(Out() / "summary.csv"), csv);
  EXPECT_TRUE(fs::exists(Out() / "summary.html"));
}

}  // namespace
}  // namespace reefmesh
