// Geometry kernels: area gradient, lumped masses, region volumes, edges, the exact no-crossing
// check.
#include <benchmark/benchmark.h>

#include "bench_meshes.hpp"
#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"

namespace plateau::bench {
namespace {

void BM_AreaGradient(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  for (auto _ : state) ::benchmark::DoNotOptimize(area_gradient(mesh));
  count_vertices(state, mesh);
}
BENCHMARK(BM_AreaGradient)->Apply(bubble_sizes);

void BM_LumpedMasses(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  for (auto _ : state) ::benchmark::DoNotOptimize(lumped_masses(mesh));
  count_vertices(state, mesh);
}
BENCHMARK(BM_LumpedMasses)->Apply(bubble_sizes);

void BM_RegionVolumes(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  for (auto _ : state) ::benchmark::DoNotOptimize(region_volumes(mesh));
  count_vertices(state, mesh);
}
BENCHMARK(BM_RegionVolumes)->Apply(bubble_sizes);

void BM_BuildEdges(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  for (auto _ : state) ::benchmark::DoNotOptimize(build_edges(mesh));
  count_vertices(state, mesh);
}
BENCHMARK(BM_BuildEdges)->Apply(bubble_sizes);

/// The exact no-crossing test of every triangle pair (intersect.hpp), as run at the end of a run.
void BM_FindIntersectingPairs(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  for (auto _ : state) {
    const auto pairs =
        find_intersecting_pairs(mesh.positions(), mesh.triangles(), mesh.face_alive());
    if (!pairs.empty()) state.SkipWithError("the benchmark mesh has crossing triangles");
    ::benchmark::DoNotOptimize(pairs.data());
  }
  count_vertices(state, mesh);
}
BENCHMARK(BM_FindIntersectingPairs)->Apply(bubble_sizes);

/// validate() with the exact intersection check: what `plateau run --check` adds to every step.
void BM_ValidateWithIntersections(::benchmark::State& state) {
  const FoamMesh& mesh = bubble(static_cast<int>(state.range(0))).mesh;
  ValidateOptions vo;
  vo.check_intersections = true;
  for (auto _ : state) mesh.validate(vo);
  count_vertices(state, mesh);
}
BENCHMARK(BM_ValidateWithIntersections)->Apply(bubble_sizes);

}  // namespace
}  // namespace plateau::bench
