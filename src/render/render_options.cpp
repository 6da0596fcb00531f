#include <cmath>
#include <initializer_list>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "plateau/error.hpp"
#include "plateau/render.hpp"

namespace plateau {

namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& path, const std::string& what) {
  throw InputError(path + ": " + what);
}

void check_keys(const json& j, const std::string& path,
                std::initializer_list<std::string_view> keys) {
  if (!j.is_object()) fail(path, "expected an object");
  for (const auto& [key, value] : j.items()) {
    bool known = false;
    for (std::string_view k : keys) known = known || key == k;
    if (!known) {
      std::string list;
      for (std::string_view k : keys) list += (list.empty() ? "" : ", ") + std::string(k);
      fail(path + "." + key, "unknown key (expected one of " + list + ")");
    }
  }
}

// A number in the interval between lo and hi; the brackets say whether each end is included.
double number(const json& j, const std::string& path, double lo, double hi, bool lo_open,
              bool hi_open) {
  const auto range = [&] {
    const auto fmt = [](double v) {
      if (std::isinf(v)) return std::string(v < 0 ? "-inf" : "inf");
      std::string s = std::to_string(v);
      s.erase(s.find_last_not_of('0') + 1);
      if (!s.empty() && s.back() == '.') s.pop_back();
      return s;
    };
    std::string r = lo_open ? "(" : "[";
    r += fmt(lo);
    r += ", ";
    r += fmt(hi);
    r += hi_open ? ")" : "]";
    return r;
  };
  if (!j.is_number()) fail(path, "expected a number in " + range());
  const double v = j.get<double>();
  const bool ok = std::isfinite(v) && (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
  if (!ok) fail(path, "expected a number in " + range());
  return v;
}

std::int64_t integer(const json& j, const std::string& path, std::int64_t lo, std::int64_t hi) {
  std::string range = "[";
  range += std::to_string(lo);
  range += ", ";
  range += std::to_string(hi);
  range += "]";
  if (!j.is_number_integer()) fail(path, "expected an integer in " + range);
  if (j.is_number_unsigned() && j.get<std::uint64_t>() > static_cast<std::uint64_t>(hi)) {
    fail(path, "expected an integer in " + range);
  }
  const auto v = j.get<std::int64_t>();
  if (v < lo || v > hi) fail(path, "expected an integer in " + range);
  return v;
}

std::uint64_t seed_value(const json& j, const std::string& path) {
  if (!j.is_number_unsigned()) fail(path, "expected a non-negative integer");
  return j.get<std::uint64_t>();
}

Vec3 vec3(const json& j, const std::string& path) {
  if (!j.is_array() || j.size() != 3) fail(path, "expected an array of 3 numbers");
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    if (!j[i].is_number() || !std::isfinite(j[i].get<double>())) {
      fail(path, "expected an array of 3 numbers");
    }
    v[i] = j[i].get<double>();
  }
  return v;
}

Vec3 colour(const json& j, const std::string& path) {
  const Vec3 c = vec3(j, path);
  if ((c.array() < 0.0).any()) fail(path, "expected 3 non-negative numbers (linear sRGB)");
  return c;
}

std::filesystem::path resolve(const std::filesystem::path& base, const std::string& p) {
  const std::filesystem::path path(p);
  return (path.is_absolute() || base.empty()) ? path : base / path;
}

void parse_camera(const json& j, const std::string& path, CameraOptions* cam) {
  check_keys(j, path, {"eye", "target", "up", "fov"});
  if (j.contains("eye")) cam->eye = vec3(j["eye"], path + ".eye");
  if (j.contains("target")) cam->target = vec3(j["target"], path + ".target");
  if (j.contains("up")) {
    cam->up = vec3(j["up"], path + ".up");
    if (!(cam->up.norm() > 0.0)) fail(path + ".up", "expected a non-zero vector");
  }
  if (j.contains("fov")) cam->fov_deg = number(j["fov"], path + ".fov", 0.0, 180.0, true, true);
}

