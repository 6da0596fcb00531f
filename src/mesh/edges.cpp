#include "plateau/edges.hpp"

#include <tbb/blocked_range.h>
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
  // build their part of the list in parallel; the parts are then laid end to end (in parallel,
  // each at the place the counts before it give). The same list for any number of threads.
  const Index nv = mesh.vertex_slots();
  const auto tris = mesh.triangles();
  constexpr Index kBlock = 512;
  const Index blocks = (nv + kBlock - 1) / kBlock;
  struct Part {
    std::vector<std::array<Index, 2>> ends;
    std::vector<Index> ends_at;  ///< per edge, the count of face entries up to and including it
    std::vector<Index> faces;
  };
  std::vector<Part> parts(static_cast<std::size_t>(blocks));
  tbb::parallel_for(Index(0), blocks, [&](Index blk) {
    Part& part = parts[static_cast<std::size_t>(blk)];
    std::vector<std::pair<Index, Index>> scratch;
    const Index end = std::min(nv, (blk + 1) * kBlock);
    for (Index a = blk * kBlock; a < end; ++a) {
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
        part.ends.push_back({a, b});
        while (i < scratch.size() && scratch[i].first == b) {
          part.faces.push_back(scratch[i].second);
          ++i;
        }
        part.ends_at.push_back(static_cast<Index>(part.faces.size()));
      }
    }
  });
  std::vector<std::size_t> edge_base(parts.size() + 1, 0);
  std::vector<std::size_t> face_base(parts.size() + 1, 0);
  for (std::size_t k = 0; k < parts.size(); ++k) {
    edge_base[k + 1] = edge_base[k] + parts[k].ends.size();
    face_base[k + 1] = face_base[k] + parts[k].faces.size();
  }
  EdgeList out;
  out.ends.resize(edge_base.back());
  out.faces.resize(face_base.back());
  out.offsets.resize(edge_base.back() + 1);
  out.offsets[0] = 0;
  tbb::parallel_for(std::size_t{0}, parts.size(), [&](std::size_t k) {
    const Part& part = parts[k];
    std::copy(part.ends.begin(), part.ends.end(), out.ends.begin() + static_cast<std::ptrdiff_t>(edge_base[k]));
    std::copy(part.faces.begin(), part.faces.end(), out.faces.begin() + static_cast<std::ptrdiff_t>(face_base[k]));
    for (std::size_t e = 0; e < part.ends_at.size(); ++e) {
      out.offsets[edge_base[k] + e + 1] = static_cast<Index>(face_base[k]) + part.ends_at[e];
    }
  });
  return out;
}

}  // namespace plateau
