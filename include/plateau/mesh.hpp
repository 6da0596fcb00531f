// FoamMesh: the non-manifold labelled triangle mesh of films and foams.
//
// Vertices carry a position, a velocity, a constrained flag and any number of named scalar
// attributes; triangles carry three vertex ids and a label pair (front, back). An edge may have
// any number of incident triangles: two inside a film, three on a Plateau border, one on a wire
// boundary. Removal is deferred: removed elements are tombstoned and `compact()` sweeps them,
// renumbering every per-element array together so no data goes stale.
#pragma once

#include <map>
#include <span>
#include <string>
#include <vector>

#include "plateau/regions.hpp"
#include "plateau/types.hpp"

namespace plateau {

struct MeshData;

/// Which checks validate() runs. The cheap combinatorial checks always run.
struct ValidateOptions {
  bool check_geometry = true;       ///< degenerate (zero-area) faces, finite values, wedge order
  bool check_volumes = true;        ///< each closed region has positive volume
  bool check_intersections = false; ///< exact no-crossing test of all triangle pairs
  bool check_region_table = true;   ///< labels exist in the region table and are not dead
  bool allow_orphan_vertices = false;
};

/// Old-to-new index maps produced by FoamMesh::compact() (kInvalidIndex for removed elements).
struct CompactionMap {
  std::vector<Index> vertex;
  std::vector<Index> face;
};

class FoamMesh {
 public:
  FoamMesh() = default;

  // ---- building and editing --------------------------------------------------------------
  /// Appends a vertex; every named attribute gets 0 for it.
  VertexId add_vertex(const Vec3& position, const Vec3& velocity = Vec3::Zero(),
                      bool constrained = false);
  /// Appends a triangle and links it into the vertex-face adjacency. The vertices must be live
  /// and distinct (checked: TopologyError otherwise).
  FaceId add_face(const Tri& vertices, FaceLabels labels);
  /// Tombstones a triangle and unlinks it from the adjacency. Its vertices stay (possibly orphan).
  void remove_face(FaceId f);
  /// Tombstones a vertex that no live triangle uses (checked).
  void remove_vertex(VertexId v);
  /// Removes every tombstoned element and renumbers all arrays; returns the index maps.
  CompactionMap compact();
  /// Makes this mesh a copy of `from` without its vertex-face adjacency (about a third less memory
  /// than a full copy), reusing this mesh's storage: the copy a step keeps in case it must be
  /// undone. Only restore_adjacency() and assignment may be asked of it then. A mesh with
  /// tombstones is copied whole.
  void copy_without_adjacency(const FoamMesh& from);
  /// Rebuilds the adjacency of a copy_without_adjacency() copy (nothing to do for a whole one).
  void restore_adjacency();
  /// True if anything was removed since the last compact().
  [[nodiscard]] bool has_tombstones() const { return dead_vertices_ + dead_faces_ > 0; }

  // ---- sizes and iteration ---------------------------------------------------------------
  /// Number of vertex slots (live and tombstoned): the size of every per-vertex array.
  [[nodiscard]] Index vertex_slots() const { return static_cast<Index>(pos_.size()); }
  [[nodiscard]] Index face_slots() const { return static_cast<Index>(tris_.size()); }
  [[nodiscard]] Index num_vertices() const { return vertex_slots() - dead_vertices_; }
  [[nodiscard]] Index num_faces() const { return face_slots() - dead_faces_; }
  [[nodiscard]] bool alive(VertexId v) const { return v.idx >= 0 && v.idx < vertex_slots() && vertex_alive_[v.idx]; }
  [[nodiscard]] bool alive(FaceId f) const { return f.idx >= 0 && f.idx < face_slots() && face_alive_[f.idx]; }
  /// Live vertices in index order.
  [[nodiscard]] std::vector<VertexId> vertices() const;
  /// Live faces in index order.
  [[nodiscard]] std::vector<FaceId> faces() const;

  // ---- per-element data ------------------------------------------------------------------
  [[nodiscard]] const Vec3& position(VertexId v) const { return pos_[v.idx]; }
  Vec3& position(VertexId v) { return pos_[v.idx]; }
  [[nodiscard]] const Vec3& velocity(VertexId v) const { return vel_[v.idx]; }
  Vec3& velocity(VertexId v) { return vel_[v.idx]; }
  [[nodiscard]] bool constrained(VertexId v) const { return constrained_[v.idx] != 0; }
  void set_constrained(VertexId v, bool c) { constrained_[v.idx] = c ? 1 : 0; }
  [[nodiscard]] const Tri& tri(FaceId f) const { return tris_[f.idx]; }
  [[nodiscard]] FaceLabels labels(FaceId f) const { return labels_[f.idx]; }
  void set_labels(FaceId f, FaceLabels l) { labels_[f.idx] = l; }
  /// Reverses the vertex order and swaps the labels: the same film, described the other way.
  void flip_orientation(FaceId f);

