#include <algorithm>
#include <array>
#include <bit>
#include <charconv>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "io/io_common.hpp"
#include "plateau/atomic_file.hpp"
#include "plateau/error.hpp"
#include "plateau/io.hpp"

namespace plateau {

namespace {

using io_detail::LineScanner;
using io_detail::quote_text;
using io_detail::Tokens;

// ---- header model ------------------------------------------------------------------------------

enum class Type : std::uint8_t { I8, U8, I16, U16, I32, U32, F32, F64 };

struct TypeInfo {
  std::string_view name;
  std::string_view alias;
  std::size_t size;
  bool is_int;
  std::int64_t min;
  std::int64_t max;
};

constexpr std::array<TypeInfo, 8> kTypes{{
    {"char", "int8", 1, true, -128, 127},
    {"uchar", "uint8", 1, true, 0, 255},
    {"short", "int16", 2, true, -32768, 32767},
    {"ushort", "uint16", 2, true, 0, 65535},
    {"int", "int32", 4, true, std::numeric_limits<std::int32_t>::min(),
     std::numeric_limits<std::int32_t>::max()},
    {"uint", "uint32", 4, true, 0, std::numeric_limits<std::uint32_t>::max()},
    {"float", "float32", 4, false, 0, 0},
    {"double", "float64", 8, false, 0, 0},
}};

const TypeInfo& info(Type t) {
  return kTypes[static_cast<std::size_t>(t)];
}

bool lookup_type(std::string_view name, Type& out) {
  for (std::size_t i = 0; i < kTypes.size(); ++i) {
    if (kTypes[i].name == name || kTypes[i].alias == name) {
      out = static_cast<Type>(i);
      return true;
    }
  }
  return false;
}

/// What the reader does with a property.
enum class Role { Skip, X, Y, Z, Constrained, Vx, Vy, Vz, Scalar, VertexIndices, Front, Back };

struct Property {
  std::string name;
  Type type = Type::F64;  // the item type for lists
  bool is_list = false;
  Type count_type = Type::U8;
  int line = 0;
  Role role = Role::Skip;
  std::size_t slot = 0;  // column of vertex_scalars for Role::Scalar
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  int line = 0;
  std::vector<Property> props;
};

enum class Encoding { Ascii, BinaryLittle, BinaryBig };

struct Header {
  Encoding encoding = Encoding::Ascii;
  std::vector<Element> elements;
  std::size_t data_offset = 0;
  int data_line = 0;                  // number of the first line after end_header
  int end_line = 0;                   // line of end_header
  std::vector<std::string> comments;  // text of the comment lines, in order
};

std::string plural(const std::string& element) {
  if (element == "vertex") return "vertices";
  if (element == "face") return "faces";
  return "'" + element + "' elements";
}

[[noreturn]] void header_error(const std::string& file, int line, const std::string& what) {
  throw InputError(file + ":" + std::to_string(line) + ": " + what);
}

Header parse_header(const std::string& file, std::string_view data) {
  LineScanner sc(data);
  std::string_view line;
  if (data.empty())
    header_error(file, 1, "file is empty; expected a PLY header starting with 'ply'");
  sc.next(line);
  if (line != "ply") {
    header_error(file, 1,
                 "not a PLY file: the first line is " + quote_text(line) + ", expected 'ply'");
  }
  Header h;
  bool have_format = false;
  bool ended = false;
  while (sc.next(line)) {
    const int ln = sc.line();
    Tokens tok(line);
    std::string_view kw;
    if (!tok.next(kw)) continue;
    if (kw == "comment") {
      h.comments.emplace_back(tok.rest());
      continue;
    }
    if (kw == "obj_info") continue;
    if (kw == "end_header") {
      if (!tok.empty())
        header_error(file, ln, "unexpected text after end_header: " + quote_text(tok.rest()));
      h.data_offset = sc.position();
      h.data_line = sc.next_line();
      h.end_line = ln;
      ended = true;
      break;
    }
    if (kw == "format") {
      if (have_format) header_error(file, ln, "second format line; expected exactly one");
      std::string_view enc, version;
      if (!tok.next(enc) || !tok.next(version) || !tok.empty()) {
        header_error(
            file, ln,
            "malformed format line " + quote_text(line) + "; expected 'format <encoding> 1.0'");
      }
      if (enc == "ascii") {
        h.encoding = Encoding::Ascii;
      } else if (enc == "binary_little_endian") {
        h.encoding = Encoding::BinaryLittle;
      } else if (enc == "binary_big_endian") {
        h.encoding = Encoding::BinaryBig;
      } else {
        header_error(file, ln,
                     "unsupported format " + quote_text(enc) +
                         "; expected ascii, binary_little_endian or binary_big_endian");
      }
      if (version != "1.0") {
        header_error(file, ln, "unsupported PLY version " + quote_text(version) + "; expected 1.0");
      }
      have_format = true;
      continue;
    }
    if (kw == "element") {
      if (!have_format) header_error(file, ln, "element before the format line");
      std::string_view name, count;
      if (!tok.next(name) || !tok.next(count) || !tok.empty()) {
        header_error(
            file, ln,
            "malformed element line " + quote_text(line) + "; expected 'element <name> <count>'");
      }
      std::int64_t n = 0;
      if (!io_detail::parse_int(count, n) || n < 0) {
        header_error(file, ln,
                     "element count " + quote_text(count) + " is not a non-negative integer");
      }
      for (const Element& e : h.elements) {
        if (e.name == name) {
          header_error(file, ln,
                       "element " + quote_text(name) + " declared twice (first on line " +
                           std::to_string(e.line) + ")");
        }
      }
      h.elements.push_back(Element{std::string(name), static_cast<std::uint64_t>(n), ln, {}});
      continue;
    }
    if (kw == "property") {
      if (h.elements.empty()) header_error(file, ln, "property before any element line");
      Property p;
      p.line = ln;
      std::string_view first, name;
      if (!tok.next(first)) header_error(file, ln, "property line without a type");
      if (first == "list") {
        std::string_view count_type, item_type;
        if (!tok.next(count_type) || !tok.next(item_type) || !tok.next(name) || !tok.empty()) {
          header_error(file, ln,
                       "malformed list property " + quote_text(line) +
                           "; expected 'property list <count type> <item type> <name>'");
        }
        if (!lookup_type(count_type, p.count_type) || !info(p.count_type).is_int) {
          header_error(file, ln,
                       "list count type " + quote_text(count_type) +
                           " is not an integer type; expected uchar, ushort, uint, "
                           "char, short or int");
        }
        if (!lookup_type(item_type, p.type)) {
          header_error(file, ln,
                       "unknown property type " + quote_text(item_type) +
                           "; expected char, uchar, short, ushort, int, uint, float "
                           "or double");
        }
        p.is_list = true;
      } else {
        if (!lookup_type(first, p.type)) {
          header_error(file, ln,
                       "unknown property type " + quote_text(first) +
                           "; expected char, uchar, short, ushort, int, uint, float, "
                           "double or list");
        }
        if (!tok.next(name) || !tok.empty()) {
          header_error(file, ln,
                       "malformed property line " + quote_text(line) +
                           "; expected 'property <type> <name>'");
        }
      }
      p.name = std::string(name);
      Element& e = h.elements.back();
      for (const Property& q : e.props) {
        if (q.name == p.name) {
          header_error(file, ln,
                       "property " + quote_text(name) + " declared twice in element " +
                           quote_text(e.name) + " (first on line " + std::to_string(q.line) + ")");
        }
      }
      e.props.push_back(std::move(p));
      continue;
    }
    header_error(file, ln,
                 "unknown header keyword " + quote_text(kw) +
                     "; expected format, comment, obj_info, element, property or "
                     "end_header");
  }
  if (!ended) {
    header_error(file, sc.line(), "header has no end_header line");
  }
  if (!have_format) header_error(file, h.end_line, "header has no format line");
  return h;
}

/// Assigns roles to the properties of the vertex and face elements and checks what is required.
/// Returns the names of the extra vertex scalars, in slot order.
std::vector<std::string> assign_roles(const std::string& file, Header& h) {
  Element* vertex = nullptr;
  Element* face = nullptr;
  for (Element& e : h.elements) {
    if (e.name == "vertex") vertex = &e;
    if (e.name == "face") face = &e;
  }
  if (vertex == nullptr) {
    header_error(file, h.end_line, "the header has no 'element vertex'; a mesh needs vertices");
  }
  if (face == nullptr) {
    header_error(file, h.end_line,
                 "the header has no 'element face'; a Plateau mesh needs labelled triangles");
  }
  constexpr auto kMaxCount = static_cast<std::uint64_t>(std::numeric_limits<Index>::max());
  for (const Element* e : {vertex, face}) {
    if (e->count > kMaxCount) {
      header_error(file, e->line,
                   "element count " + std::to_string(e->count) + " is too large; at most " +
                       std::to_string(kMaxCount) + " " + plural(e->name) + " are supported");
    }
  }

  auto need_scalar = [&](const Property& p, bool integer, const char* what) {
    if (p.is_list) {
      header_error(file, p.line,
                   "property " + quote_text(p.name) + " is a list; a " + std::string(what) +
                       " must be a scalar property");
    }
    if (integer && !info(p.type).is_int) {
      header_error(file, p.line,
                   "property " + quote_text(p.name) + " has type " +
                       std::string(info(p.type).name) + "; a " + what +
                       " needs an integer type (char, uchar, short, ushort, int "
                       "or uint)");
    }
  };

  std::vector<std::string> scalars;
  bool seen[7] = {};
  for (Property& p : vertex->props) {
    static constexpr std::array<std::pair<std::string_view, Role>, 7> kNamed{{
        {"x", Role::X},
        {"y", Role::Y},
        {"z", Role::Z},
        {"constrained", Role::Constrained},
        {"vx", Role::Vx},
        {"vy", Role::Vy},
        {"vz", Role::Vz},
    }};
    bool named = false;
    for (std::size_t k = 0; k < kNamed.size(); ++k) {
      if (p.name == kNamed[k].first) {
        const bool flag = kNamed[k].second == Role::Constrained;
        need_scalar(p, flag, flag ? "constrained flag" : "vertex coordinate");
        p.role = kNamed[k].second;
        seen[k] = true;
        named = true;
      }
    }
    if (!named && !p.is_list) {
      p.role = Role::Scalar;
      p.slot = scalars.size();
      scalars.push_back(p.name);
    }
  }
  for (int k = 0; k < 3; ++k) {
    if (!seen[k]) {
      header_error(
          file, vertex->line,
          std::string("element vertex has no property '") + "xyz"[k] + "'; expected x, y and z");
    }
  }
  if ((seen[4] || seen[5] || seen[6]) && !(seen[4] && seen[5] && seen[6])) {
    header_error(file, vertex->line,
                 "element vertex has only some of vx, vy, vz; velocities need all three");
  }

  bool has_indices = false, has_front = false, has_back = false;
  for (Property& p : face->props) {
    if (p.name == "vertex_indices" || p.name == "vertex_index") {
      if (has_indices) {
        header_error(file, p.line, "face element has both vertex_indices and vertex_index");
      }
      if (!p.is_list) {
        header_error(file, p.line,
                     "property " + quote_text(p.name) +
                         " is a scalar; expected 'property list <count type> "
                         "<index type> vertex_indices'");
      }
      if (!info(p.type).is_int) {
        header_error(file, p.line,
                     "vertex indices have type " + std::string(info(p.type).name) +
                         "; expected an integer type");
      }
      p.role = Role::VertexIndices;
      has_indices = true;
    } else if (p.name == "front") {
      need_scalar(p, true, "label");
      p.role = Role::Front;
      has_front = true;
    } else if (p.name == "back") {
      need_scalar(p, true, "label");
      p.role = Role::Back;
      has_back = true;
    }
  }
  if (!has_indices) {
    header_error(file, face->line, "element face has no 'vertex_indices' list");
  }
  if (!has_front || !has_back) {
    header_error(file, face->line,
                 std::string("element face has no '") + (has_front ? "back" : "front") +
                     "' property; a Plateau mesh needs the labels of the regions on both "
                     "sides of every face (properties 'int front' and 'int back')");
  }
  return scalars;
}

// ---- data sources ------------------------------------------------------------------------------

struct Value {
  double real = 0;
  std::int64_t integer = 0;
};

/// Reads ASCII data: one record per line, blank lines ignored.
/// A list's length as read, rejected when negative.
std::uint64_t list_length(const Value& v, const Property& p, const std::string& where) {
  if (v.integer < 0) {
    throw InputError(where + ": list " + quote_text(p.name) + " has negative length " +
                     std::to_string(v.integer));
  }
  return static_cast<std::uint64_t>(v.integer);
}

class AsciiSource {
 public:
  AsciiSource(const std::string& file, std::string_view data, const Header& h)
      : file_(file), scanner_(data, h.data_offset, h.data_line), data_(data) {}

