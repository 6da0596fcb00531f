// Headless rendering of soap films with thin-film interference colours.
//
// Every triangle of a MeshData is a soap film: a water layer (refractive index about 1.33) of a
// given thickness with air on both sides. A ray that meets a film splits into a mirror-reflected
// and a straight-through transmitted part, weighted by the film's spectral reflectance R and
// transmittance T = 1 - R (the Airy formula for one thin layer, averaged over s and p
// polarisation, at the ray's angle of incidence). Spectra are reduced to colour with the CIE 1931
// 2-degree observer under a D65 or equal-energy illuminant and expressed in linear sRGB.
//
// Conventions: lengths are in the mesh's units except film thickness and wavelength, which are
// in nanometres; angles are in degrees where a name ends in `_deg`, otherwise radians; +z is up.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "plateau/mesh_data.hpp"
#include "plateau/types.hpp"

namespace plateau {

/// A rendered picture: linear sRGB radiance (not clamped, not gamma-encoded) and, per pixel, the
/// fraction of primary samples whose camera ray hit a film.
struct Image {
  int width = 0;
  int height = 0;
  /// 3 floats (r, g, b) per pixel, rows from top to bottom, pixels left to right.
  std::vector<float> rgb;
  /// One value in [0, 1] per pixel, same order as `rgb`.
  std::vector<float> coverage;

  [[nodiscard]] Eigen::Vector3f pixel(int x, int y) const {
    const auto i = 3 * (static_cast<std::size_t>(y) * width + x);
    return {rgb[i], rgb[i + 1], rgb[i + 2]};
  }
  [[nodiscard]] float coverage_at(int x, int y) const {
    return coverage[static_cast<std::size_t>(y) * width + x];
  }
};

/// The spectrum lighting the scene: every environment colour is this spectrum scaled per channel.
enum class Illuminant { kD65, kEqualEnergy };

/// What a ray sees when it leaves the films.
struct Environment {
  enum class Kind {
    /// Gradient sky (horizon to zenith) with a soft sun, over a ground plane (checkered or plain)
    /// placed well below the mesh.
    kSky,
    /// The same radiance `color` in every direction.
    kUniform,
    /// An equirectangular (longitude-latitude) PNG: column 0 faces -x, the middle column +x, the
    /// top row +z. Pixel values are decoded from sRGB and multiplied by `image_scale`.
    kImage,
  };
  Kind kind = Kind::kSky;

  // kSky: linear sRGB radiances.
  Vec3 zenith{0.10, 0.20, 0.55};
  Vec3 horizon{0.55, 0.65, 0.80};
  Vec3 ground{0.30, 0.28, 0.25};
  /// Second checker colour of the ground plane; equal to `ground` for a plain plane.
  Vec3 ground_checker{0.08, 0.08, 0.08};
  /// Direction towards the sun (normalised on use) and the radiance of its disc.
  Vec3 sun_direction{-0.45, -0.35, 0.82};
  double sun_intensity = 25.0;
  /// Angular radius of the sun disc, in degrees; the edge is smoothed over the same width again.
  double sun_radius_deg = 3.0;

  // kUniform.
  Vec3 color{0.0, 0.0, 0.0};

