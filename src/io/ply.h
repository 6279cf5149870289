#pragma once
// PLY point clouds and triangle meshes.
//
// Written files are binary little-endian with a standard header that MeshLab and CloudCompare
// open: vertex properties `float x y z` (metres), `uchar red green blue` and, for point files,
// `float reprojection_error` (pixels); meshes add `element face` with
// `property list uchar int vertex_indices`. The reader accepts ASCII and binary (either
// endianness) files, for tests and scoring.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace reefmesh {

struct PlyVertex {
  float x = 0, y = 0, z = 0;  // metres, in the frame the caller documents
  uint8_t r = 0, g = 0, b = 0;
  float reprojection_error = 0;  // pixels
};

// Vertex indices of a triangle, counter-clockwise seen from outside.
using PlyFace = std::array<int, 3>;

// Writes a point cloud atomically. Throws InputError for a non-finite coordinate and
// ProcessingError when writing fails.
void WritePointsPly(const std::string& path, std::span<const PlyVertex> points);

// Writes a triangle mesh atomically; reprojection_error is not written. Throws InputError for a
// non-finite coordinate or a face index outside [0, vertices.size()), ProcessingError when
// writing fails.
void WriteMeshPly(const std::string& path, std::span<const PlyVertex> vertices,
                  std::span<const PlyFace> faces);

struct PlyData {
  std::vector<PlyVertex> vertices;  // colour and error are 0 where the file lacks them
  std::vector<PlyFace> faces;       // polygons with more than 3 corners are split into fans
  bool has_color = false;           // vertex has red, green and blue
  bool has_reprojection_error = false;
};

// Reads the vertex element (x, y, z as float or double; red / green / blue as uchar and
// reprojection_error when present; other properties skipped by their declared types) and the
// face element (vertex_indices or vertex_index) of an ASCII or binary PLY file. Other elements
// are skipped. Throws InputError naming the file for a missing file, a malformed header, a
// truncated body or a face index out of range.
PlyData ReadPly(const std::string& path);

}  // namespace reefmesh
