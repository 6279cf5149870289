#include "batch/card_scan.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <set>
#include <system_error>
#include <tuple>

#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

bool AllDigits(const std::string& s, size_t pos, size_t n) {
  if (pos + n > s.size()) return false;
  for (size_t i = pos; i < pos + n; ++i) {
    if (!std::isdigit(static_cast<unsigned char>(s[i]))) return false;
  }
  return true;
}

int Digits(const std::string& s, size_t pos, size_t n) { return std::stoi(s.substr(pos, n)); }

bool Contains(const std::vector<std::string>& list, const std::string& s) {
  return std::find(list.begin(), list.end(), s) != list.end();
}

// "dive2" < "dive10": runs of digits compare by value.
bool NaturalLess(const std::string& a, const std::string& b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const bool da = std::isdigit(static_cast<unsigned char>(a[i]));
    const bool db = std::isdigit(static_cast<unsigned char>(b[j]));
    if (da && db) {
      size_t ie = i, je = j;
      while (ie < a.size() && std::isdigit(static_cast<unsigned char>(a[ie]))) ++ie;
      while (je < b.size() && std::isdigit(static_cast<unsigned char>(b[je]))) ++je;
      std::string na = a.substr(i, ie - i), nb = b.substr(j, je - j);
      na.erase(0, std::min(na.find_first_not_of('0'), na.size()));
      nb.erase(0, std::min(nb.find_first_not_of('0'), nb.size()));
      if (na.size() != nb.size()) return na.size() < nb.size();
      if (na != nb) return na < nb;
      i = ie;
      j = je;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if (a.size() - i != b.size() - j) return a.size() - i < b.size() - j;
  return a < b;
}

// Suffixes that mark a side-named file's camera ("dive1_L.mp4", "dive1-right.mp4").
struct SideSuffix {
  const char* suffix;
  CameraSide side;
};
constexpr SideSuffix kSideSuffixes[] = {
    {"_left", CameraSide::kLeft},   {"_right", CameraSide::kRight}, {"-left", CameraSide::kLeft},
    {"-right", CameraSide::kRight}, {"_l", CameraSide::kLeft},      {"_r", CameraSide::kRight},
    {"-l", CameraSide::kLeft},      {"-r", CameraSide::kRight}};

// Files that belong to a dive folder and are not inputs of a run: a synthetic dive's ground
// truth and by-products (docs/dive_format.md). Calibration files are known too.
const std::vector<std::string>& KnownCompanionFiles() {
  static const std::vector<std::string> names = {
      "gt_poses.csv",           "gt_poses_right.csv", "offset_frames.txt",
      "blur_frames.csv",        "gt_height.f32",      "gt_surface.ply",
      "gt_trajectory_left.txt", "scene.yaml",         "render_stats.json"};
  return names;
}

// Files in a folder that mark it as a reefmesh output folder (not a card).
constexpr const char* kOutputMarkers[] = {"run.json", "batch_dive.json"};

const char* SideName(CameraSide side) { return side == CameraSide::kLeft ? "left" : "right"; }

std::string NonVideoReason(const std::string& file_name) {
  const std::string ext = Lower(fs::path(file_name).extension().string());
  if (ext == ".lrv") return "GoPro low-resolution proxy (.LRV): not used";
  if (ext == ".thm") return "GoPro thumbnail (.THM): not used";
  return "not a video (video extensions: .mp4 .mov .avi .mkv .m4v)";
}

struct Recording {
  CameraFileName name;                            // of its first chapter
  std::map<int, std::vector<fs::path>> chapters;  // chapter -> files (more than one: duplicates)
};

bool RecordingLess(const Recording& a, const Recording& b) {
  if (a.name.scheme != b.name.scheme) return a.name.scheme < b.name.scheme;
  if (a.name.order != b.name.order) return a.name.order < b.name.order;
  return NaturalLess(a.name.recording, b.name.recording);
}

class Scanner {
 public:
  Scanner(fs::path root, const std::vector<fs::path>& ignore) : root_(std::move(root)) {
    for (const fs::path& p : ignore) ignore_.insert(fs::absolute(p).lexically_normal());
  }

  Manifest Run() {
    ScanFolder(root_);
    MakeNamesUnique();
    return std::move(manifest_);
  }

 private:
  struct Listing {
    std::vector<fs::path> dirs, files;
  };

  void Unmatched(const fs::path& path, std::string reason) {
    manifest_.unmatched.push_back({path, std::move(reason)});
  }

  std::string Rel(const fs::path& p) const {
    const fs::path rel = p.lexically_relative(root_);
    return rel.empty() || rel == "." ? root_.filename().string() : rel.generic_string();
  }

  bool Ignored(const fs::path& p) const { return ignore_.count(p.lexically_normal()) > 0; }

  // Sorted entries of `folder`; hidden entries, folder symlinks and unreadable folders are
  // listed as unmatched here.
  Listing List(const fs::path& folder) {
    Listing l;
    std::error_code ec;
    fs::directory_iterator it(folder, ec);
    if (ec) {
      Unmatched(folder, "cannot read folder: " + ec.message());
      return l;
    }
    std::vector<fs::directory_entry> entries;
    for (; it != fs::directory_iterator(); it.increment(ec)) {
      if (ec) break;
      entries.push_back(*it);
    }
    if (ec) Unmatched(folder, "cannot read folder: " + ec.message());
    std::sort(entries.begin(), entries.end(), [](const auto& a, const auto& b) {
      return NaturalLess(a.path().filename().string(), b.path().filename().string());
    });
    for (const fs::directory_entry& e : entries) {
      const std::string name = e.path().filename().string();
      if (Ignored(e.path())) continue;
      std::error_code sec;
      const bool is_dir = e.is_directory(sec);
      if (!name.empty() && name[0] == '.') {
        Unmatched(e.path(), is_dir ? "hidden folder: not scanned" : "hidden file: not used");
      } else if (is_dir && e.is_symlink(sec)) {
        Unmatched(e.path(), "symbolic link to a folder: not followed");
      } else if (is_dir) {
        l.dirs.push_back(e.path());
      } else if (e.is_regular_file(sec)) {
        l.files.push_back(e.path());
      } else {
        Unmatched(e.path(), "not a regular file or folder");
      }
    }
    return l;
  }

  static bool HasFile(const Listing& l, const std::string& name) {
    for (const fs::path& f : l.files) {
      if (f.filename() == name) return true;
    }
    return false;
  }

  static bool IsKnownCompanion(const std::string& file_name) {
    const std::string lower = Lower(file_name);
    return Contains(CalibrationFileNames(), lower) || Contains(KnownCompanionFiles(), lower);
  }

  // Every file below `dir` as unmatched with `reason`.
  void AllUnmatched(const fs::path& dir, const std::string& reason) {
    const Listing l = List(dir);
    for (const fs::path& f : l.files) Unmatched(f, reason);
    for (const fs::path& d : l.dirs) AllUnmatched(d, reason);
  }

  void ScanFolder(const fs::path& folder) {
    const Listing l = List(folder);
    for (const char* marker : kOutputMarkers) {
      if (HasFile(l, marker)) {
        Unmatched(folder,
                  std::string("a reefmesh output folder (has ") + marker + "): not scanned");
        return;
      }
    }
    // Camera subfolders: the first left and right ones (natural order) make the dive.
    std::optional<fs::path> left_dir, right_dir;
    std::vector<fs::path> other_dirs;
    for (const fs::path& d : l.dirs) {
      const std::string name = Lower(d.filename().string());
      if (Contains(LeftCameraFolderNames(), name)) {
        if (left_dir)
          Unmatched(d, "second left camera folder beside " + left_dir->filename().string() +
                           ": not used");
        else
          left_dir = d;
      } else if (Contains(RightCameraFolderNames(), name)) {
        if (right_dir)
          Unmatched(d, "second right camera folder beside " + right_dir->filename().string() +
                           ": not used");
        else
          right_dir = d;
      } else {
        other_dirs.push_back(d);
      }
    }
    if (left_dir && right_dir) {
      CameraFolderDives(folder, *left_dir, *right_dir);
    } else if (left_dir || right_dir) {
      const fs::path& d = left_dir ? *left_dir : *right_dir;
      AllUnmatched(d, std::string(left_dir ? "left" : "right") + " camera folder " + Rel(d) +
                          " has no " + (left_dir ? "right" : "left") + " camera folder beside it");
    }
    SideNamedDives(folder, l);
    for (const fs::path& d : other_dirs) ScanFolder(d);
  }

  // Videos below a camera folder (any depth: a card's DCIM/100GOPRO/ copied as it is).
  void CollectVideos(const fs::path& dir, std::vector<fs::path>& videos) {
    const Listing l = List(dir);
    for (const fs::path& f : l.files) {
      const std::string name = f.filename().string();
      if (HasVideoExtension(name)) {
        videos.push_back(f);
      } else if (!IsKnownCompanion(name)) {
        Unmatched(f, NonVideoReason(name));
      }
    }
    for (const fs::path& d : l.dirs) CollectVideos(d, videos);
  }

  // Groups one camera's videos into recordings, in recording order.
  std::vector<Recording> Recordings(const std::vector<fs::path>& videos, CameraSide side) {
    std::map<std::pair<NamingScheme, std::string>, Recording> by_id;
    for (const fs::path& v : videos) {
      const std::optional<CameraFileName> name = ParseCameraFileName(v.filename().string());
      if (!name) continue;  // not reached: CollectVideos keeps videos only
      if (name->side != CameraSide::kUnknown && name->side != side) {
        Unmatched(v, std::string("named as a ") + SideName(name->side) +
                         " camera file but in the " + SideName(side) + " camera folder");
        continue;
      }
      Recording& r = by_id[{name->scheme, name->recording}];
      if (r.chapters.empty()) r.name = *name;
      r.chapters[name->chapter].push_back(v);
    }
    std::vector<Recording> out;
    for (auto& [id, r] : by_id) out.push_back(std::move(r));
    std::sort(out.begin(), out.end(), RecordingLess);
    return out;
  }

  // A recording's chapters in order up to the first gap; the rest (and duplicates) unmatched.
  std::vector<fs::path> JoinChapters(const Recording& r, CameraSide side,
                                     std::vector<std::string>& warnings) {
    std::vector<fs::path> joined;
    const std::string label = std::string(SideName(side)) + " recording " + r.name.recording;
    int expected = r.chapters.begin()->first;
    if (expected != 1) {
      warnings.push_back(label + ": chapter 1 is missing; the recording starts at chapter " +
                         std::to_string(expected));
    }
    bool gap = false;
    for (const auto& [chapter, files] : r.chapters) {
      if (!gap && chapter != expected) {
        gap = true;
        warnings.push_back(label + ": chapter " + std::to_string(expected) +
                           " is missing; chapters from " + std::to_string(chapter) +
                           " on are not used");
      }
      for (size_t i = 0; i < files.size(); ++i) {
        if (gap) {
          Unmatched(files[i], label + ": chapter " + std::to_string(chapter) +
                                  " comes after a missing chapter " + std::to_string(expected));
        } else if (i > 0) {
          Unmatched(files[i], label + ": duplicate of chapter " + std::to_string(chapter) + " (" +
                                  Rel(files[0]) + ")");
        } else {
          joined.push_back(files[i]);
        }
      }
      if (!gap) ++expected;
    }
    return joined;
  }

  // The name parts of a dive in `folder`: the folder below the root, then `extra`.
  std::string DiveName(const fs::path& folder, const std::string& extra) const {
    std::vector<std::string> parts;
    for (const fs::path& part : folder.lexically_relative(root_)) {
      if (part != "." && !part.empty()) parts.push_back(part.string());
    }
    if (!extra.empty()) parts.push_back(extra);
    std::string name;
    for (const std::string& part : parts) {
      if (!name.empty()) name.push_back('_');
      name.append(part);
    }
    if (name.empty()) name = root_.filename().string();
    return SanitizeDiveName(name);
  }

  void AddDive(const fs::path& folder, DiveEntry d) {
    d.calib = FindCalibration(folder, root_);
    if (d.calib.empty()) {
      std::string names;
      for (const std::string& n : CalibrationFileNames()) {
        if (!names.empty()) names += ", ";
        names += n;
      }
      d.warnings.push_back("no calibration (" + names + ") in " + Rel(folder) +
                           " or a parent folder up to the scan root: add calib: before batch run");
    }
    std::error_code ec;
    if (fs::is_regular_file(folder / kSyntheticDiveMarker, ec)) d.gt = folder;
    manifest_.dives.push_back(std::move(d));
  }

  void CameraFolderDives(const fs::path& folder, const fs::path& left_dir,
                         const fs::path& right_dir) {
    std::vector<fs::path> left_videos, right_videos;
    CollectVideos(left_dir, left_videos);
    CollectVideos(right_dir, right_videos);
    const std::vector<Recording> left = Recordings(left_videos, CameraSide::kLeft);
    const std::vector<Recording> right = Recordings(right_videos, CameraSide::kRight);
    const size_t pairs = std::min(left.size(), right.size());
    const std::string counts = "the left camera has " + std::to_string(left.size()) +
                               " recordings, the right " + std::to_string(right.size());
    for (size_t k = pairs; k < left.size() || k < right.size(); ++k) {
      const bool is_left = k < left.size();
      const Recording& r = is_left ? left[k] : right[k];
      for (const auto& [chapter, files] : r.chapters) {
        for (const fs::path& f : files) {
          Unmatched(f, counts + " (paired in recording order): " + (is_left ? "left" : "right") +
                           " recording " + r.name.recording + " has no partner");
        }
      }
    }
    for (size_t k = 0; k < pairs; ++k) {
      DiveEntry d;
      d.name = DiveName(folder, pairs == 1 && left.size() == 1 && right.size() == 1
                                    ? ""
                                    : left[k].name.recording);
      d.left = JoinChapters(left[k], CameraSide::kLeft, d.warnings);
      d.right = JoinChapters(right[k], CameraSide::kRight, d.warnings);
      if (left.size() != right.size()) {
        d.warnings.push_back(counts + ": recordings are paired in order (left " +
                             left[k].name.recording + " with right " + right[k].name.recording +
                             "); check the pairing");
      }
      AddDive(folder, std::move(d));
    }
  }

  // left.mp4 + right.mp4 and <dive>_L.mp4 + <dive>_R.mp4 in `folder`; other files unmatched.
  void SideNamedDives(const fs::path& folder, const Listing& l) {
    // dive part -> side -> files, in natural order of the dive part.
    std::map<std::string, std::map<CameraSide, std::vector<fs::path>>> by_dive;
    std::vector<std::string> order;
    for (const fs::path& f : l.files) {
      const std::string name = f.filename().string();
      const std::optional<CameraFileName> parsed = ParseCameraFileName(name);
      if (!parsed) {
        if (!IsKnownCompanion(name)) Unmatched(f, NonVideoReason(name));
        continue;
      }
      if (parsed->side == CameraSide::kUnknown) {
        Unmatched(f,
                  "video outside a camera folder (left/, right/, ...) and not named left.*, "
                  "right.*, <dive>_L.*, <dive>_R.*: cannot tell which camera recorded it");
        continue;
      }
      if (!by_dive.count(parsed->recording)) order.push_back(parsed->recording);
      by_dive[parsed->recording][parsed->side].push_back(f);
    }
    std::sort(order.begin(), order.end(), NaturalLess);
    for (const std::string& dive : order) {
      auto& sides = by_dive[dive];
      const std::vector<fs::path>& left = sides[CameraSide::kLeft];
      const std::vector<fs::path>& right = sides[CameraSide::kRight];
      const std::string label = dive.empty() ? "left.*/right.*" : "dive '" + dive + "'";
      if (left.size() == 1 && right.size() == 1) {
        DiveEntry d;
        d.name = DiveName(folder, dive);
        d.left = left;
        d.right = right;
        AddDive(folder, std::move(d));
        continue;
      }
      for (const CameraSide side : {CameraSide::kLeft, CameraSide::kRight}) {
        const std::vector<fs::path>& mine = sides[side];
        const std::vector<fs::path>& other =
            sides[side == CameraSide::kLeft ? CameraSide::kRight : CameraSide::kLeft];
        for (const fs::path& f : mine) {
          if (mine.size() > 1) {
            Unmatched(f, std::to_string(mine.size()) + " " + SideName(side) + " videos for " +
                             label + ": keep one, or use left/ and right/ camera folders");
          } else if (other.empty()) {
            Unmatched(f, std::string("no ") + (side == CameraSide::kLeft ? "right" : "left") +
                             " video for " + label);
          } else {
            Unmatched(f, std::to_string(other.size()) + " " +
                             (side == CameraSide::kLeft ? "right" : "left") + " videos for " +
                             label + ": cannot pair");
          }
        }
      }
    }
  }

  void MakeNamesUnique() {
    std::set<std::string> used;
    for (DiveEntry& d : manifest_.dives) {
      if (used.insert(d.name).second) continue;
      const std::string wanted = d.name;
      for (int k = 2; !used.insert(d.name).second; ++k) d.name = wanted + "_" + std::to_string(k);
      d.warnings.push_back("name " + wanted + " was taken by another dive: renamed " + d.name);
    }
  }

  fs::path root_;
  std::set<fs::path> ignore_;
  Manifest manifest_;
};

}  // namespace

