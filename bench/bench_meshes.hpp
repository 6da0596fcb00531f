// Meshes the microbenchmarks run on: the cube_bubble scene at a given resolution, relaxed by a few
// steps of the run loop so that its triangles look like those of a running simulation.
#pragma once

#include <benchmark/benchmark.h>

#include "plateau/flow.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"

namespace plateau::bench {

/// A relaxed bubble with the settings it was relaxed with.
struct BenchMesh {
  FoamMesh mesh;
  FlowSettings flow;        ///< the scene's, with dt scaled with the grid spacing
  TrackerSettings tracker;  ///< resolved on the start mesh
};

/// The cube_bubble scene at `resolution` (grid cells per face side; 6·resolution² + 2 vertices)
/// after a few steps of tracker and flow; built once per resolution and kept.
const BenchMesh& bubble(int resolution);

/// The resolutions every benchmark runs at (the smallest first: the ctest entry runs it alone).
void bubble_sizes(::benchmark::internal::Benchmark* b);

/// Records the mesh size as counters and the vertices processed per second.
void count_vertices(::benchmark::State& state, const FoamMesh& mesh);

}  // namespace plateau::bench
