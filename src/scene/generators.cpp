#include "plateau/generators.hpp"

#include <cmath>
#include <map>
#include <numbers>

#include "plateau/error.hpp"
#include "plateau/geometry.hpp"

namespace plateau {

namespace {

constexpr double kPi = std::numbers::pi;

/// Adds the triangles of a grid patch p(u, v), u, v in [0, 1], with `nu` × `nv` cells, using a
/// vertex lookup that shares vertices by key, and orients every triangle so that its normal
/// has a positive component along `front_dir`.
template <class VertexAt>
void add_patch(FoamMesh& mesh, int nu, int nv, VertexAt vertex_at, FaceLabels labels, const Vec3& front_dir) {
  for (int i = 0; i < nu; ++i) {
    for (int j = 0; j < nv; ++j) {
      const Index a = vertex_at(i, j);
      const Index b = vertex_at(i + 1, j);
      const Index c = vertex_at(i + 1, j + 1);
      const Index d = vertex_at(i, j + 1);
      // Alternate the diagonals (a checkerboard) so the triangulation has no preferred direction.
      std::array<Tri, 2> tris = ((i + j) % 2 == 0) ? std::array<Tri, 2>{Tri{a, b, c}, Tri{a, c, d}}
                                                   : std::array<Tri, 2>{Tri{a, b, d}, Tri{b, c, d}};
      for (Tri t : tris) {
        const Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                            mesh.position(VertexId(t[2])));
        if (n.dot(front_dir) < 0) std::swap(t[1], t[2]);
        mesh.add_face(t, labels);
      }
    }
  }
}

}  // namespace

double catenoid_area(double a, double b) { return kPi * a * a * (std::sinh(2 * b / a) + 2 * b / a); }

std::optional<double> catenoid_neck(double ring_radius, double b) {
  // r = a cosh(b/a); with t = b/a: r/b = cosh(t)/t, minimal at t* ≈ 1.19968. The stable branch
  // has t < t* (the larger a). Bisection on t in (0, t*).
  const double target = ring_radius / b;
  auto g = [](double t) { return std::cosh(t) / t; };
  double lo = 1e-6;
  double hi = 1.19967864;
  if (g(hi) > target) return std::nullopt;
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (g(mid) > target) lo = mid;
    else hi = mid;
  }
  return b / (0.5 * (lo + hi));
}

double equal_double_bubble_area(double volume) {
  return 27.0 * kPi / 4.0 * std::pow(8.0 * volume / (9.0 * kPi), 2.0 / 3.0);
}

double sphere_area(double volume) { return std::cbrt(36.0 * kPi * volume * volume); }

namespace {

/// Volumes and area of the standard double bubble whose outer caps have radii r1 <= r2: the
/// spheres' centres are sqrt(r1² - r1 r2 + r2²) apart (outer films meet at 120°, so their normals
/// at the triple circle make 60°), and the wall is the cap of radius r1 r2 / (r2 - r1) spanning
/// the triple circle, bulging into the larger bubble.
struct DoubleBubble {
  double v1 = 0, v2 = 0, area = 0;
};

DoubleBubble double_bubble_of_radii(double r1, double r2) {
  const auto cap_volume = [](double r, double h) { return kPi * h * h * (3 * r - h) / 3; };
  const double d = std::sqrt(r1 * r1 - r1 * r2 + r2 * r2);
  const double x1 = (d * d + r1 * r1 - r2 * r2) / (2 * d);  // centre 1 to the circle's plane
  const double x2 = d - x1;
  const double a2 = r1 * r1 - x1 * x1;  // squared radius of the triple circle
  const double h1 = r1 - x1;
  const double h2 = r2 - x2;
  double wall_area = kPi * a2;
  double lens = 0;
  if (r2 - r1 > 1e-14 * r2) {
    const double r3 = r1 * r2 / (r2 - r1);
    const double h3 = a2 / (r3 + std::sqrt(r3 * r3 - a2));  // r3 - sqrt(r3² - a²), without cancellation
    wall_area = 2 * kPi * r3 * h3;
    lens = cap_volume(r3, h3);
  }
  DoubleBubble b;
  b.v1 = 4 * kPi * r1 * r1 * r1 / 3 - cap_volume(r1, h1) + lens;
  b.v2 = 4 * kPi * r2 * r2 * r2 / 3 - cap_volume(r2, h2) - lens;
  b.area = 4 * kPi * r1 * r1 - 2 * kPi * r1 * h1 + 4 * kPi * r2 * r2 - 2 * kPi * r2 * h2 + wall_area;
  return b;
}

}  // namespace

