#include <bit>
#include <cmath>
#include <cstring>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "core/io/png.h"
#include "tests/png_files.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

Mesh with_targets(Mesh m) {
  MatX3 d = MatX3::Zero(m.V.rows(), 3);
  d.col(2).setLinSpaced(m.V.rows(), 0.0, 4.0);
  m.targets.push_back({"jawOpen", d});
  m.targets.push_back({"browInnerUp_L", -0.5 * d});
  return m;
}

// A hand-written big-endian PLY: PLY has no writer-side choice here, so build the bytes.
std::string big_endian_ply(const Mesh& m) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex " + std::to_string(m.V.rows()) +
                  "\nproperty float x\nproperty float y\nproperty float z\nelement face " + std::to_string(m.F.rows()) +
                  "\nproperty list uchar int vertex_indices\nend_header\n";
  auto put_be = [&s](const void* p, size_t n) {
    const char* c = static_cast<const char*>(p);
    for (size_t i = 0; i < n; ++i) s += c[n - 1 - i];
  };
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    for (int c = 0; c < 3; ++c) {
      float f = static_cast<float>(m.V(i, c));
      put_be(&f, 4);
    }
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    s += char(3);
    for (int c = 0; c < 3; ++c) {
      int32_t v = m.F(f, c);
      put_be(&v, 4);
    }
  }
  return s;
}

}  // namespace

TEST(MeshIO, PlyBinaryRoundTrip) {
  TempDir t;
  const Mesh m = grid_mesh();
  write_mesh(t / "a.ply", m);
  const Mesh r = read_mesh(t / "a.ply");
  EXPECT_TRUE(assert_near(r.V, m.V, 1e-5));
  EXPECT_EQ(r.F, m.F);
  EXPECT_EQ(r.N.rows(), m.V.rows());  // normals written by default
}

TEST(MeshIO, PlyAsciiAndDoubleRoundTrip) {
  TempDir t;
  Mesh m = grid_mesh();
  m.V.array() += 1000.0;  // far from the origin, where float would lose 1e-5 mm
  MeshWriteOptions o;
  o.binary = false;
  o.double_precision = true;
  write_mesh(t / "a.ply", m, o);
  EXPECT_NE(read_text(t / "a.ply").find("format ascii 1.0"), std::string::npos);
  const Mesh r = read_mesh(t / "a.ply");
  EXPECT_TRUE(assert_near(r.V, m.V, 1e-9));
  EXPECT_EQ(r.F, m.F);
}

TEST(MeshIO, PlyBigEndianReads) {
  TempDir t;
  const Mesh m = grid_mesh();
  write_text(t / "be.ply", big_endian_ply(m));
  const Mesh r = read_mesh(t / "be.ply");
  EXPECT_TRUE(assert_near(r.V, m.V, 1e-5));
  EXPECT_EQ(r.F, m.F);
}

TEST(MeshIO, PlyPolygonsAreFannedAndExtraElementsSkipped) {
  TempDir t;
  write_text(t / "q.ply",
             "ply\nformat ascii 1.0\ncomment quad\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
             "property uchar red\nelement face 1\nproperty list uchar int vertex_index\nelement edge 1\nproperty int vertex1\n"
             "property int vertex2\nend_header\n0 0 0 255\n1 0 0 0\n1 1 0 0\n0 1 0 0\n4 0 1 2 3\n0 1\n");
  const Mesh r = read_mesh(t / "q.ply");
  ASSERT_EQ(r.num_faces(), 2);
  EXPECT_EQ(r.F.row(1), Eigen::RowVector3i(0, 2, 3));
}

TEST(MeshIO, PointCloudRoundTripsInEveryFormat) {
  TempDir t;
  Mesh pc;
  pc.V = grid_mesh().V;
  for (const char* name : {"p.ply", "p.obj", "p.glb"}) {
    write_mesh(t / name, pc);
    const Mesh r = read_mesh(t / name);
    EXPECT_TRUE(r.is_point_cloud()) << name;
    EXPECT_TRUE(assert_near(r.V, pc.V, 1e-5)) << name;
  }
}

TEST(MeshIO, ObjRoundTrip) {
  TempDir t;
  const Mesh m = grid_mesh();
  write_mesh(t / "a.obj", m);
  const Mesh r = read_mesh(t / "a.obj");
  EXPECT_TRUE(assert_near(r.V, m.V, 1e-5));
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.N.rows(), m.V.rows());
  EXPECT_TRUE(assert_near(r.N, vertex_normals(m.V, m.F), 1e-6));
}