  [[nodiscard]] std::size_t remaining_bytes() const { return data_.size() - scanner_.position(); }
  [[nodiscard]] static std::size_t min_record_bytes(const Element& e) { return 2 * e.props.size(); }
  [[nodiscard]] int line() const { return scanner_.line(); }

  void begin(const Element& e, std::uint64_t index) {
    element_ = &e;
    index_ = index;
    std::string_view line;
    while (scanner_.next(line)) {
      tokens_ = Tokens(line);
      if (!tokens_.empty()) return;
    }
    throw InputError(file_ + ":" + std::to_string(scanner_.next_line()) +
                     ": unexpected end of file after " + std::to_string(index) + " of " +
                     std::to_string(e.count) + " " + plural(e.name) + " (declared on line " +
                     std::to_string(e.line) + ")");
  }

  [[nodiscard]] std::string where() const {
    return file_ + ":" + std::to_string(scanner_.line()) + ": " + element_->name + " " +
           std::to_string(index_);
  }

  Value scalar(const Property& p, Type type) {
    std::string_view token;
    if (!tokens_.next(token)) {
      throw InputError(where() + ": the line ends before property " + quote_text(p.name) +
                       "; expected a value for each property declared for " + element_->name +
                       " on lines " + std::to_string(element_->props.front().line) + "-" +
                       std::to_string(element_->props.back().line));
    }
    const TypeInfo& ti = info(type);
    Value v;
    if (ti.is_int) {
      if (!io_detail::parse_int(token, v.integer)) {
        throw InputError(where() + ": property " + quote_text(p.name) + " expects an integer (" +
                         std::string(ti.name) + "), found " + quote_text(token));
      }
      if (v.integer < ti.min || v.integer > ti.max) {
        throw InputError(where() + ": value " + quote_text(token) + " of property " +
                         quote_text(p.name) + " is out of range for type " + std::string(ti.name));
      }
      v.real = static_cast<double>(v.integer);
    } else {
      const auto res = io_detail::parse_real(token, v.real);
      if (res == io_detail::ParseReal::NotANumber) {
        throw InputError(where() + ": property " + quote_text(p.name) + " expects a number (" +
                         std::string(ti.name) + "), found " + quote_text(token));
      }
      if (res == io_detail::ParseReal::OutOfRange) {
        throw InputError(where() + ": value " + quote_text(token) + " of property " +
                         quote_text(p.name) + " is out of range for a double");
      }
    }
    return v;
  }

