// The immutable simulation model (tissue, muscles, parameters) and the mutable state
// (positions, velocities, muscle force states, time). See docs/MODEL.md, equations (1)-(6).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <sabiom/physics/muscle_dynamics.hpp>
#include <sabiom/tissue/teeth.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

// The mandible as a rigid body (docs/MODEL.md section 3, the jaw): it rotates by the opening
// angle theta about the intercondylar axis through `pivot_m` and, beyond `rotation_only_rad`,
// glides forward along `glide_direction` (the condyles on the articular eminence) by
// glide_max_m * u^2, u = (theta - rotation_only) / (max - rotation_only): rotation first, then a
// glide that starts smoothly. A point of jaw weight w in [0, 1] moves by the same motion with
// w theta and w glide (1: the mandible, 0: the skull, between: the soft band across the cheek).
// The weight falls from 1 to 0 across `transition_m`, centred on the mandible's upper boundary:
// the plane through `boundary_point_m` (the stomion) with the unit normal `boundary_normal`
// pointing into the mandible (down, tilted back as the occlusal plane rises backward).
struct JawMotion {
  Vec3 pivot_m = Vec3::Zero();            // a point on the intercondylar axis [m]
  Vec3 axis = Vec3::UnitX();              // unit; positive rotation opens (the chin goes down)
  double max_angle_rad = 0;               // opening at activation 1 [rad]
  double rotation_only_rad = 0;           // the pure rotation before the glide starts [rad]
  double glide_max_m = 0;                 // condylar glide at the maximal opening [m]
  Vec3 glide_direction = Vec3::UnitZ();   // unit, forward and down along the eminence
  Vec3 boundary_point_m = Vec3::Zero();   // a point of the mandible's upper boundary plane [m]
  Vec3 boundary_normal = -Vec3::UnitY();  // unit, into the mandible
  double transition_m = 0;                // width of the band where the weight falls [m]
  // The weight of a rest position: smoothstep across the band about the boundary plane.
  [[nodiscard]] double weight(const Vec3& rest_m) const;
  // Rotation and translation of a point of weight w at opening angle theta: p' = R p + t.
  void transform(double angle_rad, double weight, Mat3& rotation, Vec3& translation) const;
};

// A muscle as the engine sees it: a set of nodes, each receiving a share (weight, summing to 1)
// of the muscle's force along a direction: toward `point` (linear muscles: the origin;
// sphincters: the centre) when `toward_point`, else along the fixed unit `directions`.
// With a non-zero `axis` (unit) a toward-point load pulls toward the line through `point` along
// `axis` instead (in the plane across it: a ring contracting toward its axis), and tilts the
// line of action by `protrusion` = sin(angle) toward +axis: the unit direction of node i is
// sqrt(1 - p^2) d_i + p axis, d_i the unit vector from the node to the line, across it.
struct MuscleLoad {
  std::string name;
  std::vector<int> nodes;
  std::vector<double> weights;   // [-], sum 1
  std::vector<Vec3> directions;  // unit, when !toward_point
  bool toward_point = false;
  Vec3 point = Vec3::Zero();  // [m]
  Vec3 axis = Vec3::Zero();   // unit, or zero: toward the point itself
  double protrusion = 0;      // [-], in [0, 1), with an axis
  // Fibres under tension (a ring muscle: the sphincter along the lips): each segment (i, j)
  // carries the tension F * segment_weights[s], pulling its two nodes toward each other (energy
  // F w |x_i - x_j|): on a curved path the pull has a resultant toward the inside of the curve,
  // largest where the path bends most (the mouth corners). In addition to the nodal forces.
  std::vector<std::array<int, 2>> segments;
  std::vector<double> segment_weights;  // [-]
  double tau_s = 0.026;                 // force dynamics time constant (6) [s]
  // The vertex whose carrier (Model::carrier) carries `point` and `directions` (a linear
  // muscle's origin vertex: an origin on the mandible moves with the jaw), or -1 (fixed).
  int carrier_vertex = -1;
  // The jaw channel (no nodes, no force): its "force" state (6) is the opening fraction in
  // [0, 1], the angle that fraction of JawMotion::max_angle_rad. At most one per model.
  std::shared_ptr<const JawMotion> jaw;
};

