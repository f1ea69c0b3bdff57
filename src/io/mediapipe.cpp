#include <charconv>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/protobuf.hpp>
#include <sstream>
#include <vector>

namespace sabiom::mediapipe {

namespace fs = std::filesystem;

std::string default_package_dir() {
  if (const char* env = std::getenv("SABIOM_FACE_MESH_DIR"); env && *env) return env;
  std::string cache;
  if (const char* xdg = std::getenv("XDG_CACHE_HOME"); xdg && *xdg) {
    cache = xdg;
  } else if (const char* home = std::getenv("HOME"); home && *home) {
    cache = std::string(home) + "/.cache";
  } else {
    cache = "/tmp";
  }
  return cache + "/sabiom/npm/node_modules/@mediapipe/face_mesh";
}

namespace {

void parse_mesh3d(std::span<const std::uint8_t> bytes, const std::string& what, TriMesh& mesh) {
  protobuf::Reader r(bytes, what);
  protobuf::Field f;
  std::vector<float> vb;
  std::vector<std::uint32_t> ib;
  while (r.next(f)) {
    if (f.number == 3) {
      if (f.type == protobuf::WireType::Fixed32) {
        vb.push_back(f.as_float());
      } else if (f.type == protobuf::WireType::LengthDelimited) {  // packed encoding
        if (f.bytes.size() % 4 != 0) throw file_error(what, "packed vertex_buffer size not /4");
        for (std::size_t i = 0; i < f.bytes.size(); i += 4) {
          protobuf::Field g;
          std::uint32_t v;
          std::memcpy(&v, f.bytes.data() + i, 4);
          g.value = v;
          vb.push_back(g.as_float());
        }
      } else {
        throw file_error(what, "Mesh3d.vertex_buffer has wrong wire type");
      }
    } else if (f.number == 4) {
      if (f.type == protobuf::WireType::Varint) {
        ib.push_back(static_cast<std::uint32_t>(f.value));
      } else if (f.type == protobuf::WireType::LengthDelimited) {  // packed encoding
        std::size_t pos = 0;
        while (pos < f.bytes.size()) {
          std::uint64_t v = 0;
          int shift = 0;
          while (true) {
            if (pos >= f.bytes.size() || shift > 63)
              throw file_error(what, "truncated packed index_buffer");
            const std::uint8_t b = f.bytes[pos++];
            v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
            shift += 7;
            if (!(b & 0x80)) break;
          }
          ib.push_back(static_cast<std::uint32_t>(v));
        }
      } else {
        throw file_error(what, "Mesh3d.index_buffer has wrong wire type");
      }
    }
  }
  if (vb.empty()) throw file_error(what, "canonical mesh has no vertex_buffer");
  if (vb.size() % 5 != 0) {
    throw file_error(what, "vertex_buffer holds " + std::to_string(vb.size()) +
                               " floats, not a multiple of 5 (x y z u v)");
  }
  if (ib.empty() || ib.size() % 3 != 0) {
    throw file_error(what, "index_buffer holds " + std::to_string(ib.size()) +
                               " indices, not a positive multiple of 3");
  }
  const std::size_t nv = vb.size() / 5;
  mesh.positions.resize(nv);
  mesh.uv.resize(nv);
  for (std::size_t i = 0; i < nv; ++i) {
    mesh.positions[i] = Vec3(vb[5 * i], vb[5 * i + 1], vb[5 * i + 2]);
    mesh.uv[i] = Vec2(vb[5 * i + 3], vb[5 * i + 4]);
  }
  mesh.triangles.resize(ib.size() / 3);
  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t idx = ib[3 * t + k];
      if (idx >= nv) {
        throw file_error(what, "index_buffer entry " + std::to_string(3 * t + k) + " = " +
                                   std::to_string(idx) + " out of range [0, " + std::to_string(nv) +
                                   ")");
      }
      mesh.triangles[t][k] = static_cast<int>(idx);
    }
  }
}

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw file_error(p.string(), "cannot open file");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

