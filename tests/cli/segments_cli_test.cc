// One long dive split across nodes (issue 9): `reefmesh run --segment` and `reefmesh merge` as
// subprocesses on a synthetic dive with exact ground truth.
//
// The dive: `synth --preset tiny` (320x240), 6 s at 15 fps; runs use select.target_overlap 0.85
// so that each segment has several pairs (about one per 0.6 s) and their 2 s overlap three. The
// unsplit run, two segment runs (0:3 and 3: with 2 s overlap, started as two processes at once:
// they share nothing), merge, and eval of the unsplit and the merged outputs.
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <map>

#include "io/dive_gt.h"
#include "run_cli_helpers.h"

namespace reefmesh {
namespace {

namespace fs = std::filesystem;
using testing::ReadJson;
using testing::RunReefmesh;

constexpr int kFps = 15;
constexpr double kSplitS = 3.0, kOverlapS = 2.0;

class SegmentsCliTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ =
        new fs::path(fs::path(::testing::TempDir()) / ("segments_cli_" + std::to_string(getpid())));
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    std::ofstream(*dir_ / "test.yaml") << "select:\n  target_overlap: 0.85\n";
    const testing::CommandResult synth =
        RunReefmesh("synth --preset tiny --duration 6 --set fps=" + std::to_string(kFps) +
                    " --out " + Dive().string());
    ASSERT_EQ(synth.code, 0) << synth.output;
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path Dive() { return *dir_ / "dive"; }
  static fs::path Out(const std::string& name) { return *dir_ / name; }
  static std::vector<std::string> RunArgs(const fs::path& out) {
    return {"run",
            "--left",
            (Dive() / "left.mp4").string(),
            "--right",
            (Dive() / "right.mp4").string(),
            "--calib",
            (Dive() / "calib.yaml").string(),
            "--out",
            out.string(),
            "--config",
            (*dir_ / "test.yaml").string(),
            "--threads",
            "1"};
  }
  static std::string Join(const std::vector<std::string>& args) {
    std::string s;
    for (const std::string& a : args) s += " " + a;
    return s;
  }
  static nlohmann::json Eval(const fs::path& out) { return testing::EvalRunOutputs(Dive(), out); }

  void ExpectFailedJoinKeepsOwnFrames();
  void ExpectSegmentRunResumes();

  static fs::path* dir_;
};
fs::path* SegmentsCliTest::dir_ = nullptr;

Eigen::Isometry3d ToIsometry(const cv::Matx44d& m) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = m(r, c);
    t.translation()[r] = m(r, 3);
  }
  return t;
}

