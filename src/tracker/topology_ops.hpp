// Topology changes of the tracker that need no contact between sheets: T1 vertex and edge pops, the
// separation of singular (hourglass) vertices and the split of a closed region into its
// connected components. The pops and the separation are local rewrites committed through the checked primitive;
// the component split only relabels faces and adds regions.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "plateau/rewrite.hpp"
#include "plateau/types.hpp"

namespace plateau {

struct EdgeList;

class FoamMesh;
class FaceGrid;

// ---- T1 vertex pop (t1.cpp) ------------------------------------------------------------

struct PopOptions {
  /// Distance p between the two copies of a popped vertex (absolute; the tracker uses 0.2 L).
  /// Collapses that undo a pop must be allowed only well below it (see collapse_edge).
  double pull_apart = 0;
  /// Name of a vertex attribute: vertices where it is > 0 are never popped ("" = none). Rewrite
  /// weights carry it to new vertices; the caller sets it on freshly welded vertices and counts it
  /// down once per step.
  std::string protect_attribute;
  /// Pops are checked with the rules' minimum area times this factor: the triangles a pop adds
  /// are only p wide, and next to a freshly collapsed border (short edges) they would otherwise
  /// be refused, leaving four-film edges for several steps.
  double min_area_factor = 0.25;
  /// Besides the direction between the two regions' face centroids, pops along this many fixed
  /// directions spread over the sphere are tried, and the one that lowers the area most is taken
  /// (0 = the centroid direction only).
  int direction_samples = 48;
  /// Edge pops also try 0.8 and 0.64 of pull_apart where that is at least this (absolute); the
  /// tracker keeps it above the collapse length that would undo a pop.
  double min_pull_apart = 0;
  /// Vertices (ascending) made by collapsing a short border or film below the T1 length in this
  /// tracker pass: the flow was shrinking it, so where such a vertex can open into a film between
  /// the regions that now touch there, that film pop is taken even if it does not lower the area
  /// at once (pulling the regions apart would only rebuild what the flow is removing), as long as
  /// the rise is at most max_film_rise × the new film's area.
  const std::vector<Index>* merged = nullptr;
  double max_film_rise = 1.0;
};

/// What a committed pop did.
struct PopInfo {
  Label s = -1;  ///< the two regions that touched only at the vertex and were pulled apart
  Label t = -1;
  Index copy_s = -1;     ///< the copy carrying the faces of s (at v + (p/2)·d)
  Index copy_t = -1;     ///< the copy carrying the faces of t (at v - (p/2)·d)
  double area_drop = 0;  ///< area of the affected faces before minus after (> 0)
  /// 2 for a pop into two copies; for a film pop, the number of corners of the new film between
  /// s and t (copy_s and copy_t are then its first two corners).
  int corners = 2;
};

/// Orientation balance of the faces a pop moves to its first copy, along the directed edge from a
/// kept vertex n to that copy: each face adds its orientation of the edge to its back region and
/// subtracts it from its front. A well-formed split leaves exactly one region at +1 and one at -1,
/// the two wedges the closing triangle (n, copy 0, copy 1) separates: front `plus`, back `minus`.
class WedgeBalance {
 public:
  void add_face(const FaceLabels& l, int orientation) {
    add(l.back, orientation);
    add(l.front, -orientation);
  }
  /// The closing triangle's labels {plus, minus}, or false if the split does not leave one wedge
  /// open.
  bool closing_labels(FaceLabels& out) const {
    Label plus = -1, minus = -1;
    int open = 0;
    for (const auto& [label, b] : balance_) {
      if (b == 0) continue;
      ++open;
      if (b == 1) plus = label;
      if (b == -1) minus = label;
    }
    if (open != 2 || plus < 0 || minus < 0) return false;
    out = FaceLabels{plus, minus};
    return true;
  }
  void clear() { balance_.clear(); }

