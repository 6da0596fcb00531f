// Benchmarks of whole runs: the paper's timing scenes (its Fig. 10 and Table 1) at the paper's
// sizes, timed step by step through the run driver, and scaling series in mesh size (one bubble)
// and in the number of regions (a lattice of cells), each point measured in a fresh process so
// that its peak memory is its own.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plateau/run.hpp"
#include "plateau/scene.hpp"

namespace plateau {

// ---- mesh sizes ----------------------------------------------------------------------------
/// Vertex and face counts of a mesh.
struct MeshCounts {
  std::int64_t vertices = 0;
  std::int64_t faces = 0;
};

/// The counts of the start mesh a generator makes for `spec` (its generator, resolution and shape
/// keys), in closed form: known for cube_bubble, double_bubble, cube_frame, catenoid and
/// twisted_wire; nullopt for other generators, for a mesh file, or for a resolution or shape the
/// generator rejects.
std::optional<MeshCounts> generator_counts(const MeshSpec& spec);

/// The mesh.resolution at which `scene`'s generator makes the start mesh whose vertex count is
/// nearest `target` (the smaller resolution on a tie): from generator_counts() when the
/// generator has a closed form, else by building the mesh at increasing resolutions (those the
/// generator rejects are passed over). Throws InputError for a scene read from a mesh file.
int resolution_for_vertices(const Scene& scene, std::int64_t target);

// ---- the paper's timing scenes -------------------------------------------------------------
/// A timing scene of the paper: a built-in scene name, the start-mesh size the paper reports, and
/// the size and time per step of the research implementation's own run of it (built and run on a
/// 2-core machine like this project's, from its own scene files).
struct PaperScene {
  std::string_view name;
  std::int64_t vertices = 0;           ///< the paper's initial vertex count
  std::int64_t faces = 0;              ///< the paper's initial face count
  int regions = 0;                     ///< the paper's region count (open and closed)
  std::int64_t research_vertices = 0;  ///< vertices of the research implementation's run
  double research_ms = 0;              ///< its time per step, ms
};

/// The mesh size a paper scene is timed at: the paper's (its Fig. 10 table), or that of the
/// research implementation's run, whose time per step it is then compared with.
enum class SceneSizes : std::uint8_t { Paper, Research };

/// "paper" or "research".
const char* sizes_name(SceneSizes s);

/// The paper's six timing scenes in its order: cube_bubble, double_bubble, lattice, cube_frame,
/// catenoid, six_bubbles.
std::span<const PaperScene> paper_scenes();

/// The paper scene of that name, if it is one.
std::optional<PaperScene> find_paper_scene(std::string_view name);

/// The built-in scene `p.name` with mesh.resolution set by resolution_for_vertices() to reach
/// p.vertices (or p.research_vertices); nullopt when there is no built-in scene of that name.
std::optional<Scene> load_paper_scene(const PaperScene& p, SceneSizes sizes = SceneSizes::Paper);

// ---- timing a scene ------------------------------------------------------------------------
/// How bench_scene() times a scene.
struct BenchOptions {
  int warmup = 20;  ///< steps run before timing starts (>= 0)
  int steps = 50;   ///< steps timed (>= 1)
  int threads = 0;  ///< worker threads (0 = all cores)
};

/// The timings of one scene.
struct BenchResult {
  std::string scene;
  Index vertices = 0;      ///< of the start mesh
  Index faces = 0;         ///< of the start mesh
  Index regions = 0;       ///< live regions (open and closed) of the start mesh
  Index vertices_end = 0;  ///< at the end of the run
  Index faces_end = 0;
  std::int64_t steps = 0;  ///< steps timed
  RunTimings timing_ms;    ///< medians over the timed steps
  /// The research implementation's time per step, when the scene was timed at its size.
  std::optional<double> research_ms;
};

/// Runs `scene` through the run driver for warmup + steps + 1 steps and returns the medians of
/// the per-step timings of steps warmup+1 .. warmup+steps (the last step writes the final frame
/// and is not timed; no other frame is written after the first). The output goes to a fresh
/// temporary directory, removed afterwards. Throws InputError for bad options or a bad scene,
/// SimulationError when the run fails (with its diagnosis).
BenchResult bench_scene(const Scene& scene, const BenchOptions& options);

/// The results as a text table: scene, vertices, faces, regions, steps, median ms per step and
/// its parts (area gradient, volume correction, tracker, other); when any result has a research
/// time, also that time and the speed-up over it (research ms / ms per step).
std::string bench_table(std::span<const BenchResult> results);

/// The results as a JSON list of objects with keys scene, vertices, faces, regions, steps,
/// timing_ms {area_gradient, volume_correction, tracker, other, per_step}, and vertices_end,
/// faces_end; research_ms_per_step and speedup where the result has a research time.
nlohmann::json bench_to_json(std::span<const BenchResult> results);

// ---- scaling -------------------------------------------------------------------------------
/// The series of a scaling benchmark.
enum class ScalingSeries : std::uint8_t {
  /// One bubble (cube_bubble); size = grid cells per cube face side.
  Bubble,
  /// size³ cubic cells (make_cell_complex), each its own closed region in open air (label 0),
  /// each cell face a kLatticeResolution² grid.
  Lattice,
};

/// Grid cells per cell face side of the lattice series (the paper's 125-cell lattice size).
inline constexpr int kLatticeResolution = 4;

/// "bubble" or "lattice".
const char* series_name(ScalingSeries s);

/// The bubble resolutions of the scaling series: about 10k, 100k, 1M and 6.3M vertices, those
/// up to `max_vertices`; when fewer than two are left, about max_vertices / 10 and max_vertices.
std::vector<int> bubble_series(std::int64_t max_vertices);

/// The cells per side of the lattice series: 5, 9 and 17 (125, 729 and 4913 cells), those with at
/// most `max_cells` cells; when fewer than two are left, ⌈k/2⌉ and k for k = ⌊∛max_cells⌋ (only
/// 1 when k = 1).
std::vector<int> lattice_series(std::int64_t max_cells);

/// One point of a scaling series.
struct ScalingPoint {
  ScalingSeries series = ScalingSeries::Bubble;
  int size = 0;        ///< bubble resolution, or lattice cells per side
  Index vertices = 0;  ///< of the start mesh
  Index faces = 0;
  Index regions = 0;                ///< live regions (open and closed)
  std::int64_t steps = 0;           ///< steps timed
  RunTimings timing_ms;             ///< medians over the timed steps
  std::int64_t peak_rss_bytes = 0;  ///< peak resident memory of the process that measured it
  /// Its peak resident memory before the mesh was built (the program itself); bytes per vertex
  /// are (peak_rss_bytes - start_rss_bytes) / vertices.
  std::int64_t start_rss_bytes = 0;
  std::string error;  ///< why the point could not be measured (empty when it was)
};

/// What run_scaling() measures and how.
struct ScalingOptions {
  std::int64_t max_vertices = 6'300'000;  ///< largest bubble, in vertices (see bubble_series())
  std::int64_t max_cells = 4913;          ///< largest lattice, in cells (see lattice_series())
  int warmup = 2;                         ///< steps before timing (>= 0)
  int steps = 3;                          ///< steps timed (>= 1)
  int threads = 0;                        ///< worker threads (0 = all cores)
  /// The command that measures one point in a fresh process: it is run with `--scaling-point
  /// SERIES:SIZE --warmup W --steps S --threads T` appended and must print scaling_point_to_json()
  /// of measure_scaling_point() on standard output. Empty: every point is measured in this
  /// process (its peak memory is then the largest so far).
  std::vector<std::string> child_command;
  /// Called with a line of progress (the point about to be measured, then its result).
  std::function<void(const std::string&)> log;
};

/// Measures one point in this process: builds the mesh, runs it as bench_scene() does (the
/// bubble with the cube_bubble scene's settings and flow.dt scaled with the grid spacing, so that
/// no size needs sub-steps; the lattice with the same flow settings) and reads the peak memory.
/// Throws InputError for a bad size, SimulationError when the run fails.
ScalingPoint measure_scaling_point(ScalingSeries series, int size, const ScalingOptions& options);

/// Parses "bubble:N" or "lattice:N". Throws InputError naming the expected form.
std::pair<ScalingSeries, int> parse_scaling_point(std::string_view text);

nlohmann::json scaling_point_to_json(const ScalingPoint& p);
/// Throws InputError for JSON that scaling_point_to_json() did not write.
ScalingPoint scaling_point_from_json(const nlohmann::json& j);

/// Least-squares slope of log y against log x: the exponent α of y ∝ x^α. NaN with fewer than
/// two points or when the x values are all equal; points with a non-positive x or y are skipped.
double fit_power_law(std::span<const double> x, std::span<const double> y);

/// Both series and their fitted exponents (NaN when a series has fewer than two measured points).
struct ScalingResult {
  std::vector<ScalingPoint> bubble;
  std::vector<ScalingPoint> lattice;
  double bubble_exponent = 0;      ///< per-step time against vertices
  double lattice_exponent = 0;     ///< per-step time against cells
  double lattice_vc_exponent = 0;  ///< volume-correction time against cells
  /// True when every point was measured.
  [[nodiscard]] bool complete() const;
};

/// Measures every point of both series (see ScalingOptions::child_command), in order of size.
/// A point whose measurement fails keeps its error and is left out of the fits.
ScalingResult run_scaling(const ScalingOptions& options);

/// The result as text: one table per series (size, vertices, faces, ms per step, volume
/// correction and its share, peak memory and the memory above the start per vertex) and the
/// fitted exponents.
std::string scaling_table(const ScalingResult& r);

/// The result as JSON: {"bubble": [...], "lattice": [...], "exponents": {...}}.
nlohmann::json scaling_to_json(const ScalingResult& r);

/// Peak resident memory of this process so far (getrusage), in bytes.
std::int64_t peak_rss_bytes();

}  // namespace plateau
