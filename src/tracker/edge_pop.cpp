// Edge T1: an edge carrying four or more films, where the vertex pops at its ends do not help
// (typically a short edge between two vertices where five cells meet, whose pops would each add a
// new junction and raise the area).
//
// Plateau's laws allow no edge of four films, and such an edge is unstable in a real foam: in any
// cross-section, opening the fourfold point into two threefold ones joined by a short film lowers
// the length. On a mesh the faces beside the edge are often long and thin across it (the edge is
// short, its neighbours are not), so moving only the midpoint captures little of that drop, and the
// opened mesh can even have slightly more area than before. The flow cannot remove the edge by
// itself either, so the cut with the largest drop is taken whatever its sign; the new film is
// longer than the T1 collapse length, and the flow then widens it.
//
// Construction: the faces around edge (a, b), in angular order, are cut into two arcs of at least
// two faces each at two wedges W_i and W_j. The edge's midpoint m becomes two vertices m ± (p/2)·d,
// d perpendicular to the edge and pointing to the first arc; every face (a, b, x) is split into
// (a, c, x) and (c, b, x) with c its arc's copy, and the rhombus a, c0, b, c1 (two triangles)
// becomes a new film between W_i and W_j. Its edges (a, c0), (a, c1), (c0, b), (c1, b) each carry
// one arc plus the new film, so a four-film edge becomes two Plateau borders joined by a film, as
// in the two-dimensional T1 of a fourfold vertex. The labels of the new triangles follow from
// closedness (the arc-0 faces leave one region unbalanced along a → c0), as in the vertex pop.
// Both copies lie p/2 from m and the new triangles contain m, so each region's volume changes only
// by the tetrahedra its split faces sweep: at most (p/6) × the area of its faces at the edge.
#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <sstream>

#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/topology_ops.hpp"