double standard_double_bubble_area(double v1, double v2) {
  if (!(v1 > 0) || !(v2 > 0)) throw InputError("standard double bubble: both volumes must be positive");
  const double small = std::min(v1, v2);
  const double large = std::max(v1, v2);
  // The volume ratio grows monotonically with the radius ratio q = r1 / r2 in (0, 1]: bisect.
  double lo = 1e-6, hi = 1.0;
  for (int it = 0; it < 200; ++it) {
    const double q = 0.5 * (lo + hi);
    const DoubleBubble b = double_bubble_of_radii(q, 1.0);
    if (b.v1 / b.v2 < small / large) lo = q;
    else hi = q;
  }
  const DoubleBubble b = double_bubble_of_radii(0.5 * (lo + hi), 1.0);
  const double scale = std::cbrt(large / b.v2);
  return b.area * scale * scale;
}

FoamMesh make_cell_complex(int nx, int ny, int nz, const std::vector<Label>& cells, double cell_size,
                           int resolution) {
  if (resolution < 1) throw InputError("cell complex: resolution must be at least 1");
  FoamMesh mesh;
  const int n = resolution;
  const Vec3 origin = -0.5 * cell_size * Vec3(nx, ny, nz);
  auto cell = [&](int x, int y, int z) -> Label {
    if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz) return 0;
    return cells[x + nx * (y + ny * z)];
  };
  std::map<std::array<int, 3>, Index> lattice;  // fine-lattice point → vertex
  auto vertex = [&](int gx, int gy, int gz) {
    const std::array<int, 3> key{gx, gy, gz};
    auto it = lattice.find(key);
    if (it != lattice.end()) return it->second;
    const Vec3 x = origin + (cell_size / n) * Vec3(gx, gy, gz);
    const Index id = mesh.add_vertex(x).idx;
    lattice.emplace(key, id);
    return id;
  };
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3;
    const int a2 = (axis + 2) % 3;
    std::array<int, 3> dims{nx, ny, nz};
    for (int c0 = 0; c0 <= dims[axis]; ++c0) {
      for (int c1 = 0; c1 < dims[a1]; ++c1) {
        for (int c2 = 0; c2 < dims[a2]; ++c2) {
          std::array<int, 3> lo{}, hi{};
          lo[axis] = c0 - 1;
          hi[axis] = c0;
          lo[a1] = hi[a1] = c1;
          lo[a2] = hi[a2] = c2;
          const Label below = cell(lo[0], lo[1], lo[2]);
          const Label above = cell(hi[0], hi[1], hi[2]);
          if (below == above) continue;
          Vec3 dir = Vec3::Zero();
          dir[axis] = 1.0;
          auto at = [&](int i, int j) {
            std::array<int, 3> g{};
            g[axis] = c0 * n;
            g[a1] = c1 * n + i;
            g[a2] = c2 * n + j;
            return vertex(g[0], g[1], g[2]);
          };
          // Normal along +axis points from the cell below (back) into the cell above (front).
          add_patch(mesh, n, n, at, FaceLabels{above, below}, dir);
        }
      }
    }
  }
  return mesh;
}

GeneratedScene make_cube_bubble(int resolution, double volume) {
  GeneratedScene s;
  s.mesh = make_cell_complex(1, 1, 1, {1}, std::cbrt(volume), resolution);
  s.open_regions = {0};
  s.analytic_area = sphere_area(volume);
  return s;
}

GeneratedScene make_double_bubble(int resolution, double volume) {
  GeneratedScene s;
  s.mesh = make_cell_complex(2, 1, 1, {1, 2}, std::cbrt(volume), resolution);
  s.open_regions = {0};
  s.analytic_area = equal_double_bubble_area(volume);
  return s;
}

