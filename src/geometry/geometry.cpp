#include "plateau/geometry.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

#include "plateau/error.hpp"
#include "plateau/mesh.hpp"

namespace plateau {

std::array<Vec3, 3> triangle_area_gradient(const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  const Vec3 n = triangle_area_normal(x0, x1, x2);
  const double len = n.norm();
  if (!(len > 0)) return {Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  const Vec3 u = n / (2.0 * len);
  return {u.cross(x2 - x1), u.cross(x0 - x2), u.cross(x1 - x0)};
}

double face_area(const FoamMesh& mesh, FaceId f) {
  const Tri& t = mesh.tri(f);
  return triangle_area(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                       mesh.position(VertexId(t[2])));
}

Vec3 face_unit_normal(const FoamMesh& mesh, FaceId f) {
  const Tri& t = mesh.tri(f);
  const Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                      mesh.position(VertexId(t[2])));
  const double len = n.norm();
  return len > 0 ? Vec3(n / len) : Vec3::Zero();
}

double total_area(const FoamMesh& mesh) {
  // Fixed-size chunks summed in order: the same result for any thread count.
  const Index nf = mesh.face_slots();
  constexpr Index kChunk = 4096;
  const Index nchunks = (nf + kChunk - 1) / kChunk;
  std::vector<double> partial(static_cast<std::size_t>(nchunks), 0.0);
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  const auto alive = mesh.face_alive();
  tbb::parallel_for(Index(0), nchunks, [&](Index c) {
    double s = 0;
    for (Index f = c * kChunk; f < std::min(nf, (c + 1) * kChunk); ++f) {
      if (!alive[static_cast<std::size_t>(f)]) continue;
      const Tri& t = tris[static_cast<std::size_t>(f)];
      s += triangle_area(pos[static_cast<std::size_t>(t[0])], pos[static_cast<std::size_t>(t[1])],
                         pos[static_cast<std::size_t>(t[2])]);
    }
    partial[static_cast<std::size_t>(c)] = s;
  });
  double total = 0;
  for (double s : partial) total += s;
  return total;
}

namespace {

/// The mixed Voronoi share of triangle (x0, x1, x2) belonging to corner 0 (Meyer et al.): the
/// Voronoi area when the triangle is not obtuse, else half or a quarter of its area. e1 = x1 - x0,
/// e2 = x2 - x0, e12 = x2 - x1 and twice_area = |e1 × e2|.
double mixed_voronoi_share(const Vec3& e1, const Vec3& e2, const Vec3& e12, double twice_area) {
  if (!(twice_area > 0)) return 0.0;
  const double area = 0.5 * twice_area;
  if (e1.dot(e2) < 0) return 0.5 * area;                        // obtuse at this corner
  if (e1.dot(e12) > 0 || e2.dot(e12) < 0) return 0.25 * area;   // obtuse at another corner
  const double cot1 = -e1.dot(e12) / twice_area;  // angle at x1 (between x0-x1 and x2-x1)
  const double cot2 = e2.dot(e12) / twice_area;   // angle at x2
  return (e2.squaredNorm() * cot1 + e1.squaredNorm() * cot2) / 8.0;
}

/// Per live vertex, over its faces in the order of its face list: the area gradient (if `grad`)
/// and the mixed Voronoi mass (if `mass`), from one cross product per face corner.
void gather_gradient_and_mass(const FoamMesh& mesh, Vec3* grad, double* mass) {
  const Index nv = mesh.vertex_slots();
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      const auto i = static_cast<std::size_t>(v);
      if (!mesh.alive(VertexId(v))) {
        if (grad != nullptr) grad[i] = Vec3::Zero();
        if (mass != nullptr) mass[i] = 0.0;
        continue;
      }
      Vec3 g = Vec3::Zero();
      double m = 0;
      for (Index f : mesh.vertex_faces(VertexId(v))) {
        const Tri& t = tris[static_cast<std::size_t>(f)];
        const int k = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
        const Vec3& xi = pos[static_cast<std::size_t>(t[k])];
        const Vec3& xj = pos[static_cast<std::size_t>(t[(k + 1) % 3])];
        const Vec3& xk = pos[static_cast<std::size_t>(t[(k + 2) % 3])];
        const Vec3 e1 = xj - xi;
        const Vec3 e2 = xk - xi;
        const Vec3 e12 = xk - xj;
        const Vec3 n = e1.cross(e2);
        const double len = n.norm();
        if (grad != nullptr && len > 0) g += (n / (2.0 * len)).cross(e12);
        if (mass != nullptr) m += mixed_voronoi_share(e1, e2, e12, len);
      }
      if (grad != nullptr) grad[i] = g;
      if (mass != nullptr) mass[i] = m;
    }
  });
}

}  // namespace

