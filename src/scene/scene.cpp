// Scene loading: strict JSON parsing with dotted-path messages, --set overrides, and the mesh a
// scene builds.
#include "plateau/scene.hpp"
#include "plateau/stats.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <utility>

#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/io.hpp"

namespace plateau {

namespace {

using json = nlohmann::json;
namespace fs = std::filesystem;

const std::vector<std::string> kTopKeys = {"name",    "description", "mesh",    "open_regions",
                                           "targets", "flow",        "tracker", "constraints",
                                           "events",  "steps",       "time",    "output",
                                           "check",   "analytic",    "render"};
const std::vector<std::string> kFlowKeys = {"dt",
                                            "surface_tension",
                                            "damping",
                                            "gravity",
                                            "volume_correction",
                                            "volume_iterations",
                                            "volume_tolerance",
                                            "junction_rule",
                                            "volume_solver",
                                            "cfl_safety",
                                            "stability_bound",
                                            "max_travel",
                                            "max_travel_substeps",
                                            "adaptive_substeps",
                                            "limiter",
                                            "clearance",
                                            "exact_check"};
const std::vector<std::string> kTrackerKeys = {"enabled",
                                               "edge_length",
                                               "min_edge_ratio",
                                               "max_edge_ratio",
                                               "min_angle_deg",
                                               "max_angle_deg",
                                               "split_angle_deg",
                                               "min_area_ratio",
                                               "flips",
                                               "smoothing",
                                               "smoothing_weight",
                                               "smoothing_angle_deg",
                                               "smoothing_min_move",
                                               "junction_edge_ratio",
                                               "grading",
                                               "junction_refine_from_step",
                                               "check_clearance",
                                               "topology_changes",
                                               "t1",
                                               "merge_distance",
                                               "patch_distance",
                                               "pinch_length",
                                               "t1_distance",
                                               "t1_collapse"};
const std::vector<std::string> kGenerators = {"cube_bubble", "double_bubble", "catenoid",
                                              "cube_frame",  "twisted_wire",  "lattice",
                                              "six_bubbles", "foam",          "two_bubbles",
                                              "bubble_on_film"};
/// Top-level keys whose value is an object that --set may create when missing.
const std::vector<std::string> kSections = {"mesh",  "flow",     "tracker", "output",
                                            "check", "analytic", "targets", "render"};

std::string join(const std::vector<std::string>& items, const std::string& sep = ", ") {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i > 0) out += sep;
    out += items[i];
  }
  return out;
}

bool contains(const std::vector<std::string>& items, const std::string& s) {
  return std::find(items.begin(), items.end(), s) != items.end();
}

std::string child(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}

/// What a JSON value is, for messages.
std::string kind_of(const json& v) {
  if (v.is_number_integer() || v.is_number_unsigned()) return "an integer";
  if (v.is_number_float()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_boolean()) return "a boolean";
  if (v.is_array()) return "an array";
  if (v.is_object()) return "an object";
  return "null";
}

/// The scene-file names of an enumeration's values, in the order the error message lists them.
template <class E>
using NameTable = std::initializer_list<std::pair<const char*, E>>;

constexpr NameTable<JunctionRule> kJunctionRules = {{"constraint_gradient", JunctionRule::ConstraintGradient},
                                                    {"least_squares", JunctionRule::LeastSquares},
                                                    {"average", JunctionRule::NeighborAverage}};
constexpr NameTable<VolumeSolver> kVolumeSolvers = {
    {"auto", VolumeSolver::Auto}, {"direct", VolumeSolver::Direct}, {"iterative", VolumeSolver::Iterative}};
constexpr NameTable<StabilityBound> kStabilityBounds = {{"gershgorin", StabilityBound::Gershgorin},
                                                        {"triangles", StabilityBound::Triangles}};

/// The scene-file name of value e (the table's first name if e is not in it).
template <class E>
const char* name_of(NameTable<E> table, E e) {
  for (const auto& [name, value] : table) {
    if (value == e) return name;
  }
  return table.begin()->first;
}

/// Reads typed values out of a JSON tree, naming the offending key by its dotted path.
class Parser {
 public:
  explicit Parser(std::string origin) : origin_(std::move(origin)) {}

  [[noreturn]] void fail(const std::string& path, const std::string& msg) const {
    throw InputError(origin_ + ": " + (path.empty() ? "" : path + ": ") + msg);
  }

  void expect_object(const json& v, const std::string& path) const {
    if (!v.is_object()) fail(path, "expected an object, got " + kind_of(v));
  }

  /// Fails on the first key of `obj` not in `known`.
  void check_keys(const json& obj, const std::string& path,
                  const std::vector<std::string>& known) const {
    expect_object(obj, path);
    for (auto it = obj.begin(); it != obj.end(); ++it) {
      if (!contains(known, it.key())) {
        fail(child(path, it.key()), "unknown key; known keys" +
                                        (path.empty() ? std::string() : " of " + path) + ": " +
                                        join(known));
      }
    }
  }

  double number(const json& v, const std::string& path) const {
    if (!v.is_number()) fail(path, "expected a number, got " + kind_of(v));
    return v.get<double>();
  }

  double finite(const json& v, const std::string& path) const {
    const double x = number(v, path);
    if (!std::isfinite(x)) fail(path, "expected a finite number, got " + format_double(x));
    return x;
  }

  /// A finite number strictly greater than `lo`.
  double above(const json& v, const std::string& path, double lo) const {
    const double x = number(v, path);
    if (!std::isfinite(x) || !(x > lo))
      fail(path, "must be finite and > " + format_double(lo) + ", got " + format_double(x));
    return x;
  }

  /// A finite number in [lo, hi] (or (lo, hi] when `open_lo`).
  double in_range(const json& v, const std::string& path, double lo, double hi,
                  bool open_lo) const {
    const double x = number(v, path);
    const bool ok = std::isfinite(x) && (open_lo ? x > lo : x >= lo) && x <= hi;
    if (!ok) {
      fail(path, std::string("must be in ") + (open_lo ? "(" : "[") + format_double(lo) + ", " + format_double(hi) +
                     "], got " + format_double(x));
    }
    return x;
  }

