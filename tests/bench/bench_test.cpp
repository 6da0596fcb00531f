#include "plateau/bench.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "bench/bench_detail.hpp"
#include "plateau/error.hpp"
#include "plateau/generators.hpp"
#include "temp_dir.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

MeshSpec spec(const std::string& generator, int resolution) {
  MeshSpec s;
  s.generator = generator;
  s.resolution = resolution;
  return s;
}

void expect_counts(const MeshSpec& s, const FoamMesh& mesh) {
  const std::optional<MeshCounts> c = generator_counts(s);
  ASSERT_TRUE(c.has_value()) << s.generator << " " << s.resolution;
  EXPECT_EQ(c->vertices, mesh.num_vertices()) << s.generator << " " << s.resolution;
  EXPECT_EQ(c->faces, mesh.num_faces()) << s.generator << " " << s.resolution;
}

/// Points the system temporary directory at `dir` for the life of the object.
class TmpdirOverride {
 public:
  explicit TmpdirOverride(const fs::path& dir) {
    const char* old = std::getenv("TMPDIR");
    if (old != nullptr) old_ = old;
    ::setenv("TMPDIR", dir.c_str(), 1);
  }
  ~TmpdirOverride() {
    if (old_) {
      ::setenv("TMPDIR", old_->c_str(), 1);
    } else {
      ::unsetenv("TMPDIR");
    }
  }
  TmpdirOverride(const TmpdirOverride&) = delete;
  TmpdirOverride& operator=(const TmpdirOverride&) = delete;

 private:
  std::optional<std::string> old_;
};

// ---- sizes ----------------------------------------------------------------------------------

TEST(BenchSizes, ClosedFormsCountTheGeneratedMeshes) {
  for (int n : {1, 2, 5, 13}) expect_counts(spec("cube_bubble", n), make_cube_bubble(n).mesh);
  for (int n : {1, 3, 13}) expect_counts(spec("double_bubble", n), make_double_bubble(n).mesh);
  for (double inner : {0.4, 0.25}) {
    for (int n : {2, 10, 12}) {
      MeshSpec s = spec("cube_frame", n);
      s.inner = inner;
      expect_counts(s, make_cube_frame(n, inner).mesh);
    }
  }
  for (int n : {8, 79, 128}) expect_counts(spec("catenoid", n), make_catenoid(n).mesh);
  MeshSpec wide = spec("catenoid", 40);
  wide.a = 0.6;
  wide.b = 0.5;
  expect_counts(wide, make_catenoid(40, 0.6, 0.5).mesh);
  for (int n : {2, 16}) expect_counts(spec("twisted_wire", n), make_twisted_wire(n).mesh);
}

TEST(BenchSizes, NoClosedFormForRejectedShapesOrOtherGenerators) {
  EXPECT_FALSE(generator_counts(spec("catenoid", 7)));  // the generator needs 8 segments
  EXPECT_FALSE(generator_counts(spec("cube_bubble", 0)));
  MeshSpec frame = spec("cube_frame", 4);
  frame.inner = 1.0;
  EXPECT_FALSE(generator_counts(frame));
  EXPECT_FALSE(generator_counts(spec("no_such_generator", 4)));
  EXPECT_FALSE(generator_counts(MeshSpec{}));
}

TEST(BenchSizes, ResolutionForVerticesIsTheNearest) {
  Scene s = load_scene("cube_bubble");
  // 6n² + 2: n = 12 → 866, 13 → 1016, 14 → 1178.
  EXPECT_EQ(resolution_for_vertices(s, 1003), 13);
  EXPECT_EQ(resolution_for_vertices(s, 940), 12);
  EXPECT_EQ(resolution_for_vertices(s, 942), 13);
  EXPECT_EQ(resolution_for_vertices(s, 1), 1);
  EXPECT_EQ(resolution_for_vertices(s, 6'300'000), 1025);  // 6 303 752 vertices
  Scene c = load_scene("catenoid");
  EXPECT_EQ(resolution_for_vertices(c, 1346), 79);  // 79 × 17 = 1343
  Scene f = load_scene("cube_frame");
  EXPECT_EQ(resolution_for_vertices(f, 2679), 12);  // 2686
}

