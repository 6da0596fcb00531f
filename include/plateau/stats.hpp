// Measurements of a mesh (area, volumes and drift, junctions, Plateau angles, energy), the
// stats.csv table of a run, and the `plateau ...` comment lines that let a frame file be measured
// again with the same numbers.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "plateau/geometry.hpp"
#include "plateau/tracker.hpp"
#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;

/// What one measurement of a mesh reports.
struct MeshMeasure {
  Index vertices = 0;
  Index faces = 0;
  double total_area = 0;
  /// Volume of every closed region, by label (open regions have no meaningful volume).
  std::map<Label, double> volumes;
  /// Target volume of every closed region with a set target.
  std::map<Label, double> targets;
  /// Signed relative drift (V - target) / target of every closed region with a set target.
  std::map<Label, double> drift;
  /// max over closed regions of |V - target| / |target| (0 without targets).
  double max_volume_drift = 0;
  JunctionCounts junctions;
  double triple_angle_rms_deg = 0;
  double triple_angle_max_deg = 0;
  double quad_angle_rms_deg = 0;
  double quad_angle_max_deg = 0;
  double kinetic_energy = 0;
};

/// Measures `mesh` (angles skip constrained vertices, as at wires Plateau's laws do not hold).
MeshMeasure measure_mesh(const FoamMesh& mesh);

/// Writes the keys that summary.json and `plateau measure --json` share: volumes by label
/// (`region_volumes`, `region_target_volumes`), `max_volume_drift`, junction counts, Plateau
/// angle RMS and maxima, and `kinetic_energy`.
void add_measure_keys(nlohmann::json& j, const MeshMeasure& m);

/// Exact check that no two live triangles of `mesh` intersect (see find_intersecting_pairs).
bool intersection_free(const FoamMesh& mesh);

/// The shortest decimal text that reads back to the same double ("nan", "inf", "-inf" otherwise).
std::string format_double(double x);

// ---- frame comments ------------------------------------------------------------------------
/// Where a frame stands in its run, as recorded in its comments.
struct FrameInfo {
  std::optional<std::int64_t> step;
  std::optional<double> time;
  std::string scene;
  bool has_regions = false;  ///< the comments described the region table
};

/// Comment lines for a frame: `plateau scene NAME`, `plateau step N`, `plateau time T` and one
/// `plateau region L open|dead|closed TARGET` per region (numbers in round-trip form).
std::vector<std::string> frame_comments(const FoamMesh& mesh, const std::string& scene,
                                        std::int64_t step, double time);

/// Reads the `plateau ...` lines of `comments` (others are ignored) and applies the region table
/// they describe to `mesh`. Throws InputError (prefixed with `origin`) for a malformed line.
FrameInfo apply_frame_comments(const std::vector<std::string>& comments, FoamMesh& mesh,
                               const std::string& origin);

// ---- stats.csv -----------------------------------------------------------------------------
/// One row of stats.csv.
struct StatsRow {
  std::int64_t step = 0;
  double time = 0;
  MeshMeasure measure;
  double step_ms = 0;         ///< mean wall time per step since the previous row
  std::int64_t substeps = 0;  ///< flow sub-steps taken since the previous row
  TrackerReport totals;       ///< cumulative topology counters
};

/// Formats the rows of stats.csv for a run whose closed regions are `closed` at the start: the
/// columns step, time, vertices, faces, total_area, max_volume_drift, triple_angle_rms_deg,
/// quad_angle_rms_deg, kinetic_energy, step_ms, substeps, max_faces_per_edge, merges, pinches,
/// bursts, t1, triple_junction_edges, then volume_drift_<label> (signed relative drift; nan once the region is gone).
class StatsCsv {
 public:
  explicit StatsCsv(std::vector<Label> closed) : closed_(std::move(closed)) {}
  /// The header line (no newline).
  [[nodiscard]] std::string header() const;
  /// One data line (no newline).
  [[nodiscard]] std::string row(const StatsRow& r) const;
  [[nodiscard]] const std::vector<Label>& closed() const { return closed_; }

 private:
  std::vector<Label> closed_;
};

/// The data lines of an existing stats.csv whose header equals `header` and whose step is at most
/// `max_step`; empty if the file is missing or has another header.
std::vector<std::string> read_stats_rows(const std::filesystem::path& file,
                                         const std::string& header, std::int64_t max_step);

// ---- reports -------------------------------------------------------------------------------
/// A mesh file measured for `plateau measure`.
struct FileMeasure {
  MeshMeasure measure;
  FrameInfo frame;
  bool intersection_free = true;
};

/// Reads a mesh file (with its label file for OBJ), applies the region table of its frame
/// comments if any, validates it and measures it. Throws InputError for any problem with the file
/// (naming the file and, for a face, its line).
FileMeasure measure_file(const std::filesystem::path& file,
                         const std::filesystem::path& labels = {});

/// The measurement as JSON: vertices, faces, total_area, region_volumes, region_target_volumes,
/// volume_drift, max_volume_drift, junction counts, angle RMS and max, kinetic_energy,
/// intersection_free, and step/time when the frame carries them.
nlohmann::json file_measure_to_json(const FileMeasure& m);

/// The measurement as a human-readable multi-line report.
std::string file_measure_to_text(const FileMeasure& m);

/// Median of `v` (mean of the two middle values for an even count; 0 when empty).
double median(std::vector<double> v);

}  // namespace plateau