TEST(MeshIO, ObjNegativeIndicesAndSlashForms) {
  TempDir t;
  write_text(t / "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf -3/1 -2/1 -1/1\nf 1//1 2//1 3//1\n");
  const Mesh r = read_mesh(t / "n.obj");
  ASSERT_EQ(r.num_faces(), 2);
  EXPECT_EQ(r.F.row(0), Eigen::RowVector3i(0, 1, 2));
}

TEST(MeshIO, GlbRoundTripKeepsMorphTargetNames) {
  TempDir t;
  const Mesh m = with_targets(grid_mesh());
  write_mesh(t / "a.glb", m);
  const Mesh r = read_mesh(t / "a.glb");
  EXPECT_TRUE(assert_near(r.V, m.V, 1e-5));
  EXPECT_EQ(r.F, m.F);
  ASSERT_EQ(r.targets.size(), 2u);
  EXPECT_EQ(r.targets[0].name, "jawOpen");
  EXPECT_EQ(r.targets[1].name, "browInnerUp_L");
  EXPECT_TRUE(assert_near(r.targets[1].delta, m.targets[1].delta, 1e-6));
  ASSERT_EQ(r.N.rows(), m.V.rows());
  EXPECT_NEAR(r.N.rowwise().norm().minCoeff(), 1.0, 1e-5);  // unit normals, as glTF requires
}

TEST(MeshIO, ReadersDoNotAssumeVertexOrder) {
  TempDir t;
  Mesh m = grid_mesh();
  // Reverse the vertex order and remap faces: the readers must give back exactly this.
  const int n = m.num_vertices();
  Mesh p;
  p.V = m.V.colwise().reverse();
  p.F = (n - 1) - m.F.array();
  write_mesh(t / "r.ply", p);
  const Mesh r = read_mesh(t / "r.ply");
  EXPECT_TRUE(assert_near(r.V, p.V, 1e-5));
  EXPECT_EQ(r.F, p.F);
}

// ===== bad input: one clear message naming the file and the problem, never a crash

class BadMesh : public ::testing::Test {
 protected:
  TempDir t;
  std::string good_binary() {
    write_mesh(t / "good.ply", grid_mesh());
    return read_text(t / "good.ply");
  }
};

TEST_F(BadMesh, TruncatedBinaryPly) {
  const std::string s = good_binary();
  write_text(t / "cut.ply", s.substr(0, s.size() - 30));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "cut.ply"); }, {(t / "cut.ply").string(), "truncated"}));
}

TEST_F(BadMesh, TruncatedHeader) {
  write_text(t / "h.ply", "ply\nformat ascii 1.0\nelement vertex 3\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "h.ply"); }, {"h.ply", "no end_header"}));
}

TEST_F(BadMesh, WrongMagic) {
  write_text(t / "m.ply", "PLX\nformat ascii 1.0\nend_header\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "m.ply"); }, {"m.ply", "magic"}));
  write_text(t / "m.glb", "gLTF0000garbage");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "m.glb"); }, {"m.glb", "magic"}));
}

TEST_F(BadMesh, CountsDisagreeWithBody) {
  std::string s = good_binary();
  write_text(t / "extra.ply", s + std::string(12, '\0'));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "extra.ply"); }, {"extra.ply", "disagree"}));
  write_text(t / "few.ply",
             "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 1 1\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "few.ply"); }, {"few.ply", "truncated"}));
  write_text(t / "huge.ply",
             "ply\nformat binary_little_endian 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\nproperty float "
             "z\nend_header\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "huge.ply"); }, {"huge.ply", "too short"}));
}

TEST_F(BadMesh, FaceIndexOutOfRange) {
  write_text(t / "f.ply",
             "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
             "element face 1\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 7\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "f.ply"); }, {"f.ply", "face 0", "out of range"}));
  write_text(t / "f.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "f.obj"); }, {"f.obj", "line 4", "vertex 9", "only 3"}));
}

TEST_F(BadMesh, NanAndInfCoordinates) {
  write_text(t / "n.ply",
             "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 0\n1 nan 0\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "n.ply"); }, {"n.ply", "vertex 1", "non-finite"}));
  Mesh m = grid_mesh();
  std::string s = good_binary();
  const size_t body = s.find("end_header\n") + 11;
  const float inf = INFINITY;
  std::memcpy(&s[body + 4], &inf, 4);  // vertex 0, y
  write_text(t / "i.ply", s);
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "i.ply"); }, {"i.ply", "vertex 0", "non-finite"}));
  write_text(t / "n.obj", "v 0 0 0\nv inf 0 0\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "n.obj"); }, {"n.obj", "line 2", "non-finite"}));
}

TEST_F(BadMesh, TruncatedGlb) {
  write_mesh(t / "g.glb", with_targets(grid_mesh()));
  const std::string s = read_text(t / "g.glb");
  write_text(t / "cut.glb", s.substr(0, s.size() / 2));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "cut.glb"); }, {"cut.glb", "truncated"}));
}

