#include "plateau/edges.hpp"

#include <tbb/parallel_for.h>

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
  // linear in the number of faces, and ordered without a global sort. Fixed blocks of vertices
  // are grouped in parallel and then concatenated in vertex order: the same list for any number
  // of threads.
  const Index nv = mesh.vertex_slots();
  const auto tris = mesh.triangles();
  constexpr Index kBlock = 4096;
  const Index nblocks = (nv + kBlock - 1) / kBlock;
  std::vector<EdgeList> part(static_cast<std::size_t>(nblocks));
  tbb::parallel_for(Index(0), nblocks, [&](Index blk) {
    EdgeList& out = part[static_cast<std::size_t>(blk)];
    const Index a0 = blk * kBlock;
    const Index a1 = std::min(nv, a0 + kBlock);
    std::vector<std::pair<Index, Index>> scratch;
    out.offsets.push_back(0);
    for (Index a = a0; a < a1; ++a) {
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
  });
  // Where each block's edges and faces start in the whole list.
  std::vector<std::size_t> edge_start(part.size() + 1, 0);
  std::vector<std::size_t> face_start(part.size() + 1, 0);
  for (std::size_t b = 0; b < part.size(); ++b) {
    edge_start[b + 1] = edge_start[b] + part[b].ends.size();
    face_start[b + 1] = face_start[b] + part[b].faces.size();
  }
  EdgeList out;
  out.ends.resize(edge_start.back());
  out.faces.resize(face_start.back());
  out.offsets.resize(edge_start.back() + 1);
  out.offsets[0] = 0;
  tbb::parallel_for(std::size_t{0}, part.size(), [&](std::size_t b) {
    EdgeList& p = part[b];
    std::copy(p.ends.begin(), p.ends.end(), out.ends.begin() + static_cast<std::ptrdiff_t>(edge_start[b]));
    std::copy(p.faces.begin(), p.faces.end(), out.faces.begin() + static_cast<std::ptrdiff_t>(face_start[b]));
    const auto shift = static_cast<Index>(face_start[b]);
    for (std::size_t e = 0; e < p.ends.size(); ++e) out.offsets[edge_start[b] + e + 1] = p.offsets[e + 1] + shift;
    p = EdgeList{};
  });
  return out;
}

}  // namespace plateau
