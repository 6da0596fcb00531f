#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <string>

#include "plateau/edges.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"
#include "tracker/topology_ops.hpp"

using namespace plateau;

namespace {

const ValidateOptions kFull{.check_intersections = true};

/// A box of nx × ny × nz unit cells, cell k labelled k + 1 (closed, target = its volume), in air 0.
FoamMesh cells(int nx, int ny, int nz, int resolution) {
  std::vector<Label> labels(static_cast<std::size_t>(nx * ny * nz));
  for (std::size_t k = 0; k < labels.size(); ++k) labels[k] = static_cast<Label>(k + 1);
  FoamMesh m = make_cell_complex(nx, ny, nz, labels, 1.0, resolution);
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  for (Label r : m.regions().closed()) m.regions()[r].target_volume = vol[static_cast<std::size_t>(r)];
  return m;
}

PopOptions popping(double pull_apart) {
  PopOptions o;
  o.pull_apart = pull_apart;
  return o;
}

Index max_faces_per_edge(const FoamMesh& m) {
  return count_junctions(m, build_edges(m)).max_faces_per_edge;
}

bool share_a_face(const FoamMesh& m, Label a, Label b) {
  for (FaceId f : m.faces()) {
    if (m.labels(f).touches(a) && m.labels(f).touches(b)) return true;
  }
  return false;
}

/// Stretches the xy-plane by `a` along (1, 1) and by `b` along (1, -1).
void stretch_diagonal(FoamMesh& m, double a, double b) {
  const Vec3 u = Vec3(1, 1, 0).normalized();
  const Vec3 w = Vec3(1, -1, 0).normalized();
  for (VertexId v : m.vertices()) {
    const Vec3 x = m.position(v);
    m.position(v) = a * x.dot(u) * u + b * x.dot(w) * w + Vec3(0, 0, x.z());
  }
}

/// Pops vertices pass after pass until none pops (at most `max_passes`), validating after every
/// pop. A pop moves each face at the popped vertex by p/2 and adds triangles through it, so a
/// region's volume changes by at most (p/6) × the area of its faces there: that bound is summed
/// into `bound` (indexed by label).
int pop_until_quiet(FoamMesh& m, const PopOptions& opt, std::vector<double>& bound,
                    std::vector<PopInfo>* pops = nullptr, int max_passes = 30) {
  FaceGrid grid(m, 1.0);
  const RewriteRules rules;
  int total = 0;
  for (int pass = 0; pass < max_passes; ++pass) {
    int done = 0;
    const Index n = m.vertex_slots();
    for (Index v = 0; v < n; ++v) {
      if (!pop_candidate(m, v)) continue;
      std::map<Label, double> area;
      for (Index f : m.vertex_faces(VertexId(v))) {
        area[m.labels(FaceId(f)).front] += face_area(m, FaceId(f));
        area[m.labels(FaceId(f)).back] += face_area(m, FaceId(f));
      }
      PopInfo info;
      if (!pop_vertex(m, v, opt, rules, &grid, &info).empty()) continue;
      EXPECT_GT(info.area_drop, 0);
      [&] { ASSERT_NO_THROW(m.validate(kFull)) << "after popping vertex " << v; }();
      for (const auto& [r, a] : area) {
        if (static_cast<std::size_t>(r) >= bound.size()) bound.resize(static_cast<std::size_t>(r) + 1, 0.0);
        bound[static_cast<std::size_t>(r)] += opt.pull_apart / 6.0 * a;
      }
      if (pops) pops->push_back(info);
      ++done;
    }
    total += done;
    if (done == 0) break;
  }
  return total;
}

/// Pull-apart distance of the pops of popped_stretched_edge(): 0.2 L.
constexpr double kStretchedPull = 0.2 / 3.0;

/// The four-cell edge of cells(2, 2, 1, 3), stretched by 1.25 along (1, 1) and 0.8 along (1, -1),
/// popped until quiet with kStretchedPull (bounds and pops as pop_until_quiet gives them).
FoamMesh popped_stretched_edge(std::vector<double>& bound, std::vector<PopInfo>& pops) {
  FoamMesh m = cells(2, 2, 1, 3);
  stretch_diagonal(m, 1.25, 0.8);
  pop_until_quiet(m, popping(kStretchedPull), bound, &pops);
  return m;
}

void expect_volume_change_within(const FoamMesh& m, const std::vector<double>& before,
                                 const std::vector<double>& bound) {
  const auto after = region_volumes(m);
  for (Label r : m.regions().closed()) {
    const auto k = static_cast<std::size_t>(r);
    const double b = k < bound.size() ? bound[k] : 0.0;
    EXPECT_LE(std::abs(after[k] - before[k]), b + 1e-14) << "region " << r;
  }
}

}  // namespace

