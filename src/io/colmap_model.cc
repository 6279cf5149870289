#include "io/colmap_model.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>

#include "util/atomic_file.h"
#include "util/status.h"

namespace reefmesh {
namespace {

// COLMAP's pixel centre of the upper-left pixel is (0.5, 0.5), OpenCV's (0, 0).
constexpr double kColmapFromOpenCvPx = 0.5;

size_t ParamCount(const std::string& model) {
  if (model == "PINHOLE") return 4;
  if (model == "OPENCV") return 8;
  if (model == "FULL_OPENCV") return 12;
  return 0;
}

[[noreturn]] void Fail(const std::string& message) { throw InputError("COLMAP model: " + message); }

std::string ImageLabel(const ColmapImage& image) {
  return "image " + std::to_string(image.image_id) + " (" + image.name + ")";
}

// Throws InputError naming the first inconsistency.
void Validate(const std::vector<ColmapCamera>& cameras, const std::vector<ColmapImage>& images,
              const std::vector<ColmapPoint>& points) {
  std::set<int> camera_ids;
  for (const ColmapCamera& c : cameras) {
    const std::string label = "camera " + std::to_string(c.camera_id);
    if (!camera_ids.insert(c.camera_id).second) Fail(label + " appears twice");
    const size_t n = ParamCount(c.model);
    if (n == 0) Fail(label + ": model '" + c.model + "'; use PINHOLE, OPENCV or FULL_OPENCV");
    if (c.params.size() != n) {
      Fail(label + ": " + c.model + " takes " + std::to_string(n) + " parameters, got " +
           std::to_string(c.params.size()));
    }
    if (c.width <= 0 || c.height <= 0) {
      Fail(label + ": size " + std::to_string(c.width) + "x" + std::to_string(c.height));
    }
    for (double p : c.params) {
      if (!std::isfinite(p)) Fail(label + ": non-finite parameter");
    }
  }
  std::set<int64_t> point_ids;
  for (const ColmapPoint& p : points) {
    const std::string label = "point3d " + std::to_string(p.point3d_id);
    if (p.point3d_id < 0) Fail(label + ": ids must be >= 0");
    if (!point_ids.insert(p.point3d_id).second) Fail(label + " appears twice");
    if (!p.xyz.allFinite() || !std::isfinite(p.error_px)) Fail(label + ": non-finite value");
    if (p.track.empty()) Fail(label + " has an empty track");
  }
  std::map<int, size_t> image_index;
  for (size_t i = 0; i < images.size(); ++i) {
    const ColmapImage& im = images[i];
    const std::string label = ImageLabel(im);
    if (!image_index.emplace(im.image_id, i).second) Fail(label + ": image id appears twice");
    if (!camera_ids.count(im.camera_id)) {
      Fail(label + " refers to camera " + std::to_string(im.camera_id) + ", which is not given");
    }
    if (im.name.empty() || std::any_of(im.name.begin(), im.name.end(),
                                       [](unsigned char ch) { return std::isspace(ch); })) {
      Fail(label + ": the name must be non-empty without whitespace");
    }
    if (!im.cam_from_world_rotation.coeffs().allFinite() ||
        im.cam_from_world_rotation.norm() == 0 || !im.cam_from_world_translation.allFinite()) {
      Fail(label + ": non-finite or zero rotation, or non-finite translation");
    }
    if (im.points2d.size() != im.point3d_ids.size()) {
      Fail(label + ": " + std::to_string(im.points2d.size()) + " points2d but " +
           std::to_string(im.point3d_ids.size()) + " point3d_ids");
    }
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      if (!im.points2d[k].allFinite())
        Fail(label + ": point2d " + std::to_string(k) + " is not finite");
      const int64_t id = im.point3d_ids[k];
      if (id != -1 && !point_ids.count(id)) {
        Fail(label + ": point2d " + std::to_string(k) + " refers to point3d " + std::to_string(id) +
             ", which is not given");
      }
    }
  }
  // Each track element must be a 2D point that refers back to the 3D point, and each 2D point
  // with a 3D point must be in that point's track: with no duplicates, equal counts give both.
  std::map<int64_t, size_t> refs_per_point;
  for (const ColmapImage& im : images) {
    for (int64_t id : im.point3d_ids) {
      if (id != -1) ++refs_per_point[id];
    }
  }
  for (const ColmapPoint& p : points) {
    const std::string label = "point3d " + std::to_string(p.point3d_id);
    std::set<std::pair<int, int>> seen;
    for (const auto& [image_id, idx] : p.track) {
      const std::string element =
          label + " track element (" + std::to_string(image_id) + ", " + std::to_string(idx) + ")";
      if (!seen.insert({image_id, idx}).second) Fail(element + " appears twice");
      const auto it = image_index.find(image_id);
      if (it == image_index.end()) Fail(element + ": no such image");
      const ColmapImage& im = images[it->second];
      if (idx < 0 || static_cast<size_t>(idx) >= im.points2d.size()) {
        Fail(element + ": " + ImageLabel(im) + " has " + std::to_string(im.points2d.size()) +
             " points2d");
      }
      if (im.point3d_ids[idx] != p.point3d_id) {
        Fail(element + ": that point2d refers to point3d " + std::to_string(im.point3d_ids[idx]));
      }
    }
    if (refs_per_point[p.point3d_id] != p.track.size()) {
      Fail(label + ": " + std::to_string(refs_per_point[p.point3d_id]) +
           " points2d refer to it but its track has " + std::to_string(p.track.size()) +
           " elements");
    }
  }
}

std::ostringstream Stream() {
  std::ostringstream out;
  out.precision(17);  // as COLMAP writes text: no precision lost
  return out;
}

}  // namespace

