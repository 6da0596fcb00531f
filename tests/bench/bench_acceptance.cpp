// Benchmark set-ups at sizes too slow for the sanitizer builds: the paper scenes' resolutions
// and scaling fits over two lattice sizes.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <optional>
#include <string>

#include "plateau/bench.hpp"
#include "plateau/error.hpp"

namespace plateau {
namespace {

TEST(BenchAcceptance, PaperScenesReachThePaperAndResearchSizes) {
  const auto vertices_at = [](Scene s, int resolution) -> std::optional<std::int64_t> {
    s.mesh.resolution = resolution;
    try {
      return build_scene(s).mesh.num_vertices();
    } catch (const InputError&) {
      return std::nullopt;  // a resolution the generator rejects
    }
  };
  for (const SceneSizes sizes : {SceneSizes::Paper, SceneSizes::Research}) {
    for (const PaperScene& p : paper_scenes()) {
      const std::optional<Scene> s = load_paper_scene(p, sizes);
      if (!s) continue;  // a built-in scene this build does not have
      const std::int64_t target = sizes == SceneSizes::Paper ? p.vertices : p.research_vertices;
      const std::string what = std::string(p.name) + " (" + sizes_name(sizes) + ")";
      const int r = s->mesh.resolution;
      const std::optional<std::int64_t> n = vertices_at(*s, r);
      ASSERT_TRUE(n.has_value()) << what;
      const std::int64_t error = std::abs(*n - target);
      // Uniform grids cannot hit every count, but the next accepted resolution on either side
      // (within two) comes no closer.
      for (const int dir : {-1, 1}) {
        for (int other = r + dir; other >= 1 && std::abs(other - r) <= 2; other += dir) {
          const std::optional<std::int64_t> m = vertices_at(*s, other);
          if (!m) continue;
          EXPECT_LE(error, std::abs(*m - target)) << what << " " << other;
          break;
        }
      }
      EXPECT_LT(error, target / 5) << what << " at resolution " << r;
    }
  }
}

TEST(BenchAcceptance, ScalingFitsBothSeries) {
  ScalingOptions o;
  o.max_vertices = 400;
  o.max_cells = 8;
  o.warmup = 1;
  o.steps = 2;
  const ScalingResult r = run_scaling(o);
  ASSERT_EQ(r.bubble.size(), 2u);
  ASSERT_EQ(r.lattice.size(), 2u);
  EXPECT_TRUE(r.complete());
  EXPECT_EQ(r.bubble[1].vertices, 386);
  const ScalingPoint& l = r.lattice[1];
  EXPECT_EQ(l.size, 2);
  EXPECT_EQ(l.vertices, 9 * 9 * 9 - 8 * 3 * 3 * 3);  // every grid point but the cells' insides
  EXPECT_EQ(l.faces, 36 * 2 * kLatticeResolution * kLatticeResolution);  // 36 unit faces
  EXPECT_EQ(l.regions, 9);
  EXPECT_TRUE(std::isfinite(r.bubble_exponent));
  EXPECT_TRUE(std::isfinite(r.lattice_exponent));
  EXPECT_TRUE(std::isfinite(r.lattice_vc_exponent));
}

}  // namespace
}  // namespace plateau
