// Pinch-off of a thinning neck: when a tube of film has thinned to a waist of three edges (a
// cycle a-b-c that is not a triangle of the mesh, around which collapses are refused by the link
// condition), the film is cut there: each side of the waist closes in a tip vertex of its own, and
// the two tips move apart. The regions inside and outside the tube become connected through the
// gap.
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <functional>
#include <map>
#include <numbers>
#include <numeric>
#include <set>
#include <span>
#include <sstream>

#include "mesh/thread_stamps.hpp"
#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/contact_ops.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"

namespace plateau {

namespace {

/// The reason given for 3-cycles that are not necks (not worth a log line).
constexpr const char* kNotANeck = "not a neck";

using Loop = std::vector<Index>;

/// True if a-b is an edge of the loop (consecutive loop vertices).
bool is_loop_edge(const Loop& loop, Index a, Index b) {
  const std::size_t n = loop.size();
  for (std::size_t k = 0; k < n; ++k) {
    const Index p = loop[k];
    const Index q = loop[(k + 1) % n];
    if ((p == a && q == b) || (p == b && q == a)) return true;
  }
  return false;
}

/// Calls `visit(g)` for every face g sharing an edge with face f, except across the loop's edges.
template <class Visit>
void for_each_across(const FoamMesh& mesh, const Loop& loop, Index f, Visit&& visit) {
  const Tri& t = mesh.tri(FaceId(f));
  for (int k = 0; k < 3; ++k) {
    const Index a = t[k];
    const Index b = t[(k + 1) % 3];
    if (is_loop_edge(loop, a, b)) continue;
    for (FaceId g : mesh.edge_faces(VertexId(a), VertexId(b))) visit(g.idx);
  }
}

struct Sides {
  std::vector<Index> up, down;  ///< faces incident to the loop on each side
};

/// Splits the faces touching the loop into the two sides the loop separates (connected across
/// every edge except the loop's own); false unless there are exactly two sides.
bool loop_sides(const FoamMesh& mesh, const Loop& loop, Sides& out) {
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
    for_each_across(mesh, loop, f, [&](Index g) {
      if (parent.count(g)) parent[root(g)] = root(f);
    });
  }
  std::map<Index, std::vector<Index>> classes;
  for (Index f : faces) classes[root(f)].push_back(f);
  if (classes.size() != 2) return false;
  out.up = classes.begin()->second;
  out.down = std::next(classes.begin())->second;
  return true;
}

/// Number of faces reachable from `start` without crossing the loop, stopping at `cap`.
std::size_t side_size(const FoamMesh& mesh, const Loop& loop, const std::vector<Index>& start,
                      std::size_t cap) {
  std::set<Index> seen(start.begin(), start.end());
  std::vector<Index> stack(start.begin(), start.end());
  while (!stack.empty() && seen.size() < cap) {
    const Index f = stack.back();
    stack.pop_back();
    for_each_across(mesh, loop, f, [&](Index g) {
      if (seen.insert(g).second) stack.push_back(g);
    });
  }
  return seen.size();
}

std::string cut_loop(FoamMesh& mesh, const Loop& loop, const PinchSettings& s,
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
  const auto is_loop = [&](Index v) { return std::find(loop.begin(), loop.end(), v) != loop.end(); };
  Vec3 centre = Vec3::Zero();
  for (Index v : loop) centre += mesh.position(VertexId(v));
  centre /= static_cast<double>(loop.size());
  for (int side = 0; side < 2; ++side) {
    const std::vector<Index>& faces = side == 0 ? sides.up : sides.down;
    // The tip starts at the centre of the side's ring of neighbours of the waist, with their mean
    // velocity: the end of the tube closes flat instead of as a needle (whose tiny mass would
    // make the flow's step bound collapse).
    std::vector<Index> ring;
    for (Index f : faces) {
      for (Index v : mesh.tri(FaceId(f))) {
        if (!is_loop(v)) ring.push_back(v);
      }
    }
    std::sort(ring.begin(), ring.end());
    ring.erase(std::unique(ring.begin(), ring.end()), ring.end());
    Rewrite::NewVertex tip;
    for (Index v : ring) tip.weights.emplace_back(v, 1.0 / static_cast<double>(ring.size()));
    Vec3 centroid = Vec3::Zero();
    for (Index v : ring) centroid += mesh.position(VertexId(v));
    centroid /= static_cast<double>(ring.size());
    tip.position = centre + s.separation * (centroid - centre);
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
  // The tip fans replace a thread's slivers, whose normals say nothing about the closed ends: a
  // turned normal is expected here. Crossing other films is still refused (exact check).
  relaxed.max_normal_turn_rad = std::numbers::pi;
  return apply_rewrite(mesh, r, relaxed, grid);
}

/// Every vertex's neighbours (ascending, as FoamMesh::vertex_neighbors gives them), in one table:
/// from the edge list of the current mesh when there is one, else built in parallel the way
/// build_edges() is (counted, distinct neighbours by stamps, then written where the counts put
/// them and sorted in place).
struct NeighborTable {
  std::vector<std::size_t> start;
  std::vector<Index> list;
  NeighborTable(const FoamMesh& mesh, const EdgeList* edges) {
    if (edges != nullptr) {
      from_edges(mesh, *edges);
    } else {
      rebuild(mesh);
    }
  }
  /// From the sorted edge list: each edge (v0, v1) is written to both ends, in list order, which
  /// puts every run in ascending order (a vertex's lower neighbours come from edges before its
  /// own, in order of their first end; its higher ones from its own edges, in order).
  void from_edges(const FoamMesh& mesh, const EdgeList& edges) {
    start.assign(static_cast<std::size_t>(mesh.vertex_slots()) + 1, 0);
    for (const auto& [a, b] : edges.ends) {
      ++start[static_cast<std::size_t>(a) + 1];
      ++start[static_cast<std::size_t>(b) + 1];
    }
    for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
    list.resize(start.back());
    std::vector<std::size_t> next(start.begin(), start.end() - 1);
    for (const auto& [a, b] : edges.ends) {
      list[next[static_cast<std::size_t>(a)]++] = b;
      list[next[static_cast<std::size_t>(b)]++] = a;
    }
  }
  void rebuild(const FoamMesh& mesh) {
    const Index nv = mesh.vertex_slots();
    using Range = tbb::blocked_range<Index>;
    ThreadStamps stamps(nv);
    // Calls fn(w) for each distinct neighbour w of v, marking it with `mark` (which no slot holds
    // before the pass: v in the counting pass, -2 - v in the writing pass).
    const auto each_neighbour = [&](std::vector<Index>& seen, Index v, Index mark, auto&& fn) {
      for (Index f : mesh.vertex_faces(VertexId(v))) {
        for (Index w : mesh.tri(FaceId(f))) {
          if (w == v || seen[static_cast<std::size_t>(w)] == mark) continue;
          seen[static_cast<std::size_t>(w)] = mark;
          fn(w);
        }
      }
    };
    start.assign(static_cast<std::size_t>(nv) + 1, 0);
    tbb::parallel_for(Range(0, nv, kParallelGrain), [&](const Range& r) {
      std::vector<Index>& seen = stamps.local();
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!mesh.alive(VertexId(v))) continue;
        std::size_t count = 0;
        each_neighbour(seen, v, v, [&](Index) { ++count; });
        start[static_cast<std::size_t>(v) + 1] = count;
      }
    });
    for (std::size_t k = 1; k < start.size(); ++k) start[k] += start[k - 1];
    list.resize(start.back());
    tbb::parallel_for(Range(0, nv, kParallelGrain), [&](const Range& r) {
      std::vector<Index>& seen = stamps.local();
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!mesh.alive(VertexId(v))) continue;
        const auto first = list.begin() + static_cast<std::ptrdiff_t>(start[static_cast<std::size_t>(v)]);
        auto out = first;
        each_neighbour(seen, v, -2 - v, [&](Index w) { *out++ = w; });
        std::sort(first, out);
      }
    });
  }
  [[nodiscard]] std::span<const Index> of(Index v) const {
    const auto k = static_cast<std::size_t>(v);
    return {list.data() + start[k], start[k + 1] - start[k]};
  }
};

