// Multi-region volume correction (paper §4.2 and Appendix B).
//
// With K closed regions, M d = ΔV with M_ii = area of every film bounding i and M_ij = -area of
// the films between closed regions i and j (open regions have d = 0). A film between regions a
// (back) and b (front) then moves along its normal, back → front, by d_a - d_b. Junction
// vertices have no single normal: JunctionRule picks their displacement. The correction is
// first-order, so it is repeated until the relative error is below the tolerance.
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <map>

#include "plateau/error.hpp"
#include "plateau/flow.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"

namespace plateau {

double max_volume_drift(const FoamMesh& mesh) {
  const auto vols = region_volumes(mesh);
  double worst = 0;
  for (Label r : mesh.regions().closed()) {
    if (r >= static_cast<Label>(vols.size())) continue;
    const double target = mesh.regions()[r].target_volume;
    if (!std::isfinite(target) || target == 0) continue;
    worst = std::max(worst, std::abs(vols[r] - target) / std::abs(target));
  }
  return worst;
}

namespace {

struct Sheet {
  Label back;
  Label front;
  Vec3 normal;  // area-weighted, back → front
};

/// The sheets (label pairs) incident to v with their area-weighted normals, canonical
/// orientation back < front.
void vertex_sheets(const FoamMesh& mesh, VertexId v, std::vector<Sheet>& out) {
  out.clear();
  for (Index f : mesh.vertex_faces(v)) {
    const FaceLabels l = mesh.labels(FaceId(f));
    const Tri& t = mesh.tri(FaceId(f));
    Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                  mesh.position(VertexId(t[2])));
    Label b = l.back;
    Label fr = l.front;
    if (b > fr) {
      std::swap(b, fr);
      n = -n;
    }
    auto it = std::find_if(out.begin(), out.end(), [&](const Sheet& s) { return s.back == b && s.front == fr; });
    if (it == out.end()) out.push_back({b, fr, n});
    else it->normal += n;
  }
}

/// Rows of the region system: row[label] (-1 for labels that are not closed) and its inverse.
struct RegionRows {
  std::vector<Index> row;
  std::vector<Label> closed;
};

RegionRows closed_rows(const RegionTable& regions, Label nr) {
  RegionRows out{std::vector<Index>(nr, -1), {}};
  for (Label r : regions.closed()) {
    if (r < nr) {
      out.row[r] = static_cast<Index>(out.closed.size());
      out.closed.push_back(r);
    }
  }
  return out;
}

/// Solves the K×K symmetric positive (semi)definite region system given by `trip` for the
/// volume errors ΔV = target - V of the closed regions. A cluster of closed regions touching no
/// open region makes it singular (a common pressure does nothing): a tiny diagonal shift picks
/// the minimum-norm solution and leaves every well-posed cluster unchanged to round-off. Rows of
/// regions without films get a unit diagonal (zero solution).
Eigen::VectorXd solve_region_system(const FoamMesh& mesh, const std::vector<Label>& closed,
                                    const std::vector<double>& vols,
                                    const std::vector<Eigen::Triplet<double>>& trip) {
  const auto k = static_cast<Index>(closed.size());
  Eigen::SparseMatrix<double> m(k, k);
  m.setFromTriplets(trip.begin(), trip.end());
  double trace = 0;
  for (Index i = 0; i < k; ++i) trace += m.coeff(i, i);
  const double shift = 1e-12 * (trace > 0 ? trace / k : 1.0);
  Eigen::VectorXd rhs(k);
  for (Index i = 0; i < k; ++i) {
    const double t = mesh.regions()[closed[i]].target_volume;
    rhs[i] = std::isfinite(t) ? t - vols[closed[i]] : 0.0;
    m.coeffRef(i, i) += m.coeff(i, i) > 0 ? shift : 1.0;
  }
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(m);
  if (solver.info() != Eigen::Success) {
    throw SimulationError("volume correction: the region system could not be factorised");
  }
  Eigen::VectorXd x = solver.solve(rhs);
  for (Index i = 0; i < k; ++i) {
    if (!std::isfinite(x[i])) x[i] = 0.0;
  }
  return x;
}

/// Solves M d = ΔV for the closed regions; d indexed by label (0 for open and dead regions).
std::vector<double> solve_pressures(const FoamMesh& mesh, const std::vector<double>& vols) {
  const RegionTable& regions = mesh.regions();
  const Label nr = static_cast<Label>(vols.size());
  const auto [row, closed] = closed_rows(regions, nr);
  std::vector<double> d(nr, 0.0);
  if (closed.empty()) return d;
  const auto areas = interface_areas(mesh);
  std::vector<Eigen::Triplet<double>> trip;
  std::vector<double> diag(closed.size(), 0.0);
  for (const InterfaceArea& ia : areas) {
    const Index ra = ia.a < nr ? row[ia.a] : -1;
    const Index rb = ia.b < nr ? row[ia.b] : -1;
    if (ra >= 0) diag[ra] += ia.area;
    if (rb >= 0) diag[rb] += ia.area;
    if (ra >= 0 && rb >= 0) {
      trip.emplace_back(ra, rb, -ia.area);
      trip.emplace_back(rb, ra, -ia.area);
    }
  }
  for (std::size_t i = 0; i < diag.size(); ++i) trip.emplace_back(static_cast<Index>(i), static_cast<Index>(i), diag[i]);
  const Eigen::VectorXd x = solve_region_system(mesh, closed, vols, trip);
  const auto k = static_cast<Index>(closed.size());
  for (Index i = 0; i < k; ++i) d[closed[i]] = x[i];
  return d;
}

double relative_error(const FoamMesh& mesh, const std::vector<double>& vols) {
  double worst = 0;
  for (Label r : mesh.regions().closed()) {
    if (r >= static_cast<Label>(vols.size())) continue;
    const double t = mesh.regions()[r].target_volume;
    if (std::isfinite(t) && t != 0) worst = std::max(worst, std::abs(vols[r] - t) / std::abs(t));
  }
  return worst;
}

Vec3 least_squares_displacement(const std::vector<Sheet>& sheets, const std::vector<double>& d) {
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Vec3 rhs = Vec3::Zero();
  for (const Sheet& s : sheets) {
    const double w = s.normal.norm();
    if (!(w > 0)) continue;
    const Vec3 n = s.normal / w;
    const double target = d[s.back] - d[s.front];
    a += w * n * n.transpose();
    rhs += w * target * n;
  }
  // The normals of the sheets along a border nearly span only the plane across it: a plain
  // inverse would amplify any small component of the right-hand side along the border without
  // bound. Invert on the well-determined directions only (a truncated pseudo-inverse).
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(a);
  const Vec3 lambda = eig.eigenvalues();
  const double top = lambda.maxCoeff();
  if (!(top > 0)) return Vec3::Zero();
  Vec3 out = Vec3::Zero();
  for (int k = 0; k < 3; ++k) {
    if (lambda[k] > 0.05 * top) {
      const Vec3 e = eig.eigenvectors().col(k);
      out += (e.dot(rhs) / lambda[k]) * e;
    }
  }
  return out;
}

/// Per-vertex volume gradients ∂V_r/∂x_i = (1/3) Σ ± A_f n̂_f over the faces of i bounding r
/// (+ when r is the face's back), for every region r at the vertex.
struct VolumeGradient {
  Label region;
  Vec3 g;
};

void vertex_volume_gradients(const FoamMesh& mesh, VertexId v, std::vector<VolumeGradient>& out) {
  out.clear();
  auto add = [&](Label r, const Vec3& g) {
    auto it = std::find_if(out.begin(), out.end(), [&](const VolumeGradient& x) { return x.region == r; });
    if (it == out.end()) out.push_back({r, g});
    else it->g += g;
  };
  for (Index f : mesh.vertex_faces(v)) {
    const Tri& t = mesh.tri(FaceId(f));
    // (1/3) area vector = (1/6) twice-area normal.
    const Vec3 n = triangle_area_normal(mesh.position(VertexId(t[0])), mesh.position(VertexId(t[1])),
                                        mesh.position(VertexId(t[2]))) / 6.0;
    const FaceLabels l = mesh.labels(FaceId(f));
    add(l.back, n);
    add(l.front, -n);
  }
}

/// The constraint-gradient correction: Δx_i = Σ_r λ_r ∂V_r/∂x_i / m_i with J M⁻¹ Jᵀ λ = ΔV, the
/// mass-weighted least-norm displacement that meets every target to first order. Its fixed point
/// is exactly the discrete constrained minimum (∇A = Σ λ ∇V), at junctions too.
void gradient_correction(const FoamMesh& mesh, const std::vector<double>& vols, const std::vector<double>& mass,
                         std::vector<Vec3>& disp) {
  const RegionTable& regions = mesh.regions();
  const Label nr = static_cast<Label>(vols.size());
  const auto [row, closed] = closed_rows(regions, nr);
  // Each vertex's gradients, computed once: (row, ∂V/∂x) in a flat array with offsets.
  const Index nv = mesh.vertex_slots();
  std::vector<std::pair<Index, Vec3>> flat;
  std::vector<Index> offset(nv + 1, 0);
  std::vector<VolumeGradient> grads;
  for (Index v = 0; v < nv; ++v) {
    offset[v] = static_cast<Index>(flat.size());
    if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v)) || !(mass[v] > 0)) continue;
    vertex_volume_gradients(mesh, VertexId(v), grads);
    for (const auto& g : grads) {
      const Index r = g.region < nr ? row[g.region] : -1;
      if (r >= 0) flat.emplace_back(r, g.g);
    }
  }
  offset[nv] = static_cast<Index>(flat.size());
  std::vector<Eigen::Triplet<double>> trip;
  for (Index v = 0; v < nv; ++v) {
    for (Index i = offset[v]; i < offset[v + 1]; ++i) {
      for (Index j = offset[v]; j < offset[v + 1]; ++j) {
        trip.emplace_back(flat[i].first, flat[j].first, flat[i].second.dot(flat[j].second) / mass[v]);
      }
    }
  }
  const Eigen::VectorXd lambda = solve_region_system(mesh, closed, vols, trip);
  std::fill(disp.begin(), disp.end(), Vec3::Zero());
  for (Index v = 0; v < nv; ++v) {
    if (offset[v] == offset[v + 1]) continue;
    Vec3 d = Vec3::Zero();
    for (Index i = offset[v]; i < offset[v + 1]; ++i) d += lambda[flat[i].first] * flat[i].second;
    disp[v] = d / mass[v];
  }
}

}  // namespace

