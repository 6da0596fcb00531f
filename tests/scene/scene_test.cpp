#include "plateau/scene.hpp"

#include <gtest/gtest.h>

#include "plateau/generators.hpp"
#include "temp_dir.hpp"

#include <atomic>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "plateau/checkpoint.hpp"
#include "plateau/error.hpp"
#include "plateau/geometry.hpp"
#include "plateau/stats.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

class TempDir : public testing::TempDir {
 public:
  TempDir() : testing::TempDir("plateau_scene_test") {}
};

Scene parse(const std::string& text, const std::vector<std::string>& sets = {}) {
  return parse_scene(text, "test.json", fs::temp_directory_path(), sets);
}

/// The message of the InputError that parsing `text` throws (fails the test if none).
std::string parse_error(const std::string& text, const std::vector<std::string>& sets = {}) {
  try {
    parse(text, sets);
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError for " << text;
  return {};
}

std::string build_error(const std::string& text) {
  try {
    build_scene(parse(text));
  } catch (const InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "no InputError building " << text;
  return {};
}

constexpr const char* kDouble = R"({"mesh": {"generator": "double_bubble", "resolution": 2}})";

TEST(SceneParse, DefaultsMatchTheSettingsStructs) {
  const Scene s = parse(kDouble);
  const FlowSettings f;
  const TrackerSettings t;
  EXPECT_EQ(s.mesh.generator, "double_bubble");
  EXPECT_EQ(s.mesh.resolution, 2);
  EXPECT_EQ(s.steps, 100);
  EXPECT_FALSE(s.time.has_value());
  EXPECT_EQ(s.flow.dt, f.dt);
  EXPECT_EQ(s.flow.surface_tension, f.surface_tension);
  EXPECT_EQ(s.flow.damping, f.damping);
  EXPECT_EQ(s.flow.volume_iterations, f.volume_iterations);
  EXPECT_EQ(s.flow.junction_rule, f.junction_rule);
  EXPECT_EQ(s.flow.stability_bound, StabilityBound::Gershgorin);
  EXPECT_EQ(s.tracker.enabled, t.enabled);
  EXPECT_EQ(s.tracker.edge_length, t.edge_length);
  EXPECT_EQ(s.tracker.max_edge_ratio, t.max_edge_ratio);
  EXPECT_EQ(s.output.every, 10);
  EXPECT_EQ(s.output.format, PlyFormat::BinaryLittleEndian);
  EXPECT_FALSE(s.check.validate_every_step);
  EXPECT_FALSE(s.open_regions.has_value());
  EXPECT_TRUE(s.constraints.empty());
  EXPECT_TRUE(s.events.empty());
  EXPECT_TRUE(s.render.is_object());
}

TEST(SceneParse, EveryKeyIsRead) {
  const Scene s = parse(R"({
    "name": "n", "description": "d",
    "mesh": {"generator": "catenoid", "resolution": 24, "a": 0.5, "b": 0.3},
    "open_regions": [0, 1],
    "flow": {"dt": 0.005, "surface_tension": 2, "damping": 0.9, "gravity": [0, 0, -9.8],
             "volume_correction": false, "volume_iterations": 7, "volume_tolerance": 1e-9,
             "junction_rule": "average", "cfl_safety": 0.5, "adaptive_substeps": false},
    "tracker": {"enabled": false, "edge_length": 0.1, "min_edge_ratio": 0.4, "max_edge_ratio": 1.6,
                "min_angle_deg": 5, "max_angle_deg": 170, "split_angle_deg": 150,
                "min_area_ratio": 0.01, "flips": false, "smoothing": false,
                "smoothing_weight": 0.25, "check_clearance": false, "topology_changes": false,
                "t1": false, "merge_distance": 0.02},
    "constraints": [{"select": {"constrained": true}, "motion": {"velocity": [0, 0, 0.1]}},
                    {"select": {"box": [[-1, -1, -1], [1, 1, 1]]}, "motion": "pinned"}],
    "time": 0.1,
    "output": {"every": 5, "format": "ply_ascii"},
    "check": {"validate_every_step": true, "intersections": true},
    "analytic": {"total_area": 3.5},
    "render": {"anything": [1, 2]}
  })");
  EXPECT_EQ(s.name, "n");
  EXPECT_EQ(s.description, "d");
  EXPECT_EQ(*s.mesh.a, 0.5);
  EXPECT_EQ(*s.mesh.b, 0.3);
  EXPECT_EQ(*s.open_regions, (std::vector<Label>{0, 1}));
  EXPECT_EQ(s.flow.dt, 0.005);
  EXPECT_EQ(s.flow.gravity.z(), -9.8);
  EXPECT_FALSE(s.flow.volume_correction);
  EXPECT_EQ(s.flow.junction_rule, JunctionRule::NeighborAverage);
  EXPECT_EQ(s.flow.volume_iterations, 7);
  EXPECT_FALSE(s.flow.adaptive_substeps);
  EXPECT_FALSE(s.tracker.enabled);
  EXPECT_EQ(s.tracker.merge_distance, 0.02);
  EXPECT_EQ(s.tracker.smoothing_weight, 0.25);
  ASSERT_EQ(s.constraints.size(), 2u);
  EXPECT_EQ(s.constraints[0].select, ConstraintSpec::Select::MeshConstrained);
  EXPECT_FALSE(s.constraints[0].pinned);
  EXPECT_EQ(s.constraints[0].velocity.z(), 0.1);
  EXPECT_TRUE(s.constraints[1].pinned);
  EXPECT_EQ(s.steps, 20);  // ceil(0.1 / 0.005)
  EXPECT_EQ(s.output.format, PlyFormat::Ascii);
  EXPECT_TRUE(s.check.intersections);
  EXPECT_EQ(*s.analytic_area, 3.5);
  EXPECT_EQ(s.render["anything"][1], 2);
}

TEST(SceneParse, OverridesByDottedPath) {
  const Scene s =
      parse(kDouble, {"flow.damping=0.99", "steps=7", "name=hello", "flow.gravity=[0, 0, -1]",
                      "flow.gravity.1=-2", "tracker.enabled=false", "output.format=ply_ascii"});
  EXPECT_EQ(s.flow.damping, 0.99);
  EXPECT_EQ(s.steps, 7);
  EXPECT_EQ(s.name, "hello");
  EXPECT_EQ(s.flow.gravity, Vec3(0, -2, -1));
  EXPECT_FALSE(s.tracker.enabled);
  EXPECT_EQ(s.output.format, PlyFormat::Ascii);
  // Missing known sections are created; an array element is set by index.
  const Scene e = parse(
      R"({"mesh": {"generator": "cube_bubble"}, "events": [{"at_step": 1, "burst_region": 1}]})",
      {"events.0.at_step=4", "check.intersections=true"});
  EXPECT_EQ(e.events[0].at_step, 4);
  EXPECT_TRUE(e.check.intersections);
}

TEST(SceneParse, BadOverrides) {
  EXPECT_NE(parse_error(kDouble, {"flow.dt"}).find("KEY=VALUE"), std::string::npos);
  EXPECT_NE(parse_error(kDouble, {"bogus.x=1"}).find("bogus"), std::string::npos);
  EXPECT_NE(parse_error(kDouble, {"flow.dt.x=1"}).find("flow.dt"), std::string::npos);
  EXPECT_NE(parse_error(kDouble, {"flow.dtt=1"}).find("flow.dtt: unknown key"), std::string::npos);
}

TEST(SceneParse, UnknownKeysNameThePathAndTheKnownKeys) {
  std::string m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "flow": {"dtt": 1}})");
  EXPECT_NE(m.find("test.json: flow.dtt: unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("surface_tension"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "stepz": 1})");
  EXPECT_NE(m.find("stepz: unknown key"), std::string::npos) << m;
  EXPECT_NE(m.find("steps"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble", "a": 1}})");
  EXPECT_NE(m.find("mesh.a: unknown key"), std::string::npos) << m;
  m = parse_error(
      R"({"mesh": {"generator": "cube_bubble"}, "events": [{"at_step": 1, "burst_region": 1, "x": 2}]})");
  EXPECT_NE(m.find("events.0.x: unknown key"), std::string::npos) << m;
}

TEST(SceneParse, WrongTypesNameTheExpectedType) {
  std::string m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "flow": {"dt": "fast"}})");
  EXPECT_NE(m.find("flow.dt: expected a number, got a string"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "steps": 1.5})");
  EXPECT_NE(m.find("steps: expected an integer"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "flow": {"gravity": [0, 0]}})");
  EXPECT_NE(m.find("flow.gravity: expected an array of 3 numbers"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "tracker": {"flips": 1}})");
  EXPECT_NE(m.find("tracker.flips: expected a boolean"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"generator": "cube_bubble"}, "flow": []})");
  EXPECT_NE(m.find("flow: expected an object"), std::string::npos) << m;
}

