#include <gtest/gtest.h>

#include "io/error_expectations.hpp"
#include "temp_dir.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "plateau/atomic_file.hpp"
#include "plateau/error.hpp"
#include "plateau/io.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

class TempDir : public testing::TempDir {
 public:
  TempDir() : testing::TempDir("plateau_ply_test") {}
};

void write_bytes(const fs::path& file, const std::string& bytes) {
  std::ofstream out(file, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Little-endian (or big-endian) binary record builder.
class Bytes {
 public:
  explicit Bytes(bool big = false) : big_(big) {}
  template <class T>
  Bytes& put(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof v);
    const bool host_big = std::endian::native == std::endian::big;
    if (host_big != big_) std::reverse(b, b + sizeof(T));
    s_.append(b, sizeof b);
    return *this;
  }
  [[nodiscard]] const std::string& str() const { return s_; }

 private:
  bool big_;
  std::string s_;
};

using testing::expect_message;
using testing::input_error;

/// Reads `text` from a file named `name` in `dir` and checks the error message.
void expect_ply_error(const TempDir& dir, const std::string& text, int line,
                      const std::vector<std::string>& parts) {
  const fs::path file = dir / "bad.ply";
  write_bytes(file, text);
  const std::string msg = input_error([&] { read_ply(file); });
  expect_message(msg, file.string() + ":" + std::to_string(line) + ": ", parts);
}

void expect_binary_error(const TempDir& dir, const std::string& bytes,
                         const std::vector<std::string>& parts) {
  const fs::path file = dir / "bad.ply";
  write_bytes(file, bytes);
  const std::string msg = input_error([&] { read_ply(file); });
  expect_message(msg, file.string() + ": ", parts);
}

MeshData sample_mesh() {
  MeshData m;
  m.positions = {Vec3(0.1, 1.0 / 3.0, -2.5e-7), Vec3(std::numbers::pi, -0.0, 123456.789012345),
                 Vec3(-1e-300, 5e-324, 999999.99999999988),
                 Vec3(0.7, 0.2, std::nextafter(1.0, 2.0))};
  m.constrained = {0, 1, 0, 1};
  m.velocities = {Vec3(1, 2, 3), Vec3(-0.1, 0.2, -0.3), Vec3(1e-17, 0, 0), Vec3(0, 0, 1.0 / 7.0)};
  m.triangles = {Tri{0, 1, 2}, Tri{0, 3, 1}, Tri{1, 3, 2}, Tri{2, 3, 0}};
  m.labels = {FaceLabels{1, 0}, FaceLabels{1, 0}, FaceLabels{2, 1}, FaceLabels{0, 2147483647}};
  m.vertex_scalars["thickness"] = {1e-6, 2.0 / 3.0, 0.5, 1.25e-9};
  m.vertex_scalars["age"] = {0, 1, 2, 3};
  return m;
}

void expect_same(const MeshData& a, const MeshData& b) {
  ASSERT_EQ(a.positions.size(), b.positions.size());
  for (std::size_t i = 0; i < a.positions.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      // Bitwise comparison: -0.0 and denormals must survive too.
      EXPECT_EQ(std::bit_cast<std::uint64_t>(a.positions[i][k]),
                std::bit_cast<std::uint64_t>(b.positions[i][k]))
          << "vertex " << i << " axis " << k << ": " << a.positions[i][k] << " vs "
          << b.positions[i][k];
    }
  }
  EXPECT_EQ(a.constrained, b.constrained);
  ASSERT_EQ(a.velocities.size(), b.velocities.size());
  for (std::size_t i = 0; i < a.velocities.size(); ++i) EXPECT_EQ(a.velocities[i], b.velocities[i]);
  EXPECT_EQ(a.triangles, b.triangles);
  EXPECT_EQ(a.labels, b.labels);
  EXPECT_EQ(a.vertex_scalars, b.vertex_scalars);
}

// ---- round trips -------------------------------------------------------------------------------

