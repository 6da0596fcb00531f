// The displacement limiter's star test, declared for its tests.
#pragma once

#include <span>

#include "plateau/mesh.hpp"

namespace plateau::detail {

/// True if no two of `faces` (the faces around vertex a, corners in `tris`) that share only a, or
/// an edge through a, can hold a point-triangle or edge-edge pair sharing no vertex that the
/// displacements d could bring within delta of each other along the way from positions x, by the
/// limiter's closing bound (the largest difference of the pair's corner displacements). It needs the faces to form one closed fan
/// that, seen along its mean normal, is a star of sectors around a, each turning by less than a
/// half-turn; anything else (an open or non-manifold fan, a fold, more than 32 faces) answers
/// false, as does a fan whose bound is too small to tell.
bool star_clears(std::span<const Index> faces, std::span<const Tri> tris, Index a, std::span<const Vec3> x,
                 std::span<const Vec3> d, double delta);

}  // namespace plateau::detail
