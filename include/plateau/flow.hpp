// The hyperbolic geometric flow of films and foams (Algorithm 1 of the paper): vertices
// accelerate along -β ∂A/∂x (β = 2σ), enclosed volumes are restored by one small sparse solve,
// and positions advance by symplectic Euler. The flow never edits connectivity.
#pragma once

#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

class FoamMesh;

/// How a vertex where three or more regions meet is displaced by the volume correction.
enum class JunctionRule : std::uint8_t {
  /// Every vertex (manifold or junction) moves by Σ_r λ_r ∂V_r/∂x / m, with λ from the exact
  /// linearised constraint system J M⁻¹ Jᵀ λ = ΔV: steady states are then exactly the discrete
  /// constrained minima of area, so Plateau angles carry no bias from the correction.
  ConstraintGradient,
  /// The displacement whose normal components best match, in the least-squares sense weighted by
  /// sheet area, the corrections (d_back - d_front) of every sheet incident to the vertex.
  LeastSquares,
  /// The paper's rule: the mean of the manifold neighbours' displacements at a triple vertex, of
  /// the triple-junction neighbours' at a quad vertex.
  NeighborAverage,
};

/// How the stability bound that decides sub-steps is worked out (see stable_time_step()).
enum class StabilityBound : std::uint8_t {
  /// Gershgorin's row sums: cheap, and 19-25 % under the true limit on remeshed films. The extra
  /// margin keeps the fine triangles at Plateau borders well inside it, which the borders'
  /// angles need (see the README).
  Gershgorin,
  /// Tightened by triangles to within a few per cent of the limit: fewer sub-steps.
  Triangles,
};

/// How the volume correction solves its region system (one row per closed region).
enum class VolumeSolver {
  /// Direct below kIterativeVolumeSolveFrom closed regions, iterative from there.
  Auto,
  /// Sparse LDLᵀ factorisation (simplicial, AMD ordering): fastest for small systems.
  Direct,
  /// Conjugate gradients with a diagonal preconditioner; falls back to the factorisation if the
  /// residual is not reached in 1000 iterations (the lattices need about 30-110). The relative
  /// residual asked for is a hundredth of what would leave the volume tolerance after the pass,
  /// within [1e-14, 1e-6]: each pass's own second-order error is larger. A single pass
  /// (VolumeCorrectionCall::single_pass) asks for 1e-6.
  Iterative,
};
/// Closed-region count from which VolumeSolver::Auto solves iteratively. Measured on cubic
/// lattices: at 512 regions the factorisation is 10 % faster, at 729 conjugate gradients are 11 %
/// faster, at 4913 2.3 times (about 110 iterations a solve). From this count on, flow_step() also
/// corrects the volumes of a step's sub-steps more cheaply (see FlowSettings::volume_iterations).
inline constexpr int kIterativeVolumeSolveFrom = 1000;

struct FlowSettings {
  double dt = 0.01;               ///< time step (s); sub-stepped when above the stability bound
  double surface_tension = 1.0;   ///< σ; the flow uses β = 2σ (two liquid-air interfaces)
  double damping = 1.0;           ///< velocity factor per step of length dt, in (0, 1]
  Vec3 gravity = Vec3::Zero();    ///< acceleration of free vertices (m/s²)
  bool volume_correction = true;
  /// Newton-like passes per step (stops early at tolerance), in every sub-step of a step taken in
  /// sub-steps. With kIterativeVolumeSolveFrom closed regions or more, each sub-step before the
  /// last makes one pass (its second-order residual is part of the next sub-step's error), the
  /// last one iterates to the tolerance, and all weight the displacements by the masses the
  /// sub-step's accelerations were computed with. The one-pass sub-steps after the first solve
  /// with the region system the first assembled (VolumeCorrectionCall::kept_system).
  int volume_iterations = 4;
  double volume_tolerance = 1e-12;///< relative volume error at which the passes stop
  JunctionRule junction_rule = JunctionRule::ConstraintGradient;
  VolumeSolver volume_solver = VolumeSolver::Auto;
  double cfl_safety = 0.9;        ///< fraction of the stability bound a sub-step may use
  StabilityBound stability_bound = StabilityBound::Gershgorin;
  double max_travel = 0.3;        ///< largest move per sub-step, as a fraction of the shortest incident edge
  /// The most sub-steps the travel bound may ask for on account of free vertices: beyond it the
  /// fastest free vertices are slowed instead (their travel per sub-step held to max_travel × their
  /// shortest edge), so that one edge too short for the step does not stall the whole mesh.
  /// Scripted motion is always sub-stepped in full.
  int max_travel_substeps = 16;
  bool adaptive_substeps = true;  ///< sub-step when dt exceeds the bound (logged); else error
  /// Displacement limiter: no two primitives that share no vertex (point-triangle, edge-edge) come
  /// closer than `clearance` during a sub-step (see limit_displacements()).
  bool limiter = true;
  double clearance = 0;     ///< δ of the limiter (absolute); 0 = 1e-3 × the mean edge length
  /// After each sub-step, undo the moves of vertices of crossing triangles (exact test) until
  /// none cross (see freeze_crossings()). Costs a full exact check per sub-step: for tests and
  /// checked runs.
  bool exact_check = false;
};

/// Milliseconds spent in each part of a step.
struct StepTimings {
  double area_gradient = 0;
  double volume_correction = 0;
  double limiter = 0;  ///< displacement limiter and exact check
  double other = 0;
};

