// Collision-safe advance without continuous collision detection: the displacement limiter and the
// exact freeze fallback.
//
// Limiter. For a point p and a triangle q (or two edges) that share no vertex, at distance d before
// the move, linear motion of the corners changes their separation by a convex combination of the
// corner displacement differences, so the distance shrinks by at most
//   b = min( max |D_p - D_qi| , |D_p| + max |D_qi| ).
// Requiring b < d - δ for every such pair keeps every pair at least δ apart along the whole
// straight-line path, so no two triangles can cross during the move. Violating pairs get their free
// vertices' displacements scaled down (the smallest factor wins per vertex), repeated until every
// pair holds; a pair that only constrained motion violates is reported.
//
// Cost. Only triangles whose swept boxes (grown by δ) overlap can hold such a pair; a corner grid
// meets each of those triangle pairs once and examines it on the spot, keeping only violating
// primitive pairs (sorted before they are applied, so the result does not depend on the thread
// count). Every triangle pair first gets a bound on how far any of its primitive pairs can close
// (through the triangles' mean displacements and spreads, or their largest ones) and is cleared at
// once if a lower bound on all of its non-sharing primitive distances exceeds that plus δ:
// - sharing an edge ab (third corners c, d, opening angle φ between the half-planes, σ = sin φ, or 1
//   when φ ≥ 90°): a point at height t above line ab on one side is at least t σ from the other
//   side's half-plane, so c is at least h_c σ from triangle abd; for the edges bc and ad, if their
//   points x, y are ε apart then both heights are at most ε/σ, which bounds how far their
//   projections on ab can have come from the far ends: ε ≥ L σ / (σ + |cot ∠b of abc| + |cot ∠a
//   of abd|) (and likewise for ac and bd);
// - sharing one corner a: every non-sharing primitive pair has one side on the edge opposite a in
//   one triangle and the other side in the other triangle, so the distances from each opposite
//   edge to the other triangle bound them all (bounded below by the triangle's plane when both
//   ends are on one side, by the direction from its centroid to the edge's midpoint, or by its
//   bounding sphere);
// - sharing nothing: the bounding spheres, or the direction between the centroids.
// Before any pair, each vertex whose faces form one closed fan that projects onto a plane as a
// star (see star_clears()) gets one bound for all of its pairs of faces: seen along the fan's mean
// normal, the faces are sectors around the vertex; every non-sharing primitive pair of two of them
// has one side on the far edge of a face or on a side ray of the other's sector, so its distance
// is at least that edge's distance r from the vertex times sin(min(gap, 90°)), the angle between
// them being at least the narrowest sector. If that exceeds the largest relative motion in the
// closed ring (twice the largest move relative to the vertex) plus δ, with room for rounding, no
// pair of faces sharing only that vertex, or an edge through it, holds a primitive pair that could
// close, and they are skipped.
// Pairs that are not cleared fall back to cheap per-primitive bounds and then exact distances.
// After a round of scaling only the triangle pairs around scaled vertices are examined again,
// with those triangles' motion bounds recomputed (a shortened move can make a pair's relative
// motion larger, not only smaller).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/enumerable_thread_specific.h>

#include <algorithm>
#include <array>
#include <cstdint>
#include <span>
#include <cmath>
#include <limits>

#include "flow/limiter_detail.hpp"
#include "geometry/spatial_grid.hpp"
#include "plateau/flow.hpp"
#include "plateau/intersect.hpp"
#include "plateau/mesh.hpp"
#include "util/vectors.hpp"

