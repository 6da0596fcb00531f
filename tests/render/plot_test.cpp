#include "plateau/plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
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
  std::string error_reading() {
    try {
      read_stats_csv(dir_ / "stats.csv");
    } catch (const InputError& e) {
      return e.what();
    }
    return "(no error)";
  }
  fs::path dir_;
};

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

}  // namespace
}  // namespace plateau
