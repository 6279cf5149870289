// pipeline/calibrate_command.cc end to end on files: folders, videos, outputs and bad input.
#include "calibrate_command.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "calib_test_util.h"
#include "io/calibration.h"
#include "io/video_writer.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

using testing::kChessboardDir;
using testing::kChessboardIds;

fs::path FreshDir(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("reefmesh_calibrate_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

CalibrateOptions SampleOptions() {
  CalibrateOptions o;
  o.board = testing::SampleBoard();
  return o;
}

std::string ReadText(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string ErrorOf(const CalibrateCommandArgs& args, const CalibrateOptions& options) {
  try {
    RunCalibrateCommand(args, options);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no InputError";
}

TEST(CalibrateCommandTest, SampleFoldersGiveTheRigAndAReadableFile) {
  const fs::path dir = FreshDir("folders");
  CalibrateCommandArgs args;
  args.left = kChessboardDir + "/left*.jpg";
  args.right = kChessboardDir + "/right*.jpg";
  args.out_path = (dir / "calib.yaml").string();
  args.report_dir = (dir / "report").string();
  const CalibrateSummary s = RunCalibrateCommand(args, SampleOptions());
  EXPECT_EQ(s.inputs, 13);
  EXPECT_EQ(s.board_found, 13);
  EXPECT_LT(s.mean_rectified_dy_px, 0.5);

  // The main file is read as it is by every other command.
  const StereoCalibration c = ReadStereoCalibration(args.out_path);
  EXPECT_EQ(c.image_width, 640);
  EXPECT_EQ(c.image_height, 480);
  EXPECT_LT(c.rms_px, 0.5);
  EXPECT_GT(c.K1(0, 0), 530.0);
  EXPECT_LT(c.K1(0, 0), 545.0);
  EXPECT_NEAR(c.baseline_m(), 0.0836, 0.02 * 0.0836);
  EXPECT_DOUBLE_EQ(c.baseline_m(), s.result.calibration.baseline_m());

  // The metadata sits beside the calibration keys.
  cv::FileStorage fs(args.out_path, cv::FileStorage::READ);
  EXPECT_EQ(static_cast<int>(fs["board_cols"]), 9);
  EXPECT_EQ(static_cast<int>(fs["board_rows"]), 6);
  EXPECT_DOUBLE_EQ(static_cast<double>(fs["square_m"]), 0.025);
  EXPECT_FALSE(static_cast<std::string>(fs["date"]).empty());
  EXPECT_FALSE(static_cast<std::string>(fs["software_version"]).empty());
  EXPECT_EQ(fs["views"].size(), s.result.views.size());
  EXPECT_EQ(static_cast<std::string>(fs["views"][0]["name"]), "left01.jpg/right01.jpg");

  const nlohmann::json j = nlohmann::json::parse(ReadText(dir / "report" / "report.json"));
  EXPECT_EQ(j["views"].size() + j["dropped_views"].size(), 13u);
  EXPECT_NEAR(j["baseline_m"].get<double>(), c.baseline_m(), 1e-12);
  const std::string html = ReadText(dir / "report" / "report.html");
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_NE(html.find("alt=\"rectified pair\" src=\"data:image/png;base64,"), std::string::npos);
  EXPECT_NE(html.find("alt=\"left coverage\" src=\"data:image/png;base64,"), std::string::npos);
  // Nothing but the outputs is left in the folder (atomic writes clean up).
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator{}), 2);
}

TEST(CalibrateCommandTest, XmlOutputIsReadableToo) {
  const fs::path dir = FreshDir("xml");
  CalibrateCommandArgs args{kChessboardDir + "/left*.jpg", kChessboardDir + "/right*.jpg",
                            (dir / "calib.xml").string(), ""};
  CalibrateOptions options = SampleOptions();
  options.solver.intrinsics = StereoIntrinsics::kFixed;
  options.solver.distortion = DistortionModel::kRational;
  RunCalibrateCommand(args, options);
  const StereoCalibration c = ReadStereoCalibration(args.out_path);
  EXPECT_EQ(c.D1.size(), 8u);
  cv::FileStorage fs(args.out_path, cv::FileStorage::READ);
  EXPECT_EQ(static_cast<std::string>(fs["distortion_model"]), "rational");
}

// Copies some sample pairs into left/ and right/ folders; returns the folder.
fs::path CopyPairs(const std::string& name, const std::vector<std::string>& ids) {
  const fs::path dir = FreshDir(name);
  fs::create_directories(dir / "left");
  fs::create_directories(dir / "right");
  for (const std::string& id : ids) {
    fs::copy_file(kChessboardDir + "/left" + id + ".jpg", dir / "left" / ("img" + id + ".jpg"));
    fs::copy_file(kChessboardDir + "/right" + id + ".jpg", dir / "right" / ("img" + id + ".jpg"));
  }
  return dir;
}

TEST(CalibrateCommandTest, TooFewBoardsSaysHowManyAndNamesTheFiles) {
  const fs::path dir = CopyPairs("few", {"01", "02", "03"});
  // A pair without a board in the left image.
  cv::imwrite((dir / "left" / "img04.jpg").string(), cv::Mat(480, 640, CV_8UC1, cv::Scalar(100)));
  fs::copy_file(kChessboardDir + "/right04.jpg", dir / "right" / "img04.jpg");
  const CalibrateCommandArgs args{(dir / "left").string(), (dir / "right").string(),
                                  (dir / "calib.yaml").string(), ""};
  const std::string e = ErrorOf(args, SampleOptions());
  EXPECT_NE(e.find("only 3 of 4 pairs"), std::string::npos) << e;
  EXPECT_NE(e.find("img01.jpg/img01.jpg"), std::string::npos) << e;
  EXPECT_NE(e.find("Right only: img04.jpg/img04.jpg"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(dir / "calib.yaml"));
}

TEST(CalibrateCommandTest, ImagesOfDifferentSizeAreAnInputError) {
  const fs::path dir = CopyPairs("sizes", kChessboardIds);
  cv::Mat big;
  cv::resize(cv::imread(kChessboardDir + "/right05.jpg"), big, cv::Size(800, 600));
  cv::imwrite((dir / "right" / "img05.jpg").string(), big);
  const CalibrateCommandArgs args{(dir / "left").string(), (dir / "right").string(),
                                  (dir / "calib.yaml").string(), ""};
  const std::string e = ErrorOf(args, SampleOptions());
  EXPECT_NE(e.find("different size"), std::string::npos) << e;
  EXPECT_NE(e.find("img05.jpg is 800x600"), std::string::npos) << e;
}

TEST(CalibrateCommandTest, UnpairedOrMixedInputsAreInputErrors) {
  const fs::path dir = CopyPairs("unpaired", {"01", "02"});
  fs::remove(dir / "right" / "img02.jpg");
  CalibrateCommandArgs args{(dir / "left").string(), (dir / "right").string(),
                            (dir / "calib.yaml").string(), ""};
  EXPECT_NE(ErrorOf(args, SampleOptions()).find("--left has 2 images, --right 1"),
            std::string::npos);
  args.right = kChessboardDir + "/left01.jpg";  // a file: taken for a video
  EXPECT_NE(ErrorOf(args, SampleOptions()).find("two image folders or two videos"),
            std::string::npos);
  args.left = (dir / "nothing").string();
  args.right = (dir / "nothing").string();
  EXPECT_NE(ErrorOf(args, SampleOptions()).find("no such folder or video"), std::string::npos);
}

// Writes the sample pairs as two MJPEG videos; the right one starts `lead` frames earlier.
void WriteVideos(const fs::path& dir, int lead) {
  cv::VideoWriter writer[2];
  const char* names[2] = {"left.avi", "right.avi"};
  for (int k = 0; k < 2; ++k) {
    writer[k].open((dir / names[k]).string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                   cv::Size(640, 480), /*isColor=*/true);
    ASSERT_TRUE(writer[k].isOpened());
  }
  for (int i = 0; i < lead; ++i) writer[1] << cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(80));
  for (const std::string& id : kChessboardIds) {
    writer[0] << cv::imread(kChessboardDir + "/left" + id + ".jpg");
    writer[1] << cv::imread(kChessboardDir + "/right" + id + ".jpg");
  }
}

// The same pairs as H.264 videos with audio: clicks heard by both cameras, the right track
// delayed by `lead` frames as the right video is.
void WriteVideosWithAudio(const fs::path& dir, int lead) {
  constexpr int kFps = 10, kRate = 48000;
  VideoWriterOptions o;
  o.width = 640;
  o.height = 480;
  o.fps = kFps;
  o.gop_frames = 5;
  o.x264_preset = "ultrafast";
  o.crf = 12;  // sharp enough that every board is found after encoding
  o.audio_sample_rate_hz = kRate;
  const int frames = static_cast<int>(kChessboardIds.size()) + lead;
  std::vector<float> sound(static_cast<size_t>(frames) * kRate / kFps + kRate, 0.f);
  cv::RNG rng(7);
  for (int c = 0; c < 6; ++c) {  // decaying clicks at irregular times
    const size_t at = static_cast<size_t>(rng.uniform(0.1, 1.2) * kRate);
    for (int k = 0; k < 600; ++k)
      sound[at + k] += static_cast<float>(0.8 * std::exp(-k / 120.0) * rng.gaussian(1.0));
  }
  for (size_t i = 0; i < sound.size(); ++i) sound[i] += static_cast<float>(rng.gaussian(0.01));
  const size_t delay = static_cast<size_t>(lead) * kRate / kFps;
  std::vector<float> right(delay, 0.f);
  right.insert(right.end(), sound.begin(), sound.end() - delay);
  VideoWriter left_writer((dir / "left.mp4").string(), o),
      right_writer((dir / "right.mp4").string(), o);
  for (int i = 0; i < lead; ++i)
    right_writer.WriteFrame(cv::Mat(480, 640, CV_8UC3, cv::Scalar::all(80)));
  for (const std::string& id : kChessboardIds) {
    left_writer.WriteFrame(cv::imread(kChessboardDir + "/left" + id + ".jpg"));
    right_writer.WriteFrame(cv::imread(kChessboardDir + "/right" + id + ".jpg"));
  }
  left_writer.WriteAudio(sound);
  right_writer.WriteAudio(right);
  left_writer.Close();
  right_writer.Close();
}

TEST(CalibrateCommandTest, AudioFindsTheOffsetOfCalibrationVideos) {
  const fs::path dir = FreshDir("video_audio");
  constexpr int kLead = 3;
  WriteVideosWithAudio(dir, kLead);
  CalibrateCommandArgs args{(dir / "left.mp4").string(), (dir / "right.mp4").string(),
                            (dir / "calib.yaml").string(), ""};
  CalibrateOptions options = SampleOptions();
  options.video.frame_step = 1;
  options.video.selection.max_views = 10;
  options.video.sync.window_s = 1.0;         // the videos are 1.6 s long...
  options.video.sync.max_offset_frames = 5;  // ...too short to search +-60 frames at 10 fps
  const CalibrateSummary s = RunCalibrateCommand(args, options);
  EXPECT_EQ(s.board_found, 13);  // every left board paired with its own right board
  const StereoCalibration c = ReadStereoCalibration(args.out_path);
  EXPECT_LT(c.rms_px, 0.6);
  EXPECT_NEAR(c.baseline_m(), 0.0836, 0.02 * 0.0836);
  // The same videos with audio sync off and no offset pair the wrong instants.
  options.video.audio_sync = false;
  const CalibrateSummary wrong = RunCalibrateCommand(args, options);
  EXPECT_GT(wrong.result.calibration.rms_px, 3 * c.rms_px);
}

TEST(CalibrateCommandTest, VideosWithAnOffsetAreCalibrated) {
  const fs::path dir = FreshDir("video");
  constexpr int kLead = 2;
  WriteVideos(dir, kLead);
  CalibrateCommandArgs args{(dir / "left.avi").string(), (dir / "right.avi").string(),
                            (dir / "calib.yaml").string(), (dir / "report").string()};
  CalibrateOptions options = SampleOptions();
  // Right frame j + kLead shows left frame j: right frame j = left frame j - kLead.
  options.video.offset_frames = -kLead;
  options.video.frame_step = 1;
  options.video.selection.max_views = 10;
  const CalibrateSummary s = RunCalibrateCommand(args, options);
  EXPECT_EQ(s.inputs, 13);
  EXPECT_EQ(s.board_found, 13);
  EXPECT_EQ(s.result.views.size() + s.result.dropped.size(), 10u);  // max_views
  const StereoCalibration c = ReadStereoCalibration(args.out_path);
  EXPECT_LT(c.rms_px, 0.6);
  EXPECT_NEAR(c.baseline_m(), 0.0836, 0.02 * 0.0836);
  EXPECT_TRUE(fs::exists(dir / "report" / "report.html"));

  // Without the offset the views pair different instants: no rig explains them.
  options.video.offset_frames = 0;
  args.report_dir.clear();
  const CalibrateSummary wrong = RunCalibrateCommand(args, options);
  EXPECT_GT(wrong.result.calibration.rms_px, 3 * c.rms_px);
}

TEST(CalibrateCommandTest, MatlabImportWritesAReadableCalibration) {
  const fs::path dir = FreshDir("matlab");
  const ImportMatlabArgs args{std::string(REEFMESH_TEST_DATA_DIR) + "/matlab/stereo_params.mat", "",
                              (dir / "calib.yaml").string()};
  const StereoCalibration imported = RunImportMatlabCommand(args);
  const StereoCalibration c = ReadStereoCalibration(args.out_path);
  EXPECT_DOUBLE_EQ(c.K1(0, 2), 959.5);
  EXPECT_DOUBLE_EQ(c.baseline_m(), imported.baseline_m());
}

TEST(CalibrateCommandTest, OptionsCheckNamesTheSection) {
  CalibrateOptions options = SampleOptions();
  options.video.selection.max_views = 0;
  EXPECT_NE(options.Check().message().find("video.selection.max_views = 0"), std::string::npos);
  options = SampleOptions();
  options.board.cols = 2;
  EXPECT_NE(options.Check().message().find("board.cols = 2"), std::string::npos);
}

}  // namespace
}  // namespace reefmesh