TEST_F(SegmentsCliTest, TwoSegmentRunsMergedScoreLikeTheUnsplitRun) {
  std::vector<std::string> unsplit = RunArgs(Out("unsplit"));
  const testing::CommandResult u = RunReefmesh(Join(unsplit));
  ASSERT_EQ(u.code, 0) << u.output;

  // The two segments as separate processes at the same time; the second one to the end.
  std::vector<std::string> first = RunArgs(Out("seg0")), second = RunArgs(Out("seg1"));
  for (const std::string& a : {std::string("--segment"), "0:" + std::to_string(kSplitS),
                               std::string("--segment-overlap"), std::to_string(kOverlapS)}) {
    first.push_back(a);
  }
  for (const std::string& a : {std::string("--segment"), std::to_string(kSplitS) + ":",
                               std::string("--segment-overlap"), std::to_string(kOverlapS)}) {
    second.push_back(a);
  }
  const pid_t p0 = testing::StartReefmesh(first, (*dir_ / "seg0.log").string());
  const pid_t p1 = testing::StartReefmesh(second, (*dir_ / "seg1.log").string());
  const testing::ExitStatus e0 = testing::WaitForExit(p0), e1 = testing::WaitForExit(p1);
  ASSERT_TRUE(e0.exited && e0.code == 0) << testing::Slurp(*dir_ / "seg0.log");
  ASSERT_TRUE(e1.exited && e1.code == 0) << testing::Slurp(*dir_ / "seg1.log");

  // run.json records the segment; the later one was reached by a keyframe seek.
  const nlohmann::json s0 = ReadJson(Out("seg0") / "run.json")["segment"];
  const nlohmann::json s1 = ReadJson(Out("seg1") / "run.json")["segment"];
  EXPECT_DOUBLE_EQ(s0["start_s"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(s0["end_s"].get<double>(), kSplitS);
  EXPECT_DOUBLE_EQ(s0["overlap_s"].get<double>(), kOverlapS);
  EXPECT_DOUBLE_EQ(s0["covered_until_s"].get<double>(), kSplitS + kOverlapS);
  EXPECT_DOUBLE_EQ(s1["start_s"].get<double>(), kSplitS);
  EXPECT_TRUE(s1["end_s"].is_null());
  EXPECT_EQ(s1["left_seek"], "keyframe");
  EXPECT_TRUE(ReadJson(Out("unsplit") / "run.json")["segment"].is_null());

  // Frame indices and times are those of the whole dive: a frame's time is index / fps (the
  // dive is constant-rate), the same frame has the same time in every run, and each segment's
  // pairs lie in its span.
  const std::vector<TrajectoryPose> tu =
      ReadTrajectory((Out("unsplit") / "trajectory.txt").string());
  const std::vector<TrajectoryPose> t0 = ReadTrajectory((Out("seg0") / "trajectory.txt").string());
  const std::vector<TrajectoryPose> t1 = ReadTrajectory((Out("seg1") / "trajectory.txt").string());
  ASSERT_GE(t0.size(), 5u);
  ASSERT_GE(t1.size(), 4u);
  std::map<int, double> time_of_frame;
  for (const auto* t : {&tu, &t0, &t1}) {
    for (const TrajectoryPose& p : *t) {
      EXPECT_NEAR(*p.timestamp_s, *p.left_frame / double(kFps), 1e-6) << "frame " << *p.left_frame;
      const auto [it, inserted] = time_of_frame.emplace(*p.left_frame, *p.timestamp_s);
      EXPECT_DOUBLE_EQ(it->second, *p.timestamp_s);
    }
  }
  for (const TrajectoryPose& p : t0) EXPECT_LT(*p.timestamp_s, kSplitS + kOverlapS);
  for (const TrajectoryPose& p : t1) EXPECT_GE(*p.timestamp_s, kSplitS - 1e-6);
  EXPECT_NEAR(*t1.front().timestamp_s, kSplitS, 1.0);  // the later segment starts near its START

  // Merge (given in reverse order: merge orders by time).
  const testing::CommandResult m =
      RunReefmesh("merge " + Out("seg1").string() + " " + Out("seg0").string() + " --out " +
                  Out("merged").string());
  ASSERT_EQ(m.code, 0) << m.output;
  const nlohmann::json merge = ReadJson(Out("merged") / "merge.json");
  EXPECT_EQ(merge["status"], "complete");
  ASSERT_EQ(merge["joins"].size(), 1u);
  const nlohmann::json& join = merge["joins"][0];
  EXPECT_TRUE(join["joined"].get<bool>());
  EXPECT_GE(join["pairs_earlier"].get<int>(), 2);
  EXPECT_GE(join["pairs_later"].get<int>(), 2);
  EXPECT_GE(join["inliers"].get<int>(), 100);
  EXPECT_LE(join["inliers"].get<int>(), join["descriptor_matches"].get<int>());
  EXPECT_GT(join["rms_m"].get<double>(), 0.0);

  // The join's transform against the truth: it maps segment 1's frame (its first pair's left
  // camera) into segment 0's, i.e. true_0^-1 * true_1 of those two frames (the identity would be
  // a metre off).
  std::map<int, Eigen::Isometry3d> truth;
  for (const GtPose& g : ReadGtPoses((Dive() / "gt_poses.csv").string())) {
    truth[g.left_frame] = ToIsometry(g.world_from_left);
  }
  const Eigen::Isometry3d want =
      truth.at(*t0.front().left_frame).inverse() * truth.at(*t1.front().left_frame);
  Eigen::Isometry3d got = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) got.linear()(r, c) = join["earlier_from_later"][r][c].get<double>();
    got.translation()[r] = join["earlier_from_later"][r][3].get<double>();
  }
  EXPECT_GT(want.translation().norm(), 0.5);
  EXPECT_LT((got.translation() - want.translation()).norm(), 0.03)
      << "got " << got.translation().transpose() << " want " << want.translation().transpose();
  EXPECT_LT(Eigen::AngleAxisd(got.linear().transpose() * want.linear()).angle() * 180 / M_PI, 1.0);

  // The merged trajectory: each frame once, sorted, from segment 0's first pair (its identity)
  // into segment 1's last.
  const std::vector<TrajectoryPose> tm =
      ReadTrajectory((Out("merged") / "trajectory.txt").string());
  ASSERT_FALSE(tm.empty());
  for (size_t i = 1; i < tm.size(); ++i) EXPECT_LT(*tm[i - 1].left_frame, *tm[i].left_frame);
  EXPECT_EQ(*tm.front().left_frame, *t0.front().left_frame);
  EXPECT_EQ(*tm.back().left_frame, *t1.back().left_frame);
  EXPECT_TRUE(ToIsometry(tm.front().recon_from_left).isApprox(Eigen::Isometry3d::Identity(), 1e-9));
  for (const char* f : {"mesh.ply", "points.ply", "metrics.csv", "preview.png"}) {
    EXPECT_TRUE(fs::exists(Out("merged") / f)) << f;
  }

  // Accuracy and completeness of the merged map within 10 % of the unsplit run's.
  const nlohmann::json eu = Eval(Out("unsplit"));
  const nlohmann::json em = Eval(Out("merged"));
  const double median_u = eu["accuracy"]["median_mm"], median_m = em["accuracy"]["median_mm"];
  const double p90_u = eu["accuracy"]["p90_mm"], p90_m = em["accuracy"]["p90_mm"];
  const double completeness_u = eu["completeness"]["fraction"],
               completeness_m = em["completeness"]["fraction"];
  std::cout << "unsplit: median " << median_u << " mm, p90 " << p90_u << " mm, completeness "
            << completeness_u << "; merged: median " << median_m << " mm, p90 " << p90_m
            << " mm, completeness " << completeness_m << "; join: " << join["inliers"]
            << " inliers, rms " << join["rms_m"].get<double>() * 1e3 << " mm\n";
  EXPECT_LE(median_m, 1.1 * median_u);
  EXPECT_LE(p90_m, 1.1 * p90_u);
  EXPECT_GE(completeness_m, 0.9 * completeness_u);
  EXPECT_GT(em["accuracy"]["vertex_count"].get<int>(),
            0.9 * eu["accuracy"]["vertex_count"].get<int>());

  ExpectFailedJoinKeepsOwnFrames();
  ExpectSegmentRunResumes();
}

