#pragma once
// Picks calibration views from the many frames of a video in which the board was found: sharp
// ones, spread over the image and over board poses (greedy farthest-point sampling in the space
// of BoardPoseSignature, starting from the sharpest view).

#include <vector>

#include "calib/chessboard.h"
#include "calib/stereo_calibrate.h"
#include "util/status.h"

namespace reefmesh {

struct ViewSelectionOptions {
  // Most views handed to the calibration.
  int max_views = 30;
  // Views whose board edges are wider than this in either camera (pixels, ChessboardEdgeWidthPx)
  // are too blurred to use.
  double max_edge_width_px = 3.5;
  // Weight of the board centre (x, y over the image size) in the pose distance.
  double position_weight = 1.0;
  // Weight of the board's apparent size in the pose distance.
  double size_weight = 1.0;
  // Weight of the two board tilts (log side ratios) in the pose distance.
  double tilt_weight = 1.0;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("max_views", max_views);
    v("max_edge_width_px", max_edge_width_px);
    v("position_weight", position_weight);
    v("size_weight", size_weight);
    v("tilt_weight", tilt_weight);
  }
};

struct ViewCandidate {
  StereoView view;
  double edge_width_px = 0;        // the larger of both cameras'
  BoardPoseSignature signature{};  // of the left camera's board
};

// Indices into `candidates` of the chosen views, in the order chosen. Candidates above
// max_edge_width_px are never chosen. Throws InputError for options that fail Check().
std::vector<size_t> SelectViews(const std::vector<ViewCandidate>& candidates,
                                const ViewSelectionOptions& options);

}  // namespace reefmesh
