#include "plateau/plot.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <tuple>

#include "plateau/atomic_file.hpp"
#include "plateau/error.hpp"
#include "render/process.hpp"

namespace plateau {

namespace {

namespace fs = std::filesystem;

std::string_view trim(std::string_view s) {
  const auto first = s.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = s.find_last_not_of(" \t\r");
  return s.substr(first, last - first + 1);
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> out;
  while (true) {
    const auto comma = line.find(',');
    out.push_back(trim(line.substr(0, comma)));
    if (comma == std::string_view::npos) break;
    line.remove_prefix(comma + 1);
  }
  return out;
}

bool parse_double(std::string_view s, double* v) {
  if (s.empty()) return false;
  if (s.front() == '+') s.remove_prefix(1);
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), *v);
  return ec == std::errc() && ptr == s.data() + s.size();
}

// A single-quoted gnuplot string.
std::string quoted(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += '\'';
    out += c;
  }
  return out + "'";
}

std::string format_number(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "Inf" : "-Inf";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

bool all_positive(const StatsTable& t, std::size_t col) {
  bool any = false;
  for (const auto& row : t.rows) {
    if (std::isnan(row[col])) continue;
    if (!(row[col] > 0.0)) return false;
    any = true;
  }
  return any;
}


/// gnuplot on PATH and the PNG terminal it has ("pngcairo", else "png").
struct Gnuplot {
  std::string path;
  std::string png_terminal;
};

Gnuplot find_gnuplot() {
  const auto gnuplot = render_detail::find_executable("gnuplot");
  if (!gnuplot) {
    throw IoError(
        "gnuplot was not found on PATH: install it (e.g. `apt install gnuplot-nox`) to plot");
  }
  const bool cairo = render_detail::run_process({gnuplot->string(), "-e", "set terminal pngcairo"},
                                                nullptr, true) == 0;
  return {gnuplot->string(), cairo ? "pngcairo" : "png"};
}

/// The JSON document in `file` (`what` names it in the error when it cannot be opened).
nlohmann::json read_json_file(const fs::path& file, const std::string& what) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open " + what);
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(file.string() + ": not valid JSON: " + e.what());
  }
}

/// `dir` made absolute and created if needed.
fs::path plot_directory(const fs::path& dir) {
  const fs::path out = fs::absolute(dir);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw IoError(out.string() + ": cannot create the directory: " + ec.message());
  return out;
}

/// Runs `script` and returns the PNG and SVG of every stem, checking that gnuplot wrote them.
std::vector<fs::path> run_gnuplot(const Gnuplot& gnuplot, const fs::path& script, const fs::path& out_dir,
                                  const std::vector<std::string>& stems) {
  const int rc = render_detail::run_process({gnuplot.path, script.string()});
  if (rc != 0) {
    throw IoError(script.string() + ": gnuplot failed (exit status " + std::to_string(rc) + ")");
  }
  std::vector<fs::path> files;
  for (const std::string& stem : stems) {
    for (const char* ext : {".png", ".svg"}) {
      const fs::path f = out_dir / (stem + ext);
      if (!fs::exists(f)) throw IoError(f.string() + ": gnuplot did not write the plot");
      files.push_back(f);
    }
  }
  return files;
}

/// The PNG and SVG terminals of every plot, 960 × 640.
struct Terminal {
  std::string setting;
  std::string ext;
};
std::vector<Terminal> terminals(std::string_view png_terminal) {
  return {{std::string(png_terminal) + " size 960,640" + (png_terminal == "pngcairo" ? " font ',11'" : ""), ".png"},
          {"svg size 960,640 dynamic", ".svg"}};
}

}  // namespace

std::optional<std::size_t> StatsTable::column(std::string_view name) const {
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return i;
  }
  return std::nullopt;
}

