// Tests for the protobuf wire-format reader and the MediaPipe canonical mesh loader.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/protobuf.hpp>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

using protobuf::Field;
using protobuf::Reader;
using protobuf::WireType;
using test::contains;
using test::error_of;
using Bytes = std::vector<std::uint8_t>;

// --- A tiny protobuf encoder for hand-made messages.

void put_varint(Bytes& b, std::uint64_t v) {
  while (v >= 0x80) {
    b.push_back(static_cast<std::uint8_t>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  b.push_back(static_cast<std::uint8_t>(v));
}
void put_key(Bytes& b, std::uint32_t field, int wire) {
  put_varint(b, (static_cast<std::uint64_t>(field) << 3) | static_cast<std::uint64_t>(wire));
}
void put_raw_float(Bytes& b, float f) {
  std::uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int k = 0; k < 4; ++k) b.push_back(static_cast<std::uint8_t>(u >> (8 * k)));
}
void put_fixed32_float(Bytes& b, std::uint32_t field, float f) {
  put_key(b, field, 5);
  put_raw_float(b, f);
}
void put_fixed64_double(Bytes& b, std::uint32_t field, double d) {
  put_key(b, field, 1);
  std::uint64_t u;
  std::memcpy(&u, &d, 8);
  for (int k = 0; k < 8; ++k) b.push_back(static_cast<std::uint8_t>(u >> (8 * k)));
}
void put_varint_field(Bytes& b, std::uint32_t field, std::uint64_t v) {
  put_key(b, field, 0);
  put_varint(b, v);
}
void put_bytes_field(Bytes& b, std::uint32_t field, const Bytes& payload) {
  put_key(b, field, 2);
  put_varint(b, payload.size());
  b.insert(b.end(), payload.begin(), payload.end());
}

std::vector<Field> read_all(const Bytes& b) {
  Reader r(b, "test message");
  std::vector<Field> out;
  Field f;
  while (r.next(f)) out.push_back(f);
  return out;
}

// --- Reader

TEST(ProtobufReader, DecodesVarints) {
  // The protobuf documentation's example: field 1 = 150 is 08 96 01.
  const Bytes b = {0x08, 0x96, 0x01};
  const auto fields = read_all(b);
  ASSERT_EQ(fields.size(), 1u);
  EXPECT_EQ(fields[0].number, 1u);
  EXPECT_EQ(fields[0].type, WireType::Varint);
  EXPECT_EQ(fields[0].value, 150u);
  EXPECT_TRUE(fields[0].bytes.empty());

  Bytes m;
  put_varint_field(m, 2, 0);
  put_varint_field(m, 15, 127);  // largest one-byte key, largest one-byte value
  put_varint_field(m, 16, 128);  // two-byte key, two-byte value
  put_varint_field(m, 300, 0xffffffffull);
  put_varint_field(m, 0x1fffffff, std::numeric_limits<std::uint64_t>::max());  // 10-byte varint
  const auto g = read_all(m);
  ASSERT_EQ(g.size(), 5u);
  EXPECT_EQ(g[0].number, 2u);
  EXPECT_EQ(g[0].value, 0u);
  EXPECT_EQ(g[1].number, 15u);
  EXPECT_EQ(g[1].value, 127u);
  EXPECT_EQ(g[2].number, 16u);
  EXPECT_EQ(g[2].value, 128u);
  EXPECT_EQ(g[3].number, 300u);
  EXPECT_EQ(g[3].value, 0xffffffffull);
  EXPECT_EQ(g[4].number, 0x1fffffffu);
  EXPECT_EQ(g[4].value, std::numeric_limits<std::uint64_t>::max());
  for (const Field& f : g) EXPECT_EQ(f.type, WireType::Varint);
}

TEST(ProtobufReader, DecodesFixed32FloatsAndFixed64Doubles) {
  // Field 2, wire type 5, 1.5f = 0x3fc00000 little endian.
  const Bytes b = {0x15, 0x00, 0x00, 0xc0, 0x3f};
  const auto f = read_all(b);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].number, 2u);
  EXPECT_EQ(f[0].type, WireType::Fixed32);
  EXPECT_EQ(f[0].value, 0x3fc00000u);
  EXPECT_EQ(f[0].as_float(), 1.5f);

  Bytes m;
  put_fixed32_float(m, 3, -4.453125f);
  put_fixed32_float(m, 4, std::numeric_limits<float>::denorm_min());
  put_fixed64_double(m, 5, -2.25);
  put_fixed64_double(m, 6, 1e300);
  const auto g = read_all(m);
  ASSERT_EQ(g.size(), 4u);
  EXPECT_EQ(g[0].type, WireType::Fixed32);
  EXPECT_EQ(g[0].as_float(), -4.453125f);
  EXPECT_EQ(g[1].as_float(), std::numeric_limits<float>::denorm_min());
  EXPECT_EQ(g[2].type, WireType::Fixed64);
  EXPECT_EQ(g[2].number, 5u);
  EXPECT_EQ(g[2].as_double(), -2.25);
  EXPECT_EQ(g[3].as_double(), 1e300);
}

