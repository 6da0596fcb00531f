#include "plateau/rewrite.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <numbers>
#include <cstdint>

#include "plateau/error.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"

namespace plateau {

namespace {

struct Quality {
  double min_angle;
  double max_angle;
  double area;
};

Quality triangle_quality(const Vec3& a, const Vec3& b, const Vec3& c) {
  const std::array<Vec3, 3> x{a, b, c};
  Quality q{std::numbers::pi, 0, triangle_area(a, b, c)};
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = x[(k + 1) % 3] - x[k];
    const Vec3 v = x[(k + 2) % 3] - x[k];
    const double ang = std::atan2(u.cross(v).norm(), u.dot(v));
    q.min_angle = std::min(q.min_angle, ang);
    q.max_angle = std::max(q.max_angle, ang);
  }
  return q;
}

/// Limits on a triangle's angles, for certifying without arctangents that angles lie within them.
struct AngleLimits {
  double cos_lo, sin_lo, cos_hi, sin_hi;
  AngleLimits(double lo, double hi) : cos_lo(std::cos(lo)), sin_lo(std::sin(lo)), cos_hi(std::cos(hi)), sin_hi(std::sin(hi)) {}
};

/// True if every corner angle of (a, b, c), as triangle_quality() computes it, certainly lies in
/// [lo, hi]. For a corner with s = |u × v| and c = u · v (the values the arctangent is taken of)
/// the angle φ satisfies s cos t − c sin t = r sin(φ − t), r = |(s, c)|, so a value beyond 1e-9
/// (s + |c|) puts φ more than 1e-9 past t, far beyond the rounding of this test and of the
/// arctangent. Otherwise (near a limit, or degenerate) it answers false.
bool angles_certainly_within(const Vec3& a, const Vec3& b, const Vec3& c, const AngleLimits& lim) {
  const std::array<Vec3, 3> x{a, b, c};
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = x[(k + 1) % 3] - x[k];
    const Vec3 v = x[(k + 2) % 3] - x[k];
    const double sn = u.cross(v).norm();
    const double cs = u.dot(v);
    const double margin = 1e-9 * (sn + std::abs(cs));
    if (!(sn * lim.cos_lo - cs * lim.sin_lo > margin) || !(sn * lim.cos_hi - cs * lim.sin_hi < -margin)) return false;
  }
  return true;
}

/// The mesh as it will be after the rewrite, seen through the few vertices and faces it touches.
struct Preview {
  const FoamMesh& mesh;
  const Rewrite& r;
  std::vector<Vec3> new_pos;
  std::vector<std::pair<Index, Vec3>> moves;  // sorted by vertex

  Preview(const FoamMesh& m, const Rewrite& rw) : mesh(m), r(rw) {
    for (const auto& nv : r.new_vertices) {
      Vec3 p = Vec3::Zero();
      for (const auto& [v, w] : nv.weights) p += w * mesh.position(VertexId(v));
      new_pos.push_back(nv.position ? *nv.position : p);
    }
    moves = r.moves;
    std::sort(moves.begin(), moves.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  }
  [[nodiscard]] Vec3 position(Index k) const {
    if (k < 0) return new_pos[static_cast<std::size_t>(-1 - k)];
    auto it = std::lower_bound(moves.begin(), moves.end(), k, [](const auto& m, Index v) { return m.first < v; });
    if (it != moves.end() && it->first == k) return it->second;
    return mesh.position(VertexId(k));
  }
};

/// A small set of face ids, sorted for lookups.
class SortedIds {
 public:
  explicit SortedIds(std::vector<Index> ids) : ids_(std::move(ids)) {
    std::sort(ids_.begin(), ids_.end());
    ids_.erase(std::unique(ids_.begin(), ids_.end()), ids_.end());
  }
  [[nodiscard]] bool count(Index f) const { return std::binary_search(ids_.begin(), ids_.end(), f); }

