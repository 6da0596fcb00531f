// Exact triangle intersection tests on Epick filtered predicates, and the grid-based search for
// intersecting pairs in a triangle soup. Only predicates are evaluated: no point is constructed.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Intersections_3/Triangle_3_Triangle_3.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include "geometry/spatial_grid.hpp"
#include "plateau/error.hpp"
#include "plateau/intersect.hpp"

namespace plateau {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Pair = std::pair<Index, Index>;

Point to_point(const Vec3& v) {
  return Point(v.x(), v.y(), v.z());
}

/// orient3d: the side of the plane (p, q, r) that s lies on. Points sharing one coordinate (the
/// common case of flat pieces in coordinate planes) are recognised as coplanar without the exact
/// fallback that the filtered predicate needs for a zero determinant.
CGAL::Orientation orient(const Point& p, const Point& q, const Point& r, const Point& s) {
  if (p.z() == q.z() && p.z() == r.z() && p.z() == s.z()) return CGAL::COPLANAR;
  if (p.x() == q.x() && p.x() == r.x() && p.x() == s.x()) return CGAL::COPLANAR;
  if (p.y() == q.y() && p.y() == r.y() && p.y() == s.y()) return CGAL::COPLANAR;
  return CGAL::orientation(p, q, r, s);
}

int sign_of(CGAL::Orientation o) {
  return static_cast<int>(o);
}

/// True iff no two of the signs are strictly opposite.
bool same_side_or_on(int s1, int s2, int s3) {
  const bool pos = s1 > 0 || s2 > 0 || s3 > 0;
  const bool neg = s1 < 0 || s2 < 0 || s3 < 0;
  return !(pos && neg);
}

// ---- exact planar predicates ----------------------------------------------------------------
// Flat pieces of mesh make exactly zero determinants common, and CGAL's dynamic filter answers
// those only after an exception and a multiprecision evaluation. The 2D orientation below decides
// the sign exactly with a floating-point filter, then an error-free expansion of the determinant.

/// a + b == s + e exactly (barring overflow).
void two_sum(double a, double b, double& s, double& e) {
  s = a + b;
  const double bv = s - a;
  const double av = s - bv;
  e = (a - av) + (b - bv);
}

/// a * b == p + e exactly (barring overflow and underflow).
void two_product(double a, double b, double& p, double& e) {
  p = a * b;
  e = std::fma(a, b, -p);
}

/// Sign of the exact sum of `n` <= 16 doubles, by growing a non-overlapping expansion.
int exact_sum_sign(const double* terms, int n) {
  double h[16];
  int m = 0;
  for (int i = 0; i < n; ++i) {
    double q = terms[i];
    int k = 0;
    for (int j = 0; j < m; ++j) {
      double sum, err;
      two_sum(q, h[j], sum, err);
      q = sum;
      if (err != 0.0) h[k++] = err;
    }
    if (q != 0.0) h[k++] = q;
    m = k;
  }
  // The largest component of a non-overlapping expansion carries the sign of the sum.
  return m == 0 ? 0 : (h[m - 1] > 0.0 ? 1 : -1);
}

/// Coordinates for which every step of the expansion is exact: zero or of moderate magnitude.
bool moderate(double x) {
  const double a = std::abs(x);
  return a == 0.0 || (a >= 0x1p-200 && a <= 0x1p200);
}

/// Exact sign of det[[ax - cx, ay - cy], [bx - cx, by - cy]].
int orient2d(double ax, double ay, double bx, double by, double cx, double cy) {
  const double left = (ax - cx) * (by - cy);
  const double right = (ay - cy) * (bx - cx);
  const double det = left - right;
  constexpr double kEps = 0x1p-53;
  constexpr double kBound = (3.0 + 16.0 * kEps) * kEps;
  const double bound = kBound * (std::abs(left) + std::abs(right));
  if (det > bound) return 1;
  if (-det > bound) return -1;
  if (!(moderate(ax) && moderate(ay) && moderate(bx) && moderate(by) && moderate(cx) &&
        moderate(cy))) {
    return sign_of(CGAL::orientation(K::Point_2(ax, ay), K::Point_2(bx, by), K::Point_2(cx, cy)));
  }
  double x1, x1e, y2, y2e, y1, y1e, x2, x2e;
  two_sum(ax, -cx, x1, x1e);
  two_sum(by, -cy, y2, y2e);
  two_sum(ay, -cy, y1, y1e);
  two_sum(bx, -cx, x2, x2e);
  const double f[4][2] = {{x1, y2}, {x1, y2e}, {x1e, y2}, {x1e, y2e}};
  const double g[4][2] = {{y1, x2}, {y1, x2e}, {y1e, x2}, {y1e, x2e}};
  double terms[16];
  int n = 0;
  for (int k = 0; k < 4; ++k) {
    // Zero factors are frequent (shared coordinates) and add nothing.
    if (f[k][0] != 0.0 && f[k][1] != 0.0) {
      two_product(f[k][0], f[k][1], terms[n], terms[n + 1]);
      n += 2;
    }
    if (g[k][0] != 0.0 && g[k][1] != 0.0) {
      two_product(-g[k][0], g[k][1], terms[n], terms[n + 1]);
      n += 2;
    }
  }
  return exact_sum_sign(terms, n);
}

int orient_xy(const Point& p, const Point& q, const Point& r) {
  return orient2d(p.x(), p.y(), q.x(), q.y(), r.x(), r.y());
}
int orient_yz(const Point& p, const Point& q, const Point& r) {
  return orient2d(p.y(), p.z(), q.y(), q.z(), r.y(), r.z());
}
int orient_xz(const Point& p, const Point& q, const Point& r) {
  return orient2d(p.x(), p.z(), q.x(), q.z(), r.x(), r.z());
}

/// Exact collinearity test (coincident points are collinear): the three components of
/// (q - p) x (r - p) are the three projected orientations.
bool collinear(const Point& p, const Point& q, const Point& r) {
  return orient_xy(p, q, r) == 0 && orient_yz(p, q, r) == 0 && orient_xz(p, q, r) == 0;
}

/// 2D orientation of three points inside a plane that holds every point of the current test:
/// the first coordinate projection in which (p, q, r) is not degenerate. For points of one plane
/// that projection is the same for every non-collinear triple, so all answers agree.
int plane_orient(const Point& p, const Point& q, const Point& r) {
  if (const int o = orient_xy(p, q, r); o != 0) return o;
  if (const int o = orient_yz(p, q, r); o != 0) return o;
  return orient_xz(p, q, r);
}

/// For coplanar p, q, r, s with p, q, r not collinear: +1 if s is on the same side of line pq
/// as r, -1 on the other side, 0 on the line.
int plane_side(const Point& p, const Point& q, const Point& r, const Point& s) {
  if (const int o = orient_xy(p, q, r); o != 0) return o * orient_xy(p, q, s);
  if (const int o = orient_yz(p, q, r); o != 0) return o * orient_yz(p, q, s);
  return orient_xz(p, q, r) * orient_xz(p, q, s);
}

/// q lies on the closed segment [p, r]; the three points must be collinear.
bool between(const Point& p, const Point& q, const Point& r) {
  for (int k = 0; k < 3; ++k) {
    if (q[k] < std::min(p[k], r[k]) || q[k] > std::max(p[k], r[k])) return false;
  }
  return true;
}

/// q lies on the open segment (p, r); the three points must be collinear.
bool strictly_between(const Point& p, const Point& q, const Point& r) {
  return between(p, q, r) && q != p && q != r;
}

/// The closed segment covered by three collinear points.
std::pair<Point, Point> collinear_hull(const Point& a, const Point& b, const Point& c) {
  if (between(a, b, c)) return {a, c};
  if (between(b, c, a)) return {b, a};
  return {b, c};
}

/// Closed segments [p, q] and [r, s] whose four end points are coplanar (collinear or coincident
/// end points allowed).
bool coplanar_segments_meet(const Point& p, const Point& q, const Point& r, const Point& s) {
  const int d1 = plane_orient(r, s, p);
  const int d2 = plane_orient(r, s, q);
  const int d3 = plane_orient(p, q, r);
  const int d4 = plane_orient(p, q, s);
  if (d1 * d2 < 0 && d3 * d4 < 0) return true;
  if (d1 == 0 && between(r, p, s)) return true;
  if (d2 == 0 && between(r, q, s)) return true;
  if (d3 == 0 && between(p, r, q)) return true;
  if (d4 == 0 && between(p, s, q)) return true;
  return false;
}

/// Closed segments in space, either possibly reduced to a point.
bool segments_meet(const Point& p, const Point& q, const Point& r, const Point& s) {
  if (orient(p, q, r, s) != CGAL::COPLANAR) return false;
  return coplanar_segments_meet(p, q, r, s);
}

/// Point p in the closed non-degenerate triangle (a, b, c), all four coplanar.
bool coplanar_point_in_triangle(const Point& p, const Point& a, const Point& b, const Point& c) {
  return same_side_or_on(plane_orient(a, b, p), plane_orient(b, c, p), plane_orient(c, a, p));
}

/// Closed segment [p, q] against the closed non-degenerate triangle (a, b, c), given the
/// orientations o1, o2 of p and q with respect to the triangle's plane.
bool segment_meets_proper_triangle(const Point& p, const Point& q, const Point& a, const Point& b,
                                   const Point& c, CGAL::Orientation o1, CGAL::Orientation o2) {
  if (o1 == o2 && o1 != CGAL::COPLANAR) return false;
  if (o1 == CGAL::COPLANAR && o2 == CGAL::COPLANAR) {
    return coplanar_point_in_triangle(p, a, b, c) || coplanar_point_in_triangle(q, a, b, c) ||
           coplanar_segments_meet(p, q, a, b) || coplanar_segments_meet(p, q, b, c) ||
           coplanar_segments_meet(p, q, c, a);
  }
  // The line pq crosses the plane once, at a point of [p, q]: is that point in the triangle?
  return same_side_or_on(sign_of(orient(p, q, a, b)), sign_of(orient(p, q, b, c)),
                         sign_of(orient(p, q, c, a)));
}

bool segment_meets_proper_triangle(const Point& p, const Point& q, const Point& a, const Point& b,
                                   const Point& c) {
  return segment_meets_proper_triangle(p, q, a, b, c, orient(a, b, c, p), orient(a, b, c, q));
}

/// Closed segment against closed triangle, either possibly degenerate.
bool segment_meets_triangle(const Point& p, const Point& q, const Point& a, const Point& b,
                            const Point& c) {
  if (collinear(a, b, c)) {
    const auto [r, s] = collinear_hull(a, b, c);
    return segments_meet(p, q, r, s);
  }
  return segment_meets_proper_triangle(p, q, a, b, c);
}

/// Closed non-degenerate coplanar triangles.
bool coplanar_triangles_meet(const Point (&a)[3], const Point (&b)[3]) {
  // Either the boundaries cross, or one triangle holds the other.
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (coplanar_segments_meet(a[i], a[(i + 1) % 3], b[j], b[(j + 1) % 3])) return true;
    }
  }
  return coplanar_point_in_triangle(a[0], b[0], b[1], b[2]) ||
         coplanar_point_in_triangle(b[0], a[0], a[1], a[2]);
}

