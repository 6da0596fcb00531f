#include "tracker/face_grid.hpp"

#include <algorithm>
#include <cmath>

namespace plateau {

FaceGrid::FaceGrid(const FoamMesh& mesh, double cell) : cell_(cell > 0 ? cell : 1.0) {
  for (FaceId f : mesh.faces()) insert(mesh, f.idx);
}

std::array<std::int64_t, 3> FaceGrid::coord(const Vec3& x) const {
  return {static_cast<std::int64_t>(std::floor(x.x() / cell_)), static_cast<std::int64_t>(std::floor(x.y() / cell_)),
          static_cast<std::int64_t>(std::floor(x.z() / cell_))};
}

FaceGrid::Key FaceGrid::key(std::int64_t i, std::int64_t j, std::int64_t k) {
  // 21 bits per axis (wrapping is harmless: a collision only adds candidates).
  const auto m = [](std::int64_t v) { return static_cast<std::uint64_t>(v) & 0x1FFFFFu; };
  return m(i) | (m(j) << 21) | (m(k) << 42);
}

void FaceGrid::insert(const FoamMesh& mesh, Index face) {
  const Tri& t = mesh.tri(FaceId(face));
  Vec3 lo = mesh.position(VertexId(t[0]));
  Vec3 hi = lo;
  for (int k = 1; k < 3; ++k) {
    lo = lo.cwiseMin(mesh.position(VertexId(t[k])));
    hi = hi.cwiseMax(mesh.position(VertexId(t[k])));
  }
  const auto a = coord(lo);
  const auto b = coord(hi);
  // Degenerate giant faces would flood the grid; cap the span (they are refused anyway).
  if ((b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1) > kMaxCells) return;
  // A face inserted again (its vertices moved) is already listed in the cells of its last range.
  const auto f = static_cast<std::size_t>(face);
  if (f >= ranges_.size()) ranges_.resize(f + 1);
  const Range& last = ranges_[f];
  const auto listed = [&last](std::int64_t i, std::int64_t j, std::int64_t k) {
    return last.set && i >= last.lo[0] && i <= last.hi[0] && j >= last.lo[1] && j <= last.hi[1] && k >= last.lo[2] &&
           k <= last.hi[2];
  };
  for (auto i = a[0]; i <= b[0]; ++i)
    for (auto j = a[1]; j <= b[1]; ++j)
      for (auto k = a[2]; k <= b[2]; ++k) {
        if (!listed(i, j, k)) cells_[key(i, j, k)].push_back(face);
      }
  ranges_[f] = Range{a, b, true};
}

std::span<const Index> FaceGrid::cell_faces(std::int64_t i, std::int64_t j, std::int64_t k) const {
  const auto it = cells_.find(key(i, j, k));
  if (it == cells_.end()) return {};
  return it->second;
}

std::vector<Index> FaceGrid::query(const FoamMesh& mesh, const Vec3& lo, const Vec3& hi) const {
  std::vector<Index> out;
  const auto a = coord(lo);
  const auto b = coord(hi);
  if ((b[0] - a[0] + 1) * (b[1] - a[1] + 1) * (b[2] - a[2] + 1) > kMaxCells) {
    for (FaceId f : mesh.faces()) out.push_back(f.idx);
    return out;
  }
  for (auto i = a[0]; i <= b[0]; ++i)
    for (auto j = a[1]; j <= b[1]; ++j)
      for (auto k = a[2]; k <= b[2]; ++k) {
        auto it = cells_.find(key(i, j, k));
        if (it == cells_.end()) continue;
        for (Index f : it->second) {
          if (mesh.alive(FaceId(f))) out.push_back(f);
        }
      }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

}  // namespace plateau
