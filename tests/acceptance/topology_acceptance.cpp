// Acceptance runs of the shipped topology-change scenes through the command line, every step
// validated (exact no-crossing test included): merging, pinch-off, bursts and T1 rearrangements.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "acceptance/run_scene.hpp"
#include "plateau/generators.hpp"
#include "plateau/io.hpp"
#include "plateau/mesh.hpp"

namespace fs = std::filesystem;
using nlohmann::json;
using acceptance::run_scene;
using acceptance::stats_rows;
using namespace plateau;

namespace {

double point_triangle_distance(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  const Vec3 n = (b - a).cross(c - a);
  const double nn = n.squaredNorm();
  if (nn > 0) {
    const Vec3 q = p - ((p - a).dot(n) / nn) * n;
    if ((b - a).cross(q - a).dot(n) >= 0 && (c - b).cross(q - b).dot(n) >= 0 && (a - c).cross(q - c).dot(n) >= 0)
      return (p - q).norm();
  }
  double best = std::numeric_limits<double>::infinity();
  const Vec3* v[3] = {&a, &b, &c};
  for (int k = 0; k < 3; ++k) {
    const Vec3 e = *v[(k + 1) % 3] - *v[k];
    const double t = std::clamp((p - *v[k]).dot(e) / e.squaredNorm(), 0.0, 1.0);
    best = std::min(best, (*v[k] + t * e - p).norm());
  }
  return best;
}

FoamMesh load_frame(const fs::path& out, long step) {
  char name[64];
  std::snprintf(name, sizeof name, "frame_%05ld.ply", step);
  return FoamMesh::from_data(read_mesh(out / "frames" / name));
}

double mean_edge(const FoamMesh& m) {
  double sum = 0;
  int n = 0;
  for (FaceId f : m.faces()) {
    const Tri& t = m.tri(f);
    for (int k = 0; k < 3; ++k) sum += (m.position(VertexId(t[k])) - m.position(VertexId(t[(k + 1) % 3]))).norm();
    n += 3;
  }
  return sum / n;
}

}  // namespace

TEST(TopologyAcceptance, TwoBubblesMergeIntoTheStandardDoubleBubble) {
  const json s = run_scene("two_bubbles");
  EXPECT_GE(s["topology_events"]["merges"].get<int>(), 1);
  EXPECT_EQ(s["max_faces_per_edge"].get<int>(), 3);
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 1.5);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-4);
  const double v1 = s["region_volumes"]["1"].get<double>();
  const double v2 = s["region_volumes"]["2"].get<double>();
  const double standard = standard_double_bubble_area(v1, v2);
  EXPECT_NEAR(s["total_area"].get<double>(), standard, 2e-3 * standard);
}

TEST(TopologyAcceptance, BubbleFallingOntoAFilmFormsAWallThatPersists) {
  // Frames every step, to see when the bubble first touches the film.
  const json s = run_scene("bubble_on_film", "--set output.every=1");
  const fs::path out = acceptance::out_dir("bubble_on_film");
  const auto rows = stats_rows(out);
  ASSERT_GT(rows.size(), 10u);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-3);
  // The bubble is region 2, the film separates regions 0 (above) and 1 (below).
  const FoamMesh first = load_frame(out, 0);
  const double touch = 0.25 * mean_edge(first);
  long contact = -1;
  long wall = -1;
  for (const auto& row : rows) {
    const long step = static_cast<long>(row.at("step"));
    if (wall < 0 && row.at("triple_junction_edges") > 0) wall = step;
    if (contact >= 0) continue;
    const FoamMesh m = load_frame(out, step);
    double gap = std::numeric_limits<double>::infinity();
    std::vector<FaceId> film;
    for (FaceId f : m.faces()) {
      const FaceLabels l = m.labels(f);
      if (!l.touches(2)) film.push_back(f);
    }
    for (FaceId f : m.faces()) {
      if (!m.labels(f).touches(2)) continue;
      for (Index v : m.tri(f)) {
        for (FaceId g : film) {
          const Tri& t = m.tri(g);
          gap = std::min(gap, point_triangle_distance(m.position(VertexId(v)), m.position(VertexId(t[0])),
                                                      m.position(VertexId(t[1])), m.position(VertexId(t[2]))));
        }
      }
    }
    if (gap < touch) contact = step;
  }
  ASSERT_GE(contact, 0) << "the bubble never reached the film";
  ASSERT_GE(wall, 0) << "no wall formed";
  EXPECT_LE(wall - contact, 20);
  // Once formed, the wall stays.
  for (const auto& row : rows) {
    if (row.at("step") >= wall) {
      EXPECT_GT(row.at("triple_junction_edges"), 0) << "step " << row.at("step");
    }
  }
}

/// Ring separation (z extent of the constrained vertices) and mean ring radius of a rings_pinch
/// frame.
struct Rings {
  double separation = 0;
  double radius = 0;
};

