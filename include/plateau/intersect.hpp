// Exact intersection checks between triangles of a mesh, for keeping a surface free of crossings.
// Every answer is decided with exact predicates on the double coordinates (no tolerances).
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

/// Exact: true iff the closed triangles `a` and `b` (vertex indices into `pos`) have a common point
/// outside the convex hull of the vertices they share (shared = equal index):
///  - no shared vertex: any contact counts;
///  - one shared vertex: any common point other than that vertex counts;
///  - a shared edge: only overlap beyond that edge counts (a coplanar fold-over);
///  - all three shared: always true (a duplicated triangle).
/// Degenerate triangles (collinear or coincident corners) are treated as the segment or point they
/// cover. A triangle that repeats an index and whose distinct vertices are all shared lies inside
/// the shared hull and never intersects. Indices must be valid and coordinates finite.
bool triangles_intersect(const Tri& a, const Tri& b, std::span<const Vec3> pos);

/// The same test with the corners' positions given directly: `a` and `b` hold vertex keys (equal
/// key = shared vertex; the key's positions in `pa` and `pb` must then be equal) and `pa[k]`,
/// `pb[k]` the position of corner k. Coordinates must be finite.
bool triangles_intersect(const Tri& a, const std::array<Vec3, 3>& pa, const Tri& b,
                         const std::array<Vec3, 3>& pb);

/// Which side of the plane through triangle (p0, p1, p2) points lie on, for many points against one
/// plane: the plane's edge vectors and normal are worked out once, and each point then costs three
/// differences and two dot products. side(s) is the sign of ((p1 - p0) x (p2 - p0)) . (s - p0), the
/// orientation of (p0, p1, p2, s) as CGAL's orientation() signs it, where double arithmetic
/// decides it, else 0:
/// the evaluation's rounding error is below about 1e-15 times the sum of absolute products it
/// adds, and only values beyond 1e-12 times that sum are signed, so a nonzero answer is the exact
/// sign. A degenerate triangle (collinear corners) signs no point.
class PlaneSide {
 public:
  PlaneSide(const Vec3& p0, const Vec3& p1, const Vec3& p2) : origin_(p0) {
    const Vec3 a = p1 - p0;
    const Vec3 b = p2 - p0;
    normal_ = a.cross(b);
    weight_ = {std::abs(a.y() * b.z()) + std::abs(a.z() * b.y()), std::abs(a.z() * b.x()) + std::abs(a.x() * b.z()),
               std::abs(a.x() * b.y()) + std::abs(a.y() * b.x())};
  }
  [[nodiscard]] int side(const Vec3& s) const {
    const Vec3 t = s - origin_;
    const double det = normal_.dot(t);
    const double sum = weight_.dot(t.cwiseAbs());
    if (!(sum > 1e-280) || !std::isfinite(sum)) return 0;
    const double bound = 1e-12 * sum;
    return det > bound ? 1 : (det < -bound ? -1 : 0);
  }

 private:
  Vec3 origin_;
  Vec3 normal_;
  Vec3 weight_;  ///< per component of the offset, the sum of absolute products in the normal's
};

/// Exact: true iff the closed segment [p, q] and the closed triangle (a, b, c) have a common point.
/// Either may be degenerate (a point, or a triangle with collinear corners).
bool segment_intersects_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                                 const Vec3& c);

struct IntersectionOptions {
  /// 0 = find all pairs; otherwise stop once this many have been found.
  int max_pairs = 0;
};

/// All pairs (i, j), i < j, of alive triangles for which triangles_intersect holds, sorted
/// ascending without duplicates. `alive` holds one flag per triangle (nonzero = alive) or is empty
/// (all alive). With a positive `opt.max_pairs` at most that many pairs are returned, and the
/// result is empty iff no pair intersects; which pairs are returned is then unspecified.
std::vector<std::pair<Index, Index>> find_intersecting_pairs(
    std::span<const Vec3> pos, std::span<const Tri> tris, std::span<const std::uint8_t> alive = {},
    IntersectionOptions opt = {});

/// The intersecting pairs (i, j), i < j, sorted and unique, in which at least one triangle is in
/// `query` (duplicates in `query` are ignored): each alive query triangle is checked against every
/// alive triangle of `tris`, other query triangles included. Dead query triangles are skipped.
std::vector<std::pair<Index, Index>> find_intersections_with(std::span<const Vec3> pos,
                                                             std::span<const Tri> tris,
                                                             std::span<const std::uint8_t> alive,
                                                             std::span<const Index> query);

}  // namespace plateau
