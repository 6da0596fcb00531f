// The paper's timing scenes at the paper's sizes, each timed step by step through the run driver.
#include <stdlib.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <limits>
#include <system_error>

#include "bench/bench_detail.hpp"
#include "plateau/bench.hpp"
#include "plateau/error.hpp"

namespace plateau {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace bench_detail {

TempDirectory::TempDirectory(const std::string& prefix) {
  std::error_code ec;
  const fs::path base = fs::temp_directory_path(ec);
  if (ec) throw IoError("no temporary directory: " + ec.message());
  std::string name = (base / (prefix + "_XXXXXX")).string();
  if (::mkdtemp(name.data()) == nullptr) {
    throw IoError("cannot create a temporary directory in " + base.string() + ": " +
                  std::strerror(errno));
  }
  path_ = name;
}

TempDirectory::~TempDirectory() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

TimedRun timed_run(Scene scene, int warmup, int steps, int threads, const fs::path& out_dir) {
  if (warmup < 0) throw InputError("--warmup: must be >= 0, got " + std::to_string(warmup));
  if (steps < 1) throw InputError("--steps: must be >= 1, got " + std::to_string(steps));
  // Frames only at the start and at the last step, which is not timed: a frame step also
  // measures the mesh and writes a frame, stats and a checkpoint.
  scene.output.every = std::numeric_limits<int>::max();
  RunOptions opt;
  opt.out_dir = out_dir;
  opt.steps = static_cast<std::int64_t>(warmup) + steps + 1;
  opt.threads = threads;
  std::vector<double> ag, vc, tr, other, per_step;
  opt.progress = [&](const RunProgress& p) {
    if (p.step <= warmup || p.frame || static_cast<std::int64_t>(per_step.size()) >= steps) return;
    ag.push_back(p.timings.area_gradient);
    vc.push_back(p.timings.volume_correction);
    tr.push_back(p.timings.tracker);
    other.push_back(p.timings.other);
    per_step.push_back(p.timings.per_step);
  };
  const RunResult r = run(scene, opt);
  if (r.status != RunStatus::Completed) {
    throw SimulationError(scene.name + ": the run " + status_name(r.status) + " after " +
                          std::to_string(r.steps) + " steps" +
                          (r.diagnosis.empty() ? std::string() : ": " + r.diagnosis));
  }
  TimedRun t;
  t.steps = static_cast<std::int64_t>(per_step.size());
  t.medians = {median(ag), median(vc), median(tr), median(other), median(per_step)};
  t.summary = r.summary;
  return t;
}

std::optional<Scene> builtin_scene(std::string_view name) {
  for (const BuiltinScene& b : builtin_scenes()) {
    if (b.name != name) continue;
    Scene s = parse_scene(b.json, "scene '" + std::string(name) + "'",
                          fs::path(PLATEAU_SOURCE_DIR) / "scenes");
    if (s.name.empty()) s.name = std::string(name);
    return s;
  }
  return std::nullopt;
}

std::string fixed(double x, int decimals) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, x);
  return buf;
}

std::string pad_left(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : std::string(width - s.size(), ' ') + s;
}

Index live_regions(const FoamMesh& mesh) {
  const RegionTable& regions = mesh.regions();
  Index live = 0;
  for (Label l = 0; l < regions.size(); ++l) live += regions.is_dead(l) ? 0 : 1;
  return live;
}

}  // namespace bench_detail

namespace {

// Initial sizes from the paper's Fig. 10 table; then the size and time per step of the research
// implementation's own run of each scene.
constexpr std::array<PaperScene, 6> kPaperScenes = {{
    {"cube_bubble", 1003, 2002, 2, 900, 20.6},
    {"double_bubble", 1792, 3626, 3, 2200, 36.8},
    {"lattice", 6702, 16192, 126, 2700, 112.0},
    {"cube_frame", 2679, 5742, 8, 2800, 259.0},
    {"catenoid", 1346, 2688, 2, 940, 35.5},
    {"six_bubbles", 4882, 9972, 7, 4882, 109.0},
}};

using bench_detail::fixed;
using bench_detail::pad_left;

std::string pad_right(const std::string& s, std::size_t width) {
  return s.size() >= width ? s : s + std::string(width - s.size(), ' ');
}

}  // namespace

