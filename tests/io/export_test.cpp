// Tests of the exports for animators (sabiom/export.hpp) and `sabiom export`: glTF round trips
// (mesh, morph targets and their names, aliases, animations) read back with tinygltf, PC2 bytes,
// the neutral OBJ, frames.json, bad inputs, and the Khronos glTF validator on a real export.
//
// The validator is the npm package gltf-validator that scripts/setup.sh installs (its folder in
// $SABIOM_GLTF_VALIDATOR, default ~/.cache/sabiom/npm/node_modules/gltf-validator), run with
// node through scripts/validate_gltf.js. Its test fails, never skips, when it is missing.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.hpp"

// tinygltf declarations (the implementation is compiled into the sabiom library).
#include "io/tinygltf.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::expect_error;
using test::read_file;
using test::run_command;
using test::shell_quote;

// ---- helpers ----

tinygltf::Model load_glb(const fs::path& path) {
  tinygltf::TinyGLTF loader;
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromFile(&model, &err, &warn, path.string());
  EXPECT_TRUE(ok) << path << ": " << err;
  EXPECT_TRUE(err.empty()) << err;
  return model;
}

// The float components of an accessor (tightly packed FLOAT data).
std::vector<float> floats(const tinygltf::Model& m, int accessor) {
  const tinygltf::Accessor& a = m.accessors.at(accessor);
  EXPECT_EQ(a.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  const int comps = tinygltf::GetNumComponentsInType(static_cast<std::uint32_t>(a.type));
  const tinygltf::BufferView& v = m.bufferViews.at(a.bufferView);
  const auto& data = m.buffers.at(v.buffer).data;
  std::vector<float> out(a.count * comps);
  const std::size_t at = v.byteOffset + a.byteOffset;
  EXPECT_LE(at + out.size() * 4, data.size());
  EXPECT_LE(out.size() * 4, v.byteLength);
  if (at + out.size() * 4 <= data.size()) std::memcpy(out.data(), data.data() + at, out.size() * 4);
  return out;
}

std::vector<std::string> target_names(const tinygltf::Mesh& mesh) {
  std::vector<std::string> names;
  if (!mesh.extras.Has("targetNames")) return names;
  const tinygltf::Value& v = mesh.extras.Get("targetNames");
  for (std::size_t i = 0; i < v.ArrayLen(); ++i)
    names.push_back(v.Get(static_cast<int>(i)).Get<std::string>());
  return names;
}

// A square of two triangles in the z = 0 plane, 1 cm a side, and two targets.
MorphMesh square() {
  MorphMesh m;
  m.name = "square";
  m.positions = {Vec3(0, 0, 0), Vec3(0.01, 0, 0), Vec3(0.01, 0.01, 0), Vec3(0, 0.01, 0)};
  m.triangles = {Tri{0, 1, 2}, Tri{0, 2, 3}};
  m.uv = {Vec2(0, 0), Vec2(1, 0), Vec2(1, 1), Vec2(0, 1)};
  MorphTarget up{"up", m.positions, "muscle"};
  for (Vec3& p : up.positions) p.y() += 0.002;
  up.positions[2].z() = 0.001;
  MorphTarget out{"out", m.positions, "expression"};
  out.positions[1].x() = 0.013;
  out.positions[2].x() = 0.0125;
  m.targets = {up, out};
  m.aliases = {{"mouthSmileLeft", "up"}};
  m.animations.push_back({"rise", {0.0, 0.5, 1.0}, {{0, 0}, {0.5, 0.25}, {1, 0.5}}});
  return m;
}

std::string validator_dir() {
  if (const char* v = std::getenv("SABIOM_GLTF_VALIDATOR"); v != nullptr && *v != '\0') return v;
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  const char* home = std::getenv("HOME");
  const fs::path cache = xdg != nullptr && *xdg != '\0' ? fs::path(xdg)
                         : home != nullptr              ? fs::path(home) / ".cache"
                                                        : fs::path(".cache");
  return (cache / "sabiom" / "npm" / "node_modules" / "gltf-validator").string();
}

// Runs the Khronos validator on `file`: its exit code and the parsed report (null on failure).
std::pair<int, nlohmann::json> validate(const fs::path& file) {
  const std::string script = std::string(SABIOM_SOURCE_DIR) + "/scripts/validate_gltf.js";
  const auto r = run_command("node " + shell_quote(script) + " " + shell_quote(file.string()) +
                             " --validator " + shell_quote(validator_dir()));
  nlohmann::json report = nlohmann::json::parse(r.out, nullptr, false);
  if (r.exit_code != 0 && r.exit_code != 1) ADD_FAILURE() << r.output();
  return {r.exit_code, report.is_discarded() ? nlohmann::json() : report};
}

// ---- glTF ----

TEST(ExportGlb, RoundTripMeshTargetsAliasesAnimation) {
  const fs::path dir = test::fresh_tmp_dir();
  const MorphMesh in = square();
  write_glb((dir / "square.glb").string(), in);
  const tinygltf::Model m = load_glb(dir / "square.glb");
  ASSERT_EQ(m.meshes.size(), 1u);
  ASSERT_EQ(m.nodes.size(), 1u);
  EXPECT_EQ(m.nodes[0].mesh, 0);
  ASSERT_EQ(m.scenes.size(), 1u);
  EXPECT_EQ(m.defaultScene, 0);
  const tinygltf::Mesh& mesh = m.meshes[0];
  EXPECT_EQ(mesh.name, "square");
  ASSERT_EQ(mesh.primitives.size(), 1u);
  const tinygltf::Primitive& p = mesh.primitives[0];
  EXPECT_EQ(p.mode, TINYGLTF_MODE_TRIANGLES);
  EXPECT_EQ(m.accessors.at(p.indices).count, 6u);
  const std::vector<float> pos = floats(m, p.attributes.at("POSITION"));
  ASSERT_EQ(pos.size(), 12u);
  for (int v = 0; v < 4; ++v)
    for (int k = 0; k < 3; ++k) EXPECT_EQ(pos[3 * v + k], static_cast<float>(in.positions[v][k]));
  const std::vector<float> nrm = floats(m, p.attributes.at("NORMAL"));
  for (int v = 0; v < 4; ++v) EXPECT_FLOAT_EQ(nrm[3 * v + 2], 1.0f) << "flat square faces +z";
  const std::vector<float> uv = floats(m, p.attributes.at("TEXCOORD_0"));
  EXPECT_FLOAT_EQ(uv[2 * 3 + 1], 0.0f) << "v flipped to glTF's top-left origin";
  EXPECT_FLOAT_EQ(uv[2 * 0 + 1], 1.0f);

  // Targets: two, then the alias sharing the first's accessors; names in extras.targetNames.
  ASSERT_EQ(p.targets.size(), 3u);
  EXPECT_EQ(target_names(mesh), (std::vector<std::string>{"up", "out", "mouthSmileLeft"}));
  EXPECT_EQ(p.targets[2].at("POSITION"), p.targets[0].at("POSITION"));
  EXPECT_EQ(p.targets[2].at("NORMAL"), p.targets[0].at("NORMAL"));
  ASSERT_TRUE(mesh.extras.Has("aliases"));
  EXPECT_EQ(mesh.extras.Get("aliases").Get("mouthSmileLeft").Get<std::string>(), "up");
  EXPECT_EQ(mesh.extras.Get("targetKinds").Get("out").Get<std::string>(), "expression");
  EXPECT_EQ(mesh.weights, std::vector<double>(3, 0.0));
  for (int t = 0; t < 2; ++t) {
    const int acc = p.targets[t].at("POSITION");
    const std::vector<float> d = floats(m, acc);
    const tinygltf::Accessor& a = m.accessors[acc];
    ASSERT_EQ(a.minValues.size(), 3u);
    ASSERT_EQ(a.maxValues.size(), 3u);
    for (int k = 0; k < 3; ++k) {
      float lo = std::numeric_limits<float>::infinity(), hi = -lo;
      for (int v = 0; v < 4; ++v) {
        const float want = static_cast<float>(in.targets[t].positions[v][k] - in.positions[v][k]);
        EXPECT_EQ(d[3 * v + k], want) << "target " << t << " vertex " << v;
        lo = std::min(lo, want);
        hi = std::max(hi, want);
      }
      EXPECT_EQ(a.minValues[k], lo);
      EXPECT_EQ(a.maxValues[k], hi);
    }
  }

  // Animation: one weights channel on node 0; input = times, output = times x all targets.
  ASSERT_EQ(m.animations.size(), 1u);
  const tinygltf::Animation& an = m.animations[0];
  EXPECT_EQ(an.name, "rise");
  ASSERT_EQ(an.channels.size(), 1u);
  ASSERT_EQ(an.samplers.size(), 1u);
  EXPECT_EQ(an.channels[0].target_path, "weights");
  EXPECT_EQ(an.channels[0].target_node, 0);
  EXPECT_EQ(an.samplers[0].interpolation, "LINEAR");
  const std::vector<float> times = floats(m, an.samplers[0].input);
  EXPECT_EQ(times, (std::vector<float>{0.0f, 0.5f, 1.0f}));
  EXPECT_EQ(m.accessors[an.samplers[0].input].minValues, std::vector<double>{0.0});
  EXPECT_EQ(m.accessors[an.samplers[0].input].maxValues, std::vector<double>{1.0});
  const std::vector<float> w = floats(m, an.samplers[0].output);
  EXPECT_EQ(w, (std::vector<float>{0, 0, 0, 0.5f, 0.25f, 0, 1, 0.5f, 0}));

  // The library's own glTF reader sees the neutral mesh.
  const TriMesh back = load_mesh((dir / "square.glb").string());
  EXPECT_EQ(back.num_vertices(), 4);
  EXPECT_EQ(back.num_triangles(), 2);
}

TEST(ExportGlb, WithoutTargetsOrNormals) {
  const fs::path dir = test::fresh_tmp_dir();
  MorphMesh in = square();
  in.target_normals = false;
  write_glb((dir / "a.glb").string(), in);
  tinygltf::Model m = load_glb(dir / "a.glb");
  EXPECT_EQ(m.meshes.at(0).primitives.at(0).targets.at(0).count("NORMAL"), 0u);
  in.targets.clear();
  in.aliases.clear();
  in.animations.clear();
  write_glb((dir / "b.glb").string(), in);
  m = load_glb(dir / "b.glb");
  EXPECT_TRUE(m.meshes.at(0).primitives.at(0).targets.empty());
  EXPECT_TRUE(m.animations.empty());
}

TEST(ExportGlb, BadInputsNameTheFileAndField) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "bad.glb").string();
  auto with = [&](auto change) {
    MorphMesh m = square();
    change(m);
    return [m, path] { write_glb(path, m); };
  };
  expect_error(with([](MorphMesh& m) { m.positions.clear(); }), {path, "no vertices"});
  expect_error(with([](MorphMesh& m) { m.triangles.clear(); }), {path, "no triangles"});
  expect_error(with([](MorphMesh& m) { m.triangles[1][2] = 4; }),
               {path, "triangle 1", "vertex index 4"});
  expect_error(with([](MorphMesh& m) { m.positions[2].x() = NAN; }), {path, "vertex 2"});
  expect_error(with([](MorphMesh& m) { m.targets[1].name.clear(); }),
               {path, "morph target 1", "empty name"});
  expect_error(with([](MorphMesh& m) { m.targets[1].name = "up"; }), {path, "'up'", "repeated"});
  expect_error(with([](MorphMesh& m) { m.targets[0].positions.pop_back(); }),
               {path, "'up'", "3 positions", "4 vertices"});
  expect_error(with([](MorphMesh& m) { m.targets[0].positions[3].y() = INFINITY; }),
               {path, "'up'", "vertex 3"});
  expect_error(with([](MorphMesh& m) { m.aliases[0].target = "down"; }),
               {path, "'mouthSmileLeft'", "'down'"});
  expect_error(with([](MorphMesh& m) { m.aliases[0].name = "out"; }), {path, "'out'", "repeats"});
  expect_error(with([](MorphMesh& m) { m.aliases[0].name.clear(); }), {path, "alias 0", "empty"});
  expect_error(with([](MorphMesh& m) { m.animations[0].name.clear(); }),
               {path, "animation 0", "empty name"});
  expect_error(with([](MorphMesh& m) { m.animations[0].times_s[2] = 0.5; }),
               {path, "'rise'", "time 2", "strictly increasing"});
  expect_error(with([](MorphMesh& m) { m.animations[0].times_s[0] = -1; }),
               {path, "'rise'", "time 0"});
  expect_error(with([](MorphMesh& m) { m.animations[0].weights.pop_back(); }),
               {path, "'rise'", "2 weight rows", "3 times"});
  expect_error(with([](MorphMesh& m) { m.animations[0].weights[1].push_back(0); }),
               {path, "'rise'", "time 1", "3 weights", "2 morph targets"});
  expect_error(with([](MorphMesh& m) { m.animations[0].weights[1][0] = NAN; }),
               {path, "'rise'", "'up'", "not finite"});
  expect_error(with([](MorphMesh& m) { m.uv.pop_back(); }), {path, "3 uv entries"});
  const std::string nowhere = (dir / "missing" / "x.glb").string();
  expect_error([&] { write_glb(nowhere, square()); }, {nowhere, "cannot write"});
  EXPECT_FALSE(fs::exists(path));
}

