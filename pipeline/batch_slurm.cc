#include "batch_slurm.h"

#include <fcntl.h>
#include <poll.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include "batch/manifest.h"
#include "batch_command.h"
#include "config.h"
#include "reefmesh/version.h"
#include "util/atomic_file.h"
#include "util/options_io.h"

extern char** environ;

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

constexpr const char* kTasksFile = "tasks.txt";
constexpr const char* kArrayScript = "array.sbatch";
constexpr const char* kSummaryScript = "summary.sbatch";
constexpr const char* kRunConfigFile = "run_config.yaml";
constexpr const char* kSubmissionsFile = "submissions.json";
constexpr const char* kLogsDir = "logs";
// The summary job decodes one preview.png at a time and writes two small files: one CPU and this
// much memory (GB) whatever a dive's task needs.
constexpr int kSummaryMemGb = 2;
// sbatch options that the scripts set themselves; slurm.extra_sbatch_args must not change them.
const std::set<std::string> kReservedSbatchOptions = {
    "--array", "-a",      "--dependency", "-d",     "--output",   "-o",     "--error",
    "-e",      "--chdir", "-D",           "--wrap", "--parsable", "--wait", "-W"};

std::string NowText() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S%z", &tm);
  return buf;
}

// True for a value that fits an #SBATCH line as one plain word.
bool IsPlainWord(const std::string& s) {
  return !s.empty() && s.find_first_of(" \t\r\n\"'\\#") == std::string::npos;
}

Status CheckWord(const char* key, const std::string& value, bool allow_empty) {
  if (value.empty() && allow_empty) return Status::Ok();
  if (!IsPlainWord(value)) {
    return Status::Invalid(std::string(key) + " = '" + value + "': must be " +
                           (allow_empty ? "empty or " : "") +
                           "one word (no spaces, quotes, backslashes or #)");
  }
  return Status::Ok();
}

Status CheckTimeLimit(const char* key, const std::string& value) {
  // sbatch --time formats (man sbatch), and its words for no limit.
  static const std::regex time_format(
      R"(^([0-9]+|[0-9]+:[0-9]+|[0-9]+:[0-9]+:[0-9]+|[0-9]+-[0-9]+|[0-9]+-[0-9]+:[0-9]+|)"
      R"([0-9]+-[0-9]+:[0-9]+:[0-9]+|UNLIMITED|INFINITE)$)");
  if (!std::regex_match(value, time_format)) {
    return Status::Invalid(std::string(key) + " = '" + value +
                           "': must be a Slurm time: MM, MM:SS, HH:MM:SS, D-HH, D-HH:MM or "
                           "D-HH:MM:SS");
  }
  return Status::Ok();
}

// The option name of an sbatch argument: "--qos=x" -> "--qos", "-p" -> "-p", "-pci" -> "-p".
std::string SbatchOptionName(const std::string& arg) {
  if (arg.rfind("--", 0) == 0) return arg.substr(0, arg.find('='));
  return arg.substr(0, 2);
}

// `s` as one word of an #SBATCH line: sbatch splits at spaces outside double quotes and takes a
// backslash as an escape. InputError for what it cannot carry.
std::string SbatchWord(const std::string& s, const std::string& what) {
  if (s.find_first_of("\n\r\\") != std::string::npos) {
    throw InputError(what + " '" + s +
                     "' holds a newline or backslash, which an #SBATCH line cannot carry");
  }
  if (IsPlainWord(s)) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\\\"") : std::string(1, c);
  return q + "\"";
}

// A folder inside an --output pattern: '%' is Slurm's replacement character.
std::string EscapePercent(const std::string& s) {
  std::string out;
  for (char c : s) out += c == '%' ? std::string("%%") : std::string(1, c);
  return out;
}

// This executable's path for the scripts (the jobs run it by path, not as /proc/self/exe).
std::string ThisExecutablePath() {
  std::error_code ec;
  std::string path = fs::read_symlink("/proc/self/exe", ec).string();
  if (ec || path.empty()) throw ProcessingError("cannot read /proc/self/exe: " + ec.message());
  const std::string deleted = " (deleted)";
  if (path.size() > deleted.size() &&
      path.compare(path.size() - deleted.size(), deleted.size(), deleted) == 0) {
    path.resize(path.size() - deleted.size());
    spdlog::warn("this reefmesh was replaced on disk; the jobs will run the new {}", path);
  }
  return path;
}

