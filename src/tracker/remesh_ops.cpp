#include "tracker/remesh_ops.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <span>

#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"

namespace plateau {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// Neighbours of v across wire-boundary edges (edges with a single face).
std::vector<Index> boundary_neighbors(const FoamMesh& mesh, Index v) {
  std::vector<Index> out;
  for (VertexId w : mesh.vertex_neighbors(VertexId(v))) {
    if (mesh.edge_face_count(VertexId(v), w) == 1) out.push_back(w.idx);
  }
  return out;
}

/// Neighbours of v across junction edges (three or more faces).
std::vector<Index> border_neighbors(const FoamMesh& mesh, Index v) {
  std::vector<Index> out;
  for (VertexId w : mesh.vertex_neighbors(VertexId(v))) {
    if (mesh.edge_face_count(VertexId(v), w) >= 3) out.push_back(w.idx);
  }
  return out;
}

bool collinear(const Vec3& p, const Vec3& q, const Vec3& r) {
  const Vec3 u = q - p;
  const Vec3 w = r - p;
  return u.cross(w).norm() <= 1e-9 * u.norm() * w.norm();
}

Tri replace(const Tri& t, Index from, Index to) {
  Tri o = t;
  for (Index& v : o) {
    if (v == from) v = to;
  }
  return o;
}

double angle_at(const Vec3& apex, const Vec3& p, const Vec3& q) {
  const Vec3 u = p - apex;
  const Vec3 w = q - apex;
  return std::atan2(u.cross(w).norm(), u.dot(w));
}

/// `rules` relaxed to the worst angles and area among v's faces.
RewriteRules no_worse_than_faces_at(const FoamMesh& mesh, Index v, const RewriteRules& rules) {
  RewriteRules r = rules;
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const Tri& t = mesh.tri(FaceId(f));
    const Vec3& p0 = mesh.position(VertexId(t[0]));
    const Vec3& p1 = mesh.position(VertexId(t[1]));
    const Vec3& p2 = mesh.position(VertexId(t[2]));
    for (double a : {angle_at(p0, p1, p2), angle_at(p1, p2, p0), angle_at(p2, p0, p1)}) {
      r.min_angle_rad = std::min(r.min_angle_rad, a);
      r.max_angle_rad = std::max(r.max_angle_rad, a);
    }
    r.min_area = std::min(r.min_area, triangle_area(p0, p1, p2));
  }
  return r;
}

/// Area of the faces `r` adds minus the area of `removed` (the faces it removes), for a rewrite
/// with one new vertex placed by its weights (or its position).
double collapse_area_change(const FoamMesh& mesh, const Rewrite& r, std::span<const Index> removed) {
  const Rewrite::NewVertex& m = r.new_vertices.front();
  Vec3 x = Vec3::Zero();
  if (m.position) {
    x = *m.position;
  } else {
    for (const auto& [v, w] : m.weights) x += w * mesh.position(VertexId(v));
  }
  auto at = [&](Index v) { return v < 0 ? x : mesh.position(VertexId(v)); };
  double change = 0;
  for (const Rewrite::NewFace& f : r.add_faces) change += triangle_area(at(f.v[0]), at(f.v[1]), at(f.v[2]));
  for (Index f : removed) change -= face_area(mesh, FaceId(f));
  return change;
}

}  // namespace

std::string apply_rewrite(FoamMesh& mesh, const Rewrite& r, const RewriteRules& rules, FaceGrid* grid) {
  std::string why = check_rewrite(mesh, r, rules, grid);
  if (!why.empty()) return why;
  commit_rewrite(mesh, r, grid);
  return {};
}

VertexRank vertex_rank(const FoamMesh& mesh, Index v) {
  if (mesh.constrained(VertexId(v))) return VertexRank::Constrained;
  const std::size_t n = count_vertex_regions(mesh, VertexId(v));
  if (n >= 4) return VertexRank::Quad;
  if (n == 3) return VertexRank::Triple;
  return VertexRank::Manifold;
}

