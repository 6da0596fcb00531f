#include <gtest/gtest.h>

#include <map>
#include <numbers>
#include <random>

#include "fixtures.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"

using namespace plateau;

namespace {

/// Central finite differences of total_area at vertex v.
Vec3 fd_gradient(FoamMesh& m, VertexId v, double h) {
  Vec3 g;
  for (int k = 0; k < 3; ++k) {
    const double x0 = m.position(v)[k];
    m.position(v)[k] = x0 + h;
    const double ap = total_area(m);
    m.position(v)[k] = x0 - h;
    const double am = total_area(m);
    m.position(v)[k] = x0;
    g[k] = (ap - am) / (2 * h);
  }
  return g;
}

void jitter(FoamMesh& m, double amount, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-amount, amount);
  for (VertexId v : m.vertices()) m.position(v) += Vec3(u(rng), u(rng), u(rng));
}

void expect_gradient_matches(FoamMesh& m, VertexClass cls) {
  const auto grad = area_gradient(m);
  int checked = 0;
  for (VertexId v : m.vertices()) {
    if (classify_vertex(m, v) != cls) continue;
    const Vec3 fd = fd_gradient(m, v, 1e-6);
    EXPECT_LE((fd - grad[v.idx]).norm(), 1e-6 * grad[v.idx].norm()) << "vertex " << v.idx;
    ++checked;
  }
  EXPECT_GT(checked, 0);
}

}  // namespace

TEST(AreaGradient, MatchesFiniteDifferencesAtManifoldVertices) {
  FoamMesh m = make_cube_bubble(3, 1.0).mesh;
  jitter(m, 0.03, 1);
  expect_gradient_matches(m, VertexClass::Manifold);
}

TEST(AreaGradient, MatchesFiniteDifferencesAtTripleVertices) {
  FoamMesh m = make_double_bubble(3, 1.0).mesh;
  jitter(m, 0.03, 2);
  expect_gradient_matches(m, VertexClass::Triple);
}

TEST(AreaGradient, MatchesFiniteDifferencesAtQuadVertices) {
  FoamMesh m = make_cube_frame(3).mesh;
  jitter(m, 0.02, 3);
  expect_gradient_matches(m, VertexClass::Quad);
}

TEST(AreaGradient, SingleTriangleGradientIsHalfTheRotatedOppositeEdge) {
  const auto g = triangle_area_gradient(Vec3(0, 0, 0), Vec3(2, 0, 0), Vec3(0, 1, 0));
  // At the right angle the gradient points away from the hypotenuse with length |hyp| / 2.
  EXPECT_NEAR(g[0].norm(), 0.5 * std::sqrt(5.0), 1e-15);
  EXPECT_LT(g[0].dot(Vec3(1, 2, 0)), 0);
  EXPECT_NEAR((g[0] + g[1] + g[2]).norm(), 0.0, 1e-15);  // translation invariance
}

TEST(AreaGradient, SphereMeanCurvatureNormalIsTwoOverR) {
  // Project a cube bubble onto a sphere of radius R: ∇A/m approaches (2/R) n̂ with mixed Voronoi
  // masses, even on this irregular mesh (barycentric thirds are 14 % off on average here).
  const double r = 1.7;
  FoamMesh m = make_cube_bubble(24, 1.0).mesh;
  for (VertexId v : m.vertices()) m.position(v) = r * m.position(v).normalized();
  const auto grad = area_gradient(m);
  const auto mass = lumped_masses(m);
  double mean = 0;
  double worst_tangential = 0;
  for (VertexId v : m.vertices()) {
    const Vec3 n = m.position(v).normalized();
    const Vec3 h = grad[v.idx] / mass[v.idx];
    mean += h.dot(n);
    worst_tangential = std::max(worst_tangential, (h - h.dot(n) * n).norm() / (2 / r));
  }
  mean /= m.num_vertices();
  // 1.4 % here at 3458 vertices (1.1 % at 866): what is left comes from the irregular cube-corner
  // regions, where pointwise estimates of this kind do not converge; barycentric thirds give 14 %.
  EXPECT_NEAR(mean, 2 / r, 0.02 * 2 / r);
  EXPECT_LT(worst_tangential, 0.2);
  // Area is homogeneous of degree 2: Σ x·∇A = 2A exactly, and the masses sum to the area.
  double euler = 0, msum = 0;
  for (VertexId v : m.vertices()) {
    euler += m.position(v).dot(grad[v.idx]);
    msum += mass[v.idx];
  }
  EXPECT_NEAR(euler, 2 * total_area(m), 1e-10 * total_area(m));
  EXPECT_NEAR(msum, total_area(m), 1e-10 * total_area(m));
}

TEST(Volumes, CellComplexVolumesAndInterfaceAreas) {
  FoamMesh m = make_double_bubble(4, 2.0).mesh;
  const auto v = region_volumes(m);
  EXPECT_NEAR(v[1], 2.0, 1e-12);
  EXPECT_NEAR(v[2], 2.0, 1e-12);
  const double s = std::cbrt(2.0);
  const auto ia = interface_areas(m);
  ASSERT_EQ(ia.size(), 3u);
  EXPECT_NEAR(ia[0].area, 5 * s * s, 1e-12);  // (0,1)
  EXPECT_NEAR(ia[1].area, 5 * s * s, 1e-12);  // (0,2)
  EXPECT_NEAR(ia[2].area, s * s, 1e-12);      // (1,2)
  EXPECT_NEAR(total_area(m), 11 * s * s, 1e-12);
}