// The first executable file named `name` in $PATH.
std::optional<fs::path> FindOnPath(const std::string& name) {
  const char* env = std::getenv("PATH");
  std::stringstream dirs(env ? env : "");
  for (std::string dir; std::getline(dirs, dir, ':');) {
    const fs::path candidate = fs::path(dir.empty() ? "." : dir) / name;
    std::error_code ec;
    if (fs::is_regular_file(candidate, ec) && ::access(candidate.c_str(), X_OK) == 0) {
      return fs::absolute(candidate);
    }
  }
  return std::nullopt;
}

fs::path RequireOnPath(const std::string& name) {
  if (const auto path = FindOnPath(name)) return *path;
  throw InputError(name +
                   " not found on PATH: --submit needs the Slurm client commands (sbatch, squeue); "
                   "without --submit the scripts are written and the commands to submit printed");
}

struct ProcessResult {
  int status = 0;  // waitpid status
  std::string out, err;
};

std::string Trim(std::string s) {
  while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
  size_t i = 0;
  while (i < s.size() && std::isspace(static_cast<unsigned char>(s[i]))) ++i;
  return s.substr(i);
}

// Runs argv (argv[0] a path) to its end with stdin from /dev/null and stdout and stderr
// captured; blocks in poll and waitpid.
ProcessResult RunProcess(const std::vector<std::string>& argv) {
  int out_pipe[2], err_pipe[2];
  if (::pipe2(out_pipe, O_CLOEXEC) != 0)
    throw ProcessingError(std::string("pipe: ") + std::strerror(errno));
  if (::pipe2(err_pipe, O_CLOEXEC) != 0) {
    ::close(out_pipe[0]);
    ::close(out_pipe[1]);
    throw ProcessingError(std::string("pipe: ") + std::strerror(errno));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, out_pipe[1], 1);
  posix_spawn_file_actions_adddup2(&actions, err_pipe[1], 2);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(out_pipe[1]);
  ::close(err_pipe[1]);
  if (rc != 0) {
    ::close(out_pipe[0]);
    ::close(err_pipe[0]);
    throw ProcessingError("cannot start " + argv[0] + ": " + std::strerror(rc));
  }
  ProcessResult result;
  pollfd fds[2] = {{out_pipe[0], POLLIN, 0}, {err_pipe[0], POLLIN, 0}};
  std::string* sinks[2] = {&result.out, &result.err};
  int open_fds = 2;
  char buf[4096];
  while (open_fds > 0) {
    if (::poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      break;
    }
    for (int i = 0; i < 2; ++i) {
      if (fds[i].fd < 0 || fds[i].revents == 0) continue;
      const ssize_t n = ::read(fds[i].fd, buf, sizeof buf);
      if (n > 0) {
        sinks[i]->append(buf, static_cast<size_t>(n));
      } else if (n == 0 || errno != EINTR) {
        ::close(fds[i].fd);
        fds[i].fd = -1;  // poll ignores negative descriptors
        --open_fds;
      }
    }
  }
  for (const pollfd& f : fds) {
    if (f.fd >= 0) ::close(f.fd);
  }
  while (::waitpid(pid, &result.status, 0) < 0) {
    if (errno != EINTR) throw ProcessingError(std::string("waitpid: ") + std::strerror(errno));
  }
  return result;
}

bool Succeeded(const ProcessResult& r) { return WIFEXITED(r.status) && WEXITSTATUS(r.status) == 0; }

std::string ExitText(int status) {
  if (WIFEXITED(status)) return "exit code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
  return "status " + std::to_string(status);
}

// The job id sbatch --parsable prints ("12" or "12;cluster").
std::string ParseJobId(const std::string& out, const std::string& script) {
  const std::string line = Trim(out.substr(0, out.find('\n')));
  const std::string id = line.substr(0, line.find(';'));
  if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos) {
    throw ProcessingError("sbatch " + script + " printed no job id: '" + Trim(out) + "'");
  }
  return id;
}

std::string Submit(const fs::path& sbatch, const std::vector<std::string>& options,
                   const fs::path& script) {
  std::vector<std::string> argv = {sbatch.string(), "--parsable"};
  argv.insert(argv.end(), options.begin(), options.end());
  argv.push_back(script.string());
  const ProcessResult r = RunProcess(argv);
  if (!Succeeded(r)) {
    const std::string err = Trim(r.err.empty() ? r.out : r.err);
    throw ProcessingError("sbatch " + script.string() + " failed (" + ExitText(r.status) +
                          "): " + (err.empty() ? "no message" : err));
  }
  return ParseJobId(r.out, script.string());
}

