#include "io/calibration.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <opencv2/core.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

const std::string kDir = std::string(REEFMESH_TEST_DATA_DIR) + "/calib/";

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// A fresh directory per test, removed afterwards.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = std::string(info->test_suite_name()) + "." + info->name();
    std::replace(name.begin(), name.end(), '/', '_');
    dir_ = fs::temp_directory_path() / ("reefmesh_calib_" + std::to_string(getpid()) + "_" + name);
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

// Returns the message of the InputError `f` throws, or fails the test.
template <typename F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "expected InputError, got " << e.what();
    return "";
  }
  ADD_FAILURE() << "expected InputError, nothing thrown";
  return "";
}

// The calibration of python_cv2.yaml, written out by hand.
StereoCalibration PythonFixture() {
  StereoCalibration c;
  c.image_width = 1280;
  c.image_height = 720;
  c.K1 = {1000, 0, 640, 0, 1000, 360, 0, 0, 1};
  c.D1 = {-0.1, 0.01, 0.001, -0.002, 0};
  c.K2 = {1005, 0, 635, 0, 1004, 365, 0, 0, 1};
  c.D2 = {-0.12, 0.02, 0, 0, -0.001};
  const double a = 2.0 * CV_PI / 180.0;
  c.R = {std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a)};
  c.T = {-0.12, 0.001, 0.002};
  return c;
}

void ExpectMatxNear(const cv::Matx33d& a, const cv::Matx33d& b, double tol) {
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(a.val[i], b.val[i], tol) << "element " << i;
}

void ExpectSame(const StereoCalibration& a, const StereoCalibration& b) {
  EXPECT_EQ(a.image_width, b.image_width);
  EXPECT_EQ(a.image_height, b.image_height);
  EXPECT_EQ(a.K1, b.K1);
  EXPECT_EQ(a.D1, b.D1);
  EXPECT_EQ(a.K2, b.K2);
  EXPECT_EQ(a.D2, b.D2);
  EXPECT_EQ(a.R, b.R);
  EXPECT_EQ(a.T, b.T);
  EXPECT_EQ(a.rms_px, b.rms_px);
}

TEST(ReadStereoCalibrationTest, ReadsPythonCv2Yaml) {
  const StereoCalibration c = ReadStereoCalibration(kDir + "python_cv2.yaml");
  const StereoCalibration want = PythonFixture();
  EXPECT_EQ(c.image_width, want.image_width);
  EXPECT_EQ(c.image_height, want.image_height);
  EXPECT_EQ(c.K1, want.K1);
  EXPECT_EQ(c.K2, want.K2);
  ASSERT_EQ(c.D1.size(), 5u);
  ASSERT_EQ(c.D2.size(), 5u);
  for (size_t i = 0; i < 5; ++i) {
    EXPECT_DOUBLE_EQ(c.D1[i], want.D1[i]);
    EXPECT_DOUBLE_EQ(c.D2[i], want.D2[i]);
  }
  // The file holds 17 significant digits, so the rotation matches to rounding.
  ExpectMatxNear(c.R, want.R, 1e-15);
  EXPECT_EQ(c.T, want.T);
  EXPECT_DOUBLE_EQ(c.baseline_m(), cv::norm(want.T));
  EXPECT_LT(c.rms_px, 0) << "rms_px is absent, so unknown";
}

TEST(ReadStereoCalibrationTest, ReadsXmlWithAliasesEightCoefficientsAndRowT) {
  const StereoCalibration c = ReadStereoCalibration(kDir + "opencv_sample.xml");
  EXPECT_EQ(c.image_width, 640);
  EXPECT_EQ(c.image_height, 480);
  EXPECT_DOUBLE_EQ(c.K1(0, 2), 3.3568643204394891e+02);
  EXPECT_DOUBLE_EQ(c.K2(1, 2), 2.4205324573376600e+02);
  EXPECT_EQ(c.D1, (std::vector<double>{2.9589439552724328e-01, -1.0354662043042675e+00, 0, 0, 0,
                                       1.0e-02, -2.0e-02, 3.0e-03}));
  EXPECT_EQ(c.D2.size(), 8u);
  EXPECT_EQ(c.R, cv::Matx33d::eye());
  EXPECT_EQ(c.T, cv::Vec3d(-0.025, 0, 0));
  EXPECT_DOUBLE_EQ(c.baseline_m(), 0.025);
  EXPECT_DOUBLE_EQ(c.rms_px, 0.42);
}

