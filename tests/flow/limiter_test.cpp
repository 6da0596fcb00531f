// The displacement limiter and the exact freeze fallback: adversarial moves that would make films
// cross are shortened (or undone) so that no two triangles ever intersect.
#include <gtest/gtest.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <cmath>
#include <numbers>
#include <random>

#include "fixtures.hpp"
#include "flow/limiter_detail.hpp"
#include "plateau/flow.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"

using namespace plateau;

namespace {

std::vector<Vec3> snapshot(const FoamMesh& m) { return {m.positions().begin(), m.positions().end()}; }

bool crosses(const FoamMesh& m) {
  return !find_intersecting_pairs(m.positions(), m.triangles(), m.face_alive()).empty();
}

/// Smallest distance between a vertex of faces [0, split) and the plane z of the other sheet.
double min_gap(const FoamMesh& m, Index first_upper_vertex, double lower_z) {
  double g = std::numeric_limits<double>::infinity();
  for (Index v = first_upper_vertex; v < m.vertex_slots(); ++v) g = std::min(g, m.position(VertexId(v)).z() - lower_z);
  return g;
}

}  // namespace

TEST(Limiter, SheetsDrivenTogetherAtTenTimesTheirGapNeverCross) {
  // Lower sheet fixed at z = 0; the upper sheet's free vertices are driven down by ten times the
  // gap per step, for several steps.
  const double gap = 0.01;
  const double delta = 1e-4;
  FoamMesh m;
  fixtures::add_sheet(m, 6, 1.0, 0.0, 0, 1);
  const Index upper = m.vertex_slots();
  fixtures::add_sheet(m, 6, 1.0, gap, 2, 3, 0, 0);
  double previous_gap = gap;
  for (int step = 0; step < 5; ++step) {
    const std::vector<Vec3> before = snapshot(m);
    for (Index v = upper; v < m.vertex_slots(); ++v) {
      if (!m.constrained(VertexId(v))) m.position(VertexId(v)).z() -= 10 * gap;
    }
    ASSERT_TRUE(crosses(m));  // unlimited, the move would cross
    const LimiterReport rep = limit_displacements(m, before, delta, 0.01);
    EXPECT_GT(rep.limited, 0);
    EXPECT_FALSE(crosses(m));
    // The free vertices stop short of the lower sheet by at least δ.
    const double g = min_gap(m, upper, 0.0);
    EXPECT_GE(g, delta * (1 - 1e-9));
    EXPECT_LE(g, previous_gap + 1e-15);
    previous_gap = g;
    // Velocity follows the actual displacement.
    for (Index v = upper; v < m.vertex_slots(); ++v) {
      const Vec3 d = m.position(VertexId(v)) - before[v];
      if (!m.constrained(VertexId(v))) {
        EXPECT_NEAR((m.velocity(VertexId(v)) - d / 0.01).norm(), 0.0, 1e-9);
      }
    }
  }
}

TEST(Limiter, CoherentMotionFarFromOtherSheetsIsUntouched) {
  // A sheet translated as a whole, far from the other: no pair is close, nothing changes.
  FoamMesh m;
  fixtures::add_sheet(m, 4, 1.0, 0.0, 0, 1);
  const Index upper = m.vertex_slots();
  fixtures::add_sheet(m, 4, 1.0, 0.5, 2, 3);
  const std::vector<Vec3> before = snapshot(m);
  for (Index v = upper; v < m.vertex_slots(); ++v) m.position(VertexId(v)).x() += 0.3;
  const std::vector<Vec3> proposed = snapshot(m);
  const LimiterReport rep = limit_displacements(m, before, 1e-3, 0.01);
  EXPECT_EQ(rep.limited, 0);
  for (Index v = 0; v < m.vertex_slots(); ++v) EXPECT_EQ(m.position(VertexId(v)), proposed[v]);
}

TEST(Limiter, VertexSweptEdgeOnPastAFaceIsStopped) {
  // A free vertex of a small triangle lying in the plane of a big triangle, moving in that plane
  // straight through it (edge-on): the closing is along the plane, not across it.
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, 1, 0), Vec3::Zero(), true);
  m.add_face({0, 1, 2}, {1, 0});
  const Index p = m.add_vertex(Vec3(1.0, 1.0, 0)).idx;  // outside the triangle, beyond its hypotenuse
  m.add_vertex(Vec3(2, 2, 0.5), Vec3::Zero(), true);
  m.add_vertex(Vec3(2, 2, -0.5), Vec3::Zero(), true);
  m.add_face({p, p + 1, p + 2}, {3, 2});
  const std::vector<Vec3> before = snapshot(m);
  m.position(VertexId(p)) = Vec3(0.1, 0.1, 0);  // inside the big triangle: the small one now crosses it
  ASSERT_TRUE(crosses(m));
  const double delta = 1e-3;
  limit_displacements(m, before, delta, 1.0);
  EXPECT_FALSE(crosses(m));
  // It stops at least δ before the hypotenuse x + y = 1.
  const Vec3& q = m.position(VertexId(p));
  EXPECT_GE((q.x() + q.y() - 1) / std::sqrt(2.0), delta * (1 - 1e-9));
}

