#include "io/calibration.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <opencv2/core.hpp>
#include <optional>
#include <sstream>

#include "util/atomic_file.h"
#include "util/check.h"

namespace reefmesh {
namespace fs = std::filesystem;

namespace {

// Distortion lengths OpenCV calls k1 k2 p1 p2 / + k3 / + k4 k5 k6.
constexpr size_t kDistortionLengths[] = {4, 5, 8};
// The bottom row of an intrinsic matrix is [0 0 1]; anything else is a transposed or foreign K.
constexpr double kIntrinsicsBottomRowTolerance = 1e-9;
// Two numbers read for the same quantity (K1 and M1, image_size and image_width) must agree.
constexpr double kAliasTolerance = 0.0;

std::string Num(double value) {
  if (std::isnan(value)) return "nan";  // the sign of a NaN means nothing to the reader
  std::ostringstream out;
  out.precision(17);
  out << value;
  return out.str();
}

Status CheckFinite(const std::string& key, const double* values, int rows, int cols) {
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const double v = values[r * cols + c];
      if (!std::isfinite(v)) {
        return Status::Invalid(key + ": element (" + std::to_string(r) + ", " + std::to_string(c) +
                               ") = " + Num(v) + ": must be finite");
      }
    }
  }
  return Status::Ok();
}

Status CheckImageSize(const std::string& width_key, int width, const std::string& height_key,
                      int height) {
  return FirstError(
      {CheckPositive(width_key.c_str(), width), CheckPositive(height_key.c_str(), height)});
}

Status CheckIntrinsics(const std::string& key, const cv::Matx33d& K) {
  if (Status s = CheckFinite(key, K.val, 3, 3); !s.ok()) return s;
  if (!(K(0, 0) > 0)) return Status::Invalid(key + ": fx = " + Num(K(0, 0)) + ": must be > 0");
  if (!(K(1, 1) > 0)) return Status::Invalid(key + ": fy = " + Num(K(1, 1)) + ": must be > 0");
  if (std::abs(K(2, 0)) > kIntrinsicsBottomRowTolerance ||
      std::abs(K(2, 1)) > kIntrinsicsBottomRowTolerance ||
      std::abs(K(2, 2) - 1) > kIntrinsicsBottomRowTolerance) {
    return Status::Invalid(key + ": bottom row = [" + Num(K(2, 0)) + ", " + Num(K(2, 1)) + ", " +
                           Num(K(2, 2)) + "]: must be [0, 0, 1]");
  }
  return Status::Ok();
}

Status CheckDistortion(const std::string& key, const std::vector<double>& D) {
  if (std::find(std::begin(kDistortionLengths), std::end(kDistortionLengths), D.size()) ==
      std::end(kDistortionLengths)) {
    return Status::Invalid(key + ": " + std::to_string(D.size()) +
                           " coefficients: must be 4, 5 or 8 (k1 k2 p1 p2 [k3 [k4 k5 k6]])");
  }
  return CheckFinite(key, D.data(), 1, static_cast<int>(D.size()));
}

Status CheckRotation(const std::string& key, const cv::Matx33d& R) {
  if (Status s = CheckFinite(key, R.val, 3, 3); !s.ok()) return s;
  const cv::Matx33d error = R.t() * R - cv::Matx33d::eye();
  double max_error = 0;
  for (double e : error.val) max_error = std::max(max_error, std::abs(e));
  if (max_error > kRotationTolerance) {
    return Status::Invalid(key + ": max |R^T R - I| = " + Num(max_error) +
                           ": must be <= " + Num(kRotationTolerance) + " (not a rotation matrix)");
  }
  const double det = cv::determinant(R);
  if (!(det > 0)) {
    return Status::Invalid(key + ": det = " + Num(det) +
                           ": must be +1 (a reflection, not a rotation)");
  }
  return Status::Ok();
}

