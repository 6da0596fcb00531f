// T1 vertex pops. Where regions meet at a vertex without sharing a film there (a point contact:
// four cells around a collapsed border, eight around a lattice corner, two bubbles touching), the
// vertex is split into two copies pulled apart along the line between the two regions, and a
// small new film fills the gap between the regions that come into contact.
//
// Why the construction is valid: each face at v goes to exactly one copy. Around an edge (v, n),
// wherever the angular order passes from a face of one copy to a face of the other (a
// "transition"), the wedge between them is left open on both new edges (n, copy_s) and
// (n, copy_t). With exactly two transitions the faces of each copy form one arc, the two open
// wedges are the two sides of the triangle (n, copy_s, copy_t), and that triangle closes both. Its
// labels follow from closedness alone: the faces going to copy_s leave one region with unbalanced
// orientation along n → copy_s, and the new triangle must cancel it. Because v is the midpoint of
// the copies, every new triangle contains the segment through v, and the volume change of a region
// is exactly the sum of the tetrahedra its moved faces sweep.
//
// Which pop: every pair of regions not adjacent at v, each along the centroid direction and a fixed
// set of sampled directions (the side a free face goes to depends on it), ranked by the exact area
// change; pops whose new edge would carry four or more films rank last.
//
// Film pops (the forward T1 of a three-dimensional foam). When a Plateau border between two quad
// points shrinks away, the five cells around it meet at one vertex: s above, t below, and a ring of
// three (in general m) around, each touching both. Pulling s and t apart only rebuilds the border
// the flow was removing. The forward move opens a small m-sided film between s and t instead: v
// becomes one corner per film of the ring, in the plane through v across the line from t to s, so
// that the film's sides (the length of the pull) join consecutive corners. Each corner keeps its
// ring film's faces and the faces of s and t beside it; wherever the faces of an edge (v, n) go to
// two corners, the triangle (n, corner a, corner b) closes the gap, labelled by closedness as
// above, and each side of the new film becomes a Plateau border of s, t and one ring region. The
// corners are stable quad points. A film pop is tried before the two-copy pops and is taken if it
// lowers the area, or, at a vertex a T1 collapse has just made, if it raises the area by no more
// than the new film's own area (the flow, which shrank the border, votes for it there, and the
// construction moves only v). Forcing it whatever the rise made other sites alternate between
// film and point contact every few steps in the 5 x 5 x 5 lattice.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <cmath>
#include <map>
#include <numbers>
#include <set>
#include <span>
#include <sstream>

#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/topology_ops.hpp"