double correct_volumes(FoamMesh& mesh, const FlowSettings& settings, double dt) {
  std::vector<double> vols = region_volumes(mesh);
  double err = relative_error(mesh, vols);
  if (mesh.regions().closed().empty()) return 0.0;
  const Index nv = mesh.vertex_slots();
  std::vector<Vec3> disp(nv);
  std::vector<std::uint8_t> junction(nv, 0);
  std::vector<Sheet> sheets;
  // Masses weight the displacement only; those of the uncorrected state serve every pass.
  const std::vector<double> mass = settings.junction_rule == JunctionRule::ConstraintGradient
                                       ? lumped_masses(mesh)
                                       : std::vector<double>{};
  for (int pass = 0; pass < settings.volume_iterations && err > settings.volume_tolerance; ++pass) {
    if (settings.junction_rule == JunctionRule::ConstraintGradient) {
      gradient_correction(mesh, vols, mass, disp);
    } else {
    const std::vector<double> d = solve_pressures(mesh, vols);
    std::fill(disp.begin(), disp.end(), Vec3::Zero());
    // Manifold vertices first (and the sheet structure of every vertex).
    for (Index v = 0; v < nv; ++v) {
      junction[v] = 0;
      if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v))) continue;
      vertex_sheets(mesh, VertexId(v), sheets);
      if (sheets.size() == 1) {
        const Sheet& s = sheets[0];
        const double len = s.normal.norm();
        if (len > 0) disp[v] = (d[s.back] - d[s.front]) / len * s.normal;
      } else if (sheets.size() > 1) {
        junction[v] = static_cast<std::uint8_t>(std::min<std::size_t>(sheets.size(), 6));
        if (settings.junction_rule == JunctionRule::LeastSquares) disp[v] = least_squares_displacement(sheets, d);
      }
    }
    if (settings.junction_rule == JunctionRule::NeighborAverage) {
      // Triple vertices (three sheets) average their manifold neighbours; then quad vertices
      // average their triple neighbours.
      for (int level : {3, 4}) {
        for (Index v = 0; v < nv; ++v) {
          const bool is_level = level == 3 ? (junction[v] == 2 || junction[v] == 3) : junction[v] > 3;
          if (!is_level) continue;
          Vec3 sum = Vec3::Zero();
          int count = 0;
          for (VertexId w : mesh.vertex_neighbors(VertexId(v))) {
            const bool use = level == 3 ? junction[w.idx] == 0 : junction[w.idx] == 3;
            if (use && !mesh.constrained(w)) {
              sum += disp[w.idx];
              ++count;
            }
          }
          if (count > 0) {
            disp[v] = sum / count;
          } else {
            vertex_sheets(mesh, VertexId(v), sheets);
            disp[v] = least_squares_displacement(sheets, d);
          }
        }
      }
    }
    }
    auto pos = mesh.positions();
    auto vel = mesh.velocities();
    for (Index v = 0; v < nv; ++v) {
      if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v))) continue;
      pos[v] += disp[v];
      if (dt > 0) vel[v] += disp[v] / dt;
    }
    vols = region_volumes(mesh);
    err = relative_error(mesh, vols);
  }
  return err;
}

}  // namespace plateau
