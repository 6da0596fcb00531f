// Test meshes for the renderer: a flat square film and a standard double bubble.
#pragma once

#include <cmath>
#include <numbers>
#include <vector>

#include "plateau/mesh_data.hpp"

namespace plateau::render_test {

/// A square film of side 2 * half in the plane z = 0, as two triangles.
inline MeshData flat_film(double half) {
  MeshData m;
  m.positions = {{-half, -half, 0.0}, {half, -half, 0.0}, {half, half, 0.0}, {-half, half, 0.0}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}};
  m.labels = {{1, 0}, {1, 0}};
  return m;
}

/// Two equal spherical caps of radius `r` whose centres lie r apart on the x axis, shifted by
/// `offset`, closed by the flat disc they share (the symmetric double bubble). `around` segments
/// around the axis, `cap_rings` rings per cap, `disc_rings` rings on the disc. Region 1 is the
/// bubble at -x, region 2 the one at +x, 0 the outside.
inline MeshData double_bubble(double r = 1.0, int around = 40, int cap_rings = 24,
                              int disc_rings = 8, Vec3 offset = Vec3(0.0, 0.0, 0.0)) {
  MeshData m;
  const double pi = std::numbers::pi;
  const double h = 0.5 * r;
  const double phi_max = std::acos(-h / r);  // polar angle where a cap meets the plane x = 0
  const auto ring_point = [&](double x, double radius, int k) -> Vec3 {
    const double psi = 2.0 * pi * k / around;
    return Vec3(x, radius * std::cos(psi), radius * std::sin(psi)) + offset;
  };
  // The shared rim: the triple junction of the three films.
  const auto rim = static_cast<Index>(m.positions.size());
  for (int k = 0; k < around; ++k) m.positions.push_back(ring_point(0.0, r * std::sin(phi_max), k));

  // Adds a pole and rings (the last one being the rim) as a fan plus quad strips.
  const auto add_sheet = [&](const Vec3& pole, const std::vector<Index>& ring_starts,
                             FaceLabels labels) {
    const auto p = static_cast<Index>(m.positions.size());
    m.positions.push_back(pole);
    for (int k = 0; k < around; ++k) {
      const Index a = ring_starts[0] + k;
      const Index b = ring_starts[0] + (k + 1) % around;
      m.triangles.push_back({p, a, b});
      m.labels.push_back(labels);
    }
    for (std::size_t i = 0; i + 1 < ring_starts.size(); ++i) {
      for (int k = 0; k < around; ++k) {
        const Index a = ring_starts[i] + k;
        const Index b = ring_starts[i] + (k + 1) % around;
        const Index c = ring_starts[i + 1] + k;
        const Index d = ring_starts[i + 1] + (k + 1) % around;
        m.triangles.push_back({a, c, d});
        m.triangles.push_back({a, d, b});
        m.labels.push_back(labels);
        m.labels.push_back(labels);
      }
    }
  };
  for (int side = -1; side <= 1; side += 2) {
    const double cx = side * h;
    std::vector<Index> starts;
    for (int i = 1; i < cap_rings; ++i) {
      const double phi = phi_max * i / cap_rings;
      starts.push_back(static_cast<Index>(m.positions.size()));
      for (int k = 0; k < around; ++k) {
        m.positions.push_back(ring_point(cx + side * r * std::cos(phi), r * std::sin(phi), k));
      }
    }
    starts.push_back(rim);
    add_sheet(Vec3(cx + side * r, 0.0, 0.0) + offset, starts,
              side < 0 ? FaceLabels{0, 1} : FaceLabels{0, 2});
  }
  std::vector<Index> starts;
  const double a = r * std::sin(phi_max);
  for (int i = 1; i < disc_rings; ++i) {
    starts.push_back(static_cast<Index>(m.positions.size()));
    for (int k = 0; k < around; ++k) m.positions.push_back(ring_point(0.0, a * i / disc_rings, k));
  }
  starts.push_back(rim);
  add_sheet(offset, starts, FaceLabels{2, 1});
  return m;
}

}  // namespace plateau::render_test