TEST(BenchSizes, NearestResolutionPassesOverRejectedOnes) {
  // Even resolutions only, count = r²: 4 → 16, 6 → 36; 25 is nearer 16 than 36 by 9 against 11.
  const auto even_squares = [](int r) -> std::optional<std::int64_t> {
    if (r % 2 != 0) return std::nullopt;
    return static_cast<std::int64_t>(r) * r;
  };
  EXPECT_EQ(bench_detail::nearest_resolution(25, 1, 100, even_squares), 4);
  EXPECT_EQ(bench_detail::nearest_resolution(27, 1, 100, even_squares), 6);
  EXPECT_EQ(bench_detail::nearest_resolution(1, 1, 100, even_squares), 2);
  // A tie goes to the smaller resolution.
  EXPECT_EQ(bench_detail::nearest_resolution(26, 1, 100, even_squares), 4);
  // Stops at the first count reaching the target: later resolutions are never asked for.
  int asked = 0;
  bench_detail::nearest_resolution(50, 1, 100, [&asked](int r) -> std::optional<std::int64_t> {
    asked = std::max(asked, r);
    return static_cast<std::int64_t>(r) * r;
  });
  EXPECT_EQ(asked, 8);
  EXPECT_THROW(bench_detail::nearest_resolution(10, 1, 1000,
                                                [](int) { return std::optional<std::int64_t>(); }),
               InputError);
}

TEST(BenchSizes, ResolutionOfAMeshFileIsAnInputError) {
  plateau::testing::TempDir dir("plateau_bench_test");
  const fs::path file = dir / "bubble.ply";
  write_ply(file, make_cube_bubble(2).mesh.to_data());
  const Scene s =
      parse_scene(R"({"name": "file", "mesh": {"file": "bubble.ply"}})", "test", dir.path());
  EXPECT_THROW(resolution_for_vertices(s, 100), InputError);
}

TEST(BenchSizes, PaperSceneList) {
  ASSERT_EQ(paper_scenes().size(), 6u);
  EXPECT_EQ(paper_scenes()[0].name, "cube_bubble");
  EXPECT_EQ(paper_scenes()[5].name, "six_bubbles");
  EXPECT_EQ(find_paper_scene("lattice")->vertices, 6702);
  EXPECT_FALSE(find_paper_scene("twisted_wire"));
  // The research implementation's runs: their sizes and times per step.
  EXPECT_EQ(find_paper_scene("lattice")->research_vertices, 2700);
  EXPECT_DOUBLE_EQ(find_paper_scene("lattice")->research_ms, 112.0);
  EXPECT_EQ(find_paper_scene("six_bubbles")->research_vertices, 4882);
  EXPECT_DOUBLE_EQ(find_paper_scene("cube_frame")->research_ms, 259.0);
  EXPECT_STREQ(sizes_name(SceneSizes::Paper), "paper");
  EXPECT_STREQ(sizes_name(SceneSizes::Research), "research");
}

TEST(BenchSizes, ResearchSizesAreTheResearchRunsVertexCounts) {
  // cube_bubble: 6 n² + 2 vertices at resolution n; 866 (n = 12) is nearest the research run's
  // 900, 1016 (n = 13) the paper's 1003.
  const PaperScene cube = *find_paper_scene("cube_bubble");
  const std::optional<Scene> paper = load_paper_scene(cube);
  const std::optional<Scene> research = load_paper_scene(cube, SceneSizes::Research);
  ASSERT_TRUE(paper && research);
  EXPECT_EQ(paper->mesh.resolution, 13);
  EXPECT_EQ(research->mesh.resolution, 12);
  EXPECT_EQ(build_scene(*research).mesh.num_vertices(), 866);
}

TEST(BenchSizes, TableAndJsonCarryTheResearchTimeWhereThereIsOne) {
  BenchResult timed;
  timed.scene = "cube_bubble";
  timed.timing_ms.per_step = 2.0;
  timed.research_ms = 20.6;
  BenchResult other;
  other.scene = "twisted_wire";
  other.timing_ms.per_step = 1.0;
  const std::vector<BenchResult> both = {timed, other};
  const std::string table = bench_table(both);
  EXPECT_NE(table.find("research"), std::string::npos) << table;
  EXPECT_NE(table.find("speed-up"), std::string::npos) << table;
  EXPECT_NE(table.find("10.3x"), std::string::npos) << table;  // 20.6 / 2.0
  const nlohmann::json j = bench_to_json(both);
  EXPECT_DOUBLE_EQ(j[0].at("research_ms_per_step").get<double>(), 20.6);
  EXPECT_DOUBLE_EQ(j[0].at("speedup").get<double>(), 10.3);
  EXPECT_FALSE(j[1].contains("speedup"));
  // Without research times the table is as before.
  const std::vector<BenchResult> plain = {other};
  EXPECT_EQ(bench_table(plain).find("research"), std::string::npos);
}