/// True iff all three orientations are the same non-zero sign.
bool strictly_one_side(CGAL::Orientation o0, CGAL::Orientation o1, CGAL::Orientation o2) {
  return o0 == o1 && o1 == o2 && o0 != CGAL::COPLANAR;
}

/// Closed triangles with no vertex in common, either possibly degenerate.
bool disjoint_vertices_intersect(const Point (&a)[3], const Point (&b)[3]) {
  const bool deg_a = collinear(a[0], a[1], a[2]);
  const bool deg_b = collinear(b[0], b[1], b[2]);
  if (!deg_a && !deg_b) {
    const auto ob0 = orient(a[0], a[1], a[2], b[0]);
    const auto ob1 = orient(a[0], a[1], a[2], b[1]);
    const auto ob2 = orient(a[0], a[1], a[2], b[2]);
    if (strictly_one_side(ob0, ob1, ob2)) return false;
    if (ob0 == CGAL::COPLANAR && ob1 == CGAL::COPLANAR && ob2 == CGAL::COPLANAR) {
      return coplanar_triangles_meet(a, b);
    }
    if (strictly_one_side(orient(b[0], b[1], b[2], a[0]), orient(b[0], b[1], b[2], a[1]),
                          orient(b[0], b[1], b[2], a[2]))) {
      return false;
    }
    return CGAL::do_intersect(K::Triangle_3(a[0], a[1], a[2]), K::Triangle_3(b[0], b[1], b[2]));
  }
  if (deg_a) {
    const auto [p, q] = collinear_hull(a[0], a[1], a[2]);
    return segment_meets_triangle(p, q, b[0], b[1], b[2]);
  }
  const auto [p, q] = collinear_hull(b[0], b[1], b[2]);
  return segment_meets_proper_triangle(p, q, a[0], a[1], a[2]);
}

