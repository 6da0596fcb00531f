#include "plateau/render.hpp"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <complex>
#include <numbers>

#include "plateau/error.hpp"
#include "render/double_bubble.hpp"

namespace plateau {
namespace {

using render_test::double_bubble;
using render_test::flat_film;

// ---- an independent reference for the colour of a film ------------------------------------
// The CIE 1931 functions by the multi-lobe Gaussian fit of Wyman, Sloan and Shirley (2013), the
// film reflectance from complex Fresnel amplitudes summed over multiple reflections, and
// Simpson's rule at 0.5 nm: none of it shares code or tables with the renderer.

double lobe(double lambda, double mu, double sigma_lo, double sigma_hi) {
  const double t = (lambda - mu) / (lambda < mu ? sigma_lo : sigma_hi);
  return std::exp(-0.5 * t * t);
}

Eigen::Vector3d cmf_fit(double l) {
  return {1.056 * lobe(l, 599.8, 37.9, 31.0) + 0.362 * lobe(l, 442.0, 16.0, 26.7) -
              0.065 * lobe(l, 501.1, 20.4, 26.2),
          0.821 * lobe(l, 568.8, 46.9, 40.5) + 0.286 * lobe(l, 530.9, 16.3, 31.1),
          1.217 * lobe(l, 437.0, 11.8, 36.0) + 0.681 * lobe(l, 459.0, 26.0, 13.8)};
}

// Reflected intensity of one polarisation at normal-ish incidence via the complex Airy sum.
double airy_complex(double lambda, double d, double cos_i, double n, bool p_polarised) {
  const double sin_i = std::sqrt(1.0 - cos_i * cos_i);
  const double cos_t = std::sqrt(1.0 - (sin_i / n) * (sin_i / n));
  double r12 = 0.0;
  if (p_polarised) {
    r12 = (n * cos_i - cos_t) / (n * cos_i + cos_t);
  } else {
    r12 = (cos_i - n * cos_t) / (cos_i + n * cos_t);
  }
  const double r23 = -r12;
  const std::complex<double> phase =
      std::polar(1.0, 4.0 * std::numbers::pi * n * d * cos_t / lambda);
  const std::complex<double> r = (r12 + r23 * phase) / (1.0 + r12 * r23 * phase);
  return std::norm(r);
}

Eigen::Vector3d xyz_to_srgb(const Eigen::Vector3d& xyz) {
  return {3.2406 * xyz.x() - 1.5372 * xyz.y() - 0.4986 * xyz.z(),
          -0.9689 * xyz.x() + 1.8758 * xyz.y() + 0.0415 * xyz.z(),
          0.0557 * xyz.x() - 0.2040 * xyz.y() + 1.0570 * xyz.z()};
}

// White-normalised linear sRGB reflectance under the equal-energy illuminant.
Eigen::Vector3d reference_colour(double d, double cos_i, double n) {
  const int intervals = 800;  // 0.5 nm
  const double h = 400.0 / intervals;
  Eigen::Vector3d film = Eigen::Vector3d::Zero();
  Eigen::Vector3d white = Eigen::Vector3d::Zero();
  for (int k = 0; k <= intervals; ++k) {
    const double l = 380.0 + k * h;
    const double w = (k == 0 || k == intervals) ? 1.0 : (k % 2 == 1 ? 4.0 : 2.0);
    const double refl =
        0.5 * (airy_complex(l, d, cos_i, n, false) + airy_complex(l, d, cos_i, n, true));
    film += w * refl * cmf_fit(l);
    white += w * cmf_fit(l);
  }
  return xyz_to_srgb(film).cwiseQuotient(xyz_to_srgb(white));
}

// ---- scenes ------------------------------------------------------------------------------------

// Looking straight down at a horizontal film lit by a uniform sky of radiance `sky` from above,
// with a black ground below: the film shows sky * (its reflectance) and nothing else.
RenderOptions head_on_options(double thickness_nm, double sky) {
  RenderOptions opt;
  opt.width = 32;
  opt.height = 24;
  opt.spp = 4;
  opt.camera.eye = Vec3(0.0, 0.0, 5.0);
  opt.camera.target = Vec3::Zero();
  opt.camera.up = Vec3(0.0, 1.0, 0.0);
  opt.camera.fov_deg = 10.0;
  opt.environment.kind = Environment::Kind::kSky;
  opt.environment.zenith = opt.environment.horizon = Vec3::Constant(sky);
  opt.environment.ground = opt.environment.ground_checker = Vec3::Zero();
  opt.environment.sun_intensity = 0.0;
  opt.illuminant = Illuminant::kEqualEnergy;
  opt.thickness.top_nm = opt.thickness.bottom_nm = thickness_nm;
  return opt;
}

Eigen::Vector3d centre_mean(const Image& img) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (int y = img.height / 2 - 3; y < img.height / 2 + 3; ++y) {
    for (int x = img.width / 2 - 3; x < img.width / 2 + 3; ++x) {
      sum += img.pixel(x, y).cast<double>();
      ++n;
    }
  }
  return sum / n;
}

TEST(FilmColour, ReflectanceMatchesIndependentAiryIntegration) {
  for (double d : {100.0, 300.0, 550.0}) {
    const Eigen::Vector3d expected = reference_colour(d, 1.0, 1.33);
    const Eigen::Vector3d direct = film_reflectance_rgb(d, 1.0, 1.33, Illuminant::kEqualEnergy);
    EXPECT_LT((direct - expected).cwiseAbs().maxCoeff(), 0.002)
        << "d = " << d << " nm: library " << direct.transpose() << " reference "
        << expected.transpose();
  }
}

TEST(FilmColour, HeadOnFilmRendersThePredictedColour) {
  constexpr double kSky = 10.0;
  for (double d : {100.0, 300.0, 550.0}) {
    const Image img = render_films(flat_film(20.0), head_on_options(d, kSky));
    const Eigen::Vector3d got = centre_mean(img);
    const Eigen::Vector3d expected = kSky * reference_colour(d, 1.0, 1.33);
    EXPECT_LT((got - expected).cwiseAbs().maxCoeff(), 0.02)
        << "d = " << d << " nm: rendered " << got.transpose() << " expected "
        << expected.transpose();
    // The films of these thicknesses are visibly coloured and differ from one another.
    EXPECT_GT(got.maxCoeff(), 0.2);
  }
  const Eigen::Vector3d a = centre_mean(render_films(flat_film(20.0), head_on_options(100, kSky)));
  const Eigen::Vector3d b = centre_mean(render_films(flat_film(20.0), head_on_options(300, kSky)));
  EXPECT_GT((a - b).cwiseAbs().maxCoeff(), 0.1);
}

TEST(FilmColour, PerVertexThicknessIsUsed) {
  MeshData film = flat_film(20.0);
  film.vertex_scalars["thickness"] = {550.0, 550.0, 550.0, 550.0};
  const Image img = render_films(film, head_on_options(100.0, 10.0));  // field says 100 nm
  const Eigen::Vector3d expected = 10.0 * reference_colour(550.0, 1.0, 1.33);
  EXPECT_LT((centre_mean(img) - expected).cwiseAbs().maxCoeff(), 0.02);
}

TEST(FilmColour, FilmThinnerThan10nmLooksBlack) {
  for (double d : {2.0, 5.0, 8.0}) {
    const Image img = render_films(flat_film(20.0), head_on_options(d, 1.0));
    const Eigen::Vector3d c = centre_mean(img);
    EXPECT_LT(c.maxCoeff(), 0.003) << "d = " << d << " nm: " << c.transpose();
    const auto bytes = to_srgb8(img);
    const std::size_t centre = 3 * (static_cast<std::size_t>(img.height / 2) * img.width + 16);
    for (int k = 0; k < 3; ++k) EXPECT_LE(bytes[centre + k], 14);
  }
  // For contrast: a 100 nm film under the same light is far brighter.
  EXPECT_GT(centre_mean(render_films(flat_film(20.0), head_on_options(100.0, 1.0))).maxCoeff(),
            0.02);
}

TEST(FilmColour, ReflectedPlusTransmittedLightIsConserved) {
  RenderOptions opt = head_on_options(300.0, 1.0);
  opt.environment.kind = Environment::Kind::kUniform;
  opt.environment.color = Vec3::Ones();
  const Image img = render_films(double_bubble(), opt);
  for (int y = 0; y < img.height; ++y) {
    for (int x = 0; x < img.width; ++x) {
      EXPECT_NEAR(img.pixel(x, y).mean(), 1.0, 0.08) << x << "," << y;
    }
  }
}

TEST(FilmColour, ThicknessFromHeightAndNoise) {
  // Brighter sky reflected by a film that varies with height: rows differ.
  RenderOptions opt = head_on_options(0.0, 10.0);
  opt.thickness.bottom_nm = 600.0;
  opt.thickness.top_nm = 150.0;
  opt.thickness.noise = 0.3;
  MeshData tilted = flat_film(3.0);
  for (Vec3& p : tilted.positions) p.z() = 0.5 * p.y();
  const Image img = render_films(tilted, opt);
  EXPECT_GT((img.pixel(16, 2) - img.pixel(16, 21)).cwiseAbs().maxCoeff(), 0.05);
}

// ---- the double bubble -----------------------------------------------------------------------

RenderOptions bubble_options() {
  RenderOptions opt;
  opt.width = 48;
  opt.height = 36;
  opt.spp = 16;
  opt.seed = 7;
  return opt;
}

double hue_deg(const std::array<double, 3>& c) {
  const double mx = std::max({c[0], c[1], c[2]});
  const double mn = std::min({c[0], c[1], c[2]});
  const double chroma = mx - mn;
  if (chroma <= 0.0) return 0.0;
  double h = 0.0;
  if (mx == c[0]) {
    h = std::fmod((c[1] - c[2]) / chroma, 6.0);
  } else if (mx == c[1]) {
    h = (c[2] - c[0]) / chroma + 2.0;
  } else {
    h = (c[0] - c[1]) / chroma + 4.0;
  }
  h *= 60.0;
  return h < 0.0 ? h + 360.0 : h;
}

TEST(DoubleBubble, ShowsSeveralInterferenceHues) {
  RenderOptions opt = bubble_options();
  // Dark surroundings and a bright white sky overhead, as a photographer would light bubbles.
  opt.environment.zenith = Vec3::Constant(3.0);
  opt.environment.horizon = Vec3::Constant(0.02);
  opt.environment.ground = opt.environment.ground_checker = Vec3::Zero();
  const Image img = render_films(double_bubble(), opt);
  const auto bytes = to_srgb8(img);
  std::array<int, 12> bins{};
  int film = 0;
  for (int i = 0; i < img.width * img.height; ++i) {
    if (img.coverage[i] < 0.5f) continue;
    ++film;
    const std::array<double, 3> c{bytes[3 * i] / 255.0, bytes[3 * i + 1] / 255.0,
                                  bytes[3 * i + 2] / 255.0};
    if (std::max({c[0], c[1], c[2]}) - std::min({c[0], c[1], c[2]}) < 0.03) continue;
    ++bins[static_cast<int>(hue_deg(c) / 30.0) % 12];
  }
  ASSERT_GT(film, 100);
  int populated = 0;
  for (int b : bins) populated += (b >= 0.02 * film) ? 1 : 0;
  EXPECT_GE(populated, 3);
}

TEST(DoubleBubble, BackgroundShowsThroughTheFilms) {
  RenderOptions dark = bubble_options();
  dark.environment.ground = dark.environment.ground_checker = Vec3::Zero();
  RenderOptions bright = dark;
  bright.environment.ground = bright.environment.ground_checker = Vec3::Ones();
  const MeshData mesh = double_bubble();
  const Image a = render_films(mesh, dark);
  const Image b = render_films(mesh, bright);
  double diff = 0.0;
  int film = 0;
  for (int i = 0; i < a.width * a.height; ++i) {
    if (a.coverage[i] < 1.0f) continue;
    ++film;
    for (int k = 0; k < 3; ++k) diff += b.rgb[3 * i + k] - a.rgb[3 * i + k];
  }
  ASSERT_GT(film, 100);
  // Most light crosses a soap film: the bright ground behind lifts every film pixel a lot.
  EXPECT_GT(diff / (3.0 * film), 0.5);
  // An opaque, perfectly black scene would not change: check the test itself discriminates.
  RenderOptions black = dark;
  black.environment.kind = Environment::Kind::kUniform;
  black.environment.color = Vec3::Zero();
  const Image c = render_films(mesh, black);
  EXPECT_EQ(*std::max_element(c.rgb.begin(), c.rgb.end()), 0.0f);
}

// Area in pixels covered by the projection of `mesh` through `cam`, by supersampled rasterising.
double projected_area_pixels(const MeshData& mesh, const Camera& cam, int w, int h) {
  const Eigen::Vector3d fwd = (cam.target - cam.eye).normalized();
  const Eigen::Vector3d right = fwd.cross(cam.up).normalized();
  const Eigen::Vector3d up = right.cross(fwd);
  const double t = std::tan(0.5 * cam.fov_deg * std::numbers::pi / 180.0);
  const double aspect = static_cast<double>(w) / h;
  std::vector<Eigen::Vector2d> screen;
  for (const Vec3& p : mesh.positions) {
    const Eigen::Vector3d q = p - cam.eye;
    const double z = q.dot(fwd);
    screen.emplace_back((q.dot(right) / (z * t * aspect) + 1.0) * 0.5 * w,
                        (1.0 - q.dot(up) / (z * t)) * 0.5 * h);
  }
  constexpr int kSub = 8;
  std::vector<std::uint8_t> covered(static_cast<std::size_t>(w) * h * kSub * kSub, 0);
  const auto edge = [](const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                       const Eigen::Vector2d& p) {
    return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
  };
  for (const Tri& tri : mesh.triangles) {
    const Eigen::Vector2d& a = screen[tri[0]];
    const Eigen::Vector2d& b = screen[tri[1]];
    const Eigen::Vector2d& c = screen[tri[2]];
    const double area = edge(a, b, c);
    if (area == 0.0) continue;
    const int x0 =
        std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}) * kSub)));
    const int x1 = std::min(w * kSub - 1, static_cast<int>(std::max({a.x(), b.x(), c.x()}) * kSub));
    const int y0 =
        std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}) * kSub)));
    const int y1 = std::min(h * kSub - 1, static_cast<int>(std::max({a.y(), b.y(), c.y()}) * kSub));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d p((x + 0.5) / kSub, (y + 0.5) / kSub);
        const double e0 = edge(a, b, p) / area;
        const double e1 = edge(b, c, p) / area;
        const double e2 = edge(c, a, p) / area;
        if (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) {
          covered[static_cast<std::size_t>(y) * w * kSub + x] = 1;
        }
      }
    }
  }
  double n = 0.0;
  for (std::uint8_t c : covered) n += c;
  return n / (kSub * kSub);
}

