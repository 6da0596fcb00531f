// A dynamic uniform hash grid over triangle bounding boxes, for the local clearance queries of
// rewrites: faces are inserted as they are created; removed faces stay in their cells and are
// skipped by the caller (FoamMesh::alive).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <unordered_map>
#include <vector>

#include "plateau/mesh.hpp"

namespace plateau {

class FaceGrid {
 public:
  /// Grid of cell size `cell` holding every live face of `mesh`.
  FaceGrid(const FoamMesh& mesh, double cell);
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
          const auto it = cells_.find(key(i, j, k));
          if (it == cells_.end()) continue;
          for (Index f : it->second) {
            if (mesh.alive(FaceId(f)) && fn(f)) return true;
          }
        }
    return false;
  }
  [[nodiscard]] double cell() const { return cell_; }
  /// Integer coordinates of the cell holding point x.
  [[nodiscard]] std::array<std::int64_t, 3> cell_of(const Vec3& x) const { return coord(x); }
  /// The entries of cell (i, j, k): faces whose box met the cell when inserted, live or removed,
  /// a face possibly more than once (empty if the cell holds none).
  [[nodiscard]] std::span<const Index> cell_faces(std::int64_t i, std::int64_t j, std::int64_t k) const;
  /// Boxes spanning more cells than this are not inserted, and queries over more cells return
  /// every live face.
  static constexpr std::int64_t kMaxCells = 4096;

 private:
  using Key = std::uint64_t;
  [[nodiscard]] std::array<std::int64_t, 3> coord(const Vec3& x) const;
  static Key key(std::int64_t i, std::int64_t j, std::int64_t k);
  /// The cell range a face was last listed in.
  struct Range {
    std::array<std::int64_t, 3> lo{};
    std::array<std::int64_t, 3> hi{};
    bool set = false;
  };
  double cell_;
  std::unordered_map<Key, std::vector<Index>> cells_;
  std::vector<Range> ranges_;
};

}  // namespace plateau
