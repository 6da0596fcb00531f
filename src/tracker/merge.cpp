// Merging two sheets that have come together: where a film of regions X|Z and a film of regions
// Z|Y (X != Y) face each other across Z closer than the merge distance, the thin layer of Z
// between them is squeezed out in one rewrite. The contact patch P1 of the first sheet becomes the
// shared wall X|Y, the patch P2 of the second sheet is removed, and a strip of Z|Y triangles joins
// the rim of the hole in the second sheet to the rim of the wall, which becomes a Plateau border
// of X, Y and Z. The whole contact patch is welded at once, so a first contact does not leave a
// point contact behind.
#include <algorithm>
#include <atomic>
#include <cstdint>
#include <limits>
#include <optional>
#include <map>
#include <set>
#include <sstream>

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"
#include "tracker/contact_ops.hpp"

namespace plateau {

namespace {

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, Vec3* closest) {
  // Closest point by projecting onto the plane, falling back to the edges outside the triangle.
  const Vec3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  if (nn > 0) {
    const Vec3 q = p - ((p - a).dot(n) / nn) * n;
    if ((b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 && (a - c).cross(q - c).dot(n) >= 0) {
      *closest = q;
      return (p - q).norm();
    }
  }
  double best = std::numeric_limits<double>::infinity();
  const Vec3* corners[3] = {&a, &b, &c};
  for (int k = 0; k < 3; ++k) {
    const Vec3& s = *corners[k];
    const Vec3& e = *corners[(k + 1) % 3];
    const Vec3 se = e - s;
    const double len2 = se.squaredNorm();
    const double t = len2 > 0 ? std::clamp((p - s).dot(se) / len2, 0.0, 1.0) : 0.0;
    const Vec3 q = s + t * se;
    const double d = (p - q).norm();
    if (d < best) {
      best = d;
      *closest = q;
    }
  }
  return best;
}

/// The two regions of a manifold vertex (all its faces separate the same pair), or nullopt.
std::optional<std::pair<Label, Label>> sheet_regions(const FoamMesh& mesh, Index v) {
  Label lo = 0;
  Label hi = 0;
  if (!single_film_at(mesh, VertexId(v), lo, hi)) return std::nullopt;
  return std::pair{lo, hi};
}

Vec3 face_normal2(const FoamMesh& mesh, Index f) {
  const Tri& t = mesh.tri(FaceId(f));
  return triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])), mesh.position(VertexId(t[2])));
}

/// Area-weighted normal of v's faces, pointing into region `into`.
Vec3 normal_into(const FoamMesh& mesh, Index v, Label into) {
  Vec3 n = Vec3::Zero();
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const Vec3 nf = face_normal2(mesh, f);
    n += mesh.labels(FaceId(f)).front == into ? nf : Vec3(-nf);
  }
  return n;
}

/// Hop distance from every vertex to the nearest junction or constrained vertex, capped at `cap`.
std::vector<int> hops_to_features(const FoamMesh& mesh, int cap) {
  const Index n = mesh.vertex_slots();
  std::vector<int> hops(static_cast<std::size_t>(n), cap);
  // The sources are found in parallel; then breadth first, one ring at a time, through the faces'
  // corners (a hop count does not depend on the order in which a ring is visited).
  std::vector<std::uint8_t> source(static_cast<std::size_t>(n), 0);
  tbb::parallel_for(tbb::blocked_range<Index>(0, n, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      source[static_cast<std::size_t>(v)] =
          mesh.alive(VertexId(v)) && (mesh.constrained(VertexId(v)) || !sheet_regions(mesh, v));
    }
  });
  std::vector<Index> ring, next;
  for (Index v = 0; v < n; ++v) {
    if (source[static_cast<std::size_t>(v)] == 0) continue;
    hops[static_cast<std::size_t>(v)] = 0;
    ring.push_back(v);
  }
  for (int d = 0; d + 1 < cap && !ring.empty(); ++d) {
    next.clear();
    for (const Index v : ring) {
      for (const Index f : mesh.vertex_faces(VertexId(v))) {
        for (const Index w : mesh.tri(FaceId(f))) {
          if (hops[static_cast<std::size_t>(w)] > d + 1) {
            hops[static_cast<std::size_t>(w)] = d + 1;
            next.push_back(w);
          }
        }
      }
    }
    ring.swap(next);
  }
  return hops;
}

