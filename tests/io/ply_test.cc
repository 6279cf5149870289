#include "io/ply.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "util/status.h"

namespace reefmesh {
namespace {
namespace fs = std::filesystem;

class PlyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("reefmesh_ply_" + std::to_string(getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

template <typename T>
void AppendBigEndian(std::string& out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::little) std::reverse(bytes, bytes + sizeof(T));
  out.append(bytes, sizeof(T));
}

std::vector<PlyVertex> SomeVertices() {
  // Values that are not exactly representable in decimal, to catch a lossy text path.
  return {
      {0.1f, -0.2f, 1.5f, 10, 20, 30, 0.25f},
      {1.0f / 3.0f, 2.0f, 3.75f, 255, 0, 128, 1.5f},
      {-7.125f, 1e-6f, 12.0f, 1, 2, 3, 0.0f},
      {4.0f, -5.5f, 0.3f, 200, 100, 50, 3.0f},
  };
}

void ExpectVerticesEqual(const std::vector<PlyVertex>& got, const std::vector<PlyVertex>& want,
                         bool with_error) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(got[i].x, want[i].x) << i;
    EXPECT_EQ(got[i].y, want[i].y) << i;
    EXPECT_EQ(got[i].z, want[i].z) << i;
    EXPECT_EQ(got[i].r, want[i].r) << i;
    EXPECT_EQ(got[i].g, want[i].g) << i;
    EXPECT_EQ(got[i].b, want[i].b) << i;
    if (with_error) {
      EXPECT_EQ(got[i].reprojection_error, want[i].reprojection_error) << i;
    }
  }
}

TEST_F(PlyTest, PointsRoundTrip) {
  const auto points = SomeVertices();
  WritePointsPly(Path("points.ply"), points);
  const PlyData data = ReadPly(Path("points.ply"));
  EXPECT_TRUE(data.has_color);
  EXPECT_TRUE(data.has_reprojection_error);
  EXPECT_TRUE(data.faces.empty());
  ExpectVerticesEqual(data.vertices, points, /*with_error=*/true);
}

TEST_F(PlyTest, PointsFileHasStandardHeaderAndExactSize) {
  const auto points = SomeVertices();
  WritePointsPly(Path("points.ply"), points);
  const std::string bytes = ReadBytes(Path("points.ply"));
  const std::string expected_header = "ply\nformat binary_little_endian 1.0\n";
  EXPECT_EQ(bytes.rfind(expected_header, 0), 0u);
  const size_t end = bytes.find("end_header\n");
  ASSERT_NE(end, std::string::npos);
  const std::string header = bytes.substr(0, end);
  EXPECT_NE(header.find("element vertex 4\n"), std::string::npos) << header;
  EXPECT_NE(header.find("property float x\nproperty float y\nproperty float z\n"
                        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
                        "property float reprojection_error\n"),
            std::string::npos)
      << header;
  EXPECT_EQ(header.find("element face"), std::string::npos) << header;
  // 3 floats + 3 uchars + 1 float per vertex.
  const size_t vertex_bytes = 3 * 4 + 3 + 4;
  EXPECT_EQ(bytes.size(), end + std::strlen("end_header\n") + points.size() * vertex_bytes);
  // The first x is stored little-endian.
  float x0 = 0;
  const unsigned char* p = reinterpret_cast<const unsigned char*>(bytes.data()) + end + 11;
  const uint32_t bits = p[0] | (p[1] << 8) | (p[2] << 16) | (uint32_t{p[3]} << 24);
  std::memcpy(&x0, &bits, 4);
  EXPECT_EQ(x0, points[0].x);
}

TEST_F(PlyTest, MeshRoundTrip) {
  const auto vertices = SomeVertices();
  const std::vector<PlyFace> faces = {{0, 1, 2}, {0, 2, 3}, {3, 2, 1}};
  WriteMeshPly(Path("mesh.ply"), vertices, faces);
  const std::string bytes = ReadBytes(Path("mesh.ply"));
  EXPECT_NE(bytes.find("element face 3\nproperty list uchar int vertex_indices\n"),
            std::string::npos);
  EXPECT_EQ(bytes.substr(0, bytes.find("end_header")).find("reprojection_error"),
            std::string::npos);
  const PlyData data = ReadPly(Path("mesh.ply"));
  EXPECT_TRUE(data.has_color);
  EXPECT_FALSE(data.has_reprojection_error);
  ExpectVerticesEqual(data.vertices, vertices, /*with_error=*/false);
  EXPECT_EQ(data.faces, faces);
}

TEST_F(PlyTest, EmptyCloudRoundTrips) {
  WritePointsPly(Path("empty.ply"), {});
  EXPECT_TRUE(ReadPly(Path("empty.ply")).vertices.empty());
}

TEST_F(PlyTest, WriteLeavesNoTemporaryFile) {
  WriteMeshPly(Path("mesh.ply"), SomeVertices(), std::vector<PlyFace>{{0, 1, 2}});
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir_)) names.push_back(e.path().filename().string());
  EXPECT_EQ(names, std::vector<std::string>{"mesh.ply"});
}