TEST(SceneParse, RangesAreChecked) {
  const std::string base = kDouble;
  EXPECT_NE(parse_error(base, {"flow.dt=0"}).find("flow.dt: must be finite and > 0"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.dt=-0.1"}).find("flow.dt: must be finite and > 0"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.dt=nan"}).find("flow.dt: must be finite and > 0, got nan"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.dt=inf"}).find("flow.dt"), std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.surface_tension=0"})
                .find("flow.surface_tension: must be finite and > 0"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.damping=0"}).find("flow.damping: must be in (0, 1]"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.damping=1.01"}).find("flow.damping: must be in (0, 1]"),
            std::string::npos);
  EXPECT_NO_THROW(parse(base, {"flow.damping=1"}));
  EXPECT_NE(parse_error(base, {"mesh.resolution=0"}).find("mesh.resolution: must be >= 1"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"steps=-1"}).find("steps: must be >= 0"), std::string::npos);
  EXPECT_NE(parse_error(base, {"output.every=0"}).find("output.every"), std::string::npos);
  EXPECT_NE(parse_error(base, {"mesh.volume=-2"}).find("mesh.volume"), std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.junction_rule=best"})
                .find("constraint_gradient, least_squares or average"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.volume_solver=lu"}).find("flow.volume_solver: unknown solver 'lu'; expected auto, direct or iterative"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"tracker.smoothing_min_move=-0.1"}).find("tracker.smoothing_min_move: must be in [0, 1]"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"flow.stability_bound=exact"})
                .find("flow.stability_bound: unknown bound 'exact'; expected gershgorin or triangles"),
            std::string::npos);
  EXPECT_NE(parse_error(base, {"steps=3", "time=1"}).find("time: give either steps or time"),
            std::string::npos);
}