nlohmann::json ReadSubmissions(const fs::path& file) {
  std::ifstream in(file);
  if (!in) return nlohmann::json::array();
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (j.is_array()) return j;
  } catch (const std::exception&) {
  }
  spdlog::warn("{} is not a JSON list; starting it again", file.string());
  return nlohmann::json::array();
}

// The job ids of every earlier submission.
std::set<std::string> SubmittedJobIds(const nlohmann::json& submissions) {
  std::set<std::string> ids;
  for (const nlohmann::json& s : submissions) {
    for (const char* key : {"array_job_id", "summary_job_id"}) {
      if (s.is_object() && s.contains(key) && s[key].is_string()) ids.insert(s[key]);
    }
  }
  return ids;
}

// The jobs among `ids` that squeue lists as pending, running, suspended... (not completing),
// e.g. "12_[1-2] PENDING".
std::vector<std::string> ActiveJobs(const fs::path& squeue, const std::set<std::string>& ids) {
  // The user's jobs (listing ids with -j fails when the controller has forgotten one of them);
  // %F is the array's job id for a task and the job id otherwise.
  const ProcessResult r = RunProcess({squeue.string(), "-h", "--me", "-o", "%F|%i|%T"});
  if (!Succeeded(r)) {
    throw ProcessingError("squeue failed (" + ExitText(r.status) +
                          "), so earlier submissions cannot be checked: " + Trim(r.err));
  }
  std::vector<std::string> active;
  std::istringstream lines(r.out);
  for (std::string line; std::getline(lines, line);) {
    std::vector<std::string> f;
    std::stringstream fields(Trim(line));
    for (std::string x; std::getline(fields, x, '|');) f.push_back(x);
    if (f.size() == 3 && ids.count(f[0]) && f[2] != "COMPLETING") {
      active.push_back(f[1] + " " + f[2]);
    }
  }
  return active;
}

// #SBATCH lines shared by both scripts.
void CommonSbatchLines(const SlurmOptions& o, const fs::path& slurm_dir, std::ostringstream& s) {
  if (!o.partition.empty()) s << "#SBATCH --partition=" << o.partition << "\n";
  if (!o.account.empty()) s << "#SBATCH --account=" << o.account << "\n";
  // The jobs start in OUT/slurm, which exists, whatever the submitting shell's folder was.
  s << "#SBATCH --chdir=" << SbatchWord(slurm_dir.string(), "the output folder") << "\n";
  for (const std::string& a : o.extra_sbatch_args) {
    s << "#SBATCH " << SbatchWord(a, "slurm.extra_sbatch_args item") << "\n";
  }
}

std::string OutputPattern(const fs::path& slurm_dir, const std::string& file_pattern) {
  return SbatchWord(EscapePercent((slurm_dir / kLogsDir).string()) + "/" + file_pattern,
                    "the output folder");
}

}  // namespace

Status SlurmOptions::Check() const {
  Status s = FirstError({
      CheckWord("partition", partition, true),
      CheckTimeLimit("time_limit", time_limit),
      CheckAtLeast("cpus_per_task", cpus_per_task, 1),
      CheckAtLeast("mem_gb", mem_gb, 0),
      CheckWord("account", account, true),
      CheckAtLeast("max_parallel_tasks", max_parallel_tasks, 0),
      CheckWord("job_name", job_name, false),
      CheckTimeLimit("summary_time_limit", summary_time_limit),
  });
  if (!s.ok()) return s;
  for (const std::string& a : extra_sbatch_args) {
    if (a.size() < 2 || a[0] != '-') {
      return Status::Invalid("extra_sbatch_args item '" + a +
                             "': must be an sbatch option starting with '-' (e.g. --qos=long)");
    }
    if (a.find_first_of("\n\r\\") != std::string::npos) {
      return Status::Invalid("extra_sbatch_args item '" + a +
                             "': must not hold a newline or backslash");
    }
    if (kReservedSbatchOptions.count(SbatchOptionName(a))) {
      return Status::Invalid("extra_sbatch_args item '" + a + "': " + SbatchOptionName(a) +
                             " is set by reefmesh batch slurm itself");
    }
  }
  return Status::Ok();
}

