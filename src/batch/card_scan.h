#pragma once
// Finds the dives on a disk of copied camera cards (`reefmesh batch scan`): camera file names,
// folder layouts, chapter joining, left/right pairing, the calibration that applies, and a list
// of everything not used with the reason. Plain functions over the file system; no videos are
// opened. docs/batch.md lists the layouts and naming schemes.

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "batch/manifest.h"

namespace reefmesh {

enum class CameraSide { kUnknown, kLeft, kRight };

enum class NamingScheme {
  kGoPro,      // GX010123.MP4 / GH010123.MP4 (HERO5+), GOPR0123.MP4 + GP010123.MP4 (older)
  kOlympus,    // PC130045.MOV: P, month 1-9/A-C, day, 4-digit number; one recording per file
  kSideNamed,  // left.mp4, right.mp4, <dive>_L.mp4, <dive>_right.mp4, ...
  kOther,      // any other video name: one recording per file
};

struct CameraFileName {
  NamingScheme scheme = NamingScheme::kOther;
  // Recording id: the 4-digit number of a GoPro recording ("0123"), the Olympus stem
  // ("PC130045"), the dive part of a side-named file ("" for left.mp4, "dive1" for
  // dive1_L.mp4), the stem otherwise.
  std::string recording;
  int chapter = 1;                         // 1-based chapter of the recording
  CameraSide side = CameraSide::kUnknown;  // from the name (side-named files only)
  // Orders recordings of one camera: GoPro by number, Olympus by month, day and number; the
  // others by recording id (natural order, "dive2" before "dive10").
  int64_t order = 0;
};

// File extensions read as videos (lower case; names are compared case-insensitively).
const std::vector<std::string>& VideoExtensions();
bool HasVideoExtension(const std::string& file_name);

// Parses a camera file name (the name only, no folder). nullopt when the extension is not a video
// one. Names that fit no scheme are kOther with their stem as recording.
std::optional<CameraFileName> ParseCameraFileName(const std::string& file_name);

// Folder names of a dive's camera subfolders (lower case, compared case-insensitively).
const std::vector<std::string>& LeftCameraFolderNames();
const std::vector<std::string>& RightCameraFolderNames();
// Calibration file names, in order of preference within one folder.
const std::vector<std::string>& CalibrationFileNames();
// The ground-truth marker of a synthetic dive folder (`reefmesh synth`).
constexpr const char* kSyntheticDiveMarker = "gt_poses.csv";

// The nearest calibration file in `folder` or any parent up to and including `root`, empty when
// none.
std::filesystem::path FindCalibration(const std::filesystem::path& folder,
                                      const std::filesystem::path& root);

// Scans `root` recursively. Every dive found becomes an entry (absolute paths, unique names);
// every other file or folder is listed in `unmatched` with a reason, except the known companions
// of a dive (calibration files, a synthetic dive's ground truth) and the files in `ignore` (the
// manifest being written). Throws InputError when root is not a readable folder.
Manifest ScanCard(const std::filesystem::path& root,
                  const std::vector<std::filesystem::path>& ignore = {});

}  // namespace reefmesh
