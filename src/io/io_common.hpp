// Helpers shared by the mesh readers: loading a file, scanning text, parsing numbers and the
// checks every reader applies to coordinates and labels.
#pragma once

#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <string_view>
#include <system_error>

#include "plateau/error.hpp"
#include "plateau/io.hpp"
#include "plateau/types.hpp"

namespace plateau::io_detail {

/// The whole content of `file`. Throws InputError if it does not exist, is not a regular file or
/// cannot be read.
inline std::string read_whole_file(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  const auto status = std::filesystem::status(file, ec);
  if (ec || !std::filesystem::exists(status)) {
    throw InputError(name + ": cannot open: no such file");
  }
  if (!std::filesystem::is_regular_file(status)) {
    throw InputError(name + ": cannot open: not a regular file");
  }
  std::ifstream in(file, std::ios::binary);
  if (!in) throw InputError(name + ": cannot open for reading");
  const auto size = std::filesystem::file_size(file, ec);
  if (ec) throw InputError(name + ": cannot determine the file size: " + ec.message());
  std::string content(static_cast<std::size_t>(size), '\0');
  in.read(content.data(), static_cast<std::streamsize>(size));
  if (static_cast<std::uintmax_t>(in.gcount()) != size) {
    throw InputError(name + ": read error (the file changed while it was read?)");
  }
  return content;
}

/// `text` in single quotes for a message, shortened and with unprintable bytes escaped.
inline std::string quote_text(std::string_view text) {
  constexpr std::size_t kMax = 40;
  std::string out = "'";
  for (std::size_t i = 0; i < text.size() && i < kMax; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      static constexpr char kHex[] = "0123456789abcdef";
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (text.size() > kMax) out += "...";
  out += "'";
  return out;
}

/// A number printed for a message (shortest form that reads back exactly).
inline std::string number_text(double v) {
  char buf[64];
  const auto res = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, res.ptr);
}

inline bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v';
}

/// Parses all of `token` as a decimal integer (an optional leading '+' is allowed).
inline bool parse_int(std::string_view token, std::int64_t& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  const auto res = std::from_chars(token.data(), end, value);
  return res.ec == std::errc() && res.ptr == end;
}

enum class ParseReal { Ok, NotANumber, OutOfRange };

/// Parses all of `token` as a real number (decimal or scientific; nan and inf are accepted here
/// and rejected by the range checks).
inline ParseReal parse_real(std::string_view token, double& value) {
  if (token.size() > 1 && token[0] == '+' && token[1] != '-') token.remove_prefix(1);
  const char* end = token.data() + token.size();
  const auto res = std::from_chars(token.data(), end, value, std::chars_format::general);
  if (res.ptr != end || token.empty()) return ParseReal::NotANumber;
  if (res.ec == std::errc::result_out_of_range) return ParseReal::OutOfRange;
  if (res.ec != std::errc()) return ParseReal::NotANumber;
  return ParseReal::Ok;
}

/// Checks one coordinate (or velocity component) of a vertex. `where()` gives the place that
/// prefixes the message; it is only called on failure.
template <class Where>
void check_coordinate(const Where& where, std::string_view what, char axis, double v,
                      bool limit_magnitude) {
  if (!std::isfinite(v)) {
    throw InputError(where() + ": " + std::string(what) + " " + axis + " is " + number_text(v) +
                     "; expected a finite number");
  }
  if (limit_magnitude && std::abs(v) > kMaxAbsCoordinate) {
    throw InputError(where() + ": " + std::string(what) + " " + axis + " = " + number_text(v) +
                     " is too large; coordinates must lie within +-" +
                     number_text(kMaxAbsCoordinate));
  }
}

template <class Where>
void check_position(const Where& where, const Vec3& p) {
  for (int k = 0; k < 3; ++k) check_coordinate(where, "coordinate", "xyz"[k], p[k], true);
}

/// Checks a label read from a file and converts it; `side` is "front" or "back".
template <class Where>
Label checked_label(const Where& where, std::string_view side, std::int64_t v) {
  if (v < 0) {
    throw InputError(where() + ": label " + std::string(side) + " = " + std::to_string(v) +
                     " is negative; labels are region numbers >= 0");
  }
  if (v > std::numeric_limits<Label>::max()) {
    throw InputError(where() + ": label " + std::string(side) + " = " + std::to_string(v) +
                     " is too large; the limit is " +
                     std::to_string(std::numeric_limits<Label>::max()));
  }
  return static_cast<Label>(v);
}

/// Checks that a triangle's three vertex indices are distinct.
template <class Where>
void check_distinct(const Where& where, const Tri& t) {
  for (int a = 0; a < 3; ++a) {
    for (int b = a + 1; b < 3; ++b) {
      if (t[a] == t[b]) {
        throw InputError(where() + ": vertex " + std::to_string(t[a]) +
                         " appears twice in the face (" + std::to_string(t[0]) + " " +
                         std::to_string(t[1]) + " " + std::to_string(t[2]) +
                         "); a face needs three distinct vertices");
      }
    }
  }
}

/// Walks the lines of a text, numbering them from 1; line ends "\n" and "\r\n" are accepted.
class LineScanner {
 public:
  explicit LineScanner(std::string_view text, std::size_t start = 0, int first_line = 1)
      : text_(text), pos_(start), next_line_(first_line) {}

  /// Moves to the next line; false at the end of the text.
  bool next(std::string_view& line) {
    if (pos_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', pos_);
    std::size_t after = end == std::string_view::npos ? text_.size() : end + 1;
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(pos_, end - pos_);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos_ = after;
    line_ = next_line_++;
    return true;
  }
  /// The number of the line last returned by next().
  [[nodiscard]] int line() const { return line_; }
  /// The number the next line would have (the line after the end at the end of the text).
  [[nodiscard]] int next_line() const { return next_line_; }
  [[nodiscard]] std::size_t position() const { return pos_; }

 private:
  std::string_view text_;
  std::size_t pos_;
  int next_line_;
  int line_ = 0;
};

/// Splits one line into whitespace-separated tokens.
class Tokens {
 public:
  explicit Tokens(std::string_view line) : line_(line) {}
  bool next(std::string_view& token) {
    while (pos_ < line_.size() && is_space(line_[pos_])) ++pos_;
    if (pos_ >= line_.size()) return false;
    const std::size_t start = pos_;
    while (pos_ < line_.size() && !is_space(line_[pos_])) ++pos_;
    token = line_.substr(start, pos_ - start);
    return true;
  }
  [[nodiscard]] bool empty() {
    while (pos_ < line_.size() && is_space(line_[pos_])) ++pos_;
    return pos_ >= line_.size();
  }
  /// Everything not yet consumed, without leading blanks.
  [[nodiscard]] std::string_view rest() {
    (void)empty();
    return line_.substr(pos_);
  }
  /// The number of tokens not yet consumed.
  [[nodiscard]] std::size_t remaining() const {
    std::size_t n = 0;
    Tokens copy = *this;
    std::string_view t;
    while (copy.next(t)) ++n;
    return n;
  }

 private:
  std::string_view line_;
  std::size_t pos_ = 0;
};

}  // namespace plateau::io_detail