// ===== files from other tools and their bug histories

std::filesystem::path khronos() { return std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/khronos"; }

TEST(RealFiles, KhronosAnimatedMorphCubeWithItsNodeTransform) {
  const Mesh m = read_mesh(khronos() / "AnimatedMorphCube/glTF/AnimatedMorphCube.gltf");
  EXPECT_EQ(m.num_vertices(), 24);
  EXPECT_EQ(m.num_faces(), 12);
  ASSERT_EQ(m.targets.size(), 2u);
  // Stored as a 0.02 cube; its node scales by 100 and turns it: a 2-unit cube in the scene.
  const Bounds b = bounds(m.V);
  EXPECT_NEAR(b.size().maxCoeff(), 2.0, 1e-3);
  EXPECT_NEAR(b.size().minCoeff(), 2.0, 1e-3);
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_NE(m.notes[0].find("transform applied (scale 100"), std::string::npos) << m.notes[0];
  // Morph offsets turned and scaled with it: as large as the stored ones x 100.
  EXPECT_GT(m.targets[0].delta.cwiseAbs().maxCoeff(), 0.5);
  EXPECT_TRUE(assert_near(m.N.rowwise().norm(), Eigen::VectorXd::Ones(24), 1e-9));
}

TEST(RealFiles, KhronosMorphStressTestTwoPrimitivesEightNamedTargets) {
  const Mesh m = read_mesh(khronos() / "MorphStressTest/glTF/MorphStressTest.gltf");
  EXPECT_EQ(m.num_vertices(), 1528);
  ASSERT_EQ(m.targets.size(), 8u);
  for (int k = 0; k < 8; ++k) EXPECT_EQ(m.targets[k].name, "Key " + std::to_string(k + 1));
  for (const auto& tg : m.targets) EXPECT_EQ(tg.delta.rows(), 1528);
  EXPECT_GT(m.targets[0].delta.cwiseAbs().maxCoeff(), 0.0);
}

TEST(RealFiles, KhronosSparseAccessorSubstitutes) {
  const Mesh m = read_mesh(khronos() / "SimpleSparseAccessor_embedded.gltf");
  ASSERT_EQ(m.num_vertices(), 14);
  // Vertices 8, 10 and 12 are replaced by the sparse values (1,2,0), (3,3,0), (5,4,0).
  EXPECT_TRUE(assert_near(m.V.row(8), Eigen::RowVector3d(1, 2, 0), 1e-6));
  EXPECT_TRUE(assert_near(m.V.row(10), Eigen::RowVector3d(3, 3, 0), 1e-6));
  EXPECT_TRUE(assert_near(m.V.row(12), Eigen::RowVector3d(5, 4, 0), 1e-6));
  EXPECT_TRUE(assert_near(m.V.row(9), Eigen::RowVector3d(2, 1, 0), 1e-6));  // untouched
}

TEST(RealFiles, OldBlenderPlyHeaderLineIsSkippedWithANote) {
  TempDir t;
  write_text(t / "b.ply",
             "ply\nformat ascii 1.0\nCreated by Blender3D 247 - www.blender.org, source file: ''\nelement vertex 3\n"
             "property float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar uint vertex_indices\n"
             "end_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  const Mesh m = read_mesh(t / "b.ply");
  EXPECT_EQ(m.num_vertices(), 3);
  EXPECT_EQ(m.num_faces(), 1);
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_NE(m.notes[0].find("Created by Blender3D"), std::string::npos);
}

TEST(RealFiles, ObjFacesNamingUndefinedNormalsKeepTheirPositions) {
  TempDir t;
  write_text(t / "n.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1/1/1 2/2/2 3/3/3\nf 2/1/4 4/1/4 3/1/4\n");
  const Mesh m = read_mesh(t / "n.obj");
  EXPECT_EQ(m.num_faces(), 2);
  EXPECT_EQ(m.N.rows(), 0);
  ASSERT_EQ(m.notes.size(), 1u);
  EXPECT_NE(m.notes[0].find("line 5"), std::string::npos);
  // Vertex indices are still held to the rule.
  write_text(t / "v.obj", "v 0 0 0\nv 1 0 0\nf 1/1/1 2/2/2 -3/3/3\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "v.obj"); }, {"v.obj", "line 3", "vertex -3"}));
}

// A glTF with a base64 buffer of three float positions (36 bytes), its bufferView and
// accessor written from the given JSON fragments.
std::string tiny_gltf(const std::string& view_extra, const std::string& accessor_count = "3") {
  const float p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const unsigned char* b = reinterpret_cast<const unsigned char*>(p);
  static const char* a64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string enc;
  for (int i = 0; i < 36; i += 3) {
    const unsigned v = (b[i] << 16) | (b[i + 1] << 8) | b[i + 2];
    for (int k = 3; k >= 0; --k) enc += a64[(v >> (6 * k)) & 63];
  }
  return R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":36,"uri":"data:application/octet-stream;base64,)" + enc +
         R"("}],"bufferViews":[{"buffer":0,"byteLength":36)" + view_extra +
         R"(}],"accessors":[{"bufferView":0,"componentType":5126,"count":)" + accessor_count +
         R"(,"type":"VEC3"}],"meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":0}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}]})";
}

TEST(HostileFiles, GltfStridesAndCountsThatLie) {
  TempDir t;
  write_text(t / "ok.gltf", tiny_gltf(""));
  EXPECT_EQ(read_mesh(t / "ok.gltf").num_vertices(), 3);
  write_text(t / "stride.gltf", tiny_gltf(R"(,"byteStride":4)"));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "stride.gltf"); }, {"stride.gltf", "byteStride 4", "smaller than its element"}));
  // count x stride would wrap around 64 bits.
  write_text(t / "count.gltf", tiny_gltf("", "1537228672809129301"));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "count.gltf"); }, {"count.gltf"}));
  write_text(t / "four.gltf", tiny_gltf("", "4"));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "four.gltf"); }, {"four.gltf", "past the end of its bufferView"}));
}