TEST(T1, FourFilmEdgeOfFourCellsIsResolved) {
  // Cells 1 2 / 3 4 around the z axis: the axis carries four films, and the diagonal cells (1, 4)
  // and (2, 3) touch only along it.
  FoamMesh m = cells(2, 2, 1, 3);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_EQ(max_faces_per_edge(m), 4);
  const double L = 1.0 / 3.0;
  const double area = total_area(m);
  const auto vol = region_volumes(m);
  PopOptions opt = popping(0.2 * L);
  std::vector<double> bound;
  const int pops = pop_until_quiet(m, opt, bound);
  // Every vertex on the axis pops: the two interior ones and the two on the top and bottom.
  EXPECT_EQ(pops, 4);
  EXPECT_EQ(max_faces_per_edge(m), 3);
  EXPECT_LT(total_area(m), area);
  // One diagonal pair now shares a film, the other is pulled apart.
  EXPECT_NE(share_a_face(m, 1, 4), share_a_face(m, 2, 3));
  expect_volume_change_within(m, vol, bound);
  for (Index v = 0; v < m.vertex_slots(); ++v) EXPECT_FALSE(pop_candidate(m, v)) << v;
}

TEST(T1, PassFunctionPopsInIndexOrderAndLogs) {
  FoamMesh m = cells(2, 2, 1, 3);
  FoamMesh twin = m;
  const PopOptions opt = popping(0.2 / 3.0);
  FaceGrid grid(m, 1.0);
  std::vector<std::string> log;
  int total = 0;
  for (int pass = 0; pass < 10; ++pass) {
    const int n = pop_vertices(m, opt, RewriteRules{}, &grid, &log);
    ASSERT_NO_THROW(m.validate(kFull));
    total += n;
    if (n == 0) break;
  }
  EXPECT_EQ(total, 4);
  EXPECT_EQ(log.size(), 4u);
  EXPECT_EQ(max_faces_per_edge(m), 3);
  // Deterministic: the same input gives the same mesh.
  FaceGrid grid2(twin, 1.0);
  while (pop_vertices(twin, opt, RewriteRules{}, &grid2) > 0) {
  }
  ASSERT_EQ(twin.vertex_slots(), m.vertex_slots());
  for (Index v = 0; v < m.vertex_slots(); ++v) EXPECT_EQ(twin.position(VertexId(v)), m.position(VertexId(v)));
}

TEST(T1, LatticeCornerOfEightCellsIsResolved) {
  FoamMesh m = cells(2, 2, 2, 2);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_EQ(max_faces_per_edge(m), 4);
  const double L = 0.5;
  const double area = total_area(m);
  const auto vol = region_volumes(m);
  std::vector<double> bound;
  const int pops = pop_until_quiet(m, popping(0.2 * L), bound);
  EXPECT_GT(pops, 0);
  EXPECT_EQ(max_faces_per_edge(m), 3);
  EXPECT_LT(total_area(m), area);
  expect_volume_change_within(m, vol, bound);
  // What is left are vertices where every pop would raise the area of this unrelaxed geometry
  // (e.g. six cells around a point, the opposite ones apart, all edges triple): the flow has to
  // move them before a pop pays.
  for (Index v = 0; v < m.vertex_slots(); ++v) {
    if (!pop_candidate(m, v)) continue;
    FoamMesh c = m;
    FaceGrid grid(c, 1.0);
    EXPECT_EQ(pop_vertex(c, v, popping(0.2 * L), RewriteRules{}, &grid), "would not lower the area") << v;
  }
}