/// For w != v: does the segment [v, w] meet the closed triangle (v, b1, b2) (possibly degenerate)
/// anywhere but at v? Equivalently: is the direction w - v in the tangent cone of it at v?
bool ray_enters(const Point& v, const Point& w, const Point& b1, const Point& b2) {
  if (!collinear(v, b1, b2)) {
    if (orient(v, b1, b2, w) != CGAL::COPLANAR) return false;
    return plane_side(v, b1, b2, w) >= 0 && plane_side(v, b2, b1, w) >= 0;
  }
  for (const Point* b : {&b1, &b2}) {
    if (*b != v && collinear(v, w, *b) && !strictly_between(w, v, *b)) {
      return true;
    }
  }
  return false;
}

/// Triangles (v, a1, a2) and (v, b1, b2) sharing exactly the vertex v: a common point besides v?
/// Both are convex and hold v, so this asks whether their tangent cones at v overlap.
bool shared_vertex_intersect(const Point& v, const Point& a1, const Point& a2, const Point& b1,
                             const Point& b2) {
  if (collinear(v, a1, a2)) {
    // The cone of a degenerate triangle is the union of the rays towards its other corners.
    return (a1 != v && ray_enters(v, a1, b1, b2)) || (a2 != v && ray_enters(v, a2, b1, b2));
  }
  if (collinear(v, b1, b2)) {
    return (b1 != v && ray_enters(v, b1, a1, a2)) || (b2 != v && ray_enters(v, b2, a1, a2));
  }
  const CGAL::Orientation oa1 = orient(v, b1, b2, a1);
  const CGAL::Orientation oa2 = orient(v, b1, b2, a2);
  if (oa1 == oa2 && oa1 != CGAL::COPLANAR) return false;  // a touches b's plane only at v
  const CGAL::Orientation ob1 = orient(v, a1, a2, b1);
  const CGAL::Orientation ob2 = orient(v, a1, a2, b2);
  if (ob1 == ob2 && ob1 != CGAL::COPLANAR) return false;
  // Walking from v into the common part, one leaves it at a point of a far edge (an edge at v
  // ends at a far vertex, or is left where it crosses the other far edge): that far edge then
  // meets the other triangle.
  return segment_meets_proper_triangle(a1, a2, v, b1, b2, oa1, oa2) ||
         segment_meets_proper_triangle(b1, b2, v, a1, a2, ob1, ob2);
}