/// Vertices within `rings` edges of v.
std::set<Index> ring_set(const FoamMesh& mesh, Index v, int rings) {
  std::set<Index> seen = {v};
  std::vector<Index> front = {v};
  for (int r = 0; r < rings; ++r) {
    std::vector<Index> next;
    for (Index u : front) {
      for (VertexId w : mesh.vertex_neighbors(VertexId(u))) {
        if (seen.insert(w.idx).second) next.push_back(w.idx);
      }
    }
    front = std::move(next);
  }
  return seen;
}

/// What a vertex near another sheet sees.
struct Contact {
  Label gap = 0;      ///< Z, the region between the sheets
  Label mine = 0;     ///< X, the vertex's region on the far side
  Label theirs = 0;   ///< Y, the other sheet's far region
  Index face = -1;    ///< the nearest face of the other sheet
  double distance = 0;
};

/// From the labels alone, whether a face with labels `face` could be in a merge contact with the
/// sheet between `regs`: some region of the sheet must lie on one side of the face, with different
/// regions beyond the two (else contact_with() refuses the face whatever the geometry). Faces of the
/// sheet's own pair of regions never qualify: a lone bubble has no merge to look for.
bool labels_can_meet(const FaceLabels& face, const std::pair<Label, Label>& regs) {
  const auto across = [&](Label gap) {
    return face.touches(gap) && face.other(gap) != (regs.first == gap ? regs.second : regs.first);
  };
  return across(regs.first) || across(regs.second);
}

/// The contact of film vertex v (sheet regions `regs`) with face f, closer than `radius` and
/// nearer than `best` (face < 0 if it is none): f not within `exclude_rings` of v (`near`, built
/// on first use), with the same region between them seen from both sides and different regions
/// beyond. The tests are all filters: the cheap geometric ones come first, the neighbourhood is
/// gathered only for faces that pass them.
Contact contact_with(const FoamMesh& mesh, Index v, const std::pair<Label, Label>& regs, Index f, double radius,
                     double best, const MergeSettings& s, std::optional<std::set<Index>>& near) {
  Contact none;
  const Tri& t = mesh.tri(FaceId(f));
  if (t[0] == v || t[1] == v || t[2] == v) return none;
  const FaceLabels fl = mesh.labels(FaceId(f));
  if (!labels_can_meet(fl, regs)) return none;
  const Vec3& p = mesh.position(VertexId(v));
  const Vec3& p0 = mesh.position(VertexId(t[0]));
  const Vec3& p1 = mesh.position(VertexId(t[1]));
  const Vec3& p2 = mesh.position(VertexId(t[2]));
  // Cheapest rejection: the face's box is farther than the radius along some axis.
  for (int k = 0; k < 3; ++k) {
    if (std::min({p0[k], p1[k], p2[k]}) > p[k] + radius || std::max({p0[k], p1[k], p2[k]}) < p[k] - radius) return none;
  }
  // Cheap rejection: farther than the radius from the face's plane.
  const Vec3 nf = face_normal2(mesh, f);
  const double nn = nf.norm();
  if (nn > 0 && std::abs((p - p0).dot(nf)) > radius * nn) return none;
  Vec3 q = p;
  const double d = point_triangle_distance(p, p0, p1, p2, &q);
  if (d >= radius || d >= best) return none;
  if (!near) near = ring_set(mesh, v, std::max(1, s.exclude_rings));
  if (near->count(t[0]) || near->count(t[1]) || near->count(t[2])) return none;
  // The region between them, seen from both sides, must be the same.
  const Label face_side = (p - q).dot(nf) > 0 ? fl.front : fl.back;
  const Vec3 nv = normal_into(mesh, v, regs.first);
  const Label vertex_side = (q - p).dot(nv) > 0 ? regs.first : regs.second;
  if (face_side != vertex_side) return none;
  const Label gap = face_side;
  const Label mine = regs.first == gap ? regs.second : regs.first;
  const Label theirs = fl.other(gap);
  if (mine == theirs) return none;  // equal outer regions: a pinch, not a merge
  return {gap, mine, theirs, f, d};
}