TEST(Limiter, ThinWedgeAtASharedEdgeDoesNotFold) {
  // Two films hinged on a shared edge at 2 degrees; the free far vertex of one swings through
  // the other.
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, 1, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1, 0.5, 0), Vec3::Zero(), true);
  const double a = 2 * std::numbers::pi / 180;
  const Index p = m.add_vertex(Vec3(std::cos(a), 0.5, std::sin(a))).idx;
  m.add_face({0, 1, 2}, {1, 0});
  m.add_face({0, 1, p}, {2, 1});
  const std::vector<Vec3> before = snapshot(m);
  // (A fold through a shared edge is invisible to a triangle-pair test: check the side instead.)
  m.position(VertexId(p)) = Vec3(std::cos(a), 0.5, -std::sin(a));
  const double delta = 1e-4;
  const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
  EXPECT_EQ(rep.limited, 1);
  EXPECT_GE(m.position(VertexId(p)).z(), delta * (1 - 1e-9));
}

TEST(Limiter, ScriptedMotionThatAloneClosesTheGapIsReportedAndFrozenFreeVerticesStay) {
  // A constrained vertex driven into another film: the limiter cannot shorten it, so it reports
  // the pair; the exact fallback then undoes every move of the crossing triangles.
  FoamMesh m;
  fixtures::add_sheet(m, 2, 1.0, 0.0, 0, 1);
  const Index p = m.add_vertex(Vec3(0.4, 0.4, 0.05), Vec3::Zero(), true).idx;
  m.add_vertex(Vec3(0.6, 0.4, 0.3), Vec3::Zero(), true);
  m.add_vertex(Vec3(0.4, 0.6, 0.3), Vec3::Zero(), true);
  m.add_face({p, p + 1, p + 2}, {3, 2});
  const std::vector<Vec3> before = snapshot(m);
  m.position(VertexId(p)).z() = -0.05;
  const LimiterReport rep = limit_displacements(m, before, 1e-3, 1.0);
  EXPECT_GT(rep.unresolved, 0);
  EXPECT_TRUE(crosses(m));
  EXPECT_GT(freeze_crossings(m, before), 0);
  EXPECT_FALSE(crosses(m));
  EXPECT_EQ(m.position(VertexId(p)), before[p]);
}

TEST(Limiter, FlowOfTwoBubblesFlungTogetherNeverCrosses) {
  // Two cubic bubbles a small gap apart with velocities that would carry them through each other
  // within a step; every step must stay free of crossings (exact check after each).
  FoamMesh m;
  const GeneratedScene a = make_cube_bubble(4, 1.0);
  const GeneratedScene b = make_cube_bubble(4, 1.0);
  for (VertexId v : a.mesh.vertices()) m.add_vertex(a.mesh.position(v) - Vec3(0.51, 0, 0), Vec3(20, 0, 0));
  const Index base = m.vertex_slots();
  for (VertexId v : b.mesh.vertices()) m.add_vertex(b.mesh.position(v) + Vec3(0.51, 0, 0), Vec3(-20, 0, 0));
  for (FaceId f : a.mesh.faces()) m.add_face(a.mesh.tri(f), a.mesh.labels(f));
  for (FaceId f : b.mesh.faces()) {
    Tri t = b.mesh.tri(f);
    for (Index& v : t) v += base;
    FaceLabels l = b.mesh.labels(f);
    if (l.front == 1) l.front = 2;
    if (l.back == 1) l.back = 2;
    m.add_face(t, l);
  }
  m.regions().ensure(2);
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  m.regions().set_closed(1, vol[1]);
  m.regions().set_closed(2, vol[2]);
  FlowSettings s;
  s.dt = 0.002;  // 20 × 0.002 = 0.04 per step against a gap of 0.02
  Index limited = 0;
  for (int step = 0; step < 10; ++step) {
    const StepReport rep = flow_step(m, s);
    limited += rep.limited;
    ASSERT_FALSE(crosses(m)) << "step " << step;
  }
  EXPECT_GT(limited, 0);
  m.validate({.check_intersections = true});
}