Status CheckTranslation(const std::string& key, const cv::Vec3d& T) {
  if (Status s = CheckFinite(key, T.val, 3, 1); !s.ok()) return s;
  if (!(cv::norm(T) > 0)) {
    return Status::Invalid(key + ": baseline |T| = " + Num(cv::norm(T)) + " m: must be > 0");
  }
  return Status::Ok();
}

Status CheckRms(const std::string& key, double rms_px) {
  if (!std::isfinite(rms_px))
    return Status::Invalid(key + " = " + Num(rms_px) + ": must be finite");
  return Status::Ok();
}

// OpenCV reports a parse error of an in-memory file as func = "(<line>): <what>".
std::string ParseErrorText(const cv::Exception& e, int added_lines) {
  const std::string& f = e.func;
  const size_t close = f.find("): ");
  if (!f.empty() && f[0] == '(' && close != std::string::npos) {
    int line = 0;
    const auto [p, ec] = std::from_chars(f.data() + 1, f.data() + close, line);
    if (ec == std::errc() && p == f.data() + close) {
      return "line " + std::to_string(line - added_lines) + ": " + f.substr(close + 3);
    }
  }
  return e.err + (f.empty() ? "" : " (" + f + ")");
}

// Reads a FileStorage file; every error names the file and, where there is one, the key.
class CalibrationReader {
 public:
  explicit CalibrationReader(std::string path) : path_(std::move(path)) {}

  StereoCalibration Read() {
    Open();
    StereoCalibration calib;
    ReadImageSize(calib);
    const std::string k1_key = ChooseAlias("K1", "M1");
    const std::string k2_key = ChooseAlias("K2", "M2");
    calib.K1 = ReadMatx33(k1_key);
    calib.D1 = ReadVector("D1");
    calib.K2 = ReadMatx33(k2_key);
    calib.D2 = ReadVector("D2");
    calib.R = ReadMatx33("R");
    const std::vector<double> T = ReadVector("T");
    if (T.size() != 3)
      Fail("T", "expected 3 values (a 3x1 or 1x3 matrix), got " + std::to_string(T.size()));
    calib.T = cv::Vec3d(T[0], T[1], T[2]);
    if (const cv::FileNode n = storage_["rms_px"]; !n.empty()) {
      if (!n.isReal() && !n.isInt()) Fail("rms_px", "expected a number");
      calib.rms_px = n.real();
      if (!(calib.rms_px >= 0)) Fail("rms_px = " + Num(calib.rms_px), "must be finite and >= 0");
    }

    // Validation with the keys as spelled in the file, so that the message points at it.
    FailIf(FirstError({CheckIntrinsics(k1_key, calib.K1), CheckDistortion("D1", calib.D1),
                       CheckIntrinsics(k2_key, calib.K2), CheckDistortion("D2", calib.D2),
                       CheckRotation("R", calib.R), CheckTranslation("T", calib.T)}));
    FailIf(ValidateStereoCalibration(calib));
    return calib;
  }

 private:
  [[noreturn]] void Fail(const std::string& key, const std::string& message) const {
    throw InputError("calibration " + path_ + ": " + key + ": " + message);
  }
  void FailIf(const Status& status) const {
    if (!status.ok()) throw InputError("calibration " + path_ + ": " + status.message());
  }

