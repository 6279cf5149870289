#include "batch_command.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <spdlog/spdlog.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <deque>
#include <exception>
#include <fstream>
#include <iostream>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <thread>

#include "batch/card_scan.h"
#include "calib/report.h"
#include "config.h"
#include "reefmesh/version.h"
#include "util/atomic_file.h"
#include "util/html.h"
#include "util/status.h"

extern char** environ;

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

constexpr const char* kRecordFile = "batch_dive.json";
constexpr const char* kLogFile = "batch.log";
// Held (flock) by the batch and inherited by the dive's subprocesses while a dive runs, so that a
// second batch on the same folder, or a rerun while orphaned children of a killed batch still
// run, skips the dive instead of writing into it at the same time.
constexpr const char* kLockFile = "batch.lock";
// The child's descriptor of the inherited lock (above stdin/stdout/stderr).
constexpr int kChildLockFd = 3;
// The parent keeps its lock descriptors at or above this, so that none is kChildLockFd.
constexpr int kParentMinFd = 10;
// Width of the preview thumbnails in summary.html.
constexpr int kThumbnailWidthPx = 240;

std::string NowText() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  localtime_r(&t, &tm);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S%z", &tm);
  return buf;
}

std::optional<nlohmann::json> ReadJsonFile(const fs::path& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  try {
    return nlohmann::json::parse(in);
  } catch (const std::exception&) {
    return std::nullopt;  // half-written by an older version, or damaged: as if absent
  }
}

std::optional<double> Number(const nlohmann::json& j, const std::vector<std::string>& keys) {
  const nlohmann::json* node = &j;
  for (const std::string& k : keys) {
    if (!node->is_object() || !node->contains(k)) return std::nullopt;
    node = &(*node)[k];
  }
  if (!node->is_number()) return std::nullopt;
  return node->get<double>();
}

bool RunComplete(const fs::path& dive_out) {
  const auto run = ReadJsonFile(dive_out / "run.json");
  return run && run->value("status", "") == "complete";
}

int FinishedPairs(const fs::path& dive_out) {
  int n = 0;
  std::error_code ec;
  for (fs::directory_iterator it(dive_out / "pairs", ec); !ec && it != fs::directory_iterator();
       it.increment(ec)) {
    n += fs::exists(it->path() / "row.json");
  }
  return n;
}

// True when another process holds the dive's lock (a dive running now).
bool LockHeldElsewhere(const fs::path& dive_out) {
  const int fd = ::open((dive_out / kLockFile).c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return false;
  const bool held = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);
  return held;
}

std::string Join(const std::vector<std::string>& items, const std::string& sep) {
  std::string s;
  for (const std::string& i : items) {
    if (!s.empty()) s += sep;
    s += i;
  }
  return s;
}

std::string ChapterArg(const std::vector<fs::path>& chapters, const fs::path& list_file) {
  std::vector<std::string> items;
  for (const fs::path& p : chapters) {
    if (p.string().find(',') != std::string::npos) return list_file.string();
    items.push_back(p.string());
  }
  return Join(items, ",");
}

}  // namespace

