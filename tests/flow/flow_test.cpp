#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "fixtures.hpp"
#include "plateau/edges.hpp"
#include "plateau/flow.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"

using namespace plateau;

namespace {

GeneratedScene prepared(GeneratedScene s) {
  for (Label r : s.open_regions) s.mesh.regions().set_open(r);
  const auto v = region_volumes(s.mesh);
  for (Label r : s.mesh.regions().closed()) s.mesh.regions()[r].target_volume = v[r];
  return s;
}

double relax_triple_rms(JunctionRule rule) {
  GeneratedScene s = prepared(make_double_bubble(6, 2.0612));
  FlowSettings fs;
  fs.dt = 0.03;
  fs.damping = 0.8;
  fs.junction_rule = rule;
  TrackerSettings ts;
  ts.junction_edge_ratio = 1.0;  // uniform sizing: the comparison is about the rule alone
  ts = resolve_tracker_settings(ts, s.mesh);
  for (int i = 0; i < 150; ++i) {
    track(s.mesh, ts);
    flow_step(s.mesh, fs);
  }
  s.mesh.validate();
  EXPECT_LT(max_volume_drift(s.mesh), rule == JunctionRule::ConstraintGradient ? 1e-12 : 1e-6);
  return measure_plateau_angles(s.mesh, build_edges(s.mesh)).triple_rms_deg;
}

}  // namespace

TEST(VolumeCorrection, RestoresEveryRegionAtOnce) {
  for (JunctionRule rule : {JunctionRule::ConstraintGradient, JunctionRule::LeastSquares, JunctionRule::NeighborAverage}) {
    GeneratedScene s = prepared(make_double_bubble(4, 2.0));
    s.mesh.regions()[1].target_volume = 2.1;
    s.mesh.regions()[2].target_volume = 1.9;
    FlowSettings fs;
    fs.junction_rule = rule;
    fs.volume_iterations = 8;
    const double err = correct_volumes(s.mesh, fs, 0.0);
    const auto v = region_volumes(s.mesh);
    // The constraint-gradient rule is Newton's method on the exact constraint Jacobian; the
    // other two use the paper's area matrix and converge linearly (about 20x per pass here).
    const double tol = rule == JunctionRule::ConstraintGradient ? 1e-12 : 2e-6;
    EXPECT_NEAR(v[1], 2.1, tol * 2.1) << static_cast<int>(rule);
    EXPECT_NEAR(v[2], 1.9, tol * 1.9) << static_cast<int>(rule);
    EXPECT_LT(err, tol);
    s.mesh.validate();
  }
}

TEST(VolumeCorrection, ConstraintGradientConvergesQuadratically) {
  GeneratedScene s = prepared(make_cube_bubble(6, 1.0));
  s.mesh.regions()[1].target_volume = 1.2;
  FlowSettings fs;
  fs.volume_iterations = 1;
  const double e1 = correct_volumes(s.mesh, fs, 0.0);
  const double e2 = correct_volumes(s.mesh, fs, 0.0);
  EXPECT_LT(e1, 0.01);
  EXPECT_LT(e2, 10 * e1 * e1);
}

TEST(VolumeCorrection, ClusterWithoutAirIsNotSingular) {
  // Two closed regions that fill space between them only (air 0 never touches region 2): the
  // inner bubble 2 sits inside 1. Nested cubes via the cell complex: 3x3x3 with the centre 2.
  // The system is singular but for the tiny diagonal shift: the factorisation and conjugate
  // gradients must both find the targets.
  for (VolumeSolver how : {VolumeSolver::Direct, VolumeSolver::Iterative}) {
    std::vector<Label> cells(27, 1);
    cells[13] = 2;
    GeneratedScene s;
    s.mesh = make_cell_complex(3, 3, 3, cells, 1.0, 2);
    s.open_regions = {0};
    s = prepared(std::move(s));
    s.mesh.regions()[2].target_volume = 1.1;
    FlowSettings fs;
    fs.volume_iterations = 6;
    fs.volume_solver = how;
    correct_volumes(s.mesh, fs, 0.0);
    EXPECT_NEAR(region_volumes(s.mesh)[2], 1.1, 1e-9) << static_cast<int>(how);
    EXPECT_NEAR(region_volumes(s.mesh)[1], 26.0, 1e-9) << static_cast<int>(how);
  }
}

