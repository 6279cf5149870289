#include "io/dive_gt.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include "io/calibration.h"
#include "util/atomic_file.h"
#include "util/status.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

constexpr int kGtPoseColumns = 18;  // left_frame, time_s, 16 matrix entries
constexpr int kTrajectoryColumnsWithFrame = 9;
constexpr int kTumColumns = 8;
// Smallest grid that has a cell to interpolate in.
constexpr int kMinGridSize = 2;

std::string Num(double value) {
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

std::string ReadWholeFile(const std::string& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(what + " not found: " + path);
  if (fs::is_directory(path, ec)) throw InputError(what + " is a directory: " + path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("cannot open " + what + " " + path);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::optional<double> ParseDouble(const std::string& token) {
  double value = 0;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data() + (token[0] == '+' ? 1 : 0), end, value);
  if (ec != std::errc() || ptr != end || !std::isfinite(value)) return std::nullopt;
  return value;
}

bool IsIntegerLiteral(const std::string& token) {
  size_t start = (token[0] == '+' || token[0] == '-') ? 1 : 0;
  if (start == token.size()) return false;
  return std::all_of(token.begin() + start, token.end(),
                     [](unsigned char c) { return std::isdigit(c); });
}

std::optional<int> ParseInt(const std::string& token) {
  if (!IsIntegerLiteral(token)) return std::nullopt;
  int value = 0;
  const char* end = token.data() + token.size();
  auto [ptr, ec] = std::from_chars(token.data() + (token[0] == '+' ? 1 : 0), end, value);
  if (ec != std::errc() || ptr != end) return std::nullopt;
  return value;
}

std::vector<std::string> Split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string field;
  std::istringstream in(line);
  while (std::getline(in, field, sep)) {
    const size_t a = field.find_first_not_of(" \t\r");
    const size_t b = field.find_last_not_of(" \t\r");
    out.push_back(a == std::string::npos ? "" : field.substr(a, b - a + 1));
  }
  if (!line.empty() && line.back() == sep) out.push_back("");
  return out;
}

std::vector<std::string> SplitWhitespace(const std::string& line) {
  std::vector<std::string> out;
  std::istringstream in(line);
  std::string token;
  while (in >> token) out.push_back(token);
  return out;
}

// Checks the 3x3 block is a rotation and the bottom row is 0 0 0 1.
std::string PoseProblem(const cv::Matx44d& T) {
  if (T(3, 0) != 0 || T(3, 1) != 0 || T(3, 2) != 0 || T(3, 3) != 1) {
    return "bottom row = [" + Num(T(3, 0)) + ", " + Num(T(3, 1)) + ", " + Num(T(3, 2)) + ", " +
           Num(T(3, 3)) + "]: must be [0, 0, 0, 1]";
  }
  const cv::Matx33d R = T.get_minor<3, 3>(0, 0);
  const cv::Matx33d error = R.t() * R - cv::Matx33d::eye();
  double max_error = 0;
  for (double e : error.val) max_error = std::max(max_error, std::abs(e));
  if (max_error > kRotationTolerance) {
    return "max |R^T R - I| = " + Num(max_error) + ": must be <= " + Num(kRotationTolerance) +
           " (not a rotation)";
  }
  if (!(cv::determinant(R) > 0)) return "det R = " + Num(cv::determinant(R)) + ": must be +1";
  return "";
}

template <typename T>
T RequiredScalar(const YAML::Node& map, const char* key, const std::string& where) {
  const YAML::Node n = map[key];
  if (!n) throw InputError(where + ": height_grid." + key + ": missing key");
  try {
    return n.as<T>();
  } catch (const YAML::Exception&) {
    throw InputError(where + ": height_grid." + key + " = " + (n.IsScalar() ? n.Scalar() : "?") +
                     ": wrong type");
  }
}

}  // namespace

cv::Matx33d RotationFromQuaternion(double qx, double qy, double qz, double qw) {
  const double n = std::sqrt(qx * qx + qy * qy + qz * qz + qw * qw);
  const double x = qx / n, y = qy / n, z = qz / n, w = qw / n;
  return cv::Matx33d(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w),
                     2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w),
                     2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y));
}