TEST(ProtobufReader, DecodesLengthDelimitedAndNestedFields) {
  Bytes inner;
  put_varint_field(inner, 1, 7);
  put_fixed32_float(inner, 2, 0.25f);
  Bytes m;
  put_bytes_field(m, 4, {'a', 'b', 'c'});
  put_bytes_field(m, 5, {});
  put_bytes_field(m, 6, inner);
  put_varint_field(m, 7, 42);
  Reader r(m, "nested");
  Field f;
  ASSERT_TRUE(r.next(f));
  EXPECT_EQ(f.number, 4u);
  EXPECT_EQ(f.type, WireType::LengthDelimited);
  ASSERT_EQ(f.bytes.size(), 3u);
  EXPECT_EQ(f.bytes.data(), m.data() + 2);  // a view into the input, not a copy
  EXPECT_EQ(std::string(f.bytes.begin(), f.bytes.end()), "abc");
  EXPECT_EQ(r.offset(), 5u);
  ASSERT_TRUE(r.next(f));
  EXPECT_EQ(f.number, 5u);
  EXPECT_TRUE(f.bytes.empty());
  ASSERT_TRUE(r.next(f));
  EXPECT_EQ(f.number, 6u);
  ASSERT_EQ(f.bytes.size(), inner.size());
  {
    Reader sub(f.bytes, "inner");
    Field g;
    ASSERT_TRUE(sub.next(g));
    EXPECT_EQ(g.number, 1u);
    EXPECT_EQ(g.value, 7u);
    ASSERT_TRUE(sub.next(g));
    EXPECT_EQ(g.as_float(), 0.25f);
    EXPECT_FALSE(sub.next(g));
  }
  ASSERT_TRUE(r.next(f));
  EXPECT_EQ(f.number, 7u);
  EXPECT_EQ(f.value, 42u);
  EXPECT_TRUE(f.bytes.empty());  // cleared from the previous length-delimited field
  EXPECT_FALSE(r.next(f));
  EXPECT_EQ(r.offset(), m.size());
  EXPECT_FALSE(r.next(f));  // stays at the end
}

TEST(ProtobufReader, PackedPayloadIsOneLengthDelimitedField) {
  // A packed repeated uint32 [3, 270, 86942] (protobuf documentation): 22 06 03 8e 02 9e a7 05.
  const Bytes b = {0x22, 0x06, 0x03, 0x8e, 0x02, 0x9e, 0xa7, 0x05};
  const auto f = read_all(b);
  ASSERT_EQ(f.size(), 1u);
  EXPECT_EQ(f[0].number, 4u);
  EXPECT_EQ(f[0].type, WireType::LengthDelimited);
  EXPECT_EQ(f[0].bytes.size(), 6u);
}

TEST(ProtobufReader, EmptyInputHasNoFields) {
  const Bytes b;
  Reader r(b, "empty");
  Field f;
  EXPECT_FALSE(r.next(f));
  EXPECT_EQ(r.offset(), 0u);
}

