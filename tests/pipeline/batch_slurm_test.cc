// The pieces of `reefmesh batch slurm` without a cluster: options and their checks, the split of
// --config/--set between the jobs and the dives' runs, and the two scripts, whose bodies are run
// with bash (a stand-in executable prints the command line a task would exec).
#include "batch_slurm.h"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "config.h"
#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

// A scratch folder whose name has a space and a single quote, like a user's "Reef 'A'" folder.
class BatchSlurmTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("reefmesh_batch_slurm_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name()) /
           "Reef 'A' 100%";
    fs::remove_all(dir_.parent_path());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_.parent_path()); }

  // Inputs of a three-task array in dir_.
  SlurmScriptInputs Inputs() const {
    SlurmScriptInputs in;
    in.executable = (dir_ / "bin dir" / "reefmesh").string();
    in.manifest_path = dir_ / "dives.yaml";
    in.out_dir = dir_ / "out";
    in.task_count = 3;
    return in;
  }

  fs::path dir_;
};

void WriteFile(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

struct Shell {
  int code = -1;
  std::string output;
};

// Runs a command line with /bin/sh, stdout and stderr together.
Shell RunShell(const std::string& cmd) {
  FILE* pipe = popen((cmd + " 2>&1").c_str(), "r");
  Shell r;
  if (!pipe) return r;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), pipe)) > 0) r.output.append(buf.data(), n);
  const int status = pclose(pipe);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::vector<std::string> Lines(const std::string& text) {
  std::vector<std::string> lines;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  return lines;
}

// The #SBATCH lines of a script, in order.
std::vector<std::string> SbatchLines(const std::string& script) {
  std::vector<std::string> out;
  for (const std::string& l : Lines(script)) {
    if (l.rfind("#SBATCH ", 0) == 0) out.push_back(l.substr(8));
  }
  return out;
}