  std::int64_t integer(const json& v, const std::string& path, std::int64_t lo) const {
    std::int64_t n = 0;
    if (v.is_number_integer()) {
      n = v.get<std::int64_t>();
    } else if (v.is_number_unsigned()) {
      const auto u = v.get<std::uint64_t>();
      if (u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
        fail(path, "integer too large");
      n = static_cast<std::int64_t>(u);
    } else if (v.is_number_float() && std::isfinite(v.get<double>()) &&
               v.get<double>() == std::floor(v.get<double>()) && std::abs(v.get<double>()) < 9e15) {
      n = static_cast<std::int64_t>(v.get<double>());
    } else {
      fail(path, "expected an integer, got " + (v.is_number() ? format_double(v.get<double>()) : kind_of(v)));
    }
    if (n < lo) fail(path, "must be >= " + std::to_string(lo) + ", got " + std::to_string(n));
    return n;
  }

  int small_int(const json& v, const std::string& path, int lo) const {
    const std::int64_t n = integer(v, path, lo);
    if (n > 1'000'000'000) fail(path, "must be at most 1000000000, got " + std::to_string(n));
    return static_cast<int>(n);
  }

  bool boolean(const json& v, const std::string& path) const {
    if (!v.is_boolean()) fail(path, "expected a boolean (true or false), got " + kind_of(v));
    return v.get<bool>();
  }

  std::string string(const json& v, const std::string& path) const {
    if (!v.is_string()) fail(path, "expected a string, got " + kind_of(v));
    return v.get<std::string>();
  }

  /// One of the table's names; else "unknown <noun> '<value>'; expected a, b or c".
  template <class E>
  E choice(const json& v, const std::string& path, const std::string& noun, NameTable<E> table) const {
    const std::string s = string(v, path);
    std::string expected;
    std::size_t k = 0;
    for (const auto& [name, value] : table) {
      if (s == name) return value;
      expected += (k == 0 ? "" : k + 1 == table.size() ? " or " : ", ") + std::string(name);
      ++k;
    }
    fail(path, "unknown " + noun + " '" + s + "'; expected " + expected);
  }

  Vec3 vec3(const json& v, const std::string& path) const {
    if (!v.is_array() || v.size() != 3) {
      fail(path, "expected an array of 3 numbers, got " +
                     (v.is_array() ? "an array of " + std::to_string(v.size()) : kind_of(v)));
    }
    Vec3 out;
    for (int i = 0; i < 3; ++i)
      out[i] = finite(v[static_cast<std::size_t>(i)], child(path, std::to_string(i)));
    return out;
  }

  Label label(const json& v, const std::string& path) const {
    const std::int64_t n = integer(v, path, 0);
    if (n > 1'000'000) fail(path, "region label too large: " + std::to_string(n));
    return static_cast<Label>(n);
  }

 private:
  std::string origin_;
};

void parse_mesh(const Parser& p, const json& m, const fs::path& base_dir, MeshSpec& out) {
  p.expect_object(m, "mesh");
  const bool has_file = m.contains("file");
  const bool has_gen = m.contains("generator");
  if (has_file && has_gen) p.fail("mesh", "give either \"file\" or \"generator\", not both");
  if (!has_file && !has_gen) {
    p.fail("mesh",
           "expected {\"file\": path} or {\"generator\": one of " + join(kGenerators) + "}");
  }
  if (has_file) {
    p.check_keys(m, "mesh", {"file", "labels"});
    const std::string file = p.string(m["file"], "mesh.file");
    if (file.empty()) p.fail("mesh.file", "empty path");
    out.file = fs::path(file).is_absolute() ? fs::path(file) : base_dir / file;
    if (m.contains("labels")) {
      const std::string labels = p.string(m["labels"], "mesh.labels");
      if (!labels.empty())
        out.labels = fs::path(labels).is_absolute() ? fs::path(labels) : base_dir / labels;
    }
    return;
  }
  out.generator = p.string(m["generator"], "mesh.generator");
  if (!contains(kGenerators, out.generator)) {
    p.fail("mesh.generator",
           "unknown generator '" + out.generator + "'; known generators: " + join(kGenerators));
  }
  const std::string& gen = out.generator;
  std::vector<std::string> known = {"generator", "resolution"};
  if (gen != "catenoid" && gen != "cube_frame" && gen != "twisted_wire") known.push_back("volume");
  if (gen == "lattice" || gen == "foam") known.push_back("cells");
  if (gen == "foam") known.push_back("seed");
  if (gen == "two_bubbles" || gen == "bubble_on_film") known.insert(known.end(), {"gap", "speed"});
  if (gen == "bubble_on_film") known.push_back("half_width");
  if (out.generator == "catenoid") {
    known.push_back("a");
    known.push_back("b");
  }
  if (out.generator == "cube_frame") known.push_back("inner");
  if (out.generator == "twisted_wire") known.insert(known.end(), {"radius", "amplitude", "twist"});
  p.check_keys(m, "mesh", known);
  const bool catenoid = out.generator == "catenoid";
  out.resolution = catenoid ? 32 : 8;
  // Defaults of the topology-change scenes: the paper's sizes (lattice, six bubbles).
  if (gen == "lattice" || gen == "foam") out.resolution = 4;
  if (gen == "six_bubbles") out.resolution = 12;
  if (gen == "two_bubbles" || gen == "bubble_on_film") out.resolution = 10;
  if (m.contains("resolution"))
    out.resolution = p.small_int(m["resolution"], "mesh.resolution", catenoid ? 3 : 1);
  if (out.resolution > 100000)
    p.fail("mesh.resolution", "must be at most 100000, got " + std::to_string(out.resolution));
  if (gen == "six_bubbles" && out.resolution % 2 != 0) {
    p.fail("mesh.resolution",
           "must be even for six_bubbles (each bubble face is 2 x 2 cell faces), got " +
               std::to_string(out.resolution));
  }
  if (m.contains("volume")) out.volume = p.above(m["volume"], "mesh.volume", 0);
  if (m.contains("a")) out.a = p.above(m["a"], "mesh.a", 0);
  if (m.contains("b")) out.b = p.above(m["b"], "mesh.b", 0);
  if (m.contains("inner")) {
    out.inner = p.number(m["inner"], "mesh.inner");
    if (!(*out.inner > 0 && *out.inner < 1))
      p.fail("mesh.inner", "must be in (0, 1), got " + format_double(*out.inner));
  }
  if (m.contains("radius")) out.radius = p.above(m["radius"], "mesh.radius", 0);
  if (m.contains("amplitude")) out.amplitude = p.number(m["amplitude"], "mesh.amplitude");
  if (m.contains("twist")) out.twist = p.small_int(m["twist"], "mesh.twist", 1);
  if (m.contains("cells")) {
    out.cells = p.small_int(m["cells"], "mesh.cells", 1);
    if (*out.cells > 40) p.fail("mesh.cells", "must be at most 40, got " + std::to_string(*out.cells));
  }
  if (m.contains("seed"))
    out.seed = static_cast<std::uint64_t>(p.integer(m["seed"], "mesh.seed", 0));
  if (m.contains("gap")) out.gap = p.above(m["gap"], "mesh.gap", 0);
  if (m.contains("speed")) out.speed = p.finite(m["speed"], "mesh.speed");
  if (m.contains("half_width")) out.half_width = p.above(m["half_width"], "mesh.half_width", 0);
}

void parse_flow(const Parser& p, const json& f, FlowSettings& s) {
  p.check_keys(f, "flow", kFlowKeys);
  if (f.contains("dt")) s.dt = p.above(f["dt"], "flow.dt", 0);
  if (f.contains("surface_tension"))
    s.surface_tension = p.above(f["surface_tension"], "flow.surface_tension", 0);
  if (f.contains("damping")) s.damping = p.in_range(f["damping"], "flow.damping", 0, 1, true);
  if (f.contains("gravity")) s.gravity = p.vec3(f["gravity"], "flow.gravity");
  if (f.contains("volume_correction"))
    s.volume_correction = p.boolean(f["volume_correction"], "flow.volume_correction");
  if (f.contains("volume_iterations"))
    s.volume_iterations = p.small_int(f["volume_iterations"], "flow.volume_iterations", 1);
  if (f.contains("volume_tolerance"))
    s.volume_tolerance = p.above(f["volume_tolerance"], "flow.volume_tolerance", 0);
  if (f.contains("junction_rule"))
    s.junction_rule = p.choice(f["junction_rule"], "flow.junction_rule", "rule", kJunctionRules);
  if (f.contains("volume_solver"))
    s.volume_solver = p.choice(f["volume_solver"], "flow.volume_solver", "solver", kVolumeSolvers);
  if (f.contains("cfl_safety"))
    s.cfl_safety = p.in_range(f["cfl_safety"], "flow.cfl_safety", 0, 1, true);
  if (f.contains("stability_bound"))
    s.stability_bound = p.choice(f["stability_bound"], "flow.stability_bound", "bound", kStabilityBounds);
  if (f.contains("max_travel"))
    s.max_travel = p.in_range(f["max_travel"], "flow.max_travel", 0, 10, true);
  if (f.contains("max_travel_substeps"))
    s.max_travel_substeps = p.small_int(f["max_travel_substeps"], "flow.max_travel_substeps", 1);
  if (f.contains("adaptive_substeps"))
    s.adaptive_substeps = p.boolean(f["adaptive_substeps"], "flow.adaptive_substeps");
  if (f.contains("limiter")) s.limiter = p.boolean(f["limiter"], "flow.limiter");
  if (f.contains("clearance")) s.clearance = p.in_range(f["clearance"], "flow.clearance", 0, 1e6, false);
  if (f.contains("exact_check")) s.exact_check = p.boolean(f["exact_check"], "flow.exact_check");
}

void parse_tracker(const Parser& p, const json& t, TrackerSettings& s) {
  p.check_keys(t, "tracker", kTrackerKeys);
  auto flag = [&](const char* key, bool& out) {
    if (t.contains(key)) out = p.boolean(t[key], child("tracker", key));
  };
  flag("enabled", s.enabled);
  flag("flips", s.flips);
  flag("smoothing", s.smoothing);
  flag("check_clearance", s.check_clearance);
  flag("topology_changes", s.topology_changes);
  flag("t1", s.t1);
  if (t.contains("edge_length"))
    s.edge_length = p.in_range(t["edge_length"], "tracker.edge_length", 0, 1e6, false);
  if (t.contains("min_edge_ratio"))
    s.min_edge_ratio = p.in_range(t["min_edge_ratio"], "tracker.min_edge_ratio", 0, 1, true);
  if (t.contains("max_edge_ratio"))
    s.max_edge_ratio = p.above(t["max_edge_ratio"], "tracker.max_edge_ratio", 1);
  if (!(s.max_edge_ratio > s.min_edge_ratio)) {
    p.fail("tracker.max_edge_ratio", "must be greater than tracker.min_edge_ratio (" +
                                         format_double(s.min_edge_ratio) + "), got " + format_double(s.max_edge_ratio));
  }
  if (t.contains("min_angle_deg"))
    s.min_angle_deg = p.in_range(t["min_angle_deg"], "tracker.min_angle_deg", 0, 60, false);
  if (t.contains("max_angle_deg"))
    s.max_angle_deg = p.in_range(t["max_angle_deg"], "tracker.max_angle_deg", 60, 180, false);
  if (t.contains("split_angle_deg"))
    s.split_angle_deg = p.in_range(t["split_angle_deg"], "tracker.split_angle_deg", 60, 180, false);
  if (t.contains("min_area_ratio"))
    s.min_area_ratio = p.in_range(t["min_area_ratio"], "tracker.min_area_ratio", 0, 1, false);
  if (t.contains("smoothing_weight"))
    s.smoothing_weight = p.in_range(t["smoothing_weight"], "tracker.smoothing_weight", 0, 1, false);
  if (t.contains("junction_edge_ratio"))
    s.junction_edge_ratio =
        p.in_range(t["junction_edge_ratio"], "tracker.junction_edge_ratio", 0.05, 1, false);
  if (t.contains("grading")) s.grading = p.in_range(t["grading"], "tracker.grading", 0.01, 10, false);
  if (t.contains("junction_refine_from_step"))
    s.junction_refine_from_step = static_cast<std::int64_t>(
        p.in_range(t["junction_refine_from_step"], "tracker.junction_refine_from_step", 0, 1e12, false));
  if (t.contains("smoothing_min_move"))
    s.smoothing_min_move = p.in_range(t["smoothing_min_move"], "tracker.smoothing_min_move", 0, 1, false);
  if (t.contains("smoothing_angle_deg"))
    s.smoothing_angle_deg =
        p.in_range(t["smoothing_angle_deg"], "tracker.smoothing_angle_deg", 0, 60, false);
  if (t.contains("merge_distance"))
    s.merge_distance = p.in_range(t["merge_distance"], "tracker.merge_distance", 0, 1e6, false);
  for (const auto& [key, field] : {std::pair<const char*, double*>{"patch_distance", &s.patch_distance},
                                   {"pinch_length", &s.pinch_length},
                                   {"t1_distance", &s.t1_distance},
                                   {"t1_collapse", &s.t1_collapse}}) {
    if (t.contains(key)) *field = p.in_range(t[key], std::string("tracker.") + key, 0, 1e6, false);
  }
}

ConstraintSpec parse_constraint(const Parser& p, const json& c, const std::string& path) {
  p.check_keys(c, path, {"select", "motion"});
  ConstraintSpec out;
  if (!c.contains("select"))
    p.fail(child(path, "select"),
           "missing; expected {\"box\": [[x,y,z],[x,y,z]]} or {\"constrained\": true}");
  const json& sel = c["select"];
  const std::string sp = child(path, "select");
  p.check_keys(sel, sp, {"box", "constrained"});
  if (sel.size() != 1) p.fail(sp, "expected exactly one of \"box\" or \"constrained\"");
  if (sel.contains("box")) {
    const json& b = sel["box"];
    const std::string bp = child(sp, "box");
    if (!b.is_array() || b.size() != 2)
      p.fail(bp, "expected [[xmin,ymin,zmin],[xmax,ymax,zmax]], got " + kind_of(b));
    out.select = ConstraintSpec::Select::Box;
    out.box_min = p.vec3(b[0], child(bp, "0"));
    out.box_max = p.vec3(b[1], child(bp, "1"));
    for (int i = 0; i < 3; ++i) {
      if (out.box_min[i] > out.box_max[i])
        p.fail(bp, "the first corner must be the minimum (xmin <= xmax, ...)");
    }
  } else {
    if (!p.boolean(sel["constrained"], child(sp, "constrained"))) {
      p.fail(child(sp, "constrained"),
             "only true is meaningful (select the mesh's constrained vertices)");
    }
    out.select = ConstraintSpec::Select::MeshConstrained;
  }
  if (c.contains("motion")) {
    const json& m = c["motion"];
    const std::string mp = child(path, "motion");
    if (m.is_string()) {
      if (m.get<std::string>() != "pinned")
        p.fail(mp, "expected \"pinned\" or {\"velocity\": [vx,vy,vz]}, got '" +
                       m.get<std::string>() + "'");
    } else {
      p.check_keys(m, mp, {"velocity"});
      if (!m.contains("velocity")) p.fail(mp, "expected \"pinned\" or {\"velocity\": [vx,vy,vz]}");
      out.velocity = p.vec3(m["velocity"], child(mp, "velocity"));
      out.pinned = false;
    }
  }
  return out;
}

EventSpec parse_event(const Parser& p, const json& e, const std::string& path) {
  p.check_keys(e, path, {"at_step", "set_volume", "burst_region", "burst_random"});
  EventSpec out;
  if (!e.contains("at_step"))
    p.fail(child(path, "at_step"), "missing; every event needs the step it happens at");
  out.at_step = p.integer(e["at_step"], child(path, "at_step"), 0);
  const bool sv = e.contains("set_volume");
  const bool br = e.contains("burst_region");
  const bool rnd = e.contains("burst_random");
  if (static_cast<int>(sv) + static_cast<int>(br) + static_cast<int>(rnd) != 1)
    p.fail(path, "expected exactly one of \"set_volume\", \"burst_region\" or \"burst_random\"");
  if (br) {
    out.kind = EventSpec::Kind::Burst;
    out.region = p.label(e["burst_region"], child(path, "burst_region"));
    return out;
  }
  if (rnd) {
    out.kind = EventSpec::Kind::BurstRandom;
    const json& r = e["burst_random"];
    const std::string rp = child(path, "burst_random");
    p.check_keys(r, rp, {"seed", "count"});
    if (r.contains("seed"))
      out.seed = static_cast<std::uint64_t>(p.integer(r["seed"], child(rp, "seed"), 0));
    if (r.contains("count")) out.count = p.small_int(r["count"], child(rp, "count"), 1);
    return out;
  }
  out.kind = EventSpec::Kind::SetVolume;
  const json& s = e["set_volume"];
  const std::string sp = child(path, "set_volume");
  p.check_keys(s, sp, {"region", "scale", "volume", "over_steps"});
  if (!s.contains("region")) p.fail(child(sp, "region"), "missing; the closed region to change");
  out.region = p.label(s["region"], child(sp, "region"));
  if (s.contains("scale") == s.contains("volume"))
    p.fail(sp, "expected exactly one of \"scale\" or \"volume\"");
  if (s.contains("scale")) out.scale = p.above(s["scale"], child(sp, "scale"), 0);
  if (s.contains("volume")) out.volume = p.above(s["volume"], child(sp, "volume"), 0);
  if (s.contains("over_steps"))
    out.over_steps = p.integer(s["over_steps"], child(sp, "over_steps"), 1);
  return out;
}

Scene parse_tree(const json& root, const Parser& p, const fs::path& base_dir) {
  p.check_keys(root, "", kTopKeys);
  Scene s;
  if (root.contains("name")) s.name = p.string(root["name"], "name");
  if (root.contains("description")) s.description = p.string(root["description"], "description");
  if (!root.contains("mesh"))
    p.fail("mesh", "missing; expected {\"file\": path} or {\"generator\": name, ...}");
  parse_mesh(p, root["mesh"], base_dir, s.mesh);
  if (root.contains("open_regions")) {
    const json& o = root["open_regions"];
    if (!o.is_array())
      p.fail("open_regions", "expected an array of region labels, got " + kind_of(o));
    std::vector<Label> open;
    for (std::size_t i = 0; i < o.size(); ++i)
      open.push_back(p.label(o[i], child("open_regions", std::to_string(i))));
    s.open_regions = open;
  }
  if (root.contains("targets")) {
    const json& t = root["targets"];
    p.expect_object(t, "targets");
    for (auto it = t.begin(); it != t.end(); ++it) {
      const std::string kp = child("targets", it.key());
      Label l = 0;
      const std::string& k = it.key();
      const auto r = std::from_chars(k.data(), k.data() + k.size(), l);
      if (k.empty() || r.ec != std::errc() || r.ptr != k.data() + k.size() || l < 0) {
        p.fail(kp, "expected a region label (a non-negative integer) as key");
      }
      s.targets.emplace_back(l, p.above(it.value(), kp, 0));
    }
  }
  if (root.contains("flow")) parse_flow(p, root["flow"], s.flow);
  if (root.contains("tracker")) parse_tracker(p, root["tracker"], s.tracker);
  if (root.contains("constraints")) {
    const json& c = root["constraints"];
    if (!c.is_array()) p.fail("constraints", "expected an array, got " + kind_of(c));
    for (std::size_t i = 0; i < c.size(); ++i)
      s.constraints.push_back(parse_constraint(p, c[i], child("constraints", std::to_string(i))));
  }
  if (root.contains("events")) {
    const json& e = root["events"];
    if (!e.is_array()) p.fail("events", "expected an array, got " + kind_of(e));
    for (std::size_t i = 0; i < e.size(); ++i)
      s.events.push_back(parse_event(p, e[i], child("events", std::to_string(i))));
  }
  if (root.contains("steps") && root.contains("time"))
    p.fail("time", "give either steps or time, not both");
  if (root.contains("steps")) s.steps = p.integer(root["steps"], "steps", 0);
  if (root.contains("time")) {
    s.time = p.above(root["time"], "time", 0);
    s.steps = static_cast<std::int64_t>(std::ceil(*s.time / s.flow.dt * (1 - 1e-12)));
  }
  if (root.contains("output")) {
    const json& o = root["output"];
    p.check_keys(o, "output", {"every", "format"});
    if (o.contains("every")) s.output.every = p.small_int(o["every"], "output.every", 1);
    if (o.contains("format")) {
      const std::string f = p.string(o["format"], "output.format");
      if (f == "ply") {
        s.output.format = PlyFormat::BinaryLittleEndian;
      } else if (f == "ply_ascii") {
        s.output.format = PlyFormat::Ascii;
      } else {
        p.fail("output.format", "unknown format '" + f + "'; expected ply or ply_ascii");
      }
    }
  }
  if (root.contains("check")) {
    const json& c = root["check"];
    p.check_keys(c, "check", {"validate_every_step", "intersections"});
    if (c.contains("validate_every_step"))
      s.check.validate_every_step =
          p.boolean(c["validate_every_step"], "check.validate_every_step");
    if (c.contains("intersections"))
      s.check.intersections = p.boolean(c["intersections"], "check.intersections");
  }
  if (root.contains("analytic")) {
    const json& a = root["analytic"];
    p.check_keys(a, "analytic", {"total_area"});
    if (a.contains("total_area"))
      s.analytic_area = p.above(a["total_area"], "analytic.total_area", 0);
  }
  if (root.contains("render")) {
    p.expect_object(root["render"], "render");
    s.render = root["render"];
  }
  return s;
}

/// The JSON value of an override's text: JSON when it parses, a special double for nan/inf,
/// the text itself otherwise.
json override_value(const std::string& text) {
  if (text == "nan" || text == "NaN") return json(std::nan(""));
  if (text == "inf" || text == "Infinity") return json(std::numeric_limits<double>::infinity());
  if (text == "-inf" || text == "-Infinity") return json(-std::numeric_limits<double>::infinity());
  json v = json::parse(text, nullptr, false);
  if (v.is_discarded()) return json(text);
  return v;
}

bool parse_index(const std::string& s, std::size_t& out) {
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), out);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

void apply_override(json& root, const std::string& spec) {
  const std::size_t eq = spec.find('=');
  auto fail = [&](const std::string& msg) { throw InputError("--set " + spec + ": " + msg); };
  if (eq == std::string::npos) fail("expected KEY=VALUE (for example flow.dt=0.005)");
  const std::string key = spec.substr(0, eq);
  const json value = override_value(spec.substr(eq + 1));
  std::vector<std::string> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t dot = key.find('.', start);
    parts.push_back(key.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  for (const auto& part : parts) {
    if (part.empty()) fail("empty component in the key '" + key + "'");
  }
  json* cur = &root;
  std::string path;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    const std::string& part = parts[i];
    const bool last = i + 1 == parts.size();
    const std::string here = child(path, part);
    if (cur->is_array()) {
      std::size_t idx = 0;
      if (!parse_index(part, idx) || idx > cur->size() || (!last && idx == cur->size())) {
        fail(here + ": no such element; " + (path.empty() ? "it" : path) + " has " +
             std::to_string(cur->size()) + " elements");
      }
      if (last) {
        if (idx == cur->size()) {
          cur->push_back(value);
        } else {
          (*cur)[idx] = value;
        }
        return;
      }
      cur = &(*cur)[idx];
    } else if (cur->is_object()) {
      if (last) {
        (*cur)[part] = value;
        return;
      }
      if (!cur->contains(part)) {
        const bool creatable = (path.empty() && contains(kSections, part)) || path == "render" ||
                               path.rfind("render.", 0) == 0;
        if (!creatable) {
          if (path.empty() && !contains(kTopKeys, part))
            fail(here + ": unknown key; known keys: " + join(kTopKeys));
          fail(here + ": not a section that can be created here");
        }
        (*cur)[part] = json::object();
      }
      cur = &(*cur)[part];
    } else {
      fail((path.empty() ? std::string("the scene") : path) + " is " + kind_of(*cur) +
           ", not an object or array");
    }
    path = here;
  }
}

std::string read_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string() + ": cannot open for reading");
  std::ostringstream os;
  os << in.rdbuf();
  return std::move(os).str();
}