/// The nearest face of another sheet that faces film vertex v across a region, closer than
/// `radius` (face < 0 if none; see contact_with). Of equally near faces the lowest index wins.
Contact nearest_contact(const FoamMesh& mesh, Index v, double radius, const MergeSettings& s, const FaceGrid& grid) {
  Contact best;
  best.distance = std::numeric_limits<double>::infinity();
  const auto regs = sheet_regions(mesh, v);
  if (!regs) return best;
  const Vec3& p = mesh.position(VertexId(v));
  const Vec3 r = Vec3::Constant(radius);
  std::optional<std::set<Index>> near;
  for (Index f : grid.query(mesh, p - r, p + r)) {
    const Contact c = contact_with(mesh, v, *regs, f, radius, best.distance, s, near);
    if (c.face >= 0) best = c;
  }
  return best;
}

/// True if film vertex v of the sheet between `regs` has a contact closer than `radius`
/// (nearest_contact would find one).
bool has_contact(const FoamMesh& mesh, Index v, const std::pair<Label, Label>& regs, double radius,
                 const MergeSettings& s, const FaceGrid& grid) {
  const Vec3& p = mesh.position(VertexId(v));
  const Vec3 r = Vec3::Constant(radius);
  std::optional<std::set<Index>> near;
  const double inf = std::numeric_limits<double>::infinity();
  return grid.any_of(mesh, p - r, p + r,
                     [&](Index f) { return contact_with(mesh, v, regs, f, radius, inf, s, near).face >= 0; });
}

/// Whether a sheet between regions a and b could meet a face in a merge contact at all: some face
/// must have a or b on one side and another region than the sheet's other one on the other side
/// (labels_can_meet()), that is, a or b must bound faces with two different regions beyond. Found
/// per region in two parallel passes over the faces: the smallest region met across it, then
/// whether another one is (both independent of the order of the faces).
class MergePartners {
 public:
  explicit MergePartners(const FoamMesh& mesh) {
    const auto nl = static_cast<std::size_t>(std::max<Label>(static_cast<Label>(mesh.regions().size()), mesh.label_bound()));
    const Index nf = mesh.face_slots();
    using Range = tbb::blocked_range<Index>;
    constexpr Label kNone = std::numeric_limits<Label>::max();
    // Calls fn(r, o) for both sides r of every live face, o the region across.
    const auto each_side = [&](const Range& r, auto&& fn) {
      for (Index f = r.begin(); f < r.end(); ++f) {
        if (!mesh.alive(FaceId(f))) continue;
        const FaceLabels l = mesh.labels(FaceId(f));
        fn(l.front, l.back);
        fn(l.back, l.front);
      }
    };
    tbb::enumerable_thread_specific<std::vector<Label>> least([&] { return std::vector<Label>(nl, kNone); });
    tbb::parallel_for(Range(0, nf, 4096), [&](const Range& r) {
      std::vector<Label>& mine = least.local();
      each_side(r, [&](Label side, Label across) {
        Label& m = mine[static_cast<std::size_t>(side)];
        m = std::min(m, across);
      });
    });
    std::vector<Label> first(nl, kNone);
    for (const auto& part : least) {
      for (std::size_t k = 0; k < nl; ++k) first[k] = std::min(first[k], part[k]);
    }
    tbb::enumerable_thread_specific<std::vector<std::uint8_t>> other([&] { return std::vector<std::uint8_t>(nl, 0); });
    tbb::parallel_for(Range(0, nf, 4096), [&](const Range& r) {
      std::vector<std::uint8_t>& mine = other.local();
      each_side(r, [&](Label side, Label across) {
        if (across != first[static_cast<std::size_t>(side)]) mine[static_cast<std::size_t>(side)] = 1;
      });
    });
    several_.assign(nl, 0);
    for (const auto& part : other) {
      for (std::size_t k = 0; k < nl; ++k) several_[k] |= part[k];
    }
  }
  [[nodiscard]] bool any(const std::pair<Label, Label>& regs) const {
    return several_[static_cast<std::size_t>(regs.first)] != 0 || several_[static_cast<std::size_t>(regs.second)] != 0;
  }

