// Plots of a run's statistics (DIR/stats.csv, DIR/summary.json) and of the scaling benchmark
// drawn with gnuplot.
#pragma once

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "plateau/run.hpp"

namespace plateau {

/// The numeric table of a stats.csv file.
struct StatsTable {
  std::vector<std::string> columns;
  /// One row per data line, each with columns.size() values (NaN where the file says nan).
  std::vector<std::vector<double>> rows;

  /// Position of the column called `name`, if present.
  [[nodiscard]] std::optional<std::size_t> column(std::string_view name) const;
};

/// The columns every stats.csv must have.
inline constexpr std::string_view kRequiredStatsColumns[] = {"step",
                                                             "time",
                                                             "vertices",
                                                             "faces",
                                                             "total_area",
                                                             "max_volume_drift",
                                                             "triple_angle_rms_deg",
                                                             "quad_angle_rms_deg",
                                                             "kinetic_energy",
                                                             "step_ms"};

/// Reads a comma-separated stats file: a header line of column names, then one line of numbers
/// per output step (blank lines are skipped). Throws InputError `<file>:<line>: <problem>` for a
/// missing file, a missing required column, a repeated column name, a line with the wrong number
/// of fields, a field that is not a number, or a file without data lines.
StatsTable read_stats_csv(const std::filesystem::path& file);

/// The gnuplot script drawing `table` from `data_file` (whitespace-separated, the table's
/// columns in order) into `out_dir`: area.{png,svg} (total area, with `analytic_area` dashed when
/// given), volume_drift.{png,svg} (each `volume_drift_<label>` column, or max_volume_drift when
/// there are none), plateau_angles.{png,svg} (triple and quadruple angle RMS errors, degrees) and
/// kinetic_energy.{png,svg}, all against time. `png_terminal` is "pngcairo" or "png".
std::string gnuplot_script(const StatsTable& table, std::optional<double> analytic_area,
                           const std::filesystem::path& data_file,
                           const std::filesystem::path& out_dir, std::string_view png_terminal);

/// Reads `run_dir`/stats.csv and, if present, `run_dir`/summary.json (`analytic.total_area`),
/// writes the data file and script beside the plots in `out_dir` (created if needed; default
/// `run_dir`/plots) and runs gnuplot. Returns the plot files written. Throws InputError for a
/// malformed stats.csv or summary.json and IoError if gnuplot is not on PATH or fails.
std::vector<std::filesystem::path> write_plots(const std::filesystem::path& run_dir,
                                               const std::filesystem::path& out_dir = {});

/// One measured size of a `plateau bench --scaling` series: its size (vertices for the bubble,
/// cells for the lattice) and median milliseconds per step, whole and by part.
struct ScalingSample {
  double size = 0;
  RunTimings timing_ms;
};

struct ScalingData {
  std::vector<ScalingSample> bubble;
  std::vector<ScalingSample> lattice;
};

/// Reads the output of `plateau bench --scaling --json`; sizes that failed (an "error" key) are
/// left out. Throws InputError `<file>: <where>: <problem>` (e.g. `lattice[1].timing_ms.tracker:
/// expected a number`) for a missing or malformed file, or one with nothing to plot.
ScalingData read_scaling_json(const std::filesystem::path& file);

/// The gnuplot script (data inline) drawing, on log-log axes with a dashed linear reference
/// through the first point, milliseconds per step and its parts against vertices
/// (scaling_vertices.{png,svg}, bubble series) and against cells (scaling_regions.{png,svg},
/// lattice series) into `out_dir`; a plot is left out when its series is empty.
std::string scaling_gnuplot_script(const ScalingData& data, const std::filesystem::path& out_dir,
                                   std::string_view png_terminal);

/// Reads `json_file`, writes scaling.gp and the plots into `out_dir` (created if needed; default
/// the directory of `json_file`) and runs gnuplot. Returns the plot files written. Throws as
/// read_scaling_json and write_plots do.
std::vector<std::filesystem::path> write_scaling_plots(const std::filesystem::path& json_file,
                                                       const std::filesystem::path& out_dir = {});

}  // namespace plateau
