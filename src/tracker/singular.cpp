// Singular (hourglass) vertices: a vertex whose faces form several fans that meet only at it, as
// left by a pinch-off or by collapses around a neck. Such a vertex is invisible to the T1 test
// when the fans separate the same two regions, so it is split into one vertex per fan.
//
// Each copy moves towards its own fan by δ. The faces keep their other corners, so a region's
// volume changes by the tetrahedra the moved faces sweep: at most δ/3 times the area of its faces
// at the vertex.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/topology_ops.hpp"

namespace plateau {

namespace {

Index find_root(std::vector<Index>& parent, Index i) {
  while (parent[i] != i) i = parent[i] = parent[parent[i]];
  return i;
}

}  // namespace

bool has_several_fans(const FoamMesh& mesh, Index v) {
  const auto faces = mesh.vertex_faces(VertexId(v));
  const std::size_t n = faces.size();
  if (n < 2) return false;
  constexpr std::size_t kSmall = 32;
  if (n > kSmall) return vertex_fans(mesh, v).size() >= 2;
  // Each face's two corners besides v; faces sharing one share the edge to it. The fans as a
  // union-find over the faces, on the stack.
  std::array<std::array<Index, 2>, kSmall> other;
  std::array<std::uint8_t, kSmall> parent;
  for (std::size_t i = 0; i < n; ++i) {
    int m = 0;
    for (const Index w : mesh.tri(FaceId(faces[i]))) {
      if (w == v) continue;
      if (m == 2) return vertex_fans(mesh, v).size() >= 2;  // not a proper face of v
      other[i][static_cast<std::size_t>(m++)] = w;
    }
    if (m != 2) return vertex_fans(mesh, v).size() >= 2;
    parent[i] = static_cast<std::uint8_t>(i);
  }
  const auto root = [&parent](std::size_t i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  };
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const auto& a = other[i];
      const auto& b = other[j];
      if (a[0] == b[0] || a[0] == b[1] || a[1] == b[0] || a[1] == b[1]) parent[root(j)] = static_cast<std::uint8_t>(root(i));
    }
  }
  const std::size_t first = root(0);
  for (std::size_t i = 1; i < n; ++i) {
    if (root(i) != first) return true;
  }
  return false;
}

std::vector<std::vector<Index>> vertex_fans(const FoamMesh& mesh, Index v) {
  std::vector<Index> faces(mesh.vertex_faces(VertexId(v)).begin(), mesh.vertex_faces(VertexId(v)).end());
  std::sort(faces.begin(), faces.end());
  const Index n = static_cast<Index>(faces.size());
  std::vector<Index> parent(static_cast<std::size_t>(n));
  std::iota(parent.begin(), parent.end(), 0);
  // Faces sharing an edge (v, w) share the corner w besides v.
  std::vector<std::pair<Index, Index>> corner;  // (other corner, local face)
  for (Index i = 0; i < n; ++i) {
    for (Index w : mesh.tri(FaceId(faces[i]))) {
      if (w != v) corner.emplace_back(w, i);
    }
  }
  std::sort(corner.begin(), corner.end());
  for (std::size_t k = 1; k < corner.size(); ++k) {
    if (corner[k].first == corner[k - 1].first) {
      parent[find_root(parent, corner[k].second)] = find_root(parent, corner[k - 1].second);
    }
  }
  std::vector<std::vector<Index>> fans;
  std::vector<Index> fan_of(static_cast<std::size_t>(n), -1);
  for (Index i = 0; i < n; ++i) {  // faces ascending: fans come out ordered by smallest face
    const Index root = find_root(parent, i);
    if (fan_of[root] < 0) {
      fan_of[root] = static_cast<Index>(fans.size());
      fans.emplace_back();
    }
    fans[fan_of[root]].push_back(faces[i]);
  }
  return fans;
}