// Every malformed input throws sabiom::Error naming the source; none reads out of range (the
// sanitizer build checks that).
TEST(ProtobufReader, MalformedInputThrows) {
  const std::vector<std::pair<std::string, Bytes>> bad = {
      {"key without value", {0x08}},
      {"unterminated varint value", {0x08, 0x96}},
      {"unterminated key", {0x80}},
      {"11-byte varint", {0x08, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01}},
      {"short fixed32", {0x15, 0x00, 0x00, 0xc0}},
      {"short fixed64", {0x19, 1, 2, 3, 4, 5, 6, 7}},
      {"length past the end", {0x22, 0x05, 'a', 'b'}},
      {"huge length", {0x22, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f}},
      {"missing length", {0x22}},
      {"field number 0", {0x00, 0x01}},
      {"start group (wire type 3)", {0x0b}},
      {"end group (wire type 4)", {0x0c}},
      {"wire type 6", {0x0e, 0x00}},
      {"wire type 7", {0x0f, 0x00}},
      {"field number over 2^29 - 1", {0x80, 0x80, 0x80, 0x80, 0x10, 0x00}},
  };
  for (const auto& [name, bytes] : bad) {
    SCOPED_TRACE(name);
    const std::string msg = error_of([&b = bytes] { (void)read_all(b); });
    EXPECT_TRUE(contains(msg, "test message")) << msg;
  }
  // A good field before the bad one is still returned.
  const Bytes b = {0x08, 0x01, 0x15, 0x00};
  Reader r(b, "partial");
  Field f;
  ASSERT_TRUE(r.next(f));
  EXPECT_EQ(f.value, 1u);
  EXPECT_THROW(r.next(f), Error);
}

// --- parse_geometry_metadata on hand-built messages

struct TinyMesh {
  std::vector<float> vertices;  // x y z u v per vertex
  std::vector<std::uint32_t> indices;
};

TinyMesh two_triangles() {
  return {{0, 0, 0,  0.0f, 0.0f,   //
           2, 0, 0,  1.0f, 0.0f,   //
           2, 3, 0,  1.0f, 1.0f,   //
           0, 3, -1, 0.0f, 0.5f},  //
          {0, 1, 2, 0, 2, 3}};
}

// Mesh3d as MediaPipe writes it (repeated fields not packed), or packed.
Bytes mesh3d(const TinyMesh& m, bool packed) {
  Bytes b;
  put_varint_field(b, 1, 0);  // vertex_type VERTEX_PT
  put_varint_field(b, 2, 0);  // primitive_type TRIANGLE
  if (packed) {
    Bytes vb, ib;
    for (float f : m.vertices) put_raw_float(vb, f);
    for (std::uint32_t i : m.indices) put_varint(ib, i);
    put_bytes_field(b, 3, vb);
    put_bytes_field(b, 4, ib);
  } else {
    for (float f : m.vertices) put_fixed32_float(b, 3, f);
    for (std::uint32_t i : m.indices) put_varint_field(b, 4, i);
  }
  put_fixed64_double(b, 9, 3.0);  // an unknown field is skipped
  return b;
}

Bytes metadata(const Bytes& mesh) {
  Bytes b;
  put_varint_field(b, 3, 1);  // input_source
  Bytes procrustes;           // a Procrustes landmark basis entry
  put_varint_field(procrustes, 1, 4);
  put_fixed32_float(procrustes, 2, 0.5f);
  put_bytes_field(b, 2, procrustes);
  put_bytes_field(b, 1, mesh);  // last, so that every strict prefix of the message is invalid
  return b;
}

void expect_two_triangles(const TriMesh& mesh) {
  ASSERT_EQ(mesh.num_vertices(), 4);
  ASSERT_EQ(mesh.num_triangles(), 2);
  ASSERT_EQ(mesh.uv.size(), 4u);
  // Units are the file's (no conversion).
  EXPECT_EQ(mesh.positions[1], Vec3(2, 0, 0));
  EXPECT_EQ(mesh.positions[2], Vec3(2, 3, 0));
  EXPECT_EQ(mesh.positions[3], Vec3(0, 3, -1));
  EXPECT_EQ(mesh.uv[3], Vec2(0, 0.5));
  EXPECT_EQ(mesh.uv[2], Vec2(1, 1));
  EXPECT_EQ(mesh.triangles[0], (Tri{0, 1, 2}));
  EXPECT_EQ(mesh.triangles[1], (Tri{0, 2, 3}));
}