  /// Reads a list length (the caller checks that the line holds that many more values).
  std::uint64_t list_count(const Property& p) {
    return list_length(scalar(p, p.count_type), p, where());
  }

  void check_list_fits(const Property& p, std::uint64_t n) {
    const std::size_t left = tokens_.remaining();
    if (n > left) {
      throw InputError(where() + ": list " + quote_text(p.name) + " declares " + std::to_string(n) +
                       " entries but the line has only " + std::to_string(left) + " more values");
    }
  }

  void end() {
    if (!tokens_.empty()) {
      throw InputError(where() + ": unexpected extra values " + quote_text(tokens_.rest()) +
                       " after the last property " + quote_text(element_->props.back().name) +
                       " of " + element_->name);
    }
  }

  void finish() {
    std::string_view line;
    while (scanner_.next(line)) {
      Tokens t(line);
      if (!t.empty()) {
        throw InputError(file_ + ":" + std::to_string(scanner_.line()) +
                         ": unexpected data after the last element: " + quote_text(t.rest()) +
                         "; the header declares no more records");
      }
    }
  }

 private:
  const std::string& file_;
  LineScanner scanner_;
  std::string_view data_;
  Tokens tokens_{std::string_view{}};
  const Element* element_ = nullptr;
  std::uint64_t index_ = 0;
};

/// Reads binary data in either byte order.
class BinarySource {
 public:
  BinarySource(const std::string& file, std::string_view data, const Header& h)
      : file_(file),
        data_(data),
        pos_(h.data_offset),
        swap_((h.encoding == Encoding::BinaryLittle) !=
              (std::endian::native == std::endian::little)) {}

