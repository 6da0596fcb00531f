// Running a scene through the command line for the acceptance tests, as a user would: with every
// step validated (exact no-crossing test included), then reading summary.json and stats.csv.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace acceptance {

/// Removes this process's run directory at exit, unless a test failed or PLATEAU_KEEP_TEST_OUTPUT
/// is set (then it says where the runs are).
inline void remove_out_root_at_exit();

/// A fresh directory for this test process's runs, removed when the process exits (see
/// remove_out_root_at_exit()).
inline std::filesystem::path out_root() {
  static const std::filesystem::path root = [] {
    std::filesystem::path p =
        std::filesystem::temp_directory_path() / ("plateau_acceptance_" + std::to_string(::getpid()));
    std::filesystem::create_directories(p);
    return p;
  }();
  // Registered once the path is made (so it runs before the path goes) and after the test
  // framework's own statics (so they are still there).
  static const bool registered = std::atexit(remove_out_root_at_exit) == 0;
  (void)registered;
  return root;
}

inline void remove_out_root_at_exit() {
  const std::filesystem::path root = out_root();
  const bool failed = ::testing::UnitTest::GetInstance()->Failed();
  if (failed || std::getenv("PLATEAU_KEEP_TEST_OUTPUT") != nullptr) {
    std::fprintf(stderr, "acceptance runs kept in %s\n", root.c_str());
    return;
  }
  std::error_code ec;
  std::filesystem::remove_all(root, ec);
}

/// Output directory of run_scene(scene).
inline std::filesystem::path out_dir(const std::string& scene) {
  return out_root() / std::filesystem::path(scene).stem();
}

/// Runs `scene` with --check (plus `extra` options) and returns its summary; the run must
/// complete with an intersection-free mesh.
inline nlohmann::json run_scene(const std::string& scene, const std::string& extra = "") {
  const std::filesystem::path out = out_dir(scene);
  const std::string cmd = std::string(PLATEAU_CLI_PATH) + " run " + scene + " --out " + out.string() +
                          " --check --quiet " + extra;
  const int rc = std::system(cmd.c_str());
  EXPECT_EQ(rc, 0) << cmd;
  std::ifstream in(out / "summary.json");
  EXPECT_TRUE(in.good()) << "no summary for " << scene;
  nlohmann::json j;
  in >> j;
  EXPECT_EQ(j.at("status"), "completed");
  EXPECT_TRUE(j.at("intersection_free").get<bool>());
  return j;
}

/// The rows of a run's stats.csv, each as column name → value.
inline std::vector<std::map<std::string, double>> stats_rows(const std::filesystem::path& out) {
  std::ifstream in(out / "stats.csv");
  std::string line;
  std::getline(in, line);
  std::vector<std::string> names;
  {
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ',')) names.push_back(cell);
  }
  std::vector<std::map<std::string, double>> rows;
  while (std::getline(in, line)) {
    std::stringstream ss(line);
    std::string cell;
    std::map<std::string, double> row;
    for (std::size_t k = 0; k < names.size() && std::getline(ss, cell, ','); ++k) row[names[k]] = std::strtod(cell.c_str(), nullptr);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace acceptance