GeneratedScene make_catenoid(int segments, double a, double b) {
  if (segments < 8) throw InputError("catenoid: at least 8 ring segments are needed");
  GeneratedScene s;
  const double r = a * std::cosh(b / a);
  // Rows spaced for near-equilateral triangles; alternate rows are rotated by half a segment.
  const double arc = 2 * kPi * r / segments;
  const int rows = std::max(2, static_cast<int>(std::lround(2 * b / (arc * std::sqrt(3.0) / 2))));
  std::vector<std::vector<Index>> ring(rows + 1);
  for (int k = 0; k <= rows; ++k) {
    const double z = -b + 2 * b * k / rows;
    const bool wire = k == 0 || k == rows;
    const double shift = (k % 2) * 0.5;
    for (int i = 0; i < segments; ++i) {
      const double th = 2 * kPi * (i + shift) / segments;
      ring[k].push_back(s.mesh.add_vertex(Vec3(r * std::cos(th), r * std::sin(th), z), Vec3::Zero(), wire).idx);
    }
  }
  // Inside (region 1) is the back: normals point outward, into region 0.
  const FaceLabels labels{0, 1};
  for (int k = 0; k < rows; ++k) {
    for (int i = 0; i < segments; ++i) {
      const int i1 = (i + 1) % segments;
      const Index a0 = ring[k][i], a1 = ring[k][i1], b0 = ring[k + 1][i], b1 = ring[k + 1][i1];
      std::array<Tri, 2> tris = (k % 2 == 0) ? std::array<Tri, 2>{Tri{a0, a1, b0}, Tri{a1, b1, b0}}
                                             : std::array<Tri, 2>{Tri{a0, a1, b1}, Tri{a0, b1, b0}};
      for (Tri t : tris) {
        const Vec3 c = (s.mesh.position(VertexId(t[0])) + s.mesh.position(VertexId(t[1])) + s.mesh.position(VertexId(t[2]))) / 3;
        const Vec3 n = triangle_area_normal(s.mesh.position(VertexId(t[0])), s.mesh.position(VertexId(t[1])),
                                            s.mesh.position(VertexId(t[2])));
        if (n.dot(Vec3(c.x(), c.y(), 0)) < 0) std::swap(t[1], t[2]);
        s.mesh.add_face(t, labels);
      }
    }
  }
  s.open_regions = {0, 1};
  s.analytic_area = catenoid_area(a, b);
  return s;
}

GeneratedScene make_twisted_wire(int rings, double radius, double amplitude, int twist) {
  if (rings < 2) throw InputError("twisted_wire: at least 2 rings are needed");
  if (!(radius > 0)) throw InputError("twisted_wire: radius must be positive");
  GeneratedScene s;
  FoamMesh& mesh = s.mesh;
  // Ring k (k = 0 the centre) has 6k vertices at radius k/rings: near-equilateral triangles.
  // The film starts as a ruled cone onto the wire (height linear in r), which is not minimal.
  auto height = [&](double r, double th) { return amplitude * (r / radius) * std::sin(twist * th); };
  std::vector<std::vector<Index>> ring(rings + 1);
  std::vector<std::vector<double>> angle(rings + 1);
  ring[0].push_back(mesh.add_vertex(Vec3(0, 0, 0)).idx);
  angle[0].push_back(0.0);
  for (int k = 1; k <= rings; ++k) {
    const int m = 6 * k;
    const double r = radius * k / rings;
    for (int j = 0; j < m; ++j) {
      const double th = 2 * kPi * j / m;
      ring[k].push_back(mesh.add_vertex(Vec3(r * std::cos(th), r * std::sin(th), height(r, th)), Vec3::Zero(), k == rings).idx);
      angle[k].push_back(th);
    }
  }
  // Normals point up (+z): front is region 0 above, back region 1 below.
  const FaceLabels labels{0, 1};
  auto add = [&](Index a, Index b, Index c) {
    Tri t{a, b, c};
    const Vec3 n = triangle_area_normal(mesh.position(VertexId(a)), mesh.position(VertexId(b)), mesh.position(VertexId(c)));
    if (n.z() < 0) std::swap(t[1], t[2]);
    mesh.add_face(t, labels);
  };
  for (int j = 0; j < 6; ++j) add(ring[0][0], ring[1][j], ring[1][(j + 1) % 6]);
  for (int k = 1; k < rings; ++k) {
    // Zip rings k and k+1 by angle: advance on the ring whose next vertex comes first.
    const auto& in = ring[k];
    const auto& out = ring[k + 1];
    const std::size_t ni = in.size(), no = out.size();
    std::size_t i = 0, o = 0;
    while (i < ni || o < no) {
      const double next_in = i < ni ? (i + 1 < ni ? angle[k][i + 1] : 2 * kPi) : 1e9;
      const double next_out = o < no ? (o + 1 < no ? angle[k + 1][o + 1] : 2 * kPi) : 1e9;
      if (next_in <= next_out) {
        add(in[i % ni], in[(i + 1) % ni], out[o % no]);
        ++i;
      } else {
        add(in[i % ni], out[(o + 1) % no], out[o % no]);
        ++o;
      }
    }
  }
  s.open_regions = {0, 1};
  return s;
}

