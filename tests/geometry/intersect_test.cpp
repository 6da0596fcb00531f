#include "plateau/intersect.hpp"

// GCC 12 reports a false "maybe uninitialized" inside CGAL's exact kernel at some optimisation
// and sanitizer settings.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/intersections.h>
#pragma GCC diagnostic pop
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>
#include <utility>
#include <variant>
#include <vector>

#include "geometry/spatial_grid.hpp"

namespace plateau {
namespace {

using Pairs = std::vector<std::pair<Index, Index>>;

/// Two triangles over six explicit points: a = (0,1,2) unless given, b by indices.
bool tri_pair(const std::vector<Vec3>& pos, const Tri& a, const Tri& b) {
  const bool ab = triangles_intersect(a, b, pos);
  const bool ba = triangles_intersect(b, a, pos);
  EXPECT_EQ(ab, ba) << "triangles_intersect is not symmetric";
  return ab;
}

// ---- no shared vertex ------------------------------------------------------------------------

TEST(TrianglesIntersect, DisjointSeparated) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 1, 1}};
  EXPECT_FALSE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, PiercingCounts) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, -1}, {1, 1, 1}, {2, 1, 1}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, TouchingAtCoincidentVertexCounts) {
  // Different indices at the same position: a contact of the two sets.
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 0, 0}, {2, 0, 1}, {2, 1, 1}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, VertexExactlyOnFaceCounts) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, 0}, {1, 1, 2}, {2, 1, 2}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
  std::vector<Vec3> lifted = pos;
  lifted[3].z() = std::nextafter(0.0, 1.0);  // the smallest possible gap
  EXPECT_FALSE(tri_pair(lifted, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, EdgeOnEdgeCrossing) {
  // b's edge (3,4) crosses a's edge (0,1) at (1,0,0); the planes differ.
  const std::vector<Vec3> pos = {{0, 0, 0},  {2, 0, 0}, {0, 2, 0},
                                 {1, -1, 0}, {1, 1, 0}, {1, 0, -3}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
  // The same crossing with b's edge moved to just miss a's edge.
  std::vector<Vec3> moved = {{0, 0, 0},  {2, 0, 0},    {0, 2, 0},
                             {1, -1, 0}, {1, -0.5, 0}, {1, -1, -3}};
  EXPECT_FALSE(tri_pair(moved, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, CoplanarOverlapAndDisjoint) {
  const std::vector<Vec3> overlap = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0},
                                     {1, 1, 0}, {5, 1, 0}, {1, 5, 0}};
  EXPECT_TRUE(tri_pair(overlap, {0, 1, 2}, {3, 4, 5}));
  const std::vector<Vec3> inside = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0},
                                    {1, 1, 0}, {2, 1, 0}, {1, 2, 0}};
  EXPECT_TRUE(tri_pair(inside, {0, 1, 2}, {3, 4, 5}));
  const std::vector<Vec3> apart = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0},
                                   {3, 3, 0}, {5, 3, 0}, {3, 5, 0}};
  EXPECT_FALSE(tri_pair(apart, {0, 1, 2}, {3, 4, 5}));
  // Coplanar, touching along a piece of edge.
  const std::vector<Vec3> edge = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0},
                                  {1, 0, 0}, {3, 0, 0}, {2, -2, 0}};
  EXPECT_TRUE(tri_pair(edge, {0, 1, 2}, {3, 4, 5}));
}

TEST(TrianglesIntersect, ParallelPlanesDoNotMeet) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {0, 0, 1}, {4, 0, 1}, {0, 4, 1}};
  EXPECT_FALSE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
}

// ---- one shared vertex -----------------------------------------------------------------------

TEST(TrianglesIntersect, SharedVertexFanDoesNotCount) {
  // Two coplanar fan triangles around vertex 0, meeting only there.
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 1, 0}, {-1, 0, 0}};
  EXPECT_FALSE(tri_pair(pos, {0, 1, 2}, {0, 3, 4}));
  // Bow tie: opposite cones.
  const std::vector<Vec3> bow = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}};
  EXPECT_FALSE(tri_pair(bow, {0, 1, 2}, {0, 3, 4}));
  // Corner of a tetrahedron.
  const std::vector<Vec3> tet = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}, {1, 0, 1}};
  EXPECT_FALSE(tri_pair(tet, {0, 1, 2}, {0, 3, 4}));
}

