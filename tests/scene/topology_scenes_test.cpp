// The generators, scene files and events of the topology-change scenes: lattice, six bubbles,
// foam, two bubbles, bubble on a film, rings pulled apart, scripted and random bursts.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "plateau/edges.hpp"
#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "plateau/geometry.hpp"
#include "plateau/run.hpp"
#include "plateau/scene.hpp"
#include "temp_dir.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

Scene parse(const std::string& text, const std::vector<std::string>& sets = {}) {
  return parse_scene(text, "test.json", fs::temp_directory_path(), sets);
}

/// Labels used by the live faces, ascending.
std::set<Label> used_labels(const FoamMesh& mesh) {
  std::set<Label> out;
  for (FaceId f : mesh.faces()) {
    out.insert(mesh.labels(f).front);
    out.insert(mesh.labels(f).back);
  }
  return out;
}

/// Fills the region table as a scene build does (the generator's open regions open, every other
/// label closed at its measured volume) and checks every invariant, no-crossing included.
void mark_and_validate(GeneratedScene& g) {
  const std::vector<double> vol = region_volumes(g.mesh);
  for (Label l : used_labels(g.mesh)) {
    if (std::find(g.open_regions.begin(), g.open_regions.end(), l) != g.open_regions.end()) {
      g.mesh.regions().set_open(l);
    } else {
      g.mesh.regions().set_closed(l, vol[static_cast<std::size_t>(l)]);
    }
  }
  ValidateOptions vo;
  vo.check_intersections = true;
  EXPECT_NO_THROW(g.mesh.validate(vo));
}

int max_edge_valence(const FoamMesh& mesh) {
  const EdgeList edges = build_edges(mesh);
  int m = 0;
  for (Index e = 0; e < edges.size(); ++e) m = std::max(m, static_cast<int>(edges.valence(e)));
  return m;
}

// ---- generators ------------------------------------------------------------------------------

TEST(TopologyGenerators, LatticeHasK3UnitCubes) {
  GeneratedScene g = make_lattice(5, 4);
  mark_and_validate(g);
  EXPECT_EQ(g.mesh.num_vertices(), 5886);
  EXPECT_EQ(g.mesh.num_faces(), 14400);
  const std::set<Label> labels = used_labels(g.mesh);
  ASSERT_EQ(labels.size(), 126u);
  EXPECT_EQ(*labels.begin(), 0);
  EXPECT_EQ(*labels.rbegin(), 125);
  EXPECT_EQ(g.open_regions, std::vector<Label>{0});
  const std::vector<double> vol = region_volumes(g.mesh);
  for (Label l = 1; l <= 125; ++l) EXPECT_NEAR(vol[static_cast<std::size_t>(l)], 1.0, 1e-12) << l;
  // Cell edges inside the block carry four films (a T1 is due there).
  EXPECT_EQ(max_edge_valence(g.mesh), 4);
  for (VertexId v : g.mesh.vertices()) {
    EXPECT_FALSE(g.mesh.constrained(v));
    EXPECT_EQ(g.mesh.velocity(v), Vec3::Zero());
  }
  // Label 1 + x + k (y + k z): cell (1, 0, 0) of a 2-cell lattice lies at +x, cell (0, 0, 1) at +z.
  GeneratedScene small = make_lattice(2, 2, 8.0);
  mark_and_validate(small);
  const std::vector<double> sv = region_volumes(small.mesh);
  for (Label l = 1; l <= 8; ++l) EXPECT_NEAR(sv[static_cast<std::size_t>(l)], 8.0, 8e-12) << l;
  double x2 = 0, z5 = 0;
  int n2 = 0, n5 = 0;
  for (FaceId f : small.mesh.faces()) {
    const Vec3 c = (small.mesh.position(VertexId(small.mesh.tri(f)[0])) +
                    small.mesh.position(VertexId(small.mesh.tri(f)[1])) +
                    small.mesh.position(VertexId(small.mesh.tri(f)[2]))) /
                   3;
    if (small.mesh.labels(f).touches(2)) x2 += c.x(), ++n2;
    if (small.mesh.labels(f).touches(5)) z5 += c.z(), ++n5;
  }
  EXPECT_GT(x2 / n2, 0.5);
  EXPECT_GT(z5 / n5, 0.5);
  EXPECT_THROW(make_lattice(0, 4), InputError);
}