TEST_F(PlyTest, BadFaceIndexRejectedOnWrite) {
  const auto vertices = SomeVertices();
  for (const PlyFace& bad : {PlyFace{0, 1, 4}, PlyFace{-1, 1, 2}}) {
    try {
      WriteMeshPly(Path("mesh.ply"), vertices, std::vector<PlyFace>{{0, 1, 2}, bad});
      ADD_FAILURE() << "no exception";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("face 1 has vertex index"), std::string::npos)
          << e.what();
    }
    EXPECT_FALSE(fs::exists(Path("mesh.ply")));
  }
}

TEST_F(PlyTest, NonFiniteCoordinateRejectedOnWrite) {
  auto points = SomeVertices();
  points[2].y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(WritePointsPly(Path("points.ply"), points), InputError);
  EXPECT_FALSE(fs::exists(Path("points.ply")));
}

TEST_F(PlyTest, ReadsAsciiWithDoublesExtraPropertiesAndQuads) {
  // CRLF line ends, a comment, an extra vertex property, an unused list, a quad and an edge
  // element: all must be skipped or handled by their declared types.
  WriteBytes(Path("ascii.ply"),
             "ply\r\n"
             "format ascii 1.0\r\n"
             "comment hand-written\r\n"
             "element vertex 4\r\n"
             "property double x\r\n"
             "property double y\r\n"
             "property double z\r\n"
             "property int label\r\n"
             "property list uchar float weights\r\n"
             "property uchar red\r\n"
             "property uchar green\r\n"
             "property uchar blue\r\n"
             "element face 2\r\n"
             "property list uchar int vertex_indices\r\n"
             "property uchar flags\r\n"
             "element edge 1\r\n"
             "property int vertex1\r\n"
             "property int vertex2\r\n"
             "end_header\r\n"
             "0.5 -1.25 +2e-1 7 2 0.1 0.2 1 2 3\r\n"
             "1 0 0 -3 0 4 5 6\r\n"
             "0 1 0 0 1 9.5 7 8 9\r\n"
             "1 1 0 0 0 10 11 12\r\n"
             "4 0 1 3 2 0\r\n"
             "3 2 1 0 1\r\n"
             "0 1\r\n");
  const PlyData data = ReadPly(Path("ascii.ply"));
  ASSERT_EQ(data.vertices.size(), 4u);
  EXPECT_TRUE(data.has_color);
  EXPECT_FALSE(data.has_reprojection_error);
  EXPECT_EQ(data.vertices[0].x, 0.5f);
  EXPECT_EQ(data.vertices[0].y, -1.25f);
  EXPECT_EQ(data.vertices[0].z, 0.2f);
  EXPECT_EQ(data.vertices[0].r, 1);
  EXPECT_EQ(data.vertices[0].b, 3);
  EXPECT_EQ(data.vertices[1].g, 5);
  EXPECT_EQ(data.vertices[2].y, 1.0f);
  EXPECT_EQ(data.vertices[2].r, 7);
  EXPECT_EQ(data.vertices[3].b, 12);
  // The quad 0 1 3 2 becomes the fan (0 1 3), (0 3 2).
  EXPECT_EQ(data.faces, (std::vector<PlyFace>{{0, 1, 3}, {0, 3, 2}, {2, 1, 0}}));
}