TEST(ReadStereoCalibrationTest, ReadsYamlWithImageSizeAndColumnDistortion) {
  const StereoCalibration c = ReadStereoCalibration(kDir + "image_size.yaml");
  EXPECT_EQ(c.image_width, 640);
  EXPECT_EQ(c.image_height, 480);
  EXPECT_EQ(c.K1(1, 1), 501);
  EXPECT_EQ(c.K2(0, 2), 321);
  EXPECT_EQ(c.D1, (std::vector<double>{0.1, -0.05, 0, 0}));
  EXPECT_EQ(c.D2, (std::vector<double>{0.2, -0.06, 0, 0}));
  EXPECT_DOUBLE_EQ(c.baseline_m(), 0.06);
}

// ---------------------------------------------------------------------------------------------
// Variants of python_cv2.yaml, node by node.

std::string Matrix(int rows, int cols, const std::string& data) {
  return "!!opencv-matrix\n   rows: " + std::to_string(rows) +
         "\n   cols: " + std::to_string(cols) + "\n   dt: d\n   data: [ " + data + " ]";
}

const char* const kKeyOrder[] = {"image_width", "image_height", "image_size", "K1", "M1", "D1",
                                 "K2",          "M2",           "D2",         "R",  "T",  "rms_px"};

std::map<std::string, std::string> GoodNodes() {
  return {
      {"image_width", "1280"},
      {"image_height", "720"},
      {"K1", Matrix(3, 3, "1000., 0., 640., 0., 1000., 360., 0., 0., 1.")},
      {"D1", Matrix(1, 5, "-0.1, 0.01, 0.001, -0.002, 0.")},
      {"K2", Matrix(3, 3, "1005., 0., 635., 0., 1004., 365., 0., 0., 1.")},
      {"D2", Matrix(1, 5, "-0.12, 0.02, 0., 0., -0.001")},
      {"R", Matrix(3, 3, "1., 0., 0., 0., 1., 0., 0., 0., 1.")},
      {"T", Matrix(3, 1, "-0.12, 0.001, 0.002")},
  };
}

std::string Yaml(const std::map<std::string, std::string>& nodes, bool header = true) {
  std::string out = header ? "%YAML:1.0\n---\n" : "";
  for (const char* key : kKeyOrder) {
    if (auto it = nodes.find(key); it != nodes.end())
      out += std::string(key) + ": " + it->second + "\n";
  }
  return out;
}

using CalibrationFileTest = TempDirTest;

TEST_F(CalibrationFileTest, GeneratedGoodYamlReads) {
  // Guards the broken cases below: they differ from a file that reads in one node only.
  WriteText(Path("good.yaml"), Yaml(GoodNodes()));
  const StereoCalibration c = ReadStereoCalibration(Path("good.yaml"));
  EXPECT_EQ(c.image_width, 1280);
  EXPECT_EQ(c.K2(1, 1), 1004);
  EXPECT_EQ(c.T, cv::Vec3d(-0.12, 0.001, 0.002));
}

TEST_F(CalibrationFileTest, ReadsYamlWithoutHeaderAndPlainLists) {
  auto nodes = GoodNodes();
  nodes["D1"] = "[ -0.1, 0.01, 0.001, -0.002 ]";
  nodes["T"] = "[ -0.2, 0, 0 ]";
  WriteText(Path("plain.yaml"), Yaml(nodes, /*header=*/false));
  const StereoCalibration c = ReadStereoCalibration(Path("plain.yaml"));
  EXPECT_EQ(c.D1, (std::vector<double>{-0.1, 0.01, 0.001, -0.002}));
  EXPECT_EQ(c.T, cv::Vec3d(-0.2, 0, 0));
}