TEST(TopologyGenerators, SixBubblesMeetOnlyOnTripleBorders) {
  GeneratedScene g = make_six_bubbles(12);
  mark_and_validate(g);
  EXPECT_EQ(g.mesh.num_vertices(), 4117);
  EXPECT_EQ(g.mesh.num_faces(), 8496);
  EXPECT_EQ(used_labels(g.mesh), (std::set<Label>{0, 1, 2, 3, 4, 5, 6}));
  const std::vector<double> vol = region_volumes(g.mesh);
  for (Label l = 1; l <= 6; ++l) EXPECT_NEAR(vol[static_cast<std::size_t>(l)], 1.0, 1e-12) << l;
  // Staggered rows: no edge where four films meet.
  EXPECT_EQ(max_edge_valence(g.mesh), 3);
  // Each bubble touches the air, and the rows share walls: 1|4, 2|4, 2|5, 3|5, 3|6.
  std::set<std::pair<Label, Label>> walls;
  for (const InterfaceArea& ia : interface_areas(g.mesh)) walls.insert({ia.a, ia.b});
  for (Label l = 1; l <= 6; ++l) EXPECT_TRUE(walls.count({0, l})) << l;
  for (auto w : std::vector<std::pair<Label, Label>>{
           {1, 2}, {2, 3}, {4, 5}, {5, 6}, {1, 4}, {2, 4}, {2, 5}, {3, 5}, {3, 6}})
    EXPECT_TRUE(walls.count(w)) << w.first << "|" << w.second;
  EXPECT_FALSE(walls.count({1, 5}));
  GeneratedScene big = make_six_bubbles(4, 2.5);
  mark_and_validate(big);
  const std::vector<double> bv = region_volumes(big.mesh);
  for (Label l = 1; l <= 6; ++l) EXPECT_NEAR(bv[static_cast<std::size_t>(l)], 2.5, 2.5e-12) << l;
  EXPECT_THROW(make_six_bubbles(13), InputError);
}

TEST(TopologyGenerators, FoamGroupsAreSmallConnectedAndSeeded) {
  const int k = 5;
  const std::vector<Label> cells = foam_cell_labels(k, 1);
  ASSERT_EQ(cells.size(), 125u);
  EXPECT_EQ(cells, foam_cell_labels(k, 1));
  EXPECT_NE(cells, foam_cell_labels(k, 2));
  std::map<Label, std::vector<int>> groups;
  for (int c = 0; c < 125; ++c) groups[cells[static_cast<std::size_t>(c)]].push_back(c);
  const Label bubbles = static_cast<Label>(groups.size());
  EXPECT_GE(bubbles, 30);
  EXPECT_EQ(groups.begin()->first, 1);
  EXPECT_EQ(groups.rbegin()->first, bubbles);  // labels 1..N
  std::set<std::size_t> sizes;
  for (const auto& [label, members] : groups) {
    EXPECT_GE(members.size(), 1u);
    EXPECT_LE(members.size(), 4u);
    sizes.insert(members.size());
    // Face-connected: flood from the first cell through face neighbours of the same label.
    std::set<int> seen{members[0]};
    std::vector<int> todo{members[0]};
    while (!todo.empty()) {
      const int c = todo.back();
      todo.pop_back();
      const int x = c % k, y = (c / k) % k, z = c / (k * k);
      for (int d = 0; d < 6; ++d) {
        int a = x, b = y, e = z;
        (d < 2 ? a : d < 4 ? b : e) += (d % 2 == 0) ? -1 : 1;
        if (a < 0 || b < 0 || e < 0 || a >= k || b >= k || e >= k) continue;
        const int n = a + k * (b + k * e);
        if (cells[static_cast<std::size_t>(n)] == label && seen.insert(n).second) todo.push_back(n);
      }
    }
    EXPECT_EQ(seen.size(), members.size()) << "bubble " << label;
  }
  EXPECT_GE(sizes.size(), 3u);  // sizes really vary

  GeneratedScene g = make_foam(k, 4, 1);
  mark_and_validate(g);
  EXPECT_EQ(g.mesh.num_vertices(), 5223);
  EXPECT_EQ(static_cast<Label>(used_labels(g.mesh).size()), bubbles + 1);
  const std::vector<double> vol = region_volumes(g.mesh);
  for (const auto& [label, members] : groups) {
    EXPECT_NEAR(vol[static_cast<std::size_t>(label)], static_cast<double>(members.size()), 1e-12)
        << label;
  }
}

