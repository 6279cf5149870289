#include "io/mat_import.h"

#include <matio.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>

#include "util/status.h"

namespace reefmesh {
namespace {

// Metres per MATLAB WorldUnits name.
const std::map<std::string, double>& UnitScales() {
  static const std::map<std::string, double> scales = {
      {"mm", 1e-3},
      {"millimeter", 1e-3},
      {"millimeters", 1e-3},
      {"millimetre", 1e-3},
      {"millimetres", 1e-3},
      {"cm", 1e-2},
      {"centimeter", 1e-2},
      {"centimeters", 1e-2},
      {"centimetre", 1e-2},
      {"centimetres", 1e-2},
      {"m", 1.0},
      {"meter", 1.0},
      {"meters", 1.0},
      {"metre", 1.0},
      {"metres", 1.0},
      {"in", 0.0254},
      {"inch", 0.0254},
      {"inches", 0.0254},
  };
  return scales;
}

struct MatCloser {
  void operator()(mat_t* mat) const { Mat_Close(mat); }
};
struct VarFreer {
  void operator()(matvar_t* var) const { Mat_VarFree(var); }
};
using MatFile = std::unique_ptr<mat_t, MatCloser>;
using MatVar = std::unique_ptr<matvar_t, VarFreer>;

MatFile OpenMat(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    throw InputError(path + ": no such MAT-file");
  }
  MatFile mat(Mat_Open(path.c_str(), MAT_ACC_RDONLY));
  if (!mat) throw InputError(path + ": not a MAT-file that libmatio can read");
  return mat;
}

size_t ElementCount(const matvar_t* v) {
  size_t n = 1;
  for (int i = 0; i < v->rank; ++i) n *= v->dims[i];
  return n;
}

bool IsNumericClass(matio_classes c) {
  return c == MAT_C_DOUBLE || c == MAT_C_SINGLE || (c >= MAT_C_INT8 && c <= MAT_C_UINT64);
}

// Element i (column-major) of a real numeric variable, as double.
double NumericAt(const matvar_t* v, size_t i) {
  const void* d = v->data;
  switch (v->data_type) {
    case MAT_T_DOUBLE:
      return static_cast<const double*>(d)[i];
    case MAT_T_SINGLE:
      return static_cast<const float*>(d)[i];
    case MAT_T_INT8:
      return static_cast<const int8_t*>(d)[i];
    case MAT_T_UINT8:
      return static_cast<const uint8_t*>(d)[i];
    case MAT_T_INT16:
      return static_cast<const int16_t*>(d)[i];
    case MAT_T_UINT16:
      return static_cast<const uint16_t*>(d)[i];
    case MAT_T_INT32:
      return static_cast<const int32_t*>(d)[i];
    case MAT_T_UINT32:
      return static_cast<const uint32_t*>(d)[i];
    case MAT_T_INT64:
      return static_cast<double>(static_cast<const int64_t*>(d)[i]);
    case MAT_T_UINT64:
      return static_cast<double>(static_cast<const uint64_t*>(d)[i]);
    default:
      return std::nan("");
  }
}

// A real numeric 2-D array as a rows x cols CV_64F matrix (MATLAB stores column-major).
cv::Mat NumericMatrix(const matvar_t* v, const std::string& where) {
  if (!v || !IsNumericClass(v->class_type) || v->isComplex || v->rank != 2 ||
      (ElementCount(v) > 0 && !v->data)) {
    throw InputError(where + ": expected a real numeric matrix");
  }
  const int rows = static_cast<int>(v->dims[0]), cols = static_cast<int>(v->dims[1]);
  cv::Mat m(rows, cols, CV_64F);
  for (int c = 0; c < cols; ++c) {
    for (int r = 0; r < rows; ++r)
      m.at<double>(r, c) = NumericAt(v, r + static_cast<size_t>(c) * rows);
  }
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      if (!std::isfinite(m.at<double>(r, c))) {
        throw InputError(where + ": element (" + std::to_string(r + 1) + ", " +
                         std::to_string(c + 1) + ") is not finite");
      }
    }
  }
  return m;
}

matvar_t* Field(matvar_t* parent, const char* name, const std::string& where) {
  matvar_t* f = Mat_VarGetStructFieldByName(parent, name, 0);
  if (!f) throw InputError(where + "." + name + ": missing");
  return f;
}

cv::Mat FieldMatrix(matvar_t* parent, const char* name, const std::string& where, int rows,
                    int cols) {
  const cv::Mat m = NumericMatrix(Field(parent, name, where), where + "." + name);
  if ((rows >= 0 && m.rows != rows) || (cols >= 0 && m.cols != cols)) {
    throw InputError(where + "." + name + ": is " + std::to_string(m.rows) + "x" +
                     std::to_string(m.cols) + ", expected " +
                     (rows >= 0 ? std::to_string(rows) : "N") + "x" +
                     (cols >= 0 ? std::to_string(cols) : "N"));
  }
  return m;
}