TEST(PlyRoundTrip, BinaryIsExact) {
  TempDir dir;
  const MeshData m = sample_mesh();
  write_ply(dir / "m.ply", m);
  const MeshData r = read_ply(dir / "m.ply");
  expect_same(m, r);
  EXPECT_EQ(r.source, (dir / "m.ply").string());
  EXPECT_TRUE(r.face_lines.empty());
  EXPECT_NE(read_bytes(dir / "m.ply").find("format binary_little_endian 1.0\n"), std::string::npos);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"m.ply"});
}

TEST(PlyRoundTrip, AsciiIsExactAndRecordsFaceLines) {
  TempDir dir;
  const MeshData m = sample_mesh();
  write_ply(dir / "m.ply", m, PlyFormat::Ascii);
  const std::string text = read_bytes(dir / "m.ply");
  EXPECT_NE(text.find("format ascii 1.0\n"), std::string::npos);
  const MeshData r = read_ply(dir / "m.ply");
  expect_same(m, r);
  // The faces are the last lines of the file.
  const auto lines = static_cast<int>(std::count(text.begin(), text.end(), '\n'));
  EXPECT_EQ(r.face_lines, (std::vector<int>{lines - 3, lines - 2, lines - 1, lines}));
}

TEST(PlyRoundTrip, OptionalArraysStayEmpty) {
  TempDir dir;
  MeshData m = sample_mesh();
  m.constrained.clear();
  m.velocities.clear();
  m.vertex_scalars.clear();
  for (PlyFormat f : {PlyFormat::Ascii, PlyFormat::BinaryLittleEndian}) {
    write_ply(dir / "m.ply", m, f);
    const MeshData r = read_ply(dir / "m.ply");
    expect_same(m, r);
    EXPECT_TRUE(r.constrained.empty());
    EXPECT_TRUE(r.velocities.empty());
    EXPECT_TRUE(r.vertex_scalars.empty());
  }
}

TEST(PlyRoundTrip, EmptyMesh) {
  TempDir dir;
  for (PlyFormat f : {PlyFormat::Ascii, PlyFormat::BinaryLittleEndian}) {
    write_ply(dir / "e.ply", MeshData{}, f);
    const MeshData r = read_ply(dir / "e.ply");
    EXPECT_TRUE(r.positions.empty());
    EXPECT_TRUE(r.triangles.empty());
  }
}

TEST(PlyRoundTrip, OverwritesExistingFile) {
  TempDir dir;
  write_bytes(dir / "m.ply", "old content");
  write_ply(dir / "m.ply", sample_mesh());
  expect_same(sample_mesh(), read_ply(dir / "m.ply"));
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"m.ply"});
}

// ---- reading other layouts ---------------------------------------------------------------------

TEST(PlyRead, FloatCoordinatesBinary) {
  TempDir dir;
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nproperty int front\nproperty int back\n"
      "end_header\n";
  Bytes b;
  b.put(0.1f).put(0.2f).put(0.3f).put(1.5f).put(-2.25f).put(1e-3f).put(3.0f).put(4.0f).put(5.0f);
  b.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(2);
  b.put<std::int32_t>(1).put<std::int32_t>(0);
  write_bytes(dir / "f.ply", header + b.str());
  const MeshData m = read_ply(dir / "f.ply");
  ASSERT_EQ(m.positions.size(), 3u);
  EXPECT_EQ(m.positions[0], Vec3(double(0.1f), double(0.2f), double(0.3f)));
  EXPECT_EQ(m.positions[1], Vec3(1.5, -2.25, double(1e-3f)));
  EXPECT_EQ(m.triangles[0], (Tri{0, 1, 2}));
  EXPECT_EQ(m.labels[0], (FaceLabels{1, 0}));
}

