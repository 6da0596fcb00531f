// `plateau bench`: the timing table, its JSON, the scaling series in child processes, and the
// usage errors. Sizes are tiny so the tests stay quick under the sanitizers.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <atomic>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "temp_dir.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

struct Output {
  int code = -1;
  std::string out;
  std::string err;
};

std::string read_all(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

/// Runs `plateau bench ARGS` (ARGS already quoted) with its temporary files in `dir`.
Output bench(const plateau::testing::TempDir& dir, const std::string& args) {
  static std::atomic<int> n{0};
  const int k = n++;
  const fs::path out = dir / ("out_" + std::to_string(k));
  const fs::path err = dir / ("err_" + std::to_string(k));
  const std::string cmd = "TMPDIR='" + dir.path().string() + "' " + PLATEAU_CLI_PATH + " bench " +
                          args + " >'" + out.string() + "' 2>'" + err.string() + "'";
  const int status = std::system(cmd.c_str());
  Output r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_all(out);
  r.err = read_all(err);
  return r;
}

/// Entries of `dir` other than the captured outputs: what the command left behind.
int leftovers(const plateau::testing::TempDir& dir) {
  int n = 0;
  for (const std::string& e : dir.entries())
    n += e.rfind("out_", 0) == 0 || e.rfind("err_", 0) == 0 ? 0 : 1;
  return n;
}

TEST(BenchCli, JsonHasTheTimingsOfTheNamedScene) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  const Output r = bench(dir, "--scene cube_bubble --warmup 0 --steps 1 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 1u);
  const json& s = j[0];
  EXPECT_EQ(s.at("scene"), "cube_bubble");
  // The paper's 1003 vertices: resolution 13, 6·13² + 2 vertices and 12·13² faces.
  EXPECT_EQ(s.at("vertices"), 1016);
  EXPECT_EQ(s.at("faces"), 2028);
  EXPECT_EQ(s.at("regions"), 2);
  EXPECT_EQ(s.at("steps"), 1);
  const json& t = s.at("timing_ms");
  EXPECT_GT(t.at("per_step").get<double>(), 0);
  for (const char* k : {"area_gradient", "volume_correction", "tracker", "other"}) {
    EXPECT_GE(t.at(k).get<double>(), 0) << k;
    EXPECT_LE(t.at(k).get<double>(), t.at("per_step").get<double>()) << k;
  }
  EXPECT_NE(r.err.find("mesh.resolution 13"), std::string::npos) << r.err;
  EXPECT_EQ(leftovers(dir), 0) << "the run's temporary directory was left behind";
}

TEST(BenchCli, TableHasARowPerScene) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  // A paper scene at the paper's size, and a scene that is not one of them at its own size.
  const Output r =
      bench(dir, "--scene catenoid --scene twisted_wire --warmup 0 --steps 1 --threads 1");
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream in(r.out);
  std::string header, catenoid, wire, extra;
  std::getline(in, header);
  std::getline(in, catenoid);
  std::getline(in, wire);
  EXPECT_FALSE(std::getline(in, extra)) << r.out;
  for (const char* h : {"scene", "vertices", "faces", "regions", "ms/step", "area grad", "vol corr",
                        "tracker", "other"}) {
    EXPECT_NE(header.find(h), std::string::npos) << h;
  }
  std::istringstream c(catenoid);
  std::string name;
  int vertices = 0;
  c >> name >> vertices;
  EXPECT_EQ(name, "catenoid");
  EXPECT_EQ(vertices, 1343);  // 79 segments × 17 rings, nearest the paper's 1346
  std::istringstream w(wire);
  w >> name >> vertices;
  EXPECT_EQ(name, "twisted_wire");
  EXPECT_EQ(vertices, 817);  // the shipped scene's 16 rings
}

