#include "plateau/edges.hpp"

#include <algorithm>

#include "plateau/error.hpp"
#include "plateau/mesh.hpp"

namespace plateau {

int edge_orientation(const Tri& tri, Index a, Index b) {
  for (int k = 0; k < 3; ++k) {
    const Index p = tri[k];
    const Index q = tri[(k + 1) % 3];
    if (p == a && q == b) return 1;
    if (p == b && q == a) return -1;
  }
  return 0;
}

Index opposite_vertex(const Tri& tri, Index a, Index b) {
  for (Index v : tri) {
    if (v != a && v != b) return v;
  }
  PLATEAU_ASSERT(false, "triangle has no vertex opposite the edge");
}

EdgeList build_edges(const FoamMesh& mesh) {
  // For each vertex a, gather (b, face) over its faces for neighbours b > a, sort, and group:
  // linear in the number of faces, and ordered without a global sort.
  EdgeList out;
  const Index nv = mesh.vertex_slots();
  const auto tris = mesh.triangles();
  out.ends.reserve(static_cast<std::size_t>(mesh.num_faces()) * 3 / 2 + 16);
  out.faces.reserve(static_cast<std::size_t>(mesh.num_faces()) * 3);
  out.offsets.push_back(0);
  std::vector<std::pair<Index, Index>> scratch;
  for (Index a = 0; a < nv; ++a) {
    if (!mesh.alive(VertexId(a))) continue;
    scratch.clear();
    for (Index f : mesh.vertex_faces(VertexId(a))) {
      for (Index b : tris[static_cast<std::size_t>(f)]) {
        if (b > a) scratch.emplace_back(b, f);
      }
    }
    std::sort(scratch.begin(), scratch.end());
    for (std::size_t i = 0; i < scratch.size();) {
      const Index b = scratch[i].first;
      out.ends.push_back({a, b});
      while (i < scratch.size() && scratch[i].first == b) {
        out.faces.push_back(scratch[i].second);
        ++i;
      }
      out.offsets.push_back(static_cast<Index>(out.faces.size()));
    }
  }
  return out;
}

}  // namespace plateau
