#include "plateau/render.hpp"

#include <tbb/blocked_range2d.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <mutex>
#include <numbers>
#include <string>

#include "plateau/error.hpp"
#include "render/embree_scene.hpp"
#include "render/environment.hpp"
#include "render/spectral.hpp"

namespace plateau {

namespace {

using Eigen::Vector3f;
using render_detail::EnvironmentSampler;
using render_detail::FilmColorTable;
using render_detail::RayHit;
using render_detail::RayScene;

constexpr double kDegToRad = std::numbers::pi / 180.0;
// A branch whose reflected part carries at least this luminance weight is followed both ways;
// lighter branches pick one way at random (Russian roulette) with an unbiased reweighting.
constexpr float kSplitWeight = 0.004f;
constexpr int kMaxBranches = 32;
// Faces whose normals differ by less than this angle share a smoothed normal at a vertex.
constexpr double kCreaseAngleDeg = 40.0;
constexpr int kTileSize = 16;

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

// Small fast generator (xorshift64*) seeded through splitmix64.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : state_(splitmix64(seed) | 1u) {}
  float uniform() {
    state_ ^= state_ >> 12;
    state_ ^= state_ << 25;
    state_ ^= state_ >> 27;
    const std::uint64_t r = state_ * 0x2545F4914F6CDD1Dull;
    return static_cast<float>(r >> 40) * (1.0f / 16777216.0f);
  }

 private:
  std::uint64_t state_;
};

float luminance(const Vector3f& c) {
  return 0.2126f * std::abs(c.x()) + 0.7152f * std::abs(c.y()) + 0.0722f * std::abs(c.z());
}

Eigen::AlignedBox3d bounding_box(const MeshData& mesh) {
  Eigen::AlignedBox3d box;
  for (const Vec3& p : mesh.positions) box.extend(p);
  return box;
}

// Smooth value noise in about [-1, 1], two octaves, period-free lattice hashed with a seed.
class ValueNoise {
 public:
  ValueNoise(std::uint64_t seed, double feature_size)
      : seed_(seed), frequency_(1.0 / std::max(feature_size, 1e-12)) {}

  [[nodiscard]] double operator()(const Vec3& p) const {
    return (2.0 * octave(p * frequency_) + octave(p * (2.03 * frequency_) + Vec3(17.1, 5.3, 9.7))) /
           3.0;
  }

 private:
  [[nodiscard]] double lattice(std::int64_t x, std::int64_t y, std::int64_t z) const {
    std::uint64_t h = splitmix64(seed_ ^ splitmix64(static_cast<std::uint64_t>(x)));
    h = splitmix64(h ^ static_cast<std::uint64_t>(y));
    h = splitmix64(h ^ static_cast<std::uint64_t>(z));
    return static_cast<double>(h >> 11) * (2.0 / 9007199254740992.0) - 1.0;
  }

  [[nodiscard]] double octave(const Vec3& q) const {
    const Vec3 f(std::floor(q.x()), std::floor(q.y()), std::floor(q.z()));
    const Vec3 t = q - f;
    const Vec3 s = t.cwiseProduct(t).cwiseProduct(Vec3::Constant(3.0) - 2.0 * t);
    const auto x0 = static_cast<std::int64_t>(f.x());
    const auto y0 = static_cast<std::int64_t>(f.y());
    const auto z0 = static_cast<std::int64_t>(f.z());
    double result = 0.0;
    for (int corner = 0; corner < 8; ++corner) {
      const int dx = corner & 1;
      const int dy = (corner >> 1) & 1;
      const int dz = (corner >> 2) & 1;
      const double w =
          (dx ? s.x() : 1.0 - s.x()) * (dy ? s.y() : 1.0 - s.y()) * (dz ? s.z() : 1.0 - s.z());
      result += w * lattice(x0 + dx, y0 + dy, z0 + dz);
    }
    return result;
  }