// ---- the guarantee, checked pair by pair --------------------------------------------------------

namespace {

double segment_point_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

/// Distance from p to triangle abc: to its plane when p projects inside, else to the nearest side.
double tri_point_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  if (n.squaredNorm() > 0) {
    const Vec3 q = p - n * (p - a).dot(n) / n.squaredNorm();
    const bool inside = (b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 &&
                        (a - c).cross(q - c).dot(n) >= 0;
    if (inside) return (p - q).norm();
  }
  return std::min(
      {segment_point_distance(p, a, b), segment_point_distance(p, b, c), segment_point_distance(p, c, a)});
}

/// Distance between segments pq and rs: the endpoints against the other segment, or the closest
/// points of the carrying lines when both lie inside.
double seg_seg_distance(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& s) {
  double d = std::min({segment_point_distance(p, r, s), segment_point_distance(q, r, s),
                       segment_point_distance(r, p, q), segment_point_distance(s, p, q)});
  const Vec3 u = q - p;
  const Vec3 v = s - r;
  const Vec3 w = p - r;
  const double a = u.dot(u), b = u.dot(v), c = v.dot(v), e = u.dot(w), f = v.dot(w);
  const double den = a * c - b * b;
  if (den > 1e-14 * a * c) {
    const double sp = (b * f - c * e) / den;
    const double tp = (a * f - b * e) / den;
    if (sp > 0 && sp < 1 && tp > 0 && tp < 1) d = std::min(d, (p + sp * u - r - tp * v).norm());
  }
  return d;
}

/// Counts the point-triangle and edge-edge pairs sharing no vertex that the move from `before`
/// to the mesh's positions could bring within δ and that the limiter let through: the closing
/// bound reaches the gap less δ, their swept boxes grown by δ/2 meet, and a free vertex of theirs
/// still moves. Every pair is tested (no culling), and the count of pairs whose closing bound
/// comes within a factor of two of the allowance is returned in `near`.
int unguarded_pairs(const FoamMesh& m, const std::vector<Vec3>& before, double delta, int* near) {
  std::vector<std::array<Index, 2>> edges;
  for (const FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) {
      edges.push_back({std::min(t[k], t[(k + 1) % 3]), std::max(t[k], t[(k + 1) % 3])});
    }
  }
  std::sort(edges.begin(), edges.end());
  edges.erase(std::unique(edges.begin(), edges.end()), edges.end());
  const auto disp = [&](Index v) -> Vec3 { return m.position(VertexId(v)) - before[v]; };
  const auto box = [&](std::initializer_list<Index> vs) {
    Vec3 lo = before[*vs.begin()], hi = lo;
    for (const Index v : vs) {
      for (const Vec3& x : {before[v], m.position(VertexId(v))}) {
        lo = lo.cwiseMin(x);
        hi = hi.cwiseMax(x);
      }
    }
    return std::pair<Vec3, Vec3>(lo.array() - delta / 2, hi.array() + delta / 2);
  };
  int bad = 0;
  *near = 0;
  const auto check = [&](std::initializer_list<Index> mine, std::initializer_list<Index> theirs, double gap) {
    double rel = 0, own = 0, other = 0;
    for (const Index p : mine) {
      own = std::max(own, disp(p).norm());
      for (const Index q : theirs) rel = std::max(rel, (disp(p) - disp(q)).norm());
    }
    for (const Index q : theirs) other = std::max(other, disp(q).norm());
    const double bound = std::min(rel, own + other);
    if (bound > 0.5 * (gap - delta)) ++*near;
    if (bound < gap - delta + 1e-12) return;
    const auto [alo, ahi] = box(mine);
    const auto [blo, bhi] = box(theirs);
    if ((alo.array() > bhi.array()).any() || (blo.array() > ahi.array()).any()) return;
    bool moving = false;
    for (const auto& side : {mine, theirs}) {
      for (const Index v : side) moving = moving || (!m.constrained(VertexId(v)) && disp(v).norm() > 0);
    }
    if (moving) ++bad;
  };
  for (Index p = 0; p < m.vertex_slots(); ++p) {
    for (const FaceId f : m.faces()) {
      const Tri& t = m.tri(f);
      if (t[0] == p || t[1] == p || t[2] == p) continue;
      check({p}, {t[0], t[1], t[2]}, tri_point_distance(before[p], before[t[0]], before[t[1]], before[t[2]]));
    }
  }
  for (std::size_t i = 0; i < edges.size(); ++i) {
    for (std::size_t j = i + 1; j < edges.size(); ++j) {
      const auto& e = edges[i];
      const auto& g = edges[j];
      if (e[0] == g[0] || e[0] == g[1] || e[1] == g[0] || e[1] == g[1]) continue;
      check({e[0], e[1]}, {g[0], g[1]},
            seg_seg_distance(before[e[0]], before[e[1]], before[g[0]], before[g[1]]));
    }
  }
  return bad;
}