 private:
  std::vector<std::uint8_t> several_;  ///< per region: faces with two different regions across it
};

/// The face's winding in the orientation whose front is `front` (reversed if needed).
Tri canonical(const FoamMesh& mesh, Index f, Label front) {
  Tri t = mesh.tri(FaceId(f));
  if (mesh.labels(FaceId(f)).front != front) std::swap(t[1], t[2]);
  return t;
}

/// The boundary of a disc-shaped patch as one directed loop (the patch faces wound with front
/// `front`), or empty when the patch is not a disc bounded by a single simple loop.
std::vector<Index> patch_loop(const FoamMesh& mesh, const std::set<Index>& patch, Label front) {
  std::map<Index, Index> next;
  for (Index f : patch) {
    const Tri t = canonical(mesh, f, front);
    for (int k = 0; k < 3; ++k) {
      const Index a = t[k];
      const Index b = t[(k + 1) % 3];
      bool inside = false;
      for (FaceId g : mesh.edge_faces(VertexId(a), VertexId(b))) {
        if (g.idx != f && patch.count(g.idx)) inside = true;
      }
      if (inside) continue;
      if (!next.emplace(a, b).second) return {};  // a vertex where the rim touches itself
    }
  }
  if (next.empty()) return {};
  std::vector<Index> loop;
  Index v = next.begin()->first;
  do {
    loop.push_back(v);
    const auto it = next.find(v);
    if (it == next.end() || loop.size() > next.size()) return {};
    v = it->second;
  } while (v != loop.front());
  if (loop.size() != next.size()) return {};  // several loops: not a disc
  return loop;
}

/// Faces (ids) of one sheet all of whose vertices are in `members`, grouped into edge-connected
/// components.
std::vector<std::set<Index>> patches_of(const FoamMesh& mesh, const std::map<Index, Contact>& members) {
  std::set<Index> faces;
  for (const auto& [v, c] : members) {
    for (Index f : mesh.vertex_faces(VertexId(v))) {
      const Tri& t = mesh.tri(FaceId(f));
      bool all = true;
      for (Index u : t) {
        const auto it = members.find(u);
        all = all && it != members.end() && it->second.gap == c.gap && it->second.mine == c.mine;
      }
      if (all) faces.insert(f);
    }
  }
  std::vector<std::set<Index>> out;
  std::set<Index> done;
  for (Index f0 : faces) {
    if (done.count(f0)) continue;
    std::set<Index> comp;
    std::vector<Index> stack = {f0};
    done.insert(f0);
    while (!stack.empty()) {
      const Index f = stack.back();
      stack.pop_back();
      comp.insert(f);
      const Tri& t = mesh.tri(FaceId(f));
      for (int k = 0; k < 3; ++k) {
        for (FaceId g : mesh.edge_faces(VertexId(t[k]), VertexId(t[(k + 1) % 3]))) {
          if (faces.count(g.idx) && done.insert(g.idx).second) stack.push_back(g.idx);
        }
      }
    }
    out.push_back(std::move(comp));
  }
  return out;
}

}  // namespace