  std::uint64_t seed_;
  double frequency_;
};

// Everything a ray needs from the mesh, prepared once per render.
struct FilmGeometry {
  std::vector<Vector3f> vertices;
  std::vector<Tri> triangles;
  // Three smoothed normals per triangle (one per corner), oriented like the face normal.
  std::vector<Vector3f> corner_normals;
  // Per-vertex thickness in nm, or empty for the default field.
  std::vector<float> vertex_thickness;
};

std::vector<Vector3f> smoothed_corner_normals(const MeshData& mesh) {
  const std::size_t nv = mesh.positions.size();
  const std::size_t nf = mesh.triangles.size();
  std::vector<Vec3> face_n(nf);
  std::vector<Vec3> face_unit(nf);
  for (std::size_t f = 0; f < nf; ++f) {
    const Tri& t = mesh.triangles[f];
    face_n[f] = (mesh.positions[t[1]] - mesh.positions[t[0]])
                    .cross(mesh.positions[t[2]] - mesh.positions[t[0]]);
    const double len = face_n[f].norm();
    face_unit[f] = len > 0.0 ? Vec3(face_n[f] / len) : Vec3::Zero();
  }
  // Faces around each vertex, in compressed rows.
  std::vector<std::size_t> start(nv + 1, 0);
  for (const Tri& t : mesh.triangles) {
    for (Index v : t) ++start[v + 1];
  }
  for (std::size_t v = 0; v < nv; ++v) start[v + 1] += start[v];
  std::vector<std::size_t> fill(start.begin(), start.end() - 1);
  std::vector<std::size_t> faces(start[nv]);
  for (std::size_t f = 0; f < nf; ++f) {
    for (Index v : mesh.triangles[f]) faces[fill[v]++] = f;
  }
  const double cos_crease = std::cos(kCreaseAngleDeg * kDegToRad);
  std::vector<Vector3f> out(3 * nf);
  tbb::parallel_for(std::size_t{0}, nf, [&](std::size_t f) {
    for (int k = 0; k < 3; ++k) {
      const Index v = mesh.triangles[f][k];
      Vec3 sum = Vec3::Zero();
      for (std::size_t i = start[v]; i < start[v + 1]; ++i) {
        const std::size_t g = faces[i];
        const double c = face_unit[f].dot(face_unit[g]);
        if (std::abs(c) >= cos_crease) sum += (c >= 0.0 ? 1.0 : -1.0) * face_n[g];
      }
      const double len = sum.norm();
      out[3 * f + k] = (len > 0.0 ? Vec3(sum / len) : face_unit[f]).cast<float>();
    }
  });
  return out;
}

FilmGeometry prepare_geometry(const MeshData& mesh, const RenderOptions& opt) {
  FilmGeometry g;
  const auto nv = static_cast<Index>(mesh.positions.size());
  g.vertices.reserve(mesh.positions.size());
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    const Vec3& p = mesh.positions[i];
    if (!p.allFinite()) {
      throw InputError(mesh.source + (mesh.source.empty() ? "" : ": ") + "vertex " +
                       std::to_string(i) + " has a non-finite coordinate");
    }
    g.vertices.push_back(p.cast<float>());
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (Index v : mesh.triangles[f]) {
      if (v < 0 || v >= nv) {
        throw InputError(mesh.source + (mesh.source.empty() ? "" : ": ") + "face " +
                         std::to_string(f) + " names vertex " + std::to_string(v) + " of " +
                         std::to_string(nv));
      }
    }
  }
  g.triangles = mesh.triangles;
  g.corner_normals = smoothed_corner_normals(mesh);
  if (opt.use_mesh_thickness) {
    const auto it = mesh.vertex_scalars.find("thickness");
    if (it != mesh.vertex_scalars.end()) {
      if (it->second.size() != mesh.positions.size()) {
        throw InputError(mesh.source + (mesh.source.empty() ? "" : ": ") +
                         "the thickness scalar has " + std::to_string(it->second.size()) +
                         " values for " + std::to_string(mesh.positions.size()) + " vertices");
      }
      g.vertex_thickness.reserve(it->second.size());
      for (double d : it->second) {
        g.vertex_thickness.push_back(std::isfinite(d) ? static_cast<float>(std::max(d, 0.0))
                                                      : 0.0f);
      }
    }
  }
  return g;
}