TEST(Volumes, TranslationDoesNotChangeVolumes) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  for (VertexId v : m.vertices()) m.position(v) += Vec3(1e4, -3e3, 7e3);
  EXPECT_NEAR(region_volumes(m)[1], 1.0 / 6.0, 1e-11);
}

TEST(PlateauAngles, SymmetricFanIsExact) {
  const double third = 2 * std::numbers::pi / 3;
  FoamMesh m = fixtures::three_face_fan({0, third, 2 * third});
  const auto a = measure_plateau_angles(m, build_edges(m), false);
  ASSERT_EQ(a.triple_angles_deg.size(), 3u);
  EXPECT_NEAR(a.triple_rms_deg, 0.0, 1e-12);
}

TEST(PlateauAngles, SkewedFanRms) {
  // Films at 0°, 90°, 225°: wedges 90°, 135°, 135° → errors -30, 15, 15.
  const double d = std::numbers::pi / 180;
  FoamMesh m = fixtures::three_face_fan({0, 90 * d, 225 * d});
  const auto a = measure_plateau_angles(m, build_edges(m), false);
  EXPECT_NEAR(a.triple_rms_deg, std::sqrt((900.0 + 225 + 225) / 3), 1e-9);
  EXPECT_NEAR(a.triple_max_deg, 30.0, 1e-9);
  // Constrained borders are left out by default.
  EXPECT_TRUE(measure_plateau_angles(m, build_edges(m)).triple_angles_deg.empty());
}

TEST(PlateauAngles, ConormalsIgnoreTheTiltOfTheFarVertex) {
  // Moving the apex of one film along the edge direction does not change its conormal.
  const double third = 2 * std::numbers::pi / 3;
  FoamMesh m = fixtures::three_face_fan({0, third, 2 * third});
  m.position(VertexId(2)).z() = 0.9;
  EXPECT_NEAR(measure_plateau_angles(m, build_edges(m), false).triple_rms_deg, 0.0, 1e-12);
}

TEST(PlateauAngles, CubeFrameStartHasKnownQuadError) {
  FoamMesh m = make_cube_frame(2).mesh;
  const auto a = measure_plateau_angles(m, build_edges(m));
  // At each inner corner three borders run along the cube edges (90° apart) and one along the
  // diagonal (125.26° from each).
  const double q = std::acos(-1.0 / 3.0) * 180 / std::numbers::pi;
  const double diag = std::acos(-1.0 / std::sqrt(3.0)) * 180 / std::numbers::pi;
  const double expect = std::sqrt((3 * (90 - q) * (90 - q) + 3 * (diag - q) * (diag - q)) / 6);
  EXPECT_EQ(a.quad_angles_deg.size(), 8u * 6u);
  EXPECT_NEAR(a.quad_rms_deg, expect, 1e-9);
  EXPECT_EQ(count_junctions(m, build_edges(m)).quad_vertices, 8);
}

TEST(PlateauAngles, BorderTangentIsSecondOrderOnAnArc) {
  // Unit circle through (1,0,0) with tangent (0,1,0) there; samples at arc steps h and 1.5 h.
  auto error_deg = [](double h) {
    const auto on = [](double t) { return Vec3(std::cos(t), std::sin(t), 0); };
    const Vec3 t = curve_end_tangent(on(0), on(h), on(2.5 * h));
    return std::acos(std::clamp(t.y(), -1.0, 1.0)) * 180 / std::numbers::pi;
  };
  // The chord alone is off by h/2 rad (2.86° at h = 0.1); the quadratic fit by 0.018°.
  EXPECT_LT(error_deg(0.1), 0.02);
  EXPECT_GT(error_deg(0.1) / error_deg(0.05), 3.9);  // at least second order
  // Coincident points fall back to the chord.
  const Vec3 a(0, 0, 0);
  const Vec3 b(1, 0, 0);
  EXPECT_NEAR((curve_end_tangent(a, b, b) - Vec3(1, 0, 0)).norm(), 0.0, 1e-15);
}

TEST(Junctions, RegionCountsAgreeWithTheRegionLists) {
  // Eight cells around a centre: vertices inside films (2 regions), on borders (3), where borders
  // meet (4 and more), and the centre, where all eight cells meet.
  std::vector<Label> cells(8);
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<Label>(i + 1);
  const FoamMesh m = make_cell_complex(2, 2, 2, cells, 1.0, 3);
  std::map<std::size_t, int> seen;
  for (VertexId v : m.vertices()) {
    const std::vector<Label> regions = vertex_regions(m, v);
    EXPECT_EQ(count_vertex_regions(m, v), regions.size()) << "vertex " << v.idx;
    Label lo = -1;
    Label hi = -1;
    const bool one_film = single_film_at(m, v, lo, hi);
    EXPECT_EQ(one_film, regions.size() == 2) << "vertex " << v.idx;
    if (one_film) {
      EXPECT_EQ(lo, regions[0]);
      EXPECT_EQ(hi, regions[1]);
    }
    ++seen[regions.size()];
  }
  EXPECT_GT(seen[2], 0);
  EXPECT_GT(seen[3], 0);
  EXPECT_GT(seen[4], 0);
  EXPECT_EQ(seen[8], 1);  // the centre
}
