// `plateau bench`: the paper's timing table (median ms per step and its parts for each timing
// scene at the paper's size) and, with --scaling, the scaling series in mesh size and region count.
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include "commands.hpp"
#include "plateau/bench.hpp"
#include "plateau/error.hpp"
#include "plateau/scene.hpp"

namespace plateau::cli {

namespace {

struct BenchArgs {
  std::vector<std::string> scenes;
  std::optional<int> warmup;
  std::optional<int> steps;
  int threads = 0;
  bool json = false;
  bool scaling = false;
  std::optional<std::int64_t> max_vertices;
  std::optional<std::int64_t> max_cells;
  std::string scaling_point;  // hidden: measure one scaling point and print it as JSON
  SceneSizes sizes = SceneSizes::Paper;
  bool sizes_given = false;
};

void note(const std::string& line) {
  std::cerr << "bench: " << line << "\n";
}

/// This binary, to measure each scaling point in a fresh process.
std::string self_path() {
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec)
    throw IoError("bench --scaling: cannot find the plateau binary (/proc/self/exe): " +
                  ec.message());
  return p.string();
}

void check_common(const BenchArgs& a) {
  if (a.warmup && *a.warmup < 0)
    throw InputError("--warmup: must be >= 0, got " + std::to_string(*a.warmup));
  if (a.steps && *a.steps < 1)
    throw InputError("--steps: must be >= 1, got " + std::to_string(*a.steps));
  if (a.threads < 0) throw InputError("--threads: must be >= 0, got " + std::to_string(a.threads));
}

void scaling_command(const BenchArgs& a) {
  if (!a.scenes.empty()) throw InputError("--scene: not used with --scaling");
  if (a.sizes_given) throw InputError("--sizes: not used with --scaling");
  ScalingOptions o;
  if (a.max_vertices) o.max_vertices = *a.max_vertices;
  if (a.max_cells) o.max_cells = *a.max_cells;
  o.warmup = a.warmup.value_or(o.warmup);
  o.steps = a.steps.value_or(o.steps);
  o.threads = a.threads;
  o.child_command = {self_path(), "bench"};
  o.log = note;
  const ScalingResult r = run_scaling(o);
  if (a.json) {
    std::cout << scaling_to_json(r).dump(2) << "\n";
  } else {
    std::cout << scaling_table(r);
  }
  if (!r.complete()) exit_code() = 1;
}

void table_command(const BenchArgs& a) {
  if (a.max_vertices) throw InputError("--max-vertices: only used with --scaling");
  if (a.max_cells) throw InputError("--max-cells: only used with --scaling");
  BenchOptions o;
  o.warmup = a.warmup.value_or(o.warmup);
  o.steps = a.steps.value_or(o.steps);
  o.threads = a.threads;
  // Paper scenes at the paper's size; any other scene (built-in or file) as it is. Every scene is
  // loaded before the first is timed, so a bad name fails at once.
  std::vector<std::string> names = a.scenes;
  if (names.empty()) {
    for (const PaperScene& p : paper_scenes()) names.emplace_back(p.name);
  }
  struct Run {
    Scene scene;
    std::string size;  // for the note: the size the scene was set to reach
    std::optional<double> research_ms;
  };
  std::vector<Run> runs;
  for (const std::string& name : names) {
    if (const std::optional<PaperScene> p = find_paper_scene(name)) {
      std::optional<Scene> s = load_paper_scene(*p, a.sizes);
      if (!s) {
        note(name + ": skipped (no built-in scene '" + name + "' in this build)");
        continue;
      }
      const bool research = a.sizes == SceneSizes::Research;
      runs.push_back({std::move(*s),
                      research ? " (research run: " + std::to_string(p->research_vertices) + " vertices)"
                               : " (paper: " + std::to_string(p->vertices) + " vertices)",
                      research ? std::optional<double>(p->research_ms) : std::nullopt});
    } else {
      runs.push_back({load_scene(name), "", std::nullopt});
    }
  }
  std::vector<BenchResult> results;
  for (const Run& run : runs) {
    const Scene& scene = run.scene;
    note(scene.name + ": mesh.resolution " + std::to_string(scene.mesh.resolution) + run.size + ", " +
         std::to_string(o.warmup) + " warm-up and " + std::to_string(o.steps) + " timed steps");
    try {
      results.push_back(bench_scene(scene, o));
      results.back().research_ms = run.research_ms;
    } catch (const SimulationError& e) {
      std::cerr << "plateau: error: simulation failed: " << e.what() << "\n";
      exit_code() = 1;
    }
  }
  if (a.json) {
    std::cout << bench_to_json(results).dump(2) << "\n";
  } else {
    std::cout << bench_table(results);
  }
}

void bench_command(const BenchArgs& a) {
  check_common(a);
  if (!a.scaling_point.empty()) {
    const auto [series, size] = parse_scaling_point(a.scaling_point);
    ScalingOptions o;
    o.warmup = a.warmup.value_or(o.warmup);
    o.steps = a.steps.value_or(o.steps);
    o.threads = a.threads;
    std::cout << scaling_point_to_json(measure_scaling_point(series, size, o)).dump() << "\n";
    return;
  }
  if (a.scaling) {
    scaling_command(a);
  } else {
    table_command(a);
  }
}

}  // namespace

void register_bench_command(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* cmd = app.add_subcommand(
      "bench", "Time the paper's scenes step by step (or, with --scaling, the scaling series)");
  cmd->add_option("--scene", args->scenes,
                  "Scene to time (repeatable; default: the paper's six timing scenes)")
      ->allow_extra_args(false);
  cmd->add_option("--warmup", args->warmup, "Steps before timing (default 20; 2 with --scaling)");
  cmd->add_option("--steps", args->steps, "Steps timed (default 50; 3 with --scaling)");
  cmd->add_option("--threads", args->threads, "Worker threads (0 = all cores)");
  cmd->add_flag("--json", args->json, "Print JSON");
  cmd->add_flag(
      "--scaling", args->scaling,
      "Scaling series: one bubble of 10k to 6.3M vertices, lattices of 125 to 4913 cells");
  cmd->add_option("--max-vertices", args->max_vertices, "--scaling: largest bubble (vertices)");
  cmd->add_option("--max-cells", args->max_cells, "--scaling: largest lattice (cells)");
  cmd->add_option_function<std::string>(
         "--sizes",
         [args](const std::string& v) {
           if (v != "paper" && v != "research") {
             throw CLI::ValidationError("--sizes", "expected paper or research, got '" + v + "'");
           }
           args->sizes = v == "paper" ? SceneSizes::Paper : SceneSizes::Research;
           args->sizes_given = true;
         },
         "Paper scenes at the paper's sizes (paper, the default) or at those of the research "
         "implementation's runs, with its time per step and the speed-up over it (research)")
      ->type_name("paper|research");
  cmd->add_option("--scaling-point", args->scaling_point)->group("");
  cmd->callback([args] { bench_command(*args); });
}

}  // namespace plateau::cli
