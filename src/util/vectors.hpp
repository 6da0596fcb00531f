// Sizing of the large work arrays that are kept from one step to the next.
#pragma once

#include <cstddef>
#include <vector>

namespace plateau {

/// v.resize(n), but a vector that has to grow gets room for exactly n elements. resize() alone
/// may double the capacity, which for arrays kept across steps of a slowly growing mesh leaves
/// up to half of them unused for good.
template <class T>
void resize_exactly(std::vector<T>& v, std::size_t n) {
  if (v.capacity() < n) v.reserve(n);
  v.resize(n);
}

/// The bytes a vector's storage holds (its capacity, not its size).
template <class T>
std::size_t capacity_bytes(const std::vector<T>& v) {
  return v.capacity() * sizeof(T);
}

}  // namespace plateau