std::string scene_origin(const Scene& s) {
  return s.source.empty() ? "scene '" + s.name + "'" : s.source.string();
}

const char* format_name(PlyFormat f) {
  return f == PlyFormat::Ascii ? "ply_ascii" : "ply";
}

}  // namespace

Scene parse_scene(std::string_view text, const std::string& origin, const fs::path& base_dir,
                  const std::vector<std::string>& set_overrides) {
  json root;
  try {
    root = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    // Position of the byte where parsing stopped, as line:column.
    const std::size_t at = e.byte == 0 ? 0 : std::min<std::size_t>(e.byte - 1, text.size());
    int line = 1;
    int col = 1;
    for (std::size_t i = 0; i < at; ++i) {
      if (text[i] == '\n') {
        ++line;
        col = 1;
      } else {
        ++col;
      }
    }
    std::string what = e.what();
    const std::size_t colpos = what.find(", column ");
    if (colpos != std::string::npos) {
      const std::size_t sep = what.find(": ", colpos);
      if (sep != std::string::npos) what = what.substr(sep + 2);
    }
    throw InputError(origin + ":" + std::to_string(line) + ":" + std::to_string(col) +
                     ": invalid JSON: " + what);
  }
  for (const std::string& o : set_overrides) apply_override(root, o);
  const Parser p(origin);
  return parse_tree(root, p, base_dir);
}