/// Vertices per block of the parallel waist search (found waists are gathered block by block).
constexpr Index kWaistBlock = 128;

/// The film pair of each free single-film vertex, else {-1, -1}.
std::vector<FaceLabels> film_pairs(const FoamMesh& mesh) {
  const Index nv = mesh.vertex_slots();
  std::vector<FaceLabels> sheet(static_cast<std::size_t>(nv), FaceLabels{-1, -1});
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      FaceLabels pair;
      if (mesh.alive(VertexId(v)) && !mesh.constrained(VertexId(v)) &&
          single_film_at(mesh, VertexId(v), pair.front, pair.back)) {
        sheet[static_cast<std::size_t>(v)] = pair;
      }
    }
  });
  return sheet;
}

/// The candidate waists through a: chordless cycles a-b-c (not a triangle) and a-b-c-d of free
/// vertices of a's film whose other vertices all have higher indices, shorter than `cut_length`.
/// near_a and near_b are stamps (one slot per vertex, never holding a before the call).
void waists_through(const FoamMesh& mesh, const NeighborTable& neighbors, const std::vector<FaceLabels>& sheet,
                    Index a, double cut_length, std::vector<Index>& near_a, std::vector<Index>& near_b,
                    std::vector<Loop>& loops) {
  loops.clear();
  if (a >= static_cast<Index>(sheet.size()) || sheet[a].front < 0) return;
  const FaceLabels pair = sheet[a];
  const auto usable = [&](Index v) { return sheet[v] == pair; };
  const auto len = [&](Index u, Index v) { return (mesh.position(VertexId(u)) - mesh.position(VertexId(v))).norm(); };
  for (const Index w : neighbors.of(a)) near_a[w] = a;
  for (const Index b : neighbors.of(a)) {
    if (b <= a || !usable(b)) continue;
    const double ab = len(a, b);
    if (ab >= cut_length) continue;
    bool b_marked = false;
    for (const Index c : neighbors.of(b)) {
      if (c <= a || c == b || !usable(c)) continue;
      const double bc = len(b, c);
      if (bc + ab >= cut_length) continue;
      // However the loop closes, the way back from c to a is at least as long as the segment
      // (the margin covers rounding): past the cut length here, no waist through a-b-c exists.
      const double ca = len(c, a);
      if (ab + bc + (1.0 - 1e-12) * ca >= cut_length) continue;
      if (near_a[c] == a) {
        // Whether a-b-c is a face: one of a's faces has b and c as well.
        const auto faces_a = mesh.vertex_faces(VertexId(a));
        const bool is_face = std::any_of(faces_a.begin(), faces_a.end(), [&](Index f) {
          const Tri& t = mesh.tri(FaceId(f));
          return (t[0] == b || t[1] == b || t[2] == b) && (t[0] == c || t[1] == c || t[2] == c);
        });
        if (!is_face && b < c && ab + bc + ca < cut_length) loops.push_back({a, b, c});
        continue;
      }
      for (const Index d : neighbors.of(c)) {
        if (d <= a || d == b || b > d || near_a[d] != a) continue;
        // The perimeter's partial sums only grow (rounding is monotone): past the cut length
        // after three edges, the fourth cannot bring it back.
        const double cd = len(c, d);
        if (ab + bc + cd >= cut_length) continue;
        if (!b_marked) {
          for (const Index w : neighbors.of(b)) near_b[w] = b;
          b_marked = true;
        }
        if (near_b[d] == b || !usable(d)) continue;
        if (ab + bc + cd + len(d, a) < cut_length) loops.push_back({a, b, c, d});
      }
    }
  }
}

