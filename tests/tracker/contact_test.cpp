// Merging of touching sheets and pinch-off of thin necks, on small hand-built meshes.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <set>

#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "tracker/contact_ops.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"

using namespace plateau;

namespace {

const ValidateOptions kFull{.check_intersections = true};

/// Appends `part` to `into`, moved by `offset`, with its closed region 1 relabelled `label`.
void append(FoamMesh& into, const FoamMesh& part, const Vec3& offset, Label label) {
  const Index base = into.vertex_slots();
  for (VertexId v : part.vertices()) into.add_vertex(part.position(v) + offset);
  for (FaceId f : part.faces()) {
    Tri t = part.tri(f);
    for (Index& v : t) v += base;
    FaceLabels l = part.labels(f);
    if (l.front == 1) l.front = label;
    if (l.back == 1) l.back = label;
    into.add_face(t, l);
  }
}

/// Two unit cubic bubbles (regions 1 and 2) whose facing sides are `gap` apart along x.
FoamMesh two_cubes(int res1, int res2, double gap) {
  FoamMesh m;
  append(m, make_cube_bubble(res1, 1.0).mesh, Vec3(-0.5, 0, 0), 1);
  append(m, make_cube_bubble(res2, 1.0).mesh, Vec3(0.5 + gap, 0, 0), 2);
  m.regions().ensure(2);
  m.regions().set_open(0);
  const auto v = region_volumes(m);
  m.regions().set_closed(1, v[1]);
  m.regions().set_closed(2, v[2]);
  return m;
}

double area_between(const FoamMesh& m, Label a, Label b) {
  double sum = 0;
  for (FaceId f : m.faces()) {
    const FaceLabels l = m.labels(f);
    if ((l.front == a && l.back == b) || (l.front == b && l.back == a)) sum += face_area(m, f);
  }
  return sum;
}

MergeReport merge(FoamMesh& m, double L) {
  TrackerSettings ts;
  ts.edge_length = L;
  ts = resolve_tracker_settings(ts, m);
  FaceGrid grid(m, 2 * L);
  MergeSettings ms;
  ms.merge_distance = ts.merge_distance;
  ms.patch_distance = ts.patch_distance;
  return merge_sheets(m, ms, rewrite_rules(ts), &grid, nullptr);
}

}  // namespace

TEST(Merge, AlignedParallelSheetsOfTwoBubblesBecomeOneWall) {
  const double gap = 0.01;
  FoamMesh m = two_cubes(4, 4, gap);  // L = 0.25, merge distance 0.025
  m.validate(kFull);
  const auto v0 = region_volumes(m);
  const double a0 = total_area(m);
  const MergeReport rep = merge(m, 0.25);
  m.compact();
  EXPECT_EQ(rep.merges, 1);
  m.validate(kFull);
  // The wall is the whole unit contact square; both bubbles meet it along a Plateau border.
  EXPECT_NEAR(area_between(m, 1, 2), 1.0, 1e-12);
  EXPECT_NEAR(area_between(m, 1, 0) + area_between(m, 2, 0), 10.0 + 4 * gap, 1e-12);
  EXPECT_NEAR(a0 - total_area(m), 1.0 - 4 * gap, 1e-12);
  // One bubble keeps its volume exactly; the other gains the squeezed-out layer (1 × gap).
  const auto v1 = region_volumes(m);
  const double d1 = v1[1] - v0[1];
  const double d2 = v1[2] - v0[2];
  EXPECT_NEAR(std::min(std::abs(d1), std::abs(d2)), 0.0, 1e-12);
  EXPECT_NEAR(std::max(d1, d2), gap, 1e-12);
  // Merging again finds nothing: the wall is not a contact.
  EXPECT_EQ(merge(m, 0.25).merges, 0);
}