/// Triangles (u, w, a) and (u, w, b) sharing exactly the edge uw: overlap beyond [u, w]?
bool shared_edge_intersect(const Point& u, const Point& w, const Point& a, const Point& b) {
  if (u == w) return shared_vertex_intersect(u, w, a, w, b);  // the shared hull is one point
  if (collinear(u, w, a)) {
    if (between(u, a, w)) return false;  // the triangle is the shared edge itself
    // Its part outside the edge is (e, a] for the end e of the edge nearest to a.
    const bool past_w = strictly_between(u, w, a);
    return past_w ? ray_enters(w, a, u, b) : ray_enters(u, a, w, b);
  }
  if (collinear(u, w, b)) {
    if (between(u, b, w)) return false;
    const bool past_w = strictly_between(u, w, b);
    return past_w ? ray_enters(w, b, u, a) : ray_enters(u, b, w, a);
  }
  return orient(u, w, a, b) == CGAL::COPLANAR && plane_side(u, w, a, b) > 0;
}

/// The entries of `t` with one occurrence of `v` removed.
std::array<Index, 2> others(const Tri& t, Index v) {
  if (t[0] == v) return {t[1], t[2]};
  if (t[1] == v) return {t[0], t[2]};
  return {t[0], t[1]};
}

int distinct_count(const Tri& t) {
  return 1 + static_cast<int>(t[1] != t[0]) + static_cast<int>(t[2] != t[0] && t[2] != t[1]);
}

bool contains(const Tri& t, Index v) {
  return t[0] == v || t[1] == v || t[2] == v;
}