void WriteColmapTextModel(const std::string& dir, const std::vector<ColmapCamera>& cameras,
                          const std::vector<ColmapImage>& images,
                          const std::vector<ColmapPoint>& points) {
  Validate(cameras, images, points);

  std::ostringstream cams = Stream();
  cams << "# Camera list with one line of data per camera:\n"
       << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
       << "# Number of cameras: " << cameras.size() << "\n";
  for (const ColmapCamera& c : cameras) {
    cams << c.camera_id << " " << c.model << " " << c.width << " " << c.height;
    for (size_t k = 0; k < c.params.size(); ++k) {
      // Every supported model has fx fy cx cy first.
      const double value = (k == 2 || k == 3) ? c.params[k] + kColmapFromOpenCvPx : c.params[k];
      cams << " " << value;
    }
    cams << "\n";
  }

  size_t observations = 0;
  for (const ColmapImage& im : images) {
    observations += std::count_if(im.point3d_ids.begin(), im.point3d_ids.end(),
                                  [](int64_t id) { return id != -1; });
  }
  std::ostringstream imgs = Stream();
  imgs << "# Image list with two lines of data per image:\n"
       << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
       << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
       << "# Number of images: " << images.size() << ", mean observations per image: "
       << (images.empty() ? 0.0 : static_cast<double>(observations) / images.size()) << "\n";
  for (const ColmapImage& im : images) {
    const Eigen::Quaterniond q = im.cam_from_world_rotation.normalized();
    const Eigen::Vector3d& t = im.cam_from_world_translation;
    imgs << im.image_id << " " << q.w() << " " << q.x() << " " << q.y() << " " << q.z() << " "
         << t.x() << " " << t.y() << " " << t.z() << " " << im.camera_id << " " << im.name << "\n";
    for (size_t k = 0; k < im.points2d.size(); ++k) {
      if (k > 0) imgs << " ";
      imgs << im.points2d[k].x() + kColmapFromOpenCvPx << " "
           << im.points2d[k].y() + kColmapFromOpenCvPx << " " << im.point3d_ids[k];
    }
    imgs << "\n";
  }

  size_t track_elements = 0;
  for (const ColmapPoint& p : points) track_elements += p.track.size();
  std::ostringstream pts = Stream();
  pts << "# 3D point list with one line of data per point:\n"
      << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n"
      << "# Number of points: " << points.size() << ", mean track length: "
      << (points.empty() ? 0.0 : static_cast<double>(track_elements) / points.size()) << "\n";
  for (const ColmapPoint& p : points) {
    pts << p.point3d_id << " " << p.xyz.x() << " " << p.xyz.y() << " " << p.xyz.z() << " "
        << static_cast<int>(p.r) << " " << static_cast<int>(p.g) << " " << static_cast<int>(p.b)
        << " " << p.error_px;
    for (const auto& [image_id, idx] : p.track) pts << " " << image_id << " " << idx;
    pts << "\n";
  }

  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw ProcessingError("cannot create " + dir + ": " + ec.message());
  const std::filesystem::path base(dir);
  WriteTextAtomically((base / "cameras.txt").string(), cams.str());
  WriteTextAtomically((base / "images.txt").string(), imgs.str());
  WriteTextAtomically((base / "points3D.txt").string(), pts.str());
}

ColmapCamera ColmapCameraFromCalibration(int camera_id, const cv::Matx33d& K,
                                         const std::vector<double>& dist, int width, int height) {
  const std::string label = "COLMAP camera " + std::to_string(camera_id) + ": ";
  if (!(K(0, 0) > 0) || !(K(1, 1) > 0) || K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 ||
      K(2, 2) != 1) {
    throw InputError(label + "K must be [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  }
  if (std::abs(K(0, 1)) > 1e-9 * K(0, 0)) {
    throw InputError(label + "K has skew " + std::to_string(K(0, 1)) + "; COLMAP has none");
  }
  if (dist.size() != 4 && dist.size() != 5 && dist.size() != 8) {
    throw InputError(label + std::to_string(dist.size()) +
                     " distortion coefficients; need k1 k2 p1 p2 [k3 [k4 k5 k6]]");
  }
  if (width <= 0 || height <= 0) {
    throw InputError(label + "size " + std::to_string(width) + "x" + std::to_string(height));
  }
  ColmapCamera camera;
  camera.camera_id = camera_id;
  camera.width = width;
  camera.height = height;
  camera.params = {K(0, 0), K(1, 1), K(0, 2), K(1, 2), dist[0], dist[1], dist[2], dist[3]};
  std::vector<double> rational(4, 0.0);  // k3 k4 k5 k6
  for (size_t k = 4; k < dist.size(); ++k) rational[k - 4] = dist[k];
  const bool full = std::any_of(rational.begin(), rational.end(), [](double k) { return k != 0; });
  camera.model = full ? "FULL_OPENCV" : "OPENCV";
  if (full) camera.params.insert(camera.params.end(), rational.begin(), rational.end());
  return camera;
}

}  // namespace reefmesh