TEST(BenchSizes, ScalingSeries) {
  EXPECT_EQ(bubble_series(6'300'000), (std::vector<int>{41, 129, 408, 1025}));
  EXPECT_EQ(bubble_series(100'000), (std::vector<int>{41, 129}));
  EXPECT_EQ(bubble_series(400), (std::vector<int>{2, 8}));  // about 40 and 400 vertices
  EXPECT_EQ(lattice_series(4913), (std::vector<int>{5, 9, 17}));
  EXPECT_EQ(lattice_series(1000), (std::vector<int>{5, 9}));
  EXPECT_EQ(lattice_series(200), (std::vector<int>{3, 5}));
  EXPECT_EQ(lattice_series(8), (std::vector<int>{1, 2}));
  EXPECT_EQ(lattice_series(7), (std::vector<int>{1}));
}

// ---- fits and parsing -----------------------------------------------------------------------

TEST(BenchFit, PowerLawExponent) {
  const std::vector<double> x = {1e4, 1e5, 1e6, 6.3e6};
  std::vector<double> y;
  for (double v : x) y.push_back(3e-3 * std::pow(v, 1.25));
  EXPECT_NEAR(fit_power_law(x, y), 1.25, 1e-12);
  // Least squares: y = x · (1, 2, 1) over x = (1, 10, 100) fits slope 1 exactly.
  EXPECT_NEAR(fit_power_law(std::vector<double>{1, 10, 100}, std::vector<double>{1, 20, 100}), 1.0,
              1e-12);
  EXPECT_TRUE(std::isnan(fit_power_law(std::vector<double>{5}, std::vector<double>{2})));
  EXPECT_TRUE(std::isnan(fit_power_law(std::vector<double>{5, 5}, std::vector<double>{2, 3})));
  // Non-positive values are left out.
  EXPECT_NEAR(fit_power_law(std::vector<double>{0, 2, 4}, std::vector<double>{7, 4, 16}), 2.0,
              1e-12);
}

TEST(BenchFit, ScalingPointParsing) {
  EXPECT_EQ(parse_scaling_point("bubble:41"), std::make_pair(ScalingSeries::Bubble, 41));
  EXPECT_EQ(parse_scaling_point("lattice:17"), std::make_pair(ScalingSeries::Lattice, 17));
  for (const char* bad : {"bubble", "bubble:", "bubble:x", "bubble:0", "bubble:-3", "cube:4",
                          "lattice:1.5", "bubble:99999999"}) {
    EXPECT_THROW(parse_scaling_point(bad), InputError) << bad;
  }
}

TEST(BenchFit, ScalingPointJsonRoundTrip) {
  ScalingPoint p;
  p.series = ScalingSeries::Lattice;
  p.size = 9;
  p.vertices = 30970;
  p.faces = 77760;
  p.regions = 730;
  p.steps = 3;
  p.timing_ms = {1.5, 2.25, 3.125, 0.5, 7.75};
  p.peak_rss_bytes = 123456789;
  p.start_rss_bytes = 8000000;
  const nlohmann::json j = scaling_point_to_json(p);
  EXPECT_EQ(j.at("cells"), 729);
  const ScalingPoint q = scaling_point_from_json(j);
  EXPECT_EQ(q.series, p.series);
  EXPECT_EQ(q.size, p.size);
  EXPECT_EQ(q.vertices, p.vertices);
  EXPECT_EQ(q.faces, p.faces);
  EXPECT_EQ(q.regions, p.regions);
  EXPECT_EQ(q.steps, p.steps);
  EXPECT_EQ(q.timing_ms.area_gradient, 1.5);
  EXPECT_EQ(q.timing_ms.volume_correction, 2.25);
  EXPECT_EQ(q.timing_ms.tracker, 3.125);
  EXPECT_EQ(q.timing_ms.other, 0.5);
  EXPECT_EQ(q.timing_ms.per_step, 7.75);
  EXPECT_EQ(q.peak_rss_bytes, p.peak_rss_bytes);
  EXPECT_EQ(q.start_rss_bytes, p.start_rss_bytes);
  EXPECT_TRUE(q.error.empty());
  EXPECT_THROW(scaling_point_from_json(nlohmann::json{{"series", "bubble"}}), InputError);
}

// ---- timing runs ----------------------------------------------------------------------------

void expect_sane(const RunTimings& t) {
  EXPECT_GT(t.per_step, 0);
  for (double part : {t.area_gradient, t.volume_correction, t.tracker, t.other}) {
    EXPECT_GE(part, 0);
    // Each part is at most its step's total, so its median is at most the median total.
    EXPECT_LE(part, t.per_step);
  }
}

TEST(BenchRun, TimesTheRequestedStepsAndCleansUp) {
  plateau::testing::TempDir tmp("plateau_bench_test");
  const TmpdirOverride redirect(tmp.path());
  const Scene s = load_scene("cube_bubble", {"mesh.resolution=4"});
  BenchOptions o;
  o.warmup = 2;
  o.steps = 3;
  const BenchResult r = bench_scene(s, o);
  EXPECT_EQ(r.scene, "cube_bubble");
  EXPECT_EQ(r.vertices, 98);
  EXPECT_EQ(r.faces, 192);
  EXPECT_EQ(r.regions, 2);
  EXPECT_EQ(r.steps, 3);
  EXPECT_GT(r.vertices_end, 0);
  expect_sane(r.timing_ms);
  EXPECT_TRUE(tmp.entries().empty()) << "the run's temporary directory was left behind";

  const nlohmann::json j = bench_to_json(std::vector<BenchResult>{r});
  ASSERT_EQ(j.size(), 1u);
  EXPECT_EQ(j[0].at("vertices"), 98);
  EXPECT_EQ(j[0].at("steps"), 3);
  for (const char* k : {"area_gradient", "volume_correction", "tracker", "other", "per_step"})
    EXPECT_TRUE(j[0].at("timing_ms").contains(k)) << k;
  const std::string table = bench_table(std::vector<BenchResult>{r});
  EXPECT_NE(table.find("ms/step"), std::string::npos);
  EXPECT_NE(table.find("cube_bubble"), std::string::npos);
}

TEST(BenchRun, BadStepCountsAreInputErrors) {
  const Scene s = load_scene("cube_bubble", {"mesh.resolution=2"});
  BenchOptions o;
  o.steps = 0;
  EXPECT_THROW(bench_scene(s, o), InputError);
  o.steps = 1;
  o.warmup = -1;
  EXPECT_THROW(bench_scene(s, o), InputError);
}

TEST(BenchRun, ScalingPointsInProcess) {
  ScalingOptions o;
  o.warmup = 1;
  o.steps = 2;
  const ScalingPoint b = measure_scaling_point(ScalingSeries::Bubble, 3, o);
  EXPECT_EQ(b.vertices, 56);
  EXPECT_EQ(b.faces, 108);
  EXPECT_EQ(b.regions, 2);
  EXPECT_EQ(b.steps, 2);
  EXPECT_GE(b.peak_rss_bytes, b.start_rss_bytes);
  EXPECT_GT(b.start_rss_bytes, 0);
  expect_sane(b.timing_ms);
  const ScalingPoint l = measure_scaling_point(ScalingSeries::Lattice, 1, o);
  EXPECT_EQ(l.vertices, 6 * kLatticeResolution * kLatticeResolution + 2);
  EXPECT_EQ(l.regions, 2);
  expect_sane(l.timing_ms);
  EXPECT_THROW(measure_scaling_point(ScalingSeries::Lattice, 0, o), InputError);
}

TEST(BenchRun, ScalingRunsBothSeries) {
  // Tiny sizes (one lattice cell) keep this quick under the sanitizers; the acceptance test
  // runs two lattice sizes and checks the fits.
  ScalingOptions o;
  o.max_vertices = 200;
  o.max_cells = 1;
  o.warmup = 0;
  o.steps = 1;
  std::vector<std::string> lines;
  o.log = [&lines](const std::string& line) { lines.push_back(line); };
  const ScalingResult r = run_scaling(o);
  ASSERT_EQ(r.bubble.size(), 2u);
  ASSERT_EQ(r.lattice.size(), 1u);
  EXPECT_TRUE(r.complete());
  EXPECT_EQ(r.bubble[0].size, 2);  // about 20 and 200 vertices: 26 and 218
  EXPECT_EQ(r.bubble[1].size, 6);
  EXPECT_EQ(r.bubble[1].vertices, 218);
  EXPECT_EQ(r.lattice[0].regions, 2);
  EXPECT_TRUE(std::isfinite(r.bubble_exponent));
  EXPECT_TRUE(std::isnan(r.lattice_exponent));  // one point: no fit
  EXPECT_EQ(lines.size(), 6u);                  // before and after each of the three points
  const nlohmann::json j = scaling_to_json(r);
  EXPECT_EQ(j.at("bubble").size(), 2u);
  EXPECT_TRUE(j.at("exponents").at("bubble_per_step_vs_vertices").is_number());
  EXPECT_TRUE(j.at("exponents").at("lattice_per_step_vs_cells").is_null());
  EXPECT_NE(scaling_table(r).find("cells^n/a"), std::string::npos);
  o.max_cells = 0;
  EXPECT_THROW(run_scaling(o), InputError);
}

}  // namespace
}  // namespace plateau
