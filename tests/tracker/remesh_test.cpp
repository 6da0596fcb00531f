#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <array>
#include <cstdint>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "fixtures.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"
#include "plateau/rewrite.hpp"

using namespace plateau;

namespace {

FoamMesh prepared(GeneratedScene s) {
  for (Label r : s.open_regions) s.mesh.regions().set_open(r);
  const auto v = region_volumes(s.mesh);
  for (Label r : s.mesh.regions().closed()) s.mesh.regions()[r].target_volume = v[r];
  return std::move(s.mesh);
}

const ValidateOptions kFull{.check_intersections = true};

}  // namespace

TEST(Split, EdgesOfValenceTwoThreeFourKeepAreaAndVolume) {
  // Valence 2 and 3 edges of a double bubble, valence 4 at the centre of a 2x2 cell complex.
  FoamMesh db = prepared(make_double_bubble(2, 1.0));
  std::vector<Label> cells{1, 2, 3, 4};
  GeneratedScene four;
  four.mesh = make_cell_complex(2, 2, 1, cells, 1.0, 2);
  four.open_regions = {0};
  FoamMesh q = prepared(std::move(four));
  for (FoamMesh* m : {&db, &q}) {
    const EdgeList edges = build_edges(*m);
    for (Index valence : {2, 3, 4}) {
      for (Index e = 0; e < edges.size(); ++e) {
        if (edges.valence(e) != valence) continue;
        FoamMesh c = *m;
        const auto [a, b] = edges.ends[e];
        c.velocity(VertexId(a)) = Vec3(1, 0, 0);
        c.velocity(VertexId(b)) = Vec3(0, 1, 0);
        const double area = total_area(c);
        const auto vol = region_volumes(c);
        const RewriteRules rules;
        FaceGrid grid(c, 1.0);
        ASSERT_EQ(split_edge(c, a, b, rules, &grid), "") << valence;
        EXPECT_EQ(c.num_faces(), m->num_faces() + valence);
        EXPECT_NEAR(total_area(c), area, 1e-12);
        const auto vol2 = region_volumes(c);
        for (std::size_t r = 0; r < vol.size(); ++r) EXPECT_NEAR(vol2[r], vol[r], 1e-12);
        const VertexId mid(c.vertex_slots() - 1);
        EXPECT_EQ(c.velocity(mid), Vec3(0.5, 0.5, 0));
        EXPECT_NO_THROW(c.validate(kFull));
        break;
      }
    }
  }
}

TEST(Split, CurvedWireIsNotSplit) {
  FoamMesh m = prepared(make_catenoid(12));
  const EdgeList edges = build_edges(m);
  for (Index e = 0; e < edges.size(); ++e) {
    if (edges.valence(e) != 1) continue;
    FaceGrid grid(m, 1.0);
    EXPECT_NE(split_edge(m, edges.ends[e][0], edges.ends[e][1], RewriteRules{}, &grid).find("curved"), std::string::npos);
    break;
  }
}

TEST(Split, StraightWireSplitStaysOnTheWire) {
  FoamMesh m = prepared(make_cube_frame(2));
  const EdgeList edges = build_edges(m);
  int done = 0;
  for (Index e = 0; e < edges.size() && done == 0; ++e) {
    if (edges.valence(e) != 1) continue;
    const auto [a, b] = edges.ends[e];
    FaceGrid grid(m, 1.0);
    if (split_edge(m, a, b, RewriteRules{}, &grid).empty()) {
      const VertexId mid(m.vertex_slots() - 1);
      EXPECT_TRUE(m.constrained(mid));
      const Vec3 p = m.position(mid);
      // On a wire of the cube [-1,1]^3: two coordinates are ±1.
      int on = 0;
      for (int k = 0; k < 3; ++k) on += std::abs(std::abs(p[k]) - 1) < 1e-15;
      EXPECT_EQ(on, 2);
      ++done;
    }
  }
  EXPECT_EQ(done, 1);
  EXPECT_NO_THROW(m.validate(kFull));
}