StatsTable read_stats_csv(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file.string() + ": cannot open the statistics file");
  const std::string name = file.string();
  StatsTable t;
  std::string line;
  int line_no = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const auto fields = split_fields(line);
    const std::string where = name + ":" + std::to_string(line_no) + ": ";
    if (!have_header) {
      std::set<std::string> seen;
      for (std::string_view f : fields) {
        if (f.empty()) throw InputError(where + "empty column name in the header");
        if (!seen.insert(std::string(f)).second) {
          throw InputError(where + "column '" + std::string(f) + "' appears twice");
        }
        t.columns.emplace_back(f);
      }
      for (std::string_view req : kRequiredStatsColumns) {
        if (!t.column(req)) {
          throw InputError(where + "missing column '" + std::string(req) + "' in the header");
        }
      }
      have_header = true;
      continue;
    }
    if (fields.size() != t.columns.size()) {
      throw InputError(where + "expected " + std::to_string(t.columns.size()) +
                       " comma-separated fields, found " + std::to_string(fields.size()));
    }
    std::vector<double> row(fields.size());
    for (std::size_t i = 0; i < fields.size(); ++i) {
      if (!parse_double(fields[i], &row[i])) {
        throw InputError(where + "field '" + t.columns[i] + "' is not a number: '" +
                         std::string(fields[i]) + "'");
      }
    }
    t.rows.push_back(std::move(row));
  }
  if (!have_header) throw InputError(name + ":1: empty file (expected a header line)");
  if (t.rows.empty()) {
    throw InputError(name + ":" + std::to_string(line_no + 1) + ": no data lines after the header");
  }
  return t;
}

std::string gnuplot_script(const StatsTable& table, std::optional<double> analytic_area,
                           const fs::path& data_file, const fs::path& out_dir,
                           std::string_view png_terminal) {
  const auto col = [&](std::string_view n) { return std::to_string(*table.column(n) + 1); };
  const std::string data = quoted(data_file.string());
  const std::string time = col("time");
  std::vector<std::size_t> drift_cols;
  for (std::size_t i = 0; i < table.columns.size(); ++i) {
    if (table.columns[i].starts_with("volume_drift_")) drift_cols.push_back(i);
  }
  const bool ke_log = all_positive(table, *table.column("kinetic_energy"));

  std::ostringstream s;
  s << "# Plots of " << data_file.filename().string() << "; run with: gnuplot plots.gp\n";
  s << "set datafile missing 'NaN'\nset grid\nset key noenhanced\nset xlabel 'time'\n";
  // A little room above and below the curves, so that a reference line at an extreme shows.
  s << "set offsets 0, 0, graph 0.05, graph 0.05\n";
  for (const Terminal& term : terminals(png_terminal)) {
    const auto output = [&](const std::string& stem) {
      s << "set terminal " << term.setting << "\nset output "
        << quoted((out_dir / (stem + term.ext)).string()) << "\n";
    };
    output("area");
    s << "set title 'Total film area' noenhanced\nset ylabel 'area'\nunset logscale y\n";
    s << "plot " << data << " using " << time << ":" << col("total_area")
      << " with linespoints lw 2 pt 7 ps 0.5 title 'total area'";
    if (analytic_area) {
      s << ", " << format_number(*analytic_area)
        << " with lines dt 2 lw 2 lc rgb 'black' title 'analytic'";
    }
    s << "\n";

    output("volume_drift");
    s << "set title 'Relative volume drift per region' noenhanced\n"
         "set ylabel 'relative volume drift'\n";
    s << "plot ";
    if (drift_cols.empty()) {
      s << data << " using " << time << ":" << col("max_volume_drift")
        << " with lines lw 2 title 'max volume drift'";
    } else {
      for (std::size_t k = 0; k < drift_cols.size(); ++k) {
        const std::string label = table.columns[drift_cols[k]].substr(13);
        s << (k == 0 ? "" : ", ") << data << " using " << time << ":" << drift_cols[k] + 1
          << " with lines lw 2 title " << quoted("region " + label);
      }
    }
    s << "\n";

    output("plateau_angles");
    s << "set title 'Plateau angle RMS error' noenhanced\nset ylabel 'RMS error (degrees)'\n";
    s << "plot " << data << " using " << time << ":" << col("triple_angle_rms_deg")
      << " with lines lw 2 title 'triple lines (120 deg)', " << data << " using " << time << ":"
      << col("quad_angle_rms_deg") << " with lines lw 2 title 'vertices (109.47 deg)'\n";

    output("kinetic_energy");
    s << "set title 'Kinetic energy' noenhanced\nset ylabel 'kinetic energy'\n";
    s << (ke_log ? "set logscale y\n" : "unset logscale y\n");
    s << "plot " << data << " using " << time << ":" << col("kinetic_energy")
      << " with lines lw 2 title 'kinetic energy'\nunset logscale y\n";
  }
  s << "unset output\n";
  return s.str();
}