void check_options(const RenderOptions& opt) {
  const auto require = [](bool ok, const std::string& what) {
    if (!ok) throw InputError("render options: " + what);
  };
  require(opt.width >= 1 && opt.width <= 16384, "width must be in [1, 16384]");
  require(opt.height >= 1 && opt.height <= 16384, "height must be in [1, 16384]");
  require(opt.spp >= 1 && opt.spp <= 65536, "spp must be in [1, 65536]");
  require(opt.max_depth >= 1 && opt.max_depth <= 64, "max_depth must be in [1, 64]");
  require(opt.refractive_index > 1.0 && opt.refractive_index <= 3.0,
          "refractive_index must be in (1, 3]");
  require(std::isfinite(opt.exposure) && opt.exposure > 0.0, "exposure must be positive");
  require(opt.camera.fov_deg > 0.0 && opt.camera.fov_deg < 180.0,
          "camera fov must be in (0, 180) degrees");
  require(opt.thickness.top_nm >= 0.0 && opt.thickness.bottom_nm >= 0.0,
          "thickness top and bottom must be non-negative");
  require(opt.thickness.noise >= 0.0 && opt.thickness.noise <= 1.0,
          "thickness noise must be in [0, 1]");
}

// The per-render state shared by every worker.
class Tracer {
 public:
  Tracer(const MeshData& mesh, const RenderOptions& opt)
      : opt_(opt),
        bounds_(bounding_box(mesh)),
        geometry_(prepare_geometry(mesh, opt)),
        scene_(geometry_.vertices, geometry_.triangles),
        env_(opt.environment, bounds_),
        table_(render_detail::film_color_table(opt.refractive_index, opt.illuminant)),
        noise_(opt.thickness.noise_seed,
               0.25 * (bounds_.isEmpty() ? 1.0 : bounds_.diagonal().norm())) {
    const double diag = bounds_.isEmpty() ? 1.0 : bounds_.diagonal().norm();
    offset_ = static_cast<float>(std::max(1e-5 * diag, 1e-7));
    zmin_ = bounds_.isEmpty() ? 0.0 : bounds_.min().z();
    const double height = bounds_.isEmpty() ? 0.0 : bounds_.sizes().z();
    inv_height_ = height > 0.0 ? 1.0 / height : 0.0;
  }

  // Radiance along a camera ray; `hit_film` tells whether the ray itself met a film.
  Vector3f trace(const Vector3f& org, const Vector3f& dir, Rng& rng, bool* hit_film) const {
    struct Branch {
      Vector3f org, dir, weight;
      int depth;
    };
    std::array<Branch, kMaxBranches> stack;
    int top = 0;
    stack[top++] = {org, dir, Vector3f::Ones(), 0};
    Vector3f sum = Vector3f::Zero();
    *hit_film = false;
    while (top > 0) {
      const Branch b = stack[--top];
      RayHit hit;
      if (!scene_.intersect(b.org, b.dir, 0.0f, std::numeric_limits<float>::infinity(), &hit)) {
        sum += b.weight.cwiseProduct(env_.radiance(b.org, b.dir));
        continue;
      }
      if (b.depth == 0) *hit_film = true;
      const Vector3f p = b.org + hit.t * b.dir;
      const float ng_len = hit.normal.norm();
      if (b.depth >= opt_.max_depth || !(ng_len > 0.0f)) {
        // Leave in the current direction, ignoring any further films.
        sum += b.weight.cwiseProduct(env_.radiance(p, b.dir));
        continue;
      }
      const Vector3f ng = hit.normal / ng_len;
      const float side = b.dir.dot(ng) < 0.0f ? -1.0f : 1.0f;  // side the ray continues into
      const Vector3f ns = shading_normal(hit, ng);
      const float cos_theta = std::min(1.0f, std::abs(b.dir.dot(ns)));
      const Vector3f r = table_->reflectance(thickness_at(hit, p), cos_theta);
      const Vector3f w_reflect = b.weight.cwiseProduct(r);
      const Vector3f w_transmit = b.weight.cwiseProduct(Vector3f::Ones() - r);

      Vector3f reflected = b.dir - 2.0f * b.dir.dot(ns) * ns;
      if (reflected.dot(ng) * side > 0.0f) reflected = b.dir - 2.0f * b.dir.dot(ng) * ng;
      reflected.normalize();
      const Branch refl{p - side * offset_ * ng, reflected, w_reflect, b.depth + 1};
      const Branch trans{p + side * offset_ * ng, b.dir, w_transmit, b.depth + 1};

      const float lr = luminance(w_reflect);
      const float lt = luminance(w_transmit);
      if (lr >= kSplitWeight && top + 2 <= kMaxBranches) {
        stack[top++] = refl;
        stack[top++] = trans;
      } else if (lr + lt > 0.0f) {
        const float pr = lr / (lr + lt);
        if (rng.uniform() < pr) {
          stack[top++] = {refl.org, refl.dir, refl.weight / pr, refl.depth};
        } else {
          stack[top++] = {trans.org, trans.dir, trans.weight / (1.0f - pr), trans.depth};
        }
      }
    }
    return sum;
  }

