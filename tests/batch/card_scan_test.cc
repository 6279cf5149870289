// Card scan (src/batch/card_scan): camera file names, folder layouts, chapter order, pairing,
// unmatched files with reasons, the nearest calibration. Empty files stand in for videos: the
// scan never opens them.
#include "batch/card_scan.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

class CardScanTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::temp_directory_path() /
            ("reefmesh_card_scan_" + std::to_string(getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  // Creates an empty file (and its folders) under the root.
  fs::path Touch(const std::string& rel) {
    const fs::path p = root_ / rel;
    fs::create_directories(p.parent_path());
    std::ofstream(p) << "";
    return p;
  }
  const DiveEntry* Dive(const Manifest& m, const std::string& name) {
    for (const DiveEntry& d : m.dives) {
      if (d.name == name) return &d;
    }
    ADD_FAILURE() << "no dive " << name;
    return nullptr;
  }
  // The unmatched reason of `rel`, "" when it is not listed.
  std::string UnmatchedReason(const Manifest& m, const std::string& rel) {
    for (const UnmatchedEntry& u : m.unmatched) {
      if (u.path == root_ / rel) return u.reason;
    }
    return "";
  }
  std::vector<std::string> Names(const Manifest& m) {
    std::vector<std::string> names;
    for (const DiveEntry& d : m.dives) names.push_back(d.name);
    return names;
  }

  fs::path root_;
};

TEST(CameraFileNameTest, GoProHero5AndLaterChaptersAndRecordingNumber) {
  const auto a = ParseCameraFileName("GX010123.MP4");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->scheme, NamingScheme::kGoPro);
  EXPECT_EQ(a->recording, "0123");
  EXPECT_EQ(a->chapter, 1);
  const auto b = ParseCameraFileName("GX020123.MP4");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->recording, "0123");
  EXPECT_EQ(b->chapter, 2);
  const auto h = ParseCameraFileName("gh110045.mp4");  // H.264 variant, lower case
  ASSERT_TRUE(h);
  EXPECT_EQ(h->scheme, NamingScheme::kGoPro);
  EXPECT_EQ(h->recording, "0045");
  EXPECT_EQ(h->chapter, 11);
  EXPECT_LT(h->order, a->order);
  // Chapter 00 does not exist: not a GoPro name.
  EXPECT_EQ(ParseCameraFileName("GX000123.MP4")->scheme, NamingScheme::kOther);
}

TEST(CameraFileNameTest, OldGoProGoprIsChapterOneThenGpNumbersFromTwo) {
  const auto first = ParseCameraFileName("GOPR0123.MP4");
  const auto second = ParseCameraFileName("GP010123.MP4");
  const auto third = ParseCameraFileName("GP020123.mp4");
  ASSERT_TRUE(first && second && third);
  for (const auto* n : {&first, &second, &third}) {
    EXPECT_EQ((*n)->scheme, NamingScheme::kGoPro);
    EXPECT_EQ((*n)->recording, "0123");
  }
  EXPECT_EQ(first->chapter, 1);
  EXPECT_EQ(second->chapter, 2);
  EXPECT_EQ(third->chapter, 3);
}

TEST(CameraFileNameTest, OlympusMonthDigitOrLetterDayAndNumber) {
  const auto dec = ParseCameraFileName("PC130045.MOV");
  ASSERT_TRUE(dec);
  EXPECT_EQ(dec->scheme, NamingScheme::kOlympus);
  EXPECT_EQ(dec->recording, "PC130045");
  EXPECT_EQ(dec->chapter, 1);
  const auto sep = ParseCameraFileName("P9300012.MP4");
  const auto oct = ParseCameraFileName("PA010001.mov");
  ASSERT_TRUE(sep && oct);
  EXPECT_EQ(sep->scheme, NamingScheme::kOlympus);
  EXPECT_EQ(oct->scheme, NamingScheme::kOlympus);
  // September 30 before October 1 before December 13, whatever the file numbers.
  EXPECT_LT(sep->order, oct->order);
  EXPECT_LT(oct->order, dec->order);
  EXPECT_LT(ParseCameraFileName("PC130045.MOV")->order, ParseCameraFileName("PC130046.MOV")->order);
  // No month 13 (D) and no day 32.
  EXPECT_EQ(ParseCameraFileName("PD130045.MOV")->scheme, NamingScheme::kOther);
  EXPECT_EQ(ParseCameraFileName("PC320045.MOV")->scheme, NamingScheme::kOther);
}

