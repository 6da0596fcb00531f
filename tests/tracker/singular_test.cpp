#include <gtest/gtest.h>

#include <cmath>

#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/topology_ops.hpp"

using namespace plateau;

namespace {

const ValidateOptions kFull{.check_intersections = true};

/// Adds the tetrahedron on vertices `v` as region `inside` in `outside`, faces oriented outwards.
void add_tetra(FoamMesh& m, std::array<Index, 4> v, Label inside, Label outside) {
  Vec3 c = Vec3::Zero();
  for (Index i : v) c += m.position(VertexId(i)) / 4.0;
  for (int skip = 0; skip < 4; ++skip) {
    Tri t{};
    int n = 0;
    for (int k = 0; k < 4; ++k) {
      if (k != skip) t[n++] = v[k];
    }
    const Vec3 x0 = m.position(VertexId(t[0]));
    const Vec3 normal = triangle_area_normal(x0, m.position(VertexId(t[1])), m.position(VertexId(t[2])));
    if (normal.dot(x0 - c) < 0) std::swap(t[1], t[2]);
    m.add_face(t, {outside, inside});
  }
}

/// Two tetrahedra meeting only at vertex 0 (the origin), regions `a` and `b` in air 0.
FoamMesh hourglass(Label a, Label b) {
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0));
  for (double s : {1.0, -1.0}) {
    m.add_vertex(Vec3(s, 0.1, 0.2));
    m.add_vertex(Vec3(0.1, s, -0.1));
    m.add_vertex(Vec3(0.2, 0.1, s));
  }
  add_tetra(m, {0, 1, 2, 3}, a, 0);
  add_tetra(m, {0, 4, 5, 6}, b, 0);
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  for (Label r : {a, b}) m.regions().set_closed(r, vol[static_cast<std::size_t>(r)]);
  return m;
}

/// |ΔV| of every region is at most offset/3 times the area of its faces at v: each face keeps its
/// other corners and its corner at v moves at most `offset`, sweeping a tetrahedron of height at
/// most `offset` over it.
std::vector<double> volume_bound(const FoamMesh& m, Index v, double offset) {
  std::vector<double> bound(static_cast<std::size_t>(m.regions().size()), 0.0);
  for (Index f : m.vertex_faces(VertexId(v))) {
    for (Label r : {m.labels(FaceId(f)).front, m.labels(FaceId(f)).back}) {
      bound[static_cast<std::size_t>(r)] += offset / 3.0 * face_area(m, FaceId(f));
    }
  }
  return bound;
}

}  // namespace

TEST(Singular, HourglassOfOneRegionBecomesTwoVertices) {
  // Both lobes are region 1: the vertex sees only regions 0 and 1, so T1 cannot see it.
  FoamMesh m = hourglass(1, 1);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_EQ(vertex_fans(m, 0).size(), 2u);
  EXPECT_FALSE(pop_candidate(m, 0));
  const double offset = 0.1;
  const auto bound = volume_bound(m, 0, offset);
  const auto vol = region_volumes(m);
  FaceGrid grid(m, 1.0);
  std::vector<std::string> log;
  EXPECT_EQ(separate_singular_vertices(m, offset, RewriteRules{}, &grid, &log), 1);
  EXPECT_EQ(log.size(), 1u);
  EXPECT_NO_THROW(m.validate(kFull));
  EXPECT_FALSE(m.alive(VertexId(0)));
  EXPECT_EQ(m.num_vertices(), 8);
  for (VertexId v : m.vertices()) EXPECT_EQ(vertex_fans(m, v.idx).size(), 1u) << v.idx;
  // The copies are the two newest vertices, each moved into its own lobe: both lobes shrink.
  const Vec3 a = m.position(VertexId(m.vertex_slots() - 2));
  const Vec3 b = m.position(VertexId(m.vertex_slots() - 1));
  EXPECT_GT((a - b).norm(), offset);
  const auto vol2 = region_volumes(m);
  EXPECT_LT(vol2[1], vol[1]);
  EXPECT_LE(vol[1] - vol2[1], bound[1]);
  // Nothing left to separate.
  EXPECT_EQ(separate_singular_vertices(m, offset, RewriteRules{}, &grid), 0);
}

TEST(Singular, TwoBubblesTouchingAtAVertexSeparate) {
  FoamMesh m = hourglass(1, 2);
  ASSERT_NO_THROW(m.validate(kFull));
  const double offset = 0.05;
  const auto bound = volume_bound(m, 0, offset);
  const auto vol = region_volumes(m);
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(separate_singular_vertex(m, 0, offset, RewriteRules{}, &grid), "");
  EXPECT_NO_THROW(m.validate(kFull));
  const auto vol2 = region_volumes(m);
  for (Label r : {1, 2}) {
    EXPECT_LT(vol2[static_cast<std::size_t>(r)], vol[static_cast<std::size_t>(r)]);
    EXPECT_LE(vol[static_cast<std::size_t>(r)] - vol2[static_cast<std::size_t>(r)],
              bound[static_cast<std::size_t>(r)]);
  }
}

