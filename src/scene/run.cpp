// The run driver: events → tracker → flow per step, measurements and atomic outputs, resumable
// from checkpoints, stopping cleanly on request or failure.
#include "plateau/run.hpp"

#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <regex>
#include <string>
#include <utility>
#include <vector>

#include "plateau/atomic_file.hpp"
#include "plateau/checkpoint.hpp"
#include "plateau/error.hpp"
#include "plateau/flow.hpp"
#include "plateau/io.hpp"
#include "plateau/tracker.hpp"

namespace plateau {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

/// The limiter's arrays are freed before the tracker runs once they hold this much (about 370 000
/// triangles): below, reallocating them every step costs more than the memory is worth; above,
/// they would add some 180 bytes per triangle to the tracker's peak (on the 1M-vertex bubble,
/// freeing them took the peak from 957 to 922 bytes per vertex, within the noise of its time).
constexpr std::size_t kReleaseLimiterFrom = std::size_t{64} << 20;

double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

std::string frame_name(std::int64_t n) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "frame_%05lld.ply", static_cast<long long>(n));
  return buf;
}

/// The first non-finite position or velocity of a live vertex, as a message (empty if none).
std::string non_finite(const FoamMesh& mesh) {
  for (VertexId v : mesh.vertices()) {
    const Vec3& x = mesh.position(v);
    const Vec3& u = mesh.velocity(v);
    if (!x.allFinite()) return "vertex " + std::to_string(v.idx) + " has a non-finite position";
    if (!u.allFinite()) return "vertex " + std::to_string(v.idx) + " has a non-finite velocity";
  }
  return {};
}

std::int64_t steps_for_time(double time, double dt) {
  if (!(time > 0) || !std::isfinite(time)) throw InputError("--time: must be finite and > 0");
  return static_cast<std::int64_t>(std::ceil(time / dt * (1 - 1e-12)));
}

/// Per-step timings, for the medians of summary.json.
struct Timings {
  std::vector<double> area_gradient, volume_correction, tracker, other, per_step;
};

/// Everything a run keeps between steps besides its resumable state.
class Driver {
 public:
  Driver(Scene scene, const RunOptions& opt, RunState state, fs::path out, std::int64_t total)
      : scene_(std::move(scene)),
        opt_(opt),
        st_(std::move(state)),
        out_(std::move(out)),
        total_(total),
        csv_(st_.tracked_regions) {}

  RunResult go(bool fresh);

 private:
  void prepare_directory(bool fresh);
  void fire_events();
  void record(double step_ms);
  void write_summary(RunStatus status, const std::string& diagnosis);
  /// After the last step: the limiter's arrays and the pre-step copy need not stay alongside the
  /// last frame and the summary's exact intersection check.
  void release_step_memory() {
    release_limiter_workspace();
    previous_ = FoamMesh{};
  }
  void log(const std::string& line) const {
    if (opt_.log) opt_.log(line);
  }
  void log_refusals();

  Scene scene_;
  const RunOptions& opt_;
  RunState st_;
  fs::path out_;
  std::int64_t total_;
  StatsCsv csv_;
  std::vector<std::string> rows_;
  StatsRow last_row_;
  std::int64_t last_frame_step_ = -1;
  std::int64_t row_steps_ = 0;
  double row_ms_ = 0;
  std::int64_t row_substeps_ = 0;
  /// Tracker rewrites refused since the last frame, by operation and reason.
  std::map<std::string, std::int64_t> refusals_;
  std::int64_t refusals_from_ = -1;
  Timings timings_;
  Clock::time_point start_ = Clock::now();
  /// The mesh before the step in progress, restored if the step fails. Kept from step to step so
  /// that the copy reuses its arrays (every vertex's face list) instead of allocating them anew.
  FoamMesh previous_;
};