TEST(CameraFileNameTest, GenericSideNames) {
  struct Case {
    const char* name;
    CameraSide side;
    const char* recording;
  };
  for (const Case& c :
       {Case{"left.mp4", CameraSide::kLeft, ""}, Case{"RIGHT.MOV", CameraSide::kRight, ""},
        Case{"reef1_L.mp4", CameraSide::kLeft, "reef1"},
        Case{"reef1_R.MP4", CameraSide::kRight, "reef1"},
        Case{"reef1_left.mkv", CameraSide::kLeft, "reef1"},
        Case{"reef1_right.avi", CameraSide::kRight, "reef1"},
        Case{"reef-2-left.mp4", CameraSide::kLeft, "reef-2"}}) {
    const auto n = ParseCameraFileName(c.name);
    ASSERT_TRUE(n) << c.name;
    EXPECT_EQ(n->scheme, NamingScheme::kSideNamed) << c.name;
    EXPECT_EQ(n->side, c.side) << c.name;
    EXPECT_EQ(n->recording, c.recording) << c.name;
  }
  const auto other = ParseCameraFileName("clip.Mp4");
  ASSERT_TRUE(other);
  EXPECT_EQ(other->scheme, NamingScheme::kOther);
  EXPECT_EQ(other->side, CameraSide::kUnknown);
  EXPECT_EQ(other->recording, "clip");
}

TEST(CameraFileNameTest, OnlyVideoExtensionsCaseInsensitive) {
  for (const char* name :
       {"a.MP4", "a.mp4", "a.MOV", "a.mov", "a.avi", "a.AVI", "a.mkv", "a.m4v"}) {
    EXPECT_TRUE(ParseCameraFileName(name)) << name;
  }
  for (const char* name : {"GOPR0123.THM", "GL010123.LRV", "notes.txt", "calib.yaml", "GX010123"}) {
    EXPECT_FALSE(ParseCameraFileName(name)) << name;
  }
}

TEST_F(CardScanTest, CameraFoldersJoinGoProChaptersAndPairRecordingsInOrder) {
  // Created out of order: the scan sorts by chapter and recording number, not by listing order.
  Touch("reefA/left/DCIM/100GOPRO/GX020123.MP4");
  Touch("reefA/left/DCIM/100GOPRO/GX010124.MP4");
  Touch("reefA/left/DCIM/100GOPRO/GX010123.MP4");
  Touch("reefA/left/DCIM/100GOPRO/GX100123.MP4");  // chapters 3..9 missing: a gap
  Touch("reefA/right/GX010457.MP4");
  Touch("reefA/right/GX010456.MP4");
  Touch("reefA/right/GX020456.MP4");
  Touch("reefA/calib.yaml");
  const Manifest m = ScanCard(root_);
  EXPECT_EQ(Names(m), (std::vector<std::string>{"reefA_0123", "reefA_0124"}));
  const DiveEntry* a = Dive(m, "reefA_0123");
  ASSERT_TRUE(a);
  EXPECT_EQ(a->left, (std::vector<fs::path>{root_ / "reefA/left/DCIM/100GOPRO/GX010123.MP4",
                                            root_ / "reefA/left/DCIM/100GOPRO/GX020123.MP4"}));
  EXPECT_EQ(a->right, (std::vector<fs::path>{root_ / "reefA/right/GX010456.MP4",
                                             root_ / "reefA/right/GX020456.MP4"}));
  EXPECT_EQ(a->calib, root_ / "reefA/calib.yaml");
  EXPECT_TRUE(a->gt.empty());
  ASSERT_EQ(a->warnings.size(), 1u);
  EXPECT_NE(a->warnings[0].find("chapter 3 is missing"), std::string::npos) << a->warnings[0];
  EXPECT_NE(
      UnmatchedReason(m, "reefA/left/DCIM/100GOPRO/GX100123.MP4").find("after a missing chapter 3"),
      std::string::npos);
  const DiveEntry* b = Dive(m, "reefA_0124");
  ASSERT_TRUE(b);
  EXPECT_EQ(b->left, (std::vector<fs::path>{root_ / "reefA/left/DCIM/100GOPRO/GX010124.MP4"}));
  EXPECT_EQ(b->right, (std::vector<fs::path>{root_ / "reefA/right/GX010457.MP4"}));
  EXPECT_EQ(m.unmatched.size(), 1u);
}

