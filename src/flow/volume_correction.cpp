// Multi-region volume correction (paper §4.2 and Appendix B).
//
// With K closed regions, M d = ΔV with M_ii = area of every film bounding i and M_ij = -area of
// the films between closed regions i and j (open regions have d = 0). A film between regions a
// (back) and b (front) then moves along its normal, back → front, by d_a - d_b. Junction
// vertices have no single normal: JunctionRule picks their displacement. The correction is
// first-order, so it is repeated until the relative error is below the tolerance.
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>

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
                                    const std::vector<Eigen::Triplet<double>>& trip, VolumeSolver how) {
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
  const bool iterative =
      how == VolumeSolver::Iterative || (how == VolumeSolver::Auto && k >= kIterativeVolumeSolveFrom);
  Eigen::VectorXd x;
  bool solved = false;
  if (iterative) {
    // Single-threaded and in a fixed order: the same result for any thread count.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg(m);
    cg.setTolerance(1e-14);
    cg.setMaxIterations(1000);
    x = cg.solve(rhs);
    solved = cg.info() == Eigen::Success;
  }
  if (!solved) {
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(m);
    if (solver.info() != Eigen::Success) {
      throw SimulationError("volume correction: the region system could not be factorised");
    }
    x = solver.solve(rhs);
  }
  for (Index i = 0; i < k; ++i) {
    if (!std::isfinite(x[i])) x[i] = 0.0;
  }
  return x;
}

/// Solves M d = ΔV for the closed regions; d indexed by label (0 for open and dead regions).
std::vector<double> solve_pressures(const FoamMesh& mesh, const std::vector<double>& vols, VolumeSolver how) {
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
  const Eigen::VectorXd x = solve_region_system(mesh, closed, vols, trip, how);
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

/// The constraint-gradient correction's arrays, kept across the passes of one call.
struct GradientScratch {
  /// Per face, (1/3) of its area vector (= (1/6) the twice-area normal): the face's share of
  /// ∂V/∂x at each of its corners for its back region (negated for its front).
  std::vector<Vec3> face_share;
  /// Per vertex, the closed regions at it with ∂V_r/∂x_i: entries flat[offset[v] .. offset[v+1]),
  /// in the order the regions are first met around v (backs before fronts, face by face). The
  /// offsets are computed once per call (the passes change positions only).
  std::vector<Index> offset;
  std::vector<std::pair<Index, Vec3>> flat;
};

/// Fills s.offset and s.flat: per-vertex volume gradients ∂V_r/∂x_i = (1/3) Σ ± A_f n̂_f over the
/// faces of i bounding r (+ when r is the face's back), for every closed region r (row[r] >= 0)
/// at every free vertex with positive mass.
void vertex_volume_gradients(const FoamMesh& mesh, const std::vector<Index>& row, const std::vector<double>& mass,
                             GradientScratch& s) {
  const Index nv = mesh.vertex_slots();
  const Index nf = mesh.face_slots();
  const Label nr = static_cast<Label>(row.size());
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  const auto labels = mesh.face_labels();
  const auto row_of = [&](Label l) -> Index { return l >= 0 && l < nr ? row[static_cast<std::size_t>(l)] : -1; };
  const auto used = [&](Index v) {
    return mesh.alive(VertexId(v)) && !mesh.constrained(VertexId(v)) && mass[static_cast<std::size_t>(v)] > 0;
  };
  s.face_share.resize(static_cast<std::size_t>(nf));
  tbb::parallel_for(tbb::blocked_range<Index>(0, nf, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index f = r.begin(); f < r.end(); ++f) {
      if (!mesh.alive(FaceId(f))) continue;
      const Tri& t = tris[static_cast<std::size_t>(f)];
      s.face_share[static_cast<std::size_t>(f)] =
          triangle_area_normal(pos[static_cast<std::size_t>(t[0])], pos[static_cast<std::size_t>(t[1])],
                               pos[static_cast<std::size_t>(t[2])]) / 6.0;
    }
  });
  // The layout depends on the connectivity and the masses only: counted (labels only) in the
  // first pass of a call, kept for the others.
  if (s.offset.size() != static_cast<std::size_t>(nv) + 1) {
    s.offset.assign(static_cast<std::size_t>(nv) + 1, 0);
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      std::vector<Index> seen;
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!used(v)) continue;
        seen.clear();
        for (Index f : mesh.vertex_faces(VertexId(v))) {
          const FaceLabels l = labels[static_cast<std::size_t>(f)];
          for (const Index k : {row_of(l.back), row_of(l.front)}) {
            if (k >= 0 && std::find(seen.begin(), seen.end(), k) == seen.end()) seen.push_back(k);
          }
        }
        s.offset[static_cast<std::size_t>(v) + 1] = static_cast<Index>(seen.size());
      }
    });
    for (Index v = 0; v < nv; ++v) s.offset[static_cast<std::size_t>(v) + 1] += s.offset[static_cast<std::size_t>(v)];
  }
  s.flat.resize(static_cast<std::size_t>(s.offset[static_cast<std::size_t>(nv)]));
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      const auto first = s.flat.begin() + s.offset[static_cast<std::size_t>(v)];
      auto end = first;
      if (first == s.flat.begin() + s.offset[static_cast<std::size_t>(v) + 1]) continue;
      const auto add = [&](Index k, const Vec3& g) {
        if (k < 0) return;
        auto it = std::find_if(first, end, [&](const auto& x) { return x.first == k; });
        if (it == end) *end++ = {k, g};
        else it->second += g;
      };
      for (Index f : mesh.vertex_faces(VertexId(v))) {
        const FaceLabels l = labels[static_cast<std::size_t>(f)];
        const Vec3& g = s.face_share[static_cast<std::size_t>(f)];
        add(row_of(l.back), g);
        add(row_of(l.front), -g);
      }
    }
  });
}

