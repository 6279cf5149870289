#include "pair_checkpoint.h"

#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "util/atomic_file.h"
#include "util/status.h"

namespace reefmesh {
namespace {

constexpr char kMagic[8] = {'R', 'M', 'P', 'A', 'I', 'R', '0', '3'};

template <typename T>
void Put(std::ofstream& out, const T& value) {
  out.write(reinterpret_cast<const char*>(&value), sizeof(T));
}
template <typename T>
void PutVector(std::ofstream& out, const std::vector<T>& values) {
  Put<uint64_t>(out, values.size());
  out.write(reinterpret_cast<const char*>(values.data()),
            static_cast<std::streamsize>(values.size() * sizeof(T)));
}

// Images go in as PNG: lossless, so a resumed run matches the same pixels as the first.
void PutImage(std::ofstream& out, const cv::Mat& image) {
  std::vector<uchar> png;
  if (!image.empty() && !cv::imencode(".png", image, png))
    throw ProcessingError("cannot encode a pair checkpoint image");
  PutVector(out, png);
}

class Reader {
 public:
  Reader(const std::string& path) : path_(path), in_(path, std::ios::binary | std::ios::ate) {
    if (!in_) throw InputError("cannot open pair checkpoint " + path);
    size_ = static_cast<uint64_t>(in_.tellg());
    in_.seekg(0);
  }
  template <typename T>
  T Get() {
    T value;
    Read(&value, sizeof(T));
    return value;
  }
  template <typename T>
  std::vector<T> GetVector() {
    const uint64_t n = Get<uint64_t>();
    // A corrupt count must not allocate more than the file could hold.
    if (n > Remaining() / sizeof(T)) Fail();
    std::vector<T> values(n);
    Read(values.data(), n * sizeof(T));
    return values;
  }
  void Read(void* data, size_t bytes) {
    in_.read(static_cast<char*>(data), static_cast<std::streamsize>(bytes));
    if (!in_) Fail();
  }
  uint64_t Remaining() { return size_ - static_cast<uint64_t>(in_.tellg()); }
  [[noreturn]] void Fail() const {
    throw InputError("pair checkpoint " + path_ + " is truncated or corrupt");
  }

 private:
  std::string path_;
  std::ifstream in_;
  uint64_t size_ = 0;  // file size, bytes
};

}  // namespace

void WritePairCheckpoint(const std::string& path, const PairObservation& pair) {
  WriteAtomically(path, [&](const std::string& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(kMagic, sizeof(kMagic));
    Put<int64_t>(out, pair.pair_index);
    Put<int64_t>(out, pair.left_frame);
    Put<double>(out, pair.left_time_s);
    PutVector(out, pair.left_px);
    PutVector(out, pair.right_px);
    PutVector(out, pair.point_in_left);
    PutVector(out, pair.colors);
    PutVector(out, pair.point_keypoint);
    PutVector(out, pair.keypoints_px);
    PutVector(out, pair.keypoint_response);
    PutVector(out, pair.keypoint_colors);
    PutVector(out, pair.keypoint_in_left);
    // SIFT's float descriptors hold whole numbers in [0, 255]: stored as bytes when exact.
    cv::Mat d = pair.keypoint_descriptors.isContinuous() ? pair.keypoint_descriptors
                                                         : pair.keypoint_descriptors.clone();
    int32_t stored_type = d.type();
    if (d.type() == CV_32F && !d.empty()) {
      cv::Mat bytes, back;
      d.convertTo(bytes, CV_8U);
      bytes.convertTo(back, CV_32F);
      if (cv::norm(back, d, cv::NORM_INF) == 0) {
        d = bytes;
        stored_type = -CV_32F - 1;  // bytes standing for floats
      }
    }
    Put<int32_t>(out, d.rows);
    Put<int32_t>(out, d.cols);
    Put<int32_t>(out, stored_type);
    out.write(reinterpret_cast<const char*>(d.data),
              static_cast<std::streamsize>(d.total() * d.elemSize()));
    PutVector(out, pair.dense_in_left);
    PutVector(out, pair.dense_colors);
    PutImage(out, pair.motion_gray);
    PutImage(out, pair.motion_color);
    out.flush();
    if (!out)
      throw ProcessingError("cannot write pair checkpoint " + path + ": " + std::strerror(errno));
  });
}

PairObservation ReadPairCheckpoint(const std::string& path) {
  Reader in(path);
  char magic[sizeof(kMagic)];
  in.Read(magic, sizeof(magic));
  if (std::memcmp(magic, kMagic, sizeof(kMagic)) != 0) in.Fail();
  PairObservation p;
  p.pair_index = in.Get<int64_t>();
  p.left_frame = in.Get<int64_t>();
  p.left_time_s = in.Get<double>();
  p.left_px = in.GetVector<cv::Point2d>();
  p.right_px = in.GetVector<cv::Point2d>();
  p.point_in_left = in.GetVector<cv::Vec3d>();
  p.colors = in.GetVector<cv::Vec3b>();
  p.point_keypoint = in.GetVector<int>();
  p.keypoints_px = in.GetVector<cv::Point2f>();
  p.keypoint_response = in.GetVector<float>();
  p.keypoint_colors = in.GetVector<cv::Vec3b>();
  p.keypoint_in_left = in.GetVector<cv::Vec3f>();
  const int rows = in.Get<int32_t>(), cols = in.Get<int32_t>(), stored_type = in.Get<int32_t>();
  if (rows < 0 || cols < 0) in.Fail();
  const bool bytes_for_floats = stored_type == -CV_32F - 1;
  if (rows > 0) {
    const int type = bytes_for_floats ? CV_8U : stored_type;
    if (type < 0 || type != CV_MAT_TYPE(type) ||
        static_cast<uint64_t>(rows) * cols * CV_ELEM_SIZE(type) > in.Remaining())
      in.Fail();
    cv::Mat d(rows, cols, type);
    in.Read(d.data, d.total() * d.elemSize());
    if (bytes_for_floats) d.convertTo(d, CV_32F);
    p.keypoint_descriptors = d;
  }
  p.dense_in_left = in.GetVector<cv::Vec3f>();
  p.dense_colors = in.GetVector<cv::Vec3b>();
  for (cv::Mat* image : {&p.motion_gray, &p.motion_color}) {
    const std::vector<uchar> png = in.GetVector<uchar>();
    if (png.empty()) continue;
    *image = cv::imdecode(png, cv::IMREAD_UNCHANGED);
    if (image->empty()) in.Fail();
  }
  if (in.Remaining() != 0 || p.left_px.size() != p.point_in_left.size() ||
      p.right_px.size() != p.point_in_left.size() || p.colors.size() != p.point_in_left.size() ||
      p.dense_colors.size() != p.dense_in_left.size() ||
      p.point_keypoint.size() != p.point_in_left.size() ||
      static_cast<size_t>(rows) != p.keypoints_px.size() ||
      p.keypoint_response.size() != p.keypoints_px.size() ||
      p.keypoint_colors.size() != p.keypoints_px.size() ||
      (!p.keypoint_in_left.empty() && p.keypoint_in_left.size() != p.keypoints_px.size())) {
    in.Fail();
  }
  return p;
}

}  // namespace reefmesh