TEST_F(PlyTest, ReadsBigEndianBinary) {
  std::string bytes =
      "ply\n"
      "format binary_big_endian 1.0\n"
      "element vertex 3\n"
      "property float x\n"
      "property double y\n"
      "property float z\n"
      "property short extra\n"
      "property float reprojection_error\n"
      "element face 1\n"
      "property list uchar uint vertex_index\n"
      "end_header\n";
  const float xs[] = {1.5f, -2.25f, 1e-3f};
  const double ys[] = {0.1, 1e10, -3.0};
  const float zs[] = {3.0f, 4.0f, 5.0f};
  for (int i = 0; i < 3; ++i) {
    AppendBigEndian(bytes, xs[i]);
    AppendBigEndian(bytes, ys[i]);
    AppendBigEndian(bytes, zs[i]);
    AppendBigEndian(bytes, static_cast<int16_t>(-i));
    AppendBigEndian(bytes, 0.5f * static_cast<float>(i));
  }
  bytes.push_back(3);
  for (uint32_t index : {2u, 0u, 1u}) AppendBigEndian(bytes, index);
  WriteBytes(Path("be.ply"), bytes);

  const PlyData data = ReadPly(Path("be.ply"));
  ASSERT_EQ(data.vertices.size(), 3u);
  EXPECT_FALSE(data.has_color);
  EXPECT_TRUE(data.has_reprojection_error);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(data.vertices[i].x, xs[i]) << i;
    EXPECT_EQ(data.vertices[i].y, static_cast<float>(ys[i])) << i;
    EXPECT_EQ(data.vertices[i].z, zs[i]) << i;
    EXPECT_EQ(data.vertices[i].reprojection_error, 0.5f * static_cast<float>(i)) << i;
    EXPECT_EQ(data.vertices[i].r, 0) << i;
  }
  EXPECT_EQ(data.faces, (std::vector<PlyFace>{{2, 0, 1}}));
}

