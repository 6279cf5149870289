// `reefmesh batch slurm` as a user runs it, on the three-dive folder of the batch tests
// (batch_cli_tree.h: two good dives, one with a corrupt left video, and a first batch run).
//
// BatchSlurmCliTest needs no cluster: the scripts written, nothing to do, a missing sbatch, and
// the submission logic against stand-in sbatch/squeue scripts on PATH.
// SlurmClusterTest submits to a real Slurm cluster (.ci/slurm/start; SLURM_CONF in the
// environment, as `.ci/slurm/with-cluster ctest ...` sets it): the array runs the three dives,
// the summary job writes summary.csv, sacct lists the tasks, a second submission runs nothing.
// Without SLURM_CONF it is skipped, unless REEFMESH_REQUIRE_SLURM=1 (CI), where it fails.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "batch_cli_tree.h"
#include "run_cli_helpers.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using testing::CommandResult;
using testing::CopySharedTree;
using testing::MakeSharedTree;
using testing::ReadJson;
using testing::ReadSummary;
using testing::RunReefmesh;
using testing::Slurp;

// Seconds sacct may lag behind the end of a job (slurmctld sends its records to slurmdbd
// asynchronously); checked once a second until then.
constexpr int kSacctLagS = 30;
// Seconds the test waits for the summary job (the three tiny dives take ~15 s on 2 cores).
constexpr int kJobsTimeoutS = 240;

fs::path SuiteDir() {
  return fs::temp_directory_path() / ("reefmesh_batch_slurm_" + std::to_string(getpid()));
}
fs::path ManifestPath() { return SuiteDir() / "dives.yaml"; }
fs::path Out() { return SuiteDir() / "out"; }  // the first batch run: 2 done, 1 failed

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}
std::string Q(const fs::path& p) { return Quote(p.string()); }

// Runs a command line with /bin/sh, stdout and stderr together.
CommandResult RunShell(const std::string& cmd) {
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  CommandResult r;
  if (!pipe) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

void WriteExecutable(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
  fs::permissions(p, fs::perms::owner_all);
}

bool Contains(const std::string& text, const std::string& what) {
  return text.find(what) != std::string::npos;
}

class BatchSlurmCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    MakeSharedTree();
    fs::remove_all(SuiteDir());
    CopySharedTree(SuiteDir());
  }
  static void TearDownTestSuite() { fs::remove_all(SuiteDir()); }

  // `reefmesh batch slurm MANIFEST --out OUT args`, with env_prefix ("PATH=... ").
  static CommandResult Slurm(const fs::path& out, const std::string& args,
                             const std::string& env_prefix = "") {
    return RunReefmesh("batch slurm " + Q(ManifestPath()) + " --out " + Q(out) + " " + args,
                       env_prefix);
  }
};