RewriteRules rewrite_rules(const TrackerSettings& s) {
  RewriteRules r;
  r.min_angle_rad = s.min_angle_deg * kDeg;
  r.max_angle_rad = s.max_angle_deg * kDeg;
  r.min_area = s.min_area_ratio * s.edge_length * s.edge_length;
  r.check_clearance = s.check_clearance;
  return r;
}

std::string split_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid) {
  const auto faces = mesh.edge_faces(VertexId(a), VertexId(b));
  if (faces.empty()) return "no such edge";
  const bool wire = faces.size() == 1;
  if (wire) {
    bool straight = false;
    const Vec3& pa = mesh.position(VertexId(a));
    const Vec3& pb = mesh.position(VertexId(b));
    for (Index c : boundary_neighbors(mesh, a)) {
      if (c != b && collinear(mesh.position(VertexId(c)), pa, pb)) straight = true;
    }
    for (Index c : boundary_neighbors(mesh, b)) {
      if (c != a && collinear(pa, pb, mesh.position(VertexId(c)))) straight = true;
    }
    if (!straight) return "the wire is curved here: a midpoint would leave it";
  }
  Rewrite r;
  Rewrite::NewVertex m;
  m.weights = {{a, 0.5}, {b, 0.5}};
  m.constrained = wire;
  r.new_vertices.push_back(m);
  for (FaceId f : faces) {
    const Tri& t = mesh.tri(f);
    r.remove_faces.push_back(f.idx);
    r.add_faces.push_back({replace(t, b, -1), mesh.labels(f), f.idx});
    r.add_faces.push_back({replace(t, a, -1), mesh.labels(f), f.idx});
  }
  return apply_rewrite(mesh, r, rules, grid);
}

