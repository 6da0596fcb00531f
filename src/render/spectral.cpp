#include "render/spectral.hpp"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <mutex>
#include <numbers>
#include <utility>

namespace plateau {

namespace {

constexpr double kTableStepNm = 5.0;
constexpr int kTableSize = 81;  // 380, 385, ..., 780 nm

// CIE 1931 2-degree standard observer, 380 to 780 nm every 5 nm; one row of the three functions
// per wavelength.
constexpr std::array<std::array<double, 3>, kTableSize> kCie1931{{
    {0.001368, 0.000039, 0.006450},  // 380
    {0.002236, 0.000064, 0.010550}, {0.004243, 0.000120, 0.020050},
    {0.007650, 0.000217, 0.036210}, {0.014310, 0.000396, 0.067850},  // 400
    {0.023190, 0.000640, 0.110200}, {0.043510, 0.001210, 0.207400},
    {0.077630, 0.002180, 0.371300}, {0.134380, 0.004000, 0.645600},  // 420
    {0.214770, 0.007300, 1.039050}, {0.283900, 0.011600, 1.385600},
    {0.328500, 0.016840, 1.622960}, {0.348280, 0.023000, 1.747060},  // 440
    {0.348060, 0.029800, 1.782600}, {0.336200, 0.038000, 1.772110},
    {0.318700, 0.048000, 1.744100}, {0.290800, 0.060000, 1.669200},  // 460
    {0.251100, 0.073900, 1.528100}, {0.195360, 0.090980, 1.287640},
    {0.142100, 0.112600, 1.041900}, {0.095640, 0.139020, 0.812950},  // 480
    {0.058010, 0.169300, 0.616200}, {0.032010, 0.208020, 0.465180},
    {0.014700, 0.258600, 0.353300}, {0.004900, 0.323000, 0.272000},  // 500
    {0.002400, 0.407300, 0.212300}, {0.009300, 0.503000, 0.158200},
    {0.029100, 0.608200, 0.111700}, {0.063270, 0.710000, 0.078250},  // 520
    {0.109600, 0.793200, 0.057250}, {0.165500, 0.862000, 0.042160},
    {0.225750, 0.914850, 0.029840}, {0.290400, 0.954000, 0.020300},  // 540
    {0.359700, 0.980300, 0.013400}, {0.433450, 0.994950, 0.008750},
    {0.512050, 1.000000, 0.005750}, {0.594500, 0.995000, 0.003900},  // 560
    {0.678400, 0.978600, 0.002750}, {0.762100, 0.952000, 0.002100},
    {0.842500, 0.915400, 0.001800}, {0.916300, 0.870000, 0.001650},  // 580
    {0.978600, 0.816300, 0.001400}, {1.026300, 0.757000, 0.001100},
    {1.056700, 0.694900, 0.001000}, {1.062200, 0.631000, 0.000800},  // 600
    {1.045600, 0.566800, 0.000600}, {1.002600, 0.503000, 0.000340},
    {0.938400, 0.441200, 0.000240}, {0.854450, 0.381000, 0.000190},  // 620
    {0.751400, 0.321000, 0.000100}, {0.642400, 0.265000, 0.000050},
    {0.541900, 0.217000, 0.000030}, {0.447900, 0.175000, 0.000020},  // 640
    {0.360800, 0.138200, 0.000010}, {0.283500, 0.107000, 0.000000},
    {0.218700, 0.081600, 0.000000}, {0.164900, 0.061000, 0.000000},  // 660
    {0.121200, 0.044580, 0.000000}, {0.087400, 0.032000, 0.000000},
    {0.063600, 0.023200, 0.000000}, {0.046770, 0.017000, 0.000000},  // 680
    {0.032900, 0.011920, 0.000000}, {0.022700, 0.008210, 0.000000},
    {0.015840, 0.005723, 0.000000}, {0.011359, 0.004102, 0.000000},  // 700
    {0.008111, 0.002929, 0.000000}, {0.005790, 0.002091, 0.000000},
    {0.004109, 0.001484, 0.000000}, {0.002899, 0.001047, 0.000000},  // 720
    {0.002049, 0.000740, 0.000000}, {0.001440, 0.000520, 0.000000},
    {0.001000, 0.000361, 0.000000}, {0.000690, 0.000249, 0.000000},  // 740
    {0.000476, 0.000172, 0.000000}, {0.000332, 0.000120, 0.000000},
    {0.000235, 0.000085, 0.000000}, {0.000166, 0.000060, 0.000000},  // 760
    {0.000117, 0.000042, 0.000000}, {0.000083, 0.000030, 0.000000},
    {0.000059, 0.000021, 0.000000}, {0.000042, 0.000015, 0.000000},  // 780
}};

// CIE standard illuminant D65, relative spectral power, 380 to 780 nm every 5 nm.
constexpr std::array<double, kTableSize> kD65{
    49.9755, 52.3118, 54.6482, 68.7015, 82.7549,  // 380-400
    87.1204, 91.4860, 92.4589, 93.4318, 90.0570,  // 405-425
    86.6823, 95.7736, 104.865, 110.936, 117.008,  // 430-450
    117.410, 117.812, 116.336, 114.861, 115.392,  // 455-475
    115.923, 112.367, 108.811, 109.082, 109.354,  // 480-500
    108.578, 107.802, 106.296, 104.790, 106.239,  // 505-525
    107.689, 106.047, 104.405, 104.225, 104.046,  // 530-550
    102.023, 100.000, 98.1671, 96.3342, 96.0611,  // 555-575
    95.7880, 92.2368, 88.6856, 89.3459, 90.0062,  // 580-600
    89.8026, 89.5991, 88.6489, 87.6987, 85.4936,  // 605-625
    83.2886, 83.4939, 83.6992, 81.8630, 80.0268,  // 630-650
    80.1207, 80.2146, 81.2462, 82.2778, 80.2810,  // 655-675
    78.2842, 74.0027, 69.7213, 70.6652, 71.6091,  // 680-700
    72.9790, 74.3490, 67.9765, 61.6040, 65.7448,  // 705-725
    69.8856, 72.4863, 75.0870, 69.3398, 63.5927,  // 730-750
    55.0054, 46.4182, 56.6118, 66.8054, 65.0941,  // 755-775
    63.3828,                                      // 780
};

// Locates `lambda_nm` in the 5 nm tables: index of the entry below and the fraction towards the
// next one. Returns false outside the table.
bool locate(double lambda_nm, int* index, double* frac) {
  if (!(lambda_nm >= render_detail::kLambdaMin && lambda_nm <= render_detail::kLambdaMax)) {
    return false;
  }
  const double s = (lambda_nm - render_detail::kLambdaMin) / kTableStepNm;
  int i = static_cast<int>(s);
  if (i >= kTableSize - 1) i = kTableSize - 2;
  *index = i;
  *frac = s - i;
  return true;
}

// Wavelength step of the colour integrals (trapezoid rule over interpolated tables), in nm.
constexpr double kIntegrationStepNm = 1.0;
constexpr int kIntegrationSamples =
    static_cast<int>((render_detail::kLambdaMax - render_detail::kLambdaMin) / kIntegrationStepNm) +
    1;

// The integration weights S(λ)·x̄ȳz̄(λ)·dλ of one illuminant, and the white they sum to.
struct SpectralWeights {
  std::vector<double> lambda;
  std::vector<Eigen::Vector3d> weight;
  Eigen::Vector3d white_rgb;
};

SpectralWeights spectral_weights(Illuminant illuminant) {
  SpectralWeights w;
  w.lambda.resize(kIntegrationSamples);
  w.weight.resize(kIntegrationSamples);
  Eigen::Vector3d white_xyz = Eigen::Vector3d::Zero();
  for (int k = 0; k < kIntegrationSamples; ++k) {
    const double lambda = render_detail::kLambdaMin + k * kIntegrationStepNm;
    const double end_factor = (k == 0 || k == kIntegrationSamples - 1) ? 0.5 : 1.0;
    w.lambda[k] = lambda;
    w.weight[k] =
        render_detail::cie_xyz_bar(lambda) *
        (render_detail::illuminant_power(illuminant, lambda) * end_factor * kIntegrationStepNm);
    white_xyz += w.weight[k];
  }
  w.white_rgb = render_detail::xyz_to_linear_srgb(white_xyz);
  return w;
}

const SpectralWeights& weights_for(Illuminant illuminant) {
  static const SpectralWeights d65 = spectral_weights(Illuminant::kD65);
  static const SpectralWeights equal = spectral_weights(Illuminant::kEqualEnergy);
  return illuminant == Illuminant::kD65 ? d65 : equal;
}

// Reflected colour at one (thickness, angle) from precomputed weights.
Eigen::Vector3d reflected_rgb(const SpectralWeights& w, double thickness_nm, double cos_theta,
                              double n) {
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < w.lambda.size(); ++k) {
    xyz += w.weight[k] * film_reflectance(w.lambda[k], thickness_nm, cos_theta, n);
  }
  return render_detail::xyz_to_linear_srgb(xyz).cwiseQuotient(w.white_rgb);
}

}  // namespace