void parse_environment(const json& j, const std::string& path, const std::filesystem::path& base,
                       Environment* env) {
  if (j.is_string()) {
    const auto s = j.get<std::string>();
    if (s == "sky") {
      *env = Environment{};
    } else if (s == "black" || s == "white") {
      env->kind = Environment::Kind::kUniform;
      env->color = Vec3::Constant(s == "white" ? 1.0 : 0.0);
    } else if (s.size() > 4 && (s.ends_with(".png") || s.ends_with(".PNG"))) {
      env->kind = Environment::Kind::kImage;
      env->image = resolve(base, s);
    } else {
      fail(path, "expected \"sky\", \"black\", \"white\", a .png file or an object");
    }
    return;
  }
  if (!j.is_object())
    fail(path, "expected \"sky\", \"black\", \"white\", a .png file or an object");
  if (!j.contains("type") || !j["type"].is_string()) {
    fail(path + ".type", "expected \"sky\", \"uniform\" or \"image\"");
  }
  const auto type = j["type"].get<std::string>();
  if (type == "sky") {
    check_keys(j, path,
               {"type", "zenith", "horizon", "ground", "ground_checker", "sun_direction",
                "sun_intensity", "sun_radius_deg"});
    env->kind = Environment::Kind::kSky;
    if (j.contains("zenith")) env->zenith = colour(j["zenith"], path + ".zenith");
    if (j.contains("horizon")) env->horizon = colour(j["horizon"], path + ".horizon");
    if (j.contains("ground")) {
      env->ground = colour(j["ground"], path + ".ground");
      if (!j.contains("ground_checker")) env->ground_checker = env->ground;
    }
    if (j.contains("ground_checker")) {
      env->ground_checker = colour(j["ground_checker"], path + ".ground_checker");
    }
    if (j.contains("sun_direction")) {
      env->sun_direction = vec3(j["sun_direction"], path + ".sun_direction");
      if (!(env->sun_direction.norm() > 0.0)) {
        fail(path + ".sun_direction", "expected a non-zero vector");
      }
    }
    if (j.contains("sun_intensity")) {
      env->sun_intensity = number(j["sun_intensity"], path + ".sun_intensity", 0.0,
                                  std::numeric_limits<double>::infinity(), false, true);
    }
    if (j.contains("sun_radius_deg")) {
      env->sun_radius_deg =
          number(j["sun_radius_deg"], path + ".sun_radius_deg", 0.0, 45.0, true, false);
    }
  } else if (type == "uniform") {
    check_keys(j, path, {"type", "color"});
    env->kind = Environment::Kind::kUniform;
    if (j.contains("color")) env->color = colour(j["color"], path + ".color");
  } else if (type == "image") {
    check_keys(j, path, {"type", "path", "scale"});
    env->kind = Environment::Kind::kImage;
    if (!j.contains("path") || !j["path"].is_string()) {
      fail(path + ".path", "expected the file name of an equirectangular PNG");
    }
    env->image = resolve(base, j["path"].get<std::string>());
    if (j.contains("scale")) {
      env->image_scale = number(j["scale"], path + ".scale", 0.0,
                                std::numeric_limits<double>::infinity(), true, true);
    }
  } else {
    fail(path + ".type", "expected \"sky\", \"uniform\" or \"image\"");
  }
}

void parse_thickness(const json& j, const std::string& path, ThicknessField* t) {
  check_keys(j, path, {"top", "bottom", "noise", "seed"});
  const double inf = std::numeric_limits<double>::infinity();
  if (j.contains("top")) t->top_nm = number(j["top"], path + ".top", 0.0, inf, false, true);
  if (j.contains("bottom")) {
    t->bottom_nm = number(j["bottom"], path + ".bottom", 0.0, inf, false, true);
  }
  if (j.contains("noise")) t->noise = number(j["noise"], path + ".noise", 0.0, 1.0, false, false);
  if (j.contains("seed")) t->noise_seed = seed_value(j["seed"], path + ".seed");
}

}  // namespace

RenderOptions render_options_from_json(const json& render, const std::filesystem::path& base_dir) {
  const std::string root = "render";
  RenderOptions opt;
  check_keys(render, root,
             {"camera", "width", "height", "spp", "seed", "environment", "thickness", "illuminant",
              "refractive_index", "max_depth", "exposure"});
  if (render.contains("camera")) parse_camera(render["camera"], root + ".camera", &opt.camera);
  if (render.contains("width")) {
    opt.width = static_cast<int>(integer(render["width"], root + ".width", 1, 16384));
  }
  if (render.contains("height")) {
    opt.height = static_cast<int>(integer(render["height"], root + ".height", 1, 16384));
  }
  if (render.contains("spp")) {
    opt.spp = static_cast<int>(integer(render["spp"], root + ".spp", 1, 65536));
  }
  if (render.contains("seed")) opt.seed = seed_value(render["seed"], root + ".seed");
  if (render.contains("environment")) {
    parse_environment(render["environment"], root + ".environment", base_dir, &opt.environment);
  }
  if (render.contains("thickness")) {
    parse_thickness(render["thickness"], root + ".thickness", &opt.thickness);
  }
  if (render.contains("illuminant")) {
    const json& il = render["illuminant"];
    const std::string s = il.is_string() ? il.get<std::string>() : "";
    if (s == "D65") {
      opt.illuminant = Illuminant::kD65;
    } else if (s == "E") {
      opt.illuminant = Illuminant::kEqualEnergy;
    } else {
      fail(root + ".illuminant", "expected \"D65\" or \"E\"");
    }
  }
  if (render.contains("refractive_index")) {
    opt.refractive_index =
        number(render["refractive_index"], root + ".refractive_index", 1.0, 3.0, true, false);
  }
  if (render.contains("max_depth")) {
    opt.max_depth = static_cast<int>(integer(render["max_depth"], root + ".max_depth", 1, 64));
  }
  if (render.contains("exposure")) {
    opt.exposure = number(render["exposure"], root + ".exposure", 0.0,
                          std::numeric_limits<double>::infinity(), true, true);
  }
  return opt;
}

}  // namespace plateau