std::vector<Vec3> area_gradient(const FoamMesh& mesh) {
  // Gather per vertex (no write conflicts, order of summation fixed by the adjacency list).
  std::vector<Vec3> grad(static_cast<std::size_t>(mesh.vertex_slots()));
  gather_gradient_and_mass(mesh, grad.data(), nullptr);
  return grad;
}

std::vector<double> lumped_masses(const FoamMesh& mesh) {
  std::vector<double> m(static_cast<std::size_t>(mesh.vertex_slots()));
  gather_gradient_and_mass(mesh, nullptr, m.data());
  return m;
}

void area_gradient_and_masses(const FoamMesh& mesh, std::vector<Vec3>& grad, std::vector<double>& mass) {
  grad.resize(static_cast<std::size_t>(mesh.vertex_slots()));
  mass.resize(static_cast<std::size_t>(mesh.vertex_slots()));
  gather_gradient_and_mass(mesh, grad.data(), mass.data());
}

std::vector<double> region_volumes(const FoamMesh& mesh) {
  const Label nr = std::max(mesh.regions().size(), mesh.label_bound());
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  const auto labels = mesh.face_labels();
  // Reference point: bounding-box centre of the live vertices (minima and maxima are exact, so
  // the parallel reduction gives the same box for any thread count).
  using Bounds = std::pair<Vec3, Vec3>;
  const Bounds empty{Vec3::Constant(std::numeric_limits<double>::infinity()),
                     Vec3::Constant(-std::numeric_limits<double>::infinity())};
  const auto [lo, hi] = tbb::parallel_reduce(
      tbb::blocked_range<Index>(0, mesh.vertex_slots(), 8192), empty,
      [&](const tbb::blocked_range<Index>& r, Bounds b) {
        for (Index v = r.begin(); v < r.end(); ++v) {
          if (!mesh.alive(VertexId(v))) continue;
          b.first = b.first.cwiseMin(pos[static_cast<std::size_t>(v)]);
          b.second = b.second.cwiseMax(pos[static_cast<std::size_t>(v)]);
        }
        return b;
      },
      [](const Bounds& a, const Bounds& b) { return Bounds{a.first.cwiseMin(b.first), a.second.cwiseMax(b.second)}; });
  const Vec3 c = mesh.num_vertices() > 0 ? Vec3(0.5 * (lo + hi)) : Vec3::Zero();
  // Chunked partial sums per region, combined in chunk order: deterministic for any thread count.
  const Index nf = mesh.face_slots();
  constexpr Index kChunk = 8192;
  const Index nchunks = (nf + kChunk - 1) / kChunk;
  std::vector<std::vector<double>> partial(static_cast<std::size_t>(nchunks),
                                           std::vector<double>(static_cast<std::size_t>(nr), 0.0));
  tbb::parallel_for(Index(0), nchunks, [&](Index ch) {
    auto& acc = partial[static_cast<std::size_t>(ch)];
    for (Index f = ch * kChunk; f < std::min(nf, (ch + 1) * kChunk); ++f) {
      if (!mesh.alive(FaceId(f))) continue;
      const Tri& t = tris[static_cast<std::size_t>(f)];
      const Vec3 a = pos[static_cast<std::size_t>(t[0])] - c;
      const Vec3 b = pos[static_cast<std::size_t>(t[1])] - c;
      const Vec3 d = pos[static_cast<std::size_t>(t[2])] - c;
      const double v6 = a.dot(b.cross(d)) / 6.0;
      const FaceLabels l = labels[static_cast<std::size_t>(f)];
      if (l.back >= 0 && l.back < nr) acc[static_cast<std::size_t>(l.back)] += v6;
      if (l.front >= 0 && l.front < nr) acc[static_cast<std::size_t>(l.front)] -= v6;
    }
  });
  std::vector<double> vol(static_cast<std::size_t>(nr), 0.0);
  for (const auto& acc : partial) {
    for (std::size_t r = 0; r < vol.size(); ++r) vol[r] += acc[r];
  }
  return vol;
}

