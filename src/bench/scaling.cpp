// Scaling series: one bubble at growing resolution and lattices of growing cell counts, each
// point measured (time per step, peak memory) in its own process, and power-law fits.
#include <sys/resource.h>

#include <cmath>
#include <limits>
#include <sstream>

#include "bench/bench_detail.hpp"
#include "plateau/bench.hpp"
#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "plateau/io.hpp"
#include "render/process.hpp"

namespace plateau {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

using bench_detail::fixed;
using bench_detail::pad_left;

/// The built-in cube_bubble scene: the settings both series run with.
Scene cube_bubble_scene() {
  std::optional<Scene> s = bench_detail::builtin_scene("cube_bubble");
  if (!s) throw InputError("the built-in scene 'cube_bubble' is missing");
  return *s;
}

std::string exponent_text(double a) {
  return std::isfinite(a) ? fixed(a, 2) : "n/a";
}

double share(const ScalingPoint& p) {
  return p.timing_ms.per_step > 0 ? p.timing_ms.volume_correction / p.timing_ms.per_step : 0;
}

double bytes_per_vertex(const ScalingPoint& p) {
  return p.vertices > 0 ? static_cast<double>(p.peak_rss_bytes - p.start_rss_bytes) / p.vertices
                        : 0;
}

std::string cells_text(int k) {
  const std::int64_t n = static_cast<std::int64_t>(k) * k * k;
  return std::to_string(n) + (n == 1 ? " cell" : " cells");
}

std::string point_line(const ScalingPoint& p) {
  std::ostringstream os;
  os << series_name(p.series) << " " << p.size << ": ";
  if (!p.error.empty()) {
    os << "failed: " << p.error;
    return os.str();
  }
  os << p.vertices << " vertices, " << p.faces << " faces, " << fixed(p.timing_ms.per_step, 1)
     << " ms/step (volume correction " << fixed(100 * share(p), 1) << " %), peak "
     << fixed(static_cast<double>(p.peak_rss_bytes) / (1024.0 * 1024.0), 1) << " MiB ("
     << fixed(bytes_per_vertex(p), 0) << " bytes/vertex)";
  return os.str();
}

ScalingPoint measure_in_child(ScalingSeries series, int size, const ScalingOptions& o) {
  std::vector<std::string> argv = o.child_command;
  argv.insert(argv.end(),
              {"--scaling-point", std::string(series_name(series)) + ":" + std::to_string(size),
               "--warmup", std::to_string(o.warmup), "--steps", std::to_string(o.steps),
               "--threads", std::to_string(o.threads)});
  std::string out;
  const int code = render_detail::run_process(argv, &out);
  ScalingPoint p;
  p.series = series;
  p.size = size;
  if (code != 0) {
    p.error = code < 0 ? "could not start " + argv.front()
                       : "the measuring process exited with status " + std::to_string(code);
    return p;
  }
  // The point is the last line the child printed.
  const std::size_t end = out.find_last_not_of("\n");
  const std::size_t begin = end == std::string::npos ? 0 : out.rfind('\n', end);
  const std::string line =
      end == std::string::npos ? "" : out.substr(begin == std::string::npos ? 0 : begin + 1);
  try {
    return scaling_point_from_json(json::parse(line));
  } catch (const std::exception& e) {
    p.error = std::string("unreadable output from the measuring process: ") + e.what();
    return p;
  }
}

double fit_of(const std::vector<ScalingPoint>& points, bool by_cells, bool volume_correction) {
  std::vector<double> x, y;
  for (const ScalingPoint& p : points) {
    if (!p.error.empty()) continue;
    x.push_back(by_cells ? std::pow(static_cast<double>(p.size), 3)
                         : static_cast<double>(p.vertices));
    y.push_back(volume_correction ? p.timing_ms.volume_correction : p.timing_ms.per_step);
  }
  return fit_power_law(x, y);
}

json timings_json(const RunTimings& t) {
  return {{"area_gradient", t.area_gradient},
          {"volume_correction", t.volume_correction},
          {"tracker", t.tracker},
          {"other", t.other},
          {"per_step", t.per_step}};
}

std::string series_table(const std::vector<ScalingPoint>& points, ScalingSeries s) {
  const bool lattice = s == ScalingSeries::Lattice;
  std::string out = pad_left(lattice ? "cells" : "resolution", 10);
  for (const char* h :
       {"vertices", "faces", "ms/step", "vol corr", "share", "peak MiB", "B/vertex"})
    out += "  " + pad_left(h, 10);
  out += "\n";
  for (const ScalingPoint& p : points) {
    const std::int64_t n = lattice ? static_cast<std::int64_t>(p.size) * p.size * p.size : p.size;
    out += pad_left(std::to_string(n), 10);
    if (!p.error.empty()) {
      out += "  failed: " + p.error + "\n";
      continue;
    }
    for (const std::string& cell :
         {std::to_string(p.vertices), std::to_string(p.faces), fixed(p.timing_ms.per_step, 2),
          fixed(p.timing_ms.volume_correction, 2), fixed(100 * share(p), 1) + "%",
          fixed(static_cast<double>(p.peak_rss_bytes) / (1024.0 * 1024.0), 1),
          fixed(bytes_per_vertex(p), 0)}) {
      out += "  " + pad_left(cell, 10);
    }
    out += "\n";
  }
  return out;
}

}  // namespace