// ---- PC2 ----

TEST(ExportPc2, HeaderAndFramesAreByteExact) {
  const fs::path dir = test::fresh_tmp_dir();
  PointCache c;
  c.start_frame = 1;
  c.sample_rate = 0.5;
  c.frames = {{Vec3(0.1, 0.2, 0.3), Vec3(-1, 2.5, 1e-3)},
              {Vec3(0.125, 0.25, 0.5), Vec3(3, 4, 5)},
              {Vec3(0, 0, 0), Vec3(-0.0625, 1, 2)}};
  write_pc2((dir / "a.pc2").string(), c);
  // The expected bytes, built field by field (little endian).
  std::string want("POINTCACHE2\0", 12);
  auto i32 = [&](std::int32_t v) {
    for (int k = 0; k < 4; ++k) want.push_back(static_cast<char>((v >> (8 * k)) & 0xff));
  };
  auto f32 = [&](double d) {
    const float f = static_cast<float>(d);
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    i32(static_cast<std::int32_t>(u));
  };
  i32(1);
  i32(2);
  f32(1.0);
  f32(0.5);
  i32(3);
  for (const auto& frame : c.frames)
    for (const Vec3& p : frame)
      for (int k = 0; k < 3; ++k) f32(p[k]);
  const std::string got = read_file(dir / "a.pc2");
  EXPECT_EQ(got.size(), 32u + 3 * 2 * 12);
  EXPECT_TRUE(got == want) << "PC2 bytes differ";

  const PointCache back = read_pc2((dir / "a.pc2").string());
  EXPECT_EQ(back.start_frame, 1.0);
  EXPECT_EQ(back.sample_rate, 0.5);
  ASSERT_EQ(back.frames.size(), 3u);
  for (std::size_t f = 0; f < 3; ++f) {
    ASSERT_EQ(back.frames[f].size(), 2u);
    for (int i = 0; i < 2; ++i)
      for (int k = 0; k < 3; ++k)
        EXPECT_EQ(back.frames[f][i][k], static_cast<float>(c.frames[f][i][k]));
  }
}