/// Moves every free vertex by a random vector of length up to `scale`.
void jiggle(FoamMesh& m, std::mt19937& rng, double scale) {
  std::normal_distribution<double> dir(0.0, 1.0);
  std::uniform_real_distribution<double> len(0.0, 1.0);
  for (Index v = 0; v < m.vertex_slots(); ++v) {
    if (m.constrained(VertexId(v))) continue;
    const Vec3 d(dir(rng), dir(rng), dir(rng));
    m.position(VertexId(v)) += scale * len(rng) * d.normalized();
  }
}

}  // namespace

namespace {

/// Pairs of triangles sharing an edge, opening from under a degree to flat, with corners over the
/// hinge or beyond either end of it (obtuse angles), each far from the others, all shifted by
/// `shift`. The far corners move by a fifth to twice the hinge's smallest non-sharing distance, so
/// that pairs sit on both sides of the limit. Every non-sharing pair is then checked without
/// culling; returns how many vertices were limited and how many pairs came near.
std::pair<int, int> check_hinges(const Vec3& shift) {
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> dir(0.0, 1.0);
  const double delta = 1e-4;
  int limited = 0;
  int near = 0;
  for (int trial = 0; trial < 30; ++trial) {
    FoamMesh m;
    std::vector<double> reach;
    for (int k = 0; k < 50; ++k) {
      const Vec3 o = shift + Vec3(10.0 * k, 10.0 * trial, 0);
      const double len = 0.5 + unit(rng);
      const double phi = (0.5 + 179.5 * std::pow(unit(rng), 2)) * std::numbers::pi / 180;
      const double sc = len * (3 * unit(rng) - 1), hc = 0.02 + unit(rng);
      const double sd = len * (3 * unit(rng) - 1), hd = 0.02 + unit(rng);
      const Vec3 pa = o, pb = o + Vec3(len, 0, 0), pc = o + Vec3(sc, hc, 0);
      const Vec3 pd = o + Vec3(sd, hd * std::cos(phi), hd * std::sin(phi));
      const Index a = m.add_vertex(pa).idx;
      const Index b = m.add_vertex(pb).idx;
      m.add_vertex(pc);
      m.add_vertex(pd);
      m.add_face({a, b, a + 2}, {1, 0});
      m.add_face({a, b, a + 3}, {2, 1});
      reach.push_back(std::min({tri_point_distance(pc, pa, pb, pd), tri_point_distance(pd, pa, pb, pc),
                                seg_seg_distance(pb, pc, pa, pd), seg_seg_distance(pa, pc, pb, pd)}));
    }
    const std::vector<Vec3> before = snapshot(m);
    for (Index v = 0; v < m.vertex_slots(); ++v) {
      const double scale = (v % 4 < 2 ? 0.3 * unit(rng) : 0.2 + 1.8 * unit(rng)) * reach[v / 4];
      m.position(VertexId(v)) += scale * Vec3(dir(rng), dir(rng), dir(rng)).normalized();
    }
    const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
    limited += rep.limited;
    int n = 0;
    EXPECT_EQ(unguarded_pairs(m, before, delta, &n), 0) << "trial " << trial;
    near += n;
  }
  return {limited, near};
}

}  // namespace

TEST(Limiter, HingesOfEveryOpeningAngleKeepTheClearance) {
  const auto [limited, near] = check_hinges(Vec3::Zero());
  EXPECT_GT(limited, 100);
  EXPECT_GT(near, 100);
}

TEST(Limiter, HingesFarFromTheOriginKeepTheClearance) {
  // The limiter keeps its per-triangle bounds in floats: here rounding a coordinate to a float
  // moves it by up to 2^-24 * 2^17 ~ 0.008, eighty times the clearance and a fifth of the smallest
  // heights, so only bounds taken from the safe side keep every pair apart.
  const auto [limited, near] = check_hinges(Vec3(1e5, 1e5, 1e5));
  EXPECT_GT(limited, 100);
  EXPECT_GT(near, 100);
}