TEST(PlyRead, CommonToolLayoutAscii) {
  TempDir dir;
  const std::string text =
      "ply\r\nformat ascii 1.0\r\ncomment made by some tool\r\nobj_info generated\r\n"
      "element vertex 4\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\n"
      "property uchar red\r\nproperty uchar green\r\nproperty uchar blue\r\n"
      "element face 2\r\nproperty list uchar int vertex_indices\r\nproperty int front\r\n"
      "property int back\r\nend_header\r\n"
      "0 0 0 255 0 0\r\n1 0 0 0 255 0\r\n0 1 0 0 0 255\r\n+1.5e0 1 .5 1 2 3\r\n"
      "\r\n"
      "3 0 1 2 1 0\r\n3 1 3 2 1 0\r\n";
  write_bytes(dir / "t.ply", text);
  const MeshData m = read_ply(dir / "t.ply");
  ASSERT_EQ(m.positions.size(), 4u);
  EXPECT_EQ(m.positions[3], Vec3(1.5, 1, 0.5));
  EXPECT_EQ(m.triangles, (std::vector<Tri>{{0, 1, 2}, {1, 3, 2}}));
  EXPECT_EQ(m.labels, (std::vector<FaceLabels>{{1, 0}, {1, 0}}));
  EXPECT_EQ(m.face_lines, (std::vector<int>{22, 23}));
  ASSERT_EQ(m.vertex_scalars.size(), 3u);
  EXPECT_EQ(m.vertex_scalars.at("red"), (std::vector<double>{255, 0, 0, 1}));
  EXPECT_EQ(m.vertex_scalars.at("blue"), (std::vector<double>{0, 0, 255, 3}));
}

TEST(PlyRead, SkipsExtraElementsAndPropertiesBinary) {
  TempDir dir;
  const std::string header =
      "ply\nformat binary_little_endian 1.0\n"
      "element material 1\nproperty list ushort float coeffs\nproperty short id\n"
      "element vertex 3\nproperty double x\nproperty list uchar int neighbours\n"
      "property double y\nproperty double z\nproperty uchar constrained\n"
      "property float thickness\n"
      "element edge 2\nproperty int a\nproperty int b\n"
      "element face 1\nproperty uchar flags\nproperty list uint uint vertex_indices\n"
      "property list uchar float texcoord\nproperty uchar front\nproperty ushort back\n"
      "element empty 1000000000\n"
      "end_header\n";
  Bytes b;
  b.put<std::uint16_t>(2).put(1.0f).put(2.0f).put<std::int16_t>(-7);
  const double xs[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0.5}};
  for (int i = 0; i < 3; ++i) {
    b.put(xs[i][0]).put<std::uint8_t>(2).put<std::int32_t>(1).put<std::int32_t>(2);
    b.put(xs[i][1]).put(xs[i][2]).put<std::uint8_t>(i == 1 ? 1 : 0).put(0.25f * float(i));
  }
  b.put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(1).put<std::int32_t>(2);
  b.put<std::uint8_t>(9).put<std::uint32_t>(3).put<std::uint32_t>(2).put<std::uint32_t>(0);
  b.put<std::uint32_t>(1).put<std::uint8_t>(6);
  for (int k = 0; k < 6; ++k) b.put(float(k));
  b.put<std::uint8_t>(200).put<std::uint16_t>(60000);
  write_bytes(dir / "x.ply", header + b.str());
  const MeshData m = read_ply(dir / "x.ply");
  ASSERT_EQ(m.positions.size(), 3u);
  EXPECT_EQ(m.positions[2], Vec3(0, 1, 0.5));
  EXPECT_EQ(m.constrained, (std::vector<std::uint8_t>{0, 1, 0}));
  EXPECT_EQ(m.vertex_scalars.at("thickness"), (std::vector<double>{0, 0.25, 0.5}));
  EXPECT_EQ(m.vertex_scalars.size(), 1u);
  EXPECT_EQ(m.triangles, (std::vector<Tri>{{2, 0, 1}}));
  EXPECT_EQ(m.labels, (std::vector<FaceLabels>{{200, 60000}}));
}

TEST(PlyRead, SkipsExtraElementsAscii) {
  TempDir dir;
  const std::string text =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
      "property double z\nproperty list uchar int adj\nelement edge 1\n"
      "property list int int ends\nelement face 1\nproperty list uchar int vertex_indices\n"
      "property float quality\nproperty short front\nproperty char back\nend_header\n"
      "0 0 0 0\n1 0 0 2 0 2\n0 1 0 1 0\n"
      "2 0 1\n"
      "3 0 1 2 0.5 3 4\n";
  write_bytes(dir / "x.ply", text);
  const MeshData m = read_ply(dir / "x.ply");
  EXPECT_EQ(m.positions.size(), 3u);
  EXPECT_EQ(m.labels, (std::vector<FaceLabels>{{3, 4}}));
  EXPECT_EQ(m.face_lines, (std::vector<int>{20}));
  EXPECT_TRUE(m.vertex_scalars.empty());
}