TEST(ExportPc2, BadInputsAndFiles) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "bad.pc2").string();
  PointCache c;
  expect_error([&] { write_pc2(path, c); }, {path, "no samples"});
  c.frames = {{}};
  expect_error([&] { write_pc2(path, c); }, {path, "no points"});
  c.frames = {{Vec3::Zero(), Vec3::Ones()}, {Vec3::Zero()}};
  expect_error([&] { write_pc2(path, c); }, {path, "sample 1", "1 points", "2"});
  c.frames = {{Vec3::Zero(), Vec3(0, NAN, 0)}};
  expect_error([&] { write_pc2(path, c); }, {path, "sample 0 point 1", "not finite"});
  c.frames = {{Vec3::Zero()}};
  c.sample_rate = 0;
  expect_error([&] { write_pc2(path, c); }, {path, "sample_rate"});
  c.sample_rate = 1;
  const std::string nowhere = (dir / "missing" / "x.pc2").string();
  expect_error([&] { write_pc2(nowhere, c); }, {nowhere, "cannot open"});

  write_pc2(path, c);
  std::string bytes = read_file(path);
  test::write_file(dir / "short.pc2", bytes.substr(0, bytes.size() - 1));
  expect_error([&] { (void)read_pc2((dir / "short.pc2").string()); }, {"short.pc2", "bytes"});
  test::write_file(dir / "head.pc2", bytes.substr(0, 20));
  expect_error([&] { (void)read_pc2((dir / "head.pc2").string()); }, {"head.pc2", "truncated"});
  bytes[0] = 'X';
  test::write_file(dir / "sig.pc2", bytes);
  expect_error([&] { (void)read_pc2((dir / "sig.pc2").string()); }, {"sig.pc2", "POINTCACHE2"});
  expect_error([&] { (void)read_pc2((dir / "none.pc2").string()); }, {"none.pc2", "cannot open"});
}