namespace plateau {

namespace {

struct EdgePlan {
  Rewrite rewrite;
  Label w_i = -1;
  Label w_j = -1;
  double area_drop = 0;  ///< may be negative: see pop_edge()
  double pull = 0;       ///< distance between the two copies
};

/// Rotates unit vector d (perpendicular to unit axis e) by angle t about e.
Vec3 rotate_about(const Vec3& d, const Vec3& e, double t) {
  return std::cos(t) * d + std::sin(t) * e.cross(d);
}

/// The edge pop of (a, b) whose arc 0 is `arc0` (the faces in positions i+1 .. j of `around`),
/// along direction d; "" and `plan` filled, or why it cannot be built.
std::string plan_edge_pop(const FoamMesh& mesh, Index a, Index b, const std::vector<FaceAroundEdge>& around,
                          const std::vector<int>& side, const Vec3& d, double pull_apart, EdgePlan& plan) {
  const Vec3 m = 0.5 * (mesh.position(VertexId(a)) + mesh.position(VertexId(b)));
  const std::array<Vec3, 2> copy{m + 0.5 * pull_apart * d, m - 0.5 * pull_apart * d};
  Rewrite& r = plan.rewrite;
  r = Rewrite{};
  for (const Vec3& p : copy) {
    Rewrite::NewVertex nv;
    nv.weights = {{a, 0.5}, {b, 0.5}};
    nv.position = p;
    r.new_vertices.push_back(nv);
  }
  double before = 0, after = 0;
  WedgeBalance balance;  // arc-0 faces along a → c0
  for (std::size_t k = 0; k < around.size(); ++k) {
    const Index f = around[k].face;
    const Tri& tri = mesh.tri(FaceId(f));
    const FaceLabels l = mesh.labels(FaceId(f));
    const Index c = -1 - side[k];
    Tri left = tri, right = tri;  // (a, c, x) and (c, b, x), orientation kept
    std::array<Vec3, 3> pl, pr;
    for (int q = 0; q < 3; ++q) {
      pl[q] = pr[q] = mesh.position(VertexId(tri[q]));
      if (tri[q] == b) {
        left[q] = c;
        pl[q] = copy[side[k]];
      }
      if (tri[q] == a) {
        right[q] = c;
        pr[q] = copy[side[k]];
      }
    }
    before += face_area(mesh, FaceId(f));
    after += triangle_area(pl[0], pl[1], pl[2]) + triangle_area(pr[0], pr[1], pr[2]);
    r.remove_faces.push_back(f);
    r.add_faces.push_back({left, l, f});
    r.add_faces.push_back({right, l, f});
    if (side[k] == 0) balance.add_face(l, edge_orientation(tri, a, b));
  }
  FaceLabels closing;
  if (!balance.closing_labels(closing)) return "the arcs of the edge do not leave one wedge open";
  // (a, c0, c1) uses a → c0 forwards, so its back is the `minus` wedge; (b, c1, c0) continues the same film
  // across (c0, c1) with the same orientation.
  r.add_faces.push_back({{a, -1, -2}, closing, -1});
  r.add_faces.push_back({{b, -2, -1}, closing, -1});
  after += triangle_area(mesh.position(VertexId(a)), copy[0], copy[1]) +
           triangle_area(mesh.position(VertexId(b)), copy[0], copy[1]);
  plan.w_i = closing.front;
  plan.w_j = closing.back;
  plan.area_drop = before - after;
  plan.pull = pull_apart;
  return {};
}

}  // namespace

bool edge_pop_candidate(const FoamMesh& mesh, Index a, Index b, Index faces) {
  if (faces < 4 || !mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) return false;
  // An edge between two constrained vertices may be a piece of wire: it stays.
  return !(mesh.constrained(VertexId(a)) && mesh.constrained(VertexId(b)));
}

std::string pop_edge(FoamMesh& mesh, Index a, Index b, const PopOptions& options, const RewriteRules& rules,
                     FaceGrid* grid, EdgePopInfo* info) {
  if (!mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) return "no such edge";
  if (pop_protected(mesh, a, options) || pop_protected(mesh, b, options)) return "protected";
  if (!(options.pull_apart > 0)) return "no pull-apart distance";
  std::vector<Index> ef;
  for (Index f : mesh.vertex_faces(VertexId(a))) {
    if (edge_orientation(mesh.tri(FaceId(f)), a, b) != 0) ef.push_back(f);
  }
  std::sort(ef.begin(), ef.end());
  const std::size_t k = ef.size();
  if (k < 4) return "fewer than four faces";
  if (mesh.constrained(VertexId(a)) && mesh.constrained(VertexId(b))) return "both ends constrained";
  const std::vector<FaceAroundEdge> around = sort_faces_around_edge(mesh, a, b, ef);
  const Vec3 e = (mesh.position(VertexId(b)) - mesh.position(VertexId(a))).normalized();
  // Conormal of each face at the edge, perpendicular to it.
  std::vector<Vec3> conormal(k);
  for (std::size_t q = 0; q < k; ++q) {
    Vec3 c = edge_conormal(mesh, mesh.tri(FaceId(around[q].face)), a, b);
    c -= c.dot(e) * e;
    conormal[q] = c.norm() > 0 ? Vec3(c.normalized()) : Vec3::Zero();
  }
  // Cut wedges i < j (wedge q lies between faces q and q+1): arc 0 is faces i+1 .. j, arc 1 the
  // rest; each arc needs two faces, or the new film would lie along an old one.
  std::vector<EdgePlan> plans;
  std::string why = "no cut of the edge's faces can be built";
  const double angles[] = {0.0, 0.25, -0.25, 0.5, -0.5};
  // Beside a short edge the faces are often thin across it, and moving the midpoint the full p/2
  // would fold them: shorter pulls are tried too, down to the smallest the options allow.
  const std::vector<double> pulls = pop_pulls(options);
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = i + 2; j < k; ++j) {
      if (j - i > k - 2) continue;
      std::vector<int> side(k, 1);
      Vec3 d = Vec3::Zero();
      for (std::size_t q = 0; q < k; ++q) {
        const bool in0 = q > i && q <= j;
        side[q] = in0 ? 0 : 1;
        d += in0 ? conormal[q] : Vec3(-conormal[q]);
      }
      if (!(d.norm() > 1e-12)) continue;
      d.normalize();
      for (double pull : pulls) {
        for (double t : angles) {
          EdgePlan p;
          const std::string w = plan_edge_pop(mesh, a, b, around, side, rotate_about(d, e, t), pull, p);
          if (w.empty()) {
            plans.push_back(std::move(p));
          } else {
            why = w;
          }
        }
      }
    }
  }
  // Cuts that lower the area first, the longest pull among them (the further the new film is from
  // the collapse length, the less likely the flow folds it back), then the largest drop; if none
  // lowers it, the smallest rise.
  std::stable_sort(plans.begin(), plans.end(), [](const EdgePlan& x, const EdgePlan& y) {
    const bool px = x.area_drop > 0, py = y.area_drop > 0;
    if (px != py) return px;
    if (px && x.pull != y.pull) return x.pull > y.pull;
    return x.area_drop > y.area_drop;
  });
  RewriteRules pop_rules = rules;
  pop_rules.min_area *= options.min_area_factor;
  for (const EdgePlan& p : plans) {
    why = check_rewrite(mesh, p.rewrite, pop_rules, grid);
    if (!why.empty()) continue;
    const RewriteResult res = commit_rewrite(mesh, p.rewrite, grid);
    if (info) *info = EdgePopInfo{p.w_i, p.w_j, res.new_vertices[0], res.new_vertices[1], p.area_drop};
    return {};
  }
  return why;
}

int pop_edges(FoamMesh& mesh, const PopOptions& options, const RewriteRules& rules, FaceGrid* grid,
              std::vector<std::string>* log, std::map<std::string, std::int64_t>* refusals,
              const EdgeList* edges_now) {
  const EdgeList built = edges_now ? EdgeList{} : build_edges(mesh);
  const EdgeList& edges = edges_now ? *edges_now : built;
  int pops = 0;
  for (Index e = 0; e < edges.size(); ++e) {
    const auto [a, b] = edges.ends[e];
    if (!edge_pop_candidate(mesh, a, b, edges.valence(e))) continue;
    // An earlier pop of this pass may have taken the edge already.
    if (!mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) continue;
    EdgePopInfo info;
    const std::string why = pop_edge(mesh, a, b, options, rules, grid, &info);
    if (!why.empty()) {
      if (refusals && why != "fewer than four faces") ++(*refusals)[why];
      continue;
    }
    ++pops;
    if (log) {
      std::ostringstream os;
      os << "T1: edge " << a << "-" << b << " of " << edges.valence(e) << " films opened into a film between regions "
         << info.w_i << " and " << info.w_j << " (vertices " << info.copy0 << ", " << info.copy1 << "; area "
         << (info.area_drop >= 0 ? "-" : "+") << std::abs(info.area_drop) << ")";
      log->push_back(os.str());
    }
  }
  return pops;
}

}  // namespace plateau
