// Algorithm 1: scripted motion, u' = u + h(-β∇A/m + g), x' = x + h u', volume correction with
// the matching velocity change, damping. Sub-steps when h would break the stability bound.
#include "plateau/flow.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

#include "plateau/error.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"

namespace plateau {

namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double beta_of(const FlowSettings& s) { return 2.0 * s.surface_tension; }

/// The mean edge length, as mean_edge_length() gives it (the lengths summed in the order of
/// build_edges()), without building the edge list: fixed blocks of vertices collect the lengths
/// of their edges to higher neighbours in parallel, and the sum runs over them in order.
double mean_edge_length_of(const FoamMesh& mesh) {
  const Index nv = mesh.vertex_slots();
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  constexpr Index kBlock = 4096;
  const Index nblocks = (nv + kBlock - 1) / kBlock;
  std::vector<std::vector<double>> lengths(static_cast<std::size_t>(nblocks));
  tbb::parallel_for(Index(0), nblocks, [&](Index blk) {
    std::vector<double>& out = lengths[static_cast<std::size_t>(blk)];
    std::vector<Index> higher;
    for (Index a = blk * kBlock; a < std::min(nv, (blk + 1) * kBlock); ++a) {
      if (!mesh.alive(VertexId(a))) continue;
      higher.clear();
      for (Index f : mesh.vertex_faces(VertexId(a))) {
        for (Index b : tris[static_cast<std::size_t>(f)]) {
          if (b > a) higher.push_back(b);
        }
      }
      std::sort(higher.begin(), higher.end());
      higher.erase(std::unique(higher.begin(), higher.end()), higher.end());
      for (Index b : higher) out.push_back((pos[static_cast<std::size_t>(a)] - pos[static_cast<std::size_t>(b)]).norm());
    }
  });
  double sum = 0;
  std::size_t count = 0;
  for (const auto& block : lengths) {
    for (double len : block) sum += len;
    count += block.size();
  }
  return count > 0 ? sum / static_cast<double>(count) : 0.0;
}

}  // namespace

