#include <algorithm>
#include <cctype>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "io/io_common.hpp"
#include "plateau/error.hpp"
#include "plateau/io.hpp"

namespace plateau {

namespace {

using io_detail::LineScanner;
using io_detail::quote_text;
using io_detail::Tokens;

std::string at(const std::string& file, int line) {
  return file + ":" + std::to_string(line);
}

/// A face corner whose positive index refers past the vertices defined so far; checked once the
/// whole file has been read.
struct PendingIndex {
  std::size_t face;
  std::int64_t written;
  int line;
};

/// Parses the vertex part of a face corner `v`, `v/t`, `v//n` or `v/t/n`.
bool corner_index(std::string_view corner, std::int64_t& v) {
  std::size_t slash = corner.find('/');
  if (!io_detail::parse_int(corner.substr(0, slash), v)) return false;
  int parts = 1;
  while (slash != std::string_view::npos) {
    corner.remove_prefix(slash + 1);
    ++parts;
    slash = corner.find('/');
    const std::string_view part = corner.substr(0, slash);
    std::int64_t ignored = 0;
    if (!part.empty() && !io_detail::parse_int(part, ignored)) return false;
  }
  return parts <= 3;
}

void read_vertex(const std::string& file, int line, Tokens& tok, MeshData& mesh) {
  const std::size_t vertex = mesh.positions.size();
  const auto where = [&] { return at(file, line) + ": vertex " + std::to_string(vertex); };
  double values[7] = {};
  int n = 0;
  std::string_view token;
  while (tok.next(token)) {
    if (n == 7) {
      throw InputError(where() +
                       ": too many values on a 'v' line; expected 'v x y z' "
                       "(optionally followed by w, or by r g b)");
    }
    const auto res = io_detail::parse_real(token, values[n]);
    if (res == io_detail::ParseReal::NotANumber) {
      throw InputError(where() + ": expected a number, found " + quote_text(token));
    }
    if (res == io_detail::ParseReal::OutOfRange) {
      throw InputError(where() + ": value " + quote_text(token) + " is out of range for a double");
    }
    ++n;
  }
  if (n != 3 && n != 4 && n != 6 && n != 7) {
    throw InputError(where() + ": found " + std::to_string(n) +
                     " values; expected 'v x y z' (optionally followed by w, or by r g b)");
  }
  const Vec3 p(values[0], values[1], values[2]);
  io_detail::check_position(where, p);
  if (mesh.positions.size() >= static_cast<std::size_t>(std::numeric_limits<Index>::max())) {
    throw InputError(where() + ": too many vertices");
  }
  mesh.positions.push_back(p);
}

void read_face(const std::string& file, int line, Tokens& tok, MeshData& mesh,
               std::vector<PendingIndex>& pending) {
  const std::size_t face = mesh.triangles.size();
  const auto where = [&] { return at(file, line) + ": face " + std::to_string(face); };
  const auto defined = static_cast<std::int64_t>(mesh.positions.size());
  std::vector<std::string_view> corners;
  std::string_view token;
  while (tok.next(token)) corners.push_back(token);
  if (corners.size() != 3) {
    throw InputError(where() + ": face has " + std::to_string(corners.size()) +
                     " vertices; expected 3 (only triangles are supported; triangulate the mesh "
                     "before export)");
  }
  Tri tri{};
  for (std::size_t k = 0; k < 3; ++k) {
    std::int64_t v = 0;
    if (!corner_index(corners[k], v)) {
      throw InputError(where() + ": face corner " + quote_text(corners[k]) +
                       " is not an index; expected v, v/t, v//n or v/t/n with integers");
    }
    std::int64_t resolved = 0;
    if (v == 0) {
      throw InputError(where() +
                       ": vertex index 0 is invalid; OBJ indices start at 1 (or count "
                       "back from -1)");
    }
    if (v < 0) {
      resolved = defined + v;
      if (resolved < 0) {
        throw InputError(where() + ": vertex index " + std::to_string(v) +
                         " is out of range; only " + std::to_string(defined) +
                         " vertices are defined before this line");
      }
    } else {
      resolved = v - 1;
      if (resolved >= defined) pending.push_back({face, v, line});
      if (resolved >= std::numeric_limits<Index>::max()) {
        throw InputError(where() + ": vertex index " + std::to_string(v) + " is out of range");
      }
    }
    tri[k] = static_cast<Index>(resolved);
  }
  io_detail::check_distinct(where, tri);
  mesh.triangles.push_back(tri);
  mesh.face_lines.push_back(line);
}

void read_labels(const std::string& obj_name, const std::filesystem::path& labels, MeshData& mesh) {
  const std::string name = labels.string();
  const std::string data = io_detail::read_whole_file(labels);
  const std::size_t faces = mesh.triangles.size();
  mesh.labels.reserve(faces);
  LineScanner sc(data);
  std::string_view line;
  while (sc.next(line)) {
    const std::size_t hash = line.find('#');
    Tokens tok(line.substr(0, hash));
    if (tok.empty()) continue;
    const std::size_t face = mesh.labels.size();
    const int ln = sc.line();
    const auto where = [&] { return at(name, ln) + ": face " + std::to_string(face); };
    if (mesh.labels.size() == faces) {
      throw InputError(at(name, sc.line()) + ": more label lines than faces: " + obj_name +
                       " has " + std::to_string(faces) +
                       " faces; expected one line 'front back'"
                       " per face");
    }
    std::string_view a, b;
    std::int64_t front = 0, back = 0;
    tok.next(a);
    if (!io_detail::parse_int(a, front)) {
      throw InputError(where() + ": expected an integer front label, found " + quote_text(a));
    }
    if (!tok.next(b)) {
      throw InputError(where() + ": expected 'front back', found only one label");
    }
    if (!io_detail::parse_int(b, back)) {
      throw InputError(where() + ": expected an integer back label, found " + quote_text(b));
    }
    if (!tok.empty()) {
      throw InputError(where() + ": unexpected text " + quote_text(tok.rest()) +
                       " after the two labels");
    }
    const Label f = io_detail::checked_label(where, "front", front);
    const Label g = io_detail::checked_label(where, "back", back);
    mesh.labels.push_back({f, g});
  }
  if (mesh.labels.size() != faces) {
    throw InputError(at(name, sc.next_line()) + ": only " + std::to_string(mesh.labels.size()) +
                     " label lines for the " + std::to_string(faces) + " faces of " + obj_name +
                     "; expected one line 'front back' per face");
  }
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

}  // namespace

MeshData read_obj(const std::filesystem::path& obj, const std::filesystem::path& labels) {
  const std::string name = obj.string();
  const std::string data = io_detail::read_whole_file(obj);
  MeshData mesh;
  mesh.source = name;
  std::vector<PendingIndex> pending;
  LineScanner sc(data);
  std::string_view line;
  while (sc.next(line)) {
    Tokens tok(line);
    std::string_view kw;
    if (!tok.next(kw) || kw.front() == '#') continue;
    if (kw == "v") {
      read_vertex(name, sc.line(), tok, mesh);
    } else if (kw == "f") {
      read_face(name, sc.line(), tok, mesh, pending);
    }
  }
  const auto total = static_cast<std::int64_t>(mesh.positions.size());
  for (const PendingIndex& p : pending) {
    if (p.written > total) {
      throw InputError(at(name, p.line) + ": face " + std::to_string(p.face) + ": vertex index " +
                       std::to_string(p.written) + " is out of range; the file has " +
                       std::to_string(total) + " vertices (valid indices 1.." +
                       std::to_string(total) + " or -1..-" + std::to_string(total) + ")");
    }
  }
  read_labels(name, labels, mesh);
  return mesh;
}

MeshData read_mesh(const std::filesystem::path& file, const std::filesystem::path& labels) {
  const std::string ext = lower(file.extension().string());
  if (ext == ".ply") {
    if (!labels.empty()) {
      throw InputError(file.string() + ": a label file (" + labels.string() +
                       ") is only used with .obj meshes; PLY files carry their labels");
    }
    return read_ply(file);
  }
  if (ext == ".obj") {
    std::filesystem::path label_file = labels;
    if (label_file.empty()) label_file = std::filesystem::path(file).replace_extension(".labels");
    return read_obj(file, label_file);
  }
  throw InputError(file.string() + ": unknown mesh format " +
                   quote_text(file.extension().string()) + "; expected a .ply or .obj file");
}

}  // namespace plateau
