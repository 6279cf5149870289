// The batch manifest (src/batch/manifest): round trip with paths relative to the manifest's
// folder, the strict reader's errors (each naming the file and the entry), fingerprints.
#include "batch/manifest.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

fs::path TestDir() {
  return fs::temp_directory_path() / ("reefmesh_manifest_" + std::to_string(getpid()));
}

Manifest Sample(const fs::path& base) {
  Manifest m;
  DiveEntry a;
  a.name = "reefA_0123";
  a.left = {base / "reefA/left/GX010123.MP4", base / "reefA/left/GX020123.MP4"};
  a.right = {base / "reefA/right/GX010456.MP4"};
  a.calib = base / "reefA/calib.yaml";
  a.warnings = {"left and right: 2 vs 1 recordings"};
  DiveEntry b;
  b.name = "synth_dive1";
  b.left = {base / "synth/dive1/left.mp4"};
  b.right = {"/elsewhere/right.mp4"};  // outside the manifest's folder: stays absolute
  b.calib = base / "synth/dive1/calib.yaml";
  b.gt = base / "synth/dive1";
  b.offset_frames = -3;
  b.overrides = {"select.max_pairs=10", "run.snapshot_every_pairs=0"};
  m.dives = {a, b};
  m.unmatched = {{base / "notes, v2.txt", "not a video"}};
  return m;
}