  [[nodiscard]] std::size_t remaining_bytes() const { return data_.size() - pos_; }
  [[nodiscard]] static std::size_t min_record_bytes(const Element& e) {
    std::size_t n = 0;
    for (const Property& p : e.props) n += info(p.is_list ? p.count_type : p.type).size;
    return n;
  }
  [[nodiscard]] static int line() { return 0; }

  void begin(const Element& e, std::uint64_t index) {
    element_ = &e;
    index_ = index;
    record_start_ = pos_;
  }

  [[nodiscard]] std::string where() const {
    return file_ + ": " + element_->name + " " + std::to_string(index_) + " (byte offset " +
           std::to_string(record_start_) + ")";
  }

  Value scalar(const Property& p, Type type) {
    const TypeInfo& ti = info(type);
    if (ti.size > remaining_bytes()) {
      throw InputError(where() + ": file is truncated: it ends while reading property " +
                       quote_text(p.name) + " (needs " + std::to_string(ti.size) + " bytes, " +
                       std::to_string(remaining_bytes()) + " remain); the header declares " +
                       std::to_string(element_->count) + " " + plural(element_->name));
    }
    unsigned char b[8];
    std::memcpy(b, data_.data() + pos_, ti.size);
    pos_ += ti.size;
    if (swap_) std::reverse(b, b + ti.size);
    Value v;
    switch (type) {
      case Type::I8:
        v.integer = static_cast<std::int8_t>(b[0]);
        break;
      case Type::U8:
        v.integer = b[0];
        break;
      case Type::I16:
        v.integer = load<std::int16_t>(b);
        break;
      case Type::U16:
        v.integer = load<std::uint16_t>(b);
        break;
      case Type::I32:
        v.integer = load<std::int32_t>(b);
        break;
      case Type::U32:
        v.integer = load<std::uint32_t>(b);
        break;
      case Type::F32:
        v.real = load<float>(b);
        break;
      case Type::F64:
        v.real = load<double>(b);
        break;
    }
    if (ti.is_int) v.real = static_cast<double>(v.integer);
    return v;
  }