TEST_F(CardScanTest, OldGoProChaptersInOrder) {
  Touch("d/L/GP020077.MP4");
  Touch("d/L/GOPR0077.MP4");
  Touch("d/L/GP010077.MP4");
  Touch("d/R/GOPR0301.MP4");
  Touch("d/calib.yml");
  const Manifest m = ScanCard(root_);
  ASSERT_EQ(m.dives.size(), 1u);
  EXPECT_EQ(m.dives[0].name, "d");
  EXPECT_EQ(m.dives[0].left,
            (std::vector<fs::path>{root_ / "d/L/GOPR0077.MP4", root_ / "d/L/GP010077.MP4",
                                   root_ / "d/L/GP020077.MP4"}));
  EXPECT_TRUE(m.dives[0].warnings.empty());
}

TEST_F(CardScanTest, OlympusFilesAreOneRecordingEachAndACountMismatchIsReported) {
  Touch("site/cam_left/PC130047.MOV");
  Touch("site/cam_left/PC130045.MOV");
  Touch("site/cam_left/PC140001.MOV");
  Touch("site/cam_right/PC130102.MOV");
  Touch("site/cam_right/PC130103.MOV");
  Touch("calibration.yaml");
  const Manifest m = ScanCard(root_);
  EXPECT_EQ(Names(m), (std::vector<std::string>{"site_PC130045", "site_PC130047"}));
  EXPECT_EQ(m.dives[0].left, (std::vector<fs::path>{root_ / "site/cam_left/PC130045.MOV"}));
  EXPECT_EQ(m.dives[0].right, (std::vector<fs::path>{root_ / "site/cam_right/PC130102.MOV"}));
  EXPECT_EQ(m.dives[1].right, (std::vector<fs::path>{root_ / "site/cam_right/PC130103.MOV"}));
  EXPECT_EQ(m.dives[0].calib, root_ / "calibration.yaml");
  for (const DiveEntry& d : m.dives) {
    ASSERT_EQ(d.warnings.size(), 1u) << d.name;
    EXPECT_NE(d.warnings[0].find("3 recordings, the right 2"), std::string::npos) << d.warnings[0];
  }
  EXPECT_NE(UnmatchedReason(m, "site/cam_left/PC140001.MOV").find("has no partner"),
            std::string::npos);
}

TEST_F(CardScanTest, LeftRightFilesOfASyntheticDiveGetGroundTruth) {
  for (const char* f : {"left.mp4", "right.mp4", "calib.yaml", "gt_poses.csv", "gt_poses_right.csv",
                        "scene.yaml", "gt_height.f32", "gt_surface.ply", "offset_frames.txt",
                        "blur_frames.csv", "gt_trajectory_left.txt", "render_stats.json"}) {
    Touch(std::string("synth/dive1/") + f);
  }
  const Manifest m = ScanCard(root_);
  ASSERT_EQ(m.dives.size(), 1u);
  EXPECT_EQ(m.dives[0].name, "synth_dive1");
  EXPECT_EQ(m.dives[0].left, (std::vector<fs::path>{root_ / "synth/dive1/left.mp4"}));
  EXPECT_EQ(m.dives[0].right, (std::vector<fs::path>{root_ / "synth/dive1/right.mp4"}));
  EXPECT_EQ(m.dives[0].calib, root_ / "synth/dive1/calib.yaml");
  EXPECT_EQ(m.dives[0].gt, root_ / "synth/dive1");
  EXPECT_TRUE(m.unmatched.empty()) << m.unmatched[0].path << ": " << m.unmatched[0].reason;
}

TEST_F(CardScanTest, SuffixNamedFilesPairByDiveAndTheRestIsUnmatched) {
  Touch("day1/reef2_L.mp4");
  Touch("day1/reef2_R.mp4");
  Touch("day1/reef10_left.MOV");
  Touch("day1/reef10_right.MOV");
  Touch("day1/reef3_L.mp4");  // no right
  Touch("day1/calib.xml");
  const Manifest m = ScanCard(root_);
  // Natural order: reef2 before reef10.
  EXPECT_EQ(Names(m), (std::vector<std::string>{"day1_reef2", "day1_reef10"}));
  EXPECT_EQ(m.dives[1].left, (std::vector<fs::path>{root_ / "day1/reef10_left.MOV"}));
  EXPECT_EQ(m.dives[1].calib, root_ / "day1/calib.xml");
  EXPECT_NE(UnmatchedReason(m, "day1/reef3_L.mp4").find("no right video"), std::string::npos);
}