// ---- frames.json ----

FrameLog small_log() {
  FrameLog log;
  log.expression = "smile";
  log.source = "smile.json";
  log.fps = 10;
  log.muscles = {"a.L", "a.R"};
  for (int f = 0; f < 3; ++f) {
    FrameRecord r;
    r.t_s = f * 0.1;
    r.activation = {0.5 * f, 0.25 * f};
    r.force_n = {1.0 * f, 0.5 * f};
    r.landmarks = {Vec3(0.01 * f, 0.02, 0.03), Vec3(-0.01, 0.0123456789, 0)};
    r.weight = 0.5 * f;
    log.frames.push_back(r);
  }
  return log;
}

TEST(ExportFrames, JsonHoldsTheRecords) {
  const fs::path dir = test::fresh_tmp_dir();
  write_frames_json((dir / "smile.frames.json").string(), small_log());
  const auto j = nlohmann::json::parse(read_file(dir / "smile.frames.json"));
  EXPECT_EQ(j["format"], "sabiom-frames");
  EXPECT_EQ(j["version"], 1);
  EXPECT_EQ(j["expression"], "smile");
  EXPECT_EQ(j["fps"], 10.0);
  EXPECT_EQ(j["frame_count"], 3);
  EXPECT_EQ(j["landmark_count"], 2);
  EXPECT_EQ(j["muscles"], (nlohmann::json{"a.L", "a.R"}));
  ASSERT_EQ(j["frames"].size(), 3u);
  const auto& f2 = j["frames"][2];
  EXPECT_EQ(f2["frame"], 2);
  EXPECT_EQ(f2["t_s"], 0.2);
  EXPECT_EQ(f2["weight"], 1.0);
  EXPECT_EQ(f2["activation"], (nlohmann::json{1.0, 0.5}));
  EXPECT_EQ(f2["force_n"], (nlohmann::json{2.0, 1.0}));
  EXPECT_EQ(f2["landmarks_m"][1][1], 0.0123457) << "rounded to 0.1 um";
}

