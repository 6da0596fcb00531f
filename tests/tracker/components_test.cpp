#include <gtest/gtest.h>

#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/topology_ops.hpp"

using namespace plateau;

namespace {

const ValidateOptions kFull{.check_intersections = true};

/// Unit cells with the given labels (0 = air, open; every other label closed with its measured
/// volume times `target_factor` as target).
FoamMesh cells(int nx, int ny, int nz, const std::vector<Label>& labels, double target_factor = 1.0) {
  FoamMesh m = make_cell_complex(nx, ny, nz, labels, 1.0, 1);
  m.regions().set_open(0);
  const auto vol = region_volumes(m);
  for (Label r : m.regions().closed()) {
    m.regions()[r].target_volume = target_factor * vol[static_cast<std::size_t>(r)];
  }
  return m;
}

std::vector<FaceLabels> all_labels(const FoamMesh& m) {
  std::vector<FaceLabels> out;
  for (FaceId f : m.faces()) out.push_back(m.labels(f));
  return out;
}

}  // namespace

TEST(Components, TwoDisjointBubblesOfOneRegionBecomeTwoRegions) {
  // Region 1 is a 2-cell box and, apart from it, a single cell; its target is twice its volume.
  FoamMesh m = cells(4, 1, 1, {1, 0, 1, 1}, 2.0);
  ASSERT_NO_THROW(m.validate(kFull));
  ASSERT_NEAR(m.regions()[1].target_volume, 6.0, 1e-12);
  std::vector<std::string> log;
  EXPECT_EQ(split_region_components(m, &log), 1);
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NO_THROW(m.validate(kFull));
  // The larger piece (x in [0, 2]) keeps label 1; the single cell at x < -1 is the new region 2.
  ASSERT_EQ(m.regions().size(), 3);
  EXPECT_TRUE(m.regions().is_closed(2));
  const auto vol = region_volumes(m);
  EXPECT_NEAR(vol[1], 2.0, 1e-12);
  EXPECT_NEAR(vol[2], 1.0, 1e-12);
  EXPECT_NEAR(m.regions()[1].target_volume, 4.0, 1e-12);
  EXPECT_NEAR(m.regions()[2].target_volume, 2.0, 1e-12);
  for (FaceId f : m.faces()) {
    if (!m.labels(f).touches(2)) continue;
    for (Index v : m.tri(f)) EXPECT_LT(m.position(VertexId(v)).x(), -1.0 + 1e-12);
  }
  // A second call finds nothing more.
  EXPECT_EQ(split_region_components(m), 0);
}

TEST(Components, LobesTouchingAtOneVertexAreSeparatePieces) {
  // Opposite corner cells of a 2×2×2 block share only the centre vertex.
  std::vector<Label> labels(8, 0);
  labels[0] = 1;
  labels[7] = 1;
  FoamMesh m = cells(2, 2, 2, labels);
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_EQ(split_region_components(m), 1);
  EXPECT_NO_THROW(m.validate(kFull));
  const auto vol = region_volumes(m);
  EXPECT_NEAR(vol[1], 1.0, 1e-12);
  EXPECT_NEAR(vol[2], 1.0, 1e-12);
  // Equal volumes: the piece with the smaller face index keeps the label.
  EXPECT_NEAR(m.regions()[1].target_volume + m.regions()[2].target_volume, 2.0, 1e-12);
}

TEST(Components, ConnectedRegionsAreUntouched) {
  // A double bubble, and a bubble holding a smaller one (its boundary is two shells, the inner one
  // a cavity: still one piece of air).
  std::vector<Label> nested(27, 1);
  nested[13] = 2;
  for (FoamMesh m : {cells(2, 1, 1, {1, 2}), cells(3, 3, 3, nested)}) {
    const auto before = all_labels(m);
    const Label regions = m.regions().size();
    EXPECT_EQ(split_region_components(m), 0);
    EXPECT_EQ(m.regions().size(), regions);
    EXPECT_EQ(all_labels(m), before);
  }
}

TEST(Components, CavityGoesWithThePieceAroundIt) {
  // Region 1: a 3×3×3 block holding bubble 2 at its centre, and, beyond a layer of air, a plain
  // 3×3×3 block. The plain block (27) is larger than the hollow one (26) and keeps label 1; the
  // hollow one's outer wall and its cavity wall both get the new label.
  const int nx = 7;
  std::vector<Label> labels(static_cast<std::size_t>(nx * 9), 1);
  for (int y = 0; y < 3; ++y) {
    for (int z = 0; z < 3; ++z) labels[static_cast<std::size_t>(3 + nx * (y + 3 * z))] = 0;
  }
  labels[static_cast<std::size_t>(1 + nx * (1 + 3 * 1))] = 2;
  FoamMesh m = cells(nx, 3, 3, labels);
  ASSERT_NO_THROW(m.validate(kFull));
  EXPECT_EQ(split_region_components(m), 1);
  EXPECT_NO_THROW(m.validate(kFull));
  const auto vol = region_volumes(m);
  EXPECT_NEAR(vol[1], 27.0, 1e-10);
  EXPECT_NEAR(vol[2], 1.0, 1e-10);
  EXPECT_NEAR(vol[3], 26.0, 1e-10);
  EXPECT_NEAR(m.regions()[1].target_volume, 27.0, 1e-10);
  EXPECT_NEAR(m.regions()[3].target_volume, 26.0, 1e-10);
  EXPECT_NEAR(m.regions()[2].target_volume, 1.0, 1e-12);
  // Bubble 2 now sits in region 3.
  for (FaceId f : m.faces()) {
    if (m.labels(f).touches(2)) {
      EXPECT_TRUE(m.labels(f).touches(3));
    }
  }
}