namespace plateau {

namespace {

using RegionPair = std::pair<Label, Label>;

/// Pops of one vertex handed to the (exact, costlier) rewrite check, best area drop first.
constexpr std::size_t kMaxChecked = 8;

RegionPair ordered(Label a, Label b) {
  return a < b ? RegionPair{a, b} : RegionPair{b, a};
}

/// Pairs of regions separated by a face incident to v.
std::set<RegionPair> adjacent_pairs(const FoamMesh& mesh, Index v) {
  std::set<RegionPair> out;
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const FaceLabels l = mesh.labels(FaceId(f));
    out.insert(ordered(l.front, l.back));
  }
  return out;
}

Vec3 centroid(const FoamMesh& mesh, Index f) {
  const Tri& t = mesh.tri(FaceId(f));
  return (mesh.position(VertexId(t[0])) + mesh.position(VertexId(t[1])) + mesh.position(VertexId(t[2]))) /
         3.0;
}

/// What the pops of v share, whatever the region pair and direction: v's faces (ascending) with
/// their corners, labels and centroids, the sum of their areas, and for each neighbour n (in index
/// order) the faces of edge (v, n), as positions in `faces`, in angular order and in index order,
/// with their orientation along n → v.
struct PopSite {
  struct Edge {
    Index n = -1;
    std::vector<std::size_t> around;
    std::vector<std::size_t> faces;
    std::vector<int> orientation;
  };
  Index v = -1;
  Vec3 x = Vec3::Zero();
  std::vector<Index> faces;
  std::vector<Tri> tris;
  std::vector<FaceLabels> labels;
  std::vector<Vec3> centroids;
  double before = 0;
  std::vector<Edge> edges;
};

PopSite pop_site(const FoamMesh& mesh, Index v, std::span<const Index> faces) {
  PopSite site;
  site.v = v;
  site.x = mesh.position(VertexId(v));
  site.faces.assign(faces.begin(), faces.end());
  for (Index f : faces) {
    site.tris.push_back(mesh.tri(FaceId(f)));
    site.labels.push_back(mesh.labels(FaceId(f)));
    site.centroids.push_back(centroid(mesh, f));
    site.before += face_area(mesh, FaceId(f));
  }
  std::vector<Index> ef;
  for (VertexId n : mesh.vertex_neighbors(VertexId(v))) {
    PopSite::Edge e;
    e.n = n.idx;
    ef.clear();
    for (std::size_t i = 0; i < faces.size(); ++i) {
      const Tri& tri = site.tris[i];
      if (tri[0] == n.idx || tri[1] == n.idx || tri[2] == n.idx) {
        ef.push_back(faces[i]);
        e.faces.push_back(i);
        e.orientation.push_back(edge_orientation(tri, n.idx, v));
      }
    }
    for (const FaceAroundEdge& a : sort_faces_around_edge(mesh, v, n.idx, ef)) {
      e.around.push_back(e.faces[static_cast<std::size_t>(std::find(ef.begin(), ef.end(), a.face) - ef.begin())]);
    }
    site.edges.push_back(std::move(e));
  }
  return site;
}

struct Plan {
  Label s;
  Label t;
  double area_drop;
  std::size_t rung_faces;  ///< faces on the new edge (copy_s, copy_t)
  std::array<Vec3, 2> copy;
  std::vector<std::uint8_t> side;  ///< per face of the site: the copy it goes to
  std::vector<std::pair<Index, FaceLabels>> rungs;  ///< (n, labels) of each triangle (n, copy 0, copy 1)
};

/// The part of a pop's rewrite that every kind shares: v becomes the new vertices at `copies`
/// (taking v's velocity and attributes), and each face of v moves to the copy `side` gives it.
Rewrite split_site(const PopSite& site, std::span<const Vec3> copies, std::span<const std::uint8_t> side) {
  Rewrite r;
  for (const Vec3& p : copies) {
    Rewrite::NewVertex nv;
    nv.weights = {{site.v, 1.0}};
    nv.position = p;
    r.new_vertices.push_back(nv);
  }
  for (std::size_t i = 0; i < site.faces.size(); ++i) {
    Tri tri = site.tris[i];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] == site.v) tri[k] = -1 - side[i];
    }
    r.remove_faces.push_back(site.faces[i]);
    r.add_faces.push_back({tri, site.labels[i], site.faces[i]});
  }
  return r;
}

/// Total area of v's faces once each has moved to the copy `side` gives it.
double moved_area(const FoamMesh& mesh, const PopSite& site, std::span<const Vec3> copies,
                  std::span<const std::uint8_t> side) {
  double area = 0;
  for (std::size_t i = 0; i < site.faces.size(); ++i) {
    const Tri& tri = site.tris[i];
    std::array<Vec3, 3> p;
    for (int k = 0; k < 3; ++k) p[k] = tri[k] == site.v ? copies[side[i]] : mesh.position(VertexId(tri[k]));
    area += triangle_area(p[0], p[1], p[2]);
  }
  return area;
}

