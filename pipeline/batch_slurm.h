#pragma once
// `reefmesh batch slurm`: the dives of a manifest as a Slurm job array (docs/batch.md).
//
// One array task per dive that is not done (task i runs line i+1 of OUT/slurm/tasks.txt with
// `reefmesh batch run MANIFEST --out OUT --no-summary --dive NAME`), then a job depending on the
// whole array (afterany) that runs `reefmesh batch summary`. The state of each dive lives in its
// output folder (batch_command.h), so submitting the same manifest again submits only what is
// not done. It uses sbatch and squeue; there is no daemon of ours.
//
// Files under OUT/slurm/ (all written atomically):
//   tasks.txt         one dive name per line: the array's tasks, in order
//   array.sbatch      the job array (resources from SlurmOptions, log logs/<array id>_<task>.out)
//   summary.sbatch    the summary job (log logs/summary_<job id>.out)
//   run_config.yaml   the --config file without its slurm: section, when it has one
//   submissions.json  every --submit: job ids, tasks, time (appended)

#include <filesystem>
#include <string>
#include <vector>

#include "util/check.h"
#include "util/status.h"

namespace reefmesh {

// Resources and settings of the jobs (keys slurm.* of --config/--set).
struct SlurmOptions {
  // Partition of both jobs (sbatch --partition); "" for the cluster's default.
  std::string partition;
  // Wall-clock limit of each dive's task (sbatch --time: MM:SS, HH:MM:SS, D-HH:MM, ...).
  std::string time_limit = "12:00:00";
  // CPUs of each task (sbatch --cpus-per-task); the dive's run gets as many threads.
  int cpus_per_task = 2;
  // Memory of each task in GB (sbatch --mem=<n>G); 0 leaves it to the cluster's default.
  int mem_gb = 8;
  // Account charged for both jobs (sbatch --account); "" for the user's default.
  std::string account;
  // At most this many tasks of the array at once (its %N); 0 for no limit.
  int max_parallel_tasks = 0;
  // Name of the array job (sbatch --job-name); the summary job is named <job_name>-summary.
  std::string job_name = "reefmesh";
  // Wall-clock limit of the summary job (it only reads the dives' outputs).
  std::string summary_time_limit = "00:30:00";
  // More sbatch options for both jobs, one option per item (e.g. [--qos=long, --constraint=ssd]).
  std::vector<std::string> extra_sbatch_args;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("partition", partition);
    v("time_limit", time_limit);
    v("cpus_per_task", cpus_per_task);
    v("mem_gb", mem_gb);
    v("account", account);
    v("max_parallel_tasks", max_parallel_tasks);
    v("job_name", job_name);
    v("summary_time_limit", summary_time_limit);
    v("extra_sbatch_args", extra_sbatch_args);
  }
};

// The configuration tree of `batch slurm` seen by LoadOptionsFromFiles: the slurm section only.
struct SlurmConfigSection {
  // Jobs of `reefmesh batch slurm`.
  SlurmOptions slurm;

  Status Check() const { return slurm.Check().WithPrefix("slurm."); }
  template <typename V>
  void Visit(V& v) {
    v("slurm", slurm);
  }
};

// The --config/--set of `batch slurm` split in two: slurm.* for the jobs, the rest for the dives'
// runs (checked as the main configuration; InputError naming the key otherwise).
struct SlurmSettings {
  SlurmOptions slurm;
  std::string run_config_path;             // --config file of the runs ("" for none)
  std::string run_config_text;             // when not "": the runs' config file is written
                                           // with this text (the --config file had a slurm:)
  std::vector<std::string> run_overrides;  // the --set entries that are not slurm.*, in order
};
SlurmSettings SplitSlurmSettings(const std::string& config_path,
                                 const std::vector<std::string>& overrides);

// What the two scripts are made of (absolute paths: the jobs run in another working directory).
struct SlurmScriptInputs {
  SlurmOptions slurm;
  std::string executable;                  // reefmesh
  std::filesystem::path manifest_path;     // dives.yaml
  std::filesystem::path out_dir;           // OUT
  std::string run_config_path;             // --config of each dive's batch run ("" for none)
  std::vector<std::string> run_overrides;  // --set of each dive's batch run
  bool retry_failed = false;               // --retry-failed of each dive's batch run
  int task_count = 0;                      // lines of tasks.txt (at least 1)
};

// OUT/slurm.
std::filesystem::path SlurmDir(const std::filesystem::path& out_dir);

// array.sbatch: #SBATCH lines (array 0-(n-1)[%max], resources, output per task), then a body
// that reads line $SLURM_ARRAY_TASK_ID+1 of tasks.txt and execs the dive's batch run.
// InputError for a path that a #SBATCH line cannot hold (newline or backslash).
std::string SlurmArrayScript(const SlurmScriptInputs& in);
// summary.sbatch: `reefmesh batch summary MANIFEST --out OUT`.
std::string SlurmSummaryScript(const SlurmScriptInputs& in);

struct BatchSlurmArgs {
  std::filesystem::path manifest_path;  // dives.yaml
  std::filesystem::path out_dir;        // as for batch run
  std::string config_path;              // slurm.* for the jobs, the rest for the dives' runs
  std::vector<std::string> overrides;   // --set, split the same way
  std::vector<std::string> only_dives;  // these names only (all when empty)
  bool retry_failed = false;            // failed dives are tasks too
  bool submit = false;                  // run sbatch (else only write the scripts)
  std::string executable;               // "" for this executable
};

struct BatchSlurmResult {
  std::vector<std::string> tasks;            // dive names, task i = tasks[i]; empty: nothing to do
  int done = 0;                              // selected dives already done
  int failed_skipped = 0;                    // selected failed dives left alone (no --retry-failed)
  int selected = 0;                          // dives considered
  std::filesystem::path slurm_dir;           // OUT/slurm (absolute)
  std::string array_job_id, summary_job_id;  // with --submit
};

// `reefmesh batch slurm`. InputError for a bad manifest, --dive, setting, a missing sbatch or
// squeue with --submit, or a submission of the same OUT still queued or running; ProcessingError
// when sbatch or squeue fails (their stderr in the message).
BatchSlurmResult RunBatchSlurm(const BatchSlurmArgs& args);

// What the CLI prints: the submitted ids, or the commands to submit, or "nothing to do".
std::string BatchSlurmReport(const BatchSlurmResult& result, bool submitted);

}  // namespace reefmesh
