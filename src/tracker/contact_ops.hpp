// Topology changes where sheets meet: merging two films that touch across a thin layer of air
// (merge.cpp) and cutting a film's neck that has thinned to a short loop (pinch.cpp).
#pragma once

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "plateau/rewrite.hpp"
#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;
class FaceGrid;
struct EdgeList;

struct MergeSettings {
  /// A merge starts where a vertex is closer than this to a facing sheet (absolute; 0.1 L).
  double merge_distance = 0;
  /// The contact patch welded at once: vertices of either sheet closer than this to the other
  /// (absolute; a few times the merge distance, so the rim is left where the sheets already part).
  double patch_distance = 0;
  /// Vertices within this many edges of a Plateau border, quad point or wire never start or join a
  /// contact (borders move by the flow, not by welding).
  int feature_rings = 3;
  /// Faces within this many edges of the vertex are its own sheet's neighbours, not contacts.
  int exclude_rings = 3;
  int max_merges = 8;  ///< merges per call
};

struct MergeReport {
  int merges = 0;
  int refused = 0;
};

/// Where a film of regions X|Z and a film of Z|Y (X != Y) face each other across Z within the merge
/// distance, welds the whole contact patch: the larger patch becomes the wall X|Y, the other is
/// removed, and a strip of its film joins its rim to the wall's rim, which becomes a Plateau border
/// of X, Y, Z. The strip is zipped along the two rims by the shorter diagonal; its sliver
/// triangles are left to the collapse pass. Patches that are not discs, or rewrites the checks
/// refuse (crossings, folds), are skipped with a logged reason. Deterministic (vertex order).
MergeReport merge_sheets(FoamMesh& mesh, const MergeSettings& s, const RewriteRules& rules, FaceGrid* grid,
                         std::vector<std::string>* log);

struct PinchSettings {
  /// A waist is cut when its three or four edges add up to less than this (absolute; the tracker
  /// uses 3 L: a tube of radius below about L/2, which the mesh no longer resolves; a thread left
  /// by a first cut is cut again until it is gone).
  double cut_length = 0;
  /// Where each tip starts, as a fraction of the way from the waist's centre to the centre of its
  /// side's ring of neighbours (1 = that centre: the tube end closes flat).
  double separation = 1.0;
  /// Both sides of the waist must hold at least this many faces (else it is the link of a vertex,
  /// not a neck).
  std::size_t min_side_faces = 24;
};

struct PinchReport {
  int pinches = 0;
  int refused = 0;
  std::map<std::string, int> reasons;  ///< refused cuts by reason
};

/// Cuts every neck of a film that has thinned to a waist of three edges: a 3-cycle a-b-c of free
/// vertices of one film that is not a triangle, whose perimeter is below the cut length and which
/// separates the film into two large sides. The waist vertices are replaced on each side by one tip
/// vertex (the faces of a side with one waist vertex fan around it; its faces on a waist edge
/// vanish); each tip starts at the centre of its side's ring of waist neighbours with their mean
/// velocity. Deterministic (vertex
/// order); refusals are logged. `edges`, if given, must be the edge list of the mesh as it is
/// (build_edges()): the search then takes the vertices' neighbours from it.
PinchReport pinch_necks(FoamMesh& mesh, const PinchSettings& s, const RewriteRules& rules, FaceGrid* grid,
                        std::vector<std::string>* log, const EdgeList* edges = nullptr);

/// Removes every connected piece of film (faces joined through edges) that is smaller than
/// `max_area`, touches no constrained vertex and separates only open regions: such a piece (left
/// between two pinches) has nothing holding it and would shrink to a point. Returns the number
/// removed; the mesh keeps tombstones until the next compaction.
int remove_loose_pieces(FoamMesh& mesh, double max_area, std::vector<std::string>* log);

}  // namespace plateau