namespace plateau {

namespace {

double point_segment_distance(const Vec3& p, const Vec3& a, const Vec3& b) {
  const Vec3 ab = b - a;
  const double len2 = ab.squaredNorm();
  const double t = len2 > 0 ? std::clamp((p - a).dot(ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - p).norm();
}

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  if (nn > 0) {
    // Inside the prism over the triangle: the distance to its plane.
    const bool inside = (b - a).cross(p - a).dot(n) >= 0 && (c - b).cross(p - b).dot(n) >= 0 &&
                        (a - c).cross(p - c).dot(n) >= 0;
    if (inside) return std::abs((p - a).dot(n)) / std::sqrt(nn);
  }
  return std::min({point_segment_distance(p, a, b), point_segment_distance(p, b, c),
                   point_segment_distance(p, c, a)});
}

double segment_segment_distance(const Vec3& p1, const Vec3& q1, const Vec3& p2, const Vec3& q2) {
  const Vec3 d1 = q1 - p1;
  const Vec3 d2 = q2 - p2;
  const Vec3 r = p1 - p2;
  const double a = d1.squaredNorm();
  const double e = d2.squaredNorm();
  const double f = d2.dot(r);
  constexpr double kTiny = 1e-300;
  double s = 0;
  double t = 0;
  if (a <= kTiny && e <= kTiny) return r.norm();
  if (a <= kTiny) {
    t = std::clamp(f / e, 0.0, 1.0);
  } else {
    const double c = d1.dot(r);
    if (e <= kTiny) {
      s = std::clamp(-c / a, 0.0, 1.0);
    } else {
      const double b = d1.dot(d2);
      const double denom = a * e - b * b;
      s = denom > 0 ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
      t = (b * s + f) / e;
      if (t < 0) {
        t = 0;
        s = std::clamp(-c / a, 0.0, 1.0);
      } else if (t > 1) {
        t = 1;
        s = std::clamp((b - c) / a, 0.0, 1.0);
      }
    }
  }
  return (p1 + s * d1 - p2 - t * d2).norm();
}

/// A point-triangle (v[0] against v[1..3]) or edge-edge (v[0]v[1] against v[2]v[3]) pair.
struct Primitive {
  bool edges = false;
  std::array<Index, 4> v{};
  double gap = 0;  ///< distance before the move
  auto operator<=>(const Primitive& o) const {
    if (auto c = edges <=> o.edges; c != 0) return c;
    return v <=> o.v;
  }
  bool operator==(const Primitive& o) const { return edges == o.edges && v == o.v; }
};

/// How much the pair's distance can shrink under displacements `d`: from the relative motion of
/// the corners, and from their absolute motion (which scaling can only lower).
struct Bounds {
  double relative = 0;
  double absolute = 0;
  [[nodiscard]] double best() const { return std::min(relative, absolute); }
};
Bounds closing_bounds(const Primitive& p, const std::vector<Vec3>& d) {
  double rel = 0;
  double mine = 0;
  double theirs = 0;
  if (p.edges) {
    for (int i = 0; i < 2; ++i) {
      mine = std::max(mine, d[p.v[i]].norm());
      for (int j = 2; j < 4; ++j) rel = std::max(rel, (d[p.v[i]] - d[p.v[j]]).norm());
    }
    for (int j = 2; j < 4; ++j) theirs = std::max(theirs, d[p.v[j]].norm());
  } else {
    mine = d[p.v[0]].norm();
    for (int j = 1; j < 4; ++j) {
      theirs = std::max(theirs, d[p.v[j]].norm());
      rel = std::max(rel, (d[p.v[0]] - d[p.v[j]]).norm());
    }
  }
  return {rel, mine + theirs};
}

/// Three floats, read as a Vec3.
struct Float3 {
  std::array<float, 3> c{};
  Float3() = default;
  explicit Float3(const Vec3& v)
      : c{static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())} {}
  [[nodiscard]] Vec3 vec() const { return {c[0], c[1], c[2]}; }
};

/// How far the stored normal may be from the unit normal computed in double: its components are
/// rounded to floats (at most 2^-24 of the vector's length in all), with room to spare.
constexpr double kNormalError = 1e-7;

/// Everything the pair test reads of a triangle, in one cache line. The floats bound what they
/// stand for from the safe side:
/// - before the move, every corner is within `radius` of `centre` (rounded up about the stored
///   centre); `normal` is within kNormalError of the unit normal (zero if degenerate), and
///   `twice_area` is twice the area rounded down (the area is below the next float up);
/// - of the current displacements, every corner's is within `spread` of `mean` (about the stored
///   mean), and none is longer than `largest`.
struct alignas(64) FaceData {
  Tri tri{};
  Float3 centre;
  Float3 normal;
  float radius = 0;
  float twice_area = 0;
  Float3 mean;
  float spread = 0;
  float largest = 0;
};
static_assert(sizeof(FaceData) == 64);

/// The shape part of face data, from the positions before the move.
void set_face_shape(FaceData& fd, const Tri& t, std::span<const Vec3> x) {
  fd.tri = t;
  fd.centre = Float3((x[t[0]] + x[t[1]] + x[t[2]]) / 3.0);
  const Vec3 c = fd.centre.vec();
  fd.radius = float_at_least(std::max({(x[t[0]] - c).norm(), (x[t[1]] - c).norm(), (x[t[2]] - c).norm()}));
  const Vec3 n = (x[t[1]] - x[t[0]]).cross(x[t[2]] - x[t[0]]);
  const double twice_area = n.norm();
  fd.twice_area = float_at_most(twice_area);
  fd.normal = twice_area > 0 ? Float3(n / twice_area) : Float3(Vec3::Zero());
}

/// The motion part of face data, from the current displacements.
void set_face_motion(FaceData& fd, const std::vector<Vec3>& d) {
  const Tri& t = fd.tri;
  fd.mean = Float3((d[t[0]] + d[t[1]] + d[t[2]]) / 3.0);
  const Vec3 mean = fd.mean.vec();
  double spread = 0;
  double largest = 0;
  for (const Index v : t) {
    spread = std::max(spread, (d[v] - mean).norm());
    largest = std::max(largest, d[v].norm());
  }
  fd.spread = float_at_least(spread);
  fd.largest = float_at_least(largest);
}

/// Twice the area rounded down, and a bound above it.
double area_below(const FaceData& fd) { return fd.twice_area; }
double area_above(const FaceData& fd) { return float_up(fd.twice_area); }

/// A lower bound on the distance of point p from the plane of triangle fd (with its corner r on
/// it), allowing for the stored normal's error.
double plane_distance_below(const FaceData& fd, const Vec3& r, const Vec3& p) {
  const Vec3 off = p - r;
  return std::abs(off.dot(fd.normal.vec())) - kNormalError * off.cwiseAbs().sum();
}

}  // namespace

