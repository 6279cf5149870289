#include "io/colmap_model.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "util/status.h"

namespace reefmesh {
namespace {

namespace fs = std::filesystem;

// Two cameras (left OPENCV, right FULL_OPENCV), two stereo pairs = 4 images, 3 points; image 4
// observes nothing (its POINTS2D line is empty).
struct Model {
  std::vector<ColmapCamera> cameras;
  std::vector<ColmapImage> images;
  std::vector<ColmapPoint> points;
};

Model SmallModel() {
  Model m;
  const cv::Matx33d K_left(800, 0, 479.5, 0, 805, 269.5, 0, 0, 1);
  const cv::Matx33d K_right(790, 0, 481.25, 0, 792, 270.75, 0, 0, 1);
  m.cameras.push_back(
      ColmapCameraFromCalibration(1, K_left, {-0.1, 0.02, 0.001, -0.002}, 960, 540));
  m.cameras.push_back(
      ColmapCameraFromCalibration(2, K_right, {-0.12, 0.03, 0.0005, 0.001, -0.004}, 960, 540));
  auto image = [](int id, int camera, double x, std::string name) {
    ColmapImage im;
    im.image_id = id;
    im.camera_id = camera;
    im.name = std::move(name);
    im.cam_from_world_rotation =
        Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * id, Eigen::Vector3d(0, 0, 1)));
    im.cam_from_world_translation = Eigen::Vector3d(-x, 0.01 * id, 0.0);
    return im;
  };
  m.images = {image(1, 1, 0.0, "left/000000.png"), image(2, 2, 0.1, "right/000000.png"),
              image(3, 1, 0.5, "left/000030.png"), image(4, 2, 0.6, "right/000030.png")};
  m.images[0].points2d = {{100.25, 200.5}, {300, 40}, {5, 6}};
  m.images[0].point3d_ids = {10, 11, -1};
  m.images[1].points2d = {{90, 201}, {400.75, 100.125}};
  m.images[1].point3d_ids = {10, 12};
  m.images[2].points2d = {{310, 45}, {410, 99}, {120, 190}};
  m.images[2].point3d_ids = {11, 12, 10};
  auto point = [](int64_t id, Eigen::Vector3d xyz, std::vector<std::pair<int, int>> track) {
    ColmapPoint p;
    p.point3d_id = id;
    p.xyz = xyz;
    p.r = 200;
    p.g = 100;
    p.b = static_cast<uint8_t>(id);
    p.error_px = 0.25;
    p.track = std::move(track);
    return p;
  };
  m.points = {point(10, {0.1, 0.2, 2.0}, {{1, 0}, {2, 0}, {3, 2}}),
              point(11, {-0.3, 0.05, 2.2}, {{1, 1}, {3, 0}}),
              point(12, {0.4, -0.1, 1.9}, {{2, 1}, {3, 1}})};
  return m;
}

fs::path TempDir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("reefmesh_colmap_test_" + std::to_string(getpid())) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Removes a TempDir and, once empty, the per-process folder above it.
void RemoveTempDir(const fs::path& dir) {
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::remove(dir.parent_path(), ec);  // fails, harmlessly, while other tests' folders remain
}

int RunShell(const std::string& command) {
  // COLMAP links Qt; without a display it needs the offscreen platform.
  return std::system(("QT_QPA_PLATFORM=offscreen " + command + " > /dev/null 2>&1").c_str());
}

// Data lines (not comments) of a COLMAP text file; empty lines kept (an empty POINTS2D line).
std::vector<std::string> DataLines(const fs::path& path) {
  std::ifstream in(path);
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '#') continue;
    lines.push_back(line);
  }
  while (!lines.empty() && lines.back().empty() && lines.size() % 2 == 1) lines.pop_back();
  return lines;
}

std::vector<double> Numbers(const std::string& line, size_t skip_words = 0) {
  std::istringstream in(line);
  std::string word;
  std::vector<double> out;
  for (size_t i = 0; in >> word; ++i) {
    if (i >= skip_words) out.push_back(std::stod(word));
  }
  return out;
}

