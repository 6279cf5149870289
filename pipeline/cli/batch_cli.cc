// `reefmesh batch scan|run|summary` flags.
#include <iostream>
#include <map>

#include "batch_command.h"
#include "batch_slurm.h"
#include "cli/command.h"
#include "config.h"
#include "util/status.h"

namespace reefmesh {
namespace {

struct BatchFlags {
  std::string scan_dir, scan_out;
  BatchRunArgs run;
  ConfigFlags config;
  std::string summary_manifest, summary_out;
  std::string run_manifest, run_out;
  bool no_summary = false;
  BatchSlurmArgs slurm;
  ConfigFlags slurm_config;
  std::string slurm_manifest, slurm_out;
};

// The scan's one-screen summary: dives with their warnings, unmatched files grouped by reason.
void PrintScanSummary(const Manifest& m, const std::string& manifest_path) {
  std::cout << "scan: " << m.dives.size() << " dives, " << m.unmatched.size()
            << " unmatched; wrote " << manifest_path << "\n";
  for (const DiveEntry& d : m.dives) {
    std::cout << "  dive " << d.name << ": " << d.left.size() << " left + " << d.right.size()
              << " right chapters" << (d.calib.empty() ? ", NO calibration" : "")
              << (d.gt.empty() ? "" : ", ground truth") << "\n";
    for (const std::string& w : d.warnings) std::cout << "    warning: " << w << "\n";
  }
  std::map<std::string, std::vector<std::string>> by_reason;
  for (const UnmatchedEntry& u : m.unmatched) {
    by_reason[u.reason].push_back(RelativePathText(u.path, m.base_dir));
  }
  for (const auto& [reason, paths] : by_reason) {
    std::cout << "  unmatched: " << paths.size() << " x " << reason << ": " << paths.front()
              << (paths.size() > 1 ? ", ..." : "") << "\n";
  }
}

}  // namespace

Command RegisterBatchCommand(CLI::App& app) {
  auto f = std::make_shared<BatchFlags>();
  CLI::App* batch = app.add_subcommand(
      "batch",
      "Many dives unattended: scan copied camera cards into a manifest (dives.yaml), run every "
      "dive "
      "(each as its own reefmesh run subprocess; reruns skip done dives and resume partial ones), "
      "write summary.csv and summary.html; or run them as a Slurm job array (batch slurm). See "
      "docs/batch.md.");
  batch->require_subcommand(1);

  CLI::App* scan = batch->add_subcommand(
      "scan",
      "Find the dives under DIR (camera folders left/ right/, left.* + right.*, <dive>_L.* + "
      "<dive>_R.*; "
      "GoPro chapters joined; nearest calib.yaml) and write the manifest; every file not used is "
      "listed under unmatched: with the reason.");
  scan->add_option("dir", f->scan_dir, "Folder holding the copied cards")
      ->required()
      ->check(CLI::ExistingDirectory);
  scan->add_option("--out", f->scan_out, "Manifest to write (dives.yaml)")->required();

  CLI::App* run = batch->add_subcommand(
      "run",
      "Reconstruct every dive of the manifest into OUT/<name> (reefmesh run as a subprocess, its "
      "output in OUT/<name>/batch.log), score dives with ground truth (reefmesh eval), write "
      "OUT/summary.csv and OUT/summary.html. Done dives are skipped, partial ones resumed, failed "
      "ones kept failed unless --retry-failed or their entry changed. Exit code 1 unless every "
      "dive is done. Ctrl-C/SIGTERM are forwarded to the running dives; a rerun resumes.");
  run->add_option("manifest", f->run_manifest, "Manifest (from reefmesh batch scan)")
      ->required()
      ->check(CLI::ExistingFile);
  run->add_option("--out", f->run_out, "Output folder: one folder per dive plus the summary")
      ->required();
  run->add_option("--jobs", f->run.jobs, "Dives at once (default 1)")
      ->check(CLI::Range(1, kMaxBatchJobs));
  run->add_option("--threads", f->run.threads, "Threads per dive (default max(1, cores / jobs))")
      ->check(CLI::NonNegativeNumber);
  f->config.Add(run);
  run->add_option("--dive", f->run.only_dives,
                  "Run only these dives (names in the manifest; repeatable)");
  run->add_flag("--retry-failed", f->run.retry_failed,
                "Run failed dives again even if their entry is unchanged");
  run->add_flag("--no-summary", f->no_summary,
                "Do not write summary.csv/summary.html (batch summary writes them)");

  CLI::App* summary = batch->add_subcommand(
      "summary",
      "Write OUT/summary.csv and OUT/summary.html from the dives' outputs (reads only; nothing is "
      "run).");
  summary->add_option("manifest", f->summary_manifest, "Manifest")
      ->required()
      ->check(CLI::ExistingFile);
  summary->add_option("--out", f->summary_out, "Output folder of batch run")
      ->required()
      ->check(CLI::ExistingDirectory);

  CLI::App* slurm = batch->add_subcommand(
      "slurm",
      "Write a Slurm job array for the dives of the manifest that are not done (one task per "
      "dive: reefmesh batch run --dive NAME; resources from the slurm.* keys of --config/--set) "
      "and a job that writes the summary after it (afterany), under OUT/slurm/; with --submit "
      "submit both with sbatch. Submitting again runs only what is not done. See docs/batch.md.");
  slurm->add_option("manifest", f->slurm_manifest, "Manifest (from reefmesh batch scan)")
      ->required()
      ->check(CLI::ExistingFile);
  slurm
      ->add_option("--out", f->slurm_out, "Output folder: one folder per dive, the summary, slurm/")
      ->required();
  slurm->add_flag("--submit", f->slurm.submit,
                  "Submit the array and the summary job with sbatch (else print the commands)");
  f->slurm_config.Add(slurm);
  slurm->add_option("--dive", f->slurm.only_dives,
                    "Only these dives (names in the manifest; repeatable)");
  slurm->add_flag("--retry-failed", f->slurm.retry_failed,
                  "Make failed dives tasks too (their runs get --retry-failed)");

  return {
      batch, [f, scan, run, summary, slurm] {
        if (scan->parsed()) {
          const Manifest m = ScanCardToManifest(f->scan_dir, f->scan_out);
          PrintScanSummary(m, f->scan_out);
        } else if (run->parsed()) {
          f->run.manifest_path = f->run_manifest;
          f->run.out_dir = f->run_out;
          f->run.config_path = f->config.config_path;
          f->run.overrides = f->config.overrides;
          f->run.write_summary = !f->no_summary;
          // A bad --config or --set would fail every dive: refuse it before starting any.
          LoadConfig(f->run.config_path, f->run.overrides);
          const BatchResult r = RunBatch(f->run);
          std::cout << BatchResultLine(r) << "\n";
          if (r.done != r.done + r.failed + r.partial + r.pending) {
            throw ProcessingError(std::to_string(r.failed) + " failed, " +
                                  std::to_string(r.partial + r.pending) + " not finished: see " +
                                  f->run_out + "/summary.csv and each dive's batch.log");
          }
        } else if (slurm->parsed()) {
          f->slurm.manifest_path = f->slurm_manifest;
          f->slurm.out_dir = f->slurm_out;
          f->slurm.config_path = f->slurm_config.config_path;
          f->slurm.overrides = f->slurm_config.overrides;
          const BatchSlurmResult r = RunBatchSlurm(f->slurm);
          std::cout << BatchSlurmReport(r, f->slurm.submit && !r.tasks.empty());
        } else if (summary->parsed()) {
          const Manifest m = ReadManifest(f->summary_manifest);
          const std::vector<DiveSummaryRow> rows = WriteBatchSummary(
              m, f->summary_out,
              "reefmesh batch: " + std::filesystem::path(f->summary_manifest).filename().string());
          std::map<DiveState, int> counts;
          for (const DiveSummaryRow& r : rows) ++counts[r.state];
          std::cout << "summary: " << counts[DiveState::kDone] << " done, "
                    << counts[DiveState::kFailed] << " failed, " << counts[DiveState::kPartial]
                    << " partial, " << counts[DiveState::kPending] << " pending of " << rows.size()
                    << " dives; wrote " << f->summary_out << "/summary.csv and summary.html\n";
        }
      }};
}

}  // namespace reefmesh
