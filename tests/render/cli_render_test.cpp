// End-to-end checks of `plateau render` and `plateau plot` through the built binary.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "plateau/io.hpp"
#include "render/double_bubble.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

struct Result {
  int code = -1;
  std::string output;
};

Result run_cli(const std::string& args, const fs::path& log) {
  const std::string cmd =
      std::string("'") + PLATEAU_CLI_PATH + "' " + args + " > '" + log.string() + "' 2>&1";
  const int status = std::system(cmd.c_str());
  Result r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream in(log);
  std::stringstream ss;
  ss << in.rdbuf();
  r.output = ss.str();
  return r;
}

class CliRenderTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("plateau_cli_render_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(CliRenderTest, RendersOneMeshBesideIt) {
  write_ply(dir_ / "bubble.ply", render_test::double_bubble(1.0, 16, 6, 3), PlyFormat::Ascii);
  const Result r = run_cli(
      "render '" + (dir_ / "bubble.ply").string() + "' --width 32 --height 24 --spp 2 --threads 1",
      dir_ / "log.txt");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "bubble.png")) << r.output;
}

TEST_F(CliRenderTest, RendersARunDirectoryAndAMovie) {
  fs::create_directories(dir_ / "frames");
  for (int i = 0; i < 3; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%05d.ply", i * 10);
    write_ply(dir_ / "frames" / name,
              render_test::double_bubble(1.0, 16, 6, 3, Vec3(0.1 * i, 0.0, 0.0)));
  }
  std::ofstream(dir_ / "scene.json") << R"({"render": {"width": 32, "height": 24, "spp": 2}})";
  const Result r = run_cli(
      "render '" + dir_.string() + "' --movie '" + (dir_ / "movie.mp4").string() + "' --fps 10",
      dir_ / "log.txt");
  EXPECT_EQ(r.code, 0) << r.output;
  for (const char* f : {"frame_00000.png", "frame_00010.png", "frame_00020.png"}) {
    EXPECT_TRUE(fs::exists(dir_ / "render" / f)) << f << "\n" << r.output;
  }
  EXPECT_TRUE(fs::exists(dir_ / "movie.mp4")) << r.output;
  EXPECT_GT(fs::file_size(dir_ / "movie.mp4"), 100u);
}

TEST_F(CliRenderTest, BadInputExitsWithStatus2) {
  Result r = run_cli("render '" + (dir_ / "missing.ply").string() + "'", dir_ / "log.txt");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("no such mesh file or run directory"), std::string::npos) << r.output;

  r = run_cli("render '" + dir_.string() + "'", dir_ / "log.txt");  // no frames/
  EXPECT_EQ(r.code, 2) << r.output;

  fs::create_directories(dir_ / "frames");
  write_ply(dir_ / "frames" / "frame_00000.ply", render_test::double_bubble(1.0, 8, 3, 2));
  std::ofstream(dir_ / "scene.json") << R"({"render": {"camera": {"fov": 500}}})";
  r = run_cli("render '" + dir_.string() + "'", dir_ / "log.txt");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("render.camera.fov: expected a number in (0, 180)"), std::string::npos)
      << r.output;

  r = run_cli("render '" + (dir_ / "frames" / "frame_00000.ply").string() + "' --spp 0",
              dir_ / "log.txt");
  EXPECT_EQ(r.code, 2) << r.output;
}

TEST_F(CliRenderTest, PlotReportsTheBadLine) {
  std::ofstream(dir_ / "stats.csv")
      << "step,time,vertices,faces,total_area,max_volume_drift,triple_angle_rms_deg,"
         "quad_angle_rms_deg,kinetic_energy,step_ms\n0,0,1,1,1,0,0,0,0,0\n1,x,1,1,1,0,0,0,0,0\n";
  const Result r = run_cli("plot '" + dir_.string() + "'", dir_ / "log.txt");
  EXPECT_EQ(r.code, 2) << r.output;
  EXPECT_NE(r.output.find("stats.csv:3: field 'time' is not a number"), std::string::npos)
      << r.output;
}

TEST_F(CliRenderTest, PlotsTheScalingBenchmark) {
  // The --json output of a small scaling run, plotted against vertices and against regions.
  const fs::path json = dir_ / "scaling.json";
  const std::string bench = std::string("'") + PLATEAU_CLI_PATH +
                            "' bench --scaling --max-vertices 1100 --max-cells 8 --warmup 0 --steps 1 --threads 1 "
                            "--json > '" + json.string() + "' 2> '" + (dir_ / "bench.txt").string() + "'";
  ASSERT_EQ(std::system(bench.c_str()), 0);
  Result r;
  r = run_cli("plot --scaling '" + json.string() + "' --out '" + (dir_ / "plots").string() + "'", dir_ / "log.txt");
  EXPECT_EQ(r.code, 0) << r.output;
  for (const char* f : {"scaling_vertices.png", "scaling_vertices.svg", "scaling_regions.png", "scaling_regions.svg"}) {
    EXPECT_TRUE(fs::exists(dir_ / "plots" / f)) << f << "\n" << r.output;
  }
  // A run directory and --scaling together, or neither, is a usage error.
  EXPECT_EQ(run_cli("plot", dir_ / "log.txt").code, 2);
  EXPECT_EQ(run_cli("plot '" + dir_.string() + "' --scaling '" + json.string() + "'", dir_ / "log.txt").code, 2);
}

}  // namespace
}  // namespace plateau