std::vector<InterfaceArea> interface_areas(const FoamMesh& mesh) {
  std::vector<std::pair<std::pair<Label, Label>, double>> items;
  items.reserve(static_cast<std::size_t>(mesh.num_faces()));
  for (FaceId f : mesh.faces()) {
    const FaceLabels l = mesh.labels(f);
    items.push_back({{std::min(l.front, l.back), std::max(l.front, l.back)}, face_area(mesh, f)});
  }
  std::stable_sort(items.begin(), items.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<InterfaceArea> out;
  for (const auto& [key, area] : items) {
    if (out.empty() || out.back().a != key.first || out.back().b != key.second) {
      out.push_back({key.first, key.second, 0.0});
    }
    out.back().area += area;
  }
  return out;
}

Vec3 sheet_normal(const FoamMesh& mesh, VertexId v, Label back, Label front) {
  Vec3 n = Vec3::Zero();
  for (Index f : mesh.vertex_faces(v)) {
    const FaceLabels l = mesh.labels(FaceId(f));
    const Tri& t = mesh.tri(FaceId(f));
    const Vec3 an = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                         mesh.position(VertexId(t[2])));
    if (l.back == back && l.front == front) n += an;
    else if (l.back == front && l.front == back) n -= an;
  }
  return 0.5 * n;
}

