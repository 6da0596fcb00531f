#include <gtest/gtest.h>

#include <map>
#include <numbers>

#include "fixtures.hpp"
#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/mesh_data.hpp"

using namespace plateau;

namespace {

std::string validate_message(const FoamMesh& m, ValidateOptions opt = {}) {
  try {
    m.validate(opt);
  } catch (const TopologyError& e) {
    return e.what();
  }
  return {};
}

}  // namespace

TEST(FoamMesh, SingleTriangleNeedsConstrainedBoundary) {
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(1, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, 1, 0), Vec3::Zero(), false);
  m.add_face({0, 1, 2}, {0, 1});
  m.regions().set_open(1);
  EXPECT_NE(validate_message(m).find("single face"), std::string::npos);
  m.set_constrained(VertexId(2), true);
  EXPECT_EQ(validate_message(m), "");
}

TEST(FoamMesh, TetrahedralBubbleIsValidWithVolumeOneSixth) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  EXPECT_EQ(validate_message(m, {.check_intersections = true}), "");
  const auto v = region_volumes(m);
  EXPECT_NEAR(v[1], 1.0 / 6.0, 1e-15);
  EXPECT_EQ(m.num_vertices(), 4);
  EXPECT_EQ(m.num_faces(), 4);
}

TEST(FoamMesh, DetectsInconsistentOrientation) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  // Reversing the vertex order alone (keeping labels) breaks the closed orientation of region 1.
  FoamMesh bad;
  for (VertexId v : m.vertices()) bad.add_vertex(m.position(v));
  bad.add_face({0, 1, 2}, {0, 1});
  bad.add_face({0, 1, 3}, {0, 1});
  bad.add_face({0, 3, 2}, {0, 1});
  bad.add_face({1, 2, 3}, {0, 1});
  bad.regions().set_closed(1, 1.0 / 6.0);
  EXPECT_NE(validate_message(bad).find("not closed or not consistently oriented"), std::string::npos);
  // Flipping a face completely (order and labels) describes the same film: still valid.
  m.flip_orientation(FaceId(2));
  EXPECT_EQ(validate_message(m), "");
}

TEST(FoamMesh, DetectsInvertedClosedRegion) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  for (FaceId f : m.faces()) m.set_labels(f, m.labels(f).flipped());
  // Now every normal points into region 1: the closed "bubble" has negative volume.
  EXPECT_NE(validate_message(m).find("positive volume"), std::string::npos);
}

TEST(FoamMesh, DetectsSameLabelAndDuplicatesAndOrphans) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  m.set_labels(FaceId(0), {1, 1});
  EXPECT_NE(validate_message(m).find("same region 1 on both sides"), std::string::npos);
  FoamMesh d = fixtures::tetrahedral_bubble();
  d.add_face({0, 1, 2}, {1, 0});
  EXPECT_NE(validate_message(d).find("duplicate"), std::string::npos);
  FoamMesh o = fixtures::tetrahedral_bubble();
  o.add_vertex(Vec3(5, 5, 5));
  EXPECT_NE(validate_message(o).find("orphan"), std::string::npos);
}

TEST(FoamMesh, DetectsZeroAreaAndNonFinite) {
  FoamMesh m = fixtures::tetrahedral_bubble();
  m.position(VertexId(3)) = Vec3(0.5, 0.5, 0);  // face (1,2,3) becomes collinear
  EXPECT_NE(validate_message(m).find("zero area"), std::string::npos);
  FoamMesh n = fixtures::tetrahedral_bubble();
  n.velocity(VertexId(1)) = Vec3(std::nan(""), 0, 0);
  EXPECT_NE(validate_message(n).find("velocity is not finite"), std::string::npos);
}

TEST(FoamMesh, ThreeFaceFanIsAPlateauBorder) {
  const double third = 2 * std::numbers::pi / 3;
  FoamMesh m = fixtures::three_face_fan({0, third, 2 * third});
  EXPECT_EQ(validate_message(m), "");
  const EdgeList e = build_edges(m);
  const auto j = count_junctions(m, e);
  EXPECT_EQ(j.triple_edges, 1);
  EXPECT_EQ(j.max_faces_per_edge, 3);
  EXPECT_EQ(classify_vertex(m, VertexId(0)), VertexClass::Triple);
  // Relabelling one film so that the wedges disagree is caught by the wedge check.
  m.set_labels(FaceId(1), m.labels(FaceId(1)).flipped());
  EXPECT_FALSE(validate_message(m).empty());
}

TEST(FoamMesh, JunctionEdgeNeedsThreeRegions) {
  FoamMesh m;
  for (int i = 0; i < 2; ++i) m.add_vertex(Vec3(0, 0, i), Vec3::Zero(), true);
  const double angles[4] = {0, 1.5, 3.1, 4.6};
  for (double a : angles) m.add_vertex(Vec3(std::cos(a), std::sin(a), 0.5), Vec3::Zero(), true);
  // Four films alternating between regions 0 and 1 around one edge: valid orientation, but
  // four faces separate only two regions.
  for (int k = 0; k < 4; ++k) m.add_face({1, 0, 2 + k}, k % 2 == 0 ? FaceLabels{1, 0} : FaceLabels{0, 1});
  m.regions().set_open(1);
  EXPECT_NE(validate_message(m).find("only 2 regions"), std::string::npos);
}

