// Floats next to a value, for bounds kept in single precision that must hold from the safe side.
#pragma once

#include <bit>
#include <cstdint>
#include <limits>

namespace plateau {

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

/// The nearest float no smaller than x.
inline float float_at_least(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) < x ? float_up(f) : f;
}

/// The nearest float no larger than x.
inline float float_at_most(double x) {
  const auto f = static_cast<float>(x);
  return static_cast<double>(f) > x ? float_down(f) : f;
}

}  // namespace plateau
