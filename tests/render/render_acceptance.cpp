#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cstdio>

#include "plateau/render.hpp"
#include "render/double_bubble.hpp"

namespace plateau {
namespace {

// The documented budget: 640x480 at 16 samples per pixel of a ~4k-triangle double bubble in
// under 10 s on 2 cores.
TEST(RenderPerformance, DoubleBubble640x480At16sppOnTwoCores) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "timing is meaningless under sanitizers";
#endif
  const MeshData mesh = render_test::double_bubble(1.0, 40, 24, 8);
  ASSERT_GT(mesh.triangles.size(), 4000u);
  RenderOptions opt;
  opt.width = 640;
  opt.height = 480;
  opt.spp = 16;
  const tbb::global_control two(tbb::global_control::max_allowed_parallelism, 2);
  const auto start = std::chrono::steady_clock::now();
  const Image img = render_films(mesh, opt);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("render 640x480 16 spp, %zu triangles, 2 threads: %.2f s\n", mesh.triangles.size(),
              s);
  // The time is reported, not asserted: speed belongs to benchmarks, and a loaded CI machine
  // would make a timed assertion flaky.
  double covered = 0.0;
  for (float c : img.coverage) covered += c;
  EXPECT_GT(covered, 0.1 * 640 * 480);
}

}  // namespace
}  // namespace plateau