TEST(TrianglesIntersect, SharedVertexEdgesAlongOneLine) {
  // b's edge at 0 runs along a's edge (0,1): they share a segment.
  const std::vector<Vec3> pos = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {1, 0, 0}, {1, -1, 0}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {0, 3, 4}));
  // b's edge at 0 runs along the same line but the opposite way: only vertex 0 is common.
  const std::vector<Vec3> opp = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {-1, 0, 0}, {-1, -1, 0}};
  EXPECT_FALSE(tri_pair(opp, {0, 1, 2}, {0, 3, 4}));
  // b's edge at 0 runs along a's edge but b leaves a's plane: still a common segment.
  const std::vector<Vec3> up = {{0, 0, 0}, {2, 0, 0}, {2, 2, 0}, {1, 0, 0}, {1, 0, 1}};
  EXPECT_TRUE(tri_pair(up, {0, 1, 2}, {0, 3, 4}));
}

TEST(TrianglesIntersect, SharedVertexCoplanarOverlap) {
  // b's cone at 0 lies inside a's.
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, 0}, {2, 1, 0}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {0, 3, 4}));
  // Partially overlapping cones with far edges that do not cross.
  const std::vector<Vec3> part = {{0, 0, 0}, {4, 0, 0}, {4, 4, 0}, {1, 0.5, 0}, {0, 1, 0}};
  EXPECT_TRUE(tri_pair(part, {0, 1, 2}, {0, 3, 4}));
}

TEST(TrianglesIntersect, SharedVertexPiercing) {
  // b's far edge passes through a's interior.
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, -1}, {1, 1, 1}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {0, 3, 4}));
  // The two far edges cross each other at (4, 0, 0).
  const std::vector<Vec3> cross = {{0, 0, 0}, {4, 0, 1}, {4, 0, -1}, {4, 1, 0}, {4, -1, 0}};
  EXPECT_TRUE(tri_pair(cross, {0, 1, 2}, {0, 3, 4}));
  // b's far vertex exactly on a's face.
  const std::vector<Vec3> onface = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, 0}, {1, 1, 3}};
  EXPECT_TRUE(tri_pair(onface, {0, 1, 2}, {0, 3, 4}));
  // b touches a's plane only at the shared vertex.
  const std::vector<Vec3> above = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, 1}, {1, 2, 1}};
  EXPECT_FALSE(tri_pair(above, {0, 1, 2}, {0, 3, 4}));
}

// ---- shared edge ------------------------------------------------------------------------------

TEST(TrianglesIntersect, SharedEdgeDihedralDoesNotCount) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0.3}};
  EXPECT_FALSE(tri_pair(pos, {0, 1, 2}, {1, 0, 3}));
  const std::vector<Vec3> flat = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, -1, 0}};
  EXPECT_FALSE(tri_pair(flat, {0, 1, 2}, {1, 0, 3}));
  // A sharp but proper fold: b close to a but out of its plane.
  const std::vector<Vec3> sharp = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, 1, 1e-12}};
  EXPECT_FALSE(tri_pair(sharp, {0, 1, 2}, {1, 0, 3}));
}

TEST(TrianglesIntersect, SharedEdgeFoldOverCounts) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.3, 0.2, 0}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {1, 0, 3}));
  const std::vector<Vec3> far = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {5, 7, 0}};
  EXPECT_TRUE(tri_pair(far, {0, 1, 2}, {0, 1, 3}));
}

TEST(TrianglesIntersect, AllSharedIsAlwaysAnIntersection) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {0, 1, 2}));
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {2, 1, 0}));
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {1, 2, 0}));
}

// ---- degenerate input --------------------------------------------------------------------------