TEST(ColmapModelTest, CameraFromCalibrationPicksTheModel) {
  const cv::Matx33d K(800, 0, 320, 0, 810, 240, 0, 0, 1);
  ColmapCamera c = ColmapCameraFromCalibration(3, K, {0.1, -0.2, 0.01, 0.02, 0.0}, 640, 480);
  EXPECT_EQ(c.model, "OPENCV");
  EXPECT_EQ(c.params, (std::vector<double>{800, 810, 320, 240, 0.1, -0.2, 0.01, 0.02}));
  c = ColmapCameraFromCalibration(3, K, {0.1, -0.2, 0.01, 0.02, 0.3}, 640, 480);
  EXPECT_EQ(c.model, "FULL_OPENCV");
  EXPECT_EQ(c.params,
            (std::vector<double>{800, 810, 320, 240, 0.1, -0.2, 0.01, 0.02, 0.3, 0, 0, 0}));
  EXPECT_EQ(ColmapCameraFromCalibration(3, K, {0.1, -0.2, 0.01, 0.02}, 640, 480).model, "OPENCV");
  const cv::Matx33d skewed(800, 2, 320, 0, 810, 240, 0, 0, 1);
  EXPECT_THROW(ColmapCameraFromCalibration(3, skewed, {0, 0, 0, 0}, 640, 480), InputError);
  EXPECT_THROW(ColmapCameraFromCalibration(3, K, {0, 0, 0}, 640, 480), InputError);
  EXPECT_THROW(ColmapCameraFromCalibration(3, K, {0, 0, 0, 0}, 0, 480), InputError);
}

TEST(ColmapModelTest, WritesTheDocumentedTextFormat) {
  const Model m = SmallModel();
  const fs::path dir = TempDir("format");
  WriteColmapTextModel(dir.string(), m.cameras, m.images, m.points);
  std::ifstream in(dir / "images.txt");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("# Image list with two lines of data per image:\n"
                      "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                      "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
                      "# Number of images: 4, mean observations per image: 1.75\n"),
            std::string::npos)
      << text;
  // Image 4 has an empty POINTS2D line: the file ends with its name line and an empty line.
  EXPECT_EQ(text.substr(text.size() - 18), "right/000030.png\n\n");
  const std::vector<std::string> lines = DataLines(dir / "images.txt");
  ASSERT_EQ(lines.size(), 8u);
  // OpenCV pixel (100.25, 200.5) is COLMAP's (100.75, 201).
  EXPECT_EQ(Numbers(lines[1]),
            (std::vector<double>{100.75, 201, 10, 300.5, 40.5, 11, 5.5, 6.5, -1}));
  const std::vector<std::string> cams = DataLines(dir / "cameras.txt");
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(cams[0].rfind("1 OPENCV 960 540 800 805 480 270 ", 0), 0u) << cams[0];
  EXPECT_EQ(cams[1].rfind("2 FULL_OPENCV 960 540 790 792 481.75 271.25 ", 0), 0u) << cams[1];
  std::ifstream pin(dir / "points3D.txt");
  std::string ptext((std::istreambuf_iterator<char>(pin)), std::istreambuf_iterator<char>());
  EXPECT_NE(ptext.find("# Number of points: 3, mean track length: 2.3333333333333335\n"),
            std::string::npos)
      << ptext;
  EXPECT_NE(ptext.find("\n11 -0.29999999999999999 0.050000000000000003 2.2000000000000002 200 100 "
                       "11 0.25 1 1 3 0\n"),
            std::string::npos)
      << ptext;
  RemoveTempDir(dir);
}

