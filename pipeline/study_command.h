#pragma once
// `reefmesh study`: the paper's Table 1 and Table 2 on a set of stereo pairs, over the grid
// enhancement x features x stage, with depth accuracy wherever ground truth exists.

#include <string>
#include <vector>

#include "config.h"
#include "study/depth_truth.h"

namespace reefmesh {

// One pair of the study; paths resolved (relative to the list's folder).
struct StudyPair {
  std::string name;
  std::string left, right;  // images
  std::string calib;        // stereo calibration; "" = matches only (F-RANSAC filters)
  GroundTruthKind gt_kind = GroundTruthKind::kNone;
  std::string gt;       // disparity or depth map, or the synthetic dive folder
  double gt_scale = 1;  // disparity divisor, depth multiplier, or the synthetic left frame
};

// Reads LIST.csv: a header naming the columns name, left, right (required) and calib, gt,
// gt_kind, gt_scale (optional), then a pair per line. Checks everything that can be checked
// without the work (columns, missing cells and files, kinds, scales, calibrations, synthetic
// frames) and throws one InputError listing every problem with its line.
std::vector<StudyPair> ReadStudyList(const std::string& list_path);

// Pairs in a folder and its direct subfolders: <name>_L.* / <name>_R.*, <name>_left.* /
// <name>_right.*, imL / imR or im0 / im1 (named after their folder), with calib.yaml beside them
// when it exists. No ground truth. InputError when nothing is found or a side is missing.
std::vector<StudyPair> FindStudyPairs(const std::string& folder);

// The axes of the grid and their names.
inline const std::vector<std::string> kStudyEnhancements = {
    "none", "he", "stretch", "clahe-uniform", "clahe-exponential", "clahe-rayleigh"};
inline const std::vector<std::string> kStudyFeatures = {"sift", "orb", "akaze", "brisk"};
inline const std::vector<std::string> kStudyStages = {"matched", "outlier_rule", "filters"};

struct StudyCommandArgs {
  std::string pairs;    // LIST.csv or a folder
  std::string out_dir;  // output folder (created)
  std::vector<std::string>
      enhancements;                   // subset of kStudyEnhancements, in that order; empty = all
  std::vector<std::string> features;  // subset of kStudyFeatures; empty = all
  std::vector<std::string> stages;    // subset of kStudyStages; empty = all
  int threads = 0;                    // worker threads; 0 = all cores
};

// One row of results.csv: a pair x enhancement x features x stage.
struct StudyRow {
  std::string pair, enhancement, features, stage;
  bool failed = false;
  std::string reason;  // why it failed
  int keypoints_left = 0, keypoints_right = 0;
  int matches = 0;         // matches remaining after this stage
  bool has_truth = false;  // the pair has ground truth and a calibration
  DepthAccuracy accuracy;  // of the stage's points (triangulated matches)
};

// Writes results.csv, table1.md, table2.md and report.html into args.out_dir. Pairs that cannot
// be read or processed get failed rows with the reason; the others complete. Throws InputError
// for a bad list or axis value before any work starts.
std::vector<StudyRow> RunStudyCommand(const StudyCommandArgs& args, const Config& config);

// The outputs, from the rows (also used by tests).
std::string StudyResultsCsv(const std::vector<StudyRow>& rows);
std::string StudyTable1Markdown(const std::vector<StudyRow>& rows);
std::string StudyTable2Markdown(const std::vector<StudyRow>& rows);
std::string StudyReportHtml(const std::vector<StudyRow>& rows, const std::string& title);

}  // namespace reefmesh