// Parses `text` as <TestDir>/dives.yaml and returns the InputError message ("" if none).
std::string ParseError(const std::string& text) {
  try {
    ParseManifest(text, TestDir(), "dives.yaml");
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

const char* const kGood = R"(version: 1
dives:
  - name: a
    left: [a/l.mp4]
    right: [a/r.mp4]
    calib: a/calib.yaml
)";

TEST(ManifestTest, RoundTripsWithPathsRelativeToItsFolder) {
  fs::remove_all(TestDir());
  fs::create_directories(TestDir());
  const Manifest m = Sample(TestDir());
  const fs::path path = TestDir() / "dives.yaml";
  WriteManifest(m, path);
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_NE(text.str().find("reefA/left/GX010123.MP4"), std::string::npos);
  EXPECT_EQ(text.str().find(TestDir().string() + "/reefA"), std::string::npos) << text.str();
  EXPECT_NE(text.str().find("/elsewhere/right.mp4"), std::string::npos);

  const Manifest back = ReadManifest(path);
  EXPECT_EQ(back.base_dir, TestDir());
  ASSERT_EQ(back.dives.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const DiveEntry &x = m.dives[i], &y = back.dives[i];
    EXPECT_EQ(x.name, y.name);
    EXPECT_EQ(x.left, y.left);
    EXPECT_EQ(x.right, y.right);
    EXPECT_EQ(x.calib, y.calib);
    EXPECT_EQ(x.gt, y.gt);
    EXPECT_EQ(x.offset_frames, y.offset_frames);
    EXPECT_EQ(x.overrides, y.overrides);
    EXPECT_EQ(x.warnings, y.warnings);
  }
  ASSERT_EQ(back.unmatched.size(), 1u);
  EXPECT_EQ(back.unmatched[0].path, m.unmatched[0].path);
  EXPECT_EQ(back.unmatched[0].reason, "not a video");
  fs::remove_all(TestDir());
}

TEST(ManifestTest, AcceptsASingleChapterAsAStringAndNoCalibration) {
  const Manifest m = ParseManifest("version: 1\ndives:\n  - {name: x, left: l.mp4, right: r.mp4}\n",
                                   TestDir(), "m.yaml");
  ASSERT_EQ(m.dives.size(), 1u);
  EXPECT_EQ(m.dives[0].left, (std::vector<fs::path>{TestDir() / "l.mp4"}));
  EXPECT_TRUE(m.dives[0].calib.empty());
  EXPECT_TRUE(m.unmatched.empty());
  EXPECT_EQ(ParseError(kGood), "");
}

TEST(ManifestTest, RejectsBadEntriesNamingTheFileAndTheEntry) {
  struct Case {
    std::string text;
    std::string expected;  // in the message, besides "dives.yaml"
  };
  const std::string head = "version: 1\ndives:\n";
  const Case cases[] = {
      {head + "  - {name: a, left: [l.mp4], right: [r.mp4], lft: [x]}\n",
       "dives[0] (a): unknown key 'lft'"},
      {head + "  - {name: a, left: [l.mp4], right: [r.mp4]}\n  - {name: a, left: [l.mp4], right: "
              "[r.mp4]}\n",
       "dives[1]: duplicate name 'a'"},
      {head + "  - {name: a, right: [r.mp4]}\n", "dives[0] (a): 'left' is missing"},
      {head + "  - {name: a, left: [l.mp4], right: []}\n",
       "dives[0] (a): 'right' is missing or empty"},
      {head + "  - {left: [l.mp4], right: [r.mp4]}\n", "dives[0]: 'name' is missing"},
      {head + "  - {name: ../up, left: [l.mp4], right: [r.mp4]}\n", "not a usable folder name"},
      {head + "  - {name: a, left: [l.mp4], right: [r.mp4], offset: two}\n",
       "'offset' must be an integer"},
      {head + "  - {name: a, left: [l.mp4], right: [r.mp4], set: [select.max_pairs]}\n",
       "is not key=value"},
      {"version: 2\ndives: []\n", "'version' must be 1"},
      {"dives: []\n", "'version' must be 1"},
      {"version: 1\ndives: []\nextra: 1\n", "unknown key 'extra'"},
      {"version: 1\ndives: []\nunmatched:\n  - {path: x, why: y}\n",
       "unmatched[0]: unknown key 'why'"},
      {"version: 1\ndives: [\n", "not valid YAML"},
  };
  for (const Case& c : cases) {
    const std::string message = ParseError(c.text);
    EXPECT_NE(message.find("dives.yaml"), std::string::npos) << c.text << " -> " << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.text << " -> " << message;
  }
  EXPECT_THROW(ReadManifest(TestDir() / "none.yaml"), InputError);
}

TEST(ManifestTest, FingerprintFollowsTheInputsOnly) {
  const fs::path base = "/data/cards";
  const DiveEntry a = Sample(base).dives[1];
  const std::string fp = DiveFingerprint(a, base);
  EXPECT_EQ(fp.size(), 16u);
  EXPECT_EQ(DiveFingerprint(a, base), fp);
  DiveEntry b = a;
  b.warnings.push_back("more");
  b.name = "renamed";
  EXPECT_EQ(DiveFingerprint(b, base), fp) << "name and warnings are not inputs";
  // The same tree moved elsewhere: relative paths, same fingerprint (except the absolute right).
  DiveEntry moved = Sample("/mnt/disk2").dives[0];
  EXPECT_EQ(DiveFingerprint(moved, "/mnt/disk2"), DiveFingerprint(Sample(base).dives[0], base));
  for (auto change : std::vector<void (*)(DiveEntry&)>{
           [](DiveEntry& d) { d.overrides.push_back("x=1"); },
           [](DiveEntry& d) { d.offset_frames = 4; },
           [](DiveEntry& d) { d.left.push_back("/data/cards/extra.mp4"); },
           [](DiveEntry& d) { d.calib = "/c.yaml"; }, [](DiveEntry& d) { d.gt.clear(); }}) {
    DiveEntry c = a;
    change(c);
    EXPECT_NE(DiveFingerprint(c, base), fp);
  }
}

TEST(ManifestTest, DiveNamesAreSanitized) {
  EXPECT_EQ(SanitizeDiveName("my dive/2"), "my_dive_2");
  EXPECT_EQ(SanitizeDiveName(".hidden"), "_hidden");
  EXPECT_EQ(SanitizeDiveName(""), "dive");
  EXPECT_TRUE(IsValidDiveName("reefA_0123-b.2"));
  EXPECT_FALSE(IsValidDiveName("a/b"));
  EXPECT_FALSE(IsValidDiveName(".."));
  EXPECT_FALSE(IsValidDiveName(std::string(kMaxDiveNameLength + 1, 'a')));
}

}  // namespace
}  // namespace reefmesh