TEST_F(BatchSlurmCliTest, WritesAnArrayOfTheUndoneDivesWithResourcesFromSet) {
  const fs::path out = SuiteDir() / "fresh out";  // a space: every path is quoted
  const CommandResult r =
      Slurm(out,
            "--set slurm.cpus_per_task=1 --set slurm.mem_gb=3 --set slurm.partition=ci "
            "--set slurm.time_limit=45:00 --set slurm.max_parallel_tasks=2 "
            "--set run.snapshot_every_pairs=0");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "3 to run, 0 done")) << r.output;
  EXPECT_TRUE(Contains(r.output, "sbatch --parsable --dependency=afterany:")) << r.output;
  const fs::path slurm = out / "slurm";
  EXPECT_EQ(Slurp(slurm / "tasks.txt"), "site1_dive1\nsite1_dive2\nsite1_dive3\n");
  const std::string array = Slurp(slurm / "array.sbatch");
  for (const std::string& line : std::vector<std::string>{
           "#SBATCH --array=0-2%2\n", "#SBATCH --cpus-per-task=1\n", "#SBATCH --mem=3G\n",
           "#SBATCH --time=45:00\n", "#SBATCH --partition=ci\n", "#SBATCH --job-name=reefmesh\n",
           "#SBATCH --output=\"" + (slurm / "logs").string() + "/%A_%a.out\"\n"}) {
    EXPECT_TRUE(Contains(array, line)) << line << " not in\n" << array;
  }
  // The runs get the run keys, not the slurm ones; absolute paths, the manifest's included.
  EXPECT_TRUE(Contains(array, "--set run.snapshot_every_pairs=0 --dive \"$dive\"")) << array;
  EXPECT_FALSE(Contains(array, "--set slurm.")) << array;
  EXPECT_TRUE(Contains(
      array, std::string(REEFMESH_BINARY) + " batch run " + fs::absolute(ManifestPath()).string()))
      << array;
  EXPECT_TRUE(Contains(array, "--out " + Q(out) + " --no-summary")) << array;
  const std::string summary = Slurp(slurm / "summary.sbatch");
  EXPECT_TRUE(Contains(summary, "batch summary " + ManifestPath().string() + " --out " + Q(out)))
      << summary;
  EXPECT_TRUE(Contains(summary, "/summary_%j.out\"\n")) << summary;
  EXPECT_TRUE(fs::is_directory(slurm / "logs"));
  EXPECT_FALSE(fs::exists(slurm / "submissions.json"));  // nothing submitted
}

TEST_F(BatchSlurmCliTest, DoneDivesAreNotTasksAndFailedOnesOnlyWithRetryFailed) {
  // Out(): the first batch run finished two dives and failed the third.
  CommandResult r = Slurm(Out(), "");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "nothing to do")) << r.output;
  EXPECT_TRUE(Contains(r.output, "2 done, 1 failed")) << r.output;
  EXPECT_FALSE(fs::exists(Out() / "slurm"));
  // --submit with nothing to do: no sbatch needed, none called (PATH has a failing one).
  const fs::path bin = SuiteDir() / "failing_bin";
  WriteExecutable(bin / "sbatch", "#!/bin/sh\necho called >&2\nexit 1\n");
  WriteExecutable(bin / "squeue", "#!/bin/sh\nexit 1\n");
  r = Slurm(Out(), "--submit", "PATH=" + Q(bin) + ":\"$PATH\"");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "nothing to do")) << r.output;
  EXPECT_FALSE(fs::exists(Out() / "slurm"));

  r = Slurm(Out(), "--retry-failed");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Slurp(Out() / "slurm" / "tasks.txt"), "site1_dive3\n");
  const std::string array = Slurp(Out() / "slurm" / "array.sbatch");
  EXPECT_TRUE(Contains(array, "#SBATCH --array=0-0\n")) << array;
  EXPECT_TRUE(Contains(array, " --retry-failed")) << array;

  r = Slurm(SuiteDir() / "out_one", "--dive site1_dive2");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Slurp(SuiteDir() / "out_one" / "slurm" / "tasks.txt"), "site1_dive2\n");
  r = Slurm(SuiteDir() / "out_one", "--dive nosuchdive");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(Contains(r.output, "nosuchdive")) << r.output;
  r = Slurm(SuiteDir() / "out_bad", "--set slurm.cpus_per_task=0");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(Contains(r.output, "slurm.cpus_per_task = 0")) << r.output;
  EXPECT_FALSE(fs::exists(SuiteDir() / "out_bad"));
}

TEST_F(BatchSlurmCliTest, SubmitWithoutSbatchOnPathIsAUserError) {
  const fs::path empty_bin = SuiteDir() / "empty_bin";
  fs::create_directories(empty_bin);
  const fs::path out = SuiteDir() / "out_nosbatch";
  const CommandResult r = Slurm(out, "--submit", "PATH=" + Q(empty_bin));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(Contains(r.output, "sbatch not found on PATH")) << r.output;
  EXPECT_FALSE(fs::exists(out / "slurm"));
}