/// The constraint-gradient correction: Δx_i = Σ_r λ_r ∂V_r/∂x_i / m_i with J M⁻¹ Jᵀ λ = ΔV, the
/// mass-weighted least-norm displacement that meets every target to first order. Its fixed point
/// is exactly the discrete constrained minimum (∇A = Σ λ ∇V), at junctions too.
void gradient_correction(const FoamMesh& mesh, const std::vector<double>& vols, const std::vector<double>& mass,
                         VolumeSolver how, GradientScratch& scratch, std::vector<Vec3>& disp) {
  const RegionTable& regions = mesh.regions();
  const Label nr = static_cast<Label>(vols.size());
  const auto [row, closed] = closed_rows(regions, nr);
  const Index nv = mesh.vertex_slots();
  vertex_volume_gradients(mesh, row, mass, scratch);
  const auto& offset = scratch.offset;
  const auto& flat = scratch.flat;
  // J M⁻¹ Jᵀ, one entry per (row, column) pair, summed over the vertices in index order (as a
  // list of every vertex's contributions would be summed): the same sums for any thread count.
  // The rows are independent and are filled in parallel, each from the vertices at its region.
  const auto k = static_cast<Index>(closed.size());
  std::vector<Index> row_begin(static_cast<std::size_t>(k) + 1, 0);
  for (const auto& entry : flat) ++row_begin[static_cast<std::size_t>(entry.first) + 1];
  for (Index r = 0; r < k; ++r) row_begin[static_cast<std::size_t>(r) + 1] += row_begin[static_cast<std::size_t>(r)];
  // Per row, the vertices at its region, ascending.
  std::vector<Index> row_vertex(flat.size());
  {
    std::vector<Index> next(row_begin.begin(), row_begin.end() - 1);
    for (Index v = 0; v < nv; ++v) {
      for (Index i = offset[static_cast<std::size_t>(v)]; i < offset[static_cast<std::size_t>(v) + 1]; ++i) {
        row_vertex[static_cast<std::size_t>(next[static_cast<std::size_t>(flat[static_cast<std::size_t>(i)].first)]++)] = v;
      }
    }
  }
  // Per row, its (column, value) entries in the order the columns are first met.
  std::vector<std::vector<std::pair<Index, double>>> entries(static_cast<std::size_t>(k));
  tbb::parallel_for(tbb::blocked_range<Index>(0, k, 16), [&](const tbb::blocked_range<Index>& rows) {
    for (Index r = rows.begin(); r < rows.end(); ++r) {
      auto& cols = entries[static_cast<std::size_t>(r)];
      for (Index at = row_begin[static_cast<std::size_t>(r)]; at < row_begin[static_cast<std::size_t>(r) + 1]; ++at) {
        const Index v = row_vertex[static_cast<std::size_t>(at)];
        const auto b = static_cast<std::size_t>(offset[static_cast<std::size_t>(v)]);
        const auto e = static_cast<std::size_t>(offset[static_cast<std::size_t>(v) + 1]);
        std::size_t i = b;
        while (flat[i].first != r) ++i;
        for (std::size_t j = b; j < e; ++j) {
          const double x = flat[i].second.dot(flat[j].second) / mass[static_cast<std::size_t>(v)];
          auto it = std::find_if(cols.begin(), cols.end(), [&](const auto& c) { return c.first == flat[j].first; });
          if (it == cols.end()) cols.emplace_back(flat[j].first, x);
          else it->second += x;
        }
      }
    }
  });
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(static_cast<std::size_t>(std::accumulate(entries.begin(), entries.end(), std::size_t{0},
                                                        [](std::size_t n, const auto& c) { return n + c.size(); })));
  for (Index r = 0; r < k; ++r) {
    for (const auto& [c, x] : entries[static_cast<std::size_t>(r)]) trip.emplace_back(r, c, x);
  }
  const Eigen::VectorXd lambda = solve_region_system(mesh, closed, vols, trip, how);
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      const auto b = static_cast<std::size_t>(offset[static_cast<std::size_t>(v)]);
      const auto e = static_cast<std::size_t>(offset[static_cast<std::size_t>(v) + 1]);
      if (b == e) {
        disp[static_cast<std::size_t>(v)] = Vec3::Zero();
        continue;
      }
      Vec3 d = Vec3::Zero();
      for (std::size_t i = b; i < e; ++i) d += lambda[flat[i].first] * flat[i].second;
      disp[static_cast<std::size_t>(v)] = d / mass[static_cast<std::size_t>(v)];
    }
  });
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
  GradientScratch scratch;
  for (int pass = 0; pass < settings.volume_iterations && err > settings.volume_tolerance; ++pass) {
    if (settings.junction_rule == JunctionRule::ConstraintGradient) {
      gradient_correction(mesh, vols, mass, settings.volume_solver, scratch, disp);
    } else {
    const std::vector<double> d = solve_pressures(mesh, vols, settings.volume_solver);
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
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v))) continue;
        pos[v] += disp[v];
        if (dt > 0) vel[v] += disp[v] / dt;
      }
    });
    vols = region_volumes(mesh);
    err = relative_error(mesh, vols);
  }
  return err;
}

}  // namespace plateau
