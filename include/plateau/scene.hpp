// Scenes: the JSON description of a run (mesh source, settings, scripted motions and events,
// outputs), loaded strictly, and the labelled mesh it builds.
//
// A scene is a JSON file or the name of a built-in scene (the files of scenes/, embedded in the
// library when it is built). Every key has a default; unknown keys, wrong types and values out of
// range are InputError naming the key by its dotted path (`flow.dt`, `events.2.at_step`).
#pragma once

#include <cstdint>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "plateau/error.hpp"
#include "plateau/flow.hpp"
#include "plateau/io.hpp"
#include "plateau/mesh.hpp"
#include "plateau/tracker.hpp"
#include "plateau/types.hpp"

namespace plateau {

/// Where the mesh comes from: a generator of generators.hpp or a file read with read_mesh().
struct MeshSpec {
  /// "cube_bubble", "double_bubble", "catenoid", "cube_frame", "twisted_wire", "lattice",
  /// "six_bubbles", "foam", "two_bubbles" or "bubble_on_film"; empty when `file` is used.
  std::string generator;
  /// Grid cells per cube (or cell) face side, ring segments for the catenoid, rings for the
  /// twisted wire.
  int resolution = 8;
  /// cube_bubble (default 8), double_bubble (2.0612), each cell of lattice and foam (1), each
  /// bubble of six_bubbles, two_bubbles and bubble_on_film (1)
  std::optional<double> volume;
  std::optional<double> a;       ///< catenoid neck parameter (default 0.39565)
  std::optional<double> b;       ///< catenoid ring half-distance (default 0.28)
  std::optional<double> inner;   ///< cube_frame bubble half-size (default 0.4)
  std::optional<double> radius;     ///< twisted_wire loop radius (default 1)
  std::optional<double> amplitude;  ///< twisted_wire height of the twist (default 0.3)
  std::optional<int> twist;         ///< twisted_wire number of up-down waves (default 2)
  std::optional<int> cells;         ///< lattice, foam: cells per side of the block (default 5)
  std::optional<std::uint64_t> seed;  ///< foam: seed of the cell grouping (default 1)
  /// two_bubbles: gap between the facing sides (default 0.6); bubble_on_film: height of the
  /// bubble's bottom above the film (default 0.3)
  std::optional<double> gap;
  /// two_bubbles: initial speed of each bubble towards the other; bubble_on_film: initial
  /// downward speed of the bubble (default 0.5 for both)
  std::optional<double> speed;
  std::optional<double> half_width;  ///< bubble_on_film: half side of the wire square (default 1.5)
  std::filesystem::path file;    ///< mesh file, absolute (resolved against the scene file)
  std::filesystem::path labels;  ///< OBJ label file, absolute, or empty
};

/// A scripted constraint: the selected vertices become constrained and move with `velocity`.
struct ConstraintSpec {
  enum class Select : std::uint8_t { Box, MeshConstrained };
  Select select = Select::Box;
  Vec3 box_min = Vec3::Zero();
  Vec3 box_max = Vec3::Zero();
  bool pinned = true;
  Vec3 velocity = Vec3::Zero();  ///< zero when pinned
};

/// A scripted event, applied to the state reached after `at_step` steps, before the next step.
/// An event whose region has died (burst, merged away) by then is skipped with a log line.
struct EventSpec {
  /// SetVolume changes `region`'s target; Burst bursts `region`; BurstRandom bursts `count`
  /// live closed regions that touch an open region, drawn one after another (each among the
  /// candidates left, sorted by label) by std::mt19937_64 seeded with `seed` mixed with
  /// `at_step`, so the same scene always bursts the same bubbles.
  enum class Kind : std::uint8_t { SetVolume, Burst, BurstRandom };
  std::int64_t at_step = 0;
  Kind kind = Kind::SetVolume;
  Label region = 0;  ///< unused by BurstRandom
  std::uint64_t seed = 1;  ///< BurstRandom
  int count = 1;           ///< BurstRandom: bubbles to burst at this step
  std::optional<double> scale;   ///< new target = scale × the target when the event fires
  std::optional<double> volume;  ///< new target, absolute
  /// The target ramps linearly from its value when the event fires to the new value over this
  /// many steps (1 = at once).
  std::int64_t over_steps = 1;
};

struct OutputSpec {
  int every = 10;
  PlyFormat format = PlyFormat::BinaryLittleEndian;
};

struct CheckSpec {
  bool validate_every_step = false;
  bool intersections = false;
};

/// A loaded scene, with every default filled in.
struct Scene {
  std::string name;
  std::string description;
  /// The scene file, or empty for a built-in scene.
  std::filesystem::path source;
  MeshSpec mesh;
  /// Open region labels; unset = the generator's list, or {0} for a mesh file.
  std::optional<std::vector<Label>> open_regions;
  /// Target volumes of closed regions by label; regions not listed keep their initial volume.
  std::vector<std::pair<Label, double>> targets;
  FlowSettings flow;
  TrackerSettings tracker;
  std::vector<ConstraintSpec> constraints;
  std::vector<EventSpec> events;
  std::int64_t steps = 100;
  /// Simulated time; when set, the run takes ceil(time / dt) steps instead of `steps`.
  std::optional<double> time;
  OutputSpec output;
  CheckSpec check;
  /// Known steady-state area (from the scene, else from the generator when it knows one).
  std::optional<double> analytic_area;
  /// Rendering options, passed through untouched.
  nlohmann::json render = nlohmann::json::object();
};

/// A built-in scene: its name (the file stem in scenes/) and the JSON text.
struct BuiltinScene {
  std::string_view name;
  std::string_view json;
};

/// The built-in scenes, sorted by name.
std::span<const BuiltinScene> builtin_scenes();

/// Loads a scene from a JSON file (when `name_or_path` names an existing file) or a built-in
/// scene by name, then applies each `KEY=VALUE` of `set_overrides` in order: KEY is a dotted path
/// (array elements by index), VALUE is parsed as JSON when it parses and is a string otherwise;
/// missing intermediate objects are created for known sections only. Throws InputError for a
/// missing file or unknown scene name (listing the built-in names), invalid JSON (file:line:col),
/// a malformed override, an unknown key (naming its dotted path and the known keys there), a
/// value of the wrong type (naming the expected type) or out of range.
Scene load_scene(const std::string& name_or_path,
                 const std::vector<std::string>& set_overrides = {});

/// Parses a scene from JSON text; `origin` names it in messages and `base_dir` resolves relative
/// mesh paths. Same checks as load_scene().
Scene parse_scene(std::string_view text, const std::string& origin,
                  const std::filesystem::path& base_dir,
                  const std::vector<std::string>& set_overrides = {});

/// The scene as JSON with every key present (defaults included, mesh paths absolute); parsing it
/// again gives the same Scene.
nlohmann::json scene_to_json(const Scene& scene);

/// The mesh of a scene, ready to run.
struct BuiltScene {
  FoamMesh mesh;
  /// Known steady-state area: the scene's `analytic.total_area`, else the generator's.
  std::optional<double> analytic_area;
};

/// Builds the mesh: runs the generator or reads the file, marks the open regions, sets closed
/// regions' targets (the scene's `targets`, else the measured initial volume), applies the
/// constraints (mesh-constrained vertices are pinned unless a constraint moves them) and checks
/// the result with validate(). Throws InputError for a file problem, a mesh that fails
/// validation (naming the file, the face and its line), a label in open_regions or targets that
/// no face uses, a closed region of non-positive volume (inverted), a target on an open region,
/// and an event naming a region that is not a closed region of the mesh.
BuiltScene build_scene(const Scene& scene);

/// The live closed regions that share a film with an open region (the bubbles that can burst),
/// ascending.
std::vector<Label> burstable_regions(const FoamMesh& mesh);

/// Carries out an EventSpec::Kind::BurstRandom event firing at `step`: bursts up to `count`
/// regions one after another (burst_region()), each drawn among the burstable_regions() of the
/// mesh left by the previous bursts, by a std::mt19937_64 seeded from `seed` and `step` (the same
/// bubbles on every platform). Returns the labels burst, in order; fewer than `count` when no
/// bubble can burst any more.
std::vector<Label> burst_random_regions(FoamMesh& mesh, std::uint64_t seed, std::int64_t step, int count);

/// `file[:line]: message` for a TopologyError raised by validating a mesh built from `data`.
std::string describe_topology_error(const MeshData& data, const TopologyError& e);

}  // namespace plateau
