// Tiny hand-built meshes shared by the unit tests.
#pragma once

#include <array>

#include "plateau/mesh.hpp"

namespace plateau::fixtures {

/// Adds a flat n×n grid film of side `size` at height z (labels lo|hi), corners at (x0, y0), its
/// border vertices constrained.
inline void add_sheet(FoamMesh& m, int n, double size, double z, Label lo, Label hi, double x0 = 0, double y0 = 0) {
  const Index base = m.vertex_slots();
  for (int j = 0; j <= n; ++j) {
    for (int i = 0; i <= n; ++i) {
      const bool edge = i == 0 || j == 0 || i == n || j == n;
      m.add_vertex(Vec3(x0 + size * i / n, y0 + size * j / n, z), Vec3::Zero(), edge);
    }
  }
  const auto id = [&](int i, int j) { return base + j * (n + 1) + i; };
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      m.add_face({id(i, j), id(i + 1, j), id(i + 1, j + 1)}, {hi, lo});
      m.add_face({id(i, j), id(i + 1, j + 1), id(i, j + 1)}, {hi, lo});
    }
  }
}

/// Regular tetrahedron-like bubble: region 1 inside (back), air 0 outside; volume 1/6.
inline FoamMesh tetrahedral_bubble() {
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0));
  m.add_vertex(Vec3(1, 0, 0));
  m.add_vertex(Vec3(0, 1, 0));
  m.add_vertex(Vec3(0, 0, 1));
  // Outward normals (right-hand rule) point from 1 (back) into 0 (front).
  m.add_face({0, 2, 1}, {0, 1});
  m.add_face({0, 1, 3}, {0, 1});
  m.add_face({0, 3, 2}, {0, 1});
  m.add_face({1, 2, 3}, {0, 1});
  m.regions().set_closed(1, 1.0 / 6.0);
  return m;
}

/// Three films on a common edge (0,1) along z, at the given angles (radians) about it, outer
/// vertices constrained; wedge regions 0, 1, 2 (all open), counter-clockwise.
inline FoamMesh three_face_fan(std::array<double, 3> angles) {
  FoamMesh m;
  m.add_vertex(Vec3(0, 0, 0), Vec3::Zero(), true);
  m.add_vertex(Vec3(0, 0, 1), Vec3::Zero(), true);
  for (double a : angles) m.add_vertex(Vec3(std::cos(a), std::sin(a), 0.5), Vec3::Zero(), true);
  // Film k lies at angle a_k; the wedge after it (counter-clockwise) is region k, before it k-1.
  for (int k = 0; k < 3; ++k) {
    // Triangle (1, 0, apex) has normal (sin a, -cos a, 0): it points back (decreasing angle),
    // so its front is the wedge behind (k - 1) and its back the wedge ahead (k).
    const FaceLabels l{static_cast<Label>((k + 2) % 3), static_cast<Label>(k)};
    m.add_face({1, 0, 2 + k}, l);
  }
  for (Label r = 0; r < 3; ++r) m.regions().set_open(r);
  return m;
}

}  // namespace plateau::fixtures