TEST(PlyRead, BigEndian) {
  TempDir dir;
  const std::string header =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty double x\n"
      "property double y\nproperty double z\nproperty double vx\nproperty double vy\n"
      "property double vz\nelement face 1\nproperty list uchar int vertex_indices\n"
      "property int front\nproperty int back\nend_header\n";
  Bytes b(true);
  for (int i = 0; i < 3; ++i) {
    b.put(0.1 * i).put(0.2 * i).put(0.3).put(1.0).put(-2.0 * i).put(3.0);
  }
  b.put<std::uint8_t>(3).put<std::int32_t>(0).put<std::int32_t>(1).put<std::int32_t>(2);
  b.put<std::int32_t>(5).put<std::int32_t>(258);
  write_bytes(dir / "be.ply", header + b.str());
  const MeshData m = read_ply(dir / "be.ply");
  ASSERT_EQ(m.positions.size(), 3u);
  EXPECT_EQ(m.positions[2], Vec3(0.1 * 2, 0.2 * 2, 0.3));
  ASSERT_EQ(m.velocities.size(), 3u);
  EXPECT_EQ(m.velocities[1], Vec3(1, -2, 3));
  EXPECT_EQ(m.labels[0], (FaceLabels{5, 258}));
}

// ---- errors in the header ----------------------------------------------------------------------

const std::string kAsciiHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
    "property double z\nelement face 1\nproperty list uchar int vertex_indices\n"
    "property int front\nproperty int back\nend_header\n";
// Data lines: vertices on lines 12-14, the face on line 15.
const std::string kAsciiVertices = "0 0 0\n1 0 0\n0 1 0\n";

TEST(PlyErrors, MissingFile) {
  TempDir dir;
  const fs::path file = dir / "nothing.ply";
  expect_message(input_error([&] { read_ply(file); }), file.string() + ": ", {"no such file"});
  expect_message(input_error([&] { read_ply(dir.path()); }), dir.path().string() + ": ",
                 {"not a regular file"});
}

TEST(PlyErrors, NotAPly) {
  TempDir dir;
  expect_ply_error(dir, "solid cube\nfacet normal 0 0 1\n", 1, {"not a PLY file", "'solid cube'"});
  expect_ply_error(dir,
                   std::string("\x7f"
                               "ELF\x02\x01",
                               6),
                   1, {"not a PLY file", "\\x7f"});
  expect_ply_error(dir, "", 1, {"empty"});
}

TEST(PlyErrors, UnsupportedFormat) {
  TempDir dir;
  expect_ply_error(dir, "ply\nformat binary_middle_endian 1.0\nend_header\n", 2,
                   {"unsupported format 'binary_middle_endian'", "expected ascii"});
  expect_ply_error(dir, "ply\nformat ascii 2.0\nend_header\n", 2, {"version '2.0'"});
  expect_ply_error(dir, "ply\ncomment no format\nelement vertex 0\nend_header\n", 3,
                   {"before the format line"});
}