TEST(FoamMesh, CompactionKeepsAttributesAndAdjacency) {
  FoamMesh m = make_double_bubble(2, 1.0).mesh;
  auto& t = m.vertex_attribute("thickness");
  for (VertexId v : m.vertices()) t[v.idx] = v.idx * 0.5;
  const Vec3 p5 = m.position(VertexId(5));
  // Tombstone an unrelated vertex appended at the end and one at the front.
  const VertexId extra = m.add_vertex(Vec3(9, 9, 9));
  m.remove_vertex(extra);
  EXPECT_TRUE(m.has_tombstones());
  const auto map = m.compact();
  EXPECT_FALSE(m.has_tombstones());
  EXPECT_EQ(map.vertex[extra.idx], kInvalidIndex);
  EXPECT_EQ(m.position(VertexId(map.vertex[5])), p5);
  EXPECT_EQ(m.vertex_attribute("thickness")[map.vertex[5]], 2.5);
  for (Label r = 1; r <= 2; ++r) m.regions().set_closed(r, 1.0);
  EXPECT_EQ(validate_message(m, {.check_intersections = true}), "");
}

TEST(FoamMesh, DataRoundTrip) {
  FoamMesh m = make_catenoid(16).mesh;
  const MeshData d = m.to_data();
  FoamMesh back = FoamMesh::from_data(d);
  ASSERT_EQ(back.num_vertices(), m.num_vertices());
  ASSERT_EQ(back.num_faces(), m.num_faces());
  for (VertexId v : m.vertices()) {
    EXPECT_EQ(back.position(v), m.position(v));
    EXPECT_EQ(back.constrained(v), m.constrained(v));
  }
  for (FaceId f : m.faces()) {
    EXPECT_EQ(back.tri(f), m.tri(f));
    EXPECT_EQ(back.labels(f), m.labels(f));
  }
}

TEST(FoamMesh, GeneratedScenesAreValid) {
  for (auto s : {make_cube_bubble(3), make_double_bubble(3), make_catenoid(12), make_cube_frame(3),
                 make_twisted_wire(4)}) {
    for (Label r : s.open_regions) s.mesh.regions().set_open(r);
    const auto v = region_volumes(s.mesh);
    for (Label r : s.mesh.regions().closed()) s.mesh.regions()[r].target_volume = v[r];
    EXPECT_EQ(validate_message(s.mesh, {.check_intersections = true}), "");
  }
}

TEST(FoamMesh, EdgeFaceCountsMatchTheEdgeFaceLists) {
  // Eight cells (edges of two, three and four films) beside an open sheet (edges of one face on
  // its rim).
  std::vector<Label> cells(8);
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<Label>(i + 1);
  FoamMesh m = make_cell_complex(2, 2, 2, cells, 1.0, 2);
  fixtures::add_sheet(m, 3, 1.0, 5.0, 0, 9);
  std::map<Index, int> seen;
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) {
      const VertexId a(t[k]);
      const VertexId b(t[(k + 1) % 3]);
      const Index n = m.edge_face_count(a, b);
      EXPECT_EQ(n, static_cast<Index>(m.edge_faces(a, b).size())) << a.idx << "-" << b.idx;
      EXPECT_EQ(n, m.edge_face_count(b, a));
      ++seen[n];
    }
  }
  for (const Index n : {1, 2, 3, 4}) EXPECT_GT(seen[n], 0) << n << " faces";
  EXPECT_EQ(m.edge_face_count(VertexId(0), VertexId(m.vertex_slots() - 1)), 0);  // not an edge
}

TEST(FoamMesh, CopyWithoutAdjacencyRestoresTheSameMesh) {
  FoamMesh m = make_double_bubble(3, 1.0).mesh;
  for (Label r = 1; r <= 2; ++r) m.regions().set_closed(r, 1.0);
  auto& t = m.vertex_attribute("thickness");
  for (VertexId v : m.vertices()) t[v.idx] = v.idx * 0.25;
  m.velocity(VertexId(3)) = Vec3(1, 2, 3);
  FoamMesh copy;
  copy.copy_without_adjacency(m);
  copy.restore_adjacency();
  ASSERT_EQ(copy.vertex_slots(), m.vertex_slots());
  ASSERT_EQ(copy.face_slots(), m.face_slots());
  for (VertexId v : m.vertices()) {
    EXPECT_EQ(copy.position(v), m.position(v));
    EXPECT_EQ(copy.velocity(v), m.velocity(v));
    EXPECT_EQ(copy.vertex_attribute("thickness")[v.idx], t[v.idx]);
    const auto a = m.vertex_faces(v);
    const auto b = copy.vertex_faces(v);
    EXPECT_EQ(std::vector<Index>(a.begin(), a.end()), std::vector<Index>(b.begin(), b.end())) << v.idx;
  }
  for (FaceId f : m.faces()) {
    EXPECT_EQ(copy.tri(f), m.tri(f));
    EXPECT_EQ(copy.labels(f), m.labels(f));
  }
  EXPECT_EQ(copy.regions().closed(), m.regions().closed());
  EXPECT_EQ(validate_message(copy, {.check_intersections = true}), "");
  // A mesh with tombstones is copied whole, adjacency included.
  FoamMesh dirty = m;
  const VertexId extra = dirty.add_vertex(Vec3(9, 9, 9));
  dirty.remove_vertex(extra);
  FoamMesh whole;
  whole.copy_without_adjacency(dirty);
  EXPECT_TRUE(whole.has_tombstones());
  for (VertexId v : m.vertices()) EXPECT_EQ(whole.vertex_faces(v).size(), m.vertex_faces(v).size());
}