std::string ShellQuote(const std::string& s) {
  if (!s.empty() &&
      s.find_first_not_of(
          "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./=,:+@%") ==
          std::string::npos) {
    return s;
  }
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

namespace {

std::string CommandText(const std::vector<std::string>& argv) {
  std::vector<std::string> q;
  for (const std::string& a : argv) q.push_back(ShellQuote(a));
  return Join(q, " ");
}

std::string ExitText(int status) {
  if (WIFEXITED(status)) return "exited with code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int sig = WTERMSIG(status);
    const char* name = sigabbrev_np(sig);
    return std::string("killed by signal ") + std::to_string(sig) +
           (name ? std::string(" (SIG") + name + ")" : "");
  }
  return "ended (status " + std::to_string(status) + ")";
}

uintmax_t FileSize(const fs::path& p) {
  std::error_code ec;
  const uintmax_t n = fs::file_size(p, ec);
  return ec ? 0 : n;
}

// This executable's path; /proc/self/exe itself when the file was replaced (a rebuild during a
// batch) so that the dives still run the same program.
std::string ThisExecutable() {
  std::error_code ec;
  const std::string path = fs::read_symlink("/proc/self/exe", ec).string();
  const std::string deleted = " (deleted)";
  if (ec || path.empty() ||
      (path.size() > deleted.size() &&
       path.compare(path.size() - deleted.size(), deleted.size(), deleted) == 0)) {
    return "/proc/self/exe";
  }
  return path;
}

// --- Signals: forwarded to the running children; no new dive starts after one arrived. ---

std::atomic<pid_t> g_children[kMaxBatchJobs];
volatile sig_atomic_t g_stop_signal = 0;
static_assert(std::atomic<pid_t>::is_always_lock_free, "signal handler reads child pids");

extern "C" void OnBatchSignal(int sig) {
  g_stop_signal = sig;
  for (auto& child : g_children) {
    const pid_t pid = child.load();
    if (pid > 0) ::kill(pid, sig);
  }
}

// Installs the forwarding handlers (no SA_RESTART: waitpid returns EINTR) and restores the
// previous ones on destruction.
class SignalForwarding {
 public:
  SignalForwarding() {
    g_stop_signal = 0;
    for (auto& child : g_children) child.store(0);
    struct sigaction sa {};
    sa.sa_handler = OnBatchSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;
    sigaction(SIGINT, &sa, &old_int_);
    sigaction(SIGTERM, &sa, &old_term_);
  }
  ~SignalForwarding() {
    sigaction(SIGINT, &old_int_, nullptr);
    sigaction(SIGTERM, &old_term_, nullptr);
  }
  SignalForwarding(const SignalForwarding&) = delete;
  SignalForwarding& operator=(const SignalForwarding&) = delete;

 private:
  struct sigaction old_int_ {
  }, old_term_{};
};

// Blocks SIGINT/SIGTERM for its lifetime: a signal cannot fall between the stop check, the spawn
// and the registration of the child's pid (it is delivered, and forwarded, on unblocking).
class BlockStopSignals {
 public:
  BlockStopSignals() {
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigprocmask(SIG_BLOCK, &set, &old_);
  }
  ~BlockStopSignals() { sigprocmask(SIG_SETMASK, &old_, nullptr); }
  BlockStopSignals(const BlockStopSignals&) = delete;
  BlockStopSignals& operator=(const BlockStopSignals&) = delete;

 private:
  sigset_t old_;
};

// Starts argv[0] with stdout and stderr appended to `log_path`, stdin from /dev/null, the dive's
// lock as kChildLockFd, default signal handling and an empty signal mask. Returns the pid, or
// throws ProcessingError with the reason.
pid_t Spawn(const std::vector<std::string>& argv, const fs::path& log_path, int lock_fd) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND,
                                   0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  if (lock_fd >= 0) posix_spawn_file_actions_adddup2(&actions, lock_fd, kChildLockFd);
  posix_spawnattr_t attr;
  posix_spawnattr_init(&attr);
  sigset_t none, defaults;
  sigemptyset(&none);
  sigemptyset(&defaults);
  sigaddset(&defaults, SIGINT);
  sigaddset(&defaults, SIGTERM);
  posix_spawnattr_setsigmask(&attr, &none);
  posix_spawnattr_setsigdefault(&attr, &defaults);
  posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &actions, &attr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  posix_spawnattr_destroy(&attr);
  if (rc != 0) throw ProcessingError("cannot start " + argv[0] + ": " + std::strerror(rc));
  return pid;
}

// Opens and locks OUT/<name>/batch.lock without waiting; -1 when another process holds it.
int TryLockDive(const fs::path& dive_out) {
  const int fd = ::open((dive_out / kLockFile).c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0)
    throw ProcessingError("cannot open " + (dive_out / kLockFile).string() + ": " +
                          std::strerror(errno));
  const int high = ::fcntl(fd, F_DUPFD_CLOEXEC, kParentMinFd);
  ::close(fd);
  if (high < 0)
    throw ProcessingError(std::string("cannot duplicate a lock descriptor: ") +
                          std::strerror(errno));
  if (::flock(high, LOCK_EX | LOCK_NB) != 0) {
    if (errno == EWOULDBLOCK) {
      ::close(high);
      return -1;
    }
    // A file system without flock (Lustre mounted without -o flock): run unguarded.
    spdlog::warn("cannot lock {} ({}): running the dive without the guard against a second batch",
                 (dive_out / kLockFile).string(), std::strerror(errno));
  }
  return high;
}

// Removes the outputs of a different manifest entry (everything but the lock).
void RemoveStaleOutputs(const fs::path& dive_out) {
  for (const fs::directory_entry& e : fs::directory_iterator(dive_out)) {
    if (e.path().filename() != kLockFile) fs::remove_all(e.path());
  }
}

void AppendToLog(const fs::path& log_path, const std::string& line) {
  std::ofstream out(log_path, std::ios::app);
  out << line << "\n";
  if (!out) throw ProcessingError("cannot write " + log_path.string());
}

std::string FormatNumber(const std::optional<double>& v, int digits) {
  if (!v || !std::isfinite(*v)) return "";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, *v);
  return buf;
}

std::string CsvCell(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s)
    q += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' || c == '\r' ? ' ' : c);
  return q + "\"";
}