enum class Integrator {
  SymplecticEuler,  // explicit reference (the paper's kind of method)
  RK4,              // classic Runge-Kutta, explicit reference
  BackwardEuler,    // implicit, Newton with a prefactored sparse Cholesky system
  Static,           // static equilibrium for held muscle forces (the apex pose)
};
[[nodiscard]] const char* to_string(Integrator i);
// Parses "symplectic-euler", "rk4", "backward-euler", "static"; throws sabiom::Error otherwise.
[[nodiscard]] Integrator parse_integrator(const std::string& name);

enum class SpringLaw {
  Linear,    // g = c (l - l0), equation (2)
  Biphasic,  // Terzopoulos & Waters 1990: stiffer beyond a strain threshold
};

enum class VolumeForm {
  // q = (K/V0)(V - V0) dV/dp: the gradient of the energy 0.5 (K/V0)(V - V0)^2. Its normal part is
  // the paper's n_i times the node's area share; conservative, with a symmetric Jacobian.
  Gradient,
  // q = k1 (V - V0) n_i with unit normals n_i, exactly as written in equation (3); not
  // conservative (its Jacobian is not symmetric), so the implicit solver converges more slowly.
  Paper,
};

// The matrix of the implicit integrator's Newton iterations.
enum class SystemMatrix {
  // The rest-shape matrix with isotropic spring blocks (as in projective dynamics), factorised
  // once and reused for every iteration and step; a line search keeps each iteration a descent.
  // At most `constant_max_iterations` per step: fast, but a step can end unconverged
  // (StepStats::converged false) during fast motion; held poses converge over the steps.
  Constant,
  // The tangent (Newton) matrix, refactorised when the reused one converges slowly.
  Tangent,
};

// Arithmetic of the constant system matrix's back-substitutions (SystemMatrix::Constant).
enum class SolvePrecision {
  // A single-precision copy of the factor: half the bytes read per solve (the solve is bound by
  // memory traffic), while the residual, the line search and the state stay in double. A
  // direction that fails the line search is redone with the double factor for the rest of that
  // step (counted in StageProfile::double_fallbacks).
  Single,
  // CHOLMOD's double-precision factor for every direction (the contact vectors of the Woodbury
  // updates are still solved and stored in single precision).
  Double,
};