TEST(ExportFrames, BadInputs) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "f.json").string();
  auto with = [&](auto change) {
    FrameLog log = small_log();
    change(log);
    return [log, path] { write_frames_json(path, log); };
  };
  expect_error(with([](FrameLog& l) { l.expression.clear(); }), {path, "empty expression"});
  expect_error(with([](FrameLog& l) { l.fps = 0; }), {path, "fps"});
  expect_error(with([](FrameLog& l) { l.muscles[1].clear(); }), {path, "muscle 1", "empty"});
  expect_error(with([](FrameLog& l) { l.frames[1].activation.pop_back(); }),
               {path, "frame 1", "1 activations", "2 muscles"});
  expect_error(with([](FrameLog& l) { l.frames[2].landmarks.pop_back(); }),
               {path, "frame 2", "1 landmarks"});
  expect_error(with([](FrameLog& l) { l.frames[1].force_n[0] = NAN; }),
               {path, "frame 1", "force of a.L"});
}

// ---- the folder of a face export (synthetic poses) ----

FaceExport synthetic_export() {
  const MorphMesh sq = square();
  FaceExport e;
  e.neutral = sq.positions;
  e.triangles = sq.triangles;
  e.uv = sq.uv;
  ExpressionPoses smile;
  smile.name = "smile";
  smile.apex = sq.targets[1].positions;
  smile.fps = 4;
  for (double w : {0.0, 0.3, 0.8, 1.1}) {
    std::vector<Vec3> p(4);
    for (int v = 0; v < 4; ++v) p[v] = e.neutral[v] + w * (smile.apex[v] - e.neutral[v]);
    smile.frames.push_back(p);
  }
  smile.log = small_log();
  smile.log.frames.push_back(smile.log.frames.back());
  e.expressions.push_back(smile);
  ExpressionPoses still;  // no frames: a target only
  still.name = "still";
  still.apex = sq.targets[0].positions;
  e.expressions.push_back(still);
  e.muscles = {{"zygomaticus_major.L", sq.targets[0].positions, ""},
               {"mentalis", sq.targets[1].positions, "group"},
               {"buccinator.R", sq.targets[0].positions, ""}};
  return e;
}