 private:
  std::vector<Index> ids_;
};

/// A face whose geometry the rewrite changes, as it will be: vertex keys (new vertices negative),
/// corner positions, bounding box and the range of grid cells the box meets.
struct ChangedFace {
  std::array<Index, 3> v;
  std::array<Vec3, 3> p;
  Vec3 lo;
  Vec3 hi;
  std::array<std::int64_t, 3> cell_lo;
  std::array<std::int64_t, 3> cell_hi;
};

std::int64_t cell_count(const std::array<std::int64_t, 3>& a, const std::array<std::int64_t, 3>& b) {
  return (b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1);
}

/// True if the closed boxes [alo, ahi] and [blo, bhi] share no point.
bool boxes_apart(const Vec3& alo, const Vec3& ahi, const Vec3& blo, const Vec3& bhi) {
  return (alo.array() > bhi.array()).any() || (ahi.array() < blo.array()).any();
}

/// True if plane `side` (of a triangle with corner keys `t`) certainly has every corner of `c` that
/// is not a corner of t strictly on one side: then c meets that plane, and so the triangle, only in
/// the hull of the corners they share, which triangles_intersect does not count. Needs at least
/// one such corner, and a shared key must mean a shared position.
bool plane_clears(const PlaneSide& side, const Tri& t, const Tri& c_keys, const std::array<Vec3, 3>& c_pos) {
  int first = 0;
  for (int k = 0; k < 3; ++k) {
    const Index key = c_keys[k];
    if (key == t[0] || key == t[1] || key == t[2]) continue;
    const int s = side.side(c_pos[k]);
    if (s == 0 || (first != 0 && s != first)) return false;
    first = s;
  }
  return first != 0;
}

/// Exact test of changed face `c` against a face that stays (corners `t` at `q`), after the
/// closed boxes are found to meet.
bool changed_meets(const ChangedFace& c, const Tri& t, const std::array<Vec3, 3>& q, const Vec3& lo,
                   const Vec3& hi) {
  return !boxes_apart(lo, hi, c.lo, c.hi) && triangles_intersect(c.v, c.p, t, q);
}

/// True if a changed face meets a face that stays, or another changed face. A changed face is
/// tested against the faces the grid lists in the cells its box meets (every live face if that
/// is more than FaceGrid::kMaxCells cells), less the removed faces and those of moved vertices
/// (which are among the changed faces), once the boxes meet.
bool crosses_other_films(const FoamMesh& mesh, const Preview& pv, const std::vector<std::array<Index, 3>>& faces,
                         const std::vector<Index>& removed, const FaceGrid& grid) {
  // Per face slot, whether the face is removed or has a moved corner (its replacement is among
  // the changed faces): set for this call and cleared on the way out. Like the other buffers
  // here, kept between calls on this thread.
  thread_local std::vector<std::uint8_t> excluded;
  thread_local std::vector<Index> excluded_list;
  thread_local std::vector<ChangedFace> changed;
  thread_local std::vector<std::pair<Index, std::uint64_t>> tests;
  if (excluded.size() < static_cast<std::size_t>(mesh.face_slots())) excluded.resize(static_cast<std::size_t>(mesh.face_slots()), 0);
  excluded_list.clear();
  const auto exclude = [&](Index f) {
    if (excluded[static_cast<std::size_t>(f)] == 0) excluded_list.push_back(f);
    excluded[static_cast<std::size_t>(f)] = 1;
  };
  for (const Index f : removed) exclude(f);
  for (const auto& [v, p] : pv.moves)
    for (Index f : mesh.vertex_faces(VertexId(v))) exclude(f);
  struct Clear {
    ~Clear() {
      for (const Index f : excluded_list) excluded[static_cast<std::size_t>(f)] = 0;
    }
  } clear_on_return;
  changed.resize(faces.size());
  bool small = changed.size() <= 64;
  std::array<std::int64_t, 3> all_lo{}, all_hi{};
  for (std::size_t i = 0; i < changed.size(); ++i) {
    ChangedFace& c = changed[i];
    c.v = faces[i];
    for (int k = 0; k < 3; ++k) c.p[k] = pv.position(c.v[k]);
    c.lo = c.p[0];
    c.hi = c.p[0];
    for (int k = 1; k < 3; ++k) {
      c.lo = c.lo.cwiseMin(c.p[k]);
      c.hi = c.hi.cwiseMax(c.p[k]);
    }
    c.cell_lo = grid.cell_of(c.lo);
    c.cell_hi = grid.cell_of(c.hi);
    if (cell_count(c.cell_lo, c.cell_hi) > FaceGrid::kMaxCells) small = false;
    for (int a = 0; a < 3; ++a) {
      all_lo[a] = i == 0 ? c.cell_lo[a] : std::min(all_lo[a], c.cell_lo[a]);
      all_hi[a] = i == 0 ? c.cell_hi[a] : std::max(all_hi[a], c.cell_hi[a]);
    }
  }
  const auto stays = [&](Index f) { return excluded[static_cast<std::size_t>(f)] == 0; };
  // The changed faces' planes, for the pair tests against faces that stay and among themselves.
  thread_local std::vector<PlaneSide> planes;
  planes.clear();
  for (const ChangedFace& c : changed) planes.emplace_back(c.p[0], c.p[1], c.p[2]);
  const auto corners = [&](const Tri& t, std::array<Vec3, 3>& q, Vec3& lo, Vec3& hi) {
    for (int k = 0; k < 3; ++k) q[k] = mesh.position(VertexId(t[k]));
    lo = q[0];
    hi = q[0];
    for (int k = 1; k < 3; ++k) {
      lo = lo.cwiseMin(q[k]);
      hi = hi.cwiseMax(q[k]);
    }
  };
  if (!changed.empty() && small && cell_count(all_lo, all_hi) <= FaceGrid::kMaxCells) {
    // One sweep over the cells of all changed faces: each entry is marked with the changed faces
    // whose cell range holds its cell, and each distinct face is then tested against those.
    // Per face slot, the changed faces it is to be tested against (kept between calls, all
    // zero outside them), and the faces marked.
    thread_local std::vector<std::uint64_t> marks;
    thread_local std::vector<Index> marked;
    if (marks.size() < static_cast<std::size_t>(mesh.face_slots())) marks.resize(static_cast<std::size_t>(mesh.face_slots()), 0);
    marked.clear();
    for (std::int64_t i = all_lo[0]; i <= all_hi[0]; ++i)
      for (std::int64_t j = all_lo[1]; j <= all_hi[1]; ++j)
        for (std::int64_t k = all_lo[2]; k <= all_hi[2]; ++k) {
          std::uint64_t mask = 0;
          for (std::size_t c = 0; c < changed.size(); ++c) {
            const ChangedFace& cf = changed[c];
            if (i >= cf.cell_lo[0] && i <= cf.cell_hi[0] && j >= cf.cell_lo[1] && j <= cf.cell_hi[1] &&
                k >= cf.cell_lo[2] && k <= cf.cell_hi[2]) {
              mask |= std::uint64_t{1} << c;
            }
          }
          if (mask == 0) continue;
          grid.for_each_in_cell(i, j, k, [&](Index f) {
            if (!mesh.alive(FaceId(f))) return false;
            std::uint64_t& m = marks[static_cast<std::size_t>(f)];
            if (m == 0) marked.push_back(f);
            m |= mask;
            return false;
          });
        }
    // The marks are cleared before any test, so the next call starts from zero whatever happens.
    tests.clear();
    for (Index f : marked) {
      std::uint64_t& m = marks[static_cast<std::size_t>(f)];
      if (stays(f)) tests.emplace_back(f, m);
      m = 0;
    }
    // The changed faces' boxes side by side, and the box around them all.
    thread_local std::vector<Vec3> box_lo, box_hi;
    box_lo.resize(changed.size());
    box_hi.resize(changed.size());
    Vec3 union_lo = changed[0].lo, union_hi = changed[0].hi;
    for (std::size_t c = 0; c < changed.size(); ++c) {
      box_lo[c] = changed[c].lo;
      box_hi[c] = changed[c].hi;
      union_lo = union_lo.cwiseMin(changed[c].lo);
      union_hi = union_hi.cwiseMax(changed[c].hi);
    }
    std::array<Vec3, 3> q;
    Vec3 lo, hi;
    for (const auto& [f, mask] : tests) {
      const Tri& t = mesh.tri(FaceId(f));
      corners(t, q, lo, hi);
      if (boxes_apart(lo, hi, union_lo, union_hi)) continue;
      // Most pairs are cleared by the plane of the face that stays, set up once for all of them.
      const PlaneSide side(q[0], q[1], q[2]);
      for (std::uint64_t m = mask; m != 0; m &= m - 1) {
        const auto c = static_cast<std::size_t>(std::countr_zero(m));
        if (boxes_apart(lo, hi, box_lo[c], box_hi[c])) continue;
        if (plane_clears(side, t, changed[c].v, changed[c].p) || plane_clears(planes[c], changed[c].v, t, q)) continue;
        if (triangles_intersect(changed[c].v, changed[c].p, t, q)) return true;
      }
    }
  } else {
    std::array<Vec3, 3> q;
    Vec3 lo, hi;
    for (const ChangedFace& c : changed) {
      for (Index f : grid.query(mesh, c.lo, c.hi)) {
        if (!stays(f)) continue;
        const Tri& t = mesh.tri(FaceId(f));
        corners(t, q, lo, hi);
        if (changed_meets(c, t, q, lo, hi)) return true;
      }
    }
  }
  // Changed faces among themselves (apart boxes, or the first face's plane, clear most pairs).
  for (std::size_t i = 0; i < changed.size(); ++i) {
    const ChangedFace& a = changed[i];
    for (std::size_t j = i + 1; j < changed.size(); ++j) {
      const ChangedFace& b = changed[j];
      if (boxes_apart(a.lo, a.hi, b.lo, b.hi) || plane_clears(planes[i], a.v, b.v, b.p)) continue;
      if (triangles_intersect(a.v, a.p, b.v, b.p)) return true;
    }
  }
  return false;
}

}  // namespace

