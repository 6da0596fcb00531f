// Uniform grids over axis-aligned boxes, for finding the pairs of boxes that overlap.
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <utility>
#include <vector>

#include "plateau/types.hpp"
#include "util/vectors.hpp"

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

/// A box in floats, its corners moved outwards by a little more than a float's rounding: it holds
/// the box it was made from, in half the memory, and is at most three float steps (or 2·10^-30 near
/// zero) wider on each side. (Without branches: an exact outward rounding decides a coin toss per
/// corner.)
struct FloatBox {
  std::array<float, 3> lo{};
  std::array<float, 3> hi{};
  FloatBox() = default;
  explicit FloatBox(const Box& b) {
    // A float nearest to x(1 ± 2^-23) lies within 2^-24 |x| of it, so on the far side of x.
    constexpr double kOut = 0x1p-23;
    constexpr double kTiny = 1e-30;
    for (int a = 0; a < 3; ++a) {
      lo[a] = static_cast<float>(b.lo[a] - (std::abs(b.lo[a]) * kOut + kTiny));
      hi[a] = static_cast<float>(b.hi[a] + (std::abs(b.hi[a]) * kOut + kTiny));
    }
  }
  /// The same box in doubles (exactly).
  [[nodiscard]] Box box() const { return {Vec3(lo[0], lo[1], lo[2]), Vec3(hi[0], hi[1], hi[2])}; }
};

/// True iff the closed boxes share a point.
inline bool boxes_overlap(const FloatBox& a, const FloatBox& b) {
  return a.lo[0] <= b.hi[0] && b.lo[0] <= a.hi[0] && a.lo[1] <= b.hi[1] && b.lo[1] <= a.hi[1] &&
         a.lo[2] <= b.hi[2] && b.lo[2] <= a.hi[2];
}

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

/// Boxes (kept in floats, rounded outwards) bucketed by the cell of their lowest corner, in levels
/// of growing cell size: each level holds the boxes no wider than its cells (the narrowest 99 % of
/// those left by finer levels), so two overlapping boxes of one level lie in the same or
/// neighbouring cells, and a box of any size finds every box of a level that it overlaps among
/// that level's cells from one below the cell of its lowest corner to the cell of its highest.
/// Every box sits in exactly one cell: each overlapping pair is met once, with no owner test and
/// no sorting of pairs. Coordinates must be finite.
class CornerGrid {
 public:
  CornerGrid() = default;
  /// Buckets boxes[i] for every i in `items` (distinct indices into `boxes`).
  CornerGrid(std::span<const Box> boxes, std::span<const Index> items) { rebuild(boxes, items); }

  /// Replaces the contents with boxes[i] for every i in `items`, reusing the storage.
  void rebuild(std::span<const FloatBox> boxes, std::span<const Index> items);
  /// The same for boxes in doubles, each rounded outwards to floats: every pair of them that
  /// overlaps is met, and a pair that does not may be met too where they are within the rounding.
  void rebuild(std::span<const Box> boxes, std::span<const Index> items);

  /// Calls visit(a, b) exactly once for every unordered pair of distinct registered boxes that
  /// overlap. Runs in parallel: `visit` must be safe to call concurrently; the order of the calls
  /// and of a and b within a call are unspecified.
  template <class Visit>
  void for_each_pair(const Visit& visit) const;

  /// Calls visit(a) once for every registered box a that overlaps `box` (including `box` itself
  /// when it is registered), sequentially.
  template <class Visit>
  void for_each_overlap(const FloatBox& box, const Visit& visit) const {
    for (std::size_t l = 0; l < level_count_; ++l) scan(levels_[l], box, visit);
  }
  /// The same for a box in doubles (rounded outwards to floats first).
  template <class Visit>
  void for_each_overlap(const Box& box, const Visit& visit) const {
    for_each_overlap(FloatBox(box), visit);
  }

  /// Number of levels (1 when all boxes are of similar size).
  [[nodiscard]] std::size_t level_count() const { return level_count_; }

  /// The memory its arrays hold (kept for the next rebuild()).
  [[nodiscard]] std::size_t bytes() const {
    std::size_t n = capacity_bytes(levels_) + capacity_bytes(entries_) + capacity_bytes(rest_) +
                    capacity_bytes(wider_) + capacity_bytes(extent_) + capacity_bytes(rounded_);
    for (const Level& l : levels_)
      n += capacity_bytes(l.keys) + capacity_bytes(l.begin) + capacity_bytes(l.items) + capacity_bytes(l.boxes);
    return n;
  }

 private:
  struct Level {
    double cell = 1.0;
    double inv_cell = 1.0;
    std::vector<std::uint64_t> keys;  ///< occupied cells, ascending
    std::vector<std::size_t> begin;   ///< cell c holds entries [begin[c], begin[c + 1])
    std::vector<Index> items;         ///< the entries, cell by cell
    std::vector<FloatBox> boxes;      ///< their boxes, in the same order
  };
  static constexpr int kBits = 21;
  static constexpr std::uint64_t kMask = (std::uint64_t{1} << kBits) - 1;
  static std::uint64_t key(std::int64_t i, std::int64_t j, std::int64_t k) {
    return (static_cast<std::uint64_t>(i) << (2 * kBits)) | (static_cast<std::uint64_t>(j) << kBits) |
           static_cast<std::uint64_t>(k);
  }
  /// Cell coordinate along `axis`, in [1, 2^20]: a margin of one on each side keeps the
  /// neighbours' keys from borrowing or carrying.
  [[nodiscard]] std::int64_t coord(const Level& l, double x, int axis) const;
  template <class Visit>
  void scan(const Level& l, const FloatBox& box, const Visit& visit) const;