TEST(GeometryMetadata, ParsesHandBuiltTwoTriangleMessage) {
  const auto mesh =
      mediapipe::parse_geometry_metadata(metadata(mesh3d(two_triangles(), false)), "tiny");
  expect_two_triangles(mesh);
}

TEST(GeometryMetadata, ParsesPackedRepeatedFields) {
  const auto mesh =
      mediapipe::parse_geometry_metadata(metadata(mesh3d(two_triangles(), true)), "tiny packed");
  expect_two_triangles(mesh);
  // A large index needs a multi-byte varint in the packed index buffer.
  TinyMesh big = two_triangles();
  for (int i = 0; i < 300; ++i) {
    for (float f : {static_cast<float>(i), 1.0f, 2.0f, 0.0f, 0.0f}) big.vertices.push_back(f);
  }
  big.indices.push_back(303);
  big.indices.push_back(200);
  big.indices.push_back(130);
  const auto m2 = mediapipe::parse_geometry_metadata(metadata(mesh3d(big, true)), "big");
  ASSERT_EQ(m2.num_vertices(), 304);
  ASSERT_EQ(m2.num_triangles(), 3);
  EXPECT_EQ(m2.triangles[2], (Tri{303, 200, 130}));
  EXPECT_EQ(m2.positions[303].x(), 299.0);
}

TEST(GeometryMetadata, InvalidMessagesThrowNamingTheSource) {
  auto expect_bad = [](const Bytes& msg, const std::string& needle) {
    const std::string m = error_of([&] { (void)mediapipe::parse_geometry_metadata(msg, "SRC"); });
    EXPECT_TRUE(contains(m, "SRC")) << m;
    EXPECT_TRUE(contains(m, needle)) << m;
  };
  expect_bad({}, "canonical_mesh");
  {
    Bytes b;
    put_varint_field(b, 3, 1);
    expect_bad(b, "canonical_mesh");
  }
  {
    Bytes b;
    put_varint_field(b, 1, 5);  // canonical_mesh must be length-delimited
    expect_bad(b, "wire type");
  }
  {
    TinyMesh m = two_triangles();
    m.indices[4] = 4;  // only 4 vertices
    expect_bad(metadata(mesh3d(m, false)), "out of range");
  }
  {
    TinyMesh m = two_triangles();
    m.vertices.pop_back();  // 19 floats
    expect_bad(metadata(mesh3d(m, false)), "multiple of 5");
  }
  {
    TinyMesh m = two_triangles();
    m.indices.pop_back();
    expect_bad(metadata(mesh3d(m, true)), "multiple of 3");
  }
  {
    TinyMesh m = two_triangles();
    m.vertices.clear();
    expect_bad(metadata(mesh3d(m, false)), "vertex_buffer");
  }
  {
    Bytes mesh;
    put_bytes_field(mesh, 3, {1, 2, 3, 4, 5, 6});  // packed floats: 6 bytes is not 4k
    expect_bad(metadata(mesh), "vertex_buffer");
  }
  {
    Bytes mesh;
    put_bytes_field(mesh, 4, {0x80});  // packed index with an unterminated varint
    expect_bad(metadata(mesh), "index_buffer");
  }
  {
    Bytes mesh;
    put_fixed64_double(mesh, 4, 1.0);  // index_buffer as fixed64
    expect_bad(metadata(mesh), "index_buffer");
  }
}

TEST(GeometryMetadata, EveryTruncationThrows) {
  const Bytes full = metadata(mesh3d(two_triangles(), false));
  expect_two_triangles(mediapipe::parse_geometry_metadata(full, "full"));
  for (std::size_t len = 0; len < full.size(); ++len) {
    SCOPED_TRACE("prefix of " + std::to_string(len) + " bytes");
    const Bytes prefix(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(len));
    EXPECT_THROW((void)mediapipe::parse_geometry_metadata(prefix, "prefix"), Error);
  }
}

