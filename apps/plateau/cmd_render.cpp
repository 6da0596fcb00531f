// `plateau render` (pictures and movies of soap films) and `plateau plot` (run statistics).

#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "commands.hpp"
#include "plateau/error.hpp"
#include "plateau/io.hpp"
#include "plateau/plot.hpp"
#include "plateau/render.hpp"

namespace plateau::cli {

namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// A one-line progress bar on standard error, drawn only when standard error is a terminal.
class ProgressBar {
 public:
  explicit ProgressBar(std::string label)
      : label_(std::move(label)), enabled_(::isatty(::fileno(stderr)) != 0) {}
  ProgressBar(const ProgressBar&) = delete;
  ProgressBar& operator=(const ProgressBar&) = delete;
  ~ProgressBar() { finish(); }

  // Thread-safe; redraws at most ten times a second.
  void update(double fraction, const std::string& note = {}) {
    if (!enabled_) return;
    const std::lock_guard<std::mutex> lock(mutex_);
    const auto now = Clock::now();
    if (fraction < 1.0 && drawn_ && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    drawn_ = true;
    constexpr int kWidth = 30;
    const double f = std::clamp(fraction, 0.0, 1.0);
    const int filled = static_cast<int>(f * kWidth);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(kWidth, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%% %s\033[K", label_.c_str(), bar.c_str(),
                 static_cast<int>(100.0 * f), note.c_str());
    std::fflush(stderr);
  }

  void finish() {
    if (!enabled_) return;
    const std::lock_guard<std::mutex> lock(mutex_);
    if (drawn_) std::fprintf(stderr, "\n");
    drawn_ = false;
    enabled_ = false;
  }

 private:
  std::string label_;
  bool enabled_;
  bool drawn_ = false;
  Clock::time_point last_{};
  std::mutex mutex_;
};

struct RenderArgs {
  std::string input;
  std::string out;
  int width = 640;
  int height = 480;
  int spp = 16;
  std::uint64_t seed = 1;
  std::string movie;
  int fps = 30;
  int threads = 0;
  CLI::Option* width_opt = nullptr;
  CLI::Option* height_opt = nullptr;
  CLI::Option* spp_opt = nullptr;
  CLI::Option* seed_opt = nullptr;
};

// The `render` key of DIR/scene.json, if the file exists and has one.
std::optional<nlohmann::json> scene_render_key(const fs::path& dir) {
  const fs::path file = dir / "scene.json";
  if (!fs::is_regular_file(file)) return std::nullopt;
  std::ifstream in(file);
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw InputError(file.string() + ": not valid JSON: " + e.what());
  }
  if (!j.is_object() || !j.contains("render")) return std::nullopt;
  return j["render"];
}

RenderOptions options_for(const fs::path& scene_dir, const RenderArgs& a) {
  RenderOptions opt;
  if (const auto render = scene_render_key(scene_dir)) {
    try {
      opt = render_options_from_json(*render, scene_dir);
    } catch (const InputError& e) {
      throw InputError((scene_dir / "scene.json").string() + ": " + e.what());
    }
  }
  const auto check = [](bool ok, const std::string& msg) {
    if (!ok) throw InputError(msg);
  };
  if (a.width_opt->count() > 0) {
    check(a.width >= 1 && a.width <= 16384, "--width: expected an integer in [1, 16384]");
    opt.width = a.width;
  }
  if (a.height_opt->count() > 0) {
    check(a.height >= 1 && a.height <= 16384, "--height: expected an integer in [1, 16384]");
    opt.height = a.height;
  }
  if (a.spp_opt->count() > 0) {
    check(a.spp >= 1 && a.spp <= 65536, "--spp: expected an integer in [1, 65536]");
    opt.spp = a.spp;
  }
  if (a.seed_opt->count() > 0) opt.seed = a.seed;
  return opt;
}

// Number in a file stem `frame_<digits>`, for ordering frames.
std::optional<long long> frame_number(const fs::path& p) {
  const std::string stem = p.stem().string();
  if (stem.size() <= 6) return std::nullopt;
  long long n = 0;
  const char* first = stem.data() + 6;
  const char* last = stem.data() + stem.size();
  const auto [ptr, ec] = std::from_chars(first, last, n);
  if (ec != std::errc() || ptr != last) return std::nullopt;
  return n;
}

std::vector<fs::path> frame_files(const fs::path& dir) {
  std::vector<fs::path> frames;
  const fs::path frames_dir = dir / "frames";
  std::error_code ec;
  if (fs::is_directory(frames_dir, ec)) {
    for (const auto& entry : fs::directory_iterator(frames_dir)) {
      const fs::path& p = entry.path();
      const std::string name = p.filename().string();
      if (entry.is_regular_file() && name.starts_with("frame_") && p.extension() == ".ply") {
        frames.push_back(p);
      }
    }
  }
  if (frames.empty()) {
    throw InputError(dir.string() + ": not a run directory (no frames/frame_*.ply files)");
  }
  std::sort(frames.begin(), frames.end(), [](const fs::path& x, const fs::path& y) {
    const auto nx = frame_number(x);
    const auto ny = frame_number(y);
    if (nx && ny && *nx != *ny) return *nx < *ny;
    return x.filename() < y.filename();
  });
  return frames;
}

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void render_one_mesh(const fs::path& mesh_file, const RenderArgs& a) {
  if (!a.movie.empty()) throw InputError("--movie: needs a run directory, not a mesh file");
  // A frame of a run directory takes the run's render settings.
  fs::path scene_dir = mesh_file.parent_path();
  if (scene_dir.filename() == "frames" && !fs::exists(scene_dir / "scene.json")) {
    scene_dir = scene_dir.parent_path();
  }
  RenderOptions opt = options_for(scene_dir, a);
  const fs::path out =
      a.out.empty() ? fs::path(mesh_file).replace_extension(".png") : fs::path(a.out);
  const MeshData mesh = read_mesh(mesh_file);
  const auto start = Clock::now();
  ProgressBar bar("rendering");
  constexpr double kLongRenderSamples = 2e6;
  if (static_cast<double>(opt.width) * opt.height * opt.spp >= kLongRenderSamples) {
    opt.progress = [&bar](double f) { bar.update(f); };
  }
  const Image img = render_films(mesh, opt);
  bar.finish();
  if (out.has_parent_path()) fs::create_directories(out.parent_path());
  write_png(out, img);
  std::printf("wrote %s (%dx%d, %d spp, %.2f s)\n", out.string().c_str(), opt.width, opt.height,
              opt.spp, seconds_since(start));
}

void render_run_directory(const fs::path& dir, const RenderArgs& a) {
  const RenderOptions opt = options_for(dir, a);
  const std::vector<fs::path> frames = frame_files(dir);
  const fs::path out_dir = a.out.empty() ? dir / "render" : fs::path(a.out);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw IoError(out_dir.string() + ": cannot create the directory: " + ec.message());
  std::vector<fs::path> pngs(frames.size());
  for (std::size_t i = 0; i < frames.size(); ++i) {
    pngs[i] = out_dir / fs::path(frames[i].filename()).replace_extension(".png");
  }
  const auto start = Clock::now();
  ProgressBar bar("rendering");
  std::atomic<std::size_t> done{0};
  const std::size_t total = frames.size();
  bar.update(0.0, "0/" + std::to_string(total) + " frames");
  tbb::parallel_for(std::size_t{0}, total, [&](std::size_t i) {
    const MeshData mesh = read_mesh(frames[i]);
    write_png(pngs[i], render_films(mesh, opt));
    const std::size_t n = done.fetch_add(1) + 1;
    bar.update(static_cast<double>(n) / static_cast<double>(total),
               std::to_string(n) + "/" + std::to_string(total) + " frames");
  });
  bar.finish();
  std::printf("rendered %zu frames to %s (%dx%d, %d spp, %.2f s)\n", total,
              out_dir.string().c_str(), opt.width, opt.height, opt.spp, seconds_since(start));
  if (!a.movie.empty()) {
    encode_movie(pngs, a.movie, a.fps);
    std::printf("wrote %s (%zu frames at %d fps)\n", a.movie.c_str(), total, a.fps);
  }
}

void run_render(const RenderArgs& a) {
  if (a.threads < 0) throw InputError("--threads: expected a non-negative integer");
  if (a.fps < 1 || a.fps > 240) throw InputError("--fps: expected an integer in [1, 240]");
  std::optional<tbb::global_control> limit;
  if (a.threads > 0) {
    limit.emplace(tbb::global_control::max_allowed_parallelism,
                  static_cast<std::size_t>(a.threads));
  }
  const fs::path input(a.input);
  std::error_code ec;
  if (fs::is_directory(input, ec)) {
    render_run_directory(input, a);
  } else if (fs::is_regular_file(input, ec)) {
    render_one_mesh(input, a);
  } else {
    throw InputError(a.input + ": no such mesh file or run directory");
  }
}

}  // namespace

void register_render_command(CLI::App& app) {
  auto args = std::make_shared<RenderArgs>();
  CLI::App* cmd = app.add_subcommand(
      "render", "Render soap films with thin-film interference colours (one mesh or a whole run)");
  cmd->add_option("input", args->input, "a mesh file (.ply) or a run directory with frames/")
      ->required();
  cmd->add_option("--out,-o", args->out,
                  "output PNG for a mesh (default: beside it, .png), or output directory for a "
                  "run (default: DIR/render)");
  args->width_opt = cmd->add_option("--width", args->width, "image width in pixels (640)");
  args->height_opt = cmd->add_option("--height", args->height, "image height in pixels (480)");
  args->spp_opt = cmd->add_option("--spp", args->spp, "samples per pixel (16)");
  args->seed_opt = cmd->add_option("--seed", args->seed, "random seed (1)");
  cmd->add_option("--movie", args->movie, "encode the rendered frames of a run into this movie");
  cmd->add_option("--fps", args->fps, "frames per second of the movie (30)");
  cmd->add_option("--threads", args->threads, "worker threads (0: all cores)");
  cmd->callback([args] { run_render(*args); });
}

void register_plot_command(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  auto out = std::make_shared<std::string>();
  auto scaling = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "plot", "Plot area, volume drift, Plateau angle errors and kinetic energy of a run, or the scaling benchmark");
  cmd->add_option("dir", *dir, "run directory holding stats.csv (and summary.json)");
  cmd->add_option("--scaling", *scaling,
                  "plot time per step against vertices and regions from `plateau bench --scaling --json` output");
  cmd->add_option("--out,-o", *out, "output directory for the plots (default: DIR/plots, or beside the --scaling file)");
  cmd->callback([dir, out, scaling] {
    if (dir->empty() == scaling->empty()) {
      throw InputError("plot: give a run directory or --scaling FILE (one of the two)");
    }
    if (!scaling->empty()) {
      for (const auto& f : write_scaling_plots(*scaling, *out)) std::printf("wrote %s\n", f.string().c_str());
      return;
    }
    if (!fs::is_directory(*dir)) throw InputError(*dir + ": not a directory");
    const auto files = write_plots(*dir, *out);
    for (const auto& f : files) std::printf("wrote %s\n", f.string().c_str());
  });
}

}  // namespace plateau::cli
