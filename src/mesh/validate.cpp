// FoamMesh::validate(): every invariant of the labelled mesh, checked on raw indices on purpose
// (it must not trust the adjacency it is checking), each failure naming the element.
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <unordered_set>

#include "plateau/edges.hpp"
#include "plateau/error.hpp"
#include "plateau/geometry.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"

namespace plateau {

namespace {

[[noreturn]] void fail_face(Index f, const Tri& t, const std::string& what) {
  std::ostringstream os;
  os << "face " << f << " (vertices " << t[0] << " " << t[1] << " " << t[2] << "): " << what;
  throw TopologyError(os.str(), f, -1);
}

[[noreturn]] void fail_vertex(Index v, const std::string& what) {
  std::ostringstream os;
  os << "vertex " << v << ": " << what;
  throw TopologyError(os.str(), -1, v);
}

[[noreturn]] void fail_edge(Index a, Index b, Index f, const std::string& what) {
  std::ostringstream os;
  os << "edge (" << a << ", " << b << "): " << what;
  throw TopologyError(os.str(), f, -1);
}

bool finite(const Vec3& x) { return std::isfinite(x.x()) && std::isfinite(x.y()) && std::isfinite(x.z()); }

void check_faces(const FoamMesh& mesh, const ValidateOptions& opt) {
  const Index nv = mesh.vertex_slots();
  const auto tris = mesh.triangles();
  const auto labels = mesh.face_labels();
  std::set<std::array<Index, 3>> seen;
  for (Index f = 0; f < mesh.face_slots(); ++f) {
    if (!mesh.alive(FaceId(f))) continue;
    const Tri& t = tris[static_cast<std::size_t>(f)];
    for (Index v : t) {
      if (v < 0 || v >= nv) {
        fail_face(f, t, "vertex index " + std::to_string(v) + " out of range [0, " +
                            std::to_string(nv) + ")");
      }
      if (!mesh.alive(VertexId(v))) fail_face(f, t, "uses removed vertex " + std::to_string(v));
    }
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) fail_face(f, t, "repeated vertex");
    const FaceLabels l = labels[static_cast<std::size_t>(f)];
    if (l.front < 0 || l.back < 0) {
      fail_face(f, t, "negative region label (front " + std::to_string(l.front) + ", back " +
                          std::to_string(l.back) + "); labels must be >= 0");
    }
    if (l.front == l.back) {
      fail_face(f, t, "the same region " + std::to_string(l.front) +
                          " on both sides; a film separates two different regions");
    }
    if (opt.check_region_table) {
      for (Label r : {l.front, l.back}) {
        if (!mesh.regions().contains(r)) fail_face(f, t, "label " + std::to_string(r) + " unknown to the region table");
        if (mesh.regions().is_dead(r)) fail_face(f, t, "label " + std::to_string(r) + " is a dead region");
      }
    }
    std::array<Index, 3> key = t;
    std::sort(key.begin(), key.end());
    if (!seen.insert(key).second) fail_face(f, t, "duplicate of another face on the same three vertices");
    if (opt.check_geometry) {
      const Vec3& x0 = mesh.position(VertexId(t[0]));
      const Vec3& x1 = mesh.position(VertexId(t[1]));
      const Vec3& x2 = mesh.position(VertexId(t[2]));
      const double len2 = std::max({(x1 - x0).squaredNorm(), (x2 - x1).squaredNorm(), (x0 - x2).squaredNorm()});
      const double twice_area = triangle_area_normal(x0, x1, x2).norm();
      if (!(twice_area > 1e-12 * len2) || len2 == 0.0) fail_face(f, t, "zero area (degenerate triangle)");
    }
  }
}

void check_vertices(const FoamMesh& mesh, const ValidateOptions& opt) {
  const auto tris = mesh.triangles();
  for (Index v = 0; v < mesh.vertex_slots(); ++v) {
    if (!mesh.alive(VertexId(v))) continue;
    const auto vf = mesh.vertex_faces(VertexId(v));
    if (vf.empty() && !opt.allow_orphan_vertices) fail_vertex(v, "belongs to no face (orphan)");
    for (Index f : vf) {
      if (!mesh.alive(FaceId(f))) fail_vertex(v, "adjacency lists removed face " + std::to_string(f));
      const Tri& t = tris[static_cast<std::size_t>(f)];
      if (t[0] != v && t[1] != v && t[2] != v) fail_vertex(v, "adjacency lists face " + std::to_string(f) + " that does not use it");
    }
    std::vector<Index> sorted(vf.begin(), vf.end());
    std::sort(sorted.begin(), sorted.end());
    if (std::adjacent_find(sorted.begin(), sorted.end()) != sorted.end()) fail_vertex(v, "adjacency lists a face twice");
    if (opt.check_geometry) {
      if (!finite(mesh.position(VertexId(v)))) fail_vertex(v, "position is not finite");
      if (!finite(mesh.velocity(VertexId(v)))) fail_vertex(v, "velocity is not finite");
    }
  }
  // Every face must appear in its vertices' lists (the converse of the check above).
  for (Index f = 0; f < mesh.face_slots(); ++f) {
    if (!mesh.alive(FaceId(f))) continue;
    for (Index v : tris[static_cast<std::size_t>(f)]) {
      const auto vf = mesh.vertex_faces(VertexId(v));
      if (std::find(vf.begin(), vf.end(), f) == vf.end()) {
        fail_face(f, tris[static_cast<std::size_t>(f)], "missing from the adjacency of vertex " + std::to_string(v));
      }
    }
  }
}

void check_edges(const FoamMesh& mesh, const ValidateOptions& opt) {
  const EdgeList edges = build_edges(mesh);
  const auto tris = mesh.triangles();
  const auto labels = mesh.face_labels();
  std::vector<std::pair<Label, int>> balance;
  for (Index e = 0; e < edges.size(); ++e) {
    const Index a = edges.ends[static_cast<std::size_t>(e)][0];
    const Index b = edges.ends[static_cast<std::size_t>(e)][1];
    const auto faces = edges.faces_of(e);
    if (faces.size() == 1) {
      const Index f = faces[0];
      if (!mesh.constrained(VertexId(a)) || !mesh.constrained(VertexId(b))) {
        fail_edge(a, b, f, "has a single face (" + std::to_string(f) +
                               ") but is not a wire boundary: both ends must be constrained");
      }
      const FaceLabels l = labels[static_cast<std::size_t>(f)];
      for (Label r : {l.front, l.back}) {
        if (mesh.regions().contains(r) && mesh.regions().is_closed(r)) {
          fail_edge(a, b, f, "region " + std::to_string(r) +
                                 " is closed but its surface has a boundary here (face " + std::to_string(f) + ")");
        }
      }
      continue;
    }
    // Orientation: each region's surface must use the directed edge a->b as often as b->a.
    balance.clear();
    std::set<Label> present;
    for (Index f : faces) {
      const int o = edge_orientation(tris[static_cast<std::size_t>(f)], a, b);
      const FaceLabels l = labels[static_cast<std::size_t>(f)];
      balance.emplace_back(l.back, o);
      balance.emplace_back(l.front, -o);
      present.insert(l.back);
      present.insert(l.front);
    }
    for (Label r : present) {
      int sum = 0;
      for (const auto& [lab, o] : balance) {
        if (lab == r) sum += o;
      }
      if (sum != 0) {
        fail_edge(a, b, faces[0], "region " + std::to_string(r) +
                                      " is not closed or not consistently oriented here (faces " +
                                      [&] {
                                        std::string s;
                                        for (Index f : faces) s += (s.empty() ? "" : " ") + std::to_string(f);
                                        return s;
                                      }() + ")");
      }
    }
    if (faces.size() >= 3 && present.size() < 3) {
      fail_edge(a, b, faces[0], std::to_string(faces.size()) + " faces meet but only " +
                                    std::to_string(present.size()) + " regions: a junction must separate three or more");
    }
    if (!opt.check_geometry) continue;
    // Wedges: sorted by angle about the edge, consecutive faces must see the same region
    // in the wedge between them.
    const auto around = sort_faces_around_edge(mesh, a, b, faces);
    const Vec3 axis = mesh.position(VertexId(b)) - mesh.position(VertexId(a));
    for (std::size_t k = 0; k < around.size(); ++k) {
      const Index f0 = around[k].face;
      const Index f1 = around[(k + 1) % around.size()].face;
      // Region on the side of f0 facing increasing angle, and on the side of f1 facing back.
      auto side_ahead = [&](Index f) {
        const Tri& t = tris[static_cast<std::size_t>(f)];
        const Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                            mesh.position(VertexId(t[2])));
        const Vec3 c = edge_conormal(mesh, t, a, b);
        const bool normal_ahead = n.dot(axis.cross(c)) > 0;
        const FaceLabels l = labels[static_cast<std::size_t>(f)];
        return normal_ahead ? l.front : l.back;
      };
      const Label ahead = side_ahead(f0);
      const Label behind = labels[static_cast<std::size_t>(f1)].other(side_ahead(f1));
      if (ahead != behind) {
        fail_edge(a, b, f0, "faces " + std::to_string(f0) + " and " + std::to_string(f1) +
                                " disagree on the region between them (" + std::to_string(ahead) + " vs " +
                                std::to_string(behind) + "): the films cross or are mislabelled");
      }
    }
  }
}

