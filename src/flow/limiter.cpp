// Collision-safe advance without continuous collision detection: the displacement limiter and the
// exact freeze fallback.
//
// Limiter. For a point p and a triangle q (or two edges) that share no vertex, at distance d before
// the move, linear motion of the corners changes their separation by a convex combination of the
// corner displacement differences, so the distance shrinks by at most
//   b = min( max |D_p - D_qi| , |D_p| + max |D_qi| ).
// Requiring b < d - δ for every such pair keeps every pair at least δ apart along the whole
// straight-line path, so no two triangles can cross during the move. Violating pairs get their free
// vertices' displacements scaled down (the smallest factor wins per vertex), repeated until every
// pair holds; a pair that only constrained motion violates is reported.
#include <tbb/parallel_for.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>

#include "geometry/spatial_grid.hpp"
#include "plateau/flow.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"

namespace plateau {

namespace {

double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  if (nn > 0) {
    // Inside the prism over the triangle: the distance to its plane.
    const bool inside = (b - a).cross(p - a).dot(n) >= 0 && (c - b).cross(p - b).dot(n) >= 0 &&
                        (a - c).cross(p - c).dot(n) >= 0;
    if (inside) return std::abs((p - a).dot(n)) / std::sqrt(nn);
  }
  return std::min({point_segment_distance(p, a, b), point_segment_distance(p, b, c),
                   point_segment_distance(p, c, a)});
}

double segment_segment_distance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  const Vec3 d1 = q1 - p1;
  const Vec3 d2 = q2 - p2;
  const Vec3 r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  constexpr double kTiny = 1e-300;
  double s = 0;
  double t = 0;
  if (a <= kTiny && e <= kTiny) return r.norm();
  if (a <= kTiny) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kTiny) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return (p1 + s * d1 - p2 - t * d2).norm();
}

/// A point-triangle (v[0] against v[1..3]) or edge-edge (v[0]v[1] against v[2]v[3]) pair.
struct Primitive {
  bool edges = false;
  std::array<Index, 4> v{};
  double gap = 0;  ///< distance before the move
  auto operator<=>(const Primitive& o) const {
    if (auto c = edges <=> o.edges; c != 0) return c;
    return v <=> o.v;
  }
  bool operator==(const Primitive& o) const { return edges == o.edges && v == o.v; }
};

/// How much the pair's distance can shrink under displacements `d`: from the relative motion of
/// the corners, and from their absolute motion (which scaling can only lower).
struct Bounds {
  double relative = 0;
  double absolute = 0;
  [[nodiscard]] double best() const { return std::min(relative, absolute); }
};
Bounds closing_bounds(const Primitive& p, const std::vector<Vec3>& d) {
  double rel = 0;
  double mine = 0;
  double theirs = 0;
  if (p.edges) {
    for (int i = 0; i < 2; ++i) {
      mine = std::max(mine, d[p.v[i]].norm());
      for (int j = 2; j < 4; ++j) rel = std::max(rel, (d[p.v[i]] - d[p.v[j]]).norm());
    }
    for (int j = 2; j < 4; ++j) theirs = std::max(theirs, d[p.v[j]].norm());
  } else {
    mine = d[p.v[0]].norm();
    for (int j = 1; j < 4; ++j) {
      theirs = std::max(theirs, d[p.v[j]].norm());
      rel = std::max(rel, (d[p.v[0]] - d[p.v[j]]).norm());
    }
  }
  return {rel, mine + theirs};
}

bool shares(const Tri& t, Index v) { return t[0] == v || t[1] == v || t[2] == v; }

}  // namespace

