// Flow kernels: the volume correction solve, the stability bound and one whole flow step.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include "bench_meshes.hpp"
#include "plateau/flow.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"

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

/// A lattice of k³ cubic cells, each its own closed region (k³ rows in the region system), timed
/// through correct_volumes(..., make_call(masses, cache)): every target alternates between the
/// cell's volume and 1.001 × it. The call may use the start mesh's masses and a cache kept across
/// the iterations.
template <class Call>
void time_lattice_correction(::benchmark::State& state, const Call& make_call) {
  const int k = static_cast<int>(state.range(0));
  std::vector<Label> cells(static_cast<std::size_t>(k) * k * k);
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<Label>(i + 1);
  FoamMesh mesh = make_cell_complex(k, k, k, cells, 1.0, 4);
  const std::vector<double> volume = region_volumes(mesh);
  const std::vector<double> masses = lumped_masses(mesh);
  VolumeCorrectionCache cache;
  const VolumeCorrectionCall call = make_call(masses, cache);
  const FlowSettings flow;
  bool grow = false;
  for (auto _ : state) {
    grow = !grow;
    for (const Label r : cells) mesh.regions().set_closed(r, (grow ? 1.001 : 1.0) * volume[static_cast<std::size_t>(r)]);
    ::benchmark::DoNotOptimize(correct_volumes(mesh, flow, 0.0, call));
  }
  count_vertices(state, mesh);
  state.counters["regions"] = static_cast<double>(cells.size());
}

/// The same on a lattice (a call on its own: every pass to the tolerance).
void BM_CorrectVolumesLattice(::benchmark::State& state) {
  time_lattice_correction(state, [](const std::vector<double>&, VolumeCorrectionCache&) {
    return VolumeCorrectionCall{};
  });
}
BENCHMARK(BM_CorrectVolumesLattice)->Arg(8)->Arg(17)->Unit(::benchmark::kMillisecond);

/// The single pass a sub-step before the last makes (VolumeCorrectionCall::single_pass), as
/// flow_step() makes it for a large region system: with the flow's masses and the kept layout, and
/// (kept_system) with the region system the cache kept instead of one assembled for it.
void time_lattice_single_pass(::benchmark::State& state, bool kept_system) {
  time_lattice_correction(state, [kept_system](const std::vector<double>& masses,
                                               VolumeCorrectionCache& cache) {
    VolumeCorrectionCall call;
    call.single_pass = true;
    call.kept_system = kept_system;
    call.masses = masses;
    call.cache = &cache;
    return call;
  });
}

/// A step's first sub-step: its pass assembles the system.
void BM_CorrectVolumesLatticeOnePass(::benchmark::State& state) { time_lattice_single_pass(state, false); }
BENCHMARK(BM_CorrectVolumesLatticeOnePass)->Arg(8)->Arg(17)->Unit(::benchmark::kMillisecond);

/// The sub-steps between the first and the last: they solve with the first one's system.
void BM_CorrectVolumesLatticeKeptSystem(::benchmark::State& state) { time_lattice_single_pass(state, true); }
BENCHMARK(BM_CorrectVolumesLatticeKeptSystem)->Arg(8)->Arg(17)->Unit(::benchmark::kMillisecond);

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

/// The displacement limiter (no two films closer than the clearance during a sub-step): one call
/// on the relaxed bubble with the positions before and after a flow step taken without it, with
/// the flow's clearance (10^-3 of the mean edge length). The moved positions are put back before
/// each call (a copy of the position array, small beside the call).
void BM_Limiter(::benchmark::State& state) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  FoamMesh mesh = b.mesh;
  const std::vector<Vec3> before(mesh.positions().begin(), mesh.positions().end());
  FlowSettings free = b.flow;
  free.limiter = false;
  free.exact_check = false;
  flow_step(mesh, free);
  const std::vector<Vec3> after(mesh.positions().begin(), mesh.positions().end());
  const double delta = 1e-3 * mean_edge_length(b.mesh);
  for (auto _ : state) {
    std::copy(after.begin(), after.end(), mesh.positions().begin());
    ::benchmark::DoNotOptimize(limit_displacements(mesh, before, delta, b.flow.dt));
  }
  count_vertices(state, mesh);
}
BENCHMARK(BM_Limiter)->Apply(bubble_sizes);

}  // namespace
}  // namespace plateau::bench
