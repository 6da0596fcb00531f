// The clearance grid: every live face whose box overlaps a query box is found, before and after
// faces are moved, added and removed, and nothing dead is returned.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "plateau/generators.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"

using namespace plateau;

namespace {

bool box_overlaps_face(const FoamMesh& m, Index f, const Vec3& lo, const Vec3& hi) {
  const Tri& t = m.tri(FaceId(f));
  Vec3 a = m.position(VertexId(t[0]));
  Vec3 b = a;
  for (int k = 1; k < 3; ++k) {
    a = a.cwiseMin(m.position(VertexId(t[k])));
    b = b.cwiseMax(m.position(VertexId(t[k])));
  }
  return (a.array() <= hi.array()).all() && (lo.array() <= b.array()).all();
}

/// Checks `grid` against a scan of every face for `queries` random boxes; returns how many
/// overlapping faces were expected in all (so callers can see the test was not vacuous).
std::size_t check_queries(const FoamMesh& m, const FaceGrid& grid, std::mt19937& rng, int queries) {
  std::uniform_real_distribution<double> centre(-1.3, 1.3);
  std::uniform_real_distribution<double> half(0.0, 0.4);
  std::size_t expected_total = 0;
  for (int q = 0; q < queries; ++q) {
    const Vec3 c(centre(rng), centre(rng), centre(rng));
    const Vec3 h(half(rng), half(rng), half(rng));
    const Vec3 lo = c - h, hi = c + h;
    const std::vector<Index> got = grid.query(m, lo, hi);
    EXPECT_TRUE(std::is_sorted(got.begin(), got.end()));
    EXPECT_EQ(std::adjacent_find(got.begin(), got.end()), got.end()) << "a face returned twice";
    for (Index f : got) EXPECT_TRUE(m.alive(FaceId(f))) << "dead face " << f << " returned";
    bool any_expected = false;
    for (FaceId f : m.faces()) {
      if (!box_overlaps_face(m, f.idx, lo, hi)) continue;
      any_expected = true;
      ++expected_total;
      EXPECT_TRUE(std::binary_search(got.begin(), got.end(), f.idx)) << "face " << f.idx << " missed by query " << q;
    }
    // any_of agrees with the scan on whether some overlapping face exists.
    const bool any = grid.any_of(m, lo, hi, [&](Index f) { return box_overlaps_face(m, f, lo, hi); });
    EXPECT_EQ(any, any_expected) << "query " << q;
  }
  return expected_total;
}

TEST(FaceGridTest, FindsEveryOverlappingFaceAfterMovesAddsAndRemovals) {
  FoamMesh m = make_cube_bubble(6, 8.0).mesh;  // the cube [-1, 1]^3
  std::mt19937 rng(7);
  FaceGrid grid(m, 0.3);
  EXPECT_GT(check_queries(m, grid, rng, 200), 500u);

  // Move a third of the vertices by up to 0.25 (several cells of 0.3) and list their faces again.
  std::uniform_real_distribution<double> shift(-0.25, 0.25);
  std::vector<Index> touched;
  for (VertexId v : m.vertices()) {
    if (v.idx % 3 != 0) continue;
    m.position(v) += Vec3(shift(rng), shift(rng), shift(rng));
    for (Index f : m.vertex_faces(v)) touched.push_back(f);
  }
  std::sort(touched.begin(), touched.end());
  touched.erase(std::unique(touched.begin(), touched.end()), touched.end());
  for (Index f : touched) grid.insert(m, f);
  EXPECT_GT(check_queries(m, grid, rng, 200), 500u);

  // Remove every fifth face; add faces spanning far vertices (boxes over many new cells).
  for (FaceId f : m.faces()) {
    if (f.idx % 5 == 0) m.remove_face(f);
  }
  const std::vector<VertexId> vs = m.vertices();
  for (std::size_t k = 0; k + 2 < vs.size(); k += 37) {
    const FaceId f = m.add_face({vs[k].idx, vs[(k + 101) % vs.size()].idx, vs[(k + 211) % vs.size()].idx}, {0, 1});
    grid.insert(m, f.idx);
  }
  EXPECT_GT(check_queries(m, grid, rng, 200), 500u);
}

TEST(FaceGridTest, FacesBeyondTwoToTheThirtyOneCellsAreFound) {
  // Cells of 1e-7 around x = 1000: cell coordinates near 1e10, past 32 bits.
  FoamMesh m;
  const Vec3 o(1000.0, -1000.0, 1000.0);
  const VertexId a = m.add_vertex(o);
  const VertexId b = m.add_vertex(o + Vec3(2e-7, 0, 0));
  const VertexId c = m.add_vertex(o + Vec3(0, 2e-7, 0));
  const VertexId d = m.add_vertex(o + Vec3(0, 0, 2e-7));
  const FaceId f = m.add_face({a.idx, b.idx, c.idx}, {0, 1});
  FaceGrid grid(m, 1e-7);
  EXPECT_EQ(grid.query(m, o - Vec3::Constant(1e-8), o + Vec3::Constant(1e-8)), std::vector<Index>{f.idx});
  EXPECT_TRUE(grid.query(m, o + Vec3::Constant(1e-6), o + Vec3::Constant(2e-6)).empty());
  // A face added and one moved later are found too.
  const FaceId g = m.add_face({a.idx, b.idx, d.idx}, {0, 1});
  grid.insert(m, g.idx);
  m.position(c) = o + Vec3(0, 9e-7, 0);
  grid.insert(m, f.idx);
  EXPECT_EQ(grid.query(m, o + Vec3(0, 8e-7, 0), o + Vec3(1e-8, 9e-7, 1e-8)), std::vector<Index>{f.idx});
  EXPECT_EQ(grid.query(m, o + Vec3(0, 0, 1.5e-7), o + Vec3(1e-8, 1e-8, 2e-7)), std::vector<Index>{g.idx});
}

TEST(FaceGridTest, EmptyMeshAnswersNothing) {
  const FoamMesh m;
  const FaceGrid grid(m, 1.0);
  EXPECT_TRUE(grid.query(m, Vec3::Constant(-1), Vec3::Constant(1)).empty());
  EXPECT_FALSE(grid.any_of(m, Vec3::Constant(-1), Vec3::Constant(1), [](Index) { return true; }));
}

}  // namespace
