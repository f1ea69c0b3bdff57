// Soak test of the solver: seeded random activation timelines over every channel of the default
// rig (every muscle and side, and the jaw), with fast and slow changes, stepped with the default
// dynamics options on the default face. Every step is checked: no NaN, no blow-up error
// (SimulationError), no lip seam crossing, no node beneath the bone. Memory must stay flat: the
// peak RSS at the end within 5 % of the peak after the first minute. Prints plain progress lines;
// exit status 1 when a check fails. A blow-up is reported with the activations of the moment and
// the soak goes on from the rest state with a fresh simulator, so that one run counts them all.
//   build/bench/sabiom_soak [--minutes M (10)] [--seed S (1)] [--level L (1)]
//                           [--max-activation A (1): the ramps' targets lie in [0, A]]
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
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

}  // namespace

int main(int argc, char** argv) {
  double minutes = 10;
  unsigned seed = 1;
  int level = 1;
  double max_activation = 1;
  for (int a = 1; a + 1 < argc; a += 2) {
    const std::string opt = argv[a];
    if (opt == "--minutes") {
      minutes = std::atof(argv[a + 1]);
    } else if (opt == "--seed") {
      seed = static_cast<unsigned>(std::strtoul(argv[a + 1], nullptr, 10));
    } else if (opt == "--level") {
      level = std::atoi(argv[a + 1]);
    } else if (opt == "--max-activation") {
      max_activation = std::atof(argv[a + 1]);
    } else {
      std::fprintf(
          stderr, "usage: sabiom_soak [--minutes M] [--seed S] [--level L] [--max-activation A]\n");
      return 2;
    }
  }
  if ((argc - 1) % 2 != 0 || !(minutes > 0) || level < 0 ||
      !(max_activation > 0 && max_activation <= 1)) {
    std::fprintf(stderr,
                 "usage: sabiom_soak [--minutes M] [--seed S] [--level L] [--max-activation A]\n");
    return 2;
  }

  try {
    TissueOptions to;
    to.subdivision_level = level;
    const auto tissue = std::make_shared<const Tissue>(build_tissue(load_default_face(), to));
    const Rig rig = default_rig(*tissue);
    const DynamicsOptions options;  // the default solver: backward Euler, 1/60 s
    const auto model = rig.model(tissue, options);
    // A fresh simulator after a blow-up: nothing of the failed steps is carried over.
    auto sim = std::make_unique<Simulator>(model);
    sim->prepare();
    State state = rest_state(*model);
    const std::vector<std::string> names = rig.names();
    std::mt19937 rng(seed);
    std::vector<RandomTrack> tracks;
    for (std::size_t k = 0; k < names.size(); ++k) tracks.emplace_back(rng, max_activation);
    std::printf(
        "soak: level %d, %d nodes, %zu channels, seed %u, %.1f min, dt %.4g s, activations up to "
        "%.2f\n",
        level, model->num_nodes(), names.size(), seed, minutes, options.time_step_s,
        max_activation);

    const double dt = options.time_step_s;
    const auto start = Clock::now();
    const auto wall = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
    double next_report = 30, rss_first_minute = 0;
    long steps = 0, nonconverged = 0, lip_crossings = 0, below_bone = 0, blowups = 0;
    double lowest_gap = std::numeric_limits<double>::infinity();
    double lowest_height = std::numeric_limits<double>::infinity();
    double max_residual = 0, max_displacement = 0, window_residual = 0;
    long window_unconverged = 0, redos = 0, window_redos = 0;
    int max_iterations = 0;
    std::vector<double> act(names.size());
    bool failed = false;
    while (wall() < minutes * 60) {
      const double t = static_cast<double>(steps) * dt;
      for (std::size_t k = 0; k < names.size(); ++k) act[k] = tracks[k].at(t);
      StepStats st;
      try {
        st = sim->step(state, make_controls(rig, act));
      } catch (const SimulationError& e) {
        // Counted, reported with the activations of the moment, and the soak goes on from rest.
        ++blowups;
        std::string held;
        for (std::size_t k = 0; k < names.size(); ++k) {
          if (act[k] >= 0.05) held += " " + names[k] + "=" + std::to_string(act[k]).substr(0, 4);
        }
        std::printf("FAIL blow-up %ld at step %ld (t = %.3f s): %s\n  activations >= 0.05:%s\n",
                    blowups, steps, t, e.what(), held.c_str());
        std::fflush(stdout);
        failed = true;
        state = rest_state(*model);
        sim = std::make_unique<Simulator>(model);
        sim->prepare();
        ++steps;
        continue;
      }
      ++steps;
      if (!st.converged) {
        ++nonconverged;
        ++window_unconverged;
      }
      if (st.tangent_redo) {
        ++redos;
        ++window_redos;
      }
      max_iterations = std::max(max_iterations, st.iterations);
      max_residual = std::max(max_residual, st.residual_n);
      window_residual = std::max(window_residual, st.residual_n);
      if (!state.x.allFinite() || !state.v.allFinite()) {
        std::printf("FAIL NaN or infinity in the state at step %ld (t = %.3f s)\n", steps, t);
        failed = true;
        break;
      }
      for (std::size_t p = 0; p < model->lip_pairs.size(); ++p) {
        const auto [u, l] = model->lip_pairs[p];
        const double gap = (node(state.x, u) - node(state.x, l)).dot(model->lip_normal[p]);
        lowest_gap = std::min(lowest_gap, gap);
        if (gap < -1e-9) ++lip_crossings;
      }
      for (int i = 0; i < model->num_nodes(); ++i) {
        max_displacement = std::max(max_displacement, (node(state.x, i) - tissue->rest[i]).norm());
        if (!model->has_skull[i]) continue;
        const double h = height_above_bone(*model, state.x, i);
        lowest_height = std::min(lowest_height, h);
        if (h < -1e-9) ++below_bone;
      }
      const double w = wall();
      if (rss_first_minute == 0 && w >= 60) rss_first_minute = peak_rss_mb();
      if (w >= next_report) {
        std::printf(
            "%5.0f s wall: %ld steps, %.1f s simulated, %.1f ms/step, lowest lip gap %.3g mm, "
            "lowest height above bone %.3g mm, since the last line %ld unconverged steps and "
            "largest residual %.3g N, %ld steps redone with the tangent matrix, largest contact "
            "set "
            "%lld, peak RSS %.1f MB\n",
            w, steps, static_cast<double>(steps) * dt, 1e3 * w / static_cast<double>(steps),
            1e3 * lowest_gap, 1e3 * lowest_height, window_unconverged, window_residual,
            window_redos, static_cast<long long>(sim->profile().largest_contact_set),
            peak_rss_mb());
        window_unconverged = 0;
        window_redos = 0;
        window_residual = 0;
        std::fflush(stdout);
        next_report += 30;
      }
    }
    const double rss_end = peak_rss_mb();
    int fast = 0, slow = 0;
    for (const RandomTrack& tr : tracks) {
      fast += tr.fast;
      slow += tr.slow;
    }
    std::printf("soak: %ld steps (%.1f s simulated) in %.1f s wall, %.2f ms/step, %ld blow-ups\n",
                steps, static_cast<double>(steps) * dt, wall(), 1e3 * wall() / std::max(1L, steps),
                blowups);
    std::printf("soak: %d fast and %d slow ramps over %zu channels\n", fast, slow, names.size());
    std::printf(
        "soak: Newton iterations per step at most %d, %ld steps not converged, %ld redone with "
        "the tangent matrix, largest residual %.3g N, largest displacement %.2f mm\n",
        max_iterations, nonconverged, redos, max_residual, 1e3 * max_displacement);
    std::printf("soak: %lld contact vectors dropped to keep the contact cache within %.0f MB\n",
                static_cast<long long>(sim->profile().contact_vectors_dropped),
                options.contact_cache_bytes / (1024.0 * 1024.0));
    std::printf(
        "soak: lowest lip seam gap %.4g mm (%ld crossings), lowest height above bone "
        "%.4g mm (%ld nodes beneath)\n",
        1e3 * lowest_gap, lip_crossings, 1e3 * lowest_height, below_bone);
    const bool rss_ok = rss_first_minute == 0 || rss_end <= 1.05 * rss_first_minute;
    std::printf("soak: peak RSS %.1f MB after the first minute, %.1f MB at the end (%+.2f %%)\n",
                rss_first_minute, rss_end,
                rss_first_minute > 0 ? 100.0 * (rss_end / rss_first_minute - 1) : 0.0);
    failed = failed || lip_crossings > 0 || below_bone > 0 || !rss_ok;
    std::printf("soak: %s\n", failed ? "FAIL" : "ok");
    return failed ? 1 : 0;
  } catch (const Error& e) {
    std::fprintf(stderr, "soak: %s\n", e.what());
    return 1;
  }
}
