// `plateau run`, `plateau scenes` and `plateau measure`: option parsing and progress display on
// top of the library's scene loader, run driver and measurements.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "plateau/error.hpp"
#include "plateau/run.hpp"
#include "plateau/scene.hpp"
#include "plateau/stats.hpp"

namespace plateau::cli {

namespace {

std::atomic<bool> g_stop{false};

/// First Ctrl-C: ask the run to stop after the current step. Second: die at once.
void on_interrupt(int) {
  if (g_stop.load()) {
    std::signal(SIGINT, SIG_DFL);
    std::raise(SIGINT);
    return;
  }
  g_stop.store(true);
}

std::string fmt(double x, int precision = 6) {
  std::ostringstream os;
  os.precision(precision);
  os << x;
  return os.str();
}

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const auto s = static_cast<long long>(seconds + 0.5);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%lld:%02lld:%02lld", s / 3600, (s / 60) % 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%lld:%02lld", s / 60, s % 60);
  }
  return buf;
}

/// Shows a run's progress on stderr: a redrawn bar on a terminal, a line per frame otherwise.
class ProgressView {
 public:
  ProgressView(bool quiet, bool terminal) : quiet_(quiet), terminal_(terminal) {}

  void update(const RunProgress& p) {
    if (quiet_) return;
    if (!terminal_) {
      if (!p.frame || p.row == nullptr) return;
      const MeshMeasure& m = p.row->measure;
      std::cerr << "step " << p.step << "/" << p.total << "  time " << fmt(p.time) << "  area "
                << fmt(m.total_area, 10) << "  drift " << fmt(m.max_volume_drift, 3) << "  triple "
                << fmt(m.triple_angle_rms_deg, 4) << " deg  quad " << fmt(m.quad_angle_rms_deg, 4)
                << " deg\n";
      return;
    }
    const auto now = std::chrono::steady_clock::now();
    if (p.step != p.total && drawn_ && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    const double done = static_cast<double>(p.step - p.first_step);
    const double rate = p.elapsed_s > 0 ? done / p.elapsed_s : 0;
    const double eta = rate > 0 ? static_cast<double>(p.total - p.step) / rate : -1;
    constexpr int kWidth = 30;
    const double frac =
        p.total > 0 ? static_cast<double>(p.step) / static_cast<double>(p.total) : 1;
    const int filled = static_cast<int>(frac * kWidth);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.append(static_cast<std::size_t>(kWidth - filled), '.');
    std::cerr << "\r\033[K[" << bar << "] " << p.step << "/" << p.total << " steps  "
              << fmt(rate, 3) << " steps/s  ETA " << clock_text(eta) << std::flush;
    drawn_ = true;
  }

  void message(const std::string& line) {
    if (quiet_) return;
    if (terminal_ && drawn_) std::cerr << "\r\033[K";
    std::cerr << "plateau: " << line << "\n";
    drawn_ = false;
  }

  void finish() {
    if (terminal_ && drawn_ && !quiet_) std::cerr << "\n";
    drawn_ = false;
  }

 private:
  bool quiet_;
  bool terminal_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_draw_{};
};

struct RunArgs {
  std::string scene;
  std::string out;
  std::optional<std::int64_t> steps;
  std::optional<double> time;
  std::optional<double> dt;
  int threads = 0;
  std::vector<std::string> sets;
  bool quiet = false;
  std::string resume;
  bool check = false;
};

void print_summary(const RunResult& r) {
  const nlohmann::json& s = r.summary;
  std::cout << "output: " << r.out_dir.string() << "\n";
  std::cout << "steps " << s.value("steps", 0) << "/" << s.value("steps_requested", 0)
            << ", sim time " << fmt(s.value("sim_time", 0.0)) << ", " << s.value("vertices", 0)
            << " vertices, " << s.value("faces", 0) << " faces\n";
  std::cout << "total area " << fmt(s.value("total_area", 0.0), 10);
  if (s.contains("analytic")) {
    std::cout << " (analytic " << fmt(s["analytic"].value("total_area", 0.0), 10)
              << ", relative error " << fmt(s["analytic"].value("area_relative_error", 0.0), 3)
              << ")";
  }
  std::cout << "\nmax volume drift " << fmt(s.value("max_volume_drift", 0.0), 3)
            << ", triple angle rms " << fmt(s.value("triple_angle_rms_deg", 0.0), 4)
            << " deg, quad angle rms " << fmt(s.value("quad_angle_rms_deg", 0.0), 4)
            << " deg, intersection free: " << (s.value("intersection_free", false) ? "yes" : "no")
            << "\n";
}

void run_command(const RunArgs& a) {
  RunOptions opt;
  Scene scene;
  if (!a.resume.empty()) {
    if (!a.scene.empty())
      throw InputError("--resume continues the scene stored in " + a.resume +
                       "; do not give SCENE");
    if (!a.sets.empty()) throw InputError("--set: the scene cannot change when resuming a run");
    if (!a.out.empty() && a.out != a.resume)
      throw InputError("--out: a resumed run writes into its own directory " + a.resume);
    opt.resume = true;
    opt.out_dir = a.resume;
  } else {
    if (a.scene.empty())
      throw InputError(
          "run: give a SCENE (a scene file or a built-in name; see `plateau scenes`) or --resume "
          "DIR");
    scene = load_scene(a.scene, a.sets);
    opt.out_dir = a.out;
  }
  opt.steps = a.steps;
  opt.time = a.time;
  opt.dt = a.dt;
  opt.threads = a.threads;
  opt.check = a.check;
  opt.stop = &g_stop;
  auto view = std::make_shared<ProgressView>(a.quiet, isatty(STDERR_FILENO) != 0);
  opt.progress = [view](const RunProgress& p) { view->update(p); };
  opt.log = [view](const std::string& line) { view->message(line); };

  g_stop.store(false);
  auto* previous = std::signal(SIGINT, on_interrupt);
  RunResult r;
  try {
    r = run(scene, opt);
  } catch (...) {
    std::signal(SIGINT, previous);
    view->finish();
    throw;
  }
  std::signal(SIGINT, previous);
  view->finish();
  print_summary(r);
  if (r.status == RunStatus::Interrupted) {
    std::cerr << "plateau: interrupted at step " << r.steps
              << "; the output is complete up to there "
              << "(exit status 0); continue with: plateau run --resume " << r.out_dir.string()
              << "\n";
  } else if (r.status == RunStatus::Failed) {
    std::cerr << "plateau: error: simulation failed: " << r.diagnosis
              << " (last good state written to " << r.out_dir.string() << ")\n";
    exit_code() = 1;
  }
}

}  // namespace