TEST(HostileFiles, GlbHeadersThatLie) {
  TempDir t;
  write_mesh(t / "g.glb", grid_mesh());
  const std::string good = read_text(t / "g.glb");
  auto patched = [&](size_t at, uint32_t v) {
    std::string s = good;
    std::memcpy(&s[at], &v, 4);
    return s;
  };
  write_text(t / "v1.glb", patched(4, 1));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "v1.glb"); }, {"v1.glb", "GLB version 1"}));
  write_text(t / "len.glb", patched(8, static_cast<uint32_t>(good.size() + 100)));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "len.glb"); }, {"len.glb", "truncated"}));
  write_text(t / "chunk.glb", patched(12, 0xFFFFFF00u));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "chunk.glb"); }, {"chunk.glb", "chunk 0", "past the end"}));
  write_text(t / "short.glb", good.substr(0, 16));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "short.glb"); }, {"short.glb"}));
}

// Degenerate and repeated-vertex triangles (as in the Khronos validator's test files)
// are read, and facerig info describes them instead of aborting in OpenMesh.
TEST(HostileFiles, DegenerateTrianglesDoNotAbortInfo) {
  TempDir t;
  Mesh m = grid_mesh();
  m.F.conservativeResize(m.F.rows() + 2, 3);
  m.F.row(m.F.rows() - 2) << 0, 0, 1;
  m.F.row(m.F.rows() - 1) << 2, 2, 2;
  MeshWriteOptions o;
  o.write_normals = false;
  write_mesh(t / "d.glb", m, o);
  const std::string cmd = facerig_exe().string() + " info " + (t / "d.glb").string() + " > " + (t / "out.txt").string() + " 2>&1";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << read_text(t / "out.txt");
  EXPECT_NE(read_text(t / "out.txt").find("degenerate"), std::string::npos) << read_text(t / "out.txt");
}

