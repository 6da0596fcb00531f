// Multi-region volume correction (paper §4.2 and Appendix B).
//
// With K closed regions, M d = ΔV with M_ii = area of every film bounding i and M_ij = -area of
// the films between closed regions i and j (open regions have d = 0). A film between regions a
// (back) and b (front) then moves along its normal, back → front, by d_a - d_b. Junction
// vertices have no single normal: JunctionRule picks their displacement. The correction is
// first-order, so it is repeated until the relative error is below the tolerance.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <Eigen/Dense>
#include <Eigen/IterativeLinearSolvers>
#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <span>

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

/// The K×K symmetric positive (semi)definite region system given by `trip`. A cluster of closed
/// regions touching no open region makes it singular (a common pressure does nothing): a tiny
/// diagonal shift picks the minimum-norm solution and leaves every well-posed cluster unchanged to
/// round-off. Rows of regions without films get a unit diagonal (zero solution).
Eigen::SparseMatrix<double> region_matrix(Index k, const std::vector<Eigen::Triplet<double>>& trip) {
  Eigen::SparseMatrix<double> m(k, k);
  m.setFromTriplets(trip.begin(), trip.end());
  double trace = 0;
  for (Index i = 0; i < k; ++i) trace += m.coeff(i, i);
  const double shift = 1e-12 * (trace > 0 ? trace / k : 1.0);
  for (Index i = 0; i < k; ++i) m.coeffRef(i, i) += m.coeff(i, i) > 0 ? shift : 1.0;
  return m;
}