TEST(TopologyGenerators, TwoBubblesApproachEachOther) {
  GeneratedScene g = make_two_bubbles(6, 2.0, 0.5, 0.3);
  mark_and_validate(g);
  EXPECT_EQ(g.mesh.num_vertices(), 2 * (6 * 36 + 2));
  EXPECT_EQ(used_labels(g.mesh), (std::set<Label>{0, 1, 2}));
  const std::vector<double> vol = region_volumes(g.mesh);
  EXPECT_NEAR(vol[1], 2.0, 2e-12);
  EXPECT_NEAR(vol[2], 2.0, 2e-12);
  ASSERT_TRUE(g.analytic_area.has_value());
  EXPECT_NEAR(*g.analytic_area, equal_double_bubble_area(2.0), 1e-12);
  // Region 1 on the left moving right, region 2 on the right moving left; facing sides 0.5 apart.
  double max1 = -1e9, min2 = 1e9;
  std::vector<char> in1(static_cast<std::size_t>(g.mesh.vertex_slots()), 0);
  for (FaceId f : g.mesh.faces()) {
    if (!g.mesh.labels(f).touches(1)) continue;
    for (Index v : g.mesh.tri(f)) in1[static_cast<std::size_t>(v)] = 1;
  }
  for (VertexId v : g.mesh.vertices()) {
    const bool left = in1[static_cast<std::size_t>(v.idx)] != 0;
    const double x = g.mesh.position(v).x();
    if (left) {
      max1 = std::max(max1, x);
      EXPECT_EQ(g.mesh.velocity(v), Vec3(0.3, 0, 0));
    } else {
      min2 = std::min(min2, x);
      EXPECT_EQ(g.mesh.velocity(v), Vec3(-0.3, 0, 0));
    }
    EXPECT_FALSE(g.mesh.constrained(v));
  }
  EXPECT_NEAR(min2 - max1, 0.5, 1e-12);
  EXPECT_NEAR(max1, -0.25, 1e-12);
  EXPECT_EQ(make_two_bubbles(10).mesh.num_vertices(), 1204);
}

TEST(TopologyGenerators, BubbleAboveAFilmOnAWireSquare) {
  GeneratedScene g = make_bubble_on_film(10, 1.0, 0.3, 0.5, 1.5);
  mark_and_validate(g);
  EXPECT_EQ(g.mesh.num_vertices(), 31 * 31 + 6 * 100 + 2);
  EXPECT_EQ(g.open_regions, (std::vector<Label>{0, 1}));
  EXPECT_EQ(used_labels(g.mesh), (std::set<Label>{0, 1, 2}));
  EXPECT_NEAR(region_volumes(g.mesh)[2], 1.0, 1e-12);
  int wire = 0;
  double bubble_bottom = 1e9;
  for (VertexId v : g.mesh.vertices()) {
    const Vec3& x = g.mesh.position(v);
    const bool on_film = x.z() == 0.0;
    const bool border = on_film && (std::abs(x.x()) == 1.5 || std::abs(x.y()) == 1.5);
    EXPECT_EQ(g.mesh.constrained(v), border) << x.transpose();
    wire += border ? 1 : 0;
    if (on_film) {
      EXPECT_EQ(g.mesh.velocity(v), Vec3::Zero());
    } else {
      EXPECT_EQ(g.mesh.velocity(v), Vec3(0, 0, -0.5));
      bubble_bottom = std::min(bubble_bottom, x.z());
    }
  }
  EXPECT_EQ(wire, 4 * 30);
  EXPECT_NEAR(bubble_bottom, 0.3, 1e-12);
  // The film's normals point up into region 0.
  for (FaceId f : g.mesh.faces()) {
    if (g.mesh.labels(f).touches(1)) {
      EXPECT_EQ(g.mesh.labels(f), (FaceLabels{0, 1}));
      EXPECT_GT(face_unit_normal(g.mesh, f).z(), 0.99);
    }
  }
  EXPECT_THROW(make_bubble_on_film(10, 1.0, 0.3, 0.5, 0.4), InputError);
}