double film_reflectance(double lambda_nm, double thickness_nm, double cos_theta, double n) {
  const double ci = std::clamp(cos_theta, 0.0, 1.0);
  const double sin2_i = 1.0 - ci * ci;
  const double ct = std::sqrt(std::max(0.0, 1.0 - sin2_i / (n * n)));
  // Fresnel amplitude coefficients of the air-to-water interface; the water-to-air interface has
  // the same magnitude with the opposite sign, which gives the closed form below.
  const double rs = (ci - n * ct) / (ci + n * ct);
  const double rp = (n * ci - ct) / (n * ci + ct);
  const double half_phase = 2.0 * std::numbers::pi * n * thickness_nm * ct / lambda_nm;
  const double s = std::sin(half_phase);
  const double s2 = s * s;
  const auto airy = [s2](double r) {
    const double r2 = r * r;
    if (r2 >= 1.0) return 1.0;
    const double f = 4.0 * r2 / ((1.0 - r2) * (1.0 - r2));
    return f * s2 / (1.0 + f * s2);
  };
  return 0.5 * (airy(rs) + airy(rp));
}

Eigen::Vector3d film_reflectance_rgb(double thickness_nm, double cos_theta, double n,
                                     Illuminant illuminant) {
  return reflected_rgb(weights_for(illuminant), thickness_nm, cos_theta, n);
}