/// A k × k × k lattice of closed unit cells in air, every target 0.5 % above or below the cell's
/// volume in a checkerboard.
GeneratedScene lattice_with_new_targets(int k) {
  std::vector<Label> cells(static_cast<std::size_t>(k) * k * k);
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = static_cast<Label>(i + 1);
  GeneratedScene s;
  s.mesh = make_cell_complex(k, k, k, cells, 1.0, 2);
  s.open_regions = {0};
  s = prepared(std::move(s));
  for (Label r : s.mesh.regions().closed()) s.mesh.regions()[r].target_volume *= (r % 2 == 0) ? 1.005 : 0.995;
  return s;
}

TEST(VolumeCorrection, IterativeAndDirectSolvesAgree) {
  // 1000 closed regions: `auto` solves iteratively here, which must meet every target as the
  // factorisation does, and move every vertex the same way to round-off.
  const GeneratedScene start = lattice_with_new_targets(10);
  ASSERT_EQ(start.mesh.regions().closed().size(), static_cast<std::size_t>(kIterativeVolumeSolveFrom));
  std::vector<FoamMesh> results;
  for (VolumeSolver how : {VolumeSolver::Direct, VolumeSolver::Iterative, VolumeSolver::Auto}) {
    FoamMesh m = start.mesh;
    FlowSettings fs;
    fs.volume_solver = how;
    const double err = correct_volumes(m, fs, 0.0);
    EXPECT_LT(err, fs.volume_tolerance) << static_cast<int>(how);
    const auto v = region_volumes(m);
    for (Label r : m.regions().closed()) {
      ASSERT_NEAR(v[r], m.regions()[r].target_volume, 1e-12 * m.regions()[r].target_volume) << r;
    }
    results.push_back(std::move(m));
  }
  // The moves are about 0.005 / 6 of a unit cell; the two solves agree far below that.
  double worst = 0;
  for (VertexId v : start.mesh.vertices()) {
    worst = std::max(worst, (results[0].position(v) - results[1].position(v)).norm());
    EXPECT_EQ(results[1].position(v), results[2].position(v)) << "auto did not solve iteratively";
  }
  EXPECT_LT(worst, 1e-12);
}

TEST(VolumeCorrection, SinglePassReturnsTheErrorBeforeItAndLeavesASecondOrderOne) {
  // The pass a sub-step before the last makes: Newton's first step, no re-measure.
  GeneratedScene s = lattice_with_new_targets(4);
  const double before = max_volume_drift(s.mesh);
  ASSERT_NEAR(before, 0.005, 1e-3);
  FlowSettings fs;
  VolumeCorrectionCall call;
  call.single_pass = true;
  EXPECT_DOUBLE_EQ(correct_volumes(s.mesh, fs, 0.0, call), before);
  const double after = max_volume_drift(s.mesh);
  EXPECT_LT(after, 10 * before * before);
  EXPECT_GT(after, fs.volume_tolerance);  // one pass, not the full iteration
  s.mesh.validate();
}

TEST(VolumeCorrection, KeptLayoutAndGivenMassesChangeNothing) {
  // A call with a cache kept from the calls before, and given the masses a call on its own
  // computes itself, moves every vertex exactly as that call, also once a vertex stops taking
  // part and the kept layout must be made again.
  const GeneratedScene start = lattice_with_new_targets(4);
  FoamMesh plain = start.mesh;
  FoamMesh kept = start.mesh;
  VolumeCorrectionCache cache;
  const FlowSettings fs;
  for (int round = 0; round < 3; ++round) {
    if (round > 0) {
      for (FoamMesh* m : {&plain, &kept}) {
        for (Label r : m->regions().closed()) m->regions()[r].target_volume *= 1.001;
      }
    }
    if (round == 2) {
      plain.set_constrained(VertexId(0), true);
      kept.set_constrained(VertexId(0), true);
    }
    const std::vector<double> mass = lumped_masses(kept);
    VolumeCorrectionCall call;
    call.masses = mass;
    call.cache = &cache;
    const Vec3 held = kept.position(VertexId(0));
    EXPECT_EQ(correct_volumes(kept, fs, 0.0, call), correct_volumes(plain, fs, 0.0)) << round;
    for (VertexId v : start.mesh.vertices())
      ASSERT_EQ(kept.position(v), plain.position(v)) << round << " " << v.idx;
    if (round == 2) {
      EXPECT_EQ(kept.position(VertexId(0)), held);
    }
    EXPECT_LT(max_volume_drift(kept), fs.volume_tolerance) << round;
  }
}