// ---- scene keys ------------------------------------------------------------------------------

TEST(TopologyScenes, GeneratorKeysAreParsedAndChecked) {
  const Scene s = parse(R"({"mesh": {"generator": "foam", "cells": 3, "seed": 9, "volume": 2}})");
  EXPECT_EQ(*s.mesh.cells, 3);
  EXPECT_EQ(*s.mesh.seed, 9u);
  EXPECT_EQ(*s.mesh.volume, 2.0);
  EXPECT_EQ(s.mesh.resolution, 4);
  const Scene t = parse(scene_to_json(s).dump());
  EXPECT_EQ(scene_to_json(s), scene_to_json(t));
  const Scene b = parse(
      R"({"mesh": {"generator": "bubble_on_film", "gap": 0.2, "speed": -1, "half_width": 2}})");
  EXPECT_EQ(*b.mesh.gap, 0.2);
  EXPECT_EQ(*b.mesh.speed, -1.0);
  EXPECT_EQ(*b.mesh.half_width, 2.0);
  EXPECT_EQ(scene_to_json(parse(scene_to_json(b).dump())), scene_to_json(b));
  auto error = [](const std::string& text) {
    try {
      parse(text);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string m = error(R"({"mesh": {"generator": "lattice", "seed": 3}})");
  EXPECT_NE(m.find("mesh.seed: unknown key"), std::string::npos) << m;
  m = error(R"({"mesh": {"generator": "six_bubbles", "resolution": 7}})");
  EXPECT_NE(m.find("mesh.resolution: must be even"), std::string::npos) << m;
  m = error(R"({"mesh": {"generator": "two_bubbles", "gap": 0}})");
  EXPECT_NE(m.find("mesh.gap: must be finite and > 0"), std::string::npos) << m;
  m = error(R"({"mesh": {"generator": "lattice", "cells": 41}})");
  EXPECT_NE(m.find("mesh.cells: must be at most 40"), std::string::npos) << m;
  m = error(
      R"({"mesh": {"generator": "foam"}, "events": [{"at_step": 1, "burst_random": {"count": 0}}]})");
  EXPECT_NE(m.find("events.0.burst_random.count: must be >= 1"), std::string::npos) << m;
  m = error(
      R"({"mesh": {"generator": "foam"}, "events": [{"at_step": 1, "burst_random": {"sead": 1}}]})");
  EXPECT_NE(m.find("events.0.burst_random.sead: unknown key"), std::string::npos) << m;
  m = error(
      R"({"mesh": {"generator": "foam"}, "events": [{"at_step": 1, "burst_region": 1, "burst_random": {}}]})");
  EXPECT_NE(m.find("events.0: expected exactly one of"), std::string::npos) << m;
}

TEST(TopologyScenes, BurstRandomEventsParseAndRoundTrip) {
  const Scene s = parse(R"({"mesh": {"generator": "six_bubbles", "resolution": 2},
    "events": [{"at_step": 4, "burst_random": {"seed": 12345678901, "count": 2}},
               {"at_step": 5, "burst_random": {}}]})");
  ASSERT_EQ(s.events.size(), 2u);
  EXPECT_EQ(s.events[0].kind, EventSpec::Kind::BurstRandom);
  EXPECT_EQ(s.events[0].seed, 12345678901u);
  EXPECT_EQ(s.events[0].count, 2);
  EXPECT_EQ(s.events[1].seed, 1u);
  EXPECT_EQ(s.events[1].count, 1);
  const Scene t = parse(scene_to_json(s).dump());
  EXPECT_EQ(scene_to_json(s), scene_to_json(t));
  EXPECT_EQ(t.events[0].seed, 12345678901u);
  EXPECT_NO_THROW(build_scene(s));
}

TEST(TopologyScenes, AnEventOnAMissingRegionIsAnInputError) {
  const std::string text = R"({"mesh": {"generator": "six_bubbles", "resolution": 2},
    "events": [{"at_step": 3, "burst_random": {}}, {"at_step": 4, "burst_region": 7},
               {"at_step": 5, "set_volume": {"region": 2, "scale": 2}}]})";
  try {
    build_scene(parse(text));
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("events.1.burst_region: region 7 does not exist"), std::string::npos) << m;
  }
  try {
    build_scene(parse(R"({"mesh": {"generator": "two_bubbles", "resolution": 2},
      "events": [{"at_step": 5, "set_volume": {"region": 3, "scale": 2}}]})"));
    FAIL() << "no InputError";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("events.0.set_volume.region: region 3 does not exist"), std::string::npos)
        << m;
  }
}