// ---- floating-point separation filter ---------------------------------------------------------
// Most pairs the callers test are neighbours whose far corners lie clearly on one side of the
// other triangle's plane. The orientations below are evaluated in plain doubles with an error
// bound far above the rounding error of this evaluation (about 8e-16 times the same sum of
// absolute products), so a sign they report is the exact one; otherwise they report 0 and the
// exact predicates decide. A pair is only ever cleared where the exact test answers "no
// intersection" as well, so the answers do not change.

/// The sign of the orientation of (p, q, r, s) if the double evaluation decides it, else 0. The
/// convention is fixed for a given (p, q, r): only signs for the same three points are compared.
int certain_orientation(const Vec3& p, const Vec3& q, const Vec3& r, const Vec3& s) {
  const double adx = p.x() - s.x(), ady = p.y() - s.y(), adz = p.z() - s.z();
  const double bdx = q.x() - s.x(), bdy = q.y() - s.y(), bdz = q.z() - s.z();
  const double cdx = r.x() - s.x(), cdy = r.y() - s.y(), cdz = r.z() - s.z();
  const double bc = bdy * cdz - bdz * cdy;
  const double ca = cdy * adz - cdz * ady;
  const double ab = ady * bdz - adz * bdy;
  const double det = adx * bc + bdx * ca + cdx * ab;
  const double sum = std::abs(adx) * (std::abs(bdy * cdz) + std::abs(bdz * cdy)) +
                     std::abs(bdx) * (std::abs(cdy * adz) + std::abs(cdz * ady)) +
                     std::abs(cdx) * (std::abs(ady * bdz) + std::abs(adz * bdy));
  if (!(sum > 1e-280) || !std::isfinite(sum)) return 0;
  const double bound = 1e-12 * sum;
  if (det > bound) return 1;
  if (det < -bound) return -1;
  return 0;
}

/// True if every point in `pts` is certainly strictly on one side of the plane (a, b, c): the
/// triangle (a, b, c) is then proper and meets their hull nowhere.
template <std::size_t N>
bool certainly_one_side(const Vec3& a, const Vec3& b, const Vec3& c, const std::array<const Vec3*, N>& pts) {
  const int s0 = certain_orientation(a, b, c, *pts[0]);
  if (s0 == 0) return false;
  for (std::size_t k = 1; k < N; ++k) {
    if (certain_orientation(a, b, c, *pts[k]) != s0) return false;
  }
  return true;
}

/// Coordinates of a point in the coordinate plane that drops axis `drop`.
struct Flat {
  double x;
  double y;
};
Flat flatten(const Vec3& p, int drop) {
  return drop == 0 ? Flat{p.y(), p.z()} : drop == 1 ? Flat{p.z(), p.x()} : Flat{p.x(), p.y()};
}

/// The sign of the 2D orientation of (p, q, r) if the double evaluation decides it, else 0.
int certain_orientation(const Flat& p, const Flat& q, const Flat& r) {
  const double ux = q.x - p.x, uy = q.y - p.y;
  const double vx = r.x - p.x, vy = r.y - p.y;
  const double l = ux * vy;
  const double m = uy * vx;
  const double sum = std::abs(l) + std::abs(m);
  if (!(sum > 1e-280) || !std::isfinite(sum)) return 0;
  const double det = l - m;
  const double bound = 1e-12 * sum;
  if (det > bound) return 1;
  if (det < -bound) return -1;
  return 0;
}

/// The axis to drop when projecting triangle (a, b, c): the largest component of its normal.
int projection_axis(const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a).cwiseAbs();
  return n.x() >= n.y() && n.x() >= n.z() ? 0 : (n.y() >= n.z() ? 1 : 2);
}

/// True if the line through p and q, in the projection, certainly has `r` strictly on one side and
/// every point of `far` strictly on the other. Then the projections of a triangle with edge pq and
/// corner r and of the hull of `far` (with p or q added, or the other end of a shared edge) meet
/// only on the line, where the first triangle projects one to one: the triangles themselves meet
/// only at what they share on it.
template <std::size_t N>
bool line_separates(const Flat& p, const Flat& q, const Flat& r, const std::array<Flat, N>& far) {
  const int s = certain_orientation(p, q, r);
  if (s == 0) return false;
  for (const Flat& f : far) {
    if (certain_orientation(p, q, f) != -s) return false;
  }
  return true;
}

