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

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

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

}  // namespace
}  // namespace reefmesh
