// The whole product on a dive with exact ground truth: `reefmesh synth` (clear preset, 4 s at
// 640x360), `reefmesh run` with estimated poses, `reefmesh eval`. Guards the map's accuracy goals
// end to end (issue 7: median <= 10 mm, p90 <= 30 mm, drift <= 1 %) and shows that the windowed
// bundle adjustment improves the same run.
//
// Measured (2026-12-22, before motion stereo): median 6.9 mm, p90 19.7 mm, completeness 0.857,
// drift 0.37 %, ATE 3.3 mm; with the adjustment off: 7.5 mm, 21.6 mm, 0.856, 1.6 %, 12.9 mm.
// With motion stereo (session 9): median 5.1 mm, p90 14.8 mm, completeness 0.887. Completeness is
// checked against 0.80 here, not the goal's 0.90: on a 4 s dive the strips at both ends of the
// transect that only one pair sees are a large share of the seen area (the 20 s dive of docs/map.md
// reaches 0.926).
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "run_cli_helpers.h"
#include "temp_root.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;
using testing::RunReefmesh;

class RunEvalCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // Per process: ctest runs this suite's cases in parallel, each rendering its own dive.
    dir_ = new fs::path(testing::ProcessTempRoot("reefmesh_run_eval_cli") / "run_eval_cli");
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    const testing::CommandResult synth = RunReefmesh(
        "synth --preset clear --duration 4 --set camera.width=640 --set camera.height=360"
        " --set seafloor.texel_m=0.004 --out " +
        Dive().string());
    ASSERT_EQ(synth.code, 0) << synth.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path Dive() { return *dir_ / "dive"; }

  // Runs the dive into `name` with extra flags and scores it.
  static nlohmann::json RunAndEval(const std::string& name, const std::string& extra = "") {
    const fs::path out = *dir_ / name;
    const testing::CommandResult run = RunReefmesh(
        "run --left " + (Dive() / "left.mp4").string() + " --right " +
        (Dive() / "right.mp4").string() + " --calib " + (Dive() / "calib.yaml").string() +
        " --out " + out.string() + " --threads 2" + extra);
    EXPECT_EQ(run.code, 0) << run.output;
    return testing::EvalRunOutputs(Dive(), out);
  }

  static fs::path* dir_;
};
fs::path* RunEvalCliTest::dir_ = nullptr;

TEST_F(RunEvalCliTest, EstimatedPosesMeetTheAccuracyGoalsAndAdjustmentHelps) {
  const nlohmann::json with = RunAndEval("with_ba");
  const nlohmann::json without =
      RunAndEval("without_ba", " --set map.bundle_adjustment.enabled=false");
  ASSERT_TRUE(with.contains("accuracy") && without.contains("accuracy"));

  EXPECT_EQ(with["trajectory"]["pose_count"].get<int>(),
            without["trajectory"]["pose_count"].get<int>());
  EXPECT_GE(with["trajectory"]["pose_count"].get<int>(), 4) << "every pair of the dive registered";
  EXPECT_LE(with["accuracy"]["median_mm"].get<double>(), 10.0);
  EXPECT_LE(with["accuracy"]["p90_mm"].get<double>(), 30.0);
  EXPECT_LE(with["trajectory"]["drift_pct"].get<double>(), 1.0);
  EXPECT_GE(with["completeness"]["fraction"].get<double>(), 0.80);

  // The adjustment refines the same pairs' poses and landmarks: a lower vertex error and a
  // trajectory closer to the truth than the run that chains the registrations as they come.
  EXPECT_LT(with["accuracy"]["median_mm"].get<double>(),
            without["accuracy"]["median_mm"].get<double>());
  EXPECT_LT(with["trajectory"]["ate_rmse_mm"].get<double>(),
            without["trajectory"]["ate_rmse_mm"].get<double>());
}