SlurmSettings SplitSlurmSettings(const std::string& config_path,
                                 const std::vector<std::string>& overrides) {
  SlurmSettings out;
  for (const std::string& o : overrides) {
    const std::string key = o.substr(0, o.find('='));
    if (key != "slurm" && key.rfind("slurm.", 0) != 0) out.run_overrides.push_back(o);
  }
  const std::string where = config_path.empty() ? "" : config_path + ": ";
  const YAML::Node file = LoadConfigTree(config_path, {});
  YAML::Node tree = YAML::Clone(file);
  for (const std::string& o : overrides) ApplyOverride(tree, o);
  // The slurm section alone, for the jobs.
  const YAML::Node& lookup = tree;  // const: operator[] adds no key
  YAML::Node slurm_tree(YAML::NodeType::Map);
  if (lookup.IsMap() && lookup["slurm"]) slurm_tree["slurm"] = YAML::Clone(lookup["slurm"]);
  SlurmConfigSection section;
  try {
    ReadOptions(slurm_tree, "", section);
  } catch (const InputError& e) {
    throw InputError(where + e.what());
  }
  const Status slurm_status = section.Check();
  if (!slurm_status.ok()) throw InputError(where + slurm_status.message());
  out.slurm = section.slurm;
  // The rest must be a configuration the dives' runs accept.
  YAML::Node run_tree = YAML::Clone(tree);
  if (run_tree.IsMap()) run_tree.remove("slurm");
  Config config;
  try {
    ReadOptions(run_tree, "", config);
  } catch (const InputError& e) {
    throw InputError(where + e.what() + " (the keys of batch slurm itself start with slurm.)");
  }
  const Status status = config.Check();
  if (!status.ok()) throw InputError(where + status.message());
  if (!config_path.empty()) {
    out.run_config_path = fs::absolute(config_path).lexically_normal().string();
    if (file.IsMap() && file["slurm"]) {
      YAML::Node run_file = YAML::Clone(file);
      run_file.remove("slurm");
      YAML::Emitter e;
      e << run_file;
      out.run_config_text = "# " + out.run_config_path +
                            " without its slurm: section (written by reefmesh batch slurm)\n" +
                            e.c_str() + "\n";
    }
  }
  return out;
}

fs::path SlurmDir(const fs::path& out_dir) { return out_dir / "slurm"; }

std::string SlurmArrayScript(const SlurmScriptInputs& in) {
  const SlurmOptions& o = in.slurm;
  const fs::path slurm_dir = SlurmDir(in.out_dir);
  if (in.task_count < 1) throw InputError("a job array needs at least one task");
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# reefmesh batch slurm (docs/batch.md): one task per dive, task i runs line i+1 of\n"
    << "# tasks.txt. Written " << NowText() << " by reefmesh " << kVersion << ".\n"
    << "#SBATCH --job-name=" << o.job_name << "\n"
    << "#SBATCH --array=0-" << in.task_count - 1;
  if (o.max_parallel_tasks > 0) s << "%" << o.max_parallel_tasks;
  s << "\n#SBATCH --cpus-per-task=" << o.cpus_per_task << "\n";
  if (o.mem_gb > 0) s << "#SBATCH --mem=" << o.mem_gb << "G\n";
  s << "#SBATCH --time=" << o.time_limit << "\n"
    << "#SBATCH --output=" << OutputPattern(slurm_dir, "%A_%a.out") << "\n";
  CommonSbatchLines(o, slurm_dir, s);
  std::vector<std::string> run = {
      in.executable,       "batch",       "run", in.manifest_path.string(), "--out",
      in.out_dir.string(), "--no-summary"};
  std::string command;
  for (const std::string& a : run) command += ShellQuote(a) + " ";
  command += "--threads \"${SLURM_CPUS_PER_TASK:-" + std::to_string(o.cpus_per_task) + "}\"";
  if (in.retry_failed) command += " --retry-failed";
  if (!in.run_config_path.empty()) command += " --config " + ShellQuote(in.run_config_path);
  for (const std::string& set : in.run_overrides) command += " --set " + ShellQuote(set);
  command += " --dive \"$dive\"";
  s << "set -euo pipefail\n"
    << "tasks=" << ShellQuote((slurm_dir / kTasksFile).string()) << "\n"
    << "line=$((SLURM_ARRAY_TASK_ID + 1))\n"
    << "dive=$(sed -n \"${line}p\" \"$tasks\")\n"
    << "if [ -z \"$dive\" ]; then\n"
    << "  echo \"reefmesh batch slurm: $tasks has no line $line\" >&2\n"
    << "  exit 2\n"
    << "fi\n"
    << "echo \"reefmesh batch slurm: job ${SLURM_ARRAY_JOB_ID:-?} task $SLURM_ARRAY_TASK_ID: dive "
       "$dive on $(uname -n)\"\n"
    << "exec " << command << "\n";
  return s.str();
}