TEST(VolumeCorrection, CacheTakenToAnotherMeshIsMadeAgain) {
  // Other closed regions and another vertex count: the kept layout, its plan and its pattern are
  // all made again, and the call moves every vertex as a call on its own.
  const FlowSettings fs;
  VolumeCorrectionCache cache;
  VolumeCorrectionCall call;
  call.cache = &cache;
  GeneratedScene first = lattice_with_new_targets(3);
  correct_volumes(first.mesh, fs, 0.0, call);
  GeneratedScene second = lattice_with_new_targets(4);
  FoamMesh plain = second.mesh;
  EXPECT_EQ(correct_volumes(second.mesh, fs, 0.0, call), correct_volumes(plain, fs, 0.0));
  for (VertexId v : plain.vertices()) ASSERT_EQ(second.mesh.position(v), plain.position(v)) << v.idx;
}

TEST(VolumeCorrection, KeptSystemMovesAlongTheCurrentGradientsAndStillCorrectsToFirstOrder) {
  // A single pass on a cache that kept the region system of an earlier state: after the films
  // have moved (a shear of 2 % of a cell), it still removes 99 % of a 0.5 % error, and it
  // moves every vertex along its own volume gradients, as a fresh pass does, by multipliers that
  // differ by about as much as the system changed.
  GeneratedScene s = lattice_with_new_targets(3);
  VolumeCorrectionCache cache;
  const FlowSettings fs;
  {
    FoamMesh earlier = s.mesh;
    const std::vector<double> mass = lumped_masses(earlier);
    VolumeCorrectionCall call;
    call.single_pass = true;
    call.masses = mass;
    call.cache = &cache;
    correct_volumes(earlier, fs, 0.0, call);
  }
  for (VertexId v : s.mesh.vertices()) {
    Vec3& p = s.mesh.position(v);
    p.x() += 0.02 * std::sin(p.y()) * std::cos(0.7 * p.z());
  }
  const std::vector<double> mass = lumped_masses(s.mesh);
  FoamMesh fresh = s.mesh;
  FoamMesh kept = s.mesh;
  const double before = max_volume_drift(s.mesh);
  ASSERT_GT(before, 0.004);
  VolumeCorrectionCall call;
  call.single_pass = true;
  call.masses = mass;
  VolumeCorrectionCache fresh_cache;
  call.cache = &fresh_cache;
  correct_volumes(fresh, fs, 0.0, call);
  call.cache = &cache;
  call.kept_system = true;
  correct_volumes(kept, fs, 0.0, call);
  const double after_fresh = max_volume_drift(fresh);
  const double after_kept = max_volume_drift(kept);
  EXPECT_LT(after_fresh, 10 * before * before);
  EXPECT_LT(after_kept, 0.01 * before);  // 0.0033 × before measured
  EXPECT_GT(after_kept, after_fresh);  // the kept system is not this state's
  // Both moves lie along the vertex's gradients: at a manifold vertex (one film, so one gradient
  // direction) they are parallel, and of about the same length.
  double worst_angle = 0;
  double worst_ratio = 0;
  for (VertexId v : s.mesh.vertices()) {
    if (count_vertex_regions(s.mesh, v) != 2) continue;
    const Vec3 a = fresh.position(v) - s.mesh.position(v);
    const Vec3 b = kept.position(v) - s.mesh.position(v);
    if (a.norm() < 1e-9) continue;
    worst_angle = std::max(worst_angle, a.cross(b).norm() / (a.norm() * b.norm()));
    worst_ratio = std::max(worst_ratio, std::abs(b.norm() / a.norm() - 1.0));
  }
  EXPECT_LT(worst_angle, 1e-9);
  EXPECT_LT(worst_ratio, 0.02);  // 0.004 measured
  kept.validate();
}