struct DynamicsOptions {
  Integrator integrator = Integrator::BackwardEuler;
  double time_step_s = 1.0 / 60.0;  // [s]
  SpringLaw spring_law = SpringLaw::Linear;
  double biphasic_strain = 0.15;  // strain where the stiffness rises [-]
  double biphasic_factor = 4.0;   // stiffness multiplier beyond it [-]
  // Volume preservation (3): k1 = volume_modulus_pa * A / (3 V0) per prism, so that the force
  // is a pressure times area share; k2 = shape_modulus_pa * V0^(1/3) / 6.
  VolumeForm volume_form = VolumeForm::Gradient;
  bool volume_fat = true;
  bool volume_muscle = false;
  double volume_modulus_pa = 250e3;  // ~ bulk modulus for E 15 kPa, nu 0.49 [Pa]
  double shape_modulus_pa = 1e3;     // k2 term [Pa]
  double restoration_per_kg = 40.0;  // k_h = this x nodal mass (5) [N/m/kg = 1/s^2]
  double mass_damping_per_s = 30.0;  // gamma = this x mass (ArtiSynth 19-40) [1/s]
  double stiffness_damping_s = 0.0;  // optional Rayleigh stiffness damping [s]
  bool skull = true;                 // non-penetration (4)
  bool teeth = true;                 // the lips rest on the teeth, when the model has them
  bool lip_contact = true;           // seam pairs may part but not cross
  double lip_contact_factor = 20.0;  // lip penalty / mean skin spring stiffness at the pair [-]
  // Lips pressed together do not slide over each other: each seam pair (coincident at rest) is
  // tied across its contact normal by a spring of this many times the mean skin spring stiffness
  // at the pair (0: off); along the normal the pair stays free to part (the mouth opens).
  double lip_tie_factor = 5.0;
  // ... and, when this is > 0, lets go of lips that part: the tie fades to zero (smoothstep) as
  // the pair's gap along its normal grows from 0 to this [m], so that an opening jaw does not
  // drag the upper lip back and down with the lower one. Off (0: the tie always holds) by
  // default: lips that meet again after sliding apart blow the constant-matrix solves up
  // (docs/MODEL.md, the jaw).
  double lip_tie_release_m = 0;
  // The red lip resists bending at the scale of its mesh (beyond the paper): a quadratic energy
  // 0.5 k |L x - L x0|^2 on the umbrella Laplacian L of each red-lip vertex of the skin and the
  // fascia (along the lip line for the seam's vertices), k this many times the mean edge spring
  // stiffness at the vertex (0: off). Mesh-scale creases (a compressed lip buckling into a
  // zig-zag) cost ~ (pi)^4 more than smooth bending of the whole lip, so it smooths the pucker
  // without stiffening it; constant Hessian, part of the prefactored system matrix. The factor
  // is the smallest that leaves the kiss's red lip without creases (docs/MODEL.md, section 3).
  double lip_bending_factor = 15.0;
  // No bending stencils within this distance of the inner mouth corners [m]: the thin commissure
  // folds when the mouth narrows, as a real one does, and stays free to move in a smile.
  double lip_bending_corner_radius_m = 4e-3;
  // Fibre segments (MuscleLoad::segments) follow the ascending limb of the active force-length
  // curve: full tension at or beyond their rest length, falling as 1 - ((1 - s) / w)^2 with the
  // stretch s = l / l0, to none below s = 1 - w (w this value [-]; 0: constant tension). A
  // sarcomere's active force falls to zero near 0.5-0.6 of its optimal length (Gordon, Huxley &
  // Julian 1966). A constant tension would draw a segment to zero length, where E = T l has a
  // kink that stalls the solves.
  double fibre_active_range = 0.5;
  double skull_contact_factor = 20.0;  // implicit skull penalty / node's spring stiffness [-]
  // Newton (backward Euler, static): stop when the largest residual force is below this [N]
  SystemMatrix system_matrix = SystemMatrix::Constant;
  SolvePrecision solve_precision = SolvePrecision::Single;
  double newton_tolerance_n = 1e-5;
  // ... or when the largest node displacement of a Newton (chord) step is below this [m]: the
  // iterate is then within about this distance of the solution (0: residual test only).
  double newton_step_tolerance_m = 1e-7;
  int newton_max_iterations = 100;
  // Per step, with SystemMatrix::Constant: the held pose converges over the steps. The default
  // trades the accuracy of fast motion against fully converged steps for time (docs/BENCHMARKS.md,
  // one second of motion: the iteration cap).
  int constant_max_iterations = 4;
  // ... and a step that ends with a residual above this [N] is solved again with the tangent
  // matrix (Newton, up to newton_max_iterations; StepStats::tangent_redo): an error left that
  // large enters the next step's start through the velocity and, under sustained fast loading,
  // grows step by step into a blow-up (0: never). Far above the residuals the shipped
  // expressions' steps end with, so their motion keeps to the constant matrix alone
  // (docs/BENCHMARKS.md, soak test).
  double tangent_fallback_residual_n = 10.0;
  // Anderson acceleration of the iterations with SystemMatrix::Constant: the number of past
  // iterates combined (0: off).
  int anderson_history = 5;
  // With SystemMatrix::Constant, the contact vectors (one solve with the factor per lip pair in
  // contact and per node pressed onto the bone, kept for reuse) take at most this much memory,
  // or those of one step's contacts when they need more; those unused longest are dropped first
  // (StageProfile::contact_vectors_dropped) [bytes].
  double contact_cache_bytes = 32.0 * 1024 * 1024;
  // Blow-up detection.
  double max_displacement_m = 0.05;   // from rest [m]
  double max_kinetic_energy_j = 1.0;  // [J]
  // Threads of the force loops (OpenMP; 0: all cores). One by default: the loops are short, and
  // OpenMP threads that wait for a core another process holds cost far more than they gain.
  int threads = 1;
};