const char* series_name(ScalingSeries s) {
  return s == ScalingSeries::Bubble ? "bubble" : "lattice";
}

std::int64_t peak_rss_bytes() {
  rusage u{};
  if (::getrusage(RUSAGE_SELF, &u) != 0) return 0;
  return static_cast<std::int64_t>(u.ru_maxrss) * 1024;  // Linux reports KiB
}

std::pair<ScalingSeries, int> parse_scaling_point(std::string_view text) {
  const auto fail = [&]() -> std::pair<ScalingSeries, int> {
    throw InputError(
        "--scaling-point: expected bubble:RESOLUTION or lattice:CELLS_PER_SIDE (a "
        "positive integer), got '" +
        std::string(text) + "'");
  };
  const std::size_t colon = text.find(':');
  if (colon == std::string_view::npos) return fail();
  const std::string_view name = text.substr(0, colon);
  const std::string number(text.substr(colon + 1));
  ScalingSeries s;
  if (name == "bubble") {
    s = ScalingSeries::Bubble;
  } else if (name == "lattice") {
    s = ScalingSeries::Lattice;
  } else {
    return fail();
  }
  if (number.empty() || number.size() > 6 ||
      number.find_first_not_of("0123456789") != std::string::npos)
    return fail();
  const int n = std::stoi(number);
  if (n < 1) return fail();
  return {s, n};
}