void Driver::prepare_directory(bool fresh) {
  fs::create_directories(out_ / "frames");
  // Frames beyond the state we continue from (or every frame, for a fresh run) are stale.
  for (const auto& entry : fs::directory_iterator(out_ / "frames")) {
    static const std::regex kFrame(R"(frame_(\d+)\.ply)");
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (!std::regex_match(name, m, kFrame)) continue;
    if (fresh || std::stoll(m[1].str()) >= st_.next_frame) fs::remove(entry.path());
  }
  if (fresh) {
    std::error_code ec;
    fs::remove(out_ / "checkpoint.bin", ec);
    fs::remove(out_ / "summary.json", ec);
  } else {
    rows_ = read_stats_rows(out_ / "stats.csv", csv_.header(), st_.step);
  }
  write_file_atomic(out_ / "scene.json", scene_to_json(scene_).dump(2) + "\n");
}

void Driver::fire_events() {
  FoamMesh& mesh = st_.mesh;
  RegionTable& regions = mesh.regions();
  for (std::size_t i = 0; i < scene_.events.size(); ++i) {
    const EventSpec& e = scene_.events[i];
    if (e.at_step != st_.step) continue;
    const std::string where =
        "events." + std::to_string(i) + " at step " + std::to_string(st_.step);
    if (e.kind == EventSpec::Kind::BurstRandom) {
      const std::vector<Label> burst = burst_random_regions(mesh, e.seed, st_.step, e.count);
      st_.tracker_totals.bursts += static_cast<std::int64_t>(burst.size());
      std::string names;
      for (Label l : burst) names += (names.empty() ? "" : ", ") + std::to_string(l);
      if (burst.empty()) {
        log(where + ": burst_random: no closed region touches an open region; event skipped");
      } else {
        log(where + ": burst_random burst region" + (burst.size() > 1 ? "s " : " ") + names +
            (static_cast<int>(burst.size()) < e.count ? " (no other region could burst)" : ""));
      }
      continue;
    }
    if (!regions.contains(e.region) || !regions.is_closed(e.region)) {
      log(where + ": region " + std::to_string(e.region) +
          " is no longer a closed region; event skipped");
      continue;
    }
    if (e.kind == EventSpec::Kind::Burst) {
      const std::vector<Label> can = burstable_regions(mesh);
      if (!std::binary_search(can.begin(), can.end(), e.region)) {
        log(where + ": region " + std::to_string(e.region) +
            " touches no open region, so it cannot burst; event skipped");
        continue;
      }
      burst_region(mesh, e.region);
      ++st_.tracker_totals.bursts;
      log(where + ": burst region " + std::to_string(e.region));
      continue;
    }
    // A new ramp replaces any ramp of the same region still in progress.
    st_.ramps.erase(std::remove_if(st_.ramps.begin(), st_.ramps.end(),
                                   [&](const VolumeRamp& r) { return r.region == e.region; }),
                    st_.ramps.end());
    VolumeRamp r;
    r.region = e.region;
    r.from = regions[e.region].target_volume;
    r.to = e.scale ? *e.scale * r.from : *e.volume;
    r.start_step = st_.step;
    r.over_steps = e.over_steps;
    st_.ramps.push_back(r);
  }
  std::vector<VolumeRamp> keep;
  for (const VolumeRamp& r : st_.ramps) {
    const std::int64_t done = st_.step - r.start_step + 1;
    if (regions.contains(r.region) && regions.is_closed(r.region)) {
      regions[r.region].target_volume = done >= r.over_steps
                                            ? r.to
                                            : r.from + (r.to - r.from) * static_cast<double>(done) /
                                                           static_cast<double>(r.over_steps);
    }
    if (done < r.over_steps) keep.push_back(r);
  }
  st_.ramps = std::move(keep);
}