std::vector<fs::path> write_plots(const fs::path& run_dir, const fs::path& out_dir_arg) {
  const StatsTable table = read_stats_csv(run_dir / "stats.csv");
  std::optional<double> analytic;
  const fs::path summary = run_dir / "summary.json";
  if (fs::exists(summary)) {
    const nlohmann::json j = read_json_file(summary, "the run summary");
    if (j.is_object() && j.contains("analytic")) {
      const auto& a = j["analytic"];
      if (!a.is_object()) throw InputError(summary.string() + ": analytic: expected an object");
      if (a.contains("total_area")) {
        if (!a["total_area"].is_number()) {
          throw InputError(summary.string() + ": analytic.total_area: expected a number");
        }
        analytic = a["total_area"].get<double>();
      }
    }
  }
  const Gnuplot gnuplot = find_gnuplot();
  const fs::path out_dir = plot_directory(out_dir_arg.empty() ? run_dir / "plots" : out_dir_arg);

  std::string data;
  for (const auto& row : table.rows) {
    for (std::size_t i = 0; i < row.size(); ++i) {
      if (i > 0) data += ' ';
      data += format_number(row[i]);
    }
    data += '\n';
  }
  const fs::path data_file = out_dir / "stats.dat";
  const fs::path script_file = out_dir / "plots.gp";
  write_file_atomic(data_file, data);
  write_file_atomic(script_file, gnuplot_script(table, analytic, data_file, out_dir, gnuplot.png_terminal));
  return run_gnuplot(gnuplot, script_file, out_dir, {"area", "volume_drift", "plateau_angles", "kinetic_energy"});
}

ScalingData read_scaling_json(const fs::path& file) {
  const nlohmann::json j = read_json_file(file, "the scaling results");
  const std::string name = file.string();
  if (!j.is_object()) throw InputError(name + ": expected the object `plateau bench --scaling --json` prints");
  ScalingData out;
  for (const auto& [key, x_key, series] : {std::tuple{"bubble", "vertices", &out.bubble},
                                           std::tuple{"lattice", "cells", &out.lattice}}) {
    if (!j.contains(key)) continue;
    if (!j[key].is_array()) throw InputError(name + ": " + key + ": expected a list of measured sizes");
    for (std::size_t i = 0; i < j[key].size(); ++i) {
      const nlohmann::json& p = j[key][i];
      const std::string where = name + ": " + key + "[" + std::to_string(i) + "]";
      if (!p.is_object()) throw InputError(where + ": expected an object");
      if (p.contains("error")) continue;  // a size that failed: nothing to plot
      const auto number = [&](const nlohmann::json& o, const char* field, const std::string& at) {
        if (!o.contains(field) || !o[field].is_number()) throw InputError(at + "." + field + ": expected a number");
        return o[field].get<double>();
      };
      if (!p.contains("timing_ms") || !p["timing_ms"].is_object()) {
        throw InputError(where + ".timing_ms: expected an object");
      }
      const nlohmann::json& t = p["timing_ms"];
      const std::string at = where + ".timing_ms";
      ScalingSample s;
      s.size = number(p, x_key, where);
      s.timing_ms.per_step = number(t, "per_step", at);
      s.timing_ms.area_gradient = number(t, "area_gradient", at);
      s.timing_ms.volume_correction = number(t, "volume_correction", at);
      s.timing_ms.tracker = number(t, "tracker", at);
      s.timing_ms.other = number(t, "other", at);
      series->push_back(s);
    }
  }
  if (out.bubble.empty() && out.lattice.empty()) throw InputError(name + ": no measured size to plot");
  return out;
}

