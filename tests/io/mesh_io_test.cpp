// Tests for mesh and landmark file reading and writing.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;

std::string tmp_path(const std::string& name) {
  const fs::path dir = fs::path(SABIOM_TEST_TMP) / "mesh_io";
  fs::create_directories(dir);
  return (dir / name).string();
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  ASSERT_TRUE(out) << path;
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

std::string read_bytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

using test::error_of;

// Expects loading `path` to fail with a message naming the file and containing `needle`.
void expect_load_error(const std::string& path, const std::string& needle) {
  const std::string msg = error_of([&] { (void)load_mesh(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find(needle), std::string::npos) << msg;
}

template <class T>
void append(std::string& out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));  // the test host is little endian (x86-64)
  out.append(b, sizeof(T));
}

std::string base64(const std::string& in) {
  static const char* kChars = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  std::size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const auto n = (static_cast<unsigned char>(in[i]) << 16) |
                   (static_cast<unsigned char>(in[i + 1]) << 8) |
                   static_cast<unsigned char>(in[i + 2]);
    out += kChars[(n >> 18) & 63];
    out += kChars[(n >> 12) & 63];
    out += kChars[(n >> 6) & 63];
    out += kChars[n & 63];
  }
  if (i < in.size()) {
    unsigned n = static_cast<unsigned char>(in[i]) << 16;
    if (i + 1 < in.size()) n |= static_cast<unsigned char>(in[i + 1]) << 8;
    out += kChars[(n >> 18) & 63];
    out += kChars[(n >> 12) & 63];
    out += i + 1 < in.size() ? kChars[(n >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

// A small mesh (two triangles, a quad split along a diagonal) with awkward coordinates.
TriMesh sample_mesh(bool with_uv) {
  TriMesh m;
  m.positions = {Vec3(0.0, 0.0, 0.0), Vec3(0.0123456, -1.5, 2.25), Vec3(1e-3, 3.0e2, -7.125),
                 Vec3(-0.333333, 0.1, 0.7)};
  m.triangles = {Tri{0, 1, 2}, Tri{0, 2, 3}};
  if (with_uv) m.uv = {Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0.25, 0.75)};
  return m;
}

void expect_same(const TriMesh& a, const TriMesh& b, double tol) {
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.num_triangles(), b.num_triangles());
  for (int i = 0; i < a.num_vertices(); ++i) {
    for (int k = 0; k < 3; ++k) {
      EXPECT_NEAR(a.positions[i][k], b.positions[i][k], tol * (1.0 + std::abs(a.positions[i][k])))
          << "vertex " << i;
    }
  }
  for (int t = 0; t < a.num_triangles(); ++t) EXPECT_EQ(a.triangles[t], b.triangles[t]);
  ASSERT_EQ(a.uv.size(), b.uv.size());
  for (std::size_t i = 0; i < a.uv.size(); ++i) {
    EXPECT_NEAR(a.uv[i].x(), b.uv[i].x(), tol);
    EXPECT_NEAR(a.uv[i].y(), b.uv[i].y(), tol);
  }
}

// ---------------------------------------------------------------------------------------------
// Round trips

TEST(MeshIo, ObjRoundTripWithUv) {
  const std::string path = tmp_path("round.obj");
  const TriMesh m = sample_mesh(true);
  write_obj(path, m, "written by a test\nsecond line");
  expect_same(m, load_mesh(path), 1e-8);
  EXPECT_EQ(read_bytes(path).rfind("# written by a test\n# second line\n", 0), 0u);
}

TEST(MeshIo, ObjRoundTripWithoutUv) {
  const std::string path = tmp_path("round_nouv.obj");
  const TriMesh m = sample_mesh(false);
  write_obj(path, m);
  const TriMesh r = load_mesh(path);
  expect_same(m, r, 1e-8);
  EXPECT_TRUE(r.uv.empty());
}

TEST(MeshIo, PlyBinaryRoundTrip) {
  const std::string path = tmp_path("round_bin.PLY");  // extension is case-insensitive
  const TriMesh m = sample_mesh(true);
  write_ply(path, m, true, "binary test");
  const std::string bytes = read_bytes(path);
  EXPECT_NE(bytes.find("format binary_little_endian 1.0\ncomment binary test\n"),
            std::string::npos);
  expect_same(m, load_mesh(path), 1e-6);  // float32 storage
}

TEST(MeshIo, PlyAsciiRoundTrip) {
  const std::string path = tmp_path("round_ascii.ply");
  const TriMesh m = sample_mesh(true);
  write_ply(path, m, false, "ascii test");
  EXPECT_NE(read_bytes(path).find("format ascii 1.0\n"), std::string::npos);
  expect_same(m, load_mesh(path), 1e-8);
  const TriMesh nouv = sample_mesh(false);
  write_ply(path, nouv, false);
  expect_same(nouv, load_mesh(path), 1e-8);
}

TEST(MeshIo, ScaleMultipliesCoordinates) {
  const std::string path = tmp_path("scaled.obj");
  write_obj(path, sample_mesh(false));
  const TriMesh r = load_mesh(path, 0.01);
  EXPECT_NEAR(r.positions[2].y(), 3.0, 1e-12);
  EXPECT_NEAR(r.positions[1].z(), 0.0225, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// OBJ details

TEST(MeshIo, ObjQuadNegativeIndicesAndUv) {
  const std::string path = tmp_path("quad.obj");
  write_bytes(path,
              "# a quad\r\n"
              "mtllib none.mtl\n"
              "o quad\n"
              "v 0 0 0\n"
              "v 1 0 0\n"
              "v 1 1 0\n"
              "v 0 1 0\n"
              "vt 0 0\n"
              "vt 1 0\n"
              "vt 1 1\n"
              "vt 0 1\n"
              "vt 0.5 0.5\n"
              "vn 0 0 1\n"
              "s off\n"
              "f -4/-5/-1 -3/-4/-1 -2/-3/-1 -1/-2/-1\n"
              "f 1/5 3/5 4/5\n");  // later corners must not override the first uv
  const TriMesh m = load_mesh(path);
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_triangles(), 3);
  EXPECT_EQ(m.triangles[0], (Tri{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (Tri{0, 2, 3}));
  EXPECT_EQ(m.triangles[2], (Tri{0, 2, 3}));
  ASSERT_EQ(m.uv.size(), 4u);
  EXPECT_EQ(m.uv[0], Vec2(0, 0));
  EXPECT_EQ(m.uv[2], Vec2(1, 1));
  EXPECT_EQ(m.uv[3], Vec2(0, 1));
}

TEST(MeshIo, ObjPolygonFanAndVertexNormalForms) {
  const std::string path = tmp_path("pentagon.obj");
  write_bytes(path,
              "v 0 0 0\nv 1 0 0\nv 2 1 0\nv 1 2 0\nv 0 1 0\n"
              "vn 0 0 1\n"
              "f 1//1 2//1 3//1 \\\n 4//1 5//1\n");  // with a line continuation
  const TriMesh m = load_mesh(path);
  ASSERT_EQ(m.num_triangles(), 3);
  EXPECT_EQ(m.triangles[0], (Tri{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (Tri{0, 2, 3}));
  EXPECT_EQ(m.triangles[2], (Tri{0, 3, 4}));
  EXPECT_TRUE(m.uv.empty());
}

TEST(MeshIo, ObjUnreferencedUvDefaultsToZero) {
  const std::string path = tmp_path("partial_uv.obj");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nvt 0.5 0.25\nf 1/1 2/1 3/1\n");
  const TriMesh m = load_mesh(path);
  ASSERT_EQ(m.uv.size(), 4u);
  EXPECT_EQ(m.uv[1], Vec2(0.5, 0.25));
  EXPECT_EQ(m.uv[3], Vec2(0, 0));
}

// ---------------------------------------------------------------------------------------------
// PLY details

TEST(MeshIo, PlyAsciiSkipsUnknownProperties) {
  const std::string path = tmp_path("extra_ascii.ply");
  write_bytes(path,
              "ply\r\n"
              "format ascii 1.0\r\n"
              "comment made by hand\n"
              "obj_info nothing\n"
              "element vertex 4\n"
              "property float x\n"
              "property float y\n"
              "property float z\n"
              "property uchar red\n"
              "property list uchar int extra\n"
              "property double s\n"
              "property double t\n"
              "element face 1\n"
              "property uchar flags\n"
              "property list uchar int vertex_index\n"
              "property list uchar float texcoord\n"
              "element edge 1\n"
              "property int vertex1\n"
              "property int vertex2\n"
              "end_header\n"
              "0 0 0 255 2 7 8 0.0 0.0\n"
              "1 0 0 0 0 1.0 0.0\n"
              "1 1 0 0 1 5 1 1\n"
              "0 1 0 0 0 0 1\n"
              "9 4 0 1 2 3 8 0 0 1 0 1 1 0 1\n"
              "0 1\n");
  const TriMesh m = load_mesh(path);
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_triangles(), 2);
  EXPECT_EQ(m.positions[2], Vec3(1, 1, 0));
  EXPECT_EQ(m.triangles[0], (Tri{0, 1, 2}));
  EXPECT_EQ(m.triangles[1], (Tri{0, 2, 3}));
  ASSERT_EQ(m.uv.size(), 4u);
  EXPECT_EQ(m.uv[1], Vec2(1, 0));
  EXPECT_EQ(m.uv[3], Vec2(0, 1));
}

TEST(MeshIo, PlyBinarySkipsUnknownPropertiesOfAnyType) {
  std::string b =
      "ply\n"
      "format binary_little_endian 1.0\n"
      "element material 1\n"
      "property list ushort double weights\n"
      "property char tag\n"
      "element vertex 3\n"
      "property double x\n"
      "property double y\n"
      "property double z\n"
      "property short quality\n"
      "property list uint uint junk\n"
      "property float u\n"
      "property float v\n"
      "element face 1\n"
      "property list int uint vertex_indices\n"
      "property int16 flags\n"
      "end_header\n";
  append<std::uint16_t>(b, 2);
  append<double>(b, 1.0);
  append<double>(b, 2.0);
  append<std::int8_t>(b, -3);
  const double xyz[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 2, 0}};
  for (int i = 0; i < 3; ++i) {
    for (double c : xyz[i]) append<double>(b, c);
    append<std::int16_t>(b, -7);
    append<std::uint32_t>(b, static_cast<std::uint32_t>(i));  // i junk values
    for (int k = 0; k < i; ++k) append<std::uint32_t>(b, 0xdeadbeef);
    append<float>(b, 0.5f * static_cast<float>(i));
    append<float>(b, 0.25f);
  }
  append<std::int32_t>(b, 3);
  append<std::uint32_t>(b, 2);
  append<std::uint32_t>(b, 1);
  append<std::uint32_t>(b, 0);
  append<std::int16_t>(b, 9);
  const std::string path = tmp_path("extra_binary.ply");
  write_bytes(path, b);
  const TriMesh m = load_mesh(path, 2.0);
  ASSERT_EQ(m.num_vertices(), 3);
  ASSERT_EQ(m.num_triangles(), 1);
  EXPECT_EQ(m.positions[2], Vec3(0, 4, 0));
  EXPECT_EQ(m.triangles[0], (Tri{2, 1, 0}));
  ASSERT_EQ(m.uv.size(), 3u);
  EXPECT_EQ(m.uv[2], Vec2(1.0, 0.25));

  // Every truncation of the data section is reported, never read past the end.
  const std::size_t header = b.find("end_header\n") + 11;
  for (std::size_t cut = header; cut + 2 < b.size(); cut += 3) {
    write_bytes(path, b.substr(0, cut));
    expect_load_error(path, "truncated");
  }
}

// ---------------------------------------------------------------------------------------------
// glTF / GLB

TEST(MeshIo, GltfWithDataUriBuffer) {
  std::string bin;
  const float p[3][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  for (const auto& v : p) {
    for (float c : v) append<float>(bin, c);
  }
  append<std::uint16_t>(bin, 0);
  append<std::uint16_t>(bin, 1);
  append<std::uint16_t>(bin, 2);
  append<std::uint16_t>(bin, 0);  // padding
  const std::string json =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],)"
      R"("nodes":[{"mesh":0,"translation":[10,0,0]}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0},"indices":1,"mode":4}]}],)"
      R"("buffers":[{"byteLength":44,"uri":"data:application/octet-stream;base64,)" +
      base64(bin) +
      R"("}],"bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":36},)"
      R"({"buffer":0,"byteOffset":36,"byteLength":6}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3",)"
      R"("min":[0,0,0],"max":[1,1,0]},)"
      R"({"bufferView":1,"componentType":5123,"count":3,"type":"SCALAR"}]})";
  const std::string path = tmp_path("tri.gltf");
  write_bytes(path, json);
  const TriMesh m = load_mesh(path, 0.5);
  ASSERT_EQ(m.num_vertices(), 3);
  ASSERT_EQ(m.num_triangles(), 1);
  EXPECT_EQ(m.triangles[0], (Tri{0, 1, 2}));
  EXPECT_NEAR(m.positions[0].x(), 5.0, 1e-12);
  EXPECT_NEAR(m.positions[1].x(), 5.5, 1e-12);
  EXPECT_NEAR(m.positions[2].y(), 0.5, 1e-12);
  EXPECT_TRUE(m.uv.empty());

  // The same with an external buffer file and no indices.
  write_bytes(tmp_path("tri.bin"), bin.substr(0, 36));
  const std::string ext_json =
      R"({"asset":{"version":"2.0"},)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0}}]}],)"
      R"("buffers":[{"byteLength":36,"uri":"tri.bin"}],)"
      R"("bufferViews":[{"buffer":0,"byteLength":36}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3"}]})";
  const std::string ext_path = tmp_path("tri_external.gltf");
  write_bytes(ext_path, ext_json);
  const TriMesh e = load_mesh(ext_path);
  ASSERT_EQ(e.num_triangles(), 1);
  EXPECT_EQ(e.positions[1], Vec3(1, 0, 0));
}