class Model {
 public:
  // `teeth` (may be null: none) are the rig's (Rig::teeth).
  Model(std::shared_ptr<const Tissue> tissue, std::vector<MuscleLoad> muscles,
        DynamicsOptions options = {}, std::shared_ptr<const Teeth> teeth = nullptr);

  [[nodiscard]] const Tissue& tissue() const { return *tissue_; }
  [[nodiscard]] const std::vector<MuscleLoad>& muscles() const { return muscles_; }
  [[nodiscard]] const DynamicsOptions& options() const { return options_; }
  [[nodiscard]] int num_nodes() const { return tissue_->num_nodes(); }
  // The teeth (empty when the model has none or DynamicsOptions::teeth is off).
  [[nodiscard]] const Teeth& teeth() const { return *teeth_; }

  // The derived arrays, filled once by the constructor and read by the force terms; a model is
  // shared as `std::shared_ptr<const Model>`, so nothing changes them after. Shapes: N nodes
  // (num_nodes()), P prisms, F free nodes, L lip pairs (the first S of them the seam's), B
  // bending stencils, n vertices per surface (Tissue::n), J prescribed jaw nodes.

  // Volume preservation (3); zeros for the layers without it.
  std::vector<double> k1;         // (P) [N/m^3] force per volume change and area share
  std::vector<double> k2;         // (P) [N/m] shape term
  std::vector<double> k1_energy;  // (P) [N/m^5] volume_modulus / V0: the energy 0.5 k (V-V0)^2
  std::vector<Vec3> prism_rest_offset;  // (6 P) [m] rest position minus the rest centroid
  // (P) the corners 0..5 of each prism's three tets (Prism::tets holds their node ids)
  std::vector<std::array<std::array<int, 4>, 3>> prism_tet_local;
  // Restoration (5).
  std::vector<double> restoration;  // (N) [N/m] k_h
  // Free nodes (those the solver moves).
  std::vector<int> free_index;  // (N) index among the free nodes, or -1
  std::vector<int> free_nodes;  // (F) node ids
  // Skull (4): a node's bone point and outward normal are its surface vertex's bone vertex, or
  // for a red-lip node the labial face of its teeth row; neither for bone nodes and the lips
  // without teeth.
  std::vector<std::uint8_t> has_skull;  // (N) 1: the skull term applies
  std::vector<std::int8_t> teeth_row;   // (N) the Teeth::rows index its lip rests on, or -1
  std::vector<double> skull_stiffness;  // (N) [N/m] penalty in the implicit solves
  // Lip contact: pairs (upper, lower) that may part but not cross.
  std::vector<std::pair<int, int>> lip_pairs;  // (L) node ids
  std::vector<Vec3> lip_normal;                // (L) unit, from the lower lip to the upper
  std::vector<double> lip_stiffness;           // (L) [N/m] penalty
  std::size_t lip_seam_pairs = 0;              // S: the seam's pairs, coincident at rest
  std::vector<double> lip_tie_stiffness;       // (S) [N/m] across the normal
  // Lip bending (CSR): stencil s is sum_k bend_coef[k] x[bend_node[k]] over k in
  // [bend_start[s], bend_start[s+1]) (coefficients summing to 0, -1 on the centre).
  std::vector<int> bend_start{0};      // (B + 1)
  std::vector<int> bend_node;          // (bend_start[B]) node ids
  std::vector<double> bend_coef;       // (bend_start[B]) [-]
  std::vector<double> bend_stiffness;  // (B) [N/m]
  std::vector<Vec3> bend_rest;         // (B) [m] the stencil at the rest positions
  // Spring incidence (CSR): the springs touching node i are incidence_spring[k] for k in
  // [incidence_start[i], incidence_start[i+1]); incidence_oriented[k] is that spring's index
  // where i is its first end (Spring::i) and its complement ~k where it is the second.
  std::vector<int> incidence_start;     // (N + 1)
  std::vector<int> incidence_spring;    // (2 springs) spring ids
  std::vector<int> incidence_oriented;  // (2 springs) k or ~k
  // The jaw, when a muscle load is the jaw channel (else jaw_channel -1 and the rest empty).
  // Held nodes (Tissue::fixed) of positive jaw weight are prescribed: each step they are placed
  // at the jaw motion of their rest positions (place_jaw). Rest-referenced terms (the bone plane
  // of the skull term (4), the anchors of the restoration (5)) of a vertex ride on its carrier:
  // its own bone vertex when that is held, else (the lip ring's free bone) the nearest held bone
  // vertex along the skin's edges; a carrier of zero jaw weight is the skull. The carrier's
  // rotation comes from its frame, the bone nodes (c, a, b) at x, so the terms stay functions of
  // the positions alone.
  int jaw_channel = -1;                           // the jaw's muscle index, or -1
  std::vector<double> jaw_weight;                 // (N) [-] for the prescribed nodes, else 0
  std::vector<int> jaw_prescribed;                // (J) node ids
  std::vector<int> carrier;                       // (n) the carrier vertex, or -1 (the skull)
  std::vector<std::array<int, 3>> carrier_frame;  // (n) bone nodes (c, a, b)
  std::vector<Mat3> carrier_rest_frame;           // (n) the frame's rest orthonormal basis