void Driver::log_refusals() {
  // One line per frame, the most frequent reasons first: a rewrite that keeps being refused shows
  // up without a line per attempt.
  if (refusals_.empty()) return;
  std::vector<std::pair<std::int64_t, std::string>> by_count;
  std::int64_t total = 0;
  for (const auto& [why, n] : refusals_) {
    by_count.emplace_back(-n, why);
    total += n;
  }
  std::sort(by_count.begin(), by_count.end());
  std::string line = "steps " + std::to_string(refusals_from_) + "-" + std::to_string(st_.step) +
                     ": the tracker refused " + std::to_string(total) + " rewrites:";
  constexpr std::size_t kShown = 4;
  for (std::size_t k = 0; k < by_count.size() && k < kShown; ++k) {
    line += (k == 0 ? " " : "; ") + by_count[k].second + " (" + std::to_string(-by_count[k].first) + ")";
  }
  if (by_count.size() > kShown) line += "; " + std::to_string(by_count.size() - kShown) + " other reasons";
  log(line);
  refusals_.clear();
  refusals_from_ = -1;
}

void Driver::record(double step_ms) {
  StatsRow row;
  row.step = st_.step;
  row.time = st_.time;
  row.measure = measure_mesh(st_.mesh);
  row.step_ms = step_ms;
  row.substeps = row_substeps_;
  row.totals = st_.tracker_totals;
  MeshData data = st_.mesh.to_data();
  data.comments = frame_comments(st_.mesh, scene_.name, st_.step, st_.time);
  write_ply(out_ / "frames" / frame_name(st_.next_frame), data, scene_.output.format);
  ++st_.next_frame;
  rows_.push_back(csv_.row(row));
  std::string csv = csv_.header() + "\n";
  for (const std::string& r : rows_) csv += r + "\n";
  write_file_atomic(out_ / "stats.csv", csv);
  write_checkpoint(out_ / "checkpoint.bin", st_);
  last_row_ = row;
  last_frame_step_ = st_.step;
  row_steps_ = 0;
  row_ms_ = 0;
  row_substeps_ = 0;
}

void Driver::write_summary(RunStatus status, const std::string& diagnosis) {
  const FoamMesh& mesh = st_.mesh;
  const MeshMeasure& m = last_row_.measure;
  const RegionTable& regions = mesh.regions();
  json s;
  s["scene"] = scene_.name;
  s["status"] = status_name(status);
  if (!diagnosis.empty()) s["diagnosis"] = diagnosis;
  s["steps"] = st_.step;
  s["steps_requested"] = total_;
  s["sim_time"] = st_.time;
  s["dt"] = scene_.flow.dt;
  s["vertices"] = m.vertices;
  s["faces"] = m.faces;
  Label live = 0;
  for (Label l = 0; l < regions.size(); ++l) live += regions.is_dead(l) ? 0 : 1;
  s["regions"] = live;
  s["open_regions"] = regions.open();
  s["closed_regions"] = regions.closed();
  s["total_area"] = m.total_area;
  add_measure_keys(s, m);
  s["intersection_free"] = intersection_free(mesh);
  const TrackerReport& t = st_.tracker_totals;
  s["topology_events"] = {
      {"merges", t.merges}, {"pinches", t.pinches}, {"bursts", t.bursts}, {"t1", t.t1}};
  s["tracker"] = {{"splits", t.splits},
                  {"collapses", t.collapses},
                  {"flips", t.flips},
                  {"smoothed", t.smoothed},
                  {"refused", t.refused}};
  s["substeps_total"] = st_.substeps_total;
  s["frames"] = st_.next_frame;
  s["timing_ms"] = {{"area_gradient", median(timings_.area_gradient)},
                    {"volume_correction", median(timings_.volume_correction)},
                    {"tracker", median(timings_.tracker)},
                    {"other", median(timings_.other)},
                    {"per_step", median(timings_.per_step)}};
  if (scene_.analytic_area) {
    const double a = *scene_.analytic_area;
    s["analytic"] = {{"total_area", a}, {"area_relative_error", (m.total_area - a) / a}};
  }
  write_file_atomic(out_ / "summary.json", s.dump(2) + "\n");
}