/// The rewrite of a plan: each face of v moves to its copy, then the new triangles follow.
Rewrite plan_rewrite(const PopSite& site, const Plan& plan) {
  Rewrite r = split_site(site, plan.copy, plan.side);
  for (const auto& [n, labels] : plan.rungs) r.add_faces.push_back({{n, -1, -2}, labels, -1});
  r.remove_vertices = {site.v};
  return r;
}

/// Unit direction from the area-weighted centroid of the faces at v bounding t to that of the faces
/// bounding s (zero if there is none).
Vec3 centroid_direction(const FoamMesh& mesh, std::span<const Index> faces, Label s, Label t) {
  Vec3 cs = Vec3::Zero(), ct = Vec3::Zero();
  double as = 0, at = 0;
  for (Index f : faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    const double a = face_area(mesh, FaceId(f));
    if (l.touches(s)) {
      cs += a * centroid(mesh, f);
      as += a;
    } else if (l.touches(t)) {
      ct += a * centroid(mesh, f);
      at += a;
    }
  }
  if (!(as > 0) || !(at > 0)) return Vec3::Zero();
  const Vec3 d = cs / as - ct / at;
  return d.norm() > 0 ? Vec3(d.normalized()) : Vec3::Zero();
}

/// `count` directions spread evenly over the unit sphere (a Fibonacci lattice): fixed, so the
/// choice among them is deterministic.
std::vector<Vec3> sphere_directions(int count) {
  std::vector<Vec3> out;
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int k = 0; k < count; ++k) {
    const double z = 1.0 - (2.0 * k + 1.0) / count;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    out.emplace_back(r * std::cos(golden * k), r * std::sin(golden * k), z);
  }
  return out;
}

/// The pop of v separating regions s and t along unit direction d (copy 0, carrying s, moves by
/// +p/2 d), or the reason it cannot be built.
std::string plan_pop(const FoamMesh& mesh, const PopSite& site, Label s, Label t, const Vec3& d,
                     double pull_apart, Plan& plan) {
  const Vec3& x = site.x;
  const std::size_t nf = site.faces.size();
  // Copy 0 carries s, copy 1 carries t; other faces go to the side their centroid lies on.
  plan.side.resize(nf);
  for (std::size_t i = 0; i < nf; ++i) {
    const FaceLabels l = site.labels[i];
    if (l.touches(s)) {
      plan.side[i] = 0;
    } else if (l.touches(t)) {
      plan.side[i] = 1;
    } else {
      plan.side[i] = (site.centroids[i] - x).dot(d) >= 0 ? 0 : 1;
    }
  }
  plan.copy = {x + 0.5 * pull_apart * d, x - 0.5 * pull_apart * d};
  plan.rungs.clear();
  double after = moved_area(mesh, site, plan.copy, plan.side);
  WedgeBalance balance;
  for (const PopSite::Edge& e : site.edges) {
    int transitions = 0;
    for (std::size_t k = 0; k < e.around.size(); ++k) {
      transitions += plan.side[e.around[k]] != plan.side[e.around[(k + 1) % e.around.size()]];
    }
    if (transitions == 0) continue;
    if (transitions > 2) return "the faces of an edge would alternate between the copies";
    // Orientation balance of the copy-0 faces along n → copy 0: the two open wedge regions.
    balance.clear();
    for (std::size_t k = 0; k < e.faces.size(); ++k) {
      const std::size_t i = e.faces[k];
      if (plan.side[i] == 0) balance.add_face(site.labels[i], e.orientation[k]);
    }
    FaceLabels closing;
    if (!balance.closing_labels(closing)) return "the split faces of an edge do not leave one wedge open";
    // Triangle (n, copy 0, copy 1) uses n → copy 0 forwards: its back is the `minus` wedge.
    plan.rungs.emplace_back(e.n, closing);
    after += triangle_area(mesh.position(VertexId(e.n)), plan.copy[0], plan.copy[1]);
  }
  plan.s = s;
  plan.t = t;
  plan.area_drop = site.before - after;
  plan.rung_faces = plan.rungs.size();
  if (!(plan.area_drop > 1e-12 * site.before)) return "would not lower the area";
  return {};
}

