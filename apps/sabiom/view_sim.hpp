// The viewer's simulation thread: steps the face on its own std::thread at its own pace (paced
// to `speed` simulated seconds per wall second, or as fast as it can), and publishes a snapshot
// (positions, time, cost per step, activations) under a mutex for the interface to draw. The
// interface never waits for a step: it sets targets and reads the latest snapshot.
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <optional>
#include <sabiom/physics/model.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>
#include <thread>
#include <vector>

namespace sabiom::cli {

// A steady-clock duration in seconds.
inline double seconds(std::chrono::steady_clock::duration d) {
  return std::chrono::duration<double>(d).count();
}

struct SimSnapshot {
  std::uint64_t version = 0;  // increases with every published snapshot
  Eigen::VectorXd x;          // 3N positions [m]
  double time_s = 0;
  std::int64_t steps = 0;          // since the last reset
  double step_ms = 0;              // wall time per step, smoothed [ms]
  double last_step_ms = 0;         // of the last step [ms]
  double speed_achieved = 0;       // simulated s per wall s over the last second [-]
  std::vector<double> activation;  // per muscle, what the last step used (slider values) [0, 1]
  std::vector<double> effective;   // activation x force scale (for the muscle colours)
  bool running = false;
  bool ramping = false;  // a preset is ramping in
  bool rebuilding = false;
  std::string error;  // the last numerical failure (the simulation paused), empty when none
  Integrator integrator = Integrator::BackwardEuler;
  double dt_s = 0;
  bool converged = true;  // the last step's solve
};

class SimThread {
 public:
  // `base` gives the dynamics options (its integrator and time step are the start values; a
  // time step of 0 is the integrator's default).
  SimThread(std::shared_ptr<const Tissue> tissue, const Rig& rig, DynamicsOptions base);
  ~SimThread();  // stops and joins the thread
  SimThread(const SimThread&) = delete;
  SimThread& operator=(const SimThread&) = delete;

  // All thread-safe; they return at once.
  void set_activation(int muscle, double a);  // takes the muscle out of a running ramp
  // Ramps from the current activations to `timeline` (its own keys, started now in simulated
  // time), the current values fading out over the timeline's rise.
  void start_ramp(const Timeline& timeline);
  void set_scales(const std::vector<double>& scales);  // per muscle force scale [0, 1]
  void set_running(bool running);
  void request_steps(int n);  // single steps (pauses)
  void reset();               // rest pose, time 0 (a ramp restarts from rest)
  // Rebuilds the model with another integrator or time step (0: the integrator's default); the
  // state is kept.
  void set_integrator(Integrator integrator, double dt_s);
  void set_speed(double speed);  // simulated s per wall s; 0: as fast as it can

  [[nodiscard]] SimSnapshot snapshot() const;
  // Copies the snapshot into `out` when it is newer than out.version; returns whether it did.
  bool update(SimSnapshot& out) const;
  [[nodiscard]] const Eigen::VectorXd& rest() const { return rest_; }
  // The default step of an integrator on this model [s].
  [[nodiscard]] double default_dt(Integrator integrator) const;

 private:
  // The simulation thread's own state: loop() and its stages alone touch it.
  struct Worker {
    std::shared_ptr<const Model> model;
    std::unique_ptr<Simulator> sim;
    State state;
    // Pacing: the wall and simulated times it is measured from.
    std::chrono::steady_clock::time_point anchor_wall = std::chrono::steady_clock::now();
    double anchor_sim = 0;
    std::chrono::steady_clock::time_point last_publish = anchor_wall;
    // The achieved speed: measured over a second from here.
    std::chrono::steady_clock::time_point rate_wall = anchor_wall;
    double rate_sim = 0;
    bool was_running = false;
    double last_speed = 0;
    StepStats stats;
  };
  using Lock = std::unique_lock<std::mutex>;

  void loop();
  // The stages of loop(), each entered and left with the lock held.
  bool wait_for_work(Worker& w, Lock& lock);  // false: stop
  void rebuild(Worker& w, Lock& lock);
  void restart(Worker& w);  // the reset() request: rest pose, time 0
  void step(Worker& w, Lock& lock);
  void after_step(Worker& w, std::chrono::steady_clock::duration step_time,
                  std::chrono::steady_clock::time_point t1, std::vector<double> effective);
  void publish(Worker& w);
  static void reanchor(Worker& w);
  std::vector<double> activations_at(double t_s) const;  // under the lock

  std::shared_ptr<const Tissue> tissue_;
  const Rig& rig_;
  DynamicsOptions base_;
  Eigen::VectorXd rest_;
  double explicit_dt_ = 1e-4;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  // Targets, set by the interface (under mutex_).
  std::vector<double> manual_, scales_;
  std::vector<char> follows_ramp_;
  std::optional<Timeline> ramp_;
  std::vector<double> ramp_from_;
  double ramp_t0_ = 0, ramp_rise_ = 0.5;
  bool running_ = false, reset_ = false, stop_ = false, rebuild_ = false;
  int pending_steps_ = 0;
  double speed_ = 1.0;
  Integrator integrator_ = Integrator::BackwardEuler;
  double dt_s_ = 0;
  double sim_time_ = 0;  // the state's time, mirrored for start_ramp
  SimSnapshot snap_;
  std::thread thread_;
};

}  // namespace sabiom::cli
