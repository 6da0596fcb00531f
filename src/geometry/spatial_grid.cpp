#include "geometry/spatial_grid.hpp"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <cmath>

#include "plateau/error.hpp"
#include "util/vectors.hpp"

namespace plateau::spatial {

namespace {

constexpr int kAxisBits = 21;
constexpr std::int64_t kMaxDim = std::int64_t{1} << (kAxisBits - 1);

struct Entry {
  std::uint64_t key;
  Index item;
  bool operator<(const Entry& o) const { return key != o.key ? key < o.key : item < o.item; }
};

}  // namespace

Box triangle_box(const Vec3& a, const Vec3& b, const Vec3& c) {
  Box box;
  box.lo = a.cwiseMin(b).cwiseMin(c);
  box.hi = a.cwiseMax(b).cwiseMax(c);
  return box;
}

BoxGrid::BoxGrid(std::span<const Box> boxes, std::size_t max_cells_per_box) {
  cell_begin_.push_back(0);
  const std::size_t n = boxes.size();
  large_flag_.assign(n, 0);
  if (n == 0) return;

  Vec3 lo = boxes[0].lo;
  Vec3 hi = boxes[0].hi;
  std::vector<double> extents(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Box& b = boxes[i];
    PLATEAU_ASSERT(b.lo.allFinite() && b.hi.allFinite(), "BoxGrid: non-finite box");
    lo = lo.cwiseMin(b.lo);
    hi = hi.cwiseMax(b.hi);
    extents[i] = (b.hi - b.lo).maxCoeff();
  }
  auto mid = extents.begin() + static_cast<std::ptrdiff_t>(n / 2);
  std::nth_element(extents.begin(), mid, extents.end());
  const double span = (hi - lo).maxCoeff();
  double cell = *mid;
  if (!(cell > 0.0)) cell = span / std::cbrt(static_cast<double>(n));
  if (!(cell > 0.0)) cell = 1.0;
  while (span / cell >= static_cast<double>(kMaxDim - 1)) cell *= 2.0;
  cell_ = cell;
  inv_cell_ = 1.0 / cell;
  origin_ = lo;
  for (int a = 0; a < 3; ++a) {
    dims_[a] = static_cast<std::int64_t>(std::floor((hi[a] - lo[a]) * inv_cell_)) + 1;
    dims_[a] = std::clamp<std::int64_t>(dims_[a], 1, kMaxDim);
  }

  // Cell ranges of every box; boxes covering too many cells are set aside.
  std::vector<std::size_t> counts(n + 1, 0);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    std::size_t cells = 1;
    for (int a = 0; a < 3; ++a) {
      const auto extent = coord(boxes[i].hi[a], a) - coord(boxes[i].lo[a], a) + 1;
      cells *= static_cast<std::size_t>(extent);
    }
    if (cells > max_cells_per_box) {
      large_flag_[i] = 1;
      cells = 0;
    }
    counts[i + 1] = cells;
  });
  for (std::size_t i = 0; i < n; ++i) {
    if (large_flag_[i]) large_.push_back(static_cast<Index>(i));
    counts[i + 1] += counts[i];
  }

  std::vector<Entry> entries(counts[n]);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    if (large_flag_[i]) return;
    const Box& b = boxes[i];
    const std::int64_t i0 = coord(b.lo.x(), 0), i1 = coord(b.hi.x(), 0);
    const std::int64_t j0 = coord(b.lo.y(), 1), j1 = coord(b.hi.y(), 1);
    const std::int64_t k0 = coord(b.lo.z(), 2), k1 = coord(b.hi.z(), 2);
    std::size_t out = counts[i];
    for (std::int64_t ci = i0; ci <= i1; ++ci) {
      for (std::int64_t cj = j0; cj <= j1; ++cj) {
        for (std::int64_t ck = k0; ck <= k1; ++ck) {
          entries[out++] = Entry{key(ci, cj, ck), static_cast<Index>(i)};
        }
      }
    }
  });
  tbb::parallel_sort(entries.begin(), entries.end());

  items_.reserve(entries.size());
  for (std::size_t s = 0; s < entries.size();) {
    std::size_t e = s + 1;
    while (e < entries.size() && entries[e].key == entries[s].key) ++e;
    if (e - s >= 2) {
      cell_keys_.push_back(entries[s].key);
      for (std::size_t t = s; t < e; ++t) items_.push_back(entries[t].item);
      cell_begin_.push_back(items_.size());
    }
    s = e;
  }
}