TEST(DoubleBubble, SilhouetteMatchesProjectedArea) {
  const RenderOptions opt = bubble_options();
  for (const Vec3& offset : {Vec3(0.0, 0.0, 0.0), Vec3(0.3, -0.2, 0.5)}) {
    const MeshData mesh = double_bubble(1.0, 40, 24, 8, offset);
    const Image img = render_films(mesh, opt);
    double rendered = 0.0;
    for (float c : img.coverage) rendered += c;
    const Camera cam = frame_camera(mesh, opt.camera, static_cast<double>(opt.width) / opt.height);
    const double expected = projected_area_pixels(mesh, cam, opt.width, opt.height);
    EXPECT_GT(expected, 0.15 * opt.width * opt.height);
    EXPECT_NEAR(rendered, expected, 0.05 * expected);
  }
}

TEST(DoubleBubble, WholeMeshIsInViewWhenAutoFramed) {
  const MeshData mesh = double_bubble();
  const Image img = render_films(mesh, bubble_options());
  for (int x = 0; x < img.width; ++x) {
    EXPECT_EQ(img.coverage_at(x, 0), 0.0f);
    EXPECT_EQ(img.coverage_at(x, img.height - 1), 0.0f);
  }
  for (int y = 0; y < img.height; ++y) {
    EXPECT_EQ(img.coverage_at(0, y), 0.0f);
    EXPECT_EQ(img.coverage_at(img.width - 1, y), 0.0f);
  }
}