TEST(SceneParse, MeshSourceErrors) {
  std::string m = parse_error(R"({"mesh": {"generator": "sphere"}})");
  EXPECT_NE(m.find("mesh.generator: unknown generator 'sphere'"), std::string::npos) << m;
  EXPECT_NE(m.find("cube_bubble, double_bubble, catenoid, cube_frame"), std::string::npos) << m;
  m = parse_error(R"({"steps": 3})");
  EXPECT_NE(m.find("mesh: missing"), std::string::npos) << m;
  m = parse_error(R"({"mesh": {"file": "a.ply", "generator": "catenoid"}})");
  EXPECT_NE(m.find("not both"), std::string::npos) << m;
}

TEST(SceneParse, InvalidJsonNamesLineAndColumn) {
  const std::string m = parse_error("{\n  \"steps\": 3,\n  oops\n}");
  EXPECT_NE(m.find("test.json:3:"), std::string::npos) << m;
  EXPECT_NE(m.find("invalid JSON"), std::string::npos) << m;
}

TEST(SceneLoad, BuiltinAndFileAndUnknown) {
  const Scene s = load_scene("double_bubble");
  EXPECT_EQ(s.name, "double_bubble");
  EXPECT_EQ(s.mesh.generator, "double_bubble");
  bool listed = false;
  for (const BuiltinScene& b : builtin_scenes()) listed = listed || b.name == "double_bubble";
  EXPECT_TRUE(listed);
  TempDir dir;
  const fs::path f = dir.write("my_scene.json", R"({"mesh": {"file": "m.ply"}, "steps": 3})");
  const Scene fromfile = load_scene(f.string(), {"steps=4"});
  EXPECT_EQ(fromfile.name, "my_scene");
  EXPECT_EQ(fromfile.steps, 4);
  EXPECT_EQ(fromfile.mesh.file, fs::absolute(dir.path() / "m.ply"));
  try {
    load_scene("no_such_scene");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("double_bubble"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_scene((dir.path() / "missing.json").string()), InputError);
}

TEST(SceneJson, RoundTrips) {
  const Scene s = parse(R"({"name": "x", "mesh": {"generator": "cube_frame", "inner": 0.3},
    "events": [{"at_step": 5, "set_volume": {"region": 6, "scale": 1.5, "over_steps": 4}}],
    "constraints": [{"select": {"box": [[0, 0, 0], [1, 1, 1]]}, "motion": {"velocity": [1, 2, 3]}}],
    "flow": {"dt": 0.003}, "steps": 9})");
  const Scene t = parse(scene_to_json(s).dump());
  EXPECT_EQ(scene_to_json(s), scene_to_json(t));
  EXPECT_EQ(t.events[0].over_steps, 4);
  EXPECT_EQ(*t.events[0].scale, 1.5);
  EXPECT_EQ(t.constraints[0].velocity.y(), 2);
  for (const char* rule : {"constraint_gradient", "least_squares", "average"}) {
    const Scene a = parse(kDouble, {std::string("flow.junction_rule=") + rule});
    EXPECT_EQ(parse(scene_to_json(a).dump()).flow.junction_rule, a.flow.junction_rule) << rule;
    EXPECT_EQ(scene_to_json(a)["flow"]["junction_rule"], rule);
  }
  for (const char* solver : {"auto", "direct", "iterative"}) {
    const Scene a = parse(kDouble, {std::string("flow.volume_solver=") + solver});
    EXPECT_EQ(parse(scene_to_json(a).dump()).flow.volume_solver, a.flow.volume_solver) << solver;
    EXPECT_EQ(scene_to_json(a)["flow"]["volume_solver"], solver);
  }
  for (const char* bound : {"gershgorin", "triangles"}) {
    const Scene a = parse(kDouble, {std::string("flow.stability_bound=") + bound});
    EXPECT_EQ(parse(scene_to_json(a).dump()).flow.stability_bound, a.flow.stability_bound) << bound;
    EXPECT_EQ(scene_to_json(a)["flow"]["stability_bound"], bound);
  }
  EXPECT_EQ(parse(kDouble, {"flow.stability_bound=triangles"}).flow.stability_bound, StabilityBound::Triangles);
  EXPECT_EQ(parse(kDouble).tracker.smoothing_min_move, 0.0);
  const Scene floored = parse(kDouble, {"tracker.smoothing_min_move=0.003"});
  EXPECT_EQ(floored.tracker.smoothing_min_move, 0.003);
  EXPECT_EQ(parse(scene_to_json(floored).dump()).tracker.smoothing_min_move, 0.003);
  EXPECT_EQ(parse(kDouble).flow.volume_solver, VolumeSolver::Auto);
  EXPECT_EQ(parse(kDouble, {"flow.volume_solver=direct"}).flow.volume_solver, VolumeSolver::Direct);
}

