// Time stepping: one `step` advances a State under Controls with the integrator chosen in the
// model's options (one enum, one place). The Simulator holds the reusable work (the prefactored
// system matrix of the implicit integrator) and the per-stage profile.
#pragma once

#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/model.hpp>
#include <string>

namespace sabiom {

// Numerical failure (NaN, infinity, runaway motion or energy). The state passed to step() is
// left as it was before the failing step (the last good state).
class SimulationError : public Error {
 public:
  SimulationError(const std::string& message, std::int64_t step, double time_s, int node)
      : Error(message), step(step), time_s(time_s), node(node) {}
  std::int64_t step;
  double time_s;
  int node;
};

// Seconds spent per stage since the last reset.
struct StageProfile {
  double forces_s = 0;         // force (and Jacobian) evaluation
  double assembly_s = 0;       // building the sparse system matrix
  double factorization_s = 0;  // sparse Cholesky factorisations
  double solve_s = 0;          // back-substitutions
  double constraints_s = 0;    // skull and lip projections, filters
  double muscles_s = 0;        // muscle force dynamics (6)
  double checks_s = 0;         // NaN and blow-up checks
  std::int64_t steps = 0;
  std::int64_t newton_iterations = 0;
  std::int64_t factorizations = 0;
  std::int64_t force_evaluations = 0;   // residual evaluations (line-search trials included)
  std::int64_t back_substitutions = 0;  // solves with the factor (contact updates included)
  // Single-precision directions that failed the line search, after which the step went on with
  // the double-precision factor (SolvePrecision::Single).
  std::int64_t double_fallbacks = 0;
  // Constant-matrix steps solved again with the tangent matrix
  // (DynamicsOptions::tangent_fallback_residual_n).
  std::int64_t tangent_redos = 0;
  // Contact vectors dropped to keep DynamicsOptions::contact_cache_bytes (made again when the
  // contact returns).
  std::int64_t contact_vectors_dropped = 0;
  // Contact vectors used for one correction only and not kept: its constraints outnumbered what
  // DynamicsOptions::contact_cache_bytes holds.
  std::int64_t contact_vectors_streamed = 0;
  // The most constraints (lip pairs in contact and nodes held on the bone) of one constant-matrix
  // correction: its vectors and its dense system of that order are the step's working memory.
  std::int64_t largest_contact_set = 0;
};

struct StepStats {
  int iterations = 0;  // Newton (or chord) iterations
  int factorizations = 0;
  double residual_n = 0;   // final largest residual force [N]
  int residual_node = -1;  // the node where it is (-1: none, a zero residual)
  double step_m = 0;       // largest node displacement of the last Newton (chord) step [m]
  int constrained = 0;     // nodes moved by projections in the last iteration
  bool converged = true;   // residual below newton_tolerance_n, or step below
                           // newton_step_tolerance_m
  // A constant-matrix step solved again with the tangent matrix (its iterations and
  // factorisations above count both solves; DynamicsOptions::tangent_fallback_residual_n).
  bool tangent_redo = false;
};

class Simulator {
 public:
  explicit Simulator(std::shared_ptr<const Model> model);
  ~Simulator();
  Simulator(const Simulator&) = delete;
  Simulator& operator=(const Simulator&) = delete;

  [[nodiscard]] const Model& model() const { return *model_; }

  // Advances `state` by one time step under `controls`. Throws SimulationError (state
  // unchanged) on numerical failure, sabiom::Error on bad controls.
  StepStats step(State& state, const Controls& controls);

  // Builds now the work that the model's integrator reuses across steps: with backward Euler and
  // the constant system matrix, its assembly and sparse Cholesky factorisation, which the first
  // step would otherwise do. Optional; the results are bit-identical either way. Counted in
  // profile() like the step's own work.
  void prepare();

  // Static equilibrium for the muscle inputs held (their force states set to the inputs).
  StepStats solve_static(State& state, const Controls& controls);

  [[nodiscard]] const StageProfile& profile() const { return profile_; }
  void reset_profile() { profile_ = {}; }

 private:
  StepStats explicit_step(const State& state, State& next, const Controls& controls,
                          const std::vector<double>& muscle_force_n);
  StepStats implicit_step(const State& state, State& next,
                          const std::vector<double>& muscle_force_n);
  // `tangent_redo`: a constant-matrix step solved again with the tangent matrix.
  StepStats minimize(const State& state, State& next, const std::vector<double>& muscle_force_n,
                     double h, bool inertia, bool tangent_redo = false);
  void factor_system(const Eigen::VectorXd& x_at, const std::vector<double>& muscle_force_n,
                     double h, bool inertia, double reg, std::int64_t step, double time_s,
                     bool tangent_redo = false);
  struct Impl;
  std::shared_ptr<const Model> model_;
  std::unique_ptr<Impl> impl_;
  StageProfile profile_;
};

}  // namespace sabiom