TEST_F(CalibrationFileTest, ReadsJson) {
  auto matrix = [](int rows, int cols, const std::string& data) {
    return "{ \"type_id\": \"opencv-matrix\", \"rows\": " + std::to_string(rows) +
           ", \"cols\": " + std::to_string(cols) + ", \"dt\": \"d\", \"data\": [ " + data + " ] }";
  };
  WriteText(Path("calib.json"),
            "{\n\"image_width\": 640,\n\"image_height\": 480,\n"
            "\"K1\": " +
                matrix(3, 3, "500, 0, 320, 0, 500, 240, 0, 0, 1") +
                ",\n"
                "\"D1\": " +
                matrix(1, 4, "0.1, 0, 0, 0") +
                ",\n"
                "\"K2\": " +
                matrix(3, 3, "510, 0, 320, 0, 510, 240, 0, 0, 1") +
                ",\n"
                "\"D2\": " +
                matrix(1, 5, "0, 0, 0, 0, 0.2") +
                ",\n"
                "\"R\": " +
                matrix(3, 3, "1, 0, 0, 0, 1, 0, 0, 0, 1") +
                ",\n"
                "\"T\": " +
                matrix(3, 1, "-0.1, 0, 0") + "\n}\n");
  const StereoCalibration c = ReadStereoCalibration(Path("calib.json"));
  EXPECT_EQ(c.image_height, 480);
  EXPECT_EQ(c.K2(0, 0), 510);
  EXPECT_EQ(c.D2, (std::vector<double>{0, 0, 0, 0, 0.2}));
  EXPECT_EQ(c.T, cv::Vec3d(-0.1, 0, 0));
}

TEST_F(CalibrationFileTest, AcceptsAgreeingAliases) {
  auto nodes = GoodNodes();
  nodes["M1"] = nodes["K1"];
  nodes["image_size"] = "[ 1280, 720 ]";
  WriteText(Path("both.yaml"), Yaml(nodes));
  EXPECT_EQ(ReadStereoCalibration(Path("both.yaml")).K1(0, 0), 1000);
}

TEST_F(CalibrationFileTest, MissingFile) {
  const std::string path = Path("nope.yaml");
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
}

TEST_F(CalibrationFileTest, EmptyFile) {
  WriteText(Path("empty.yaml"), "");
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("empty.yaml")); });
  EXPECT_NE(msg.find(Path("empty.yaml")), std::string::npos) << msg;
  EXPECT_NE(msg.find("empty"), std::string::npos) << msg;
}

TEST_F(CalibrationFileTest, UnparseableYamlAndXml) {
  WriteText(Path("broken.yaml"), "%YAML:1.0\n---\nK1: [ 1, 2\n  w: : :\n");
  WriteText(Path("broken.xml"), "<?xml version=\"1.0\"?>\n<opencv_storage>\n<K1>abc</K1>\n");
  for (const std::string name : {"broken.yaml", "broken.xml"}) {
    const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path(name)); });
    EXPECT_NE(msg.find(Path(name)), std::string::npos) << msg;
    EXPECT_NE(msg.find("cannot parse"), std::string::npos) << msg;
  }
  // Line numbers refer to the file, also when the reader supplied the missing YAML header.
  WriteText(Path("headerless.yaml"), "image_width: 1280\nK1: [ 1, 2\n  w: : :\n");
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("headerless.yaml")); });
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
}

TEST_F(CalibrationFileTest, MissingKeys) {
  for (const std::string key : {"image_width", "image_height", "K1", "D1", "K2", "D2", "R", "T"}) {
    auto nodes = GoodNodes();
    nodes.erase(key);
    WriteText(Path("missing.yaml"), Yaml(nodes));
    const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("missing.yaml")); });
    EXPECT_NE(msg.find(Path("missing.yaml")), std::string::npos) << msg;
    EXPECT_NE(msg.find(key + ": missing key"), std::string::npos) << key << ": " << msg;
  }
}

struct BrokenCase {
  const char* name;
  const char* key;    // node replaced (or added)
  std::string value;  // its new text
  const char* want;   // expected in the message, after the file name
};

// Names the case in gtest output instead of dumping its bytes.
void PrintTo(const BrokenCase& c, std::ostream* os) { *os << c.name; }

class BrokenCalibrationTest : public TempDirTest,
                              public ::testing::WithParamInterface<BrokenCase> {};