void register_run_command(CLI::App& app) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand("run", "Run a scene and write frames, stats and a summary");
  cmd->add_option("scene", args->scene, "Scene file (JSON) or built-in scene name");
  cmd->add_option("--out", args->out, "Output directory (default out/<scene name>)");
  auto* steps = cmd->add_option("--steps", args->steps, "Number of steps (overrides the scene)");
  auto* time = cmd->add_option("--time", args->time, "Simulated time; steps = ceil(time / dt)");
  steps->excludes(time);
  cmd->add_option("--dt", args->dt, "Time step (overrides flow.dt)");
  cmd->add_option("--threads", args->threads, "Worker threads (0 = all cores)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--set", args->sets,
                  "Override a scene key: KEY=VALUE with a dotted KEY (repeatable)")
      ->allow_extra_args(false);
  cmd->add_flag("--quiet", args->quiet, "No progress output");
  cmd->add_option("--resume", args->resume, "Continue the run in DIR from its checkpoint");
  cmd->add_flag("--check", args->check,
                "Validate the mesh after every step, intersections included");
  cmd->callback([args] { run_command(*args); });
}

void register_scenes_command(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("scenes", "List the built-in scenes");
  cmd->callback([] {
    std::size_t width = 0;
    for (const BuiltinScene& b : builtin_scenes()) width = std::max(width, b.name.size());
    for (const BuiltinScene& b : builtin_scenes()) {
      std::string description;
      try {
        description = load_scene(std::string(b.name)).description;
      } catch (const InputError& e) {
        description = std::string("(invalid scene: ") + e.what() + ")";
      }
      std::cout << b.name << std::string(width - b.name.size() + 2, ' ') << description << "\n";
    }
  });
}

void register_measure_command(CLI::App& app) {
  struct MeasureArgs {
    std::string mesh;
    std::string labels;
    bool json = false;
  };
  auto args = std::make_shared<MeasureArgs>();
  CLI::App* cmd =
      app.add_subcommand("measure", "Area, volumes, junctions and Plateau angle errors of a mesh");
  cmd->add_option("mesh", args->mesh, "Mesh file (PLY, or OBJ with a label file)")->required();
  cmd->add_option("--labels", args->labels, "Label file of an OBJ mesh (default <stem>.labels)");
  cmd->add_flag("--json", args->json, "Print JSON");
  cmd->callback([args] {
    const FileMeasure m = measure_file(args->mesh, args->labels);
    if (args->json) {
      std::cout << file_measure_to_json(m).dump(2) << "\n";
    } else {
      std::cout << file_measure_to_text(m);
    }
  });
}

}  // namespace plateau::cli