TEST(VolumeCorrection, KeptSystemIsAssembledWhereThereIsNone) {
  // Without single_pass the flag changes nothing, and on a cache with no system for this mesh
  // (new, or made for another) the pass assembles its own: both move every vertex as a call
  // without it.
  const FlowSettings fs;
  GeneratedScene other = lattice_with_new_targets(2);
  VolumeCorrectionCache cache;
  VolumeCorrectionCall call;
  call.cache = &cache;
  call.single_pass = true;
  correct_volumes(other.mesh, fs, 0.0, call);
  const GeneratedScene start = lattice_with_new_targets(3);
  for (const bool single : {true, false}) {
    FoamMesh with = start.mesh;
    FoamMesh without = start.mesh;
    VolumeCorrectionCall plain;
    plain.single_pass = single;
    VolumeCorrectionCall flagged = plain;
    flagged.kept_system = true;
    flagged.cache = &cache;
    EXPECT_EQ(correct_volumes(with, fs, 0.0, flagged), correct_volumes(without, fs, 0.0, plain));
    for (VertexId v : start.mesh.vertices())
      ASSERT_EQ(with.position(v), without.position(v)) << single << " " << v.idx;
  }
}

TEST(Flow, GravityAcceleratesTheCentreOfMassExactly) {
  // ∇A sums to zero over a mesh (translation invariance): the momentum change of one step from
  // rest is dt·M·g whatever the shape, without volume correction.
  GeneratedScene s = prepared(make_cube_bubble(4, 1.0));
  for (VertexId v : s.mesh.vertices()) s.mesh.position(v) += 0.05 * Vec3(std::sin(v.idx), std::cos(3.0 * v.idx), 0);
  FlowSettings fs;
  fs.dt = 0.001;
  fs.gravity = Vec3(0, 0, -9.81);
  fs.volume_correction = false;
  const auto m = lumped_masses(s.mesh);
  double total = 0;
  for (VertexId v : s.mesh.vertices()) total += m[v.idx];
  flow_step(s.mesh, fs);
  Vec3 p = Vec3::Zero();
  for (VertexId v : s.mesh.vertices()) p += m[v.idx] * s.mesh.velocity(v);
  EXPECT_NEAR((p - fs.dt * total * fs.gravity).norm(), 0.0, 1e-12);
}

TEST(Flow, ConstrainedVerticesFollowTheirScript) {
  GeneratedScene s = prepared(make_catenoid(16));
  for (VertexId v : s.mesh.vertices()) {
    if (s.mesh.constrained(v) && s.mesh.position(v).z() > 0) s.mesh.velocity(v) = Vec3(0, 0, 0.1);
  }
  FoamMesh before = s.mesh;
  FlowSettings fs;
  fs.dt = 0.005;
  for (int i = 0; i < 10; ++i) flow_step(s.mesh, fs);
  for (VertexId v : s.mesh.vertices()) {
    if (!before.constrained(v)) continue;
    const Vec3 expect = before.position(v) + 10 * fs.dt * before.velocity(v);
    EXPECT_NEAR((s.mesh.position(v) - expect).norm(), 0.0, 1e-12);
  }
}