TEST(T1, ShortBorderCollapsedThenPoppedGivesThePerpendicularBorder) {
  // Stretched along (1, 1), cells 1 and 4 have the narrow corners at the axis: popping pulls them
  // apart and a short 2|3 film forms between them.
  const double p = kStretchedPull;
  std::vector<double> bound;
  std::vector<PopInfo> pops;
  FoamMesh m = popped_stretched_edge(bound, pops);
  ASSERT_EQ(pops.size(), 4u);
  for (const PopInfo& i : pops) EXPECT_TRUE((i.s == 1 && i.t == 4) || (i.s == 4 && i.t == 1));
  ASSERT_TRUE(share_a_face(m, 2, 3));
  ASSERT_FALSE(share_a_face(m, 1, 4));
  // Now squeeze along (1, 1): the 2|3 film gets short (below the T1 length p/2 used here) and
  // cells 2 and 3 get the narrow corners. Collapsing its rungs needs the T1 length; without it the
  // collapse is refused.
  stretch_diagonal(m, 0.32, 1.5625);
  ASSERT_NO_THROW(m.validate(kFull));
  FaceGrid grid(m, 1.0);
  for (const PopInfo& i : pops) {
    const double len = (m.position(VertexId(i.copy_s)) - m.position(VertexId(i.copy_t))).norm();
    ASSERT_LT(len, 0.5 * p);
    EXPECT_FALSE(collapse_edge(m, i.copy_s, i.copy_t, RewriteRules{}, &grid).empty());
    EXPECT_FALSE(collapse_edge(m, i.copy_s, i.copy_t, RewriteRules{}, &grid, 0.5 * len).empty());
    ASSERT_EQ(collapse_edge(m, i.copy_s, i.copy_t, RewriteRules{}, &grid, 0.5 * p), "");
    ASSERT_NO_THROW(m.validate(kFull));
  }
  EXPECT_FALSE(share_a_face(m, 2, 3));
  EXPECT_EQ(max_faces_per_edge(m), 4);
  m.compact();
  pops.clear();
  const double area = total_area(m);
  pop_until_quiet(m, popping(p), bound, &pops);
  ASSERT_EQ(pops.size(), 4u);
  for (const PopInfo& i : pops) EXPECT_TRUE((i.s == 2 && i.t == 3) || (i.s == 3 && i.t == 2));
  // The perpendicular border: 1 and 4 now share a film, 2 and 3 do not.
  EXPECT_TRUE(share_a_face(m, 1, 4));
  EXPECT_FALSE(share_a_face(m, 2, 3));
  EXPECT_EQ(max_faces_per_edge(m), 3);
  EXPECT_LT(total_area(m), area);
}