TEST(Limiter, FansFoldedOverThemselvesKeepTheClearance) {
  // Triangles around one vertex, sharing only it with all but their neighbours: fans turning
  // through up to three half-turns (so that they fold over themselves) with corners at random
  // heights, moved by up to half their size.
  std::mt19937 rng(22);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double delta = 1e-4;
  int limited = 0;
  int near = 0;
  for (int trial = 0; trial < 8; ++trial) {
    FoamMesh m;
    for (int k = 0; k < 30; ++k) {
      const Vec3 o(10.0 * k, 10.0 * trial, 0);
      const int n = 3 + static_cast<int>(unit(rng) * 6);
      const double turn = (0.8 + 2.2 * unit(rng)) * std::numbers::pi;
      const Index a = m.add_vertex(o).idx;
      std::vector<Index> rim;
      for (int i = 0; i <= n; ++i) {
        const double t = turn * (i + 0.3 * (unit(rng) - 0.5)) / n;
        const double r = 0.5 + unit(rng);
        rim.push_back(m.add_vertex(o + Vec3(r * std::cos(t), r * std::sin(t), 0.4 * (unit(rng) - 0.5))).idx);
      }
      for (int i = 0; i < n; ++i) m.add_face({a, rim[i], rim[i + 1]}, {i + 1, i});
    }
    const std::vector<Vec3> before = snapshot(m);
    jiggle(m, rng, 0.5 * (trial + 1) / 8.0);
    const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
    limited += rep.limited;
    int n = 0;
    EXPECT_EQ(unguarded_pairs(m, before, delta, &n), 0) << "trial " << trial;
    near += n;
  }
  EXPECT_GT(limited, 20);
  EXPECT_GT(near, 100);
}

TEST(Limiter, RoughSheetsFacingEachOtherKeepTheClearance) {
  // A coarse and a fine crumpled sheet a little apart (no shared vertex anywhere), every vertex
  // moving at random by up to about the gap: pairs between big and small triangles of the two
  // sheets and within each crumpled sheet.
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> unit(-0.5, 0.5);
  const double delta = 1e-4;
  int limited = 0;
  int near = 0;
  for (int trial = 0; trial < 8; ++trial) {
    FoamMesh m;
    fixtures::add_sheet(m, 10, 1.0, 0.0, 0, 1);
    fixtures::add_sheet(m, 3, 1.0, 0.05, 2, 3, 0.03, 0.02);
    for (Index v = 0; v < m.vertex_slots(); ++v) {
      m.set_constrained(VertexId(v), false);
      m.position(VertexId(v)) += Vec3(0.05 * unit(rng), 0.05 * unit(rng), 0.03 * unit(rng));
    }
    const std::vector<Vec3> before = snapshot(m);
    jiggle(m, rng, 0.01 * (trial + 1));
    const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
    limited += rep.limited;
    int n = 0;
    EXPECT_EQ(unguarded_pairs(m, before, delta, &n), 0) << "trial " << trial;
    near += n;
  }
  EXPECT_GT(limited, 20);
  EXPECT_GT(near, 100);
}

TEST(Limiter, StripStoppedAtItsFrontKeepsItsRearClearOfIt) {
  // A strip sliding along itself by one and a half triangle sizes into a wall: the front
  // vertices are stopped, so the rear ones, still moving, now close in on the front triangles
  // (which share a vertex with theirs). The pairs around the stopped vertices must be judged by
  // the shortened moves, not the uniform ones they had before.
  FoamMesh m;
  const int n = 6;
  for (int i = 0; i <= n; ++i) {
    m.add_vertex(Vec3(i, 0, 0));
    m.add_vertex(Vec3(i, 1, 0.1 * i));
  }
  for (int i = 0; i < n; ++i) {
    m.add_face({2 * i, 2 * i + 2, 2 * i + 3}, {1, 0});
    m.add_face({2 * i, 2 * i + 3, 2 * i + 1}, {1, 0});
  }
  const Index w = m.vertex_slots();
  m.add_vertex(Vec3(n + 0.3, -5, -5), Vec3::Zero(), true);
  m.add_vertex(Vec3(n + 0.3, 5, -5), Vec3::Zero(), true);
  m.add_vertex(Vec3(n + 0.3, 0, 5), Vec3::Zero(), true);
  m.add_face({w, w + 1, w + 2}, {3, 2});
  const std::vector<Vec3> before = snapshot(m);
  for (Index v = 0; v < w; ++v) m.position(VertexId(v)).x() += 1.5;
  const double delta = 1e-4;
  const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
  EXPECT_GT(rep.limited, 4);
  EXPECT_FALSE(crosses(m));
  int near = 0;
  EXPECT_EQ(unguarded_pairs(m, before, delta, &near), 0);
}

