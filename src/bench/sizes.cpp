// Mesh sizes of the generators in closed form, and the resolution that reaches a vertex count.
#include <cmath>
#include <numbers>
#include <string>

#include "bench/bench_detail.hpp"
#include "plateau/bench.hpp"
#include "plateau/error.hpp"

namespace plateau {

namespace {

/// Points of the cell complex of k×k×k cells with pairwise different labels and an n×n grid per
/// cell face: every fine-lattice point except those strictly inside a cell.
std::int64_t cell_lattice_vertices(std::int64_t k, std::int64_t n) {
  const std::int64_t side = k * n + 1;
  return side * side * side - k * k * k * (n - 1) * (n - 1) * (n - 1);
}

}  // namespace

std::optional<MeshCounts> generator_counts(const MeshSpec& spec) {
  const std::string& g = spec.generator;
  const std::int64_t n = spec.resolution;
  // Each formula follows the construction in generators.cpp (the test suite compares them).
  if (g == "cube_bubble") {
    if (n < 1) return std::nullopt;
    return MeshCounts{cell_lattice_vertices(1, n), 12 * n * n};
  }
  if (g == "double_bubble") {
    // The 2×1×1 box surface plus the inner points of the shared wall; 10 + 1 unit faces.
    if (n < 1) return std::nullopt;
    const std::int64_t box = (2 * n + 1) * (n + 1) * (n + 1) - (2 * n - 1) * (n - 1) * (n - 1);
    return MeshCounts{box + (n - 1) * (n - 1), 22 * n * n};
  }
  if (g == "cube_frame") {
    const double inner = spec.inner.value_or(0.4);
    if (n < 1 || !(inner > 0 && inner < 1)) return std::nullopt;
    // Twelve trapezoids of n × m cells from the bubble's edges to the wire; three meet along each
    // of the eight corner diagonals.
    const double spacing = 2 * inner / static_cast<double>(n);
    const std::int64_t m =
        std::max(2, static_cast<int>(std::lround(std::sqrt(2.0) * (1 - inner) / spacing)));
    return MeshCounts{6 * n * n + 2 + 12 * (n - 1) * m + 8 * m, 12 * n * n + 24 * n * m};
  }
  if (g == "catenoid") {
    const double a = spec.a.value_or(0.39565);
    const double b = spec.b.value_or(0.28);
    if (n < 8 || !(a > 0) || !(b > 0)) return std::nullopt;
    // Rings of n vertices spaced for near-equilateral triangles, as the generator places them.
    const double r = a * std::cosh(b / a);
    const double arc = 2 * std::numbers::pi * r / static_cast<double>(n);
    const std::int64_t rows =
        std::max(2, static_cast<int>(std::lround(2 * b / (arc * std::sqrt(3.0) / 2))));
    return MeshCounts{n * (rows + 1), 2 * n * rows};
  }
  if (g == "twisted_wire") {
    // A centre and rings of 6k vertices, k = 1 .. n.
    if (n < 2) return std::nullopt;
    return MeshCounts{1 + 3 * n * (n + 1), 6 * n * n};
  }
  return std::nullopt;
}

namespace bench_detail {

int nearest_resolution(std::int64_t target, int lo, int hi,
                       const std::function<std::optional<std::int64_t>(int)>& count) {
  // A generator that rejects this many resolutions in a row is not going to accept larger ones.
  constexpr int kMaxSkipped = 16;
  std::optional<int> best;
  std::int64_t best_error = 0;
  int skipped = 0;
  for (int r = lo; r <= hi && skipped < kMaxSkipped; ++r) {
    const std::optional<std::int64_t> c = count(r);
    if (!c) {
      ++skipped;
      continue;
    }
    skipped = 0;
    const std::int64_t error = *c > target ? *c - target : target - *c;
    if (!best || error < best_error) {
      best = r;
      best_error = error;
    }
    if (*c >= target) break;
  }
  if (!best) {
    throw InputError("no resolution from " + std::to_string(lo) +
                     " on gives a mesh (the generator rejects every one tried)");
  }
  return *best;
}

}  // namespace bench_detail

int resolution_for_vertices(const Scene& scene, std::int64_t target) {
  if (scene.mesh.generator.empty()) {
    throw InputError(scene.name + ": the scene reads its mesh from " + scene.mesh.file.string() +
                     "; only a generated mesh has a resolution");
  }
  // The scene parser accepts resolutions up to 100000.
  constexpr int kMaxResolution = 100000;
  MeshSpec spec = scene.mesh;
  if (generator_counts(spec)) {
    return bench_detail::nearest_resolution(target, 1, kMaxResolution,
                                            [&spec](int r) -> std::optional<std::int64_t> {
                                              spec.resolution = r;
                                              const auto c = generator_counts(spec);
                                              if (!c) return std::nullopt;
                                              return c->vertices;
                                            });
  }
  // No closed form: build the mesh (meshes of a few thousand vertices build in milliseconds).
  Scene probe = scene;
  probe.events.clear();
  probe.targets.clear();
  try {
    return bench_detail::nearest_resolution(target, 1, kMaxResolution,
                                            [&probe](int r) -> std::optional<std::int64_t> {
                                              probe.mesh.resolution = r;
                                              try {
                                                return build_scene(probe).mesh.num_vertices();
                                              } catch (const InputError&) {
                                                return std::nullopt;
                                              }
                                            });
  } catch (const InputError& e) {
    throw InputError(scene.name + ": " + e.what());
  }
}

std::vector<int> bubble_series(std::int64_t max_vertices) {
  std::vector<std::int64_t> targets;
  for (std::int64_t t : {10'000LL, 100'000LL, 1'000'000LL, 6'300'000LL}) {
    if (t <= max_vertices) targets.push_back(t);
  }
  if (targets.size() < 2) targets = {std::max<std::int64_t>(1, max_vertices / 10), max_vertices};
  MeshSpec spec;
  spec.generator = "cube_bubble";
  std::vector<int> out;
  for (std::int64_t t : targets) {
    const int r = bench_detail::nearest_resolution(t, 1, 100000, [&spec](int res) {
      spec.resolution = res;
      return std::optional<std::int64_t>(generator_counts(spec)->vertices);
    });
    if (out.empty() || out.back() != r) out.push_back(r);
  }
  return out;
}

std::vector<int> lattice_series(std::int64_t max_cells) {
  std::vector<int> out;
  for (int k : {5, 9, 17}) {
    if (static_cast<std::int64_t>(k) * k * k <= max_cells) out.push_back(k);
  }
  if (out.size() >= 2) return out;
  int k = 1;
  while (static_cast<std::int64_t>(k + 1) * (k + 1) * (k + 1) <= max_cells) ++k;
  if (k == 1) return {1};
  return {(k + 1) / 2, k};
}

}  // namespace plateau