// ---- the shipped scenes ----------------------------------------------------------------------

TEST(TopologyScenes, EveryShippedSceneBuilds) {
  const std::map<std::string, std::pair<int, int>> expected = {
      // name → (closed regions, vertices)
      {"lattice", {125, 5886}},   {"six_bubbles", {6, 4117}},    {"foam", {54, 5223}},
      {"two_bubbles", {2, 1204}}, {"bubble_on_film", {1, 1563}}, {"rings_pinch", {0, 896}}};
  for (const auto& [name, counts] : expected) {
    SCOPED_TRACE(name);
    const Scene s = load_scene(name);
    EXPECT_EQ(s.name, name);
    EXPECT_TRUE(s.tracker.topology_changes);
    BuiltScene b = build_scene(s);
    ValidateOptions vo;
    vo.check_intersections = true;
    EXPECT_NO_THROW(b.mesh.validate(vo));
    EXPECT_EQ(static_cast<int>(b.mesh.regions().closed().size()), counts.first);
    EXPECT_EQ(b.mesh.num_vertices(), counts.second);
    const std::vector<double> vol = region_volumes(b.mesh);
    for (Label l : b.mesh.regions().closed()) EXPECT_GT(vol[static_cast<std::size_t>(l)], 0) << l;
  }
  // The foam bursts a bubble every 30 steps after it has settled.
  const Scene foam = load_scene("foam");
  ASSERT_GE(foam.events.size(), 10u);
  for (std::size_t i = 0; i < foam.events.size(); ++i) {
    EXPECT_EQ(foam.events[i].kind, EventSpec::Kind::BurstRandom);
    if (i > 0) {
      EXPECT_EQ(foam.events[i].at_step - foam.events[i - 1].at_step, 30);
    }
  }
  EXPECT_LT(foam.events.back().at_step, foam.steps);
  const Scene six = load_scene("six_bubbles");
  ASSERT_EQ(six.events.size(), 1u);
  EXPECT_EQ(six.events[0].kind, EventSpec::Kind::Burst);
  EXPECT_LT(six.events[0].at_step, six.steps);
  EXPECT_GT(load_scene("bubble_on_film").flow.gravity.z(), -10.0);
  EXPECT_LT(load_scene("bubble_on_film").flow.gravity.z(), 0.0);
  ASSERT_TRUE(build_scene(load_scene("two_bubbles")).analytic_area.has_value());
}