  /// Slot-indexed raw arrays (tombstoned slots hold stale values: check alive()).
  [[nodiscard]] std::span<const Vec3> positions() const { return pos_; }
  std::span<Vec3> positions() { return pos_; }
  [[nodiscard]] std::span<const Vec3> velocities() const { return vel_; }
  std::span<Vec3> velocities() { return vel_; }
  [[nodiscard]] std::span<const Tri> triangles() const { return tris_; }
  [[nodiscard]] std::span<const FaceLabels> face_labels() const { return labels_; }
  [[nodiscard]] std::span<const std::uint8_t> face_alive() const { return face_alive_; }
  [[nodiscard]] std::span<const std::uint8_t> vertex_alive() const { return vertex_alive_; }
  [[nodiscard]] std::span<const std::uint8_t> constrained_flags() const { return constrained_; }

  /// A named per-vertex scalar attribute, created (all zeros) if missing. Attributes follow the
  /// vertices through compaction and are interpolated by rewrite weights.
  std::vector<double>& vertex_attribute(const std::string& name);
  [[nodiscard]] const std::map<std::string, std::vector<double>>& vertex_attributes() const { return attrs_; }
  [[nodiscard]] bool has_vertex_attribute(const std::string& name) const { return attrs_.count(name) > 0; }

  // ---- adjacency -------------------------------------------------------------------------
  /// Live faces incident to v (unordered).
  [[nodiscard]] std::span<const Index> vertex_faces(VertexId v) const {
    const FaceList& l = vfaces_[static_cast<std::size_t>(v.idx)];
    return {fpool_.data() + l.start, static_cast<std::size_t>(l.count)};
  }
  /// Live faces that contain both a and b (the faces of edge ab), in index order.
  [[nodiscard]] std::vector<FaceId> edge_faces(VertexId a, VertexId b) const;
  /// edge_faces(a, b).size(), without building the list.
  [[nodiscard]] Index edge_face_count(VertexId a, VertexId b) const;
  /// Distinct neighbours of v through its faces, in index order.
  [[nodiscard]] std::vector<VertexId> vertex_neighbors(VertexId v) const;

  // ---- regions ---------------------------------------------------------------------------
  [[nodiscard]] const RegionTable& regions() const { return regions_; }
  RegionTable& regions() { return regions_; }
  /// Largest label used by a live face, plus one (0 for an empty mesh).
  [[nodiscard]] Label label_bound() const;

  // ---- invariants ------------------------------------------------------------------------
  /// Throws TopologyError naming the first offending element (see ValidateOptions). Checks:
  /// indices in range and live; no repeated vertex in a face; no zero-area face; no duplicate
  /// faces; adjacency consistent with the face list; no orphan vertices; an edge with one face
  /// only between constrained vertices; labels non-negative, distinct, live in the region table;
  /// each region's surface closed and consistently oriented around every edge; faces around each
  /// edge, sorted by angle, agree on the region in every wedge; an edge with three or more faces
  /// separates three or more regions; closed regions have positive volume; positions and
  /// velocities finite; optionally no two triangles intersect.
  void validate(const ValidateOptions& options = {}) const;

  // ---- conversion ------------------------------------------------------------------------
  /// Builds a mesh from file data (no validation: call validate()). Every label present gets a
  /// region: label 0 open, the others closed with an unset target (see RegionTable).
  static FoamMesh from_data(const MeshData& data);
  /// Live elements only, in index order (compact first for stable numbering).
  [[nodiscard]] MeshData to_data() const;

 private:
  void unlink_face(Index f);
  void link_face(Index v, Index f);
  /// Lays every vertex's face list out again in vertex order, each in ascending face order with
  /// a little room to grow (from tris_, which must hold live, current faces only).
  void pack_adjacency();

  /// Vertex v's faces are fpool_[start, start + count), with room for `capacity`. A full list
  /// moves to the end of the pool with twice the room; compact() packs the pool again, so the
  /// lists of neighbouring vertices sit together in memory (and a copy of the mesh is a few
  /// contiguous arrays).
  struct FaceList {
    std::size_t start = 0;
    Index count = 0;
    Index capacity = 0;
  };

  std::vector<Vec3> pos_;
  std::vector<Vec3> vel_;
  std::vector<std::uint8_t> constrained_;
  std::vector<std::uint8_t> vertex_alive_;
  std::vector<FaceList> vfaces_;
  std::vector<Index> fpool_;
  bool adjacency_packed_ = true;  ///< no list has moved or grown since the last packing
  std::map<std::string, std::vector<double>> attrs_;

  std::vector<Tri> tris_;
  std::vector<FaceLabels> labels_;
  std::vector<std::uint8_t> face_alive_;

  Index dead_vertices_ = 0;
  Index dead_faces_ = 0;
  RegionTable regions_;
};

}  // namespace plateau
