#include "bench_meshes.hpp"

#include <map>
#include <string>

#include "plateau/scene.hpp"

namespace plateau::bench {

const BenchMesh& bubble(int resolution) {
  static std::map<int, BenchMesh> cache;
  auto it = cache.find(resolution);
  if (it != cache.end()) return it->second;
  const Scene scene = load_scene("cube_bubble", {"mesh.resolution=" + std::to_string(resolution)});
  const Scene base = load_scene("cube_bubble");
  BenchMesh b;
  b.mesh = build_scene(scene).mesh;
  b.mesh.compact();
  // Keep the scene's ratio of time step to grid spacing, so that no size needs sub-steps.
  b.flow = scene.flow;
  b.flow.dt = base.flow.dt * base.mesh.resolution / resolution;
  b.tracker = resolve_tracker_settings(scene.tracker, b.mesh);
  constexpr int kRelaxSteps = 5;
  for (int i = 0; i < kRelaxSteps; ++i) {
    track(b.mesh, b.tracker);
    flow_step(b.mesh, b.flow);
    b.mesh.compact();
  }
  return cache.emplace(resolution, std::move(b)).first->second;
}

void bubble_sizes(::benchmark::internal::Benchmark* b) {
  for (int r : {8, 24, 64}) b->Arg(r);
  b->Unit(::benchmark::kMicrosecond);
}

void count_vertices(::benchmark::State& state, const FoamMesh& mesh) {
  state.counters["vertices"] = static_cast<double>(mesh.num_vertices());
  state.counters["faces"] = static_cast<double>(mesh.num_faces());
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * mesh.num_vertices());
}

}  // namespace plateau::bench
