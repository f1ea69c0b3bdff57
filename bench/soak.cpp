// Soak test of the solver: seeded random activation timelines over every channel of the default
// rig (every muscle and side, and the jaw), with fast and slow changes, stepped with the default
// dynamics options on the default face. Every step is checked: no NaN, no blow-up error
// (SimulationError), no lip seam crossing, no node beneath the bone. Memory must stay flat: the
// peak RSS at the end within 5 % of the peak after the first minute. Prints plain progress lines;
// exit status 1 when a check fails. A blow-up is reported with the activations of the moment and
// the soak goes on from the rest state with a fresh simulator, so that one run counts them all.
//   build/bench/sabiom_soak [--minutes M (10)] [--seed S (1)] [--level L (1)]
//                           [--max-activation A (1): the ramps' targets lie in [0, A]]
//                           [--steps N: stop after N steps instead (the same steps as any run
//                            of that seed, to replay one that failed)]
//                           [--save-blowup FILE: the state before the first blow-up and the
//                            activations of its step, to study it (write_soak_state below)]
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <memory>
#include <random>
#include <sabiom/io/face_io.hpp>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace {

using namespace sabiom;
using Clock = std::chrono::steady_clock;

double peak_rss_mb() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;
}

// One channel's random timeline: ramps to random targets, fast (20-100 ms) or slow (0.5-3 s),
// each followed by a hold of up to 1 s; a third of the targets are 0 (relaxation).
class RandomTrack {
 public:
  RandomTrack(std::mt19937& rng, double max_activation) : rng_(rng), max_(max_activation) {
    next(0.0);
  }
  double at(double t) {
    while (t >= hold_end_) next(hold_end_);
    if (t >= ramp_end_) return to_;
    const double u = (t - start_) / (ramp_end_ - start_);
    return from_ + (to_ - from_) * u;
  }
  int fast = 0, slow = 0;

 private:
  void next(double t0) {
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    from_ = to_;
    to_ = unit(rng_) < 1.0 / 3 ? 0.0 : max_ * unit(rng_);
    const bool is_fast = unit(rng_) < 0.5;
    (is_fast ? fast : slow) += 1;
    start_ = t0;
    ramp_end_ = t0 + (is_fast ? 0.02 + 0.08 * unit(rng_) : 0.5 + 2.5 * unit(rng_));
    hold_end_ = ramp_end_ + unit(rng_);
  }
  std::mt19937& rng_;
  double max_;
  double from_ = 0, to_ = 0, start_ = 0, ramp_end_ = 0, hold_end_ = 0;
};

Vec3 node(const Eigen::VectorXd& x, int i) { return x.segment<3>(3 * i); }

struct SoakOptions {
  double minutes = 10;
  unsigned seed = 1;
  int level = 1;
  double max_activation = 1;
  long steps = 0;           // 0: run for `minutes`
  std::string save_blowup;  // empty: not saved
};

// The state before a failed step and that step's activations, as raw host-order values: "SABSOAK1",
// then int64 counts and doubles: 3N, x, v, muscles, (force, rate) per muscle, time, step,
// channels, activations.
void write_soak_state(const std::string& path, const State& s, const std::vector<double>& act) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw Error(path + ": cannot open for writing");
  auto put_count = [&](std::size_t n) {
    const std::int64_t v = static_cast<std::int64_t>(n);
    std::fwrite(&v, sizeof v, 1, f);
  };
  auto put = [&](const double* d, std::size_t n) { std::fwrite(d, sizeof(double), n, f); };
  std::fwrite("SABSOAK1", 1, 8, f);
  put_count(static_cast<std::size_t>(s.x.size()));
  put(s.x.data(), static_cast<std::size_t>(s.x.size()));
  put(s.v.data(), static_cast<std::size_t>(s.v.size()));
  put_count(s.muscle.size());
  for (const MuscleForceState& m : s.muscle) {
    put(&m.force_n, 1);
    put(&m.rate_n_per_s, 1);
  }
  put(&s.time_s, 1);
  put_count(static_cast<std::size_t>(s.step));
  put_count(act.size());
  put(act.data(), act.size());
  if (std::fclose(f) != 0) throw Error(path + ": cannot write");
}