// Stand-ins for sbatch and squeue: sbatch appends its arguments to calls.txt and prints the next
// job id (from 41); squeue prints squeue.txt. sbatch fails with a message when fail.txt exists.
class FakeSlurm {
 public:
  explicit FakeSlurm(const fs::path& dir) : dir_(dir) {
    fs::create_directories(dir_);
    WriteExecutable(dir_ / "sbatch",
                    "#!/bin/sh\n"
                    "d=$(dirname \"$0\")\n"
                    "if [ -e \"$d/fail.txt\" ]; then cat \"$d/fail.txt\" >&2; exit 1; fi\n"
                    "echo \"$*\" >> \"$d/calls.txt\"\n"
                    "n=$(cat \"$d/next\" 2>/dev/null || echo 41)\n"
                    "echo $((n + 1)) > \"$d/next\"\n"
                    "echo \"$n;reefmesh\"\n");
    WriteExecutable(dir_ / "squeue",
                    "#!/bin/sh\n"
                    "d=$(dirname \"$0\")\n"
                    "echo \"$*\" > \"$d/squeue_args.txt\"\n"
                    "cat \"$d/squeue.txt\" 2>/dev/null\n");
  }
  std::string Env() const { return "PATH=" + Q(dir_) + ":\"$PATH\""; }
  std::string Calls() const { return Slurp(dir_ / "calls.txt"); }
  void SetQueue(const std::string& text) const { std::ofstream(dir_ / "squeue.txt") << text; }
  void FailWith(const std::string& text) const { std::ofstream(dir_ / "fail.txt") << text; }
  const fs::path& dir() const { return dir_; }

 private:
  fs::path dir_;
};

TEST_F(BatchSlurmCliTest, SubmitRunsSbatchTwiceRecordsTheIdsAndRefusesASecondActiveSubmission) {
  const FakeSlurm slurm(SuiteDir() / "fake_bin");
  const fs::path out = SuiteDir() / "out submit";
  const fs::path dir = out / "slurm";
  CommandResult r = Slurm(out, "--submit", slurm.Env());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "submitted array job 41 (3 tasks")) << r.output;
  EXPECT_TRUE(Contains(r.output, "submitted summary job 42 (afterany:41)")) << r.output;
  EXPECT_EQ(slurm.Calls(), "--parsable " + (dir / "array.sbatch").string() + "\n" +
                               "--parsable --dependency=afterany:41 " +
                               (dir / "summary.sbatch").string() + "\n");
  nlohmann::json subs = ReadJson(dir / "submissions.json");
  ASSERT_EQ(subs.size(), 1u);
  EXPECT_EQ(subs[0]["array_job_id"], "41");
  EXPECT_EQ(subs[0]["summary_job_id"], "42");
  EXPECT_EQ(subs[0]["tasks"], (nlohmann::json{"site1_dive1", "site1_dive2", "site1_dive3"}));

  // The array still queued: no second submission, no file rewritten.
  const std::string tasks = Slurp(dir / "tasks.txt");
  slurm.SetQueue("7|7|RUNNING\n41|41_[1-2]|PENDING\n41|41_0|RUNNING\n");
  r = Slurm(out, "--submit --dive site1_dive1", slurm.Env());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_TRUE(Contains(r.output, "still queued or running")) << r.output;
  EXPECT_TRUE(Contains(r.output, "41_[1-2] PENDING")) << r.output;
  EXPECT_FALSE(Contains(r.output, "7 RUNNING")) << r.output;  // someone else's job
  EXPECT_EQ(Slurp(slurm.dir() / "squeue_args.txt"), "-h --me -o %F|%i|%T\n");
  const std::string calls = slurm.Calls();
  EXPECT_EQ(std::count(calls.begin(), calls.end(), '\n'), 2) << calls;  // no new sbatch
  EXPECT_EQ(Slurp(dir / "tasks.txt"), tasks);
  // Without --submit too: tasks.txt is read by tasks that have not started yet.
  r = Slurm(out, "--dive site1_dive1", slurm.Env());
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_EQ(Slurp(dir / "tasks.txt"), tasks);

  // Only the summary job finishing (completing): the next submission goes ahead.
  slurm.SetQueue("42|42|COMPLETING\n");
  r = Slurm(out, "--submit --dive site1_dive1", slurm.Env());
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "submitted array job 43 (1 tasks: site1_dive1)")) << r.output;
  EXPECT_EQ(Slurp(dir / "tasks.txt"), "site1_dive1\n");
  subs = ReadJson(dir / "submissions.json");
  ASSERT_EQ(subs.size(), 2u);
  EXPECT_EQ(subs[1]["array_job_id"], "43");
  EXPECT_EQ(subs[1]["summary_job_id"], "44");
}