std::string SlurmSummaryScript(const SlurmScriptInputs& in) {
  const SlurmOptions& o = in.slurm;
  const fs::path slurm_dir = SlurmDir(in.out_dir);
  std::ostringstream s;
  s << "#!/bin/bash\n"
    << "# reefmesh batch slurm (docs/batch.md): OUT/summary.csv and summary.html once every task\n"
    << "# of the array has ended (submitted with --dependency=afterany:<array job id>).\n"
    << "#SBATCH --job-name=" << o.job_name << "-summary\n"
    << "#SBATCH --cpus-per-task=1\n";
  if (o.mem_gb > 0) s << "#SBATCH --mem=" << std::min(o.mem_gb, kSummaryMemGb) << "G\n";
  s << "#SBATCH --time=" << o.summary_time_limit << "\n"
    << "#SBATCH --output=" << OutputPattern(slurm_dir, "summary_%j.out") << "\n";
  CommonSbatchLines(o, slurm_dir, s);
  s << "set -euo pipefail\n"
    << "exec " << ShellQuote(in.executable) << " batch summary "
    << ShellQuote(in.manifest_path.string()) << " --out " << ShellQuote(in.out_dir.string())
    << "\n";
  return s.str();
}

BatchSlurmResult RunBatchSlurm(const BatchSlurmArgs& args) {
  const Manifest manifest = ReadManifest(args.manifest_path);
  const std::set<std::string> wanted(args.only_dives.begin(), args.only_dives.end());
  for (const std::string& name : wanted) {
    if (std::none_of(manifest.dives.begin(), manifest.dives.end(),
                     [&](const DiveEntry& d) { return d.name == name; })) {
      throw InputError("--dive " + name + ": no such dive in " + args.manifest_path.string());
    }
  }
  const SlurmSettings settings = SplitSlurmSettings(args.config_path, args.overrides);
  fs::path sbatch, squeue;
  if (args.submit) {
    sbatch = RequireOnPath("sbatch");
    squeue = RequireOnPath("squeue");
  }
  const fs::path out_dir = fs::absolute(args.out_dir).lexically_normal();
  const fs::path manifest_path = fs::absolute(args.manifest_path).lexically_normal();

  BatchSlurmResult result;
  result.slurm_dir = SlurmDir(out_dir);
  for (const DiveEntry& d : manifest.dives) {
    if (!wanted.empty() && !wanted.count(d.name)) continue;
    ++result.selected;
    const DiveStatus s = ReadDiveStatus(out_dir, d, manifest.base_dir);
    if (s.state == DiveState::kDone) {
      ++result.done;
    } else if (s.state == DiveState::kFailed && !args.retry_failed) {
      ++result.failed_skipped;
      spdlog::warn("{}: failed before ({}); not a task (--retry-failed makes it one)", d.name,
                   s.reason);
    } else {
      spdlog::info("{}: task {}: {}{}", d.name, result.tasks.size(), DiveStateName(s.state),
                   s.reason.empty() ? "" : " (" + s.reason + ")");
      result.tasks.push_back(d.name);
    }
  }
  if (result.tasks.empty()) return result;  // nothing written, nothing submitted

  // tasks.txt is read by each task when it starts: never rewritten under a running array.
  const fs::path submissions_file = result.slurm_dir / kSubmissionsFile;
  nlohmann::json submissions = ReadSubmissions(submissions_file);
  const std::set<std::string> earlier = SubmittedJobIds(submissions);
  if (!earlier.empty()) {
    if (squeue.empty()) {
      if (const auto found = FindOnPath("squeue")) squeue = *found;
    }
    if (squeue.empty()) {
      spdlog::warn("squeue not found: cannot check that the jobs of {} have ended",
                   submissions_file.string());
    } else {
      const std::vector<std::string> active = ActiveJobs(squeue, earlier);
      if (!active.empty()) {
        std::string list;
        for (const std::string& a : active) list += (list.empty() ? "" : ", ") + a;
        throw InputError("a submission for " + out_dir.string() + " is still queued or running (" +
                         list +
                         "): wait until it ends (squeue --me), or scancel it, then submit again");
      }
    }
  }

  SlurmScriptInputs in;
  in.slurm = settings.slurm;
  in.executable = args.executable.empty() ? ThisExecutablePath() : args.executable;
  in.manifest_path = manifest_path;
  in.out_dir = out_dir;
  in.run_config_path = settings.run_config_path;
  in.run_overrides = settings.run_overrides;
  in.retry_failed = args.retry_failed;
  in.task_count = static_cast<int>(result.tasks.size());
  fs::create_directories(result.slurm_dir / kLogsDir);
  if (!settings.run_config_text.empty()) {
    in.run_config_path = (result.slurm_dir / kRunConfigFile).string();
    WriteTextAtomically(in.run_config_path, settings.run_config_text);
  }
  std::string tasks_text;
  for (const std::string& t : result.tasks) tasks_text += t + "\n";
  const std::string array_text = SlurmArrayScript(in);
  const std::string summary_text = SlurmSummaryScript(in);
  const fs::path array_script = result.slurm_dir / kArrayScript;
  const fs::path summary_script = result.slurm_dir / kSummaryScript;
  WriteTextAtomically((result.slurm_dir / kTasksFile).string(), tasks_text);
  WriteTextAtomically(array_script.string(), array_text);
  WriteTextAtomically(summary_script.string(), summary_text);
  if (!args.submit) return result;

  result.array_job_id = Submit(sbatch, {}, array_script);
  nlohmann::json record = {
      {"submitted_at", NowText()},          {"array_job_id", result.array_job_id},
      {"summary_job_id", nullptr},          {"tasks", result.tasks},
      {"manifest", manifest_path.string()}, {"reefmesh_version", kVersion}};
  submissions.push_back(record);
  // Recorded at once: a later submission must see this array even if the next sbatch fails.
  WriteTextAtomically(submissions_file.string(), submissions.dump(2) + "\n");
  try {
    result.summary_job_id =
        Submit(sbatch, {"--dependency=afterany:" + result.array_job_id}, summary_script);
  } catch (const ProcessingError& e) {
    throw ProcessingError(std::string(e.what()) + "; the array job " + result.array_job_id +
                          " was submitted: submit the summary with sbatch --dependency=afterany:" +
                          result.array_job_id + " " + ShellQuote(summary_script.string()));
  }
  submissions.back()["summary_job_id"] = result.summary_job_id;
  WriteTextAtomically(submissions_file.string(), submissions.dump(2) + "\n");
  return result;
}

