#include "io/image_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

class ImageIoTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("reefmesh_image_io_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  std::vector<std::string> Files() const {
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir_))
      names.push_back(e.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
  }
  fs::path dir_;
};

// Returns the InputError message of ReadImage(path, "--left"), or fails.
std::string ReadError(const std::string& path) {
  try {
    ReadImage(path, "--left");
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "ReadImage(" << path << ") did not throw InputError";
  return "";
}

// A 16-bit ramp that uses the high byte, so an 8-bit path would lose it.
cv::Mat Ramp16(int rows, int cols, int channels) {
  cv::Mat image(rows, cols, CV_16UC(channels));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols * channels; ++c) {
      image.ptr<uint16_t>(r)[c] = static_cast<uint16_t>((r * 4099 + c * 257) % 65536);
    }
  }
  return image;
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST_F(ImageIoTest, MissingFileNamesInputAndPath) {
  const std::string msg = ReadError(Path("missing.png"));
  EXPECT_NE(msg.find("--left"), std::string::npos) << msg;
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
  EXPECT_NE(msg.find(Path("missing.png")), std::string::npos) << msg;
}

TEST_F(ImageIoTest, EmptyFile) {
  std::ofstream(Path("empty.png")).close();
  const std::string msg = ReadError(Path("empty.png"));
  EXPECT_NE(msg.find("empty"), std::string::npos) << msg;
  EXPECT_NE(msg.find(Path("empty.png")), std::string::npos) << msg;
}

TEST_F(ImageIoTest, UndecodableFile) {
  std::ofstream(Path("garbage.png"), std::ios::binary) << "this is not a PNG, just text\n";
  const std::string msg = ReadError(Path("garbage.png"));
  EXPECT_NE(msg.find("cannot"), std::string::npos) << msg;
  EXPECT_NE(msg.find(Path("garbage.png")), std::string::npos) << msg;
}

TEST_F(ImageIoTest, TruncatedPngIsUndecodable) {
  WriteImage(Path("full.png"), Ramp16(32, 32, 1));
  std::ifstream in(Path("full.png"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(bytes.size(), 64u);
  std::ofstream(Path("cut.png"), std::ios::binary) << bytes.substr(0, 64);
  EXPECT_NE(ReadError(Path("cut.png")).find(Path("cut.png")), std::string::npos);
}

TEST_F(ImageIoTest, DirectoryIsNotAnImage) {
  fs::create_directories(Path("frames.png"));
  EXPECT_NE(ReadError(Path("frames.png")).find("directory"), std::string::npos);
}

TEST_F(ImageIoTest, SixteenBitPngRoundTrip) {
  for (int channels : {1, 3}) {
    const cv::Mat image = Ramp16(17, 23, channels);
    const std::string path = Path("ramp" + std::to_string(channels) + ".png");
    WriteImage(path, image);
    const cv::Mat back = ReadImage(path);
    EXPECT_EQ(back.type(), image.type()) << channels;
    EXPECT_TRUE(SameImage(back, image)) << channels;
  }
}

TEST_F(ImageIoTest, EightBitGreyStaysGreyAndAlphaIsDropped) {
  cv::Mat grey(5, 7, CV_8UC1);
  cv::randu(grey, 0, 256);
  WriteImage(Path("grey.png"), grey);
  EXPECT_TRUE(SameImage(ReadImage(Path("grey.png")), grey));

  cv::Mat bgra(4, 6, CV_8UC4, cv::Scalar(10, 20, 30, 128));
  WriteImage(Path("bgra.png"), bgra);
  const cv::Mat back = ReadImage(Path("bgra.png"));
  EXPECT_EQ(back.type(), CV_8UC3);
  EXPECT_TRUE(SameImage(back, cv::Mat(4, 6, CV_8UC3, cv::Scalar(10, 20, 30))));
}

TEST_F(ImageIoTest, AtomicWriteLeavesOnlyTheTarget) {
  WriteImage(Path("out.png"), Ramp16(8, 8, 1));
  WriteImage(Path("out.png"), Ramp16(9, 9, 1));  // overwrite in place
  EXPECT_EQ(Files(), std::vector<std::string>{"out.png"});
  EXPECT_EQ(ReadImage(Path("out.png")).rows, 9);
}

TEST_F(ImageIoTest, FailedWriteLeavesNothing) {
  // An encoder failure (OpenCV rejects an empty image) must not leave a temporary file.
  EXPECT_THROW(WriteImage(Path("out.png"), cv::Mat()), ProcessingError);
  EXPECT_TRUE(Files().empty());
}

TEST_F(ImageIoTest, UnknownExtensionIsInputError) {
  EXPECT_THROW(WriteImage(Path("out.notanimage"), Ramp16(4, 4, 1)), InputError);
  EXPECT_THROW(WriteImage(Path("no_extension"), Ramp16(4, 4, 1)), InputError);
  EXPECT_TRUE(Files().empty());
}

TEST_F(ImageIoTest, MissingDirectoryIsProcessingError) {
  EXPECT_THROW(WriteImage(Path("no_dir/out.png"), Ramp16(4, 4, 1)), ProcessingError);
}

}  // namespace
}  // namespace reefmesh