std::string collapse_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid,
                          double t1_length, Index* t1_vertex, double t1_keep_from) {
  if (t1_vertex) *t1_vertex = -1;
  const auto faces = mesh.edge_faces(VertexId(a), VertexId(b));
  if (faces.empty()) return "no such edge";
  const VertexRank ra = vertex_rank(mesh, a);
  const VertexRank rb = vertex_rank(mesh, b);
  if (ra == VertexRank::Constrained && rb == VertexRank::Constrained) return "both ends are constrained";
  Index keep = a;
  Index gone = b;
  if (rb > ra) std::swap(keep, gone);
  const VertexRank rg = std::min(ra, rb);
  const bool on_border = faces.size() >= 3;
  // Below the T1 length junctions may merge: the T1 pass then pops the merged vertex apart the way
  // that lowers the area most (the pop distance is larger, so the two never undo each other).
  const double len = (mesh.position(VertexId(a)) - mesh.position(VertexId(b))).norm();
  const bool t1 = len < t1_length;
  const char* topological = nullptr;  // why the collapse would be refused above the T1 length
  if (rg >= VertexRank::Triple && !on_border) {
    topological = "would merge two junction curves";
  } else if (ra == rb && ra == VertexRank::Quad) {
    topological = "would merge two quad points";
  } else {
    // The regions meeting at the removed vertex must all meet at the kept one.
    const auto regions_keep = vertex_regions(mesh, VertexId(keep));
    for (Label l : vertex_regions(mesh, VertexId(gone))) {
      if (!std::binary_search(regions_keep.begin(), regions_keep.end(), l)) {
        topological = "would change the regions meeting at a vertex";
        break;
      }
    }
  }
  if (topological && !t1) return topological;
  // Link condition: the common neighbours are exactly the apices of the edge's faces.
  std::vector<Index> apices;
  for (FaceId f : faces) apices.push_back(opposite_vertex(mesh.tri(f), a, b));
  std::sort(apices.begin(), apices.end());
  apices.erase(std::unique(apices.begin(), apices.end()), apices.end());
  const auto na = mesh.vertex_neighbors(VertexId(a));
  const auto nb = mesh.vertex_neighbors(VertexId(b));
  std::vector<Index> common;
  for (VertexId w : na) {
    if (std::binary_search(nb.begin(), nb.end(), w)) common.push_back(w.idx);
  }
  if (common != apices) return "link condition fails (the collapse would pinch the surface)";
  // A wire-boundary vertex may not be dragged off the wire; a boundary edge between a free and a
  // constrained vertex cannot exist, so only the rank order matters here.
  Rewrite r;
  Rewrite::NewVertex m;
  if (ra == rb) {
    m.weights = {{a, 0.5}, {b, 0.5}};
  } else {
    m.weights = {{keep, 1.0}};
    m.position = mesh.position(VertexId(keep));
  }
  m.constrained = mesh.constrained(VertexId(keep));
  r.new_vertices.push_back(m);
  std::vector<Index> touched(mesh.vertex_faces(VertexId(a)).begin(), mesh.vertex_faces(VertexId(a)).end());
  touched.insert(touched.end(), mesh.vertex_faces(VertexId(b)).begin(), mesh.vertex_faces(VertexId(b)).end());
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  for (Index f : touched) {
    r.remove_faces.push_back(f);
    if (std::binary_search(faces.begin(), faces.end(), FaceId(f))) continue;
    Tri t = replace(replace(mesh.tri(FaceId(f)), a, -1), b, -1);
    r.add_faces.push_back({t, mesh.labels(FaceId(f)), f});
  }
  r.remove_vertices = {a, b};
  // Collapsing a Plateau border (three films) between two quad points is the first half of a T1,
  // which the flow asks for only where the border is being squeezed out: if merging its ends
  // raised the area, the border is short because its equilibrium length is short, and collapsing
  // it would only have the pop rebuild it, over and over. Below half the T1 length it collapses
  // whatever the area does: a border that short would hold the flow to tiny sub-steps. Edges of
  // four or more films are never kept: Plateau's laws allow none.
  const bool quad_border = faces.size() == 3 && ra == VertexRank::Quad && rb == VertexRank::Quad;
  if (topological && quad_border && len >= t1_keep_from * t1_length && collapse_area_change(mesh, r, touched) > 0) {
    return "the T1 collapse would raise the area";
  }
  std::string why = check_rewrite(mesh, r, rules, grid);
  if (!why.empty()) return why;
  const RewriteResult res = commit_rewrite(mesh, r, grid);
  if (t1_vertex && topological) *t1_vertex = res.new_vertices[0];
  return {};
}

/// True if the angles at c and d opposite edge ab certainly add up to less than π (their
/// cotangents certainly have a positive sum), so that no rounding of the angles puts the sum
/// above π + 1e-9.
bool certainly_delaunay(const Vec3& pa, const Vec3& pb, const Vec3& pc, const Vec3& pd) {
  const auto cot = [&](const Vec3& apex) {
    const Vec3 u = pa - apex;
    const Vec3 w = pb - apex;
    const double s = u.cross(w).norm();
    return s > 0 ? u.dot(w) / s : std::numeric_limits<double>::quiet_NaN();
  };
  const double x = cot(pc);
  const double y = cot(pd);
  return std::isfinite(x) && std::isfinite(y) && x + y > 1e-12 * (std::abs(x) + std::abs(y));
}

/// True if some face of the mesh has both a and b.
bool has_edge(const FoamMesh& mesh, Index a, Index b) {
  for (Index f : mesh.vertex_faces(VertexId(a))) {
    const Tri& t = mesh.tri(FaceId(f));
    if (t[0] == b || t[1] == b || t[2] == b) return true;
  }
  return false;
}