TEST_F(BadMesh, UnknownExtensionAndMissingFile) {
  write_text(t / "a.stl", "solid");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "a.stl"); }, {"a.stl", "unknown mesh format"}));
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "none.ply"); }, {"none.ply", "does not exist"}));
}

TEST_F(BadMesh, NotANumber) {
  write_text(t / "x.obj", "v 0 zero 0\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "x.obj"); }, {"x.obj", "line 1", "'zero' is not a number"}));
}

// A .gltf whose one buffer (three float positions) is read from `uri`.
std::string external_gltf(const std::string& uri) {
  return R"({"asset":{"version":"2.0"},"buffers":[{"byteLength":36,"uri":")" + uri +
         R"("}],"bufferViews":[{"buffer":0,"byteLength":36}],"accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}],)"
         R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"mode":0}]}],"nodes":[{"mesh":0}],"scenes":[{"nodes":[0]}]})";
}

// Buffer URIs reach only files in the glTF's own folder, and nothing in them is expanded
// (the cases of other glTF loaders' security reports: `..`, absolute paths, `~`, `$VAR`,
// backticks, percent-encoded dots, a symbolic link out of the folder).
TEST(HostileFiles, GltfBufferUrisStayInTheFilesFolder) {
  TempDir t;
  const float p[9] = {0, 0, 0, 1, 0, 0, 0, 1, 0};
  const std::string bin(reinterpret_cast<const char*>(p), sizeof p);
  std::filesystem::create_directories(t / "scan" / "home");
  write_text(t / "outside.bin", bin);
  write_text(t / "scan" / "pos.bin", bin);
  write_text(t / "scan" / "home" / "pos.bin", bin);
  write_text(t / "scan" / "ok.gltf", external_gltf("pos.bin"));
  EXPECT_EQ(read_mesh(t / "scan" / "ok.gltf").num_vertices(), 3);
  write_text(t / "scan" / "sub.gltf", external_gltf("home/pos.bin"));
  EXPECT_EQ(read_mesh(t / "scan" / "sub.gltf").num_vertices(), 3);

  auto refused = [&](const std::string& name, const std::string& uri, std::vector<std::string> words) {
    write_text(t / "scan" / name, external_gltf(uri));
    words.insert(words.begin(), name);
    EXPECT_TRUE(throws_error([&] { read_mesh(t / "scan" / name); }, words)) << uri;
  };
  const std::vector<std::string> outside = {"outside the file's folder"};
  refused("up.gltf", "../outside.bin", outside);
  refused("abs.gltf", (t / "outside.bin").string(), outside);
  refused("pct.gltf", "%2E%2E/outside.bin", outside);
  std::filesystem::create_symlink(t / "outside.bin", t / "scan" / "link.bin");
  refused("link.gltf", "link.bin", outside);

  // `~` and `$VAR` would name scan/home/pos.bin if expanded; they are file names.
  const std::string home = (t / "scan" / "home").string();
  setenv("FACERIG_URI_TEST", home.c_str(), 1);
  const char* old_home = std::getenv("HOME");
  const std::string saved_home = old_home ? old_home : "";
  setenv("HOME", home.c_str(), 1);
  refused("tilde.gltf", "~/pos.bin", {"not found"});
  refused("var.gltf", "$FACERIG_URI_TEST/pos.bin", {"not found"});
  refused("brace.gltf", "${FACERIG_URI_TEST}/pos.bin", {"not found"});
  setenv("HOME", saved_home.c_str(), 1);
  // Backticks run nothing.
  refused("tick.gltf", "`touch " + (t / "ran").string() + "`pos.bin", {"not found"});
  EXPECT_FALSE(std::filesystem::exists(t / "ran"));

  // The working directory is not searched either.
  const auto cwd = std::filesystem::current_path();
  std::filesystem::current_path(t.path());
  refused("cwd.gltf", "outside.bin", {});
  std::filesystem::current_path(cwd);
}

