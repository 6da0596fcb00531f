// Region components: after a pinch-off or a cascade of T1s one label may name several separate
// pockets of air, each of which must conserve its own volume. Each pocket becomes its own region.
//
// Every face has two sides, each belonging to one region. Around an edge, consecutive faces (in
// angular order) enclose a wedge; the two sides facing that wedge belong to the same pocket. The
// classes of sides joined this way are the closed shells. A shell of negative signed volume is the
// inner wall of a cavity (the region surrounds something) and belongs to the pocket around it.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <numeric>
#include <sstream>

#include "plateau/edges.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/topology_ops.hpp"

namespace plateau {

namespace {

/// Side node of face f: 2f is its back side, 2f + 1 its front side.
Index side_node(Index f, bool front) {
  return 2 * f + (front ? 1 : 0);
}

struct Sides {
  std::vector<Index> parent;
  explicit Sides(Index n) : parent(static_cast<std::size_t>(n)) {
    std::iota(parent.begin(), parent.end(), 0);
  }
  Index root(Index i) {
    while (parent[i] != i) i = parent[i] = parent[parent[i]];
    return i;
  }
  void join(Index a, Index b) {
    a = root(a);
    b = root(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
};

/// Joins the sides of faces that face a common wedge around each edge.
void join_wedges(const FoamMesh& mesh, const EdgeList& edges, Sides& sides) {
  for (Index e = 0; e < edges.size(); ++e) {
    const auto faces = edges.faces_of(e);
    if (faces.size() < 2) continue;
    const auto [a, b] = edges.ends[static_cast<std::size_t>(e)];
    if (faces.size() == 2) {
      // Both faces separate the same two regions: join the sides with equal labels.
      const FaceLabels l0 = mesh.labels(FaceId(faces[0]));
      const FaceLabels l1 = mesh.labels(FaceId(faces[1]));
      for (bool front : {false, true}) {
        const Label r = front ? l0.front : l0.back;
        if (l1.touches(r)) sides.join(side_node(faces[0], front), side_node(faces[1], l1.front == r));
      }
      continue;
    }
    const Vec3 axis = mesh.position(VertexId(b)) - mesh.position(VertexId(a));
    // Is the front side of f the one facing increasing angle about the axis?
    auto front_ahead = [&](Index f) {
      const Tri& t = mesh.tri(FaceId(f));
      const Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                          mesh.position(VertexId(t[2])));
      return n.dot(axis.cross(edge_conormal(mesh, t, a, b))) > 0;
    };
    const auto around = sort_faces_around_edge(mesh, a, b, faces);
    for (std::size_t k = 0; k < around.size(); ++k) {
      const Index f0 = around[k].face;
      const Index f1 = around[(k + 1) % around.size()].face;
      sides.join(side_node(f0, front_ahead(f0)), side_node(f1, !front_ahead(f1)));
    }
  }
}

/// Solid angle of triangle (a, b, c) seen from the origin (positive when its normal points away).
double solid_angle(const Vec3& a, const Vec3& b, const Vec3& c) {
  const double la = a.norm(), lb = b.norm(), lc = c.norm();
  const double num = a.dot(b.cross(c));
  const double den = la * lb * lc + a.dot(b) * lc + a.dot(c) * lb + b.dot(c) * la;
  return 2.0 * std::atan2(num, den);
}

struct Shell {
  std::vector<std::pair<Index, bool>> faces;  // (face, region on its front side), ascending face
  double volume = 0;                          // signed: positive for a pocket's outer wall
  std::vector<std::size_t> cavities;
};

/// Winding number of `shell` (oriented out of its region) about point p.
double winding(const FoamMesh& mesh, const Shell& shell, const Vec3& p) {
  double w = 0;
  for (const auto& [f, front] : shell.faces) {
    const Tri& t = mesh.tri(FaceId(f));
    const Vec3 a = mesh.position(VertexId(t[0])) - p;
    const Vec3 b = mesh.position(VertexId(t[1])) - p;
    const Vec3 c = mesh.position(VertexId(t[2])) - p;
    // The normal points into the front; out of the region when the region is the back.
    w += front ? -solid_angle(a, b, c) : solid_angle(a, b, c);
  }
  return w / (4.0 * std::numbers::pi);
}

Vec3 face_centroid(const FoamMesh& mesh, Index f) {
  const Tri& t = mesh.tri(FaceId(f));
  return (mesh.position(VertexId(t[0])) + mesh.position(VertexId(t[1])) + mesh.position(VertexId(t[2]))) /
         3.0;
}

/// Signed volume of each shell about the centre of their common bounding box.
void measure(const FoamMesh& mesh, std::vector<Shell>& shells) {
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity()), hi = -lo;
  for (const Shell& s : shells) {
    for (const auto& [f, front] : s.faces) {
      for (Index v : mesh.tri(FaceId(f))) {
        lo = lo.cwiseMin(mesh.position(VertexId(v)));
        hi = hi.cwiseMax(mesh.position(VertexId(v)));
      }
    }
  }
  const Vec3 c = 0.5 * (lo + hi);
  for (Shell& s : shells) {
    for (const auto& [f, front] : s.faces) {
      const Tri& t = mesh.tri(FaceId(f));
      const Vec3 a = mesh.position(VertexId(t[0])) - c;
      const Vec3 b = mesh.position(VertexId(t[1])) - c;
      const Vec3 d = mesh.position(VertexId(t[2])) - c;
      s.volume += (front ? -1.0 : 1.0) * a.dot(b.cross(d)) / 6.0;
    }
  }
}

/// The pockets of a region: indices into `shells` of each outer wall, with cavities attached.
std::vector<std::size_t> pockets(const FoamMesh& mesh, std::vector<Shell>& shells) {
  std::vector<std::size_t> outer, inner;
  for (std::size_t k = 0; k < shells.size(); ++k) (shells[k].volume > 0 ? outer : inner).push_back(k);
  if (outer.size() < 2) return outer;
  for (std::size_t c : inner) {
    const Vec3 p = face_centroid(mesh, shells[c].faces.front().first);
    // The innermost outer wall around the cavity; the largest pocket if none is (a broken mesh).
    std::size_t best = outer.front();
    double best_volume = std::numeric_limits<double>::infinity();
    for (std::size_t o : outer) {
      if (std::abs(winding(mesh, shells[o], p) - 1.0) < 0.5 && shells[o].volume < best_volume) {
        best = o;
        best_volume = shells[o].volume;
      }
    }
    if (!std::isfinite(best_volume)) {
      best = *std::max_element(outer.begin(), outer.end(), [&](std::size_t x, std::size_t y) {
        return shells[x].volume < shells[y].volume;
      });
    }
    shells[best].cavities.push_back(c);
  }
  return outer;
}

/// Gives the faces of `shell` the label `label` on the region's side.
void relabel(FoamMesh& mesh, const Shell& shell, Label label) {
  for (const auto& [f, front] : shell.faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    mesh.set_labels(FaceId(f), front ? FaceLabels{label, l.back} : FaceLabels{l.front, label});
  }
}

}  // namespace

int split_region_components(FoamMesh& mesh, std::vector<std::string>* log, const EdgeList* edges_now) {
  Sides sides(2 * mesh.face_slots());
  const EdgeList built = edges_now ? EdgeList{} : build_edges(mesh);
  join_wedges(mesh, edges_now ? *edges_now : built, sides);
  const RegionTable& regions = mesh.regions();
  const auto closed = [&regions](Label r) { return regions.contains(r) && regions.is_closed(r); };
  // Which closed regions have sides in more than one shell: the first shell root met per region,
  // then a flag. Only those regions are gathered below (a region of one shell keeps its label),
  // which in a steady foam is none of them.
  std::vector<Index> first_root(static_cast<std::size_t>(regions.size()), -1);
  std::vector<std::uint8_t> several(static_cast<std::size_t>(regions.size()), 0);
  bool any = false;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    for (bool front : {false, true}) {
      const Label r = front ? l.front : l.back;
      if (!closed(r)) continue;
      const Index root = sides.root(side_node(f.idx, front));
      Index& first = first_root[static_cast<std::size_t>(r)];
      if (first < 0) {
        first = root;
      } else if (first != root) {
        several[static_cast<std::size_t>(r)] = 1;
        any = true;
      }
    }
  }
  if (!any) return 0;
  // Shells of each such region, keyed by the root of their sides (faces ascending).
  std::map<Label, std::map<Index, Shell>> by_region;
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    for (bool front : {false, true}) {
      const Label r = front ? l.front : l.back;
      if (!closed(r) || several[static_cast<std::size_t>(r)] == 0) continue;
      by_region[r][sides.root(side_node(f.idx, front))].faces.emplace_back(f.idx, front);
    }
  }
  int added = 0;
  for (auto& [r, keyed] : by_region) {
    if (keyed.size() < 2) continue;
    std::vector<Shell> shells;
    for (auto& [root, s] : keyed) shells.push_back(std::move(s));
    // Shells in order of their smallest face.
    std::sort(shells.begin(), shells.end(),
              [](const Shell& a, const Shell& b) { return a.faces[0] < b.faces[0]; });
    measure(mesh, shells);
    const std::vector<std::size_t> outer = pockets(mesh, shells);
    if (outer.size() < 2) continue;
    std::vector<double> volume;
    double total = 0;
    for (std::size_t o : outer) {
      double v = shells[o].volume;
      for (std::size_t k : shells[o].cavities) v += shells[k].volume;
      volume.push_back(v);
      total += v;
    }
    // The largest pocket keeps the label (the first of equals: smaller face index).
    const std::size_t keep =
        static_cast<std::size_t>(std::max_element(volume.begin(), volume.end()) - volume.begin());
    const double target = mesh.regions()[r].target_volume;
    std::ostringstream os;
    os << "region " << r << " split into";
    for (std::size_t k = 0; k < outer.size(); ++k) {
      const double share = target * volume[k] / total;
      Label label = r;
      if (k == keep) {
        mesh.regions()[r].target_volume = share;
      } else {
        label = mesh.regions().add_closed(share);
        ++added;
        relabel(mesh, shells[outer[k]], label);
        for (std::size_t c : shells[outer[k]].cavities) relabel(mesh, shells[c], label);
      }
      os << " " << label << " (volume " << volume[k] << ")";
    }
    if (log) log->push_back(os.str());
  }
  return added;
}

}  // namespace plateau