  // kImage.
  std::filesystem::path image;
  double image_scale = 1.0;
};

/// The film thickness used where the mesh has no per-vertex `thickness` scalar: linear in height
/// from `bottom_nm` at the lowest point of the mesh's bounding box to `top_nm` at the highest,
/// multiplied by (1 + noise * s(p)) where s is a smooth seeded noise in [-1, 1] with features
/// about a quarter of the bounding box diagonal wide. The result is clamped at 0 nm. Any film
/// thicker than 2000 nm (from this field or the mesh) is coloured as 2000 nm, where the
/// interference colours have already faded to a pale grey.
struct ThicknessField {
  double top_nm = 150.0;
  double bottom_nm = 600.0;
  /// Relative amplitude of the noise, in [0, 1].
  double noise = 0.0;
  std::uint64_t noise_seed = 1;
};

/// Camera placement. Unset `eye` or `target` are chosen from the mesh's bounding box (see
/// frame_camera).
struct CameraOptions {
  std::optional<Vec3> eye;
  std::optional<Vec3> target;
  Vec3 up{0.0, 0.0, 1.0};
  /// Vertical field of view, in degrees, in (0, 180).
  double fov_deg = 40.0;
};

/// A resolved pinhole camera.
struct Camera {
  Vec3 eye;
  Vec3 target;
  Vec3 up;
  double fov_deg = 40.0;
};

struct RenderOptions {
  int width = 640;
  int height = 480;
  /// Samples per pixel, stratified over the pixel area.
  int spp = 16;
  /// Seeds every random choice; the image depends only on the seed and the inputs, not on the
  /// number of threads.
  std::uint64_t seed = 1;
  CameraOptions camera;
  Environment environment;
  ThicknessField thickness;
  /// Use the mesh's per-vertex `thickness` scalar (nm) when it has one.
  bool use_mesh_thickness = true;
  double refractive_index = 1.33;
  Illuminant illuminant = Illuminant::kD65;
  /// Film crossings followed along one path; past that the path leaves in its current direction.
  int max_depth = 12;
  /// Multiplies every pixel's radiance.
  double exposure = 1.0;
  /// Called with the finished fraction in [0, 1] as tiles complete; called from worker threads,
  /// one call at a time. May be empty.
  std::function<void(double)> progress;
};

/// Airy reflectance of a film of thickness `thickness_nm` and index `n` in air, at wavelength
/// `lambda_nm` and incidence cosine `cos_theta` in [0, 1], averaged over s and p polarisation.
/// The transmittance is 1 minus this (the film does not absorb).
double film_reflectance(double lambda_nm, double thickness_nm, double cos_theta, double n);

/// Colour of the light a film reflects, as white-normalised linear sRGB: channel c is
/// rgb_c(R·S) / rgb_c(S), where rgb(·) integrates a spectrum against the CIE 1931 functions over
/// 380–780 nm and maps XYZ to linear sRGB, and S is the illuminant. A perfect mirror gives
/// (1, 1, 1); the renderer multiplies a path's weight by this at a reflection and by one minus it
/// at a transmission. Integrates directly (no table).
Eigen::Vector3d film_reflectance_rgb(double thickness_nm, double cos_theta, double n,
                                     Illuminant illuminant);

/// The camera used for `mesh`: the given eye and target, or for an unset target the centre of
/// the bounding box, and for an unset eye a point above and in front (a three-quarter view from
/// azimuth -60 degrees, elevation 30 degrees) far enough for the bounding sphere to fit the view
/// at `aspect` = width / height. Throws InputError if eye and target coincide or `up` is parallel
/// to the view direction.
Camera frame_camera(const MeshData& mesh, const CameraOptions& camera, double aspect);

/// Renders `mesh` (positions and triangles; labels are not used). Throws InputError for invalid
/// options (sizes out of range, unreadable environment image, a `thickness` scalar of the wrong
/// size) and IoError if the ray tracing device cannot be created.
Image render_films(const MeshData& mesh, const RenderOptions& options);

/// The sRGB transfer function applied to a linear value clamped to [0, 1].
double srgb_encode(double linear);

/// 8-bit gamma-encoded sRGB, 3 bytes per pixel in the order of Image::rgb.
std::vector<std::uint8_t> to_srgb8(const Image& image);

/// Writes `image` as an 8-bit RGB PNG through a temporary file renamed into place. Throws IoError.
void write_png(const std::filesystem::path& file, const Image& image);

/// Options from the value of a scene's `render` key: an object with any of `camera` ({eye,
/// target, up: [x, y, z], fov: degrees}), `width`, `height`, `spp`, `seed`, `environment`,
/// `thickness` ({top, bottom: nm, noise: [0, 1], seed}), `illuminant` ("D65" or "E"),
/// `refractive_index`, `max_depth`, `exposure`. `environment` is "sky", "black", "white", the
/// path of an equirectangular PNG (relative to `base_dir`), or an object {type: "sky" | "uniform"
/// | "image", ...} with the fields of Environment (zenith, horizon, ground, ground_checker,
/// sun_direction, sun_intensity, sun_radius_deg, color, path, scale). Unset keys keep their
/// defaults. Throws InputError naming the key path, e.g. `render.camera.fov: expected a number in
/// (0, 180)`, for a value of the wrong type or range and for an unknown key.
RenderOptions render_options_from_json(const nlohmann::json& render,
                                       const std::filesystem::path& base_dir = {});

/// Encodes `frames` (PNG files of equal size, in order) into `movie` at `fps` frames per second
/// with ffmpeg: H.264 (libx264, yuv420p) when ffmpeg has it, else MPEG-4 part 2. The movie is
/// written under a temporary name and renamed into place. Throws InputError for an empty frame
/// list or fps outside [1, 240], IoError if ffmpeg is not on PATH or fails.
void encode_movie(const std::vector<std::filesystem::path>& frames,
                  const std::filesystem::path& movie, int fps);

}  // namespace plateau