Rings measure_rings(const FoamMesh& m) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  double r = 0;
  int n = 0;
  for (VertexId v : m.vertices()) {
    if (!m.constrained(v)) continue;
    const Vec3& p = m.position(v);
    lo = std::min(lo, p.z());
    hi = std::max(hi, p.z());
    r += std::hypot(p.x(), p.y());
    ++n;
  }
  return {hi - lo, n > 0 ? r / n : 0.0};
}

/// Connected pieces of film (faces joined through shared edges).
int film_pieces(const FoamMesh& m) {
  std::vector<int> piece(static_cast<std::size_t>(m.face_slots()), -1);
  int pieces = 0;
  for (FaceId f0 : m.faces()) {
    if (piece[static_cast<std::size_t>(f0.idx)] >= 0) continue;
    std::vector<Index> stack = {f0.idx};
    piece[static_cast<std::size_t>(f0.idx)] = pieces;
    while (!stack.empty()) {
      const Tri& t = m.tri(FaceId(stack.back()));
      stack.pop_back();
      for (int k = 0; k < 3; ++k) {
        for (FaceId g : m.edge_faces(VertexId(t[k]), VertexId(t[(k + 1) % 3]))) {
          if (piece[static_cast<std::size_t>(g.idx)] < 0) {
            piece[static_cast<std::size_t>(g.idx)] = pieces;
            stack.push_back(g.idx);
          }
        }
      }
    }
    ++pieces;
  }
  return pieces;
}

TEST(TopologyAcceptance, RingsPulledApartPinchIntoTwoDiscs) {
  // Frames every 10 steps: the first row counting a pinch dates it to within 10 steps (a ring
  // separation of 4e-4, against a window of 0.075 in separation).
  const json s = run_scene("rings_pinch", "--set output.every=10");
  const fs::path out = acceptance::out_dir("rings_pinch");
  const auto rows = stats_rows(out);
  long pinch = -1;
  for (const auto& row : rows) {
    if (row.at("pinches") > 0) {
      pinch = static_cast<long>(row.at("step"));
      break;
    }
  }
  ASSERT_GE(pinch, 0) << "the film never pinched";
  // The catenoid stops existing at separation / radius 1.3255; the neck must go soon after.
  const Rings at = measure_rings(load_frame(out, pinch / 10));
  const double ratio = at.separation / at.radius;
  EXPECT_GE(ratio, 1.25);
  EXPECT_LE(ratio, 1.40);
  // Afterwards: two flat discs spanning the rings.
  const FoamMesh last = load_frame(out, static_cast<long>(rows.size()) - 1);
  EXPECT_EQ(film_pieces(last), 2);
  const double r = measure_rings(last).radius;
  const double discs = 2 * std::numbers::pi * r * r;
  EXPECT_NEAR(s["total_area"].get<double>(), discs, 0.01 * discs);
}

TEST(TopologyAcceptance, SixBubblesSettleAgainAfterOneBursts) {
  const json s = run_scene("six_bubbles");
  EXPECT_EQ(s["topology_events"]["bursts"].get<int>(), 1);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-4);
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 1.5);
  // Kinetic energy decays after the burst.
  const auto rows = stats_rows(acceptance::out_dir("six_bubbles"));
  const json scene = json::parse(std::ifstream(acceptance::out_dir("six_bubbles") / "scene.json"));
  const double burst = scene["events"][0]["at_step"].get<double>();
  double after = 0;
  for (const auto& row : rows) {
    if (row.at("step") > burst && after == 0) after = row.at("kinetic_energy");
  }
  EXPECT_GT(after, 0);
  EXPECT_LT(rows.back().at("kinetic_energy"), 0.1 * after);
}

TEST(TopologyAcceptance, FoamBurstsOneBubbleAfterAnother) {
  const json s = run_scene("foam");
  const json scene = json::parse(std::ifstream(acceptance::out_dir("foam") / "scene.json"));
  EXPECT_EQ(s["topology_events"]["bursts"].get<std::size_t>(), scene["events"].size());
  EXPECT_GT(s["topology_events"]["t1"].get<int>(), 0);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-3);
}

TEST(TopologyAcceptance, SmallLatticeRearrangesIntoPlateausLaws) {
  // The shipped lattice scene at 3 × 3 × 3 cells and 300 steps, within the CI budget (the 5 × 5 × 5
  // run is documented in the README with its numbers). Borders are refined from step 150, as
  // shipped, so the chord bias of the measured angles is small; the limits are the 5 × 5 × 5
  // scene's own.
  const json s = run_scene("lattice", "--set mesh.cells=3 --steps 300");
  EXPECT_GT(s["topology_events"]["t1"].get<int>(), 0);
  EXPECT_EQ(s["max_faces_per_edge"].get<int>(), 3);
  EXPECT_LE(s["triple_angle_rms_deg"].get<double>(), 2.0);
  EXPECT_LE(s["quad_angle_rms_deg"].get<double>(), 3.0);
  EXPECT_LE(s["max_volume_drift"].get<double>(), 1e-3);
}
