// A uniform grid over axis-aligned boxes, for finding the pairs of boxes that overlap.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "plateau/types.hpp"

namespace plateau::spatial {

/// A closed axis-aligned box.
struct Box {
  Vec3 lo = Vec3::Zero();
  Vec3 hi = Vec3::Zero();
};

/// True iff the closed boxes share a point.
inline bool boxes_overlap(const Box& a, const Box& b) {
  return a.lo.x() <= b.hi.x() && b.lo.x() <= a.hi.x() && a.lo.y() <= b.hi.y() &&
         b.lo.y() <= a.hi.y() && a.lo.z() <= b.hi.z() && b.lo.z() <= a.hi.z();
}

/// The smallest box holding the three points.
Box triangle_box(const Vec3& a, const Vec3& b, const Vec3& c);

/// Buckets boxes (items 0..n-1) into cubic cells whose edge is the median of the boxes' largest
/// extents. Every pair of overlapping boxes that are both registered in cells shares at least one
/// cell, and owns_pair() picks exactly one such cell per pair. Boxes that would cover more than
/// `max_cells_per_box` cells are kept aside as "large" and must be paired by the caller directly.
/// Only cells holding at least two items are kept. Coordinates must be finite.
class BoxGrid {
 public:
  explicit BoxGrid(std::span<const Box> boxes, std::size_t max_cells_per_box = 4096);

  [[nodiscard]] std::size_t cell_count() const { return cell_keys_.size(); }
  /// The items registered in cell `c`, ascending.
  [[nodiscard]] std::span<const Index> cell(std::size_t c) const {
    return {items_.data() + cell_begin_[c], items_.data() + cell_begin_[c + 1]};
  }
  /// The items kept out of the cells, ascending.
  [[nodiscard]] std::span<const Index> large() const { return large_; }
  [[nodiscard]] bool is_large(Index item) const { return large_flag_[item] != 0; }
  /// For two overlapping boxes registered in cell `c`: true iff `c` is the one cell where the pair
  /// should be handled (the cell holding the lowest corner of their common box).
  [[nodiscard]] bool owns_pair(std::size_t c, const Box& a, const Box& b) const;
  [[nodiscard]] double cell_size() const { return cell_; }

 private:
  [[nodiscard]] std::int64_t coord(double x, int axis) const;
  [[nodiscard]] std::uint64_t key(std::int64_t i, std::int64_t j, std::int64_t k) const;

  Vec3 origin_ = Vec3::Zero();
  std::int64_t dims_[3] = {1, 1, 1};
  double cell_ = 1.0;
  double inv_cell_ = 1.0;
  std::vector<std::uint64_t> cell_keys_;
  std::vector<std::size_t> cell_begin_;
  std::vector<Index> items_;
  std::vector<Index> large_;
  std::vector<std::uint8_t> large_flag_;
};

/// Every pair (i, j), i < j, of overlapping boxes, each once, sorted ascending (parallel, and
/// deterministic: the result does not depend on the thread count).
std::vector<std::pair<Index, Index>> overlapping_pairs(std::span<const Box> boxes);

}  // namespace plateau::spatial
