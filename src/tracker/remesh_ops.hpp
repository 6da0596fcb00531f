// Remeshing operators without topology change. Each builds a Rewrite (or refuses with a reason)
// and is committed through the one checked primitive.
#pragma once

#include <string>

#include "plateau/rewrite.hpp"
#include "plateau/tracker.hpp"

namespace plateau {

class FoamMesh;
class FaceGrid;

/// How firmly a vertex is held in place: a collapse keeps the higher-ranked endpoint.
enum class VertexRank : int { Manifold = 0, Triple = 1, Quad = 2, Constrained = 3 };
VertexRank vertex_rank(const FoamMesh& mesh, Index v);

RewriteRules rewrite_rules(const TrackerSettings& s);

/// Split edge (a, b) of any valence at its midpoint. A wire-boundary edge is split only where the
/// wire is straight (its neighbouring boundary edges are collinear), so the new vertex lies on it.
/// Returns the reason for refusal, or "" after committing.
std::string split_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid);

/// Checks `r` and commits it if allowed: "" after committing, else the reason it was refused.
std::string apply_rewrite(FoamMesh& mesh, const Rewrite& r, const RewriteRules& rules, FaceGrid* grid);

/// Collapse edge (a, b): the higher-ranked endpoint stays where it is (equal ranks: the
/// midpoint). Refused between two constrained vertices, when the link condition fails, and, unless
/// the edge is shorter than `t1_length` (a T1 collapse, absolute; 0 = never), between two junction
/// vertices not on a common border, between two quad points, or when it would change the set of
/// regions meeting at the kept vertex. A T1 collapse of a Plateau border (three films) between two
/// quad points that is at least `t1_keep_from` × `t1_length` long is refused if it would raise the
/// area (1 or more: never). `t1_vertex` (if given) is set to the merged vertex when the collapse
/// went through only because the edge was below the T1 length, else to -1.
std::string collapse_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid,
                          double t1_length = 0, Index* t1_vertex = nullptr, double t1_keep_from = 0.5);

/// The flip flip_edge() would propose for edge ab: its faces and their apices (c on f1's side).
struct FlipProposal {
  FaceId f1;
  FaceId f2;
  Index c = -1;  ///< -1 when the edge was turned down before its apices were looked at
  Index d = -1;
};

/// Why edge ab is not worth flipping (not a manifold edge of one film, too curved, Delaunay
/// already, ...), or empty with `out` filled in. Reads the faces of ab, the face counts of a and b,
/// whether c and d are joined, and the four positions only; the rewrite checks come after.
std::string flip_proposal(const FoamMesh& mesh, Index a, Index b, FlipProposal& out);
/// flip_proposal() without building a string: the reason, or null with `out` filled in (for the
/// pass that asks every edge).
const char* flip_refusal(const FoamMesh& mesh, Index a, Index b, FlipProposal& out);

/// Flip a manifold edge whose two faces have the same labels, if that makes the pair Delaunay.
/// `flipped` (if given) receives the proposal that was carried out.
std::string flip_edge(FoamMesh& mesh, Index a, Index b, const RewriteRules& rules, FaceGrid* grid,
                      FlipProposal* flipped = nullptr);

/// Move a free vertex part of the way to the centroid of its neighbours, tangentially (manifold
/// vertices: in the tangent plane; Plateau-border vertices: along the border). Quad and constrained
/// vertices stay.
std::string smooth_vertex(FoamMesh& mesh, Index v, double weight, const RewriteRules& rules, FaceGrid* grid,
                          double min_move = 0.0);
/// The move smooth_vertex() makes, without checking or making it: `out` becomes the rewrite that
/// moves v ("" then), or the reason there is none is returned (reads the mesh only). A move
/// shorter than `min_move` × v's shortest edge is none.
std::string smoothing_move(const FoamMesh& mesh, Index v, double weight, Rewrite& out, double min_move = 0.0);

/// Moves free vertex v all the way to its neighbours' centroid, tangentially (a film vertex in the
/// film's tangent plane, a border vertex along its border), for an edge too short to keep that
/// cannot be collapsed: the moved faces must pass `rules` or be no worse than the worst face at v
/// now, and none may fold against its film's normal at v. "" after moving, else why not.
std::string relocate_vertex(FoamMesh& mesh, Index v, const RewriteRules& rules, FaceGrid* grid);

/// Removes film vertex v, filling its ring with the triangulation of largest smallest angle that
/// adds no edge the mesh already has and folds no triangle against the film; for an edge too short
/// to keep whose collapse the link condition refuses. The new faces need only be no worse than the
/// worst face at v now. "" after removing, else why not.
std::string remove_film_vertex(FoamMesh& mesh, Index v, const RewriteRules& rules, FaceGrid* grid);

}  // namespace plateau