// Motion stereo (consecutive pairs' left images matched densely, map.motion_stereo) fills the
// strip beside the track that only the left camera sees, and its longer baseline gives more
// accurate points. Measured (2026-12-22): completeness 0.887 against 0.856 without, median
// 5.1 against 6.9 mm, p90 14.8 against 19.6 mm.
TEST_F(RunEvalCliTest, MotionStereoRaisesCompletenessAndAccuracy) {
  const nlohmann::json with = RunAndEval("with_motion");
  const nlohmann::json without =
      RunAndEval("without_motion", " --set map.motion_stereo.enabled=false");
  ASSERT_TRUE(with.contains("accuracy") && without.contains("accuracy"));
  EXPECT_GE(with["completeness"]["fraction"].get<double>(),
            without["completeness"]["fraction"].get<double>() + 0.015);
  EXPECT_LT(with["accuracy"]["median_mm"].get<double>(),
            0.9 * without["accuracy"]["median_mm"].get<double>());
  EXPECT_LT(with["accuracy"]["p90_mm"].get<double>(), without["accuracy"]["p90_mm"].get<double>());
}

// No registration accepted (min_inliers out of reach): every pair starts a segment of its own,
// and map.join registers each to the one before at the end, so the main outputs hold the whole
// dive again; with the joins off they hold the first pair only. Measured (session 22, same dive):
// registered run 5 poses, 4.93 / 14.15 mm, covered 7.68 m^2; joined 5 poses, 7.87 / 22.72 mm,
// 7.25 m^2, drift 2.6 % (the joins are rigid fits of the pairs' own stereo points, rms about
// 20 mm, with no adjustment across them); apart 1 pose, 3.90 m^2.
TEST_F(RunEvalCliTest, SegmentsLeftByLostTrackingAreJoinedIntoTheMainOutputs) {
  const std::string lost =
      " --set map.registration.min_inliers=1000000 --set map.registration.max_skipped_pairs=0";
  const nlohmann::json registered = RunAndEval("registered");
  const nlohmann::json joined = RunAndEval("joined", lost);
  const nlohmann::json apart = RunAndEval("apart", lost + " --set map.join.enabled=false");
  ASSERT_TRUE(registered.contains("accuracy") && joined.contains("accuracy") &&
              apart.contains("accuracy"));
  const int pairs = registered["trajectory"]["pose_count"].get<int>();
  ASSERT_GE(pairs, 4);
  EXPECT_EQ(joined["trajectory"]["pose_count"].get<int>(), pairs);
  EXPECT_EQ(apart["trajectory"]["pose_count"].get<int>(), 1);

  const nlohmann::json run = testing::ReadJson(*dir_ / "joined" / "run.json");
  ASSERT_EQ(run["map"]["joins"].size(), static_cast<size_t>(pairs - 1));
  for (const auto& j : run["map"]["joins"]) EXPECT_TRUE(j["joined"].get<bool>()) << j.dump();
  EXPECT_EQ(run["map"]["segments"].size(), 1u);
  EXPECT_FALSE(fs::exists(*dir_ / "joined" / "segments"));
  EXPECT_TRUE(fs::exists(*dir_ / "apart" / "segments" / std::to_string(pairs - 1) / "mesh.ply"));
  // pairs.csv names the segment each pair ended up in: all in segment 0.
  const std::string csv = testing::Slurp(*dir_ / "joined" / "pairs.csv");
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  std::vector<std::string> header;
  for (std::stringstream h(line); std::getline(h, line, ',');) header.push_back(line);
  const size_t column = std::find(header.begin(), header.end(), "segment") - header.begin();
  ASSERT_LT(column, header.size());
  int rows = 0;
  while (std::getline(lines, line)) {
    std::vector<std::string> fields;
    for (std::stringstream f(line); std::getline(f, line, ',');) fields.push_back(line);
    ASSERT_GT(fields.size(), column);
    EXPECT_EQ(fields[column], "0");
    ++rows;
  }
  EXPECT_EQ(rows, pairs);

  // The joined map covers about what the registered one does, twice what the first pair alone
  // does, and stays within the accuracy goals' vertex bounds.
  const double covered = joined["completeness"]["covered_area_m2"].get<double>();
  EXPECT_GT(covered, 0.85 * registered["completeness"]["covered_area_m2"].get<double>());
  EXPECT_GT(covered, 1.5 * apart["completeness"]["covered_area_m2"].get<double>());
  EXPECT_LE(joined["accuracy"]["median_mm"].get<double>(), 10.0);
  EXPECT_LE(joined["accuracy"]["p90_mm"].get<double>(), 30.0);
}

}  // namespace
}  // namespace reefmesh