  struct Entry {
    std::uint64_t key;
    Index item;
    bool operator<(const Entry& o) const { return key != o.key ? key < o.key : item < o.item; }
  };

  Vec3 origin_ = Vec3::Zero();
  std::vector<Level> levels_;  ///< the first level_count_ are in use
  std::size_t level_count_ = 0;
  // Scratch of rebuild(), kept for the next one up to this many boxes.
  static constexpr std::size_t kKeepScratchBelow = std::size_t{1} << 20;
  std::vector<Entry> entries_;
  std::vector<Index> rest_, wider_;
  std::vector<FloatBox> rounded_;  ///< rebuild() from doubles: the boxes rounded
  std::vector<double> extent_;
};

template <class Visit>
void CornerGrid::scan(const Level& l, const FloatBox& box, const Visit& visit) const {
  const std::int64_t i0 = coord(l, box.lo[0], 0) - 1, i1 = coord(l, box.hi[0], 0);
  const std::int64_t j0 = coord(l, box.lo[1], 1) - 1, j1 = coord(l, box.hi[1], 1);
  const std::int64_t k0 = coord(l, box.lo[2], 2) - 1, k1 = coord(l, box.hi[2], 2);
  const auto cell_items = [&](std::size_t c) {
    for (std::size_t e = l.begin[c]; e < l.begin[c + 1]; ++e) {
      if (boxes_overlap(l.boxes[e], box)) visit(l.items[e]);
    }
  };
  const auto rows = static_cast<std::size_t>((i1 - i0 + 1) * (j1 - j0 + 1));
  if (rows >= l.keys.size()) {
    // Wider than the level is populated: look at every occupied cell.
    for (std::size_t c = 0; c < l.keys.size(); ++c) {
      const auto i = static_cast<std::int64_t>(l.keys[c] >> (2 * kBits));
      const auto j = static_cast<std::int64_t>((l.keys[c] >> kBits) & kMask);
      const auto k = static_cast<std::int64_t>(l.keys[c] & kMask);
      if (i >= i0 && i <= i1 && j >= j0 && j <= j1 && k >= k0 && k <= k1) cell_items(c);
    }
    return;
  }
  for (std::int64_t i = i0; i <= i1; ++i) {
    for (std::int64_t j = j0; j <= j1; ++j) {
      const std::uint64_t last = key(i, j, k1);
      auto c = static_cast<std::size_t>(std::lower_bound(l.keys.begin(), l.keys.end(), key(i, j, k0)) -
                                        l.keys.begin());
      for (; c < l.keys.size() && l.keys[c] <= last; ++c) cell_items(c);
    }
  }
}

template <class Visit>
void CornerGrid::for_each_pair(const Visit& visit) const {
  // Forward neighbours of cell (i, j, k) in key order, as rows (di, dj) from k + dk to k + 1.
  constexpr std::int64_t kRows[5][3] = {{0, 0, 1}, {0, 1, -1}, {1, -1, -1}, {1, 0, -1}, {1, 1, -1}};
  for (std::size_t li = 0; li < level_count_; ++li) {
    const Level& l = levels_[li];
    const std::size_t nc = l.keys.size();
    using Range = tbb::blocked_range<std::size_t>;
    tbb::parallel_for(Range(0, nc, 64), [&](const Range& r) {
      std::size_t cursor[5] = {0, 0, 0, 0, 0};
      for (std::size_t c = r.begin(); c != r.end(); ++c) {
        const std::size_t b0 = l.begin[c], b1 = l.begin[c + 1];
        for (std::size_t s = b0; s < b1; ++s) {
          for (std::size_t t = s + 1; t < b1; ++t) {
            if (boxes_overlap(l.boxes[s], l.boxes[t])) visit(l.items[s], l.items[t]);
          }
        }
        const auto i = static_cast<std::int64_t>(l.keys[c] >> (2 * kBits));
        const auto j = static_cast<std::int64_t>((l.keys[c] >> kBits) & kMask);
        const auto k = static_cast<std::int64_t>(l.keys[c] & kMask);
        for (int row = 0; row < 5; ++row) {
          const std::uint64_t first = key(i + kRows[row][0], j + kRows[row][1], k + kRows[row][2]);
          const std::uint64_t last = key(i + kRows[row][0], j + kRows[row][1], k + 1);
          // The rows' first keys grow with c: each cursor only moves forward within a block.
          std::size_t& n = cursor[row];
          if (c == r.begin()) {
            n = static_cast<std::size_t>(std::lower_bound(l.keys.begin(), l.keys.end(), first) -
                                         l.keys.begin());
          } else {
            while (n < nc && l.keys[n] < first) ++n;
          }
          for (std::size_t m = n; m < nc && l.keys[m] <= last; ++m) {
            for (std::size_t s = b0; s < b1; ++s) {
              for (std::size_t t = l.begin[m]; t < l.begin[m + 1]; ++t) {
                if (boxes_overlap(l.boxes[s], l.boxes[t])) visit(l.items[s], l.items[t]);
              }
            }
          }
        }
      }
    });
    // Boxes of every coarser level against this one.
    for (std::size_t lj = li + 1; lj < level_count_; ++lj) {
      const Level& coarse = levels_[lj];
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, coarse.items.size(), 8),
                        [&](const tbb::blocked_range<std::size_t>& r) {
                          for (std::size_t e = r.begin(); e != r.end(); ++e) {
                            const Index a = coarse.items[e];
                            scan(l, coarse.boxes[e], [&](Index b) { visit(a, b); });
                          }
                        });
    }
  }
}

/// Every pair (i, j), i < j, of overlapping boxes, each once, sorted ascending (parallel, and
/// deterministic: the result does not depend on the thread count).
std::vector<std::pair<Index, Index>> overlapping_pairs(std::span<const Box> boxes);

}  // namespace plateau::spatial