TEST(TopologyScenes, RingsPinchPullsTheRingsPastTheCriticalRatio) {
  const Scene s = load_scene("rings_pinch");
  const BuiltScene b = build_scene(s);
  EXPECT_FALSE(b.analytic_area.has_value());  // the catenoid's area no longer applies
  const double a = *s.mesh.a, half = *s.mesh.b;
  const double radius = a * std::cosh(half / a);
  EXPECT_NEAR(radius, 0.4989, 1e-4);
  // Exactly the ring vertices move, the top ring up and the bottom ring down, equally fast.
  int up = 0, down = 0;
  double speed = 0;
  for (VertexId v : b.mesh.vertices()) {
    const Vec3& x = b.mesh.position(v);
    const bool ring = std::abs(std::abs(x.z()) - half) < 1e-12;
    EXPECT_EQ(b.mesh.constrained(v), ring);
    if (!ring) {
      EXPECT_EQ(b.mesh.velocity(v), Vec3::Zero());
      continue;
    }
    const Vec3& u = b.mesh.velocity(v);
    EXPECT_EQ(u.x(), 0);
    EXPECT_EQ(u.y(), 0);
    EXPECT_EQ(u.z() > 0, x.z() > 0);
    speed = std::abs(u.z());
    (x.z() > 0 ? up : down) += 1;
  }
  EXPECT_EQ(up, s.mesh.resolution);
  EXPECT_EQ(down, s.mesh.resolution);
  // Quasi-static: the catenoid's limit ratio 1.3255 is reached after 2000 to 3000 steps, and the
  // run goes on long enough past it for the neck to pinch and the discs to settle (ratio > 1.37
  // at the end), while a pinch late enough to leave [1.25, 1.40] would still be seen.
  auto ratio_at = [&](double steps) { return (2 * half + 2 * speed * steps * s.flow.dt) / radius; };
  EXPECT_NEAR(ratio_at(0), 0.56 / radius, 1e-12);
  const double steps_to_limit = (1.3255 * radius - 2 * half) / (2 * speed * s.flow.dt);
  EXPECT_GE(steps_to_limit, 2000);
  EXPECT_LE(steps_to_limit, 3000);
  EXPECT_GT(ratio_at(static_cast<double>(s.steps)), 1.37);
}

// ---- bursting events -------------------------------------------------------------------------

TEST(TopologyEvents, BurstRandomIsDeterministicAndValid) {
  GeneratedScene g = make_six_bubbles(4);
  mark_and_validate(g);
  EXPECT_EQ(burstable_regions(g.mesh), (std::vector<Label>{1, 2, 3, 4, 5, 6}));
  FoamMesh a = g.mesh, b = g.mesh;
  const std::vector<Label> ra = burst_random_regions(a, 7, 40, 1);
  const std::vector<Label> rb = burst_random_regions(b, 7, 40, 1);
  ASSERT_EQ(ra.size(), 1u);
  EXPECT_EQ(ra, rb);
  EXPECT_TRUE(a.regions().is_dead(ra[0]));
  EXPECT_EQ(a.num_faces(), b.num_faces());
  ValidateOptions vo;
  vo.check_intersections = true;
  EXPECT_NO_THROW(a.validate(vo));
  // The survivors keep their volumes (up to rounding: volumes are summed about the bounding box).
  const std::vector<double> before = region_volumes(g.mesh), after = region_volumes(a);
  for (Label l : a.regions().closed())
    EXPECT_NEAR(after[static_cast<std::size_t>(l)], before[static_cast<std::size_t>(l)], 1e-13)
        << l;
  // The draw depends on the seed and the step: over a few of each, more than one bubble is chosen.
  std::set<Label> chosen;
  for (std::uint64_t seed = 1; seed <= 4; ++seed) {
    for (std::int64_t step = 0; step < 4; ++step) {
      FoamMesh c = g.mesh;
      chosen.insert(burst_random_regions(c, seed, step, 1).at(0));
    }
  }
  EXPECT_GE(chosen.size(), 3u);
  // count: several distinct bubbles, then none left.
  FoamMesh c = g.mesh;
  const std::vector<Label> three = burst_random_regions(c, 3, 9, 3);
  ASSERT_EQ(three.size(), 3u);
  EXPECT_EQ(std::set<Label>(three.begin(), three.end()).size(), 3u);
  EXPECT_NO_THROW(c.validate(vo));
  EXPECT_EQ(c.regions().closed().size(), 3u);
  const std::vector<Label> rest = burst_random_regions(c, 3, 10, 10);
  EXPECT_EQ(rest.size(), 3u);
  EXPECT_TRUE(c.regions().closed().empty());
  EXPECT_TRUE(burst_random_regions(c, 3, 11, 1).empty());
}