  std::uint64_t list_count(const Property& p) {
    return list_length(scalar(p, p.count_type), p, where());
  }

  void check_list_fits(const Property& p, std::uint64_t n) {
    const std::size_t item = info(p.type).size;
    if (n > remaining_bytes() / item) {
      throw InputError(where() + ": file is truncated: list " + quote_text(p.name) + " declares " +
                       std::to_string(n) + " entries of " + std::to_string(item) +
                       " bytes but only " + std::to_string(remaining_bytes()) + " bytes remain");
    }
  }

  void end() {}

  void finish() {
    if (pos_ != data_.size()) {
      throw InputError(file_ + ": byte offset " + std::to_string(pos_) + ": " +
                       std::to_string(data_.size() - pos_) +
                       " unexpected bytes after the last element; the header declares no more "
                       "records");
    }
  }

 private:
  template <class T>
  static T load(const unsigned char* b) {
    T v;
    std::memcpy(&v, b, sizeof v);
    return v;
  }

  const std::string& file_;
  std::string_view data_;
  std::size_t pos_;
  bool swap_;
  const Element* element_ = nullptr;
  std::uint64_t index_ = 0;
  std::size_t record_start_ = 0;
};

template <class Source>
MeshData read_body(const std::string& file, const Header& h, const std::vector<std::string>& names,
                   Source& src, bool text) {
  MeshData mesh;
  mesh.source = file;
  mesh.comments = h.comments;
  std::vector<std::vector<double>> scalars(names.size());
  std::uint64_t vertex_count = 0;
  for (const Element& e : h.elements) {
    if (e.name == "vertex") vertex_count = e.count;
  }

  for (const Element& e : h.elements) {
    if (e.props.empty() || e.count == 0) continue;
    // Never reserve more records than the rest of the file can hold.
    const std::size_t fit = src.remaining_bytes() / Source::min_record_bytes(e);
    const auto reserve = static_cast<std::size_t>(std::min<std::uint64_t>(e.count, fit));
    const bool is_vertex = e.name == "vertex";
    const bool is_face = e.name == "face";
    bool has_constrained = false, has_velocity = false;
    if (is_vertex) {
      mesh.positions.reserve(reserve);
      for (const Property& p : e.props) {
        has_constrained |= p.role == Role::Constrained;
        has_velocity |= p.role == Role::Vx;
      }
      if (has_constrained) mesh.constrained.reserve(reserve);
      if (has_velocity) mesh.velocities.reserve(reserve);
      for (auto& column : scalars) column.reserve(reserve);
    } else if (is_face) {
      mesh.triangles.reserve(reserve);
      mesh.labels.reserve(reserve);
      if (text) mesh.face_lines.reserve(reserve);
    }

    for (std::uint64_t i = 0; i < e.count; ++i) {
      src.begin(e, i);
      Vec3 pos = Vec3::Zero();
      Vec3 vel = Vec3::Zero();
      std::uint8_t flag = 0;
      Tri tri{};
      std::int64_t front = 0, back = 0;
      for (const Property& p : e.props) {
        if (p.is_list) {
          const std::uint64_t n = src.list_count(p);
          if (is_face && p.role == Role::VertexIndices) {
            if (n != 3) {
              throw InputError(src.where() + ": face has " + std::to_string(n) + " vertices in " +
                               quote_text(p.name) +
                               "; expected 3 (only triangle meshes are supported)");
            }
            for (int k = 0; k < 3; ++k) {
              const std::int64_t idx = src.scalar(p, p.type).integer;
              if (idx < 0 || static_cast<std::uint64_t>(idx) >= vertex_count) {
                throw InputError(src.where() + ": vertex index " + std::to_string(idx) +
                                 " is out of range; the file has " + std::to_string(vertex_count) +
                                 " vertices (valid indices 0.." +
                                 std::to_string(static_cast<std::int64_t>(vertex_count) - 1) + ")");
              }
              tri[static_cast<std::size_t>(k)] = static_cast<Index>(idx);
            }
          } else {
            src.check_list_fits(p, n);
            for (std::uint64_t k = 0; k < n; ++k) (void)src.scalar(p, p.type);
          }
          continue;
        }
        const Value v = src.scalar(p, p.type);
        if (!is_vertex && !is_face) continue;
        switch (p.role) {
          case Role::X:
            pos.x() = v.real;
            break;
          case Role::Y:
            pos.y() = v.real;
            break;
          case Role::Z:
            pos.z() = v.real;
            break;
          case Role::Vx:
            vel.x() = v.real;
            break;
          case Role::Vy:
            vel.y() = v.real;
            break;
          case Role::Vz:
            vel.z() = v.real;
            break;
          case Role::Constrained:
            if (v.integer != 0 && v.integer != 1) {
              throw InputError(src.where() + ": constrained flag is " + std::to_string(v.integer) +
                               "; expected 0 or 1");
            }
            flag = static_cast<std::uint8_t>(v.integer);
            break;
          case Role::Scalar:
            if (!std::isfinite(v.real)) {
              throw InputError(src.where() + ": property " + quote_text(p.name) + " is " +
                               io_detail::number_text(v.real) + "; expected a finite number");
            }
            scalars[p.slot].push_back(v.real);
            break;
          case Role::Front:
            front = v.integer;
            break;
          case Role::Back:
            back = v.integer;
            break;
          case Role::VertexIndices:
          case Role::Skip:
            break;
        }
      }
      src.end();
      const auto where = [&src] { return src.where(); };
      if (is_vertex) {
        io_detail::check_position(where, pos);
        mesh.positions.push_back(pos);
        if (has_constrained) mesh.constrained.push_back(flag);
        if (has_velocity) {
          for (int k = 0; k < 3; ++k) {
            io_detail::check_coordinate(where, "velocity", "xyz"[k], vel[k], false);
          }
          mesh.velocities.push_back(vel);
        }
      } else if (is_face) {
        io_detail::check_distinct(where, tri);
        const Label f = io_detail::checked_label(where, "front", front);
        const Label b = io_detail::checked_label(where, "back", back);
        mesh.triangles.push_back(tri);
        mesh.labels.push_back({f, b});
        if (text) mesh.face_lines.push_back(src.line());
      }
    }
  }
  src.finish();
  for (std::size_t k = 0; k < names.size(); ++k) {
    mesh.vertex_scalars.emplace(names[k], std::move(scalars[k]));
  }
  return mesh;
}

// ---- writing -----------------------------------------------------------------------------------

void check_writable(const MeshData& mesh) {
  const std::size_t n = mesh.positions.size();
  auto fail = [](const std::string& what) { throw std::invalid_argument("write_ply: " + what); };
  if (n > static_cast<std::size_t>(std::numeric_limits<Index>::max())) fail("too many vertices");
  if (!mesh.constrained.empty() && mesh.constrained.size() != n) {
    fail(std::to_string(mesh.constrained.size()) + " constrained flags for " + std::to_string(n) +
         " vertices");
  }
  if (!mesh.velocities.empty() && mesh.velocities.size() != n) {
    fail(std::to_string(mesh.velocities.size()) + " velocities for " + std::to_string(n) +
         " vertices");
  }
  for (const std::string& c : mesh.comments) {
    if (c.find_first_of("\r\n") != std::string::npos) fail("a comment contains a line break");
  }
  if (mesh.labels.size() != mesh.triangles.size()) {
    fail(std::to_string(mesh.labels.size()) + " label pairs for " +
         std::to_string(mesh.triangles.size()) + " triangles");
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    for (Index v : mesh.triangles[f]) {
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        fail("triangle " + std::to_string(f) + " refers to vertex " + std::to_string(v) + " of " +
             std::to_string(n));
      }
    }
  }
  for (const auto& [name, column] : mesh.vertex_scalars) {
    if (column.size() != n) {
      fail("vertex scalar '" + name + "' has " + std::to_string(column.size()) + " values for " +
           std::to_string(n) + " vertices");
    }
    const bool bad_char = std::any_of(name.begin(), name.end(), [](char c) {
      const auto u = static_cast<unsigned char>(c);
      return u <= 0x20 || u >= 0x7f;
    });
    if (name.empty() || bad_char) {
      fail("vertex scalar name '" + name + "' must be non-empty printable text without spaces");
    }
    for (std::string_view reserved : {"x", "y", "z", "constrained", "vx", "vy", "vz"}) {
      if (name == reserved) fail("vertex scalar name '" + name + "' is a built-in property");
    }
  }
}

std::string make_header(const MeshData& mesh, PlyFormat format) {
  std::string h = "ply\nformat ";
  h += format == PlyFormat::Ascii ? "ascii" : "binary_little_endian";
  h += " 1.0\n";
  for (const std::string& c : mesh.comments) h += c.empty() ? "comment\n" : "comment " + c + "\n";
  h += "element vertex " + std::to_string(mesh.positions.size()) + "\n";
  h += "property double x\nproperty double y\nproperty double z\n";
  if (!mesh.constrained.empty()) h += "property uchar constrained\n";
  if (!mesh.velocities.empty()) h += "property double vx\nproperty double vy\nproperty double vz\n";
  for (const auto& entry : mesh.vertex_scalars) h += "property double " + entry.first + "\n";
  h += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  h += "property list uchar int vertex_indices\nproperty int front\nproperty int back\n";
  h += "end_header\n";
  return h;
}

/// Collects output in memory and hands it to the stream in large pieces.
class Chunked {
 public:
  explicit Chunked(std::ostream& out) : out_(out) { buf_.reserve(kChunk + 256); }
  ~Chunked() = default;
  Chunked(const Chunked&) = delete;
  Chunked& operator=(const Chunked&) = delete;

