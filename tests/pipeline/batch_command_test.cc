// pipeline/batch_command without subprocesses: the dive command lines, the state of a dive from
// the files of its output folder, the failure reason from a log, the summary's CSV and HTML.
#include "batch_command.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

// Standard base64 (RFC 4648) back to bytes, for the thumbnail in summary.html.
std::vector<unsigned char> Base64Decode(const std::string& text) {
  const std::string alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::vector<unsigned char> out;
  unsigned bits = 0;
  int count = 0;
  for (char c : text) {
    const size_t v = alphabet.find(c);
    if (v == std::string::npos) break;  // '=' padding or the end of the attribute
    bits = (bits << 6) | static_cast<unsigned>(v);
    count += 6;
    if (count >= 8) {
      count -= 8;
      out.push_back(static_cast<unsigned char>((bits >> count) & 0xFF));
    }
  }
  return out;
}

class BatchCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("reefmesh_batch_command_" + std::to_string(getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "out");
    dive_.name = "d1";
    dive_.left = {dir_ / "card/GX010001.MP4", dir_ / "card/GX020001.MP4"};
    dive_.right = {dir_ / "card/GX010002.MP4"};
    dive_.calib = dir_ / "card/calib.yaml";
    settings_.executable = "/opt/reefmesh";
    settings_.threads = 3;
  }
  void TearDown() override { fs::remove_all(dir_); }

  static void Write(const fs::path& p, const std::string& text) {
    fs::create_directories(p.parent_path());
    std::ofstream(p) << text;
  }
  fs::path DiveOut() const { return dir_ / "out" / dive_.name; }
  // Writes the files a finished batch leaves: record with `state`, run.json with `run_status`.
  void WriteOutputs(const std::string& state, const std::string& run_status,
                    const std::string& reason = "") {
    nlohmann::json record = {
        {"fingerprint", DiveFingerprint(dive_, dir_)}, {"state", state}, {"reason", reason}};
    Write(DiveOut() / "batch_dive.json", record.dump());
    if (!run_status.empty())
      Write(DiveOut() / "run.json", nlohmann::json{{"status", run_status}}.dump());
  }

  fs::path dir_;
  DiveEntry dive_;
  BatchDiveSettings settings_;
};

TEST_F(BatchCommandTest, RunCommandJoinsChaptersAndOrdersOverrides) {
  dive_.offset_frames = 5;
  dive_.overrides = {"select.max_pairs=3"};
  settings_.config_path = "/cfg.yaml";
  settings_.overrides = {"select.max_pairs=9", "run.snapshot_every_pairs=0"};
  const std::vector<std::string> argv = DiveRunCommand(dive_, DiveOut(), settings_);
  const std::string c = dir_.string() + "/card/";
  EXPECT_EQ(argv,
            (std::vector<std::string>{"/opt/reefmesh", "run",
                                      "--left",        c + "GX010001.MP4," + c + "GX020001.MP4",
                                      "--right",       c + "GX010002.MP4",
                                      "--calib",       c + "calib.yaml",
                                      "--out",         DiveOut().string(),
                                      "--offset",      "5",
                                      "--config",      "/cfg.yaml",
                                      "--set",         "select.max_pairs=9",
                                      "--set",         "run.snapshot_every_pairs=0",
                                      "--set",         "select.max_pairs=3",
                                      "--threads",     "3"}));
  EXPECT_TRUE(DiveEvalCommand(dive_, DiveOut(), settings_).empty());
  dive_.gt = dir_ / "synth";
  EXPECT_EQ(DiveEvalCommand(dive_, DiveOut(), settings_),
            (std::vector<std::string>{"/opt/reefmesh", "eval", "--gt", (dir_ / "synth").string(),
                                      "--mesh", (DiveOut() / "mesh.ply").string(), "--trajectory",
                                      (DiveOut() / "trajectory.txt").string(), "--out",
                                      (DiveOut() / "eval.json").string()}));
}

TEST_F(BatchCommandTest, ACommaInAPathGoesThroughAChapterListFile) {
  dive_.left = {dir_ / "card/a,b.MP4"};
  const std::vector<std::string> argv = DiveRunCommand(dive_, DiveOut(), settings_);
  EXPECT_EQ(argv[3], (DiveOut() / "left_chapters.txt").string());
  fs::create_directories(DiveOut());
  WriteChapterListFiles(dive_, DiveOut());
  std::ifstream in(DiveOut() / "left_chapters.txt");
  std::string comment, line;
  std::getline(in, comment);
  std::getline(in, line);
  EXPECT_EQ(line, (dir_ / "card/a,b.MP4").string());
  EXPECT_FALSE(fs::exists(DiveOut() / "right_chapters.txt"));
}