TEST(SceneBuild, GeneratorTargetsAndOpenRegions) {
  const BuiltScene b = build_scene(parse(kDouble));
  const RegionTable& r = b.mesh.regions();
  EXPECT_TRUE(r.is_open(0));
  EXPECT_TRUE(r.is_closed(1));
  EXPECT_TRUE(r.is_closed(2));
  const auto vols = region_volumes(b.mesh);
  EXPECT_NEAR(r[1].target_volume, vols[1], 1e-14);
  ASSERT_TRUE(b.analytic_area.has_value());
  const BuiltScene t =
      build_scene(parse(R"({"mesh": {"generator": "double_bubble", "resolution": 2},
                                             "targets": {"2": 3.0}})"));
  EXPECT_EQ(t.mesh.regions()[2].target_volume, 3.0);
}

TEST(SceneBuild, ConstraintsSelectAndMove) {
  const BuiltScene b = build_scene(parse(R"({"mesh": {"generator": "cube_bubble", "resolution": 2},
    "constraints": [{"select": {"box": [[-10, -10, 0.5], [10, 10, 10]]}, "motion": {"velocity": [0, 0, 1]}}]})"));
  int moved = 0;
  for (VertexId v : b.mesh.vertices()) {
    const bool top = b.mesh.position(v).z() >= 0.5;
    EXPECT_EQ(b.mesh.constrained(v), top);
    if (top) {
      EXPECT_EQ(b.mesh.velocity(v), Vec3(0, 0, 1));
      ++moved;
    }
  }
  EXPECT_GT(moved, 0);
  // The catenoid's rings are constrained by the generator and stay pinned.
  const BuiltScene c =
      build_scene(parse(R"({"mesh": {"generator": "catenoid", "resolution": 12}})"));
  int pinned = 0;
  for (VertexId v : c.mesh.vertices()) {
    if (c.mesh.constrained(v)) {
      EXPECT_EQ(c.mesh.velocity(v), Vec3::Zero());
      ++pinned;
    }
  }
  EXPECT_GT(pinned, 0);
}

