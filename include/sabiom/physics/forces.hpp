// The force terms of equation (1), each as its own function. Every function adds its force on
// the nodes to `force` (3N), and, when asked, its energy and its force Jacobian d(force)/dx as
// triplets (3N x 3N). With `definite` the Jacobian is the negative semi-definite part used for
// the implicit system matrix (compressed springs lose their transverse term; the volume term
// uses its Gauss-Newton form); without it, it is the exact derivative (checked against finite
// differences in the tests).
#pragma once

#include <Eigen/Sparse>
#include <sabiom/physics/model.hpp>
#include <vector>

namespace sabiom {

using Triplets = std::vector<Eigen::Triplet<double>>;

// A node-level sparse matrix of 3x3 blocks with the fixed pattern of a model: every node pair
// that a force term couples (springs, the corners of each prism, lip seam pairs) and the
// diagonal. Force terms accumulate their Jacobian blocks into it without triplets or sorting, so
// the implicit solvers can refill a prepared sparse matrix in place.
class BlockJacobian {
 public:
  explicit BlockJacobian(const Model& m);
  void set_zero();
  // Adds b to block (i, j), which must be in the pattern (asserted).
  void add(int i, int j, const Mat3& b);
  // Index of block (i, j) in `values`, or -1 when it is not in the pattern.
  [[nodiscard]] int slot(int i, int j) const;
  [[nodiscard]] int num_nodes() const { return static_cast<int>(row_start.size()) - 1; }

  std::vector<int> row_start;  // CSR over nodes: blocks of row i are [row_start[i], row_start[i+1])
  std::vector<int> col;        // column node of each block, sorted within a row
  std::vector<Mat3> values;
};

// Where a force term writes; built with designated initializers (ForceOutput{.force = &f}).
struct ForceOutput {
  Eigen::VectorXd* force = nullptr;  // (3N) [N], required: the term's forces are added to it
  double* energy = nullptr;          // [J], optional: the term's energy is added to it
  Triplets* jacobian = nullptr;      // [N/m], optional: d force / d x
  // The Jacobian's semi-definite part only (the implicit solver's system matrix).
  bool definite = false;
  // With `isotropic` (implies definite) springs and the lip penalty give c I blocks instead of
  // their tangent: the constant, over-stiff matrix of projective dynamics.
  bool isotropic = false;
  BlockJacobian* blocks = nullptr;  // optional, the Jacobian into a fixed block pattern
};

// The potential of one spring at `length` [m] under the options' spring law [J].
[[nodiscard]] double spring_energy(const DynamicsOptions& o, const Spring& s, double length);

// g_i, equation (2) (linear) or the biphasic law. Energy: sum of spring potentials.
void add_spring_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);
// q_i, equation (3), on the prisms of the layers switched on in the options. Energy reported:
// 0.5 k1 (V - V0)^2 + 0.5 k2 sum |p - p~|^2 (the k1 force along unit normals, as in the paper,
// is not exactly its gradient).
void add_volume_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);
// h_i, equation (5).
void add_restoration_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);
// f_i: each muscle's current force spread over its nodes.
void add_muscle_forces(const Model& m, const Eigen::VectorXd& x,
                       const std::vector<double>& muscle_force_n, ForceOutput out);
// Damping: -gamma m v (mass proportional) and, if set, dashpots along the springs
// (stiffness proportional). Jacobian here is d(force)/dv.
void add_damping_forces(const Model& m, const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                        ForceOutput out);

// Lip contact: a one-sided penalty 0.5 k (min(0, gap))^2 on each seam pair, gap measured along
// the pair's rest direction from the lower to the upper lip (beyond the paper).
void add_lip_contact_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// Lip tie: 0.5 k_t |P (x_u - x_l)|^2 on each seam pair, P = I - n n^T across the pair's contact
// normal n: the lips may part along n but not slide over each other (beyond the paper). Constant
// Hessian (k_t P), so it is part of the prefactored system matrix.
void add_lip_tie_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// Lip bending: 0.5 k |sum_a c_a x_a - L0|^2 per stencil of Model::bend_* (the red lip's umbrella
// Laplacians, see DynamicsOptions::lip_bending_factor; beyond the paper). Constant Hessian.
void add_lip_bending_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// The sliding plane across the muscle layer: 0.5 k (h_f - h0_f)^2 per fascia node f with
// Tissue::sliding_plane_stiffness k, h its height above the bone plane beneath it (bone_plane:
// riding on the jaw): stiff across the plane, free along it. Hessian k n n^T.
void add_sliding_plane_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// The tissue's own elastic forces, the terms whose Hessian the prefactored system matrix holds:
// springs, volume, restoration, the lip tie, lip bending and the sliding plane (not the muscles,
// not the contacts).
void add_tissue_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// The skull inside the implicit and static solves: a one-sided penalty 0.5 k min(0, h)^2 on the
// height above the bone (an exact projection follows at the end of each step).
void add_skull_contact_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out);

// s_i, equation (4): for nodes on or below the bone (height <= 0 above the bone plane under
// them) cancels the normal component of `force` that points into the bone.
void apply_skull_force_filter(const Model& m, const Eigen::VectorXd& x, Eigen::VectorXd& force);

// Height of node i above the bone plane beneath it [m] (positive outside the bone).
[[nodiscard]] double height_above_bone(const Model& m, const Eigen::VectorXd& x, int node);

// Projects nodes beneath the bone back onto it and separates crossed lip seam pairs; removes the
// inward velocity of the nodes it moves when `v` is given. Returns how many nodes it moved.
int project_constraints(const Model& m, Eigen::VectorXd& x, Eigen::VectorXd* v, bool lips = true);

// Total internal potential energy (springs, volume, restoration) and kinetic energy.
[[nodiscard]] double potential_energy(const Model& m, const Eigen::VectorXd& x);
[[nodiscard]] double kinetic_energy(const Model& m, const Eigen::VectorXd& v);

}  // namespace sabiom