// The dive's preview.png, kThumbnailWidthPx wide, as a PNG data URI ("" when there is none).
std::string ThumbnailDataUri(const fs::path& preview) {
  std::error_code ec;
  if (!fs::is_regular_file(preview, ec)) return "";
  const cv::Mat image = cv::imread(preview.string(), cv::IMREAD_COLOR);
  if (image.empty()) return "";
  cv::Mat thumb = image;
  if (image.cols > kThumbnailWidthPx) {
    const int height = std::max(1, static_cast<int>(std::lround(static_cast<double>(image.rows) *
                                                                kThumbnailWidthPx / image.cols)));
    cv::resize(image, thumb, cv::Size(kThumbnailWidthPx, height), 0, 0, cv::INTER_AREA);
  }
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", thumb, png)) return "";
  return "data:image/png;base64," + Base64Encode(png);
}

// Columns of summary.csv: header and the formatted value.
struct SummaryColumn {
  const char* header;
  std::string (*value)(const DiveSummaryRow&);
};

const SummaryColumn kSummaryColumns[] = {
    {"name", [](const DiveSummaryRow& r) { return r.name; }},
    {"status", [](const DiveSummaryRow& r) { return std::string(DiveStateName(r.state)); }},
    {"reason", [](const DiveSummaryRow& r) { return r.reason; }},
    {"video_duration_s",
     [](const DiveSummaryRow& r) { return FormatNumber(r.video_duration_s, 2); }},
    {"pairs", [](const DiveSummaryRow& r) { return FormatNumber(r.pairs, 0); }},
    {"resumed_pairs", [](const DiveSummaryRow& r) { return FormatNumber(r.resumed_pairs, 0); }},
    {"segments", [](const DiveSummaryRow& r) { return FormatNumber(r.segments, 0); }},
    {"area_m2", [](const DiveSummaryRow& r) { return FormatNumber(r.planar_area_m2, 3); }},
    {"surface_area_m2", [](const DiveSummaryRow& r) { return FormatNumber(r.surface_area_m2, 3); }},
    {"rugosity", [](const DiveSummaryRow& r) { return FormatNumber(r.rugosity, 3); }},
    {"height_range_m", [](const DiveSummaryRow& r) { return FormatNumber(r.height_range_m, 3); }},
    {"median_error_mm", [](const DiveSummaryRow& r) { return FormatNumber(r.median_mm, 2); }},
    {"p90_error_mm", [](const DiveSummaryRow& r) { return FormatNumber(r.p90_mm, 2); }},
    {"completeness", [](const DiveSummaryRow& r) { return FormatNumber(r.completeness, 3); }},
    {"ate_rmse_mm", [](const DiveSummaryRow& r) { return FormatNumber(r.ate_rmse_mm, 2); }},
    {"wall_s", [](const DiveSummaryRow& r) { return FormatNumber(r.wall_s, 1); }},
    {"real_time_factor",
     [](const DiveSummaryRow& r) { return FormatNumber(r.real_time_factor, 3); }},
    {"out", [](const DiveSummaryRow& r) { return r.dive_out.filename().string(); }},
};

// A dive being run by this batch: its entry, record, current subprocess.
struct DiveJob {
  const DiveEntry* dive = nullptr;
  fs::path dive_out;
  nlohmann::json record;
  int lock_fd = -1;
  pid_t pid = -1;
  bool in_eval = false;
  uintmax_t log_offset = 0;  // batch.log size before this attempt: its errors are after it
  std::chrono::steady_clock::time_point start;
};

void WriteRecord(const DiveJob& job) {
  WriteTextAtomically((job.dive_out / kRecordFile).string(), job.record.dump(2) + "\n");
}

}  // namespace

const char* DiveStateName(DiveState state) {
  switch (state) {
    case DiveState::kPending:
      return "pending";
    case DiveState::kPartial:
      return "partial";
    case DiveState::kDone:
      return "done";
    case DiveState::kFailed:
      return "failed";
  }
  return "pending";
}

fs::path DiveOutDir(const fs::path& out_dir, const DiveEntry& dive) { return out_dir / dive.name; }

namespace {

// ReadDiveStatus; `check_lock` false when this process holds the dive's lock itself.
DiveStatus DiveStatusFromFiles(const fs::path& out_dir, const DiveEntry& dive,
                               const fs::path& manifest_base_dir, bool check_lock) {
  DiveStatus s;
  const fs::path dir = DiveOutDir(out_dir, dive);
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    s.reason = "not started";
    return s;
  }
  const std::optional<nlohmann::json> record = ReadJsonFile(dir / kRecordFile);
  if (record) s.record = *record;
  const std::string fingerprint = DiveFingerprint(dive, manifest_base_dir);
  if (record && record->value("fingerprint", "") != fingerprint) {
    s.stale = true;
    s.reason = "manifest entry changed since the last run: starts afresh";
    return s;
  }
  const std::string state = record ? record->value("state", "") : "";
  const bool running = check_lock && LockHeldElsewhere(dir);
  if (state == "done" && RunComplete(dir) && (dive.gt.empty() || fs::exists(dir / "eval.json"))) {
    s.state = DiveState::kDone;
    return s;
  }
  if (state == "failed" && !running) {
    s.state = DiveState::kFailed;
    s.reason = record->value("reason", "failed");
    return s;
  }
  const int pairs = FinishedPairs(dir);
  const bool complete = RunComplete(dir);
  if (running) {
    s.state = DiveState::kPartial;
    s.reason = "running now (" + std::to_string(pairs) + " pairs finished)";
  } else if (complete) {
    s.state = DiveState::kPartial;
    s.reason = !dive.gt.empty() && !fs::exists(dir / "eval.json")
                   ? "run complete, eval missing: a rerun scores it"
                   : "run complete but not recorded: a rerun checks it";
  } else if (pairs > 0 || fs::exists(dir / "run.json")) {
    s.state = DiveState::kPartial;
    s.reason = (state == "interrupted" ? "interrupted after " : "stopped after ") +
               std::to_string(pairs) + " pairs: a rerun resumes";
  } else {
    s.reason = state == "running" || state == "interrupted" ? "stopped before the first pair"
                                                            : "not started";
  }
  return s;
}

}  // namespace