TEST(TrianglesIntersect, DegenerateTriangles) {
  // A needle (collinear corners) through a triangle, without and with a shared vertex.
  const std::vector<Vec3> pos = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0}, {1, 1, -1}, {1, 1, 1}, {1, 1, 3}};
  EXPECT_TRUE(tri_pair(pos, {0, 1, 2}, {3, 4, 5}));
  EXPECT_FALSE(tri_pair(pos, {0, 1, 2}, {4, 5, 4}));
  // A needle from the shared vertex lying in the other's plane, inside it and outside it.
  const std::vector<Vec3> fan = {{0, 0, 0}, {4, 0, 0}, {0, 4, 0},
                                 {1, 1, 0}, {2, 2, 0}, {-1, -1, 0}};
  EXPECT_TRUE(tri_pair(fan, {0, 1, 2}, {0, 3, 4}));
  EXPECT_FALSE(tri_pair(fan, {0, 1, 2}, {0, 5, 5}));
  // A triangle repeating an index lies inside the shared hull.
  EXPECT_FALSE(tri_pair(fan, {0, 1, 2}, {0, 1, 1}));
  // Collinear triangle on the shared edge's line, reaching past the edge into nothing / onto a.
  const std::vector<Vec3> line = {{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {2, 0, 0}, {0.5, 0, 0}};
  EXPECT_FALSE(tri_pair(line, {0, 1, 2}, {0, 1, 3}));
  EXPECT_FALSE(tri_pair(line, {0, 1, 2}, {0, 1, 4}));
  // Corners that coincide: the shared "edge" is one point.
  const std::vector<Vec3> same = {{0, 0, 0}, {0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}};
  EXPECT_TRUE(tri_pair(same, {0, 1, 2}, {0, 1, 3}));
  EXPECT_FALSE(tri_pair(same, {0, 1, 2}, {0, 1, 4}));
}

// ---- segment against triangle -----------------------------------------------------------------

TEST(SegmentIntersectsTriangle, HandCases) {
  const Vec3 a(0, 0, 0), b(4, 0, 0), c(0, 4, 0);
  EXPECT_TRUE(segment_intersects_triangle({1, 1, -1}, {1, 1, 1}, a, b, c));
  EXPECT_FALSE(segment_intersects_triangle({1, 1, 0.5}, {1, 1, 1}, a, b, c));
  EXPECT_TRUE(segment_intersects_triangle({1, 1, 0}, {1, 1, 1}, a, b, c));   // end on the face
  EXPECT_TRUE(segment_intersects_triangle({0, 0, -1}, {0, 0, 1}, a, b, c));  // through a corner
  EXPECT_TRUE(segment_intersects_triangle({2, 2, -1}, {2, 2, 1}, a, b, c));  // through an edge
  EXPECT_FALSE(segment_intersects_triangle({3, 3, -1}, {3, 3, 1}, a, b, c));
  EXPECT_TRUE(segment_intersects_triangle({-1, 1, 0}, {5, 1, 0}, a, b, c));  // coplanar crossing
  EXPECT_FALSE(segment_intersects_triangle({-1, 5, 0}, {5, 5, 0}, a, b, c));
  EXPECT_TRUE(segment_intersects_triangle({1, 1, 0}, {1, 1, 0}, a, b, c));  // a point inside
  EXPECT_FALSE(segment_intersects_triangle({1, 1, 1}, {1, 1, 1}, a, b, c));
  // Degenerate triangle: a segment.
  EXPECT_TRUE(segment_intersects_triangle({1, -1, 0}, {1, 1, 0}, a, b, {2, 0, 0}));
  EXPECT_FALSE(segment_intersects_triangle({1, -1, 1}, {1, 1, 1}, a, b, {2, 0, 0}));
}

// ---- randomized comparison with exact constructions -------------------------------------------

using EK = CGAL::Exact_predicates_exact_constructions_kernel;
using EPoint = EK::Point_3;
using Shape = std::variant<EPoint, EK::Segment_3, EK::Triangle_3>;

EPoint exact(const Vec3& v) {
  return EPoint(v.x(), v.y(), v.z());
}

/// The closed convex hull of up to three points as a point, a segment or a triangle.
Shape hull_of(const std::vector<EPoint>& p) {
  std::vector<EPoint> u;
  for (const EPoint& q : p) {
    if (std::find(u.begin(), u.end(), q) == u.end()) u.push_back(q);
  }
  if (u.size() == 1) return u[0];
  if (u.size() == 3 && !CGAL::collinear(u[0], u[1], u[2])) return EK::Triangle_3(u[0], u[1], u[2]);
  EPoint s = u[0], t = u[1];
  for (std::size_t i = 0; i < u.size(); ++i) {
    for (std::size_t j = i + 1; j < u.size(); ++j) {
      if (CGAL::squared_distance(u[i], u[j]) > CGAL::squared_distance(s, t)) {
        s = u[i];
        t = u[j];
      }
    }
  }
  return EK::Segment_3(s, t);
}

bool shape_has_on(const Shape& h, const EPoint& p) {
  if (const auto* q = std::get_if<EPoint>(&h)) return *q == p;
  if (const auto* s = std::get_if<EK::Segment_3>(&h)) return s->has_on(p);
  return std::get<EK::Triangle_3>(h).has_on(p);
}

