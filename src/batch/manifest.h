#pragma once
// The batch manifest (dives.yaml): which dives a night's batch reconstructs, written by
// `reefmesh batch scan`, edited by the user, read by `reefmesh batch run|summary`.
//
//   version: 1
//   dives:
//     - name: reefA_0123              # unique; the dive's output folder under --out
//       left: [reefA/left/GX010123.MP4, reefA/left/GX020123.MP4]   # chapters in order
//       right: [reefA/right/GX010456.MP4]
//       calib: reefA/calib.yaml       # optional here; a dive without one fails its pre-check
//       gt: synth/dive1               # optional: synthetic dive folder, scored by reefmesh eval
//       offset: 3                     # optional: right camera offset in frames (skips sync)
//       set: [select.max_pairs=20]    # optional: config overrides for this dive's run
//       warnings: [...]               # informational, from the scan
//   unmatched:
//     - {path: reefA/notes.txt, reason: not a video}
//
// Paths in the file are relative to the manifest's folder when they lie below it, else absolute
// (a relative path in the file is resolved against that folder); in memory they are absolute.
// docs/batch.md describes the format.

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace reefmesh {

constexpr int kManifestVersion = 1;

struct DiveEntry {
  std::string name;                          // unique; also the output folder name
  std::vector<std::filesystem::path> left;   // left camera chapters, in order
  std::vector<std::filesystem::path> right;  // right camera chapters, in order
  std::filesystem::path calib;               // stereo calibration; empty when none found
  std::filesystem::path gt;                  // synthetic dive folder with ground truth, or empty
  std::optional<int> offset_frames;          // right frame j = left frame j + offset
  std::vector<std::string> overrides;        // "key=value" config overrides for reefmesh run
  std::vector<std::string> warnings;         // what the scan noticed (not used by run)
};

struct UnmatchedEntry {
  std::filesystem::path path;  // a file or folder the scan did not use
  std::string reason;          // why
};

struct Manifest {
  std::filesystem::path base_dir;  // the folder relative paths were resolved against (ReadManifest)
  std::vector<DiveEntry> dives;
  std::vector<UnmatchedEntry> unmatched;
};

// True for a name usable as a dive's output folder: letters, digits, '.', '_', '-', not starting
// with '.', at most kMaxDiveNameLength characters.
bool IsValidDiveName(const std::string& name);
constexpr size_t kMaxDiveNameLength = 120;  // leaves room under NAME_MAX for suffixes

// Replaces every character IsValidDiveName does not allow by '_' (and a leading '.'); "dive" for
// an empty result.
std::string SanitizeDiveName(const std::string& text);

// The manifest as YAML text with paths relative to `base_dir` (the manifest's folder).
std::string ManifestToYaml(const Manifest& manifest, const std::filesystem::path& base_dir);

// Writes the manifest to `path` atomically, paths relative to path's folder.
void WriteManifest(const Manifest& manifest, const std::filesystem::path& path);

// Parses manifest text; relative paths are resolved against `base_dir`. `source` names the file
// in error messages. Throws InputError naming the source and the entry for malformed YAML, a
// wrong version, unknown keys, a missing or duplicate name, missing left/right, a bad offset or
// override.
Manifest ParseManifest(const std::string& text, const std::filesystem::path& base_dir,
                       const std::string& source);

// Reads and parses a manifest file (InputError when it cannot be read).
Manifest ReadManifest(const std::filesystem::path& path);

// The entry's inputs as JSON, paths relative to base_dir as in the file: left, right, calib, gt,
// offset, set (not name or warnings). What a dive's outputs were made from.
nlohmann::json DiveInputsJson(const DiveEntry& dive, const std::filesystem::path& base_dir);

// A hash (16 hex digits, FNV-1a 64) of DiveInputsJson: equal fingerprints, same inputs.
std::string DiveFingerprint(const DiveEntry& dive, const std::filesystem::path& base_dir);

// `path` relative to `base_dir` when it lies below it (generic '/' form), else absolute.
std::string RelativePathText(const std::filesystem::path& path,
                             const std::filesystem::path& base_dir);

}  // namespace reefmesh