LimiterReport limit_displacements(FoamMesh& mesh, std::span<const Vec3> before, double delta, double h) {
  LimiterReport rep;
  const Index nv = mesh.vertex_slots();
  auto pos = mesh.positions();
  std::vector<Vec3> disp(nv, Vec3::Zero());
  for (Index v = 0; v < nv; ++v) {
    if (mesh.alive(VertexId(v))) disp[v] = pos[v] - before[v];
  }
  const std::vector<FaceId> faces = mesh.faces();
  std::vector<spatial::Box> boxes(faces.size());
  // Per face: centroid, radius about it and unit normal (before the move), for cheap culling.
  std::vector<Vec3> centre(faces.size()), unit_normal(faces.size()), mean_disp(faces.size());
  std::vector<double> radius(faces.size()), spread(faces.size());
  tbb::parallel_for(std::size_t{0}, faces.size(), [&](std::size_t i) {
    const Tri& t = mesh.tri(faces[i]);
    spatial::Box b = spatial::triangle_box(before[t[0]], before[t[1]], before[t[2]]);
    const spatial::Box a = spatial::triangle_box(pos[t[0]], pos[t[1]], pos[t[2]]);
    b.lo = b.lo.cwiseMin(a.lo).array() - delta;
    b.hi = b.hi.cwiseMax(a.hi).array() + delta;
    boxes[i] = b;
    centre[i] = (before[t[0]] + before[t[1]] + before[t[2]]) / 3.0;
    radius[i] = std::max({(before[t[0]] - centre[i]).norm(), (before[t[1]] - centre[i]).norm(),
                          (before[t[2]] - centre[i]).norm()});
    const Vec3 n = (before[t[1]] - before[t[0]]).cross(before[t[2]] - before[t[0]]);
    const double len = n.norm();
    unit_normal[i] = len > 0 ? Vec3(n / len) : Vec3::Zero();
    mean_disp[i] = (disp[t[0]] + disp[t[1]] + disp[t[2]]) / 3.0;
    spread[i] = std::max({(disp[t[0]] - mean_disp[i]).norm(), (disp[t[1]] - mean_disp[i]).norm(),
                          (disp[t[2]] - mean_disp[i]).norm()});
  });
  // Face pairs whose swept boxes (grown by δ) overlap: only they can come within δ.
  const auto pairs = spatial::overlapping_pairs(boxes);

  // The primitive pairs of the face pairs `which` that the current displacements would bring
  // within δ (by the smaller of the relative and absolute bounds).
  const auto violations = [&](const std::vector<std::size_t>& which) {
    tbb::enumerable_thread_specific<std::vector<Primitive>> local;
    tbb::parallel_for(std::size_t{0}, which.size(), [&](std::size_t k) {
      const std::size_t fi = pairs[which[k]].first;
      const std::size_t gi = pairs[which[k]].second;
      const Tri& f = mesh.tri(faces[fi]);
      const Tri& g = mesh.tri(faces[gi]);
      // Bound on the relative displacement between a corner of one face and a corner of the
      // other (through the faces' mean displacements): no distance between points of the two
      // faces shrinks by more.
      const double rel = spread[fi] + spread[gi] + (mean_disp[fi] - mean_disp[gi]).norm();
      const double reachable = rel + delta;
      if ((centre[fi] - centre[gi]).norm() - radius[fi] - radius[gi] > reachable) return;
      auto& out = local.local();
      const auto consider = [&](Primitive p, double gap) {
        p.gap = gap;
        if (closing_bounds(p, disp).best() >= gap - delta) out.push_back(p);
      };
      for (int side = 0; side < 2; ++side) {
        const Tri& a = side == 0 ? f : g;
        const Tri& b = side == 0 ? g : f;
        const std::size_t bi = side == 0 ? gi : fi;
        for (const Index p : a) {
          if (shares(b, p)) continue;
          // Lower bounds on the distance: to the bounding sphere, and to the plane.
          const Vec3 off = before[p] - centre[bi];
          if (std::abs(off.dot(unit_normal[bi])) > reachable || off.norm() - radius[bi] > reachable) continue;
          Primitive prim;
          prim.v = {p, b[0], b[1], b[2]};
          consider(prim, point_triangle_distance(before[p], before[b[0]], before[b[1]], before[b[2]]));
        }
      }
      for (int i = 0; i < 3; ++i) {
        const Index a0 = f[i];
        const Index a1 = f[(i + 1) % 3];
        for (int j = 0; j < 3; ++j) {
          const Index b0 = g[j];
          const Index b1 = g[(j + 1) % 3];
          if (a0 == b0 || a0 == b1 || a1 == b0 || a1 == b1) continue;
          const double apart = (0.5 * (before[a0] + before[a1] - before[b0] - before[b1])).norm() -
                               0.5 * (before[a1] - before[a0]).norm() - 0.5 * (before[b1] - before[b0]).norm();
          if (apart > reachable) continue;
          {
            // The distance between the carrying lines is a lower bound as well.
            const Vec3 n = (before[a1] - before[a0]).cross(before[b1] - before[b0]);
            const double nn = n.norm();
            if (nn > 0 && std::abs((before[b0] - before[a0]).dot(n)) > reachable * nn) continue;
          }
          Primitive prim;
          prim.edges = true;
          // Canonical order, so the same edge pair met through different faces is kept once.
          std::array<Index, 2> e1 = {std::min(a0, a1), std::max(a0, a1)};
          std::array<Index, 2> e2 = {std::min(b0, b1), std::max(b0, b1)};
          if (e2 < e1) std::swap(e1, e2);
          prim.v = {e1[0], e1[1], e2[0], e2[1]};
          consider(prim, segment_segment_distance(before[prim.v[0]], before[prim.v[1]], before[prim.v[2]],
                                                  before[prim.v[3]]));
        }
      }
    });
    std::vector<Primitive> out;
    for (const auto& part : local) out.insert(out.end(), part.begin(), part.end());
    std::sort(out.begin(), out.end());
    out.erase(std::unique(out.begin(), out.end()), out.end());
    return out;
  };

  std::vector<std::size_t> which(pairs.size());
  std::iota(which.begin(), which.end(), std::size_t{0});
  std::vector<double> factor(nv, 1.0);
  std::vector<std::uint8_t> touched(nv, 0);
  // Scaling a vertex changes the relative motion of every pair it belongs to, so after each round
  // the face pairs around the scaled vertices are evaluated again, until a round scales nothing.
  for (int round = 0; !which.empty(); ++round) {
    const std::vector<Primitive> bad = violations(which);
    rep.candidates += static_cast<Index>(bad.size());
    std::vector<Index> scaled;
    for (const Primitive& p : bad) {
      const double bound = closing_bounds(p, disp).best();
      const double allowed = p.gap - delta;
      if (bound < allowed) continue;  // fixed by an earlier scaling in this round
      // After a few rounds, freeze the pair's free vertices outright.
      const double s = (round < 8 && allowed > 0) ? 0.999 * allowed / bound : 0.0;
      bool any_free = false;
      for (const Index v : p.v) {
        if (mesh.constrained(VertexId(v)) || disp[v].isZero()) continue;
        any_free = true;
        factor[v] *= s;
        disp[v] *= s;
        scaled.push_back(v);
      }
      if (!any_free) ++rep.unresolved;
    }
    if (scaled.empty()) break;
    for (Index v : scaled) touched[v] = 1;
    which.clear();
    for (std::size_t k = 0; k < pairs.size(); ++k) {
      bool hit = false;
      for (const Index v : mesh.tri(faces[pairs[k].first])) hit = hit || touched[v];
      for (const Index v : mesh.tri(faces[pairs[k].second])) hit = hit || touched[v];
      if (hit) which.push_back(k);
    }
    for (Index v : scaled) touched[v] = 0;
  }
  for (Index v = 0; v < nv; ++v) {
    if (factor[v] == 1.0) continue;
    ++rep.limited;
    rep.min_factor = std::min(rep.min_factor, factor[v]);
    pos[v] = before[v] + disp[v];
    if (h > 0) mesh.velocity(VertexId(v)) = disp[v] / h;
  }
  return rep;
}

Index freeze_crossings(FoamMesh& mesh, std::span<const Vec3> before) {
  Index frozen = 0;
  auto pos = mesh.positions();
  std::vector<std::pair<Index, Index>> hits =
      find_intersecting_pairs(mesh.positions(), mesh.triangles(), mesh.face_alive());
  while (!hits.empty()) {
    std::vector<Index> query;
    bool changed = false;
    for (const auto& [a, b] : hits) {
      for (const Index f : {a, b}) {
        for (const Index v : mesh.tri(FaceId(f))) {
          if (pos[v] == before[v]) continue;
          pos[v] = before[v];
          mesh.velocity(VertexId(v)) = Vec3::Zero();
          ++frozen;
          changed = true;
          for (const Index g : mesh.vertex_faces(VertexId(v))) query.push_back(g);
        }
      }
    }
    // Nothing left to undo: the crossing was there before the move.
    if (!changed) break;
    std::sort(query.begin(), query.end());
    query.erase(std::unique(query.begin(), query.end()), query.end());
    hits = find_intersections_with(mesh.positions(), mesh.triangles(), mesh.face_alive(), query);
  }
  return frozen;
}

}  // namespace plateau