TEST(Determinism, SameSeedSameImageAnyThreadCount) {
  const MeshData mesh = double_bubble(1.0, 24, 12, 4);
  RenderOptions opt = bubble_options();
  opt.width = 32;
  opt.height = 24;
  opt.spp = 4;
  opt.thickness.noise = 0.2;
  const Image a = render_films(mesh, opt);
  const Image b = render_films(mesh, opt);
  EXPECT_EQ(a.rgb, b.rgb);
  EXPECT_EQ(a.coverage, b.coverage);
  {
    const tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    const Image c = render_films(mesh, opt);
    EXPECT_EQ(a.rgb, c.rgb);
  }
  opt.seed = 8;
  const Image d = render_films(mesh, opt);
  EXPECT_NE(a.rgb, d.rgb);
}

TEST(Camera, RejectsDegenerateCameras) {
  const MeshData mesh = double_bubble(1.0, 12, 4, 2);
  CameraOptions cam;
  cam.eye = Vec3(1, 2, 3);
  cam.target = Vec3(1, 2, 3);
  EXPECT_THROW(frame_camera(mesh, cam, 1.0), InputError);
  cam.target = Vec3(1, 2, 0);
  EXPECT_THROW(frame_camera(mesh, cam, 1.0), InputError);  // up = +z is the view direction
  RenderOptions opt;
  opt.width = 0;
  EXPECT_THROW(render_films(mesh, opt), InputError);
}

