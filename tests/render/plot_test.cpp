#include "plateau/plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "plateau/error.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

const char* const kHeader =
    "step,time,vertices,faces,total_area,max_volume_drift,triple_angle_rms_deg,"
    "quad_angle_rms_deg,kinetic_energy,step_ms,volume_drift_1,volume_drift_2\n";

class PlotTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("plateau_plot_test_" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  void write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
  }
  /// The InputError message of reading `file` with `read` (read_stats_csv or read_scaling_json).
  template <class Read>
  std::string error_of(Read read, const char* file) {
    try {
      read(dir_ / file);
    } catch (const InputError& e) {
      return e.what();
    }
    return "(no error)";
  }
  std::string error_reading() { return error_of(read_stats_csv, "stats.csv"); }
  std::string error_reading_scaling() { return error_of(read_scaling_json, "scaling.json"); }
  fs::path dir_;
};

/// The reference slope as the script writes it (shortest round-trip form, %.17g).
std::string format_reference(double slope) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", slope);
  return std::string(buf) + " * x";
}

std::string good_csv() {
  std::string s = kHeader;
  for (int i = 0; i < 5; ++i) {
    s += std::to_string(i * 10) + "," + std::to_string(i * 0.1) + ",100,196," +
         std::to_string(10.0 - i * 0.2) + ",1e-6,2.5,nan,1e-3," + "12.5,1e-7,-2e-7\n";
  }
  return s;
}

TEST_F(PlotTest, ReadsTheTable) {
  write("stats.csv", good_csv() + "\n");
  const StatsTable t = read_stats_csv(dir_ / "stats.csv");
  ASSERT_EQ(t.columns.size(), 12u);
  ASSERT_EQ(t.rows.size(), 5u);
  EXPECT_EQ(*t.column("total_area"), 4u);
  EXPECT_DOUBLE_EQ(t.rows[2][4], 9.6);
  EXPECT_TRUE(std::isnan(t.rows[0][7]));
  EXPECT_FALSE(t.column("nope").has_value());
}

TEST_F(PlotTest, MalformedCsvNamesTheLine) {
  const std::string file = (dir_ / "stats.csv").string();
  write("stats.csv", std::string(kHeader) + "0,0,1,1,1,0,0,0,0,0,0,0\n0,0.1,1,1,1,0,0,0,0\n");
  EXPECT_EQ(error_reading(), file + ":3: expected 12 comma-separated fields, found 9");
  write("stats.csv", std::string(kHeader) + "0,0,1,1,abc,0,0,0,0,0,0,0\n");
  EXPECT_EQ(error_reading(), file + ":2: field 'total_area' is not a number: 'abc'");
  write("stats.csv", "step,time,faces\n0,0,1\n");
  EXPECT_EQ(error_reading(), file + ":1: missing column 'vertices' in the header");
  write("stats.csv", kHeader);
  EXPECT_EQ(error_reading(), file + ":2: no data lines after the header");
  fs::remove(dir_ / "stats.csv");
  EXPECT_EQ(error_reading(), file + ": cannot open the statistics file");
}

TEST_F(PlotTest, ScriptDrawsRegionsAndTheAnalyticArea) {
  write("stats.csv", good_csv());
  const StatsTable t = read_stats_csv(dir_ / "stats.csv");
  const std::string s = gnuplot_script(t, 9.5, "/d/stats.dat", "/d/plots", "pngcairo");
  EXPECT_NE(s.find("set terminal pngcairo"), std::string::npos);
  EXPECT_NE(s.find("set terminal svg"), std::string::npos);
  EXPECT_NE(s.find("9.5 with lines dt 2"), std::string::npos);  // dashed analytic line
  EXPECT_NE(s.find("using 2:11 with lines lw 2 title 'region 1'"), std::string::npos);
  EXPECT_NE(s.find("using 2:12 with lines lw 2 title 'region 2'"), std::string::npos);
  EXPECT_NE(s.find("'/d/plots/kinetic_energy.svg'"), std::string::npos);
  EXPECT_NE(s.find("set logscale y"), std::string::npos);
  const std::string no_analytic = gnuplot_script(t, std::nullopt, "/d/stats.dat", "/d", "png");
  EXPECT_EQ(no_analytic.find("analytic"), std::string::npos);
}

TEST_F(PlotTest, WritesPngAndSvgPlots) {
  write("stats.csv", good_csv());
  write("summary.json", R"({"analytic": {"total_area": 9.5}})");
  const auto files = write_plots(dir_);
  ASSERT_EQ(files.size(), 8u);
  for (const auto& f : files) {
    EXPECT_TRUE(fs::exists(f)) << f;
    EXPECT_GT(fs::file_size(f), 500u) << f;
    EXPECT_EQ(f.parent_path(), fs::absolute(dir_ / "plots"));
  }
  const fs::path other = dir_ / "elsewhere";
  EXPECT_EQ(write_plots(dir_, other).front().parent_path(), fs::absolute(other));
}

TEST_F(PlotTest, BadSummaryAndMissingGnuplot) {
  write("stats.csv", good_csv());
  write("summary.json", R"({"analytic": {"total_area": "big"}})");
  EXPECT_THROW(write_plots(dir_), InputError);
  write("summary.json", "{");
  EXPECT_THROW(write_plots(dir_), InputError);
  fs::remove(dir_ / "summary.json");
  const std::string saved = std::getenv("PATH") ? std::getenv("PATH") : "";
  ::setenv("PATH", "/nonexistent", 1);
  try {
    write_plots(dir_);
    ADD_FAILURE() << "expected an IoError";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find("gnuplot was not found"), std::string::npos);
  }
  ::setenv("PATH", saved.c_str(), 1);
}