 private:
  void add(Label label, int o) {
    for (auto& [l, b] : balance_) {
      if (l == label) {
        b += o;
        return;
      }
    }
    balance_.emplace_back(label, o);
  }
  std::vector<std::pair<Label, int>> balance_;
};

/// The pull-apart distances a pop tries, longest first: p, then 0.8 p and 0.64 p where they are at
/// least options.min_pull_apart.
std::vector<double> pop_pulls(const PopOptions& options);

/// True if `options` names a protection attribute and it is > 0 at v (no pop may move v).
bool pop_protected(const FoamMesh& mesh, Index v, const PopOptions& options);

/// True if v is free (not constrained) and the regions meeting at v do not all touch each other
/// there: two regions are adjacent at v when a face incident to v separates them. A stable quad
/// point (four regions, pairwise adjacent) and every manifold or Plateau-border vertex are not
/// candidates.
bool pop_candidate(const FoamMesh& mesh, Index v);

/// Pops v. For a pair (s, t) of regions not adjacent at v and a unit direction d, v becomes two
/// vertices v ± (p/2)·d: the faces bounding s go to the first, those bounding t to the second, any
/// other face to the side its centroid lies towards; each edge (v, n) whose faces are split
/// between the copies gains the triangle (n, copy_s, copy_t), labelled with the regions of the two
/// wedges where the split happens. Every non-adjacent pair is tried with d from the t faces'
/// centroid to the s faces' (area-weighted) and with the sampled directions; candidates whose
/// edges would alternate between the copies more than once, or which would not lower the area of
/// the affected faces, are dropped, and the one lowering the area most that passes check_rewrite
/// (at most 8 are checked) is committed. The copies take v's velocity and attributes. Returns ""
/// after committing (and fills `info` if given), else the reason nothing was done. Constrained
/// and protected vertices are refused. A region's volume changes by at most (p/6) × the area of
/// its faces at v (each moved face sweeps a tetrahedron of height ≤ p/2; the new triangles
/// contain the segment through v and add none).
///
/// Before the two-copy pops, a film pop is tried for each non-adjacent pair (s, t) whose other
/// regions at v all meet both and form a ring of m ≥ 3 (five cells after a border between two quad
/// points collapsed): v becomes m corners, one per ring film, p/(2 sin(π/m)) from v in the plane
/// across the line from t to s, joined by a new m-sided film between s and t (info.corners = m).
/// It is committed if it lowers the area, or if v is in options.merged and the area rises by at
/// most options.max_film_rise × the new film's area;
/// pulls of p, 0.8 p and 0.64 p (not below options.min_pull_apart) are tried, longest first.
std::string pop_vertex(FoamMesh& mesh, Index v, const PopOptions& options, const RewriteRules& rules,
                       FaceGrid* grid, PopInfo* info = nullptr);

/// One pass over the vertices that exist when it starts, in index order (deterministic): pops
/// every candidate it can. Returns the number of pops; `log` (if given) gets one line per pop, and
/// `refusals` (if given) counts the candidates left unpopped by reason.
/// Copies made by a pop are looked at by the next pass: call again until it returns 0.
int pop_vertices(FoamMesh& mesh, const PopOptions& options, const RewriteRules& rules, FaceGrid* grid,
                 std::vector<std::string>* log = nullptr,
                 std::map<std::string, std::int64_t>* refusals = nullptr);

// ---- edge T1 (edge_pop.cpp) -------------------------------------------------------------

/// What a committed edge pop did.
struct EdgePopInfo {
  Label w_i = -1;  ///< the two regions the new film separates (wedges of the old edge)
  Label w_j = -1;
  Index copy0 = -1;  ///< the two vertices that replace the edge's midpoint
  Index copy1 = -1;
  double area_drop = 0;  ///< area of the affected faces before minus after (may be < 0)
};

/// True if edge (a, b) with `faces` faces carries four or more films and is not between two
/// constrained vertices (a piece of wire).
bool edge_pop_candidate(const FoamMesh& mesh, Index a, Index b, Index faces);

/// Opens edge (a, b) of four or more faces into a film. The faces around it, in angular order, are
/// cut at two wedges into two arcs of at least two faces; the midpoint becomes two vertices
/// m ± (p/2)·d (d perpendicular to the edge, towards the first arc's faces, and turned by up to
/// ±0.5 rad about the edge), each face is split at its arc's copy, and the rhombus a, c0, b, c1
/// becomes a film between the two cut wedges' regions. Every cut, direction and pull is tried;
/// among those that lower the area the longest pull and then the largest drop wins, and if none
/// does, the smallest rise (a four-film edge breaks Plateau's laws and the flow cannot open it;
/// see edge_pop.cpp); the first in that order that passes check_rewrite (minimum area scaled as
/// for vertex pops) is committed. The copies take the average of a's and b's velocity and attributes. Refused when
/// both ends are constrained or either is protected. A region's volume changes by at most
/// (p/6) × the area of its faces at the edge. Returns "" after committing, else the reason.
std::string pop_edge(FoamMesh& mesh, Index a, Index b, const PopOptions& options, const RewriteRules& rules,
                     FaceGrid* grid, EdgePopInfo* info = nullptr);

/// One pass over the edges that exist when it starts, in (a, b) order: pops every candidate it
/// can. The tracker calls it once vertex pops are quiet, for the four-film edges they leave.
/// Returns the number of pops; `log` and `refusals` as for pop_vertices(). `edges_now`, if given,
/// must be build_edges() of the mesh as it is (it is built otherwise).
int pop_edges(FoamMesh& mesh, const PopOptions& options, const RewriteRules& rules, FaceGrid* grid,
              std::vector<std::string>* log = nullptr, std::map<std::string, std::int64_t>* refusals = nullptr,
              const EdgeList* edges_now = nullptr);

// ---- singular vertices (singular.cpp) --------------------------------------------------

/// The fans of v: its incident faces grouped into classes connected through shared edges (v, n).
/// Each fan is sorted; fans are ordered by their smallest face. A regular vertex has one fan.
std::vector<std::vector<Index>> vertex_fans(const FoamMesh& mesh, Index v);

/// Whether vertex_fans(mesh, v) has two or more fans, without building them for the usual few
/// faces.
bool has_several_fans(const FoamMesh& mesh, Index v);

/// Separates a vertex with several fans into one vertex per fan. Each copy moves towards the
/// area-weighted centroid of its fan by min(offset, a quarter of the fan's shortest edge at v),
/// halved up to four times until check_rewrite accepts (no crossing, no inverted face). A
/// constrained vertex keeps one copy exactly in place and constrained: the copy of the fan holding
/// its wire-boundary edges (one face), or of the largest-area fan if none does; the other copies
/// are free. Refused (nothing changes) when two fans hold wire-boundary edges. Returns "" after
/// committing, else the reason.
std::string separate_singular_vertex(FoamMesh& mesh, Index v, double offset, const RewriteRules& rules,
                                     FaceGrid* grid);

/// separate_singular_vertex() on every vertex with more than one fan, in index order. Returns the
/// number separated; `log` gets one line for each.
int separate_singular_vertices(FoamMesh& mesh, double offset, const RewriteRules& rules, FaceGrid* grid,
                               std::vector<std::string>* log = nullptr);

// ---- region components (components.cpp) -------------------------------------------------

/// Splits every closed region whose air is in several pieces. The pieces are found from the
/// faces' sides: around each edge, the two faces bounding a wedge of the region are connected, so
/// a shell is a closed surface of the region (two lobes touching at a vertex or along an edge are
/// separate shells). A shell of negative signed volume is a cavity and belongs to the innermost
/// positive shell containing it (winding number). The piece of largest volume keeps the label
/// (ties: the piece with the smaller face index); the others, ordered by their smallest face
/// index, get new closed labels (RegionTable::add_closed). The target volume is shared in
/// proportion to the measured volumes (an unset target stays unset). Faces are relabelled in
/// place; the mesh needs no compaction. Returns the number of new regions; `log` gets one line per
/// split region. `edges_now`, if given, must be build_edges() of the mesh as it is (it is built
/// otherwise).
int split_region_components(FoamMesh& mesh, std::vector<std::string>* log = nullptr,
                            const EdgeList* edges_now = nullptr);

}  // namespace plateau
