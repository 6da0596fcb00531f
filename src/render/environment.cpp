#include "render/environment.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace plateau::render_detail {

namespace {

float smoothstep(float lo, float hi, float x) {
  const float t = std::clamp((x - lo) / (hi - lo), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}

}  // namespace

EnvironmentSampler::EnvironmentSampler(const Environment& env, const Eigen::AlignedBox3d& bounds)
    : kind_(env.kind),
      zenith_(env.zenith.cast<float>()),
      horizon_(env.horizon.cast<float>()),
      ground_(env.ground.cast<float>()),
      ground_checker_(env.ground_checker.cast<float>()),
      color_(env.color.cast<float>()),
      sun_intensity_(static_cast<float>(env.sun_intensity)),
      image_scale_(static_cast<float>(env.image_scale)) {
  const Eigen::Vector3d sun = env.sun_direction;
  sun_dir_ = (sun.norm() > 0.0 ? sun.normalized() : Eigen::Vector3d::UnitZ()).cast<float>();
  const double r = std::max(env.sun_radius_deg, 0.01) * std::numbers::pi / 180.0;
  sun_cos_inner_ = static_cast<float>(std::cos(r));
  sun_cos_outer_ = static_cast<float>(std::cos(std::min(2.0 * r, std::numbers::pi)));
  const double diag = bounds.isEmpty() ? 1.0 : std::max(bounds.diagonal().norm(), 1e-9);
  const double zmin = bounds.isEmpty() ? 0.0 : bounds.min().z();
  ground_z_ = static_cast<float>(zmin - 1.5 * diag);
  checker_size_ = static_cast<float>(0.5 * diag);
  fade_length_ = static_cast<float>(12.0 * diag);
  if (kind_ == Environment::Kind::kImage) image_ = read_png_linear(env.image);
}

Eigen::Vector3f EnvironmentSampler::sky(const Eigen::Vector3f& dir) const {
  const float up = std::clamp(dir.z(), 0.0f, 1.0f);
  Eigen::Vector3f c = horizon_ + (zenith_ - horizon_) * std::sqrt(up);
  if (sun_intensity_ > 0.0f) {
    const float cs = dir.dot(sun_dir_);
    c += Eigen::Vector3f::Constant(sun_intensity_ * smoothstep(sun_cos_outer_, sun_cos_inner_, cs));
  }
  return c;
}

Eigen::Vector3f EnvironmentSampler::picture(const Eigen::Vector3f& dir) const {
  if (image_.width == 0 || image_.height == 0) return Eigen::Vector3f::Zero();
  const float pi = std::numbers::pi_v<float>;
  const float u = 0.5f + std::atan2(dir.y(), dir.x()) / (2.0f * pi);
  const float v = std::acos(std::clamp(dir.z(), -1.0f, 1.0f)) / pi;
  const float px = u * image_.width - 0.5f;
  const float py = std::clamp(v * image_.height - 0.5f, 0.0f, image_.height - 1.0f);
  const int x0 = static_cast<int>(std::floor(px));
  const int y0 = static_cast<int>(py);
  const float fx = px - x0;
  const float fy = py - y0;
  const auto at = [this](int x, int y) -> const Eigen::Vector3f& {
    x = ((x % image_.width) + image_.width) % image_.width;
    y = std::min(y, image_.height - 1);
    return image_.pixels[static_cast<std::size_t>(y) * image_.width + x];
  };
  const Eigen::Vector3f top = at(x0, y0) * (1.0f - fx) + at(x0 + 1, y0) * fx;
  const Eigen::Vector3f bottom = at(x0, y0 + 1) * (1.0f - fx) + at(x0 + 1, y0 + 1) * fx;
  return (top * (1.0f - fy) + bottom * fy) * image_scale_;
}

Eigen::Vector3f EnvironmentSampler::radiance(const Eigen::Vector3f& org,
                                             const Eigen::Vector3f& dir) const {
  switch (kind_) {
    case Environment::Kind::kUniform:
      return color_;
    case Environment::Kind::kImage:
      return picture(dir);
    case Environment::Kind::kSky:
      break;
  }
  if (dir.z() >= 0.0f) return sky(dir);
  if (org.z() <= ground_z_) return ground_;
  const float t = (ground_z_ - org.z()) / dir.z();
  const Eigen::Vector3f p = org + t * dir;
  const long cx = std::lround(std::floor(p.x() / checker_size_));
  const long cy = std::lround(std::floor(p.y() / checker_size_));
  const Eigen::Vector3f albedo = ((cx + cy) % 2 == 0) ? ground_ : ground_checker_;
  // Far away the checker squares shrink below a pixel: blend towards their mean colour.
  const float fade = std::exp(-t / fade_length_);
  return albedo * fade + 0.5f * (ground_ + ground_checker_) * (1.0f - fade);
}

}  // namespace plateau::render_detail
