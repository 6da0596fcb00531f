#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <limits>
#include <queue>
#include <cmath>
#include <numbers>
#include <sstream>
#include <string_view>

#include "geometry/spatial_grid.hpp"
#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "tracker/contact_ops.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"
#include "tracker/topology_ops.hpp"

namespace plateau {

TrackerReport& TrackerReport::operator+=(const TrackerReport& o) {
  splits += o.splits;
  collapses += o.collapses;
  flips += o.flips;
  smoothed += o.smoothed;
  refused += o.refused;
  merges += o.merges;
  pinches += o.pinches;
  bursts += o.bursts;
  t1 += o.t1;
  ms += o.ms;
  for (const auto& [why, n] : o.refusals) refusals[why] += n;
  return *this;
}

double mean_edge_length(const FoamMesh& mesh) {
  const EdgeList edges = build_edges(mesh);
  if (edges.size() == 0) return 0;
  double sum = 0;
  for (const auto& e : edges.ends) sum += (mesh.position(VertexId(e[0])) - mesh.position(VertexId(e[1]))).norm();
  return sum / edges.size();
}

TrackerSettings resolve_tracker_settings(const TrackerSettings& s, const FoamMesh& mesh) {
  TrackerSettings r = s;
  if (!(r.edge_length > 0)) r.edge_length = mean_edge_length(mesh);
  if (!(r.merge_distance > 0)) r.merge_distance = 0.1 * r.edge_length;
  if (!(r.patch_distance > 0)) r.patch_distance = 2.5 * r.merge_distance;
  if (!(r.pinch_length > 0)) r.pinch_length = 3.0 * r.edge_length;
  if (!(r.t1_distance > 0)) r.t1_distance = 0.2 * r.edge_length;
  if (!(r.t1_collapse > 0)) r.t1_collapse = 0.1 * r.edge_length;
  return r;
}

namespace {

using Clock = std::chrono::steady_clock;

struct Candidate {
  double key;
  Index a;
  Index b;
  bool operator<(const Candidate& o) const {
    return key < o.key || (key == o.key && (a < o.a || (a == o.a && b < o.b)));
  }
};

/// The candidates `pick(e, out)` appends for the edges [0, ne), sorted. The edges are looked at in
/// parallel (pick only reads the mesh); sorted, the list is the same for any thread count.
template <class Pick>
std::vector<Candidate> sorted_candidates(Index ne, const Pick& pick) {
  tbb::enumerable_thread_specific<std::vector<Candidate>> found;
  tbb::parallel_for(tbb::blocked_range<Index>(0, ne, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    std::vector<Candidate>& out = found.local();
    for (Index e = r.begin(); e < r.end(); ++e) pick(e, out);
  });
  std::vector<Candidate> all;
  for (const auto& part : found) all.insert(all.end(), part.begin(), part.end());
  std::sort(all.begin(), all.end());
  return all;
}

double edge_len(const FoamMesh& mesh, Index a, Index b) {
  return (mesh.position(VertexId(a)) - mesh.position(VertexId(b))).norm();
}

/// True if some face of edge (a, b) has an angle above `limit` (rad, in [0, π]) opposite the
/// edge, as atan2(|u × w|, u · w) > limit says. With r = |u| |w|, q = |u × w| cos(limit) -
/// (u · w) sin(limit) is r sin(θ - limit): where |q| exceeds 1e-9 r the angle is that far from
/// the limit, well beyond the rounding of q or of the arctangent, and the sign of q answers.
/// Closer than that, the arctangent does.
bool opposite_angle_above(const FoamMesh& mesh, Index a, Index b, std::span<const Index> faces, double limit,
                          double cos_limit, double sin_limit) {
  for (Index f : faces) {
    const Index c = opposite_vertex(mesh.tri(FaceId(f)), a, b);
    const Vec3 u = mesh.position(VertexId(a)) - mesh.position(VertexId(c));
    const Vec3 w = mesh.position(VertexId(b)) - mesh.position(VertexId(c));
    const double sine = u.cross(w).norm();
    const double cosine = u.dot(w);
    const double q = sine * cos_limit - cosine * sin_limit;
    const double margin = 1e-9 * (sine + std::abs(cosine));  // at least 1e-9 r
    if (q > margin) return true;
    if (q < -margin) continue;
    if (std::atan2(sine, cosine) > limit) return true;
  }
  return false;
}

/// tan(limit) for has_angle_below(), 0 unless the limit is acute.
double tan_if_acute(double limit) {
  return limit > 0 && limit < 0.5 * std::numbers::pi ? std::tan(limit) : 0.0;
}

/// True if the smallest angle of triangle f is below `limit` (rad); t = tan_if_acute(limit). The
/// arctangent of a corner is evaluated only where comparing its tangent with tan(limit) is too
/// close to call.
bool face_has_angle_below(const FoamMesh& mesh, Index f, double limit, double t) {
  const bool acute = limit > 0 && limit < 0.5 * std::numbers::pi;
  const Tri& tri = mesh.tri(FaceId(f));
  for (int k = 0; k < 3; ++k) {
    const Vec3 u = mesh.position(VertexId(tri[(k + 1) % 3])) - mesh.position(VertexId(tri[k]));
    const Vec3 w = mesh.position(VertexId(tri[(k + 2) % 3])) - mesh.position(VertexId(tri[k]));
    const double sine = u.cross(w).norm();
    const double cosine = u.dot(w);
    if (acute && cosine > 0) {
      if (sine < cosine * t * (1 - 1e-9)) return true;
      if (sine > cosine * t * (1 + 1e-9)) continue;
    } else if (acute && cosine < 0) {
      continue;  // an obtuse angle
    }
    if (std::atan2(sine, cosine) < limit) return true;
  }
  return false;
}

/// True if the smallest angle of the triangles at v (π if there is none) is below `limit` (rad).
bool has_angle_below(const FoamMesh& mesh, Index v, double limit, double t) {
  const auto faces = mesh.vertex_faces(VertexId(v));
  return std::any_of(faces.begin(), faces.end(), [&](Index f) { return face_has_angle_below(mesh, f, limit, t); }) ||
         std::numbers::pi < limit;
}

/// Target edge length at every vertex: L far from junctions, refined to `junction_ratio` × L on
/// Plateau borders and quad points and graded back to L with slope `grading` (a multi-source
/// Dijkstra over edge lengths from the junction vertices). Triangles next to a border are then
/// small across it, which is what the accuracy of the Plateau angles depends on.
std::vector<double> sizing_field(const FoamMesh& mesh, const TrackerSettings& s) {
  const double L = s.edge_length;
  const Index nv = mesh.vertex_slots();
  std::vector<double> size(nv, L);
  if (!(s.junction_edge_ratio < 1.0) || !(s.grading > 0)) return size;
  const double reach = L * (1.0 - s.junction_edge_ratio) / s.grading;
  std::vector<double> dist(nv, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, Index>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  // Junction vertices (three regions or more) are the sources; found in parallel.
  std::vector<std::uint8_t> junction(static_cast<std::size_t>(nv), 0);
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      junction[static_cast<std::size_t>(v)] = mesh.alive(VertexId(v)) && count_vertex_regions(mesh, VertexId(v)) >= 3;
    }
  });
  for (Index v = 0; v < nv; ++v) {
    if (junction[static_cast<std::size_t>(v)]) {
      dist[v] = 0;
      queue.push({0.0, v});
    }
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v] || d > reach) continue;
    // Every other corner of every face at v (a neighbour met twice is relaxed to the same value).
    for (Index f : mesh.vertex_faces(VertexId(v))) {
      for (Index w : mesh.tri(FaceId(f))) {
        if (w == v) continue;
        const double nd = d + edge_len(mesh, v, w);
        if (nd < dist[w]) {
          dist[w] = nd;
          queue.push({nd, w});
        }
      }
    }
  }
  for (Index v = 0; v < nv; ++v) size[v] = std::min(L, L * s.junction_edge_ratio + s.grading * dist[v]);
  return size;
}