// Assembles a GLB holding a textured quad under a two-level node hierarchy.
std::string quad_glb(std::uint32_t bad_index = 3, std::uint32_t accessor_count = 4) {
  std::string bin;
  const float p[4][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  for (const auto& v : p) {
    for (float c : v) append<float>(bin, c);
  }
  const float uv[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  for (const auto& v : uv) {
    for (float c : v) append<float>(bin, c);
  }
  for (std::uint32_t i : {0u, 1u, 2u, 0u, 2u, bad_index}) append<std::uint32_t>(bin, i);
  // 48 + 32 + 24 = 104 bytes, already 4-aligned.
  std::string json =
      R"({"asset":{"version":"2.0"},"scene":0,"scenes":[{"nodes":[0]}],)"
      R"("nodes":[{"children":[1],"matrix":[1,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,2,1]},)"
      R"({"mesh":0,"scale":[2,2,2],"rotation":[0,0,0.7071067811865476,0.7071067811865476]}],)"
      R"("meshes":[{"primitives":[{"attributes":{"POSITION":0,"TEXCOORD_0":1},"indices":2}]}],)"
      R"("buffers":[{"byteLength":104}],)"
      R"("bufferViews":[{"buffer":0,"byteOffset":0,"byteLength":48},)"
      R"({"buffer":0,"byteOffset":48,"byteLength":32},)"
      R"({"buffer":0,"byteOffset":80,"byteLength":24}],)"
      R"("accessors":[{"bufferView":0,"componentType":5126,"count":)" +
      std::to_string(accessor_count) +
      R"(,"type":"VEC3"},)"
      R"({"bufferView":1,"componentType":5126,"count":4,"type":"VEC2"},)"
      R"({"bufferView":2,"componentType":5125,"count":6,"type":"SCALAR"}]})";
  while (json.size() % 4 != 0) json += ' ';
  std::string glb = "glTF";
  append<std::uint32_t>(glb, 2);
  append<std::uint32_t>(glb, static_cast<std::uint32_t>(12 + 8 + json.size() + 8 + bin.size()));
  append<std::uint32_t>(glb, static_cast<std::uint32_t>(json.size()));
  append<std::uint32_t>(glb, 0x4E4F534Au);
  glb += json;
  append<std::uint32_t>(glb, static_cast<std::uint32_t>(bin.size()));
  append<std::uint32_t>(glb, 0x004E4942u);
  glb += bin;
  return glb;
}

TEST(MeshIo, GlbWithNodeHierarchy) {
  const std::string path = tmp_path("quad.glb");
  write_bytes(path, quad_glb());
  const TriMesh m = load_mesh(path);
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_triangles(), 2);
  EXPECT_EQ(m.triangles[1], (Tri{0, 2, 3}));
  // Child: rotate 90 degrees about z, scale 2; parent: translate z by 2.
  // (1,0,0) -> (0,2,0) -> (0,2,2); (1,1,0) -> (-2,2,2).
  EXPECT_TRUE(m.positions[0].isApprox(Vec3(0, 0, 2), 1e-9));
  EXPECT_TRUE(m.positions[1].isApprox(Vec3(0, 2, 2), 1e-9)) << m.positions[1].transpose();
  EXPECT_TRUE(m.positions[2].isApprox(Vec3(-2, 2, 2), 1e-9)) << m.positions[2].transpose();
  ASSERT_EQ(m.uv.size(), 4u);
  EXPECT_EQ(m.uv[2], Vec2(1, 1));
}

TEST(MeshIo, GlbErrors) {
  const std::string path = tmp_path("bad.glb");
  write_bytes(path, quad_glb(7));
  const std::string msg = error_of([&] { (void)load_mesh(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("triangle 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("out of range"), std::string::npos) << msg;

  write_bytes(path, quad_glb(3, 5));  // POSITION accessor runs past its bufferView
  expect_load_error(path, "POSITION");

  const std::string good = quad_glb();
  for (std::size_t cut : {std::size_t{0}, std::size_t{3}, std::size_t{19}, std::size_t{40},
                          good.size() / 2, good.size() - 9, good.size() - 1}) {
    write_bytes(path, good.substr(0, cut));
    (void)error_of([&] { (void)load_mesh(path); });
  }
  // A BIN chunk whose length overruns the file by its own 8-byte header.
  std::string overrun = good;
  const std::size_t bin_header = good.size() - 104 - 8;
  const auto len = static_cast<std::uint32_t>(104 + 8);
  std::memcpy(overrun.data() + bin_header, &len, 4);
  write_bytes(path, overrun);
  expect_load_error(path, "truncated");
}

TEST(MeshIo, GltfMalformedJson) {
  const std::string path = tmp_path("broken.gltf");
  write_bytes(path, "{\"asset\": {\"version\": \"2.0\"}, \"meshes\": [");
  expect_load_error(path, "glTF");
}

// ---------------------------------------------------------------------------------------------
// Bad inputs

TEST(MeshIo, MissingFile) {
  expect_load_error(tmp_path("does_not_exist.obj"), "not found");
  expect_load_error(tmp_path("does_not_exist.glb"), "not found");
}

TEST(MeshIo, UnknownExtension) {
  const std::string path = tmp_path("mesh.stl");
  write_bytes(path, "solid x\n");
  expect_load_error(path, "extension");
}

TEST(MeshIo, TruncatedBinaryPly) {
  const std::string path = tmp_path("truncated.ply");
  write_ply(path, sample_mesh(true));
  const std::string bytes = read_bytes(path);
  write_bytes(path, bytes.substr(0, bytes.size() - 5));
  expect_load_error(path, "truncated");
  write_bytes(path, bytes.substr(0, bytes.find("end_header")));
  expect_load_error(path, "end_header");
}

TEST(MeshIo, CorruptObjIndex) {
  const std::string path = tmp_path("bad_index.obj");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 7\n");
  const std::string msg = error_of([&] { (void)load_mesh(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("face 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("index 7"), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 5"), std::string::npos) << msg;

  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n");
  expect_load_error(path, "out of range");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n");
  expect_load_error(path, "out of range");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x3\n");
  expect_load_error(path, "malformed");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n");
  expect_load_error(path, "texture coordinate index 2");
  write_bytes(path, "v 0 0 0\nv 1 0 0\nf 1 2\n");
  expect_load_error(path, "at least 3");
}

TEST(MeshIo, MalformedObjNumber) {
  const std::string path = tmp_path("bad_number.obj");
  write_bytes(path, "v 0 0 0\nv 1 0x 0\nv 0 1 0\nf 1 2 3\n");
  expect_load_error(path, "malformed number '0x'");
  write_bytes(path, "v 0 0\n");
  expect_load_error(path, "3 coordinates");
}

TEST(MeshIo, NanCoordinate) {
  const std::string obj = tmp_path("nan.obj");
  write_bytes(obj, "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  expect_load_error(obj, "vertex 1");
  write_bytes(obj, "v 0 0 0\nv 1 0 0\nv 0 1 inf\nf 1 2 3\n");
  expect_load_error(obj, "vertex 2");

  TriMesh m = sample_mesh(false);
  m.positions[3].x() = std::numeric_limits<double>::quiet_NaN();
  const std::string ply = tmp_path("nan.ply");
  write_ply(ply, m);
  expect_load_error(ply, "vertex 3");
  write_ply(ply, m, false);
  expect_load_error(ply, "vertex 3");
}

TEST(MeshIo, EmptyFiles) {
  for (const char* name : {"empty.obj", "empty.ply", "empty.gltf", "empty.glb"}) {
    const std::string path = tmp_path(name);
    write_bytes(path, "");
    expect_load_error(path, "empty");
  }
  const std::string comments = tmp_path("comments.obj");
  write_bytes(comments, "# nothing here\n\n");
  expect_load_error(comments, "no vertices");
  const std::string points = tmp_path("points.obj");
  write_bytes(points, "v 0 0 0\nv 1 0 0\n");
  expect_load_error(points, "no triangles");
}

TEST(MeshIo, BadPlyContent) {
  const std::string path = tmp_path("bad_content.ply");
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  write_bytes(path, header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  const std::string msg = error_of([&] { (void)load_mesh(path); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  EXPECT_NE(msg.find("face 0: vertex index 3 is out of range"), std::string::npos) << msg;

  write_bytes(path, header + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n");
  expect_load_error(path, "malformed number 'zero'");
  write_bytes(path, header + "0 0 0\n1 0 0\n0 1 0\n3 0 1\n");
  expect_load_error(path, "truncated");
  write_bytes(path, "ply\nformat binary_middle_endian 1.0\nend_header\n");
  expect_load_error(path, "format");
  write_bytes(path, "solid ascii\n");
  expect_load_error(path, "not a PLY file");
  write_bytes(path, "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n");
  expect_load_error(path, "x, y or z");
}

TEST(MeshIo, InvalidScale) {
  const std::string path = tmp_path("scale.obj");
  write_obj(path, sample_mesh(false));
  EXPECT_THROW((void)load_mesh(path, 0.0), Error);
  EXPECT_THROW((void)load_mesh(path, std::nan("")), Error);
}

TEST(MeshIo, WriteFailuresNameThePath) {
  const std::string path = tmp_path("no_such_dir/out.obj");
  std::string msg = error_of([&] { write_obj(path, sample_mesh(false)); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  const std::string ply = tmp_path("no_such_dir/out.ply");
  msg = error_of([&] { write_ply(ply, sample_mesh(false)); });
  EXPECT_NE(msg.find(ply), std::string::npos) << msg;
  if (fs::exists("/dev/full")) {
    msg = error_of([&] { write_ply("/dev/full", sample_mesh(true), false); });
    EXPECT_NE(msg.find("/dev/full"), std::string::npos) << msg;
  }
  TriMesh bad = sample_mesh(true);
  bad.uv.pop_back();
  msg = error_of([&] { write_obj(tmp_path("bad_uv.obj"), bad); });
  EXPECT_NE(msg.find("bad_uv.obj"), std::string::npos) << msg;
}

// ---------------------------------------------------------------------------------------------
// Landmarks

TEST(MeshIo, LoadLandmarks) {
  const std::string path = tmp_path("landmarks.json");
  write_bytes(path, R"({"cheilion_right": 61, "pronasale": 0, "gnathion": 99})");
  const auto lm = load_landmarks(path, 100);
  ASSERT_EQ(lm.size(), 3u);
  EXPECT_EQ(lm.at("cheilion_right"), 61);
  EXPECT_EQ(lm.at("pronasale"), 0);
  EXPECT_EQ(lm.at("gnathion"), 99);
}

void expect_landmark_error(const std::string& name, const std::string& content,
                           const std::vector<std::string>& needles) {
  const std::string path = tmp_path(name);
  write_bytes(path, content);
  const std::string msg = error_of([&] { (void)load_landmarks(path, 100); });
  EXPECT_NE(msg.find(path), std::string::npos) << msg;
  for (const auto& n : needles) EXPECT_NE(msg.find(n), std::string::npos) << msg;
}

TEST(MeshIo, BadLandmarkJson) {
  expect_landmark_error("lm_bad.json", R"({"a": 1,)", {"invalid JSON", "parse error"});
  expect_landmark_error("lm_empty.json", "", {"invalid JSON"});
  expect_landmark_error("lm_array.json", "[1, 2]", {"object", "array"});
  expect_landmark_error("lm_float.json", R"({"a": 1, "tip": 2.5})", {"'tip'", "2.5", "integer"});
  expect_landmark_error("lm_string.json", R"({"tip": "12"})", {"'tip'", "\"12\""});
  const std::string msg = error_of([] { (void)load_landmarks(tmp_path("lm_missing.json"), 10); });
  EXPECT_NE(msg.find("lm_missing.json"), std::string::npos) << msg;
}

TEST(MeshIo, LandmarkOutOfRange) {
  expect_landmark_error("lm_range.json", R"({"ok": 3, "chin": 100})",
                        {"'chin'", "100", "[0, 100)"});
  expect_landmark_error("lm_negative.json", R"({"chin": -1})", {"'chin'", "-1"});
  expect_landmark_error("lm_huge.json", R"({"chin": 18446744073709551615})",
                        {"'chin'", "18446744073709551615"});
}

}  // namespace
}  // namespace sabiom