RunResult Driver::go(bool fresh) {
  prepare_directory(fresh);
  if (fresh) {
    record(0);
  } else {
    // The state continues from a frame: measure it for the summary without writing it again.
    last_row_.step = st_.step;
    last_row_.time = st_.time;
    last_row_.measure = measure_mesh(st_.mesh);
    last_frame_step_ = st_.step;
  }
  const std::int64_t first = st_.step;
  const bool validate = scene_.check.validate_every_step;
  ValidateOptions vo;
  vo.check_intersections = scene_.check.intersections;
  const double dt = scene_.flow.dt;

  // Sub-stepping messages: when it starts, when the count doubles, and a total at the end.
  std::string flow_line;
  const auto flow_log = [&flow_line](const std::string& line) { flow_line = line; };
  int reported_substeps = 1;
  std::int64_t substepped_steps = 0;
  int max_substeps = 1;

  RunStatus status = RunStatus::Completed;
  std::string diagnosis;
  auto stop_requested = [&] { return opt_.stop != nullptr && opt_.stop->load(); };
  while (st_.step < total_) {
    if (stop_requested()) {
      status = RunStatus::Interrupted;
      break;
    }
    const auto t0 = Clock::now();
    previous_.copy_without_adjacency(st_.mesh);
    const std::vector<VolumeRamp> previous_ramps = st_.ramps;
    TrackerReport tr;
    StepReport fr;
    try {
      fire_events();
      if (st_.tracker.enabled) {
        TrackerSettings ts = st_.tracker;
        // Border refinement waits until the start-up transient is over (see TrackerSettings).
        if (st_.step < ts.junction_refine_from_step) ts.junction_edge_ratio = 1.0;
        // The limiter's arrays wait for the next sub-step, but a large mesh's are better freed for
        // the tracker's own than kept alongside them (see kReleaseLimiterFrom).
        release_limiter_workspace(kReleaseLimiterFrom);
        tr = track(st_.mesh, ts);
      }
      fr = flow_step(st_.mesh, scene_.flow, flow_log);
      const std::string bad = non_finite(st_.mesh);
      if (!bad.empty()) throw SimulationError(bad + " after the step");
      if (validate) st_.mesh.validate(vo);
    } catch (const SimulationError& e) {
      diagnosis = e.what();
    } catch (const TopologyError& e) {
      diagnosis = std::string("invalid mesh: ") + e.what();
    }
    if (!diagnosis.empty()) {
      diagnosis = "step " + std::to_string(st_.step + 1) + ": " + diagnosis;
      previous_.restore_adjacency();
      st_.mesh = std::move(previous_);
      st_.ramps = previous_ramps;
      status = RunStatus::Failed;
      break;
    }
    st_.mesh.compact();
    ++st_.step;
    st_.time = static_cast<double>(st_.step) * dt;
    st_.tracker_totals += tr;
    for (const std::string& line : tr.events) log("step " + std::to_string(st_.step) + ": " + line);
    if (!tr.refusals.empty() && refusals_from_ < 0) refusals_from_ = st_.step;
    for (const auto& [why, n] : tr.refusals) refusals_[why] += n;
    st_.substeps_total += fr.substeps;
    row_substeps_ += fr.substeps;
    if (fr.substeps > 1) {
      ++substepped_steps;
      max_substeps = std::max(max_substeps, fr.substeps);
      if (substepped_steps == 1 || fr.substeps >= 2 * reported_substeps) {
        log("step " + std::to_string(st_.step) + ": " + flow_line);
        reported_substeps = fr.substeps;
      }
    }
    const bool stopping = stop_requested();
    const bool frame = st_.step % scene_.output.every == 0 || st_.step == total_ || stopping;
    const auto t1 = Clock::now();
    ++row_steps_;
    row_ms_ += ms_between(t0, t1);
    if (frame) {
      if (st_.step == total_ || stopping) release_step_memory();
      record(row_ms_ / static_cast<double>(row_steps_));
      log_refusals();
    }
    const double step_ms = ms_between(t0, Clock::now());
    timings_.area_gradient.push_back(fr.timings.area_gradient);
    timings_.volume_correction.push_back(fr.timings.volume_correction);
    timings_.tracker.push_back(tr.ms);
    timings_.per_step.push_back(step_ms);
    timings_.other.push_back(
        std::max(0.0, step_ms - fr.timings.area_gradient - fr.timings.volume_correction - tr.ms));
    if (opt_.progress) {
      RunProgress p;
      p.step = st_.step;
      p.total = total_;
      p.first_step = first;
      p.time = st_.time;
      p.elapsed_s = ms_between(start_, Clock::now()) / 1000.0;
      p.frame = frame;
      p.row = frame ? &last_row_ : nullptr;
      p.timings = {fr.timings.area_gradient, fr.timings.volume_correction, tr.ms,
                   timings_.other.back(), step_ms};
      opt_.progress(p);
    }
    if (stopping) {
      status = RunStatus::Interrupted;
      break;
    }
  }
  if (substepped_steps > 0) {
    log("sub-stepping: " + std::to_string(substepped_steps) + " of " +
        std::to_string(st_.step - first) + " steps needed sub-steps (at most " +
        std::to_string(max_substeps) + " per step)");
  }
  release_step_memory();
  if (last_frame_step_ != st_.step)
    record(row_steps_ > 0 ? row_ms_ / static_cast<double>(row_steps_) : 0);
  write_summary(status, diagnosis);

  RunResult result;
  result.status = status;
  result.out_dir = out_;
  result.steps = st_.step;
  result.diagnosis = diagnosis;
  std::ifstream in(out_ / "summary.json");
  result.summary = json::parse(in);
  return result;
}

}  // namespace