TEST(Limiter, CornerPushedThroughATriangleThatSharesOnlyAVertexIsStopped) {
  // Triangles abc and ade share only a; b hangs just above ade and is pushed down through it.
  FoamMesh m;
  const Index a = m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true).idx;
  const Index d = m.add_vertex(Vec3(1, -0.5, 0), Vec3::Zero(), true).idx;
  const Index e = m.add_vertex(Vec3(1, 0.5, 0), Vec3::Zero(), true).idx;
  const Index b = m.add_vertex(Vec3(0.7, 0, 0.02)).idx;
  const Index c = m.add_vertex(Vec3(0.2, 0.8, 0.5), Vec3::Zero(), true).idx;
  m.add_face({a, d, e}, {1, 0});
  m.add_face({a, b, c}, {2, 1});
  const std::vector<Vec3> before = snapshot(m);
  m.position(VertexId(b)).z() = -0.02;
  ASSERT_TRUE(crosses(m));
  const double delta = 1e-4;
  const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
  EXPECT_EQ(rep.limited, 1);
  EXPECT_FALSE(crosses(m));
  EXPECT_GE(m.position(VertexId(b)).z(), delta * (1 - 1e-9));
}

TEST(Limiter, EdgeSweptAcrossTheOppositeEdgeOfAHingeIsStopped) {
  // Triangles abc and abd share ab; c lies beyond a (not over abd), so only the edge bc can
  // reach abd: lowering c swings bc down through the edge ad while c itself stays away from abd.
  FoamMesh m;
  const Index a = m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true).idx;
  const Index b = m.add_vertex(Vec3(1, 0, 0), Vec3::Zero(), true).idx;
  const Index dd = m.add_vertex(Vec3(0, 1, 0), Vec3::Zero(), true).idx;
  const Index c = m.add_vertex(Vec3(-0.5, 0.5, 0.3)).idx;
  m.add_face({a, b, dd}, {1, 0});
  m.add_face({a, b, c}, {2, 1});
  const std::vector<Vec3> before = snapshot(m);
  m.position(VertexId(c)).z() = -0.05;
  const double delta = 1e-4;
  const LimiterReport rep = limit_displacements(m, before, delta, 1.0);
  EXPECT_EQ(rep.limited, 1);
  // Where bc passes over x = 0 (the line of ad), it stays above the plane of abd.
  const Vec3& q = m.position(VertexId(c));
  const double t = 1.0 / (1.0 - q.x());  // fraction of the way from b to c at x = 0
  EXPECT_GT(t * q.z(), delta * (1 - 1e-9));
  int near = 0;
  EXPECT_EQ(unguarded_pairs(m, before, delta, &near), 0);
}

TEST(Limiter, ResultDoesNotDependOnTheThreadCount) {
  std::mt19937 rng(24);
  FoamMesh start;
  fixtures::add_sheet(start, 10, 1.0, 0.0, 0, 1);
  fixtures::add_sheet(start, 10, 1.0, 0.02, 2, 3, 0.01, 0.01);
  for (Index v = 0; v < start.vertex_slots(); ++v) start.set_constrained(VertexId(v), false);
  const std::vector<Vec3> before = snapshot(start);
  jiggle(start, rng, 0.05);
  std::vector<Vec3> result[2];
  LimiterReport rep[2];
  for (int k = 0; k < 2; ++k) {
    const tbb::global_control threads(tbb::global_control::max_allowed_parallelism, k == 0 ? 1 : 4);
    FoamMesh m = start;
    rep[k] = limit_displacements(m, before, 1e-4, 1.0);
    result[k] = snapshot(m);
  }
  EXPECT_GT(rep[0].limited, 10);
  EXPECT_EQ(rep[0].limited, rep[1].limited);
  EXPECT_EQ(rep[0].candidates, rep[1].candidates);
  EXPECT_EQ(result[0], result[1]);
}

// ---- the star test: one bound for every pair of faces around a vertex sharing only it ----------

