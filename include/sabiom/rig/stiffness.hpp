// What holds the mouth corner back: the corners' stiffness under a smile's muscles (force per
// side over the corners' motion in the frontal plane) and the share of the stored energy that each
// force term takes, in the small-load (linear) regime.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <sabiom/physics/model.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>
#include <vector>

namespace sabiom {

// The potential energy of one force term (springs by kind, volume, restoration, the lip tie,
// lip bending, the sliding plane, lip and skull contact).
struct TermEnergy {
  std::string term;
  double energy_j = 0;  // [J]
};
// Every term's energy at positions `x` (3N), springs split by SpringKind.
[[nodiscard]] std::vector<TermEnergy> energy_by_term(const Model& model, const Eigen::VectorXd& x);

struct CornerStiffnessOptions {
  // Rig muscles or groups that load the corners (a full smile's by default).
  std::vector<std::string> muscles{"zygomaticus_major", "levator_anguli_oris", "risorius"};
  double activation = 0.05;  // small enough for the linear regime [-]
  DynamicsOptions dynamics;  // the static solve's (its integrator is set to Static)
};

struct CornerStiffness {
  double force_per_side_n = 0;    // sum of activation x F_max of the left side's muscles [N]
  double corner_motion_mm = 0;    // mean frontal-plane motion of the corners 61 and 291 [mm]
  double stiffness_n_per_mm = 0;  // force_per_side_n / corner_motion_mm [N/mm]
  double energy_j = 0;            // total stored energy [J]
  std::vector<TermEnergy> terms;  // energy_by_term at the equilibrium
  StepStats stats;                // of the static solve
};

// The static equilibrium of the muscles at `options.activation` on `tissue`, measured. Throws
// sabiom::Error for a face without MediaPipe topology, unknown muscle names or an activation
// outside (0, 1].
[[nodiscard]] CornerStiffness corner_stiffness(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                                               const CornerStiffnessOptions& options = {});

}  // namespace sabiom