TEST(BenchCli, ResearchSizesCompareWithTheResearchRun) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  const Output r = bench(dir, "--sizes research --scene catenoid --warmup 0 --steps 1 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_EQ(j.size(), 1u);
  // 910 vertices (65 segments × 14 rings) are nearest the research run's 940.
  EXPECT_EQ(j[0].at("vertices"), 910);
  EXPECT_DOUBLE_EQ(j[0].at("research_ms_per_step").get<double>(), 35.5);
  EXPECT_NEAR(j[0].at("speedup").get<double>(), 35.5 / j[0].at("timing_ms").at("per_step").get<double>(), 1e-9);
  EXPECT_NE(r.err.find("(research run: 940 vertices)"), std::string::npos) << r.err;
}

TEST(BenchCli, ScalingMeasuresEachSizeInItsOwnProcess) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  const Output r =
      bench(dir, "--scaling --max-vertices 200 --max-cells 1 --warmup 0 --steps 1 --json");
  ASSERT_EQ(r.code, 0) << r.err;
  const json j = json::parse(r.out);
  ASSERT_EQ(j.at("bubble").size(), 2u);
  ASSERT_EQ(j.at("lattice").size(), 1u);
  EXPECT_EQ(j["bubble"][0].at("vertices"), 26);
  EXPECT_EQ(j["bubble"][1].at("vertices"), 218);
  EXPECT_EQ(j["lattice"][0].at("cells"), 1);
  EXPECT_EQ(j["lattice"][0].at("regions"), 2);
  for (const char* series : {"bubble", "lattice"}) {
    for (const json& p : j[series]) {
      EXPECT_FALSE(p.contains("error")) << p.dump();
      EXPECT_EQ(p.at("steps"), 1);
      EXPECT_GT(p.at("timing_ms").at("per_step").get<double>(), 0);
      EXPECT_GE(p.at("peak_rss_bytes").get<std::int64_t>(),
                p.at("start_rss_bytes").get<std::int64_t>());
    }
  }
  // Two bubble sizes give a fit; one lattice size does not.
  EXPECT_TRUE(j.at("exponents").at("bubble_per_step_vs_vertices").is_number());
  EXPECT_TRUE(j.at("exponents").at("lattice_per_step_vs_cells").is_null());
  EXPECT_TRUE(j.at("exponents").at("lattice_volume_correction_vs_cells").is_null());
  // Progress: a line before and after each size.
  EXPECT_NE(r.err.find("bench: lattice 1: 1 cell ..."), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bench: bubble 6: 218 vertices, "), std::string::npos) << r.err;
  EXPECT_EQ(leftovers(dir), 0);
}

TEST(BenchCli, ScalingPointPrintsOneJsonLine) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  const Output r = bench(dir, "--scaling-point bubble:3 --warmup 0 --steps 1");
  ASSERT_EQ(r.code, 0) << r.err;
  const json p = json::parse(r.out);
  EXPECT_EQ(p.at("series"), "bubble");
  EXPECT_EQ(p.at("vertices"), 56);
}

TEST(BenchCli, BadOptionsExitWith2AndNameTheOption) {
  plateau::testing::TempDir dir("plateau_bench_cli");
  const std::pair<const char*, const char*> cases[] = {
      {"--steps 0", "--steps"},
      {"--warmup -1", "--warmup"},
      {"--threads -1", "--threads"},
      {"--steps many", "--steps"},
      {"--scene no_such_scene", "no_such_scene"},
      {"--max-vertices 1000", "--max-vertices"},
      {"--max-cells 8", "--max-cells"},
      {"--scaling --scene cube_bubble", "--scene"},
      {"--scaling --max-vertices 0", "--max-vertices"},
      {"--scaling --max-cells -5", "--max-cells"},
      {"--scaling-point bubble:zero", "--scaling-point"},
      {"--sizes big", "--sizes"},
      {"--scaling --sizes research", "--sizes"},
      {"--no-such-option", "--no-such-option"},
  };
  for (const auto& [args, named] : cases) {
    const Output r = bench(dir, args);
    EXPECT_EQ(r.code, 2) << args << "\n" << r.err;
    EXPECT_NE(r.err.find(named), std::string::npos) << args << "\n" << r.err;
    EXPECT_TRUE(r.out.empty()) << args << "\n" << r.out;
  }
}

}  // namespace
}  // namespace plateau