// Random and mutated inputs either parse or throw sabiom::Error; anything else (another
// exception, a crash, an out-of-range read under the sanitizers) fails.
TEST(GeometryMetadata, RandomAndMutatedInputsNeverCrash) {
  std::mt19937 rng(12345);
  const Bytes good = metadata(mesh3d(two_triangles(), true));
  int parsed = 0, rejected = 0;
  auto attempt = [&](const Bytes& b) {
    try {
      (void)mediapipe::parse_geometry_metadata(b, "fuzz");
      ++parsed;
    } catch (const Error&) {
      ++rejected;
    }
  };
  for (int i = 0; i < 3000; ++i) {
    Bytes b(rng() % 64);
    for (auto& x : b) x = static_cast<std::uint8_t>(rng());
    attempt(b);
  }
  for (int i = 0; i < 3000; ++i) {
    Bytes b = good;
    const int flips = 1 + static_cast<int>(rng() % 3);
    for (int k = 0; k < flips; ++k) b[rng() % b.size()] = static_cast<std::uint8_t>(rng());
    attempt(b);
  }
  EXPECT_EQ(parsed + rejected, 6000);
  EXPECT_GT(rejected, 3000);  // nearly all random inputs are rejected
}

// --- load_canonical_mesh on the installed package

TEST(CanonicalMesh, HasMediaPipeCounts) {
  const TriMesh& m = test::canonical_mesh();
  EXPECT_EQ(m.num_vertices(), 468);
  EXPECT_EQ(m.num_triangles(), 898);
  EXPECT_EQ(m.uv.size(), 468u);
  for (const Vec2& t : m.uv) {
    EXPECT_GE(t.x(), 0.0);
    EXPECT_LE(t.x(), 1.0);
    EXPECT_GE(t.y(), 0.0);
    EXPECT_LE(t.y(), 1.0);
  }
  validate_geometry(m, "canonical");
  const Topology topo = build_topology(m.triangles, m.num_vertices(), "canonical");
  // One open boundary (the face outline): eyes and mouth are closed over.
  EXPECT_EQ(topo.boundary_loops.size(), 1u);
  for (int v = 0; v < m.num_vertices(); ++v) EXPECT_FALSE(topo.vertex_tris[v].empty()) << v;
}