GeneratedScene make_cube_frame(int resolution, double inner) {
  if (!(inner > 0 && inner < 1)) throw InputError("cube_frame: inner must lie in (0, 1)");
  GeneratedScene s;
  FoamMesh& mesh = s.mesh;
  const int n = resolution;
  const Label bubble = 6;
  // Face regions: +x 0, -x 1, +y 2, -y 3, +z 4, -z 5.
  auto face_region = [](int axis, int sign) { return static_cast<Label>(2 * axis + (sign > 0 ? 0 : 1)); };
  // Segments across a trapezoid (from the bubble edge to the wire): about the bubble's spacing.
  const double spacing = 2 * inner / n;
  const int m = std::max(2, static_cast<int>(std::lround(std::sqrt(2.0) * (1 - inner) / spacing)));
  std::map<std::array<long, 3>, Index> shared;  // vertices keyed by rounded position
  auto vertex = [&](const Vec3& x, bool wire) {
    const std::array<long, 3> key{std::lround(x.x() * 1e9), std::lround(x.y() * 1e9), std::lround(x.z() * 1e9)};
    auto it = shared.find(key);
    if (it != shared.end()) return it->second;
    const Index id = mesh.add_vertex(x, Vec3::Zero(), wire).idx;
    shared.emplace(key, id);
    return id;
  };
  // Bubble faces.
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign : {1, -1}) {
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      Vec3 dir = Vec3::Zero();
      dir[axis] = sign;
      auto at = [&](int i, int j) {
        Vec3 x;
        x[axis] = sign * inner;
        x[a1] = -inner + 2 * inner * i / n;
        x[a2] = -inner + 2 * inner * j / n;
        return vertex(x, false);
      };
      add_patch(mesh, n, n, at, FaceLabels{face_region(axis, sign), bubble}, dir);
    }
  }
  // Trapezoids: for the cube edge along `axis` at (sign1 on a1, sign2 on a2), between the face
  // regions (a1, sign1) and (a2, sign2).
  for (int axis = 0; axis < 3; ++axis) {
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    for (int s1 : {1, -1}) {
      for (int s2 : {1, -1}) {
        auto at = [&](int i, int j) {
          // i along the edge, j from the bubble edge (0) to the wire (m).
          const double t = static_cast<double>(j) / m;
          const double half = inner + (1 - inner) * t;
          Vec3 x;
          x[axis] = -half + 2 * half * i / n;
          x[a1] = s1 * half;
          x[a2] = s2 * half;
          return vertex(x, j == m);
        };
        Vec3 front = Vec3::Zero();  // towards region (a2, s2), away from (a1, s1)
        front[a2] = s2;
        front[a1] = -s1;
        add_patch(mesh, n, m, at, FaceLabels{face_region(a2, s2), face_region(a1, s1)}, front);
      }
    }
  }
  s.open_regions = {0, 1, 2, 3, 4, 5};
  return s;
}

}  // namespace plateau