  void Open() {
    std::error_code ec;
    if (!fs::exists(path_, ec)) throw InputError("calibration file not found: " + path_);
    if (fs::is_directory(path_, ec)) throw InputError("calibration path is a directory: " + path_);
    std::ifstream in(path_, std::ios::binary);
    if (!in) throw InputError("cannot open calibration file " + path_);
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t start = text.find_first_not_of(" \t\r\n");
    if (start == std::string::npos) throw InputError("calibration file is empty: " + path_);
    // OpenCV insists on the "%YAML:1.0" directive; hand-written YAML often lacks it.
    const bool known_format =
        text[start] == '<' || text[start] == '{' || text.compare(start, 5, "%YAML") == 0;
    const int added_lines = known_format ? 0 : 1;
    if (!known_format) text = "%YAML:1.0\n" + text;
    try {
      storage_.open(text, cv::FileStorage::READ | cv::FileStorage::MEMORY);
    } catch (const cv::Exception& e) {
      throw InputError("cannot parse calibration file " + path_ + ": " +
                       ParseErrorText(e, added_lines));
    }
    if (!storage_.isOpened() || !storage_.root().isMap()) {
      throw InputError("cannot parse calibration file " + path_ +
                       ": expected an OpenCV FileStorage mapping (YAML or XML)");
    }
  }

  cv::FileNode Required(const std::string& key) const {
    cv::FileNode n = storage_[key];
    if (n.empty()) Fail(key, "missing key");
    return n;
  }

  int ReadInt(const std::string& key, const cv::FileNode& n) const {
    if (n.isInt()) return static_cast<int>(n);
    const double v = n.isReal() ? n.real() : std::nan("");
    if (!std::isfinite(v) || v != std::round(v) || std::abs(v) > std::numeric_limits<int>::max()) {
      Fail(key, "expected an integer");
    }
    return static_cast<int>(v);
  }

  void ReadImageSize(StereoCalibration& calib) const {
    const cv::FileNode size = storage_["image_size"];
    const bool has_width = !storage_["image_width"].empty();
    const bool has_height = !storage_["image_height"].empty();
    std::optional<cv::Size> from_size;
    if (!size.empty()) {
      if (!size.isSeq() || size.size() != 2) Fail("image_size", "expected [width, height]");
      from_size = cv::Size(ReadInt("image_size", size[0]), ReadInt("image_size", size[1]));
    }
    if (has_width || has_height || !from_size) {
      if (!has_width && !from_size) Fail("image_width", "missing key (nor is image_size given)");
      calib.image_width = ReadInt("image_width", Required("image_width"));
      calib.image_height = ReadInt("image_height", Required("image_height"));
      if (from_size && *from_size != cv::Size(calib.image_width, calib.image_height)) {
        Fail("image_size", "disagrees with image_width / image_height");
      }
      FailIf(CheckImageSize("image_width", calib.image_width, "image_height", calib.image_height));
    } else {
      calib.image_width = from_size->width;
      calib.image_height = from_size->height;
      FailIf(
          CheckImageSize("image_size[0]", calib.image_width, "image_size[1]", calib.image_height));
    }
  }

  // Returns the key present in the file; both present is fine only when they agree.
  std::string ChooseAlias(const std::string& key, const std::string& alias) const {
    const bool has_key = !storage_[key].empty();
    const bool has_alias = !storage_[alias].empty();
    if (has_key && has_alias) {
      if (cv::norm(ReadMatx33(key), ReadMatx33(alias), cv::NORM_INF) > kAliasTolerance) {
        Fail(key, "both " + key + " and " + alias + " are given and they differ");
      }
    }
    if (!has_key && has_alias) return alias;
    if (!has_key) Fail(key, "missing key (nor is " + alias + " given)");
    return key;
  }

  // A single-channel matrix of any depth, as CV_64F; a plain list of numbers reads as 1xN.
  cv::Mat ReadMat(const std::string& key) const {
    const cv::FileNode n = Required(key);
    cv::Mat m;
    if (n.isSeq()) {
      m.create(1, static_cast<int>(n.size()), CV_64F);
      for (int i = 0; i < m.cols; ++i) {
        if (!n[i].isReal() && !n[i].isInt()) Fail(key, "expected a list of numbers");
        m.at<double>(0, i) = n[i].real();
      }
      return m;
    }
    if (!n.isMap() || n["rows"].empty() || n["cols"].empty() || n["data"].empty()) {
      Fail(key, "expected a matrix (!!opencv-matrix with rows, cols, dt, data)");
    }
    try {
      n >> m;
    } catch (const cv::Exception& e) {
      Fail(key, "malformed matrix: " + e.err);
    }
    if (m.empty()) Fail(key, "malformed or empty matrix");
    if (m.channels() != 1)
      Fail(key,
           "expected a single-channel matrix, got " + std::to_string(m.channels()) + " channels");
    m.convertTo(m, CV_64F);
    return m;
  }

