// Writes the seed corpora of the fuzz targets that need the default face (OBJ, PLY, glTF/GLB,
// landmarks, PC2, PNG) into OUT/<target>/: the project's own output, valid by construction.
//   make_seeds OUT
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/tissue/face.hpp>
#include <string>

namespace fs = std::filesystem;
using namespace sabiom;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: make_seeds OUT\n");
    return 2;
  }
  try {
    const fs::path out = argv[1];
    for (const char* t : {"obj", "ply", "gltf", "landmarks", "pc2", "png"}) {
      fs::create_directories(out / t);
    }
    const TriMesh canonical = mediapipe::load_canonical_mesh();
    const Face face = load_default_face();
    write_obj((out / "obj/canonical.obj").string(), canonical, "MediaPipe canonical face");
    write_obj((out / "obj/face_uv.obj").string(), face.skin);
    write_ply((out / "ply/canonical_binary.ply").string(), canonical, true, "canonical face");
    write_ply((out / "ply/canonical_ascii.ply").string(), canonical, false);
    write_ply((out / "ply/face_uv.ply").string(), face.skin, true);

    // A GLB with one morph target and one animation, as `sabiom export` writes them.
    MorphMesh m;
    m.positions = face.skin.positions;
    m.triangles = face.skin.triangles;
    m.uv = face.skin.uv;
    MorphTarget smile;
    smile.name = "smile";
    smile.positions = face.skin.positions;
    for (Vec3& p : smile.positions) p.y() += 0.001 * p.x();
    m.targets.push_back(smile);
    m.animations.push_back({"smile", {0.0, 0.5, 1.0}, {{0.0}, {1.0}, {0.0}}});
    write_glb((out / "gltf/face.glb").string(), m);

    std::ofstream lm(out / "landmarks/named.json");
    lm << "{";
    bool first = true;
    for (const auto& [name, index] : face.landmarks) {
      lm << (first ? "" : ", ") << '"' << name << "\": " << index;
      first = false;
    }
    lm << "}\n";
    lm.close();

    PointCache cache;
    cache.frames = {canonical.positions, canonical.positions};
    for (Vec3& p : cache.frames[1]) p *= 1.01;
    write_pc2((out / "pc2/canonical.pc2").string(), cache);
    cache.frames.resize(1);
    cache.frames[0].resize(3);
    write_pc2((out / "pc2/three_points.pc2").string(), cache);

    Image img(16, 8, {200, 180, 160, 255});
    draw_text(img, 1, 1, "ab", {0, 0, 0, 255});
    write_png((out / "png/text.png").string(), img);
    write_png((out / "png/transparent.png").string(), Image(3, 2, {10, 20, 30, 40}));
  } catch (const Error& e) {
    std::fprintf(stderr, "make_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
