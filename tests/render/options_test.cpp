#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "plateau/error.hpp"
#include "plateau/render.hpp"

namespace plateau {
namespace {

using nlohmann::json;

std::string error_of(const json& j) {
  try {
    render_options_from_json(j, "/scenes");
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(RenderOptionsJson, ParsesEveryKey) {
  const json j = json::parse(R"({
    "camera": {"eye": [1, 2, 3], "target": [0, 0, 0.5], "up": [0, 0, 1], "fov": 35},
    "width": 320, "height": 200, "spp": 9, "seed": 42,
    "environment": {"type": "sky", "zenith": [0.1, 0.2, 0.3], "ground": [0.5, 0.5, 0.5],
                    "sun_intensity": 0},
    "thickness": {"top": 100, "bottom": 900, "noise": 0.25, "seed": 3},
    "illuminant": "E", "refractive_index": 1.34, "max_depth": 6, "exposure": 1.5
  })");
  const RenderOptions o = render_options_from_json(j);
  ASSERT_TRUE(o.camera.eye.has_value());
  EXPECT_EQ(*o.camera.eye, Vec3(1, 2, 3));
  EXPECT_EQ(*o.camera.target, Vec3(0, 0, 0.5));
  EXPECT_DOUBLE_EQ(o.camera.fov_deg, 35.0);
  EXPECT_EQ(o.width, 320);
  EXPECT_EQ(o.height, 200);
  EXPECT_EQ(o.spp, 9);
  EXPECT_EQ(o.seed, 42u);
  EXPECT_EQ(o.environment.kind, Environment::Kind::kSky);
  EXPECT_EQ(o.environment.zenith, Vec3(0.1, 0.2, 0.3));
  EXPECT_EQ(o.environment.ground_checker, Vec3(0.5, 0.5, 0.5));  // plain ground
  EXPECT_DOUBLE_EQ(o.environment.sun_intensity, 0.0);
  EXPECT_DOUBLE_EQ(o.thickness.top_nm, 100.0);
  EXPECT_DOUBLE_EQ(o.thickness.bottom_nm, 900.0);
  EXPECT_DOUBLE_EQ(o.thickness.noise, 0.25);
  EXPECT_EQ(o.thickness.noise_seed, 3u);
  EXPECT_EQ(o.illuminant, Illuminant::kEqualEnergy);
  EXPECT_DOUBLE_EQ(o.refractive_index, 1.34);
  EXPECT_EQ(o.max_depth, 6);
  EXPECT_DOUBLE_EQ(o.exposure, 1.5);
}

TEST(RenderOptionsJson, DefaultsAndEnvironmentShorthands) {
  const RenderOptions d = render_options_from_json(json::object());
  EXPECT_EQ(d.width, 640);
  EXPECT_EQ(d.height, 480);
  EXPECT_EQ(d.spp, 16);
  EXPECT_FALSE(d.camera.eye.has_value());

  const RenderOptions black = render_options_from_json({{"environment", "black"}});
  EXPECT_EQ(black.environment.kind, Environment::Kind::kUniform);
  EXPECT_EQ(black.environment.color, Vec3::Zero());
  const RenderOptions img = render_options_from_json({{"environment", "sky.png"}}, "/scenes");
  EXPECT_EQ(img.environment.kind, Environment::Kind::kImage);
  EXPECT_EQ(img.environment.image, std::filesystem::path("/scenes/sky.png"));
  const RenderOptions obj = render_options_from_json(
      json::parse(R"({"environment": {"type": "image", "path": "/abs/e.png", "scale": 2}})"));
  EXPECT_EQ(obj.environment.image, std::filesystem::path("/abs/e.png"));
  EXPECT_DOUBLE_EQ(obj.environment.image_scale, 2.0);
}

TEST(RenderOptionsJson, ErrorsNameTheKeyPath) {
  EXPECT_EQ(error_of(json::parse(R"({"camera": {"fov": 0}})")),
            "render.camera.fov: expected a number in (0, 180)");
  EXPECT_EQ(error_of(json::parse(R"({"camera": {"fov": "wide"}})")),
            "render.camera.fov: expected a number in (0, 180)");
  EXPECT_EQ(error_of(json::parse(R"({"camera": {"eye": [1, 2]}})")),
            "render.camera.eye: expected an array of 3 numbers");
  EXPECT_EQ(error_of(json::parse(R"({"width": 0})")),
            "render.width: expected an integer in [1, 16384]");
  EXPECT_EQ(error_of(json::parse(R"({"spp": 2.5})")),
            "render.spp: expected an integer in [1, 65536]");
  EXPECT_EQ(error_of(json::parse(R"({"seed": -1})")),
            "render.seed: expected a non-negative integer");
  EXPECT_EQ(error_of(json::parse(R"({"thickness": {"noise": 2}})")),
            "render.thickness.noise: expected a number in [0, 1]");
  EXPECT_EQ(error_of(json::parse(R"({"thickness": {"bottom": -5}})")),
            "render.thickness.bottom: expected a number in [0, inf)");
  EXPECT_EQ(error_of(json::parse(R"({"illuminant": "A"})")),
            "render.illuminant: expected \"D65\" or \"E\"");
  EXPECT_EQ(error_of(json::parse(R"({"environment": "fog"})")),
            "render.environment: expected \"sky\", \"black\", \"white\", a .png file or an object");
  EXPECT_EQ(error_of(json::parse(R"({"environment": {"type": "sky", "zenith": [1, -1, 0]}})")),
            "render.environment.zenith: expected 3 non-negative numbers (linear sRGB)");
  EXPECT_EQ(error_of(json::parse(R"({"environment": {"type": "image"}})")),
            "render.environment.path: expected the file name of an equirectangular PNG");
  EXPECT_EQ(error_of(json::parse("[1]")), "render: expected an object");
}

TEST(RenderOptionsJson, UnknownKeysAreRejected) {
  EXPECT_NE(error_of(json::parse(R"({"widht": 10})")).find("render.widht: unknown key"),
            std::string::npos);
  EXPECT_NE(error_of(json::parse(R"({"camera": {"position": [0, 0, 1]}})"))
                .find("render.camera.position: unknown key (expected one of eye, target, up, fov)"),
            std::string::npos);
  EXPECT_NE(error_of(json::parse(R"({"environment": {"type": "uniform", "colour": [1, 1, 1]}})"))
                .find("render.environment.colour: unknown key"),
            std::string::npos);
}

}  // namespace
}  // namespace plateau
