// The surface tracker: remeshing (split, collapse, flip, tangential smoothing) that keeps Plateau
// borders, quad points and wire boundaries in place, and (when enabled) topology changes. It
// edits connectivity only through checked local rewrites and never computes forces.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;

struct TrackerSettings {
  bool enabled = true;
  /// Target edge length L (absolute); 0 = the mean edge length of the mesh when first tracked
  /// (resolved once, see resolve_tracker_settings()).
  double edge_length = 0;
  /// Target edge length on Plateau borders and at quad points, as a fraction of L (1 = uniform);
  /// the target grows back to L away from them with slope `grading`. Refining borders (e.g. 0.25)
  /// makes Plateau angles several times more accurate (double bubble 0.74 deg RMS instead of
  /// 3.05) but can fold films at the sharp corners of the cube-shaped start meshes, so it is off
  /// by default.
  double junction_edge_ratio = 1.0;
  double grading = 0.4;
  /// Border refinement starts at this step (runs from sharp, cube-shaped start meshes refine only
  /// after their first violent transient, which would otherwise fold the small border triangles).
  std::int64_t junction_refine_from_step = 0;
  double min_edge_ratio = 0.5;   ///< collapse edges shorter than this × L
  double max_edge_ratio = 1.5;   ///< split edges longer than this × L
  double min_angle_deg = 3;      ///< refuse rewrites creating a smaller triangle angle
  double max_angle_deg = 177;    ///< refuse rewrites creating a larger one
  double split_angle_deg = 160;  ///< split the edge opposite an angle above this
  double min_area_ratio = 0.02;  ///< refuse triangles smaller than this × L²
  bool flips = true;
  bool smoothing = true;
  double smoothing_weight = 0.5;  ///< fraction of the tangential move to the neighbour centroid
  double smoothing_angle_deg = 35;  ///< smooth vertices with an incident angle below this
  /// Leave a vertex in place whose smoothing move would be shorter than this × its shortest edge
  /// (0 = make every move). Most moves of a steady foam are under 1 % of that edge, each costing a
  /// full clearance check: 0.003 makes the lattice's and cube_frame's trackers about a tenth and
  /// two fifths faster, but the 5 × 5 × 5 lattice relaxes more slowly with it (see the README).
  double smoothing_min_move = 0.0;
  bool check_clearance = true;    ///< refuse rewrites whose new faces would cross other faces
  // Topology changes (merging, pinch-off, bursts, T1); parameters absolute, 0 = default.
  bool topology_changes = true;
  bool t1 = true;
  double merge_distance = 0;  ///< 0 = 0.1 L
  /// Contact patches welded at once: vertices closer than this to the other sheet (0 = 2.5 × the
  /// merge distance).
  double patch_distance = 0;
  /// A film's neck is cut when it has thinned to a waist of three or four edges shorter than this
  /// in total (0 = 3 L).
  double pinch_length = 0;
  /// Distance between the two copies of a popped (T1) vertex (0 = 0.2 L).
  double t1_distance = 0;
  /// Borders between two junction vertices shorter than this may collapse into a vertex that a T1
  /// then pops (0 = 0.1 L, below the pop distance so pops and collapses do not alternate).
  double t1_collapse = 0;
};

struct TrackerReport {
  std::int64_t splits = 0;
  std::int64_t collapses = 0;
  std::int64_t flips = 0;
  std::int64_t smoothed = 0;
  std::int64_t refused = 0;  ///< rewrites proposed and refused by the checks
  std::int64_t merges = 0;
  std::int64_t pinches = 0;
  std::int64_t bursts = 0;
  std::int64_t t1 = 0;
  double ms = 0;
  /// One line per topology change (merge, pinch, T1, separation, split) or refusal of one.
  std::vector<std::string> events;
  /// Refused split, collapse and pinch rewrites by operation and reason ("collapse: link condition
  /// fails ..."), for a rate-limited log (the run driver prints them once per frame).
  std::map<std::string, std::int64_t> refusals;
  TrackerReport& operator+=(const TrackerReport& o);
};

/// Mean length of the mesh's edges.
double mean_edge_length(const FoamMesh& mesh);

/// Fills in defaults that depend on the mesh (edge_length 0 → mean edge length, then every
/// distance left at 0 to its documented multiple of L). Call once at the start of a run and keep the result (checkpoints store it).
TrackerSettings resolve_tracker_settings(const TrackerSettings& s, const FoamMesh& mesh);

/// One tracker pass: split, collapse, flip, smooth (each refusing degenerate, inverted or crossing
/// results, keeping junction and constrained vertices in place), then compaction. New vertices get
/// positions, velocities and attributes by the rewrite weights. `settings` must be resolved.
TrackerReport track(FoamMesh& mesh, const TrackerSettings& settings);

}  // namespace plateau

namespace plateau {

/// Bursts closed region `region`: removes the films between it and open regions, relabels its
/// other films so the region's air joins the open region it burst into, and marks it dead.
/// Throws InputError if `region` is not a live closed region.
void burst_region(FoamMesh& mesh, Label region);

}  // namespace plateau
