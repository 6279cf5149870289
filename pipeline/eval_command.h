#pragma once
// `reefmesh eval`: scores a reconstruction (and its trajectory) of a synthetic dive against the
// dive's ground truth (docs/eval.md, docs/dive_format.md).

#include <nlohmann/json.hpp>
#include <string>

#include "eval/eval.h"
#include "util/status.h"

namespace reefmesh {

struct EvalCommandArgs {
  std::string gt_dir;           // synthetic dive directory: scene.yaml, gt_poses.csv, calib.yaml
  std::string mesh_path;        // reconstruction PLY (vertices scored)
  std::string trajectory_path;  // optional trajectory ("" for none)
  std::string out_path;         // eval.json, written atomically
  std::string coverage_path;    // optional PNG of the completeness cells ("" for none)
};

// Configuration of the command: its options under the key `eval` (--set eval.icp.model=...).
struct EvalConfig {
  // Scoring options.
  EvalOptions eval;

  Status Check() const { return eval.Check().WithPrefix("eval."); }
  template <typename V>
  void Visit(V& v) {
    v("eval", eval);
  }
};

// The report as written to eval.json (NaN figures as null).
nlohmann::json EvalReportToJson(const EvalReport& report, const EvalCommandArgs& args,
                                const EvalConfig& config);

// A one-screen, human-readable summary.
std::string EvalSummary(const EvalReport& report, const EvalCommandArgs& args,
                        const EvalConfig& config);

// Reads the inputs, scores, prints the summary to stdout and writes args.out_path. Throws
// InputError for missing or invalid inputs, ProcessingError when writing fails.
EvalReport RunEvalCommand(const EvalCommandArgs& args, const EvalConfig& config);

}  // namespace reefmesh