TEST(TopologyEvents, BurstRandomOnlyPicksBubblesTouchingTheAir) {
  // In a 3×3×3 lattice the centre cell (label 14) touches no air.
  GeneratedScene g = make_lattice(3, 1);
  mark_and_validate(g);
  const std::vector<Label> can = burstable_regions(g.mesh);
  EXPECT_EQ(can.size(), 26u);
  EXPECT_FALSE(std::binary_search(can.begin(), can.end(), 14));
  // One at a time: each pick is among the bubbles exposed at that moment; the centre becomes a
  // candidate once a neighbour has burst.
  FoamMesh m = g.mesh;
  for (std::int64_t step = 0; step < 26; ++step) {
    const std::vector<Label> exposed = burstable_regions(m);
    const std::vector<Label> burst = burst_random_regions(m, 5, step, 1);
    ASSERT_EQ(burst.size(), 1u);
    EXPECT_TRUE(std::binary_search(exposed.begin(), exposed.end(), burst[0])) << burst[0];
    EXPECT_TRUE(m.regions().is_dead(burst[0]));
    EXPECT_NO_THROW(m.validate());
  }
  EXPECT_EQ(m.regions().closed().size(), 1u);
}

/// Runs `text` for `steps` steps into a temporary directory; returns the log lines.
std::vector<std::string> run_logged(const std::string& text, std::int64_t steps,
                                    RunResult* result = nullptr) {
  testing::TempDir dir("plateau_topology_scenes");
  std::vector<std::string> lines;
  RunOptions opt;
  opt.out_dir = dir.path() / "out";
  opt.steps = steps;
  opt.log = [&lines](const std::string& l) { lines.push_back(l); };
  RunResult r = run(parse(text), opt);
  if (result) *result = r;
  return lines;
}

bool has_line(const std::vector<std::string>& lines, const std::string& part) {
  return std::any_of(lines.begin(), lines.end(),
                     [&](const std::string& l) { return l.find(part) != std::string::npos; });
}

TEST(TopologyEvents, TheDriverBurstsAndSkipsDeadOrEnclosedRegions) {
  // Region 2 bursts at step 1; the second burst of it and its volume change are skipped; the
  // random bursts name what they burst, the same in two runs.
  const std::string text = R"({"mesh": {"generator": "six_bubbles", "resolution": 2},
    "flow": {"dt": 0.01, "damping": 0.8},
    "events": [{"at_step": 1, "burst_region": 2}, {"at_step": 2, "burst_region": 2},
               {"at_step": 2, "set_volume": {"region": 2, "scale": 1.1}},
               {"at_step": 3, "burst_random": {"seed": 4, "count": 2}}],
    "check": {"validate_every_step": true, "intersections": true}})";
  RunResult r;
  const std::vector<std::string> lines = run_logged(text, 5, &r);
  ASSERT_EQ(r.status, RunStatus::Completed) << r.diagnosis;
  EXPECT_TRUE(has_line(lines, "events.0 at step 1: burst region 2"))
      << ::testing::PrintToString(lines);
  EXPECT_TRUE(
      has_line(lines, "events.1 at step 2: region 2 is no longer a closed region; event skipped"));
  EXPECT_TRUE(
      has_line(lines, "events.2 at step 2: region 2 is no longer a closed region; event skipped"));
  EXPECT_TRUE(has_line(lines, "events.3 at step 3: burst_random burst regions "));
  EXPECT_EQ(r.summary["topology_events"]["bursts"], 3);
  EXPECT_EQ(r.summary["closed_regions"].size(), 3u);
  EXPECT_EQ(r.summary["intersection_free"], true);
  RunResult again;
  EXPECT_EQ(run_logged(text, 5, &again), lines);
  EXPECT_EQ(again.summary["closed_regions"], r.summary["closed_regions"]);

  // The centre of a 3×3×3 lattice touches no air: its burst is skipped, not an error.
  RunResult enclosed;
  const std::vector<std::string> l2 =
      run_logged(R"({"mesh": {"generator": "lattice", "cells": 3, "resolution": 1},
    "events": [{"at_step": 0, "burst_region": 14}]})",
                 1, &enclosed);
  EXPECT_EQ(enclosed.status, RunStatus::Completed) << enclosed.diagnosis;
  EXPECT_TRUE(has_line(
      l2,
      "events.0 at step 0: region 14 touches no open region, so it cannot burst; event skipped"))
      << ::testing::PrintToString(l2);
  EXPECT_EQ(enclosed.summary["closed_regions"].size(), 27u);
}

}  // namespace
}  // namespace plateau