std::vector<Label> vertex_regions(const FoamMesh& mesh, VertexId v) {
  std::vector<Label> out;
  out.reserve(2 * mesh.vertex_faces(v).size());
  for (Index f : mesh.vertex_faces(v)) {
    const FaceLabels l = mesh.labels(FaceId(f));
    out.push_back(l.front);
    out.push_back(l.back);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

bool single_film_at(const FoamMesh& mesh, VertexId v, Label& lo, Label& hi) {
  const auto faces = mesh.vertex_faces(v);
  if (faces.empty()) return false;
  const FaceLabels first = mesh.labels(FaceId(faces[0]));
  if (first.front == first.back) return false;
  for (Index f : faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    if (!(l == first) && !(l == first.flipped())) return false;
  }
  lo = std::min(first.front, first.back);
  hi = std::max(first.front, first.back);
  return true;
}

std::size_t count_vertex_regions(const FoamMesh& mesh, VertexId v) {
  Label lo = 0;
  Label hi = 0;
  if (single_film_at(mesh, v, lo, hi)) return 2;
  // Junctions: the labels gathered on the stack while there are few faces.
  constexpr std::size_t kFew = 32;
  const auto faces = mesh.vertex_faces(v);
  if (faces.size() > kFew) return vertex_regions(mesh, v).size();
  std::array<Label, 2 * kFew> seen{};
  std::size_t n = 0;
  for (Index f : faces) {
    const FaceLabels l = mesh.labels(FaceId(f));
    for (const Label x : {l.front, l.back}) {
      if (std::find(seen.begin(), seen.begin() + static_cast<std::ptrdiff_t>(n), x) ==
          seen.begin() + static_cast<std::ptrdiff_t>(n)) {
        seen[n++] = x;
      }
    }
  }
  return n;
}

VertexClass classify_vertex(const FoamMesh& mesh, VertexId v) {
  const std::size_t n = count_vertex_regions(mesh, v);
  if (n == 0) return VertexClass::Isolated;
  if (n <= 2) return VertexClass::Manifold;
  if (n == 3) return VertexClass::Triple;
  return VertexClass::Quad;
}

JunctionCounts count_junctions(const FoamMesh& mesh, const EdgeList& edges) {
  JunctionCounts c;
  for (Index e = 0; e < edges.size(); ++e) {
    const Index k = edges.valence(e);
    c.max_faces_per_edge = std::max(c.max_faces_per_edge, k);
    if (k == 1) ++c.boundary_edges;
    else if (k == 3) ++c.triple_edges;
    else if (k > 3) ++c.higher_edges;
  }
  for (VertexId v : mesh.vertices()) {
    if (classify_vertex(mesh, v) == VertexClass::Quad) ++c.quad_vertices;
  }
  return c;
}

Vec3 edge_conormal(const FoamMesh& mesh, const Tri& tri, Index a, Index b) {
  const Vec3& xa = mesh.position(VertexId(a));
  const Vec3 e = (mesh.position(VertexId(b)) - xa).normalized();
  const Vec3 w = mesh.position(VertexId(opposite_vertex(tri, a, b))) - xa;
  const Vec3 c = w - w.dot(e) * e;
  const double len = c.norm();
  return len > 0 ? Vec3(c / len) : Vec3::Zero();
}

std::vector<FaceAroundEdge> sort_faces_around_edge(const FoamMesh& mesh, Index a, Index b,
                                                   std::span<const Index> faces) {
  std::vector<FaceAroundEdge> out;
  if (faces.empty()) return out;
  const Vec3 e = (mesh.position(VertexId(b)) - mesh.position(VertexId(a))).normalized();
  const Vec3 ref = edge_conormal(mesh, mesh.tri(FaceId(faces[0])), a, b);
  const Vec3 up = e.cross(ref);
  for (Index f : faces) {
    const Vec3 c = edge_conormal(mesh, mesh.tri(FaceId(f)), a, b);
    double ang = std::atan2(c.dot(up), c.dot(ref));
    if (ang < 0) ang += 2 * std::numbers::pi;
    if (f == faces[0]) ang = 0;
    out.push_back({f, ang});
  }
  std::stable_sort(out.begin(), out.end(), [](const FaceAroundEdge& x, const FaceAroundEdge& y) {
    return x.angle < y.angle || (x.angle == y.angle && x.face < y.face);
  });
  return out;
}

Vec3 curve_end_tangent(const Vec3& p0, const Vec3& p1, const Vec3& p2) {
  // Derivative at p0 of the quadratic through the three points, parametrised by chord length:
  // second-order accurate where the chord p1 - p0 alone is first-order.
  const double t1 = (p1 - p0).norm();
  const double t2 = t1 + (p2 - p1).norm();
  if (!(t1 > 0) || !(t2 > t1)) return (p1 - p0).normalized();
  const double w1 = t2 / (t1 * (t2 - t1));
  const double w2 = -t1 / (t2 * (t2 - t1));
  const Vec3 d = w1 * (p1 - p0) + w2 * (p2 - p0);
  const double len = d.norm();
  // A hairpin (p2 folded back onto p0) has no meaningful fit: fall back to the chord.
  if (!(len > 0) || d.dot(p1 - p0) <= 0) return (p1 - p0).normalized();
  return d / len;
}

PlateauAngles measure_plateau_angles(const FoamMesh& mesh, const EdgeList& edges, bool skip_constrained) {
  PlateauAngles out;
  constexpr double kDeg = 180.0 / std::numbers::pi;
  const double quad_ideal = std::acos(-1.0 / 3.0) * kDeg;
  double s3 = 0;
  // Triple (and higher) borders.
  std::vector<std::vector<Index>> border_neighbors(static_cast<std::size_t>(mesh.vertex_slots()));
  for (Index e = 0; e < edges.size(); ++e) {
    if (edges.valence(e) < 3) continue;
    const Index a = edges.ends[static_cast<std::size_t>(e)][0];
    const Index b = edges.ends[static_cast<std::size_t>(e)][1];
    border_neighbors[static_cast<std::size_t>(a)].push_back(b);
    border_neighbors[static_cast<std::size_t>(b)].push_back(a);
    if (skip_constrained && (mesh.constrained(VertexId(a)) || mesh.constrained(VertexId(b)))) continue;
    const auto around = sort_faces_around_edge(mesh, a, b, edges.faces_of(e));
    for (std::size_t k = 0; k < around.size(); ++k) {
      const double a0 = around[k].angle;
      const double a1 = k + 1 < around.size() ? around[k + 1].angle : around[0].angle + 2 * std::numbers::pi;
      const double deg = (a1 - a0) * kDeg;
      out.triple_angles_deg.push_back(deg);
      s3 += (deg - 120.0) * (deg - 120.0);
      out.triple_max_deg = std::max(out.triple_max_deg, std::abs(deg - 120.0));
    }
  }
  if (!out.triple_angles_deg.empty()) out.triple_rms_deg = std::sqrt(s3 / static_cast<double>(out.triple_angles_deg.size()));
  // Quad points: four border curves leave the vertex.
  double s4 = 0;
  for (VertexId v : mesh.vertices()) {
    const auto& nb = border_neighbors[static_cast<std::size_t>(v.idx)];
    if (nb.size() != 4) continue;
    if (skip_constrained && mesh.constrained(v)) continue;
    if (classify_vertex(mesh, v) != VertexClass::Quad) continue;
    std::array<Vec3, 4> dir;
    for (std::size_t k = 0; k < 4; ++k) {
      // The border's second vertex, when the border goes on past its first one as a plain
      // triple curve (two border neighbours, free, not itself a quad point).
      const Index n1 = nb[k];
      const auto& nb1 = border_neighbors[static_cast<std::size_t>(n1)];
      const bool goes_on = nb1.size() == 2 && !mesh.constrained(VertexId(n1)) && nb1[0] != nb1[1];
      const Vec3& p0 = mesh.position(v);
      const Vec3& p1 = mesh.position(VertexId(n1));
      if (goes_on) {
        const Index n2 = nb1[0] == v.idx ? nb1[1] : nb1[0];
        dir[k] = curve_end_tangent(p0, p1, mesh.position(VertexId(n2)));
      } else {
        dir[k] = (p1 - p0).normalized();
      }
    }
    for (int i = 0; i < 4; ++i) {
      for (int j = i + 1; j < 4; ++j) {
        const double c = std::clamp(dir[static_cast<std::size_t>(i)].dot(dir[static_cast<std::size_t>(j)]), -1.0, 1.0);
        const double deg = std::acos(c) * kDeg;
        out.quad_angles_deg.push_back(deg);
        s4 += (deg - quad_ideal) * (deg - quad_ideal);
        out.quad_max_deg = std::max(out.quad_max_deg, std::abs(deg - quad_ideal));
      }
    }
  }
  if (!out.quad_angles_deg.empty()) out.quad_rms_deg = std::sqrt(s4 / static_cast<double>(out.quad_angles_deg.size()));
  return out;
}

double kinetic_energy(const FoamMesh& mesh, std::span<const double> masses) {
  double e = 0;
  for (VertexId v : mesh.vertices()) e += 0.5 * masses[static_cast<std::size_t>(v.idx)] * mesh.velocity(v).squaredNorm();
  return e;
}

}  // namespace plateau
