// The viewer's simulation thread (view_sim.hpp).
#include "view_sim.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sabiom/rig/playback.hpp>

namespace sabiom::cli {

namespace {
using Clock = std::chrono::steady_clock;
}  // namespace

SimThread::SimThread(std::shared_ptr<const Tissue> tissue, const Rig& rig, DynamicsOptions base)
    : tissue_(std::move(tissue)), rig_(rig), base_(base) {
  const std::size_t m = rig_.muscles.size();
  manual_.assign(m, 0.0);
  scales_.assign(m, 1.0);
  follows_ramp_.assign(m, 0);
  DynamicsOptions probe_options = base_;
  probe_options.time_step_s = 1.0 / 60.0;
  const Model probe(tissue_, rig_.loads(), probe_options, rig_.teeth);
  rest_ = rest_positions(*tissue_);
  explicit_dt_ = explicit_time_step(probe);
  integrator_ = base_.integrator;
  dt_s_ = base_.time_step_s > 0 ? base_.time_step_s : default_dt(integrator_);
  snap_.x = rest_;
  snap_.activation.assign(m, 0.0);
  snap_.effective.assign(m, 0.0);
  snap_.integrator = integrator_;
  snap_.dt_s = dt_s_;
  snap_.running = running_;
  snap_.version = 1;
  rebuild_ = true;
  thread_ = std::thread([this] { loop(); });
}

SimThread::~SimThread() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

double SimThread::default_dt(Integrator integrator) const {
  return integrator == Integrator::SymplecticEuler || integrator == Integrator::RK4 ? explicit_dt_
                                                                                    : 1.0 / 60.0;
}

std::vector<double> SimThread::activations_at(double t) const {
  std::vector<double> a = manual_;
  if (!ramp_) return a;
  const double u = std::clamp((t - ramp_t0_) / ramp_rise_, 0.0, 1.0);
  const double fade = 1.0 - u * u * (3 - 2 * u);
  const std::vector<double> target = ramp_->at(std::max(0.0, t - ramp_t0_));
  for (std::size_t k = 0; k < a.size(); ++k)
    if (follows_ramp_[k]) a[k] = std::clamp(ramp_from_[k] * fade + target[k], 0.0, 1.0);
  return a;
}

void SimThread::set_activation(int muscle, double a) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (muscle < 0 || muscle >= static_cast<int>(manual_.size())) return;
    manual_[muscle] = std::clamp(a, 0.0, 1.0);
    follows_ramp_[muscle] = 0;
  }
  wake_.notify_all();
}

void SimThread::start_ramp(const Timeline& timeline) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    ramp_from_ = activations_at(sim_time_);
    ramp_ = timeline;
    ramp_t0_ = sim_time_;
    const double rise = timeline.last_key_s();
    ramp_rise_ = rise > 0.05 ? rise : 0.5;
    std::fill(follows_ramp_.begin(), follows_ramp_.end(), 1);
  }
  wake_.notify_all();
}

void SimThread::set_scales(const std::vector<double>& scales) {
  const std::lock_guard<std::mutex> lock(mutex_);
  if (scales.size() == scales_.size()) scales_ = scales;
}

void SimThread::set_running(bool running) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    running_ = running;
    if (running) snap_.error.clear();
    snap_.running = running;
    ++snap_.version;
  }
  wake_.notify_all();
}

void SimThread::request_steps(int n) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    running_ = false;
    snap_.running = false;
    snap_.error.clear();
    pending_steps_ += std::max(n, 0);
  }
  wake_.notify_all();
}

void SimThread::reset() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    reset_ = true;
  }
  wake_.notify_all();
}

void SimThread::set_integrator(Integrator integrator, double dt_s) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    integrator_ = integrator;
    dt_s_ = dt_s > 0 ? dt_s : default_dt(integrator);
    rebuild_ = true;
  }
  wake_.notify_all();
}

void SimThread::set_speed(double speed) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    speed_ = std::max(speed, 0.0);
  }
  wake_.notify_all();
}

SimSnapshot SimThread::snapshot() const {
  const std::lock_guard<std::mutex> lock(mutex_);
  SimSnapshot s = snap_;
  s.activation = activations_at(sim_time_);
  return s;
}

bool SimThread::update(SimSnapshot& out) const {
  const std::lock_guard<std::mutex> lock(mutex_);
  // The activations are always the current targets (what the sliders show), even between
  // snapshots, so that a slider never jumps back to an older value.
  out.activation = activations_at(sim_time_);
  if (out.version == snap_.version) return false;
  std::vector<double> act = std::move(out.activation);
  out = snap_;
  out.activation = std::move(act);
  return true;
}

void SimThread::loop() {
  Worker w;
  w.last_speed = speed_;
  Lock lock(mutex_);
  while (wait_for_work(w, lock)) {
    if (rebuild_) {
      rebuild(w, lock);
    } else if (reset_) {
      restart(w);
    } else if (w.sim) {
      step(w, lock);
    }
  }
}

void SimThread::publish(Worker& w) {
  snap_.x = w.state.x;
  snap_.time_s = w.state.time_s;
  snap_.steps = w.state.step;
  snap_.running = running_;
  snap_.converged = w.stats.converged;
  const double t = ramp_ ? w.state.time_s - ramp_t0_ : 0;
  snap_.ramping = ramp_.has_value() && t < ramp_rise_;
  ++snap_.version;
  w.last_publish = Clock::now();
}