// Clean-up after a killed save removes facerig's own temporaries of dead processes on this
// host, and nothing else: not a user's file with "tmp" in its name, not a temporary that a
// running process (another shard) is writing, not one from another host.
TEST(NothingLost, StaleTemporaryCleanupTouchesOnlyItsOwnFiles) {
  TempDir t;
  const auto own = temporary_path_for(t / "0001.ply");  // this process: alive
  const std::string name = own.filename().string();
  const std::string host_pid = name.substr(name.find(".facerig-tmp-") + 13);
  const std::string host = host_pid.substr(0, host_pid.rfind('-'));
  const std::string dead = ".0002.ply.facerig-tmp-" + host + "-999999999";
  for (const std::string& f :
       std::vector<std::string>{name, dead, "notes.tmp", ".0003.ply.tmp123", ".0004.ply.facerig-tmp-otherhost-999999999"})
    write_text(t / f, "x");
  EXPECT_EQ(remove_stale_temporaries(t.path()), 1);
  EXPECT_FALSE(std::filesystem::exists(t / dead));
  EXPECT_TRUE(std::filesystem::exists(own));
  EXPECT_TRUE(std::filesystem::exists(t / "notes.tmp"));
  EXPECT_TRUE(std::filesystem::exists(t / ".0003.ply.tmp123"));
  EXPECT_TRUE(std::filesystem::exists(t / ".0004.ply.facerig-tmp-otherhost-999999999"));
}

// ===== PNG decoding (core/io/png.h)

namespace {

std::vector<uint16_t> random_samples(const PngSpec& p, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> v(0, p.depth == 16 ? 65535 : 255);
  std::vector<uint16_t> s(size_t(p.width) * size_t(p.height) * size_t(png_channels(p.colour)));
  for (auto& x : s) x = static_cast<uint16_t>(v(rng));
  return s;
}

void expect_same_image(const Image& a, const Image& b, const std::string& what) {
  EXPECT_EQ(a.width, b.width) << what;
  EXPECT_EQ(a.height, b.height) << what;
  EXPECT_TRUE(a.rgba == b.rgba) << what;
  EXPECT_TRUE(a.rgba16 == b.rgba16) << what;
}

// The Error a decode of `bytes` throws, or "" when it throws none.
std::string png_refusal(const std::string& bytes) {
  try {
    Image img;
    decode_png(bytes, "cam0/0001.png", img);
  } catch (const Error& e) {
    EXPECT_EQ(e.file(), "cam0/0001.png");
    return e.field() + ": " + e.reason();
  }
  return "";
}

void refresh_crc(std::string& png, size_t chunk_at) {
  const auto* p = reinterpret_cast<const unsigned char*>(png.data());
  const uint32_t length = (uint32_t(p[chunk_at]) << 24) | (uint32_t(p[chunk_at + 1]) << 16) | (uint32_t(p[chunk_at + 2]) << 8) | p[chunk_at + 3];
  const uint32_t crc = libdeflate_crc32(0, p + chunk_at + 4, length + 4);
  for (int k = 0; k < 4; ++k) png[chunk_at + 8 + length + size_t(k)] = static_cast<char>((crc >> (24 - 8 * k)) & 0xff);
}

}  // namespace

// Every colour type decode_png takes, at both depths, with every row filter and the data
// over many IDAT chunks: the same samples as OpenCV's decoding and as were written.
TEST(PngFile, DecodesEveryFilterDepthAndColourTypeAsOpenCvDoes) {
  for (int depth : {8, 16})
    for (int colour : {0, 2, 4, 6}) {
      const PngSpec p{37, 23, depth, colour, 300, 0};
      const std::vector<uint16_t> samples = random_samples(p, unsigned(depth * 10 + colour));
      const std::string bytes = png_file(p, samples);
      const std::string what = std::to_string(depth) + "-bit colour type " + std::to_string(colour);
      Image fast;
      ASSERT_TRUE(decode_png(bytes, "x.png", fast)) << what;
      expect_same_image(fast, decode_image_opencv(bytes, "x.png"), what);
      const size_t pixel = 7 * 37 + 5, c = size_t(png_channels(colour));
      const uint16_t green = samples[pixel * c + (c >= 3 ? 1 : 0)];
      EXPECT_EQ(depth == 16 ? fast.rgba16[pixel * 4 + 1] : fast.rgba[pixel * 4 + 1], green) << what;
      const uint16_t alpha = c == 2 || c == 4 ? samples[pixel * c + c - 1] : uint16_t(depth == 16 ? 65535 : 255);
      EXPECT_EQ(depth == 16 ? fast.rgba16[pixel * 4 + 3] : fast.rgba[pixel * 4 + 3], alpha) << what;
    }
  // And OpenCV's own writer, as synth and the tests' cameras write.
  cv::Mat rgb(40, 50, CV_8UC3), deep(40, 50, CV_16UC4);
  cv::randu(rgb, 0, 256);
  cv::randu(deep, 0, 65536);
  for (const cv::Mat& m : {rgb, deep}) {
    std::vector<unsigned char> buf;
    ASSERT_TRUE(cv::imencode(".png", m, buf));
    const std::string bytes(buf.begin(), buf.end());
    Image fast;
    ASSERT_TRUE(decode_png(bytes, "x.png", fast));
    expect_same_image(fast, decode_image_opencv(bytes, "x.png"), "OpenCV's PNG of " + std::to_string(m.channels()) + " channels");
  }
}