std::int64_t BoxGrid::coord(double x, int axis) const {
  // Monotone in x, so overlapping boxes always get overlapping cell ranges.
  const double t = std::floor((x - origin_[axis]) * inv_cell_);
  if (!(t > 0.0)) return 0;
  const double top = static_cast<double>(dims_[axis] - 1);
  return t >= top ? dims_[axis] - 1 : static_cast<std::int64_t>(t);
}

std::uint64_t BoxGrid::key(std::int64_t i, std::int64_t j, std::int64_t k) const {
  return (static_cast<std::uint64_t>(i) << (2 * kAxisBits)) |
         (static_cast<std::uint64_t>(j) << kAxisBits) | static_cast<std::uint64_t>(k);
}

bool BoxGrid::owns_pair(std::size_t c, const Box& a, const Box& b) const {
  const Vec3 corner = a.lo.cwiseMax(b.lo);
  return key(coord(corner.x(), 0), coord(corner.y(), 1), coord(corner.z(), 2)) == cell_keys_[c];
}

void CornerGrid::rebuild(std::span<const Box> boxes, std::span<const Index> items) {
  rounded_.resize(boxes.size());
  for (const Index i : items) rounded_[static_cast<std::size_t>(i)] = FloatBox(boxes[static_cast<std::size_t>(i)]);
  rebuild(std::span<const FloatBox>(rounded_), items);
}

void CornerGrid::rebuild(std::span<const FloatBox> rounded, std::span<const Index> items) {
  level_count_ = 0;
  if (items.empty()) return;
  // Everything below (bounds, extents, cells, overlaps) is worked out on the rounded boxes.
  const auto boxes = [rounded](Index i) { return rounded[static_cast<std::size_t>(i)].box(); };
  // The bounding box of all (minima and maxima are exact: the same for any thread count).
  using Range = tbb::blocked_range<std::size_t>;
  using Bounds = std::pair<Vec3, Vec3>;
  const Box b0 = boxes(items[0]);
  const Bounds first{b0.lo, b0.hi};
  const auto [lo, hi] = tbb::parallel_reduce(
      Range(0, items.size(), 8192), first,
      [&](const Range& r, Bounds b) {
        for (std::size_t e = r.begin(); e != r.end(); ++e) {
          const Box box = boxes(items[e]);
          PLATEAU_ASSERT(box.lo.allFinite() && box.hi.allFinite(), "CornerGrid: non-finite box");
          b.first = b.first.cwiseMin(box.lo);
          b.second = b.second.cwiseMax(box.hi);
        }
        return b;
      },
      [](const Bounds& a, const Bounds& b) { return Bounds{a.first.cwiseMin(b.first), a.second.cwiseMax(b.second)}; });
  origin_ = lo;
  const double span = (hi - lo).maxCoeff();
  // Levels take the narrowest 99 % of the boxes left (all of a small remainder), so a few wide
  // boxes never coarsen the cells of the many.
  constexpr double kShare = 0.99;
  constexpr std::size_t kSmallRest = 256;
  rest_.assign(items.begin(), items.end());
  while (!rest_.empty()) {
    // The boxes' largest extents (reordered by the selection below; they are worked out again
    // where each box is keyed).
    const auto extent = [&](Index item) {
      const Box b = boxes(item);
      return (b.hi - b.lo).maxCoeff();
    };
    resize_exactly(extent_, rest_.size());
    tbb::parallel_for(Range(0, rest_.size(), kParallelGrain), [&](const Range& r) {
      for (std::size_t e = r.begin(); e != r.end(); ++e) extent_[e] = extent(rest_[e]);
    });
    const double widest = *std::max_element(extent_.begin(), extent_.end());
    double cell = widest;
    if (rest_.size() > kSmallRest) {
      const auto nth =
          extent_.begin() + static_cast<std::ptrdiff_t>(kShare * static_cast<double>(extent_.size() - 1));
      std::nth_element(extent_.begin(), nth, extent_.end());
      cell = *nth;
    }
    if (!(cell > 0.0)) cell = widest;
    if (!(cell > 0.0)) cell = span > 0.0 ? span : 1.0;
    // At most 2^20 cells a side, so that coordinates fit their bits with a margin.
    while (span / cell >= static_cast<double>(std::int64_t{1} << 20) - 2.0) cell *= 2.0;
    if (level_count_ == levels_.size()) levels_.emplace_back();
    Level& level = levels_[level_count_++];
    // Cells a hair wider than the boxes: rounding in coord() cannot push two overlapping boxes'
    // corners two cells apart.
    level.cell = cell * (1.0 + 1e-6);
    level.inv_cell = 1.0 / level.cell;
    // Boxes too wide for this level get the largest key: sorted last, they are the next level's.
    constexpr std::uint64_t kWider = ~std::uint64_t{0};
    resize_exactly(entries_, rest_.size());
    tbb::parallel_for(Range(0, rest_.size(), kParallelGrain), [&](const Range& r) {
      for (std::size_t e = r.begin(); e != r.end(); ++e) {
        const Vec3 c = boxes(rest_[e]).lo;
        entries_[e].item = rest_[e];
        entries_[e].key = kWider;
        if (extent(rest_[e]) <= cell) {
          entries_[e].key = key(coord(level, c.x(), 0), coord(level, c.y(), 1), coord(level, c.z(), 2));
        }
      }
    });
    tbb::parallel_sort(entries_.begin(), entries_.end());
    std::size_t fits = entries_.size();
    while (fits > 0 && entries_[fits - 1].key == kWider) --fits;
    wider_.clear();
    for (std::size_t e = fits; e < entries_.size(); ++e) wider_.push_back(entries_[e].item);
    level.keys.clear();
    level.begin.clear();
    for (std::size_t e = 0; e < fits; ++e) {
      if (e == 0 || entries_[e].key != entries_[e - 1].key) {
        level.keys.push_back(entries_[e].key);
        level.begin.push_back(e);
      }
    }
    resize_exactly(level.items, fits);
    resize_exactly(level.boxes, fits);
    tbb::parallel_for(Range(0, fits, kParallelGrain), [&](const Range& r) {
      for (std::size_t e = r.begin(); e != r.end(); ++e) {
        level.items[e] = entries_[e].item;
        level.boxes[e] = rounded[static_cast<std::size_t>(entries_[e].item)];
      }
    });
    level.begin.push_back(fits);
    rest_.swap(wider_);
  }
  // The sorting scratch (28 bytes a box) is kept for the next rebuild only while it is small.
  if (entries_.capacity() >= kKeepScratchBelow) {
    std::vector<Entry>().swap(entries_);
    std::vector<double>().swap(extent_);
    std::vector<Index>().swap(rest_);
    std::vector<Index>().swap(wider_);
  }
}