const char* flip_refusal(const FoamMesh& mesh, Index a, Index b, FlipProposal& out) {
  // The faces of ab, ascending, gathered without allocating (most edges are looked at only to
  // find them Delaunay already).
  out.c = -1;
  out.d = -1;
  FaceId faces[2];
  int count = 0;
  for (Index f : mesh.vertex_faces(VertexId(a))) {
    const Tri& t = mesh.tri(FaceId(f));
    if (t[0] != b && t[1] != b && t[2] != b) continue;
    if (count < 2) faces[count] = FaceId(f);
    ++count;
  }
  if (count != 2) return "not a manifold edge";
  if (faces[1].idx < faces[0].idx) std::swap(faces[0], faces[1]);
  FaceId f1 = faces[0];
  FaceId f2 = faces[1];
  if (edge_orientation(mesh.tri(f1), a, b) < 0) std::swap(f1, f2);
  if (edge_orientation(mesh.tri(f1), a, b) != 1 || edge_orientation(mesh.tri(f2), a, b) != -1) return "faces not consistently oriented";
  if (!(mesh.labels(f1) == mesh.labels(f2))) return "faces separate different regions";
  if (mesh.vertex_faces(VertexId(a)).size() <= 3 || mesh.vertex_faces(VertexId(b)).size() <= 3) return "an endpoint would be left with too few faces";
  const Index c = opposite_vertex(mesh.tri(f1), a, b);
  const Index d = opposite_vertex(mesh.tri(f2), a, b);
  out.c = c;
  out.d = d;
  if (c == d) return "degenerate pair";
  const Vec3& pa = mesh.position(VertexId(a));
  const Vec3& pb = mesh.position(VertexId(b));
  const Vec3& pc = mesh.position(VertexId(c));
  const Vec3& pd = mesh.position(VertexId(d));
  // Flip only nearly planar pairs that violate the Delaunay condition (asked first: it turns down
  // most edges).
  if (certainly_delaunay(pa, pb, pc, pd) || angle_at(pc, pa, pb) + angle_at(pd, pa, pb) <= std::numbers::pi + 1e-9) {
    return "already Delaunay";
  }
  const Vec3 n1 = triangle_area_normal(pa, pb, pc).normalized();
  const Vec3 n2 = triangle_area_normal(pb, pa, pd).normalized();
  static const double flat_enough = std::cos(20 * kDeg);
  if (n1.dot(n2) < flat_enough) return "too curved to flip";
  if (has_edge(mesh, c, d)) return "the flipped edge exists already";
  out.f1 = f1;
  out.f2 = f2;
  return nullptr;
}

std::string flip_proposal(const FoamMesh& mesh, Index a, Index b, FlipProposal& out) {
  const char* why = flip_refusal(mesh, a, b, out);
  return why != nullptr ? why : "";
}

std::string flip_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid,
                      FlipProposal* flipped) {
  FlipProposal p;
  if (const char* why = flip_refusal(mesh, a, b, p)) return why;
  Rewrite r;
  r.remove_faces = {p.f1.idx, p.f2.idx};
  r.add_faces.push_back({{a, p.d, p.c}, mesh.labels(p.f1), p.f1.idx});
  r.add_faces.push_back({{p.d, b, p.c}, mesh.labels(p.f1), p.f1.idx});
  std::string why = apply_rewrite(mesh, r, rules, grid);
  if (why.empty() && flipped) *flipped = p;
  return why;
}

std::string smooth_vertex(FoamMesh& mesh, Index v, double weight, const RewriteRules& rules, FaceGrid* grid,
                          double min_move) {
  Rewrite r;
  const std::string why = smoothing_move(mesh, v, weight, r, min_move);
  if (!why.empty()) return why;
  return apply_rewrite(mesh, r, rules, grid);
}

