// reefmesh study on real pairs: row layout, Table 2 recomputed from results.csv, failed pairs,
// bad lists rejected before any work, the folder form.
#include "study_command.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "temp_root.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

const std::string kData = std::string(REEFMESH_TEST_DATA_DIR) + "/";
const std::string kMiddlebury = kData + "middlebury/";

fs::path TempDir(const std::string& name) {
  const fs::path dir = testing::ProcessTempRoot("reefmesh_study_test") / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

void WriteFile(const fs::path& path, const std::string& text) { std::ofstream(path) << text; }

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string VenusLine() {
  return "venus," + kMiddlebury + "venus/im2.ppm," + kMiddlebury + "venus/im6.ppm," + kData +
         "study/venus_calib.yaml," + kMiddlebury + "venus/disp2.pgm,disparity,8\n";
}
std::string TsukubaLine() {
  return "tsukuba," + kMiddlebury + "tsukuba/imL.png," + kMiddlebury + "tsukuba/imR.png," + kData +
         "study/tsukuba_calib.yaml," + kMiddlebury + "tsukuba/truedisp.pgm,disparity,16\n";
}
const char* kHeader = "name,left,right,calib,gt,gt_kind,gt_scale\n";

std::vector<std::map<std::string, std::string>> ReadCsv(const fs::path& path,
                                                        std::vector<std::string>* header) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  auto split = [](const std::string& l) {
    std::vector<std::string> cells(1);
    for (char c : l) {
      if (c == ',')
        cells.emplace_back();
      else
        cells.back() += c;
    }
    return cells;
  };
  *header = split(line);
  std::vector<std::map<std::string, std::string>> rows;
  while (std::getline(in, line)) {
    const std::vector<std::string> cells = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < header->size() && i < cells.size(); ++i) row[(*header)[i]] = cells[i];
    rows.push_back(row);
  }
  return rows;
}

// One study of two Middlebury pairs, shared by the tests that read its outputs.
class TwoPairStudy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(TempDir("two_pairs"));
    WriteFile(*dir_ / "list.csv", kHeader + VenusLine() + TsukubaLine());
    StudyCommandArgs args;
    args.pairs = (*dir_ / "list.csv").string();
    args.out_dir = (*dir_ / "out").string();
    args.enhancements = {"none", "clahe-uniform"};
    args.features = {"sift", "orb"};
    RunStudyCommand(args, Config{});
  }
  static fs::path* dir_;
};
fs::path* TwoPairStudy::dir_ = nullptr;