TEST(ExportFace, FolderWithAliasesAndFittedWeights) {
  const fs::path dir = test::fresh_tmp_dir() / "out";
  const FaceExport e = synthetic_export();
  const auto written = write_animator_export(dir.string(), e);
  EXPECT_EQ(written, (std::vector<std::string>{
                         (dir / "face.glb").string(), (dir / "neutral.obj").string(),
                         (dir / "smile.pc2").string(), (dir / "smile.frames.json").string()}));
  const tinygltf::Model m = load_glb(dir / "face.glb");
  const tinygltf::Mesh& mesh = m.meshes.at(0);
  EXPECT_EQ(
      target_names(mesh),
      (std::vector<std::string>{"smile", "still", "zygomaticus_major.L", "mentalis", "buccinator.R",
                                "mouthSmileLeft", "mouthDimpleRight", "mouthShrugLower"}));
  EXPECT_EQ(mesh.extras.Get("targetKinds").Get("zygomaticus_major.L").Get<std::string>(), "muscle");
  ASSERT_EQ(m.animations.size(), 1u);
  EXPECT_EQ(m.animations[0].name, "smile");
  EXPECT_EQ(floats(m, m.animations[0].samplers[0].input),
            (std::vector<float>{0, 0.25f, 0.5f, 0.75f}));
  const std::vector<float> w = floats(m, m.animations[0].samplers[0].output);
  ASSERT_EQ(w.size(), 4u * 8u);
  const double want[] = {0.0, 0.3, 0.8, 1.1};
  for (int f = 0; f < 4; ++f) {
    EXPECT_NEAR(w[8 * f], want[f], 1e-6) << "fitted weight, frame " << f;
    for (int t = 1; t < 8; ++t) EXPECT_EQ(w[8 * f + t], 0.0f) << "only the expression moves";
  }
  const PointCache c = read_pc2((dir / "smile.pc2").string());
  EXPECT_EQ(c.frames.size(), 4u);
  EXPECT_EQ(c.start_frame, 0.0);
  EXPECT_EQ(c.sample_rate, 1.0);
  const TriMesh obj = load_mesh((dir / "neutral.obj").string());
  ASSERT_EQ(obj.num_vertices(), static_cast<int>(c.frames[0].size()));
  for (int v = 0; v < obj.num_vertices(); ++v)
    EXPECT_NEAR((obj.positions[v] - c.frames[0][v]).norm(), 0.0, 1e-8);
  const auto j = nlohmann::json::parse(read_file(dir / "smile.frames.json"));
  EXPECT_EQ(j["fps"], 4.0);
  EXPECT_NEAR(j["frames"][2]["weight"].get<double>(), 0.8, 1e-6);

  // Given weights replace the fit; no aliases when asked.
  FaceExport g = e;
  g.expressions[0].weights = {0, 0.5, 1, 1};
  g.arkit_aliases = false;
  const MorphMesh mm = face_morph_mesh(g);
  EXPECT_TRUE(mm.aliases.empty());
  EXPECT_EQ(mm.animations.at(0).weights.at(1).at(0), 0.5);
}

TEST(ExportFace, BadInputs) {
  const fs::path dir = test::fresh_tmp_dir();
  auto with = [&](auto change) {
    FaceExport e = synthetic_export();
    change(e);
    return [e, dir] { (void)write_animator_export((dir / "o").string(), e); };
  };
  expect_error(with([](FaceExport& e) { e.expressions[0].name = "a/b"; }), {"'a/b'", "file name"});
  expect_error(with([](FaceExport& e) { e.expressions[0].name.clear(); }), {"''", "file name"});
  expect_error(with([](FaceExport& e) { e.expressions[1].name = "smile"; }),
               {"'smile'", "repeated"});
  expect_error(with([](FaceExport& e) { e.expressions[0].frames[2].pop_back(); }),
               {"'smile'", "frame 2", "3 positions"});
  expect_error(with([](FaceExport& e) {
                 e.expressions[0].weights = {1, 2};
               }),
               {"'smile'", "2 weights", "4 frames"});
  expect_error(with([](FaceExport& e) { e.expressions[0].fps = 0; }), {"'smile'", "fps"});
  expect_error(with([](FaceExport& e) { e.expressions[0].log.frames.pop_back(); }),
               {"'smile'", "log has 3 frames"});
  expect_error(with([](FaceExport& e) { e.muscles[0].name = "smile"; }),
               {"face.glb", "'smile'", "repeated"});
  expect_error(with([](FaceExport& e) { e.muscles[1].positions.pop_back(); }),
               {"face.glb", "'mentalis'", "3 positions"});
}

TEST(ExportFace, Weights) {
  const std::vector<Vec3> n = {Vec3(0, 0, 0), Vec3(1, 0, 0)};
  const std::vector<Vec3> a = {Vec3(0, 1, 0), Vec3(1, 1, 0)};
  EXPECT_DOUBLE_EQ(fit_weight(n, a, {Vec3(0, 0.5, 0), Vec3(1, 0.5, 0.3)}), 0.5);
  EXPECT_EQ(fit_weight(n, n, a), 0.0);
  EXPECT_DOUBLE_EQ(activation_weight({0.3, 0.4}, {0.6, 0.8}), 0.5);
  EXPECT_EQ(activation_weight({0.3, 0.4}, {0, 0}), 0.0);
  expect_error([&] { (void)fit_weight(n, a, {Vec3::Zero()}); }, {"fit_weight"});
  expect_error([&] { (void)activation_weight({1}, {1, 2}); }, {"activation_weight"});
  // Every alias is named once and its muscle has a side or is a group.
  for (const MorphAlias& al : arkit_alias_table()) {
    EXPECT_FALSE(al.name.empty());
    const bool left = contains(al.name, "Left"), right = contains(al.name, "Right");
    if (left) {
      EXPECT_TRUE(al.target.ends_with(".L")) << al.name;
    }
    if (right) {
      EXPECT_TRUE(al.target.ends_with(".R")) << al.name;
    }
  }
}

