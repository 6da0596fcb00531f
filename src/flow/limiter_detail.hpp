// Parts of the displacement limiter, declared for their tests.
#pragma once

#include <span>

#include "plateau/mesh.hpp"
#include "util/floats.hpp"

namespace plateau::detail {

using plateau::float_down;
using plateau::float_up;

/// True if no two of `faces` (the faces around vertex a, corners in `tris`) that share only a, or
/// an edge through a, can hold a point-triangle or edge-edge pair sharing no vertex that the
/// displacements d could bring within delta of each other along the way from positions x, by the
/// limiter's closing bound (the largest difference of the pair's corner displacements). It needs
/// the faces to form one closed fan that, seen along its mean normal, is a star of sectors around
/// a, each turning by less than a half-turn; anything else (an open or non-manifold fan, a fold,
/// more than 32 faces) answers false, as does a fan whose bound is too small to tell.
bool star_clears(std::span<const Index> faces, std::span<const Tri> tris, Index a, std::span<const Vec3> x,
                 std::span<const Vec3> d, double delta);

}  // namespace plateau::detail