/// A live vertex that is not constrained (the tracker may move it).
bool free_vertex(const FoamMesh& mesh, Index v) { return mesh.alive(VertexId(v)) && !mesh.constrained(VertexId(v)); }

/// Box of the faces at v with v at `to` as well as where it is: all that moving v there changes.
spatial::Box move_footprint(const FoamMesh& mesh, Index v, const Vec3& to) {
  spatial::Box b{to.cwiseMin(mesh.position(VertexId(v))), to.cwiseMax(mesh.position(VertexId(v)))};
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    for (Index w : mesh.tri(FaceId(f))) {
      b.lo = b.lo.cwiseMin(mesh.position(VertexId(w)));
      b.hi = b.hi.cwiseMax(mesh.position(VertexId(w)));
    }
  }
  return b;
}

/// The smoothing pass over the vertices flagged `poor` (free vertices with a triangle angle below
/// `below`), made as if one vertex after another in index order: each vertex with a poor angle
/// (asked again if an earlier move has changed its faces) moves half-way to its neighbours'
/// centroid if the move passes check_rewrite(); a vertex next to one that moved is asked as well.
/// What a move reads and changes lies, but for faces of other sheets that come close, within two
/// rings of its vertex, so two vertices more than two rings apart give the same result in either
/// order. The vertices that may move are therefore given levels in index order, each one above
/// the levels of the earlier ones within two rings; a level's moves and their checks are worked
/// out in parallel on the mesh as the level starts, then made in index order. A move whose
/// footprint (move_footprint) meets that of a move already made on its level is worked out and
/// checked again first, on the mesh as it is then (this is what keeps close sheets apart); the
/// result is the one-by-one result but for such moves. The levels, and so the result, do not
/// depend on the number of threads.
template <class RulesAt>
void smooth_poor_vertices(FoamMesh& mesh, const std::vector<std::uint8_t>& poor, const TrackerSettings& s,
                          double below, double tan_below, FaceGrid& grid, TrackerReport& rep, const RulesAt& rules_at) {
  const Index nv = static_cast<Index>(poor.size());
  std::vector<std::uint8_t> changed(static_cast<std::size_t>(nv), 0);
  const auto still_poor = [&](Index v) {
    return changed[static_cast<std::size_t>(v)] ? has_angle_below(mesh, v, below, tan_below) : poor[static_cast<std::size_t>(v)] != 0;
  };
  const auto note_move = [&](Index v) {
    ++rep.smoothed;
    for (const Index f : mesh.vertex_faces(VertexId(v))) {
      for (const Index w : mesh.tri(FaceId(f))) changed[static_cast<std::size_t>(w)] = 1;
    }
  };
  // With few vertices to smooth, or few for the size of the mesh, the levels (which every free
  // vertex gets, at 12 bytes each while they are sorted) cost more than they save: one after
  // another, then.
  constexpr std::ptrdiff_t kLevelsFrom = 256;
  const std::ptrdiff_t to_smooth = std::count(poor.begin(), poor.end(), std::uint8_t{1});
  if (to_smooth < kLevelsFrom || 16 * to_smooth < static_cast<std::ptrdiff_t>(nv)) {
    for (Index v = 0; v < nv; ++v) {
      if (!free_vertex(mesh, v) || !still_poor(v)) continue;
      if (smooth_vertex(mesh, v, s.smoothing_weight, rules_at(v), &grid, s.smoothing_min_move).empty()) note_move(v);
    }
    return;
  }
  // Levels: reach[w] is the highest level of a vertex so far whose ring holds w, so a vertex's
  // level is one above the highest reach over its own ring (every earlier vertex within two rings).
  struct Turn {
    std::int32_t level;
    Index v;
  };
  std::vector<Turn> turns;
  std::vector<std::int32_t> reach(static_cast<std::size_t>(nv), 0);
  for (Index v = 0; v < nv; ++v) {
    if (!free_vertex(mesh, v)) continue;
    std::int32_t level = reach[static_cast<std::size_t>(v)];
    for (Index f : mesh.vertex_faces(VertexId(v))) {
      for (Index w : mesh.tri(FaceId(f))) level = std::max(level, reach[static_cast<std::size_t>(w)]);
    }
    ++level;
    reach[static_cast<std::size_t>(v)] = level;
    for (Index f : mesh.vertex_faces(VertexId(v))) {
      for (Index w : mesh.tri(FaceId(f))) reach[static_cast<std::size_t>(w)] = level;
    }
    turns.push_back({level, v});
  }
  reach = std::vector<std::int32_t>{};
  // The vertices level by level, each level in index order (a counting sort of the turns, which
  // are in index order): level l is order[start[l], start[l + 1]), the last one up to the end.
  std::int32_t levels = 0;
  for (const Turn& t : turns) levels = std::max(levels, t.level);
  std::vector<std::size_t> start(static_cast<std::size_t>(levels) + 1, 0);
  for (const Turn& t : turns) ++start[static_cast<std::size_t>(t.level)];
  for (std::size_t l = 1; l < start.size(); ++l) start[l] += start[l - 1];
  std::vector<Index> order(turns.size());
  for (auto t = turns.rbegin(); t != turns.rend(); ++t) order[--start[static_cast<std::size_t>(t->level)]] = t->v;
  turns = std::vector<Turn>{};
  struct Plan {
    bool asked = false;    // still has a poor angle (or its faces are as the pass found them)
    bool movable = false;  // asked, and smoothing_move() found a move
    bool passes = false;   // movable, and the move passes check_rewrite()
    Rewrite move;
    spatial::Box footprint;
  };
  const auto plan = [&](Index v, Plan& p) {
    p = Plan{};
    p.asked = still_poor(v);
    if (!p.asked) return;
    p.movable = smoothing_move(mesh, v, s.smoothing_weight, p.move, s.smoothing_min_move).empty();
    p.footprint = move_footprint(mesh, v, p.movable ? p.move.moves[0].second : mesh.position(VertexId(v)));
    p.passes = p.movable && check_rewrite(mesh, p.move, rules_at(v), &grid).empty();
  };
  std::vector<Plan> plans;
  std::vector<Index> asked;
  std::vector<spatial::Box> made;  // footprints of the level's moves so far
  for (std::int32_t level = 1; level <= levels; ++level) {
    // The level's vertices that are asked at all: a poor one, or one whose faces have changed.
    asked.clear();
    const std::size_t last = level < levels ? start[static_cast<std::size_t>(level) + 1] : order.size();
    for (std::size_t k = start[static_cast<std::size_t>(level)]; k < last; ++k) {
      const auto v = static_cast<std::size_t>(order[k]);
      if (poor[v] || changed[v]) asked.push_back(order[k]);
    }
    const std::size_t n = asked.size();
    if (n == 0) continue;
    plans.resize(std::max(plans.size(), n));
    if (n == 1) {
      plan(asked[0], plans[0]);
    } else {
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t k = r.begin(); k < r.end(); ++k) plan(asked[k], plans[k]);
      });
    }
    made.clear();
    for (std::size_t k = 0; k < n; ++k) {
      const Index v = asked[k];
      Plan& p = plans[k];
      if (p.asked && std::any_of(made.begin(), made.end(), [&](const spatial::Box& m) { return spatial::boxes_overlap(m, p.footprint); })) {
        plan(v, p);  // something it read may have changed: asked again on the mesh as it is
      }
      if (!p.passes) continue;
      commit_rewrite(mesh, p.move, &grid);
      made.push_back(p.footprint);
      note_move(v);
    }
  }
}

