// The displacement limiter and the exact freeze fallback: adversarial moves that would make films
// cross are shortened (or undone) so that no two triangles ever intersect.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "plateau/flow.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"

using namespace plateau;

namespace {

/// A flat n×n grid film of side `size` at height z (labels lo|hi), corners at (x0, y0).
void add_sheet(FoamMesh& m, int n, double size, double z, Label lo, Label hi, double x0 = 0, double y0 = 0) {
  const Index base = m.vertex_slots();
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const bool edge = i == 0 || j == 0 || i == n || j == n;
      m.add_vertex(Vec3(x0 + size * i / n, y0 + size * j / n, z), Vec3::Zero(), edge);
    }
  }
  const auto id = [&](int i, int j) { return base + j * (n + 1) + i; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.add_face({id(i, j), id(i + 1, j), id(i + 1, j + 1)}, {hi, lo});
      m.add_face({id(i, j), id(i + 1, j + 1), id(i, j + 1)}, {hi, lo});
    }
  }
}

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
  add_sheet(m, 6, 1.0, 0.0, 0, 1);
  const Index upper = m.vertex_slots();
  add_sheet(m, 6, 1.0, gap, 2, 3, 0, 0);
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
  add_sheet(m, 4, 1.0, 0.0, 0, 1);
  const Index upper = m.vertex_slots();
  add_sheet(m, 4, 1.0, 0.5, 2, 3);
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
  add_sheet(m, 2, 1.0, 0.0, 0, 1);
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