/// triangles_intersect without argument checks; `pos(v)` gives the position of vertex v.
template <class Pos>
bool intersect_with(const Tri& ta, const Tri& tb, const Pos& pos) {
  Index shared[3];
  int ns = 0;
  for (int k = 0; k < 3; ++k) {
    const Index v = ta[k];
    bool seen = false;
    for (int m = 0; m < k; ++m) seen = seen || ta[m] == v;
    if (!seen && contains(tb, v)) shared[ns++] = v;
  }
  if (ns == 0) {
    // Disjoint if one triangle lies strictly on one side of the other's plane.
    const Vec3 &a0 = pos(ta[0]), &a1 = pos(ta[1]), &a2 = pos(ta[2]);
    const Vec3 &b0 = pos(tb[0]), &b1 = pos(tb[1]), &b2 = pos(tb[2]);
    if (certainly_one_side(a0, a1, a2, std::array<const Vec3*, 3>{&b0, &b1, &b2}) ||
        certainly_one_side(b0, b1, b2, std::array<const Vec3*, 3>{&a0, &a1, &a2})) {
      return false;
    }
    // Or if, in a projection, a line through an edge of one separates the two (flat sheets).
    {
      const int drop = projection_axis(a0, a1, a2);
      const std::array<Flat, 3> fa{flatten(a0, drop), flatten(a1, drop), flatten(a2, drop)};
      const std::array<Flat, 3> fb{flatten(b0, drop), flatten(b1, drop), flatten(b2, drop)};
      for (int k = 0; k < 3; ++k) {
        if (line_separates(fa[k], fa[(k + 1) % 3], fa[(k + 2) % 3], fb) ||
            line_separates(fb[k], fb[(k + 1) % 3], fb[(k + 2) % 3], fa)) {
          return false;
        }
      }
    }
    const Point a[3] = {to_point(pos(ta[0])), to_point(pos(ta[1])), to_point(pos(ta[2]))};
    const Point b[3] = {to_point(pos(tb[0])), to_point(pos(tb[1])), to_point(pos(tb[2]))};
    return disjoint_vertices_intersect(a, b);
  }
  if (ns == 3) return true;
  if (ns == distinct_count(ta) || ns == distinct_count(tb)) return false;
  if (ns == 1) {
    const auto ra = others(ta, shared[0]);
    const auto rb = others(tb, shared[0]);
    // Only the shared vertex in common if the far corners of one triangle lie strictly on one
    // side of the other's plane.
    const Vec3& v = pos(shared[0]);
    const Vec3 &a1 = pos(ra[0]), &a2 = pos(ra[1]), &b1 = pos(rb[0]), &b2 = pos(rb[1]);
    if (certainly_one_side(v, b1, b2, std::array<const Vec3*, 2>{&a1, &a2}) ||
        certainly_one_side(v, a1, a2, std::array<const Vec3*, 2>{&b1, &b2})) {
      return false;
    }
    // Or if, in a projection, the line of an edge at v separates the far corners.
    {
      const int drop = projection_axis(v, a1, a2);
      const Flat fv = flatten(v, drop);
      const Flat fa1 = flatten(a1, drop), fa2 = flatten(a2, drop);
      const Flat fb1 = flatten(b1, drop), fb2 = flatten(b2, drop);
      const std::array<Flat, 2> fa{fa1, fa2};
      const std::array<Flat, 2> fb{fb1, fb2};
      if (line_separates(fv, fa1, fa2, fb) || line_separates(fv, fa2, fa1, fb) ||
          line_separates(fv, fb1, fb2, fa) || line_separates(fv, fb2, fb1, fa)) {
        return false;
      }
    }
    return shared_vertex_intersect(to_point(pos(shared[0])), to_point(pos(ra[0])),
                                   to_point(pos(ra[1])), to_point(pos(rb[0])),
                                   to_point(pos(rb[1])));
  }
  // Two shared, and each triangle has a third distinct vertex.
  const auto third = [&shared](const Tri& t) {
    for (const Index v : t) {
      if (v != shared[0] && v != shared[1]) return v;
    }
    return t[0];
  };
  // Triangles on a common edge overlap beyond it only if they are coplanar.
  const Vec3& u = pos(shared[0]);
  const Vec3& w = pos(shared[1]);
  const Vec3& a = pos(third(ta));
  const Vec3& b = pos(third(tb));
  if (certain_orientation(u, w, a, b) != 0) return false;
  // Coplanar or nearly: apart beyond the edge if the third corners lie on opposite sides of it.
  {
    const int drop = projection_axis(u, w, a);
    if (line_separates(flatten(u, drop), flatten(w, drop), flatten(a, drop), std::array<Flat, 1>{flatten(b, drop)})) {
      return false;
    }
  }
  return shared_edge_intersect(to_point(pos(shared[0])), to_point(pos(shared[1])),
                               to_point(pos(third(ta))), to_point(pos(third(tb))));
}