TEST_F(CardScanTest, EverythingNotUsedIsListedWithAReason) {
  Touch("notes.txt");
  Touch("GX010999.MP4");  // a camera file outside any camera folder
  Touch("d/left/GX010001.MP4");
  Touch("d/left/GX010001.THM");
  Touch("d/left/GL010001.LRV");
  Touch("d/left/._GX010001.MP4");  // macOS metadata
  Touch("d/right/GX010002.MP4");
  Touch("d/right/clip_L.mp4");  // named left, in the right folder
  Touch("lonely/left/GX010003.MP4");
  Touch("old_out/reefA/run.json");
  Touch("old_out/reefA/mesh.ply");
  const Manifest m = ScanCard(root_);
  ASSERT_EQ(m.dives.size(), 1u);
  EXPECT_EQ(m.dives[0].name, "d");
  // No calibration anywhere: the dive says so.
  EXPECT_TRUE(m.dives[0].calib.empty());
  ASSERT_EQ(m.dives[0].warnings.size(), 1u);
  EXPECT_NE(m.dives[0].warnings[0].find("no calibration"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "notes.txt").find("not a video"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "GX010999.MP4").find("cannot tell which camera"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "d/left/GX010001.THM").find("thumbnail"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "d/left/GL010001.LRV").find("low-resolution"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "d/left/._GX010001.MP4").find("hidden"), std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "d/right/clip_L.mp4").find("in the right camera folder"),
            std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "lonely/left/GX010003.MP4").find("no right camera folder"),
            std::string::npos);
  EXPECT_NE(UnmatchedReason(m, "old_out/reefA").find("output folder"), std::string::npos);
  EXPECT_EQ(m.unmatched.size(), 8u);
}

TEST_F(CardScanTest, NearestCalibrationWins) {
  Touch("calib.yaml");
  Touch("siteB/calib.yml");
  Touch("siteB/deep/dive1/left.mp4");
  Touch("siteB/deep/dive1/right.mp4");
  Touch("siteA/dive1/left.mp4");
  Touch("siteA/dive1/right.mp4");
  Touch("siteC/Calibration.YAML");  // case-insensitive name
  Touch("siteC/calib.xml");         // less preferred in the same folder
  Touch("siteC/dive1/left.mp4");
  Touch("siteC/dive1/right.mp4");
  const Manifest m = ScanCard(root_);
  EXPECT_EQ(Dive(m, "siteA_dive1")->calib, root_ / "calib.yaml");
  EXPECT_EQ(Dive(m, "siteB_deep_dive1")->calib, root_ / "siteB/calib.yml");
  EXPECT_EQ(Dive(m, "siteC_dive1")->calib, root_ / "siteC/Calibration.YAML");
  // A calibration above the scan root does not apply.
  EXPECT_TRUE(FindCalibration(root_ / "siteA/dive1", root_ / "siteA").empty());
}

TEST_F(CardScanTest, NamesAreUniqueAndUsableAsFolders) {
  Touch("a_b/left.mp4");
  Touch("a_b/right.mp4");
  Touch("a/b/left.mp4");
  Touch("a/b/right.mp4");
  Touch("my dive/left.mp4");
  Touch("my dive/right.mp4");
  const Manifest m = ScanCard(root_);
  EXPECT_EQ(Names(m), (std::vector<std::string>{"a_b", "a_b_2", "my_dive"}));
  EXPECT_NE(m.dives[1].warnings.back().find("renamed a_b_2"), std::string::npos);
  for (const DiveEntry& d : m.dives) EXPECT_TRUE(IsValidDiveName(d.name)) << d.name;
}

TEST_F(CardScanTest, ADiveAtTheRootIsNamedAfterTheRootAndTheManifestIsIgnored) {
  Touch("left.mp4");
  Touch("right.mp4");
  const fs::path manifest = Touch("dives.yaml");
  const Manifest m = ScanCard(root_, {manifest});
  ASSERT_EQ(m.dives.size(), 1u);
  EXPECT_EQ(m.dives[0].name, SanitizeDiveName(root_.filename().string()));
  EXPECT_TRUE(m.unmatched.empty());
  EXPECT_THROW(ScanCard(root_ / "missing"), InputError);
}

}  // namespace
}  // namespace reefmesh
