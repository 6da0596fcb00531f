#include "tracker/face_grid.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>

#include "plateau/error.hpp"

namespace plateau {

namespace {

std::int64_t cells_in(const std::array<std::int64_t, 3>& a, const std::array<std::int64_t, 3>& b) {
  return (b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1);
}

}  // namespace

FaceGrid::FaceGrid(const FoamMesh& mesh, double cell) : cell_(cell > 0 ? cell : 1.0) {
  const auto nf = static_cast<std::size_t>(mesh.face_slots());
  // Room for the faces a step adds (see insert()).
  ranges_.reserve(nf + nf / 8 + 64);
  ranges_.assign(nf, Range{});
  // Cell ranges of the live faces.
  using Span = tbb::blocked_range<std::size_t>;
  tbb::parallel_for(Span(0, nf, kParallelGrain), [&](const Span& r) {
    for (std::size_t f = r.begin(); f != r.end(); ++f) {
      if (!mesh.alive(FaceId(static_cast<Index>(f)))) continue;
      const auto [a, b] = cells_of_face(mesh, static_cast<Index>(f));
      // Degenerate giant faces would flood the grid (they are refused anyway).
      if (cells_in(a, b) > kMaxCells) continue;
      ranges_[f] = Range::of(a, b);
    }
  });
  // One sweep over every face's cells in face order, through the open-addressing table (kept at
  // most half full: it doubles as cells are found), numbers the cells in order of first appearance,
  // counts their entries and notes each entry's cell; the entries are then laid out cell by cell.
  // Cells are filled from their ends with the faces taken last to first, so each lists its faces
  // ascending.
  std::size_t n_entries = 0;
  for (const Range& g : ranges_) n_entries += g.set ? static_cast<std::size_t>(cells_in(g.low(), g.high())) : 0;
  resize_table(std::bit_ceil(std::max<std::size_t>(64, n_entries / 2)));
  begin_.assign(1, 0);  // begin_[c + 1] counts cell c's entries, then marks where it ends
  // Per entry, in face order, the cell it is in (no more cells than entries, and 2^32 entries
  // would take 16 GiB).
  PLATEAU_ASSERT(n_entries < std::numeric_limits<std::uint32_t>::max(), "face grid: too many entries");
  std::vector<std::uint32_t> entry_cell;
  entry_cell.reserve(n_entries);
  for (std::size_t f = 0; f < nf; ++f) {
    const Range& g = ranges_[f];
    if (!g.set) continue;
    for (std::int64_t i = g.lo[0]; i <= g.hi[0]; ++i)
      for (std::int64_t j = g.lo[1]; j <= g.hi[1]; ++j)
        for (std::int64_t k = g.lo[2]; k <= g.hi[2]; ++k) {
          const Key key = key_of(i, j, k);
          std::size_t s = mix(key) & mask_;
          while (slots_[s].key != kEmpty && slots_[s].key != key) s = (s + 1) & mask_;
          std::int64_t c = slots_[s].cell;
          if (slots_[s].key == kEmpty) {
            c = static_cast<std::int64_t>(begin_.size() - 1);
            slots_[s] = Slot{key, c};
            begin_.push_back(1);
            if (2 * (begin_.size() - 1) > slots_.size()) resize_table(2 * slots_.size());
          } else {
            ++begin_[static_cast<std::size_t>(c) + 1];
          }
          entry_cell.push_back(static_cast<std::uint32_t>(c));
        }
  }
  for (std::size_t c = 1; c < begin_.size(); ++c) begin_[c] += begin_[c - 1];
  items_.resize(n_entries);
  for (std::size_t f = nf, end = n_entries; f-- > 0;) {
    const Range& g = ranges_[f];
    if (!g.set) continue;
    const std::size_t first = end - static_cast<std::size_t>(cells_in(g.low(), g.high()));
    for (std::size_t e = first; e < end; ++e) items_[--begin_[entry_cell[e] + 1]] = static_cast<Index>(f);
    end = first;
  }
  // begin_[c + 1] now holds where cell c starts: shift down so that begin_[c] does.
  std::copy(begin_.begin() + 1, begin_.end(), begin_.begin());
  begin_.back() = n_entries;
  // Faces whose cell range does not fit the 32-bit ranges (coordinates beyond 2^31 cells) go to
  // the overflow lists.
  for (std::size_t f = 0; f < nf; ++f) {
    if (!ranges_[f].set && mesh.alive(FaceId(static_cast<Index>(f)))) insert(mesh, static_cast<Index>(f));
  }
}

void FaceGrid::resize_table(std::size_t size) {
  std::vector<Slot> old(size, Slot{});
  old.swap(slots_);
  mask_ = size - 1;
  for (const Slot& slot : old) {
    if (slot.key == kEmpty) continue;
    std::size_t s = mix(slot.key) & mask_;
    while (slots_[s].key != kEmpty) s = (s + 1) & mask_;
    slots_[s] = slot;
  }
}

std::array<std::int64_t, 3> FaceGrid::coord(const Vec3& x) const {
  return {static_cast<std::int64_t>(std::floor(x.x() / cell_)), static_cast<std::int64_t>(std::floor(x.y() / cell_)),
          static_cast<std::int64_t>(std::floor(x.z() / cell_))};
}

FaceGrid::Key FaceGrid::key_of(std::int64_t i, std::int64_t j, std::int64_t k) {
  // 21 bits per axis (wrapping is harmless: a collision only adds candidates).
  const auto m = [](std::int64_t v) { return static_cast<std::uint64_t>(v) & 0x1FFFFFu; };
  return m(i) | (m(j) << 21) | (m(k) << 42);
}

std::pair<std::array<std::int64_t, 3>, std::array<std::int64_t, 3>> FaceGrid::cells_of_face(const FoamMesh& mesh,
                                                                                            Index face) const {
  const Tri& t = mesh.tri(FaceId(face));
  Vec3 lo = mesh.position(VertexId(t[0]));
  Vec3 hi = lo;
  for (int k = 1; k < 3; ++k) {
    lo = lo.cwiseMin(mesh.position(VertexId(t[k])));
    hi = hi.cwiseMax(mesh.position(VertexId(t[k])));
  }
  return {coord(lo), coord(hi)};
}

void FaceGrid::insert(const FoamMesh& mesh, Index face) {
  const auto [a, b] = cells_of_face(mesh, face);
  if (cells_in(a, b) > kMaxCells) return;
  // A face listed before (its corners moved) is already in the cells of its last range.
  const auto f = static_cast<std::size_t>(face);
  if (f >= ranges_.size()) {
    // Grown by an eighth when full, not doubled by resize(): on a large mesh this array is a
    // noticeable part of the tracker's peak memory.
    if (f >= ranges_.capacity()) ranges_.reserve(f + 1 + ranges_.size() / 8);
    ranges_.resize(f + 1);
  }
  const Range& last = ranges_[f];
  const auto listed = [&last](std::int64_t i, std::int64_t j, std::int64_t k) {
    return last.set && i >= last.lo[0] && i <= last.hi[0] && j >= last.lo[1] && j <= last.hi[1] && k >= last.lo[2] &&
           k <= last.hi[2];
  };
  for (auto i = a[0]; i <= b[0]; ++i)
    for (auto j = a[1]; j <= b[1]; ++j)
      for (auto k = a[2]; k <= b[2]; ++k) {
        if (!listed(i, j, k)) extra_[key_of(i, j, k)].push_back(face);
      }
  ranges_[f] = Range::of(a, b);
}

std::vector<Index> FaceGrid::query(const FoamMesh& mesh, const Vec3& lo, const Vec3& hi) const {
  std::vector<Index> out;
  const auto a = coord(lo);
  const auto b = coord(hi);
  if (cells_in(a, b) > kMaxCells) {
    for (FaceId f : mesh.faces()) out.push_back(f.idx);
    return out;
  }
  for (auto i = a[0]; i <= b[0]; ++i)
    for (auto j = a[1]; j <= b[1]; ++j)
      for (auto k = a[2]; k <= b[2]; ++k) {
        for_each_in_cell(i, j, k, [&](Index f) {
          if (mesh.alive(FaceId(f))) out.push_back(f);
          return false;
        });
      }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace plateau