 private:
  [[nodiscard]] Vector3f shading_normal(const RayHit& hit, const Vector3f& ng) const {
    const std::size_t base = 3 * static_cast<std::size_t>(hit.triangle);
    Vector3f n = (1.0f - hit.u - hit.v) * geometry_.corner_normals[base] +
                 hit.u * geometry_.corner_normals[base + 1] +
                 hit.v * geometry_.corner_normals[base + 2];
    const float len = n.norm();
    if (!(len > 0.0f)) return ng;
    n /= len;
    return n.dot(ng) < 0.0f ? Vector3f(-n) : n;
  }

  [[nodiscard]] double thickness_at(const RayHit& hit, const Vector3f& p) const {
    if (!geometry_.vertex_thickness.empty()) {
      const Tri& t = geometry_.triangles[hit.triangle];
      return (1.0f - hit.u - hit.v) * geometry_.vertex_thickness[t[0]] +
             hit.u * geometry_.vertex_thickness[t[1]] + hit.v * geometry_.vertex_thickness[t[2]];
    }
    const ThicknessField& f = opt_.thickness;
    const double h = std::clamp((p.z() - zmin_) * inv_height_, 0.0, 1.0);
    double d = f.bottom_nm + (f.top_nm - f.bottom_nm) * h;
    if (f.noise > 0.0) d *= 1.0 + f.noise * noise_(p.cast<double>());
    return std::max(d, 0.0);
  }

  const RenderOptions& opt_;
  Eigen::AlignedBox3d bounds_;
  FilmGeometry geometry_;
  RayScene scene_;
  EnvironmentSampler env_;
  std::shared_ptr<const FilmColorTable> table_;
  ValueNoise noise_;
  float offset_ = 1e-6f;
  double zmin_ = 0.0;
  double inv_height_ = 0.0;
};

}  // namespace

Camera frame_camera(const MeshData& mesh, const CameraOptions& camera, double aspect) {
  const Eigen::AlignedBox3d box = bounding_box(mesh);
  const Vec3 center = box.isEmpty() ? Vec3(Vec3::Zero()) : Vec3(box.center());
  const double radius = box.isEmpty() ? 1.0 : std::max(0.5 * box.diagonal().norm(), 1e-9);
  Camera c;
  c.fov_deg = camera.fov_deg;
  c.up = camera.up;
  c.target = camera.target.value_or(center);
  if (camera.eye) {
    c.eye = *camera.eye;
  } else {
    const double az = -60.0 * kDegToRad;
    const double el = 30.0 * kDegToRad;
    const Vec3 dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    const double half_v = 0.5 * camera.fov_deg * kDegToRad;
    const double half_h = std::atan(std::tan(half_v) * std::max(aspect, 1e-6));
    const double half = std::min(half_v, half_h);
    const double reach = radius + (c.target - center).norm();
    c.eye = c.target + dir * (1.05 * reach / std::sin(half));
  }
  const Vec3 view = c.target - c.eye;
  if (!(view.norm() > 0.0) || !view.allFinite()) {
    throw InputError("render camera: eye and target must be distinct finite points");
  }
  if (!(view.normalized().cross(c.up).norm() > 1e-6)) {
    throw InputError("render camera: up must not be parallel to the view direction");
  }
  return c;
}

