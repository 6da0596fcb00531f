#include <gtest/gtest.h>

#include "io/error_expectations.hpp"
#include "temp_dir.hpp"

#include <atomic>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "plateau/error.hpp"
#include "plateau/io.hpp"

namespace plateau {
namespace {

namespace fs = std::filesystem;

class ObjDir : public testing::TempDir {
 public:
  ObjDir() : testing::TempDir("plateau_obj_test") {}
};

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

using testing::expect_message;
using testing::input_error;

/// Writes `obj` and `labels` and checks the error of reading them; `in_labels` selects which
/// file the message must name.
void expect_obj_error(const ObjDir& dir, const std::string& obj, const std::string& labels,
                      bool in_labels, int line, const std::vector<std::string>& parts) {
  write_text(dir / "m.obj", obj);
  write_text(dir / "m.labels", labels);
  const std::string msg = input_error([&] { read_obj(dir / "m.obj", dir / "m.labels"); });
  const fs::path named = in_labels ? dir / "m.labels" : dir / "m.obj";
  expect_message(msg, named.string() + ":" + std::to_string(line) + ": ", parts);
}

// Four vertices on lines 1-4, then faces.
const std::string kVertices = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";

TEST(ObjRead, VerticesFacesAndLabels) {
  ObjDir dir;
  const std::string obj =
      "# a tetrahedron\n"          // 1
      "mtllib scene.mtl\n"         // 2
      "o tet\n"                    // 3
      "v 0 0 0\n"                  // 4
      "v 1.5 0 0 1.0\n"            // 5
      "v 0 1 0 0.5 0.5 0.5\n"      // 6
      "vt 0 0\nvt 1 0\nvt 0 1\n"   // 7-9
      "vn 0 0 1\n"                 // 10
      "g side\r\n"                 // 11
      "usemtl soap\n"              // 12
      "s off\n"                    // 13
      "f 1 2 3\n"                  // 14
      "v -1e-3 2.5e2 +3\n"         // 15
      "\n"                         // 16
      "f 1/1 4/2 2/3\n"            // 17
      "f 2//1 4//1 3//1\r\n"       // 18
      "f -4/1/1 -1/2/1 -2/3/1\n";  // 19
  const std::string labels = "# front back\n1 0\n\n1 0\n2 1   # comment\n0 2\n";
  write_text(dir / "tet.obj", obj);
  write_text(dir / "tet.labels", labels);
  const MeshData m = read_obj(dir / "tet.obj", dir / "tet.labels");
  ASSERT_EQ(m.positions.size(), 4u);
  EXPECT_EQ(m.positions[1], Vec3(1.5, 0, 0));
  EXPECT_EQ(m.positions[3], Vec3(-1e-3, 250, 3));
  EXPECT_EQ(m.triangles, (std::vector<Tri>{{0, 1, 2}, {0, 3, 1}, {1, 3, 2}, {0, 3, 2}}));
  EXPECT_EQ(m.labels, (std::vector<FaceLabels>{{1, 0}, {1, 0}, {2, 1}, {0, 2}}));
  EXPECT_EQ(m.face_lines, (std::vector<int>{14, 17, 18, 19}));
  EXPECT_EQ(m.source, (dir / "tet.obj").string());
  EXPECT_TRUE(m.constrained.empty());
  EXPECT_TRUE(m.velocities.empty());
}

TEST(ObjRead, ReadMeshDispatchesByExtension) {
  ObjDir dir;
  write_text(dir / "a.OBJ", kVertices + "f 1 2 3\n");
  write_text(dir / "a.labels", "1 0\n");
  write_text(dir / "other.txt", "2 3\n");
  EXPECT_EQ(read_mesh(dir / "a.OBJ").labels, (std::vector<FaceLabels>{{1, 0}}));
  EXPECT_EQ(read_mesh(dir / "a.OBJ", dir / "other.txt").labels, (std::vector<FaceLabels>{{2, 3}}));

  MeshData m;
  m.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  m.triangles = {Tri{0, 1, 2}};
  m.labels = {FaceLabels{4, 5}};
  write_ply(dir / "b.ply", m);
  EXPECT_EQ(read_mesh(dir / "b.ply").labels, m.labels);

  expect_message(input_error([&] { read_mesh(dir / "c.stl"); }), (dir / "c.stl").string() + ": ",
                 {"unknown mesh format '.stl'", ".ply or .obj"});
  expect_message(input_error([&] { read_mesh(dir / "b.ply", dir / "a.labels"); }),
                 (dir / "b.ply").string() + ": ", {"only used with .obj"});
  // The default label file is missing.
  write_text(dir / "d.obj", kVertices + "f 1 2 3\n");
  expect_message(input_error([&] { read_mesh(dir / "d.obj"); }), (dir / "d.labels").string() + ": ",
                 {"no such file"});
}

TEST(ObjErrors, MissingFiles) {
  ObjDir dir;
  expect_message(input_error([&] { read_obj(dir / "none.obj", dir / "none.labels"); }),
                 (dir / "none.obj").string() + ": ", {"no such file"});
  write_text(dir / "m.obj", kVertices);
  expect_message(input_error([&] { read_obj(dir / "m.obj", dir / "none.labels"); }),
                 (dir / "none.labels").string() + ": ", {"no such file"});
}

TEST(ObjErrors, PolygonsRejected) {
  ObjDir dir;
  expect_obj_error(dir, kVertices + "f 1 2 3\nf 1 2 3 4\n", "1 0\n1 0\n", false, 6,
                   {"face 1", "4 vertices", "only triangles"});
  expect_obj_error(dir, kVertices + "f 1 2\n", "1 0\n", false, 5, {"face 0", "2 vertices"});
}

TEST(ObjErrors, IndexOutOfRange) {
  ObjDir dir;
  expect_obj_error(dir, kVertices + "f 1 2 3\nf 1 9 3\n", "1 0\n1 0\n", false, 6,
                   {"face 1", "vertex index 9 is out of range", "4 vertices"});
  expect_obj_error(dir, "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n", "1 0\n", false, 3,
                   {"face 0", "vertex index -3 is out of range", "only 2 vertices"});
  expect_obj_error(dir, kVertices + "f 0 1 2\n", "1 0\n", false, 5,
                   {"face 0", "vertex index 0 is invalid"});
  expect_obj_error(dir, kVertices + "f 99999999999 1 2\n", "1 0\n", false, 5,
                   {"face 0", "vertex index 99999999999"});
  // A face may refer forward to vertices defined later in the file.
  write_text(dir / "fwd.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
  write_text(dir / "fwd.labels", "1 0\n");
  EXPECT_EQ(read_obj(dir / "fwd.obj", dir / "fwd.labels").triangles, (std::vector<Tri>{{0, 1, 2}}));
}

TEST(ObjErrors, RepeatedVertex) {
  ObjDir dir;
  expect_obj_error(dir, kVertices + "f 1 2 -3\n", "1 0\n", false, 5,
                   {"face 0", "vertex 1 appears twice"});
}

TEST(ObjErrors, BadCoordinates) {
  ObjDir dir;
  expect_obj_error(dir, "v 0 0 0\nv nan 0 0\n", "", false, 2,
                   {"vertex 1", "coordinate x is nan", "finite"});
  expect_obj_error(dir, "v 0 inf 0\n", "", false, 1, {"vertex 0", "coordinate y is inf"});
  expect_obj_error(dir, "v 0 0 0\nv 0 0 0\nv 0 0 -1000000.5\n", "", false, 3,
                   {"vertex 2", "coordinate z = -1000000.5 is too large", "1e+06"});
}

TEST(ObjErrors, NonNumericTokens) {
  ObjDir dir;
  expect_obj_error(dir, "v 0 0 0\nv 1 two 0\n", "", false, 2, {"vertex 1", "found 'two'"});
  expect_obj_error(dir, "v 0 0\n", "", false, 1, {"vertex 0", "found 2 values"});
  expect_obj_error(dir, kVertices + "f 1 b 3\n", "1 0\n", false, 5, {"face 0", "'b'"});
  expect_obj_error(dir, kVertices + "f 1/x 2 3\n", "1 0\n", false, 5, {"face 0", "'1/x'"});
  expect_obj_error(dir, kVertices + "f 1/1/1/1 2 3\n", "1 0\n", false, 5, {"face 0", "'1/1/1/1'"});
  expect_obj_error(dir, kVertices + "f 1 2 3\n", "1 zero\n", true, 1,
                   {"face 0", "back label", "'zero'"});
  expect_obj_error(dir, kVertices + "f 1 2 3\n", "1.0 0\n", true, 1,
                   {"face 0", "front label", "'1.0'"});
  expect_obj_error(dir, kVertices + "f 1 2 3\n", "1\n", true, 1, {"face 0", "only one label"});
  expect_obj_error(dir, kVertices + "f 1 2 3\n", "1 0 7\n", true, 1,
                   {"face 0", "unexpected text '7'"});
}

TEST(ObjErrors, LabelCountMismatch) {
  ObjDir dir;
  const std::string obj = kVertices + "f 1 2 3\nf 1 4 2\nf 2 4 3\n";
  expect_obj_error(dir, obj, "1 0\n\n1 0\n", true, 4,
                   {"only 2 label lines for the 3 faces of", "m.obj"});
  expect_obj_error(dir, obj, "1 0\n1 0\n1 0\n# fine\n2 1\n", true, 5,
                   {"more label lines than faces", "3 faces"});
  expect_obj_error(dir, obj, "", true, 1, {"only 0 label lines for the 3 faces"});
}

TEST(ObjErrors, NegativeLabels) {
  ObjDir dir;
  const std::string obj = kVertices + "f 1 2 3\nf 1 4 2\n";
  expect_obj_error(dir, obj, "1 0\n-1 0\n", true, 2, {"face 1", "label front = -1 is negative"});
  expect_obj_error(dir, obj, "1 0\n1 -7\n", true, 2, {"face 1", "label back = -7"});
  expect_obj_error(dir, obj, "1 0\n1 3000000000\n", true, 2, {"face 1", "too large"});
}

TEST(ObjErrors, RandomCorruptionNeverCrashes) {
  ObjDir dir;
  const std::string obj = kVertices + "f 1 2 3\nf 1/1 4/1 2/1\nf -3//1 -1//1 -2//1\n";
  const std::string labels = "1 0\n1 0\n2 1\n";
  std::mt19937 rng(777);
  for (int trial = 0; trial < 500; ++trial) {
    std::string o = obj, l = labels;
    std::string& s = rng() % 2 ? o : l;
    for (int e = 0; e < 3; ++e) {
      const std::size_t at = rng() % s.size();
      if (rng() % 2) {
        s[at] = "0123456789-/ \nvfx"[rng() % 17];
      } else {
        s.erase(at, 1);
      }
      if (s.empty()) s.push_back('\n');
    }
    write_text(dir / "c.obj", o);
    write_text(dir / "c.labels", l);
    try {
      (void)read_obj(dir / "c.obj", dir / "c.labels");
    } catch (const InputError& err) {
      const std::string msg = err.what();
      EXPECT_TRUE(msg.starts_with((dir / "c.obj").string() + ":") ||
                  msg.starts_with((dir / "c.labels").string() + ":"))
          << msg;
    }
  }
}

}  // namespace
}  // namespace plateau
