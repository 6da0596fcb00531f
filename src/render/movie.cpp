#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <string>
#include <system_error>

#include "plateau/error.hpp"
#include "plateau/render.hpp"
#include "render/process.hpp"

namespace plateau {

namespace {

namespace fs = std::filesystem;

// A directory removed with its content when the object goes away.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    const fs::path base = fs::temp_directory_path();
    for (int attempt = 0; attempt < 100; ++attempt) {
      const fs::path p = base / ("plateau-movie-" + std::to_string(::getpid()) + "-" +
                                 std::to_string(counter.fetch_add(1)));
      std::error_code ec;
      if (fs::create_directory(p, ec)) {
        path_ = p;
        return;
      }
    }
    throw IoError("cannot create a temporary directory in " + base.string());
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  [[nodiscard]] const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

bool has_encoder(const fs::path& ffmpeg, const std::string& name) {
  std::string listing;
  if (render_detail::run_process({ffmpeg.string(), "-hide_banner", "-encoders"}, &listing, true) !=
      0) {
    return false;
  }
  return listing.find(" " + name + " ") != std::string::npos;
}

}  // namespace

void encode_movie(const std::vector<fs::path>& frames, const fs::path& movie, int fps) {
  if (frames.empty()) throw InputError(movie.string() + ": no frames to encode");
  if (fps < 1 || fps > 240) throw InputError("--fps: expected an integer in [1, 240]");
  const auto ffmpeg = render_detail::find_executable("ffmpeg");
  if (!ffmpeg) {
    throw IoError("cannot make " + movie.string() +
                  ": ffmpeg was not found on PATH (install it, e.g. `apt install ffmpeg`); the "
                  "PNG frames are in " +
                  frames.front().parent_path().string());
  }
  // ffmpeg reads numbered pictures: link the frames under consecutive names.
  const TempDir tmp;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%06zu.png", i);
    std::error_code ec;
    fs::create_symlink(fs::absolute(frames[i]), tmp.path() / name, ec);
    if (ec) throw IoError(tmp.path().string() + ": cannot link frame: " + ec.message());
  }
  const fs::path target = fs::absolute(movie);
  if (target.has_parent_path()) fs::create_directories(target.parent_path());
  std::string partial_name = ".";
  partial_name += target.stem().string();
  partial_name += ".partial-";
  partial_name += std::to_string(::getpid());
  partial_name += target.extension().string();
  const fs::path partial = target.parent_path() / partial_name;
  std::vector<std::string> args = {ffmpeg->string(),
                                   "-hide_banner",
                                   "-loglevel",
                                   "error",
                                   "-y",
                                   "-framerate",
                                   std::to_string(fps),
                                   "-i",
                                   (tmp.path() / "frame_%06d.png").string(),
                                   "-vf",
                                   "pad=ceil(iw/2)*2:ceil(ih/2)*2"};
  if (has_encoder(*ffmpeg, "libx264")) {
    args.insert(args.end(), {"-c:v", "libx264", "-pix_fmt", "yuv420p", "-crf", "18"});
  } else {
    args.insert(args.end(), {"-c:v", "mpeg4", "-q:v", "3", "-pix_fmt", "yuv420p"});
  }
  args.push_back(partial.string());
  const int rc = render_detail::run_process(args);
  std::error_code ec;
  if (rc != 0) {
    fs::remove(partial, ec);
    throw IoError(movie.string() + ": ffmpeg failed (exit status " + std::to_string(rc) + ")");
  }
  fs::rename(partial, target, ec);
  if (ec) {
    const std::string reason = ec.message();
    fs::remove(partial, ec);
    throw IoError(movie.string() + ": cannot move the encoded movie into place: " + reason);
  }
}

}  // namespace plateau