std::span<const PaperScene> paper_scenes() {
  return kPaperScenes;
}

std::optional<PaperScene> find_paper_scene(std::string_view name) {
  for (const PaperScene& p : kPaperScenes) {
    if (p.name == name) return p;
  }
  return std::nullopt;
}

const char* sizes_name(SceneSizes s) { return s == SceneSizes::Paper ? "paper" : "research"; }

std::optional<Scene> load_paper_scene(const PaperScene& p, SceneSizes sizes) {
  std::optional<Scene> s = bench_detail::builtin_scene(p.name);
  if (s) {
    s->mesh.resolution =
        resolution_for_vertices(*s, sizes == SceneSizes::Paper ? p.vertices : p.research_vertices);
  }
  return s;
}

BenchResult bench_scene(const Scene& scene, const BenchOptions& options) {
  BenchResult r;
  r.scene = scene.name;
  {
    const BuiltScene built = build_scene(scene);
    r.vertices = built.mesh.num_vertices();
    r.faces = built.mesh.num_faces();
    r.regions = bench_detail::live_regions(built.mesh);
  }
  bench_detail::TempDirectory dir("plateau_bench");
  const bench_detail::TimedRun t =
      bench_detail::timed_run(scene, options.warmup, options.steps, options.threads, dir.path());
  r.vertices_end = t.summary.value("vertices", Index{0});
  r.faces_end = t.summary.value("faces", Index{0});
  r.steps = t.steps;
  r.timing_ms = t.medians;
  return r;
}

std::string bench_table(std::span<const BenchResult> results) {
  std::size_t name_width = 5;
  for (const BenchResult& r : results) name_width = std::max(name_width, r.scene.size());
  const std::array<const char*, 9> heads = {"vertices",  "faces",    "regions", "steps", "ms/step",
                                            "area grad", "vol corr", "tracker", "other"};
  const bool research = std::any_of(results.begin(), results.end(),
                                    [](const BenchResult& r) { return r.research_ms.has_value(); });
  std::string out = pad_right("scene", name_width);
  for (const char* h : heads) out += "  " + pad_left(h, 9);
  if (research) out += "  " + pad_left("research", 9) + "  " + pad_left("speed-up", 9);
  out += "\n";
  for (const BenchResult& r : results) {
    const RunTimings& t = r.timing_ms;
    out += pad_right(r.scene, name_width);
    for (const std::string& cell :
         {std::to_string(r.vertices), std::to_string(r.faces), std::to_string(r.regions),
          std::to_string(r.steps), fixed(t.per_step, 2), fixed(t.area_gradient, 2),
          fixed(t.volume_correction, 2), fixed(t.tracker, 2), fixed(t.other, 2)}) {
      out += "  " + pad_left(cell, 9);
    }
    if (research) {
      const bool has = r.research_ms.has_value() && t.per_step > 0;
      out += "  " + pad_left(r.research_ms ? fixed(*r.research_ms, 1) : "-", 9) + "  " +
             pad_left(has ? fixed(*r.research_ms / t.per_step, 1) + "x" : "-", 9);
    }
    out += "\n";
  }
  return out;
}

json bench_to_json(std::span<const BenchResult> results) {
  json list = json::array();
  for (const BenchResult& r : results) {
    const RunTimings& t = r.timing_ms;
    list.push_back({{"scene", r.scene},
                    {"vertices", r.vertices},
                    {"faces", r.faces},
                    {"regions", r.regions},
                    {"steps", r.steps},
                    {"timing_ms",
                     {{"area_gradient", t.area_gradient},
                      {"volume_correction", t.volume_correction},
                      {"tracker", t.tracker},
                      {"other", t.other},
                      {"per_step", t.per_step}}},
                    {"vertices_end", r.vertices_end},
                    {"faces_end", r.faces_end}});
    if (r.research_ms) {
      list.back()["research_ms_per_step"] = *r.research_ms;
      if (t.per_step > 0) list.back()["speedup"] = *r.research_ms / t.per_step;
    }
  }
  return list;
}

}  // namespace plateau