namespace {

/// A closed fan of k faces around a vertex at `o` (the first vertex), the rim at jittered angles
/// (swapped out of order when `fold`), random radii and heights (curved by `bend`), some faces
/// listed against the fan's sense.
FoamMesh random_star(std::mt19937& rng, const Vec3& o, int k, double bend, bool fold) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  FoamMesh m;
  const Index a = m.add_vertex(o).idx;
  std::vector<double> angle(static_cast<std::size_t>(k));
  for (int i = 0; i < k; ++i) angle[static_cast<std::size_t>(i)] = 2 * std::numbers::pi * (i + 0.9 * (unit(rng) - 0.5)) / k;
  if (fold) std::swap(angle[0], angle[2]);
  for (int i = 0; i < k; ++i) {
    const double r = 0.3 + 1.2 * unit(rng);
    const double t = angle[static_cast<std::size_t>(i)];
    const double z = bend * r * r * (unit(rng) - 0.3) + 0.05 * (unit(rng) - 0.5);
    m.add_vertex(o + Vec3(r * std::cos(t), r * std::sin(t), z));
  }
  for (int i = 0; i < k; ++i) {
    const Index b = a + 1 + i;
    const Index c = a + 1 + (i + 1) % k;
    if (unit(rng) < 0.3) {
      m.add_face({a, c, b}, {0, 1});
    } else {
      m.add_face({a, b, c}, {1, 0});
    }
  }
  return m;
}

/// Pairs of faces around vertex a sharing only it or an edge through it, in which some
/// point-triangle or edge-edge pair sharing no vertex could come within delta: the largest difference of its corners'
/// displacements reaches its gap less delta (the limiter's own closing bound, never larger).
int closable_pairs(const FoamMesh& m, Index a, const std::vector<Vec3>& d, double delta) {
  const auto faces = m.vertex_faces(VertexId(a));
  const auto pos = m.positions();
  const auto closes = [&](std::initializer_list<Index> mine, std::initializer_list<Index> theirs, double gap) {
    double rel = 0, own = 0, other = 0;
    for (const Index p : mine) {
      own = std::max(own, d[p].norm());
      for (const Index q : theirs) rel = std::max(rel, (d[p] - d[q]).norm());
    }
    for (const Index q : theirs) other = std::max(other, d[q].norm());
    return std::min(rel, own + other) >= gap - delta;
  };
  int count = 0;
  for (std::size_t i = 0; i < faces.size(); ++i) {
    for (std::size_t j = i + 1; j < faces.size(); ++j) {
      const Tri& f = m.tri(FaceId(faces[i]));
      const Tri& g = m.tri(FaceId(faces[j]));
      int shared = 0;
      for (const Index u : f) shared += std::count(g.begin(), g.end(), u) > 0 ? 1 : 0;
      if (shared != 1 && shared != 2) continue;
      bool any = false;
      for (int side = 0; side < 2; ++side) {
        const Tri& s = side == 0 ? f : g;
        const Tri& t = side == 0 ? g : f;
        for (const Index p : s) {
          if (std::count(t.begin(), t.end(), p) > 0) continue;
          any = any || closes({p}, {t[0], t[1], t[2]}, tri_point_distance(pos[p], pos[t[0]], pos[t[1]], pos[t[2]]));
        }
      }
      for (int x = 0; x < 3; ++x) {
        for (int y = 0; y < 3; ++y) {
          const Index p0 = f[x], p1 = f[(x + 1) % 3], q0 = g[y], q1 = g[(y + 1) % 3];
          if (p0 == q0 || p0 == q1 || p1 == q0 || p1 == q1) continue;
          any = any || closes({p0, p1}, {q0, q1}, seg_seg_distance(pos[p0], pos[p1], pos[q0], pos[q1]));
        }
      }
      count += any ? 1 : 0;
    }
  }
  return count;
}

}  // namespace

TEST(LimiterStar, ClearStarsHoldNoPairThatCouldClose) {
  // Fans of 4 to 14 faces, flat to strongly curved, near the origin and far from it, their
  // vertices moved by anything from a ten-thousandth of their size to all of it. Wherever the
  // star test answers that every pair sharing only the centre or an edge through it is clear,
  // each such pair is checked primitive by primitive; the test must also clear most fans moved by little and refuse every
  // fan in which some pair could close.
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::normal_distribution<double> dir(0.0, 1.0);
  const double delta = 1e-3;
  int cleared = 0, cleared_small = 0, small = 0, closable = 0, closable_refused = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    const Vec3 o = trial % 4 == 3 ? Vec3(1e5, -2e5, 3e5) : Vec3(0.1, 0.2, 0.3);
    const int k = 4 + static_cast<int>(unit(rng) * 11);
    const double bend = trial % 3 == 0 ? 0.0 : 1.5 * unit(rng);
    const FoamMesh m = random_star(rng, o, k, bend, false);
    const double scale = std::pow(10.0, -4.0 + 4.0 * unit(rng));
    std::vector<Vec3> d(static_cast<std::size_t>(m.vertex_slots()));
    for (Vec3& v : d) v = scale * unit(rng) * Vec3(dir(rng), dir(rng), dir(rng)).normalized();
    const bool clear = detail::star_clears(m.vertex_faces(VertexId(0)), m.triangles(), 0, m.positions(), d, delta);
    const int bad = closable_pairs(m, 0, d, delta);
    if (clear) {
      ++cleared;
      EXPECT_EQ(bad, 0) << "trial " << trial;
    }
    if (bad > 0) {
      ++closable;
      closable_refused += clear ? 0 : 1;
    }
    if (scale < 1e-2 && bend == 0.0) {
      ++small;
      cleared_small += clear ? 1 : 0;
    }
  }
  EXPECT_EQ(closable_refused, closable);
  EXPECT_GT(closable, 300);
  EXPECT_GT(cleared, 1200);
  EXPECT_GT(cleared_small, small * 9 / 10);
}