TEST(Collapse, InsideASheetOnABorderAndBesideAWire) {
  FoamMesh db = prepared(make_double_bubble(3, 1.0));
  const EdgeList edges = build_edges(db);
  bool manifold_done = false, border_done = false;
  for (Index e = 0; e < edges.size(); ++e) {
    const auto [a, b] = edges.ends[e];
    const VertexRank ra = vertex_rank(db, a), rb = vertex_rank(db, b);
    FoamMesh c = db;
    FaceGrid grid(c, 1.0);
    if (!manifold_done && ra == VertexRank::Manifold && rb == VertexRank::Manifold) {
      const Vec3 mid = 0.5 * (c.position(VertexId(a)) + c.position(VertexId(b)));
      if (collapse_edge(c, a, b, RewriteRules{}, &grid).empty()) {
        EXPECT_EQ(c.position(VertexId(c.vertex_slots() - 1)), mid);
        EXPECT_NO_THROW(c.validate(kFull));
        manifold_done = true;
      }
    } else if (!border_done && edges.valence(e) == 2 && ra == VertexRank::Triple && rb == VertexRank::Manifold) {
      const Vec3 keep = c.position(VertexId(a));
      if (collapse_edge(c, a, b, RewriteRules{}, &grid).empty()) {
        EXPECT_EQ(c.position(VertexId(c.vertex_slots() - 1)), keep);  // the junction vertex stays
        EXPECT_NO_THROW(c.validate(kFull));
        border_done = true;
      }
    }
  }
  EXPECT_TRUE(manifold_done);
  EXPECT_TRUE(border_done);
}

TEST(Collapse, Refusals) {
  FoamMesh frame = prepared(make_cube_frame(2));
  const EdgeList edges = build_edges(frame);
  int both_constrained = 0;
  for (Index e = 0; e < edges.size(); ++e) {
    const auto [a, b] = edges.ends[e];
    FoamMesh c = frame;
    FaceGrid grid(c, 1.0);
    const VertexRank ra = vertex_rank(c, a), rb = vertex_rank(c, b);
    const std::string why = collapse_edge(c, a, b, RewriteRules{}, &grid);
    if (ra == VertexRank::Constrained && rb == VertexRank::Constrained) {
      EXPECT_EQ(why, "both ends are constrained");
      ++both_constrained;
    } else if (ra >= VertexRank::Triple && rb >= VertexRank::Triple && edges.valence(e) == 2) {
      EXPECT_FALSE(why.empty());  // would merge two junction curves
    }
    if (why.empty()) {
      // Beside a constrained vertex, the constrained one stays put.
      if (ra == VertexRank::Constrained || rb == VertexRank::Constrained) {
        const Vec3 keep = c.position(VertexId(c.vertex_slots() - 1));
        EXPECT_EQ(keep, frame.position(VertexId(ra == VertexRank::Constrained ? a : b)));
      }
      EXPECT_NO_THROW(c.validate(kFull));
    }
  }
  EXPECT_GT(both_constrained, 0);
}