namespace {

/// The stability limit of the linear model exactly: 2/√(β λ), λ the largest eigenvalue of M⁻¹K on
/// the free vertices (K the cotangent matrix with signed weights, M the lumped masses), from a
/// dense eigen solve of M^{-1/2} K M^{-1/2}.
double exact_stable_step(const FoamMesh& m, double surface_tension) {
  const std::vector<double> mass = lumped_masses(m);
  std::vector<Index> row(static_cast<std::size_t>(m.vertex_slots()), -1);
  Index n = 0;
  for (VertexId v : m.vertices()) {
    if (!m.constrained(v) && mass[static_cast<std::size_t>(v.idx)] > 0) row[static_cast<std::size_t>(v.idx)] = n++;
  }
  Eigen::MatrixXd k = Eigen::MatrixXd::Zero(n, n);
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int c = 0; c < 3; ++c) {
      const Index a = t[(c + 1) % 3];
      const Index b = t[(c + 2) % 3];
      const Vec3 ea = m.position(VertexId(a)) - m.position(VertexId(t[c]));
      const Vec3 eb = m.position(VertexId(b)) - m.position(VertexId(t[c]));
      const double w = 0.5 * ea.dot(eb) / ea.cross(eb).norm();  // edge ab, opposite corner c
      const Index i = row[static_cast<std::size_t>(a)];
      const Index j = row[static_cast<std::size_t>(b)];
      if (i >= 0) k(i, i) += w;
      if (j >= 0) k(j, j) += w;
      if (i >= 0 && j >= 0) {
        k(i, j) -= w;
        k(j, i) -= w;
      }
    }
  }
  Eigen::VectorXd scale(n);
  for (VertexId v : m.vertices()) {
    const Index i = row[static_cast<std::size_t>(v.idx)];
    if (i >= 0) scale(i) = 1.0 / std::sqrt(mass[static_cast<std::size_t>(v.idx)]);
  }
  const Eigen::MatrixXd s = scale.asDiagonal() * k * scale.asDiagonal();
  const double lambda = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(s, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
  return 2.0 / std::sqrt(2.0 * surface_tension * lambda);
}

/// A 12 × 12 grid film of side 1 with its border pinned, its inner vertices moved in the plane by
/// up to a quarter of the spacing (an irregular mesh) and off it by up to `amplitude`.
FoamMesh jittered_sheet(double amplitude) {
  FoamMesh m;
  fixtures::add_sheet(m, 12, 1.0, 0.0, 0, 1);
  m.regions().set_open(0);
  m.regions().set_open(1);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (VertexId v : m.vertices()) {
    if (m.constrained(v)) continue;
    m.position(v) += Vec3(0.25 * u(rng) / 12, 0.25 * u(rng) / 12, amplitude * u(rng));
  }
  return m;
}

double largest_height(const FoamMesh& m) {
  double h = 0;
  for (VertexId v : m.vertices()) h = std::max(h, std::abs(m.position(v).z()));
  return h;
}

}  // namespace

TEST(Flow, StabilityBoundLiesJustBelowTheLargestEigenvalueLimit) {
  // The bound must never exceed the limit of the linear model (that would let a step blow up), and
  // the split of the masses among the triangles brings it within 10 % of it (measured: 3.1 %, 7.0 %
  // and 1.8 %). Gershgorin's bound alone is 19-25 % below on these meshes (λ about 1.5-1.75 times
  // the true one).
  FlowSettings fs;
  std::vector<std::pair<std::string, FoamMesh>> meshes;
  meshes.emplace_back("sheet", jittered_sheet(0.02));
  // The generated bubbles are grids of right triangles, whose diagonals carry no weight: their
  // graphs are bipartite and Gershgorin's bound is exact on them. Remeshed, they are not.
  for (auto [name, scene] : {std::pair{"cube bubble", make_cube_bubble(8, 1.0)},
                             std::pair{"double bubble", make_double_bubble(6, 2.0612)}}) {
    GeneratedScene g = prepared(std::move(scene));
    fs.dt = 0.03;
    const TrackerSettings ts = resolve_tracker_settings(TrackerSettings{}, g.mesh);
    for (int i = 0; i < 20; ++i) {
      track(g.mesh, ts);
      flow_step(g.mesh, fs);
    }
    meshes.emplace_back(name, std::move(g.mesh));
  }
  for (const auto& [name, m] : meshes) {
    const double exact = exact_stable_step(m, fs.surface_tension);
    const double bound = stable_time_step(m, fs.surface_tension, StabilityBound::Triangles);
    EXPECT_LE(bound, exact * (1 + 1e-9)) << name;
    EXPECT_GE(bound, 0.9 * exact) << name;
    const double gershgorin = stable_time_step(m, fs.surface_tension);
    EXPECT_LE(gershgorin, 0.85 * exact) << name;
    // A step between the two bounds: flow_step() sub-steps it with Gershgorin's bound only (the
    // travel bound, which these unrelaxed meshes would meet first, is set aside).
    FlowSettings between = fs;
    between.dt = 0.95 * between.cfl_safety * bound;
    between.max_travel = 1e6;
    std::array<int, 2> substeps{};
    for (const StabilityBound kind : {StabilityBound::Gershgorin, StabilityBound::Triangles}) {
      FoamMesh copy = m;
      between.stability_bound = kind;
      substeps[kind == StabilityBound::Triangles ? 1 : 0] = flow_step(copy, between).substeps;
    }
    EXPECT_LT(substeps[1], substeps[0]) << name;
  }
}