DiveStatus ReadDiveStatus(const fs::path& out_dir, const DiveEntry& dive,
                          const fs::path& manifest_base_dir) {
  return DiveStatusFromFiles(out_dir, dive, manifest_base_dir, true);
}

std::optional<std::string> PrecheckDive(const DiveEntry& dive, const BatchDiveSettings& settings) {
  auto check_video = [](const fs::path& p, const char* side) -> std::optional<std::string> {
    std::error_code ec;
    if (!fs::exists(p, ec)) return std::string(side) + " video " + p.string() + " does not exist";
    if (!fs::is_regular_file(p, ec))
      return std::string(side) + " video " + p.string() + " is not a file";
    if (fs::file_size(p, ec) == 0) return std::string(side) + " video " + p.string() + " is empty";
    std::ifstream in(p, std::ios::binary);
    char byte;
    if (!in || !in.read(&byte, 1))
      return std::string(side) + " video " + p.string() + " cannot be read";
    return std::nullopt;
  };
  for (const fs::path& p : dive.left) {
    if (auto r = check_video(p, "left")) return r;
  }
  for (const fs::path& p : dive.right) {
    if (auto r = check_video(p, "right")) return r;
  }
  std::error_code ec;
  if (dive.calib.empty()) {
    return std::string("no calibration: add calib: to the manifest entry (the scan found none)");
  }
  if (!fs::is_regular_file(dive.calib, ec))
    return "calibration " + dive.calib.string() + " does not exist";
  if (!std::ifstream(dive.calib)) return "calibration " + dive.calib.string() + " cannot be read";
  if (!dive.gt.empty() && !fs::is_regular_file(dive.gt / kSyntheticDiveMarker, ec)) {
    return "ground truth folder " + dive.gt.string() + " has no " + kSyntheticDiveMarker;
  }
  std::vector<std::string> sets = settings.overrides;
  sets.insert(sets.end(), dive.overrides.begin(), dive.overrides.end());
  try {
    LoadConfig(settings.config_path, sets);
  } catch (const InputError& e) {
    return std::string("configuration: ") + e.what();
  }
  return std::nullopt;
}

std::vector<std::string> DiveRunCommand(const DiveEntry& dive, const fs::path& dive_out,
                                        const BatchDiveSettings& settings) {
  std::vector<std::string> argv = {settings.executable,
                                   "run",
                                   "--left",
                                   ChapterArg(dive.left, dive_out / "left_chapters.txt"),
                                   "--right",
                                   ChapterArg(dive.right, dive_out / "right_chapters.txt"),
                                   "--calib",
                                   dive.calib.string(),
                                   "--out",
                                   dive_out.string()};
  if (dive.offset_frames) {
    argv.push_back("--offset");
    argv.push_back(std::to_string(*dive.offset_frames));
  }
  if (!settings.config_path.empty()) {
    argv.push_back("--config");
    argv.push_back(settings.config_path);
  }
  for (const std::vector<std::string>* sets : {&settings.overrides, &dive.overrides}) {
    for (const std::string& s : *sets) {
      argv.push_back("--set");
      argv.push_back(s);
    }
  }
  argv.push_back("--threads");
  argv.push_back(std::to_string(settings.threads));
  return argv;
}

void WriteChapterListFiles(const DiveEntry& dive, const fs::path& dive_out) {
  for (const auto& [chapters, file] :
       {std::pair{&dive.left, "left_chapters.txt"}, std::pair{&dive.right, "right_chapters.txt"}}) {
    const fs::path list = dive_out / file;
    if (ChapterArg(*chapters, list) != list.string()) continue;
    std::string text = "# chapters in order (reefmesh batch)\n";
    for (const fs::path& p : *chapters) text += p.string() + "\n";
    WriteTextAtomically(list.string(), text);
  }
}

