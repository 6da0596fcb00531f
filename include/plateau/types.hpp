// Basic vocabulary shared by every module: vectors, element handles and region labels.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <compare>
#include <cstdint>
#include <functional>
#include <limits>

namespace plateau {

using Vec3 = Eigen::Vector3d;
using Index = std::int32_t;

/// Elements per task at least in the parallel loops whose result does not depend on how the range
/// is split (per-element maps): fine enough that two threads share a mesh of a thousand
/// vertices, coarse enough that a task's work dwarfs its scheduling.
inline constexpr Index kParallelGrain = 256;
/// A region label: a small non-negative integer naming a connected volume of air.
using Label = std::int32_t;

inline constexpr Index kInvalidIndex = -1;

namespace detail {
/// Typed index with value semantics; `Tag` only distinguishes the handle kinds.
template <class Tag>
struct Handle {
  Index idx = kInvalidIndex;
  constexpr Handle() = default;
  constexpr explicit Handle(Index i) : idx(i) {}
  [[nodiscard]] constexpr bool valid() const { return idx >= 0; }
  constexpr auto operator<=>(const Handle&) const = default;
};
struct VertexTag {};
struct FaceTag {};
}  // namespace detail

/// Handle of a vertex of a FoamMesh (an index into its vertex arrays).
using VertexId = detail::Handle<detail::VertexTag>;
/// Handle of a triangle of a FoamMesh.
using FaceId = detail::Handle<detail::FaceTag>;

/// Vertex ids of a triangle, in the order that defines its normal (right-hand rule).
using Tri = std::array<Index, 3>;

/// The two regions a triangle separates: its normal points from `back` into `front`.
struct FaceLabels {
  Label front = 0;
  Label back = 0;
  constexpr bool operator==(const FaceLabels&) const = default;
  [[nodiscard]] constexpr bool touches(Label r) const { return front == r || back == r; }
  /// The label on the other side from `r` (which must be one of the two).
  [[nodiscard]] constexpr Label other(Label r) const { return front == r ? back : front; }
  [[nodiscard]] constexpr FaceLabels flipped() const { return {back, front}; }
};

}  // namespace plateau

template <class Tag>
struct std::hash<plateau::detail::Handle<Tag>> {
  std::size_t operator()(const plateau::detail::Handle<Tag>& h) const noexcept {
    return std::hash<plateau::Index>{}(h.idx);
  }
};
