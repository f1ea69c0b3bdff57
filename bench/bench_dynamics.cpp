// Google Benchmark: force evaluation and one step of each integrator at subdivision levels 0-3.
//   build/bench/sabiom_bench --benchmark_filter=... (figures in docs/BENCHMARKS.md)
#include <benchmark/benchmark.h>

#include <map>
#include <memory>
#include <sabiom/io/face_io.hpp>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/tissue/face.hpp>

namespace {

using namespace sabiom;

std::shared_ptr<const Tissue> tissue(int level) {
  static std::map<int, std::shared_ptr<const Tissue>> cache;
  auto& t = cache[level];
  if (!t) {
    TissueOptions o;
    o.subdivision_level = level;
    t = std::make_shared<Tissue>(build_tissue(load_default_face(), o));
  }
  return t;
}

// A zygomaticus-like load: skin and fascia nodes within 8 mm of the right mouth corner, pulled
// toward the bone below the cheekbone, mass-weighted.
MuscleLoad corner_muscle(const Tissue& t) {
  MuscleLoad mu;
  mu.name = "corner";
  mu.toward_point = true;
  mu.point = t.rest[t.node(Surface::Bone, 123)];
  double sum = 0;
  for (int s = 0; s < 2; ++s) {
    for (int v = 0; v < t.n; ++v) {
      const int i = t.node(static_cast<Surface>(s), v);
      const double d = (t.rest[i] - t.rest[61]).norm();
      if (d < 8e-3 && !t.fixed[i]) {
        mu.nodes.push_back(i);
        mu.weights.push_back((1 - d / 8e-3) * t.mass[i]);
        sum += mu.weights.back();
      }
    }
  }
  for (double& w : mu.weights) w /= sum;
  return mu;
}

void BM_Forces(benchmark::State& st) {
  const auto t = tissue(static_cast<int>(st.range(0)));
  Model m(t, {corner_muscle(*t)});
  State s = rest_state(m);
  Eigen::VectorXd f(s.x.size());
  for (auto _ : st) {
    f.setZero();
    ForceOutput out{&f, nullptr, nullptr, false};
    add_tissue_forces(m, s.x, out);
    add_muscle_forces(m, s.x, {1.0}, out);
    benchmark::DoNotOptimize(f.data());
  }
  st.counters["nodes"] = m.num_nodes();
  st.counters["springs"] = static_cast<double>(t->springs.size());
}
BENCHMARK(BM_Forces)->DenseRange(0, 3)->Unit(benchmark::kMicrosecond);

// One force term with its energy, as backward Euler's residual evaluates it: BM_ForceTerm/L/T/P,
// level L, term T (0 springs, 1 volume, 2 restoration, 3 lip tie, 4 lip bending, 5 the muscle,
// 6 lip contact, 7 damping), P threads of the force loops.
void BM_ForceTerm(benchmark::State& st) {
  const auto t = tissue(static_cast<int>(st.range(0)));
  DynamicsOptions o;
  o.threads = static_cast<int>(st.range(2));
  Model m(t, {corner_muscle(*t)}, o);
  State s = rest_state(m);
  Eigen::VectorXd f(s.x.size()), v = Eigen::VectorXd::Constant(s.x.size(), 1e-3);
  double e = 0;
  const int term = static_cast<int>(st.range(1));
  for (auto _ : st) {
    f.setZero();
    ForceOutput out{&f, &e, nullptr, false};
    switch (term) {
      case 0:
        add_spring_forces(m, s.x, out);
        break;
      case 1:
        add_volume_forces(m, s.x, out);
        break;
      case 2:
        add_restoration_forces(m, s.x, out);
        break;
      case 3:
        add_lip_tie_forces(m, s.x, out);
        break;
      case 4:
        add_lip_bending_forces(m, s.x, out);
        break;
      case 5:
        add_muscle_forces(m, s.x, {1.0}, out);
        break;
      case 6:
        add_lip_contact_forces(m, s.x, out);
        break;
      default:
        add_damping_forces(m, s.x, v, out);
        break;
    }
    benchmark::DoNotOptimize(f.data());
  }
}
BENCHMARK(BM_ForceTerm)
    ->ArgsProduct({{1, 2}, {0, 1, 2, 3, 4, 5, 6, 7}, {1, 2}})
    ->Unit(benchmark::kMicrosecond);

void BM_Step(benchmark::State& st) {
  const auto t = tissue(static_cast<int>(st.range(0)));
  DynamicsOptions o;
  o.integrator = static_cast<Integrator>(st.range(1));
  const std::vector<MuscleLoad> loads{corner_muscle(*t)};
  if (o.integrator == Integrator::SymplecticEuler || o.integrator == Integrator::RK4) {
    // The command line's stable step (RK4: twice it), not a fixed one: a stiffer term (the lip
    // bending) lowers the stable step, and a fixed step beyond it blows up.
    o.time_step_s =
        explicit_time_step(Model(t, loads, o)) * (o.integrator == Integrator::RK4 ? 2.0 : 1.0);
  }
  auto m = std::make_shared<Model>(t, loads, o);
  Simulator sim(m);
  State s = rest_state(*m);
  const Controls c{{1.0}};
  sim.prepare();   // backward Euler: the constant matrix's factorisation
  sim.step(s, c);  // (and a first step, outside the timing)
  sim.reset_profile();
  for (auto _ : st) {
    if (o.integrator == Integrator::Static) {
      st.PauseTiming();
      s = rest_state(*m);
      st.ResumeTiming();
    }
    sim.step(s, c);
  }
  st.counters["nodes"] = m->num_nodes();
  st.counters["dt_us"] = o.time_step_s * 1e6;
  const StageProfile& p = sim.profile();
  st.counters["iters/step"] =
      static_cast<double>(p.newton_iterations) / static_cast<double>(p.steps);
  // Per back-substitution and per force evaluation [ms] (the timed steps' stage profile).
  if (p.back_substitutions > 0)
    st.counters["solve_ms"] = 1e3 * p.solve_s / static_cast<double>(p.back_substitutions);
  if (p.force_evaluations > 0)
    st.counters["forces_ms"] = 1e3 * p.forces_s / static_cast<double>(p.force_evaluations);
}
// (level, integrator): explicit ones at their stable step, backward Euler at 1/60 s, static per
// solve.
BENCHMARK(BM_Step)->ArgsProduct({{0, 1}, {0, 1, 2}})->Unit(benchmark::kMillisecond);
// The finer levels with a fixed count, so that a full run ends in minutes.
BENCHMARK(BM_Step)->ArgsProduct({{2, 3}, {0, 1, 2}})->Unit(benchmark::kMillisecond)->Iterations(10);
BENCHMARK(BM_Step)->ArgsProduct({{0, 1}, {3}})->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_Step)->ArgsProduct({{2, 3}, {3}})->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

BENCHMARK_MAIN();