std::string smoothing_move(const FoamMesh& mesh, Index v, double weight, Rewrite& out, double min_move) {
  // Most vertices asked lie inside one film: that one look gives their rank and their film.
  Label lo = 0;
  Label hi = 0;
  const bool one_film = !mesh.constrained(VertexId(v)) && single_film_at(mesh, VertexId(v), lo, hi);
  const VertexRank rank = one_film ? VertexRank::Manifold : vertex_rank(mesh, v);
  const Vec3& x = mesh.position(VertexId(v));
  Vec3 d = Vec3::Zero();
  if (rank == VertexRank::Manifold) {
    const auto nbrs = mesh.vertex_neighbors(VertexId(v));
    if (nbrs.empty()) return "isolated";
    Vec3 c = Vec3::Zero();
    for (VertexId w : nbrs) c += mesh.position(w);
    c /= static_cast<double>(nbrs.size());
    if (!one_film) {
      const auto regs = vertex_regions(mesh, VertexId(v));
      if (regs.size() != 2) return "not a single film";
      lo = regs[0];
      hi = regs[1];
    }
    Vec3 n = sheet_normal(mesh, VertexId(v), lo, hi);
    if (!(n.norm() > 0)) return "no normal";
    n.normalize();
    d = weight * (c - x);
    d -= d.dot(n) * n;
  } else if (rank == VertexRank::Triple) {
    const auto bn = border_neighbors(mesh, v);
    if (bn.size() != 2) return "not inside a single border curve";
    const Vec3 p = mesh.position(VertexId(bn[0]));
    const Vec3 q = mesh.position(VertexId(bn[1]));
    const Vec3 t = (q - p).normalized();
    d = weight * ((0.5 * (p + q) - x).dot(t)) * t;
  } else {
    return "held in place";
  }
  if (!(d.squaredNorm() > 0)) return "already in place";
  if (min_move > 0) {
    // The shortest edge at v, from its faces' corners (no neighbour list to build).
    double shortest2 = std::numeric_limits<double>::infinity();
    for (const Index f : mesh.vertex_faces(VertexId(v))) {
      for (const Index w : mesh.tri(FaceId(f))) {
        if (w != v) shortest2 = std::min(shortest2, (mesh.position(VertexId(w)) - x).squaredNorm());
      }
    }
    if (d.squaredNorm() < min_move * min_move * shortest2) return "move too small";
  }
  out = Rewrite{};
  out.moves.push_back({v, x + d});
  return {};
}

std::string relocate_vertex(FoamMesh& mesh, Index v, const RewriteRules& rules, FaceGrid* grid) {
  const VertexRank rank = vertex_rank(mesh, v);
  if (rank != VertexRank::Manifold && rank != VertexRank::Triple) return "held in place";
  // The faces around v are already below the thresholds (that is why it is moved): the moved
  // faces need only be no worse than the worst of them now.
  RewriteRules r = no_worse_than_faces_at(mesh, v, rules);
  // Normals of the near-degenerate faces say nothing: the fold test is made on the result instead,
  // each face against the normal at v of the film it belongs to.
  r.max_normal_turn_rad = std::numbers::pi;
  std::vector<std::pair<Index, Vec3>> film_normal;
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const FaceLabels l = mesh.labels(FaceId(f));
    const Vec3 n = sheet_normal(mesh, VertexId(v), l.back, l.front);
    if (!(n.norm() > 0)) return "no normal";
    film_normal.emplace_back(f, n);
  }
  const Vec3 x0 = mesh.position(VertexId(v));
  std::string why = smooth_vertex(mesh, v, 1.0, r, grid);
  if (!why.empty()) return why;
  for (const auto& [f, n] : film_normal) {
    const Tri& t = mesh.tri(FaceId(f));
    const Vec3 fn = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                         mesh.position(VertexId(t[2])));
    if (!(fn.dot(n) > 0)) {
      Rewrite back;
      back.moves.push_back({v, x0});
      commit_rewrite(mesh, back, grid);
      return "would fold a face of the film";
    }
  }
  return {};
}