TEST(ColmapModelTest, ColmapReadsConvertsAndAnalysesTheModel) {
  if (RunShell("command -v colmap") != 0) {
    FAIL() << "colmap is not on PATH: install the Debian package 'colmap' (apt-get install "
              "colmap; .ci/install-deps lists it)";
  }
  const Model m = SmallModel();
  const fs::path txt = TempDir("txt"), bin = TempDir("bin"), back = TempDir("back");
  WriteColmapTextModel(txt.string(), m.cameras, m.images, m.points);
  ASSERT_EQ(RunShell("colmap model_analyzer --path " + txt.string()), 0);
  ASSERT_EQ(RunShell("colmap model_converter --input_path " + txt.string() + " --output_path " +
                     bin.string() + " --output_type BIN"),
            0);
  ASSERT_TRUE(fs::exists(bin / "points3D.bin"));
  ASSERT_EQ(RunShell("colmap model_converter --input_path " + bin.string() + " --output_path " +
                     back.string() + " --output_type TXT"),
            0);

  // Cameras: by id, parameters as written (COLMAP's convention, +0.5 on cx, cy).
  std::map<int, std::vector<double>> cams;
  std::map<int, std::string> models;
  for (const std::string& line : DataLines(back / "cameras.txt")) {
    std::istringstream in(line);
    int id;
    std::string model;
    in >> id >> model;
    models[id] = model;
    cams[id] = Numbers(line, 2);
  }
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_EQ(models[1], "OPENCV");
  EXPECT_EQ(models[2], "FULL_OPENCV");
  ASSERT_EQ(cams[1].size(), 2u + 8u);
  EXPECT_DOUBLE_EQ(cams[1][2], 800);
  EXPECT_DOUBLE_EQ(cams[1][4], 479.5 + 0.5);
  EXPECT_DOUBLE_EQ(cams[1][5], 269.5 + 0.5);
  ASSERT_EQ(cams[2].size(), 2u + 12u);
  EXPECT_DOUBLE_EQ(cams[2][10], -0.004);  // k3

  // Images: two lines each, by id.
  const std::vector<std::string> lines = DataLines(back / "images.txt");
  ASSERT_EQ(lines.size(), 8u);
  std::map<int, std::pair<std::vector<double>, std::vector<double>>> images;
  for (size_t i = 0; i + 1 < lines.size(); i += 2) {
    const std::vector<double> head = Numbers(lines[i].substr(0, lines[i].rfind(' ')));
    images[static_cast<int>(head[0])] = {head, Numbers(lines[i + 1])};
  }
  ASSERT_EQ(images.size(), 4u);
  const Eigen::Quaterniond q3 = m.images[2].cam_from_world_rotation;
  EXPECT_NEAR(images[3].first[1], q3.w(), 1e-12);
  EXPECT_NEAR(images[3].first[4], q3.z(), 1e-12);
  EXPECT_NEAR(images[3].first[5], -0.5, 1e-12);  // TX
  EXPECT_EQ(images[3].first[8], 1);              // camera
  EXPECT_TRUE(images[4].second.empty());
  ASSERT_EQ(images[2].second.size(), 6u);
  EXPECT_DOUBLE_EQ(images[2].second[3], 400.75 + 0.5);
  EXPECT_DOUBLE_EQ(images[2].second[4], 100.125 + 0.5);
  EXPECT_EQ(images[2].second[5], 12);

  // Points, by id, with their tracks.
  std::map<int64_t, std::vector<double>> points;
  for (const std::string& line : DataLines(back / "points3D.txt")) {
    if (line.empty()) continue;
    const std::vector<double> v = Numbers(line);
    points[static_cast<int64_t>(v[0])] = v;
  }
  ASSERT_EQ(points.size(), 3u);
  ASSERT_EQ(points[10].size(), 8u + 2 * 3);
  EXPECT_DOUBLE_EQ(points[10][3], 2.0);
  EXPECT_EQ(points[10][6], 10);  // B
  EXPECT_EQ(points[11].size(), 8u + 2 * 2);
  for (const fs::path& d : {txt, bin, back}) RemoveTempDir(d);
}

TEST(ColmapModelTest, InconsistentModelsAreInputErrors) {
  const fs::path dir = TempDir("broken");
  auto expect_error = [&](const Model& m, const std::string& needle) {
    try {
      WriteColmapTextModel(dir.string(), m.cameras, m.images, m.points);
      ADD_FAILURE() << "no exception; expected " << needle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  Model m = SmallModel();
  m.points[0].track[1] = {7, 0};
  expect_error(m, "point3d 10 track element (7, 0): no such image");
  m = SmallModel();
  m.points[0].track[1] = {2, 5};
  expect_error(m, "has 2 points2d");
  m = SmallModel();
  m.images[0].point3d_ids[2] = 99;
  expect_error(m, "point2d 2 refers to point3d 99, which is not given");
  m = SmallModel();
  m.images[0].point3d_ids[2] = 12;  // not in 12's track
  expect_error(m, "point3d 12: 3 points2d refer to it but its track has 2 elements");
  m = SmallModel();
  m.points[1].track[0] = {1, 0};  // that point2d observes point 10
  expect_error(m, "that point2d refers to point3d 10");
  m = SmallModel();
  m.images[3].camera_id = 5;
  expect_error(m, "refers to camera 5");
  m = SmallModel();
  m.cameras[1].camera_id = 1;
  expect_error(m, "camera 1 appears twice");
  m = SmallModel();
  m.cameras[0].model = "FISHEYE";
  expect_error(m, "model 'FISHEYE'");
  m = SmallModel();
  m.images[1].name = "right 000000.png";
  expect_error(m, "without whitespace");
  // Nothing was written under the final names.
  EXPECT_FALSE(fs::exists(dir / "images.txt"));
  RemoveTempDir(dir);
}

}  // namespace
}  // namespace reefmesh
