// Geometry of a FoamMesh: areas and the exact area gradient, lumped masses, region volumes and
// their gradients, vertex normals, junction classes and Plateau-angle measurement.
//
// Arrays returned here are slot-indexed (size = vertex_slots() or face_slots()); entries of
// tombstoned elements are zero.
#pragma once

#include <span>
#include <vector>

#include "plateau/edges.hpp"
#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;

// ---- one triangle ----------------------------------------------------------------------
/// Twice-area normal (x1 - x0) × (x2 - x0): points from back into front.
inline Vec3 triangle_area_normal(const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  return (x1 - x0).cross(x2 - x0);
}
inline double triangle_area(const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  return 0.5 * triangle_area_normal(x0, x1, x2).norm();
}
/// Gradient of a triangle's area with respect to each of its corners, as ½ n̂ × (x_k - x_j) for
/// the opposite edge (j, k) in cyclic order. Zero for a degenerate triangle.
std::array<Vec3, 3> triangle_area_gradient(const Vec3& x0, const Vec3& x1, const Vec3& x2);

// ---- whole mesh ------------------------------------------------------------------------
double face_area(const FoamMesh& mesh, FaceId f);
Vec3 face_unit_normal(const FoamMesh& mesh, FaceId f);
/// Sum of the areas of the live faces.
double total_area(const FoamMesh& mesh);
/// ∂A/∂x_i for every vertex: the sum over every incident triangle (manifold, triple or quad
/// vertex alike) of that triangle's area gradient. Parallel, deterministic.
std::vector<Vec3> area_gradient(const FoamMesh& mesh);
/// Lumped mass of each vertex: its mixed Voronoi area summed over every incident triangle (of any
/// film: junction vertices carry the mass of all their sheets); films have unit mass per unit
/// area. Unlike barycentric thirds, ∇A/m then approximates the mean curvature normal pointwise on
/// irregular meshes. The masses sum to the total area.
std::vector<double> lumped_masses(const FoamMesh& mesh);
/// area_gradient() and lumped_masses() together, in one pass over the faces of each vertex: the
/// same values to the bit, each corner's cross product serving both.
void area_gradient_and_masses(const FoamMesh& mesh, std::vector<Vec3>& grad, std::vector<double>& mass);

/// Signed volume of every region (indexed by label, size regions().size() or label_bound(),
/// whichever is larger): sum over the faces bounding it of ±x0·(x1×x2)/6, + when the region is
/// the face's back. Computed about the bounding-box centre to limit cancellation. Meaningful for
/// closed regions only.
std::vector<double> region_volumes(const FoamMesh& mesh);

/// Area of the films between each pair of regions: entry (min label, max label, area), sorted.
struct InterfaceArea {
  Label a;
  Label b;
  double area;
};
std::vector<InterfaceArea> interface_areas(const FoamMesh& mesh);

/// Area-weighted normal of vertex v over the faces that separate `back` from `front`,
/// oriented from back into front (faces with the labels swapped count reversed). Unnormalised
/// (length ≈ the vertex's share of that sheet's area, times 3).
Vec3 sheet_normal(const FoamMesh& mesh, VertexId v, Label back, Label front);

// ---- junctions -------------------------------------------------------------------------
enum class VertexClass : std::uint8_t {
  Manifold,  ///< inside one film: two regions
  Triple,    ///< on a Plateau border: three regions
  Quad,      ///< where borders meet: four or more regions
  Isolated,  ///< no faces
};
/// Classified by the number of distinct regions among the vertex's faces.
VertexClass classify_vertex(const FoamMesh& mesh, VertexId v);
/// Distinct labels around v, ascending.
std::vector<Label> vertex_regions(const FoamMesh& mesh, VertexId v);
/// vertex_regions(mesh, v).size(), without building the list (most vertices are inside one film,
/// which one pass over their faces tells).
std::size_t count_vertex_regions(const FoamMesh& mesh, VertexId v);
/// True if every face at v separates the same two regions (then lo < hi are they): v is inside
/// one film. False for a vertex without faces.
bool single_film_at(const FoamMesh& mesh, VertexId v, Label& lo, Label& hi);

struct JunctionCounts {
  Index triple_edges = 0;    ///< edges with exactly three faces
  Index higher_edges = 0;    ///< edges with four or more faces
  Index boundary_edges = 0;  ///< edges with one face (wire boundary)
  Index quad_vertices = 0;   ///< vertices where four or more regions meet
  Index max_faces_per_edge = 0;
};
JunctionCounts count_junctions(const FoamMesh& mesh, const EdgeList& edges);

// ---- Plateau angles --------------------------------------------------------------------
/// Angles at Plateau borders and quad points, in degrees.
struct PlateauAngles {
  /// For each edge with three or more faces, the angles between angularly adjacent films,
  /// measured between the in-plane conormals of the incident triangles (sum 360 per edge).
  std::vector<double> triple_angles_deg;
  /// For each quad vertex with exactly four incident border edges, the six angles between the
  /// border tangents (curve_end_tangent through the border's first two vertices; the first
  /// edge's direction where the border ends there).
  std::vector<double> quad_angles_deg;
  double triple_rms_deg = 0;  ///< RMS of (angle - 120)
  double quad_rms_deg = 0;    ///< RMS of (angle - acos(-1/3))
  double triple_max_deg = 0;  ///< largest |angle - 120|
  double quad_max_deg = 0;
};
/// `skip_constrained`: leave out borders and quad points at constrained (wire) vertices, where
/// Plateau's laws do not hold.
PlateauAngles measure_plateau_angles(const FoamMesh& mesh, const EdgeList& edges,
                                     bool skip_constrained = true);

/// Unit tangent at p0 of the curve through p0, p1, p2 (in that order): the derivative of their
/// chord-length quadratic, so its error is O(h²) in the spacing where the chord's is O(h). Falls
/// back to the chord direction for coincident points or a hairpin.
Vec3 curve_end_tangent(const Vec3& p0, const Vec3& p1, const Vec3& p2);

/// The unit vector in the plane of `tri` perpendicular to edge (a, b), pointing into the triangle.
Vec3 edge_conormal(const FoamMesh& mesh, const Tri& tri, Index a, Index b);

/// Faces around edge (a, b) sorted by angle about the axis b - a (right-handed), each with its
/// angle in radians in [0, 2π) measured from the first face's conormal.
struct FaceAroundEdge {
  Index face;
  double angle;
};
std::vector<FaceAroundEdge> sort_faces_around_edge(const FoamMesh& mesh, Index a, Index b,
                                                   std::span<const Index> faces);

/// Kinetic energy ½ Σ m_i |u_i|².
double kinetic_energy(const FoamMesh& mesh, std::span<const double> masses);

}  // namespace plateau