/// Vertices with candidate waists, ascending, each with its waists.
using Waists = std::vector<std::pair<Index, std::vector<Loop>>>;

/// waists_through() for every vertex, in parallel (fixed blocks, gathered in order).
Waists all_waists(const FoamMesh& mesh, const NeighborTable& neighbors, const std::vector<FaceLabels>& sheet,
                  double cut_length) {
  const Index nv = static_cast<Index>(sheet.size());
  const Index blocks = (nv + kWaistBlock - 1) / kWaistBlock;
  std::vector<Waists> found(static_cast<std::size_t>(blocks));
  struct Scratch {
    std::vector<Index> near_a, near_b;
    std::vector<Loop> loops;
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  tbb::parallel_for(Index(0), blocks, [&](Index blk) {
    Scratch& sc = scratch.local();
    if (sc.near_a.size() != static_cast<std::size_t>(nv)) {
      sc.near_a.assign(static_cast<std::size_t>(nv), -1);
      sc.near_b.assign(static_cast<std::size_t>(nv), -1);
    }
    const Index end = std::min(nv, (blk + 1) * kWaistBlock);
    for (Index a = blk * kWaistBlock; a < end; ++a) {
      waists_through(mesh, neighbors, sheet, a, cut_length, sc.near_a, sc.near_b, sc.loops);
      if (!sc.loops.empty()) found[static_cast<std::size_t>(blk)].emplace_back(a, sc.loops);
    }
  });
  Waists out;
  for (Waists& w : found) {
    for (auto& entry : w) out.push_back(std::move(entry));
  }
  return out;
}

}  // namespace

