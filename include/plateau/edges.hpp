// The edges of a FoamMesh, derived from its faces (never stored by hand): each undirected edge
// once, with every incident face. Rebuild after any connectivity change.
#pragma once

#include <span>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;

struct EdgeList {
  /// Endpoints of edge e, v0 < v1 (vertex indices).
  std::vector<std::array<Index, 2>> ends;
  /// Faces of edge e are faces[offsets[e] .. offsets[e+1]), ascending face index.
  std::vector<Index> offsets;
  std::vector<Index> faces;

  [[nodiscard]] Index size() const { return static_cast<Index>(ends.size()); }
  [[nodiscard]] std::span<const Index> faces_of(Index e) const {
    return {faces.data() + offsets[static_cast<std::size_t>(e)],
            static_cast<std::size_t>(offsets[static_cast<std::size_t>(e) + 1] - offsets[static_cast<std::size_t>(e)])};
  }
  [[nodiscard]] Index valence(Index e) const {
    return offsets[static_cast<std::size_t>(e) + 1] - offsets[static_cast<std::size_t>(e)];
  }
};

/// All edges of the live faces, sorted by (v0, v1): deterministic.
EdgeList build_edges(const FoamMesh& mesh);

/// +1 if face `tri` contains the directed edge a→b in its cyclic order, -1 if it contains b→a,
/// 0 if it does not contain the edge.
int edge_orientation(const Tri& tri, Index a, Index b);

/// The vertex of `tri` that is neither a nor b (tri must contain both).
Index opposite_vertex(const Tri& tri, Index a, Index b);

}  // namespace plateau