Scene load_scene(const std::string& name_or_path, const std::vector<std::string>& set_overrides) {
  std::error_code ec;
  const fs::path path(name_or_path);
  if (!name_or_path.empty() && fs::is_regular_file(path, ec)) {
    Scene s = parse_scene(read_text(path), path.string(), fs::absolute(path).parent_path(),
                          set_overrides);
    s.source = fs::absolute(path);
    if (s.name.empty()) s.name = path.stem().string();
    return s;
  }
  for (const BuiltinScene& b : builtin_scenes()) {
    if (b.name == name_or_path) {
      Scene s = parse_scene(b.json, "scene '" + name_or_path + "'",
                            fs::path(PLATEAU_SOURCE_DIR) / "scenes", set_overrides);
      if (s.name.empty()) s.name = name_or_path;
      return s;
    }
  }
  if (fs::exists(path, ec)) throw InputError(name_or_path + ": not a regular file");
  std::vector<std::string> names;
  for (const BuiltinScene& b : builtin_scenes()) names.emplace_back(b.name);
  const bool looks_like_path =
      name_or_path.find('/') != std::string::npos || path.extension() == ".json";
  if (looks_like_path) throw InputError(name_or_path + ": cannot open: no such file");
  throw InputError("unknown scene '" + name_or_path +
                   "': not a file and not a built-in scene; built-in scenes: " +
                   (names.empty() ? std::string("(none)") : join(names)));
}