Image render_films(const MeshData& mesh, const RenderOptions& opt) {
  check_options(opt);
  const Tracer tracer(mesh, opt);
  const Camera cam = frame_camera(mesh, opt.camera, static_cast<double>(opt.width) / opt.height);
  const Vector3f eye = cam.eye.cast<float>();
  const Vector3f forward = (cam.target - cam.eye).normalized().cast<float>();
  const Vector3f right = forward.cross(cam.up.cast<float>()).normalized();
  const Vector3f up = right.cross(forward);
  const float tan_half = static_cast<float>(std::tan(0.5 * cam.fov_deg * kDegToRad));
  const float aspect = static_cast<float>(opt.width) / static_cast<float>(opt.height);

  Image img;
  img.width = opt.width;
  img.height = opt.height;
  const std::size_t npix = static_cast<std::size_t>(opt.width) * opt.height;
  img.rgb.assign(3 * npix, 0.0f);
  img.coverage.assign(npix, 0.0f);

  // Stratification: a cols x rows grid of cells over the pixel, one jittered sample per cell.
  const int cols = static_cast<int>(std::ceil(std::sqrt(static_cast<double>(opt.spp))));
  const int rows = (opt.spp + cols - 1) / cols;
  const float exposure = static_cast<float>(opt.exposure);
  const float inv_spp = 1.0f / static_cast<float>(opt.spp);

  std::atomic<std::size_t> done{0};
  std::mutex progress_mutex;
  tbb::parallel_for(
      tbb::blocked_range2d<int>(0, opt.height, kTileSize, 0, opt.width, kTileSize),
      [&](const tbb::blocked_range2d<int>& tile) {
        for (int y = tile.rows().begin(); y < tile.rows().end(); ++y) {
          for (int x = tile.cols().begin(); x < tile.cols().end(); ++x) {
            const std::size_t pix = static_cast<std::size_t>(y) * opt.width + x;
            Rng rng(opt.seed * 0x9E3779B97F4A7C15ull ^ splitmix64(pix + 1));
            Vector3f sum = Vector3f::Zero();
            int hits = 0;
            for (int s = 0; s < opt.spp; ++s) {
              const float sx = (static_cast<float>(s % cols) + rng.uniform()) / cols;
              const float sy = (static_cast<float>(s / cols) + rng.uniform()) / rows;
              const float px = (2.0f * (x + sx) / opt.width - 1.0f) * tan_half * aspect;
              const float py = (1.0f - 2.0f * (y + sy) / opt.height) * tan_half;
              const Vector3f dir = (forward + px * right + py * up).normalized();
              bool hit = false;
              const Vector3f l = tracer.trace(eye, dir, rng, &hit);
              if (l.allFinite()) sum += l;
              hits += hit ? 1 : 0;
            }
            sum *= inv_spp * exposure;
            img.rgb[3 * pix] = sum.x();
            img.rgb[3 * pix + 1] = sum.y();
            img.rgb[3 * pix + 2] = sum.z();
            img.coverage[pix] = static_cast<float>(hits) * inv_spp;
          }
        }
        const std::size_t n = done.fetch_add(tile.rows().size() * tile.cols().size()) +
                              tile.rows().size() * tile.cols().size();
        if (opt.progress) {
          const std::lock_guard<std::mutex> lock(progress_mutex);
          opt.progress(static_cast<double>(n) / static_cast<double>(npix));
        }
      },
      tbb::simple_partitioner());
  return img;
}

}  // namespace plateau