std::string scaling_gnuplot_script(const ScalingData& data, const fs::path& out_dir, std::string_view png_terminal) {
  std::ostringstream s;
  s << "# Time per step against size; run with: gnuplot scaling.gp\n";
  s << "set grid\nset key top left noenhanced\nset logscale xy\nset format y '%g'\n";
  // A series' points inline, one line per size: size and the five timings.
  const auto block = [&](const std::vector<ScalingSample>& series) {
    std::string b;
    for (const ScalingSample& p : series) {
      const RunTimings& t = p.timing_ms;
      for (double v : {p.size, t.per_step, t.area_gradient, t.volume_correction, t.tracker, t.other}) {
        b += format_number(v) + ' ';
      }
      b += '\n';
    }
    return b + "e\n";
  };
  // The linear reference goes through the series' first point.
  const auto linear = [](const std::vector<ScalingSample>& series) {
    return format_number(series.front().timing_ms.per_step / series.front().size) + " * x";
  };
  for (const Terminal& term : terminals(png_terminal)) {
    const auto output = [&](const std::string& stem) {
      s << "set terminal " << term.setting << "\nset output " << quoted((out_dir / (stem + term.ext)).string()) << "\n";
    };
    if (!data.bubble.empty()) {
      output("scaling_vertices");
      s << "set title 'One bubble: time per step against vertices' noenhanced\n"
           "set xlabel 'vertices'\nset ylabel 'milliseconds per step'\n";
      s << "plot '-' using 1:2 with linespoints lw 2 pt 7 title 'per step', "
           "'-' using 1:3 with linespoints lw 1 pt 5 title 'area gradient', "
           "'-' using 1:4 with linespoints lw 1 pt 5 title 'volume correction', "
           "'-' using 1:5 with linespoints lw 1 pt 5 title 'tracker', "
           "'-' using 1:6 with linespoints lw 1 pt 5 title 'other', "
        << linear(data.bubble) << " with lines dt 2 lc rgb 'black' title 'linear'\n";
      for (int k = 0; k < 5; ++k) s << block(data.bubble);
    }
    if (!data.lattice.empty()) {
      output("scaling_regions");
      s << "set title 'Lattice of cubic cells: time per step against regions' noenhanced\n"
           "set xlabel 'cells (closed regions)'\nset ylabel 'milliseconds per step'\n";
      s << "plot '-' using 1:2 with linespoints lw 2 pt 7 title 'per step', "
           "'-' using 1:4 with linespoints lw 1 pt 5 title 'volume correction', "
           "'-' using 1:5 with linespoints lw 1 pt 5 title 'tracker', "
           "'-' using 1:6 with linespoints lw 1 pt 5 title 'other', "
        << linear(data.lattice) << " with lines dt 2 lc rgb 'black' title 'linear'\n";
      for (int k = 0; k < 4; ++k) s << block(data.lattice);
    }
  }
  s << "unset output\n";
  return s.str();
}

std::vector<fs::path> write_scaling_plots(const fs::path& json_file, const fs::path& out_dir_arg) {
  const ScalingData data = read_scaling_json(json_file);
  const Gnuplot gnuplot = find_gnuplot();
  const fs::path out_dir = plot_directory(out_dir_arg.empty() ? fs::absolute(json_file).parent_path() : out_dir_arg);
  const fs::path script_file = out_dir / "scaling.gp";
  write_file_atomic(script_file, scaling_gnuplot_script(data, out_dir, gnuplot.png_terminal));
  std::vector<std::string> stems;
  if (!data.bubble.empty()) stems.push_back("scaling_vertices");
  if (!data.lattice.empty()) stems.push_back("scaling_regions");
  return run_gnuplot(gnuplot, script_file, out_dir, stems);
}

}  // namespace plateau
