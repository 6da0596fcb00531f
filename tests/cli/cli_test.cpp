#include <gtest/gtest.h>

#include "temp_dir.hpp"
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "plateau/io.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

class TempDir : public plateau::testing::TempDir {
 public:
  TempDir() : plateau::testing::TempDir("plateau_cli_test") {}
};

std::string quote(const fs::path& p) {
  return "'" + p.string() + "'";
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

struct CliResult {
  int code = -1;
  std::string out;
  std::string err;
};

/// Runs the plateau binary with `args` (already quoted), capturing its output.
CliResult cli(const TempDir& dir, const std::string& args) {
  static std::atomic<int> n{0};
  const int k = n++;
  const fs::path out = dir.path() / ("stdout_" + std::to_string(k));
  const fs::path err = dir.path() / ("stderr_" + std::to_string(k));
  const std::string cmd =
      std::string(PLATEAU_CLI_PATH) + " " + args + " >" + quote(out) + " 2>" + quote(err);
  const int status = std::system(cmd.c_str());
  CliResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

json read_json(const fs::path& p) {
  return json::parse(slurp(p));
}

/// stats.csv as a list of rows mapping column name to text.
std::vector<std::map<std::string, std::string>> read_csv(const fs::path& p) {
  std::istringstream in(slurp(p));
  std::string line;
  std::vector<std::string> cols;
  std::vector<std::map<std::string, std::string>> rows;
  auto split = [](const std::string& s) {
    std::vector<std::string> out;
    std::stringstream ss(s);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(item);
    return out;
  };
  if (!std::getline(in, line)) return rows;
  cols = split(line);
  while (std::getline(in, line)) {
    const auto vals = split(line);
    EXPECT_EQ(vals.size(), cols.size()) << line;
    std::map<std::string, std::string> row;
    for (std::size_t i = 0; i < cols.size() && i < vals.size(); ++i) row[cols[i]] = vals[i];
    rows.push_back(row);
  }
  return rows;
}

void expect_close(double a, double b, double rel, const std::string& what) {
  const double tol = rel * std::max({std::abs(a), std::abs(b), 1e-300});
  EXPECT_LE(std::abs(a - b), tol) << what << ": " << a << " vs " << b;
}

// ---- bad input ------------------------------------------------------------------------------

// A tetrahedral bubble (region 1 inside region 0); faces are on lines 16..19.
const char* kPlyHeader =
    "ply\nformat ascii 1.0\nelement vertex 4\nproperty double x\nproperty double y\nproperty "
    "double z\n"
    "element face %d\nproperty list uchar int vertex_indices\nproperty int front\nproperty int "
    "back\n"
    "end_header\n";
const std::vector<std::string> kVerts = {"0 0 0", "1 0 0", "0 1 0", "0 0 1"};
const std::vector<std::string> kFaces = {"3 0 2 1 0 1", "3 0 1 3 0 1", "3 0 3 2 0 1",
                                         "3 1 2 3 0 1"};

std::string ply(const std::vector<std::string>& verts, const std::vector<std::string>& faces) {
  char head[512];
  std::snprintf(head, sizeof(head), kPlyHeader, static_cast<int>(faces.size()));
  std::string s = head;
  for (const auto& v : verts) s += v + "\n";
  for (const auto& f : faces) s += f + "\n";
  return s;
}

struct BadMesh {
  std::string name;
  std::string file;                 // mesh file name in the scene
  std::string content;              // empty: the file does not exist
  std::vector<std::string> expect;  // fragments of the message
  std::string labels;               // companion label file content (OBJ)
};

std::vector<BadMesh> bad_meshes() {
  std::vector<BadMesh> v;
  v.push_back({"missing", "nope.ply", "", {"nope.ply", "no such file"}, ""});
  v.push_back({"not_ply", "bad.ply", "hello\nworld\n", {"bad.ply:1:", "not a PLY"}, ""});
  {
    std::string s = ply(kVerts, kFaces);
    s = s.substr(0, s.rfind("3 1 2 3"));  // header says 4 faces, 3 present
    v.push_back({"truncated", "bad.ply", s, {"bad.ply:"}, ""});
  }
  {
    auto f = kFaces;
    f[0] = "3 0 2 9 0 1";
    v.push_back({"index_out_of_range", "bad.ply", ply(kVerts, f), {"bad.ply:16:", "9"}, ""});
  }
  {
    auto f = kFaces;
    f[0] = "3 0 2 2 0 1";
    v.push_back({"repeated_vertex", "bad.ply", ply(kVerts, f), {"bad.ply:16:"}, ""});
  }
  {
    auto p = kVerts;
    p[3] = "0.5 0.5 0";
    v.push_back(
        {"zero_area", "bad.ply", ply(p, kFaces), {"bad.ply:19:", "face 3", "zero area"}, ""});
  }
  {
    auto p = kVerts;
    p[1] = "nan 0 0";
    v.push_back({"nan_coordinate", "bad.ply", ply(p, kFaces), {"bad.ply:13:"}, ""});
  }
  {
    auto f = kFaces;
    f.push_back(kFaces[0]);
    v.push_back(
        {"duplicate_faces", "bad.ply", ply(kVerts, f), {"bad.ply:20:", "face 4", "duplicate"}, ""});
  }
  {
    auto f = kFaces;
    f[2] = "3 0 3 2 1 1";
    v.push_back({"same_label_both_sides",
                 "bad.ply",
                 ply(kVerts, f),
                 {"bad.ply:18:", "face 2", "same region 1"},
                 ""});
  }
  {
    auto f = kFaces;
    f[1] = "3 0 1 3 -1 1";
    v.push_back({"negative_label", "bad.ply", ply(kVerts, f), {"bad.ply:17:"}, ""});
  }
  {
    auto f = kFaces;
    f.pop_back();
    v.push_back({"region_not_closed", "bad.ply", ply(kVerts, f), {"bad.ply:1", "single face"}, ""});
  }
  {
    std::vector<std::string> f;
    for (const auto& face : kFaces) f.push_back(face.substr(0, face.size() - 3) + "1 0");
    v.push_back(
        {"inverted_region", "bad.ply", ply(kVerts, f), {"bad.ply", "region 1", "inverted"}, ""});
  }
  v.push_back({"obj_label_count",
               "bad.obj",
               "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n",
               {"bad.labels"},
               "0 1\n0 1\n0 1\n"});
  return v;
}

TEST(CliBadInput, BadMeshFilesExitTwoNamingFileAndElement) {
  for (const BadMesh& b : bad_meshes()) {
    SCOPED_TRACE(b.name);
    TempDir dir;
    if (!b.content.empty()) dir.write(b.file, b.content);
    if (!b.labels.empty()) dir.write("bad.labels", b.labels);
    const fs::path scene =
        dir.write("scene.json", "{\"mesh\": {\"file\": \"" + b.file + "\"}, \"steps\": 1}");
    const CliResult r =
        cli(dir, "run " + quote(scene) + " --out " + quote(dir.path() / "out") + " --quiet");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(r.err.rfind("plateau: error: ", 0), 0u) << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
    for (const std::string& e : b.expect)
      EXPECT_NE(r.err.find(e), std::string::npos) << "want '" << e << "' in " << r.err;
  }
}

TEST(CliBadInput, ValidTetrahedronFixtureRuns) {
  TempDir dir;
  dir.write("ok.ply", ply(kVerts, kFaces));
  const fs::path scene = dir.write(
      "scene.json", R"({"mesh": {"file": "ok.ply"}, "steps": 2, "tracker": {"enabled": false}})");
  const CliResult r =
      cli(dir, "run " + quote(scene) + " --out " + quote(dir.path() / "out") + " --quiet");
  EXPECT_EQ(r.code, 0) << r.err;
}

TEST(CliBadInput, SceneAndUsageErrorsExitTwo) {
  TempDir dir;
  const std::string out = " --out " + quote(dir.path() / "out") + " --quiet";
  CliResult r = cli(dir, "run double_bubble --set flow.dtt=1" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("plateau: error: scene 'double_bubble': flow.dtt: unknown key"),
            std::string::npos)
      << r.err;
  r = cli(dir, "run double_bubble --set flow.damping=2" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("flow.damping"), std::string::npos) << r.err;
  r = cli(dir, "run no_such_scene" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("built-in scenes: "), std::string::npos) << r.err;
  r = cli(dir, "run double_bubble --steps abc" + out);
  EXPECT_EQ(r.code, 2);
  EXPECT_EQ(r.err.rfind("plateau: error: ", 0), 0u) << r.err;
  r = cli(dir, "run double_bubble --steps 3 --time 1" + out);
  EXPECT_EQ(r.code, 2) << r.err;
  r = cli(dir, "run double_bubble --dt -1" + out);
  EXPECT_EQ(r.code, 2) << r.err;
  r = cli(dir, "");
  EXPECT_EQ(r.code, 2) << r.err;
  r = cli(dir, "measure " + quote(dir.path() / "none.ply"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("none.ply"), std::string::npos) << r.err;
  r = cli(dir, "run --resume " + quote(dir.path() / "nothing"));
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("checkpoint.bin"), std::string::npos) << r.err;
}

TEST(CliScenes, ListsBuiltins) {
  TempDir dir;
  const CliResult r = cli(dir, "scenes");
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("double_bubble"), std::string::npos) << r.out;
}

// ---- runs -----------------------------------------------------------------------------------

const char* kSmall = "run double_bubble --set mesh.resolution=4 --set output.every=5 --quiet";

TEST(CliRun, ShortRunWritesEveryOutput) {
  TempDir dir;
  const fs::path out = dir.path() / "out";
  const CliResult r = cli(dir, std::string(kSmall) + " --steps 12 --out " + quote(out));
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find(out.string()), std::string::npos) << r.out;
  // Frames at steps 0, 5, 10 and the last step 12.
  for (int k = 0; k < 4; ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%05d.ply", k);
    EXPECT_TRUE(fs::exists(out / "frames" / name)) << name;
  }
  EXPECT_FALSE(fs::exists(out / "frames" / "frame_00004.ply"));
  EXPECT_TRUE(fs::exists(out / "checkpoint.bin"));
  EXPECT_TRUE(fs::exists(out / "scene.json"));
  const std::string header =
      slurp(out / "stats.csv").substr(0, slurp(out / "stats.csv").find('\n'));
  EXPECT_EQ(header,
            "step,time,vertices,faces,total_area,max_volume_drift,triple_angle_rms_deg,quad_angle_"
            "rms_deg,"
            "kinetic_energy,step_ms,substeps,max_faces_per_edge,merges,pinches,bursts,t1,triple_junction_edges,"
            "volume_drift_1,volume_drift_2");
  const auto rows = read_csv(out / "stats.csv");
  ASSERT_EQ(rows.size(), 4u);
  EXPECT_EQ(rows[0].at("step"), "0");
  EXPECT_EQ(rows[3].at("step"), "12");
  const json s = read_json(out / "summary.json");
  for (const char* key : {"scene",
                          "steps",
                          "sim_time",
                          "vertices",
                          "faces",
                          "regions",
                          "open_regions",
                          "total_area",
                          "region_volumes",
                          "region_target_volumes",
                          "max_volume_drift",
                          "triple_junction_edges",
                          "quad_junction_vertices",
                          "max_faces_per_edge",
                          "triple_angle_rms_deg",
                          "quad_angle_rms_deg",
                          "intersection_free",
                          "topology_events",
                          "timing_ms",
                          "analytic",
                          "status",
                          "substeps_total",
                          "tracker"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  for (const char* key : {"merges", "pinches", "bursts", "t1"})
    EXPECT_TRUE(s["topology_events"].contains(key)) << key;
  for (const char* key : {"area_gradient", "volume_correction", "tracker", "other", "per_step"}) {
    EXPECT_TRUE(s["timing_ms"].contains(key)) << key;
  }
  for (const char* key : {"splits", "collapses", "flips", "smoothed", "refused"})
    EXPECT_TRUE(s["tracker"].contains(key)) << key;
  EXPECT_EQ(s["status"], "completed");
  EXPECT_EQ(s["scene"], "double_bubble");
  EXPECT_EQ(s["steps"], 12);
  EXPECT_NEAR(s["sim_time"].get<double>(), 12 * s["dt"].get<double>(), 1e-12);
  EXPECT_TRUE(s["region_volumes"].contains("1"));
  EXPECT_TRUE(s["region_target_volumes"].contains("2"));
  EXPECT_EQ(s["open_regions"], json::array({0}));
  EXPECT_GT(s["triple_junction_edges"].get<int>(), 0);
  EXPECT_EQ(s["intersection_free"], true);
  // The resolved scene parses again and records the run's length.
  const json scene = read_json(out / "scene.json");
  EXPECT_EQ(scene["steps"], 12);
  EXPECT_EQ(scene["mesh"]["resolution"], 4);
  // No temporary file is left behind.
  for (const auto& e : fs::recursive_directory_iterator(out)) {
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
  }
}

TEST(CliRun, MeasureReproducesTheStatsRows) {
  TempDir dir;
  const fs::path out = dir.path() / "out";
  ASSERT_EQ(cli(dir, std::string(kSmall) + " --steps 10 --out " + quote(out)).code, 0);
  const auto rows = read_csv(out / "stats.csv");
  ASSERT_EQ(rows.size(), 3u);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof(name), "frame_%05zu.ply", k);
    const CliResult r = cli(dir, "measure " + quote(out / "frames" / name) + " --json");
    ASSERT_EQ(r.code, 0) << r.err;
    const json m = json::parse(r.out);
    const auto& row = rows[k];
    EXPECT_EQ(m["step"].get<long long>(), std::stoll(row.at("step")));
    EXPECT_EQ(m["vertices"].get<long long>(), std::stoll(row.at("vertices")));
    EXPECT_EQ(m["faces"].get<long long>(), std::stoll(row.at("faces")));
    EXPECT_EQ(m["max_faces_per_edge"].get<long long>(), std::stoll(row.at("max_faces_per_edge")));
    for (const char* key : {"total_area", "max_volume_drift", "triple_angle_rms_deg",
                            "quad_angle_rms_deg", "kinetic_energy"}) {
      expect_close(m[key].get<double>(), std::stod(row.at(key)), 1e-9,
                   std::string(name) + " " + key);
    }
    for (const char* l : {"1", "2"}) {
      expect_close(m["volume_drift"][l].get<double>(),
                   std::stod(row.at(std::string("volume_drift_") + l)), 1e-9,
                   std::string(name) + " drift " + l);
    }
  }
  // The text report works too.
  const CliResult t = cli(dir, "measure " + quote(out / "frames" / "frame_00002.ply"));
  EXPECT_EQ(t.code, 0) << t.err;
  EXPECT_NE(t.out.find("total area"), std::string::npos) << t.out;
}