void count(std::string_view why, std::int64_t& done, TrackerReport& rep, const char* op) {
  if (why.empty()) {
    ++done;
    return;
  }
  ++rep.refused;
  ++rep.refusals[std::string(op) + ": " + std::string(why)];
}

}  // namespace

TrackerReport track(FoamMesh& mesh, const TrackerSettings& s) {
  const auto t0 = Clock::now();
  TrackerReport rep;
  if (!s.enabled) return rep;
  const double L = s.edge_length;
  const RewriteRules rules = rewrite_rules(s);
  // Area thresholds follow the local target length, so refined regions are held to the same
  // relative standard as the rest.
  auto local = [&](double target) {
    RewriteRules r = rules;
    r.min_area = s.min_area_ratio * target * target;
    return r;
  };
  // Target length of an edge (or vertex, a == b); vertices created after the field was built
  // take L.
  auto size_at = [&](const std::vector<double>& size, Index a, Index b) {
    const auto at = [&](Index v) { return v < static_cast<Index>(size.size()) ? size[v] : L; };
    return std::min(at(a), at(b));
  };
  FaceGrid grid(mesh, 2.0 * L);
  if (s.topology_changes) {
    MergeSettings ms;
    ms.merge_distance = s.merge_distance;
    ms.patch_distance = s.patch_distance;
    const MergeReport mr = merge_sheets(mesh, ms, rules, &grid, &rep.events);
    rep.merges += mr.merges;
  }
  const double split_angle = s.split_angle_deg * std::numbers::pi / 180.0;
  const double cos_split = std::cos(split_angle);
  const double sin_split = std::sin(split_angle);

  // The sizing field and the edge list of the mesh are rebuilt by a pass only if an operation
  // has changed the mesh since they were last built (steady films mostly need no split, collapse
  // or topology change, and then one build serves the split, collapse and flip passes).
  std::int64_t other_changes = 0;  // changes the report does not count (separated vertices, regions)
  const auto changes = [&] {
    return rep.splits + rep.collapses + rep.smoothed + rep.merges + rep.pinches + rep.t1 + rep.flips + other_changes;
  };
  std::int64_t size_built_at = -1;
  std::int64_t edges_built_at = -1;
  std::vector<double> size;
  EdgeList edges;
  const auto refresh_edges = [&] {
    if (edges_built_at != changes()) {
      edges = EdgeList{};  // released before the new one is built
      edges = build_edges(mesh);
      edges_built_at = changes();
    }
  };
  const auto refresh = [&](bool with_edges) {
    if (size_built_at != changes()) {
      size = sizing_field(mesh, s);
      size_built_at = changes();
    }
    if (with_edges) refresh_edges();
  };
  // Splits: longest first (relative to the local target length).
  {
    refresh(true);
    const std::vector<Candidate> cand = sorted_candidates(edges.size(), [&](Index e, std::vector<Candidate>& out) {
      const auto [a, b] = edges.ends[e];
      const double len = edge_len(mesh, a, b);
      const double target = std::min(size[a], size[b]);
      if (len > s.max_edge_ratio * target ||
          opposite_angle_above(mesh, a, b, edges.faces_of(e), split_angle, cos_split, sin_split)) {
        out.push_back({-len / target, a, b});
      }
    });
    for (const Candidate& c : cand) {
      if (!mesh.alive(VertexId(c.a)) || !mesh.alive(VertexId(c.b))) continue;
      count(split_edge(mesh, c.a, c.b, local(size_at(size, c.a, c.b)), &grid), rep.splits, rep, "split");
    }
  }
  // Collapses: shortest first (relative to the local target length). Below the T1 collapse length
  // junction curves may merge; the T1 pass then pops the merged vertex apart.
  const bool topology_t1 = s.topology_changes && s.t1;
  const double t1_length = topology_t1 ? s.t1_collapse : 0.0;
  std::vector<Index> t1_merged;  // vertices the T1 collapses made
  // Short quad-point borders whose collapse would raise the area are kept (see collapse_edge) only
  // where borders are refined: beside an unrefined border the faces are a full L across, so the
  // area a collapse changes is mostly theirs and says little about the border (in the 5 x 5 x 5
  // lattice, keeping them from the start gave edges of four films and triple RMS 2.6-2.8 deg at
  // steps 175 and 200, against 1.75-1.87 deg and none this way).
  const double keep_from = s.junction_edge_ratio < 1.0 ? 0.5 : 1.0;
  {
    refresh(true);
    const std::vector<Candidate> cand = sorted_candidates(edges.size(), [&](Index e, std::vector<Candidate>& out) {
      const auto [a, b] = edges.ends[e];
      const double len = edge_len(mesh, a, b);
      if (len < s.min_edge_ratio * std::min(size[a], size[b])) out.push_back({len / std::min(size[a], size[b]), a, b});
    });
    for (const Candidate& c : cand) {
      if (!mesh.alive(VertexId(c.a)) || !mesh.alive(VertexId(c.b))) continue;
      const double target = size_at(size, c.a, c.b);
      const double len = edge_len(mesh, c.a, c.b);
      if (len >= s.min_edge_ratio * target) continue;
      Index merged = -1;
      const std::string why = collapse_edge(mesh, c.a, c.b, local(target), &grid, t1_length, &merged, keep_from);
      // An edge far below the target that cannot collapse (typically the link condition: its ends
      // share a third neighbour) would otherwise stay and, with ordinary forces on its ends, ask
      // the flow for thousands of sub-steps: its film end is moved away instead.
      // If no end can be moved, a film end is removed and its ring filled in again.
      if (!why.empty() && len < 0.1 * target) {
        bool fixed = false;
        for (Index v : {c.a, c.b}) {
          if (relocate_vertex(mesh, v, local(target), &grid).empty()) {
            ++rep.smoothed;
            fixed = true;
            break;
          }
        }
        for (Index v : {c.a, c.b}) {
          if (!fixed && remove_film_vertex(mesh, v, local(target), &grid).empty()) {
            ++rep.collapses;
            fixed = true;
          }
        }
      }
      count(why, rep.collapses, rep, "collapse");
      // The first half of a T1 (the pop that follows is logged too).
      if (merged >= 0) {
        t1_merged.push_back(merged);
        std::ostringstream msg;
        msg << "T1: junctions merged by collapsing edge " << c.a << "-" << c.b << " (length " << len << ")";
        rep.events.push_back(msg.str());
      }
    }
  }
  if (s.topology_changes) {
    PinchSettings ps;
    ps.cut_length = s.pinch_length;
    // The edge list, built here if stale, serves the search and then (if nothing changes) the T1
    // edge pops.
    refresh_edges();
    const PinchReport pr = pinch_necks(mesh, ps, rules, &grid, &rep.events, &edges);
    const int cut = pr.pinches;
    rep.pinches += cut;
    rep.refused += pr.refused;
    for (const auto& [why, n] : pr.reasons) rep.refusals["pinch: " + why] += n;
    if (cut > 0) remove_loose_pieces(mesh, 10.0 * L * L, &rep.events);
  }
  if (topology_t1) {
    PopOptions po;
    po.pull_apart = s.t1_distance;
    po.min_pull_apart = 1.2 * s.t1_collapse;
    std::sort(t1_merged.begin(), t1_merged.end());
    po.merged = &t1_merged;
    for (int pass = 0; pass < 10; ++pass) {
      std::map<std::string, std::int64_t> refused;
      int popped = pop_vertices(mesh, po, rules, &grid, &rep.events, &refused);
      // Four-film edges the vertex pops leave are opened directly; their new junctions may be
      // vertex-pop candidates again, so the loop goes on after any.
      if (popped == 0) {
        // The edge list as the mesh is now, which the passes after reuse if nothing pops.
        refresh_edges();
        popped = pop_edges(mesh, po, rules, &grid, &rep.events, &refused, &edges);
      }
      // A candidate refused on one pass is tried again on the next: count the last pass only.
      if (popped == 0) {
        for (const auto& [why, n] : refused) {
          rep.refusals["T1: " + why] += n;
          rep.refused += n;
        }
      }
      rep.t1 += popped;
      if (popped == 0) break;
    }
  }
  if (s.topology_changes && rep.merges + rep.pinches + rep.t1 > 0) {
    // Junctions and components are re-derived after every topology change.
    other_changes += separate_singular_vertices(mesh, s.merge_distance, rules, &grid, &rep.events);
    refresh_edges();
    other_changes += split_region_components(mesh, &rep.events, &edges);
  }
  // Flips towards Delaunay (a refusal here is the common "already fine" case: not counted).
  refresh(s.flips);
  if (s.flips) {
    // Most edges are turned down by flip_refusal() (Delaunay already): that is found in parallel
    // for a block of edges at a time, on the mesh as it is when the block starts. An answer
    // stands until a flip touches a, b, c or d (what it reads that flips change: the faces of ab,
    // the face counts of a and b, whether c and d are joined); then, and for every proposal,
    // flip_edge() decides.
    constexpr Index kFlipBlock = 4096;
    const Index ne = edges.size();
    std::vector<FlipProposal> proposal(static_cast<std::size_t>(std::min(ne, kFlipBlock)));
    std::vector<std::uint8_t> proposes(proposal.size(), 0);
    std::vector<std::uint8_t> touched(static_cast<std::size_t>(mesh.vertex_slots()), 0);
    std::vector<Index> touched_list;
    const auto untouched = [&](Index v) { return v < 0 || !touched[static_cast<std::size_t>(v)]; };
    for (Index first = 0; first < ne; first += kFlipBlock) {
      const Index last = std::min(ne, first + kFlipBlock);
      for (const Index v : touched_list) touched[static_cast<std::size_t>(v)] = 0;
      touched_list.clear();
      tbb::parallel_for(tbb::blocked_range<Index>(first, last, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
        for (Index e = r.begin(); e < r.end(); ++e) {
          const auto k = static_cast<std::size_t>(e - first);
          proposes[k] = 0;
          if (edges.valence(e) != 2) continue;
          const auto [a, b] = edges.ends[e];
          if (!mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) continue;
          proposes[k] = flip_refusal(mesh, a, b, proposal[k]) == nullptr;
        }
      });
      for (Index e = first; e < last; ++e) {
        if (edges.valence(e) != 2) continue;
        const auto [a, b] = edges.ends[e];
        if (!mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) continue;
        const auto k = static_cast<std::size_t>(e - first);
        const FlipProposal& p = proposal[k];
        if (!proposes[k] && untouched(a) && untouched(b) && untouched(p.c) && untouched(p.d)) continue;
        FlipProposal done;
        if (flip_edge(mesh, a, b, local(size_at(size, a, b)), &grid, &done).empty()) {
          ++rep.flips;
          for (const Index v : {a, b, done.c, done.d}) {
            if (!touched[static_cast<std::size_t>(v)]) touched_list.push_back(v);
            touched[static_cast<std::size_t>(v)] = 1;
          }
        }
      }
    }
  }
  edges = EdgeList{};  // not needed past the flips
  if (s.smoothing) {
    // Smooth only where the mesh needs it: vertices with a poorly shaped incident triangle as the
    // pass starts (each triangle tested once, in parallel).
    const double smooth_below = s.smoothing_angle_deg * std::numbers::pi / 180.0;
    const double tan_below = tan_if_acute(smooth_below);
    const Index nv = mesh.vertex_slots();
    const Index nf = mesh.face_slots();
    std::vector<std::uint8_t> poor_face(static_cast<std::size_t>(nf), 0);
    std::vector<std::uint8_t> poor(static_cast<std::size_t>(nv), 0);
    tbb::parallel_for(tbb::blocked_range<Index>(0, nf, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      for (Index f = r.begin(); f < r.end(); ++f) {
        poor_face[static_cast<std::size_t>(f)] =
            mesh.alive(FaceId(f)) && face_has_angle_below(mesh, f, smooth_below, tan_below);
      }
    });
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!free_vertex(mesh, v)) continue;
        const auto faces = mesh.vertex_faces(VertexId(v));
        poor[static_cast<std::size_t>(v)] =
            std::any_of(faces.begin(), faces.end(), [&](Index f) { return poor_face[static_cast<std::size_t>(f)] != 0; }) ||
            std::numbers::pi < smooth_below;
      }
    });
    smooth_poor_vertices(mesh, poor, s, smooth_below, tan_below, grid, rep,
                         [&](Index v) { return local(size_at(size, v, v)); });
  }
  mesh.compact();
  rep.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return rep;
}

}  // namespace plateau