json scene_to_json(const Scene& s) {
  json j;
  j["name"] = s.name;
  j["description"] = s.description;
  json m;
  if (s.mesh.generator.empty()) {
    m["file"] = s.mesh.file.string();
    if (!s.mesh.labels.empty()) m["labels"] = s.mesh.labels.string();
  } else {
    m["generator"] = s.mesh.generator;
    m["resolution"] = s.mesh.resolution;
    if (s.mesh.volume) m["volume"] = *s.mesh.volume;
    if (s.mesh.a) m["a"] = *s.mesh.a;
    if (s.mesh.b) m["b"] = *s.mesh.b;
    if (s.mesh.inner) m["inner"] = *s.mesh.inner;
    if (s.mesh.radius) m["radius"] = *s.mesh.radius;
    if (s.mesh.amplitude) m["amplitude"] = *s.mesh.amplitude;
    if (s.mesh.twist) m["twist"] = *s.mesh.twist;
    if (s.mesh.cells) m["cells"] = *s.mesh.cells;
    if (s.mesh.seed) m["seed"] = *s.mesh.seed;
    if (s.mesh.gap) m["gap"] = *s.mesh.gap;
    if (s.mesh.speed) m["speed"] = *s.mesh.speed;
    if (s.mesh.half_width) m["half_width"] = *s.mesh.half_width;
  }
  j["mesh"] = m;
  if (s.open_regions) j["open_regions"] = *s.open_regions;
  json t = json::object();
  for (const auto& [l, v] : s.targets) t[std::to_string(l)] = v;
  j["targets"] = t;
  const FlowSettings& f = s.flow;
  j["flow"] = {{"dt", f.dt},
               {"surface_tension", f.surface_tension},
               {"damping", f.damping},
               {"gravity", {f.gravity.x(), f.gravity.y(), f.gravity.z()}},
               {"volume_correction", f.volume_correction},
               {"volume_iterations", f.volume_iterations},
               {"volume_tolerance", f.volume_tolerance},
               {"junction_rule", name_of(kJunctionRules, f.junction_rule)},
               {"volume_solver", name_of(kVolumeSolvers, f.volume_solver)},
               {"cfl_safety", f.cfl_safety},
               {"stability_bound", name_of(kStabilityBounds, f.stability_bound)},
               {"max_travel", f.max_travel},
               {"max_travel_substeps", f.max_travel_substeps},
               {"adaptive_substeps", f.adaptive_substeps},
               {"limiter", f.limiter},
               {"clearance", f.clearance},
               {"exact_check", f.exact_check}};
  const TrackerSettings& tr = s.tracker;
  j["tracker"] = {{"enabled", tr.enabled},
                  {"edge_length", tr.edge_length},
                  {"min_edge_ratio", tr.min_edge_ratio},
                  {"max_edge_ratio", tr.max_edge_ratio},
                  {"min_angle_deg", tr.min_angle_deg},
                  {"max_angle_deg", tr.max_angle_deg},
                  {"split_angle_deg", tr.split_angle_deg},
                  {"min_area_ratio", tr.min_area_ratio},
                  {"flips", tr.flips},
                  {"smoothing", tr.smoothing},
                  {"smoothing_weight", tr.smoothing_weight},
                  {"smoothing_angle_deg", tr.smoothing_angle_deg},
                  {"smoothing_min_move", tr.smoothing_min_move},
                  {"junction_edge_ratio", tr.junction_edge_ratio},
                  {"grading", tr.grading},
                  {"junction_refine_from_step", tr.junction_refine_from_step},
                  {"check_clearance", tr.check_clearance},
                  {"topology_changes", tr.topology_changes},
                  {"t1", tr.t1},
                  {"merge_distance", tr.merge_distance},
                  {"patch_distance", tr.patch_distance},
                  {"pinch_length", tr.pinch_length},
                  {"t1_distance", tr.t1_distance},
                  {"t1_collapse", tr.t1_collapse}};
  json cs = json::array();
  auto v3 = [](const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); };
  for (const ConstraintSpec& c : s.constraints) {
    json e;
    if (c.select == ConstraintSpec::Select::Box) {
      e["select"] = {{"box", json::array({v3(c.box_min), v3(c.box_max)})}};
    } else {
      e["select"] = {{"constrained", true}};
    }
    if (c.pinned) {
      e["motion"] = "pinned";
    } else {
      e["motion"] = {{"velocity", v3(c.velocity)}};
    }
    cs.push_back(e);
  }
  j["constraints"] = cs;
  json es = json::array();
  for (const EventSpec& e : s.events) {
    json o;
    o["at_step"] = e.at_step;
    if (e.kind == EventSpec::Kind::Burst) {
      o["burst_region"] = e.region;
    } else if (e.kind == EventSpec::Kind::BurstRandom) {
      o["burst_random"] = {{"seed", e.seed}, {"count", e.count}};
    } else {
      json sv;
      sv["region"] = e.region;
      if (e.scale) sv["scale"] = *e.scale;
      if (e.volume) sv["volume"] = *e.volume;
      sv["over_steps"] = e.over_steps;
      o["set_volume"] = sv;
    }
    es.push_back(o);
  }
  j["events"] = es;
  if (s.time) {
    j["time"] = *s.time;
  } else {
    j["steps"] = s.steps;
  }
  j["output"] = {{"every", s.output.every}, {"format", format_name(s.output.format)}};
  j["check"] = {{"validate_every_step", s.check.validate_every_step},
                {"intersections", s.check.intersections}};
  if (s.analytic_area) j["analytic"] = {{"total_area", *s.analytic_area}};
  j["render"] = s.render;
  return j;
}