std::vector<std::string> DiveEvalCommand(const DiveEntry& dive, const fs::path& dive_out,
                                         const BatchDiveSettings& settings) {
  if (dive.gt.empty()) return {};
  return {settings.executable,
          "eval",
          "--gt",
          dive.gt.string(),
          "--mesh",
          (dive_out / "mesh.ply").string(),
          "--trajectory",
          (dive_out / "trajectory.txt").string(),
          "--out",
          (dive_out / "eval.json").string()};
}

std::string LastErrorLine(const fs::path& log_path, uintmax_t from) {
  std::ifstream in(log_path, std::ios::binary);
  if (!in) return "";
  in.seekg(static_cast<std::streamoff>(from));
  // spdlog's pattern in main.cc: "[HH:MM:SS] error message" (colour codes only on terminals).
  static const std::regex error_line(R"(^\[[0-9:.]+\] (?:error|critical) (.*)$)");
  std::string last, line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::smatch m;
    if (std::regex_match(line, m, error_line)) last = m[1];
  }
  return last;
}

std::vector<DiveSummaryRow> CollectBatchSummary(const Manifest& manifest, const fs::path& out_dir) {
  std::vector<DiveSummaryRow> rows;
  for (const DiveEntry& dive : manifest.dives) {
    DiveSummaryRow row;
    row.name = dive.name;
    row.dive_out = DiveOutDir(out_dir, dive);
    const DiveStatus status = ReadDiveStatus(out_dir, dive, manifest.base_dir);
    row.state = status.state;
    row.reason = status.reason;
    if (!status.stale) {
      if (const auto run = ReadJsonFile(row.dive_out / "run.json")) {
        row.video_duration_s = Number(*run, {"video", "duration_s"});
        row.pairs = Number(*run, {"counts", "pairs"});
        row.resumed_pairs = Number(*run, {"counts", "resumed_pairs"});
        row.wall_s = Number(*run, {"wall_s"});
        row.real_time_factor = Number(*run, {"real_time_factor"});
        const nlohmann::json segments =
            run->value("map", nlohmann::json::object()).value("segments", nlohmann::json::array());
        row.segments = static_cast<double>(segments.size());
        // Area over every segment (each is its own map of a part of the dive); rugosity of
        // them all together; height range of segment 0, the main outputs.
        double planar = 0, surface = 0;
        bool any = false;
        for (const nlohmann::json& seg : segments) {
          const auto p = Number(seg, {"metrics", "planar_area_m2"});
          const auto s = Number(seg, {"metrics", "surface_area_m2"});
          if (p && s) {
            planar += *p;
            surface += *s;
            any = true;
          }
        }
        if (any) {
          row.planar_area_m2 = planar;
          row.surface_area_m2 = surface;
          if (planar > 0) row.rugosity = surface / planar;
        }
        if (!segments.empty())
          row.height_range_m = Number(segments[0], {"metrics", "height_range_m"});
      }
      if (const auto eval = ReadJsonFile(row.dive_out / "eval.json")) {
        row.median_mm = Number(*eval, {"accuracy", "median_mm"});
        row.p90_mm = Number(*eval, {"accuracy", "p90_mm"});
        row.completeness = Number(*eval, {"completeness", "fraction"});
        row.ate_rmse_mm = Number(*eval, {"trajectory", "ate_rmse_mm"});
      }
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

std::string BatchSummaryCsv(const std::vector<DiveSummaryRow>& rows) {
  std::string csv;
  for (const SummaryColumn& c : kSummaryColumns) {
    if (!csv.empty()) csv += ',';
    csv += c.header;
  }
  csv += "\n";
  for (const DiveSummaryRow& r : rows) {
    std::string line;
    for (size_t i = 0; i < std::size(kSummaryColumns); ++i) {
      if (i > 0) line += ',';
      line += CsvCell(kSummaryColumns[i].value(r));
    }
    csv += line + "\n";
  }
  return csv;
}

std::string BatchSummaryHtml(const std::vector<DiveSummaryRow>& rows, const std::string& title) {
  std::map<DiveState, int> counts;
  for (const DiveSummaryRow& r : rows) ++counts[r.state];
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>" << HtmlEscape(title)
    << "</title>\n"
    << "<style>\n"
       "body{font-family:sans-serif;margin:1.5em;color:#222}\n"
       "table{border-collapse:collapse;font-size:0.9em}\n"
       "th,td{border:1px solid #bbb;padding:4px 6px;vertical-align:top}\n"
       "th{background:#e8eef4;text-align:left}\n"
       "td.num{text-align:right;font-variant-numeric:tabular-nums}\n"
       "tr.failed td{background:#fbe3e3}\n"
       "tr.failed td.reason{color:#a00;font-weight:bold}\n"
       "tr.partial td,tr.pending td{background:#fdf6dc}\n"
       "img{display:block}\n"
       "</style></head><body>\n";
  h << "<h1>" << HtmlEscape(title) << "</h1>\n<p>" << rows.size()
    << " dives: " << counts[DiveState::kDone] << " done, " << counts[DiveState::kFailed]
    << " failed, " << counts[DiveState::kPartial] << " partial, " << counts[DiveState::kPending]
    << " pending. reefmesh " << HtmlEscape(kVersion) << ", " << HtmlEscape(NowText())
    << ".</p>\n<table>\n<tr><th>preview</th>";
  for (const SummaryColumn& c : kSummaryColumns) h << "<th>" << HtmlEscape(c.header) << "</th>";
  h << "</tr>\n";
  for (const DiveSummaryRow& r : rows) {
    h << "<tr class=\"" << DiveStateName(r.state) << "\"><td>";
    const std::string thumb = ThumbnailDataUri(r.dive_out / "preview.png");
    if (!thumb.empty())
      h << "<img alt=\"preview of " << HtmlEscape(r.name) << "\" src=\"" << thumb << "\">";
    h << "</td>";
    for (const SummaryColumn& c : kSummaryColumns) {
      const std::string header = c.header;
      const bool text =
          header == "name" || header == "status" || header == "reason" || header == "out";
      h << "<td class=\""
        << (header == "reason" ? "reason"
            : text             ? "text"
                               : "num")
        << "\">" << HtmlEscape(c.value(r)) << "</td>";
    }
    h << "</tr>\n";
  }
  h << "</table>\n</body></html>\n";
  return h.str();
}

std::vector<DiveSummaryRow> WriteBatchSummary(const Manifest& manifest, const fs::path& out_dir,
                                              const std::string& title) {
  fs::create_directories(out_dir);
  const std::vector<DiveSummaryRow> rows = CollectBatchSummary(manifest, out_dir);
  WriteTextAtomically((out_dir / "summary.csv").string(), BatchSummaryCsv(rows));
  WriteTextAtomically((out_dir / "summary.html").string(), BatchSummaryHtml(rows, title));
  return rows;
}

std::string BatchResultLine(const BatchResult& r) {
  return "batch: " + std::to_string(r.done) + " done, " + std::to_string(r.failed) + " failed, " +
         std::to_string(r.partial) + " partial, " + std::to_string(r.pending) + " pending of " +
         std::to_string(r.done + r.failed + r.partial + r.pending) + " dives; " +
         std::to_string(r.started) + " started" +
         (r.interrupted ? "; interrupted: a rerun resumes" : "");
}

Manifest ScanCardToManifest(const fs::path& root, const fs::path& manifest_path) {
  Manifest m = ScanCard(root, {manifest_path});
  WriteManifest(m, manifest_path);
  m.base_dir = fs::absolute(manifest_path).parent_path();
  return m;
}

BatchResult RunBatch(const BatchRunArgs& args) {
  if (args.jobs < 1 || args.jobs > kMaxBatchJobs) {
    throw InputError("--jobs " + std::to_string(args.jobs) + ": must be in [1, " +
                     std::to_string(kMaxBatchJobs) + "]");
  }
  if (args.threads < 0)
    throw InputError("--threads " + std::to_string(args.threads) + ": must be >= 0");
  const Manifest manifest = ReadManifest(args.manifest_path);
  std::set<std::string> wanted(args.only_dives.begin(), args.only_dives.end());
  for (const std::string& name : wanted) {
    if (std::none_of(manifest.dives.begin(), manifest.dives.end(),
                     [&](const DiveEntry& d) { return d.name == name; })) {
      throw InputError("--dive " + name + ": no such dive in " + args.manifest_path.string());
    }
  }
  BatchDiveSettings settings;
  settings.executable = args.executable.empty() ? ThisExecutable() : args.executable;
  const int cores = std::max(1u, std::thread::hardware_concurrency());
  settings.threads = args.threads > 0 ? args.threads : std::max(1, cores / args.jobs);
  settings.config_path = args.config_path.empty() ? "" : fs::absolute(args.config_path).string();
  settings.overrides = args.overrides;
  fs::create_directories(args.out_dir);
  const fs::path out_dir = fs::absolute(args.out_dir).lexically_normal();

  std::vector<const DiveEntry*> selected;
  for (const DiveEntry& d : manifest.dives) {
    if (wanted.empty() || wanted.count(d.name)) selected.push_back(&d);
  }
  spdlog::info("batch: {} dives of {}, {} at once, {} threads each; outputs in {}", selected.size(),
               args.manifest_path.string(), args.jobs, settings.threads, out_dir.string());

  // What to start, in manifest order; the rest is logged as skipped.
  std::deque<const DiveEntry*> queue;
  for (const DiveEntry* d : selected) {
    const DiveStatus s = ReadDiveStatus(out_dir, *d, manifest.base_dir);
    if (s.state == DiveState::kDone) {
      spdlog::info("{}: skipped, done", d->name);
    } else if (s.state == DiveState::kFailed && !args.retry_failed) {
      spdlog::warn("{}: skipped, failed before ({}); --retry-failed runs it again", d->name,
                   s.reason);
    } else {
      queue.push_back(d);
    }
  }

  BatchResult result;
  SignalForwarding forwarding;
  std::vector<DiveJob> slots(args.jobs);
  int running = 0;
  bool stop_logged = false;

  auto finish = [&](DiveJob& job, const std::string& state, const std::string& reason, int status) {
    job.record["state"] = state;
    job.record["reason"] = reason;
    job.record["finished_at"] = NowText();
    job.record["wall_s"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - job.start).count();
    if (status >= 0) job.record["exit"] = ExitText(status);
    WriteRecord(job);
    if (job.lock_fd >= 0) ::close(job.lock_fd);
    const std::string name = job.dive->name;
    const double wall = job.record["wall_s"].get<double>();
    if (state == "done") {
      spdlog::info("{}: done in {:.1f} s", name, wall);
    } else if (state == "failed") {
      spdlog::error("{}: failed: {}", name, reason);
    } else {
      spdlog::warn("{}: {} ({}); a rerun resumes", name, state, reason);
    }
    job = DiveJob();
  };

  // Starts a subprocess for the job in `slot`; a dive that cannot be started (no stop signal)
  // is finished as failed. False when nothing was started.
  auto spawn = [&](int slot, const std::vector<std::string>& argv) {
    BlockStopSignals block;
    DiveJob& job = slots[slot];
    if (g_stop_signal) {
      finish(job, "interrupted",
             job.in_eval ? "run complete, eval not started" : "stopped before it started", -1);
      return false;
    }
    const fs::path log = job.dive_out / kLogFile;
    job.log_offset = FileSize(log);
    AppendToLog(log, "==== " + NowText() + " reefmesh batch: " + CommandText(argv));
    try {
      job.pid = Spawn(argv, log, job.lock_fd);
    } catch (const ProcessingError& e) {
      finish(job, "failed", e.what(), -1);  // e.g. too many processes: the other dives go on
      return false;
    }
    g_children[slot].store(job.pid);
    ++running;
    return true;
  };

  // After a complete run: eval for a dive with ground truth, else done.
  auto after_run = [&](int slot, int status) {
    DiveJob& job = slots[slot];
    const std::vector<std::string> eval = DiveEvalCommand(*job.dive, job.dive_out, settings);
    if (eval.empty()) {
      finish(job, "done", "", status);
      return;
    }
    job.in_eval = true;
    job.record["stage"] = "eval";
    WriteRecord(job);
    if (!spawn(slot, eval)) return;
    spdlog::info("{}: run complete, scoring: {}", job.dive->name, CommandText(eval));
  };

  auto start_next = [&](int slot) {
    const DiveEntry* dive = queue.front();
    queue.pop_front();
    DiveJob& job = slots[slot];
    job.dive = dive;
    job.dive_out = DiveOutDir(out_dir, *dive);
    job.start = std::chrono::steady_clock::now();
    fs::create_directories(job.dive_out);
    job.lock_fd = TryLockDive(job.dive_out);
    if (job.lock_fd < 0) {
      spdlog::warn("{}: skipped, another process is running it (holds {})", dive->name, kLockFile);
      job = DiveJob();
      return;
    }
    // Under the lock: the state may have changed since the queue was made.
    const DiveStatus s = DiveStatusFromFiles(out_dir, *dive, manifest.base_dir, false);
    if (s.state == DiveState::kDone || (s.state == DiveState::kFailed && !args.retry_failed)) {
      ::close(job.lock_fd);
      job = DiveJob();
      return;
    }
    if (s.stale) {
      spdlog::info("{}: manifest entry changed since the last run: removing its old outputs",
                   dive->name);
      RemoveStaleOutputs(job.dive_out);
    }
    const std::vector<std::string> run = DiveRunCommand(*dive, job.dive_out, settings);
    const std::vector<std::string> eval = DiveEvalCommand(*dive, job.dive_out, settings);
    job.record = {{"name", dive->name},
                  {"fingerprint", DiveFingerprint(*dive, manifest.base_dir)},
                  {"inputs", DiveInputsJson(*dive, manifest.base_dir)},
                  {"manifest", fs::absolute(args.manifest_path).string()},
                  {"state", "running"},
                  {"stage", "precheck"},
                  {"started_at", NowText()},
                  {"reefmesh_version", kVersion},
                  {"run_command", run},
                  {"eval_command", eval.empty() ? nlohmann::json() : nlohmann::json(eval)},
                  {"batch",
                   {{"config", settings.config_path},
                    {"set", settings.overrides},
                    {"threads", settings.threads}}}};
    if (s.state == DiveState::kFailed) job.record["retry_of"] = s.reason;
    if (const std::optional<std::string> problem = PrecheckDive(*dive, settings)) {
      AppendToLog(job.dive_out / kLogFile,
                  "==== " + NowText() + " reefmesh batch: not started: " + *problem);
      finish(job, "failed", *problem, -1);
      return;
    }
    job.record["stage"] = "run";
    WriteRecord(job);
    // This entry's run finished before (the batch stopped before eval or before recording it):
    // no need to decode the dive again.
    if (!s.stale && s.record.is_object() && RunComplete(job.dive_out)) {
      spdlog::info("{}: run already complete ({})", dive->name, s.reason);
      after_run(slot, -1);
      return;
    }
    WriteChapterListFiles(*dive, job.dive_out);
    const std::string how = s.state == DiveState::kFailed
                                ? "retrying a failed dive (--retry-failed)"
                            : s.state == DiveState::kPartial ? "resuming (" + s.reason + ")"
                            : s.stale                        ? "starting afresh"
                                                             : "starting";
    if (!spawn(slot, run)) return;
    ++result.started;
    spdlog::info("{}: {}: {}", dive->name, how, CommandText(run));
  };

  auto on_exit = [&](int slot, int status) {
    DiveJob& job = slots[slot];
    --running;
    const bool ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    const fs::path log = job.dive_out / kLogFile;
    if (!ok) {
      const std::string line = LastErrorLine(log, job.log_offset);
      const std::string what = job.in_eval ? "eval: " : "";
      if (g_stop_signal && !job.in_eval) {
        finish(job, "interrupted", line.empty() ? ExitText(status) : line, status);
      } else if (g_stop_signal) {
        finish(job, "interrupted", "eval " + ExitText(status), status);
      } else {
        finish(job, "failed", what + (line.empty() ? "reefmesh " + ExitText(status) : line),
               status);
      }
      return;
    }
    if (!job.in_eval) {
      if (!RunComplete(job.dive_out)) {
        finish(job, g_stop_signal ? "interrupted" : "failed",
               "reefmesh run exited 0 but run.json is not complete", status);
        return;
      }
      after_run(slot, status);
      return;
    }
    finish(job, "done", "", status);
  };

  // On an exception (a write of the batch's own files failing), the running dives are stopped
  // and waited for before it propagates: no orphan keeps writing after the batch has gone.
  struct StopChildrenOnThrow {
    std::vector<DiveJob>& slots;
    ~StopChildrenOnThrow() {
      if (std::uncaught_exceptions() == 0) return;
      for (DiveJob& job : slots) {
        if (job.dive && job.pid > 0) ::kill(job.pid, SIGTERM);
      }
      for (DiveJob& job : slots) {
        if (job.dive && job.pid > 0) ::waitpid(job.pid, nullptr, 0);
      }
    }
  } stop_children_on_throw{slots};

  while (true) {
    for (int slot = 0; slot < args.jobs && !g_stop_signal; ++slot) {
      while (slots[slot].dive == nullptr && !queue.empty() && !g_stop_signal) start_next(slot);
    }
    if (running == 0) break;
    // Blocks until a child ends or a signal arrives. WNOWAIT leaves the child unreaped, so its
    // pid cannot be reused while it is still in the table the signal handler reads.
    siginfo_t info{};
    if (::waitid(P_ALL, 0, &info, WEXITED | WNOWAIT) != 0) {
      if (errno != EINTR) throw ProcessingError(std::string("waitid: ") + std::strerror(errno));
      if (g_stop_signal && !stop_logged) {
        stop_logged = true;
        spdlog::warn(
            "batch: signal {} forwarded to {} running subprocesses; no new dive starts (a rerun "
            "resumes)",
            static_cast<int>(g_stop_signal), running);
      }
      continue;
    }
    BlockStopSignals block;
    const pid_t pid = info.si_pid;
    for (int slot = 0; slot < args.jobs; ++slot) {
      if (slots[slot].dive && slots[slot].pid == pid) g_children[slot].store(0);
    }
    int status = 0;
    if (::waitpid(pid, &status, 0) != pid) {
      throw ProcessingError(std::string("waitpid: ") + std::strerror(errno));
    }
    for (int slot = 0; slot < args.jobs; ++slot) {
      if (slots[slot].dive && slots[slot].pid == pid) on_exit(slot, status);
    }
  }
  result.interrupted = g_stop_signal != 0;

  for (const DiveEntry* d : selected) {
    switch (ReadDiveStatus(out_dir, *d, manifest.base_dir).state) {
      case DiveState::kDone:
        ++result.done;
        break;
      case DiveState::kFailed:
        ++result.failed;
        break;
      case DiveState::kPartial:
        ++result.partial;
        break;
      case DiveState::kPending:
        ++result.pending;
        break;
    }
  }
  if (args.write_summary) {
    WriteBatchSummary(manifest, out_dir,
                      "reefmesh batch: " + args.manifest_path.filename().string());
  }
  return result;
}

}  // namespace reefmesh
