// glTF 2.0 binary (.glb) with named morph targets and weight animations (tinygltf).
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sabiom/core/version.hpp>
#include <sabiom/io/export.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

// tinygltf declarations (the implementation is in mesh_io.cpp).
#include "tinygltf.hpp"

namespace sabiom {
namespace {

using Float3 = std::array<float, 3>;

Float3 to_float3(const Vec3& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

bool finite(const Vec3& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

// Float32 values must stay finite too (a double beyond FLT_MAX becomes infinite).
bool finite_float(const Float3& v) {
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

std::string quoted(const std::string& s) { return "'" + s + "'"; }

class GlbBuilder {
 public:
  GlbBuilder() {
    model_.asset.version = "2.0";
    model_.asset.generator = std::string("SABiom ") + version();
    model_.buffers.emplace_back();
  }

  // A buffer view over `bytes` bytes appended to the buffer (kept 4-byte aligned).
  int add_view(const void* data, std::size_t bytes, int target) {
    auto& bin = model_.buffers[0].data;
    const std::size_t offset = bin.size();
    bin.resize(offset + bytes);
    if (bytes > 0) std::memcpy(bin.data() + offset, data, bytes);
    bin.resize((bin.size() + 3) / 4 * 4, 0);
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = offset;
    view.byteLength = bytes;
    view.target = target;
    model_.bufferViews.push_back(view);
    return static_cast<int>(model_.bufferViews.size()) - 1;
  }

  // A float VEC3 accessor; with min/max (exact, of the float32 values) when `bounds`.
  int add_vec3(const std::vector<Float3>& v, bool bounds,
               int target = TINYGLTF_TARGET_ARRAY_BUFFER) {
    tinygltf::Accessor a;
    a.bufferView = add_view(v.data(), v.size() * sizeof(Float3), target);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = TINYGLTF_TYPE_VEC3;
    a.count = v.size();
    if (bounds) {
      a.minValues.assign(3, std::numeric_limits<double>::infinity());
      a.maxValues.assign(3, -std::numeric_limits<double>::infinity());
      for (const Float3& p : v) {
        for (int k = 0; k < 3; ++k) {
          a.minValues[k] = std::min(a.minValues[k], static_cast<double>(p[k]));
          a.maxValues[k] = std::max(a.maxValues[k], static_cast<double>(p[k]));
        }
      }
    }
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size()) - 1;
  }

  int add_vec2(const std::vector<std::array<float, 2>>& v) {
    tinygltf::Accessor a;
    a.bufferView = add_view(v.data(), v.size() * sizeof(v[0]), TINYGLTF_TARGET_ARRAY_BUFFER);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = TINYGLTF_TYPE_VEC2;
    a.count = v.size();
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size()) - 1;
  }

  int add_indices(const std::vector<std::uint32_t>& idx) {
    tinygltf::Accessor a;
    a.bufferView = add_view(idx.data(), idx.size() * sizeof(std::uint32_t),
                            TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.type = TINYGLTF_TYPE_SCALAR;
    a.count = idx.size();
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size()) - 1;
  }

  // A float SCALAR accessor (animation data: no buffer view target); with min/max when `bounds`.
  int add_scalars(const std::vector<float>& v, bool bounds) {
    tinygltf::Accessor a;
    a.bufferView = add_view(v.data(), v.size() * sizeof(float), 0);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.type = TINYGLTF_TYPE_SCALAR;
    a.count = v.size();
    if (bounds && !v.empty()) {
      a.minValues = {static_cast<double>(*std::min_element(v.begin(), v.end()))};
      a.maxValues = {static_cast<double>(*std::max_element(v.begin(), v.end()))};
    }
    model_.accessors.push_back(a);
    return static_cast<int>(model_.accessors.size()) - 1;
  }

  tinygltf::Model& model() { return model_; }

 private:
  tinygltf::Model model_;
};

std::vector<Vec3> unit_normals(const std::vector<Vec3>& positions, const std::vector<Tri>& tris) {
  std::vector<Vec3> n = vertex_normals(positions, tris);
  // glTF requires unit normals: a vertex in no (or only degenerate) triangles gets +z.
  for (Vec3& v : n) {
    if (!(v.squaredNorm() > 0.5) || !finite(v)) v = Vec3::UnitZ();
  }
  return n;
}

// Positions, triangles and uv of the skin.
void check_skin(const std::string& path, const MorphMesh& m) {
  const std::size_t n = m.positions.size();
  if (n == 0) throw file_error(path, "mesh " + quoted(m.name) + " has no vertices");
  if (m.triangles.empty()) throw file_error(path, "mesh " + quoted(m.name) + " has no triangles");
  if (n > std::numeric_limits<std::uint32_t>::max())
    throw file_error(path, "mesh " + quoted(m.name) + " has too many vertices");
  for (std::size_t v = 0; v < n; ++v) {
    if (!finite(m.positions[v]) || !finite_float(to_float3(m.positions[v]))) {
      std::ostringstream s;
      s << "mesh " << quoted(m.name) << " vertex " << v << " has a non-finite position ("
        << m.positions[v].transpose() << ")";
      throw file_error(path, s.str());
    }
  }
  for (std::size_t t = 0; t < m.triangles.size(); ++t) {
    for (int v : m.triangles[t]) {
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        throw file_error(path, "mesh " + quoted(m.name) + " triangle " + std::to_string(t) +
                                   " has vertex index " + std::to_string(v) + " out of range [0, " +
                                   std::to_string(n) + ")");
      }
    }
  }
  if (!m.uv.empty() && m.uv.size() != n) {
    throw file_error(path, "mesh " + quoted(m.name) + ": " + std::to_string(m.uv.size()) +
                               " uv entries for " + std::to_string(n) + " vertices");
  }
  for (std::size_t v = 0; v < m.uv.size(); ++v) {
    if (!std::isfinite(m.uv[v].x()) || !std::isfinite(m.uv[v].y()))
      throw file_error(path,
                       "mesh " + quoted(m.name) + " uv " + std::to_string(v) + " is not finite");
  }
}

// The morph targets; `names` gets their names.
void check_targets(const std::string& path, const MorphMesh& m, std::set<std::string>& names) {
  const std::size_t n = m.positions.size();
  for (std::size_t k = 0; k < m.targets.size(); ++k) {
    const MorphTarget& t = m.targets[k];
    if (t.name.empty())
      throw file_error(path, "morph target " + std::to_string(k) + " has an empty name");
    if (!names.insert(t.name).second)
      throw file_error(path, "morph target name " + quoted(t.name) + " is repeated");
    if (t.positions.size() != n) {
      throw file_error(path, "morph target " + quoted(t.name) + " has " +
                                 std::to_string(t.positions.size()) + " positions for a mesh of " +
                                 std::to_string(n) + " vertices");
    }
    for (std::size_t v = 0; v < n; ++v) {
      if (!finite(t.positions[v]) || !finite_float(to_float3(t.positions[v] - m.positions[v]))) {
        throw file_error(path, "morph target " + quoted(t.name) + " vertex " + std::to_string(v) +
                                   " has a non-finite position");
      }
    }
  }
}

// The aliases; `names` (the targets') gets theirs.
void check_aliases(const std::string& path, const MorphMesh& m, std::set<std::string>& names) {
  const std::set<std::string> target_names = names;
  for (std::size_t k = 0; k < m.aliases.size(); ++k) {
    const MorphAlias& a = m.aliases[k];
    if (a.name.empty())
      throw file_error(path, "morph target alias " + std::to_string(k) + " has an empty name");
    if (!names.insert(a.name).second)
      throw file_error(
          path, "morph target alias " + quoted(a.name) + " repeats the name of a target or alias");
    if (!target_names.count(a.target))
      throw file_error(path, "morph target alias " + quoted(a.name) + " names target " +
                                 quoted(a.target) + ", which the mesh lacks");
  }
}

void check_animations(const std::string& path, const MorphMesh& m) {
  std::set<std::string> anims;
  for (std::size_t k = 0; k < m.animations.size(); ++k) {
    const WeightAnimation& a = m.animations[k];
    if (a.name.empty())
      throw file_error(path, "animation " + std::to_string(k) + " has an empty name");
    if (!anims.insert(a.name).second)
      throw file_error(path, "animation name " + quoted(a.name) + " is repeated");
    const std::string what = "animation " + quoted(a.name);
    if (m.targets.empty()) throw file_error(path, what + ": the mesh has no morph targets");
    if (a.times_s.empty()) throw file_error(path, what + " has no times");
    if (a.weights.size() != a.times_s.size()) {
      throw file_error(path, what + " has " + std::to_string(a.weights.size()) +
                                 " weight rows for " + std::to_string(a.times_s.size()) + " times");
    }
    for (std::size_t i = 0; i < a.times_s.size(); ++i) {
      const double t = a.times_s[i];
      const bool increasing =
          i == 0 || static_cast<float>(t) > static_cast<float>(a.times_s[i - 1]);
      if (!std::isfinite(t) || t < 0 || !increasing) {
        std::ostringstream s;
        s << what << " time " << i << " = " << t
          << " s: times must be >= 0 and strictly increasing (as float32)";
        throw file_error(path, s.str());
      }
      if (a.weights[i].size() != m.targets.size()) {
        throw file_error(path, what + " time " + std::to_string(i) + " has " +
                                   std::to_string(a.weights[i].size()) + " weights for " +
                                   std::to_string(m.targets.size()) + " morph targets");
      }
      for (std::size_t j = 0; j < a.weights[i].size(); ++j) {
        const double w = a.weights[i][j];
        if (!std::isfinite(w) || !std::isfinite(static_cast<float>(w))) {
          throw file_error(path, what + " time " + std::to_string(i) + " weight of " +
                                     quoted(m.targets[j].name) + " is not finite");
        }
      }
    }
  }
}

void check_parts(const std::string& path, const MorphMesh& m) {
  std::set<std::string> parts{m.name};
  for (const RigidPart& p : m.parts) {
    const std::string what = "part " + quoted(p.name);
    if (p.name.empty() || !parts.insert(p.name).second)
      throw file_error(path, what + ": empty or repeated mesh name");
    const std::size_t pn = p.positions.size();
    if (pn == 0 || p.triangles.empty())
      throw file_error(path, what + " has no vertices or triangles");
    if (p.normals.size() != pn)
      throw file_error(path, what + ": " + std::to_string(p.normals.size()) + " normals for " +
                                 std::to_string(pn) + " vertices");
    if (!p.target_name.empty() &&
        (p.target_positions.size() != pn || p.target_normals.size() != pn))
      throw file_error(path, what + ": its target " + quoted(p.target_name) +
                                 " has the wrong number of positions or normals");
    for (const Tri& t : p.triangles)
      for (int v : t)
        if (v < 0 || static_cast<std::size_t>(v) >= pn)
          throw file_error(path, what + ": vertex index " + std::to_string(v) + " out of range");
    for (std::size_t v = 0; v < pn; ++v) {
      const bool ok =
          finite(p.positions[v]) && finite(p.normals[v]) &&
          std::abs(p.normals[v].norm() - 1) < 1e-3 &&
          (p.target_name.empty() || (finite(p.target_positions[v]) && finite(p.target_normals[v])));
      if (!ok)
        throw file_error(path,
                         what + " vertex " + std::to_string(v) +
                             ": non-finite position or normal, or a normal not of unit length");
    }
  }
}

void check_mesh(const std::string& path, const MorphMesh& m) {
  check_skin(path, m);
  std::set<std::string> names;
  check_targets(path, m, names);
  check_aliases(path, m, names);
  check_animations(path, m);
  check_parts(path, m);
}

std::vector<std::uint32_t> index_list(const std::vector<Tri>& triangles) {
  std::vector<std::uint32_t> idx;
  idx.reserve(3 * triangles.size());
  for (const Tri& t : triangles)
    for (int v : t) idx.push_back(static_cast<std::uint32_t>(v));
  return idx;
}

std::vector<Float3> float3s(const std::vector<Vec3>& v) {
  std::vector<Float3> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) out[i] = to_float3(v[i]);
  return out;
}

// A TRIANGLES primitive: its indices, then POSITION (with min/max) and NORMAL, in that order.
tinygltf::Primitive triangle_primitive(GlbBuilder& b, const std::vector<Float3>& pos,
                                       const std::vector<Float3>& nrm,
                                       const std::vector<Tri>& triangles) {
  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.indices = b.add_indices(index_list(triangles));
  prim.attributes["POSITION"] = b.add_vec3(pos, true);
  prim.attributes["NORMAL"] = b.add_vec3(nrm, false);
  return prim;
}

// The skin's primitive: indices, POSITION, NORMAL and (with uv) TEXCOORD_0, v flipped for glTF.
tinygltf::Primitive skin_primitive(GlbBuilder& b, const MorphMesh& m,
                                   const std::vector<Vec3>& normals) {
  const std::size_t n = m.positions.size();
  tinygltf::Primitive prim =
      triangle_primitive(b, float3s(m.positions), float3s(normals), m.triangles);
  if (!m.uv.empty()) {
    std::vector<std::array<float, 2>> uv(n);
    for (std::size_t v = 0; v < n; ++v)
      uv[v] = {static_cast<float>(m.uv[v].x()), static_cast<float>(1.0 - m.uv[v].y())};
    prim.attributes["TEXCOORD_0"] = b.add_vec2(uv);
  }
  return prim;
}

// The mesh extras naming the morph targets, the aliases and the kinds.
struct TargetNames {
  tinygltf::Value::Array names;
  tinygltf::Value::Object kinds;
  tinygltf::Value::Object aliases;
};

// Targets: POSITION deltas (with min/max: required), NORMAL deltas optional; an alias reuses
// its target's accessors, so its data is not stored twice.
TargetNames add_targets(GlbBuilder& b, const MorphMesh& m, const std::vector<Vec3>& normals,
                        tinygltf::Primitive& prim) {
  const std::size_t n = m.positions.size();
  std::map<std::string, std::map<std::string, int>> by_name;
  TargetNames out;
  for (const MorphTarget& t : m.targets) {
    std::vector<Float3> d(n);
    for (std::size_t v = 0; v < n; ++v) d[v] = to_float3(t.positions[v] - m.positions[v]);
    std::map<std::string, int> attrs;
    attrs["POSITION"] = b.add_vec3(d, true);
    if (m.target_normals) {
      const std::vector<Vec3> tn = unit_normals(t.positions, m.triangles);
      for (std::size_t v = 0; v < n; ++v) d[v] = to_float3(tn[v] - normals[v]);
      attrs["NORMAL"] = b.add_vec3(d, false);
    }
    prim.targets.push_back(attrs);
    by_name[t.name] = attrs;
    out.names.emplace_back(t.name);
    if (!t.kind.empty()) out.kinds[t.name] = tinygltf::Value(t.kind);
  }
  for (const MorphAlias& a : m.aliases) {
    prim.targets.push_back(by_name.at(a.target));
    out.names.emplace_back(a.name);
    out.aliases[a.name] = tinygltf::Value(a.target);
    out.kinds[a.name] = tinygltf::Value(std::string("alias"));
  }
  return out;
}

tinygltf::Material skin_material() {
  tinygltf::Material mat;
  mat.name = "skin";
  mat.pbrMetallicRoughness.baseColorFactor = {0.80, 0.62, 0.54, 1.0};
  mat.pbrMetallicRoughness.metallicFactor = 0.0;
  mat.pbrMetallicRoughness.roughnessFactor = 0.6;
  mat.doubleSided = true;  // the face is an open surface
  return mat;
}

tinygltf::Mesh skin_mesh(const MorphMesh& m, const tinygltf::Primitive& prim,
                         const TargetNames& names) {
  const std::size_t num_targets = prim.targets.size();
  tinygltf::Mesh mesh;
  mesh.name = m.name;
  mesh.primitives.push_back(prim);
  if (num_targets > 0) {
    mesh.weights.assign(num_targets, 0.0);
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(names.names);
    if (!names.aliases.empty()) extras["aliases"] = tinygltf::Value(names.aliases);
    if (!names.kinds.empty()) extras["targetKinds"] = tinygltf::Value(names.kinds);
    mesh.extras = tinygltf::Value(extras);
  }
  return mesh;
}

// A rigid part: a mesh (with its one target, if any), a material and a node in `scene`.
void add_part(GlbBuilder& b, const RigidPart& p, tinygltf::Scene& scene) {
  auto& model = b.model();
  const std::size_t pn = p.positions.size();
  std::vector<Float3> pnrm(pn);
  for (std::size_t v = 0; v < pn; ++v) pnrm[v] = to_float3(p.normals[v].normalized());
  tinygltf::Primitive pr = triangle_primitive(b, float3s(p.positions), pnrm, p.triangles);
  tinygltf::Mesh pm;
  pm.name = p.name;
  if (!p.target_name.empty()) {
    std::vector<Float3> d(pn);
    std::map<std::string, int> attrs;
    for (std::size_t v = 0; v < pn; ++v) d[v] = to_float3(p.target_positions[v] - p.positions[v]);
    attrs["POSITION"] = b.add_vec3(d, true);
    for (std::size_t v = 0; v < pn; ++v)
      d[v] = to_float3(p.target_normals[v].normalized() - p.normals[v].normalized());
    attrs["NORMAL"] = b.add_vec3(d, false);
    pr.targets.push_back(attrs);
    pm.weights = {0.0};
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(tinygltf::Value::Array{tinygltf::Value(p.target_name)});
    pm.extras = tinygltf::Value(extras);
  }
  tinygltf::Material pmat;
  pmat.name = p.name;
  pmat.pbrMetallicRoughness.baseColorFactor = {p.colour[0], p.colour[1], p.colour[2], p.colour[3]};
  pmat.pbrMetallicRoughness.metallicFactor = 0.0;
  pmat.pbrMetallicRoughness.roughnessFactor = 0.4;
  pr.material = static_cast<int>(model.materials.size());
  model.materials.push_back(pmat);
  pm.primitives.push_back(pr);
  tinygltf::Node pnode;
  pnode.name = p.name;
  pnode.mesh = static_cast<int>(model.meshes.size());
  model.meshes.push_back(pm);
  scene.nodes.push_back(static_cast<int>(model.nodes.size()));
  model.nodes.push_back(pnode);
}

// A weight animation of the skin node (node 0); the aliases' weights stay at 0.
void add_animation(GlbBuilder& b, const WeightAnimation& a, std::size_t num_targets,
                   std::size_t num_aliases) {
  std::vector<float> times(a.times_s.size());
  std::vector<float> values;
  values.reserve(a.times_s.size() * num_targets);
  for (std::size_t i = 0; i < a.times_s.size(); ++i) {
    times[i] = static_cast<float>(a.times_s[i]);
    for (double w : a.weights[i]) values.push_back(static_cast<float>(w));
    values.resize(values.size() + num_aliases, 0.0f);
  }
  tinygltf::AnimationSampler s;
  s.input = b.add_scalars(times, true);
  s.output = b.add_scalars(values, false);
  s.interpolation = "LINEAR";
  tinygltf::AnimationChannel c;
  c.sampler = 0;
  c.target_node = 0;
  c.target_path = "weights";
  tinygltf::Animation anim;
  anim.name = a.name;
  anim.samplers.push_back(s);
  anim.channels.push_back(c);
  b.model().animations.push_back(anim);
}

void write_model(const std::string& path, tinygltf::Model& model) {
  tinygltf::TinyGLTF gltf;
  std::ostringstream bytes(std::ios::binary);
  if (!gltf.WriteGltfSceneToStream(&model, bytes, false, true))
    throw file_error(path, "cannot serialise the glTF model");
  const std::string data = bytes.str();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) throw file_error(path, "cannot write: " + std::string(std::strerror(errno)));
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
  out.close();
  if (!out) throw file_error(path, "error while writing file");
}

}  // namespace

// The buffer holds the skin's data, its targets', the parts' and the animations', in that order.
void write_glb(const std::string& path, const MorphMesh& m) {
  if (path.empty()) throw Error("write_glb: empty file name");
  check_mesh(path, m);
  GlbBuilder b;
  const std::vector<Vec3> normals = unit_normals(m.positions, m.triangles);
  tinygltf::Primitive prim = skin_primitive(b, m, normals);
  const TargetNames names = add_targets(b, m, normals, prim);
  const std::size_t num_targets = prim.targets.size();

  auto& model = b.model();
  model.materials.push_back(skin_material());
  prim.material = 0;
  model.meshes.push_back(skin_mesh(m, prim, names));
  tinygltf::Node node;
  node.name = m.name;
  node.mesh = 0;
  model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.name = "scene";
  scene.nodes = {0};
  for (const RigidPart& p : m.parts) add_part(b, p, scene);
  model.scenes.push_back(scene);
  model.defaultScene = 0;
  for (const WeightAnimation& a : m.animations) add_animation(b, a, num_targets, m.aliases.size());
  write_model(path, model);
}

}  // namespace sabiom