std::vector<Label> burstable_regions(const FoamMesh& mesh) {
  const RegionTable& regions = mesh.regions();
  auto closed = [&](Label l) { return regions.contains(l) && regions.is_closed(l); };
  auto open = [&](Label l) { return regions.contains(l) && regions.is_open(l); };
  std::set<Label> out;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    if (closed(l.front) && open(l.back)) out.insert(l.front);
    if (closed(l.back) && open(l.front)) out.insert(l.back);
  }
  return {out.begin(), out.end()};
}

std::vector<Label> burst_random_regions(FoamMesh& mesh, std::uint64_t seed, std::int64_t step,
                                        int count) {
  // seed_seq's mixing is fixed by the standard, and the raw 64-bit draws are reduced by modulo
  // (the standard distributions differ between libraries), so the choice is portable.
  const auto st = static_cast<std::uint64_t>(step);
  std::seed_seq seq{static_cast<std::uint32_t>(seed), static_cast<std::uint32_t>(seed >> 32),
                    static_cast<std::uint32_t>(st), static_cast<std::uint32_t>(st >> 32)};
  std::mt19937_64 rng(seq);
  std::vector<Label> burst;
  for (int i = 0; i < count; ++i) {
    const std::vector<Label> candidates = burstable_regions(mesh);
    if (candidates.empty()) break;
    const Label pick = candidates[static_cast<std::size_t>(rng() % candidates.size())];
    burst_region(mesh, pick);
    burst.push_back(pick);
  }
  return burst;
}

