// The whole product on the turbid dive of docs/map.md (`reefmesh synth --preset turbid`, 10 s at
// 960x540, seeds 77 and 78: marine snow, haze, 24 blurred instants), poses estimated, scored by
// `reefmesh eval`. Guards issue 7's goals on a turbid dive where they are met: median <= 10 mm,
// p90 <= 30 mm, drift <= 1 %.
//
// Measured (session 18, commit 309ef14): 47 poses in segment 0, median 7.07 mm, p90 28.68 mm,
// completeness 0.890, ATE 9.9 mm, drift 0.12 %. Seed 78 (session 20, after the first pair waits
// for the motion cue): 32 poses, 8.78 mm, 27.24 mm, 0.865, drift 0.65 %. Completeness is checked
// against 0.85, not the goal's 0.90, which these dives do not reach yet (docs/map.md, "Session 18":
// the image edges, where turbid water leaves SGBM too little signal).
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "run_cli_helpers.h"
#include "temp_root.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using testing::RunReefmesh;

// Renders the turbid dive of this seed, runs it and scores its main outputs.
void ExpectGoalsMet(int seed, int min_poses) {
  const std::string name = "turbid_eval_cli_" + std::to_string(seed);
  const fs::path dir = testing::ProcessTempRoot("reefmesh_" + name) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path dive = dir / "dive", out = dir / "out";
  const testing::CommandResult synth = RunReefmesh(
      "synth --preset turbid --set duration_s=10 --set camera.width=960"
      " --set camera.height=540 --set seed=" +
      std::to_string(seed) + " --out " + dive.string());
  ASSERT_EQ(synth.code, 0) << synth.output;
  const testing::CommandResult run = RunReefmesh(
      "run --left " + (dive / "left.mp4").string() + " --right " + (dive / "right.mp4").string() +
      " --calib " + (dive / "calib.yaml").string() + " --out " + out.string() + " --threads 2");
  ASSERT_EQ(run.code, 0) << run.output;
  const nlohmann::json e = testing::EvalRunOutputs(dive, out);
  std::cout << "turbid dive " << seed << ": median " << e["accuracy"]["median_mm"] << " mm, p90 "
            << e["accuracy"]["p90_mm"] << " mm, completeness " << e["completeness"]["fraction"]
            << ", drift " << e["trajectory"]["drift_pct"] << " %, poses "
            << e["trajectory"]["pose_count"] << "\n";
  EXPECT_GE(e["trajectory"]["pose_count"].get<int>(), min_poses);
  EXPECT_LE(e["accuracy"]["median_mm"].get<double>(), 10.0);
  EXPECT_LE(e["accuracy"]["p90_mm"].get<double>(), 30.0);
  EXPECT_LE(e["trajectory"]["drift_pct"].get<double>(), 1.0);
  EXPECT_GE(e["completeness"]["fraction"].get<double>(), 0.85);
  fs::remove_all(dir);
}

TEST(TurbidEvalCliTest, EstimatedPosesMeetTheAccuracyAndDriftGoals) {
  // Most of the dive's 47 pairs are in the main outputs (segment 0).
  ExpectGoalsMet(77, 40);
}

// Seed 78 starts inside a shake (left frames 3-14): its first pair waits for the motion cue to
// settle, and the whole dive (33 pairs) is one segment. Before session 20 the first pair lay on
// the shake and segment 0 was that one pair.
TEST(TurbidEvalCliTest, DiveThatStartsInAShakeIsOneSegment) { ExpectGoalsMet(78, 30); }

}  // namespace
}  // namespace reefmesh
