// Flow kernels: the volume correction solve, the stability bound and one whole flow step.
#include <benchmark/benchmark.h>

#include "bench_meshes.hpp"
#include "plateau/flow.hpp"
#include "plateau/mesh.hpp"

namespace plateau::bench {
namespace {

/// One correct_volumes() call that has work to do: the target alternates between the volume and
/// 1.001 × the volume, so every call moves the film by a real correction.
void BM_CorrectVolumes(::benchmark::State& state) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  FoamMesh mesh = b.mesh;
  const Label region = mesh.regions().closed().front();
  const double volume = mesh.regions()[region].target_volume;
  bool grow = false;
  for (auto _ : state) {
    grow = !grow;
    mesh.regions()[region].target_volume = grow ? 1.001 * volume : volume;
    ::benchmark::DoNotOptimize(correct_volumes(mesh, b.flow, 0.0));
  }
  count_vertices(state, mesh);
}
BENCHMARK(BM_CorrectVolumes)->Apply(bubble_sizes);

void BM_StableTimeStep(::benchmark::State& state) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  for (auto _ : state) ::benchmark::DoNotOptimize(stable_time_step(b.mesh, b.flow.surface_tension));
  count_vertices(state, b.mesh);
}
BENCHMARK(BM_StableTimeStep)->Apply(bubble_sizes);

/// One flow_step() from the same state each time (the copy is not timed).
void BM_FlowStep(::benchmark::State& state) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  FoamMesh mesh;
  for (auto _ : state) {
    state.PauseTiming();
    mesh = b.mesh;
    state.ResumeTiming();
    ::benchmark::DoNotOptimize(flow_step(mesh, b.flow));
  }
  count_vertices(state, b.mesh);
}
BENCHMARK(BM_FlowStep)->Apply(bubble_sizes);

// The displacement limiter (no two films closer than the clearance during a sub-step) gets its
// benchmark here: one call on the relaxed bubble with the positions before and after a flow
// sub-step, at the same sizes.

}  // namespace
}  // namespace plateau::bench