TEST_P(BrokenCalibrationTest, NamesFileAndKey) {
  const BrokenCase& c = GetParam();
  auto nodes = GoodNodes();
  nodes[c.key] = c.value;
  WriteText(Path("broken.yaml"), Yaml(nodes));
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("broken.yaml")); });
  EXPECT_NE(msg.find(Path("broken.yaml")), std::string::npos) << msg;
  EXPECT_NE(msg.find(c.want), std::string::npos) << "want '" << c.want << "' in: " << msg;
}

const std::string kEye = "1., 0., 0., 0., 1., 0., 0., 0., 1.";

INSTANTIATE_TEST_SUITE_P(
    AllCases, BrokenCalibrationTest,
    ::testing::Values(
        BrokenCase{"NanInK1", "K1", Matrix(3, 3, "1000., 0., .nan, 0., 1000., 360., 0., 0., 1."),
                   "K1: element (0, 2) = nan: must be finite"},
        BrokenCase{"InfInT", "T", Matrix(3, 1, "-0.12, .inf, 0."), "T: element (1, 0) = inf"},
        BrokenCase{"NanInD2", "D2", Matrix(1, 5, "0., 0., .nan, 0., 0."), "D2: element (0, 2)"},
        BrokenCase{"NanInR", "R", Matrix(3, 3, "1., 0., 0., 0., .nan, 0., 0., 0., 1."),
                   "R: element (1, 1)"},
        BrokenCase{"K1NotSquare", "K1",
                   Matrix(3, 4, "1000., 0., 640., 0., 0., 1000., 360., 0., 0., 0., 1., 0."),
                   "K1: expected a 3x3 matrix, got 3x4"},
        BrokenCase{"RColumn", "R", Matrix(3, 1, "1., 0., 0."), "R: expected a 3x3 matrix, got 3x1"},
        BrokenCase{"TTwoValues", "T", Matrix(2, 1, "-0.12, 0."), "T: expected 3 values"},
        BrokenCase{"TMatrix", "T", Matrix(3, 3, kEye), "T: expected a 1xN or Nx1 matrix, got 3x3"},
        BrokenCase{"D1Matrix", "D1", Matrix(2, 3, "0., 0., 0., 0., 0., 0."),
                   "D1: expected a 1xN or Nx1"},
        BrokenCase{"DataCountMismatch", "K2",
                   Matrix(3, 3, "1005., 0., 635., 0., 1004., 365., 0., 0."),
                   "K2: malformed matrix"},
        BrokenCase{"K1Scalar", "K1", "1000", "K1: expected a matrix"},
        BrokenCase{"NegativeFx", "K2",
                   Matrix(3, 3, "-1005., 0., 635., 0., 1004., 365., 0., 0., 1."),
                   "K2: fx = -1005: must be > 0"},
        BrokenCase{"ZeroFy", "K1", Matrix(3, 3, "1000., 0., 640., 0., 0., 360., 0., 0., 1."),
                   "K1: fy = 0: must be > 0"},
        BrokenCase{"TransposedK", "K1",
                   Matrix(3, 3, "1000., 0., 0., 0., 1000., 0., 640., 360., 1."), "K1: bottom row"},
        BrokenCase{"SixCoefficients", "D1", Matrix(1, 6, "0., 0., 0., 0., 0., 0."),
                   "D1: 6 coefficients: must be 4, 5 or 8"},
        BrokenCase{"ThreeCoefficients", "D2", Matrix(3, 1, "0., 0., 0."), "D2: 3 coefficients"},
        BrokenCase{"RScaled", "R", Matrix(3, 3, "1.01, 0., 0., 0., 1.01, 0., 0., 0., 1.01"),
                   "R: max |R^T R - I|"},
        BrokenCase{"RAlmostOrthonormal", "R",
                   Matrix(3, 3, "1.00001, 0., 0., 0., 1., 0., 0., 0., 1."), "R: max |R^T R - I|"},
        BrokenCase{"RReflection", "R", Matrix(3, 3, "1., 0., 0., 0., 1., 0., 0., 0., -1."),
                   "R: det = -1: must be +1"},
        BrokenCase{"ZeroBaseline", "T", Matrix(3, 1, "0., 0., 0."),
                   "T: baseline |T| = 0 m: must be > 0"},
        BrokenCase{"ZeroWidth", "image_width", "0", "image_width = 0: must be > 0"},
        BrokenCase{"NegativeHeight", "image_height", "-720", "image_height = -720: must be > 0"},
        BrokenCase{"FractionalWidth", "image_width", "1280.5", "image_width: expected an integer"},
        BrokenCase{"TextWidth", "image_width", "wide", "image_width: expected an integer"},
        BrokenCase{"SizeDisagrees", "image_size", "[ 640, 480 ]", "image_size: disagrees"},
        BrokenCase{"SizeNotPair", "image_size", "[ 640 ]", "image_size: expected [width, height]"},
        BrokenCase{"AliasDisagrees", "M1",
                   Matrix(3, 3, "999., 0., 640., 0., 1000., 360., 0., 0., 1."),
                   "K1: both K1 and M1 are given and they differ"},
        BrokenCase{"NegativeRms", "rms_px", "-0.5", "rms_px = -0.5: must be finite and >= 0"},
        BrokenCase{
            "MultiChannel", "T",
            "!!opencv-matrix\n   rows: 1\n   cols: 1\n   dt: \"3d\"\n   data: [ -0.12, 0., 0. ]",
            "T: expected a single-channel matrix"}),
    [](const auto& info) { return std::string(info.param.name); });