namespace detail {

bool star_clears(std::span<const Index> faces, std::span<const Tri> tris, Index a, std::span<const Vec3> x,
                 std::span<const Vec3> d, double delta) {
  constexpr std::size_t kMaxFaces = 32;
  const std::size_t k = faces.size();
  if (k < 4 || k > kMaxFaces) return false;  // under four faces, no two share only a
  const Vec3 xa = x[static_cast<std::size_t>(a)];
  const Vec3 da = d[static_cast<std::size_t>(a)];
  // The other two corners of each face. In one closed fan each is a corner of exactly two of the
  // faces: that is asked first, before any geometry (it turns down the junctions' vertices).
  std::array<Index, kMaxFaces> from, to;  // the first k entries are written before any is read
  for (std::size_t i = 0; i < k; ++i) {
    const Tri& t = tris[static_cast<std::size_t>(faces[i])];
    const int c = t[0] == a ? 0 : (t[1] == a ? 1 : 2);
    from[i] = t[(c + 1) % 3];
    to[i] = t[(c + 2) % 3];
  }
  for (std::size_t i = 0; i < k; ++i) {
    int seen_from = 0;
    int seen_to = 0;
    for (std::size_t j = 0; j < k; ++j) {
      seen_from += (from[j] == from[i] ? 1 : 0) + (to[j] == from[i] ? 1 : 0);
      seen_to += (from[j] == to[i] ? 1 : 0) + (to[j] == to[i] ? 1 : 0);
    }
    if (seen_from != 2 || seen_to != 2) return false;
  }
  // Relative to a, and their cross product; the fan's normal (the faces' area vectors, each
  // turned to agree with the first).
  std::array<Vec3, kMaxFaces> p, q, m;
  Vec3 n = Vec3::Zero();
  for (std::size_t i = 0; i < k; ++i) {
    p[i] = x[static_cast<std::size_t>(from[i])] - xa;
    q[i] = x[static_cast<std::size_t>(to[i])] - xa;
    m[i] = p[i].cross(q[i]);
    n += m[i].dot(m[0]) < 0 ? Vec3(-m[i]) : m[i];
  }
  const double nn = n.norm();
  if (!(nn > 0)) return false;
  n /= nn;
  // A direction across n, for the side of a line through a that a point is on.
  int axis = 0;
  for (int j = 1; j < 3; ++j) {
    if (std::abs(n[j]) < std::abs(n[axis])) axis = j;
  }
  const Vec3 across = n.cross(Vec3::Unit(axis));
  // Seen along n, each face is a sector turning counterclockwise from `from` to `to` (the 2-D
  // cross product of two points is the triple product with n, their dot product and lengths those
  // of the parts across n), by less than a half-turn and by a sine of at least 1e-4 (so that its
  // sense is certain). Gathered: the smallest distance of a far edge's line from the vertex, the
  // smallest sine (1 past a right angle), and how many sectors pass from the negative to the
  // non-negative side of `across` (once per turn of the chain around a, on one half of the line
  // through a across which `across` points).
  double r2 = std::numeric_limits<double>::infinity();
  double s2 = 1;
  int crossings = 0;
  double scale = 0;
  for (std::size_t i = 0; i < k; ++i) {
    double cr = n.dot(m[i]);
    if (cr < 0) {
      std::swap(p[i], q[i]);
      std::swap(from[i], to[i]);
      cr = -cr;
    }
    const double pn = p[i].dot(n);
    const double qn = q[i].dot(n);
    const double pp = p[i].squaredNorm() - pn * pn;
    const double qq = q[i].squaredNorm() - qn * qn;
    const double cr2 = cr * cr;
    if (!(cr2 >= 1e-8 * pp * qq) || !(pp > 0 && qq > 0)) return false;
    const double dot = p[i].dot(q[i]) - pn * qn;
    if (dot > 0) s2 = std::min(s2, cr2 / (pp * qq));
    const double en = qn - pn;
    r2 = std::min(r2, cr2 / ((q[i] - p[i]).squaredNorm() - en * en));
    if (p[i].dot(across) < 0 && q[i].dot(across) >= 0) ++crossings;
    scale = std::max({scale, p[i].squaredNorm(), q[i].squaredNorm()});
  }
  if (crossings != 1) return false;
  // One closed chain: with every corner in two faces, distinct starts make each the end of exactly
  // one sector; with every sector turning the same way and the chain winding once around the
  // vertex, the sectors meet only along their shared sides.
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = i + 1; j < k; ++j) {
      if (from[j] == from[i]) return false;
    }
  }
  // The largest move in the ring relative to a's (every ring vertex starts one sector).
  double rho2 = 0;
  for (std::size_t i = 0; i < k; ++i) rho2 = std::max(rho2, (d[static_cast<std::size_t>(from[i])] - da).squaredNorm());
  // Projection does not lengthen distances: every non-sharing primitive pair of two faces sharing
  // only a, or an edge through a, is at least sqrt(r2 s2) apart, and closes by at most 2 rho. The
  // relative margins (and the absolute one, against the rounding of coordinates far from the
  // origin) are far beyond the rounding of this bound and of the pair tests' own distances and
  // closing bounds.
  const double apart = std::sqrt(r2 * s2) * (1 - 1e-6) - 1e-12 * (std::sqrt(scale) + xa.cwiseAbs().maxCoeff());
  return apart > 2 * std::sqrt(rho2) * (1 + 1e-6) + delta;
}

}  // namespace detail

