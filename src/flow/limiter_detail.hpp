// Parts of the displacement limiter, declared for their tests.
#pragma once

#include <bit>
#include <cstdint>
#include <limits>
#include <span>

#include "plateau/mesh.hpp"

namespace plateau::detail {

/// The float after f towards +infinity, as std::nextafter gives it, through its bits (inline,
/// where the library call is not).
inline float float_up(float f) {
  if (!(f < std::numeric_limits<float>::infinity())) return f;  // +infinity, or not a number
  if (f == 0) return std::numeric_limits<float>::denorm_min();
  const auto u = std::bit_cast<std::uint32_t>(f);
  return std::bit_cast<float>(f > 0 ? u + 1 : u - 1);
}

/// The float after f towards -infinity, as std::nextafter gives it.
inline float float_down(float f) { return -float_up(-f); }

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