TEST_F(BatchSlurmCliTest, FailingSbatchIsAProcessingErrorWithItsMessage) {
  const FakeSlurm slurm(SuiteDir() / "fake_bin_fail");
  slurm.FailWith("sbatch: error: invalid partition specified: nope\n");
  const fs::path out = SuiteDir() / "out_fail";
  const CommandResult r = Slurm(out, "--submit --set slurm.partition=nope", slurm.Env());
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_TRUE(Contains(r.output, "invalid partition specified: nope")) << r.output;
  EXPECT_TRUE(Contains(r.output, "array.sbatch failed (exit code 1)")) << r.output;
  EXPECT_FALSE(fs::exists(out / "slurm" / "submissions.json"));
}

// --- A real cluster ---------------------------------------------------------------------------

// Lines of `text` that start with `prefix`, sorted.
std::set<std::string> LinesStartingWith(const std::string& text, const std::string& prefix) {
  std::set<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) {
    if (l.rfind(prefix, 0) == 0) out.insert(l);
  }
  return out;
}

// The ids of every job of this user the controller still knows, in any state.
std::set<std::string> KnownJobs() {
  const CommandResult r = RunShell("squeue -h --me -t all -o %i");
  EXPECT_EQ(r.code, 0) << r.output;
  return LinesStartingWith(r.output, "");
}

class SlurmClusterTest : public BatchSlurmCliTest {
 protected:
  // The dive folder is copied once the cluster is known to be there (SetUp).
  static void SetUpTestSuite() {}
  void SetUp() override {
    const char* conf = std::getenv("SLURM_CONF");
    const char* require = std::getenv("REEFMESH_REQUIRE_SLURM");
    const bool required = require && std::string(require) == "1";
    if (!conf || !*conf) {
      if (required) {
        FAIL() << "REEFMESH_REQUIRE_SLURM=1 but SLURM_CONF is not set: run the tests with "
                  ".ci/slurm/with-cluster";
      }
      GTEST_SKIP() << "no Slurm cluster: SLURM_CONF is not set (.ci/slurm/with-cluster ctest ... "
                      "starts one and runs this test)";
    }
    const CommandResult sinfo = RunShell("sinfo -h -o %T");
    ASSERT_EQ(sinfo.code, 0) << "SLURM_CONF=" << conf << " is set but sinfo fails:\n"
                             << sinfo.output;
    MakeSharedTree();
    fs::remove_all(SuiteDir());
    CopySharedTree(SuiteDir());
  }
};