std::string BatchSlurmReport(const BatchSlurmResult& r, bool submitted) {
  std::ostringstream s;
  const std::string counts = std::to_string(r.tasks.size()) + " to run, " + std::to_string(r.done) +
                             " done, " + std::to_string(r.failed_skipped) +
                             " failed (not retried) of " + std::to_string(r.selected) + " dives";
  if (r.tasks.empty()) {
    s << "batch slurm: nothing to do (" << counts << "): no job submitted, nothing written"
      << (r.failed_skipped > 0 ? "; --retry-failed makes the failed dives tasks" : "") << "\n";
    return s.str();
  }
  std::string names;
  for (const std::string& t : r.tasks) names += (names.empty() ? "" : ", ") + t;
  const fs::path array_script = r.slurm_dir / kArrayScript;
  const fs::path summary_script = r.slurm_dir / kSummaryScript;
  if (submitted) {
    s << "batch slurm: " << counts << "\n"
      << "submitted array job " << r.array_job_id << " (" << r.tasks.size() << " tasks: " << names
      << ")\n"
      << "submitted summary job " << r.summary_job_id << " (afterany:" << r.array_job_id << ")\n"
      << "logs: " << (r.slurm_dir / kLogsDir).string() << "/" << r.array_job_id
      << "_<task>.out; state: sacct -j " << r.array_job_id << " --format=JobID,State\n";
    return s.str();
  }
  s << "batch slurm: " << counts << "\n"
    << "wrote " << (r.slurm_dir / kTasksFile).string() << " (" << names << "), "
    << array_script.string() << ", " << summary_script.string() << "\n"
    << "to submit (or run again with --submit, which also records the job ids):\n"
    << "  id=$(sbatch --parsable " << ShellQuote(array_script.string()) << ")\n"
    << "  sbatch --parsable --dependency=afterany:${id%%;*} " << ShellQuote(summary_script.string())
    << "\n";
  return s.str();
}

}  // namespace reefmesh
