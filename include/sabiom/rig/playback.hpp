// Playing an expression: the simulation loop shared by `sabiom simulate`, `sabiom demo`, the
// exports and the viewer. It steps a Simulator through a Timeline of activations and hands each
// output frame (at a fixed frame rate) to a callback, so that callers stream frames to disk or
// keep them, as they need.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/rig.hpp>
#include <vector>

namespace sabiom {

struct PlaybackOptions {
  double duration_s = 1.0;  // simulated time [s]
  double fps = 30.0;        // output frames per second [1/s]
  // The model's options (integrator, tolerance, ...); time_step_s is replaced: `dt_s` rounded
  // down to divide the frame interval (backward Euler and explicit integrators), or the frame
  // interval (static: one equilibrium per frame).
  DynamicsOptions dynamics;
  double dt_s = 0;  // 0: 1/60 s for backward Euler, a stable estimate for the explicit ones [s]
  // Static frames: the load goes up in increments of at most this fraction of F_max per solve.
  double static_increment = 0.25;  // [-]
  bool record_steps = false;       // keep every step's solver statistics (PlaybackResult::step_log)
};

// One step (or, for static frames, one equilibrium solve) of a playback.
struct StepRecord {
  std::int64_t step = 0;
  double t_s = 0;  // the time reached [s]
  StepStats stats;
};

struct PlaybackFrame {
  int index = 0;
  double t_s = 0;
  const State* state = nullptr;    // the state at t_s
  std::vector<double> activation;  // per rig muscle, in [0, 1]
  std::vector<double> input_n;     // per rig muscle, the input force u [N]
};

struct PlaybackResult {
  State final_state;
  State rest_state;
  ApexMeasures apex;  // final frame against rest (needs MediaPipe topology; zero otherwise)
  int frames = 0;
  std::int64_t steps = 0;
  int unconverged = 0;  // solves that stopped short of the tolerance
  double worst_residual_n = 0;
  int worst_residual_node = -1;      // where the largest residual was (-1: none)
  double worst_residual_t_s = 0;     // and when [s]
  std::vector<StepRecord> step_log;  // with PlaybackOptions::record_steps
  double time_step_s = 0;            // the step used
  // Wall time of Simulator::prepare before the loop (the constant system matrix's factorisation)
  // [s]; its stages are in prepare_profile, not in profile.
  double prepare_s = 0;
  double simulate_s = 0;  // wall time of the stepping loop alone [s]
  double callback_s = 0;  // wall time in the frame callback [s]
  StageProfile prepare_profile;
  StageProfile profile;  // the stepping loop's
};

// A stable time step estimate for the explicit integrators on this model [s].
[[nodiscard]] double explicit_time_step(const Model& model);

// Plays `timeline` (activations per rig muscle over time, force scales `scales` per muscle: see
// muscle_scales) on `tissue` from rest, calling `on_frame` for frames 0..round(duration*fps).
// Throws SimulationError on numerical failure (frames already handed over stay valid).
PlaybackResult play(std::shared_ptr<const Tissue> tissue, const Rig& rig, const Timeline& timeline,
                    const std::vector<double>& scales, const PlaybackOptions& options,
                    const std::function<void(const PlaybackFrame&)>& on_frame = {});
// The same on a prepared simulator, from rest: plays in a row share its factorisations, which a
// new simulator computes again. The model sets the integrator and the time step (which should
// divide the frame interval); options.dynamics and options.dt_s are not read, prepare_s is 0 and
// profile holds the simulator's figures since its last reset_profile.
PlaybackResult play(Simulator& sim, const Rig& rig, const Timeline& timeline,
                    const std::vector<double>& scales, const PlaybackOptions& options,
                    const std::function<void(const PlaybackFrame&)>& on_frame = {});

// The load increments of a static solve from `s` to the controls `c`: enough that no muscle's
// input moves by more than `increment` x F_max per solve.
[[nodiscard]] int static_increments(const Rig& rig, const Controls& c, const State& s,
                                    double increment = 0.25);

// The static equilibrium for held activations (per rig muscle), from rest, ramped in load steps
// of at most `increment` x F_max. Returns the positions (3N).
[[nodiscard]] Eigen::VectorXd static_pose(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                                          const std::vector<double>& activation,
                                          const std::vector<double>& scales = {},
                                          DynamicsOptions dynamics = {}, double increment = 0.25,
                                          StepStats* stats = nullptr);
// The same on a prepared simulator of a static model (Rig::model with Integrator::Static): poses
// in a row share its symbolic factorisation, which a new simulator computes again.
[[nodiscard]] Eigen::VectorXd static_pose(Simulator& sim, const Rig& rig,
                                          const std::vector<double>& activation,
                                          const std::vector<double>& scales = {},
                                          double increment = 0.25, StepStats* stats = nullptr);

}  // namespace sabiom