// A join that fails (here: more inliers required than there are matches) leaves the later
// segment in its own frame under segments/1, and says so.
void SegmentsCliTest::ExpectFailedJoinKeepsOwnFrames() {
  const testing::CommandResult m =
      RunReefmesh("merge " + Out("seg0").string() + " " + Out("seg1").string() + " --out " +
                  Out("unjoined").string() + " --set merge.alignment.min_inliers=1000000");
  ASSERT_EQ(m.code, 0) << m.output;
  EXPECT_NE(m.output.find("could not be registered"), std::string::npos) << m.output;
  const nlohmann::json merge = ReadJson(Out("unjoined") / "merge.json");
  EXPECT_EQ(merge["status"], "partial");
  EXPECT_FALSE(merge["joins"][0]["joined"].get<bool>());
  ASSERT_EQ(merge["groups"].size(), 2u);
  EXPECT_EQ(merge["groups"][1]["folder"], "segments/1");
  // The top level is segment 0 alone, all of it; segment 1 is under segments/1 in its own frame.
  const auto t0 = ReadTrajectory((Out("seg0") / "trajectory.txt").string());
  const auto t1 = ReadTrajectory((Out("seg1") / "trajectory.txt").string());
  const auto top = ReadTrajectory((Out("unjoined") / "trajectory.txt").string());
  const auto own = ReadTrajectory((Out("unjoined") / "segments" / "1" / "trajectory.txt").string());
  ASSERT_EQ(top.size(), t0.size());
  ASSERT_EQ(own.size(), t1.size());
  for (size_t i = 0; i < own.size(); ++i) {
    EXPECT_EQ(*own[i].left_frame, *t1[i].left_frame);
    EXPECT_LT(cv::norm(own[i].recon_from_left - t1[i].recon_from_left), 1e-9);
  }
  EXPECT_TRUE(fs::exists(Out("unjoined") / "segments" / "1" / "mesh.ply"));
}

// A segment run stopped two pairs before its end resumes to the same outputs.
void SegmentsCliTest::ExpectSegmentRunResumes() {
  fs::copy(Out("seg1"), Out("seg1_resumed"), fs::copy_options::recursive);
  const int pairs = ReadJson(Out("seg1") / "run.json")["counts"]["pairs"];
  for (int i = pairs - 2; i < pairs; ++i)
    fs::remove(Out("seg1_resumed") / "pairs" / std::to_string(i) / "row.json");
  std::vector<std::string> args = RunArgs(Out("seg1_resumed"));
  for (const char* a : {"--segment", "3:", "--segment-overlap", "2"}) args.push_back(a);
  const testing::CommandResult r = RunReefmesh(Join(args));
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(ReadJson(Out("seg1_resumed") / "run.json")["counts"]["resumed_pairs"].get<int>(),
            pairs - 2);
  testing::ExpectSameRunOutputs(Out("seg1"), Out("seg1_resumed"));
}

// Malformed --segment values and a merge of a folder that is no run: exit code 2, named.
TEST(SegmentsCliErrorsTest, BadSegmentsAreUserErrors) {
  const fs::path dir = fs::path(::testing::TempDir()) / "segments_cli_errors";
  fs::create_directories(dir);
  for (const char* spec : {"5", "3:2", "-1:4", "a:b", "2:2", "1:x"}) {
    // The value is parsed before any file is opened: the videos need not exist.
    const testing::CommandResult r =
        RunReefmesh("run --left l.mp4 --right r.mp4 --calib c.yaml --out " +
                    (dir / "out").string() + " --segment=" + spec);
    EXPECT_EQ(r.code, 2) << spec << ": " << r.output;
    EXPECT_NE(r.output.find("--segment " + std::string(spec)), std::string::npos) << r.output;
  }
  const testing::CommandResult m =
      RunReefmesh("merge " + dir.string() + " --out " + (dir / "merged").string());
  EXPECT_EQ(m.code, 2) << m.output;  // a folder that is not a run
  EXPECT_NE(m.output.find("run.json"), std::string::npos) << m.output;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace reefmesh