// A row or column vector (or empty) as a list of numbers.
std::vector<double> FieldVector(matvar_t* parent, const char* name, const std::string& where) {
  const cv::Mat m = FieldMatrix(parent, name, where, -1, -1);
  if (m.rows > 1 && m.cols > 1) {
    throw InputError(where + "." + name + ": is " + std::to_string(m.rows) + "x" +
                     std::to_string(m.cols) + ", expected a vector");
  }
  return std::vector<double>(m.begin<double>(), m.end<double>());
}

std::string CharField(matvar_t* v, const std::string& where) {
  if (v->class_type != MAT_C_CHAR || (ElementCount(v) > 0 && !v->data)) {
    throw InputError(where + ": expected a character array");
  }
  std::string out;
  const size_t n = ElementCount(v);
  for (size_t i = 0; i < n; ++i) {
    uint32_t c = 0;
    if (v->data_size == 1) {
      c = static_cast<const uint8_t*>(v->data)[i];
    } else if (v->data_size == 2) {
      c = static_cast<const uint16_t*>(v->data)[i];
    } else {
      c = static_cast<const uint32_t*>(v->data)[i];
    }
    out += c < 128 ? static_cast<char>(c) : '?';
  }
  return out;
}

MatlabCameraParameters ReadCamera(matvar_t* stereo, const char* name, const std::string& where) {
  matvar_t* cam = Field(stereo, name, where);
  const std::string at = where + "." + name;
  if (cam->class_type != MAT_C_STRUCT) throw InputError(at + ": expected a struct");
  MatlabCameraParameters out;
  if (Mat_VarGetStructFieldByName(cam, "IntrinsicMatrix", 0)) {
    out.K = cv::Matx33d(FieldMatrix(cam, "IntrinsicMatrix", at, 3, 3)).t();
  } else if (Mat_VarGetStructFieldByName(cam, "K", 0)) {
    out.K = cv::Matx33d(FieldMatrix(cam, "K", at, 3, 3));
  } else {
    throw InputError(at + ": has neither IntrinsicMatrix nor K");
  }
  out.radial = FieldVector(cam, "RadialDistortion", at);
  if (out.radial.size() != 2 && out.radial.size() != 3) {
    throw InputError(at + ".RadialDistortion: has " + std::to_string(out.radial.size()) +
                     " coefficients, expected 2 or 3");
  }
  if (Mat_VarGetStructFieldByName(cam, "TangentialDistortion", 0)) {
    out.tangential = FieldVector(cam, "TangentialDistortion", at);
    if (!out.tangential.empty() && out.tangential.size() != 2) {
      throw InputError(at + ".TangentialDistortion: has " + std::to_string(out.tangential.size()) +
                       " coefficients, expected 2");
    }
  }
  const std::vector<double> size = FieldVector(cam, "ImageSize", at);
  if (size.size() != 2) {
    throw InputError(at + ".ImageSize: has " + std::to_string(size.size()) +
                     " values, expected [rows cols] (calibrate in MATLAB with 'ImageSize')");
  }
  out.image_rows = static_cast<int>(std::lround(size[0]));
  out.image_cols = static_cast<int>(std::lround(size[1]));
  return out;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

}  // namespace

StereoCalibration ConvertMatlabStereoParameters(const MatlabStereoParameters& params) {
  const auto unit = UnitScales().find(Lower(params.world_units));
  if (unit == UnitScales().end()) {
    std::string known;
    for (const auto& [name, scale] : UnitScales()) known += (known.empty() ? "" : ", ") + name;
    throw InputError("WorldUnits = '" + params.world_units + "': expected one of " + known);
  }
  const MatlabCameraParameters* cams[2] = {&params.camera1, &params.camera2};
  const char* names[2] = {"CameraParameters1", "CameraParameters2"};
  StereoCalibration out;
  for (int k = 0; k < 2; ++k) {
    const MatlabCameraParameters& cam = *cams[k];
    if (cam.K(0, 1) != 0.0) {
      throw InputError(std::string(names[k]) + ": skew = " + std::to_string(cam.K(0, 1)) +
                       ": OpenCV's camera model has no skew (calibrate with EstimateSkew false)");
    }
    cv::Matx33d K = cam.K;
    // MATLAB's first pixel centre is (1, 1), OpenCV's (0, 0).
    K(0, 2) -= 1.0;
    K(1, 2) -= 1.0;
    std::vector<double> D = {cam.radial[0], cam.radial[1],
                             cam.tangential.empty() ? 0.0 : cam.tangential[0],
                             cam.tangential.empty() ? 0.0 : cam.tangential[1]};
    if (cam.radial.size() == 3) D.push_back(cam.radial[2]);
    (k == 0 ? out.K1 : out.K2) = K;
    (k == 0 ? out.D1 : out.D2) = D;
  }
  if (params.camera1.image_rows != params.camera2.image_rows ||
      params.camera1.image_cols != params.camera2.image_cols) {
    throw InputError("ImageSize: CameraParameters1 is [" +
                     std::to_string(params.camera1.image_rows) + " " +
                     std::to_string(params.camera1.image_cols) + "], CameraParameters2 [" +
                     std::to_string(params.camera2.image_rows) + " " +
                     std::to_string(params.camera2.image_cols) + "]: images of different size");
  }
  out.image_width = params.camera1.image_cols;
  out.image_height = params.camera1.image_rows;
  out.R = params.rotation_of_camera2.t();
  out.T = params.translation_of_camera2 * unit->second;
  if (Status s = ValidateStereoCalibration(out); !s.ok()) {
    throw InputError("converted MATLAB calibration is invalid: " + s.message());
  }
  return out;
}