std::string InputErrorOf(const std::vector<std::string>& sets, const std::string& config = "") {
  try {
    SplitSlurmSettings(config, sets);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST_F(BatchSlurmTest, DefaultsAreValidAndEachBadValueIsNamed) {
  EXPECT_TRUE(SlurmOptions().Check().ok()) << SlurmOptions().Check().message();
  const SlurmSettings s = SplitSlurmSettings("", {});
  EXPECT_EQ(s.slurm.time_limit, "12:00:00");
  EXPECT_EQ(s.slurm.cpus_per_task, 2);
  EXPECT_EQ(s.slurm.mem_gb, 8);
  EXPECT_EQ(s.slurm.max_parallel_tasks, 0);
  EXPECT_EQ(s.slurm.job_name, "reefmesh");
  EXPECT_TRUE(s.slurm.partition.empty());
  EXPECT_TRUE(s.slurm.extra_sbatch_args.empty());

  const std::pair<std::string, std::string> bad[] = {
      {"slurm.cpus_per_task=0", "slurm.cpus_per_task = 0"},
      {"slurm.mem_gb=-1", "slurm.mem_gb = -1"},
      {"slurm.max_parallel_tasks=-2", "slurm.max_parallel_tasks = -2"},
      {"slurm.time_limit=12h", "slurm.time_limit = '12h'"},
      {"slurm.summary_time_limit=soon", "slurm.summary_time_limit = 'soon'"},
      {"slurm.partition=a b", "slurm.partition = 'a b'"},
      {"slurm.account=x\"y", "slurm.account = 'x\"y'"},
      {"slurm.job_name=''", "slurm.job_name = ''"},
      {"slurm.extra_sbatch_args=[qos=long]", "slurm.extra_sbatch_args item 'qos=long'"},
      {"slurm.extra_sbatch_args=[--array=0-9]", "--array is set by reefmesh batch slurm"},
      {"slurm.extra_sbatch_args=[-o, x]", "-o is set by reefmesh batch slurm"},
      {"slurm.extra_sbatch_args=--qos=long",
       "slurm.extra_sbatch_args = --qos=long: expected a list"},
      {"slurm.nope=1", "slurm.nope"},
  };
  for (const auto& [set, want] : bad) {
    const std::string error = InputErrorOf({set});
    EXPECT_NE(error.find(want), std::string::npos) << set << " -> " << error;
  }
  for (const char* ok : {"slurm.time_limit=30", "slurm.time_limit=1-12", "slurm.time_limit=2:30:00",
                         "slurm.time_limit=UNLIMITED", "slurm.mem_gb=0"}) {
    EXPECT_EQ(InputErrorOf({ok}), "") << ok;
  }
}

TEST_F(BatchSlurmTest, SlurmKeysConfigureTheJobsAndTheRestGoesToTheRuns) {
  const SlurmSettings s = SplitSlurmSettings(
      "", {"run.snapshot_every_pairs=0", "slurm.partition=ci", "slurm.cpus_per_task=4",
           "slurm.extra_sbatch_args=[--qos=long, '--comment=a b']", "select.target_overlap=0.5"});
  EXPECT_EQ(s.slurm.partition, "ci");
  EXPECT_EQ(s.slurm.cpus_per_task, 4);
  EXPECT_EQ(s.slurm.extra_sbatch_args, (std::vector<std::string>{"--qos=long", "--comment=a b"}));
  EXPECT_EQ(s.run_overrides,
            (std::vector<std::string>{"run.snapshot_every_pairs=0", "select.target_overlap=0.5"}));
  EXPECT_TRUE(s.run_config_path.empty());
  // A key the runs do not know is refused up front, with a hint about slurm.
  const std::string error = InputErrorOf({"select.nope=1"});
  EXPECT_NE(error.find("select.nope"), std::string::npos) << error;
  EXPECT_NE(error.find("slurm."), std::string::npos) << error;
  EXPECT_NE(InputErrorOf({"run.threads=-1"}).find("run.threads = -1"), std::string::npos);
}

TEST_F(BatchSlurmTest, ConfigFileWithASlurmSectionGivesTheRunsACopyWithoutIt) {
  const fs::path with = dir_ / "with.yaml";
  WriteFile(with, "slurm:\n  partition: long\n  mem_gb: 32\nrun:\n  snapshot_every_pairs: 0\n");
  SlurmSettings s = SplitSlurmSettings(with.string(), {"slurm.mem_gb=16"});
  EXPECT_EQ(s.slurm.partition, "long");
  EXPECT_EQ(s.slurm.mem_gb, 16);  // --set after the file
  EXPECT_EQ(s.run_config_path, with.string());
  ASSERT_FALSE(s.run_config_text.empty());
  EXPECT_EQ(s.run_config_text.find("partition"), std::string::npos) << s.run_config_text;
  const fs::path copy = dir_ / "copy.yaml";
  WriteFile(copy, s.run_config_text);
  EXPECT_EQ(LoadConfig(copy.string(), {}).run.snapshot_every_pairs, 0);

  const fs::path without = dir_ / "without.yaml";
  WriteFile(without, "run:\n  snapshot_every_pairs: 0\n");
  s = SplitSlurmSettings(without.string(), {});
  EXPECT_EQ(s.run_config_path, without.string());
  EXPECT_TRUE(s.run_config_text.empty());
  EXPECT_EQ(s.slurm.partition, "");

  WriteFile(with, "slurm:\n  cpus_per_task: many\n");
  const std::string error = InputErrorOf({}, with.string());
  EXPECT_NE(error.find("with.yaml"), std::string::npos) << error;
  EXPECT_NE(error.find("slurm.cpus_per_task = many"), std::string::npos) << error;
}

TEST_F(BatchSlurmTest, ArrayScriptHasTheResourcesAndOneOutputPerTask) {
  SlurmScriptInputs in = Inputs();
  in.slurm.partition = "ci";
  in.slurm.account = "reef-lab";
  in.slurm.cpus_per_task = 3;
  in.slurm.mem_gb = 16;
  in.slurm.time_limit = "1-00:00:00";
  in.slurm.max_parallel_tasks = 2;
  in.slurm.job_name = "night1";
  in.slurm.extra_sbatch_args = {"--qos=long", "--comment=a \"b\""};
  in.task_count = 5;
  const std::string script = SlurmArrayScript(in);
  EXPECT_EQ(script.rfind("#!/bin/bash\n", 0), 0u);
  const std::string slurm_dir = (dir_ / "out" / "slurm").string();
  // '%' of the folder doubled (Slurm's replacement character); the folder's space inside quotes.
  const std::string logs =
      (fs::path(std::string(dir_.parent_path()) + "/Reef 'A' 100%%") / "out" / "slurm" / "logs")
          .string();
  EXPECT_EQ(SbatchLines(script), (std::vector<std::string>{
                                     "--job-name=night1",
                                     "--array=0-4%2",
                                     "--cpus-per-task=3",
                                     "--mem=16G",
                                     "--time=1-00:00:00",
                                     "--output=\"" + logs + "/%A_%a.out\"",
                                     "--partition=ci",
                                     "--account=reef-lab",
                                     "--chdir=\"" + slurm_dir + "\"",
                                     "--qos=long",
                                     "\"--comment=a \\\"b\\\"\"",
                                 }));
  // No --mem and no %N when they are 0; no partition or account when empty.
  in = Inputs();
  in.slurm.mem_gb = 0;
  const std::vector<std::string> lines = SbatchLines(SlurmArrayScript(in));
  EXPECT_EQ(lines[1], "--array=0-2");
  for (const std::string& l : lines) {
    EXPECT_NE(l.rfind("--mem", 0), 0u) << l;
    EXPECT_NE(l.rfind("--partition", 0), 0u) << l;
    EXPECT_NE(l.rfind("--account", 0), 0u) << l;
  }
}

TEST_F(BatchSlurmTest, SummaryScriptRunsBatchSummaryWithItsOwnLog) {
  SlurmScriptInputs in = Inputs();
  in.slurm.partition = "ci";
  in.slurm.mem_gb = 64;
  const std::string script = SlurmSummaryScript(in);
  const std::vector<std::string> lines = SbatchLines(script);
  EXPECT_EQ(lines[0], "--job-name=reefmesh-summary");
  EXPECT_EQ(lines[1], "--cpus-per-task=1");
  EXPECT_EQ(lines[2], "--mem=2G");  // a summary needs little, whatever a dive needs
  EXPECT_EQ(lines[3], "--time=00:30:00");
  EXPECT_NE(lines[4].find("/out/slurm/logs/summary_%j.out\""), std::string::npos) << lines[4];
  EXPECT_EQ(lines[5], "--partition=ci");
  EXPECT_EQ(script.find("--array"), std::string::npos);
}

// The body of each script as bash runs it: the stand-in executable prints its arguments one
// per line, so the test sees exactly what a task would exec, quoting included.
TEST_F(BatchSlurmTest, ScriptBodiesExecTheRightCommandsWithPathsQuoted) {
  SlurmScriptInputs in = Inputs();
  in.slurm.cpus_per_task = 4;
  in.run_config_path = (dir_ / "my config.yaml").string();
  in.run_overrides = {"run.snapshot_every_pairs=0", "select.target_overlap=0.5 "};
  in.retry_failed = true;
  WriteFile(in.executable, "#!/bin/sh\nfor a in \"$@\"; do printf '%s\\n' \"$a\"; done\n");
  fs::permissions(in.executable, fs::perms::owner_all);
  const fs::path slurm_dir = in.out_dir / "slurm";
  WriteFile(slurm_dir / "tasks.txt", "site1_dive1\nsite1_dive2\nsite1_dive3\n");
  WriteFile(slurm_dir / "array.sbatch", SlurmArrayScript(in));
  WriteFile(slurm_dir / "summary.sbatch", SlurmSummaryScript(in));

  // Task 1 = line 2; threads from SLURM_CPUS_PER_TASK, or the option when it is unset.
  Shell r = RunShell("SLURM_ARRAY_TASK_ID=1 SLURM_CPUS_PER_TASK=3 bash " +
                     Quote((slurm_dir / "array.sbatch").string()));
  ASSERT_EQ(r.code, 0) << r.output;
  std::vector<std::string> lines = Lines(r.output);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines[0].find("task 1: dive site1_dive2"), std::string::npos) << lines[0];
  lines.erase(lines.begin());
  EXPECT_EQ(lines, (std::vector<std::string>{
                       "batch", "run", in.manifest_path.string(), "--out", in.out_dir.string(),
                       "--no-summary", "--threads", "3", "--retry-failed", "--config",
                       in.run_config_path, "--set", "run.snapshot_every_pairs=0", "--set",
                       "select.target_overlap=0.5 ", "--dive", "site1_dive2"}));
  r = RunShell("env -u SLURM_CPUS_PER_TASK SLURM_ARRAY_TASK_ID=0 bash " +
               Quote((slurm_dir / "array.sbatch").string()));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("--threads\n4\n"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--dive\nsite1_dive1\n"), std::string::npos) << r.output;
  // A task beyond tasks.txt stops with a message instead of running something else.
  r = RunShell("SLURM_ARRAY_TASK_ID=3 bash " + Quote((slurm_dir / "array.sbatch").string()));
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("has no line 4"), std::string::npos) << r.output;

  r = RunShell("bash " + Quote((slurm_dir / "summary.sbatch").string()));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(Lines(r.output),
            (std::vector<std::string>{"batch", "summary", in.manifest_path.string(), "--out",
                                      in.out_dir.string()}));
}

TEST_F(BatchSlurmTest, PathsAnSbatchLineCannotCarryAreRefused) {
  SlurmScriptInputs in = Inputs();
  in.out_dir = dir_ / "back\\slash";
  EXPECT_THROW(SlurmArrayScript(in), InputError);
  EXPECT_THROW(SlurmSummaryScript(in), InputError);
  in = Inputs();
  in.task_count = 0;
  EXPECT_THROW(SlurmArrayScript(in), InputError);
}

}  // namespace
}  // namespace reefmesh
