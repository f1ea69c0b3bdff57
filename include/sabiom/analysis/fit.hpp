// Fitting muscle activations to a mouth shape (a photograph's, or a projected simulation's):
// regularised, bounded least squares over the activations in [0, 1] (left and right free to
// differ), matching the simulated frontal mouth points (mouth_shape.hpp) to the target's.
//
// The static equilibrium solve is the forward model, and it costs seconds per solve at level 1,
// so the fit runs in two stages:
//   1. a response model: per muscle, static solves at activation 0.5 (from rest) and 1 (from
//      0.5), one muscle at a time by default; each muscle's displacement of each point is the
//      quadratic in its activation through zero and the two samples, and the muscles'
//      displacements add up. It may be built on a coarser tissue (level 0) than the fit's: it
//      only has to point the way;
//   2. a bounded Gauss-Newton fit (projected Newton on the free set, Tikhonov term) over the
//      model, then refinement with full static solves on the fit's tissue (each warm-started
//      from the last accepted one, stopped once the mouth points settle): a trust-region
//      method on the full solves' own misfit, with the model as its local model, shifted by the
//      last accepted solve's misfit (defect correction) and its Jacobian corrected by Broyden
//      updates and replaced by finite differences of full solves (right after the first full
//      solve, and again when the refinement settles far from there). It stops when the model's
//      optimum lies within the tolerance of the last accepted solve, or when no step larger
//      than the tolerance lowers the full solves' misfit (the trust region has shrunk below
//      it); or when the solve budget or the time limit is spent. The reported activations,
//      pose and residuals are those of the last accepted full solve.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

// The static solver settings of the fit (tolerance 1e-4 N, at most 40 Newton iterations per
// load increment); also what the round-trip tests simulate with.
[[nodiscard]] DynamicsOptions fit_dynamics();

// One muscle's response: the mouth points' displacement from rest (normalised, as
// mouth_shape) at the sampled activations, and the quadratic through zero and the
// samples (the cubic coefficient is 0).
struct MuscleResponse {
  std::string muscle;
  std::vector<double> levels;        // activations sampled
  std::vector<MouthPoints> samples;  // displacement from rest at each level [ed]
  std::array<Eigen::Matrix<double, 2 * kMouthPoints, 1>, 3> coefficients{};  // a, a^2, a^3 (0)
  double solve_s = 0;
  double worst_residual_n = 0;
  [[nodiscard]] Eigen::Matrix<double, 2 * kMouthPoints, 1> displacement(double a) const;
  [[nodiscard]] Eigen::Matrix<double, 2 * kMouthPoints, 1> derivative(double a) const;
};

struct ResponseModel {
  int subdivision_level = 0;  // of the tissue it was built on
  MouthPoints rest{};         // that tissue's rest mouth [ed]
  std::vector<MuscleResponse> muscles;
  double build_s = 0;
  [[nodiscard]] const MuscleResponse* find(const std::string& muscle) const;
};

using Progress = std::function<void(const std::string&)>;

// Concurrent static solves (several Simulators on several threads): Debian's libopenblas0-serial,
// which CHOLMOD's supernodal factor calls, may not be called from several threads at once
// (concurrent factorisations failed as "not positive definite"), so the simulator serialises its
// factor calls (factorisations and back-substitutions) under one lock. Several workers are safe
// but only their force evaluations run in parallel: the fit's solves run one at a time unless
// `workers` says otherwise.
inline constexpr int kFitWorkers = 1;

// Builds the response of the rig muscles `muscles` (indices) on `tissue`, `workers` muscles at
// a time (0: one per hardware thread; each solve then single-threaded; see kFitWorkers). Throws
// sabiom::Error for an index out of range, SimulationError when a solve fails.
[[nodiscard]] ResponseModel build_response_model(std::shared_ptr<const Tissue> tissue,
                                                 const Rig& rig, const std::vector<int>& muscles,
                                                 const DynamicsOptions& dynamics = fit_dynamics(),
                                                 const Progress& progress = {},
                                                 int workers = kFitWorkers);

// What to match.
struct FitTarget {
  MouthShape expression;
  // The person's neutral: the fit matches the change from it (added to the simulated rest).
  // Without one the simulated face's own rest is the reference: the expression's points are
  // matched as they are (in eye-distance units).
  std::optional<MouthShape> neutral;
  // Also fit a translation of the whole mouth (unregularised): for a target without its own
  // neutral, where the mouth's place below the eyes differs between the person and the face.
  bool free_translation = false;
  std::array<double, kMouthPoints> weights{};  // per point; all 0: all 1
};