TriMesh parse_geometry_metadata(std::span<const std::uint8_t> bytes, const std::string& what) {
  protobuf::Reader r(bytes, what);
  protobuf::Field f;
  TriMesh mesh;
  bool found = false;
  while (r.next(f)) {
    if (f.number == 1) {
      if (f.type != protobuf::WireType::LengthDelimited)
        throw file_error(what, "GeometryPipelineMetadata.canonical_mesh has wrong wire type");
      parse_mesh3d(f.bytes, what, mesh);
      found = true;
    }
  }
  if (!found) throw file_error(what, "no canonical_mesh (field 1) in GeometryPipelineMetadata");
  return mesh;
}

TriMesh load_canonical_mesh(const std::string& package_dir) {
  const fs::path dir(package_dir);
  const fs::path loader = dir / "face_mesh_solution_packed_assets_loader.js";
  const fs::path data = dir / "face_mesh_solution_packed_assets.data";
  const std::string hint = std::string(" (the default face comes from the npm package ") +
                           kPackage + "@" + kVersion +
                           "; install it with `bash scripts/setup.sh install`, or set "
                           "SABIOM_FACE_MESH_DIR to the package folder)";
  if (!fs::exists(loader)) throw file_error(loader.string(), "missing" + hint);
  if (!fs::exists(data)) throw file_error(data.string(), "missing" + hint);
  const std::string js = read_text(loader);
  // {"filename": "/third_party/.../geometry_pipeline_metadata_landmarks.binarypb", "start": N,
  // "end": M}
  auto number_after = [&](std::size_t from, const char* key, unsigned long long& value) {
    const std::size_t k = js.find(key, from);
    if (k == std::string::npos || k > from + 200) return false;
    std::size_t p = js.find(':', k);
    if (p == std::string::npos) return false;
    ++p;
    while (p < js.size() && (js[p] == ' ' || js[p] == '\t')) ++p;
    const auto res = std::from_chars(js.data() + p, js.data() + js.size(), value);
    return res.ec == std::errc();
  };
  const std::size_t at = js.find(std::string("\"") + kMetadataFile + "\"");
  unsigned long long start = 0, end = 0;
  if (at == std::string::npos || !number_after(at, "\"start\"", start) ||
      !number_after(at, "\"end\"", end)) {
    throw file_error(loader.string(), std::string("no entry for ") + kMetadataFile +
                                          " with start and end (corrupt or wrong version)" + hint);
  }
  if (!fs::is_regular_file(data)) throw file_error(data.string(), "not a regular file" + hint);
  std::error_code ec;
  const auto size = fs::file_size(data, ec);
  if (ec) throw file_error(data.string(), "cannot read its size: " + ec.message());
  if (end <= start || end > size) {
    throw file_error(data.string(),
                     "byte range " + std::to_string(start) + "-" + std::to_string(end) +
                         " of the canonical mesh lies outside "
                         "the file (" +
                         std::to_string(size) + " bytes): truncated or wrong version" + hint);
  }
  std::ifstream in(data, std::ios::binary);
  if (!in) throw file_error(data.string(), "cannot open file");
  std::vector<std::uint8_t> bytes(end - start);
  in.seekg(static_cast<std::streamoff>(start));
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  if (!in) throw file_error(data.string(), "read failed (truncated?)");
  TriMesh mesh = parse_geometry_metadata(bytes, data.string() + " [" + kMetadataFile + "]");
  if (mesh.num_vertices() != kNumVertices || mesh.num_triangles() != kNumTriangles) {
    throw file_error(data.string(), "canonical mesh has " + std::to_string(mesh.num_vertices()) +
                                        " vertices and " + std::to_string(mesh.num_triangles()) +
                                        " triangles, expected " + std::to_string(kNumVertices) +
                                        " and " + std::to_string(kNumTriangles) + hint);
  }
  for (auto& p : mesh.positions) p *= 0.01;  // centimetres to metres
  validate_geometry(mesh, data.string() + " [canonical mesh]");
  return mesh;
}

}  // namespace sabiom::mediapipe