bool intersect_unchecked(const Tri& ta, const Tri& tb, std::span<const Vec3> pos) {
  return intersect_with(ta, tb, [pos](Index v) -> const Vec3& { return pos[v]; });
}

void check_triangle(const Tri& t, std::span<const Vec3> pos) {
  for (const Index v : t) {
    PLATEAU_ASSERT(v >= 0 && static_cast<std::size_t>(v) < pos.size(),
                   "triangle vertex index " + std::to_string(v) + " out of range");
    PLATEAU_ASSERT(pos[v].allFinite(), "vertex " + std::to_string(v) + " is not finite");
  }
}

/// Finds the intersecting pairs among the triangles `cand` (ascending triangle ids). If `query`
/// is non-empty (one flag per candidate) only pairs with a flagged member are considered.
std::vector<Pair> search_pairs(std::span<const Vec3> pos, std::span<const Tri> tris,
                               const std::vector<Index>& cand,
                               const std::vector<std::uint8_t>& query, int max_pairs) {
  const std::size_t n = cand.size();
  std::vector<spatial::Box> boxes(n);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t i) {
    const Tri& t = tris[cand[i]];
    boxes[i] = spatial::triangle_box(pos[t[0]], pos[t[1]], pos[t[2]]);
  });
  const spatial::BoxGrid grid(boxes);

  tbb::enumerable_thread_specific<std::vector<Pair>> found_local;
  std::atomic<int> found_count{0};
  const bool limited = max_pairs > 0;
  const auto done = [&] {
    return limited && found_count.load(std::memory_order_relaxed) >= max_pairs;
  };
  const auto consider = [&](Index i, Index j, std::vector<Pair>& out) {
    if (!query.empty() && !query[i] && !query[j]) return;
    const Index ti = cand[i];
    const Index tj = cand[j];
    if (intersect_unchecked(tris[ti], tris[tj], pos)) {
      out.emplace_back(std::min(ti, tj), std::max(ti, tj));
      if (limited) found_count.fetch_add(1, std::memory_order_relaxed);
    }
  };

  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, grid.cell_count(), 16),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      if (done()) return;
                      auto& out = found_local.local();
                      for (std::size_t c = r.begin(); c != r.end(); ++c) {
                        const auto items = grid.cell(c);
                        for (std::size_t s = 0; s < items.size(); ++s) {
                          const spatial::Box& bs = boxes[items[s]];
                          for (std::size_t t = s + 1; t < items.size(); ++t) {
                            const spatial::Box& bt = boxes[items[t]];
                            if (!spatial::boxes_overlap(bs, bt) || !grid.owns_pair(c, bs, bt)) {
                              continue;
                            }
                            consider(items[s], items[t], out);
                          }
                        }
                        if (done()) return;
                      }
                    });

  // Boxes too large for the grid are paired with every other box directly.
  const auto large = grid.large();
  tbb::parallel_for(std::size_t{0}, large.size(), [&](std::size_t l) {
    if (done()) return;
    auto& out = found_local.local();
    const Index i = large[l];
    for (std::size_t j = 0; j < n; ++j) {
      const auto jj = static_cast<Index>(j);
      if (jj == i || (grid.is_large(jj) && jj < i)) continue;
      if (!spatial::boxes_overlap(boxes[i], boxes[j])) continue;
      consider(i, jj, out);
      if ((j & 1023) == 0 && done()) return;
    }
  });

  std::vector<Pair> result;
  for (const auto& part : found_local) result.insert(result.end(), part.begin(), part.end());
  std::sort(result.begin(), result.end());
  result.erase(std::unique(result.begin(), result.end()), result.end());
  if (limited && result.size() > static_cast<std::size_t>(max_pairs)) {
    result.resize(static_cast<std::size_t>(max_pairs));
  }
  return result;
}

