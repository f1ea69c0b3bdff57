#include <cmath>
#include <map>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/forces.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/stiffness.hpp>

namespace sabiom {

std::vector<TermEnergy> energy_by_term(const Model& m, const Eigen::VectorXd& x) {
  const Tissue& t = m.tissue();
  std::vector<TermEnergy> out;
  std::vector<double> springs(static_cast<int>(SpringKind::Count), 0.0);
  for (const Spring& sp : t.springs) {
    const double l = (x.segment<3>(3 * sp.i) - x.segment<3>(3 * sp.j)).norm();
    springs[static_cast<int>(sp.kind)] += spring_energy(m.options(), sp, l);
  }
  for (int k = 0; k < static_cast<int>(SpringKind::Count); ++k)
    out.push_back({to_string(static_cast<SpringKind>(k)), springs[k]});
  Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
  auto term = [&](const char* name,
                  void (*add)(const Model&, const Eigen::VectorXd&, ForceOutput)) {
    double e = 0;
    add(m, x, ForceOutput{.force = &f, .energy = &e});
    out.push_back({name, e});
  };
  term("volume", add_volume_forces);
  term("restoration", add_restoration_forces);
  term("lip_tie", add_lip_tie_forces);
  term("lip_bending", add_lip_bending_forces);
  term("sliding_plane", add_sliding_plane_forces);
  term("lip_contact", add_lip_contact_forces);
  term("skull_contact", add_skull_contact_forces);
  return out;
}

CornerStiffness corner_stiffness(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                                 const CornerStiffnessOptions& o) {
  if (!tissue->face.mediapipe_topology) {
    throw Error(tissue->face.source + ": the corner stiffness needs the MediaPipe landmarks");
  }
  if (!(o.activation > 0 && o.activation <= 1)) {
    throw Error("corner stiffness: activation " + std::to_string(o.activation) +
                " must lie in (0, 1]");
  }
  std::vector<double> act(rig.muscles.size(), 0.0);
  CornerStiffness r;
  for (const std::string& name : o.muscles) {
    for (int k : rig.resolve(name, "corner stiffness")) {
      act[k] = o.activation;
      if (rig.muscles[k].side != Side::Right)
        r.force_per_side_n += o.activation * rig.muscles[k].f_max_n;
    }
  }
  DynamicsOptions d = o.dynamics;
  d.integrator = Integrator::Static;
  auto model = rig.model(tissue, d);
  Simulator sim(model);
  State s = rest_state(*model);
  const Eigen::VectorXd rest = s.x;
  r.stats = sim.solve_static(s, make_controls(rig, act));
  const ApexMeasures a = measure_apex(*tissue, rest, s.x);
  auto frontal = [](const LandmarkMotion& c) { return std::hypot(c.d_mm.x(), c.d_mm.y()); };
  r.corner_motion_mm = 0.5 * (frontal(a.corner_left) + frontal(a.corner_right));
  r.stiffness_n_per_mm = r.corner_motion_mm > 0 ? r.force_per_side_n / r.corner_motion_mm : 0;
  r.terms = energy_by_term(*model, s.x);
  for (const TermEnergy& e : r.terms) r.energy_j += e.energy_j;
  return r;
}

}  // namespace sabiom
