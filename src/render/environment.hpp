// Radiance arriving from outside the films along a ray.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "plateau/render.hpp"
#include "render/image_io.hpp"

namespace plateau::render_detail {

class EnvironmentSampler {
 public:
  /// Prepares `env` for a mesh with bounding box `bounds` (which places the ground plane). Reads
  /// the image of an image environment; throws InputError if it cannot.
  EnvironmentSampler(const Environment& env, const Eigen::AlignedBox3d& bounds);

  /// Linear sRGB radiance seen from `org` along the unit vector `dir`.
  [[nodiscard]] Eigen::Vector3f radiance(const Eigen::Vector3f& org,
                                         const Eigen::Vector3f& dir) const;

 private:
  [[nodiscard]] Eigen::Vector3f sky(const Eigen::Vector3f& dir) const;
  [[nodiscard]] Eigen::Vector3f picture(const Eigen::Vector3f& dir) const;

  Environment::Kind kind_;
  Eigen::Vector3f zenith_, horizon_, ground_, ground_checker_, sun_dir_, color_;
  float sun_intensity_ = 0.0f;
  float sun_cos_inner_ = 1.0f;
  float sun_cos_outer_ = 1.0f;
  float ground_z_ = 0.0f;
  float checker_size_ = 1.0f;
  float fade_length_ = 1.0f;
  float image_scale_ = 1.0f;
  LinearPicture image_;
};

}  // namespace plateau::render_detail