TEST(LimiterStar, OnlyOneClosedFanAroundTheVertexIsTakenAsAStar) {
  std::mt19937 rng(32);
  const double delta = 1e-3;
  const Vec3 o(0.5, 0.5, 0.5);
  // A fan that is a star, and the same with two rim vertices out of order (a fold).
  {
    const FoamMesh m = random_star(rng, o, 8, 0.0, false);
    const std::vector<Vec3> d(static_cast<std::size_t>(m.vertex_slots()), Vec3::Zero());
    EXPECT_TRUE(detail::star_clears(m.vertex_faces(VertexId(0)), m.triangles(), 0, m.positions(), d, delta));
    const FoamMesh folded = random_star(rng, o, 8, 0.0, true);
    EXPECT_FALSE(detail::star_clears(folded.vertex_faces(VertexId(0)), folded.triangles(), 0, folded.positions(), d, delta));
  }
  // Two flat fans through one vertex, one above the other's plane (an hourglass), and a fan
  // left open (a vertex on a film's border).
  {
    FoamMesh m;
    const Index a = m.add_vertex(o).idx;
    for (int sheet = 0; sheet < 2; ++sheet) {
      const Index first = m.vertex_slots();
      for (int i = 0; i < 6; ++i) {
        const double t = 2 * std::numbers::pi * i / 6;
        m.add_vertex(o + Vec3(std::cos(t), std::sin(t), sheet == 0 ? 0.3 : -0.3));
      }
      for (int i = 0; i < 6; ++i) m.add_face({a, first + i, first + (i + 1) % 6}, {1, 0});
    }
    const std::vector<Vec3> d(static_cast<std::size_t>(m.vertex_slots()), Vec3::Zero());
    EXPECT_FALSE(detail::star_clears(m.vertex_faces(VertexId(a)), m.triangles(), a, m.positions(), d, delta));
    FoamMesh open;
    const Index c = open.add_vertex(o).idx;
    for (int i = 0; i < 6; ++i) {
      const double t = 1.5 * std::numbers::pi * i / 5;
      open.add_vertex(o + Vec3(std::cos(t), std::sin(t), 0));
    }
    for (int i = 0; i < 5; ++i) open.add_face({c, c + 1 + i, c + 2 + i}, {1, 0});
    EXPECT_FALSE(detail::star_clears(open.vertex_faces(VertexId(c)), open.triangles(), c, open.positions(), d, delta));
  }
}

TEST(LimiterBounds, FloatStepsAreThoseOfNextafter) {
  // The limiter's float bounds step to the next float through its bits: the same floats as
  // std::nextafter, for the special values and a million random bit patterns.
  const auto same = [](float a, float b) {
    return std::bit_cast<std::uint32_t>(a) == std::bit_cast<std::uint32_t>(b) || (std::isnan(a) && std::isnan(b));
  };
  constexpr float kInf = std::numeric_limits<float>::infinity();
  std::vector<float> values = {0.0f, -0.0f, kInf, -kInf, std::numeric_limits<float>::quiet_NaN(),
                               std::numeric_limits<float>::denorm_min(), -std::numeric_limits<float>::denorm_min(),
                               std::numeric_limits<float>::min(), -std::numeric_limits<float>::min(),
                               std::numeric_limits<float>::max(), -std::numeric_limits<float>::max(), 1.0f, -1.0f};
  std::mt19937 rng(33);
  for (int i = 0; i < 1000000; ++i) values.push_back(std::bit_cast<float>(static_cast<std::uint32_t>(rng())));
  int wrong = 0;
  for (const float f : values) {
    wrong += same(detail::float_up(f), std::nextafter(f, kInf)) ? 0 : 1;
    wrong += same(detail::float_down(f), std::nextafter(f, -kInf)) ? 0 : 1;
  }
  EXPECT_EQ(wrong, 0);
}
