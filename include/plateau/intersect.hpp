// Exact intersection checks between triangles of a mesh, for keeping a surface free of crossings.
// Every answer is decided with exact predicates on the double coordinates (no tolerances).
#pragma once

#include <array>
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