TEST(SceneBuild, RegionErrors) {
  std::string m = build_error(R"({"mesh": {"generator": "double_bubble", "resolution": 2},
    "events": [{"at_step": 3, "burst_region": 9}]})");
  EXPECT_NE(m.find("events.0.burst_region: region 9 does not exist"), std::string::npos) << m;
  m = build_error(R"({"mesh": {"generator": "double_bubble", "resolution": 2},
    "events": [{"at_step": 3, "set_volume": {"region": 0, "scale": 2}}]})");
  EXPECT_NE(m.find("events.0.set_volume.region: region 0 is open"), std::string::npos) << m;
  m = build_error(
      R"({"mesh": {"generator": "double_bubble", "resolution": 2}, "open_regions": [0, 7]})");
  EXPECT_NE(m.find("open_regions.1: label 7 is used by no face"), std::string::npos) << m;
  m = build_error(
      R"({"mesh": {"generator": "double_bubble", "resolution": 2}, "targets": {"5": 1}})");
  EXPECT_NE(m.find("targets.5: label 5 is used by no face"), std::string::npos) << m;
  m = build_error(
      R"({"mesh": {"generator": "double_bubble", "resolution": 2}, "targets": {"0": 1}})");
  EXPECT_NE(m.find("targets.0: region 0 is open"), std::string::npos) << m;
}

TEST(Stats, FrameCommentsRoundTrip) {
  BuiltScene b = build_scene(parse(kDouble));
  b.mesh.regions()[2].target_volume = 1.0 / 3.0;
  const auto comments = frame_comments(b.mesh, "db", 12, 0.12);
  FoamMesh copy = FoamMesh::from_data(b.mesh.to_data());
  const FrameInfo info = apply_frame_comments(comments, copy, "f");
  EXPECT_EQ(*info.step, 12);
  EXPECT_EQ(*info.time, 0.12);
  EXPECT_EQ(info.scene, "db");
  EXPECT_EQ(copy.regions()[2].target_volume, 1.0 / 3.0);
  EXPECT_EQ(copy.regions()[1].target_volume, b.mesh.regions()[1].target_volume);
  EXPECT_TRUE(copy.regions().is_open(0));
  EXPECT_THROW(apply_frame_comments({"plateau step x"}, copy, "f"), InputError);
}

TEST(Stats, CsvHeaderAndRow) {
  const StatsCsv csv({1, 2});
  EXPECT_EQ(csv.header().rfind(
                "step,time,vertices,faces,total_area,max_volume_drift,triple_angle_rms_deg,"
                "quad_angle_rms_deg,kinetic_energy,step_ms,substeps,max_faces_per_edge,"
                "merges,pinches,bursts,t1",
                0),
            0u);
  EXPECT_NE(csv.header().find(",volume_drift_1,volume_drift_2"), std::string::npos);
  StatsRow r;
  r.step = 3;
  r.measure.drift[1] = 0.5;
  const std::string row = csv.row(r);
  EXPECT_EQ(row.rfind("3,", 0), 0u);
  EXPECT_NE(row.find(",0.5,nan"), std::string::npos) << row;
  EXPECT_EQ(format_double(0.1), "0.1");
}