/// A film pop of v between regions s and t (see pop_vertex): one corner per film between two ring
/// regions, the faces of v distributed over the corners, one triangle (n, corner a, corner b) per
/// edge (v, n) whose faces end up at two corners, and the new film as a fan over the corners.
struct FilmPlan {
  Label s = -1;
  Label t = -1;
  double area_drop = 0;
  std::vector<Vec3> corner;
  std::vector<std::uint8_t> side;  ///< per face of the site: its corner
  struct Rung {
    Index n;
    int a;
    int b;
    FaceLabels labels;
  };
  std::vector<Rung> rungs;
  FaceLabels film;  ///< labels of the fan triangles (corner 0, k, k + 1)
};

/// The film pop of v between s and t with corners pull_apart apart, or why it cannot be built.
/// It must lower the area, or (allow_rise ≥ 0) raise it by at most allow_rise × the new film's.
/// It exists where every other region at v meets both s and t there and the films between those
/// regions form one ring around v (five cells after a border between two quad points collapsed:
/// s above, t below, three around).
std::string plan_film_pop(const FoamMesh& mesh, const PopSite& site, Label s, Label t, double pull_apart,
                          double allow_rise, int mode, FilmPlan& plan) {
  const std::size_t nf = site.faces.size();
  std::set<Label> with_s, with_t;
  std::set<RegionPair> ring_films;
  for (const FaceLabels& l : site.labels) {
    if (l.touches(s)) {
      with_s.insert(l.other(s));
    } else if (l.touches(t)) {
      with_t.insert(l.other(t));
    } else {
      ring_films.insert(ordered(l.front, l.back));
    }
  }
  if (with_s != with_t || with_s.size() < 3) return "the other regions do not all meet both regions";
  // The ring: every ring region has exactly two ring neighbours, and they close one cycle.
  std::map<Label, std::vector<Label>> next;
  for (const auto& [x, y] : ring_films) {
    if (!with_s.count(x) || !with_s.count(y)) return "the other regions do not all meet both regions";
    next[x].push_back(y);
    next[y].push_back(x);
  }
  const std::size_t m = with_s.size();
  if (ring_films.size() != m || next.size() != m) return "the other regions do not form a ring";
  for (const auto& [x, ys] : next) {
    if (ys.size() != 2) return "the other regions do not form a ring";
  }
  std::vector<Label> ring{*with_s.begin()};
  Label prev = -1;
  while (ring.size() < m) {
    const auto& ys = next[ring.back()];
    const Label nx = prev < 0 ? std::min(ys[0], ys[1]) : (ys[0] == prev ? ys[1] : ys[0]);
    prev = ring.back();
    ring.push_back(nx);
  }
  {
    const auto& ys = next[ring.back()];
    if (ys[0] != ring.front() && ys[1] != ring.front()) return "the other regions do not form a ring";
  }
  std::map<Label, int> pos_in_ring;
  for (std::size_t k = 0; k < m; ++k) pos_in_ring[ring[k]] = static_cast<int>(k);
  // Corner k sits on the film between ring[k] and ring[k + 1], in the plane through v across the
  // line between the two regions.
  const Vec3 axis = centroid_direction(mesh, site.faces, s, t);
  if (!(axis.norm() > 0)) return "no direction between the two regions";
  std::vector<Vec3> u(m, Vec3::Zero());
  auto film_index = [&](const FaceLabels& l) {
    const int i = pos_in_ring.at(l.front), j = pos_in_ring.at(l.back);
    const int mm = static_cast<int>(m);
    return (j == (i + 1) % mm) ? i : j;
  };
  for (std::size_t i = 0; i < nf; ++i) {
    const FaceLabels l = site.labels[i];
    if (l.touches(s) || l.touches(t)) continue;
    const Tri& tri = site.tris[i];
    const double a = triangle_area(mesh.position(VertexId(tri[0])), mesh.position(VertexId(tri[1])),
                                   mesh.position(VertexId(tri[2])));
    u[static_cast<std::size_t>(film_index(l))] += a * (site.centroids[i] - site.x);
  }
  for (Vec3& d : u) {
    d -= d.dot(axis) * axis;
    if (!(d.norm() > 0)) return "a film around the vertex has no direction across the line between the regions";
    d.normalize();
  }
  double turn = 0;
  int sign = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const Vec3& p = u[k];
    const Vec3& q = u[(k + 1) % m];
    const double ang = std::atan2(axis.dot(p.cross(q)), p.dot(q));
    const int sg = ang > 0 ? 1 : -1;
    if (sign != 0 && sg != sign) return "the films around the vertex are not in angular order";
    sign = sg;
    turn += ang;
  }
  if (std::abs(std::abs(turn) - 2.0 * std::numbers::pi) > 1e-6) return "the films around the vertex are not in angular order";
  const double radius = pull_apart / (2.0 * std::sin(std::numbers::pi / static_cast<double>(m)));
  plan.corner.resize(m);
  for (std::size_t k = 0; k < m; ++k) plan.corner[k] = site.x + radius * u[k];
  // Faces of a ring film go to its corner; a face of s or t with ring region e goes to one of the
  // two corners on e's films: the nearer (mode 0), or for every such face the later (mode 1) or
  // the earlier (mode 2) in ring order. Modes 1 and 2 always leave two corners per edge; mode 0
  // may not where a single face spans e's whole wedge at v.
  plan.side.resize(nf);
  for (std::size_t i = 0; i < nf; ++i) {
    const FaceLabels l = site.labels[i];
    if (!l.touches(s) && !l.touches(t)) {
      plan.side[i] = static_cast<std::uint8_t>(film_index(l));
      continue;
    }
    const int j = pos_in_ring.at(l.touches(s) ? l.other(s) : l.other(t));
    const int before = (j + static_cast<int>(m) - 1) % static_cast<int>(m);
    const Vec3 c = site.centroids[i] - site.x;
    const bool earlier = mode == 0 ? c.dot(u[static_cast<std::size_t>(before)]) > c.dot(u[static_cast<std::size_t>(j)]) : mode == 2;
    plan.side[i] = static_cast<std::uint8_t>(earlier ? before : j);
  }
  // One closing triangle per edge whose faces go to two corners.
  plan.rungs.clear();
  std::map<std::pair<int, int>, int> rungs_of;
  WedgeBalance balance;
  for (const PopSite::Edge& e : site.edges) {
    int transitions = 0;
    int a = plan.side[e.around[0]], b = -1;
    for (std::size_t k = 0; k < e.around.size(); ++k) {
      const int x = plan.side[e.around[k]], y = plan.side[e.around[(k + 1) % e.around.size()]];
      if (x != y) {
        ++transitions;
        b = x == a ? y : x;
      }
    }
    if (transitions == 0) continue;
    if (transitions > 2) return "the faces of an edge would go to more than two corners";
    balance.clear();
    for (std::size_t k = 0; k < e.faces.size(); ++k) {
      const std::size_t i = e.faces[k];
      if (plan.side[i] == a) balance.add_face(site.labels[i], e.orientation[k]);
    }
    FaceLabels closing;
    if (!balance.closing_labels(closing)) return "the split faces of an edge do not leave one wedge open";
    plan.rungs.push_back({e.n, a, b, closing});
    ++rungs_of[{std::min(a, b), std::max(a, b)}];
  }
  // Each side of the new film is a Plateau border: two closing triangles (one of s, one of t) and
  // the film.
  for (const auto& [pair, count] : rungs_of) {
    const int mm = static_cast<int>(m);
    if (pair.second - pair.first != 1 && !(pair.first == 0 && pair.second == mm - 1)) {
      return "two corners that are not neighbours would be joined";
    }
    if (count != 2) return "a side of the new film would not be a Plateau border";
  }
  if (rungs_of.size() != m) return "a side of the new film would not be a Plateau border";
  // The film's labels close each of its sides: the side (k, k + 1) is used forwards by its fan
  // triangle.
  for (std::size_t k = 0; k < m; ++k) {
    const int a = static_cast<int>(k), b = static_cast<int>((k + 1) % m);
    balance.clear();
    for (const FilmPlan::Rung& r : plan.rungs) {
      if (!((r.a == a && r.b == b) || (r.a == b && r.b == a))) continue;
      const Tri tri{r.n, -1 - r.a, -1 - r.b};
      balance.add_face(r.labels, edge_orientation(tri, -1 - a, -1 - b));
    }
    FaceLabels closing;
    if (!balance.closing_labels(closing)) return "a side of the new film does not leave one wedge open";
    if (!(closing == FaceLabels{s, t} || closing == FaceLabels{t, s})) return "a side of the new film would not separate the two regions";
    if (k == 0) {
      plan.film = closing;
    } else if (!(closing == plan.film)) {
      return "the sides of the new film disagree on its orientation";
    }
  }
  double after = moved_area(mesh, site, plan.corner, plan.side);
  for (const FilmPlan::Rung& r : plan.rungs) {
    after += triangle_area(mesh.position(VertexId(r.n)), plan.corner[static_cast<std::size_t>(r.a)],
                           plan.corner[static_cast<std::size_t>(r.b)]);
  }
  for (std::size_t k = 1; k + 1 < m; ++k) after += triangle_area(plan.corner[0], plan.corner[k], plan.corner[k + 1]);
  plan.s = s;
  plan.t = t;
  plan.area_drop = site.before - after;
  double film_area = 0;
  for (std::size_t k = 1; k + 1 < m; ++k) film_area += triangle_area(plan.corner[0], plan.corner[k], plan.corner[k + 1]);
  if (!(plan.area_drop > 1e-12 * site.before) && !(allow_rise >= 0 && -plan.area_drop <= allow_rise * film_area)) {
    return "would not lower the area";
  }
  return {};
}