std::string check_rewrite(const FoamMesh& mesh, const Rewrite& r, const RewriteRules& rules, const FaceGrid* grid) {
  const Preview pv(mesh, r);
  const SortedIds removed(r.remove_faces);
  for (Index f : r.remove_faces) {
    if (!mesh.alive(FaceId(f))) return "removes a face that does not exist";
  }
  for (const auto& [v, p] : r.moves) {
    if (!mesh.alive(VertexId(v))) return "moves a vertex that does not exist";
    if (mesh.constrained(VertexId(v)) && p != mesh.position(VertexId(v))) return "moves a constrained vertex";
    if (!std::isfinite(p.x()) || !std::isfinite(p.y()) || !std::isfinite(p.z())) return "moves a vertex to a non-finite position";
  }
  // Worst quality among the faces being replaced (for relative quality).
  double worst_min_angle = std::numbers::pi;
  double worst_max_angle = 0;
  double smallest_area = std::numeric_limits<double>::infinity();
  for (Index f : r.remove_faces) {
    const Tri& t = mesh.tri(FaceId(f));
    const Quality q = triangle_quality(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                       mesh.position(VertexId(t[2])));
    worst_min_angle = std::min(worst_min_angle, q.min_angle);
    worst_max_angle = std::max(worst_max_angle, q.max_angle);
    smallest_area = std::min(smallest_area, q.area);
  }
  // Faces whose geometry changes: the new ones, and the untouched faces of moved vertices.
  struct Checked {
    std::array<Index, 3> v;
    Index parent;
  };
  std::vector<Checked> changed;
  for (const auto& nf : r.add_faces) {
    if (nf.labels.front == nf.labels.back) return "a new face has the same region on both sides";
    if (nf.v[0] == nf.v[1] || nf.v[1] == nf.v[2] || nf.v[0] == nf.v[2]) return "a new face repeats a vertex";
    changed.push_back({nf.v, nf.parent});
  }
  {
    // A face with several moved corners is checked once.
    const std::size_t first_moved = changed.size();
    for (const auto& [v, p] : r.moves) {
      for (Index f : mesh.vertex_faces(VertexId(v))) {
        if (removed.count(f)) continue;
        bool seen = false;
        for (std::size_t k = first_moved; k < changed.size() && !seen; ++k) seen = changed[k].parent == f;
        if (!seen) changed.push_back({mesh.tri(FaceId(f)), f});
      }
    }
  }
  const AngleLimits limits(rules.min_angle_rad, rules.max_angle_rad);
  for (const Checked& c : changed) {
    const Vec3 a = pv.position(c.v[0]);
    const Vec3 b = pv.position(c.v[1]);
    const Vec3 d = pv.position(c.v[2]);
    // Angles certainly within the limits pass both angle tests whatever their values: only the
    // area is needed then.
    const bool within = angles_certainly_within(a, b, d, limits);
    const Quality q = within ? Quality{0, 0, triangle_area(a, b, d)} : triangle_quality(a, b, d);
    const bool relax = rules.relative_quality && !r.remove_faces.empty();
    if (q.area < rules.min_area && !(relax && q.area >= smallest_area)) return "would create a triangle below the minimum area";
    if (!within && q.min_angle < rules.min_angle_rad && !(relax && q.min_angle >= worst_min_angle)) return "would create a triangle angle below the minimum";
    if (!within && q.max_angle > rules.max_angle_rad && !(relax && q.max_angle <= worst_max_angle)) return "would create a triangle angle above the maximum";
    if (c.parent >= 0) {
      const Tri& t = mesh.tri(FaceId(c.parent));
      const Vec3 n0 = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                           mesh.position(VertexId(t[2])));
      const Vec3 n1 = triangle_area_normal(a, b, d);
      const double cosang = n0.dot(n1) / (n0.norm() * n1.norm());
      if (!(cosang > std::cos(rules.max_normal_turn_rad))) return "would flip or fold a triangle";
    }
  }
  // No new face may duplicate a face that stays, or another new face.
  std::vector<std::array<Index, 3>> keys;
  for (const auto& nf : r.add_faces) {
    std::array<Index, 3> k = nf.v;
    std::sort(k.begin(), k.end());
    keys.push_back(k);
    if (k[0] < 0) continue;  // uses a new vertex: cannot duplicate an existing face
    for (Index f : mesh.vertex_faces(VertexId(k[0]))) {
      if (removed.count(f)) continue;
      std::array<Index, 3> o = mesh.tri(FaceId(f));
      std::sort(o.begin(), o.end());
      if (o == k) return "would duplicate an existing face";
    }
  }
  std::sort(keys.begin(), keys.end());
  if (std::adjacent_find(keys.begin(), keys.end()) != keys.end()) return "adds the same face twice";

  // Around every edge of a changed face, the films must keep a consistent angular order: a face
  // swung past another film at a shared edge crosses it there (which a triangle-pair test, seeing
  // only the shared edge, cannot tell).
  {
    // The distinct edges, ascending (any order gives the same answer); the buffers are kept
    // between calls on this thread.
    thread_local std::vector<std::pair<Index, Index>> edges;
    edges.clear();
    for (const Checked& c : changed) {
      for (int k = 0; k < 3; ++k) {
        Index a = c.v[k], b = c.v[(k + 1) % 3];
        if (a > b) std::swap(a, b);
        edges.emplace_back(a, b);
      }
    }
    std::sort(edges.begin(), edges.end());
    edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
    struct Around {
      std::array<Index, 3> v;
      FaceLabels labels;
      double angle;
    };
    thread_local std::vector<Around> around;
    for (const auto& [a, b] : edges) {
      around.clear();
      for (const auto& nf : r.add_faces) {
        const auto& v = nf.v;
        const bool has_a = v[0] == a || v[1] == a || v[2] == a;
        const bool has_b = v[0] == b || v[1] == b || v[2] == b;
        if (has_a && has_b) around.push_back({v, nf.labels, 0.0});
      }
      if (a >= 0) {
        // Every face of a has a: those with b as well are around the edge.
        for (Index f : mesh.vertex_faces(VertexId(a))) {
          const Tri& t = mesh.tri(FaceId(f));
          if ((t[0] == b || t[1] == b || t[2] == b) && !removed.count(f)) around.push_back({t, mesh.labels(FaceId(f)), 0.0});
        }
      }
      if (around.size() < 3) continue;  // two faces cannot be out of order
      const Vec3 pa = pv.position(a);
      const Vec3 axis = (pv.position(b) - pa).normalized();
      auto conormal = [&](const std::array<Index, 3>& v) {
        Index o = v[0];
        for (Index x : v) {
          if (x != a && x != b) o = x;
        }
        const Vec3 w = pv.position(o) - pa;
        return Vec3((w - w.dot(axis) * axis).normalized());
      };
      const Vec3 ref = conormal(around[0].v);
      const Vec3 up = axis.cross(ref);
      for (Around& x : around) {
        const Vec3 c = conormal(x.v);
        x.angle = std::atan2(c.dot(up), c.dot(ref));
        if (x.angle < 0) x.angle += 2 * std::numbers::pi;
      }
      around[0].angle = 0;
      std::sort(around.begin(), around.end(), [](const Around& x, const Around& y) { return x.angle < y.angle; });
      auto ahead = [&](const Around& x) {
        const Vec3 n = triangle_area_normal(pv.position(x.v[0]), pv.position(x.v[1]), pv.position(x.v[2]));
        return n.dot(axis.cross(conormal(x.v))) > 0 ? x.labels.front : x.labels.back;
      };
      for (std::size_t k = 0; k < around.size(); ++k) {
        const Around& f0 = around[k];
        const Around& f1 = around[(k + 1) % around.size()];
        if (ahead(f0) != f1.labels.other(ahead(f1))) return "would fold a film through another at a shared edge";
      }
    }
  }
  if (rules.check_clearance && grid != nullptr) {
    std::vector<std::array<Index, 3>> faces;
    faces.reserve(changed.size());
    for (const Checked& c : changed) faces.push_back(c.v);
    if (crosses_other_films(mesh, pv, faces, r.remove_faces, *grid)) return "would make films cross";
  }
  return {};
}