// ---- `sabiom export` on the default face, checked by the Khronos validator ----

TEST(ExportCli, GlbRoundTripsAndPassesTheKhronosValidator) {
  const fs::path dir = test::fresh_tmp_dir() / "out";
  test::TmpDirCleanup cleanup;
  const auto r = run_command(
      cli("export --subdivide 0 --expressions joy,sadness --muscles "
          "zygomaticus_major.L,zygomaticus_major.R,mentalis --fps 5 --dt 0.2 --duration 0.6 "
          "--tolerance 1e-3 --max-iterations 20 --out " +
          shell_quote(dir.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.err, "static apex poses")) << r.err;
  EXPECT_TRUE(contains(r.out, "8 morph targets")) << r.out;

  const tinygltf::Model m = load_glb(dir / "face.glb");
  // The face, then the rig's teeth rows as meshes and nodes of their own.
  ASSERT_EQ(m.meshes.size(), 3u);
  EXPECT_EQ(m.meshes[1].name, "teeth_upper");
  EXPECT_EQ(m.meshes[2].name, "teeth_lower");
  EXPECT_TRUE(m.meshes[1].primitives.at(0).targets.empty()) << "the upper row is fixed";
  ASSERT_EQ(m.meshes[2].primitives.at(0).targets.size(), 1u);
  EXPECT_EQ(m.meshes[2].extras.Get("targetNames").Get(0).Get<std::string>(), "jaw");
  {
    // At the jaw's full opening the lower incisors move down by centimetres.
    const auto& acc = m.accessors.at(m.meshes[2].primitives[0].targets[0].at("POSITION"));
    ASSERT_EQ(acc.minValues.size(), 3u);
    EXPECT_LT(acc.minValues[1], -0.01);
  }
  EXPECT_EQ(m.scenes.at(0).nodes.size(), 3u);
  const tinygltf::Primitive& p = m.meshes[0].primitives.at(0);
  const int n = static_cast<int>(m.accessors.at(p.attributes.at("POSITION")).count);
  EXPECT_EQ(n, 486) << "level 0 skin";
  EXPECT_EQ(m.accessors.at(p.indices).count, 3u * 916u);
  const std::vector<std::string> names = {
      "joy",      "sadness",        "zygomaticus_major.L", "zygomaticus_major.R",
      "mentalis", "mouthSmileLeft", "mouthSmileRight",     "mouthShrugLower"};
  EXPECT_EQ(target_names(m.meshes[0]), names);
  EXPECT_EQ(p.targets.size(), names.size());
  // The joy target moves the mouth corners (61, 291) up by millimetres.
  const std::vector<float> joy = floats(m, p.targets.at(0).at("POSITION"));
  EXPECT_GT(joy[3 * 61 + 1], 5e-4f);
  EXPECT_GT(joy[3 * 291 + 1], 5e-4f);
  ASSERT_EQ(m.animations.size(), 2u);
  for (int a = 0; a < 2; ++a) {
    EXPECT_EQ(m.animations[a].name, names[a]);
    ASSERT_EQ(m.animations[a].channels.size(), 1u);
    ASSERT_EQ(m.animations[a].samplers.size(), 1u);
    EXPECT_EQ(m.animations[a].channels[0].target_path, "weights");
    const auto& s = m.animations[a].samplers[0];
    EXPECT_EQ(m.accessors.at(s.input).count, 4u) << "0.6 s at 5 fps";
    EXPECT_EQ(m.accessors.at(s.output).count, 4u * names.size());
    const std::vector<float> w = floats(m, s.output);
    EXPECT_EQ(w[a], 0.0f) << "rest at t = 0";
    EXPECT_GT(w[3 * names.size() + a], 0.5f) << "near the apex at the end";
  }

  // PC2 and the OBJ: same vertex count and order; the first sample is the neutral skin.
  const TriMesh obj = load_mesh((dir / "neutral.obj").string());
  EXPECT_EQ(obj.num_vertices(), n);
  for (const std::string e : {"joy", "sadness"}) {
    const std::string bytes = read_file(dir / (e + ".pc2"));
    ASSERT_GE(bytes.size(), 32u);
    EXPECT_EQ(bytes.substr(0, 12), std::string("POINTCACHE2\0", 12));
    std::int32_t head[5];
    std::memcpy(head, bytes.data() + 12, sizeof head);
    EXPECT_EQ(head[0], 1);
    EXPECT_EQ(head[1], n);
    EXPECT_EQ(head[4], 4);
    EXPECT_EQ(bytes.size(), 32u + 4u * n * 12u);
    const PointCache c = read_pc2((dir / (e + ".pc2")).string());
    ASSERT_EQ(c.frames.size(), 4u);
    double worst = 0;
    for (int v = 0; v < n; ++v) worst = std::max(worst, (c.frames[0][v] - obj.positions[v]).norm());
    EXPECT_LT(worst, 1e-7);
    const auto j = nlohmann::json::parse(read_file(dir / (e + ".frames.json")));
    EXPECT_EQ(j["frame_count"], 4);
    EXPECT_EQ(j["landmark_count"], 468);
    EXPECT_EQ(j["muscles"].size(), 25u);  // the 24 muscles and the jaw
    EXPECT_EQ(j["frames"][3]["t_s"], 0.6);
  }

  // The Khronos glTF validator: no errors (a missing validator fails this test).
  ASSERT_TRUE(fs::exists(fs::path(validator_dir()) / "index.js"))
      << "the Khronos glTF validator is not installed in " << validator_dir()
      << ": run scripts/setup.sh install (or set SABIOM_GLTF_VALIDATOR)";
  const auto [code, report] = validate(dir / "face.glb");
  ASSERT_TRUE(report.is_object()) << "no report from the validator";
  EXPECT_EQ(code, 0) << report.dump(2);
  EXPECT_EQ(report["issues"]["numErrors"], 0) << report.dump(2);
  EXPECT_EQ(report["issues"]["numWarnings"], 0) << report.dump(2);
  EXPECT_EQ(report["info"]["animationCount"], 2);
  EXPECT_EQ(report["info"]["hasMorphTargets"], true);
  EXPECT_GE(report["info"].value("maxUVs", 0), 1) << "texture coordinates";
  // The OBJ's faces are v/vt/vn.
  const std::string text = read_file(dir / "neutral.obj");
  EXPECT_TRUE(contains(text, "\nvt ")) << "no vt";
  EXPECT_TRUE(contains(text, "\nvn ")) << "no vn";
  const auto f = text.find("\nf ");
  ASSERT_NE(f, std::string::npos);
  const std::string face = text.substr(f + 1, text.find('\n', f + 1) - f - 1);
  EXPECT_EQ(std::count(face.begin(), face.end(), '/'), 6) << face;
}

TEST(ExportCli, ValidatorScriptReportsErrors) {
  ASSERT_TRUE(fs::exists(fs::path(validator_dir()) / "index.js"))
      << "the Khronos glTF validator is not installed in " << validator_dir()
      << ": run scripts/setup.sh install (or set SABIOM_GLTF_VALIDATOR)";
  // A .glb whose POSITION min/max is wrong: the validator must flag it (the check is live).
  const fs::path dir = test::fresh_tmp_dir();
  write_glb((dir / "good.glb").string(), square());
  std::string bytes = read_file(dir / "good.glb");
  const std::string key = "\"max\":[0.00";  // POSITION's max x: 0.01f = 0.0099999997...
  const auto at = bytes.find(key);
  ASSERT_NE(at, std::string::npos) << bytes.substr(20, 400);
  bytes[at + key.size() - 1] = '1';  // 0.0199999997...: same length, wrong bound
  test::write_file(dir / "bad.glb", bytes);
  EXPECT_EQ(validate(dir / "good.glb").first, 0);
  const auto [code, report] = validate(dir / "bad.glb");
  EXPECT_EQ(code, 1);
  EXPECT_GT(report["issues"]["numErrors"].get<int>(), 0) << report.dump(2);
}

TEST(ExportCli, BadCommandLines) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string out = " --out " + shell_quote((dir / "o").string());
  auto r = run_command(cli("export --subdivide 0 --expressions nope" + out));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.err, "nope")) << r.err;
  r = run_command(cli("export --subdivide 0 --expressions joy --muscles nosuch" + out));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.err, "nosuch")) << r.err;
  r = run_command(cli("export --subdivide 0 --expressions joy,joy" + out));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.err, "twice")) << r.err;
  r = run_command(cli("export --subdivide 0 --weights sometimes" + out));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.err, "--weights")) << r.err;
  r = run_command(cli("export --subdivide 0 --muscles all,mentalis" + out));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.err, "stands alone")) << r.err;
  r = run_command(cli("export --subdivide 0"));
  EXPECT_NE(r.exit_code, 0) << "--out is required";
  EXPECT_FALSE(fs::exists(dir / "o"));
}

}  // namespace
}  // namespace sabiom