/// Visits an intersection result: true iff some of it lies outside `hull`.
struct OutsideHull {
  using result_type = bool;
  const Shape& hull;
  bool operator()(const EPoint& p) const { return !shape_has_on(hull, p); }
  bool operator()(const EK::Segment_3& s) const {
    return !shape_has_on(hull, s.source()) || !shape_has_on(hull, s.target());
  }
  bool operator()(const EK::Triangle_3& t) const {
    return (*this)(EK::Segment_3(t[0], t[1])) || (*this)(t[2]);
  }
  bool operator()(const std::vector<EPoint>& v) const {
    return std::any_of(v.begin(), v.end(), [this](const EPoint& p) { return (*this)(p); });
  }
};

/// True iff the common part of the two shapes reaches outside `hull` (std::nullopt-like results
/// mean no common point).
bool meet_outside(const Shape& x, const Shape& y, const Shape& hull) {
  const OutsideHull out{hull};
  if (const auto* p = std::get_if<EPoint>(&x)) return shape_has_on(y, *p) && out(*p);
  if (const auto* p = std::get_if<EPoint>(&y)) return shape_has_on(x, *p) && out(*p);
  const auto visit = [&out](const auto& result) {
    return result ? boost::apply_visitor(out, *result) : false;
  };
  if (const auto* s = std::get_if<EK::Segment_3>(&x)) {
    if (const auto* t = std::get_if<EK::Segment_3>(&y)) return visit(CGAL::intersection(*s, *t));
    return visit(CGAL::intersection(*s, std::get<EK::Triangle_3>(y)));
  }
  const auto& tx = std::get<EK::Triangle_3>(x);
  if (const auto* t = std::get_if<EK::Segment_3>(&y)) return visit(CGAL::intersection(*t, tx));
  return visit(CGAL::intersection(tx, std::get<EK::Triangle_3>(y)));
}

/// Reference for triangles_intersect built from exact constructions (distinct indices per
/// triangle assumed).
bool reference_intersect(const Tri& a, const Tri& b, const std::vector<Vec3>& pos) {
  std::vector<EPoint> pa, pb, shared;
  int n_shared = 0;
  for (const Index v : a) {
    pa.push_back(exact(pos[v]));
    if (std::find(b.begin(), b.end(), v) != b.end()) {
      shared.push_back(exact(pos[v]));
      ++n_shared;
    }
  }
  for (const Index v : b) pb.push_back(exact(pos[v]));
  if (n_shared == 3) return true;
  const Shape ha = hull_of(pa);
  const Shape hb = hull_of(pb);
  if (n_shared == 0) {
    // Nothing is shared: any common point counts.
    const auto visit_any = [](const auto& result) { return static_cast<bool>(result); };
    if (const auto* p = std::get_if<EPoint>(&ha)) return shape_has_on(hb, *p);
    if (const auto* p = std::get_if<EPoint>(&hb)) return shape_has_on(ha, *p);
    if (const auto* s = std::get_if<EK::Segment_3>(&ha)) {
      if (const auto* t = std::get_if<EK::Segment_3>(&hb)) return CGAL::do_intersect(*s, *t);
      return visit_any(CGAL::intersection(*s, std::get<EK::Triangle_3>(hb)));
    }
    const auto& ta = std::get<EK::Triangle_3>(ha);
    if (const auto* t = std::get_if<EK::Segment_3>(&hb)) {
      return visit_any(CGAL::intersection(*t, ta));
    }
    return visit_any(CGAL::intersection(ta, std::get<EK::Triangle_3>(hb)));
  }
  return meet_outside(ha, hb, hull_of(shared));
}