 private:
  // The constructor's stages, in order: each fills the derived arrays the next ones read.
  void init_volume_terms();
  void init_nodes();
  void init_lip_seams();
  void add_inner_lip_rows();
  void init_incidence();
  void init_lip_stiffness();
  void init_lip_bending();
  void add_bend_stencil(Surface surf, int v, const std::vector<int>& ring);
  void init_skull_stiffness();
  void init_jaw();
  void find_jaw_channel();
  void init_carriers(const JawMotion& j, const std::vector<int>& source);
  std::shared_ptr<const Tissue> tissue_;
  std::vector<MuscleLoad> muscles_;
  DynamicsOptions options_;
  std::shared_ptr<const Teeth> teeth_;
};

struct State {
  Eigen::VectorXd x;                     // 3N positions [m]
  Eigen::VectorXd v;                     // 3N velocities [m/s]
  std::vector<MuscleForceState> muscle;  // per muscle
  double time_s = 0;
  std::int64_t step = 0;
};
[[nodiscard]] State rest_state(const Model& model);
// The tissue's rest positions (3N), the positions of rest_state.
[[nodiscard]] Eigen::VectorXd rest_positions(const Tissue& tissue);

// Per-muscle input forces u [N] (the right-hand side of (6)).
struct Controls {
  std::vector<double> input_n;
};

// The jaw's opening fraction held by the state (0 without a jaw), clamped to [0, 1]: the jaw
// stops at its rest (the teeth together) and at its maximal opening.
[[nodiscard]] double jaw_opening(const Model& model, const State& state);
// Places the prescribed jaw nodes of x at the jaw opened by `opening` (a fraction in [0, 1]).
void place_jaw(const Model& model, double opening, Eigen::VectorXd& x);
// The rotation of vertex v's carrier at x (identity for a vertex carried by the skull).
[[nodiscard]] Mat3 carrier_rotation(const Model& model, const Eigen::VectorXd& x, int vertex);
// The restoration anchor of node i at x: its rest position moved with its carrier.
[[nodiscard]] Vec3 rest_anchor(const Model& model, const Eigen::VectorXd& x, int node);
// A rest point moved with vertex v's carrier at x (the point itself for the skull).
[[nodiscard]] Vec3 carried_point(const Model& model, const Eigen::VectorXd& x, int vertex,
                                 const Vec3& rest_point_m);
// The bone point and outward unit normal beneath node i at x (the skull term (4)); for a node
// of teeth_row r, the nearest point of that row's labial face (far away beyond the arch's ends).
void bone_plane(const Model& model, const Eigen::VectorXd& x, int node, Vec3& point, Vec3& normal);

// A hash of the state's bits (positions, velocities, muscle states, time): equal states give
// equal hashes; used for determinism checks.
[[nodiscard]] std::uint64_t state_hash(const State& s);

}  // namespace sabiom
