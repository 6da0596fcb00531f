// A triangle scene for ray queries. The ray tracing library stays behind this interface: only
// embree_scene.cpp includes it.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <vector>

#include "plateau/types.hpp"

namespace plateau::render_detail {

/// The nearest intersection along a ray.
struct RayHit {
  float t = 0.0f;
  std::uint32_t triangle = 0;
  /// Barycentric weights of the triangle's second and third vertex at the hit point.
  float u = 0.0f;
  float v = 0.0f;
  /// Unnormalised geometric normal, (v1 - v0) x (v2 - v0).
  Eigen::Vector3f normal = Eigen::Vector3f::Zero();
};

/// An immutable, thread-safe acceleration structure over triangles (double-sided).
class RayScene {
 public:
  /// Builds the structure. Triangle indices must be valid for `vertices`. Throws IoError if the
  /// ray tracing device or scene cannot be created.
  RayScene(const std::vector<Eigen::Vector3f>& vertices, const std::vector<Tri>& triangles);
  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  /// The nearest hit with t in [t_near, t_far] along org + t * dir, if any.
  bool intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near, float t_far,
                 RayHit* hit) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace plateau::render_detail