namespace render_detail {

Eigen::Vector3d cie_xyz_bar(double lambda_nm) {
  int i = 0;
  double f = 0.0;
  if (!locate(lambda_nm, &i, &f)) return Eigen::Vector3d::Zero();
  const auto& a = kCie1931[i];
  const auto& b = kCie1931[i + 1];
  return {a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])};
}

double illuminant_power(Illuminant illuminant, double lambda_nm) {
  int i = 0;
  double f = 0.0;
  if (!locate(lambda_nm, &i, &f)) return 0.0;
  if (illuminant == Illuminant::kEqualEnergy) return 100.0;
  return kD65[i] + f * (kD65[i + 1] - kD65[i]);
}

Eigen::Vector3d xyz_to_linear_srgb(const Eigen::Vector3d& xyz) {
  Eigen::Matrix3d m;
  m << 3.2404542, -1.5371385, -0.4985314,  //
      -0.9692660, 1.8760108, 0.0415560,    //
      0.0556434, -0.2040259, 1.0572252;
  return m * xyz;
}

FilmColorTable::FilmColorTable(double refractive_index, Illuminant illuminant) {
  const SpectralWeights& w = weights_for(illuminant);
  thickness_count_ = static_cast<int>(kMaxThicknessNm / kThicknessStepNm) + 1;
  values_.resize(static_cast<std::size_t>(thickness_count_) * (kCosSteps + 1));
  tbb::parallel_for(0, thickness_count_, [&](int i) {
    const double d = i * kThicknessStepNm;
    for (int j = 0; j <= kCosSteps; ++j) {
      const double c = static_cast<double>(j) / kCosSteps;
      values_[static_cast<std::size_t>(i) * (kCosSteps + 1) + j] =
          reflected_rgb(w, d, c, refractive_index).cast<float>();
    }
  });
}

Eigen::Vector3f FilmColorTable::reflectance(double thickness_nm, double cos_theta) const {
  const double s = std::clamp(thickness_nm, 0.0, kMaxThicknessNm) / kThicknessStepNm;
  const double t = std::clamp(cos_theta, 0.0, 1.0) * kCosSteps;
  const int i = std::min(static_cast<int>(s), thickness_count_ - 2);
  const int j = std::min(static_cast<int>(t), kCosSteps - 1);
  const float fs = static_cast<float>(s - i);
  const float ft = static_cast<float>(t - j);
  const auto at = [this](int a, int b) -> const Eigen::Vector3f& {
    return values_[static_cast<std::size_t>(a) * (kCosSteps + 1) + b];
  };
  const Eigen::Vector3f lo = at(i, j) * (1.0f - ft) + at(i, j + 1) * ft;
  const Eigen::Vector3f hi = at(i + 1, j) * (1.0f - ft) + at(i + 1, j + 1) * ft;
  return lo * (1.0f - fs) + hi * fs;
}

std::shared_ptr<const FilmColorTable> film_color_table(double refractive_index,
                                                       Illuminant illuminant) {
  static std::mutex mutex;
  static std::map<std::pair<double, int>, std::shared_ptr<const FilmColorTable>> cache;
  const std::pair<double, int> key{refractive_index, static_cast<int>(illuminant)};
  {
    const std::lock_guard<std::mutex> lock(mutex);
    const auto it = cache.find(key);
    if (it != cache.end()) return it->second;
  }
  // Built outside the lock so that concurrent first uses of different keys do not serialise;
  // a duplicate build for the same key is harmless and the first stored one wins.
  auto table = std::make_shared<const FilmColorTable>(refractive_index, illuminant);
  const std::lock_guard<std::mutex> lock(mutex);
  return cache.emplace(key, std::move(table)).first->second;
}

}  // namespace render_detail

}  // namespace plateau
