// Spectral colour science for thin soap films: CIE 1931 colour matching, illuminants, the Airy
// reflectance of a single film in air, and a precomputed colour table over (thickness, angle).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <vector>

#include "plateau/render.hpp"

namespace plateau::render_detail {

/// Shortest and longest wavelength of the colour integration, in nm.
inline constexpr double kLambdaMin = 380.0;
inline constexpr double kLambdaMax = 780.0;

/// CIE 1931 2-degree colour matching functions (x̄, ȳ, z̄) at `lambda_nm`, linearly interpolated
/// between the 5 nm table entries; zero outside [380, 780] nm.
Eigen::Vector3d cie_xyz_bar(double lambda_nm);

/// Relative spectral power of `illuminant` at `lambda_nm` (D65 normalised to 100 at 560 nm,
/// equal-energy constant 100).
double illuminant_power(Illuminant illuminant, double lambda_nm);

/// CIE XYZ to linear sRGB (IEC 61966-2-1 primaries, D65 white).
Eigen::Vector3d xyz_to_linear_srgb(const Eigen::Vector3d& xyz);

/// Reflected-colour table of a film, indexed by thickness (nm) and cosine of the incidence angle.
/// Entries are white-normalised linear sRGB reflectance weights (see film_reflectance_rgb); the
/// transmitted weight of the same entry is one minus it, channel by channel.
class FilmColorTable {
 public:
  static constexpr double kMaxThicknessNm = 2000.0;
  static constexpr double kThicknessStepNm = 2.0;
  static constexpr int kCosSteps = 32;

  FilmColorTable(double refractive_index, Illuminant illuminant);

  /// Bilinearly interpolated reflectance weights; thickness is clamped to [0, kMaxThicknessNm]
  /// and `cos_theta` to [0, 1].
  [[nodiscard]] Eigen::Vector3f reflectance(double thickness_nm, double cos_theta) const;

 private:
  int thickness_count_ = 0;
  std::vector<Eigen::Vector3f> values_;  // thickness-major, kCosSteps + 1 per thickness
};

/// The table for (n, illuminant), built once per process and shared by every caller.
std::shared_ptr<const FilmColorTable> film_color_table(double refractive_index,
                                                       Illuminant illuminant);

}  // namespace plateau::render_detail