Rewrite film_rewrite(const PopSite& site, const FilmPlan& plan) {
  Rewrite r = split_site(site, plan.corner, plan.side);
  for (const FilmPlan::Rung& g : plan.rungs) r.add_faces.push_back({{g.n, -1 - g.a, -1 - g.b}, g.labels, -1});
  const Index m = static_cast<Index>(plan.corner.size());
  for (Index k = 1; k + 1 < m; ++k) r.add_faces.push_back({{-1, -1 - k, -2 - k}, plan.film, -1});
  r.remove_vertices = {site.v};
  return r;
}

}  // namespace

std::vector<double> pop_pulls(const PopOptions& options) {
  std::vector<double> pulls{options.pull_apart};
  for (double f : {0.8, 0.64}) {
    if (f * options.pull_apart >= options.min_pull_apart) pulls.push_back(f * options.pull_apart);
  }
  return pulls;
}

bool pop_protected(const FoamMesh& mesh, Index v, const PopOptions& options) {
  if (options.protect_attribute.empty()) return false;
  const auto it = mesh.vertex_attributes().find(options.protect_attribute);
  return it != mesh.vertex_attributes().end() && it->second[static_cast<std::size_t>(v)] > 0;
}

bool pop_candidate(const FoamMesh& mesh, Index v) {
  if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v))) return false;
  const std::size_t n = count_vertex_regions(mesh, VertexId(v));
  if (n < 3) return false;
  // The distinct region pairs of v's faces (adjacent_pairs()), counted on the stack while there
  // are few faces.
  constexpr std::size_t kFew = 32;
  const auto faces = mesh.vertex_faces(VertexId(v));
  if (faces.size() > kFew) return adjacent_pairs(mesh, v).size() < n * (n - 1) / 2;
  std::array<RegionPair, kFew> pairs{};
  std::size_t distinct = 0;
  for (const Index f : faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    const RegionPair p = ordered(l.front, l.back);
    const auto end = pairs.begin() + static_cast<std::ptrdiff_t>(distinct);
    if (std::find(pairs.begin(), end, p) == end) pairs[distinct++] = p;
  }
  return distinct < n * (n - 1) / 2;
}