TEST(Flow, StepsJustBelowTheStabilityBoundStayStableAndJustAboveTheLimitBlowUp) {
  // A pinned film with small bumps: its normal motion is the linear model's. At 0.98 of the bound
  // (no sub-steps) 600 steps keep the bumps bounded (symplectic Euler near its limit amplifies a
  // mode at most 1/√(1 - (hω/2)²) ≈ 5 times); at 1.05 of the exact limit the fastest mode grows
  // about 1.9 times a step, and even at 1.001 of it by 1.06, 10¹⁶ times in those 600 steps.
  const double amplitude = 1e-4;
  FlowSettings fs;
  fs.volume_correction = false;
  fs.adaptive_substeps = false;
  fs.cfl_safety = 1.0;
  fs.stability_bound = StabilityBound::Triangles;
  FoamMesh stable = jittered_sheet(amplitude);
  const double h0 = largest_height(stable);
  fs.dt = 0.98 * stable_time_step(stable, fs.surface_tension, StabilityBound::Triangles);
  double highest = 0;
  for (int i = 0; i < 600; ++i) {
    flow_step(stable, fs);
    highest = std::max(highest, largest_height(stable));
  }
  EXPECT_LT(highest, 10 * h0);

  // Past the limit, the same update by hand (flow_step() would refuse the step).
  FoamMesh unstable = jittered_sheet(amplitude);
  const double h = 1.05 * exact_stable_step(unstable, fs.surface_tension);
  for (int i = 0; i < 60; ++i) {
    const std::vector<Vec3> grad = area_gradient(unstable);
    const std::vector<double> mass = lumped_masses(unstable);
    for (VertexId v : unstable.vertices()) {
      if (unstable.constrained(v)) continue;
      unstable.velocity(v) -= h * 2.0 * fs.surface_tension * grad[static_cast<std::size_t>(v.idx)] /
                              mass[static_cast<std::size_t>(v.idx)];
      unstable.position(v) += h * unstable.velocity(v);
    }
  }
  EXPECT_GT(largest_height(unstable), 1000 * h0);
}

TEST(Flow, SubStepsAboveTheStabilityBound) {
  GeneratedScene s = prepared(make_cube_bubble(8, 1.0));
  FlowSettings fs;
  const double bound = stable_time_step(s.mesh, fs.surface_tension);
  fs.dt = 3 * bound;
  std::vector<std::string> log;
  const StepReport r = flow_step(s.mesh, fs, [&](const std::string& l) { log.push_back(l); });
  EXPECT_GE(r.substeps, 4);
  EXPECT_EQ(log.size(), 1u);

  fs.adaptive_substeps = false;
  EXPECT_THROW(flow_step(s.mesh, fs), std::exception);
}

TEST(Flow, SubStepsOfALargeRegionSystemEndAtTheVolumeTolerance) {
  // 1000 closed regions: the sub-steps before the last make one correction pass each, the last
  // one iterates to the tolerance (seen without the limiter, which may shorten the corrected
  // moves afterwards).
  GeneratedScene s = lattice_with_new_targets(10);
  FlowSettings fs;
  fs.limiter = false;
  fs.dt = 3 * stable_time_step(s.mesh, fs.surface_tension);
  const StepReport r = flow_step(s.mesh, fs);
  EXPECT_GE(r.substeps, 4);
  EXPECT_LT(r.max_volume_error, fs.volume_tolerance);
  EXPECT_LT(max_volume_drift(s.mesh), fs.volume_tolerance);
}

