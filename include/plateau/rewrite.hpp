// The single mutation primitive of the tracker: a local rewrite of a FoamMesh. Every operation
// (split, collapse, flip, smoothing move, and the topology changes) is expressed as faces to
// remove, faces to add, new vertices as weighted combinations of old ones, and vertex moves.
// check_rewrite() decides whether it may happen; commit_rewrite() carries it out. Safety logic
// lives here once, not in each operator.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;
class FaceGrid;

struct Rewrite {
  struct NewVertex {
    /// Old vertices and weights (summing to 1): position, velocity and every attribute are
    /// interpolated by them.
    std::vector<std::pair<Index, double>> weights;
    /// Overrides the interpolated position (e.g. a point kept exactly on a junction).
    std::optional<Vec3> position;
    bool constrained = false;
  };
  struct NewFace {
    /// Vertex ids: k >= 0 an existing vertex, k < 0 the new vertex number -1 - k.
    std::array<Index, 3> v;
    FaceLabels labels;
    /// The removed face this one replaces (its normal must not flip), or -1.
    Index parent = -1;
  };
  std::vector<Index> remove_faces;
  std::vector<NewVertex> new_vertices;
  std::vector<NewFace> add_faces;
  /// Existing vertices moved to new positions (their faces are re-checked).
  std::vector<std::pair<Index, Vec3>> moves;
  /// Existing vertices removed (they must have no faces once the rewrite is done).
  std::vector<Index> remove_vertices;
};

struct RewriteRules {
  double min_angle_rad = 0;
  double max_angle_rad = 3.2;
  double min_area = 0;
  /// A new face may be worse than the thresholds if it is no worse than the worst face it
  /// replaces (so rewrites that improve bad regions are not blocked).
  bool relative_quality = true;
  /// Refuse results where a new or moved face intersects another face (exact test).
  bool check_clearance = true;
  /// Largest angle (rad) a face's normal may turn relative to its parent.
  double max_normal_turn_rad = 1.2;
};

struct RewriteResult {
  std::vector<Index> new_vertices;
  std::vector<Index> new_faces;
};

/// Empty string if `r` may be committed, else the reason it is refused.
std::string check_rewrite(const FoamMesh& mesh, const Rewrite& r, const RewriteRules& rules,
                          const FaceGrid* grid);

/// Carries out `r` (assumed checked): removes faces and vertices (tombstones), creates new
/// vertices by their weights, adds faces, applies moves, and keeps `grid` (if any) up to date.
RewriteResult commit_rewrite(FoamMesh& mesh, const Rewrite& r, FaceGrid* grid);

}  // namespace plateau