void SimThread::reanchor(Worker& w) {
  w.anchor_wall = Clock::now();
  w.anchor_sim = w.state.time_s;
}

// Waits until a step is due (paced to the speed), or a rebuild or reset is asked for.
bool SimThread::wait_for_work(Worker& w, Lock& lock) {
  while (true) {
    if (stop_) return false;
    if (rebuild_ || reset_) return true;
    if (pending_steps_ > 0) return true;
    if (running_ && snap_.error.empty() && !snap_.rebuilding) {
      if (!w.was_running || w.last_speed != speed_) {
        reanchor(w);
        w.was_running = true;
        w.last_speed = speed_;
      }
      if (speed_ <= 0) return true;
      const double ahead =
          (w.state.time_s - w.anchor_sim) / speed_ - seconds(Clock::now() - w.anchor_wall);
      if (ahead <= 0) return true;
      wake_.wait_for(lock, std::chrono::duration<double>(std::min(ahead, 0.1)));
      continue;
    }
    w.was_running = false;
    wake_.wait(lock);
  }
}

void SimThread::rebuild(Worker& w, Lock& lock) {
  rebuild_ = false;
  DynamicsOptions o = base_;
  o.integrator = integrator_;
  o.time_step_s = dt_s_;
  snap_.rebuilding = true;
  ++snap_.version;
  lock.unlock();
  std::string failure;
  try {
    w.model = rig_.model(tissue_, o);
    w.sim = std::make_unique<Simulator>(w.model);
    w.sim->prepare();  // while "rebuilding" shows, not as a hitch in the first frame
    if (w.state.x.size() == 0) w.state = rest_state(*w.model);
  } catch (const std::exception& e) {
    failure = e.what();
  }
  lock.lock();
  snap_.rebuilding = false;
  snap_.integrator = o.integrator;
  snap_.dt_s = o.time_step_s;
  if (!failure.empty()) {
    snap_.error = "cannot set up the simulation: " + failure;
    running_ = false;
  }
  reanchor(w);
  publish(w);
}

void SimThread::restart(Worker& w) {
  reset_ = false;
  if (w.model) w.state = rest_state(*w.model);
  sim_time_ = 0;
  if (ramp_) {
    ramp_t0_ = 0;
    std::fill(ramp_from_.begin(), ramp_from_.end(), 0.0);
  }
  snap_.error.clear();
  snap_.speed_achieved = 0;
  w.rate_wall = Clock::now();
  w.rate_sim = 0;
  reanchor(w);
  publish(w);
}

// One step, taken with the lock released so that the interface never waits for it.
void SimThread::step(Worker& w, Lock& lock) {
  if (pending_steps_ > 0) --pending_steps_;
  const double h = w.model->options().time_step_s;
  const std::vector<double> act = activations_at(w.state.time_s + h);
  std::vector<double> eff(act.size());
  for (std::size_t k = 0; k < act.size(); ++k) eff[k] = act[k] * scales_[k];
  Controls controls;
  std::string failure;
  try {
    controls = make_controls(rig_, act, scales_);
  } catch (const std::exception& e) {
    failure = e.what();
  }
  lock.unlock();
  const auto t0 = Clock::now();
  if (failure.empty()) {
    try {
      w.stats = w.sim->step(w.state, controls);
    } catch (const std::exception& e) {
      failure = e.what();
    }
  }
  const auto t1 = Clock::now();
  lock.lock();
  if (!failure.empty()) {
    snap_.error = failure;
    running_ = false;
    publish(w);
    return;
  }
  after_step(w, t1 - t0, t1, std::move(eff));
}

// The step's cost, the end of a finished ramp, the achieved speed and the pacing.
void SimThread::after_step(Worker& w, Clock::duration step_time, Clock::time_point t1,
                           std::vector<double> effective) {
  const State& state = w.state;
  const double ms = 1e3 * seconds(step_time);
  snap_.last_step_ms = ms;
  snap_.step_ms = snap_.step_ms > 0 ? 0.9 * snap_.step_ms + 0.1 * ms : ms;
  snap_.effective = std::move(effective);
  sim_time_ = state.time_s;
  if (ramp_ && state.time_s - ramp_t0_ >= ramp_rise_ && state.time_s - ramp_t0_ >= 0) {
    // The ramp is done: its values become the sliders' own.
    manual_ = activations_at(state.time_s);
    ramp_.reset();
  }
  const double since = seconds(t1 - w.rate_wall);
  if (since >= 1.0) {
    snap_.speed_achieved = (state.time_s - w.rate_sim) / since;
    w.rate_wall = t1;
    w.rate_sim = state.time_s;
  }
  // Slower than the set speed: start pacing again from here (no catching up later).
  if (speed_ > 0 && seconds(t1 - w.anchor_wall) - (state.time_s - w.anchor_sim) / speed_ > 0.05)
    reanchor(w);
  if (seconds(t1 - w.last_publish) > 0.008 || pending_steps_ == 0 || !running_) publish(w);
}

}  // namespace sabiom::cli
