// Algorithm 1: scripted motion, u' = u + h(-β∇A/m + g), x' = x + h u', volume correction with
// the matching velocity change, damping. Sub-steps when h would break the stability bound.
#include "plateau/flow.hpp"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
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

double stable_time_step_with(const FoamMesh& mesh, double surface_tension, const std::vector<double>& mass) {
  // Row sums of |w_ij| with w_ij = ½ Σ cot(opposite angles) over every face of edge ij.
  const Index nv = mesh.vertex_slots();
  std::vector<double> rowsum(nv, 0.0);
  const auto pos = mesh.positions();
  for (FaceId f : mesh.faces()) {
    const Tri& t = mesh.tri(f);
    for (int k = 0; k < 3; ++k) {
      const Index i = t[k];
      const Index j = t[(k + 1) % 3];
      const Index o = t[(k + 2) % 3];
      const Vec3 u = pos[i] - pos[o];
      const Vec3 w = pos[j] - pos[o];
      const double s = u.cross(w).norm();
      const double cot = s > 0 ? u.dot(w) / s : 1e12;
      const double wij = 0.5 * std::abs(cot);
      rowsum[i] += wij;
      rowsum[j] += wij;
    }
  }
  double lambda = 0;
  for (Index v = 0; v < nv; ++v) {
    if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v)) || !(mass[v] > 0)) continue;
    lambda = std::max(lambda, 2.0 * rowsum[v] / mass[v]);
  }
  const double beta = 2.0 * surface_tension;
  if (!(lambda > 0)) return std::numeric_limits<double>::infinity();
  return 2.0 / std::sqrt(beta * lambda);
}

}  // namespace

double stable_time_step(const FoamMesh& mesh, double surface_tension) {
  return stable_time_step_with(mesh, surface_tension, lumped_masses(mesh));
}

StepReport flow_step(FoamMesh& mesh, const FlowSettings& s, const std::function<void(const std::string&)>& log) {
  StepReport rep;
  // Forces and masses of the current state serve the step bounds and the first sub-step.
  const auto t_grad = Clock::now();
  std::vector<Vec3> grad = area_gradient(mesh);
  std::vector<double> mass = lumped_masses(mesh);
  rep.timings.area_gradient += ms_since(t_grad);
  const auto t_start = Clock::now();
  rep.stable_dt = stable_time_step_with(mesh, s.surface_tension, mass);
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
    if (sub > 0) {
      grad = area_gradient(mesh);
      mass = lumped_masses(mesh);
    }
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
        // error. The masses are the sub-step's own.
        call.single_pass = sub + 1 < n;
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