TEST(TrianglesIntersect, RandomizedAgainstExactConstructions) {
  std::mt19937 rng(12345);
  std::map<int, int> positives, totals;
  const int kTrials = 30000;
  for (int trial = 0; trial < kTrials; ++trial) {
    // Small integers give many exact degeneracies; the scaled and shifted lattices give
    // coordinates whose differences and products are not exact in floating point.
    // Modes 5 and 6 keep everything in one coordinate plane, where the planar tests decide.
    const int mode = trial % 7;
    std::uniform_int_distribution<int> coord(0, mode == 0 ? 2 : (mode == 1 ? 3 : 6));
    const auto value = [&](int k) {
      if (mode == 3 || mode == 5) return 0.1 * k;
      if (mode == 4 || mode == 6) return 1e5 + 0.3 * k;
      return static_cast<double>(k);
    };
    std::vector<Vec3> pos(6);
    for (Vec3& p : pos) {
      p = Vec3(value(coord(rng)), value(coord(rng)), mode >= 5 ? 0.5 : value(coord(rng)));
    }
    const int n_shared = std::uniform_int_distribution<int>(0, 3)(rng);
    Tri a = {0, 1, 2};
    std::shuffle(a.begin(), a.end(), rng);
    Tri b = {3, 4, 5};
    for (int k = 0; k < n_shared; ++k) b[k] = a[k];
    std::shuffle(b.begin(), b.end(), rng);
    const bool expected = reference_intersect(a, b, pos);
    const bool got = triangles_intersect(a, b, pos);
    ++totals[n_shared];
    positives[n_shared] += expected ? 1 : 0;
    ASSERT_EQ(got, expected) << "trial " << trial << " a=(" << a[0] << a[1] << a[2] << ") b=("
                             << b[0] << b[1] << b[2] << ") pos: " << pos[0].transpose() << " | "
                             << pos[1].transpose() << " | " << pos[2].transpose() << " | "
                             << pos[3].transpose() << " | " << pos[4].transpose() << " | "
                             << pos[5].transpose();
  }
  // The sample must exercise both answers in every sharing class.
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(positives[k], totals[k] / 50) << k << " shared";
    EXPECT_LT(positives[k], totals[k] - totals[k] / 50) << k << " shared";
  }
}

TEST(SegmentIntersectsTriangle, RandomizedAgainstExactConstructions) {
  std::mt19937 rng(777);
  std::uniform_int_distribution<int> coord(0, 3);
  int hits = 0;
  const int kTrials = 20000;
  for (int trial = 0; trial < kTrials; ++trial) {
    std::vector<Vec3> p(5);
    for (Vec3& v : p) v = Vec3(coord(rng), coord(rng), coord(rng));
    const Shape seg = hull_of({exact(p[0]), exact(p[1])});
    const Shape tri = hull_of({exact(p[2]), exact(p[3]), exact(p[4])});
    bool expected = false;
    if (const auto* q = std::get_if<EPoint>(&seg)) {
      expected = shape_has_on(tri, *q);
    } else if (const auto* q2 = std::get_if<EPoint>(&tri)) {
      expected = shape_has_on(seg, *q2);
    } else if (const auto* t = std::get_if<EK::Triangle_3>(&tri)) {
      expected = CGAL::do_intersect(std::get<EK::Segment_3>(seg), *t);
    } else {
      expected = CGAL::do_intersect(std::get<EK::Segment_3>(seg), std::get<EK::Segment_3>(tri));
    }
    hits += expected ? 1 : 0;
    ASSERT_EQ(segment_intersects_triangle(p[0], p[1], p[2], p[3], p[4]), expected)
        << "trial " << trial;
  }
  EXPECT_GT(hits, kTrials / 20);
  EXPECT_LT(hits, kTrials - kTrials / 20);
}

// ---- plane sides ------------------------------------------------------------------------------

TEST(PlaneSide, AGivenSignIsTheExactOneAndClearCasesAreDecided) {
  std::mt19937 rng(99);
  int decided = 0, undecided = 0, near = 0;
  const int kTrials = 40000;
  for (int trial = 0; trial < kTrials; ++trial) {
    // Small integers (exact arithmetic, many coplanar points), scaled and shifted lattices
    // (rounded differences and products), and points put on the plane in double arithmetic and
    // pushed off it by a few ulps, where only an exact evaluation can tell the side.
    const int mode = trial % 4;
    std::uniform_int_distribution<int> coord(0, 4);
    const auto value = [&](int k) {
      if (mode == 1) return 0.1 * k;
      if (mode == 2) return 1e5 + 0.3 * k;
      return static_cast<double>(k);
    };
    std::array<Vec3, 4> p;
    for (Vec3& x : p) x = Vec3(value(coord(rng)), value(coord(rng)), value(coord(rng)));
    if (mode == 3) {
      const double u = std::uniform_real_distribution<double>(-1, 2)(rng);
      const double v = std::uniform_real_distribution<double>(-1, 2)(rng);
      p[3] = p[0] + u * (p[1] - p[0]) + v * (p[2] - p[0]);
      const int ulps = std::uniform_int_distribution<int>(-3, 3)(rng);
      for (int k = 0; k < std::abs(ulps); ++k) p[3].z() = std::nextafter(p[3].z(), ulps > 0 ? 10.0 : -10.0);
    }
    const int exact_sign = static_cast<int>(CGAL::orientation(exact(p[0]), exact(p[1]), exact(p[2]), exact(p[3])));
    const int got = PlaneSide(p[0], p[1], p[2]).side(p[3]);
    if (got != 0) {
      ASSERT_EQ(got, exact_sign) << "trial " << trial << ": " << p[0].transpose() << " | " << p[1].transpose()
                                 << " | " << p[2].transpose() << " | " << p[3].transpose();
      ++decided;
    } else {
      ++undecided;
    }
    // On small integers the evaluation is exact: every nonzero sign is found.
    if (mode == 0) {
      EXPECT_EQ(got, exact_sign) << "trial " << trial;
    }
    if (mode == 3 && exact_sign != 0) ++near;
  }
  EXPECT_GT(decided, kTrials / 2);
  EXPECT_GT(undecided, kTrials / 10);  // the coplanar and nearly coplanar cases
  EXPECT_GT(near, kTrials / 20);       // points a few ulps off a plane were sampled
}