TEST(Checkpoint, RoundTripIsExact) {
  BuiltScene b = build_scene(parse(kDouble));
  b.mesh.velocity(VertexId(3)) = Vec3(1.0 / 3.0, -2e-300, 7);
  b.mesh.vertex_attribute("thickness")[2] = 0.125;
  RunState s;
  s.mesh = b.mesh;
  s.step = 42;
  s.time = 0.42;
  s.tracker.edge_length = 0.3;
  s.tracker.merge_distance = 0.03;
  s.tracker.patch_distance = 0.075;
  s.tracker.pinch_length = 0.45;
  s.tracker.t1_distance = 0.06;
  s.tracker.t1_collapse = 0.031;
  s.tracker.junction_edge_ratio = 0.25;
  s.tracker.junction_refine_from_step = 150;
  s.ramps.push_back({1, 2.0, 3.0, 40, 5});
  s.tracker_totals.merges = 3;
  s.substeps_total = 77;
  s.next_frame = 5;
  s.tracked_regions = {1, 2};
  s.scene_json = "{\"x\": 1}";
  TempDir dir;
  const fs::path f = dir.path() / "checkpoint.bin";
  write_checkpoint(f, s);
  const RunState t = read_checkpoint(f);
  EXPECT_EQ(t.step, 42);
  EXPECT_EQ(t.time, 0.42);
  EXPECT_EQ(t.tracker.edge_length, 0.3);
  // Every resolved distance comes back: a resumed run must track exactly as the straight one.
  EXPECT_EQ(t.tracker.merge_distance, 0.03);
  EXPECT_EQ(t.tracker.patch_distance, 0.075);
  EXPECT_EQ(t.tracker.pinch_length, 0.45);
  EXPECT_EQ(t.tracker.t1_distance, 0.06);
  EXPECT_EQ(t.tracker.t1_collapse, 0.031);
  EXPECT_EQ(t.tracker.junction_edge_ratio, 0.25);
  EXPECT_EQ(t.tracker.junction_refine_from_step, 150);
  ASSERT_EQ(t.ramps.size(), 1u);
  EXPECT_EQ(t.ramps[0].over_steps, 5);
  EXPECT_EQ(t.tracker_totals.merges, 3);
  EXPECT_EQ(t.substeps_total, 77);
  EXPECT_EQ(t.next_frame, 5);
  EXPECT_EQ(t.tracked_regions, s.tracked_regions);
  EXPECT_EQ(t.scene_json, s.scene_json);
  ASSERT_EQ(t.mesh.vertex_slots(), s.mesh.vertex_slots());
  ASSERT_EQ(t.mesh.face_slots(), s.mesh.face_slots());
  for (Index v = 0; v < s.mesh.vertex_slots(); ++v) {
    EXPECT_EQ(t.mesh.position(VertexId(v)), s.mesh.position(VertexId(v)));
    EXPECT_EQ(t.mesh.velocity(VertexId(v)), s.mesh.velocity(VertexId(v)));
  }
  for (Index f2 = 0; f2 < s.mesh.face_slots(); ++f2) {
    EXPECT_EQ(t.mesh.tri(FaceId(f2)), s.mesh.tri(FaceId(f2)));
    EXPECT_EQ(t.mesh.labels(FaceId(f2)), s.mesh.labels(FaceId(f2)));
  }
  EXPECT_EQ(t.mesh.vertex_attributes().at("thickness")[2], 0.125);
  EXPECT_EQ(t.mesh.regions()[2].target_volume, s.mesh.regions()[2].target_volume);
  EXPECT_EQ(total_area(t.mesh), total_area(s.mesh));
}

TEST(Checkpoint, CorruptOrForeignFilesAreInputErrors) {
  BuiltScene b = build_scene(parse(kDouble));
  RunState s;
  s.mesh = b.mesh;
  TempDir dir;
  const fs::path f = dir.path() / "checkpoint.bin";
  write_checkpoint(f, s);
  std::string bytes;
  {
    std::ifstream in(f, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  auto expect_bad = [&](const std::string& content, const std::string& what) {
    std::ofstream(f, std::ios::binary | std::ios::trunc) << content;
    try {
      read_checkpoint(f);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(f.string()), std::string::npos) << e.what();
    }
  };
  expect_bad("hello world, not a checkpoint", "foreign");
  expect_bad(bytes.substr(0, bytes.size() / 2), "truncated");
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  expect_bad(flipped, "flipped bit");
  std::string version = bytes;
  version[8] = 99;
  expect_bad(version, "version");
  expect_bad("", "empty");
  EXPECT_THROW(read_checkpoint(dir.path() / "none.bin"), InputError);
}

}  // namespace
}  // namespace plateau

TEST(AnalyticAreas, StandardDoubleBubbleOfUnequalVolumes) {
  using namespace plateau;
  // Equal volumes: the closed formula.
  EXPECT_NEAR(standard_double_bubble_area(1.0, 1.0), equal_double_bubble_area(1.0), 1e-12);
  EXPECT_NEAR(standard_double_bubble_area(2.0612, 2.0612), 14.8024, 1e-4);
  // Symmetric in its arguments, and areas scale as volume^(2/3).
  EXPECT_NEAR(standard_double_bubble_area(0.5, 2.0), standard_double_bubble_area(2.0, 0.5), 1e-12);
  EXPECT_NEAR(standard_double_bubble_area(4.0, 16.0), std::cbrt(64.0) * standard_double_bubble_area(0.5, 2.0), 1e-11);
  // A vanishing second bubble leaves the sphere of the first.
  EXPECT_NEAR(standard_double_bubble_area(1.0, 1e-9), sphere_area(1.0), 1e-4);
  // Between one sphere of the total volume and two separate spheres.
  const double a = standard_double_bubble_area(1.0, 3.0);
  EXPECT_GT(a, sphere_area(4.0));
  EXPECT_LT(a, sphere_area(1.0) + sphere_area(3.0));
}