struct FitOptions {
  // Rig muscle indices to fit (the others stay at 0); empty: all.
  std::vector<int> muscles;
  double regularisation = 1e-6;  // Tikhonov weight on sum(a^2) [ed^2]
  // Refinement steps: full static solves at the fitted activations, accepted or not (0: the
  // model alone); the finite-difference solves for the Jacobian are not counted.
  int max_solves = 30;
  double tolerance = 0.01;  // settled when no activation would move more than this
  // No solve that would end after this much time from the start, judged by the slowest
  // warm-started solve so far (a finite-difference Jacobian is cut short there) [s].
  double time_limit_s = 100;
  // Refinement Jacobian: false: the response model's, corrected by Broyden updates and replaced
  // by finite differences of full solves as fd_polish says; true: finite differences of full
  // solves (step fd_step) at every accepted point, one solve per fitted muscle.
  bool fd_jacobian = false;
  double fd_step = 0.1;  // larger than the solves' settling noise over it (settle_ed / fd_step)
  // The full solves' Jacobian by finite differences (one warm-started solve per fitted muscle):
  // right after the first full solve (the response model's can be off by a factor 2: another
  // subdivision level, muscles that interact), and again when the refinement settles more than
  // fd_step away from where it was made, if the time limit leaves room.
  bool fd_polish = true;
  // Muscles at a bound whose gradient (on the model's Jacobian) would push them by more than
  // this beyond it (the one-variable Newton step) keep the model's column: a column off by a
  // factor 2 does not turn that around, and each column costs a full solve.
  double fd_held_push = 0.25;
  double trust_radius = 0.25;  // the refinement's first trust radius (largest change) [-]
  // Finite-difference solves run this many at a time (0: one per hardware thread), each on its
  // own simulator (single-threaded solves; see kFitWorkers).
  int workers = kFitWorkers;
  // The full static solves: Newton iterations in chunks of `solve_chunk`, stopped when the
  // residual force is below dynamics.newton_tolerance_n, when a chunk moves no mouth point by
  // more than `settle_ed`, or after dynamics.newton_max_iterations per load step. (With skull
  // contact the level-1 static Newton can stall above its tolerance while the points no longer
  // move: docs/PHOTOS.md, the full solves.) Fewer than 5 per chunk stop too early: the static
  // solve's damping, which lets a stalled Newton move again, restarts with every chunk.
  int solve_chunk = 5;
  double settle_ed = 1e-4;  // [ed]
  DynamicsOptions dynamics = fit_dynamics();
  Progress progress;
};

struct FitResult {
  std::vector<int> muscles;              // rig indices fitted
  std::vector<double> activation;        // per rig muscle (0 for those not fitted)
  std::vector<double> model_activation;  // the response model's fit alone, per rig muscle
  Vec2 translation = Vec2::Zero();       // when free_translation [ed]
  MouthPoints target{};                  // the points matched, in the simulated face's frame
  MouthShape simulated;                  // of the final pose (a full solve, unless max_solves 0)
  Eigen::VectorXd pose;                  // 3N positions of the final pose (rest if no solve)
  std::array<double, kMouthPoints> residual{};  // per point |simulated + translation - target|
  double rms = 0;                               // [ed]
  double model_rms = 0;                         // the model's own misfit at its fit [ed]
  // Per rig muscle (NaN for those not fitted, and without degrees of freedom): the standard
  // error of the fitted activation, sigma sqrt(diag((J^T J + lambda I)^-1)) over all the
  // unknowns (activations at a bound get the figure they would have off it), with J the
  // refinement's final Jacobian (the full solves' where finite differences were made) and sigma
  // the residual's standard deviation per coordinate, |r| / sqrt(2 x 20 - unknowns). With
  // landmark noise alone (a projected simulation) sigma is the noise; for a photograph it is
  // mostly the misfit the face cannot remove. Above about 0.3 the activation is not determined
  // by the points (up to sigma / sqrt(lambda) where only the Tikhonov term holds it).
  std::vector<double> standard_error;
  double sigma = 0;             // that sigma [ed]
  int solves = 0;               // full static solves at fitted activations (accepted or not)
  int accepted = 0;             // of which accepted (lowered the full solves' misfit)
  int jacobian_solves = 0;      // full static solves for the Jacobian (finite differences)
  int newton_iterations = 0;    // of all the full static solves
  bool converged = false;       // activations settled within the tolerance
  std::string stop;             // why the refinement stopped, in words
  double worst_residual_n = 0;  // of the static solves
  double fit_s = 0, refine_s = 0;
};

// Fits the activations of `options.muscles` so that the static equilibrium on `tissue` matches
// the target. `model` must hold a response for every fitted muscle (sabiom::Error otherwise).
[[nodiscard]] FitResult fit_activations(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                                        const ResponseModel& model, const FitTarget& target,
                                        const FitOptions& options = {});

// The bounded least-squares core (exposed for tests): minimises
// 0.5 |r(a)|^2 + 0.5 lambda |a_bounded|^2 over a in [lo, hi] (per variable; infinite bounds
// allowed, unbounded variables not regularised), r and its Jacobian from `eval`.
struct BoundedLsq {
  Eigen::VectorXd x;
  double cost = 0;
  int iterations = 0;
};
[[nodiscard]] BoundedLsq bounded_least_squares(
    const std::function<void(const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd& J)>&
        eval,
    Eigen::VectorXd x0, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double lambda,
    int max_iterations = 100);

}  // namespace sabiom
