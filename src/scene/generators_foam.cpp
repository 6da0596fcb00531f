// Generators of the topology-change scenes: clusters and foams of cubic cells, two bubbles moving
// towards each other, and a bubble above a film on a wire square.
#include <algorithm>
#include <cmath>
#include <random>
#include <string>

#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/stats.hpp"

namespace plateau {

namespace {

/// Copies every vertex and face of `src` into `dst`, shifting positions by `offset`, giving every
/// copied vertex `velocity` and mapping each face label l to `relabel[l]`.
void append_mesh(FoamMesh& dst, const FoamMesh& src, const Vec3& offset, const Vec3& velocity,
                 const std::vector<Label>& relabel) {
  std::vector<Index> id(static_cast<std::size_t>(src.vertex_slots()), kInvalidIndex);
  for (VertexId v : src.vertices()) {
    id[static_cast<std::size_t>(v.idx)] =
        dst.add_vertex(src.position(v) + offset, velocity, src.constrained(v)).idx;
  }
  for (FaceId f : src.faces()) {
    const Tri& t = src.tri(f);
    const FaceLabels l = src.labels(f);
    dst.add_face({id[static_cast<std::size_t>(t[0])], id[static_cast<std::size_t>(t[1])],
                  id[static_cast<std::size_t>(t[2])]},
                 FaceLabels{relabel.at(static_cast<std::size_t>(l.front)),
                            relabel.at(static_cast<std::size_t>(l.back))});
  }
}

void require(bool ok, const std::string& message) {
  if (!ok) throw InputError(message);
}

}  // namespace

GeneratedScene make_lattice(int cells, int resolution, double cell_volume) {
  require(cells >= 1 && cells <= 40,
          "lattice: cells per side must be in [1, 40], got " + std::to_string(cells));
  require(cell_volume > 0 && std::isfinite(cell_volume),
          "lattice: the cell volume must be positive");
  const int k = cells;
  std::vector<Label> labels(static_cast<std::size_t>(k) * k * k);
  for (std::size_t i = 0; i < labels.size(); ++i) labels[i] = static_cast<Label>(i + 1);
  GeneratedScene s;
  s.mesh = make_cell_complex(k, k, k, labels, std::cbrt(cell_volume), resolution);
  s.open_regions = {0};
  return s;
}

GeneratedScene make_six_bubbles(int resolution, double volume) {
  require(resolution >= 2 && resolution % 2 == 0,
          "six_bubbles: resolution must be even and at least 2 (each bubble face is 2 × 2 cell "
          "faces), got " +
              std::to_string(resolution));
  require(volume > 0 && std::isfinite(volume), "six_bubbles: the bubble volume must be positive");
  // Bubbles of 2×2×2 half-size cells; the back row is shifted by half a bubble along x, so that
  // every film edge where bubbles meet is a triple (Plateau) border and every point where four
  // regions meet a tetrahedral quad point: the cluster obeys Plateau's rules from the start.
  const int nx = 7, ny = 4, nz = 2;
  std::vector<Label> cells(static_cast<std::size_t>(nx * ny * nz), 0);
  for (int z = 0; z < nz; ++z) {
    for (int y = 0; y < ny; ++y) {
      for (int x = 0; x < nx; ++x) {
        Label l = 0;
        if (y < 2 && x < 6) l = static_cast<Label>(1 + x / 2);
        if (y >= 2 && x >= 1) l = static_cast<Label>(4 + (x - 1) / 2);
        cells[static_cast<std::size_t>(x + nx * (y + ny * z))] = l;
      }
    }
  }
  GeneratedScene s;
  s.mesh = make_cell_complex(nx, ny, nz, cells, 0.5 * std::cbrt(volume), resolution / 2);
  s.open_regions = {0};
  return s;
}

std::vector<Label> foam_cell_labels(int cells, std::uint64_t seed) {
  require(cells >= 1 && cells <= 40,
          "foam: cells per side must be in [1, 40], got " + std::to_string(cells));
  const int k = cells;
  const auto n = static_cast<std::size_t>(k) * k * k;
  std::vector<Label> label(n, 0);
  std::mt19937_64 rng(seed);
  // The modulo of the raw 64-bit draws (unlike the standard distributions) gives the same
  // foam with every standard library.
  auto draw = [&rng](std::size_t m) { return static_cast<std::size_t>(rng() % m); };
  auto neighbours = [k](std::size_t c, std::vector<std::size_t>& out) {
    const int x = static_cast<int>(c % k), y = static_cast<int>((c / k) % k),
              z = static_cast<int>(c / (k * k));
    const int d[6][3] = {{-1, 0, 0}, {1, 0, 0}, {0, -1, 0}, {0, 1, 0}, {0, 0, -1}, {0, 0, 1}};
    for (const auto& e : d) {
      const int a = x + e[0], b = y + e[1], g = z + e[2];
      if (a < 0 || b < 0 || g < 0 || a >= k || b >= k || g >= k) continue;
      out.push_back(static_cast<std::size_t>(a + k * (b + k * g)));
    }
  };
  // Groups of at most four face-connected cells: any two cells of a group that share an edge or
  // a corner are then joined inside the 2×2×2 block around it, so no region touches itself
  // across an edge or at a point only.
  Label next = 1;
  std::vector<std::size_t> group, candidates;
  for (std::size_t c = 0; c < n; ++c) {
    if (label[c] != 0) continue;
    const std::size_t size = 1 + draw(4);
    group.assign(1, c);
    label[c] = next;
    while (group.size() < size) {
      candidates.clear();
      for (std::size_t g : group) neighbours(g, candidates);
      std::sort(candidates.begin(), candidates.end());
      candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
      candidates.erase(std::remove_if(candidates.begin(), candidates.end(),
                                      [&](std::size_t q) { return label[q] != 0; }),
                       candidates.end());
      if (candidates.empty()) break;
      const std::size_t pick = candidates[draw(candidates.size())];
      label[pick] = next;
      group.push_back(pick);
    }
    ++next;
  }
  return label;
}

GeneratedScene make_foam(int cells, int resolution, std::uint64_t seed, double cell_volume) {
  require(cell_volume > 0 && std::isfinite(cell_volume), "foam: the cell volume must be positive");
  GeneratedScene s;
  s.mesh = make_cell_complex(cells, cells, cells, foam_cell_labels(cells, seed),
                             std::cbrt(cell_volume), resolution);
  s.open_regions = {0};
  return s;
}

GeneratedScene make_two_bubbles(int resolution, double volume, double gap, double speed) {
  require(volume > 0 && std::isfinite(volume), "two_bubbles: the bubble volume must be positive");
  require(gap > 0 && std::isfinite(gap), "two_bubbles: the gap must be positive");
  require(std::isfinite(speed), "two_bubbles: the speed must be finite");
  const double side = std::cbrt(volume);
  const FoamMesh cube = make_cell_complex(1, 1, 1, {1}, side, resolution);
  const double shift = 0.5 * (side + gap);
  GeneratedScene s;
  append_mesh(s.mesh, cube, Vec3(-shift, 0, 0), Vec3(speed, 0, 0), {0, 1});
  append_mesh(s.mesh, cube, Vec3(shift, 0, 0), Vec3(-speed, 0, 0), {0, 2});
  s.open_regions = {0};
  s.analytic_area = equal_double_bubble_area(volume);
  return s;
}

GeneratedScene make_bubble_on_film(int resolution, double volume, double gap, double speed,
                                   double half_width) {
  require(volume > 0 && std::isfinite(volume),
          "bubble_on_film: the bubble volume must be positive");
  require(gap > 0 && std::isfinite(gap), "bubble_on_film: the gap must be positive");
  require(std::isfinite(speed), "bubble_on_film: the speed must be finite");
  const double side = std::cbrt(volume);
  require(half_width > 0.5 * side && std::isfinite(half_width),
          "bubble_on_film: the wire square (half width " + format_double(half_width) +
              ") must be wider than the bubble (side " + format_double(side) + ")");
  GeneratedScene s;
  FoamMesh& mesh = s.mesh;
  // The film: a square grid at z = 0 with about the bubble's spacing, its border on the wire.
  const int m = std::max(2, static_cast<int>(std::lround(2 * half_width * resolution / side)));
  std::vector<Index> grid(static_cast<std::size_t>((m + 1) * (m + 1)));
  for (int j = 0; j <= m; ++j) {
    for (int i = 0; i <= m; ++i) {
      const bool wire = i == 0 || j == 0 || i == m || j == m;
      const Vec3 x(-half_width + 2 * half_width * i / m, -half_width + 2 * half_width * j / m, 0);
      grid[static_cast<std::size_t>(i + (m + 1) * j)] = mesh.add_vertex(x, Vec3::Zero(), wire).idx;
    }
  }
  auto at = [&](int i, int j) { return grid[static_cast<std::size_t>(i + (m + 1) * j)]; };
  // Normals point up: region 0 above is the front, region 1 below the back. Diagonals alternate.
  for (int j = 0; j < m; ++j) {
    for (int i = 0; i < m; ++i) {
      const Index a = at(i, j), b = at(i + 1, j), c = at(i + 1, j + 1), d = at(i, j + 1);
      if ((i + j) % 2 == 0) {
        mesh.add_face({a, b, c}, FaceLabels{0, 1});
        mesh.add_face({a, c, d}, FaceLabels{0, 1});
      } else {
        mesh.add_face({a, b, d}, FaceLabels{0, 1});
        mesh.add_face({b, c, d}, FaceLabels{0, 1});
      }
    }
  }
  // The bubble (region 2), its bottom face `gap` above the film, falling at `speed`.
  const FoamMesh cube = make_cell_complex(1, 1, 1, {1}, side, resolution);
  append_mesh(mesh, cube, Vec3(0, 0, gap + 0.5 * side), Vec3(0, 0, -speed), {0, 2});
  s.open_regions = {0, 1};
  return s;
}

}  // namespace plateau