std::string pop_vertex(FoamMesh& mesh, Index v, const PopOptions& options, const RewriteRules& rules,
                       FaceGrid* grid, PopInfo* info) {
  if (!mesh.alive(VertexId(v))) return "no such vertex";
  if (mesh.constrained(VertexId(v))) return "constrained";
  if (pop_protected(mesh, v, options)) return "protected";
  if (!(options.pull_apart > 0)) return "no pull-apart distance";
  const std::vector<Label> regions = vertex_regions(mesh, VertexId(v));
  const std::set<RegionPair> adjacent = adjacent_pairs(mesh, v);
  std::vector<Index> faces(mesh.vertex_faces(VertexId(v)).begin(), mesh.vertex_faces(VertexId(v)).end());
  std::sort(faces.begin(), faces.end());
  const std::vector<Vec3> sampled = sphere_directions(options.direction_samples);
  const PopSite site = pop_site(mesh, v, faces);
  RewriteRules pop_rules = rules;
  pop_rules.min_area *= options.min_area_factor;
  // Film pops first: where they exist, pulling the two regions apart would only rebuild the border
  // whose collapse made the point contact.
  {
    const bool merged = options.merged && std::binary_search(options.merged->begin(), options.merged->end(), v);
    std::vector<FilmPlan> films;
    const std::vector<double> pulls = pop_pulls(options);
    for (std::size_t i = 0; i < regions.size(); ++i) {
      for (std::size_t j = i + 1; j < regions.size(); ++j) {
        if (adjacent.count({regions[i], regions[j]})) continue;
        for (double pull : pulls) {
          for (int mode = 0; mode < 3; ++mode) {
            FilmPlan fp;
            const std::string w =
                plan_film_pop(mesh, site, regions[i], regions[j], pull, merged ? options.max_film_rise : -1.0, mode, fp);
            if (w.empty()) films.push_back(std::move(fp));
          }
        }
      }
    }
    // Longest pull first (the plans of one pair come in decreasing pull), then the largest drop.
    std::stable_sort(films.begin(), films.end(), [](const FilmPlan& a, const FilmPlan& b) {
      const double pa = (a.corner[0] - a.corner[1]).norm(), pb = (b.corner[0] - b.corner[1]).norm();
      if (std::abs(pa - pb) > 1e-12 * (pa + pb)) return pa > pb;
      return a.area_drop > b.area_drop;
    });
    for (const FilmPlan& p : films) {
      const Rewrite rewrite = film_rewrite(site, p);
      if (!check_rewrite(mesh, rewrite, pop_rules, grid).empty()) continue;
      const RewriteResult res = commit_rewrite(mesh, rewrite, grid);
      if (info) {
        *info = PopInfo{p.s, p.t, res.new_vertices[0], res.new_vertices[1], p.area_drop};
        info->corners = static_cast<int>(p.corner.size());
      }
      return {};
    }
  }
  std::vector<Plan> plans;
  std::string why = "every region pair is adjacent at the vertex";
  for (std::size_t i = 0; i < regions.size(); ++i) {
    for (std::size_t j = i + 1; j < regions.size(); ++j) {
      if (adjacent.count({regions[i], regions[j]})) continue;
      // The centroid direction first, then the sampled ones (the first of equal drops wins).
      std::vector<Vec3> dirs{centroid_direction(mesh, faces, regions[i], regions[j])};
      if (!(dirs[0].norm() > 0)) dirs.clear();
      dirs.insert(dirs.end(), sampled.begin(), sampled.end());
      for (const Vec3& d : dirs) {
        Plan p;
        const std::string w = plan_pop(mesh, site, regions[i], regions[j], d, options.pull_apart, p);
        if (w.empty()) {
          plans.push_back(std::move(p));
        } else {
          why = w;
        }
      }
    }
  }
  // Pops whose new edge is a film or a Plateau border (at most three faces) first, since edges of
  // four or more films are what pops are meant to remove; then the largest area drop; the pair and
  // direction order break ties (stable sort). The new triangles are one pull-apart distance wide,
  // so they are held to a smaller minimum area.
  std::stable_sort(plans.begin(), plans.end(), [](const Plan& a, const Plan& b) {
    const bool pa = a.rung_faces <= 3, pb = b.rung_faces <= 3;
    return pa != pb ? pa : a.area_drop > b.area_drop;
  });
  if (plans.size() > kMaxChecked) plans.resize(kMaxChecked);
  for (const Plan& p : plans) {
    const Rewrite rewrite = plan_rewrite(site, p);
    why = check_rewrite(mesh, rewrite, pop_rules, grid);
    if (!why.empty()) continue;
    const RewriteResult res = commit_rewrite(mesh, rewrite, grid);
    if (info) *info = PopInfo{p.s, p.t, res.new_vertices[0], res.new_vertices[1], p.area_drop};
    return {};
  }
  return why;
}