MergeReport merge_sheets(FoamMesh& mesh, const MergeSettings& s, const RewriteRules& rules, FaceGrid* grid,
                         std::vector<std::string>* log) {
  MergeReport rep;
  for (int round = 0; round < s.max_merges; ++round) {
    // 1. Vertices of a sheet near a facing, topologically distant sheet.
    const std::vector<int> hops = hops_to_features(mesh, s.feature_rings);
    // A merge starts only where some vertex is within the merge distance: that is looked for
    // first, in parallel and with the smaller search radius (most steps have no contact at all).
    // Sheets that no face could meet in a merge are passed over (a lone bubble's are all).
    std::atomic<bool> triggered = false;
    const MergePartners partners(mesh);
    tbb::parallel_for(tbb::blocked_range<Index>(0, mesh.vertex_slots(), kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      for (Index v = r.begin(); v < r.end() && !triggered.load(std::memory_order_relaxed); ++v) {
        if (!mesh.alive(VertexId(v)) || hops[v] < s.feature_rings) continue;
        const auto regs = sheet_regions(mesh, v);
        if (!regs || !partners.any(*regs)) continue;
        if (has_contact(mesh, v, *regs, s.merge_distance, s, *grid)) triggered = true;
      }
    });
    if (!triggered) break;
    std::map<Index, Contact> contact;
    for (Index v = 0; v < mesh.vertex_slots(); ++v) {
      if (!mesh.alive(VertexId(v)) || hops[v] < s.feature_rings) continue;
      const Contact best = nearest_contact(mesh, v, s.patch_distance, s, *grid);
      if (best.face >= 0) contact[v] = best;
    }

    // 2. Contact patches, paired with the patch of the sheet they face.
    const std::vector<std::set<Index>> patches = patches_of(mesh, contact);
    std::map<Index, std::size_t> patch_of_face;
    for (std::size_t k = 0; k < patches.size(); ++k) {
      for (Index f : patches[k]) patch_of_face[f] = k;
    }
    bool merged = false;
    for (std::size_t k = 0; k < patches.size() && !merged; ++k) {
      // Only patches that touch a vertex within the merge distance start a merge.
      const std::set<Index>& p1 = patches[k];
      std::map<std::size_t, int> votes;
      bool close = false;
      Contact c1;
      for (Index f : p1) {
        for (Index v : mesh.tri(FaceId(f))) {
          const Contact& c = contact.at(v);
          c1 = c;
          if (c.distance < s.merge_distance) close = true;
          for (Index u : mesh.tri(FaceId(c.face))) {
            for (Index g : mesh.vertex_faces(VertexId(u))) {
              const auto it = patch_of_face.find(g);
              if (it != patch_of_face.end() && it->second != k) ++votes[it->second];
            }
          }
        }
      }
      if (!close || votes.empty()) continue;
      const std::size_t k2 = std::max_element(votes.begin(), votes.end(), [](const auto& a, const auto& b) {
                               return a.second < b.second || (a.second == b.second && a.first > b.first);
                             })->first;
      const std::set<Index>& p2 = patches[k2];
      const Label X = c1.mine;
      const Label Y = c1.theirs;
      const Label Z = c1.gap;
      const Contact& c2 = contact.at(mesh.tri(FaceId(*p2.begin()))[0]);
      if (c2.gap != Z || c2.mine != Y || c2.theirs != X) continue;
      // The larger patch becomes the wall (fewer vertices vanish, the wall covers the contact).
      const bool swap = p2.size() > p1.size();
      const std::set<Index>& wall = swap ? p2 : p1;
      const std::set<Index>& gone = swap ? p1 : p2;
      const Label wall_far = swap ? Y : X;
      const Label gone_far = swap ? X : Y;
      const std::vector<Index> rim_a = patch_loop(mesh, wall, wall_far);
      const std::vector<Index> rim_b = patch_loop(mesh, gone, gone_far);
      if (rim_a.empty() || rim_b.empty()) {
        ++rep.refused;
        if (log) log->push_back("merge refused: a contact patch is not a disc");
        continue;
      }
      std::set<Index> shared;
      for (Index v : rim_a) shared.insert(v);
      bool overlap = false;
      for (Index v : rim_b) overlap = overlap || shared.count(v) > 0;
      if (overlap) continue;

      Rewrite r;
      for (Index f : wall) {
        FaceLabels l = mesh.labels(FaceId(f));
        if (l.front == Z) l.front = gone_far;
        if (l.back == Z) l.back = gone_far;
        r.remove_faces.push_back(f);
        r.add_faces.push_back({mesh.tri(FaceId(f)), l, f});
      }
      for (Index f : gone) r.remove_faces.push_back(f);
      // Vertices of the removed patch inside its rim disappear.
      std::set<Index> rim_b_set(rim_b.begin(), rim_b.end());
      std::set<Index> gone_vertices;
      for (Index f : gone) {
        for (Index v : mesh.tri(FaceId(f))) {
          if (!rim_b_set.count(v)) gone_vertices.insert(v);
        }
      }
      bool interior = true;  // each removed vertex must have all its faces in the patch
      for (Index v : gone_vertices) {
        for (Index f : mesh.vertex_faces(VertexId(v))) interior = interior && gone.count(f) > 0;
      }
      if (!interior) continue;
      r.remove_vertices.assign(gone_vertices.begin(), gone_vertices.end());
      {
        // Zip the rims: A forwards, B backwards (the two rims run in opposite senses), each strip
        // face wound so that its front is `gone_far` (as the removed sheet was).
        const std::size_t n = rim_a.size();
        const std::size_t m = rim_b.size();
        const auto pa = [&](std::size_t i) { return mesh.position(VertexId(rim_a[i % n])); };
        std::size_t j0 = 0;
        double best = std::numeric_limits<double>::infinity();
        for (std::size_t j = 0; j < m; ++j) {
          const double d = (mesh.position(VertexId(rim_b[j])) - pa(0)).squaredNorm();
          if (d < best) {
            best = d;
            j0 = j;
          }
        }
        const auto b_at = [&](std::size_t step) { return rim_b[(j0 + m - (step % m)) % m]; };
        const FaceLabels strip{gone_far, Z};
        std::size_t i = 0;
        std::size_t j = 0;
        while (i < n || j < m) {
          const Index ac = rim_a[i % n];
          const Index bc = b_at(j);
          bool advance_a;
          if (i == n) advance_a = false;
          else if (j == m) advance_a = true;
          else {
            const double da = (pa(i + 1) - mesh.position(VertexId(bc))).squaredNorm();
            const double db = (pa(i) - mesh.position(VertexId(b_at(j + 1)))).squaredNorm();
            advance_a = da <= db;
          }
          if (advance_a) {
            r.add_faces.push_back({{ac, rim_a[(i + 1) % n], bc}, strip, -1});
            ++i;
          } else {
            r.add_faces.push_back({{b_at(j + 1), bc, ac}, strip, -1});
            ++j;
          }
        }
      }
      {
        RewriteRules relaxed = rules;
        relaxed.min_angle_rad = 0;
        relaxed.max_angle_rad = 3.14159;
        relaxed.min_area = 0;
        const std::string why = apply_rewrite(mesh, r, relaxed, grid);
        if (!why.empty()) {
          ++rep.refused;
          if (log) log->push_back("merge refused: " + why);
          continue;
        }
      }
      ++rep.merges;
      merged = true;
      if (log) {
        std::ostringstream os;
        os << "merge: films of regions " << X << "|" << Z << " and " << Z << "|" << Y << " welded into a wall "
           << X << "|" << Y << " (" << wall.size() << " faces)";
        log->push_back(os.str());
      }
    }
    if (!merged) break;
  }
  return rep;
}

}  // namespace plateau