// Returns the InputError message of ReadPly(path), or fails.
std::string ReadError(const std::string& path) {
  try {
    ReadPly(path);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "ReadPly(" << path << ") did not throw InputError";
  return "";
}

TEST_F(PlyTest, TruncatedBinaryFileIsInputError) {
  WriteMeshPly(Path("mesh.ply"), SomeVertices(), std::vector<PlyFace>{{0, 1, 2}, {1, 2, 3}});
  const std::string full = ReadBytes(Path("mesh.ply"));
  // Cut inside the faces, then inside the vertices.
  WriteBytes(Path("cut_faces.ply"), full.substr(0, full.size() - 3));
  std::string msg = ReadError(Path("cut_faces.ply"));
  EXPECT_NE(msg.find(Path("cut_faces.ply")), std::string::npos) << msg;
  EXPECT_NE(msg.find("face 1 of 2: file ends early"), std::string::npos) << msg;
  const size_t body = full.find("end_header\n") + std::strlen("end_header\n");
  WriteBytes(Path("cut_vertices.ply"), full.substr(0, body + 20));
  msg = ReadError(Path("cut_vertices.ply"));
  EXPECT_NE(msg.find("vertex 1 of 4: file ends early"), std::string::npos) << msg;
}

TEST_F(PlyTest, CorruptHugeListCountIsTruncationNotAllocation) {
  std::string bytes =
      "ply\nformat binary_big_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n";
  for (float v : {1.0f, 2.0f, 3.0f}) AppendBigEndian(bytes, v);
  AppendBigEndian(bytes, uint32_t{0x7fffffff});
  WriteBytes(Path("huge.ply"), bytes);
  EXPECT_NE(ReadError(Path("huge.ply")).find("face 0 of 1: file ends early"), std::string::npos);
}

TEST_F(PlyTest, TruncatedAsciiFileAndHeaderAreInputErrors) {
  WriteBytes(Path("ascii.ply"),
             "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
             "property float z\nend_header\n1 2 3\n4 5\n");
  EXPECT_NE(ReadError(Path("ascii.ply")).find("vertex 1 of 2: file ends early"), std::string::npos);
  WriteBytes(Path("header.ply"), "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\n");
  EXPECT_NE(ReadError(Path("header.ply")).find("no end_header"), std::string::npos);
}

TEST_F(PlyTest, MalformedFilesAreInputErrors) {
  struct Case {
    const char* name;
    std::string text;
    const char* want;
  };
  const std::string xyz = "property float x\nproperty float y\nproperty float z\n";
  const Case cases[] = {
      {"not_ply", "obj\n", "not a PLY file"},
      {"no_format", "ply\nelement vertex 0\n" + xyz + "end_header\n", "no format line"},
      {"bad_format", "ply\nformat binary_middle_endian 1.0\nend_header\n", "unknown format"},
      {"bad_type", "ply\nformat ascii 1.0\nelement vertex 1\nproperty quad x\nend_header\n",
       "unknown property type"},
      {"no_vertex", "ply\nformat ascii 1.0\nelement face 0\nend_header\n", "no vertex element"},
      {"no_z",
       "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nend_header\n",
       "no property z"},
      {"int_x",
       "ply\nformat ascii 1.0\nelement vertex 0\nproperty int x\nproperty float y\nproperty float "
       "z\nend_header\n",
       "x must be float or double"},
      {"bad_count", "ply\nformat ascii 1.0\nelement vertex -1\n" + xyz + "end_header\n",
       "bad element count"},
      {"bad_number", "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz + "end_header\n1 two 3\n",
       "vertex 0 of 1: not a number: 'two'"},
      {"colour_out_of_range",
       "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz +
           "property uchar red\nend_header\n1 2 3 300\n",
       "vertex 0 of 1: not an integer of the declared type: '300'"},
      {"fractional_label",
       "ply\nformat ascii 1.0\nelement vertex 1\n" + xyz +
           "property int label\nend_header\n1 2 3 0.5\n",
       "vertex 0 of 1: not an integer of the declared type: '0.5'"},
      {"face_index_out_of_range",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 "
           "0\n3 0 1 3\n",
       "face 0 of 1: vertex index 3 outside [0, 3)"},
      {"negative_face_index",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 "
           "0\n3 0 -1 2\n",
       "face 0 of 1: bad list length or index"},
      {"two_corner_face",
       "ply\nformat ascii 1.0\nelement vertex 3\n" + xyz +
           "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 "
           "0\n2 0 1\n",
       "face has 2 corners"},
  };
  for (const Case& c : cases) {
    const std::string path = Path(std::string(c.name) + ".ply");
    WriteBytes(path, c.text);
    const std::string msg = ReadError(path);
    EXPECT_NE(msg.find(path), std::string::npos) << c.name << ": " << msg;
    EXPECT_NE(msg.find(c.want), std::string::npos)
        << c.name << ": want '" << c.want << "' in " << msg;
  }
}

TEST_F(PlyTest, MissingFileIsInputError) {
  const std::string msg = ReadError(Path("none.ply"));
  EXPECT_NE(msg.find("not found"), std::string::npos) << msg;
}

TEST_F(PlyTest, UnwritableTargetIsProcessingError) {
  EXPECT_THROW(WritePointsPly(Path("no_dir/points.ply"), SomeVertices()), ProcessingError);
}

}  // namespace
}  // namespace reefmesh
