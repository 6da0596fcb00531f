// Pinch-off of a thinning neck: when a tube of film has thinned to a waist of three edges (a
// cycle a-b-c that is not a triangle of the mesh, around which collapses are refused by the link
// condition), the film is cut there: each side of the waist closes in a tip vertex of its own, and
// the two tips move apart. The regions inside and outside the tube become connected through the
// gap.
#include <algorithm>
#include <functional>
#include <map>
#include <numeric>
#include <set>
#include <sstream>

#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/contact_ops.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"

namespace plateau {

namespace {

/// The reason given for 3-cycles that are not necks (not worth a log line).
constexpr const char* kNotANeck = "not a neck";

/// Label pair (lo, hi) of v if all its faces separate the same two regions.
bool same_sheet(const FoamMesh& mesh, Index v, FaceLabels& pair) {
  const auto faces = mesh.vertex_faces(VertexId(v));
  if (faces.empty()) return false;
  const FaceLabels l0 = mesh.labels(FaceId(faces[0]));
  pair = {std::min(l0.front, l0.back), std::max(l0.front, l0.back)};
  for (Index f : faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    if (std::min(l.front, l.back) != pair.front || std::max(l.front, l.back) != pair.back) return false;
  }
  return true;
}

bool is_loop_edge(const std::array<Index, 3>& loop, Index a, Index b) {
  const auto in = [&](Index v) { return v == loop[0] || v == loop[1] || v == loop[2]; };
  return a != b && in(a) && in(b);
}

struct Sides {
  std::vector<Index> up, down;  ///< faces incident to the loop on each side
};

/// Splits the faces touching the loop into the two sides the loop separates (connected across
/// every edge except the loop's own); false unless there are exactly two sides.
bool loop_sides(const FoamMesh& mesh, const std::array<Index, 3>& loop, Sides& out) {
  std::vector<Index> faces;
  for (Index v : loop) {
    for (Index f : mesh.vertex_faces(VertexId(v))) faces.push_back(f);
  }
  std::sort(faces.begin(), faces.end());
  faces.erase(std::unique(faces.begin(), faces.end()), faces.end());
  std::map<Index, Index> parent;
  for (Index f : faces) parent[f] = f;
  std::function<Index(Index)> root = [&](Index f) { return parent[f] == f ? f : parent[f] = root(parent[f]); };
  for (Index f : faces) {
    const Tri& t = mesh.tri(FaceId(f));
    for (int k = 0; k < 3; ++k) {
      const Index a = t[k];
      const Index b = t[(k + 1) % 3];
      if (is_loop_edge(loop, a, b)) continue;
      for (FaceId g : mesh.edge_faces(VertexId(a), VertexId(b))) {
        if (parent.count(g.idx)) parent[root(g.idx)] = root(f);
      }
    }
  }
  std::map<Index, std::vector<Index>> classes;
  for (Index f : faces) classes[root(f)].push_back(f);
  if (classes.size() != 2) return false;
  out.up = classes.begin()->second;
  out.down = std::next(classes.begin())->second;
  return true;
}

/// Number of faces reachable from `start` without crossing the loop, stopping at `cap`.
std::size_t side_size(const FoamMesh& mesh, const std::array<Index, 3>& loop, const std::vector<Index>& start,
                      std::size_t cap) {
  std::set<Index> seen(start.begin(), start.end());
  std::vector<Index> stack(start.begin(), start.end());
  while (!stack.empty() && seen.size() < cap) {
    const Index f = stack.back();
    stack.pop_back();
    const Tri& t = mesh.tri(FaceId(f));
    for (int k = 0; k < 3; ++k) {
      const Index a = t[k];
      const Index b = t[(k + 1) % 3];
      if (is_loop_edge(loop, a, b)) continue;
      for (FaceId g : mesh.edge_faces(VertexId(a), VertexId(b))) {
        if (seen.insert(g.idx).second) stack.push_back(g.idx);
      }
    }
  }
  return seen.size();
}

Vec3 side_centroid(const FoamMesh& mesh, Index v, const std::vector<Index>& side, const std::array<Index, 3>& loop) {
  Vec3 sum = Vec3::Zero();
  int n = 0;
  for (Index f : side) {
    const Tri& t = mesh.tri(FaceId(f));
    if (t[0] != v && t[1] != v && t[2] != v) continue;
    for (Index u : t) {
      if (u == loop[0] || u == loop[1] || u == loop[2]) continue;
      sum += mesh.position(VertexId(u));
      ++n;
    }
  }
  return n > 0 ? Vec3(sum / n) : mesh.position(VertexId(v));
}

std::string cut_loop(FoamMesh& mesh, const std::array<Index, 3>& loop, const PinchSettings& s,
                     const RewriteRules& rules, FaceGrid* grid) {
  Sides sides;
  if (!loop_sides(mesh, loop, sides)) return kNotANeck;
  if (side_size(mesh, loop, sides.up, s.min_side_faces) < s.min_side_faces ||
      side_size(mesh, loop, sides.down, s.min_side_faces) < s.min_side_faces) {
    return kNotANeck;  // the link of a vertex, or a small patch cut off
  }
  // Each side ends in one new tip vertex replacing the whole waist: its faces with one waist
  // vertex now fan around the tip, its three faces on a waist edge vanish.
  Rewrite r;
  const auto is_loop = [&](Index v) { return v == loop[0] || v == loop[1] || v == loop[2]; };
  const Vec3 centre = (mesh.position(VertexId(loop[0])) + mesh.position(VertexId(loop[1])) +
                       mesh.position(VertexId(loop[2]))) / 3.0;
  for (int side = 0; side < 2; ++side) {
    const std::vector<Index>& faces = side == 0 ? sides.up : sides.down;
    Vec3 toward = Vec3::Zero();
    int n = 0;
    for (Index v : loop) {
      toward += side_centroid(mesh, v, faces, loop);
      ++n;
    }
    toward /= n;
    Rewrite::NewVertex tip;
    tip.weights = {{loop[0], 1.0 / 3}, {loop[1], 1.0 / 3}, {loop[2], 1.0 / 3}};
    tip.position = centre + s.separation * (toward - centre);
    r.new_vertices.push_back(tip);
    const Index id = -1 - side;
    for (Index f : faces) {
      r.remove_faces.push_back(f);
      Tri t = mesh.tri(FaceId(f));
      int on_loop = 0;
      for (Index& v : t) {
        if (is_loop(v)) {
          v = id;
          ++on_loop;
        }
      }
      if (on_loop == 1) r.add_faces.push_back({t, mesh.labels(FaceId(f)), f});
    }
  }
  r.remove_vertices.assign(loop.begin(), loop.end());
  RewriteRules relaxed = rules;
  relaxed.min_angle_rad = 0;
  relaxed.max_angle_rad = 3.14159;
  relaxed.min_area = 0;
  return apply_rewrite(mesh, r, relaxed, grid);
}

}  // namespace

PinchReport pinch_necks(FoamMesh& mesh, const PinchSettings& s, const RewriteRules& rules, FaceGrid* grid,
                        std::vector<std::string>* log) {
  PinchReport rep;
  for (Index a = 0; a < mesh.vertex_slots(); ++a) {
    if (!mesh.alive(VertexId(a)) || mesh.constrained(VertexId(a))) continue;
    FaceLabels pair;
    if (!same_sheet(mesh, a, pair)) continue;
    const std::vector<VertexId> na = mesh.vertex_neighbors(VertexId(a));
    bool cut = false;
    for (std::size_t i = 0; i < na.size() && !cut; ++i) {
      const Index b = na[i].idx;
      if (b <= a) continue;
      const double ab = (mesh.position(VertexId(a)) - mesh.position(VertexId(b))).norm();
      if (ab >= s.cut_length) continue;
      const std::vector<VertexId> nb = mesh.vertex_neighbors(VertexId(b));
      for (std::size_t j = 0; j < na.size() && !cut; ++j) {
        const Index c = na[j].idx;
        if (c <= b || !std::binary_search(nb.begin(), nb.end(), na[j])) continue;
        // A 3-cycle that is not a triangle of the mesh.
        bool is_face = false;
        for (FaceId f : mesh.edge_faces(VertexId(a), VertexId(b))) {
          const Tri& t = mesh.tri(f);
          is_face = is_face || t[0] == c || t[1] == c || t[2] == c;
        }
        if (is_face) continue;
        const double perimeter = ab + (mesh.position(VertexId(b)) - mesh.position(VertexId(c))).norm() +
                                 (mesh.position(VertexId(c)) - mesh.position(VertexId(a))).norm();
        if (perimeter >= s.cut_length) continue;
        FaceLabels pb, pc;
        if (mesh.constrained(VertexId(b)) || mesh.constrained(VertexId(c)) || !same_sheet(mesh, b, pb) ||
            !same_sheet(mesh, c, pc) || !(pb == pair) || !(pc == pair)) {
          continue;
        }
        const std::array<Index, 3> loop = {a, b, c};
        const std::string why = cut_loop(mesh, loop, s, rules, grid);
        if (why.empty()) {
          ++rep.pinches;
          cut = true;
          if (log) {
            std::ostringstream os;
            os << "pinch: the film " << pair.front << "|" << pair.back << " cut at a neck of perimeter " << perimeter;
            log->push_back(os.str());
          }
        } else if (why != kNotANeck) {
          ++rep.refused;  // (not logged: a waist that cannot be cut yet is retried every step)
        }
      }
    }
  }
  return rep;
}

int remove_loose_pieces(FoamMesh& mesh, double max_area, std::vector<std::string>* log) {
  // Connected pieces of film (faces joined through shared edges).
  std::vector<Index> piece(mesh.face_slots(), -1);
  std::vector<std::vector<Index>> pieces;
  for (FaceId f0 : mesh.faces()) {
    if (piece[f0.idx] >= 0) continue;
    const Index id = static_cast<Index>(pieces.size());
    pieces.emplace_back();
    std::vector<Index> stack = {f0.idx};
    piece[f0.idx] = id;
    while (!stack.empty()) {
      const Index f = stack.back();
      stack.pop_back();
      pieces[id].push_back(f);
      const Tri& t = mesh.tri(FaceId(f));
      for (int k = 0; k < 3; ++k) {
        for (FaceId g : mesh.edge_faces(VertexId(t[k]), VertexId(t[(k + 1) % 3]))) {
          if (piece[g.idx] < 0) {
            piece[g.idx] = id;
            stack.push_back(g.idx);
          }
        }
      }
    }
  }
  if (pieces.size() < 2) return 0;
  int removed = 0;
  const RegionTable& regions = mesh.regions();
  for (const std::vector<Index>& faces : pieces) {
    // Only a small, free piece of film between open regions: nothing holds it, no volume keeps it
    // up, and surface tension shrinks it to nothing.
    double area = 0;
    bool loose = true;
    for (Index f : faces) {
      const FaceLabels l = mesh.labels(FaceId(f));
      loose = loose && regions.is_open(l.front) && regions.is_open(l.back);
      for (Index v : mesh.tri(FaceId(f))) loose = loose && !mesh.constrained(VertexId(v));
      area += face_area(mesh, FaceId(f));
    }
    if (!loose || area >= max_area) continue;
    std::set<Index> vertices;
    for (Index f : faces) {
      for (Index v : mesh.tri(FaceId(f))) vertices.insert(v);
      mesh.remove_face(FaceId(f));
    }
    for (Index v : vertices) {
      if (mesh.vertex_faces(VertexId(v)).empty()) mesh.remove_vertex(VertexId(v));
    }
    ++removed;
    if (log) {
      std::ostringstream os;
      os << "pinch: a loose piece of film (" << faces.size() << " faces, area " << area << ") vanished";
      log->push_back(os.str());
    }
  }
  return removed;
}

}  // namespace plateau