TEST(T1, CollapseThatWouldRebuildThePoppedPointIsRefused) {
  // Right after the pops of the stretched four-cell edge, each new 2|3 border is where the pop
  // lowered the area. At the top and bottom faces the copies are quad points (air meets the
  // cells there): merging them again below the T1 length would raise the area, so that T1
  // collapse is refused and the mesh is left as it was.
  const double p = kStretchedPull;
  std::vector<double> bound;
  std::vector<PopInfo> pops;
  FoamMesh m = popped_stretched_edge(bound, pops);
  ASSERT_EQ(pops.size(), 4u);
  std::vector<PopInfo> quad;
  for (const PopInfo& i : pops) {
    if (vertex_regions(m, VertexId(i.copy_s)).size() == 4 && vertex_regions(m, VertexId(i.copy_t)).size() == 4) quad.push_back(i);
  }
  ASSERT_EQ(quad.size(), 2u);
  FaceGrid grid(m, 1.0);
  const double area = total_area(m);
  for (const PopInfo& i : quad) {
    ASSERT_LT((m.position(VertexId(i.copy_s)) - m.position(VertexId(i.copy_t))).norm(), 1.01 * p);
    EXPECT_EQ(collapse_edge(m, i.copy_s, i.copy_t, RewriteRules{}, &grid, 1.5 * p), "the T1 collapse would raise the area");
  }
  EXPECT_EQ(total_area(m), area);
  // With the rule off (kept from 1 × the T1 length: never) the same collapse goes through and
  // raises the area; so does one shorter than the length the rule starts from.
  ASSERT_EQ(collapse_edge(m, quad[0].copy_s, quad[0].copy_t, RewriteRules{}, &grid, 1.5 * p, nullptr, 1.0), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_GT(total_area(m), area);
  ASSERT_EQ(collapse_edge(m, quad[1].copy_s, quad[1].copy_t, RewriteRules{}, &grid, 1.5 * p, nullptr, 0.7), "");
  ASSERT_NO_THROW(m.validate(kFull));
}

TEST(T1, StableQuadPointIsNotPopped) {
  // A tetrahedron cut into four cells at its centre: the centre is a quad point where the four
  // cells are pairwise adjacent (six inner films), each corner a border point of three cells.
  FoamMesh m;
  const std::array<Vec3, 4> p{Vec3(1, 1, 1), Vec3(1, -1, -1), Vec3(-1, 1, -1), Vec3(-1, -1, 1)};
  for (const Vec3& x : p) m.add_vertex(x);
  const Index c = m.add_vertex(Vec3(0.05, -0.02, 0.03)).idx;  // off-centre: not a special position
  // Cell k + 1 is the cone from the centre over the outer face opposite corner k.
  auto cell = [](int k) { return static_cast<Label>(k + 1); };
  for (int k = 0; k < 4; ++k) {
    std::array<Index, 3> t{};
    int n = 0;
    for (int j = 0; j < 4; ++j) {
      if (j != k) t[n++] = j;
    }
    // Outer face, oriented outwards (front = air 0).
    const Vec3 nrm = triangle_area_normal(p[t[0]], p[t[1]], p[t[2]]);
    if (nrm.dot(p[t[0]] - p[k]) < 0) std::swap(t[1], t[2]);
    m.add_face({t[0], t[1], t[2]}, {0, cell(k)});
  }
  for (int i = 0; i < 4; ++i) {
    for (int j = i + 1; j < 4; ++j) {
      // Inner face (c, i, j) separates the two cells containing corners i and j.
      std::array<int, 2> other{};
      int n = 0;
      for (int k = 0; k < 4; ++k) {
        if (k != i && k != j) other[n++] = k;
      }
      // Cell of other[0] is opposite corner other[0]: it lies on the side of other[1].
      Tri t{c, i, j};
      const Vec3 nrm = triangle_area_normal(m.position(VertexId(c)), p[i], p[j]);
      const bool towards_second = nrm.dot(p[other[1]] - p[i]) > 0;
      // The normal points from back into front; the cell opposite other[0] contains corner other[1].
      m.add_face(t, towards_second ? FaceLabels{cell(other[0]), cell(other[1])}
                                   : FaceLabels{cell(other[1]), cell(other[0])});
    }
  }
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  for (Label r = 1; r <= 4; ++r) m.regions().set_closed(r, vol[static_cast<std::size_t>(r)]);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_EQ(classify_vertex(m, VertexId(c)), VertexClass::Quad);
  EXPECT_FALSE(pop_candidate(m, c));
  FaceGrid grid(m, 1.0);
  EXPECT_EQ(pop_vertex(m, c, popping(0.1), RewriteRules{}, &grid),
            "every region pair is adjacent at the vertex");
  EXPECT_EQ(pop_vertices(m, popping(0.1), RewriteRules{}, &grid), 0);
  EXPECT_EQ(m.num_vertices(), 5);
}

namespace {

/// Five cells meeting at the origin, as a border between two quad points leaves them when it
/// collapses: cell 1 above a cone over the origin, cell 2 below its mirror image, cells 3, 4, 5 in
/// the wedges between three vertical films at 0, 120 and 240 degrees; all inside a bipyramid of
/// air 0 (apexes (0, 0, ±1), equator of radius 1). Cells 1 and 2 touch only at the origin, vertex 0.
FoamMesh five_cells_at_a_point() {
  FoamMesh m;
  m.add_vertex(Vec3::Zero());
  const Index top = m.add_vertex(Vec3(0, 0, 1)).idx;
  const Index bottom = m.add_vertex(Vec3(0, 0, -1)).idx;
  std::array<Index, 3> eq{}, up{}, down{};
  for (int k = 0; k < 3; ++k) {
    const double a = 2.0 * std::numbers::pi * k / 3.0;
    const Vec3 d(std::cos(a), std::sin(a), 0);
    eq[k] = m.add_vertex(d).idx;
    up[k] = m.add_vertex(0.5 * d + Vec3(0, 0, 0.5)).idx;
    down[k] = m.add_vertex(0.5 * d - Vec3(0, 0, 0.5)).idx;
  }
  // A point inside each region, to orient every face (normal from back into front).
  auto inside = [](Label r) -> Vec3 {
    if (r == 1) return Vec3(0, 0, 0.4);
    if (r == 2) return Vec3(0, 0, -0.4);
    const double a = 2.0 * std::numbers::pi * (r - 3 + 0.5) / 3.0;
    return Vec3(0.3 * std::cos(a), 0.3 * std::sin(a), 0);
  };
  auto face = [&](Index a, Index b, Index c, Label x, Label y) {
    const Vec3 pa = m.position(VertexId(a));
    const Vec3 n = triangle_area_normal(pa, m.position(VertexId(b)), m.position(VertexId(c)));
    const Vec3 g = (pa + m.position(VertexId(b)) + m.position(VertexId(c))) / 3.0;
    // Air is outside the convex bipyramid: away from the origin.
    const Vec3 towards_x = x == 0 ? g : Vec3(inside(x) - g);
    m.add_face({a, b, c}, n.dot(towards_x) > 0 ? FaceLabels{x, y} : FaceLabels{y, x});
  };
  for (int k = 0; k < 3; ++k) {
    const int j = (k + 1) % 3;
    const Label cell = static_cast<Label>(3 + k);  // between the films at eq[k] and eq[j]
    const Label before = static_cast<Label>(3 + (k + 2) % 3);
    face(0, up[k], up[j], 1, cell);
    face(0, down[k], down[j], 2, cell);
    face(0, up[k], eq[k], before, cell);
    face(0, eq[k], down[k], before, cell);
    face(top, up[k], up[j], 0, 1);
    face(bottom, down[k], down[j], 0, 2);
    face(up[k], eq[k], eq[j], 0, cell);
    face(up[k], eq[j], up[j], 0, cell);
    face(down[k], eq[k], eq[j], 0, cell);
    face(down[k], eq[j], down[j], 0, cell);
  }
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  for (Label r = 1; r <= 5; ++r) m.regions().set_closed(r, vol[static_cast<std::size_t>(r)]);
  return m;
}

}  // namespace

TEST(T1, FivefoldPointAfterABorderCollapseOpensIntoATriangularFilm) {
  FoamMesh m = five_cells_at_a_point();
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_TRUE(pop_candidate(m, 0));
  ASSERT_FALSE(share_a_face(m, 1, 2));
  const double area = total_area(m);
  const auto before = region_volumes(m);
  double at_vertex = 0;
  for (Index f : m.vertex_faces(VertexId(0))) at_vertex += face_area(m, FaceId(f));
  const double p = 0.2;
  PopOptions opt = popping(p);
  const std::vector<Index> merged{0};  // as if a T1 collapse had just made it
  opt.merged = &merged;
  // On this coarse fan each corner drags a whole face of cell 1 and one of cell 2 with it, and the
  // area rises by about six times the new film's: allowed here to test the construction.
  opt.max_film_rise = 10;
  FaceGrid grid(m, 1.0);
  PopInfo info;
  ASSERT_EQ(pop_vertex(m, 0, opt, RewriteRules{}, &grid, &info), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_EQ(info.corners, 3);
  EXPECT_TRUE((info.s == 1 && info.t == 2) || (info.s == 2 && info.t == 1));
  // The forward T1: cells 1 and 2 now share a film, an equilateral triangle of side p (its corners
  // sit on the three vertical films, by symmetry at p/sqrt(3) from the axis, at height 0).
  ASSERT_TRUE(share_a_face(m, 1, 2));
  double film = 0;
  for (FaceId f : m.faces()) {
    if (m.labels(f).touches(1) && m.labels(f).touches(2)) film += face_area(m, f);
  }
  EXPECT_NEAR(film, std::sqrt(3.0) / 4.0 * p * p, 1e-12);
  EXPECT_NEAR(area - total_area(m), info.area_drop, 1e-12);
  // Every corner is a stable quad point and every edge a film or a Plateau border.
  EXPECT_EQ(max_faces_per_edge(m), 3);
  for (VertexId v : m.vertices()) EXPECT_FALSE(pop_candidate(m, v.idx)) << v.idx;
  for (Index c : {info.copy_s, info.copy_t}) {
    EXPECT_EQ(vertex_regions(m, VertexId(c)).size(), 4u);
    EXPECT_NEAR(m.position(VertexId(c)).norm(), p / std::sqrt(3.0), 1e-12);
    EXPECT_NEAR(m.position(VertexId(c)).z(), 0.0, 1e-12);
  }
  // Each moved face sweeps at most a tetrahedron of height p/sqrt(3) over its base; the new
  // triangles lie in the plane through the old vertex.
  const auto after = region_volumes(m);
  for (Label r = 1; r <= 5; ++r) {
    EXPECT_LE(std::abs(after[static_cast<std::size_t>(r)] - before[static_cast<std::size_t>(r)]),
              p / std::sqrt(3.0) / 3.0 * at_vertex)
        << "region " << r;
  }
}

TEST(T1, FilmPopThatRaisesTheAreaTooMuchGivesWayToTheTwoCopyPop) {
  // The same point, without a collapse and with one under the default rise limit (the film's own
  // area): the film pop would raise the area by about six times that, so the two-copy pop that
  // lowers it is taken, rebuilding the border of cells 3, 4, 5 between two quad points.
  const std::vector<Index> merged{0};
  for (bool after_collapse : {false, true}) {
    FoamMesh m = five_cells_at_a_point();
    const double area = total_area(m);
    PopOptions opt = popping(0.2);
    if (after_collapse) opt.merged = &merged;
    FaceGrid grid(m, 1.0);
    PopInfo info;
    ASSERT_EQ(pop_vertex(m, 0, opt, RewriteRules{}, &grid, &info), "");
    ASSERT_NO_THROW(m.validate(kFull));
    EXPECT_EQ(info.corners, 2);
    EXPECT_GT(info.area_drop, 0);
    EXPECT_NEAR(area - total_area(m), info.area_drop, 1e-12);
    EXPECT_FALSE(share_a_face(m, 1, 2));
    EXPECT_EQ(m.edge_faces(VertexId(info.copy_s), VertexId(info.copy_t)).size(), 3u);
    for (Index c : {info.copy_s, info.copy_t}) EXPECT_EQ(vertex_regions(m, VertexId(c)).size(), 4u);
  }
}

TEST(T1, ConstrainedAndProtectedVerticesAreNotPopped) {
  FoamMesh m = cells(2, 2, 1, 2);
  // The middle of the four-film axis (0, 0, 0).
  Index mid = -1;
  for (VertexId v : m.vertices()) {
    if (m.position(v).norm() < 1e-12) mid = v.idx;
  }
  ASSERT_GE(mid, 0);
  ASSERT_TRUE(pop_candidate(m, mid));
  const PopOptions opt = popping(0.1);
  FaceGrid grid(m, 1.0);
  {
    FoamMesh c = m;
    c.set_constrained(VertexId(mid), true);
    ASSERT_NO_THROW(c.validate(kFull));
    EXPECT_FALSE(pop_candidate(c, mid));
    FaceGrid g(c, 1.0);
    EXPECT_EQ(pop_vertex(c, mid, opt, RewriteRules{}, &g), "constrained");
  }
  {
    FoamMesh c = m;
    c.vertex_attribute("welded")[static_cast<std::size_t>(mid)] = 3;
    PopOptions prot = opt;
    prot.protect_attribute = "welded";
    FaceGrid g(c, 1.0);
    EXPECT_EQ(pop_vertex(c, mid, prot, RewriteRules{}, &g), "protected");
    // The pass pops the other axis vertices (top and bottom) but never the protected one.
    EXPECT_EQ(pop_vertices(c, prot, RewriteRules{}, &g), 2);
    EXPECT_TRUE(c.alive(VertexId(mid)));
    EXPECT_TRUE(pop_candidate(c, mid));
    EXPECT_NO_THROW(c.validate(kFull));
    // Once the protection has run out it pops.
    c.vertex_attribute("welded")[static_cast<std::size_t>(mid)] = 0;
    EXPECT_EQ(pop_vertex(c, mid, prot, RewriteRules{}, &g), "");
  }
  EXPECT_EQ(pop_vertex(m, mid, opt, RewriteRules{}, &grid), "");
  EXPECT_FALSE(m.alive(VertexId(mid)));
  EXPECT_NO_THROW(m.validate(kFull));
}

TEST(T1, PopKeepsVelocityAndChangesVolumesByTheSweptTetrahedra) {
  FoamMesh m = cells(2, 2, 1, 2);
  Index mid = -1;
  for (VertexId v : m.vertices()) {
    if (m.position(v).norm() < 1e-12) mid = v.idx;
  }
  ASSERT_GE(mid, 0);
  m.velocity(VertexId(mid)) = Vec3(0.1, 0.2, 0.3);
  const FoamMesh before = m;
  FaceGrid grid(m, 1.0);
  PopInfo info;
  ASSERT_EQ(pop_vertex(m, mid, popping(0.1), RewriteRules{}, &grid, &info), "");
  // Each face (v, a, b) moved to copy c sweeps the tetrahedron (v, a, b, c); the new triangles
  // contain the segment through v and sweep nothing. So every region's volume changes by exactly
  // the sum of its swept tetrahedra (signed: + where the region is the face's back).
  std::vector<double> expected(static_cast<std::size_t>(before.regions().size()), 0.0);
  const Vec3 x = before.position(VertexId(mid));
  for (Index f : before.vertex_faces(VertexId(mid))) {
    const Tri& t = before.tri(FaceId(f));
    int k = 0;
    while (t[k] != mid) ++k;
    const Vec3 a = before.position(VertexId(t[(k + 1) % 3])) - x;
    const Vec3 b = before.position(VertexId(t[(k + 2) % 3])) - x;
    const FaceLabels l = before.labels(FaceId(f));
    const Index copy = l.touches(info.s) ? info.copy_s : info.copy_t;
    const double swept = (m.position(VertexId(copy)) - x).dot(a.cross(b)) / 6.0;
    expected[static_cast<std::size_t>(l.back)] += swept;
    expected[static_cast<std::size_t>(l.front)] -= swept;
  }
  const auto v0 = region_volumes(before);
  const auto v1 = region_volumes(m);
  for (Label r = 1; r <= 4; ++r) {
    const auto k = static_cast<std::size_t>(r);
    EXPECT_NE(v1[k], v0[k]);
    EXPECT_NEAR(v1[k] - v0[k], expected[k], 1e-15) << r;
  }
  const Vec3 a = m.position(VertexId(info.copy_s));
  const Vec3 b = m.position(VertexId(info.copy_t));
  EXPECT_NEAR((a - b).norm(), 0.1, 1e-15);
  EXPECT_NEAR((0.5 * (a + b)).norm(), 0.0, 1e-15);
  EXPECT_EQ(m.velocity(VertexId(info.copy_s)), Vec3(0.1, 0.2, 0.3));
  EXPECT_EQ(m.velocity(VertexId(info.copy_t)), Vec3(0.1, 0.2, 0.3));
  // The copy of s carries exactly the faces bounding s (and t likewise).
  for (Index f : m.vertex_faces(VertexId(info.copy_s))) EXPECT_FALSE(m.labels(FaceId(f)).touches(info.t));
  for (Index f : m.vertex_faces(VertexId(info.copy_t))) EXPECT_FALSE(m.labels(FaceId(f)).touches(info.s));
  EXPECT_NO_THROW(m.validate(kFull));
}

TEST(T1, RefusedPopsAreCountedByReason) {
  FoamMesh m = cells(2, 2, 1, 2);
  std::int64_t candidates = 0;
  for (VertexId v : m.vertices()) candidates += pop_candidate(m, v.idx) ? 1 : 0;
  ASSERT_GT(candidates, 0);
  // No new triangle can have every angle above 86°: every candidate is refused, for that reason.
  RewriteRules strict;
  strict.min_angle_rad = 1.5;
  FaceGrid grid(m, 1.0);
  std::map<std::string, std::int64_t> refused;
  EXPECT_EQ(pop_vertices(m, popping(0.1), strict, &grid, nullptr, &refused), 0);
  ASSERT_EQ(refused.size(), 1u);
  EXPECT_EQ(refused.begin()->first, "would create a triangle angle below the minimum");
  EXPECT_EQ(refused.begin()->second, candidates);
  EXPECT_NO_THROW(m.validate(kFull));
}

namespace {

/// The vertex of m at x (exactly), or -1.
Index vertex_at(const FoamMesh& m, const Vec3& x) {
  for (VertexId v : m.vertices()) {
    if ((m.position(v) - x).norm() < 1e-12) return v.idx;
  }
  return -1;
}

Index faces_on_edge(const FoamMesh& m, Index a, Index b) {
  Index n = 0;
  for (Index f : m.vertex_faces(VertexId(a))) n += edge_orientation(m.tri(FaceId(f)), a, b) != 0 ? 1 : 0;
  return n;
}

/// The upper half of the four-film axis of cells(2, 2, 1, 2), from (0, 0, 0) to (0, 0, 0.5).
std::pair<Index, Index> upper_axis_edge(const FoamMesh& m) {
  return {vertex_at(m, Vec3(0, 0, 0)), vertex_at(m, Vec3(0, 0, 0.5))};
}

}  // namespace

TEST(EdgeT1, FourFilmEdgeOpensIntoAFilmBetweenTwoDiagonalCells) {
  // The upper half of the four-film axis of cells 1 2 / 3 4.
  FoamMesh m = cells(2, 2, 1, 2);
  const auto [a, b] = upper_axis_edge(m);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  ASSERT_EQ(faces_on_edge(m, a, b), 4);
  ASSERT_TRUE(edge_pop_candidate(m, a, b, 4));
  m.velocity(VertexId(a)) = Vec3(0.2, 0, 0);
  m.velocity(VertexId(b)) = Vec3(0, 0, 0.4);
  const double area = total_area(m);
  const auto vol = region_volumes(m);
  std::map<Label, double> edge_area;
  for (Index f : m.vertex_faces(VertexId(a))) {
    if (edge_orientation(m.tri(FaceId(f)), a, b) == 0) continue;
    edge_area[m.labels(FaceId(f)).front] += face_area(m, FaceId(f));
    edge_area[m.labels(FaceId(f)).back] += face_area(m, FaceId(f));
  }
  const double p = 0.1;
  FaceGrid grid(m, 1.0);
  EdgePopInfo info;
  ASSERT_EQ(pop_edge(m, a, b, popping(p), RewriteRules{}, &grid, &info), "");
  ASSERT_NO_THROW(m.validate(kFull));
  // The new film joins two diagonal cells (1 and 4, or 2 and 3: labels summing to 5).
  EXPECT_EQ(info.w_i + info.w_j, 5);
  EXPECT_TRUE(share_a_face(m, info.w_i, info.w_j));
  EXPECT_NE(share_a_face(m, 1, 4), share_a_face(m, 2, 3));
  // The reported drop is the exact change of the total area (to rounding).
  EXPECT_GT(info.area_drop, 0);
  EXPECT_NEAR(area - total_area(m), info.area_drop, 1e-12 * area);
  // The new film is the rhombus with diagonals p and the edge's length 0.5.
  double film = 0;
  for (FaceId f : m.faces()) {
    const FaceLabels l = m.labels(f);
    if (l.touches(info.w_i) && l.touches(info.w_j)) film += face_area(m, f);
  }
  EXPECT_NEAR(film, 0.5 * p * 0.5, 1e-15);
  // The copies straddle the old midpoint, p apart and perpendicular to the edge, with the mean
  // of the ends' velocities.
  const Vec3 c0 = m.position(VertexId(info.copy0));
  const Vec3 c1 = m.position(VertexId(info.copy1));
  EXPECT_NEAR((c0 - c1).norm(), p, 1e-15);
  EXPECT_NEAR((0.5 * (c0 + c1) - Vec3(0, 0, 0.25)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((c0 - c1).z(), 0.0, 1e-15);
  EXPECT_EQ(m.velocity(VertexId(info.copy0)), Vec3(0.1, 0, 0.2));
  // The old edge is gone; its ends and the copies are joined by Plateau borders, and the copies
  // by the new film.
  EXPECT_EQ(faces_on_edge(m, a, b), 0);
  for (Index c : {info.copy0, info.copy1}) {
    EXPECT_EQ(faces_on_edge(m, a, c), 3);
    EXPECT_EQ(faces_on_edge(m, b, c), 3);
  }
  EXPECT_EQ(faces_on_edge(m, info.copy0, info.copy1), 2);
  // Volumes move only by the tetrahedra the split faces sweep (each corner moves p/2).
  const auto after = region_volumes(m);
  for (Label r = 1; r <= 4; ++r) {
    const auto k = static_cast<std::size_t>(r);
    EXPECT_LE(std::abs(after[k] - vol[k]), p / 6.0 * edge_area[r] + 1e-15) << r;
  }
}

TEST(EdgeT1, PassOpensEveryFourFilmEdgeAndVertexPopsFinish) {
  FoamMesh m = cells(2, 2, 1, 2);
  const double area = total_area(m);
  FaceGrid grid(m, 1.0);
  std::vector<std::string> log;
  std::map<std::string, std::int64_t> refused;
  // The axis is two edges of four films; nothing else has more than three.
  EXPECT_EQ(pop_edges(m, popping(0.1), RewriteRules{}, &grid, &log, &refused), 2);
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_TRUE(refused.empty());
  ASSERT_EQ(log.size(), 2u);
  EXPECT_NE(log[0].find("of 4 films opened into a film between regions"), std::string::npos) << log[0];
  EXPECT_EQ(max_faces_per_edge(m), 3);
  EXPECT_EQ(pop_edges(m, popping(0.1), RewriteRules{}, &grid), 0);
  // The middle vertex may still be a point contact of two cells: vertex pops take it from here.
  std::vector<double> bound;
  pop_until_quiet(m, popping(0.1), bound);
  EXPECT_EQ(max_faces_per_edge(m), 3);
  for (Index v = 0; v < m.vertex_slots(); ++v) EXPECT_FALSE(pop_candidate(m, v)) << v;
  EXPECT_LT(total_area(m), area);
}

TEST(EdgeT1, WireEdgesStayAndAConstrainedEndStaysPut) {
  FoamMesh m = cells(2, 2, 1, 2);
  const auto [a, b] = upper_axis_edge(m);
  ASSERT_GE(a, 0);
  ASSERT_GE(b, 0);
  {
    FoamMesh c = m;
    c.set_constrained(VertexId(a), true);
    c.set_constrained(VertexId(b), true);
    EXPECT_FALSE(edge_pop_candidate(c, a, b, 4));
    FaceGrid g(c, 1.0);
    EXPECT_EQ(pop_edge(c, a, b, popping(0.1), RewriteRules{}, &g), "both ends constrained");
  }
  {
    FoamMesh c = m;
    c.vertex_attribute("welded")[static_cast<std::size_t>(b)] = 2;
    PopOptions prot = popping(0.1);
    prot.protect_attribute = "welded";
    FaceGrid g(c, 1.0);
    EXPECT_EQ(pop_edge(c, a, b, prot, RewriteRules{}, &g), "protected");
  }
  m.set_constrained(VertexId(b), true);
  const Vec3 xb = m.position(VertexId(b));
  FaceGrid grid(m, 1.0);
  ASSERT_EQ(pop_edge(m, a, b, popping(0.1), RewriteRules{}, &grid), "");
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_TRUE(m.constrained(VertexId(b)));
  EXPECT_EQ(m.position(VertexId(b)), xb);
}