TEST(Merge, SheetsOfDifferentResolutionAreZippedWithoutCrossing) {
  const double gap = 0.012;
  FoamMesh m = two_cubes(4, 5, gap);
  const double a0 = total_area(m);
  const MergeReport rep = merge(m, 0.25);
  m.compact();
  ASSERT_EQ(rep.merges, 1);
  m.validate(kFull);
  // Whichever square becomes the wall, it is a unit square; the strip joining the rims is
  // between gap and a little more wide (the rims are offset by up to half an edge along them).
  EXPECT_NEAR(area_between(m, 1, 2), 1.0, 1e-12);
  const double strip = total_area(m) - (a0 - 2.0) - 1.0;
  EXPECT_GT(strip, 4 * gap - 1e-12);
  EXPECT_LT(strip, 4 * 0.1);
}

TEST(Merge, SheetsFartherThanTheMergeDistanceStayApart) {
  FoamMesh m = two_cubes(4, 4, 0.03);  // merge distance 0.025
  const double a0 = total_area(m);
  EXPECT_EQ(merge(m, 0.25).merges, 0);
  EXPECT_EQ(total_area(m), a0);
  m.validate(kFull);
}

namespace {

/// An open tube along z (inside region 1, outside 0, both open): constrained hexagonal rings at
/// z = ±1 of radius 1, hexagonal rings at z = ±0.5 of radius `mid`, and a waist of `waist_n`
/// vertices of radius `waist` at z = 0.
FoamMesh tube(double mid, double waist, int waist_n = 3) {
  FoamMesh m;
  std::vector<std::vector<Index>> rings;
  const auto ring = [&](int n, double r, double z, bool pinned, double phase) {
    std::vector<Index> ids;
    for (int k = 0; k < n; ++k) {
      const double t = 2 * std::numbers::pi * (k + phase) / n;
      ids.push_back(m.add_vertex(Vec3(r * std::cos(t), r * std::sin(t), z), Vec3::Zero(), pinned).idx);
    }
    rings.push_back(ids);
  };
  ring(6, 1.0, -1, true, 0);
  ring(6, mid, -0.5, false, 0.5);
  ring(waist_n, waist, 0, false, 0);
  ring(6, mid, 0.5, false, 0.5);
  ring(6, 1.0, 1, true, 0);
  // Bands between consecutive rings, wound so the normal points out of the tube (into region 0).
  const auto band = [&](const std::vector<Index>& lo, const std::vector<Index>& hi) {
    // Merge the two rings by angle into a strip of triangles.
    const auto angle = [&](Index v) {
      const Vec3& p = m.position(VertexId(v));
      double a = std::atan2(p.y(), p.x());
      return a < 0 ? a + 2 * std::numbers::pi : a;
    };
    std::size_t i = 0, j = 0;
    const std::size_t n = lo.size(), k = hi.size();
    while (i < n || j < k) {
      const double ai = i < n ? angle(lo[(i + 1) % n]) + (i + 1 == n ? 2 * std::numbers::pi : 0) : 1e9;
      const double aj = j < k ? angle(hi[(j + 1) % k]) + (j + 1 == k ? 2 * std::numbers::pi : 0) : 1e9;
      if (ai <= aj) {
        m.add_face({lo[i % n], lo[(i + 1) % n], hi[j % k]}, {0, 1});
        ++i;
      } else {
        m.add_face({lo[i % n], hi[(j + 1) % k], hi[j % k]}, {0, 1});
        ++j;
      }
    }
  };
  for (std::size_t r = 0; r + 1 < rings.size(); ++r) band(rings[r], rings[r + 1]);
  m.regions().ensure(1);
  m.regions().set_open(0);
  m.regions().set_open(1);
  return m;
}

std::size_t component_count(const FoamMesh& m) {
  std::vector<int> comp(m.face_slots(), -1);
  int count = 0;
  for (FaceId f : m.faces()) {
    if (comp[f.idx] >= 0) continue;
    std::vector<Index> stack = {f.idx};
    comp[f.idx] = count;
    while (!stack.empty()) {
      const Tri t = m.tri(FaceId(stack.back()));
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        for (FaceId g : m.edge_faces(VertexId(t[k]), VertexId(t[(k + 1) % 3]))) {
          if (comp[g.idx] < 0) {
            comp[g.idx] = count;
            stack.push_back(g.idx);
          }
        }
      }
    }
    ++count;
  }
  return static_cast<std::size_t>(count);
}