PinchReport pinch_necks(FoamMesh& mesh, const PinchSettings& s, const RewriteRules& rules, FaceGrid* grid,
                        std::vector<std::string>* log, const EdgeList* edges) {
  PinchReport rep;
  // The neighbour lists and film pairs of the current mesh: built once (from its edge list if
  // given), and again after each cut.
  NeighborTable neighbors(mesh, edges);
  std::vector<FaceLabels> sheet = film_pairs(mesh);
  // Until the first cut, every vertex's waists are those the parallel search found on the
  // unchanged mesh; after it, they are searched vertex by vertex on the mesh as it then is.
  const Waists found = all_waists(mesh, neighbors, sheet, s.cut_length);
  std::size_t next_found = 0;
  bool cut_any = false;
  std::vector<Index> near_a, near_b;
  std::vector<Loop> loops;
  for (Index a = 0; a < mesh.vertex_slots(); ++a) {
    if (!cut_any) {
      if (next_found == found.size()) break;
      if (found[next_found].first != a) continue;
      loops = found[next_found++].second;
    } else {
      waists_through(mesh, neighbors, sheet, a, s.cut_length, near_a, near_b, loops);
    }
    if (loops.empty()) continue;
    const FaceLabels pair = sheet[a];
    const auto len = [&](Index u, Index v) { return (mesh.position(VertexId(u)) - mesh.position(VertexId(v))).norm(); };
    for (const Loop& loop : loops) {
      double perimeter = 0;
      for (std::size_t k = 0; k < loop.size(); ++k) perimeter += len(loop[k], loop[(k + 1) % loop.size()]);
      const std::string why = cut_loop(mesh, loop, s, rules, grid);
      if (why.empty()) {
        ++rep.pinches;
        if (log) {
          std::ostringstream os;
          os << "pinch: the film " << pair.front << "|" << pair.back << " cut at a neck of " << loop.size()
             << " edges and perimeter " << perimeter;
          log->push_back(os.str());
        }
        neighbors.rebuild(mesh);
        sheet = film_pairs(mesh);
        near_a.assign(mesh.vertex_slots(), -1);
        near_b.assign(mesh.vertex_slots(), -1);
        cut_any = true;
        break;  // the waist's vertices are gone
      }
      if (why != kNotANeck) {
        // A waist that cannot be cut yet is retried every step: counted by reason, and the run
        // driver logs the counts once per frame.
        ++rep.refused;
        ++rep.reasons[why];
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