TEST(Flip, MakesANonDelaunayPairDelaunay) {
  FoamMesh m;
  // A flat bubble-free sheet: a kite whose long diagonal is the edge (0,1), plus a ring of
  // constrained vertices so each endpoint has enough faces.
  m.add_vertex(Vec3(-1, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, 0.3, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, -0.3, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(-1.5, 1, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(-1.5, -1, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1.5, 1, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1.5, -1, 0), Vec3::Zero(), true);
  const FaceLabels l{1, 0};
  m.add_face({0, 1, 2}, l);
  m.add_face({1, 0, 3}, l);
  m.add_face({0, 2, 4}, l);
  m.add_face({0, 5, 3}, l);
  m.add_face({1, 6, 2}, l);
  m.add_face({1, 3, 7}, l);
  m.add_face({0, 4, 5}, l);
  m.add_face({1, 7, 6}, l);
  m.regions().set_open(1);
  ASSERT_NO_THROW(m.validate(kFull));
  FaceGrid grid(m, 1.0);
  // The proposal names the faces of 0-1 and their apices: 2 on the side where 0 → 1 runs forward.
  FlipProposal p;
  EXPECT_EQ(flip_proposal(m, 0, 1, p), "");
  EXPECT_EQ(p.c, 2);
  EXPECT_EQ(p.d, 3);
  EXPECT_EQ(m.tri(p.f1), (Tri{0, 1, 2}));
  EXPECT_EQ(m.tri(p.f2), (Tri{1, 0, 3}));
  FlipProposal done;
  EXPECT_EQ(flip_edge(m, 0, 1, RewriteRules{}, &grid, &done), "");
  EXPECT_EQ(done.c, 2);
  EXPECT_EQ(done.d, 3);
  EXPECT_FALSE(m.edge_faces(VertexId(2), VertexId(3)).empty());
  EXPECT_TRUE(m.edge_faces(VertexId(0), VertexId(1)).empty());
  EXPECT_NO_THROW(m.validate(kFull));
  // The new edge is Delaunay: turned down once its apices (0 and 1) are known.
  EXPECT_EQ(flip_proposal(m, 2, 3, p), "already Delaunay");
  EXPECT_EQ(std::min(p.c, p.d), 0);
  EXPECT_EQ(std::max(p.c, p.d), 1);
  EXPECT_EQ(flip_edge(m, 2, 3, RewriteRules{}, &grid), "already Delaunay");
  // An edge with a single face is turned down before its apices are looked at.
  EXPECT_EQ(flip_proposal(m, 4, 5, p), "not a manifold edge");
  EXPECT_EQ(p.c, -1);
  EXPECT_EQ(p.d, -1);
}

TEST(Track, CubeBubbleStaysValidAndKeepsJunctions) {
  for (auto gen : {make_cube_bubble(6, 1.0), make_cube_frame(4)}) {
    FoamMesh m = prepared(std::move(gen));
    const auto before = count_junctions(m, build_edges(m));
    TrackerSettings ts = resolve_tracker_settings({}, m);
    ts.edge_length *= 0.7;  // force splits
    const TrackerReport r = track(m, ts);
    EXPECT_GT(r.splits, 0);
    EXPECT_NO_THROW(m.validate(kFull));
    EXPECT_EQ(count_junctions(m, build_edges(m)).quad_vertices, before.quad_vertices);
    ts.edge_length *= 2.5;  // force collapses
    const TrackerReport r2 = track(m, ts);
    EXPECT_GT(r2.collapses, 0);
    EXPECT_NO_THROW(m.validate(kFull));
    EXPECT_EQ(count_junctions(m, build_edges(m)).quad_vertices, before.quad_vertices);
  }
}

TEST(Track, JunctionRefinementMakesBorderEdgesShorter) {
  // From a relaxed-looking (rounded) double bubble: refine borders to a quarter of L.
  FoamMesh m = prepared(make_double_bubble(6, 1.0));
  TrackerSettings ts = resolve_tracker_settings({}, m);
  ts.junction_edge_ratio = 0.25;
  auto mean_border_edge = [](const FoamMesh& mesh) {
    const EdgeList e = build_edges(mesh);
    double sum = 0;
    int n = 0;
    for (Index k = 0; k < e.size(); ++k) {
      if (e.valence(k) < 3) continue;
      sum += (mesh.position(VertexId(e.ends[k][0])) - mesh.position(VertexId(e.ends[k][1]))).norm();
      ++n;
    }
    return sum / n;
  };
  const double before = mean_border_edge(m);
  const auto vol = region_volumes(m);
  for (int pass = 0; pass < 4; ++pass) {
    track(m, ts);
    ASSERT_NO_THROW(m.validate(kFull));
  }
  const double after = mean_border_edge(m);
  // Splits halve edges: after a few passes the border edges are at most 1.5 × L/4.
  EXPECT_LT(after, 0.4 * before);
  EXPECT_LE(after, 1.5 * 0.25 * ts.edge_length);
  // Splits keep volumes exactly; collapses and smoothing only slightly.
  const auto vol2 = region_volumes(m);
  EXPECT_NEAR(vol2[1], vol[1], 2e-3 * vol[1]);
  EXPECT_NEAR(vol2[2], vol[2], 2e-3 * vol[2]);
}

TEST(Rewrite, RefusesFoldingAFilmThroughAnotherAtASharedEdge) {
  // Three films on one edge at 0°, 120°, 240°: moving the apex of film 0 to 180° swings it past
  // film 1 around the shared edge. No triangle pair intersects except along that edge, so only
  // the wedge-order check can see the crossing.
  const double third = 2 * std::numbers::pi / 3;
  FoamMesh m = fixtures::three_face_fan({0, third, 2 * third});
  for (VertexId v : m.vertices()) m.set_constrained(v, false);
  Rewrite r;
  r.moves.push_back({2, Vec3(std::cos(2.9), std::sin(2.9), 0.5)});
  RewriteRules rules;
  rules.max_normal_turn_rad = 3.2;  // let the normal turn: the wedge check alone must refuse
  FaceGrid grid(m, 1.0);
  EXPECT_EQ(check_rewrite(m, r, rules, &grid), "would fold a film through another at a shared edge");
  Rewrite ok;
  ok.moves.push_back({2, Vec3(std::cos(0.3), std::sin(0.3), 0.5)});
  EXPECT_EQ(check_rewrite(m, ok, rules, &grid), "");
}

namespace {

/// A hexagonal film on a wire (regions 0 below, 1 above, both open): centre vertex 0, corners 1-6
/// (wire vertices) on the unit circle at height 0 except corner 2 at `corner_2_height`.
FoamMesh hexagon_film(const Vec3& centre, double corner_2_height = 0.0) {
  FoamMesh m;
  const Index c = m.add_vertex(centre).idx;
  for (int k = 0; k < 6; ++k) {
    const double a = std::numbers::pi / 3.0 * k;
    m.add_vertex(Vec3(std::cos(a), std::sin(a), k == 1 ? corner_2_height : 0.0), Vec3::Zero(), true);
  }
  for (Index k = 0; k < 6; ++k) m.add_face({c, 1 + k, 1 + (k + 1) % 6}, {1, 0});
  m.regions().set_open(0);
  m.regions().set_open(1);
  return m;
}

/// The flat hexagon with its centre pushed to a thousandth of the radius from corner 1: the five
/// faces it makes with the far corners are slivers, well below the 3 degree angle rule.
FoamMesh pushed_hexagon() { return hexagon_film(Vec3(0.999, 0, 0)); }

}  // namespace

TEST(Relocate, FilmVertexBesideANeighbourMovesToTheCentroid) {
  FoamMesh m = pushed_hexagon();
  const Index c = 0;
  ASSERT_NO_THROW(m.validate(kFull));
  RewriteRules rules;
  rules.min_angle_rad = 3.0 * std::numbers::pi / 180.0;
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(relocate_vertex(m, c, rules, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  // The centroid of the six corners is the hexagon's centre.
  EXPECT_NEAR(m.position(VertexId(c)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(total_area(m), 1.5 * std::sqrt(3.0), 1e-12);
  // Wire vertices are held in place.
  EXPECT_EQ(relocate_vertex(m, 1, rules, &grid), "held in place");
}

namespace {

/// Three fins of width 1 and height 2 meeting at 120 degrees along the z axis (sectors 0, 1, 2,
/// all open); the border runs through axis vertices at heights 0, `z_mid` and 2, the outer edges
/// and both ends are wire. Returns the middle border vertex.
Index three_fins(FoamMesh& m, double z_mid) {
  const Index a0 = m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true).idx;
  const Index a1 = m.add_vertex(Vec3(0, 0, z_mid)).idx;
  const Index a2 = m.add_vertex(Vec3(0, 0, 2), Vec3::Zero(), true).idx;
  for (int k = 0; k < 3; ++k) {
    const double t = 2.0 * std::numbers::pi / 3.0 * k;
    const Vec3 d(std::cos(t), std::sin(t), 0);
    Index o[3];
    for (int j = 0; j < 3; ++j) o[j] = m.add_vertex(d + Vec3(0, 0, j), Vec3::Zero(), true).idx;
    // Wound (axis, out, up) the normal points into the sector before the fin (k + 2 mod 3).
    const FaceLabels l{static_cast<Label>((k + 2) % 3), static_cast<Label>(k)};
    m.add_face({a0, o[0], o[1]}, l);
    m.add_face({a0, o[1], a1}, l);
    m.add_face({a1, o[1], o[2]}, l);
    m.add_face({a1, o[2], a2}, l);
  }
  for (Label r = 0; r < 3; ++r) m.regions().set_open(r);
  return a1;
}

}  // namespace

TEST(Relocate, BorderVertexBesideANeighbourMovesAlongTheBorder) {
  // The middle border vertex a thousandth above the lower end: its faces are slivers. Relocated,
  // it slides along the border to the midpoint of its two border neighbours.
  FoamMesh m;
  const Index a1 = three_fins(m, 0.001);
  ASSERT_NO_THROW(m.validate(kFull));
  RewriteRules rules;
  rules.min_angle_rad = 3.0 * std::numbers::pi / 180.0;
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(relocate_vertex(m, a1, rules, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_NEAR((m.position(VertexId(a1)) - Vec3(0, 0, 1)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(total_area(m), 6.0, 1e-12);
}

TEST(RemoveFilmVertex, TheRingIsFilledWithoutTheVertex) {
  FoamMesh m = pushed_hexagon();
  RewriteRules rules;
  rules.min_angle_rad = 3.0 * std::numbers::pi / 180.0;
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(remove_film_vertex(m, 0, rules, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_FALSE(m.alive(VertexId(0)));
  EXPECT_EQ(m.num_faces(), 4);  // a hexagon takes four triangles
  EXPECT_NEAR(total_area(m), 1.5 * std::sqrt(3.0), 1e-12);
  // The best triangulation of a regular hexagon has no angle below 30 degrees.
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) {
      const Vec3 u = m.position(VertexId(t[(k + 1) % 3])) - m.position(VertexId(t[k]));
      const Vec3 w = m.position(VertexId(t[(k + 2) % 3])) - m.position(VertexId(t[k]));
      EXPECT_GE(std::atan2(u.cross(w).norm(), u.dot(w)), std::numbers::pi / 6 - 1e-12);
    }
  }
  EXPECT_EQ(remove_film_vertex(m, 1, rules, &grid), "not a film vertex");
}

TEST(RemoveFilmVertex, AvoidsEdgesTheMeshAlreadyHas) {
  // A hexagonal tent (apex 0 at height 0.5, corner 2 raised to 0.3, the others at 0) and a wire
  // flap hanging below corners 1 and 3: 1-3 is an edge already, so the filling may not use it
  // (every other chord passes above it).
  FoamMesh m = hexagon_film(Vec3(0, 0, 0.5), 0.3);
  const Index c = 0;
  const Index low = m.add_vertex(Vec3(0.25, 0.43, -1.0), Vec3::Zero(), true).idx;
  m.add_face({1, 3, low}, {1, 0});
  ASSERT_NO_THROW(m.validate(kFull));
  RewriteRules rules;
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(remove_film_vertex(m, c, rules, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_FALSE(m.alive(VertexId(c)));
  EXPECT_EQ(m.num_faces(), 5);
  int on_chord = 0;
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    const auto has = [&](Index v) { return t[0] == v || t[1] == v || t[2] == v; };
    on_chord += has(1) && has(3) ? 1 : 0;
  }
  EXPECT_EQ(on_chord, 1);  // the flap alone
}

namespace {

/// Mean edge length over the triangles' sides (each interior edge counted once per face).
double mean_side(const FoamMesh& m) {
  double sum = 0;
  std::int64_t n = 0;
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) {
      sum += (m.position(VertexId(t[k])) - m.position(VertexId(t[(k + 1) % 3]))).norm();
      ++n;
    }
  }
  return sum / static_cast<double>(n);
}

/// check_rewrite's crossing verdict on random moves of one or two vertices, against an exact
/// search of the moved mesh for triangle pairs with a moved face. The shape rules are switched
/// off, so that only the fold and crossing tests can refuse.
void expect_crossing_verdicts_exact(FoamMesh m, std::uint32_t seed, int trials) {
  const double L = mean_side(m);
  RewriteRules rules;
  rules.min_angle_rad = 0;
  rules.max_angle_rad = std::numbers::pi;
  rules.min_area = 0;
  rules.max_normal_turn_rad = 3.2;
  rules.relative_quality = false;
  const FaceGrid grid(m, 2.0 * L);
  std::mt19937 rng(seed);
  std::vector<Index> free;
  for (VertexId v : m.vertices()) {
    if (!m.constrained(v)) free.push_back(v.idx);
  }
  ASSERT_FALSE(free.empty());
  std::uniform_int_distribution<std::size_t> pick(0, free.size() - 1);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const std::array<double, 4> scales = {0.05, 0.3, 0.8, 2.0};
  int crossing = 0, clear = 0, folds = 0;
  for (int trial = 0; trial < trials; ++trial) {
    Rewrite r;
    const Index v = free[pick(rng)];
    const double scale = scales[static_cast<std::size_t>(trial) % scales.size()] * L;
    const auto moved = [&](Index u) {
      return Vec3(m.position(VertexId(u)) + scale * Vec3(gauss(rng), gauss(rng), gauss(rng)).normalized());
    };
    r.moves.push_back({v, moved(v)});
    if (trial % 3 == 0) {
      // A neighbour too, when it is free.
      const auto nbrs = m.vertex_neighbors(VertexId(v));
      const Index w = nbrs[static_cast<std::size_t>(trial) % nbrs.size()].idx;
      if (!m.constrained(VertexId(w))) r.moves.push_back({w, moved(w)});
    }
    const std::string why = check_rewrite(m, r, rules, &grid);
    if (why == "would fold a film through another at a shared edge" || why == "would flip or fold a triangle") {
      ++folds;
      continue;
    }
    ASSERT_TRUE(why.empty() || why == "would make films cross") << why;
    std::vector<Vec3> pos(m.positions().begin(), m.positions().end());
    std::vector<Index> query;
    for (const auto& [u, p] : r.moves) {
      pos[static_cast<std::size_t>(u)] = p;
      for (Index f : m.vertex_faces(VertexId(u))) query.push_back(f);
    }
    const bool crosses = !find_intersections_with(pos, m.triangles(), m.face_alive(), query).empty();
    EXPECT_EQ(!why.empty(), crosses) << "trial " << trial << ": vertex " << v << " moved by " << scale;
    (crosses ? crossing : clear) += 1;
  }
  // Both answers, many times each (the small moves are clear, some long ones cross).
  EXPECT_GT(crossing, trials / 20);
  EXPECT_GT(clear, trials / 20);
  EXPECT_LT(folds, trials / 2);
}

}  // namespace

TEST(Rewrite, CrossingVerdictsMatchAnExactSearchOfTheMovedMesh) {
  // Junctions of three and four films (a 2 x 2 x 2 block of cells), and two bubbles with a
  // narrow gap, where a moved face meets faces of its own film's neighbourhood and of the other
  // bubble.
  expect_crossing_verdicts_exact(prepared(make_lattice(2, 3)), 7, 3000);
  expect_crossing_verdicts_exact(prepared(make_two_bubbles(6, 1.0, 0.05)), 11, 3000);
}

TEST(Rewrite, AngleVerdictsMatchTheArctangentsOfTheMovedFaces) {
  // The centre of a flat hexagon moved to random points: each verdict on the angle limits must be
  // what the faces' corner angles (atan2 of |u x v| and u . v) give, in the faces' order.
  FoamMesh m = hexagon_film(Vec3::Zero());
  RewriteRules rules;
  rules.min_angle_rad = 20 * std::numbers::pi / 180;
  rules.max_angle_rad = 120 * std::numbers::pi / 180;
  rules.min_area = 0;
  rules.max_normal_turn_rad = 3.2;
  rules.check_clearance = false;
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> where(-0.9, 0.9);
  int below = 0, above = 0, fine = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Vec3 p(where(rng), where(rng), trial % 2 == 0 ? 0.0 : 0.05 * where(rng));
    Rewrite r;
    r.moves.push_back({0, p});
    std::string expected;
    for (Index f : m.vertex_faces(VertexId(0))) {
      const Tri& t = m.tri(FaceId(f));
      std::array<Vec3, 3> x;
      for (int k = 0; k < 3; ++k) x[k] = t[k] == 0 ? p : m.position(VertexId(t[k]));
      double lo = std::numbers::pi, hi = 0;
      for (int k = 0; k < 3; ++k) {
        const Vec3 u = x[(k + 1) % 3] - x[k];
        const Vec3 v = x[(k + 2) % 3] - x[k];
        const double angle = std::atan2(u.cross(v).norm(), u.dot(v));
        lo = std::min(lo, angle);
        hi = std::max(hi, angle);
      }
      if (lo < rules.min_angle_rad) expected = "would create a triangle angle below the minimum";
      else if (hi > rules.max_angle_rad) expected = "would create a triangle angle above the maximum";
      if (!expected.empty()) break;
    }
    const std::string got = check_rewrite(m, r, rules, nullptr);
    if (got == "would flip or fold a triangle") continue;
    EXPECT_EQ(got, expected) << "trial " << trial << ": centre at " << p.transpose();
    (expected.empty() ? fine : (expected.find("below") != std::string::npos ? below : above)) += 1;
  }
  EXPECT_GT(below, 400);
  EXPECT_GT(above, 100);
  EXPECT_GT(fine, 100);
}

namespace {

/// Triangles of the mesh whose smallest angle is below `deg` degrees.
int triangles_with_angle_below(const FoamMesh& m, double deg) {
  int n = 0;
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) {
      const Vec3 u = m.position(VertexId(t[(k + 1) % 3])) - m.position(VertexId(t[k]));
      const Vec3 w = m.position(VertexId(t[(k + 2) % 3])) - m.position(VertexId(t[k]));
      if (std::atan2(u.cross(w).norm(), u.dot(w)) < deg * std::numbers::pi / 180) {
        ++n;
        break;
      }
    }
  }
  return n;
}

}  // namespace

/// A double bubble with every film vertex pushed off its place along its film, so that many
/// triangles get small angles.
FoamMesh jittered_double_bubble() {
  FoamMesh m = prepared(make_double_bubble(10, 1.0));
  const double L = mean_edge_length(m);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-0.25 * L, 0.25 * L);
  for (VertexId v : m.vertices()) {
    const auto regs = vertex_regions(m, v);
    if (m.constrained(v) || regs.size() != 2) continue;
    const Vec3 n = sheet_normal(m, v, regs[0], regs[1]).normalized();
    const Vec3 d(u(rng), u(rng), u(rng));
    m.position(v) += d - d.dot(n) * n;
  }
  return m;
}

TEST(Track, SmoothingGivesTheOneByOneResultOnAnyThreadCount) {
  const FoamMesh start = jittered_double_bubble();
  ASSERT_NO_THROW(start.validate(kFull));
  // Only the smoothing pass does anything.
  TrackerSettings ts = resolve_tracker_settings({}, start);
  ts.topology_changes = false;
  ts.flips = false;
  ts.max_edge_ratio = 1e9;
  ts.split_angle_deg = 180;
  ts.min_edge_ratio = 0;
  // The pass as a plain loop: every free vertex in index order, smoothed if it has an angle below
  // the limit (asked as the pass starts, or again once a move has changed its faces).
  FoamMesh one_by_one = start;
  std::int64_t moved = 0;
  {
    const double limit = ts.smoothing_angle_deg * std::numbers::pi / 180;
    const auto poor_at = [&](const FoamMesh& m, Index v) {
      for (Index f : m.vertex_faces(VertexId(v))) {
        const Tri& t = m.tri(FaceId(f));
        for (int k = 0; k < 3; ++k) {
          const Vec3 a = m.position(VertexId(t[(k + 1) % 3])) - m.position(VertexId(t[k]));
          const Vec3 b = m.position(VertexId(t[(k + 2) % 3])) - m.position(VertexId(t[k]));
          if (std::atan2(a.cross(b).norm(), a.dot(b)) < limit) return true;
        }
      }
      return false;
    };
    std::vector<std::uint8_t> poor, changed(static_cast<std::size_t>(one_by_one.vertex_slots()), 0);
    for (Index v = 0; v < one_by_one.vertex_slots(); ++v) poor.push_back(poor_at(one_by_one, v));
    // Enough for the pass to go by levels (from 256 vertices to smooth and a sixteenth of all).
    const auto to_smooth = std::count(poor.begin(), poor.end(), 1);
    EXPECT_GE(to_smooth, 400);
    EXPECT_GE(16 * to_smooth, one_by_one.vertex_slots());
    FaceGrid grid(one_by_one, 2.0 * ts.edge_length);
    RewriteRules rules = rewrite_rules(ts);
    rules.min_area = ts.min_area_ratio * ts.edge_length * ts.edge_length;
    for (Index v = 0; v < one_by_one.vertex_slots(); ++v) {
      if (one_by_one.constrained(VertexId(v))) continue;
      if (!(changed[static_cast<std::size_t>(v)] ? poor_at(one_by_one, v) : poor[static_cast<std::size_t>(v)] != 0)) continue;
      if (!smooth_vertex(one_by_one, v, ts.smoothing_weight, rules, &grid, ts.smoothing_min_move).empty()) continue;
      ++moved;
      for (Index f : one_by_one.vertex_faces(VertexId(v))) {
        for (Index w : one_by_one.tri(FaceId(f))) changed[static_cast<std::size_t>(w)] = 1;
      }
    }
  }
  EXPECT_GT(moved, 300);
  for (const int threads : {1, 4}) {
    const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    FoamMesh m = start;
    const TrackerReport r = track(m, ts);
    ASSERT_NO_THROW(m.validate(kFull));
    EXPECT_EQ(r.smoothed, moved) << threads << " threads";
    EXPECT_EQ(r.splits + r.collapses + r.flips, 0);
    ASSERT_EQ(m.vertex_slots(), one_by_one.vertex_slots());
    for (Index v = 0; v < m.vertex_slots(); ++v) {
      ASSERT_EQ(m.position(VertexId(v)), one_by_one.position(VertexId(v))) << "vertex " << v << ", " << threads << " threads";
    }
  }
  // Half-way moves to the centroids: in one pass the poorly shaped triangles are at least a third
  // fewer.
  EXPECT_GT(triangles_with_angle_below(start, 35), 300);
  EXPECT_LT(triangles_with_angle_below(one_by_one, 35), 2 * triangles_with_angle_below(start, 35) / 3);
}

TEST(Smooth, MovesShorterThanTheThresholdAreLeft) {
  // A flat 6 × 6 grid film (spacing 1/6) with one inner vertex pushed along the film: its smoothing
  // move is half the push back. At a threshold of 0.3 % of its shortest edge, a push of 0.1 % of
  // the spacing is left alone (a move of 0.05 %) and one of 10 % is made; with none (the default)
  // both are.
  const TrackerSettings defaults;
  const double floor = 0.003;
  const double spacing = 1.0 / 6;
  for (const double push : {0.001, 0.1}) {
    FoamMesh m;
    fixtures::add_sheet(m, 6, 1.0, 0.0, 0, 1);
    const Index v = 3 * 7 + 3;  // the middle vertex
    m.position(VertexId(v)) += Vec3(push * spacing, 0, 0);
    const Vec3 start = m.position(VertexId(v));
    Rewrite r;
    const std::string why = smoothing_move(m, v, defaults.smoothing_weight, r, floor);
    if (push < floor) {
      EXPECT_EQ(why, "move too small");
    } else {
      ASSERT_EQ(why, "");
      EXPECT_NEAR((r.moves[0].second - start).norm(), 0.5 * push * spacing, 1e-12);
    }
    Rewrite all;
    ASSERT_EQ(smoothing_move(m, v, defaults.smoothing_weight, all, defaults.smoothing_min_move), "") << push;
    EXPECT_NEAR((all.moves[0].second - start).norm(), 0.5 * push * spacing, 1e-12);
  }
}