int pop_vertices(FoamMesh& mesh, const PopOptions& options, const RewriteRules& rules, FaceGrid* grid,
                 std::vector<std::string>* log, std::map<std::string, std::int64_t>* refusals) {
  int pops = 0;
  const Index n = mesh.vertex_slots();
  // Which vertices are candidates is found for all of them in parallel as the pass starts. A pop
  // replaces its vertex's faces by faces on copies of it (new vertices, past n) and on its ring,
  // so it changes which regions meet at the vertices of that ring only: those are asked again in
  // turn, the others keep the first answer.
  std::vector<std::uint8_t> candidate(static_cast<std::size_t>(n), 0);
  std::vector<std::uint8_t> ring_changed(static_cast<std::size_t>(n), 0);
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) candidate[static_cast<std::size_t>(v)] = pop_candidate(mesh, v);
  });
  std::vector<Index> ring;
  for (Index v = 0; v < n; ++v) {
    const auto k = static_cast<std::size_t>(v);
    if (!(ring_changed[k] ? pop_candidate(mesh, v) : candidate[k] != 0) || pop_protected(mesh, v, options)) continue;
    ring.clear();
    for (Index f : mesh.vertex_faces(VertexId(v))) {
      for (Index w : mesh.tri(FaceId(f))) ring.push_back(w);
    }
    PopInfo info;
    const std::string why = pop_vertex(mesh, v, options, rules, grid, &info);
    if (!why.empty()) {
      if (refusals) ++(*refusals)[why];
      continue;
    }
    for (const Index w : ring) {
      if (w < n) ring_changed[static_cast<std::size_t>(w)] = 1;
    }
    ++pops;
    if (log) {
      std::ostringstream os;
      if (info.corners > 2) {
        os << "T1: vertex " << v << " opened into a film between regions " << info.s << " and " << info.t << " ("
           << info.corners << " corners from vertex " << info.copy_s << "; area " << (info.area_drop >= 0 ? "-" : "+")
           << std::abs(info.area_drop) << ")";
      } else {
        os << "T1: vertex " << v << " popped apart between regions " << info.s << " and " << info.t
           << " (vertices " << info.copy_s << ", " << info.copy_t << "; area -" << info.area_drop << ")";
      }
      log->push_back(os.str());
    }
  }
  return pops;
}

}  // namespace plateau