// False (after the usage line) on a bad command line.
bool parse_args(int argc, char** argv, SoakOptions& o) {
  const char* usage =
      "usage: sabiom_soak [--minutes M] [--seed S] [--level L] [--max-activation A] [--steps "
      "N] [--save-blowup FILE]\n";
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string opt = argv[a];
    if (opt == "--minutes") {
      o.minutes = std::atof(argv[a + 1]);
    } else if (opt == "--seed") {
      o.seed = static_cast<unsigned>(std::strtoul(argv[a + 1], nullptr, 10));
    } else if (opt == "--level") {
      o.level = std::atoi(argv[a + 1]);
    } else if (opt == "--max-activation") {
      o.max_activation = std::atof(argv[a + 1]);
    } else if (opt == "--steps") {
      o.steps = std::atol(argv[a + 1]);
    } else if (opt == "--save-blowup") {
      o.save_blowup = argv[a + 1];
    } else {
      std::fprintf(stderr, "%s", usage);
      return false;
    }
  }
  if ((argc - 1) % 2 != 0 || !(o.minutes > 0) || o.level < 0 ||
      !(o.max_activation > 0 && o.max_activation <= 1) || o.steps < 0) {
    std::fprintf(stderr, "%s", usage);
    return false;
  }
  return true;
}

// What the checks found and the solver's figures; window_*: since the last progress line.
struct SoakStats {
  long steps = 0, nonconverged = 0, lip_crossings = 0, below_bone = 0, blowups = 0;
  double lowest_gap = std::numeric_limits<double>::infinity();
  double lowest_height = std::numeric_limits<double>::infinity();
  double max_residual = 0, max_displacement = 0, window_residual = 0;
  long window_unconverged = 0, redos = 0, window_redos = 0;
  int max_iterations = 0;
  double rss_first_minute = 0;
};

// One soak: the default face and rig stepped under random tracks until the time is up.
class Soak {
 public:
  explicit Soak(const SoakOptions& o)
      : o_(o),
        tissue_(
            std::make_shared<const Tissue>(build_tissue(load_default_face(), tissue_options()))),
        rig_(default_rig(*tissue_)),
        model_(rig_.model(tissue_, options_)),
        state_(rest_state(*model_)),
        names_(rig_.names()),
        rng_(o.seed),
        act_(names_.size()) {
    fresh_simulator();
    for (std::size_t k = 0; k < names_.size(); ++k) tracks_.emplace_back(rng_, o.max_activation);
  }

  // The exit status: 1 when a check failed.
  int run() {
    std::printf(
        "soak: level %d, %d nodes, %zu channels, seed %u, %.1f min, dt %.4g s, activations up to "
        "%.2f\n",
        o_.level, model_->num_nodes(), names_.size(), o_.seed, o_.minutes, options_.time_step_s,
        o_.max_activation);
    start_ = Clock::now();
    double next_report = 30;
    while (o_.steps > 0 ? s_.steps < o_.steps : wall() < o_.minutes * 60) {
      const Outcome r = step();
      if (r == Outcome::NotFinite) break;
      if (r == Outcome::BlowUp) continue;
      const double w = wall();
      if (s_.rss_first_minute == 0 && w >= 60) s_.rss_first_minute = peak_rss_mb();
      if (w >= next_report) {
        report(w);
        next_report += 30;
      }
    }
    return summary() ? 0 : 1;
  }

 private:
  TissueOptions tissue_options() const {
    TissueOptions to;
    to.subdivision_level = o_.level;
    return to;
  }
  // A fresh simulator after a blow-up: nothing of the failed steps is carried over.
  void fresh_simulator() {
    sim_ = std::make_unique<Simulator>(model_);
    sim_->prepare();
  }
  double wall() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