cv::Vec4d QuaternionFromRotation(const cv::Matx33d& R) {
  // Shepperd: divide by the largest of the four candidates for numerical stability.
  const double trace = R(0, 0) + R(1, 1) + R(2, 2);
  double x, y, z, w;
  if (trace >= R(0, 0) && trace >= R(1, 1) && trace >= R(2, 2)) {
    const double s = 2 * std::sqrt(1 + trace);
    w = s / 4;
    x = (R(2, 1) - R(1, 2)) / s;
    y = (R(0, 2) - R(2, 0)) / s;
    z = (R(1, 0) - R(0, 1)) / s;
  } else if (R(0, 0) >= R(1, 1) && R(0, 0) >= R(2, 2)) {
    const double s = 2 * std::sqrt(1 + R(0, 0) - R(1, 1) - R(2, 2));
    x = s / 4;
    w = (R(2, 1) - R(1, 2)) / s;
    y = (R(0, 1) + R(1, 0)) / s;
    z = (R(0, 2) + R(2, 0)) / s;
  } else if (R(1, 1) >= R(2, 2)) {
    const double s = 2 * std::sqrt(1 + R(1, 1) - R(0, 0) - R(2, 2));
    y = s / 4;
    w = (R(0, 2) - R(2, 0)) / s;
    x = (R(0, 1) + R(1, 0)) / s;
    z = (R(1, 2) + R(2, 1)) / s;
  } else {
    const double s = 2 * std::sqrt(1 + R(2, 2) - R(0, 0) - R(1, 1));
    z = s / 4;
    w = (R(1, 0) - R(0, 1)) / s;
    x = (R(0, 2) + R(2, 0)) / s;
    y = (R(1, 2) + R(2, 1)) / s;
  }
  const double sign = w < 0 ? -1 : 1;
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  return cv::Vec4d(x, y, z, w) * (sign / n);
}

HeightGrid ReadHeightGrid(const std::string& scene_yaml_path) {
  const std::string text = ReadWholeFile(scene_yaml_path, "scene file");
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError("cannot parse scene file " + scene_yaml_path + ": " + e.what());
  }
  const YAML::Node hg = root.IsMap() ? root["height_grid"] : YAML::Node();
  if (!hg || !hg.IsMap()) {
    throw InputError(scene_yaml_path + ": height_grid: missing key (expected a mapping)");
  }
  HeightGrid grid;
  const std::string file = RequiredScalar<std::string>(hg, "file", scene_yaml_path);
  grid.rows = RequiredScalar<int>(hg, "rows", scene_yaml_path);
  grid.cols = RequiredScalar<int>(hg, "cols", scene_yaml_path);
  grid.origin_x_m = RequiredScalar<double>(hg, "origin_x_m", scene_yaml_path);
  grid.origin_y_m = RequiredScalar<double>(hg, "origin_y_m", scene_yaml_path);
  grid.spacing_m = RequiredScalar<double>(hg, "spacing_m", scene_yaml_path);
  const std::string where = scene_yaml_path + ": height_grid.";
  if (grid.rows < kMinGridSize) {
    throw InputError(where + "rows = " + std::to_string(grid.rows) + ": must be >= 2");
  }
  if (grid.cols < kMinGridSize) {
    throw InputError(where + "cols = " + std::to_string(grid.cols) + ": must be >= 2");
  }
  if (!std::isfinite(grid.origin_x_m) || !std::isfinite(grid.origin_y_m)) {
    throw InputError(where + "origin_x_m / origin_y_m: must be finite");
  }
  if (!(grid.spacing_m > 0) || !std::isfinite(grid.spacing_m)) {
    throw InputError(where + "spacing_m = " + Num(grid.spacing_m) + ": must be finite and > 0");
  }

  const fs::path data_path = fs::path(scene_yaml_path).parent_path() / file;
  const std::string data = ReadWholeFile(data_path.string(), "height grid file");
  const size_t count = static_cast<size_t>(grid.rows) * grid.cols;
  if (data.size() != count * sizeof(float)) {
    throw InputError("height grid file " + data_path.string() + ": " + std::to_string(data.size()) +
                     " bytes, expected rows * cols * 4 = " + std::to_string(count * sizeof(float)));
  }
  grid.height_m.resize(count);
  std::memcpy(grid.height_m.data(), data.data(), data.size());
  if constexpr (std::endian::native == std::endian::big) {
    for (float& h : grid.height_m) {
      h = std::bit_cast<float>(__builtin_bswap32(std::bit_cast<uint32_t>(h)));
    }
  }
  for (size_t i = 0; i < count; ++i) {
    if (!std::isfinite(grid.height_m[i])) {
      throw InputError("height grid file " + data_path.string() + ": cell (" +
                       std::to_string(i / grid.cols) + ", " + std::to_string(i % grid.cols) +
                       ") = " + Num(grid.height_m[i]) + ": must be finite");
    }
  }
  return grid;
}