const char* status_name(RunStatus s) {
  switch (s) {
    case RunStatus::Completed:
      return "completed";
    case RunStatus::Interrupted:
      return "interrupted";
    case RunStatus::Failed:
      return "failed";
  }
  return "failed";
}

RunResult run(const Scene& scene_in, const RunOptions& opt) {
  std::optional<tbb::global_control> threads;
  if (opt.threads < 0)
    throw InputError("--threads: must be >= 0, got " + std::to_string(opt.threads));
  if (opt.threads > 0) {
    threads.emplace(tbb::global_control::max_allowed_parallelism,
                    static_cast<std::size_t>(opt.threads));
  }
  if (opt.steps && opt.time) throw InputError("--steps and --time: give one, not both");
  if (opt.steps && *opt.steps < 0)
    throw InputError("--steps: must be >= 0, got " + std::to_string(*opt.steps));
  if (opt.dt && !(std::isfinite(*opt.dt) && *opt.dt > 0))
    throw InputError("--dt: must be finite and > 0");

  Scene scene = scene_in;
  fs::path out = opt.out_dir.empty() ? fs::path("out") / scene.name : opt.out_dir;
  RunState state;
  if (opt.resume) {
    if (opt.dt) throw InputError("--dt: the time step cannot change when resuming a run");
    const fs::path ckpt = out / "checkpoint.bin";
    state = read_checkpoint(ckpt);
    scene = parse_scene(state.scene_json, ckpt.string() + " (stored scene)", out);
  } else {
    if (opt.dt) scene.flow.dt = *opt.dt;
    BuiltScene built = build_scene(scene);
    state.mesh = std::move(built.mesh);
    state.mesh.compact();
    scene.analytic_area = built.analytic_area;
    state.tracker = resolve_tracker_settings(scene.tracker, state.mesh);
    state.tracked_regions = state.mesh.regions().closed();
  }
  std::int64_t total = scene.steps;
  if (opt.steps) {
    total = *opt.steps;
  } else if (opt.time) {
    total = steps_for_time(*opt.time, scene.flow.dt);
  } else if (scene.time) {
    total = steps_for_time(*scene.time, scene.flow.dt);
  }
  if (total < state.step) {
    throw InputError("--steps: " + std::to_string(total) + " is below the " +
                     std::to_string(state.step) + " steps the run in " + out.string() +
                     " has already taken");
  }
  scene.steps = total;
  scene.time.reset();
  if (opt.check) {
    scene.check.validate_every_step = true;
    scene.check.intersections = true;
    scene.flow.exact_check = true;
  }
  state.scene_json = scene_to_json(scene).dump();
  Driver driver(std::move(scene), opt, std::move(state), out, total);
  return driver.go(!opt.resume);
}

}  // namespace plateau
