// Shared fixtures for the dynamics tests.
#pragma once

#include <map>
#include <memory>
#include <sabiom/io/face_io.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>

namespace sabiom::test {

// The default face at `level` (cached per level).
inline std::shared_ptr<const Tissue> face_tissue(int level) {
  static std::shared_ptr<const Tissue> cache[4];
  if (!cache[level]) {
    TissueOptions o;
    o.subdivision_level = level;
    cache[level] = std::make_shared<Tissue>(build_tissue(load_default_face(), o));
  }
  return cache[level];
}
inline std::shared_ptr<const Tissue> small_tissue() { return face_tissue(0); }

// The default face at `level` with the default rig, and a model of them under `options`.
struct FaceRig {
  std::shared_ptr<const Tissue> tissue;
  Rig rig;
  std::shared_ptr<const Model> model;
};
inline FaceRig face_rig(int level, const DynamicsOptions& options = {}) {
  FaceRig f;
  f.tissue = face_tissue(level);
  f.rig = default_rig(*f.tissue);
  f.model = std::make_shared<Model>(f.tissue, f.rig.loads(), options, f.rig.teeth);
  return f;
}

// The default face at `level` with the default rig for static apex poses: tolerance 1e-4 N, at
// most 40 Newton iterations (with the lip tie, 30 leave a muscle's apex at ~0.5 N); cached.
inline const FaceRig& static_face_rig(int level) {
  static std::map<int, FaceRig> cache;
  auto it = cache.find(level);
  if (it == cache.end()) {
    DynamicsOptions o;
    o.integrator = Integrator::Static;
    o.newton_tolerance_n = 1e-4;
    o.newton_max_iterations = 40;
    it = cache.emplace(level, face_rig(level, o)).first;
  }
  return it->second;
}

// A muscle on the skin vertices within `radius` of `vertex`, pulling toward the bone below the
// cheekbone (toward_point) or along +y.
inline MuscleLoad patch_muscle(const Tissue& t, int vertex, double radius, bool toward_point) {
  MuscleLoad mu;
  mu.name = "test";
  mu.toward_point = toward_point;
  mu.point = t.rest[t.node(Surface::Bone, 123)];
  double sum = 0;
  for (int v = 0; v < t.n; ++v) {
    const double d = (t.rest[v] - t.rest[vertex]).norm();
    if (d < radius && !t.fixed[v]) {
      mu.nodes.push_back(v);
      // force density: the share follows the node's mass (its tissue volume)
      const double w = (1 - d / radius) * t.mass[v];
      mu.weights.push_back(w);
      sum += w;
      mu.directions.push_back(Vec3::UnitY());
    }
  }
  for (double& w : mu.weights) w /= sum;
  return mu;
}

}  // namespace sabiom::test
