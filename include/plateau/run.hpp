// The run driver: steps a scene (events, tracker, flow), measures it and writes the output
// directory (frames, stats.csv, summary.json, checkpoint.bin, scene.json), all atomically.
//
// Output directory:
//   frames/frame_00000.ply ...  frame 0 = the initial state, then every `output.every` steps and
//                               always the last step; each frame's comments carry its step, time
//                               and region table (see stats.hpp), so `plateau measure` reproduces
//                               its row of stats.csv
//   stats.csv                   header, then one row per frame
//   summary.json                the result (also on interruption and failure)
//   checkpoint.bin              the state at the last frame (see checkpoint.hpp)
//   scene.json                  the resolved scene the run follows
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "plateau/scene.hpp"
#include "plateau/stats.hpp"

namespace plateau {

/// Wall time of one step and of its parts, in milliseconds; summary.json reports their medians.
/// `other` is per_step minus the three parts (events, the undo copy, compaction, checks, frames).
struct RunTimings {
  double area_gradient = 0;
  double volume_correction = 0;
  double tracker = 0;
  double other = 0;
  double per_step = 0;
};

/// What the driver reports after each step.
struct RunProgress {
  std::int64_t step = 0;        ///< steps done
  std::int64_t total = 0;       ///< steps the run will take
  std::int64_t first_step = 0;  ///< the step the run started from (non-zero when resumed)
  double time = 0;
  double elapsed_s = 0;  ///< wall time since the run started
  /// Set when this step wrote a frame (then `row` holds its stats).
  bool frame = false;
  const StatsRow* row = nullptr;
  RunTimings timings;  ///< this step's timings
};

struct RunOptions {
  /// Output directory (created if needed); default `out/<scene name>`.
  std::filesystem::path out_dir;
  std::optional<std::int64_t> steps;  ///< overrides the scene's steps
  std::optional<double> time;         ///< overrides the scene's steps with ceil(time / dt)
  std::optional<double> dt;           ///< overrides flow.dt
  int threads = 0;                    ///< worker threads (0 = all cores)
  /// Continue the run in `out_dir` from its checkpoint.bin; the scene is the one stored in the
  /// checkpoint (only `steps` / `time` may extend it).
  bool resume = false;
  /// Validate after every step (intersections included); also enabled by the scene's `check`.
  bool check = false;
  /// Polled after every step; when it becomes true the run stops, writes its state and returns
  /// with status Interrupted.
  const std::atomic<bool>* stop = nullptr;
  /// Called after every step (may be empty).
  std::function<void(const RunProgress&)> progress;
  /// Diagnostic lines (sub-stepping), rate-limited; may be empty.
  std::function<void(const std::string&)> log;
};

enum class RunStatus { Completed, Interrupted, Failed };

struct RunResult {
  RunStatus status = RunStatus::Completed;
  std::filesystem::path out_dir;
  std::int64_t steps = 0;  ///< steps done in total (from step 0)
  std::string diagnosis;   ///< why the run failed (empty otherwise)
  nlohmann::json summary;  ///< the content of summary.json
};

/// Runs `scene` (see the file comment for the outputs); when resuming, `scene` is ignored and the
/// scene stored in the checkpoint is followed. On a SimulationError, a TopologyError
/// from a check, or a non-finite position or velocity after a step, it writes the last good state
/// (frame, checkpoint, summary with status "failed" and the diagnosis) and returns status Failed.
/// Throws InputError for a bad scene or mesh, a bad option, or (when resuming) a missing or
/// corrupt checkpoint; IoError when the output cannot be written.
RunResult run(const Scene& scene, const RunOptions& options);

/// The status as written to summary.json: "completed", "interrupted" or "failed".
const char* status_name(RunStatus s);

}  // namespace plateau
