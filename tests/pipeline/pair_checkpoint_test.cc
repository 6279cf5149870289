#include "pair_checkpoint.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <utility>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

fs::path TestDir() {
  const fs::path dir =
      fs::path(::testing::TempDir()) /
      ("pair_checkpoint_" +
       std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Every field filled with distinct, non-round values (NaN where the format allows "unknown").
PairObservation Example(const cv::Mat& descriptors) {
  PairObservation p;
  p.pair_index = 123456789012;
  p.left_frame = -7;
  p.left_time_s = 1.0 / 3.0;
  const int points = 4, keypoints = descriptors.rows;
  for (int i = 0; i < points; ++i) {
    p.left_px.emplace_back(10.1 + i / 7.0, 20.2 - i / 9.0);
    p.right_px.emplace_back(5.5 + i / 11.0, 20.3 + i * M_PI);
    p.point_in_left.emplace_back(0.1 * i + 1e-17, -0.2 / (i + 1), 2.0 + std::sqrt(2.0) * i);
    p.colors.emplace_back(i, 255 - i, 7 * i);
    p.point_keypoint.push_back(keypoints - 1 - i);
  }
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int k = 0; k < keypoints; ++k) {
    p.keypoints_px.emplace_back(k * 1.25f + 0.1f, 479.9f - k);
    p.keypoint_response.push_back(1.0f / (k + 3));
    p.keypoint_colors.emplace_back(3 * k, 200, 255 - k);
    p.keypoint_in_left.push_back(k % 2 ? cv::Vec3f(nan, nan, nan)
                                       : cv::Vec3f(0.1f * k, -0.3f, 1.7f));
  }
  p.keypoint_descriptors = descriptors;
  for (int i = 0; i < 3; ++i) {
    p.dense_in_left.emplace_back(0.01f * i, 0.02f, 2.5f - 0.001f * i);
    p.dense_colors.emplace_back(9, i, 99);
  }
  return p;
}

template <typename T>
bool SameBytes(const std::vector<T>& a, const std::vector<T>& b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

void ExpectIdentical(const PairObservation& a, const PairObservation& b) {
  EXPECT_EQ(a.pair_index, b.pair_index);
  EXPECT_EQ(a.left_frame, b.left_frame);
  EXPECT_EQ(std::memcmp(&a.left_time_s, &b.left_time_s, sizeof(double)), 0);
  EXPECT_TRUE(SameBytes(a.left_px, b.left_px));
  EXPECT_TRUE(SameBytes(a.right_px, b.right_px));
  EXPECT_TRUE(SameBytes(a.point_in_left, b.point_in_left));
  EXPECT_TRUE(SameBytes(a.colors, b.colors));
  EXPECT_TRUE(SameBytes(a.point_keypoint, b.point_keypoint));
  EXPECT_TRUE(SameBytes(a.keypoints_px, b.keypoints_px));
  EXPECT_TRUE(SameBytes(a.keypoint_response, b.keypoint_response));
  EXPECT_TRUE(SameBytes(a.keypoint_colors, b.keypoint_colors));
  EXPECT_TRUE(SameBytes(a.keypoint_in_left, b.keypoint_in_left));  // NaNs too, bit for bit
  EXPECT_TRUE(SameBytes(a.dense_in_left, b.dense_in_left));
  EXPECT_TRUE(SameBytes(a.dense_colors, b.dense_colors));
  for (const auto& [ia, ib] :
       {std::pair{&a.motion_gray, &b.motion_gray}, std::pair{&a.motion_color, &b.motion_color}}) {
    ASSERT_EQ(ia->type(), ib->type());
    ASSERT_EQ(ia->size(), ib->size());
    if (!ia->empty()) {
      EXPECT_EQ(cv::norm(*ia, *ib, cv::NORM_INF), 0.0);
    }
  }
  const cv::Mat& da = a.keypoint_descriptors;
  const cv::Mat& db = b.keypoint_descriptors;
  ASSERT_EQ(da.type(), db.type());
  ASSERT_EQ(da.size(), db.size());
  for (int r = 0; r < da.rows; ++r)
    EXPECT_EQ(std::memcmp(da.ptr(r), db.ptr(r), da.cols * da.elemSize()), 0) << "row " << r;
}

TEST(PairCheckpointTest, RoundTripIsExactForEveryDescriptorKind) {
  const fs::path dir = TestDir();
  cv::Mat sift(6, 128, CV_32F), floats(6, 64, CV_32F), orb(6, 32, CV_8U);
  cv::RNG rng(3);
  // SIFT: whole numbers in [0, 255] (stored as bytes); AKAZE-like: arbitrary floats; ORB: bits.
  cv::Mat whole(6, 128, CV_8U);
  rng.fill(whole, cv::RNG::UNIFORM, 0, 256);
  whole.convertTo(sift, CV_32F);
  rng.fill(floats, cv::RNG::UNIFORM, -1.0, 1.0);
  floats.at<float>(0, 0) = 12.0f;  // one whole number does not make the row bytes
  rng.fill(orb, cv::RNG::UNIFORM, 0, 256);
  // A descriptor block that is a view into a wider matrix (not continuous).
  cv::Mat wide(6, 200, CV_32F);
  rng.fill(wide, cv::RNG::UNIFORM, 0.0, 1.0);
  const cv::Mat view = wide.colRange(10, 138);
  ASSERT_FALSE(view.isContinuous());
  int n = 0;
  for (const cv::Mat& d : {sift, floats, orb, view}) {
    const std::string path = (dir / ("pair" + std::to_string(n++) + ".bin")).string();
    const PairObservation p = Example(d);
    WritePairCheckpoint(path, p);
    const PairObservation q = ReadPairCheckpoint(path);
    SCOPED_TRACE(path);
    ExpectIdentical(p, q);
  }
  // SIFT descriptors take a quarter of the float size on disk.
  EXPECT_LT(fs::file_size(dir / "pair0.bin"), 6 * 128 + 1000);
  EXPECT_GT(fs::file_size(dir / "pair1.bin"), 6 * 64 * 4);
}

// The motion-stereo images are stored losslessly: a resumed run matches the same pixels.
TEST(PairCheckpointTest, MotionStereoImagesRoundTripExactly) {
  const fs::path dir = TestDir();
  cv::Mat descriptors(3, 128, CV_32F, cv::Scalar(1));
  PairObservation p = Example(descriptors);
  cv::RNG rng(11);
  cv::Mat grey(27, 48, CV_8UC1), colour(40, 60, CV_8UC3);
  rng.fill(grey, cv::RNG::UNIFORM, 0, 256);
  rng.fill(colour, cv::RNG::UNIFORM, 0, 256);
  p.motion_gray = grey;
  p.motion_color = colour(cv::Rect(5, 6, 48, 27));  // a view, not continuous
  const std::string path = (dir / "images.bin").string();
  WritePairCheckpoint(path, p);
  ExpectIdentical(p, ReadPairCheckpoint(path));
  // Grey only (a grey recording): the colour image stays grey.
  p.motion_color = grey;
  WritePairCheckpoint(path, p);
  const PairObservation q = ReadPairCheckpoint(path);
  EXPECT_EQ(q.motion_color.type(), CV_8UC1);
  ExpectIdentical(p, q);
}

TEST(PairCheckpointTest, EmptyPairRoundTrips) {
  const std::string path = (TestDir() / "empty.bin").string();
  PairObservation p;
  p.pair_index = 5;
  WritePairCheckpoint(path, p);
  const PairObservation q = ReadPairCheckpoint(path);
  EXPECT_EQ(q.pair_index, 5);
  EXPECT_EQ(q.size(), 0u);
  EXPECT_TRUE(q.keypoint_descriptors.empty());
  EXPECT_TRUE(q.keypoint_in_left.empty());
}

std::string ReadError(const std::string& path) {
  try {
    ReadPairCheckpoint(path);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(PairCheckpointTest, TruncatedFileThrowsNamingThePath) {
  const fs::path dir = TestDir();
  const std::string full = (dir / "full.bin").string();
  cv::Mat d(5, 128, CV_32F);
  cv::RNG(4).fill(d, cv::RNG::UNIFORM, 0.0, 1.0);
  WritePairCheckpoint(full, Example(d));
  std::ifstream in(full, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 1000u);
  // Cuts inside the header and the first fields, then through the rest, and just short.
  std::vector<size_t> lengths;
  for (size_t length = 0; length < 80; ++length) lengths.push_back(length);
  for (size_t length = 80; length < bytes.size(); length += 53) lengths.push_back(length);
  for (size_t short_by = 1; short_by <= 8; ++short_by) lengths.push_back(bytes.size() - short_by);
  const std::string cut = (dir / "cut.bin").string();
  for (const size_t length : lengths) {
    std::ofstream(cut, std::ios::binary | std::ios::trunc).write(bytes.data(), length);
    const std::string message = ReadError(cut);
    ASSERT_NE(message.find(cut), std::string::npos)
        << "length " << length << ": '" << message << "'";
  }
}

TEST(PairCheckpointTest, ForeignOrMissingFileThrowsNamingThePath) {
  const fs::path dir = TestDir();
  const std::string text = (dir / "points.ply").string();
  std::ofstream(text) << "ply\nformat binary_little_endian 1.0\nelement vertex 0\nend_header\n";
  std::string message = ReadError(text);
  EXPECT_NE(message.find(text), std::string::npos) << message;
  // An older format version is foreign too.
  const std::string old = (dir / "old.bin").string();
  WritePairCheckpoint(old, Example(cv::Mat()));
  {
    std::fstream f(old, std::ios::binary | std::ios::in | std::ios::out);
    f.seekp(7);
    f.put('1');
  }
  message = ReadError(old);
  EXPECT_NE(message.find(old), std::string::npos) << message;
  const std::string missing = (dir / "missing.bin").string();
  message = ReadError(missing);
  EXPECT_NE(message.find(missing), std::string::npos) << message;
}

}  // namespace
}  // namespace reefmesh