std::string separate_singular_vertex(FoamMesh& mesh, Index v, double offset, const RewriteRules& rules,
                                     FaceGrid* grid) {
  if (!mesh.alive(VertexId(v))) return "no such vertex";
  const auto fans = vertex_fans(mesh, v);
  if (fans.size() < 2) return "not singular";
  if (!(offset > 0)) return "no offset";
  const Vec3 x = mesh.position(VertexId(v));
  const std::size_t nf = fans.size();
  // Per fan: direction towards its area-weighted centroid, shortest edge at v, area, wire edges.
  std::vector<Vec3> dir(nf);
  std::vector<double> reach(nf), area(nf);
  std::vector<int> wire(nf, 0);
  for (std::size_t k = 0; k < nf; ++k) {
    Vec3 c = Vec3::Zero();
    double shortest = std::numeric_limits<double>::infinity();
    for (Index f : fans[k]) {
      const Tri& t = mesh.tri(FaceId(f));
      const double a = face_area(mesh, FaceId(f));
      c +=
          a * (mesh.position(VertexId(t[0])) + mesh.position(VertexId(t[1])) + mesh.position(VertexId(t[2])));
      area[k] += a;
      for (Index w : t) {
        if (w == v) continue;
        shortest = std::min(shortest, (mesh.position(VertexId(w)) - x).norm());
        if (mesh.edge_face_count(VertexId(v), VertexId(w)) == 1) wire[k] = 1;
      }
    }
    if (!(area[k] > 0)) return "a fan has no area";
    dir[k] = c / (3.0 * area[k]) - x;
    if (!(dir[k].norm() > 0)) return "a fan has no direction";
    dir[k].normalize();
    reach[k] = std::min(offset, 0.25 * shortest);
  }
  // A constrained vertex keeps the copy of its wire fan (or of its largest fan) in place.
  std::size_t anchor = nf;
  if (mesh.constrained(VertexId(v))) {
    if (std::count(wire.begin(), wire.end(), 1) > 1) {
      return "two fans hold wire edges: no copy may leave the wire";
    }
    const auto w = std::find(wire.begin(), wire.end(), 1);
    anchor = w != wire.end()
                 ? static_cast<std::size_t>(w - wire.begin())
                 : static_cast<std::size_t>(std::max_element(area.begin(), area.end()) - area.begin());
  }
  std::string why;
  for (int attempt = 0; attempt < 5; ++attempt) {
    const double scale = std::ldexp(1.0, -attempt);
    Rewrite r;
    for (std::size_t k = 0; k < nf; ++k) {
      Rewrite::NewVertex nv;
      nv.weights = {{v, 1.0}};
      nv.position = k == anchor ? x : Vec3(x + scale * reach[k] * dir[k]);
      nv.constrained = k == anchor;
      r.new_vertices.push_back(nv);
      for (Index f : fans[k]) {
        Tri t = mesh.tri(FaceId(f));
        for (Index& w : t) {
          if (w == v) w = -1 - static_cast<Index>(k);
        }
        r.remove_faces.push_back(f);
        r.add_faces.push_back({t, mesh.labels(FaceId(f)), f});
      }
    }
    r.remove_vertices = {v};
    why = check_rewrite(mesh, r, rules, grid);
    if (why.empty()) {
      commit_rewrite(mesh, r, grid);
      return {};
    }
  }
  return why;
}

int separate_singular_vertices(FoamMesh& mesh, double offset, const RewriteRules& rules, FaceGrid* grid,
                               std::vector<std::string>* log) {
  int done = 0;
  const Index n = mesh.vertex_slots();
  // Which vertices are singular, found in parallel. Separating one vertex leaves the fans of every
  // other as they were: two faces at w that share a corner u also share the edge wu, so they lie
  // in one fan at u and keep a common copy of it.
  std::vector<std::uint8_t> singular(static_cast<std::size_t>(n), 0);
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, 512), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      singular[static_cast<std::size_t>(v)] = mesh.alive(VertexId(v)) && has_several_fans(mesh, v);
    }
  });
  for (Index v = 0; v < n; ++v) {
    if (!singular[static_cast<std::size_t>(v)] || !mesh.alive(VertexId(v))) continue;
    const std::size_t fans = vertex_fans(mesh, v).size();
    if (fans < 2) continue;
    const std::string why = separate_singular_vertex(mesh, v, offset, rules, grid);
    if (log) {
      std::ostringstream os;
      os << "singular vertex " << v << " (" << fans << " fans) "
         << (why.empty() ? "separated" : "kept: " + why);
      log->push_back(os.str());
    }
    if (why.empty()) ++done;
  }
  return done;
}

}  // namespace plateau