namespace {

/// Corner cotangents of a triangle (c[k] at corner k; NaN or infinite when it is degenerate).
std::array<double, 3> corner_cotangents(const Vec3& x0, const Vec3& x1, const Vec3& x2) {
  const std::array<const Vec3*, 3> x{&x0, &x1, &x2};
  const double twice_area = (x1 - x0).cross(x2 - x0).norm();
  std::array<double, 3> c{};
  for (int k = 0; k < 3; ++k) {
    c[k] = (*x[(k + 1) % 3] - *x[k]).dot(*x[(k + 2) % 3] - *x[k]) / twice_area;
  }
  return c;
}

/// The largest eigenvalue of M_T⁻¹K_T on the free corners of a triangle: K_T its cotangent matrix
/// (K_ii = ½(c_j + c_k), K_ij = -½ c_k, k the corner opposite edge ij), M_T = diag(a) the masses
/// lent to it. Infinite when a free corner has no mass or the triangle is degenerate.
double element_eigenvalue(const std::array<double, 3>& c, const std::array<double, 3>& a,
                          const std::array<bool, 3>& free) {
  std::array<int, 3> f{};
  int nfree = 0;
  for (int k = 0; k < 3; ++k) {
    if (!free[k]) continue;
    if (!(a[k] > 0) || !std::isfinite(c[k])) return std::numeric_limits<double>::infinity();
    f[static_cast<std::size_t>(nfree++)] = k;
  }
  if (nfree == 0) return 0.0;
  const auto diag = [&](int i) { return 0.5 * (c[(i + 1) % 3] + c[(i + 2) % 3]) / a[i]; };
  // Principal 2 × 2 minor of M_T^{-1/2} K_T M_T^{-1/2} on corners i and j.
  const auto minor = [&](int i, int j) {
    const int k = 3 - i - j;
    const double kii = 0.5 * (c[j] + c[k]);
    const double kjj = 0.5 * (c[i] + c[k]);
    return (kii * kjj - 0.25 * c[k] * c[k]) / (a[i] * a[j]);
  };
  if (nfree == 1) return diag(f[0]);
  // Two free corners: the 2 × 2 block. Three: constants are in the kernel of K_T, so the other two
  // eigenvalues have the trace as their sum and the sum of the principal minors as their product.
  double tr = 0;
  for (int i = 0; i < nfree; ++i) tr += diag(f[static_cast<std::size_t>(i)]);
  const double e2 = nfree == 2 ? minor(f[0], f[1]) : minor(0, 1) + minor(0, 2) + minor(1, 2);
  return 0.5 * (tr + std::sqrt(std::max(0.0, tr * tr - 4 * e2)));
}

/// Passes that improve the split of the masses among the triangles (see stable_time_step_with()).
constexpr int kMassSplitPasses = 5;

/// The stability bound 2/√(β λ), with λ an upper bound on the largest eigenvalue of M⁻¹K on the
/// free vertices: K the cotangent matrix (the Hessian of the area for motion normal to a flat
/// film: w_ij = ½ Σ cot of the angles opposite edge ij over its faces), M the lumped masses.
/// Gershgorin's alone when that reaches `wanted`; else tightened by triangles until the bound
/// reaches it (fully when `wanted` is infinite).
/// - Gershgorin: λ ≤ max over free i of 2 Σ_j |w_ij| / m_i. Cheap, and about 4/3 of the true
///   value on a regular mesh.
/// - By triangles: K = Σ_T K_T over the faces, and any split of each vertex's mass among its
///   faces, M = Σ_T M_T, gives xᵀKx = Σ x_Tᵀ K_T x_T ≤ Σ λ_T x_Tᵀ M_T x_T ≤ (max λ_T) xᵀMx
///   (each K_T is positive semi-definite; λ_T is from element_eigenvalue()). The split lends
///   vertex i's mass to its faces in proportion to φ_T K_T,ii. It starts from φ = 1 and each
///   pass multiplies φ_T by λ_T, lending more to the stiffest faces. On the paper's bubbles after
///   20 steps the fifth pass's bound is 5–9 % above the true eigenvalue (from 3000 power
///   iterations), Gershgorin's 45–70 % above.
/// λ is the smallest of these bounds. Maxima and per-vertex sums in face order do not depend on
/// the thread count.
double stable_time_step_with(const FoamMesh& mesh, double surface_tension, const std::vector<double>& mass,
                             double wanted) {
  const double beta = 2.0 * surface_tension;
  const auto step_of = [beta](double lambda) {
    return lambda > 0 ? 2.0 / std::sqrt(beta * lambda) : std::numeric_limits<double>::infinity();
  };
  const Index nv = mesh.vertex_slots();
  const Index nf = mesh.face_slots();
  const auto pos = mesh.positions();
  const auto tris = mesh.triangles();
  const auto at = [&](Index v) -> const Vec3& { return pos[static_cast<std::size_t>(v)]; };
  const auto is_free = [&](Index v) {
    return !mesh.constrained(VertexId(v)) && mass[static_cast<std::size_t>(v)] > 0;
  };
  const auto larger = [](double a, double b) { return std::max(a, b); };
  using VertexRange = tbb::blocked_range<Index>;
  // Gershgorin, at the free vertices.
  double lambda = tbb::parallel_reduce(
      VertexRange(0, nv, kParallelGrain), 0.0,
      [&](const VertexRange& r, double worst) {
        for (Index v = r.begin(); v < r.end(); ++v) {
          if (!mesh.alive(VertexId(v)) || !is_free(v)) continue;
          double rowsum = 0;
          for (const Index f : mesh.vertex_faces(VertexId(v))) {
            const Tri& t = tris[static_cast<std::size_t>(f)];
            const int k = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
            const Vec3& xi = at(v);
            const Vec3& xj = at(t[(k + 1) % 3]);
            const Vec3& xk = at(t[(k + 2) % 3]);
            // Edge ij has the angle at k opposite it, edge ik the one at j.
            const double s = (xj - xi).cross(xk - xi).norm();
            const double cot_k = s > 0 ? (xi - xk).dot(xj - xk) / s : 1e12;
            const double cot_j = s > 0 ? (xi - xj).dot(xk - xj) / s : 1e12;
            rowsum += 0.5 * (std::abs(cot_k) + std::abs(cot_j));
          }
          worst = std::max(worst, 2.0 * rowsum / mass[static_cast<std::size_t>(v)]);
        }
        return worst;
      },
      larger);
  if (step_of(lambda) >= wanted) return step_of(lambda);
  // By triangles: the faces' corner cotangents, the weights φ (one per face slot) and each
  // vertex's Σ φ_T K_T,ii.
  std::vector<std::array<double, 3>> cot(static_cast<std::size_t>(nf));
  tbb::parallel_for(tbb::blocked_range<Index>(0, nf, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index f = r.begin(); f < r.end(); ++f) {
      if (!mesh.alive(FaceId(f))) continue;
      const Tri& t = tris[static_cast<std::size_t>(f)];
      cot[static_cast<std::size_t>(f)] = corner_cotangents(at(t[0]), at(t[1]), at(t[2]));
    }
  });
  std::vector<double> phi(static_cast<std::size_t>(nf), 1.0);
  std::vector<double> weight(static_cast<std::size_t>(nv), 0.0);
  double scale = lambda;  // keeps φ near 1: each pass divides by the last bound
  for (int pass = 0; pass < kMassSplitPasses; ++pass) {
    tbb::parallel_for(VertexRange(0, nv, kParallelGrain), [&](const VertexRange& r) {
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!mesh.alive(VertexId(v))) continue;
        double sum = 0;
        for (const Index f : mesh.vertex_faces(VertexId(v))) {
          const Tri& t = tris[static_cast<std::size_t>(f)];
          const int k = t[0] == v ? 0 : (t[1] == v ? 1 : 2);
          const std::array<double, 3>& c = cot[static_cast<std::size_t>(f)];
          const double kii = 0.5 * (c[(k + 1) % 3] + c[(k + 2) % 3]);
          if (std::isfinite(kii)) sum += phi[static_cast<std::size_t>(f)] * kii;
        }
        weight[static_cast<std::size_t>(v)] = sum;
      }
    });
    const double bound = tbb::parallel_reduce(
        tbb::blocked_range<Index>(0, nf, kParallelGrain), 0.0,
        [&](const tbb::blocked_range<Index>& r, double worst) {
          for (Index f = r.begin(); f < r.end(); ++f) {
            if (!mesh.alive(FaceId(f))) continue;
            const Tri& t = tris[static_cast<std::size_t>(f)];
            const std::array<double, 3>& c = cot[static_cast<std::size_t>(f)];
            double& w = phi[static_cast<std::size_t>(f)];
            std::array<double, 3> lent{};
            std::array<bool, 3> free{};
            for (int k = 0; k < 3; ++k) {
              const std::size_t v = static_cast<std::size_t>(t[k]);
              free[k] = is_free(t[k]);
              lent[k] = mass[v] * w * 0.5 * (c[(k + 1) % 3] + c[(k + 2) % 3]) / weight[v];
            }
            const double lam = element_eigenvalue(c, lent, free);
            worst = std::max(worst, lam);
            w *= lam / scale;
          }
          return worst;
        },
        larger);
    // A degenerate triangle with a free corner leaves Gershgorin's bound.
    if (!std::isfinite(bound)) break;
    lambda = std::min(lambda, bound);
    if (step_of(lambda) >= wanted) break;
    scale = bound;
  }
  return step_of(lambda);
}

}  // namespace