namespace {

/// The triangle pair test: finds the primitive pairs of two triangles that the current
/// displacements would bring within δ.
class PairExaminer {
 public:
  PairExaminer(std::span<const Vec3> before, const std::vector<Vec3>& disp,
               const std::vector<FaceData>& faces, const std::vector<std::uint8_t>& star_clear, double delta)
      : x_(before), disp_(disp), faces_(faces), star_clear_(star_clear), delta_(delta) {}

  /// Calls keep(p) for every violating primitive pair p of triangles fi and gi.
  template <class Keep>
  void examine(Index fi, Index gi, const Keep& keep) const {
    const FaceData& df = faces_[fi];
    const FaceData& dg = faces_[gi];
    const Tri& f = df.tri;
    const Tri& g = dg.tri;
    int shared = 0;
    int in_f[3] = {0, 0, 0};
    int in_g[3] = {0, 0, 0};
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) {
        if (f[i] != g[j]) continue;
        in_f[shared] = i;
        in_g[shared] = j;
        ++shared;
      }
    }
    if (shared == 3) return;  // the same corners: no primitive pair shares nothing
    // Pairs around a clear star (sharing its centre only, or an edge through it).
    if (shared == 1 && star_clear_[static_cast<std::size_t>(f[in_f[0]])] != 0) return;
    if (shared == 2 && (star_clear_[static_cast<std::size_t>(f[in_f[0]])] != 0 ||
                        star_clear_[static_cast<std::size_t>(f[in_f[1]])] != 0)) {
      return;
    }
    // No corner of one triangle moves relative to a corner of the other by more than `closing`
    // (through the means, or by the sum of absolute moves): no distance between them shrinks more.
    const double closing =
        std::min(static_cast<double>(df.spread) + dg.spread + (df.mean.vec() - dg.mean.vec()).norm(),
                 static_cast<double>(df.largest) + dg.largest);
    const double reach = closing + delta_;
    if (shared == 0) {
      const Vec3 towards = dg.centre.vec() - df.centre.vec();
      if (towards.norm() - df.radius - dg.radius > reach) return;
      if (apart_along(towards, f, g, reach)) return;
    } else if (shared == 1) {
      if (edge_clear(f[(in_f[0] + 1) % 3], f[(in_f[0] + 2) % 3], gi, reach) &&
          edge_clear(g[(in_g[0] + 1) % 3], g[(in_g[0] + 2) % 3], fi, reach)) {
        return;
      }
    } else {
      const Index a = f[in_f[0]];
      const Index b = f[in_f[1]];
      const Index c = f[3 - in_f[0] - in_f[1]];
      const Index d = g[3 - in_g[0] - in_g[1]];
      if (hinge_clear(a, b, c, d, fi, gi, reach)) return;
    }
    primitives(fi, gi, reach, keep);
  }

 private:
  /// True if, along direction u, every point of `far` lies more than `reach` beyond every point
  /// of `near` (a separating direction: no distance between them is smaller).
  template <std::size_t N, std::size_t M>
  [[nodiscard]] bool apart_along(const Vec3& u, const std::array<Index, N>& near,
                                 const std::array<Index, M>& far, double reach) const {
    double top = -std::numeric_limits<double>::infinity();
    double bottom = std::numeric_limits<double>::infinity();
    for (const Index v : near) top = std::max(top, u.dot(x_[v]));
    for (const Index v : far) bottom = std::min(bottom, u.dot(x_[v]));
    const double gap = bottom - top;
    return gap > 0 && gap * gap > reach * reach * u.squaredNorm();
  }

  /// True if segment pq is farther than `reach` from triangle k: by its plane, by the direction
  /// from its centroid to the segment's midpoint, or by its bounding sphere.
  [[nodiscard]] bool edge_clear(Index p, Index q, Index k, double reach) const {
    const FaceData& s = faces_[k];
    // Heights above the plane through a corner, each within its error bound of the true one.
    const Vec3& r = x_[s.tri[0]];
    const Vec3 n = s.normal.vec();
    const Vec3 op = x_[p] - r;
    const Vec3 oq = x_[q] - r;
    const double hp = n.dot(op);
    const double hq = n.dot(oq);
    const double ep = kNormalError * op.cwiseAbs().sum();
    const double eq = kNormalError * oq.cwiseAbs().sum();
    if ((hp - ep > reach && hq - eq > reach) || (hp + ep < -reach && hq + eq < -reach)) return true;
    const Vec3 c = s.centre.vec();
    const Vec3 towards = 0.5 * (x_[p] + x_[q]) - c;
    if (apart_along(towards, s.tri, std::array<Index, 2>{p, q}, reach)) return true;
    return point_segment_distance(c, x_[p], x_[q]) - s.radius > reach;
  }

  /// True if no non-sharing primitive pair of triangles abc (fi) and abd (gi) is within `reach`.
  [[nodiscard]] bool hinge_clear(Index a, Index b, Index c, Index d, Index fi, Index gi, double reach) const {
    // Twice the areas from below (heights, and the cotangents from above), and f's from above
    // too (the sine from below).
    const double area_f = area_below(faces_[fi]);
    const double area_g = area_below(faces_[gi]);
    const Vec3 ab = x_[b] - x_[a];
    const double len2 = ab.squaredNorm();
    if (!(area_f > 0 && area_g > 0 && len2 > 0)) return false;
    const double len = std::sqrt(len2);
    const Vec3 ac = x_[c] - x_[a];
    const Vec3 ad = x_[d] - x_[a];
    const double hc = area_f / len;  // heights of c and d above line ab
    const double hd = area_g / len;
    // sin of the opening angle, or 1 past a right angle (where the nearest point of the other
    // half-plane is on the hinge): c's distance from g's plane over its height.
    double sigma = 1;
    if (ac.dot(ad) * len2 - ac.dot(ab) * ad.dot(ab) > 0) {
      sigma = plane_distance_below(faces_[gi], x_[a], x_[c]) * len / area_above(faces_[fi]);
    }
    if (std::min(hc, hd) * sigma <= reach) return false;
    const Vec3 bc = x_[c] - x_[b];
    const Vec3 bd = x_[d] - x_[b];
    const double cot_fa = std::abs(ac.dot(ab)) / area_f;
    const double cot_fb = std::abs(bc.dot(ab)) / area_f;
    const double cot_ga = std::abs(ad.dot(ab)) / area_g;
    const double cot_gb = std::abs(bd.dot(ab)) / area_g;
    return len * sigma > reach * (sigma + cot_fb + cot_ga) && len * sigma > reach * (sigma + cot_fa + cot_gb);
  }

  template <class Keep>
  void consider(Primitive p, double lower, const Keep& keep, bool edges) const {
    // Only the exact distance can tell once the pair's own bound reaches the cheap lower bound.
    p.edges = edges;
    const double bound = closing_bounds(p, disp_).best();
    if (lower > bound + delta_) return;
    p.gap = edges ? segment_segment_distance(x_[p.v[0]], x_[p.v[1]], x_[p.v[2]], x_[p.v[3]])
                  : point_triangle_distance(x_[p.v[0]], x_[p.v[1]], x_[p.v[2]], x_[p.v[3]]);
    if (bound >= p.gap - delta_) keep(p);
  }

  template <class Keep>
  void primitives(Index fi, Index gi, double reach, const Keep& keep) const {
    const Tri& f = faces_[fi].tri;
    const Tri& g = faces_[gi].tri;
    for (int side = 0; side < 2; ++side) {
      const Tri& a = side == 0 ? f : g;
      const Tri& b = side == 0 ? g : f;
      const FaceData& sb = faces_[side == 0 ? gi : fi];
      for (const Index p : a) {
        if (shares(b, p)) continue;
        // Lower bounds on the distance: to the plane, and to the bounding sphere.
        const double plane = plane_distance_below(sb, x_[b[0]], x_[p]);
        if (plane > reach) continue;
        const double sphere = (x_[p] - sb.centre.vec()).norm() - sb.radius;
        if (sphere > reach) continue;
        Primitive prim;
        prim.v = {p, b[0], b[1], b[2]};
        consider(prim, std::max(plane, sphere), keep, false);
      }
    }
    for (int i = 0; i < 3; ++i) {
      const Index a0 = f[i];
      const Index a1 = f[(i + 1) % 3];
      for (int j = 0; j < 3; ++j) {
        const Index b0 = g[j];
        const Index b1 = g[(j + 1) % 3];
        if (a0 == b0 || a0 == b1 || a1 == b0 || a1 == b1) continue;
        // Lower bounds: through the midpoints and half-lengths, and the distance between the
        // carrying lines.
        const double apart = (0.5 * (x_[a0] + x_[a1] - x_[b0] - x_[b1])).norm() -
                             0.5 * (x_[a1] - x_[a0]).norm() - 0.5 * (x_[b1] - x_[b0]).norm();
        if (apart > reach) continue;
        double lines = 0;
        {
          const Vec3 n = (x_[a1] - x_[a0]).cross(x_[b1] - x_[b0]);
          const double nn = n.norm();
          if (nn > 0) {
            lines = std::abs((x_[b0] - x_[a0]).dot(n)) / nn;
            if (lines > reach) continue;
          }
        }
        Primitive prim;
        // Canonical order, so the same edge pair met through different faces is kept once.
        std::array<Index, 2> e1 = {std::min(a0, a1), std::max(a0, a1)};
        std::array<Index, 2> e2 = {std::min(b0, b1), std::max(b0, b1)};
        if (e2 < e1) std::swap(e1, e2);
        prim.v = {e1[0], e1[1], e2[0], e2[1]};
        consider(prim, std::max(apart, lines), keep, true);
      }
    }
  }

  static bool shares(const Tri& t, Index v) { return t[0] == v || t[1] == v || t[2] == v; }

  std::span<const Vec3> x_;
  const std::vector<Vec3>& disp_;
  const std::vector<FaceData>& faces_;
  const std::vector<std::uint8_t>& star_clear_;  ///< per vertex: its pairs of faces are clear
  double delta_;
};

