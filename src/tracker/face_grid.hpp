// A uniform grid over triangle bounding boxes, for the local clearance queries of rewrites.
//
// The faces present when the grid is made are bucketed at once: their entries are laid out in one
// array, cell by cell, and an open-addressing table maps a cell's key to its run.
// Faces created or moved later are appended to a per-cell overflow list (only for cells their
// box did not already reach). Removed faces stay in their cells and are skipped by the queries
// (FoamMesh::alive), so a cell may list a dead face, or a face more than once.
#pragma once

#include <array>
#include <climits>
#include <cstdint>
#include <span>
#include <unordered_map>
#include <utility>
#include <vector>

#include "plateau/mesh.hpp"

namespace plateau {

class FaceGrid {
 public:
  /// Grid of cell size `cell` holding every live face of `mesh`.
  FaceGrid(const FoamMesh& mesh, double cell);
  /// Lists `face` (new, or with moved corners) in the cells its current box meets.
  void insert(const FoamMesh& mesh, Index face);
  /// Live faces whose box may overlap the box [lo, hi] (sorted, unique).
  std::vector<Index> query(const FoamMesh& mesh, const Vec3& lo, const Vec3& hi) const;
  /// Calls `fn(face)` for the live faces whose box may overlap [lo, hi], unsorted and possibly
  /// more than once, until it returns true; returns whether it did. For queries that only ask
  /// whether some face qualifies (no allocation, no sort).
  template <class Fn>
  bool any_of(const FoamMesh& mesh, const Vec3& lo, const Vec3& hi, Fn&& fn) const {
    const auto a = coord(lo);
    const auto b = coord(hi);
    if ((b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1) > kMaxCells) {
      for (FaceId f : mesh.faces()) {
        if (fn(f.idx)) return true;
      }
      return false;
    }
    for (auto i = a[0]; i <= b[0]; ++i)
      for (auto j = a[1]; j <= b[1]; ++j)
        for (auto k = a[2]; k <= b[2]; ++k) {
          const bool hit = for_each_in_cell(i, j, k, [&](Index f) { return mesh.alive(FaceId(f)) && fn(f); });
          if (hit) return true;
        }
    return false;
  }
  /// Calls `fn(face)` for every entry of cell (i, j, k) (faces whose box met the cell when listed,
  /// live or removed, a face possibly more than once) until it returns true; returns whether it
  /// did.
  template <class Fn>
  bool for_each_in_cell(std::int64_t i, std::int64_t j, std::int64_t k, Fn&& fn) const {
    const Key key = key_of(i, j, k);
    const std::int64_t c = base_cell(key);
    if (c >= 0) {
      for (std::size_t e = begin_[static_cast<std::size_t>(c)]; e < begin_[static_cast<std::size_t>(c) + 1]; ++e) {
        if (fn(items_[e])) return true;
      }
    }
    if (!extra_.empty()) {
      const auto it = extra_.find(key);
      if (it != extra_.end()) {
        for (Index f : it->second) {
          if (fn(f)) return true;
        }
      }
    }
    return false;
  }
  [[nodiscard]] double cell() const { return cell_; }
  /// Integer coordinates of the cell holding point x.
  [[nodiscard]] std::array<std::int64_t, 3> cell_of(const Vec3& x) const { return coord(x); }
  /// Boxes spanning more cells than this are not listed, and queries over more cells return
  /// every live face.
  static constexpr std::int64_t kMaxCells = 4096;

 private:
  using Key = std::uint64_t;
  static constexpr Key kEmpty = ~Key{0};  ///< never a cell key (those use 63 bits)
  [[nodiscard]] std::array<std::int64_t, 3> coord(const Vec3& x) const;
  /// The cells of the lowest and highest corner of the face's current box.
  [[nodiscard]] std::pair<std::array<std::int64_t, 3>, std::array<std::int64_t, 3>> cells_of_face(const FoamMesh& mesh,
                                                                                                Index face) const;
  static Key key_of(std::int64_t i, std::int64_t j, std::int64_t k);
  /// Index of the cell in the bulk-built arrays, or -1 if it held no face then.
  [[nodiscard]] std::int64_t base_cell(Key key) const {
    if (slots_.empty()) return -1;
    for (std::size_t s = mix(key) & mask_;; s = (s + 1) & mask_) {
      if (slots_[s].key == key) return slots_[s].cell;
      if (slots_[s].key == kEmpty) return -1;
    }
  }
  /// Rehashes the table into `size` slots (a power of two).
  void resize_table(std::size_t size);
  static std::size_t mix(Key key) {
    key ^= key >> 33;
    key *= 0xff51afd7ed558ccdULL;
    key ^= key >> 33;
    return static_cast<std::size_t>(key);
  }
  /// The cell range a face was last listed in, in 32-bit coordinates (a range that does not fit
  /// is kept unset: the face is then listed again wherever its box goes, which only adds entries).
  struct Range {
    std::array<std::int32_t, 3> lo{};
    std::array<std::int32_t, 3> hi{};
    bool set = false;
    static Range of(const std::array<std::int64_t, 3>& a, const std::array<std::int64_t, 3>& b) {
      Range r;
      for (int d = 0; d < 3; ++d) {
        if (a[d] < INT32_MIN || b[d] > INT32_MAX) return Range{};
        r.lo[d] = static_cast<std::int32_t>(a[d]);
        r.hi[d] = static_cast<std::int32_t>(b[d]);
      }
      r.set = true;
      return r;
    }
    [[nodiscard]] std::array<std::int64_t, 3> low() const { return {lo[0], lo[1], lo[2]}; }
    [[nodiscard]] std::array<std::int64_t, 3> high() const { return {hi[0], hi[1], hi[2]}; }
  };
  struct Slot {
    Key key = kEmpty;
    std::int64_t cell = -1;
  };
  double cell_;
  // Faces present at construction: entries cell by cell, and the table from key to cell.
  std::vector<std::size_t> begin_;
  std::vector<Index> items_;
  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  // Faces listed since.
  std::unordered_map<Key, std::vector<Index>> extra_;
  std::vector<Range> ranges_;
};

}  // namespace plateau