TEST(PlyErrors, MalformedHeader) {
  TempDir dir;
  expect_ply_error(dir, "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\n", 4,
                   {"no end_header"});
  expect_ply_error(dir, "ply\nformat ascii 1.0\nelement vertex 3\nproperty quad x\nend_header\n", 4,
                   {"unknown property type 'quad'"});
  expect_ply_error(dir, "ply\nformat ascii 1.0\nelement vertex -3\nend_header\n", 3,
                   {"'-3'", "non-negative"});
  expect_ply_error(dir, "ply\nformat ascii 1.0\nelement vertex lots\nend_header\n", 3, {"'lots'"});
  expect_ply_error(dir, "ply\nformat ascii 1.0\nfrobnicate\nend_header\n", 3,
                   {"unknown header keyword 'frobnicate'"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float y\nproperty float z\n"
                   "element face 0\nproperty list uchar int vertex_indices\nproperty int front\n"
                   "property int back\nend_header\n",
                   3, {"no property 'x'"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                   "property float z\nproperty float x\nend_header\n",
                   7, {"'x' declared twice"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                   "property float z\nend_header\n",
                   7, {"no 'element face'"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 3000000000\nproperty float x\n"
                   "property float y\nproperty float z\nelement face 0\n"
                   "property list uchar int vertex_indices\nproperty int front\n"
                   "property int back\nend_header\n",
                   3, {"too large"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
                   "property float z\nproperty float vx\nelement face 0\n"
                   "property list uchar int vertex_indices\nproperty int front\n"
                   "property int back\nend_header\n",
                   3, {"vx, vy, vz"});
}

TEST(PlyErrors, MissingLabels) {
  TempDir dir;
  const std::string base =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\nproperty double y\n"
      "property double z\nelement face 1\nproperty list uchar int vertex_indices\n";
  expect_ply_error(dir, base + "property int front\nend_header\n" + kAsciiVertices + "3 0 1 2 1\n",
                   7, {"no 'back' property", "needs the labels"});
  expect_ply_error(dir, base + "end_header\n" + kAsciiVertices + "3 0 1 2\n", 7,
                   {"no 'front' property", "needs the labels"});
  expect_ply_error(dir, base + "property float front\nproperty int back\nend_header\n", 9,
                   {"'front' has type float", "integer type"});
  expect_ply_error(dir,
                   "ply\nformat ascii 1.0\nelement vertex 3\nproperty double x\n"
                   "property double y\nproperty double z\nelement face 1\nproperty int front\n"
                   "property int back\nend_header\n",
                   7, {"no 'vertex_indices'"});
}

// ---- errors in ASCII data ----------------------------------------------------------------------

TEST(PlyErrors, AsciiTruncated) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + "0 0 0\n1 0 0\n", 14,
                   {"end of file after 2 of 3 vertices", "line 3"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices, 15, {"end of file after 0 of 1 faces"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 2 1", 15,
                   {"face 0", "ends before property 'back'"});
}

TEST(PlyErrors, AsciiHugeCountsDoNotAllocate) {
  TempDir dir;
  const std::string text =
      "ply\nformat ascii 1.0\nelement vertex 2000000000\nproperty double x\n"
      "property double y\nproperty double z\nelement face 2000000000\n"
      "property list uchar int vertex_indices\nproperty int front\nproperty int back\n"
      "end_header\n0 0 0\n";
  expect_ply_error(dir, text, 13, {"after 1 of 2000000000 vertices"});
}

TEST(PlyErrors, AsciiNotATriangle) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "4 0 1 2 0 1 0\n", 15,
                   {"face 0", "4 vertices", "expected 3"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "250 0 1 2\n", 15,
                   {"face 0", "250 vertices"});
}

TEST(PlyErrors, AsciiIndexOutOfRange) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 7 2 1 0\n", 15,
                   {"face 0", "vertex index 7 is out of range", "3 vertices"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 -1 2 1 0\n", 15,
                   {"face 0", "vertex index -1"});
}

TEST(PlyErrors, AsciiRepeatedVertex) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 2 2 1 0\n", 15,
                   {"face 0", "vertex 2 appears twice"});
}

TEST(PlyErrors, AsciiBadCoordinates) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + "0 0 0\n1 nan 0\n", 13,
                   {"vertex 1", "coordinate y is nan", "finite"});
  expect_ply_error(dir, kAsciiHeader + "0 0 0\n1 0 0\n0 0 -inf\n", 14,
                   {"vertex 2", "coordinate z is -inf"});
  expect_ply_error(dir, kAsciiHeader + "2e6 0 0\n", 12,
                   {"vertex 0", "coordinate x = 2e+06 is too large", "1e+06"});
  expect_ply_error(dir, kAsciiHeader + "1e999 0 0\n", 12, {"vertex 0", "out of range"});
}

TEST(PlyErrors, AsciiNegativeLabel) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 2 -1 0\n", 15,
                   {"face 0", "label front = -1 is negative"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 2 1 -4\n", 15,
                   {"face 0", "label back = -4"});
}

