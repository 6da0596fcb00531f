// The tracker: track() as a whole, its clearance grid, and each of its passes alone (track() with the other passes
// switched off and a target length that gives the pass work to do).
#include <benchmark/benchmark.h>

#include "bench_meshes.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "tracker/face_grid.hpp"

namespace plateau::bench {
namespace {

enum class Pass { All, Split, Collapse, Flip, Smooth };

TrackerSettings settings_for(const TrackerSettings& resolved, Pass pass) {
  TrackerSettings s = resolved;
  if (pass == Pass::All) return s;
  s.topology_changes = false;
  s.flips = pass == Pass::Flip;
  s.smoothing = pass == Pass::Smooth;
  if (pass != Pass::Split) {
    s.max_edge_ratio = 1e9;
    s.split_angle_deg = 180;
  }
  if (pass != Pass::Collapse) s.min_edge_ratio = 0;
  // Splits: edges above 1.5 × 0.75 L (about a third of the relaxed mesh's edges). Collapses:
  // edges below 0.5 × 2 L (about half of them).
  if (pass == Pass::Split) s.edge_length *= 0.75;
  if (pass == Pass::Collapse) s.edge_length *= 2.0;
  return s;
}

/// One track() call from the same state each time (the copy is not timed).
void track_bench(::benchmark::State& state, Pass pass) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  const TrackerSettings s = settings_for(b.tracker, pass);
  FoamMesh mesh;
  TrackerReport total;
  for (auto _ : state) {
    state.PauseTiming();
    mesh = b.mesh;
    state.ResumeTiming();
    total += track(mesh, s);
  }
  count_vertices(state, b.mesh);
  const auto per_call = [&state](std::int64_t n) {
    return static_cast<double>(n) / static_cast<double>(state.iterations());
  };
  state.counters["splits"] = per_call(total.splits);
  state.counters["collapses"] = per_call(total.collapses);
  state.counters["flips"] = per_call(total.flips);
  state.counters["smoothed"] = per_call(total.smoothed);
  state.counters["refused"] = per_call(total.refused);
}

void BM_Track(::benchmark::State& state) {
  track_bench(state, Pass::All);
}
void BM_TrackSplit(::benchmark::State& state) {
  track_bench(state, Pass::Split);
}
void BM_TrackCollapse(::benchmark::State& state) {
  track_bench(state, Pass::Collapse);
}
void BM_TrackFlip(::benchmark::State& state) {
  track_bench(state, Pass::Flip);
}
void BM_TrackSmooth(::benchmark::State& state) {
  track_bench(state, Pass::Smooth);
}
/// The clearance grid every track() call starts with (cells of twice the target length).
void BM_FaceGrid(::benchmark::State& state) {
  const BenchMesh& b = bubble(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    FaceGrid grid(b.mesh, 2.0 * b.tracker.edge_length);
    ::benchmark::DoNotOptimize(grid);
  }
  count_vertices(state, b.mesh);
}

BENCHMARK(BM_Track)->Apply(bubble_sizes);
BENCHMARK(BM_FaceGrid)->Apply(bubble_sizes);
BENCHMARK(BM_TrackSplit)->Apply(bubble_sizes);
BENCHMARK(BM_TrackCollapse)->Apply(bubble_sizes);
BENCHMARK(BM_TrackFlip)->Apply(bubble_sizes);
BENCHMARK(BM_TrackSmooth)->Apply(bubble_sizes);

}  // namespace
}  // namespace plateau::bench