struct StepReport {
  int substeps = 1;          ///< sub-steps taken (1 unless dt exceeded the stability bound)
  double stable_dt = 0;      ///< the stability bound of the mesh at the start of the step
  double max_volume_error = 0;  ///< max relative |V - target| / target after the correction
  Index limited = 0;   ///< vertex moves shortened by the displacement limiter (summed over sub-steps)
  Index unresolved = 0;  ///< primitive pairs only scripted motion brought too close
  Index frozen = 0;    ///< vertex moves undone by the exact check
  Index slowed = 0;    ///< free vertex moves held to the travel bound (summed over sub-steps)
  StepTimings timings;
};

struct LimiterReport {
  Index candidates = 0;  ///< primitive pairs close enough to need a test
  Index limited = 0;     ///< vertices whose displacement was scaled down
  Index unresolved = 0;  ///< pairs that constrained (scripted) motion alone brings too close
  double min_factor = 1; ///< smallest displacement scale applied
};

/// Displacement limiter. `before` holds the positions at the start of the move (slot-indexed);
/// the mesh holds the proposed ones. For every point-triangle and edge-edge pair sharing no
/// vertex, the distance can shrink along the straight-line move by at most the smaller of the
/// corners' largest relative displacement and the sum of their largest displacements; where that
/// would bring the pair within `delta`, the free vertices' displacements are scaled down (smallest
/// factor per vertex) until every pair keeps `delta`. Scaled vertices get velocity =
/// displacement / h (h > 0). Constrained vertices are never changed.
LimiterReport limit_displacements(FoamMesh& mesh, std::span<const Vec3> before, double delta, double h);

/// limit_displacements() keeps its arrays on the calling thread from one call to the next (some
/// 180 bytes per triangle of the largest mesh seen, its broad-phase grid included). Frees them
/// for the calling thread if they hold at least `from_bytes` (whatever they hold, by default);
/// its next call allocates them again.
void release_limiter_workspace(std::size_t from_bytes = 0);

/// Exact fallback: while any two triangles cross (exact test), moves the vertices of the crossing
/// triangles back to `before` (velocity zero). Returns the number of vertex moves undone. If the
/// crossing already existed in `before`, it stops once nothing is left to undo.
Index freeze_crossings(FoamMesh& mesh, std::span<const Vec3> before);

/// Largest stable time step of the current mesh for surface tension σ: 2/√(β λ), with λ an upper
/// bound on the largest eigenvalue of M⁻¹K on the free vertices (K the cotangent matrix, the
/// area's Hessian for motion normal to a flat film; M the lumped masses). Gershgorin's bound, or
/// with StabilityBound::Triangles the smaller of it and one by triangles (K_T ≤ λ_T M_T on every
/// face, for a split of the masses among the faces that five passes adapt to the stiffest ones):
/// within a few per cent of the true limit on remeshed films, where Gershgorin's bound alone is
/// some 20 % below it. Infinite for a mesh with no free vertex. A step tightens the bound by
/// triangles only as far as it needs.
double stable_time_step(const FoamMesh& mesh, double surface_tension,
                        StabilityBound kind = StabilityBound::Gershgorin);

namespace detail {
struct VolumeLayout;
}

/// What correct_volumes() can keep from one call to the next while the connectivity, the face
/// labels and the closed regions stay the same (the sub-steps of one flow step): which closed
/// regions each vertex's volume gradients are for, the plan that fills them, and the region
/// system's sparsity pattern; some tens of bytes a vertex. Which vertices take part and the closed
/// regions are checked on every use, and all of it is made again if they changed.
class VolumeCorrectionCache {
 public:
  VolumeCorrectionCache();
  ~VolumeCorrectionCache();
  VolumeCorrectionCache(VolumeCorrectionCache&&) noexcept;
  VolumeCorrectionCache& operator=(VolumeCorrectionCache&&) noexcept;
  [[nodiscard]] detail::VolumeLayout& layout() { return *layout_; }

 private:
  std::unique_ptr<detail::VolumeLayout> layout_;
};

/// How a correct_volumes() call is made; the defaults are those of a call on its own.
struct VolumeCorrectionCall {
  /// One pass (if the error is above the tolerance), and the volumes not measured again: the
  /// error returned is the one before the pass. For the sub-steps before the last.
  bool single_pass = false;
  /// If it has an entry per vertex slot, weights the displacements
  /// (JunctionRule::ConstraintGradient) instead of the lumped masses of the current state.
  std::span<const double> masses;
  /// Kept across calls on a mesh whose connectivity does not change in between; may be null.
  VolumeCorrectionCache* cache = nullptr;
  /// With single_pass and a cache: the pass solves with the region system J M⁻¹ Jᵀ the cache
  /// kept from the last call that assembled one, instead of assembling it again. The move is
  /// still along this state's volume gradients; only the multipliers come from the older
  /// system, which leaves an error of the order of (motion since then) × (this error) for the
  /// next call to correct. For the sub-steps between the first and the last.
  bool kept_system = false;
};

/// Volume correction alone: moves free vertices so that every closed region's volume meets its
/// target to first order, all regions at once (one K×K sparse SPD solve per pass), in up to
/// settings.volume_iterations passes until the relative error is below settings.volume_tolerance.
/// Velocities change by displacement / dt when dt > 0. Returns the max relative volume error
/// afterwards (see VolumeCorrectionCall::single_pass).
double correct_volumes(FoamMesh& mesh, const FlowSettings& settings, double dt,
                       const VolumeCorrectionCall& call = {});

/// One time step of length settings.dt (possibly in several sub-steps). Constrained vertices
/// move by their own velocity (scripted motion; zero = pinned); free vertices follow the flow.
/// `log` receives one line whenever sub-stepping starts or its count changes.
StepReport flow_step(FoamMesh& mesh, const FlowSettings& settings,
                     const std::function<void(const std::string&)>& log = {});

/// Relative drift max over closed regions of |V - V_target| / |V_target| (0 if none).
double max_volume_drift(const FoamMesh& mesh);

}  // namespace plateau
