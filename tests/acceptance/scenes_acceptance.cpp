// Acceptance runs of the shipped fixed-topology scenes through the command line, with the
// mesh validated (exact no-crossing test included) after every step; numbers read from
// summary.json as a user would.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>

#include <nlohmann/json.hpp>

#include "acceptance/run_scene.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using acceptance::out_root;
using acceptance::run_scene;

namespace {

double sphere_area(double v) { return std::cbrt(36 * std::numbers::pi * v * v); }

}  // namespace

TEST(Acceptance, CubeBubbleBecomesASphere) {
  const json s = run_scene("cube_bubble");
  const double v = s["region_volumes"]["1"].get<double>();
  EXPECT_NEAR(s["total_area"].get<double>(), sphere_area(v), 1e-3 * sphere_area(v));
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-4);
}

TEST(Acceptance, DoubleBubbleReachesTheStandardArea) {
  const json s = run_scene("double_bubble");
  EXPECT_NEAR(s["total_area"].get<double>(), 14.8024, 1e-3 * 14.8024);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-4);
  EXPECT_EQ(s["max_faces_per_edge"].get<int>(), 3);
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 1.0);
}

TEST(Acceptance, CatenoidArea) {
  const json s = run_scene("catenoid");
  const double a = 0.39565, b = 0.28;
  const double exact = std::numbers::pi * a * a * (std::sinh(2 * b / a) + 2 * b / a);
  EXPECT_NEAR(exact, 1.64896, 1e-5);
  EXPECT_NEAR(s["total_area"].get<double>(), exact, 2e-3 * exact);
}

TEST(Acceptance, CubeFrameMeetsPlateausLaws) {
  const json s = run_scene("cube_frame");
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-4);
  EXPECT_EQ(s["quad_junction_vertices"].get<int>(), 8);
  // The paper's figures for this scene (Table 2): 0.60° and 0.67°.
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 0.6);
  EXPECT_LE(s["quad_angle_rms_deg"].get<double>(), 0.67);
  EXPECT_TRUE(s["intersection_free"].get<bool>());
}

TEST(Acceptance, VolumeControlMeetsTheNewTargets) {
  const json s = run_scene("volume_control");
  const double v1 = s["region_volumes"]["1"].get<double>();
  const double v2 = s["region_volumes"]["2"].get<double>();
  EXPECT_NEAR(v1, 1.3 * 2.0612, 1e-4 * 1.3 * 2.0612);
  EXPECT_NEAR(v2, 0.7 * 2.0612, 1e-4 * 0.7 * 2.0612);
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 1.5);
  EXPECT_FALSE(s.contains("analytic"));  // the equal-volume steady state no longer applies
}

TEST(Acceptance, ConvergedDoubleBubbleFromAFileStaysOne) {
  const json first = run_scene("double_bubble");
  const fs::path frames = out_root() / "double_bubble" / "frames";
  fs::path last;
  for (const auto& e : fs::directory_iterator(frames)) {
    if (last.empty() || e.path() > last) last = e.path();
  }
  ASSERT_FALSE(last.empty());
  const fs::path scene = out_root() / "converged.json";
  std::ofstream(scene) << json{{"mesh", {{"file", last.string()}}},
                               {"flow", {{"dt", 0.03}, {"damping", 0.8}}},
                               {"steps", 60},
                               {"output", {{"every", 30}}}}
                              .dump();
  const json again = run_scene(scene.string());
  const double a0 = first["total_area"].get<double>();
  EXPECT_NEAR(again["total_area"].get<double>(), a0, 5e-4 * a0);
  EXPECT_LE(again["max_volume_drift"].get<double>(), 1e-4);
}

TEST(Acceptance, TwistedWireFilmRelaxesToAMinimalSurface) {
  const json s = run_scene("twisted_wire");
  // The cone the film starts as has area 3.7054; the saddle-shaped minimal surface spanning the
  // same 96-segment wire has 3.59690 (the same value is reached from a saddle-shaped start).
  EXPECT_NEAR(s["total_area"].get<double>(), 3.59690, 2e-4 * 3.59690);
  EXPECT_LT(s["kinetic_energy"].get<double>(), 1e-6);
  EXPECT_EQ(s["max_faces_per_edge"].get<int>(), 2);
}