TEST(PlaneSide, DegenerateTrianglesSignNothing) {
  const Vec3 a(0, 0, 0), b(1, 1, 1), c(2, 2, 2);
  for (const Vec3& s : {Vec3(0, 0, 5), Vec3(-3, 1, 0), Vec3(1e6, -1e6, 3)}) {
    EXPECT_EQ(PlaneSide(a, b, c).side(s), 0);
    EXPECT_EQ(PlaneSide(a, a, b).side(s), 0);
  }
}

// ---- the grid ---------------------------------------------------------------------------------

TEST(BoxGrid, EveryOverlappingPairOwnedByExactlyOneCell) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> where(-3.0, 3.0);
  std::uniform_real_distribution<double> size(0.0, 0.4);
  std::vector<spatial::Box> boxes;
  for (int k = 0; k < 600; ++k) {
    spatial::Box b;
    b.lo = Vec3(where(rng), where(rng), where(rng));
    b.hi = b.lo + Vec3(size(rng), size(rng), size(rng));
    boxes.push_back(b);
  }
  boxes.push_back({Vec3(-3, -3, -3), Vec3(3, 3, 3)});  // far too large for the cells
  boxes.push_back({Vec3(0, 0, 0), Vec3(0, 0, 0)});     // a point
  boxes.push_back({Vec3(0, 0, 0), Vec3(0.1, 0, 0)});   // touching the point
  const spatial::BoxGrid grid(boxes);
  ASSERT_EQ(grid.large().size(), 1u);
  EXPECT_EQ(grid.large()[0], 600);
  std::map<std::pair<Index, Index>, int> owned;
  for (std::size_t c = 0; c < grid.cell_count(); ++c) {
    const auto items = grid.cell(c);
    EXPECT_GE(items.size(), 2u);
    EXPECT_TRUE(std::is_sorted(items.begin(), items.end()));
    for (std::size_t s = 0; s < items.size(); ++s) {
      for (std::size_t t = s + 1; t < items.size(); ++t) {
        const auto& bs = boxes[items[s]];
        const auto& bt = boxes[items[t]];
        if (spatial::boxes_overlap(bs, bt) && grid.owns_pair(c, bs, bt)) {
          ++owned[{items[s], items[t]}];
        }
      }
    }
  }
  int expected = 0;
  for (std::size_t i = 0; i < boxes.size(); ++i) {
    for (std::size_t j = i + 1; j < boxes.size(); ++j) {
      if (grid.is_large(static_cast<Index>(i)) || grid.is_large(static_cast<Index>(j))) continue;
      if (!spatial::boxes_overlap(boxes[i], boxes[j])) continue;
      ++expected;
      EXPECT_EQ((owned[{static_cast<Index>(i), static_cast<Index>(j)}]), 1) << i << " " << j;
    }
  }
  EXPECT_EQ(static_cast<int>(owned.size()), expected);
  EXPECT_EQ((owned[{601, 602}]), 1);
}

// ---- whole meshes -------------------------------------------------------------------------------

struct Mesh {
  std::vector<Vec3> pos;
  std::vector<Tri> tris;
};