std::string describe_topology_error(const MeshData& data, const TopologyError& e) {
  const std::string file = data.source.empty() ? std::string("mesh") : data.source;
  const int f = e.face();
  if (f >= 0 && static_cast<std::size_t>(f) < data.face_lines.size()) {
    return file + ":" + std::to_string(data.face_lines[static_cast<std::size_t>(f)]) + ": " +
           e.what();
  }
  return file + ": " + e.what();
}

BuiltScene build_scene(const Scene& s) {
  const std::string origin = scene_origin(s);
  BuiltScene out;
  FoamMesh& mesh = out.mesh;
  std::vector<Label> open;
  MeshData data;
  if (!s.mesh.generator.empty()) {
    GeneratedScene g;
    const std::string& gen = s.mesh.generator;
    if (gen == "cube_bubble") {
      g = make_cube_bubble(s.mesh.resolution, s.mesh.volume.value_or(8.0));
    } else if (gen == "double_bubble") {
      g = make_double_bubble(s.mesh.resolution, s.mesh.volume.value_or(2.0612));
    } else if (gen == "catenoid") {
      g = make_catenoid(s.mesh.resolution, s.mesh.a.value_or(0.39565), s.mesh.b.value_or(0.28));
    } else if (gen == "cube_frame") {
      g = make_cube_frame(s.mesh.resolution, s.mesh.inner.value_or(0.4));
    } else if (gen == "twisted_wire") {
      g = make_twisted_wire(s.mesh.resolution, s.mesh.radius.value_or(1.0), s.mesh.amplitude.value_or(0.3),
                            s.mesh.twist.value_or(2));
    } else if (gen == "lattice") {
      g = make_lattice(s.mesh.cells.value_or(5), s.mesh.resolution, s.mesh.volume.value_or(1.0));
    } else if (gen == "six_bubbles") {
      g = make_six_bubbles(s.mesh.resolution, s.mesh.volume.value_or(1.0));
    } else if (gen == "foam") {
      g = make_foam(s.mesh.cells.value_or(5), s.mesh.resolution, s.mesh.seed.value_or(1),
                    s.mesh.volume.value_or(1.0));
    } else if (gen == "two_bubbles") {
      g = make_two_bubbles(s.mesh.resolution, s.mesh.volume.value_or(1.0), s.mesh.gap.value_or(0.6),
                           s.mesh.speed.value_or(0.5));
    } else if (gen == "bubble_on_film") {
      g = make_bubble_on_film(s.mesh.resolution, s.mesh.volume.value_or(1.0), s.mesh.gap.value_or(0.3),
                              s.mesh.speed.value_or(0.5), s.mesh.half_width.value_or(1.5));
    } else {
      throw InputError(origin + ": mesh.generator: unknown generator '" + gen +
                       "'; known generators: " + join(kGenerators));
    }
    mesh = std::move(g.mesh);
    open = g.open_regions;
    // The generator's steady state assumes its own volumes, regions and wires: scripted events
    // and moving wires void it.
    const bool moving = std::any_of(s.constraints.begin(), s.constraints.end(), [](const ConstraintSpec& c) {
      return !c.pinned && c.velocity != Vec3::Zero();
    });
    if (s.events.empty() && !moving) out.analytic_area = g.analytic_area;
    data.source = "generator '" + gen + "'";
  } else {
    data = read_mesh(s.mesh.file, s.mesh.labels);
    mesh = FoamMesh::from_data(data);
    open = {0};
  }
  if (s.analytic_area) out.analytic_area = s.analytic_area;
  if (s.open_regions) open = *s.open_regions;

  std::set<Label> used;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    if (l.front >= 0) used.insert(l.front);
    if (l.back >= 0) used.insert(l.back);
  }
  auto used_list = [&] {
    std::vector<std::string> v;
    for (Label l : used) v.push_back(std::to_string(l));
    return v.empty() ? std::string("none") : join(v, " ");
  };
  for (std::size_t i = 0; i < open.size(); ++i) {
    if (!used.count(open[i])) {
      throw InputError(origin + ": open_regions." + std::to_string(i) + ": label " +
                       std::to_string(open[i]) +
                       " is used by no face of the mesh (labels used: " + used_list() + ")");
    }
  }
  RegionTable& regions = mesh.regions();
  for (Label l : used) {
    if (std::find(open.begin(), open.end(), l) != open.end()) {
      regions.set_open(l);
    } else {
      regions.set_closed(l, std::nan(""));
    }
  }

  ValidateOptions vo;
  vo.check_volumes = false;
  try {
    mesh.validate(vo);
  } catch (const TopologyError& e) {
    throw InputError(describe_topology_error(data, e));
  }

  const std::vector<double> volumes = region_volumes(mesh);
  for (Label l : regions.closed()) {
    if (!used.count(l)) continue;
    const double v = volumes[static_cast<std::size_t>(l)];
    if (!(v > 0)) {
      throw InputError(
          (data.source.empty() ? origin : data.source) + ": closed region " + std::to_string(l) +
          " encloses volume " + format_double(v) +
          " <= 0: it looks inverted (its faces' front and back labels are swapped) or it is "
          "not a closed bubble (list it in open_regions)");
    }
    regions[l].target_volume = v;
  }
  for (const auto& [l, target] : s.targets) {
    const std::string path = "targets." + std::to_string(l);
    if (!used.count(l)) {
      throw InputError(origin + ": " + path + ": label " + std::to_string(l) +
                       " is used by no face of the mesh (labels used: " + used_list() + ")");
    }
    if (!regions.is_closed(l))
      throw InputError(origin + ": " + path + ": region " + std::to_string(l) +
                       " is open; only closed regions have a target volume");
    regions[l].target_volume = target;
  }

  // Wire vertices stay where they are unless a constraint moves them.
  std::vector<char> mesh_constrained(static_cast<std::size_t>(mesh.vertex_slots()), 0);
  for (VertexId v : mesh.vertices()) {
    if (mesh.constrained(v)) {
      mesh_constrained[static_cast<std::size_t>(v.idx)] = 1;
      mesh.velocity(v) = Vec3::Zero();
    }
  }
  for (const ConstraintSpec& c : s.constraints) {
    for (VertexId v : mesh.vertices()) {
      bool hit = false;
      if (c.select == ConstraintSpec::Select::MeshConstrained) {
        hit = mesh_constrained[static_cast<std::size_t>(v.idx)] != 0;
      } else {
        const Vec3& x = mesh.position(v);
        hit = (x.array() >= c.box_min.array()).all() && (x.array() <= c.box_max.array()).all();
      }
      if (!hit) continue;
      mesh.set_constrained(v, true);
      mesh.velocity(v) = c.pinned ? Vec3::Zero() : c.velocity;
    }
  }

  for (std::size_t i = 0; i < s.events.size(); ++i) {
    const EventSpec& e = s.events[i];
    if (e.kind == EventSpec::Kind::BurstRandom) continue;  // draws among the bubbles alive then
    const std::string path =
        "events." + std::to_string(i) +
        (e.kind == EventSpec::Kind::Burst ? ".burst_region" : ".set_volume.region");
    std::vector<std::string> closed;
    for (Label l : regions.closed()) closed.push_back(std::to_string(l));
    const std::string closed_list = closed.empty() ? std::string("none") : join(closed, " ");
    if (!used.count(e.region)) {
      throw InputError(origin + ": " + path + ": region " + std::to_string(e.region) +
                       " does not exist in the mesh (closed regions: " + closed_list + ")");
    }
    if (!regions.is_closed(e.region)) {
      throw InputError(origin + ": " + path + ": region " + std::to_string(e.region) +
                       " is open, not a closed bubble (closed regions: " + closed_list + ")");
    }
  }
  return out;
}

}  // namespace plateau