TEST(PlyErrors, AsciiNonNumeric) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + "0 0 0\n1 abc 0\n", 13,
                   {"vertex 1", "property 'y'", "found 'abc'"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 2 1.5 0\n", 15,
                   {"face 0", "property 'front' expects an integer", "'1.5'"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 x 1 0\n", 15, {"face 0", "'x'"});
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "300 0 1 2 1 0\n", 15,
                   {"face 0", "'300'", "out of range for type uchar"});
}

TEST(PlyErrors, AsciiTrailingGarbage) {
  TempDir dir;
  expect_ply_error(dir, kAsciiHeader + kAsciiVertices + "3 0 1 2 1 0\n\nextra stuff\n", 17,
                   {"unexpected data after the last element", "'extra stuff'"});
  expect_ply_error(dir, kAsciiHeader + "0 0 0 9\n", 12,
                   {"vertex 0", "unexpected extra values '9'"});
}

TEST(PlyErrors, AsciiConstrainedFlag) {
  TempDir dir;
  const std::string text =
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty double x\nproperty double y\n"
      "property double z\nproperty uchar constrained\nelement face 0\n"
      "property list uchar int vertex_indices\nproperty int front\nproperty int back\n"
      "end_header\n0 0 0 2\n";
  expect_ply_error(dir, text, 13, {"vertex 0", "constrained flag is 2", "0 or 1"});
}

// ---- errors in binary data ---------------------------------------------------------------------

const std::string kBinaryHeader =
    "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\n"
    "property double y\nproperty double z\nelement face 2\n"
    "property list uchar int vertex_indices\nproperty int front\nproperty int back\n"
    "end_header\n";

Bytes binary_vertices(double bad = 0) {
  Bytes b;
  b.put(0.0).put(0.0).put(0.0).put(1.0).put(0.0).put(0.0).put(0.0).put(1.0).put(bad);
  return b;
}

void put_face(Bytes& b, std::uint8_t n, std::int32_t v0, std::int32_t v1, std::int32_t v2,
              std::int32_t front, std::int32_t back) {
  b.put(n).put(v0).put(v1).put(v2).put(front).put(back);
}

std::string byte_offset(std::size_t k) {
  return "(byte offset " + std::to_string(k) + ")";
}

TEST(PlyErrors, BinaryTruncated) {
  TempDir dir;
  const std::size_t h = kBinaryHeader.size();
  // Two and a half vertices.
  expect_binary_error(dir, kBinaryHeader + binary_vertices().str().substr(0, 60),
                      {"vertex 2 " + byte_offset(h + 48), "truncated", "3 vertices"});
  // One face of two.
  Bytes b = binary_vertices();
  put_face(b, 3, 0, 1, 2, 1, 0);
  expect_binary_error(dir, kBinaryHeader + b.str(),
                      {"face 1 " + byte_offset(h + 72 + 21), "truncated", "2 faces"});
  // Every truncation of a valid file is an InputError naming the file.
  put_face(b, 3, 2, 1, 0, 0, 1);
  const std::string full = kBinaryHeader + b.str();
  const fs::path file = dir / "cut.ply";
  for (std::size_t n = 0; n < full.size(); ++n) {
    write_bytes(file, full.substr(0, n));
    const std::string msg = input_error([&] { read_ply(file); });
    EXPECT_TRUE(msg.starts_with(file.string() + ":")) << n << ": " << msg;
  }
  write_bytes(file, full);
  EXPECT_EQ(read_ply(file).triangles.size(), 2u);
}