TEST_F(TwoPairStudy, OneRowPerCellAndStageWithAccuracyColumns) {
  std::vector<std::string> header;
  const auto rows = ReadCsv(*dir_ / "out/results.csv", &header);
  const std::vector<std::string> expected = {"pair",
                                             "enhancement",
                                             "features",
                                             "stage",
                                             "status",
                                             "keypoints_left",
                                             "keypoints_right",
                                             "matches",
                                             "points",
                                             "compared",
                                             "median_depth_error_pct",
                                             "median_signed_depth_error_pct",
                                             "within_1pct",
                                             "within_5pct",
                                             "wrong_pct",
                                             "reason"};
  EXPECT_EQ(header, expected);
  ASSERT_EQ(rows.size(), 2u * 2 * 2 * 3);
  for (const auto& r : rows) {
    EXPECT_EQ(r.at("status"), "ok") << r.at("pair") << " " << r.at("reason");
    EXPECT_GT(std::stoi(r.at("matches")), 0);
    EXPECT_GT(std::stoi(r.at("compared")), 0) << r.at("pair") << " " << r.at("stage");
  }
  // The ground truth is wired right: SIFT points after the filters match Venus's depth (the
  // reconstruct tests see ~98% within 5%; a wrong scale or disparity offset gives ~0%).
  for (const auto& r : rows) {
    if (r.at("pair") == "venus" && r.at("features") == "sift" && r.at("stage") == "filters") {
      EXPECT_GE(std::stod(r.at("within_5pct")), 90.0) << r.at("enhancement");
      EXPECT_LE(std::stod(r.at("median_depth_error_pct")), 2.0);
      EXPECT_NEAR(std::stod(r.at("wrong_pct")), 100 - std::stod(r.at("within_5pct")), 0.011);
    }
  }
  // Stages only remove matches.
  std::map<std::string, std::vector<int>> by_cell;
  for (const auto& r : rows)
    by_cell[r.at("pair") + r.at("enhancement") + r.at("features")].push_back(
        std::stoi(r.at("matches")));
  for (const auto& [cell, m] : by_cell) {
    ASSERT_EQ(m.size(), 3u);
    EXPECT_GE(m[0], m[1]) << cell;
    EXPECT_GE(m[1], m[2]) << cell;
  }
  EXPECT_TRUE(fs::exists(*dir_ / "out/table1.md"));
  const std::string html = ReadFile(*dir_ / "out/report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("http://"), html.find("http://www.w3.org/2000/svg"));  // nothing fetched
  EXPECT_EQ(html.find("<script src"), std::string::npos);
}

TEST_F(TwoPairStudy, Table2IsTheGainOverNoneRecomputedFromResults) {
  std::vector<std::string> header;
  const auto rows = ReadCsv(*dir_ / "out/results.csv", &header);
  std::map<std::string, int> matches;  // pair|enh|features|stage
  for (const auto& r : rows) {
    matches[r.at("pair") + "|" + r.at("enhancement") + "|" + r.at("features") + "|" +
            r.at("stage")] = std::stoi(r.at("matches"));
  }
  const std::string table2 = ReadFile(*dir_ / "out/table2.md");
  auto fmt = [](double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%s%.1f%%", v >= 0 ? "+" : "", v);
    return std::string(buf);
  };
  for (const std::string f : {"sift", "orb"}) {
    const size_t section = table2.find("## " + f);
    ASSERT_NE(section, std::string::npos);
    double sum[2] = {0, 0};
    for (const std::string p : {"venus", "tsukuba"}) {
      std::string expected_line = "| " + p + " |";
      for (int s = 0; s < 2; ++s) {
        const std::string stage = s == 0 ? "matched" : "outlier_rule";
        const double none = matches.at(p + "|none|" + f + "|" + stage);
        const double clahe = matches.at(p + "|clahe-uniform|" + f + "|" + stage);
        const double gain = 100 * (clahe - none) / none;
        sum[s] += gain;
        expected_line += " " + fmt(gain) + " |";
      }
      EXPECT_NE(table2.find(expected_line, section), std::string::npos) << expected_line << "\n"
                                                                        << table2;
    }
    const std::string average =
        "| **average** | " + fmt(sum[0] / 2) + " | " + fmt(sum[1] / 2) + " |";
    EXPECT_NE(table2.find(average, section), std::string::npos) << average << "\n" << table2;
  }
}

TEST(Study, UnreadableImageFailsItsPairOnly) {
  const fs::path dir = TempDir("unreadable");
  WriteFile(dir / "broken.png", "this is not a PNG");
  WriteFile(dir / "list.csv", std::string(kHeader) + VenusLine() + "broken,broken.png," +
                                  kMiddlebury + "venus/im6.ppm,,,,\n");
  StudyCommandArgs args;
  args.pairs = (dir / "list.csv").string();
  args.out_dir = (dir / "out").string();
  args.enhancements = {"none"};
  args.features = {"orb"};
  RunStudyCommand(args, Config{});
  std::vector<std::string> header;
  const auto rows = ReadCsv(dir / "out/results.csv", &header);
  ASSERT_EQ(rows.size(), 6u);
  for (const auto& r : rows) {
    if (r.at("pair") == "broken") {
      EXPECT_EQ(r.at("status"), "failed");
      EXPECT_NE(r.at("reason").find("broken.png"), std::string::npos) << r.at("reason");
    } else {
      EXPECT_EQ(r.at("status"), "ok");
      EXPECT_GT(std::stoi(r.at("matches")), 0);
    }
  }
  EXPECT_NE(ReadFile(dir / "out/table1.md").find("| broken | failed | failed |"),
            std::string::npos);
}

void ExpectBadList(const std::string& list, const std::string& message_part) {
  const fs::path dir = TempDir("bad_list");
  WriteFile(dir / "list.csv", list);
  StudyCommandArgs args;
  args.pairs = (dir / "list.csv").string();
  args.out_dir = (dir / "out").string();
  try {
    RunStudyCommand(args, Config{});
    ADD_FAILURE() << "no error for\n" << list;
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(message_part), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "out")) << "work started for a bad list";
}