const std::vector<std::string> kPhysicsKeys = {"steps",
                                               "sim_time",
                                               "vertices",
                                               "faces",
                                               "total_area",
                                               "max_volume_drift",
                                               "triple_angle_rms_deg",
                                               "quad_angle_rms_deg",
                                               "kinetic_energy",
                                               "triple_junction_edges",
                                               "quad_junction_vertices",
                                               "substeps_total"};

void expect_same_physics(const json& a, const json& b) {
  for (const std::string& k : kPhysicsKeys) {
    ASSERT_TRUE(a.contains(k) && b.contains(k)) << k;
    expect_close(a[k].get<double>(), b[k].get<double>(), 1e-12, k);
  }
  for (const char* group : {"region_volumes", "region_target_volumes"}) {
    ASSERT_EQ(a[group].size(), b[group].size()) << group;
    for (auto it = a[group].begin(); it != a[group].end(); ++it) {
      expect_close(it.value().get<double>(), b[group][it.key()].get<double>(), 1e-12,
                   std::string(group) + " " + it.key());
    }
  }
  EXPECT_EQ(a["topology_events"], b["topology_events"]);
}

TEST(CliRun, ResumedRunEqualsStraightRun) {
  TempDir dir;
  const fs::path a = dir.path() / "a";
  const fs::path b = dir.path() / "b";
  const std::string scene =
      "run double_bubble --set mesh.resolution=4 --set output.every=4 --quiet "
      "--set events='[{\"at_step\": 5, \"set_volume\": {\"region\": 1, \"scale\": 1.2, "
      "\"over_steps\": 6}}]'";
  ASSERT_EQ(cli(dir, scene + " --steps 7 --out " + quote(a)).code, 0);
  const CliResult resumed = cli(dir, "run --resume " + quote(a) + " --steps 14 --quiet");
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  ASSERT_EQ(cli(dir, scene + " --steps 14 --out " + quote(b)).code, 0);
  const json sa = read_json(a / "summary.json");
  const json sb = read_json(b / "summary.json");
  EXPECT_EQ(sa["status"], "completed");
  expect_same_physics(sa, sb);
  // Target volume moved by the ramp, identically in both runs.
  EXPECT_GT(sa["region_target_volumes"]["1"].get<double>(),
            sa["region_target_volumes"]["2"].get<double>());
  // stats.csv: every row of the straight run at a step the resumed run also wrote is the same.
  const auto ra = read_csv(a / "stats.csv");
  const auto rb = read_csv(b / "stats.csv");
  std::map<std::string, std::map<std::string, std::string>> by_step;
  for (const auto& row : rb) by_step[row.at("step")] = row;
  int compared = 0;
  for (const auto& row : ra) {
    const auto it = by_step.find(row.at("step"));
    if (it == by_step.end()) continue;
    for (const char* key : {"total_area", "max_volume_drift", "kinetic_energy", "volume_drift_1"}) {
      EXPECT_EQ(row.at(key), it->second.at(key)) << "step " << row.at("step") << " " << key;
    }
    ++compared;
  }
  EXPECT_GE(compared, 4);
  // Steps in the resumed run's table are strictly increasing (rows after the checkpoint dropped).
  for (std::size_t i = 1; i < ra.size(); ++i)
    EXPECT_LT(std::stoll(ra[i - 1].at("step")), std::stoll(ra[i].at("step")));
}

