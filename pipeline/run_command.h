#pragma once
// `reefmesh run`: a whole dive through one oneTBB flow graph.
//
//   source (serial: decode, sync, select; numbers every pair)
//     -> limiter_node (bounds pairs in flight, and so memory)
//     -> function_node, unlimited: ReconstructPair (enhance, features, match, filter, triangulate)
//     -> sequencer_node (restores pair order)
//     -> function_node, serial sink: writes the pair's outputs atomically, pairs.csv, progress;
//        releases the limiter
// A pair whose reconstruction fails travels on with its status; an exception cancels the graph
// and is rethrown from wait_for_all. Finished pairs are never recomputed on a rerun.

#include <optional>
#include <string>
#include <vector>

#include "config.h"
#include "io/video_reader.h"

namespace reefmesh {

struct RunCommandArgs {
  std::vector<std::string> left_chapters;   // left video, chapter files in order
  std::vector<std::string> right_chapters;  // right video
  std::string calib_path;                   // stereo calibration
  std::string out_dir;                      // output folder
  // --segment START:END, seconds on the left video's clock (end infinite: to the end of the
  // dive); the run covers [START, END + run.segment_overlap_s). Unset: the whole dive.
  std::optional<TimeSpan> segment;
};

// Parses a --segment value "START:END" or "START:" (seconds, START >= 0, END > START).
// InputError otherwise.
TimeSpan ParseSegmentSpec(const std::string& text);

enum class RunStatus { kComplete, kInterrupted };

// Runs the dive; resumes from out_dir when it holds finished pairs of the same inputs.
// Throws InputError for bad inputs, ProcessingError for failed writes.
RunStatus RunDive(const RunCommandArgs& args, const Config& config);

// `reefmesh extract`: the selected pairs as images (as recorded, or rectified) plus pairs.csv.
void ExtractPairs(const RunCommandArgs& args, const Config& config, bool rectified);

// Installs SIGINT/SIGTERM handlers that ask running dives to stop after the pairs in flight.
void InstallInterruptHandlers();

}  // namespace reefmesh