  template <class T>
  void put(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof v);
    if constexpr (std::endian::native == std::endian::big) std::reverse(b, b + sizeof(T));
    buf_.append(b, sizeof b);
    maybe_flush();
  }
  void text(std::string_view s) {
    buf_ += s;
    maybe_flush();
  }
  void real(double v) {
    char b[32];
    const auto res = std::to_chars(b, b + sizeof b, v);
    buf_.append(b, res.ptr);
  }
  void integer(std::int64_t v) {
    char b[24];
    const auto res = std::to_chars(b, b + sizeof b, v);
    buf_.append(b, res.ptr);
  }
  void flush() {
    out_.write(buf_.data(), static_cast<std::streamsize>(buf_.size()));
    buf_.clear();
  }

 private:
  static constexpr std::size_t kChunk = 1 << 20;
  void maybe_flush() {
    if (buf_.size() >= kChunk) flush();
  }
  std::ostream& out_;
  std::string buf_;
};

void write_records(Chunked& out, const MeshData& mesh, PlyFormat format) {
  const bool ascii = format == PlyFormat::Ascii;
  std::vector<const std::vector<double>*> columns;
  for (const auto& entry : mesh.vertex_scalars) columns.push_back(&entry.second);
  for (std::size_t i = 0; i < mesh.positions.size(); ++i) {
    if (ascii) {
      const Vec3& p = mesh.positions[i];
      out.real(p.x());
      out.text(" ");
      out.real(p.y());
      out.text(" ");
      out.real(p.z());
      if (!mesh.constrained.empty()) {
        out.text(" ");
        out.integer(mesh.constrained[i]);
      }
      if (!mesh.velocities.empty()) {
        for (int k = 0; k < 3; ++k) {
          out.text(" ");
          out.real(mesh.velocities[i][k]);
        }
      }
      for (const auto* column : columns) {
        out.text(" ");
        out.real((*column)[i]);
      }
      out.text("\n");
    } else {
      for (int k = 0; k < 3; ++k) out.put<double>(mesh.positions[i][k]);
      if (!mesh.constrained.empty()) out.put<std::uint8_t>(mesh.constrained[i]);
      if (!mesh.velocities.empty()) {
        for (int k = 0; k < 3; ++k) out.put<double>(mesh.velocities[i][k]);
      }
      for (const auto* column : columns) out.put<double>((*column)[i]);
    }
  }
  for (std::size_t f = 0; f < mesh.triangles.size(); ++f) {
    const Tri& t = mesh.triangles[f];
    const FaceLabels& l = mesh.labels[f];
    if (ascii) {
      out.text("3");
      for (Index v : t) {
        out.text(" ");
        out.integer(v);
      }
      out.text(" ");
      out.integer(l.front);
      out.text(" ");
      out.integer(l.back);
      out.text("\n");
    } else {
      out.put<std::uint8_t>(3);
      for (Index v : t) out.put<std::int32_t>(v);
      out.put<std::int32_t>(l.front);
      out.put<std::int32_t>(l.back);
    }
  }
  out.flush();
}

}  // namespace

MeshData read_ply(const std::filesystem::path& file) {
  const std::string name = file.string();
  const std::string data = io_detail::read_whole_file(file);
  Header header = parse_header(name, data);
  const std::vector<std::string> scalar_names = assign_roles(name, header);
  if (header.encoding == Encoding::Ascii) {
    AsciiSource src(name, data, header);
    return read_body(name, header, scalar_names, src, true);
  }
  BinarySource src(name, data, header);
  return read_body(name, header, scalar_names, src, false);
}

void write_ply(const std::filesystem::path& file, const MeshData& mesh, PlyFormat format) {
  check_writable(mesh);
  AtomicFile out(file);
  {
    Chunked chunks(out.stream());
    chunks.text(make_header(mesh, format));
    write_records(chunks, mesh, format);
  }
  out.commit();
}

}  // namespace plateau
