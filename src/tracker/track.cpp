#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>
#include <string_view>

#include "plateau/edges.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "tracker/face_grid.hpp"
#include "tracker/remesh_ops.hpp"

namespace plateau {

TrackerReport& TrackerReport::operator+=(const TrackerReport& o) {
  splits += o.splits;
  collapses += o.collapses;
  flips += o.flips;
  smoothed += o.smoothed;
  refused += o.refused;
  merges += o.merges;
  pinches += o.pinches;
  bursts += o.bursts;
  t1 += o.t1;
  ms += o.ms;
  return *this;
}

double mean_edge_length(const FoamMesh& mesh) {
  const EdgeList edges = build_edges(mesh);
  if (edges.size() == 0) return 0;
  double sum = 0;
  for (const auto& e : edges.ends) sum += (mesh.position(VertexId(e[0])) - mesh.position(VertexId(e[1]))).norm();
  return sum / edges.size();
}

TrackerSettings resolve_tracker_settings(const TrackerSettings& s, const FoamMesh& mesh) {
  TrackerSettings r = s;
  if (!(r.edge_length > 0)) r.edge_length = mean_edge_length(mesh);
  if (!(r.merge_distance > 0)) r.merge_distance = 0.1 * r.edge_length;
  return r;
}

namespace {

using Clock = std::chrono::steady_clock;

struct Candidate {
  double key;
  Index a;
  Index b;
  bool operator<(const Candidate& o) const {
    return key < o.key || (key == o.key && (a < o.a || (a == o.a && b < o.b)));
  }
};

double edge_len(const FoamMesh& mesh, Index a, Index b) {
  return (mesh.position(VertexId(a)) - mesh.position(VertexId(b))).norm();
}

/// Largest angle of the faces of edge (a, b) that sits opposite the edge.
double max_opposite_angle(const FoamMesh& mesh, Index a, Index b, std::span<const Index> faces) {
  double worst = 0;
  for (Index f : faces) {
    const Index c = opposite_vertex(mesh.tri(FaceId(f)), a, b);
    const Vec3 u = mesh.position(VertexId(a)) - mesh.position(VertexId(c));
    const Vec3 w = mesh.position(VertexId(b)) - mesh.position(VertexId(c));
    worst = std::max(worst, std::atan2(u.cross(w).norm(), u.dot(w)));
  }
  return worst;
}

double min_fan_angle(const FoamMesh& mesh, Index v) {
  double worst = std::numbers::pi;
  for (Index f : mesh.vertex_faces(VertexId(v))) {
    const Tri& t = mesh.tri(FaceId(f));
    for (int k = 0; k < 3; ++k) {
      const Vec3 u = mesh.position(VertexId(t[(k + 1) % 3])) - mesh.position(VertexId(t[k]));
      const Vec3 w = mesh.position(VertexId(t[(k + 2) % 3])) - mesh.position(VertexId(t[k]));
      worst = std::min(worst, std::atan2(u.cross(w).norm(), u.dot(w)));
    }
  }
  return worst;
}

void count(std::string_view why, std::int64_t& done, std::int64_t& refused) {
  if (why.empty()) ++done;
  else ++refused;
}

}  // namespace

TrackerReport track(FoamMesh& mesh, const TrackerSettings& s) {
  const auto t0 = Clock::now();
  TrackerReport rep;
  if (!s.enabled) return rep;
  const double L = s.edge_length;
  const RewriteRules rules = rewrite_rules(s);
  FaceGrid grid(mesh, 2.0 * L);
  const double split_angle = s.split_angle_deg * std::numbers::pi / 180.0;

  // Splits: longest first.
  {
    const EdgeList edges = build_edges(mesh);
    std::vector<Candidate> cand;
    for (Index e = 0; e < edges.size(); ++e) {
      const auto [a, b] = edges.ends[e];
      const double len = edge_len(mesh, a, b);
      if (len > s.max_edge_ratio * L || max_opposite_angle(mesh, a, b, edges.faces_of(e)) > split_angle) {
        cand.push_back({-len, a, b});
      }
    }
    std::sort(cand.begin(), cand.end());
    for (const Candidate& c : cand) {
      if (!mesh.alive(VertexId(c.a)) || !mesh.alive(VertexId(c.b))) continue;
      count(split_edge(mesh, c.a, c.b, rules, &grid), rep.splits, rep.refused);
    }
  }
  // Collapses: shortest first.
  {
    const EdgeList edges = build_edges(mesh);
    std::vector<Candidate> cand;
    for (Index e = 0; e < edges.size(); ++e) {
      const auto [a, b] = edges.ends[e];
      const double len = edge_len(mesh, a, b);
      if (len < s.min_edge_ratio * L) cand.push_back({len, a, b});
    }
    std::sort(cand.begin(), cand.end());
    for (const Candidate& c : cand) {
      if (!mesh.alive(VertexId(c.a)) || !mesh.alive(VertexId(c.b))) continue;
      if (edge_len(mesh, c.a, c.b) >= s.min_edge_ratio * L) continue;
      count(collapse_edge(mesh, c.a, c.b, rules, &grid), rep.collapses, rep.refused);
    }
  }
  // Flips towards Delaunay (a refusal here is the common "already fine" case: not counted).
  if (s.flips) {
    const EdgeList edges = build_edges(mesh);
    for (Index e = 0; e < edges.size(); ++e) {
      if (edges.valence(e) != 2) continue;
      const auto [a, b] = edges.ends[e];
      if (!mesh.alive(VertexId(a)) || !mesh.alive(VertexId(b))) continue;
      if (flip_edge(mesh, a, b, rules, &grid).empty()) ++rep.flips;
    }
  }
  if (s.smoothing) {
    // Smooth only where the mesh needs it: vertices with a poorly shaped incident triangle.
    const double smooth_below = s.smoothing_angle_deg * std::numbers::pi / 180.0;
    for (Index v = 0; v < mesh.vertex_slots(); ++v) {
      if (!mesh.alive(VertexId(v)) || mesh.constrained(VertexId(v))) continue;
      if (min_fan_angle(mesh, v) >= smooth_below) continue;
      if (smooth_vertex(mesh, v, s.smoothing_weight, rules, &grid).empty()) ++rep.smoothed;
    }
  }
  mesh.compact();
  rep.ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  return rep;
}

}  // namespace plateau
