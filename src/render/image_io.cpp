#include "render/image_io.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include "plateau/atomic_file.hpp"
#include "plateau/error.hpp"
#include "plateau/render.hpp"

// The stb codecs are compiled here with internal linkage, so that no other translation unit of
// the program can clash with their symbols.
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#define STBI_NO_STDIO
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WRITE_NO_STDIO
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#include <stb/stb_image.h>
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop

namespace plateau {

namespace {

void append_bytes(void* context, void* data, int size) {
  auto* out = static_cast<std::string*>(context);
  out->append(static_cast<const char*>(data), static_cast<std::size_t>(size));
}

float srgb_decode(float v) {
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

}  // namespace

double srgb_encode(double linear) {
  const double c = std::clamp(linear, 0.0, 1.0);
  return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

std::vector<std::uint8_t> to_srgb8(const Image& image) {
  std::vector<std::uint8_t> out(image.rgb.size());
  for (std::size_t i = 0; i < image.rgb.size(); ++i) {
    const double v = std::isfinite(image.rgb[i]) ? image.rgb[i] : 0.0;
    out[i] = static_cast<std::uint8_t>(std::lround(255.0 * srgb_encode(v)));
  }
  return out;
}

void write_png(const std::filesystem::path& file, const Image& image) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgb.size() != 3 * static_cast<std::size_t>(image.width) * image.height) {
    throw IoError(file.string() + ": cannot write an empty or inconsistent image");
  }
  const std::vector<std::uint8_t> bytes = to_srgb8(image);
  std::string png;
  const int ok = stbi_write_png_to_func(append_bytes, &png, image.width, image.height, 3,
                                        bytes.data(), 3 * image.width);
  if (ok == 0) throw IoError(file.string() + ": PNG encoding failed");
  write_file_atomic(file, png);
}

namespace render_detail {

LinearPicture read_png_linear(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(file.string() + ": cannot open the environment image");
  const std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  int w = 0;
  int h = 0;
  int channels = 0;
  unsigned char* pixels =
      stbi_load_from_memory(reinterpret_cast<const unsigned char*>(data.data()),
                            static_cast<int>(data.size()), &w, &h, &channels, 3);
  if (pixels == nullptr) {
    throw InputError(file.string() + ": not a readable PNG (" + stbi_failure_reason() + ")");
  }
  LinearPicture pic;
  pic.width = w;
  pic.height = h;
  pic.pixels.resize(static_cast<std::size_t>(w) * h);
  for (std::size_t i = 0; i < pic.pixels.size(); ++i) {
    pic.pixels[i] = {srgb_decode(pixels[3 * i] / 255.0f), srgb_decode(pixels[3 * i + 1] / 255.0f),
                     srgb_decode(pixels[3 * i + 2] / 255.0f)};
  }
  stbi_image_free(pixels);
  return pic;
}

}  // namespace render_detail

}  // namespace plateau