/// A subdivided icosahedron projected onto the unit sphere.
Mesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  Mesh m;
  m.pos = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
           {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  m.tris = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
            {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
            {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<Index, Index>, Index> mid;
    const auto midpoint = [&](Index a, Index b) {
      const auto key = std::minmax(a, b);
      const auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      m.pos.push_back(0.5 * (m.pos[a] + m.pos[b]));
      const auto id = static_cast<Index>(m.pos.size() - 1);
      mid.emplace(key, id);
      return id;
    };
    std::vector<Tri> next;
    for (const Tri& f : m.tris) {
      const Index ab = midpoint(f[0], f[1]), bc = midpoint(f[1], f[2]), ca = midpoint(f[2], f[0]);
      next.push_back({f[0], ab, ca});
      next.push_back({f[1], bc, ab});
      next.push_back({f[2], ca, bc});
      next.push_back({ab, bc, ca});
    }
    m.tris = std::move(next);
  }
  for (Vec3& p : m.pos) p.normalize();
  return m;
}

/// A closed torus of nu x nv quads split into triangles (saddle-shaped vertex fans inside).
Mesh torus(int nu, int nv, double major, double minor) {
  Mesh m;
  const double two_pi = 2.0 * std::acos(-1.0);
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const double u = two_pi * i / nu, v = two_pi * j / nv;
      m.pos.emplace_back((major + minor * std::cos(v)) * std::cos(u),
                         (major + minor * std::cos(v)) * std::sin(u), minor * std::sin(v));
    }
  }
  const auto id = [nu, nv](int i, int j) { return static_cast<Index>((i % nu) * nv + (j % nv)); };
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      m.tris.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      m.tris.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  }
  return m;
}

Pairs brute_force_pairs(const Mesh& m, const std::vector<std::uint8_t>& alive) {
  Pairs out;
  for (std::size_t i = 0; i < m.tris.size(); ++i) {
    if (!alive.empty() && !alive[i]) continue;
    for (std::size_t j = i + 1; j < m.tris.size(); ++j) {
      if (!alive.empty() && !alive[j]) continue;
      if (triangles_intersect(m.tris[i], m.tris[j], m.pos)) {
        out.emplace_back(static_cast<Index>(i), static_cast<Index>(j));
      }
    }
  }
  return out;
}

TEST(FindIntersectingPairs, ClosedIcosphereIsClean) {
  const Mesh m = icosphere(4);
  ASSERT_EQ(m.tris.size(), 5120u);
  EXPECT_TRUE(find_intersecting_pairs(m.pos, m.tris).empty());
}

TEST(FindIntersectingPairs, VertexPushedThroughReportsPairs) {
  Mesh m = icosphere(3);
  const Index moved = 0;
  m.pos[moved] = -1.2 * m.pos[moved];  // through the centre and out past the antipode
  const Pairs all = find_intersecting_pairs(m.pos, m.tris);
  ASSERT_FALSE(all.empty());
  EXPECT_TRUE(std::is_sorted(all.begin(), all.end()));
  EXPECT_EQ(std::adjacent_find(all.begin(), all.end()), all.end());
  EXPECT_EQ(all, brute_force_pairs(m, {}));

  // Every crossing involves a triangle at the moved vertex; checking just those finds them all.
  std::vector<Index> fan;
  for (std::size_t t = 0; t < m.tris.size(); ++t) {
    const Tri& f = m.tris[t];
    if (f[0] == moved || f[1] == moved || f[2] == moved) fan.push_back(static_cast<Index>(t));
  }
  for (const auto& [i, j] : all) {
    EXPECT_TRUE(std::count(fan.begin(), fan.end(), i) + std::count(fan.begin(), fan.end(), j) > 0);
  }
  EXPECT_EQ(find_intersections_with(m.pos, m.tris, {}, fan), all);

  // Early stop.
  const Pairs one = find_intersecting_pairs(m.pos, m.tris, {}, IntersectionOptions{1});
  ASSERT_EQ(one.size(), 1u);
  EXPECT_NE(std::find(all.begin(), all.end(), one[0]), all.end());

  // Removing the fan leaves a clean (open) surface.
  std::vector<std::uint8_t> alive(m.tris.size(), 1);
  for (const Index t : fan) alive[t] = 0;
  EXPECT_TRUE(find_intersecting_pairs(m.pos, m.tris, alive).empty());
  EXPECT_TRUE(find_intersections_with(m.pos, m.tris, alive, fan).empty());
}

