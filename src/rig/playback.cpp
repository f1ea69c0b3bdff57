#include <algorithm>
#include <chrono>
#include <cmath>
#include <sabiom/core/mesh.hpp>
#include <sabiom/rig/playback.hpp>

namespace sabiom {

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

int static_increments(const Rig& rig, const Controls& c, const State& s, double increment) {
  double jump = 0;
  for (std::size_t k = 0; k < c.input_n.size(); ++k)
    jump = std::max(jump, std::abs(c.input_n[k] - s.muscle[k].force_n) /
                              std::max(rig.muscles[k].f_max_n, 1e-12));
  return std::max(1, static_cast<int>(std::ceil(jump / increment - 1e-9)));
}

// Half the smallest sqrt(m/k) over the free nodes, k the summed stiffness of the springs at the
// node plus its volume stiffness.
double explicit_time_step(const Model& m) {
  const Tissue& t = m.tissue();
  std::vector<double> k(t.num_nodes(), 0.0);
  for (const Spring& s : t.springs) {
    k[s.i] += s.stiffness;
    k[s.j] += s.stiffness;
  }
  for (std::size_t e = 0; e < t.prisms.size(); ++e) {
    // volume stiffness ~ K A^2 / V per node
    const Prism& p = t.prisms[e];
    const double A = triangle_area(t.rest[p.nodes[0]], t.rest[p.nodes[1]], t.rest[p.nodes[2]]);
    const double kv = m.k1_energy[e] * A * A / 9.0;
    for (int q : p.nodes) k[q] += kv;
  }
  if (m.options().lip_contact) {  // the lip tie (add_lip_tie_forces)
    for (std::size_t q = 0; q < m.lip_seam_pairs; ++q) {
      k[m.lip_pairs[q].first] += m.lip_tie_stiffness[q];
      k[m.lip_pairs[q].second] += m.lip_tie_stiffness[q];
    }
  }
  for (int v = 0; v < t.n; ++v) k[t.node(Surface::Fascia, v)] += t.sliding_plane_stiffness[v];
  // Lip bending (add_lip_bending_forces): Gershgorin bound k |c_a| sum_b |c_b| per node.
  for (std::size_t st = 0; st < m.bend_stiffness.size(); ++st) {
    double l1 = 0;
    for (int a = m.bend_start[st]; a < m.bend_start[st + 1]; ++a) l1 += std::abs(m.bend_coef[a]);
    for (int a = m.bend_start[st]; a < m.bend_start[st + 1]; ++a)
      k[m.bend_node[a]] += m.bend_stiffness[st] * std::abs(m.bend_coef[a]) * l1;
  }
  double dt = 1e-3;
  for (int i = 0; i < t.num_nodes(); ++i) {
    if (t.fixed[i] || k[i] <= 0) continue;
    dt = std::min(dt, 0.5 * std::sqrt(t.mass[i] / k[i]));
  }
  return dt;
}

namespace {

void check_options(const PlaybackOptions& po) {
  if (!(po.fps > 0) || !std::isfinite(po.fps)) throw Error("playback: fps must be > 0");
  if (!(po.duration_s >= 0) || !std::isfinite(po.duration_s))
    throw Error("playback: duration must be >= 0 s");
  if (po.dt_s < 0 || !std::isfinite(po.dt_s)) throw Error("playback: the time step must be > 0");
  if (!(po.static_increment > 0)) throw Error("playback: static_increment must be > 0");
}

// The solver's figures of a playback: the largest residual, where and when, the solves that
// stopped short, and with record_steps every step.
struct StepNotes {
  PlaybackResult& res;
  bool record;
  void operator()(const State& state, const StepStats& st) const {
    if (st.residual_n > res.worst_residual_n) {
      res.worst_residual_n = st.residual_n;
      res.worst_residual_node = st.residual_node;
      res.worst_residual_t_s = state.time_s;
    }
    if (!st.converged) ++res.unconverged;
    if (record) res.step_log.push_back({state.step, state.time_s, st});
  }
};

// Static frames: one ramped equilibrium solve per frame, none when the inputs did not change.
void static_frame(Simulator& sim, const Rig& rig, const std::vector<double>& act,
                  const std::vector<double>& scales, const PlaybackOptions& po, int f,
                  double t_frame, State& state, PlaybackResult& res, const StepNotes& note) {
  const Controls c = make_controls(rig, act, scales);
  bool same = true;
  for (std::size_t k = 0; k < c.input_n.size(); ++k)
    same = same && c.input_n[k] == state.muscle[k].force_n;
  if (!same || f == 0) {
    const int inc = static_increments(rig, c, state, po.static_increment);
    const StepStats st = solve_static_ramped(sim, state, c, inc);
    res.steps += inc;
    state.time_s = t_frame;
    state.step = f;
    note(state, st);
  }
  state.time_s = t_frame;
  state.step = f;
}

// The stepping loop of play on a prepared simulator: `steps_per_frame` steps of the model's time
// step between frames (static: one equilibrium per frame).
PlaybackResult play_steps(Simulator& sim, const Rig& rig, const Timeline& timeline,
                          const std::vector<double>& scales, const PlaybackOptions& po,
                          int steps_per_frame,
                          const std::function<void(const PlaybackFrame&)>& on_frame) {
  const Model& model = sim.model();
  const Tissue& tissue = model.tissue();
  const Integrator integ = model.options().integrator;
  const double time_step = model.options().time_step_s;
  const int frames = std::max(0, static_cast<int>(std::lround(po.duration_s * po.fps))) + 1;
  const double frame_dt = 1.0 / po.fps;
  PlaybackResult res;
  res.time_step_s = time_step;
  res.frames = frames;
  State state = rest_state(model);
  res.rest_state = state;
  std::vector<double> act = timeline.at(0.0);
  const StepNotes note{res, po.record_steps};
  for (int f = 0; f < frames; ++f) {
    if (f > 0 || integ == Integrator::Static) {
      const auto t0 = Clock::now();
      const double t_frame = f * frame_dt;
      if (integ == Integrator::Static) {
        act = timeline.at(t_frame);
        static_frame(sim, rig, act, scales, po, f, t_frame, state, res, note);
      } else {
        for (int s = 0; s < steps_per_frame; ++s) {
          act = timeline.at(state.time_s + 0.5 * time_step);
          note(state, sim.step(state, make_controls(rig, act, scales)));
          ++res.steps;
        }
        act = timeline.at(state.time_s);
      }
      res.simulate_s += seconds_since(t0);
    }
    if (on_frame) {
      const auto t0 = Clock::now();
      PlaybackFrame fr;
      fr.index = f;
      fr.t_s = state.time_s;
      fr.state = &state;
      fr.activation = act;
      fr.input_n = make_controls(rig, act, scales).input_n;
      on_frame(fr);
      res.callback_s += seconds_since(t0);
    }
  }
  if (tissue.face.mediapipe_topology) res.apex = measure_apex(tissue, res.rest_state.x, state.x);
  res.profile = sim.profile();
  res.final_state = std::move(state);
  return res;
}

}  // namespace

PlaybackResult play(std::shared_ptr<const Tissue> tissue, const Rig& rig, const Timeline& timeline,
                    const std::vector<double>& scales, const PlaybackOptions& po,
                    const std::function<void(const PlaybackFrame&)>& on_frame) {
  check_options(po);
  const Integrator integ = po.dynamics.integrator;
  const double frame_dt = 1.0 / po.fps;
  DynamicsOptions opt = po.dynamics;
  double dt = po.dt_s;
  if (dt == 0) {
    dt = integ == Integrator::BackwardEuler ? 1.0 / 60 : frame_dt;
    if (integ == Integrator::SymplecticEuler || integ == Integrator::RK4) {
      const Model probe(tissue, rig.loads(), opt, rig.teeth);
      dt = explicit_time_step(probe) * (integ == Integrator::RK4 ? 2.0 : 1.0);
    }
  }
  const int steps_per_frame = integ == Integrator::Static
                                  ? 1
                                  : std::max(1, static_cast<int>(std::ceil(frame_dt / dt - 1e-9)));
  opt.time_step_s = integ == Integrator::Static ? frame_dt : frame_dt / steps_per_frame;
  Simulator sim(rig.model(tissue, opt));
  const auto t0 = Clock::now();
  sim.prepare();
  const double prepare_s = seconds_since(t0);
  const StageProfile prepare_profile = sim.profile();
  sim.reset_profile();
  PlaybackResult res = play_steps(sim, rig, timeline, scales, po, steps_per_frame, on_frame);
  res.prepare_s = prepare_s;
  res.prepare_profile = prepare_profile;
  return res;
}

PlaybackResult play(Simulator& sim, const Rig& rig, const Timeline& timeline,
                    const std::vector<double>& scales, const PlaybackOptions& po,
                    const std::function<void(const PlaybackFrame&)>& on_frame) {
  check_options(po);
  const DynamicsOptions& opt = sim.model().options();
  const double frame_dt = 1.0 / po.fps;
  const int steps_per_frame =
      opt.integrator == Integrator::Static
          ? 1
          : std::max(1, static_cast<int>(std::lround(frame_dt / opt.time_step_s)));
  return play_steps(sim, rig, timeline, scales, po, steps_per_frame, on_frame);
}

Eigen::VectorXd static_pose(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                            const std::vector<double>& activation,
                            const std::vector<double>& scales, DynamicsOptions dynamics,
                            double increment, StepStats* stats) {
  dynamics.integrator = Integrator::Static;
  Simulator sim(rig.model(std::move(tissue), dynamics));
  return static_pose(sim, rig, activation, scales, increment, stats);
}

Eigen::VectorXd static_pose(Simulator& sim, const Rig& rig, const std::vector<double>& activation,
                            const std::vector<double>& scales, double increment, StepStats* stats) {
  State s = rest_state(sim.model());
  const Controls c = make_controls(rig, activation, scales);
  const StepStats st = solve_static_ramped(sim, s, c, static_increments(rig, c, s, increment));
  if (stats) *stats = st;
  return s.x;
}

}  // namespace sabiom