/// A `plateau bench --scaling --json` result: two bubble sizes and two lattices, one failed.
const char* const kScaling = R"({
  "bubble": [
    {"series": "bubble", "size": 13, "vertices": 1016, "faces": 2028, "regions": 2, "steps": 3,
     "timing_ms": {"area_gradient": 0.2, "volume_correction": 0.5, "tracker": 3.0, "other": 2.0, "per_step": 5.7}},
    {"series": "bubble", "size": 41, "vertices": 10088, "faces": 20172, "regions": 2, "steps": 3,
     "timing_ms": {"area_gradient": 2.5, "volume_correction": 6.0, "tracker": 28.0, "other": 20.0, "per_step": 56.5}}
  ],
  "lattice": [
    {"series": "lattice", "size": 2, "cells": 8, "vertices": 513, "faces": 1152, "regions": 9, "steps": 3,
     "timing_ms": {"area_gradient": 0.1, "volume_correction": 0.8, "tracker": 4.0, "other": 3.0, "per_step": 8.0}},
    {"series": "lattice", "size": 3, "cells": 27, "error": "the flow has become unstable"}
  ],
  "exponents": {"bubble_per_step_vs_vertices": 1.0}
})";

TEST_F(PlotTest, ReadsScalingResults) {
  write("scaling.json", kScaling);
  const ScalingData d = read_scaling_json(dir_ / "scaling.json");
  ASSERT_EQ(d.bubble.size(), 2u);
  ASSERT_EQ(d.lattice.size(), 1u);  // the failed size is left out
  EXPECT_EQ(d.bubble[1].size, 10088);
  EXPECT_EQ(d.bubble[1].timing_ms.per_step, 56.5);
  EXPECT_EQ(d.bubble[1].timing_ms.tracker, 28.0);
  EXPECT_EQ(d.lattice[0].size, 8);  // cells, not the cells per side
  EXPECT_EQ(d.lattice[0].timing_ms.volume_correction, 0.8);
}

TEST_F(PlotTest, MalformedScalingResultsNameThePlace) {
  const std::string file = (dir_ / "scaling.json").string();
  const auto error = [&](const std::string& text) {
    write("scaling.json", text);
    return error_reading_scaling();
  };
  EXPECT_EQ(error(R"({"bubble": [{"vertices": 5, "timing_ms": {"per_step": 1, "area_gradient": 0,
    "volume_correction": 0, "tracker": "slow", "other": 0}}]})"),
            file + ": bubble[0].timing_ms.tracker: expected a number");
  EXPECT_EQ(error(R"({"lattice": [{"timing_ms": {}}]})"), file + ": lattice[0].cells: expected a number");
  EXPECT_EQ(error(R"({"lattice": [{"cells": 8}]})"), file + ": lattice[0].timing_ms: expected an object");
  EXPECT_EQ(error(R"({"bubble": 3})"), file + ": bubble: expected a list of measured sizes");
  EXPECT_EQ(error(R"({"bubble": []})"), file + ": no measured size to plot");
  EXPECT_EQ(error("[1, 2]"), file + ": expected the object `plateau bench --scaling --json` prints");
  EXPECT_NE(error("{").find(file + ": not valid JSON"), std::string::npos);
  fs::remove(dir_ / "scaling.json");
  EXPECT_EQ(error_reading_scaling(), file + ": cannot open the scaling results");
}

TEST_F(PlotTest, ScalingScriptDrawsBothSeriesWithALinearReference) {
  write("scaling.json", kScaling);
  const ScalingData d = read_scaling_json(dir_ / "scaling.json");
  const std::string s = scaling_gnuplot_script(d, "/d", "png");
  EXPECT_NE(s.find("set logscale xy"), std::string::npos);
  EXPECT_NE(s.find("'/d/scaling_vertices.png'"), std::string::npos);
  EXPECT_NE(s.find("'/d/scaling_regions.svg'"), std::string::npos);
  // The reference has the first point's time per unit size: 5.7 ms / 1016 vertices, 8 ms / 8 cells.
  EXPECT_NE(s.find(format_reference(5.7 / 1016)), std::string::npos);
  EXPECT_NE(s.find("1 * x with lines dt 2"), std::string::npos);
  // Inline data: one line per size, then the end mark, once per curve (5 bubble, 4 lattice).
  EXPECT_NE(s.find("10088 56.5 2.5 6 28 20 \ne\n"), std::string::npos);
  std::size_t ends = 0;
  for (std::size_t at = s.find("\ne\n"); at != std::string::npos; at = s.find("\ne\n", at + 1)) ++ends;
  EXPECT_EQ(ends, 2u * (5 + 4));  // PNG and SVG
  ScalingData bubble_only = d;
  bubble_only.lattice.clear();
  EXPECT_EQ(scaling_gnuplot_script(bubble_only, "/d", "png").find("scaling_regions"), std::string::npos);
}

TEST_F(PlotTest, WritesScalingPlots) {
  write("scaling.json", kScaling);
  const auto files = write_scaling_plots(dir_ / "scaling.json");
  ASSERT_EQ(files.size(), 4u);
  for (const auto& f : files) {
    EXPECT_TRUE(fs::exists(f)) << f;
    EXPECT_GT(fs::file_size(f), 500u) << f;
    EXPECT_EQ(f.parent_path(), fs::absolute(dir_));
  }
  EXPECT_EQ(files[0].filename(), "scaling_vertices.png");
  EXPECT_EQ(files[2].filename(), "scaling_regions.png");
}

}  // namespace
}  // namespace plateau