double stable_time_step(const FoamMesh& mesh, double surface_tension, StabilityBound kind) {
  const double wanted = kind == StabilityBound::Triangles ? std::numeric_limits<double>::infinity() : 0.0;
  return stable_time_step_with(mesh, surface_tension, lumped_masses(mesh), wanted);
}

StepReport flow_step(FoamMesh& mesh, const FlowSettings& s, const std::function<void(const std::string&)>& log) {
  StepReport rep;
  // Forces and masses of the current state serve the step bounds and the first sub-step.
  const auto t_grad = Clock::now();
  std::vector<Vec3> grad;
  std::vector<double> mass;
  area_gradient_and_masses(mesh, grad, mass);
  rep.timings.area_gradient += ms_since(t_grad);
  const auto t_start = Clock::now();
  // By triangles, tightened only as far as the step needs.
  rep.stable_dt = stable_time_step_with(mesh, s.surface_tension, mass,
                                        s.stability_bound == StabilityBound::Triangles ? s.dt / s.cfl_safety : 0.0);
  const double bound = s.cfl_safety * rep.stable_dt;
  int n = 1;
  if (s.dt > bound) {
    if (!s.adaptive_substeps) {
      std::ostringstream os;
      os << "dt = " << s.dt << " exceeds the stability bound " << bound
         << " of this mesh (set flow.dt lower or enable sub-steps)";
      throw SimulationError(os.str());
    }
    n = static_cast<int>(std::ceil(s.dt / bound));
    if (n > 10000) {
      std::ostringstream os;
      os << "the stability bound " << bound << " of this mesh would need " << n
         << " sub-steps of dt = " << s.dt << ": the mesh has degenerated";
      throw SimulationError(os.str());
    }
  }
  // Advective bound: no vertex may travel more than a fraction of its shortest edge in one
  // sub-step (the acoustic bound above does not prevent small triangles from inverting during a
  // violent transient). Free vertices ask for at most max_travel_substeps; past that the fastest
  // are slowed to the bound instead.
  const auto shortest_edges = [&mesh] {
    std::vector<double> shortest(mesh.vertex_slots(), std::numeric_limits<double>::infinity());
    for (FaceId f : mesh.faces()) {
      const Tri& t = mesh.tri(f);
      for (int k = 0; k < 3; ++k) {
        const double len = (mesh.position(VertexId(t[k])) - mesh.position(VertexId(t[(k + 1) % 3]))).norm();
        shortest[t[k]] = std::min(shortest[t[k]], len);
        shortest[t[(k + 1) % 3]] = std::min(shortest[t[(k + 1) % 3]], len);
      }
    }
    return shortest;
  };
  bool slow_free = false;
  Index over_bound = 0;  // free vertices that will be slowed
  {
    const Index nv = mesh.vertex_slots();
    const std::vector<double> shortest = shortest_edges();
    std::vector<double> need(nv, 0.0);  // (travel in dt) / (allowed travel)
    double worst_free = 0;
    double worst_scripted = 0;
    for (Index v = 0; v < nv; ++v) {
      if (!mesh.alive(VertexId(v))) continue;
      // Scripted motion counts too: it is sub-stepped rather than left to break the bound.
      Vec3 u = mesh.velocity(VertexId(v));
      if (!mesh.constrained(VertexId(v))) {
        if (!(mass[v] > 0)) continue;
        u += s.dt * (-beta_of(s) * grad[v] / mass[v] + s.gravity);
        need[v] = u.norm() * s.dt / (s.max_travel * shortest[v]);
        worst_free = std::max(worst_free, need[v]);
      } else {
        worst_scripted = std::max(worst_scripted, u.norm() * s.dt / (s.max_travel * shortest[v]));
      }
    }
    const double cap = std::max(1, s.max_travel_substeps);
    const double worst = std::max(worst_scripted, std::min(worst_free, cap));
    if (!(worst <= 10000)) {
      throw SimulationError("vertices would move more than 10000 times their edge length in one step: the flow has become unstable");
    }
    n = std::max(n, static_cast<int>(std::ceil(worst)));
    if (worst_free > n) {
      slow_free = true;
      for (Index v = 0; v < nv; ++v) over_bound += need[v] > n ? 1 : 0;
    }
  }
  rep.substeps = n;
  if ((n > 1 || slow_free) && log) {
    std::ostringstream os;
    os << "dt " << s.dt << " exceeds the stability bound " << bound << " (or would move vertices more than "
       << s.max_travel << " of their shortest edge); taking " << n << " sub-steps";
    if (slow_free) os << ", slowing " << over_bound << " vertices beside edges too short for " << n << " sub-steps";
    log(os.str());
  }
  const double h = s.dt / n;
  const double beta = 2.0 * s.surface_tension;
  const double damp = std::pow(s.damping, 1.0 / n);
  const double delta = s.clearance > 0 ? s.clearance : 1e-3 * mean_edge_length_of(mesh);
  std::vector<Vec3> before;
  std::vector<double> shortest;  // per sub-step, when free vertices are slowed
  std::vector<Index> slowed;
  VolumeCorrectionCache volume_cache;  // for sub-steps: they change positions only
  // Large region systems are corrected more cheaply in sub-steps (see
  // FlowSettings::volume_iterations): there the correction is a noticeable part of the step. Below,
  // a pass costs little next to the rest of a sub-step, and every sub-step iterates to the
  // tolerance as a step on its own does.
  const bool large_system =
      static_cast<std::ptrdiff_t>(mesh.regions().closed().size()) >= kIterativeVolumeSolveFrom;
  rep.timings.other += ms_since(t_start);
  for (int sub = 0; sub < n; ++sub) {
    auto t0 = Clock::now();
    if (sub > 0) area_gradient_and_masses(mesh, grad, mass);
    rep.timings.area_gradient += ms_since(t0);
    t0 = Clock::now();
    const Index nv = mesh.vertex_slots();
    auto pos = mesh.positions();
    auto vel = mesh.velocities();
    if (slow_free) {
      shortest = shortest_edges();
      slowed.assign(nv, 0);
    }
    if (s.limiter || s.exact_check) before.assign(pos.begin(), pos.end());
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!mesh.alive(VertexId(v))) continue;
        if (!mesh.constrained(VertexId(v)) && mass[v] > 0) {
          vel[v] += h * (-beta * grad[v] / mass[v] + s.gravity);
          if (slow_free) {
            const double allowed = s.max_travel * shortest[v];
            const double travel = h * vel[v].norm();
            if (travel > allowed) {
              vel[v] *= allowed / travel;
              ++slowed[v];
            }
          }
        }
        pos[v] += h * vel[v];
      }
    });
    if (slow_free) rep.slowed += std::accumulate(slowed.begin(), slowed.end(), Index{0});
    rep.timings.other += ms_since(t0);
    if (s.volume_correction) {
      t0 = Clock::now();
      VolumeCorrectionCall call;
      if (n > 1) call.cache = &volume_cache;
      if (large_system) {
        // Before the last sub-step, one pass: what it leaves is corrected with the next one's
        // error. After the first, it solves with the region system the first assembled. The
        // masses are the sub-step's own.
        call.single_pass = sub + 1 < n;
        call.kept_system = sub > 0;
        call.masses = mass;
      }
      rep.max_volume_error = correct_volumes(mesh, s, h, call);
      rep.timings.volume_correction += ms_since(t0);
    }
    t0 = Clock::now();
    if (s.limiter) {
      const LimiterReport lr = limit_displacements(mesh, before, delta, h);
      rep.limited += lr.limited;
      rep.unresolved += lr.unresolved;
    }
    if (s.exact_check) rep.frozen += freeze_crossings(mesh, before);
    rep.timings.limiter += ms_since(t0);
    t0 = Clock::now();
    if (damp != 1.0) {
      for (Index v = 0; v < nv; ++v) {
        if (mesh.alive(VertexId(v)) && !mesh.constrained(VertexId(v))) vel[v] *= damp;
      }
    }
    rep.timings.other += ms_since(t0);
  }
  return rep;
}

}  // namespace plateau