void check_mesh(std::span<const Vec3> pos, std::span<const Tri> tris,
                std::span<const std::uint8_t> alive) {
  PLATEAU_ASSERT(alive.empty() || alive.size() == tris.size(),
                 "alive flags must be empty or one per triangle");
  for (const Tri& t : tris) {
    for (const Index v : t) {
      PLATEAU_ASSERT(v >= 0 && static_cast<std::size_t>(v) < pos.size(),
                     "triangle vertex index " + std::to_string(v) + " out of range");
    }
  }
}

bool is_alive(std::span<const std::uint8_t> alive, std::size_t t) {
  return alive.empty() || alive[t] != 0;
}

}  // namespace

bool triangles_intersect(const Tri& a, const Tri& b, std::span<const Vec3> pos) {
  check_triangle(a, pos);
  check_triangle(b, pos);
  return intersect_unchecked(a, b, pos);
}

bool triangles_intersect(const Tri& a, const std::array<Vec3, 3>& pa, const Tri& b,
                         const std::array<Vec3, 3>& pb) {
  for (int k = 0; k < 3; ++k) {
    PLATEAU_ASSERT(pa[k].allFinite(), "vertex " + std::to_string(a[k]) + " is not finite");
    PLATEAU_ASSERT(pb[k].allFinite(), "vertex " + std::to_string(b[k]) + " is not finite");
  }
  // Each corner's position by its key: a's own corners first, then b's.
  const auto pos = [&](Index v) -> const Vec3& {
    for (int k = 0; k < 3; ++k) {
      if (a[k] == v) return pa[k];
    }
    for (int k = 0; k < 2; ++k) {
      if (b[k] == v) return pb[k];
    }
    return pb[2];
  };
  return intersect_with(a, b, pos);
}

bool segment_intersects_triangle(const Vec3& p, const Vec3& q, const Vec3& a, const Vec3& b,
                                 const Vec3& c) {
  PLATEAU_ASSERT(p.allFinite() && q.allFinite() && a.allFinite() && b.allFinite() && c.allFinite(),
                 "segment_intersects_triangle: non-finite coordinate");
  return segment_meets_triangle(to_point(p), to_point(q), to_point(a), to_point(b), to_point(c));
}

std::vector<std::pair<Index, Index>> find_intersecting_pairs(std::span<const Vec3> pos,
                                                             std::span<const Tri> tris,
                                                             std::span<const std::uint8_t> alive,
                                                             IntersectionOptions opt) {
  check_mesh(pos, tris, alive);
  std::vector<Index> cand;
  cand.reserve(tris.size());
  for (std::size_t t = 0; t < tris.size(); ++t) {
    if (is_alive(alive, t)) cand.push_back(static_cast<Index>(t));
  }
  return search_pairs(pos, tris, cand, {}, opt.max_pairs);
}

std::vector<std::pair<Index, Index>> find_intersections_with(std::span<const Vec3> pos,
                                                             std::span<const Tri> tris,
                                                             std::span<const std::uint8_t> alive,
                                                             std::span<const Index> query) {
  check_mesh(pos, tris, alive);
  std::vector<std::uint8_t> in_query(tris.size(), 0);
  spatial::Box reach;
  bool any = false;
  for (const Index q : query) {
    PLATEAU_ASSERT(q >= 0 && static_cast<std::size_t>(q) < tris.size(),
                   "query triangle " + std::to_string(q) + " out of range");
    if (!is_alive(alive, static_cast<std::size_t>(q)) || in_query[q]) continue;
    in_query[q] = 1;
    const Tri& t = tris[q];
    const spatial::Box b = spatial::triangle_box(pos[t[0]], pos[t[1]], pos[t[2]]);
    reach.lo = any ? reach.lo.cwiseMin(b.lo) : b.lo;
    reach.hi = any ? reach.hi.cwiseMax(b.hi) : b.hi;
    any = true;
  }
  if (!any) return {};
  // Only triangles whose box meets the box around all query triangles can take part.
  std::vector<Index> cand;
  std::vector<std::uint8_t> flags;
  for (std::size_t t = 0; t < tris.size(); ++t) {
    if (!is_alive(alive, t)) continue;
    const Tri& tri = tris[t];
    if (!in_query[t] && !spatial::boxes_overlap(
                            reach, spatial::triangle_box(pos[tri[0]], pos[tri[1]], pos[tri[2]]))) {
      continue;
    }
    cand.push_back(static_cast<Index>(t));
    flags.push_back(in_query[t]);
  }
  return search_pairs(pos, tris, cand, flags, 0);
}

}  // namespace plateau