RewriteResult commit_rewrite(FoamMesh& mesh, const Rewrite& r, FaceGrid* grid) {
  RewriteResult out;
  // New vertices first (weights refer to the old state).
  std::vector<std::pair<std::string, double>> attr_values;
  for (const auto& nv : r.new_vertices) {
    Vec3 p = Vec3::Zero();
    Vec3 u = Vec3::Zero();
    for (const auto& [v, w] : nv.weights) {
      p += w * mesh.position(VertexId(v));
      u += w * mesh.velocity(VertexId(v));
    }
    attr_values.clear();
    for (const auto& [name, values] : mesh.vertex_attributes()) {
      double a = 0;
      for (const auto& [v, w] : nv.weights) a += w * values[v];
      attr_values.emplace_back(name, a);
    }
    const VertexId id = mesh.add_vertex(nv.position ? *nv.position : p, u, nv.constrained);
    for (const auto& [name, a] : attr_values) mesh.vertex_attribute(name)[id.idx] = a;
    out.new_vertices.push_back(id.idx);
  }
  for (Index f : r.remove_faces) mesh.remove_face(FaceId(f));
  for (const auto& [v, p] : r.moves) mesh.position(VertexId(v)) = p;
  for (const auto& nf : r.add_faces) {
    Tri t;
    for (int k = 0; k < 3; ++k) t[k] = nf.v[k] >= 0 ? nf.v[k] : out.new_vertices[static_cast<std::size_t>(-1 - nf.v[k])];
    const FaceId f = mesh.add_face(t, nf.labels);
    out.new_faces.push_back(f.idx);
    if (grid) grid->insert(mesh, f.idx);
  }
  if (grid) {
    for (const auto& [v, p] : r.moves)
      for (Index f : mesh.vertex_faces(VertexId(v))) grid->insert(mesh, f);
  }
  for (Index v : r.remove_vertices) mesh.remove_vertex(VertexId(v));
  return out;
}

}  // namespace plateau