TEST(Study, BadListIsAnErrorBeforeAnyWork) {
  ExpectBadList("name,left,calib\nvenus,a.png,\n", "missing column 'right'");
  ExpectBadList("name,left,right,colour\n", "unknown column 'colour'");
  ExpectBadList(std::string(kHeader) + VenusLine() + "gone,missing_left.png," + kMiddlebury +
                    "venus/im6.ppm,,,,\n",
                "missing_left.png does not exist");
  ExpectBadList(std::string(kHeader) + "venus," + kMiddlebury + "venus/im2.ppm," + kMiddlebury +
                    "venus/im6.ppm,," + kMiddlebury + "venus/disp2.pgm,disparity,8\n",
                "needs a calibration");
  ExpectBadList(std::string(kHeader) + "venus," + kMiddlebury + "venus/im2.ppm,,,,,\n",
                "empty 'right' cell");
  ExpectBadList(std::string(kHeader) + "venus," + kMiddlebury + "venus/im2.ppm," + kMiddlebury +
                    "venus/im6.ppm,," + kMiddlebury + "venus/disp2.pgm,stereo,8\n",
                "gt_kind 'stereo'");
  ExpectBadList(std::string(kHeader) + VenusLine() + VenusLine(), "duplicate name");
}

TEST(Study, BadAxisIsAnError) {
  StudyCommandArgs args;
  args.pairs = kData + "study/middlebury.csv";
  args.out_dir = TempDir("bad_axis").string() + "/out";
  args.enhancements = {"clahe"};
  EXPECT_THROW(RunStudyCommand(args, Config{}), InputError);
  EXPECT_FALSE(fs::exists(args.out_dir));
}

TEST(Study, FolderFormFindsTheNamingSchemes) {
  const fs::path dir = TempDir("folder");
  fs::copy_file(kMiddlebury + "venus/im2.ppm", dir / "reef_L.ppm");
  fs::copy_file(kMiddlebury + "venus/im6.ppm", dir / "reef_R.ppm");
  fs::copy_file(kMiddlebury + "venus/im2.ppm", dir / "wall_left.ppm");
  fs::copy_file(kMiddlebury + "venus/im6.ppm", dir / "wall_right.ppm");
  fs::create_directories(dir / "tsukuba");
  fs::copy_file(kMiddlebury + "tsukuba/imL.png", dir / "tsukuba/imL.png");
  fs::copy_file(kMiddlebury + "tsukuba/imR.png", dir / "tsukuba/imR.png");
  fs::copy_file(kData + "study/tsukuba_calib.yaml", dir / "tsukuba/calib.yaml");
  fs::create_directories(dir / "m2014");
  fs::copy_file(kMiddlebury + "cones/imL.png", dir / "m2014/im0.png");
  fs::copy_file(kMiddlebury + "cones/imR.png", dir / "m2014/im1.png");
  const std::vector<StudyPair> pairs = FindStudyPairs(dir.string());
  std::map<std::string, StudyPair> by_name;
  for (const StudyPair& p : pairs) by_name[p.name] = p;
  ASSERT_EQ(by_name.size(), 4u);
  EXPECT_EQ(fs::path(by_name.at("reef").right).filename(), "reef_R.ppm");
  EXPECT_EQ(fs::path(by_name.at("wall").left).filename(), "wall_left.ppm");
  EXPECT_EQ(fs::path(by_name.at("tsukuba").calib).filename(), "calib.yaml");
  EXPECT_EQ(by_name.at("reef").calib, "");
  EXPECT_EQ(fs::path(by_name.at("m2014").right).filename(), "im1.png");

  fs::remove(dir / "reef_R.ppm");
  EXPECT_THROW(FindStudyPairs(dir.string()), InputError);  // a left without its right
}

}  // namespace
}  // namespace reefmesh
