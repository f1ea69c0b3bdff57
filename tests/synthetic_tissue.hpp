// Hand-built tissues for analytic dynamics tests.
#pragma once

#include <memory>
#include <sabiom/tissue/tissue.hpp>

namespace sabiom::test {

// One surface vertex (n = 1): three nodes on the z axis, bone 0 at z = -bone_depth_m, fascia 1
// at z = 0 and skin 2 at z = skin_height_m. Fascia and bone are fixed; the skin is free with
// mass `skin_mass_kg` and tied to the fascia by one spring (stiffness, rest length). The bone
// normal is +z; there are no triangles and no prisms.
struct SpringTissueSpec {
  double skin_mass_kg = 1e-4;
  double stiffness_n_per_m = 10.0;
  double rest_length_m = 5e-3;
  double skin_height_m = 5e-3;  // rest position of the skin node above the fascia
  double bone_depth_m = 5e-3;   // the bone node's depth below the fascia
};

inline std::shared_ptr<const Tissue> spring_tissue(const SpringTissueSpec& spec = {}) {
  auto t = std::make_shared<Tissue>();
  t->n = 1;
  t->face.skin.positions = {Vec3(0, 0, spec.skin_height_m)};
  t->face.landmark_vertices = 1;
  t->face.lip = {LipPart::None};
  t->face.source = "synthetic spring";
  t->topology.neighbours.assign(1, {});
  t->topology.vertex_tris.assign(1, {});
  t->topology.on_boundary.assign(1, false);
  t->rest = {Vec3(0, 0, spec.skin_height_m), Vec3::Zero(), Vec3(0, 0, -spec.bone_depth_m)};
  t->mass = {spec.skin_mass_kg, spec.skin_mass_kg, spec.skin_mass_kg};
  t->fixed = {0, 1, 1};
  t->depth = {spec.skin_height_m + spec.bone_depth_m};
  t->bone_normal = {Vec3::UnitZ()};
  Spring s;
  s.i = t->node(Surface::Skin, 0);
  s.j = t->node(Surface::Fascia, 0);
  s.rest_length = spec.rest_length_m;
  s.stiffness = spec.stiffness_n_per_m;
  s.kind = SpringKind::FatVertical;
  t->springs = {s};
  return t;
}

}  // namespace sabiom::test
