// A mesh as stored in a file: plain arrays, no adjacency. The bridge between readers/writers and
// FoamMesh (see io.hpp for the readers and writers).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

struct MeshData {
  std::vector<Vec3> positions;
  /// One flag per vertex (1 = constrained: moved only by scripts, never by the flow), or empty.
  std::vector<std::uint8_t> constrained;
  /// Optional per-vertex velocities (checkpoints and frames may carry them), or empty.
  std::vector<Vec3> velocities;
  std::vector<Tri> triangles;
  /// One label pair per triangle: the normal of (v0, v1, v2) points from back into front.
  std::vector<FaceLabels> labels;
  /// Extra per-vertex scalar properties by name (for example "thickness"), each of vertex count.
  std::map<std::string, std::vector<double>> vertex_scalars;
  /// For meshes read from text files: the 1-based line of each face, to name it in messages.
  std::vector<int> face_lines;
  /// Free-text header comments (PLY `comment` lines, without the keyword), in file order; each
  /// a single line.
  std::vector<std::string> comments;
  /// The file the data came from (empty if built in memory), to name it in messages.
  std::string source;
};

}  // namespace plateau
