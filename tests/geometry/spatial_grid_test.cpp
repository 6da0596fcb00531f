// The corner grid: every overlapping pair of boxes met exactly once, at every level of box size,
// and every overlap of a query box found, against a sweep over all boxes (the grid keeps boxes in
// floats rounded outwards, and is held to exactly the overlaps of those).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <utility>
#include <vector>

#include "geometry/spatial_grid.hpp"

namespace plateau {
namespace {

using Pairs = std::vector<std::pair<Index, Index>>;

/// The boxes rounded outwards to floats, back in doubles.
std::vector<spatial::Box> rounded(const std::vector<spatial::Box>& boxes) {
  std::vector<spatial::Box> out;
  for (const spatial::Box& b : boxes) out.push_back(spatial::FloatBox(b).box());
  return out;
}

/// Overlapping pairs (i < j) among the boxes `items`, by sorting on the lowest x.
Pairs sweep_pairs(const std::vector<spatial::Box>& boxes, std::vector<Index> items) {
  std::sort(items.begin(), items.end(), [&](Index a, Index b) { return boxes[a].lo.x() < boxes[b].lo.x(); });
  Pairs out;
  for (std::size_t s = 0; s < items.size(); ++s) {
    for (std::size_t t = s + 1; t < items.size() && boxes[items[t]].lo.x() <= boxes[items[s]].hi.x(); ++t) {
      if (spatial::boxes_overlap(boxes[items[s]], boxes[items[t]])) {
        out.emplace_back(std::min(items[s], items[t]), std::max(items[s], items[t]));
      }
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

/// Boxes of three very different sizes (so that the grid needs three levels), points, slabs,
/// touching and repeated boxes, and one box around everything.
std::vector<spatial::Box> mixed_boxes(std::mt19937& rng) {
  std::uniform_real_distribution<double> where(0.0, 3.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<spatial::Box> boxes;
  const auto add = [&](double size) {
    spatial::Box b;
    b.lo = Vec3(where(rng), where(rng), where(rng));
    b.hi = b.lo + size * Vec3(unit(rng), unit(rng), unit(rng));
    boxes.push_back(b);
  };
  for (int k = 0; k < 29000; ++k) add(0.05);
  for (int k = 0; k < 700; ++k) add(0.5);
  for (int k = 0; k < 300; ++k) add(2.0);
  boxes.push_back({Vec3(-1, -1, -1), Vec3(4, 4, 4)});              // around everything
  boxes.push_back({Vec3(1, 1, 1), Vec3(1, 1, 1)});                 // a point
  boxes.push_back({Vec3(1, 1, 1), Vec3(1.02, 1, 1)});              // touching the point
  boxes.push_back({Vec3(0.5, 0.5, 0.5), Vec3(0.52, 0.52, 0.52)});  // the same box twice
  boxes.push_back({Vec3(0.5, 0.5, 0.5), Vec3(0.52, 0.52, 0.52)});
  boxes.push_back({Vec3(0.52, 0.4, 0.4), Vec3(0.54, 0.6, 0.6)});  // sharing only a face with them
  boxes.push_back({Vec3(0, 2, 0), Vec3(3, 2, 3)});                 // a slab of zero thickness
  return boxes;
}

TEST(CornerGrid, EveryOverlappingPairIsVisitedExactlyOnceAtEveryLevel) {
  std::mt19937 rng(11);
  const std::vector<spatial::Box> boxes = mixed_boxes(rng);
  // Register all but every seventh box: unregistered boxes must never be reported.
  std::vector<Index> items;
  for (Index i = 0; i < static_cast<Index>(boxes.size()); ++i) {
    if (i % 7 != 3) items.push_back(i);
  }
  const spatial::CornerGrid grid(boxes, items);
  EXPECT_EQ(grid.level_count(), 3u);
  std::mutex m;
  Pairs visited;
  grid.for_each_pair([&](Index a, Index b) {
    const std::lock_guard<std::mutex> lock(m);
    visited.emplace_back(std::min(a, b), std::max(a, b));
  });
  std::sort(visited.begin(), visited.end());
  const Pairs expected = sweep_pairs(rounded(boxes), items);
  ASSERT_GT(expected.size(), 10000u);
  EXPECT_EQ(std::adjacent_find(visited.begin(), visited.end()), visited.end()) << "a pair visited twice";
  EXPECT_EQ(visited, expected);
}

TEST(CornerGrid, QueriesFindEveryOverlapOfAnyBox) {
  std::mt19937 rng(12);
  const std::vector<spatial::Box> boxes = mixed_boxes(rng);
  std::vector<Index> items(boxes.size());
  for (std::size_t i = 0; i < items.size(); ++i) items[i] = static_cast<Index>(i);
  spatial::CornerGrid grid;
  // A first, different content must leave nothing behind.
  grid.rebuild(boxes, std::vector<Index>{0, 1, 2});
  grid.rebuild(boxes, items);
  std::uniform_real_distribution<double> where(-2.0, 5.0);
  std::uniform_real_distribution<double> size(0.0, 1.5);
  for (int q = 0; q < 200; ++q) {
    spatial::Box box;
    box.lo = Vec3(where(rng), where(rng), where(rng));
    box.hi = box.lo + Vec3(size(rng), size(rng), size(rng));
    if (q == 0) box = {Vec3(-10, -10, -10), Vec3(-9, -9, -9)};  // off the grid entirely
    if (q == 1) box = {Vec3(-10, -10, -10), Vec3(10, 10, 10)};  // over all of it
    std::vector<Index> found;
    grid.for_each_overlap(box, [&](Index a) { found.push_back(a); });
    std::sort(found.begin(), found.end());
    std::vector<Index> expected;
    const spatial::Box query = spatial::FloatBox(box).box();
    for (const Index i : items) {
      if (spatial::boxes_overlap(spatial::FloatBox(boxes[i]).box(), query)) expected.push_back(i);
    }
    ASSERT_EQ(found, expected) << "query " << q;
  }
}

TEST(FloatBox, HoldsTheBoxItWasMadeFromWithinThreeFloatSteps) {
  std::mt19937 rng(13);
  std::uniform_real_distribution<double> where(-1e3, 1e3);
  std::uniform_real_distribution<double> size(0.0, 1e-3);
  for (int k = 0; k < 20000; ++k) {
    spatial::Box b;
    b.lo = Vec3(where(rng), where(rng), where(rng));
    b.hi = b.lo + Vec3(size(rng), size(rng), size(rng));
    if (k == 0) b = {Vec3(0.5, -0.25, 0.0), Vec3(0.5, 2.0, 0.0)};  // corners that are floats, and zero
    const spatial::FloatBox f(b);
    for (int a = 0; a < 3; ++a) {
      ASSERT_LE(static_cast<double>(f.lo[a]), b.lo[a]) << k;
      ASSERT_GE(static_cast<double>(f.hi[a]), b.hi[a]) << k;
      // Close outside: three steps further in would cut into the box.
      float in_lo = f.lo[a];
      float in_hi = f.hi[a];
      for (int step = 0; step < 3; ++step) {
        in_lo = std::nextafter(in_lo, std::numeric_limits<float>::infinity());
        in_hi = std::nextafter(in_hi, -std::numeric_limits<float>::infinity());
      }
      ASSERT_TRUE(static_cast<double>(in_lo) > b.lo[a] || b.lo[a] - f.lo[a] <= 2e-30) << k;
      ASSERT_TRUE(static_cast<double>(in_hi) < b.hi[a] || f.hi[a] - b.hi[a] <= 2e-30) << k;
    }
  }
}

TEST(CornerGrid, EmptyAndSingleContents) {
  const std::vector<spatial::Box> boxes = {{Vec3(0, 0, 0), Vec3(1, 1, 1)}};
  spatial::CornerGrid grid(boxes, std::vector<Index>{});
  EXPECT_EQ(grid.level_count(), 0u);
  int calls = 0;
  grid.for_each_pair([&](Index, Index) { ++calls; });
  grid.for_each_overlap(boxes[0], [&](Index) { ++calls; });
  EXPECT_EQ(calls, 0);
  grid.rebuild(boxes, std::vector<Index>{0});
  grid.for_each_pair([&](Index, Index) { ++calls; });
  EXPECT_EQ(calls, 0);
  grid.for_each_overlap(boxes[0], [&](Index a) { calls += a == 0 ? 1 : 100; });
  EXPECT_EQ(calls, 1);
}

}  // namespace
}  // namespace plateau