const std::vector<std::string>& VideoExtensions() {
  static const std::vector<std::string> exts = {".mp4", ".mov", ".avi", ".mkv", ".m4v"};
  return exts;
}

bool HasVideoExtension(const std::string& file_name) {
  return Contains(VideoExtensions(), Lower(fs::path(file_name).extension().string()));
}

std::optional<CameraFileName> ParseCameraFileName(const std::string& file_name) {
  if (!HasVideoExtension(file_name)) return std::nullopt;
  const std::string stem = fs::path(file_name).stem().string();
  const std::string up = [&] {
    std::string s = stem;
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::toupper(c); });
    return s;
  }();
  CameraFileName n;
  // GoPro HERO5 and later: GX (HEVC) or GH (H.264), 2-digit chapter, 4-digit recording number.
  if (up.size() == 8 && (up.rfind("GX", 0) == 0 || up.rfind("GH", 0) == 0) && AllDigits(up, 2, 6) &&
      Digits(up, 2, 2) >= 1) {
    n.scheme = NamingScheme::kGoPro;
    n.chapter = Digits(up, 2, 2);
    n.recording = up.substr(4, 4);
    n.order = Digits(up, 4, 4);
    return n;
  }
  // Older GoPro: GOPR0123 is chapter 1, GP010123 chapter 2, GP020123 chapter 3.
  if (up.size() == 8 && up.rfind("GOPR", 0) == 0 && AllDigits(up, 4, 4)) {
    n.scheme = NamingScheme::kGoPro;
    n.recording = up.substr(4, 4);
    n.order = Digits(up, 4, 4);
    return n;
  }
  if (up.size() == 8 && up.rfind("GP", 0) == 0 && AllDigits(up, 2, 6) && Digits(up, 2, 2) >= 1) {
    n.scheme = NamingScheme::kGoPro;
    n.chapter = Digits(up, 2, 2) + 1;
    n.recording = up.substr(4, 4);
    n.order = Digits(up, 4, 4);
    return n;
  }
  // Olympus TG/Tough: P, month 1-9 or A-C (October-December), 2-digit day, 4-digit number.
  if (up.size() == 8 && up[0] == 'P' && AllDigits(up, 2, 6)) {
    const char m = up[1];
    const int month = (m >= '1' && m <= '9')   ? m - '0'
                      : (m >= 'A' && m <= 'C') ? 10 + (m - 'A')
                                               : 0;
    const int day = Digits(up, 2, 2);
    if (month > 0 && day >= 1 && day <= 31) {
      constexpr int64_t kNumbersPerDay = 10000;  // 4-digit file number
      constexpr int64_t kDaysPerMonth = 100;     // 2-digit day
      n.scheme = NamingScheme::kOlympus;
      n.recording = up;
      n.order = (month * kDaysPerMonth + day) * kNumbersPerDay + Digits(up, 4, 4);
      return n;
    }
  }
  const std::string lower = Lower(stem);
  if (lower == "left" || lower == "right") {
    n.scheme = NamingScheme::kSideNamed;
    n.side = lower == "left" ? CameraSide::kLeft : CameraSide::kRight;
    return n;
  }
  for (const SideSuffix& s : kSideSuffixes) {
    const std::string suffix = s.suffix;
    if (lower.size() > suffix.size() &&
        lower.compare(lower.size() - suffix.size(), suffix.size(), suffix) == 0) {
      n.scheme = NamingScheme::kSideNamed;
      n.side = s.side;
      n.recording = stem.substr(0, stem.size() - suffix.size());
      return n;
    }
  }
  n.scheme = NamingScheme::kOther;
  n.recording = stem;
  return n;
}