void WriteHeightGrid(const std::string& scene_yaml_path, const std::string& data_path,
                     const HeightGrid& grid) {
  if (grid.rows < kMinGridSize || grid.cols < kMinGridSize ||
      grid.height_m.size() != static_cast<size_t>(grid.rows) * grid.cols || !(grid.spacing_m > 0)) {
    throw InputError("cannot write height grid " + data_path +
                     ": need rows, cols >= 2, rows * cols heights and spacing_m > 0");
  }
  std::vector<float> le = grid.height_m;
  if constexpr (std::endian::native == std::endian::big) {
    for (float& h : le) h = std::bit_cast<float>(__builtin_bswap32(std::bit_cast<uint32_t>(h)));
  }
  WriteTextAtomically(
      data_path, std::string(reinterpret_cast<const char*>(le.data()), le.size() * sizeof(float)));
  const fs::path scene_dir = fs::absolute(scene_yaml_path).parent_path();
  const fs::path data_abs = fs::absolute(data_path);
  const std::string file =
      data_abs.parent_path() == scene_dir ? data_abs.filename().string() : data_abs.string();
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap << YAML::Key << "height_grid" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "file" << YAML::Value << file;
  out << YAML::Key << "rows" << YAML::Value << grid.rows;
  out << YAML::Key << "cols" << YAML::Value << grid.cols;
  out << YAML::Key << "origin_x_m" << YAML::Value << grid.origin_x_m;
  out << YAML::Key << "origin_y_m" << YAML::Value << grid.origin_y_m;
  out << YAML::Key << "spacing_m" << YAML::Value << grid.spacing_m;
  out << YAML::EndMap << YAML::EndMap;
  WriteTextAtomically(scene_yaml_path, std::string(out.c_str()) + "\n");
}

std::vector<GtPose> ReadGtPoses(const std::string& path) {
  std::istringstream in(ReadWholeFile(path, "ground-truth poses file"));
  std::string line;
  int line_number = 0;
  auto fail = [&](const std::string& message) -> InputError {
    return InputError(path + ":" + std::to_string(line_number) + ": " + message);
  };
  // Header.
  while (std::getline(in, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") != std::string::npos) break;
  }
  const std::vector<std::string> header = Split(line, ',');
  std::vector<std::string> expected = {"left_frame", "time_s"};
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) expected.push_back(std::string{'T', char('0' + r), char('0' + c)});
  }
  if (header != expected) {
    throw fail("expected the header left_frame,time_s,T00,T01,...,T33");
  }
  std::vector<GtPose> poses;
  std::set<int> frames;
  while (std::getline(in, line)) {
    ++line_number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const std::vector<std::string> fields = Split(line, ',');
    if (static_cast<int>(fields.size()) != kGtPoseColumns) {
      throw fail(std::to_string(fields.size()) + " columns, expected " +
                 std::to_string(kGtPoseColumns));
    }
    GtPose pose;
    const std::optional<int> frame = fields[0].empty() ? std::nullopt : ParseInt(fields[0]);
    if (!frame || *frame < 0)
      throw fail("left_frame = " + fields[0] + ": expected an integer >= 0");
    pose.left_frame = *frame;
    for (int i = 1; i < kGtPoseColumns; ++i) {
      const std::optional<double> v = fields[i].empty() ? std::nullopt : ParseDouble(fields[i]);
      if (!v) throw fail(expected[i] + " = " + fields[i] + ": expected a finite number");
      if (i == 1) {
        pose.time_s = *v;
      } else {
        pose.world_from_left.val[i - 2] = *v;
      }
    }
    if (const std::string problem = PoseProblem(pose.world_from_left); !problem.empty()) {
      throw fail("left_frame " + fields[0] + ": " + problem);
    }
    if (!frames.insert(pose.left_frame).second) {
      throw fail("left_frame " + fields[0] + " appears twice");
    }
    poses.push_back(pose);
  }
  if (poses.empty()) throw InputError(path + ": no poses");
  std::sort(poses.begin(), poses.end(),
            [](const GtPose& a, const GtPose& b) { return a.left_frame < b.left_frame; });
  return poses;
}