TEST(Singular, RegularVerticesAreUntouched) {
  for (GeneratedScene s : {make_cube_bubble(3, 1.0), make_double_bubble(3, 1.0), make_cube_frame(2)}) {
    FoamMesh m = std::move(s.mesh);
    for (Label r : s.open_regions) m.regions().set_open(r);
    const FoamMesh before = m;
    FaceGrid grid(m, 1.0);
    EXPECT_EQ(separate_singular_vertices(m, 0.1, RewriteRules{}, &grid), 0);
    EXPECT_EQ(separate_singular_vertex(m, 0, 0.1, RewriteRules{}, &grid), "not singular");
    ASSERT_EQ(m.vertex_slots(), before.vertex_slots());
    ASSERT_EQ(m.face_slots(), before.face_slots());
    for (VertexId v : m.vertices()) EXPECT_EQ(m.position(v), before.position(v));
  }
}

TEST(Singular, ConstrainedVertexKeepsTheWireFanInPlace) {
  // A square film spanning a wire (regions 0 above, 1 below, both open) and a bubble (region 2)
  // touching its corner (1, 1, 0) from outside.
  FoamMesh m;
  for (const Vec3& x : {Vec3(-1, -1, 0), Vec3(1, -1, 0), Vec3(1, 1, 0), Vec3(-1, 1, 0)}) {
    m.add_vertex(x, Vec3::Zero(), true);
  }
  const Index centre = m.add_vertex(Vec3(0, 0, 0)).idx;
  for (Index k = 0; k < 4; ++k) m.add_face({k, (k + 1) % 4, centre}, {0, 1});
  m.add_vertex(Vec3(2, 1.2, 0.2));
  m.add_vertex(Vec3(1.2, 2, 0.2));
  m.add_vertex(Vec3(1.6, 1.6, 1));
  add_tetra(m, {2, 5, 6, 7}, 2, 0);
  m.regions().set_open(0);
  m.regions().set_open(1);
  m.regions().set_closed(2, region_volumes(m)[2]);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_EQ(vertex_fans(m, 2).size(), 2u);
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(separate_singular_vertex(m, 2, 0.1, RewriteRules{}, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  // Copy of the film fan (the first fan: smaller face indices) stays on the wire, constrained;
  // the bubble's copy is free and has moved off.
  const VertexId wire(m.vertex_slots() - 2);
  const VertexId free(m.vertex_slots() - 1);
  EXPECT_EQ(m.position(wire), Vec3(1, 1, 0));
  EXPECT_TRUE(m.constrained(wire));
  EXPECT_FALSE(m.constrained(free));
  EXPECT_GT((m.position(free) - Vec3(1, 1, 0)).norm(), 0.0);
  for (Index f : m.vertex_faces(free)) EXPECT_TRUE(m.labels(FaceId(f)).touches(2));
}

TEST(Singular, TwoWireFansAreRefused) {
  // Two triangles of film on wires sharing one wire vertex: neither copy may leave the wire.
  FoamMesh m;
  for (const Vec3& x : {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(1, 1, 0), Vec3(-1, 0, 0), Vec3(-1, -1, 0)}) {
    m.add_vertex(x, Vec3::Zero(), true);
  }
  m.add_face({0, 1, 2}, {0, 1});
  m.add_face({0, 3, 4}, {0, 1});
  m.regions().set_open(0);
  m.regions().set_open(1);
  ASSERT_NO_THROW(m.validate(kFull));
  FaceGrid grid(m, 1.0);
  EXPECT_EQ(separate_singular_vertex(m, 0, 0.1, RewriteRules{}, &grid),
            "two fans hold wire edges: no copy may leave the wire");
  EXPECT_EQ(m.num_vertices(), 5);
}

TEST(Singular, SeveralFansTestAgreesWithTheFans) {
  // Every vertex of hourglasses (one singular vertex of 2 fans), of a vertex shared by three
  // tetrahedra (3 fans, 12 faces), of a wire-bounded frame and of a lattice block (triple and quad
  // junctions, many faces per vertex).
  std::vector<FoamMesh> meshes;
  meshes.push_back(hourglass(1, 1));
  meshes.push_back(hourglass(1, 2));
  {
    FoamMesh m = hourglass(1, 2);
    m.add_vertex(Vec3(0.3, -0.2, 1.0));
    m.add_vertex(Vec3(-0.2, 0.9, 0.3));
    m.add_vertex(Vec3(0.8, 0.7, -0.6));
    add_tetra(m, {0, 7, 8, 9}, 3, 0);
    meshes.push_back(std::move(m));
  }
  meshes.push_back(std::move(make_cube_frame(2).mesh));
  meshes.push_back(std::move(make_lattice(2, 2).mesh));
  int singular = 0, regular = 0;
  for (const FoamMesh& m : meshes) {
    for (VertexId v : m.vertices()) {
      const bool several = vertex_fans(m, v.idx).size() >= 2;
      EXPECT_EQ(has_several_fans(m, v.idx), several) << "vertex " << v.idx;
      (several ? singular : regular) += 1;
    }
  }
  EXPECT_EQ(singular, 3);
  EXPECT_GT(regular, 100);
}