std::int64_t CornerGrid::coord(const Level& l, double x, int axis) const {
  // Monotone in x; registered corners land in [1, 2^20], anything else is clamped to that range
  // (which keeps every overlap inside the scanned cells).
  const double t = std::floor((x - origin_[axis]) * l.inv_cell);
  constexpr double kTop = static_cast<double>((std::int64_t{1} << 20) - 1);
  if (!(t > 0.0)) return 1;
  return t >= kTop ? (std::int64_t{1} << 20) : static_cast<std::int64_t>(t) + 1;
}

std::vector<std::pair<Index, Index>> overlapping_pairs(std::span<const Box> boxes) {
  using Pair = std::pair<Index, Index>;
  const BoxGrid grid(boxes);
  tbb::enumerable_thread_specific<std::vector<Pair>> local;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, grid.cell_count(), 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      auto& out = local.local();
                      for (std::size_t c = r.begin(); c != r.end(); ++c) {
                        const auto items = grid.cell(c);
                        for (std::size_t s = 0; s < items.size(); ++s) {
                          for (std::size_t t = s + 1; t < items.size(); ++t) {
                            const Box& bs = boxes[items[s]];
                            const Box& bt = boxes[items[t]];
                            if (boxes_overlap(bs, bt) && grid.owns_pair(c, bs, bt)) {
                              out.emplace_back(std::min(items[s], items[t]), std::max(items[s], items[t]));
                            }
                          }
                        }
                      }
                    });
  std::vector<Pair> result;
  for (const auto& part : local) result.insert(result.end(), part.begin(), part.end());
  // Boxes too large for the grid meet every other box directly.
  for (const Index i : grid.large()) {
    for (std::size_t j = 0; j < boxes.size(); ++j) {
      const auto jj = static_cast<Index>(j);
      if (jj == i || (grid.is_large(jj) && jj < i)) continue;
      if (boxes_overlap(boxes[i], boxes[j])) result.emplace_back(std::min(i, jj), std::max(i, jj));
    }
  }
  tbb::parallel_sort(result.begin(), result.end());
  result.erase(std::unique(result.begin(), result.end()), result.end());
  return result;
}

}  // namespace plateau::spatial