/// Solves the region system `m` (see region_matrix()) for the volume errors ΔV = target - V of the
/// closed regions. Iteratively, to a relative residual of `tolerance`.
Eigen::VectorXd solve_region_system(const FoamMesh& mesh, const std::vector<Label>& closed,
                                    const std::vector<double>& vols,
                                    const Eigen::SparseMatrix<double>& m, VolumeSolver how,
                                    double tolerance) {
  const auto k = static_cast<Index>(closed.size());
  Eigen::VectorXd rhs(k);
  for (Index i = 0; i < k; ++i) {
    const double t = mesh.regions()[closed[i]].target_volume;
    rhs[i] = std::isfinite(t) ? t - vols[closed[i]] : 0.0;
  }
  const bool iterative =
      how == VolumeSolver::Iterative || (how == VolumeSolver::Auto && k >= kIterativeVolumeSolveFrom);
  Eigen::VectorXd x;
  bool solved = false;
  if (iterative) {
    // Single-threaded and in a fixed order: the same result for any thread count.
    Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg(m);
    cg.setTolerance(tolerance);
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

/// The relative residual to which an iterative solve is taken in a pass that starts from the
/// relative volume error `err`: a hundredth of what would leave an error of `goal` (the pass's
/// own second-order error is larger), within [1e-14, 1e-6].
double solve_tolerance(double err, double goal) {
  return std::clamp(0.01 * goal / err, 1e-14, 1e-6);
}

/// The relative residual of an iterative solve in a single pass (VolumeCorrectionCall::single_pass).
constexpr double kSinglePassSolveTolerance = 1e-6;

/// Solves M d = ΔV for the closed regions; d indexed by label (0 for open and dead regions).
std::vector<double> solve_pressures(const FoamMesh& mesh, const std::vector<double>& vols, VolumeSolver how,
                                    double tolerance) {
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
  const auto k = static_cast<Index>(closed.size());
  const Eigen::VectorXd x =
      solve_region_system(mesh, closed, vols, region_matrix(k, trip), how, tolerance);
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

}  // namespace

namespace detail {

/// Per vertex, how many closed regions its volume gradients are for (entries offset[v] ..
/// offset[v + 1] of GradientScratch::flat); it depends on the connectivity, the labels, the
/// closed rows and which vertices take part (`used`) only.
struct VolumeLayout {
  std::vector<Index> offset;
  std::vector<std::uint8_t> used;
  std::vector<Index> row;
  // The region system's pattern (see assemble()), made with the first assembly on the layout:
  // per row r, the vertices at its region row_vertex[row_begin[r] .. row_begin[r + 1]), its
  // columns col[col_begin[r] .. col_begin[r + 1]), and for each of its products the column (its
  // place in the row) it adds to, slot[slot_begin[r] ..]: ~place where the product is the
  // column's first, which sets the entry instead.
  bool has_pattern = false;
  std::vector<Index> row_begin, row_vertex, col_begin, col, slot_begin, slot;
  // The fill's plan (see make_fill_plan()), made for a kept layout only; empty until then.
  std::vector<Index> plan_begin;
  std::vector<std::int8_t> plan;
  // The region system last assembled on a kept layout, for a call that may solve with it
  // (VolumeCorrectionCall::kept_system).
  bool has_system = false;
  Eigen::SparseMatrix<double> system;
};

}  // namespace detail

VolumeCorrectionCache::VolumeCorrectionCache()
    : layout_(std::make_unique<detail::VolumeLayout>()) {}
VolumeCorrectionCache::~VolumeCorrectionCache() = default;
VolumeCorrectionCache::VolumeCorrectionCache(VolumeCorrectionCache&&) noexcept = default;
VolumeCorrectionCache& VolumeCorrectionCache::operator=(VolumeCorrectionCache&&) noexcept = default;

namespace {

/// The constraint-gradient correction's arrays, kept across the passes of one call.
struct GradientScratch {
  /// Per face, (1/3) of its area vector (= (1/6) the twice-area normal): the face's share of
  /// ∂V/∂x at each of its corners for its back region (negated for its front).
  std::vector<Vec3> face_share;
  /// Per vertex, the closed regions at it with ∂V_r/∂x_i: entries flat[offset[v] .. offset[v+1]),
  /// in the order the regions are first met around v (backs before fronts, face by face). The
  /// layout is the caller's (kept across calls) or this call's own; it is checked, or made, in
  /// the first pass.
  detail::VolumeLayout* layout = nullptr;
  bool layout_ready = false;
  bool kept = false;  ///< the layout is kept across calls (and worth a fill plan)
  std::vector<std::pair<Index, Vec3>> flat;
};

/// Plan codes: which entry of its vertex a face side adds to (kFirstEntry + e where it is entry
/// e's first contribution, which sets it), or -1 where the side's region is not closed.
constexpr std::int8_t kFirstEntry = 64;

/// Walks the sides of vertex v's faces in the order the fill visits them (face by face, back then
/// front): visit(k, entry, first) with k the side's closed row (-1 for a region not closed), entry
/// the row's place among the closed regions met at v so far (`seen`, in order of first meeting)
/// and first whether this side is the first to meet it.
template <class RowOf, class Visit>
void walk_sides(const FoamMesh& mesh, Index v, const RowOf& row_of, std::vector<Index>& seen,
                const Visit& visit) {
  const auto labels = mesh.face_labels();
  seen.clear();
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const FaceLabels l = labels[static_cast<std::size_t>(f)];
    for (const Index k : {row_of(l.back), row_of(l.front)}) {
      if (k < 0) {
        visit(k, std::size_t{0}, false);
        continue;
      }
      const auto it = std::find(seen.begin(), seen.end(), k);
      const bool first = it == seen.end();
      const auto entry = static_cast<std::size_t>(it - seen.begin());
      if (first) seen.push_back(k);
      visit(k, entry, first);
    }
  }
}

/// Makes layout.plan_begin and layout.plan: per used vertex, two codes per face of its face list
/// (back, then front), in the order the fill visits them.
void make_fill_plan(const FoamMesh& mesh, const std::vector<Index>& row,
                    detail::VolumeLayout& layout) {
  const auto nv = static_cast<Index>(layout.offset.size()) - 1;
  const Label nr = static_cast<Label>(row.size());
  const auto row_of = [&](Label l) -> Index {
    return l >= 0 && l < nr ? row[static_cast<std::size_t>(l)] : -1;
  };
  layout.plan_begin.assign(static_cast<std::size_t>(nv) + 1, 0);
  for (Index v = 0; v < nv; ++v) {
    const bool has =
        layout.offset[static_cast<std::size_t>(v) + 1] > layout.offset[static_cast<std::size_t>(v)];
    layout.plan_begin[static_cast<std::size_t>(v) + 1] =
        layout.plan_begin[static_cast<std::size_t>(v)] +
        (has ? static_cast<Index>(mesh.vertex_faces(VertexId(v)).size()) : 0);
  }
  layout.plan.assign(2 * static_cast<std::size_t>(layout.plan_begin.back()), -1);
  tbb::parallel_for(
      tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
        std::vector<Index> seen;
        for (Index v = r.begin(); v < r.end(); ++v) {
          if (layout.plan_begin[static_cast<std::size_t>(v) + 1] ==
              layout.plan_begin[static_cast<std::size_t>(v)])
            continue;
          std::int8_t* code =
              layout.plan.data() +
              2 * static_cast<std::size_t>(layout.plan_begin[static_cast<std::size_t>(v)]);
          walk_sides(mesh, v, row_of, seen, [&](Index k, std::size_t entry, bool first) {
            if (k >= 0) {
              PLATEAU_ASSERT(entry < static_cast<std::size_t>(kFirstEntry),
                             "more than 64 closed regions at a vertex");
              *code = static_cast<std::int8_t>(static_cast<int>(entry) + (first ? kFirstEntry : 0));
            }
            ++code;
          });
        }
      });
}

/// Fills s.flat (and the layout, if it must be made): per-vertex volume gradients
/// ∂V_r/∂x_i = (1/3) Σ ± A_f n̂_f over the faces of i bounding r (+ when r is the face's back), for
/// every closed region r (row[r] >= 0) at every free vertex with positive mass.
void vertex_volume_gradients(const FoamMesh& mesh, const std::vector<Index>& row,
                             std::span<const double> mass, GradientScratch& s) {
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
  // The layout depends on the connectivity, the labels, the closed rows and which vertices are
  // used only: in the first pass of a call it is kept if those match (the connectivity and labels
  // are the caller's to keep unchanged) or else counted again (labels only).
  detail::VolumeLayout& layout = *s.layout;
  if (!s.layout_ready) {
    bool same = layout.offset.size() == static_cast<std::size_t>(nv) + 1 && layout.row == row;
    if (same) {
      same = tbb::parallel_reduce(
          tbb::blocked_range<Index>(0, nv, 4096), true,
          [&](const tbb::blocked_range<Index>& r, bool ok) {
            for (Index v = r.begin(); v < r.end() && ok; ++v)
              ok = (layout.used[static_cast<std::size_t>(v)] != 0) == used(v);
            return ok;
          },
          [](bool a, bool b) { return a && b; });
    }
    if (!same) layout.offset.clear();
    s.layout_ready = true;
  }
  if (layout.offset.size() != static_cast<std::size_t>(nv) + 1) {
    // Made again, with all that was derived from it.
    layout.has_pattern = false;
    layout.has_system = false;
    layout.plan_begin.clear();
    layout.row = row;
    layout.used.assign(static_cast<std::size_t>(nv), 0);
    layout.offset.assign(static_cast<std::size_t>(nv) + 1, 0);
    tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
      std::vector<Index> seen;
      for (Index v = r.begin(); v < r.end(); ++v) {
        if (!used(v)) continue;
        layout.used[static_cast<std::size_t>(v)] = 1;
        walk_sides(mesh, v, row_of, seen, [](Index, std::size_t, bool) {});
        layout.offset[static_cast<std::size_t>(v) + 1] = static_cast<Index>(seen.size());
      }
    });
    for (Index v = 0; v < nv; ++v)
      layout.offset[static_cast<std::size_t>(v) + 1] += layout.offset[static_cast<std::size_t>(v)];
  }
  const std::vector<Index>& offset = layout.offset;
  s.flat.resize(static_cast<std::size_t>(offset[static_cast<std::size_t>(nv)]));
  if (s.kept) {
    // A layout kept across calls: the fill follows its plan, made once (which entry each face's
    // back and front add to, as the search below would find them).
    if (layout.plan_begin.size() != static_cast<std::size_t>(nv) + 1)
      make_fill_plan(mesh, row, layout);
    tbb::parallel_for(
        tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
          for (Index v = r.begin(); v < r.end(); ++v) {
            const std::int8_t* code =
                layout.plan.data() +
                2 * static_cast<std::size_t>(layout.plan_begin[static_cast<std::size_t>(v)]);
            if (layout.plan_begin[static_cast<std::size_t>(v) + 1] ==
                layout.plan_begin[static_cast<std::size_t>(v)])
              continue;
            auto* first = s.flat.data() + offset[static_cast<std::size_t>(v)];
            for (Index f : mesh.vertex_faces(VertexId(v))) {
              const Vec3& g = s.face_share[static_cast<std::size_t>(f)];
              for (int side = 0; side < 2; ++side, ++code) {
                if (*code < 0) continue;
                if (*code >= kFirstEntry) {
                  const FaceLabels l = labels[static_cast<std::size_t>(f)];
                  first[*code - kFirstEntry] = {row_of(side == 0 ? l.back : l.front),
                                                side == 0 ? g : Vec3(-g)};
                } else if (side == 0) {
                  first[*code].second += g;
                } else {
                  first[*code].second += -g;
                }
              }
            }
          }
        });
    return;
  }
  tbb::parallel_for(tbb::blocked_range<Index>(0, nv, kParallelGrain), [&](const tbb::blocked_range<Index>& r) {
    for (Index v = r.begin(); v < r.end(); ++v) {
      const auto first = s.flat.begin() + offset[static_cast<std::size_t>(v)];
      auto end = first;
      if (first == s.flat.begin() + offset[static_cast<std::size_t>(v) + 1]) continue;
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

/// The entries of J M⁻¹ Jᵀ, row by row in the order of the layout's pattern (col_begin, col),
/// for the gradients `flat` (rows < k). Each (row, column) entry is summed over the vertices in
/// index order (as a list of every vertex's contributions would be summed): the same sums for any
/// thread count. The rows are independent and are filled in parallel, each from the vertices at
/// its region. The first assembly on a layout makes the pattern as it goes (per row, the vertices
/// at its region, ascending; its columns in the order they are first met; the column of each
/// product); the later ones follow it.
std::vector<double> assemble(detail::VolumeLayout& layout,
                             const std::vector<std::pair<Index, Vec3>>& flat,
                             std::span<const double> mass, Index k) {
  const std::vector<Index>& offset = layout.offset;
  const auto nv = static_cast<Index>(offset.size()) - 1;
  const auto rows = static_cast<std::size_t>(k);
  const bool make = !layout.has_pattern;
  if (make) {
    layout.row_begin.assign(rows + 1, 0);
    for (const auto& entry : flat) ++layout.row_begin[static_cast<std::size_t>(entry.first) + 1];
    for (std::size_t r = 0; r < rows; ++r) layout.row_begin[r + 1] += layout.row_begin[r];
    layout.row_vertex.resize(flat.size());
    layout.slot_begin.assign(rows + 1, 0);
    std::vector<Index> next(layout.row_begin.begin(), layout.row_begin.end() - 1);
    for (Index v = 0; v < nv; ++v) {
      const Index n = offset[static_cast<std::size_t>(v) + 1] - offset[static_cast<std::size_t>(v)];
      for (Index i = offset[static_cast<std::size_t>(v)];
           i < offset[static_cast<std::size_t>(v) + 1]; ++i) {
        const auto r = static_cast<std::size_t>(flat[static_cast<std::size_t>(i)].first);
        layout.row_vertex[static_cast<std::size_t>(next[r]++)] = v;
        layout.slot_begin[r + 1] += n;
      }
    }
    for (std::size_t r = 0; r < rows; ++r) layout.slot_begin[r + 1] += layout.slot_begin[r];
    layout.slot.resize(static_cast<std::size_t>(layout.slot_begin[rows]));
  }
  // While the pattern is made: per row, its columns and their entries.
  std::vector<std::vector<Index>> cols(make ? rows : 0);
  std::vector<std::vector<double>> made(make ? rows : 0);
  std::vector<double> value(make ? 0 : layout.col.size());
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, rows, 16), [&](const tbb::blocked_range<std::size_t>& rr) {
        for (std::size_t r = rr.begin(); r < rr.end(); ++r) {
          Index* slot = layout.slot.data() + layout.slot_begin[r];
          for (Index at = layout.row_begin[r]; at < layout.row_begin[r + 1]; ++at) {
            const Index v = layout.row_vertex[static_cast<std::size_t>(at)];
            const auto b = static_cast<std::size_t>(offset[static_cast<std::size_t>(v)]);
            const auto e = static_cast<std::size_t>(offset[static_cast<std::size_t>(v) + 1]);
            std::size_t i = b;
            while (static_cast<std::size_t>(flat[i].first) != r) ++i;
            for (std::size_t j = b; j < e; ++j) {
              const double x =
                  flat[i].second.dot(flat[j].second) / mass[static_cast<std::size_t>(v)];
              Index to;  // the entry's place in the row, ~place where this product is its first
              if (make) {
                const auto it = std::find(cols[r].begin(), cols[r].end(), flat[j].first);
                if (it == cols[r].end()) {
                  to = ~static_cast<Index>(cols[r].size());
                  cols[r].push_back(flat[j].first);
                  made[r].push_back(0.0);
                } else {
                  to = static_cast<Index>(it - cols[r].begin());
                }
                *slot++ = to;
              } else {
                to = *slot++;
              }
              double* row_value = make ? made[r].data() : value.data() + layout.col_begin[r];
              if (to < 0)
                row_value[~to] = x;
              else
                row_value[to] += x;
            }
          }
        }
      });
  if (make) {
    layout.col_begin.assign(rows + 1, 0);
    for (std::size_t r = 0; r < rows; ++r)
      layout.col_begin[r + 1] = layout.col_begin[r] + static_cast<Index>(cols[r].size());
    layout.col.clear();
    layout.col.reserve(static_cast<std::size_t>(layout.col_begin[rows]));
    value.reserve(static_cast<std::size_t>(layout.col_begin[rows]));
    for (std::size_t r = 0; r < rows; ++r) {
      layout.col.insert(layout.col.end(), cols[r].begin(), cols[r].end());
      value.insert(value.end(), made[r].begin(), made[r].end());
    }
    layout.has_pattern = true;
  }
  return value;
}

/// The constraint-gradient correction: Δx_i = Σ_r λ_r ∂V_r/∂x_i / m_i with J M⁻¹ Jᵀ λ = ΔV, the
/// mass-weighted least-norm displacement that meets every target to first order. Its fixed point
/// is exactly the discrete constrained minimum (∇A = Σ λ ∇V), at junctions too. With `kept_system`
/// and a system kept on the layout, λ solves that system instead of this state's J M⁻¹ Jᵀ: the
/// move is still along this state's gradients.
void gradient_correction(const FoamMesh& mesh, const std::vector<double>& vols,
                         std::span<const double> mass, VolumeSolver how, double tolerance,
                         bool kept_system, GradientScratch& scratch, std::vector<Vec3>& disp) {
  const RegionTable& regions = mesh.regions();
  const Label nr = static_cast<Label>(vols.size());
  const auto [row, closed] = closed_rows(regions, nr);
  const Index nv = mesh.vertex_slots();
  vertex_volume_gradients(mesh, row, mass, scratch);
  const auto& offset = scratch.layout->offset;
  const auto& flat = scratch.flat;
  const auto k = static_cast<Index>(closed.size());
  detail::VolumeLayout& layout = *scratch.layout;
  Eigen::SparseMatrix<double> own_system;
  if (!(kept_system && layout.has_system)) {
    // J M⁻¹ Jᵀ (see assemble()).
    const std::vector<double> value = assemble(layout, flat, mass, k);
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(value.size());
    for (Index r = 0; r < k; ++r) {
      for (Index c = layout.col_begin[static_cast<std::size_t>(r)];
           c < layout.col_begin[static_cast<std::size_t>(r) + 1]; ++c) {
        trip.emplace_back(r, layout.col[static_cast<std::size_t>(c)],
                          value[static_cast<std::size_t>(c)]);
      }
    }
    if (scratch.kept) {
      layout.system = region_matrix(k, trip);
      layout.has_system = true;
    } else {
      own_system = region_matrix(k, trip);
    }
  }
  const Eigen::VectorXd lambda = solve_region_system(
      mesh, closed, vols, scratch.kept ? layout.system : own_system, how, tolerance);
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

double correct_volumes(FoamMesh& mesh, const FlowSettings& settings, double dt,
                       const VolumeCorrectionCall& call) {
  std::vector<double> vols = region_volumes(mesh);
  double err = relative_error(mesh, vols);
  if (mesh.regions().closed().empty()) return 0.0;
  const bool single_pass = call.single_pass;
  const int passes =
      single_pass ? std::min(1, settings.volume_iterations) : settings.volume_iterations;
  if (!(passes > 0 && err > settings.volume_tolerance)) return err;
  const Index nv = mesh.vertex_slots();
  std::vector<Vec3> disp(nv);
  std::vector<std::uint8_t> junction(nv, 0);
  std::vector<Sheet> sheets;
  // Masses weight the displacement only: the caller's, or those of the uncorrected state; the
  // same serve every pass.
  std::vector<double> own_mass;
  std::span<const double> mass = call.masses;
  if (settings.junction_rule == JunctionRule::ConstraintGradient &&
      mass.size() != static_cast<std::size_t>(nv)) {
    own_mass = lumped_masses(mesh);
    mass = own_mass;
  }
  GradientScratch scratch;
  detail::VolumeLayout own_layout;
  scratch.layout = call.cache != nullptr ? &call.cache->layout() : &own_layout;
  scratch.kept = call.cache != nullptr;
  for (int pass = 0; pass < passes && err > settings.volume_tolerance; ++pass) {
    // A single pass leaves its second-order error to the next call, which corrects it with its
    // own: a residual far under that error serves it as well as one at round-off.
    const double tolerance =
        single_pass ? kSinglePassSolveTolerance : solve_tolerance(err, settings.volume_tolerance);
    if (settings.junction_rule == JunctionRule::ConstraintGradient) {
      gradient_correction(mesh, vols, mass, settings.volume_solver, tolerance,
                          single_pass && call.kept_system, scratch, disp);
    } else {
    const std::vector<double> d = solve_pressures(mesh, vols, settings.volume_solver, tolerance);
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
    if (single_pass) break;
    vols = region_volumes(mesh);
    err = relative_error(mesh, vols);
  }
  return err;
}

}  // namespace plateau