void WriteGtPoses(const std::string& path, const std::vector<GtPose>& poses) {
  std::ostringstream out;
  out.precision(17);
  out << "left_frame,time_s";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) out << ",T" << r << c;
  }
  out << "\n";
  for (const GtPose& p : poses) {
    out << p.left_frame << "," << p.time_s;
    for (double v : p.world_from_left.val) out << "," << v;
    out << "\n";
  }
  WriteTextAtomically(path, out.str());
}

std::vector<TrajectoryPose> ReadTrajectory(const std::string& path) {
  std::istringstream in(ReadWholeFile(path, "trajectory file"));
  std::string line;
  int line_number = 0;
  std::vector<TrajectoryPose> poses;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string where = path + ":" + std::to_string(line_number) + ": ";
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    const std::vector<std::string> tokens = SplitWhitespace(line);
    if (tokens.empty()) continue;
    const int n = static_cast<int>(tokens.size());
    if (n != kTrajectoryColumnsWithFrame && n != kTumColumns) {
      throw InputError(where + std::to_string(n) +
                       " columns, expected 9 (left_frame_index timestamp tx ty tz qx qy qz qw) "
                       "or 8 (timestamp tx ty tz qx qy qz qw)");
    }
    TrajectoryPose pose;
    int first_value = 0;
    if (n == kTrajectoryColumnsWithFrame || IsIntegerLiteral(tokens[0])) {
      const std::optional<int> frame = ParseInt(tokens[0]);
      if (!frame || *frame < 0) {
        throw InputError(where + "left_frame_index = " + tokens[0] + ": expected an integer >= 0");
      }
      pose.left_frame = *frame;
      first_value = 1;
    }
    if (n == kTrajectoryColumnsWithFrame || first_value == 0) {
      const std::optional<double> t = ParseDouble(tokens[first_value]);
      if (!t)
        throw InputError(where + "timestamp = " + tokens[first_value] + ": expected a number");
      pose.timestamp_s = *t;
    }
    const int base = n - 7;  // tx ty tz qx qy qz qw are always the last seven
    double v[7];
    for (int i = 0; i < 7; ++i) {
      const std::optional<double> x = ParseDouble(tokens[base + i]);
      if (!x) throw InputError(where + "'" + tokens[base + i] + "': expected a finite number");
      v[i] = *x;
    }
    if (!(v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6] > 0)) {
      throw InputError(where + "quaternion is zero");
    }
    const cv::Matx33d R = RotationFromQuaternion(v[3], v[4], v[5], v[6]);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) pose.recon_from_left(r, c) = R(r, c);
      pose.recon_from_left(r, 3) = v[r];
    }
    poses.push_back(pose);
  }
  if (poses.empty()) throw InputError("trajectory file " + path + ": no poses");
  return poses;
}

void WriteTrajectory(const std::string& path, const std::vector<TrajectoryPose>& poses) {
  std::ostringstream out;
  out.precision(17);
  out << "# left_frame_index timestamp tx ty tz qx qy qz qw\n";
  for (const TrajectoryPose& p : poses) {
    if (!p.left_frame || !p.timestamp_s) {
      throw InputError("cannot write trajectory " + path +
                       ": every pose needs a left frame index and a timestamp");
    }
    const cv::Vec4d q = QuaternionFromRotation(p.recon_from_left.get_minor<3, 3>(0, 0));
    out << *p.left_frame << " " << *p.timestamp_s << " " << p.recon_from_left(0, 3) << " "
        << p.recon_from_left(1, 3) << " " << p.recon_from_left(2, 3) << " " << q[0] << " " << q[1]
        << " " << q[2] << " " << q[3] << "\n";
  }
  WriteTextAtomically(path, out.str());
}

}  // namespace reefmesh