std::string remove_film_vertex(FoamMesh& mesh, Index v, const RewriteRules& rules, FaceGrid* grid) {
  if (vertex_rank(mesh, v) != VertexRank::Manifold) return "not a film vertex";
  const auto faces = mesh.vertex_faces(VertexId(v));
  if (faces.size() < 3) return "too few faces";
  // Every face in the orientation whose front is the first face's front: the ring of v then runs
  // x -> y for each face (v, x, y).
  const FaceLabels labels = mesh.labels(FaceId(faces[0]));
  std::vector<std::pair<Index, Index>> ring_edges;
  Vec3 normal = Vec3::Zero();
  for (Index f : faces) {
    Tri t = mesh.tri(FaceId(f));
    const FaceLabels l = mesh.labels(FaceId(f));
    if (l == labels.flipped()) {
      std::swap(t[1], t[2]);
    } else if (!(l == labels)) {
      return "not a single film";
    }
    while (t[0] != v) t = {t[1], t[2], t[0]};
    ring_edges.emplace_back(t[1], t[2]);
    normal += triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                   mesh.position(VertexId(t[2])));
  }
  // The ring as one cycle.
  std::vector<Index> ring = {ring_edges[0].first};
  while (ring.size() <= ring_edges.size()) {
    const Index last = ring.back();
    const auto it = std::find_if(ring_edges.begin(), ring_edges.end(), [&](const auto& e) { return e.first == last; });
    if (it == ring_edges.end()) return "the ring of the vertex is not a cycle";
    if (it->second == ring[0]) break;
    ring.push_back(it->second);
  }
  const std::size_t k = ring.size();
  if (k != faces.size()) return "the ring of the vertex is not a cycle";
  // The triangulation of the ring with the largest smallest angle (dynamic programming over
  // polygon chords) among those that fold no triangle against the film and add no edge the mesh
  // already has.
  const auto pos = [&](std::size_t i) -> const Vec3& { return mesh.position(VertexId(ring[i])); };
  const auto quality = [&](std::size_t i, std::size_t m, std::size_t j) {
    const Vec3& a = pos(i);
    const Vec3& b = pos(m);
    const Vec3& c = pos(j);
    if (!(triangle_area_normal(a, b, c).dot(normal) > 0)) return -1.0;
    return std::min({angle_at(a, b, c), angle_at(b, c, a), angle_at(c, a, b)});
  };
  const auto chord_ok = [&](std::size_t i, std::size_t j) {
    return j == i + 1 || (i == 0 && j == k - 1) || !has_edge(mesh, ring[i], ring[j]);
  };
  std::vector<double> best(k * k, -1.0);
  std::vector<std::size_t> split(k * k, 0);
  for (std::size_t i = 0; i + 1 < k; ++i) best[i * k + i + 1] = std::numeric_limits<double>::infinity();
  for (std::size_t len = 2; len < k; ++len) {
    for (std::size_t i = 0; i + len < k; ++i) {
      const std::size_t j = i + len;
      if (!chord_ok(i, j)) continue;
      for (std::size_t m = i + 1; m < j; ++m) {
        const double q = std::min({best[i * k + m], best[m * k + j], quality(i, m, j)});
        if (q > best[i * k + j]) {
          best[i * k + j] = q;
          split[i * k + j] = m;
        }
      }
    }
  }
  if (!(best[k - 1] > 0)) return "no triangulation of its ring keeps the film unfolded";
  Rewrite r;
  for (Index f : faces) r.remove_faces.push_back(f);
  std::vector<std::pair<std::size_t, std::size_t>> todo = {{0, k - 1}};
  while (!todo.empty()) {
    const auto [i, j] = todo.back();
    todo.pop_back();
    if (j < i + 2) continue;
    const std::size_t m = split[i * k + j];
    r.add_faces.push_back({{ring[i], ring[m], ring[j]}, labels, -1});
    todo.emplace_back(i, m);
    todo.emplace_back(m, j);
  }
  r.remove_vertices = {v};
  // As for relocation: the faces there are already bad, the new ones need only be no worse.
  return apply_rewrite(mesh, r, no_worse_than_faces_at(mesh, v, rules), grid);
}

}  // namespace plateau
