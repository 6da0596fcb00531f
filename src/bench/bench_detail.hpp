// Pieces shared by the benchmark drivers: a self-removing temporary directory, medians, the
// search for a resolution, and a run of the run driver timed step by step.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "plateau/run.hpp"
#include "plateau/stats.hpp"
#include "plateau/scene.hpp"

namespace plateau::bench_detail {

using plateau::median;  // (stats.hpp)

/// A fresh directory under the system temporary directory, removed with its content on
/// destruction. Throws IoError when it cannot be created.
class TempDirectory {
 public:
  explicit TempDirectory(const std::string& prefix);
  ~TempDirectory();
  TempDirectory(const TempDirectory&) = delete;
  TempDirectory& operator=(const TempDirectory&) = delete;
  [[nodiscard]] const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

/// Median of `v` (mean of the two middle values for an even count; 0 when empty).


/// The resolution in [lo, hi] whose count is nearest `target` (the smaller on a tie), for a count
/// that grows with the resolution; `count` returns nullopt for a resolution to pass over. The
/// search stops at the first resolution whose count reaches the target, or after 16 resolutions
/// in a row are passed over. Throws InputError when no resolution was accepted.
int nearest_resolution(std::int64_t target, int lo, int hi,
                       const std::function<std::optional<std::int64_t>(int)>& count);

/// What a timed run measured.
struct TimedRun {
  std::int64_t steps = 0;  ///< steps timed
  RunTimings medians;
  nlohmann::json summary;  ///< the run's summary.json
};

/// Runs `scene` for warmup + steps + 1 steps with its output in `out_dir` and frames only at the
/// start and end, and takes the medians of steps warmup+1 .. warmup+steps. Throws InputError for
/// warmup < 0 or steps < 1, SimulationError when the run fails.
TimedRun timed_run(Scene scene, int warmup, int steps, int threads,
                   const std::filesystem::path& out_dir);

/// Live regions (open and closed) of a mesh's region table.
Index live_regions(const FoamMesh& mesh);

/// The built-in scene `name` as shipped (no overrides), or nullopt when the build has none.
std::optional<Scene> builtin_scene(std::string_view name);

/// `x` with `decimals` digits after the point.
std::string fixed(double x, int decimals);

/// `s` right-aligned in `width` columns (unchanged when longer).
std::string pad_left(const std::string& s, std::size_t width);

}  // namespace plateau::bench_detail