class BrokenImageSizeTest : public TempDirTest {};

TEST_F(BrokenImageSizeTest, ZeroInImageSizeNamesTheEntry) {
  auto nodes = GoodNodes();
  nodes.erase("image_width");
  nodes.erase("image_height");
  nodes["image_size"] = "[ 0, 720 ]";
  WriteText(Path("size.yaml"), Yaml(nodes));
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("size.yaml")); });
  EXPECT_NE(msg.find("image_size[0] = 0: must be > 0"), std::string::npos) << msg;
}

TEST_F(BrokenImageSizeTest, NoSizeAtAll) {
  auto nodes = GoodNodes();
  nodes.erase("image_width");
  nodes.erase("image_height");
  WriteText(Path("size.yaml"), Yaml(nodes));
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("size.yaml")); });
  EXPECT_NE(msg.find("image_width: missing key (nor is image_size given)"), std::string::npos)
      << msg;
}

TEST_F(BrokenImageSizeTest, MissingM2NamesBothSpellings) {
  auto nodes = GoodNodes();
  nodes.erase("K2");
  WriteText(Path("k2.yaml"), Yaml(nodes));
  const std::string msg = InputErrorOf([&] { ReadStereoCalibration(Path("k2.yaml")); });
  EXPECT_NE(msg.find("K2: missing key (nor is M2 given)"), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// Validation and writing

TEST(ValidateStereoCalibrationTest, AcceptsFixtureAndNamesEachBadField) {
  EXPECT_TRUE(ValidateStereoCalibration(PythonFixture()).ok());
  struct Case {
    void (*mutate)(StereoCalibration&);
    const char* want;
  };
  const Case cases[] = {
      {[](StereoCalibration& c) { c.image_height = 0; }, "image_height = 0"},
      {[](StereoCalibration& c) { c.K1(0, 0) = 0; }, "K1: fx = 0"},
      {[](StereoCalibration& c) { c.K2(1, 1) = std::nan(""); }, "K2: element (1, 1)"},
      {[](StereoCalibration& c) { c.D1.clear(); }, "D1: 0 coefficients"},
      {[](StereoCalibration& c) { c.D2.push_back(0); }, "D2: 6 coefficients"},
      {[](StereoCalibration& c) { c.R = c.R * 2.0; }, "R: max |R^T R - I|"},
      {[](StereoCalibration& c) { c.R = -c.R; }, "R: det = -1"},
      {[](StereoCalibration& c) {
         c.T = {0, 0, 0};
       },
       "T: baseline"},
      {[](StereoCalibration& c) { c.T[2] = INFINITY; }, "T: element (2, 0)"},
      {[](StereoCalibration& c) { c.rms_px = std::nan(""); }, "rms_px = nan"},
  };
  for (const Case& c : cases) {
    StereoCalibration calib = PythonFixture();
    c.mutate(calib);
    const Status s = ValidateStereoCalibration(calib);
    ASSERT_FALSE(s.ok()) << c.want;
    EXPECT_EQ(s.message().rfind(c.want, 0), 0u)
        << "want prefix '" << c.want << "': " << s.message();
  }
}

using WriteStereoCalibrationTest = TempDirTest;

TEST_F(WriteStereoCalibrationTest, RoundTripsYamlYmlAndXmlExactly) {
  StereoCalibration c = PythonFixture();
  c.D2 = {0.1, -0.2, 0.003, 0.004, 0.05, 1e-3, -2e-4, 3.3333333333333333e-5};
  c.rms_px = 0.3141592653589793;
  for (const std::string name : {"calib.yaml", "calib.yml", "calib.xml"}) {
    WriteStereoCalibration(Path(name), c);
    ExpectSame(ReadStereoCalibration(Path(name)), c);
  }
  // Nothing but the three targets remains: the temporary files were renamed away.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(dir_)) {
    ++files;
    EXPECT_EQ(entry.path().filename().string().rfind(".tmp", 0), std::string::npos) << entry.path();
  }
  EXPECT_EQ(files, 3);
}

TEST_F(WriteStereoCalibrationTest, WritesTheCv2FileStorageLayout) {
  WriteStereoCalibration(Path("calib.yaml"), PythonFixture());
  const std::string text = ReadText(Path("calib.yaml"));
  EXPECT_EQ(text.rfind("%YAML:1.0\n---\n", 0), 0u) << text;
  EXPECT_NE(text.find("image_width: 1280\n"), std::string::npos) << text;
  EXPECT_NE(text.find("image_height: 720\n"), std::string::npos) << text;
  for (const std::string key : {"K1", "D1", "K2", "D2", "R", "T"}) {
    EXPECT_NE(text.find("\n" + key + ": !!opencv-matrix\n"), std::string::npos) << key << "\n"
                                                                                << text;
  }
  // Shapes as cv2.stereoCalibrate returns them: D 1x5, T 3x1; rms_px unknown so absent.
  EXPECT_NE(text.find("D1: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"), std::string::npos)
      << text;
  EXPECT_NE(text.find("T: !!opencv-matrix\n   rows: 3\n   cols: 1\n   dt: d\n"), std::string::npos)
      << text;
  EXPECT_EQ(text.find("rms_px"), std::string::npos) << text;

  // Read back with plain FileStorage, the way cv2.FileStorage(...).getNode(...) does.
  cv::FileStorage fs(Path("calib.yaml"), cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_EQ(static_cast<int>(fs["image_width"]), 1280);
  cv::Mat K1 = fs["K1"].mat();
  EXPECT_EQ(K1.type(), CV_64F);
  EXPECT_EQ(K1.at<double>(0, 2), 640);
}

TEST_F(WriteStereoCalibrationTest, RejectsBadExtensionAndInvalidCalibration) {
  std::string msg =
      InputErrorOf([&] { WriteStereoCalibration(Path("calib.txt"), PythonFixture()); });
  EXPECT_NE(msg.find("extension"), std::string::npos) << msg;
  StereoCalibration bad = PythonFixture();
  bad.T = {0, 0, 0};
  msg = InputErrorOf([&] { WriteStereoCalibration(Path("calib.yaml"), bad); });
  EXPECT_NE(msg.find("T: baseline"), std::string::npos) << msg;
  EXPECT_FALSE(fs::exists(Path("calib.yaml")));
}

TEST_F(WriteStereoCalibrationTest, UnwritableDirectoryIsProcessingError) {
  EXPECT_THROW(WriteStereoCalibration(Path("no_such_dir/calib.yaml"), PythonFixture()),
               ProcessingError);
}

TEST_F(WriteStereoCalibrationTest, FixtureSurvivesReadWriteRead) {
  for (const std::string name : {"python_cv2.yaml", "opencv_sample.xml", "image_size.yaml"}) {
    const StereoCalibration c = ReadStereoCalibration(kDir + name);
    WriteStereoCalibration(Path("copy.yaml"), c);
    ExpectSame(ReadStereoCalibration(Path("copy.yaml")), c);
  }
}

}  // namespace
}  // namespace reefmesh