TEST_F(SlurmClusterTest, ArrayRunsTheDivesThenTheSummaryAndResubmittingRunsNothing) {
  const fs::path out = SuiteDir() / "out slurm";  // a space, through sbatch and the jobs
  // One CPU per task: two dives at once on the CI node's two CPUs.
  const std::string sets =
      "--set slurm.cpus_per_task=1 --set slurm.mem_gb=1 --set slurm.time_limit=10:00 "
      "--set slurm.job_name=reefmesh-test";
  CommandResult r = Slurm(out, "--submit " + sets);
  ASSERT_EQ(r.code, 0) << r.output;
  const nlohmann::json subs = ReadJson(out / "slurm" / "submissions.json");
  ASSERT_EQ(subs.size(), 1u);
  const std::string array_id = subs[0]["array_job_id"];
  const std::string summary_id = subs[0]["summary_job_id"];
  EXPECT_TRUE(Contains(r.output, "submitted array job " + array_id + " (3 tasks")) << r.output;

  // Blocks until the summary job has ended: srun's allocation waits on the dependency (sbatch
  // --wait would poll at 2, 10, 42 s...); `timeout` bounds it should the jobs hang.
  r = RunShell("timeout " + std::to_string(kJobsTimeoutS) +
               " srun --quiet --job-name=reefmesh-test-wait --cpus-per-task=1 --time=1 "
               "--dependency=afterany:" +
               summary_id + " true");
  ASSERT_EQ(r.code, 0) << r.output << "\n" << RunShell("squeue --me -t all").output;

  const auto rows = ReadSummary(out / "summary.csv");
  ASSERT_EQ(rows.size(), 3u) << Slurp(out / "slurm" / "logs" / ("summary_" + summary_id + ".out"));
  EXPECT_EQ(rows.at("site1_dive1").at("status"), "done");
  EXPECT_EQ(rows.at("site1_dive2").at("status"), "done");
  EXPECT_EQ(rows.at("site1_dive3").at("status"), "failed");
  EXPECT_TRUE(Contains(rows.at("site1_dive3").at("reason"), "left.mp4"))
      << rows.at("site1_dive3").at("reason");
  EXPECT_EQ(
      rows.at("site1_dive1").at("pairs"),
      std::to_string(ReadJson(Out() / "site1_dive1" / "run.json")["counts"]["pairs"].get<int>()));
  // One log per task, naming its dive; the summary job's own log.
  for (int task = 0; task < 3; ++task) {
    const fs::path log = out / "slurm" / "logs" / (array_id + "_" + std::to_string(task) + ".out");
    EXPECT_TRUE(Contains(Slurp(log), "dive " + std::string(testing::kDives[task]))) << log;
  }
  EXPECT_TRUE(Contains(Slurp(out / "slurm" / "logs" / ("summary_" + summary_id + ".out")),
                       "summary: 2 done, 1 failed"));

  // sacct: the three tasks, the corrupt dive's batch run exiting 1; bounded retry for its lag.
  const std::set<std::string> want = {array_id + "_0|COMPLETED", array_id + "_1|COMPLETED",
                                      array_id + "_2|FAILED"};
  std::set<std::string> tasks;
  for (int waited_s = 0;; ++waited_s) {
    r = RunShell("sacct -j " + array_id + " --format=JobID,State -n -P");
    tasks = LinesStartingWith(r.output, array_id + "_");
    std::erase_if(tasks, [](const std::string& l) { return Contains(l, "."); });  // job steps
    if (tasks == want || waited_s >= kSacctLagS) break;
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  EXPECT_EQ(tasks, want) << r.output;

  // Submitting the same manifest again: nothing to do, no job.
  const std::set<std::string> jobs_before = KnownJobs();
  r = Slurm(out, "--submit " + sets);
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(Contains(r.output, "nothing to do")) << r.output;
  EXPECT_TRUE(Contains(r.output, "no job submitted")) << r.output;
  EXPECT_EQ(ReadJson(out / "slurm" / "submissions.json").size(), 1u);
  EXPECT_EQ(KnownJobs(), jobs_before);

  // --retry-failed would make the failed dive the only task (not run here).
  r = Slurm(out, "--retry-failed " + sets);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Slurp(out / "slurm" / "tasks.txt"), "site1_dive3\n");
}

}  // namespace
}  // namespace reefmesh