TEST(PlyErrors, BinaryHugeCounts) {
  TempDir dir;
  const std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty double x\n"
      "property double y\nproperty double z\nelement face 2000000000\n"
      "property list uchar int vertex_indices\nproperty int front\nproperty int back\n"
      "end_header\n";
  expect_binary_error(dir, header + binary_vertices().str(),
                      {"vertex 3 " + byte_offset(header.size() + 72), "truncated"});
  // A skipped list whose length is far larger than the file.
  const std::string skip_header =
      "ply\nformat binary_little_endian 1.0\nelement blob 1\nproperty list uint double data\n"
      "element vertex 0\nproperty double x\nproperty double y\nproperty double z\n"
      "element face 0\nproperty list uchar int vertex_indices\nproperty int front\n"
      "property int back\nend_header\n";
  Bytes b;
  b.put<std::uint32_t>(4000000000u).put(1.0);
  expect_binary_error(dir, skip_header + b.str(),
                      {"blob 0 " + byte_offset(skip_header.size()),
                       "list 'data' declares "
                       "4000000000 entries"});
  // A negative list length.
  const std::string neg_header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty double x\n"
      "property double y\nproperty double z\nproperty list int int adj\n"
      "element face 0\nproperty list uchar int vertex_indices\nproperty int front\n"
      "property int back\nend_header\n";
  Bytes n;
  n.put(0.0).put(0.0).put(0.0).put<std::int32_t>(-1);
  expect_binary_error(dir, neg_header + n.str(),
                      {"vertex 0 " + byte_offset(neg_header.size()), "negative length -1"});
}

TEST(PlyErrors, BinaryNotATriangle) {
  TempDir dir;
  const std::size_t h = kBinaryHeader.size();
  Bytes b = binary_vertices();
  put_face(b, 3, 0, 1, 2, 1, 0);
  put_face(b, 4, 0, 1, 2, 1, 0);
  expect_binary_error(dir, kBinaryHeader + b.str(),
                      {"face 1 " + byte_offset(h + 72 + 21), "4 vertices", "expected 3"});
}

TEST(PlyErrors, BinaryIndexOutOfRangeAndRepeated) {
  TempDir dir;
  const std::size_t h = kBinaryHeader.size();
  Bytes b = binary_vertices();
  put_face(b, 3, 0, 1, 2, 1, 0);
  Bytes c = b;
  put_face(b, 3, 0, 3, 2, 1, 0);
  expect_binary_error(
      dir, kBinaryHeader + b.str(),
      {"face 1 " + byte_offset(h + 93), "vertex index 3 is out of range", "valid indices 0..2"});
  put_face(c, 3, 1, 0, 1, 1, 0);
  expect_binary_error(dir, kBinaryHeader + c.str(),
                      {"face 1 " + byte_offset(h + 93), "vertex 1 appears twice"});
}

TEST(PlyErrors, BinaryBadCoordinates) {
  TempDir dir;
  const std::size_t h = kBinaryHeader.size();
  for (double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    Bytes b = binary_vertices(bad);
    put_face(b, 3, 0, 1, 2, 1, 0);
    put_face(b, 3, 2, 1, 0, 0, 1);
    expect_binary_error(dir, kBinaryHeader + b.str(),
                        {"vertex 2 " + byte_offset(h + 48), "coordinate z is", "finite"});
  }
  Bytes b = binary_vertices(-3.5e6);
  expect_binary_error(dir, kBinaryHeader + b.str(),
                      {"vertex 2 " + byte_offset(h + 48), "-3500000 is too large", "1e+06"});
}

TEST(PlyErrors, BinaryNegativeLabel) {
  TempDir dir;
  const std::size_t h = kBinaryHeader.size();
  Bytes b = binary_vertices();
  put_face(b, 3, 0, 1, 2, -2, 0);
  put_face(b, 3, 2, 1, 0, 0, 1);
  expect_binary_error(dir, kBinaryHeader + b.str(),
                      {"face 0 " + byte_offset(h + 72), "label front = -2 is negative"});
}

TEST(PlyErrors, BinaryTrailingBytes) {
  TempDir dir;
  Bytes b = binary_vertices();
  put_face(b, 3, 0, 1, 2, 1, 0);
  put_face(b, 3, 2, 1, 0, 0, 1);
  const std::string full = kBinaryHeader + b.str();
  expect_binary_error(dir, full + "xyz",
                      {"byte offset " + std::to_string(full.size()), "3 unexpected bytes"});
}