ScalingPoint measure_scaling_point(ScalingSeries series, int size, const ScalingOptions& options) {
  Scene scene = cube_bubble_scene();
  // Both series keep the cube_bubble scene's ratio of time step to grid spacing, so that the
  // stability bound asks for no sub-steps at any size and every point times much the same work per
  // vertex (the cube's fast edges in the first steps can still ask the travel bound for a few).
  const double side = std::cbrt(scene.mesh.volume.value_or(8.0));
  const double dt_per_spacing = scene.flow.dt / (side / scene.mesh.resolution);
  ScalingPoint p;
  p.series = series;
  p.size = size;
  p.start_rss_bytes = peak_rss_bytes();
  bench_detail::TempDirectory dir("plateau_bench_scaling");
  if (series == ScalingSeries::Bubble) {
    if (size < 1 || size > 100000)
      throw InputError("bubble: resolution must be in [1, 100000], got " + std::to_string(size));
    scene.mesh.resolution = size;
    scene.flow.dt = dt_per_spacing * side / size;
    const MeshCounts c = *generator_counts(scene.mesh);
    p.vertices = static_cast<Index>(c.vertices);
    p.faces = static_cast<Index>(c.faces);
    p.regions = 2;
  } else {
    if (size < 1 || size > 40)
      throw InputError("lattice: cells per side must be in [1, 40], got " + std::to_string(size));
    const int k = size;
    std::vector<Label> cells(static_cast<std::size_t>(k) * k * k);
    for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<Label>(i + 1);
    const fs::path file = dir.path() / "lattice.ply";
    {
      const FoamMesh mesh = make_cell_complex(k, k, k, cells, 1.0, kLatticeResolution);
      p.vertices = mesh.num_vertices();
      p.faces = mesh.num_faces();
      write_ply(file, mesh.to_data());
    }
    p.regions = static_cast<Index>(cells.size()) + 1;
    scene.name = "lattice";
    scene.description = std::to_string(k) + "^3 cubic cells";
    scene.mesh = MeshSpec{};
    scene.mesh.file = file;
    scene.open_regions = std::vector<Label>{0};
    scene.targets.clear();
    scene.analytic_area.reset();
    scene.flow.dt = dt_per_spacing / kLatticeResolution;
  }
  const bench_detail::TimedRun t = bench_detail::timed_run(scene, options.warmup, options.steps,
                                                           options.threads, dir.path() / "run");
  p.steps = t.steps;
  p.timing_ms = t.medians;
  p.peak_rss_bytes = peak_rss_bytes();
  return p;
}

json scaling_point_to_json(const ScalingPoint& p) {
  json j = {{"series", series_name(p.series)},
            {"size", p.size},
            {"vertices", p.vertices},
            {"faces", p.faces},
            {"regions", p.regions},
            {"steps", p.steps},
            {"timing_ms", timings_json(p.timing_ms)},
            {"peak_rss_bytes", p.peak_rss_bytes},
            {"start_rss_bytes", p.start_rss_bytes},
            {"bytes_per_vertex", bytes_per_vertex(p)}};
  if (p.series == ScalingSeries::Lattice)
    j["cells"] = static_cast<std::int64_t>(p.size) * p.size * p.size;
  if (!p.error.empty()) j["error"] = p.error;
  return j;
}

ScalingPoint scaling_point_from_json(const json& j) {
  try {
    ScalingPoint p;
    p.series = parse_scaling_point(j.at("series").get<std::string>() + ":1").first;
    p.size = j.at("size").get<int>();
    p.vertices = j.at("vertices").get<Index>();
    p.faces = j.at("faces").get<Index>();
    p.regions = j.at("regions").get<Index>();
    p.steps = j.at("steps").get<std::int64_t>();
    const json& t = j.at("timing_ms");
    p.timing_ms = {t.at("area_gradient").get<double>(), t.at("volume_correction").get<double>(),
                   t.at("tracker").get<double>(), t.at("other").get<double>(),
                   t.at("per_step").get<double>()};
    p.peak_rss_bytes = j.at("peak_rss_bytes").get<std::int64_t>();
    p.start_rss_bytes = j.at("start_rss_bytes").get<std::int64_t>();
    p.error = j.value("error", std::string());
    return p;
  } catch (const json::exception& e) {
    throw InputError(std::string("not a scaling point: ") + e.what());
  }
}

