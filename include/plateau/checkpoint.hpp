// Checkpoints: the complete state of a run in one versioned binary file, so that a run resumed
// from it continues exactly (bit for bit) as if it had never stopped.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "plateau/types.hpp"

namespace plateau {

/// A target volume moving linearly over several steps (a `set_volume` event in progress): at the
/// start of step `start_step + i` (i = 0 .. over_steps-1) the target becomes
/// from + (to - from) (i + 1) / over_steps.
struct VolumeRamp {
  Label region = 0;
  double from = 0;
  double to = 0;
  std::int64_t start_step = 0;
  std::int64_t over_steps = 1;
};

/// Everything a run needs to continue.
struct RunState {
  FoamMesh mesh;  ///< compact (no tombstones); positions, velocities, flags, attributes, regions
  std::int64_t step = 0;
  double time = 0;
  TrackerSettings tracker;  ///< resolved (resolve_tracker_settings) at the start of the run
  std::vector<VolumeRamp> ramps;
  TrackerReport tracker_totals;     ///< cumulative tracker counters (ms excluded from physics)
  std::int64_t substeps_total = 0;  ///< flow sub-steps taken so far
  std::int64_t next_frame = 0;      ///< number of the next frame file
  /// The closed regions at the start of the run (the volume_drift_<label> columns of stats.csv).
  std::vector<Label> tracked_regions;
  std::string scene_json;  ///< the resolved scene (scene_to_json) the run follows
};

/// Writes `state` to `file` atomically (AtomicFile). The mesh must have no tombstones.
/// Throws IoError if the file cannot be written.
void write_checkpoint(const std::filesystem::path& file, const RunState& state);

/// Reads a checkpoint written by write_checkpoint. Throws InputError naming the file for a
/// missing file, a file that is not a Plateau checkpoint, another format version, or a truncated
/// or corrupted file (checked by size and checksum).
RunState read_checkpoint(const std::filesystem::path& file);

}  // namespace plateau