TEST(CanonicalMesh, IsInMetres) {
  const TriMesh& m = test::canonical_mesh();
  Vec3 lo = m.positions[0], hi = m.positions[0];
  for (const Vec3& p : m.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const Vec3 size = hi - lo;
  std::cout << "canonical face bounding box " << size.transpose() * 1e3 << " mm\n";
  EXPECT_GT(size.x(), 0.13);  // about 15 cm wide (MODEL.md section 4)
  EXPECT_LT(size.x(), 0.17);
  EXPECT_GT(size.y(), 0.14);
  EXPECT_LT(size.y(), 0.24);
  const double mouth = (m.positions[61] - m.positions[291]).norm();
  EXPECT_NEAR(mouth, 0.049, 0.003);  // cheilion to cheilion, 4.9 cm
  // Landmark 33 (the right eye's outer corner) lies at x = -4.45 cm: +x is the subject's left.
  EXPECT_LT(m.positions[33].x(), 0);
  EXPECT_NEAR(m.positions[33].x(), -0.0445, 0.001);
  EXPECT_GT(m.positions[263].x(), 0);
  // +y up: the forehead lies above the chin. +z toward the viewer: the nose tip is in front.
  EXPECT_GT(m.positions[10].y(), m.positions[152].y() + 0.1);
  EXPECT_GT(m.positions[1].z(), m.positions[33].z());
  EXPECT_GT(m.positions[1].z(), m.positions[10].z());
}

TEST(CanonicalMesh, IsMirrorSymmetricInX) {
  const TriMesh& m = test::canonical_mesh();
  const int n = m.num_vertices();
  std::vector<int> mirror(n, -1);
  double worst = 0;
  for (int i = 0; i < n; ++i) {
    const Vec3 q(-m.positions[i].x(), m.positions[i].y(), m.positions[i].z());
    double best = std::numeric_limits<double>::infinity();
    for (int j = 0; j < n; ++j) {
      const double d = (m.positions[j] - q).norm();
      if (d < best) {
        best = d;
        mirror[i] = j;
      }
    }
    worst = std::max(worst, best);
    EXPECT_LT(best, 1e-6) << "vertex " << i << " has no mirror image";
  }
  std::cout << "largest mirror mismatch " << worst << " m\n";
  // The nearest match is an involution, and the named mirror pairs match.
  for (int i = 0; i < n; ++i) EXPECT_EQ(mirror[mirror[i]], i) << i;
  EXPECT_EQ(mirror[61], 291);
  EXPECT_EQ(mirror[33], 263);
  EXPECT_EQ(mirror[123], 352);
  EXPECT_EQ(mirror[187], 411);
  EXPECT_EQ(mirror[0], 0);  // on the mid-line
  EXPECT_EQ(mirror[13], 13);
}

namespace fs = std::filesystem;

const char* kLoader = "face_mesh_solution_packed_assets_loader.js";
const char* kData = "face_mesh_solution_packed_assets.data";

// The byte range of the canonical mesh in the data file, read out of the loader (so the test does
// not depend on the version's offsets).
std::pair<std::size_t, std::size_t> metadata_range(const std::string& js) {
  const std::size_t at = js.find(mediapipe::kMetadataFile);
  EXPECT_NE(at, std::string::npos);
  const std::size_t s = js.find("\"start\"", at);
  const std::size_t e = js.find("\"end\"", at);
  EXPECT_NE(s, std::string::npos);
  EXPECT_NE(e, std::string::npos);
  const std::size_t start = std::stoull(js.substr(js.find(':', s) + 1));
  const std::size_t end = std::stoull(js.substr(js.find(':', e) + 1));
  return {start, end};
}

// A copy of the package folder in tmp (loader and data only), with hooks to corrupt them.
fs::path copy_package(const std::string& sub, std::string js, std::string data) {
  const fs::path dir = test::fresh_tmp_dir(sub);
  test::write_file(dir / kLoader, js);
  test::write_file(dir / kData, data);
  return dir;
}

TEST(CanonicalMesh, CopiedPackageLoads) {
  const test::TmpDirCleanup cleanup;  // the copies hold 4 MB each
  const fs::path src = test::default_face_dir();
  const std::string js = test::read_file(src / kLoader);
  const std::string data = test::read_file(src / kData);
  const auto [start, end] = metadata_range(js);
  EXPECT_LT(start, end);
  EXPECT_LE(end, data.size());
  const fs::path dir = copy_package("ok", js, data);
  const TriMesh m = mediapipe::load_canonical_mesh(dir.string());
  ASSERT_EQ(m.num_vertices(), 468);
  EXPECT_EQ(m.positions[61], test::canonical_mesh().positions[61]);
}

TEST(CanonicalMesh, MissingPackageNamesTheFileAndSetupScript) {
  const fs::path dir = test::fresh_tmp_dir("empty");
  const std::string msg = error_of([&] { (void)mediapipe::load_canonical_mesh(dir.string()); });
  EXPECT_TRUE(contains(msg, (dir / kLoader).string())) << msg;
  EXPECT_TRUE(contains(msg, "setup.sh")) << msg;
  EXPECT_TRUE(contains(msg, "SABIOM_FACE_MESH_DIR")) << msg;

  const std::string msg2 =
      error_of([] { (void)mediapipe::load_canonical_mesh("/nonexistent/sabiom/face_mesh"); });
  EXPECT_TRUE(contains(msg2, "/nonexistent/sabiom/face_mesh")) << msg2;
  EXPECT_TRUE(contains(msg2, "setup.sh")) << msg2;

  // The loader alone, without the data file: the data file is named.
  const fs::path src = test::default_face_dir();
  const fs::path only_js = test::fresh_tmp_dir("only_js");
  test::write_file(only_js / kLoader, test::read_file(src / kLoader));
  const std::string msg3 =
      error_of([&] { (void)mediapipe::load_canonical_mesh(only_js.string()); });
  EXPECT_TRUE(contains(msg3, (only_js / kData).string())) << msg3;
  EXPECT_TRUE(contains(msg3, "setup.sh")) << msg3;
}

TEST(CanonicalMesh, TruncatedDataThrows) {
  const test::TmpDirCleanup cleanup;  // the copies hold 4 MB each
  const fs::path src = test::default_face_dir();
  const std::string js = test::read_file(src / kLoader);
  const std::string data = test::read_file(src / kData);
  const auto [start, end] = metadata_range(js);
  for (std::size_t keep : {std::size_t{0}, std::size_t{1000}, start, (start + end) / 2, end - 1}) {
    SCOPED_TRACE("data truncated to " + std::to_string(keep) + " bytes");
    const fs::path dir = copy_package("cut" + std::to_string(keep), js, data.substr(0, keep));
    const std::string msg = error_of([&] { (void)mediapipe::load_canonical_mesh(dir.string()); });
    EXPECT_TRUE(contains(msg, (dir / kData).string())) << msg;
    EXPECT_TRUE(contains(msg, "truncated")) << msg;
  }
}

TEST(CanonicalMesh, CorruptDataThrows) {
  const test::TmpDirCleanup cleanup;  // the copies hold 4 MB each
  const fs::path src = test::default_face_dir();
  const std::string js = test::read_file(src / kLoader);
  const std::string data = test::read_file(src / kData);
  const auto [start, end] = metadata_range(js);
  {
    std::string zeroed = data;  // the mesh's bytes zeroed: field number 0
    std::fill(zeroed.begin() + static_cast<std::ptrdiff_t>(start),
              zeroed.begin() + static_cast<std::ptrdiff_t>(end), '\0');
    const fs::path dir = copy_package("zeroed", js, zeroed);
    const std::string msg = error_of([&] { (void)mediapipe::load_canonical_mesh(dir.string()); });
    EXPECT_TRUE(contains(msg, (dir / kData).string())) << msg;
  }
  {
    std::string cut_mesh = data;  // the Mesh3d length prefix made one byte too long
    cut_mesh[start + 1] = static_cast<char>(static_cast<unsigned char>(cut_mesh[start + 1]) + 1);
    const fs::path dir = copy_package("length", js, cut_mesh);
    EXPECT_THROW((void)mediapipe::load_canonical_mesh(dir.string()), Error);
  }
}

TEST(CanonicalMesh, CorruptLoaderThrows) {
  const test::TmpDirCleanup cleanup;  // the copies hold 4 MB each
  const fs::path src = test::default_face_dir();
  const std::string js = test::read_file(src / kLoader);
  const std::string data = test::read_file(src / kData);
  const auto [start, end] = metadata_range(js);
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string s = js;
    const std::size_t at = s.find(from, s.find(mediapipe::kMetadataFile));
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) s.replace(at, from.size(), to);
    return s;
  };
  auto expect_bad_loader = [&](const std::string& sub, const std::string& bad_js,
                               const std::string& file) {
    SCOPED_TRACE(sub);
    const fs::path dir = copy_package(sub, bad_js, data);
    const std::string msg = error_of([&] { (void)mediapipe::load_canonical_mesh(dir.string()); });
    EXPECT_TRUE(contains(msg, (dir / file).string())) << msg;
  };
  // No entry for the metadata file.
  expect_bad_loader("garbage", "this is not the loader script", kLoader);
  expect_bad_loader("renamed",
                    replaced("geometry_pipeline_metadata_landmarks", "geometry_pipeline_other"),
                    kLoader);
  expect_bad_loader("no_end", replaced("\"end\"", "\"fin\""), kLoader);
  // A range outside the data file, or empty / reversed.
  expect_bad_loader(
      "past_end",
      replaced("\"end\": " + std::to_string(end), "\"end\": " + std::to_string(data.size() + 10)),
      kData);
  expect_bad_loader(
      "reversed",
      replaced("\"start\": " + std::to_string(start), "\"start\": " + std::to_string(end + 5)),
      kData);
  // A range that points at the wrong bytes (one past the right start).
  expect_bad_loader(
      "shifted",
      replaced("\"start\": " + std::to_string(start), "\"start\": " + std::to_string(start + 1)),
      kData);
}

}  // namespace
}  // namespace sabiom
