#include "plateau/edges.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>

#include "mesh/thread_stamps.hpp"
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
  // linear in the number of faces, and ordered without a global sort. In parallel, in two passes
  // over the vertices: the first counts each vertex's edges and edge-face entries (distinct
  // neighbours found by stamps, without sorting), the second writes them where those counts put
  // them. The same list for any number of threads, and no storage beyond the list itself, two
  // counts per vertex and a stamp per vertex and thread.
  const Index nv = mesh.vertex_slots();
  const auto tris = mesh.triangles();
  using Range = tbb::blocked_range<Index>;
  std::vector<Index> edge_start(static_cast<std::size_t>(nv) + 1, 0);
  std::vector<Index> face_start(static_cast<std::size_t>(nv) + 1, 0);
  ThreadStamps stamps(nv);
  tbb::parallel_for(Range(0, nv, kParallelGrain), [&](const Range& r) {
    std::vector<Index>& seen = stamps.local();
    for (Index a = r.begin(); a < r.end(); ++a) {
      if (!mesh.alive(VertexId(a))) continue;
      Index edges = 0;
      Index entries = 0;
      for (Index f : mesh.vertex_faces(VertexId(a))) {
        for (Index b : tris[static_cast<std::size_t>(f)]) {
          if (b <= a) continue;
          ++entries;
          if (seen[static_cast<std::size_t>(b)] != a) {
            seen[static_cast<std::size_t>(b)] = a;
            ++edges;
          }
        }
      }
      edge_start[static_cast<std::size_t>(a) + 1] = edges;
      face_start[static_cast<std::size_t>(a) + 1] = entries;
    }
  });
  for (std::size_t a = 0; a < static_cast<std::size_t>(nv); ++a) {
    edge_start[a + 1] += edge_start[a];
    face_start[a + 1] += face_start[a];
  }
  EdgeList out;
  out.ends.resize(static_cast<std::size_t>(edge_start.back()));
  out.faces.resize(static_cast<std::size_t>(face_start.back()));
  out.offsets.resize(static_cast<std::size_t>(edge_start.back()) + 1);
  out.offsets[0] = 0;
  tbb::parallel_for(Range(0, nv, kParallelGrain), [&](const Range& r) {
    std::vector<std::pair<Index, Index>> scratch;
    for (Index a = r.begin(); a < r.end(); ++a) {
      if (!mesh.alive(VertexId(a))) continue;
      scratch.clear();
      for (Index f : mesh.vertex_faces(VertexId(a))) {
        for (Index b : tris[static_cast<std::size_t>(f)]) {
          if (b > a) scratch.emplace_back(b, f);
        }
      }
      std::sort(scratch.begin(), scratch.end());
      auto e = static_cast<std::size_t>(edge_start[static_cast<std::size_t>(a)]);
      auto k = static_cast<std::size_t>(face_start[static_cast<std::size_t>(a)]);
      for (std::size_t i = 0; i < scratch.size();) {
        const Index b = scratch[i].first;
        out.ends[e] = {a, b};
        while (i < scratch.size() && scratch[i].first == b) {
          out.faces[k++] = scratch[i].second;
          ++i;
        }
        out.offsets[++e] = static_cast<Index>(k);
      }
    }
  });
  return out;
}

}  // namespace plateau
