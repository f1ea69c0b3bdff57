// Fitting muscle activations to a mouth shape (a photograph's, or a projected simulation's):
// regularised, bounded least squares over the activations in [0, 1] (left and right free to
// differ), matching the simulated frontal mouth points (mouth_shape.hpp) to the target's.
//
// The static equilibrium solve is the forward model, and it costs seconds per solve at level 1,
// so the fit runs in two stages:
//   1. a response model: per muscle, static solves at activation 0.5 (from rest) and 1 (from
//      0.5), the muscles two at a time; each muscle's displacement of each point is the
//      quadratic in its activation through zero and the two samples, and the muscles'
//      displacements add up. It may be built on a coarser tissue (level 0) than the fit's: it
//      only has to point the way;
//   2. a bounded Gauss-Newton fit (projected Newton on the free set, Tikhonov term) over the
//      model, then refinement with full static solves at the fitted activations on the fit's
//      tissue (each warm-started from the last): the model is shifted by the solve's misfit
//      (defect correction) and its Jacobian corrected by Broyden updates (or, once settled, by
//      finite differences of full solves), and fitted again, until the activations
//      move less than a tolerance, the solve budget or the time limit is spent. The reported
//      activations, pose and residuals are those of the last full solve.
#pragma once

#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <sabiom/model.hpp>
#include <sabiom/mouth_shape.hpp>
#include <sabiom/rig.hpp>
#include <sabiom/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

// The static solver settings of the fit (tolerance 1e-4 N, at most 40 Newton iterations per
// load increment); also what the round-trip tests simulate with.
[[nodiscard]] DynamicsOptions fit_dynamics();

// One muscle's response: the mouth points' displacement from rest (normalised, as
// mouth_shape) at the sampled activations, and the cubic through zero fitted to them.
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

// Builds the response of the rig muscles `muscles` (indices) on `tissue`, `workers` muscles at
// a time (0: one per hardware thread; each solve then single-threaded). Throws sabiom::Error
// for an index out of range, SimulationError when a solve fails.
[[nodiscard]] ResponseModel build_response_model(std::shared_ptr<const Tissue> tissue,
                                                 const Rig& rig, const std::vector<int>& muscles,
                                                 const DynamicsOptions& dynamics = fit_dynamics(),
                                                 const Progress& progress = {}, int workers = 0);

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
  int max_solves = 5;            // full static solves in the refinement (0: the model alone)
  double tolerance = 0.01;       // stop refining when no activation moves more than this
  double time_limit_s = 100;     // no further solve once this much time has passed [s]
  // Refinement Jacobian: false: the response model's, corrected by Broyden updates from the
  // full solves (cheap); true: forward differences of full solves (step fd_step) at every
  // refined point, one solve per fitted muscle (Gauss-Newton on the full solves; costly at
  // level 1).
  bool fd_jacobian = false;
  double fd_step = 0.05;
  // When the refinement settles on the model's Jacobian, compute the full solves' one once and
  // go on if the activations then move (if the time limit leaves room for m more solves).
  bool fd_polish = true;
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
  int solves = 0;                               // full static solves at fitted activations
  int jacobian_solves = 0;                      // full static solves for the Jacobian (fd_jacobian)
  bool converged = false;                       // activations settled within the tolerance
  double worst_residual_n = 0;                  // of the static solves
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