TEST(FindIntersectingPairs, DuplicatedTriangleAndFoldOver) {
  Mesh m = icosphere(2);
  const Tri dup = m.tris[7];
  m.tris.push_back({dup[2], dup[1], dup[0]});
  const Pairs p = find_intersecting_pairs(m.pos, m.tris);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0], std::make_pair(Index{7}, static_cast<Index>(m.tris.size() - 1)));
}

TEST(FindIntersectingPairs, RandomSoupMatchesBruteForce) {
  std::mt19937 rng(99);
  std::uniform_real_distribution<double> where(0.0, 10.0);
  std::uniform_real_distribution<double> offset(-0.3, 0.3);
  std::uniform_int_distribution<int> small(0, 20);
  Mesh m;
  for (int t = 0; t < 1500; ++t) {
    const Vec3 c(where(rng), where(rng), where(rng));
    const auto base = static_cast<Index>(m.pos.size());
    for (int k = 0; k < 3; ++k) m.pos.push_back(c + Vec3(offset(rng), offset(rng), offset(rng)));
    m.tris.push_back({base, base + 1, base + 2});
  }
  // Triangles on a coarse integer lattice (exact coplanar and touching contacts) sharing vertices.
  const auto lattice0 = static_cast<Index>(m.pos.size());
  for (int k = 0; k < 60; ++k) m.pos.emplace_back(small(rng) / 2.0, small(rng) / 2.0, 5.0);
  std::uniform_int_distribution<Index> pick(lattice0, lattice0 + 59);
  for (int t = 0; t < 120; ++t) {
    Tri f = {pick(rng), pick(rng), pick(rng)};
    if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) continue;
    m.tris.push_back(f);
  }
  // A few huge triangles that do not fit the grid.
  for (int t = 0; t < 3; ++t) {
    const auto base = static_cast<Index>(m.pos.size());
    m.pos.emplace_back(-1, -1, t * 4.0 + 1);
    m.pos.emplace_back(12, -1, t * 4.0 + 0.5);
    m.pos.emplace_back(-1, 12, t * 4.0 + 2);
    m.tris.push_back({base, base + 1, base + 2});
  }
  const Pairs expected_all = brute_force_pairs(m, {});
  ASSERT_GT(expected_all.size(), 20u);
  EXPECT_EQ(find_intersecting_pairs(m.pos, m.tris), expected_all);

  std::vector<std::uint8_t> alive(m.tris.size());
  for (auto& a : alive) a = static_cast<std::uint8_t>(small(rng) % 4 != 0);
  const Pairs expected_alive = brute_force_pairs(m, alive);
  EXPECT_EQ(find_intersecting_pairs(m.pos, m.tris, alive), expected_alive);

  std::vector<Index> query;
  for (int k = 0; k < 40; ++k) {
    query.push_back(static_cast<Index>(rng() % m.tris.size()));
  }
  query.push_back(query[0]);
  Pairs expected_query;
  for (const auto& pr : expected_alive) {
    if (std::count(query.begin(), query.end(), pr.first) ||
        std::count(query.begin(), query.end(), pr.second)) {
      expected_query.push_back(pr);
    }
  }
  EXPECT_EQ(find_intersections_with(m.pos, m.tris, alive, query), expected_query);
}

TEST(FindIntersectingPairs, LargeTorusIsCleanAndFast) {
  const Mesh m = torus(250, 200, 2.0, 0.7);
  ASSERT_EQ(m.tris.size(), 100000u);
  find_intersecting_pairs(m.pos, m.tris);  // warm-up (thread pool start)
  const auto start = std::chrono::steady_clock::now();
  const Pairs p = find_intersecting_pairs(m.pos, m.tris);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("find_intersecting_pairs on a %zu-triangle torus: %.3f s\n", m.tris.size(), seconds);
  EXPECT_TRUE(p.empty());
}

TEST(FindIntersectingPairs, RejectsBadInput) {
  const std::vector<Vec3> pos = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  const std::vector<Tri> tris = {{0, 1, 3}};
  EXPECT_THROW(find_intersecting_pairs(pos, tris), std::logic_error);
  const std::vector<Tri> ok = {{0, 1, 2}};
  const std::vector<std::uint8_t> alive = {1, 1};
  EXPECT_THROW(find_intersecting_pairs(pos, ok, alive), std::logic_error);
  EXPECT_TRUE(find_intersecting_pairs(pos, {}).empty());
}

}  // namespace
}  // namespace plateau
