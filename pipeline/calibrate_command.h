#pragma once
// `reefmesh calibrate`: stereo calibration of the camera rig from chessboard views (two image
// folders paired by sorted name, or two videos), or import of a MATLAB stereoParameters struct.
//
// Output: the calibration file (io/calibration.h keys, plus the run's metadata and per-view
// errors as extra keys that ReadStereoCalibration ignores) and, with a report directory,
// report.json and report.html. Options file layout: docs/calibration.md.

#include <string>
#include <vector>

#include "calib/chessboard.h"
#include "calib/report.h"
#include "calib/stereo_calibrate.h"
#include "calib/view_selection.h"
#include "geometry/stereo_rig.h"
#include "sync/sync.h"
#include "util/status.h"

namespace reefmesh {

struct CalibrateVideoOptions {
  // Camera offset in frames: right frame j shows the instant of left frame j + offset_frames
  // (right frame j = left frame j + N, the convention of src/sync and `reefmesh run --offset`).
  int offset_frames = 0;
  // Find offset_frames from the two videos' audio (GCC-PHAT, as `reefmesh run` does) when both
  // have audio; --offset turns this off. A calibration does not exist yet, so there is no visual
  // fallback: videos without audio keep offset_frames.
  bool audio_sync = true;
  // Audio synchronisation settings (the `sync` section of `reefmesh run`; method is not used).
  SyncOptions sync;
  // Look for the board in every frame_step-th stereo frame (detection is the slow part).
  int frame_step = 5;
  // How the views are picked among the frames where the board was found.
  ViewSelectionOptions selection;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("offset_frames", offset_frames);
    v("audio_sync", audio_sync);
    v("sync", sync);
    v("frame_step", frame_step);
    v("selection", selection);
  }
};

struct CalibrateOptions {
  // The chessboard: inner corners (columns first) and square size.
  BoardOptions board;
  // Corner detection.
  CornerOptions corners;
  // Per-camera and stereo solves.
  SolverOptions solver;
  // Dropping views with far larger reprojection errors.
  OutlierOptions outliers;
  // Video input: camera offset and view selection.
  CalibrateVideoOptions video;
  // Rectification used for the row check and the rectified picture.
  RectificationOptions rectification;
  // report.html pictures and chart.
  ReportOptions report;

  Status Check() const;
  template <typename V>
  void Visit(V& v) {
    v("board", board);
    v("corners", corners);
    v("solver", solver);
    v("outliers", outliers);
    v("video", video);
    v("rectification", rectification);
    v("report", report);
  }
};

struct CalibrateCommandArgs {
  std::string left;        // folder, folder/pattern (left*.jpg) or video
  std::string right;       // same kind as left
  std::string out_path;    // calibration file (.yaml, .yml or .xml)
  std::string report_dir;  // empty: no report
};

struct CalibrateSummary {
  StereoCalibrationResult result;
  double mean_rectified_dy_px = 0;
  int inputs = 0;       // image pairs, or stereo frames examined
  int board_found = 0;  // of those, with the board found in both views
};

// Detects, calibrates and writes the outputs. Throws InputError for bad input (too few views
// with the board, naming the files; images of different size; unreadable inputs), ProcessingError
// when a write fails.
CalibrateSummary RunCalibrateCommand(const CalibrateCommandArgs& args,
                                     const CalibrateOptions& options);

struct ImportMatlabArgs {
  std::string mat_path;  // MAT-file holding toStruct(stereoParams)
  std::string variable;  // struct variable; empty: the only one with CameraParameters1
  std::string out_path;  // calibration file
};

// Converts a MATLAB calibration (io/mat_import.h) and writes it with WriteStereoCalibration.
StereoCalibration RunImportMatlabCommand(const ImportMatlabArgs& args);

}  // namespace reefmesh