TEST(Camera, EmptyMeshShowsOnlyTheEnvironment) {
  RenderOptions opt;
  opt.width = 8;
  opt.height = 6;
  opt.spp = 1;
  opt.environment.kind = Environment::Kind::kUniform;
  opt.environment.color = Vec3(0.25, 0.5, 0.75);
  const Image img = render_films(MeshData{}, opt);
  for (int i = 0; i < 8 * 6; ++i) {
    EXPECT_FLOAT_EQ(img.rgb[3 * i + 1], 0.5f);
    EXPECT_EQ(img.coverage[i], 0.0f);
  }
}

TEST(Image, SrgbEncoding) {
  EXPECT_DOUBLE_EQ(srgb_encode(0.0), 0.0);
  EXPECT_DOUBLE_EQ(srgb_encode(1.0), 1.0);
  EXPECT_NEAR(srgb_encode(0.5), 0.7354, 1e-4);
  EXPECT_NEAR(srgb_encode(0.002), 0.02584, 1e-5);
  EXPECT_DOUBLE_EQ(srgb_encode(7.0), 1.0);
}

TEST(Environment, EnvironmentImageIsSeenThroughTheFilm) {
  // A two-colour equirectangular picture: red upper half, blue lower half.
  Image env;
  env.width = 16;
  env.height = 8;
  env.rgb.resize(3 * 16 * 8);
  env.coverage.assign(16 * 8, 0.0f);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 16; ++x) {
      const std::size_t i = 3 * (static_cast<std::size_t>(y) * 16 + x);
      env.rgb[i] = y < 4 ? 1.0f : 0.0f;
      env.rgb[i + 2] = y < 4 ? 0.0f : 1.0f;
    }
  }
  const auto file = std::filesystem::temp_directory_path() / "plateau_render_env_test.png";
  write_png(file, env);
  RenderOptions opt = head_on_options(300.0, 0.0);
  opt.environment = Environment{};
  opt.environment.kind = Environment::Kind::kImage;
  opt.environment.image = file;
  const Image img = render_films(flat_film(20.0), opt);
  const Eigen::Vector3d c = centre_mean(img);
  EXPECT_GT(c.z(), 0.7);   // mostly the blue below, seen through the film
  EXPECT_GT(c.x(), 0.01);  // plus a little red sky reflected
  std::filesystem::remove(file);
  opt.environment.image = "/nonexistent/env.png";
  EXPECT_THROW(render_films(flat_film(1.0), opt), InputError);
}

}  // namespace
}  // namespace plateau