  cv::Matx33d ReadMatx33(const std::string& key) const {
    const cv::Mat m = ReadMat(key);
    if (m.rows != 3 || m.cols != 3) {
      Fail(key,
           "expected a 3x3 matrix, got " + std::to_string(m.rows) + "x" + std::to_string(m.cols));
    }
    cv::Matx33d out;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) out(r, c) = m.at<double>(r, c);
    }
    return out;
  }

  std::vector<double> ReadVector(const std::string& key) const {
    const cv::Mat m = ReadMat(key);
    if (m.rows != 1 && m.cols != 1) {
      Fail(key, "expected a 1xN or Nx1 matrix, got " + std::to_string(m.rows) + "x" +
                    std::to_string(m.cols));
    }
    const cv::Mat row = m.reshape(1, 1);
    return std::vector<double>(row.begin<double>(), row.end<double>());
  }

  std::string path_;
  cv::FileStorage storage_;
};

}  // namespace

double StereoCalibration::baseline_m() const { return cv::norm(T); }

Status ValidateStereoCalibration(const StereoCalibration& calib) {
  return FirstError(
      {CheckImageSize("image_width", calib.image_width, "image_height", calib.image_height),
       CheckIntrinsics("K1", calib.K1), CheckDistortion("D1", calib.D1),
       CheckIntrinsics("K2", calib.K2), CheckDistortion("D2", calib.D2),
       CheckRotation("R", calib.R), CheckTranslation("T", calib.T),
       CheckRms("rms_px", calib.rms_px)});
}

StereoCalibration ReadStereoCalibration(const std::string& path) {
  return CalibrationReader(path).Read();
}

void WriteStereoCalibration(const std::string& path, const StereoCalibration& calib) {
  std::string ext = fs::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext != ".yaml" && ext != ".yml" && ext != ".xml") {
    throw InputError("cannot write calibration " + path +
                     ": extension must be .yaml, .yml or .xml");
  }
  if (Status s = ValidateStereoCalibration(calib); !s.ok()) {
    throw InputError("cannot write calibration " + path + ": " + s.message());
  }
  // Checked here because OpenCV would also log its own error line for a missing directory.
  const fs::path dir = fs::path(path).parent_path();
  if (std::error_code ec; !dir.empty() && !fs::is_directory(dir, ec)) {
    throw ProcessingError("cannot write " + path + ": directory " + dir.string() +
                          " does not exist");
  }
  WriteAtomically(path, [&](const std::string& tmp) {
    try {
      cv::FileStorage out(tmp, cv::FileStorage::WRITE);
      if (!out.isOpened()) throw ProcessingError("cannot open " + tmp + " for writing");
      out.writeComment("reefmesh stereo calibration: X_right = R * X_left + T, T in metres");
      out << "image_width" << calib.image_width;
      out << "image_height" << calib.image_height;
      out << "K1" << cv::Mat(calib.K1);
      out << "D1" << cv::Mat(calib.D1, /*copyData=*/true).reshape(1, 1);
      out << "K2" << cv::Mat(calib.K2);
      out << "D2" << cv::Mat(calib.D2, /*copyData=*/true).reshape(1, 1);
      out << "R" << cv::Mat(calib.R);
      out << "T" << cv::Mat(calib.T);
      if (calib.rms_px >= 0) out << "rms_px" << calib.rms_px;
      out.release();
    } catch (const cv::Exception& e) {
      throw ProcessingError(e.err);
    }
  });
}

}  // namespace reefmesh