PinchReport pinch(FoamMesh& m, double cut_length) {
  TrackerSettings ts;
  ts.edge_length = 0.5;
  ts = resolve_tracker_settings(ts, m);
  FaceGrid grid(m, 1.0);
  PinchSettings ps;
  ps.cut_length = cut_length;
  ps.min_side_faces = 12;
  return pinch_necks(m, ps, rewrite_rules(ts), &grid, nullptr);
}

}  // namespace

TEST(Pinch, ThinWaistOfThreeEdgesIsCutIntoTwoFilmsEndingInTips) {
  FoamMesh m = tube(0.5, 0.05);
  m.validate(kFull);
  ASSERT_EQ(component_count(m), 1u);
  const Index faces0 = m.num_faces();
  const PinchReport rep = pinch(m, 0.5);  // waist perimeter 3·√3·0.05 ≈ 0.26
  m.compact();
  EXPECT_EQ(rep.pinches, 1);
  m.validate(kFull);
  EXPECT_EQ(component_count(m), 2u);
  EXPECT_EQ(m.num_faces(), faces0 - 6);  // each side loses its three faces on a waist edge
  EXPECT_EQ(m.num_vertices(), 6 + 6 + 2 + 6 + 6);  // the waist became two tips
  // The two halves end on opposite sides of the old waist plane.
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    double z = 0;
    for (Index v : t) z += m.position(VertexId(v)).z();
    EXPECT_GT(std::abs(z), 0.0);
  }
}

TEST(Pinch, WaistOfFourEdgesIsCutToo) {
  FoamMesh m = tube(0.5, 0.05, 4);
  const Index faces0 = m.num_faces();
  EXPECT_EQ(pinch(m, 0.5).pinches, 1);  // perimeter 4·√2·0.05 ≈ 0.28
  m.compact();
  m.validate(kFull);
  EXPECT_EQ(component_count(m), 2u);
  EXPECT_EQ(m.num_faces(), faces0 - 8);
}

TEST(Pinch, WaistLongerThanTheCutLengthIsKept) {
  FoamMesh m = tube(0.5, 0.05);
  EXPECT_EQ(pinch(m, 0.2).pinches, 0);
  EXPECT_EQ(component_count(m), 1u);
}

TEST(Pinch, LinkOfAValenceThreeVertexIsNotANeck) {
  // A flat fan: vertex 0 with three neighbours, inside a larger triangle; the 3-cycle of its
  // neighbours is short but cuts off only three faces.
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0));
  for (int k = 0; k < 3; ++k) {
    const double t = 2 * std::numbers::pi * k / 3;
    m.add_vertex(Vec3(0.05 * std::cos(t), 0.05 * std::sin(t), 0));
  }
  for (int k = 0; k < 3; ++k) {
    const double t = 2 * std::numbers::pi * (k + 0.5) / 3;
    m.add_vertex(Vec3(std::cos(t), std::sin(t), 0), Vec3::Zero(), true);
  }
  for (int k = 0; k < 3; ++k) {
    const Index a = 1 + k, b = 1 + (k + 1) % 3, o = 4 + k;
    m.add_face({0, a, b}, {1, 0});
    m.add_face({a, o, b}, {1, 0});
    m.add_face({o, 4 + (k + 1) % 3, b}, {1, 0});
  }
  m.regions().ensure(1);
  m.regions().set_open(1);
  m.validate(kFull);
  EXPECT_EQ(pinch(m, 0.5).pinches, 0);
}
