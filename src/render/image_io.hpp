// Reading PNG pictures for the renderer's environment.
#pragma once

#include <Eigen/Core>
#include <filesystem>
#include <vector>

namespace plateau::render_detail {

/// A picture decoded to linear sRGB.
struct LinearPicture {
  int width = 0;
  int height = 0;
  /// Rows from top to bottom.
  std::vector<Eigen::Vector3f> pixels;
};

/// Reads an 8-bit PNG (grey, grey+alpha, RGB or RGBA; alpha is ignored) and decodes sRGB to
/// linear. Throws InputError naming the file if it is missing or not a readable PNG.
LinearPicture read_png_linear(const std::filesystem::path& file);

}  // namespace plateau::render_detail