/// The limiter's arrays, kept from one call to the next on the calling thread: allocating and
/// first touching them anew every sub-step would cost about as much as the work itself (they hold
/// some 180 bytes per triangle of the largest mesh seen, the grid included). Every entry read in
/// a call is written in that call first.
struct Workspace {
  std::vector<Vec3> disp;
  std::vector<Index> live;
  std::vector<spatial::FloatBox> boxes;  ///< swept boxes, grown by δ, rounded outwards
  std::vector<FaceData> faces;
  std::vector<double> factor;
  std::vector<std::uint8_t> dirty;
  std::vector<Index> dirty_faces;
  std::vector<std::uint8_t> star_clear;
  spatial::CornerGrid grid;

  /// The memory its arrays hold.
  [[nodiscard]] std::size_t bytes() const {
    return capacity_bytes(disp) + capacity_bytes(live) + capacity_bytes(boxes) + capacity_bytes(faces) +
           capacity_bytes(factor) + capacity_bytes(dirty) + capacity_bytes(dirty_faces) +
           capacity_bytes(star_clear) + grid.bytes();
  }
};

/// This thread's kept workspace, and whether a call on this thread is using it.
thread_local Workspace kept_workspace;
thread_local bool kept_in_use = false;

}  // namespace

void release_limiter_workspace(std::size_t from_bytes) {
  if (!kept_in_use && kept_workspace.bytes() >= from_bytes) kept_workspace = Workspace{};
}