StereoCalibration ImportMatlabStereoParameters(const std::string& path,
                                               const std::string& variable) {
  MatFile mat = OpenMat(path);
  MatVar chosen;
  std::vector<std::string> candidates, others;
  while (MatVar v{Mat_VarReadNext(mat.get())}) {
    const std::string name = v->name ? v->name : "";
    const bool is_stereo = v->class_type == MAT_C_STRUCT &&
                           Mat_VarGetStructFieldByName(v.get(), "CameraParameters1", 0);
    if (variable.empty() ? is_stereo : name == variable) {
      candidates.push_back(name);
      if (!chosen) chosen = std::move(v);
    } else {
      others.push_back(name);
    }
  }
  if (!variable.empty() && !chosen) {
    std::string known;
    for (const auto& n : others) known += (known.empty() ? "" : ", ") + n;
    throw InputError(path + ": no variable '" + variable + "' (variables: " + known + ")");
  }
  if (!chosen) {
    throw InputError(path +
                     ": no struct with a CameraParameters1 field. A stereoParameters object "
                     "cannot be read outside MATLAB: in MATLAB run s = toStruct(stereoParams); "
                     "save('rig.mat', 's') and import that file");
  }
  if (candidates.size() > 1) {
    std::string names;
    for (const auto& n : candidates) names += (names.empty() ? "" : ", ") + n;
    throw InputError(path + ": several stereo parameter structs (" + names +
                     "): name one with the variable option");
  }
  const std::string where = path + ": " + (chosen->name ? chosen->name : "?");
  if (chosen->class_type != MAT_C_STRUCT) {
    throw InputError(where + ": is not a struct (class " + std::to_string(chosen->class_type) +
                     "); save toStruct(stereoParams) instead of the object");
  }
  MatlabStereoParameters params;
  params.camera1 = ReadCamera(chosen.get(), "CameraParameters1", where);
  params.camera2 = ReadCamera(chosen.get(), "CameraParameters2", where);
  params.rotation_of_camera2 =
      cv::Matx33d(FieldMatrix(chosen.get(), "RotationOfCamera2", where, 3, 3));
  const std::vector<double> t = FieldVector(chosen.get(), "TranslationOfCamera2", where);
  if (t.size() != 3) {
    throw InputError(where + ".TranslationOfCamera2: has " + std::to_string(t.size()) +
                     " values, expected 3");
  }
  params.translation_of_camera2 = cv::Vec3d(t[0], t[1], t[2]);
  // toStruct puts WorldUnits in each camera; some exports also have it at the top.
  matvar_t* units = Mat_VarGetStructFieldByName(chosen.get(), "WorldUnits", 0);
  std::string units_where = where + ".WorldUnits";
  if (!units) {
    units = Field(Field(chosen.get(), "CameraParameters1", where), "WorldUnits",
                  where + ".CameraParameters1");
    units_where = where + ".CameraParameters1.WorldUnits";
  }
  params.world_units = CharField(units, units_where);
  try {
    return ConvertMatlabStereoParameters(params);
  } catch (const InputError& e) {
    throw InputError(where + ": " + e.what());
  }
}

cv::Mat ReadMatlabMatrix(const std::string& path, const std::string& variable) {
  MatFile mat = OpenMat(path);
  MatVar v(Mat_VarRead(mat.get(), variable.c_str()));
  if (!v) throw InputError(path + ": no variable '" + variable + "'");
  return NumericMatrix(v.get(), path + ": " + variable);
}

}  // namespace reefmesh