const std::vector<std::string>& LeftCameraFolderNames() {
  static const std::vector<std::string> names = {"left",     "l",           "cam_left",
                                                 "left_cam", "camera_left", "left_camera",
                                                 "cam_l",    "cam-left",    "left-cam"};
  return names;
}

const std::vector<std::string>& RightCameraFolderNames() {
  static const std::vector<std::string> names = {
      "right",        "r",     "cam_right", "right_cam", "camera_right",
      "right_camera", "cam_r", "cam-right", "right-cam"};
  return names;
}

const std::vector<std::string>& CalibrationFileNames() {
  static const std::vector<std::string> names = {"calib.yaml",      "calib.yml", "calibration.yaml",
                                                 "calibration.yml", "calib.xml", "calibration.xml"};
  return names;
}

fs::path FindCalibration(const fs::path& folder, const fs::path& root) {
  const fs::path top = fs::absolute(root).lexically_normal();
  fs::path dir = fs::absolute(folder).lexically_normal();
  while (true) {
    std::map<std::string, fs::path> by_lower_name;
    std::error_code ec;
    for (fs::directory_iterator it(dir, ec); !ec && it != fs::directory_iterator();
         it.increment(ec)) {
      std::error_code fec;
      if (it->is_regular_file(fec))
        by_lower_name.emplace(Lower(it->path().filename().string()), it->path());
    }
    for (const std::string& name : CalibrationFileNames()) {
      auto found = by_lower_name.find(name);
      if (found != by_lower_name.end()) return found->second;
    }
    const fs::path rel = dir.lexically_relative(top);
    if (rel.empty() || rel == "." || *rel.begin() == ".." || !dir.has_parent_path() ||
        dir.parent_path() == dir) {
      return {};
    }
    dir = dir.parent_path();
  }
}

Manifest ScanCard(const fs::path& root, const std::vector<fs::path>& ignore) {
  fs::path top = fs::absolute(root).lexically_normal();
  if (!top.has_filename() && top.has_parent_path() && top != top.root_path())
    top = top.parent_path();
  std::error_code ec;
  if (!fs::is_directory(top, ec)) throw InputError(root.string() + ": not a folder");
  return Scanner(top, ignore).Run();
}

}  // namespace reefmesh
