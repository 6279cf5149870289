#pragma once
// `reefmesh batch scan|run|summary`: many dives unattended (docs/batch.md).
//
// batch run starts every dive of a manifest (src/batch/manifest.h) as a subprocess
// `reefmesh run ... --out OUT/<name>` (a crash in one dive cannot take the batch down), at most
// `jobs` at once, then `reefmesh eval` for dives with ground truth, and writes OUT/summary.csv
// and OUT/summary.html. The state of each dive lives in its output folder only (no central
// database), so a rerun skips done dives, resumes partial ones and, unless asked, leaves failed
// ones alone:
//   OUT/<name>/batch_dive.json  the dive's record: fingerprint of its manifest entry, state
//                               (running | done | failed | interrupted), reason, commands, times
//   OUT/<name>/batch.log        stdout and stderr of its run and eval, every attempt appended
//   OUT/<name>/run.json, ...    what reefmesh run writes; OUT/<name>/eval.json from eval
// The functions below are what `reefmesh batch slurm` builds on.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "batch/manifest.h"

namespace reefmesh {

// Settings of a batch that apply to every dive's run.
struct BatchDiveSettings {
  std::string executable;              // reefmesh binary the dives run with
  int threads = 1;                     // --threads of each dive's run
  std::string config_path;             // --config of each run ("" for none)
  std::vector<std::string> overrides;  // --set of each run, before the dive's own `set`
};

struct BatchRunArgs {
  std::filesystem::path manifest_path;  // dives.yaml
  std::filesystem::path out_dir;        // one folder per dive, summary.csv, summary.html
  int jobs = 1;                         // dives at once
  int threads = 0;                      // per dive; 0: max(1, cores / jobs)
  std::string config_path;              // run config for every dive
  std::vector<std::string> overrides;   // --set for every dive
  std::vector<std::string> only_dives;  // run these names only (all when empty)
  bool retry_failed = false;            // rerun failed dives whose entry is unchanged
  bool write_summary = true;            // summary.csv and summary.html at the end
  std::string executable;               // "" for this executable (/proc/self/exe)
};

// At most this many dives at once (bounds the table of children signals are forwarded to).
constexpr int kMaxBatchJobs = 256;

enum class DiveState { kPending, kPartial, kDone, kFailed };
const char* DiveStateName(DiveState state);  // pending, partial, done, failed

struct DiveStatus {
  DiveState state = DiveState::kPending;
  std::string reason;     // failed: why; partial/pending: what is left or why it reruns
  bool stale = false;     // outputs exist from a different manifest entry (removed by a run)
  nlohmann::json record;  // batch_dive.json, or null
};

// OUT/<name>.
std::filesystem::path DiveOutDir(const std::filesystem::path& out_dir, const DiveEntry& dive);

// The state of `dive` from the files in its output folder:
//   done     batch_dive.json has this entry's fingerprint and state done, run.json says complete
//            and, for a dive with ground truth, eval.json exists;
//   failed   batch_dive.json has this entry's fingerprint and state failed (its reason);
//   partial  outputs of this entry but not done (interrupted, killed, eval missing): a run
//            resumes it;
//   pending  nothing yet, or outputs of a different entry (stale: a run starts it afresh).
DiveStatus ReadDiveStatus(const std::filesystem::path& out_dir, const DiveEntry& dive,
                          const std::filesystem::path& manifest_base_dir);

// Why the dive cannot start (missing or unreadable video, no calibration, missing ground
// truth, a configuration its run would reject), or nullopt when it can.
std::optional<std::string> PrecheckDive(const DiveEntry& dive, const BatchDiveSettings& settings);

// The command (argv, executable first) that reconstructs one dive into `dive_out`:
//   reefmesh run --left A[,B...] --right C --calib K --out DIVE_OUT [--offset N]
//                [--config F] [--set k=v ...] --threads T
// Chapter lists with a ',' in a path are passed as DIVE_OUT/{left,right}_chapters.txt, which
// WriteChapterListFiles writes.
std::vector<std::string> DiveRunCommand(const DiveEntry& dive,
                                        const std::filesystem::path& dive_out,
                                        const BatchDiveSettings& settings);
void WriteChapterListFiles(const DiveEntry& dive, const std::filesystem::path& dive_out);

// `reefmesh eval --gt GT --mesh DIVE_OUT/mesh.ply --trajectory DIVE_OUT/trajectory.txt
//  --out DIVE_OUT/eval.json` (empty when the dive has no ground truth).
std::vector<std::string> DiveEvalCommand(const DiveEntry& dive,
                                         const std::filesystem::path& dive_out,
                                         const BatchDiveSettings& settings);

// `s` as one word for a POSIX shell: as it is when it holds only safe characters, else in single
// quotes (a ' becomes '\'').
std::string ShellQuote(const std::string& s);

// The reason a failed dive's log gives: the last "error" line appended since byte `from`, else
// "" (the caller then names the exit code or signal).
std::string LastErrorLine(const std::filesystem::path& log_path, uintmax_t from = 0);

// One row of summary.csv.
struct DiveSummaryRow {
  std::string name;
  DiveState state = DiveState::kPending;
  std::string reason;
  std::filesystem::path dive_out;
  std::optional<double> video_duration_s, pairs, resumed_pairs, segments;
  std::optional<double> planar_area_m2, surface_area_m2, rugosity, height_range_m;  // segment 0
  std::optional<double> median_mm, p90_mm, completeness, ate_rmse_mm;               // eval.json
  std::optional<double> wall_s, real_time_factor;                                   // run.json
};

// Reads every dive's outputs (nothing is written).
std::vector<DiveSummaryRow> CollectBatchSummary(const Manifest& manifest,
                                                const std::filesystem::path& out_dir);

// summary.csv text (header + one line per row, RFC 4180 quoting).
std::string BatchSummaryCsv(const std::vector<DiveSummaryRow>& rows);
// summary.html text: one self-contained page (inline CSS, preview thumbnails as data URIs).
std::string BatchSummaryHtml(const std::vector<DiveSummaryRow>& rows, const std::string& title);

// Collects and writes OUT/summary.csv and OUT/summary.html atomically; returns the rows.
std::vector<DiveSummaryRow> WriteBatchSummary(const Manifest& manifest,
                                              const std::filesystem::path& out_dir,
                                              const std::string& title);

struct BatchResult {
  int done = 0, failed = 0, pending = 0, partial = 0;  // over the selected dives, at the end
  int started = 0;                                     // subprocesses started for dives
  bool interrupted = false;                            // SIGINT/SIGTERM arrived
};

// `reefmesh batch run`: runs the manifest's dives, writes the summary. InputError for a bad
// manifest, unknown --dive names or bad settings; a failing dive is a result, not an exception.
BatchResult RunBatch(const BatchRunArgs& args);

// One line: "batch: 2 done, 1 failed, 0 partial, 0 pending of 3 dives".
std::string BatchResultLine(const BatchResult& result);

// `reefmesh batch scan DIR --out dives.yaml`: scans, writes the manifest, returns it.
Manifest ScanCardToManifest(const std::filesystem::path& root,
                            const std::filesystem::path& manifest_path);

}  // namespace reefmesh