namespace {

/// Shortest edge at v.
double shortest_edge_at(const FoamMesh& m, VertexId v) {
  double best = std::numeric_limits<double>::infinity();
  for (VertexId w : m.vertex_neighbors(v)) best = std::min(best, (m.position(w) - m.position(v)).norm());
  return best;
}

/// A cube bubble whose vertex `v` is kicked outwards so hard that it would travel 1000 times the
/// allowed fraction of its shortest edge in one step (dt well inside the acoustic bound).
struct Kicked {
  GeneratedScene s;
  FlowSettings fs;
  VertexId v{0};
  double shortest = 0;
};

Kicked kicked_cube(bool scripted) {
  Kicked k{prepared(make_cube_bubble(8, 1.0)), {}, VertexId(0), 0};
  k.fs.dt = 0.5 * stable_time_step(k.s.mesh, k.fs.surface_tension);
  Vec3 centre = Vec3::Zero();
  for (VertexId w : k.s.mesh.vertices()) centre += k.s.mesh.position(w);
  centre /= static_cast<double>(k.s.mesh.num_vertices());
  k.shortest = shortest_edge_at(k.s.mesh, k.v);
  const Vec3 out = (k.s.mesh.position(k.v) - centre).normalized();
  k.s.mesh.velocity(k.v) = 1000.0 * k.fs.max_travel * k.shortest / k.fs.dt * out;
  k.s.mesh.set_constrained(k.v, scripted);
  return k;
}

}  // namespace

TEST(Flow, FreeVerticesPastTheTravelCapAreSlowedInsteadOfSubStepped) {
  Kicked k = kicked_cube(false);
  k.fs.max_travel_substeps = 4;
  const Vec3 x0 = k.s.mesh.position(k.v);
  const StepReport r = flow_step(k.s.mesh, k.fs);
  EXPECT_EQ(r.substeps, 4);
  EXPECT_GE(r.slowed, 1);  // the kicked vertex (its velocity stays cut down afterwards)
  // Four sub-steps of at most 0.3 of a shortest edge that grows by at most the distance moved:
  // (1.3^4 - 1) = 1.86 times the first shortest edge, against 300 times unslowed.
  EXPECT_LT((k.s.mesh.position(k.v) - x0).norm(), 1.9 * k.shortest);
  // Without the cap the travel bound sub-steps the whole mesh instead.
  Kicked full = kicked_cube(false);
  full.fs.max_travel_substeps = 10000;
  const StepReport rf = flow_step(full.s.mesh, full.fs);
  EXPECT_GE(rf.substeps, 1000);
  EXPECT_EQ(rf.slowed, 0);
}

TEST(Flow, ScriptedMotionIsSubSteppedPastTheTravelCap) {
  Kicked k = kicked_cube(true);
  k.fs.max_travel_substeps = 4;
  const Vec3 x0 = k.s.mesh.position(k.v);
  const Vec3 u = k.s.mesh.velocity(k.v);
  const StepReport r = flow_step(k.s.mesh, k.fs);
  EXPECT_GE(r.substeps, 1000);
  EXPECT_EQ(r.slowed, 0);
  // Scripted motion is followed exactly.
  EXPECT_NEAR((k.s.mesh.position(k.v) - (x0 + k.fs.dt * u)).norm(), 0.0, 1e-9 * u.norm() * k.fs.dt);
}

TEST(Flow, ConstraintGradientRuleGivesTheBestPlateauAngles) {
  // The least-squares and neighbour-average rules displace junction vertices in directions that
  // are not the volume gradient there, so their steady states are not the discrete constrained
  // minimum and the Plateau angles are biased; the constraint-gradient rule has no such bias.
  const double g = relax_triple_rms(JunctionRule::ConstraintGradient);
  const double ls = relax_triple_rms(JunctionRule::LeastSquares);
  const double avg = relax_triple_rms(JunctionRule::NeighborAverage);
  EXPECT_LT(g, ls);
  EXPECT_LT(g, avg);
  std::printf("triple RMS: gradient %.3f, least squares %.3f, average %.3f\n", g, ls, avg);
}