  enum class Outcome { Stepped, BlowUp, NotFinite };
  // One step and its checks; the soak stops on a state no longer finite.
  Outcome step() {
    const double dt = options_.time_step_s;
    const double t = static_cast<double>(s_.steps) * dt;
    for (std::size_t k = 0; k < names_.size(); ++k) act_[k] = tracks_[k].at(t);
    StepStats st;
    const State before = o_.save_blowup.empty() || s_.blowups > 0 ? State{} : state_;
    try {
      st = sim_->step(state_, make_controls(rig_, act_));
    } catch (const SimulationError& e) {
      if (!o_.save_blowup.empty() && s_.blowups == 0) {
        write_soak_state(o_.save_blowup, before, act_);
        std::printf("the state before it and its activations: %s\n", o_.save_blowup.c_str());
      }
      blowup(e, t);
      return Outcome::BlowUp;
    }
    ++s_.steps;
    note(st);
    if (!state_.x.allFinite() || !state_.v.allFinite()) {
      std::printf("FAIL NaN or infinity in the state at step %ld (t = %.3f s)\n", s_.steps, t);
      failed_ = true;
      return Outcome::NotFinite;
    }
    check_contacts(st, t);
    return Outcome::Stepped;
  }
  // The channels at 0.05 or more at this step, for the reports of a failure.
  std::string held_channels() const {
    std::string held;
    for (std::size_t k = 0; k < names_.size(); ++k) {
      if (act_[k] >= 0.05) held += " " + names_[k] + "=" + std::to_string(act_[k]).substr(0, 4);
    }
    return held;
  }
  // Counted, reported with the activations of the moment, and the soak goes on from rest.
  void blowup(const SimulationError& e, double t) {
    ++s_.blowups;
    std::printf("FAIL blow-up %ld at step %ld (t = %.3f s): %s\n  activations >= 0.05:%s\n",
                s_.blowups, s_.steps, t, e.what(), held_channels().c_str());
    std::fflush(stdout);
    failed_ = true;
    state_ = rest_state(*model_);
    fresh_simulator();
    ++s_.steps;
  }
  void note(const StepStats& st) {
    if (!st.converged) {
      ++s_.nonconverged;
      ++s_.window_unconverged;
    }
    if (st.tangent_redo) {
      ++s_.redos;
      ++s_.window_redos;
    }
    s_.max_iterations = std::max(s_.max_iterations, st.iterations);
    s_.max_residual = std::max(s_.max_residual, st.residual_n);
    s_.window_residual = std::max(s_.window_residual, st.residual_n);
  }
  // The lip seam (no crossing) and the bone (no node beneath it); the first step that breaks
  // either is reported with where and when, the step's solve and the activations.
  void check_contacts(const StepStats& st, double t) {
    const Model& m = *model_;
    for (std::size_t p = 0; p < m.lip_pairs.size(); ++p) {
      const auto [u, l] = m.lip_pairs[p];
      const double gap = (node(state_.x, u) - node(state_.x, l)).dot(m.lip_normal[p]);
      s_.lowest_gap = std::min(s_.lowest_gap, gap);
      if (gap < -1e-9 && s_.lip_crossings++ == 0) {
        std::printf("FAIL first seam crossing at step %ld (t = %.3f s): pair %d-%d, gap %.3g mm",
                    s_.steps, t, u, l, 1e3 * gap);
        print_step(st);
      }
    }
    for (int i = 0; i < m.num_nodes(); ++i) {
      s_.max_displacement =
          std::max(s_.max_displacement, (node(state_.x, i) - tissue_->rest[i]).norm());
      if (!m.has_skull[i]) continue;
      const double h = height_above_bone(m, state_.x, i);
      s_.lowest_height = std::min(s_.lowest_height, h);
      if (h < -1e-9 && s_.below_bone++ == 0) {
        std::printf(
            "FAIL first node beneath the bone at step %ld (t = %.3f s): node %d (surface %d of "
            "skin, fascia, bone; vertex %d%s), height %.3g mm",
            s_.steps, t, i, i / tissue_->n, i % tissue_->n,
            m.teeth_row[i] >= 0 ? ", over the teeth" : "", 1e3 * h);
        print_step(st);
      }
    }
  }
  void print_step(const StepStats& st) const {
    std::printf("; the step: %d iterations, %s, residual %.3g N, %s\n  activations >= 0.05:%s\n",
                st.iterations, st.converged ? "converged" : "not converged", st.residual_n,
                st.tangent_redo ? "redone with the tangent matrix" : "the constant matrix",
                held_channels().c_str());
    std::fflush(stdout);
  }
  void report(double w) {
    const double dt = options_.time_step_s;
    std::printf(
        "%5.0f s wall: %ld steps, %.1f s simulated, %.1f ms/step, lowest lip gap %.3g mm, "
        "lowest height above bone %.3g mm, since the last line %ld unconverged steps and "
        "largest residual %.3g N, %ld steps redone with the tangent matrix, largest contact "
        "set "
        "%lld, peak RSS %.1f MB\n",
        w, s_.steps, static_cast<double>(s_.steps) * dt, 1e3 * w / static_cast<double>(s_.steps),
        1e3 * s_.lowest_gap, 1e3 * s_.lowest_height, s_.window_unconverged, s_.window_residual,
        s_.window_redos, static_cast<long long>(sim_->profile().largest_contact_set),
        peak_rss_mb());
    s_.window_unconverged = 0;
    s_.window_redos = 0;
    s_.window_residual = 0;
    std::fflush(stdout);
  }
  // The closing lines; false when a check failed.
  bool summary() {
    const double dt = options_.time_step_s;
    const double rss_end = peak_rss_mb();
    int fast = 0, slow = 0;
    for (const RandomTrack& tr : tracks_) {
      fast += tr.fast;
      slow += tr.slow;
    }
    std::printf("soak: %ld steps (%.1f s simulated) in %.1f s wall, %.2f ms/step, %ld blow-ups\n",
                s_.steps, static_cast<double>(s_.steps) * dt, wall(),
                1e3 * wall() / std::max(1L, s_.steps), s_.blowups);
    std::printf("soak: %d fast and %d slow ramps over %zu channels\n", fast, slow, names_.size());
    std::printf(
        "soak: Newton iterations per step at most %d, %ld steps not converged, %ld redone with "
        "the tangent matrix, largest residual %.3g N, largest displacement %.2f mm\n",
        s_.max_iterations, s_.nonconverged, s_.redos, s_.max_residual, 1e3 * s_.max_displacement);
    std::printf("soak: %lld contact vectors dropped to keep the contact cache within %.0f MB\n",
                static_cast<long long>(sim_->profile().contact_vectors_dropped),
                options_.contact_cache_bytes / (1024.0 * 1024.0));
    std::printf(
        "soak: lowest lip seam gap %.4g mm (%ld crossings), lowest height above bone "
        "%.4g mm (%ld nodes beneath)\n",
        1e3 * s_.lowest_gap, s_.lip_crossings, 1e3 * s_.lowest_height, s_.below_bone);
    const double rss_first = s_.rss_first_minute;
    const bool rss_ok = rss_first == 0 || rss_end <= 1.05 * rss_first;
    std::printf("soak: peak RSS %.1f MB after the first minute, %.1f MB at the end (%+.2f %%)\n",
                rss_first, rss_end, rss_first > 0 ? 100.0 * (rss_end / rss_first - 1) : 0.0);
    const bool failed = failed_ || s_.lip_crossings > 0 || s_.below_bone > 0 || !rss_ok;
    std::printf("soak: %s\n", failed ? "FAIL" : "ok");
    return !failed;
  }

  const SoakOptions o_;
  const DynamicsOptions options_;  // the default solver: backward Euler, 1/60 s
  std::shared_ptr<const Tissue> tissue_;
  Rig rig_;
  std::shared_ptr<const Model> model_;
  std::unique_ptr<Simulator> sim_;
  State state_;
  const std::vector<std::string> names_;
  std::mt19937 rng_;
  std::vector<RandomTrack> tracks_;
  std::vector<double> act_;
  SoakStats s_;
  bool failed_ = false;
  Clock::time_point start_ = Clock::now();
};

}  // namespace

int main(int argc, char** argv) {
  SoakOptions o;
  if (!parse_args(argc, argv, o)) return 2;
  try {
    Soak soak(o);
    return soak.run();
  } catch (const Error& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 1;
  }
}