TEST_F(BatchCommandTest, StateComesFromTheDiveFolder) {
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", dive_, dir_).state, DiveState::kPending);
  WriteOutputs("running", "");
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", dive_, dir_).state, DiveState::kPending);
  Write(DiveOut() / "pairs/0/row.json", "{}");
  DiveStatus s = ReadDiveStatus(dir_ / "out", dive_, dir_);
  EXPECT_EQ(s.state, DiveState::kPartial);
  EXPECT_NE(s.reason.find("1 pairs"), std::string::npos) << s.reason;
  WriteOutputs("interrupted", "interrupted");
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", dive_, dir_).state, DiveState::kPartial);
  WriteOutputs("done", "complete");
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", dive_, dir_).state, DiveState::kDone);
  // With ground truth, done needs eval.json too.
  DiveEntry with_gt = dive_;
  with_gt.gt = dir_ / "synth";
  nlohmann::json record = {{"fingerprint", DiveFingerprint(with_gt, dir_)}, {"state", "done"}};
  Write(DiveOut() / "batch_dive.json", record.dump());
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", with_gt, dir_).state, DiveState::kPartial);
  Write(DiveOut() / "eval.json", "{}");
  EXPECT_EQ(ReadDiveStatus(dir_ / "out", with_gt, dir_).state, DiveState::kDone);

  WriteOutputs("failed", "", "left video is corrupt");
  s = ReadDiveStatus(dir_ / "out", dive_, dir_);
  EXPECT_EQ(s.state, DiveState::kFailed);
  EXPECT_EQ(s.reason, "left video is corrupt");
  // Another entry (a changed manifest): the outputs are stale, the dive pending.
  DiveEntry changed = dive_;
  changed.overrides = {"select.max_pairs=2"};
  s = ReadDiveStatus(dir_ / "out", changed, dir_);
  EXPECT_EQ(s.state, DiveState::kPending);
  EXPECT_TRUE(s.stale);
}

TEST_F(BatchCommandTest, PrecheckNamesTheProblem) {
  auto problem = [&] { return PrecheckDive(dive_, settings_).value_or(""); };
  EXPECT_NE(problem().find("left video " + dive_.left[0].string() + " does not exist"),
            std::string::npos);
  for (const auto& p : {dive_.left[0], dive_.left[1], dive_.right[0]}) Write(p, "x");
  EXPECT_NE(problem().find("calibration " + dive_.calib.string() + " does not exist"),
            std::string::npos);
  Write(dive_.calib, "%YAML:1.0\n");
  EXPECT_EQ(problem(), "");
  Write(dive_.right[0], "");
  EXPECT_NE(problem().find("is empty"), std::string::npos);
  Write(dive_.right[0], "x");
  dive_.overrides = {"select.no_such_key=1"};
  EXPECT_NE(problem().find("no_such_key"), std::string::npos) << problem();
  dive_.overrides.clear();
  dive_.calib.clear();
  EXPECT_NE(problem().find("no calibration"), std::string::npos);
}

TEST_F(BatchCommandTest, LastErrorLineOfTheLatestAttempt) {
  const fs::path log = dir_ / "batch.log";
  Write(log, "[10:00:00] info sync\n[10:00:01] error old failure\n");
  const uintmax_t offset = fs::file_size(log);
  std::ofstream(log, std::ios::app)
      << "==== again\n[10:01:00] info decoding\n[10:01:02] error left.mp4: cannot open\n"
      << "[10:01:02] info bye\n";
  EXPECT_EQ(LastErrorLine(log, 0), "left.mp4: cannot open");
  EXPECT_EQ(LastErrorLine(log, offset), "left.mp4: cannot open");
  std::ofstream(log, std::ios::app) << "==== third\n";
  EXPECT_EQ(LastErrorLine(log, fs::file_size(log)), "");
}

TEST_F(BatchCommandTest, SummaryQuotesCsvEscapesHtmlAndEmbedsThePreview) {
  DiveSummaryRow done;
  done.name = "d1";
  done.state = DiveState::kDone;
  done.dive_out = DiveOut();
  done.pairs = 7;
  done.planar_area_m2 = 1.23456;
  done.median_mm = 4.5;
  fs::create_directories(DiveOut());
  cv::imwrite((DiveOut() / "preview.png").string(),
              cv::Mat(300, 600, CV_8UC3, cv::Scalar(10, 200, 30)));
  DiveSummaryRow failed;
  failed.name = "d2";
  failed.state = DiveState::kFailed;
  failed.reason = "bad \"video\", <left>";
  failed.dive_out = dir_ / "out/d2";
  const std::string csv = BatchSummaryCsv({done, failed});
  std::istringstream lines(csv);
  std::string header, l1, l2;
  std::getline(lines, header);
  std::getline(lines, l1);
  std::getline(lines, l2);
  EXPECT_EQ(header.rfind("name,status,reason,video_duration_s,pairs,", 0), 0u) << header;
  EXPECT_EQ(l1.rfind("d1,done,,,7,", 0), 0u) << l1;
  EXPECT_NE(l1.find(",1.235,"), std::string::npos) << l1;
  EXPECT_EQ(l2.rfind("d2,failed,\"bad \"\"video\"\", <left>\",", 0), 0u) << l2;
  const std::string html = BatchSummaryHtml({done, failed}, "night <1>");
  EXPECT_NE(html.find("<title>night &lt;1&gt;</title>"), std::string::npos);
  EXPECT_NE(html.find("bad &quot;video&quot;, &lt;left&gt;"), std::string::npos);
  EXPECT_NE(html.find("<tr class=\"failed\">"), std::string::npos);
  EXPECT_EQ(html.find("http"), std::string::npos) << "no external links";
  const size_t uri = html.find("data:image/png;base64,");
  ASSERT_NE(uri, std::string::npos);
  EXPECT_EQ(html.find("data:image/png;base64,", uri + 1), std::string::npos) << "one preview only";
  const size_t start = uri + std::string("data:image/png;base64,").size();
  const cv::Mat thumb = cv::imdecode(
      Base64Decode(html.substr(start, html.find('"', start) - start)), cv::IMREAD_COLOR);
  ASSERT_FALSE(thumb.empty());
  EXPECT_EQ(thumb.cols, 240);
  EXPECT_EQ(thumb.rows, 120);
  EXPECT_EQ(thumb.at<cv::Vec3b>(60, 120), cv::Vec3b(10, 200, 30));
}

}  // namespace
}  // namespace reefmesh