// A palette or an interlaced file is not decode_png's: read_image gives it to OpenCV.
TEST(PngFile, LeavesPalettesAndInterlacedFilesToOpenCv) {
  const PngSpec p{9, 6, 8, 3, 700, 0};
  std::vector<uint16_t> index(9 * 6);
  for (size_t k = 0; k < index.size(); ++k) index[k] = uint16_t(k % 3);
  const std::vector<uint8_t> palette = {200, 10, 20, 30, 180, 40, 50, 60, 170};
  const std::string bytes = png_file(p, index, palette);
  Image img;
  EXPECT_FALSE(decode_png(bytes, "p.png", img));
  EXPECT_EQ(img.width, 0);
  TempDir t;
  write_text(t / "p.png", bytes);
  const Image read = read_image(t / "p.png");
  ASSERT_EQ(read.width, 9);
  EXPECT_EQ(int(read.rgba[4 * 4 + 0]), 30);   // pixel 4: index 1
  EXPECT_EQ(int(read.rgba[4 * 4 + 1]), 180);
  PngSpec interlaced{9, 6, 8, 2, 700, 1};
  EXPECT_FALSE(decode_png(png_file(interlaced, random_samples(interlaced, 3)), "i.png", img));
}

// A damaged file is refused with its name and the chunk at fault, never read as pixels.
TEST(PngFile, ADamagedFileIsRefusedWithTheFileAndTheChunk) {
  const PngSpec p{31, 17, 8, 6, 400, 0};
  const std::string good = png_file(p, random_samples(p, 5));
  EXPECT_EQ(png_refusal(good), "");
  std::string flipped = good;
  flipped[8 + 25 + 8 + 100] ^= 0x10;  // inside the first IDAT's data
  EXPECT_NE(png_refusal(flipped).find("PNG chunk IDAT: its checksum does not match"), std::string::npos) << png_refusal(flipped);
  EXPECT_NE(png_refusal(good.substr(0, good.size() / 2)).find("is longer than the rest of the file"), std::string::npos);
  EXPECT_NE(png_refusal(good.substr(0, good.size() - 12)).find("ends before its IEND"), std::string::npos);  // IEND cut off
  std::string taller = good;  // IHDR says 34 rows; the data hold 17
  taller[8 + 8 + 7] = 34;
  refresh_crc(taller, 8);
  EXPECT_NE(png_refusal(taller).find("end before the image's last row"), std::string::npos) << png_refusal(taller);
  std::string garbled = flipped;  // the flipped byte with its CRC made to match
  refresh_crc(garbled, 8 + 25);
  const std::string why = png_refusal(garbled);
  EXPECT_TRUE(why.find("damaged") != std::string::npos || why.find("filter type") != std::string::npos) << why;
}

// PNGs another tool wrote (the Khronos MorphStressTest sample's textures: 8-bit RGB, one
// of them 1024 x 1024): decode_png takes them and reads what OpenCV reads.
TEST(PngFile, TexturesFromAnotherToolDecodeAsOpenCvDoes) {
  const auto dir = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/khronos/MorphStressTest/glTF";
  for (const char* name : {"Base_AO.png", "ColorSwatches.png", "TinyGrid.png"}) {
    const std::string bytes = read_file_bytes(dir / name);
    Image fast;
    ASSERT_TRUE(decode_png(bytes, name, fast)) << name;
    expect_same_image(fast, decode_image_opencv(bytes, name), name);
  }
}