double fit_power_law(std::span<const double> x, std::span<const double> y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  for (std::size_t i = 0; i < std::min(x.size(), y.size()); ++i) {
    if (!(x[i] > 0) || !(y[i] > 0)) continue;
    const double lx = std::log(x[i]);
    const double ly = std::log(y[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
    ++n;
  }
  if (n < 2) return kNaN;
  const double var = sxx - sx * sx / n;
  if (!(var > 1e-12 * std::max(1.0, sxx))) return kNaN;
  return (sxy - sx * sy / n) / var;
}

bool ScalingResult::complete() const {
  for (const auto* series : {&bubble, &lattice}) {
    for (const ScalingPoint& p : *series) {
      if (!p.error.empty()) return false;
    }
  }
  return true;
}

ScalingResult run_scaling(const ScalingOptions& o) {
  if (o.warmup < 0) throw InputError("--warmup: must be >= 0, got " + std::to_string(o.warmup));
  if (o.steps < 1) throw InputError("--steps: must be >= 1, got " + std::to_string(o.steps));
  if (o.threads < 0) throw InputError("--threads: must be >= 0, got " + std::to_string(o.threads));
  if (o.max_vertices < 1)
    throw InputError("--max-vertices: must be >= 1, got " + std::to_string(o.max_vertices));
  if (o.max_cells < 1)
    throw InputError("--max-cells: must be >= 1, got " + std::to_string(o.max_cells));
  const auto log = [&o](const std::string& line) {
    if (o.log) o.log(line);
  };
  ScalingResult r;
  for (const ScalingSeries s : {ScalingSeries::Bubble, ScalingSeries::Lattice}) {
    const bool lattice = s == ScalingSeries::Lattice;
    std::vector<ScalingPoint>& points = lattice ? r.lattice : r.bubble;
    for (const int size : lattice ? lattice_series(o.max_cells) : bubble_series(o.max_vertices)) {
      if (lattice) {
        log("lattice " + std::to_string(size) + ": " + cells_text(size) + " ...");
      } else {
        MeshSpec spec;
        spec.generator = "cube_bubble";
        spec.resolution = size;
        log("bubble " + std::to_string(size) + ": " +
            std::to_string(generator_counts(spec)->vertices) + " vertices ...");
      }
      ScalingPoint p;
      if (o.child_command.empty()) {
        try {
          p = measure_scaling_point(s, size, o);
        } catch (const SimulationError& e) {
          p.series = s;
          p.size = size;
          p.error = e.what();
        }
      } else {
        p = measure_in_child(s, size, o);
      }
      log(point_line(p));
      points.push_back(p);
    }
  }
  r.bubble_exponent = fit_of(r.bubble, false, false);
  r.lattice_exponent = fit_of(r.lattice, true, false);
  r.lattice_vc_exponent = fit_of(r.lattice, true, true);
  return r;
}

std::string scaling_table(const ScalingResult& r) {
  std::string out = "one bubble (cube_bubble, dt scaled with the grid spacing)\n";
  out += series_table(r.bubble, ScalingSeries::Bubble);
  out += "time per step ~ vertices^" + exponent_text(r.bubble_exponent) + "\n\n";
  out += "lattice of cubic cells (each a closed region; " + std::to_string(kLatticeResolution) +
         "x" + std::to_string(kLatticeResolution) + " grid per cell face)\n";
  out += series_table(r.lattice, ScalingSeries::Lattice);
  out += "time per step ~ cells^" + exponent_text(r.lattice_exponent) +
         ", volume correction ~ cells^" + exponent_text(r.lattice_vc_exponent) + "\n";
  out +=
      "\n(medians over the timed steps; B/vertex = peak memory above the program's own, per "
      "vertex)\n";
  return out;
}

json scaling_to_json(const ScalingResult& r) {
  json j;
  for (const auto& [key, points] :
       {std::pair{"bubble", &r.bubble}, std::pair{"lattice", &r.lattice}}) {
    json list = json::array();
    for (const ScalingPoint& p : *points) list.push_back(scaling_point_to_json(p));
    j[key] = list;
  }
  const auto num = [](double a) { return std::isfinite(a) ? json(a) : json(nullptr); };
  j["exponents"] = {{"bubble_per_step_vs_vertices", num(r.bubble_exponent)},
                    {"lattice_per_step_vs_cells", num(r.lattice_exponent)},
                    {"lattice_volume_correction_vs_cells", num(r.lattice_vc_exponent)}};
  return j;
}

}  // namespace plateau