LimiterReport limit_displacements(FoamMesh& mesh, std::span<const Vec3> before, double delta, double h) {
  LimiterReport rep;
  const Index nv = mesh.vertex_slots();
  const Index nf = mesh.face_slots();
  auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  // A call nested in this one on the same thread (a task picked up while this call waits for its
  // own) gets a fresh workspace rather than this call's.
  Workspace fresh;
  Workspace& ws = kept_in_use ? fresh : kept_workspace;
  struct Claim {
    bool* flag;
    bool had;
    ~Claim() { *flag = had; }
  } const claim{&kept_in_use, kept_in_use};
  kept_in_use = true;
  std::vector<Vec3>& disp = ws.disp;
  disp.resize(nv);
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v != r.end(); ++v) {
      disp[v] = mesh.alive(VertexId(v)) ? Vec3(pos[v] - before[v]) : Vec3::Zero();
    }
  });
  std::vector<Index>& live = ws.live;
  live.clear();
  for (Index f = 0; f < nf; ++f) {
    if (mesh.alive(FaceId(f))) live.push_back(f);
  }
  std::vector<spatial::FloatBox>& boxes = ws.boxes;
  std::vector<FaceData>& faces = ws.faces;
  boxes.resize(nf);
  faces.resize(nf);
  using Range = tbb::blocked_range<std::size_t>;
  tbb::parallel_for(Range(0, live.size(), kParallelGrain), [&](const Range& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      const Index f = live[i];
      const Tri& t = tris[f];
      spatial::Box b = spatial::triangle_box(before[t[0]], before[t[1]], before[t[2]]);
      const spatial::Box a = spatial::triangle_box(pos[t[0]], pos[t[1]], pos[t[2]]);
      b.lo = b.lo.cwiseMin(a.lo).array() - delta;
      b.hi = b.hi.cwiseMax(a.hi).array() + delta;
      boxes[f] = spatial::FloatBox(b);
      set_face_shape(faces[f], t, before);
      set_face_motion(faces[f], disp);
    }
  });
  // Triangle pairs whose swept boxes (grown by δ) overlap: only they can come within δ. Scaling
  // only shortens moves, so the boxes stay valid for every round.
  spatial::CornerGrid& grid = ws.grid;
  grid.rebuild(boxes, live);
  // Vertices whose pairs of faces sharing only them, or an edge through them, are all clear (see
  // star_clears()).
  std::vector<std::uint8_t>& star_clear = ws.star_clear;
  star_clear.resize(nv);
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v != r.end(); ++v) {
      star_clear[v] = mesh.alive(VertexId(v)) &&
                      detail::star_clears(mesh.vertex_faces(VertexId(v)), tris, v, before, disp, delta);
    }
  });
  const PairExaminer examiner(before, disp, faces, star_clear, delta);

  std::vector<double>& factor = ws.factor;
  factor.assign(nv, 1.0);
  std::vector<std::uint8_t>& dirty = ws.dirty;
  dirty.assign(nf, 0);
  std::vector<Index>& dirty_faces = ws.dirty_faces;
  dirty_faces.clear();
  // Scaling a vertex changes the relative motion of every pair it belongs to, so after each round
  // the triangle pairs around the scaled vertices are examined again, until a round scales nothing.
  for (int round = 0;; ++round) {
    tbb::enumerable_thread_specific<std::vector<Primitive>> local;
    // Violations are rare: the thread's list is looked up only when one is found.
    const auto keep = [&](const Primitive& p) { local.local().push_back(p); };
    if (round == 0) {
      grid.for_each_pair([&](Index f, Index g) { examiner.examine(f, g, keep); });
    } else {
      tbb::parallel_for(std::size_t{0}, dirty_faces.size(), [&](std::size_t k) {
        const Index f = dirty_faces[k];
        // A pair of two dirty triangles is examined from the lower one only.
        grid.for_each_overlap(boxes[f], [&](Index g) {
          if (g != f && !(dirty[g] && g < f)) examiner.examine(f, g, keep);
        });
      });
    }
    std::vector<Primitive> bad;
    for (const auto& part : local) bad.insert(bad.end(), part.begin(), part.end());
    std::sort(bad.begin(), bad.end());
    bad.erase(std::unique(bad.begin(), bad.end()), bad.end());
    rep.candidates += static_cast<Index>(bad.size());
    std::vector<Index> scaled;
    for (const Primitive& p : bad) {
      const double bound = closing_bounds(p, disp).best();
      const double allowed = p.gap - delta;
      if (bound < allowed) continue;  // fixed by an earlier scaling in this round
      // After a few rounds, freeze the pair's free vertices outright.
      const double s = (round < 8 && allowed > 0) ? 0.999 * allowed / bound : 0.0;
      bool any_free = false;
      for (const Index v : p.v) {
        if (mesh.constrained(VertexId(v)) || disp[v].isZero()) continue;
        any_free = true;
        factor[v] *= s;
        disp[v] *= s;
        scaled.push_back(v);
      }
      if (!any_free) ++rep.unresolved;
    }
    if (scaled.empty()) break;
    for (const Index f : dirty_faces) dirty[f] = 0;
    dirty_faces.clear();
    for (const Index v : scaled) {
      for (const Index f : mesh.vertex_faces(VertexId(v))) dirty_faces.push_back(f);
    }
    std::sort(dirty_faces.begin(), dirty_faces.end());
    dirty_faces.erase(std::unique(dirty_faces.begin(), dirty_faces.end()), dirty_faces.end());
    // The triangles' motion summaries follow the shortened moves (the means and spreads can grow).
    // So do the ring motions of the scaled vertices and their neighbours: their stars are no
    // longer taken as clear.
    for (const Index f : dirty_faces) {
      dirty[f] = 1;
      set_face_motion(faces[f], disp);
      for (const Index v : tris[f]) star_clear[v] = 0;
    }
  }
  for (Index v = 0; v < nv; ++v) {
    if (factor[v] == 1.0) continue;
    ++rep.limited;
    rep.min_factor = std::min(rep.min_factor, factor[v]);
    pos[v] = before[v] + disp[v];
    if (h > 0) mesh.velocity(VertexId(v)) = disp[v] / h;
  }
  return rep;
}

Index freeze_crossings(FoamMesh& mesh, std::span<const Vec3> before) {
  Index frozen = 0;
  auto pos = mesh.positions();
  std::vector<std::pair<Index, Index>> hits =
      find_intersecting_pairs(mesh.positions(), mesh.triangles(), mesh.face_alive());
  while (!hits.empty()) {
    std::vector<Index> query;
    bool changed = false;
    for (const auto& [a, b] : hits) {
      for (const Index f : {a, b}) {
        for (const Index v : mesh.tri(FaceId(f))) {
          if (pos[v] == before[v]) continue;
          pos[v] = before[v];
          mesh.velocity(VertexId(v)) = Vec3::Zero();
          ++frozen;
          changed = true;
          for (const Index g : mesh.vertex_faces(VertexId(v))) query.push_back(g);
        }
      }
    }
    // Nothing left to undo: the crossing was there before the move.
    if (!changed) break;
    std::sort(query.begin(), query.end());
    query.erase(std::unique(query.begin(), query.end()), query.end());
    hits = find_intersections_with(mesh.positions(), mesh.triangles(), mesh.face_alive(), query);
  }
  return frozen;
}

}  // namespace plateau