TEST(CliRun, ResumedTopologyRunEqualsStraightRun) {
  // Two bubbles that touch and merge after the checkpoint: the tracker's resolved distances
  // (merge, patch, pinch, T1) must come back from the checkpoint for the merge to be the same.
  TempDir dir;
  const fs::path a = dir.path() / "a";
  const fs::path b = dir.path() / "b";
  const std::string scene =
      "run two_bubbles --set mesh.resolution=6 --set mesh.gap=0.3 --set output.every=5 --quiet";
  ASSERT_EQ(cli(dir, scene + " --steps 10 --out " + quote(a)).code, 0);
  const CliResult resumed = cli(dir, "run --resume " + quote(a) + " --steps 30 --quiet");
  ASSERT_EQ(resumed.code, 0) << resumed.err;
  ASSERT_EQ(cli(dir, scene + " --steps 30 --out " + quote(b)).code, 0);
  const json sa = read_json(a / "summary.json");
  const json sb = read_json(b / "summary.json");
  EXPECT_EQ(sb["topology_events"]["merges"].get<int>(), 1);
  expect_same_physics(sa, sb);
}

TEST(CliRun, RefusedRewritesAreLoggedOncePerFrameWithTheirReasons) {
  // The 2 x 2 x 2 lattice's first steps: collapses next to junctions are refused, and each frame
  // says how many and why, instead of a line per attempt.
  TempDir dir;
  const CliResult r = cli(dir, "run lattice --set mesh.cells=2 --steps 10 --set output.every=5 --out " +
                                   quote(dir.path() / "o"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::regex line(R"(steps \d+-(5|10): the tracker refused (\d+) rewrites: collapse: [a-z ]+ \((\d+)\))");
  int lines = 0;
  for (auto it = std::sregex_iterator(r.err.begin(), r.err.end(), line); it != std::sregex_iterator(); ++it) {
    EXPECT_GE(std::stoi((*it)[2]), std::stoi((*it)[3]));  // the total covers the first reason
    ++lines;
  }
  EXPECT_GE(lines, 1) << r.err;
  EXPECT_LE(lines, 2) << r.err;  // at most one per frame
}

TEST(CliRun, FailedRunExitsOneAndKeepsTheLastGoodState) {
  TempDir dir;
  const fs::path out = dir.path() / "out";
  const CliResult r =
      cli(dir, std::string(kSmall) +
                   " --set flow.adaptive_substeps=false --dt 10 --steps 5 --out " + quote(out));
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("simulation failed"), std::string::npos) << r.err;
  const json s = read_json(out / "summary.json");
  EXPECT_EQ(s["status"], "failed");
  EXPECT_TRUE(s.contains("diagnosis"));
  EXPECT_EQ(s["steps"], 0);
  EXPECT_TRUE(fs::exists(out / "frames" / "frame_00000.ply"));
  EXPECT_TRUE(fs::exists(out / "checkpoint.bin"));
}

/// Starts the CLI in the background with `args`; returns its pid.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    FILE* f = std::freopen(log.c_str(), "w", stderr);
    (void)f;
    FILE* o = std::freopen("/dev/null", "w", stdout);
    (void)o;
    std::vector<char*> argv;
    std::string bin = PLATEAU_CLI_PATH;
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(bin.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

bool wait_for(const std::function<bool()>& cond, double seconds) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    if (cond()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return cond();
}

TEST(CliRun, InterruptLeavesAResumableDirectory) {
  TempDir dir;
  const fs::path out = dir.path() / "out";
  const pid_t pid = spawn({"run", "double_bubble", "--set", "mesh.resolution=4", "--set",
                           "output.every=1000000", "--steps", "100000000", "--out", out.string()},
                          dir.path() / "log");
  ASSERT_GT(pid, 0);
  ASSERT_TRUE(wait_for([&] { return fs::exists(out / "checkpoint.bin"); }, 120));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  kill(pid, SIGINT);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << slurp(dir.path() / "log");
  const json s = read_json(out / "summary.json");
  EXPECT_EQ(s["status"], "interrupted");
  const long long steps = s["steps"].get<long long>();
  EXPECT_GT(steps, 0);
  EXPECT_NE(slurp(dir.path() / "log").find("--resume"), std::string::npos);
  // The interrupted state is the last frame and the checkpoint; resuming completes the run.
  const CliResult r =
      cli(dir, "run --resume " + quote(out) + " --steps " + std::to_string(steps + 3) + " --quiet");
  ASSERT_EQ(r.code, 0) << r.err;
  const json t = read_json(out / "summary.json");
  EXPECT_EQ(t["status"], "completed");
  EXPECT_EQ(t["steps"].get<long long>(), steps + 3);
}

TEST(CliRun, OutputsAreNeverHalfWritten) {
  TempDir dir;
  const fs::path out = dir.path() / "out";
  const pid_t pid = spawn({"run", "double_bubble", "--set", "mesh.resolution=4", "--set",
                           "output.every=1", "--steps", "60", "--quiet", "--out", out.string()},
                          dir.path() / "log");
  ASSERT_GT(pid, 0);
  int checked = 0;
  int status = 0;
  while (waitpid(pid, &status, WNOHANG) == 0) {
    std::error_code ec;
    if (fs::exists(out / "stats.csv", ec)) {
      const std::string csv = slurp(out / "stats.csv");
      if (!csv.empty()) {
        EXPECT_EQ(csv.back(), '\n');
        EXPECT_EQ(csv.rfind("step,time,", 0), 0u);
      }
    }
    if (fs::exists(out / "frames", ec)) {
      for (const auto& e : fs::directory_iterator(out / "frames", ec)) {
        const std::string name = e.path().filename().string();
        if (name[0] == '.') continue;  // a temporary being written
        try {
          const MeshData d = read_ply(e.path());
          EXPECT_GT(d.triangles.size(), 0u);
          ++checked;
        } catch (const std::exception& ex) {
          // Only a frame renamed away between listing and reading may be missing.
          if (fs::exists(e.path())) ADD_FAILURE() << name << ": " << ex.what();
        }
      }
    }
  }
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  EXPECT_GT(checked, 0);
}

}  // namespace
}  // namespace plateau