TEST(PlyErrors, RandomCorruptionNeverCrashes) {
  TempDir dir;
  MeshData m = sample_mesh();
  const fs::path good = dir / "good.ply";
  const fs::path file = dir / "corrupt.ply";
  std::mt19937 rng(12345);
  for (PlyFormat f : {PlyFormat::BinaryLittleEndian, PlyFormat::Ascii}) {
    write_ply(good, m, f);
    const std::string bytes = read_bytes(good);
    for (int trial = 0; trial < 400; ++trial) {
      std::string s = bytes;
      const int edits = 1 + static_cast<int>(rng() % 4);
      for (int e = 0; e < edits; ++e) {
        const std::size_t at = rng() % s.size();
        switch (rng() % 3) {
          case 0:
            s[at] = static_cast<char>(rng() % 256);
            break;
          case 1:
            s.erase(at, 1 + rng() % 8);
            break;
          default:
            s.insert(at, 1, "0123456789 -.\nex"[rng() % 16]);
            break;
        }
      }
      write_bytes(file, s);
      try {
        (void)read_ply(file);
      } catch (const InputError& err) {
        EXPECT_TRUE(std::string(err.what()).starts_with(file.string() + ":")) << err.what();
      }
    }
  }
}

// ---- writing -----------------------------------------------------------------------------------

TEST(PlyWrite, RejectsInconsistentMeshWithoutTouchingFiles) {
  TempDir dir;
  write_bytes(dir / "m.ply", "previous");
  auto expect_rejected = [&](const MeshData& bad) {
    EXPECT_THROW(write_ply(dir / "m.ply", bad), std::invalid_argument);
    EXPECT_EQ(read_bytes(dir / "m.ply"), "previous");
    EXPECT_EQ(dir.entries(), std::vector<std::string>{"m.ply"});
  };
  MeshData m = sample_mesh();
  m.constrained.pop_back();
  expect_rejected(m);
  m = sample_mesh();
  m.labels.pop_back();
  expect_rejected(m);
  m = sample_mesh();
  m.triangles[1][2] = 4;
  expect_rejected(m);
  m = sample_mesh();
  m.vertex_scalars["bad name"] = {0, 0, 0, 0};
  expect_rejected(m);
  m = sample_mesh();
  m.vertex_scalars["x"] = {0, 0, 0, 0};
  expect_rejected(m);
  m = sample_mesh();
  m.vertex_scalars["short"] = {0};
  expect_rejected(m);
}

TEST(PlyWrite, MissingDirectoryIsIoError) {
  TempDir dir;
  EXPECT_THROW(write_ply(dir / "no_such_dir/m.ply", sample_mesh()), IoError);
  EXPECT_TRUE(dir.entries().empty());
}

TEST(AtomicFile, CommitReplacesAndAbandonRemovesTemporary) {
  TempDir dir;
  const fs::path target = dir / "data.csv";
  write_bytes(target, "old");
  {
    AtomicFile f(target);
    f.stream() << "half written";
    EXPECT_TRUE(fs::exists(f.temp_path()));
    EXPECT_EQ(f.temp_path().parent_path(), dir.path());
  }
  EXPECT_EQ(read_bytes(target), "old");
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"data.csv"});
  {
    AtomicFile f(target);
    f.stream() << "new content\n" << 42;
    f.commit();
    EXPECT_EQ(f.target(), target);
  }
  EXPECT_EQ(read_bytes(target), "new content\n42");
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"data.csv"});
}

TEST(AtomicFile, ExceptionWhileWritingLeavesNoFile) {
  TempDir dir;
  const fs::path target = dir / "out.json";
  try {
    AtomicFile f(target);
    f.stream() << std::string(200000, 'x');
    throw std::runtime_error("writer failed");
  } catch (const std::runtime_error&) {
  }
  EXPECT_TRUE(dir.entries().empty());
}

TEST(AtomicFile, WriteFileAtomic) {
  TempDir dir;
  std::string big(300000, '\0');
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<char>(i * 7);
  write_file_atomic(dir / "blob.bin", big);
  EXPECT_EQ(read_bytes(dir / "blob.bin"), big);
  write_file_atomic(dir / "blob.bin", "");
  EXPECT_EQ(read_bytes(dir / "blob.bin"), "");
  EXPECT_THROW(write_file_atomic(dir / "missing/blob.bin", "x"), IoError);
  EXPECT_EQ(dir.entries(), std::vector<std::string>{"blob.bin"});
}

}  // namespace
}  // namespace plateau