void check_volumes(const FoamMesh& mesh) {
  const auto vols = region_volumes(mesh);
  std::vector<std::uint8_t> present(vols.size(), 0);
  for (FaceId f : mesh.faces()) {
    present[static_cast<std::size_t>(mesh.labels(f).front)] = 1;
    present[static_cast<std::size_t>(mesh.labels(f).back)] = 1;
  }
  for (Label r = 0; r < mesh.regions().size(); ++r) {
    if (!mesh.regions().is_closed(r) || r >= static_cast<Label>(vols.size()) || !present[static_cast<std::size_t>(r)]) continue;
    if (!(vols[static_cast<std::size_t>(r)] > 0)) {
      std::ostringstream os;
      os << "region " << r << " has volume " << vols[static_cast<std::size_t>(r)]
         << "; a closed region must have positive volume (is its surface inverted, i.e. front and back swapped?)";
      throw TopologyError(os.str());
    }
  }
}

void check_intersections(const FoamMesh& mesh) {
  const auto pairs = find_intersecting_pairs(mesh.positions(), mesh.triangles(), mesh.face_alive(),
                                             IntersectionOptions{1});
  if (!pairs.empty()) {
    std::ostringstream os;
    os << "faces " << pairs[0].first << " and " << pairs[0].second << " intersect";
    throw TopologyError(os.str(), pairs[0].first, -1);
  }
}

}  // namespace

void FoamMesh::validate(const ValidateOptions& options) const {
  check_faces(*this, options);
  check_vertices(*this, options);
  check_edges(*this, options);
  if (options.check_volumes) check_volumes(*this);
  if (options.check_intersections) check_intersections(*this);
}

}  // namespace plateau
