// Dynamics: the integrators on an analytic spring, energy behaviour, volume preservation, skull
// and lip constraints, agreement of the equilibria, stability, determinism and failure reports.
//
// Under SABIOM_SANITIZER_BUILD=1 the runs are shortened and the finest level is skipped;
// SABIOM_LONG_TESTS=1 runs the level-2 stability check for the full second.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

#include "dynamics_util.hpp"
#include "synthetic_tissue.hpp"

namespace sabiom {
namespace {

bool env_flag(const char* name) {
  const char* e = std::getenv(name);
  return e != nullptr && std::string(e) == "1";
}
bool sanitizer_build() { return env_flag("SABIOM_SANITIZER_BUILD"); }
bool long_tests() { return env_flag("SABIOM_LONG_TESTS"); }

Vec3 at(const Eigen::VectorXd& x, int i) { return x.segment<3>(3 * i); }

double max_node_distance(const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
  double d = 0;
  for (int i = 0; 3 * i < a.size(); ++i) d = std::max(d, (at(a, i) - at(b, i)).norm());
  return d;
}

double max_displacement(const Model& m, const Eigen::VectorXd& x) {
  double d = 0;
  for (int i = 0; i < m.num_nodes(); ++i) d = std::max(d, (at(x, i) - m.tissue().rest[i]).norm());
  return d;
}

// The lowest height above the bone of the nodes that have bone beneath them.
double lowest_skull_height(const Model& m, const Eigen::VectorXd& x) {
  double h = std::numeric_limits<double>::infinity();
  for (int i = 0; i < m.num_nodes(); ++i)
    if (m.has_skull[i]) h = std::min(h, height_above_bone(m, x, i));
  return h;
}

// The smallest lip seam gap along the lower-to-upper direction (negative: crossed).
double lowest_lip_gap(const Model& m, const Eigen::VectorXd& x) {
  double g = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const auto [u, l] = m.lip_pairs[k];
    g = std::min(g, (at(x, u) - at(x, l)).dot(m.lip_normal[k]));
  }
  return g;
}

double total_energy(const Model& m, const State& s) {
  return potential_energy(m, s.x) + kinetic_energy(m, s.v);
}

// Adds a Gaussian displacement (sigma per coordinate) to the free nodes.
void perturb(const Model& m, State& s, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, sigma);
  for (int i : m.free_nodes)
    for (int r = 0; r < 3; ++r) s.x[3 * i + r] += g(rng);
}

// The options of the face tests: single-threaded (the force loops gain nothing from threads at
// these sizes and slow down badly on a loaded machine).
DynamicsOptions options(Integrator in, double dt) {
  DynamicsOptions o;
  o.integrator = in;
  o.time_step_s = dt;
  o.threads = 1;
  return o;
}

// Conservative: no damping, no restoration, no contacts.
DynamicsOptions conservative(Integrator in, double dt) {
  DynamicsOptions o = options(in, dt);
  o.volume_form = VolumeForm::Gradient;
  o.mass_damping_per_s = 0;
  o.stiffness_damping_s = 0;
  o.restoration_per_kg = 0;
  o.skull = false;
  o.lip_contact = false;
  return o;
}

std::shared_ptr<Model> make_model(std::shared_ptr<const Tissue> t, std::vector<MuscleLoad> mus,
                                  const DynamicsOptions& o) {
  return std::make_shared<Model>(std::move(t), std::move(mus), o);
}

// A fixed-direction load pressing the free skin vertices within `radius` of `centre` into the
// bone (along -bone_normal), shared in proportion to the nodes' masses.
MuscleLoad press_into_bone(const Tissue& t, int centre, double radius) {
  MuscleLoad mu;
  mu.name = "press";
  mu.toward_point = false;
  double sum = 0;
  for (int v = 0; v < t.n; ++v) {
    const int i = t.node(Surface::Skin, v);
    if (t.fixed[i] || (t.rest[i] - t.rest[centre]).norm() >= radius) continue;
    mu.nodes.push_back(i);
    mu.weights.push_back(t.mass[i]);
    mu.directions.push_back(-t.bone_normal[v]);
    sum += t.mass[i];
  }
  for (double& w : mu.weights) w /= sum;
  return mu;
}

double prism_volume(const Prism& p, const Eigen::VectorXd& x) {
  double v = 0;
  for (const auto& tet : p.tets)
    v += tet_volume(at(x, tet[0]), at(x, tet[1]), at(x, tet[2]), at(x, tet[3]));
  return v;
}

// Runs `steps` steps, turning a SimulationError into a test failure with its message.
template <class PerStep>
::testing::AssertionResult run_steps(Simulator& sim, State& s, const Controls& c, int steps,
                                     PerStep per_step) {
  try {
    for (int k = 0; k < steps; ++k) {
      const StepStats st = sim.step(s, c);
      per_step(st);
    }
  } catch (const SimulationError& e) {
    return ::testing::AssertionFailure() << "SimulationError: " << e.what();
  }
  return ::testing::AssertionSuccess();
}

// ---------------------------------------------------------------------------------------------
// A single mass on a spring (synthetic tissue): x(t) = x0 cos(w t), w = sqrt(c / m).

class SpringOscillator : public ::testing::Test {
 protected:
  static constexpr double kAmplitude = 1e-3;  // initial stretch [m]
  test::SpringTissueSpec spec_;               // 0.1 g on 10 N/m: w = 316 rad/s, T = 20 ms

  double omega() const { return std::sqrt(spec_.stiffness_n_per_m / spec_.skin_mass_kg); }
  int skin() const { return 0; }

  std::shared_ptr<Model> model(Integrator in, double dt) const {
    return make_model(test::spring_tissue(spec_), {}, conservative(in, dt));
  }
  State stretched(const Model& m) const {
    State s = rest_state(m);
    s.x[3 * skin() + 2] += kAmplitude;
    return s;
  }

  struct Track {
    double x_error = 0;   // max |x - x0 cos wt| / x0
    double v_error = 0;   // max |v + x0 w sin wt| / (x0 w)
    double off_axis = 0;  // max |x_perp| [m]
  };
  Track track(Integrator in, double h_omega, double periods) const {
    const double w = omega(), h = h_omega / w;
    auto m = model(in, h);
    Simulator sim(m);
    State s = stretched(*m);
    const int steps = static_cast<int>(std::lround(periods * 2 * std::numbers::pi / h_omega));
    Track tr;
    for (int k = 0; k < steps; ++k) {
      sim.step(s, Controls{});
      const double t = s.time_s;
      const Vec3 p = at(s.x, skin()), v = at(s.v, skin());
      const double z = p.z() - spec_.rest_length_m;
      tr.x_error = std::max(tr.x_error, std::abs(z - kAmplitude * std::cos(w * t)) / kAmplitude);
      tr.v_error = std::max(tr.v_error,
                            std::abs(v.z() + kAmplitude * w * std::sin(w * t)) / (kAmplitude * w));
      tr.off_axis = std::max(tr.off_axis, std::hypot(p.x(), p.y()));
    }
    return tr;
  }
};

TEST_F(SpringOscillator, RK4FollowsTheCosineToOnePpm) {
  const Track tr = track(Integrator::RK4, 0.02, 3);  // 943 steps over 3 periods
  std::cout << "[ measure ] RK4 h*w 0.02: x error " << tr.x_error << ", v error " << tr.v_error
            << "\n";
  EXPECT_LT(tr.x_error, 1e-6);
  EXPECT_LT(tr.v_error, 1e-6);
  EXPECT_EQ(tr.off_axis, 0.0);
}

TEST_F(SpringOscillator, SymplecticEulerFollowsTheCosineToOnePerMille) {
  // Symplectic Euler's x lags by half a step: error ~ h w / 2 of the amplitude.
  const Track tr = track(Integrator::SymplecticEuler, 5e-4, 3);  // 37699 steps
  std::cout << "[ measure ] symplectic Euler h*w 5e-4: x error " << tr.x_error << ", v error "
            << tr.v_error << "\n";
  EXPECT_LT(tr.x_error, 1e-3);
  EXPECT_LT(tr.v_error, 1e-3);
  EXPECT_EQ(tr.off_axis, 0.0);
}

// Symplectic Euler does not gain or lose amplitude over many periods (forward Euler would grow
// by (1 + h^2 w^2)^(n/2)).
TEST_F(SpringOscillator, SymplecticEulerKeepsTheAmplitudeOverManyPeriods) {
  const double hw = 0.05, w = omega();
  auto m = model(Integrator::SymplecticEuler, hw / w);
  Simulator sim(m);
  State s = stretched(*m);
  const int steps = static_cast<int>(std::lround(50 * 2 * std::numbers::pi / hw));  // 50 periods
  double peak_late = 0;
  for (int k = 0; k < steps; ++k) {
    sim.step(s, Controls{});
    if (k > steps - static_cast<int>(2 * std::numbers::pi / hw) - 2)
      peak_late = std::max(peak_late, std::abs(s.x[3 * skin() + 2] - spec_.rest_length_m));
  }
  // The discrete orbit's x amplitude is x0 / cos(theta / 2), theta ~ h w.
  EXPECT_NEAR(peak_late / kAmplitude, 1.0, 2e-3);
}

// The explicit limit is h w = 2; backward Euler at 100 times it stays stable, follows its own
// recurrence exactly (the problem is linear along the spring) and loses energy every step.
TEST_F(SpringOscillator, BackwardEulerIsStableFarBeyondTheExplicitLimit) {
  const double w = omega(), h = 100 * 2 / w;
  DynamicsOptions o = conservative(Integrator::BackwardEuler, h);
  // The forces here are ~1e-2 N: the default tolerance (an absolute force) would accept the
  // warm start x + h v as converged once the mass is near rest. Likewise the step tolerance
  // (0.1 um) against the nanometre motion here: the first iteration's direction comes from the
  // single-precision factor (relative error ~ float rounding x the condition number, here
  // 1 + (h w)^2 = 4e4), which the further iterations correct.
  o.newton_tolerance_n = 1e-12;
  o.newton_step_tolerance_m = 0;
  auto m = make_model(test::spring_tissue(spec_), {}, o);
  Simulator sim(m);
  State s = stretched(*m);
  double u = kAmplitude, v = 0;  // the recurrence
  double e_prev = total_energy(*m, s);
  const double e0 = e_prev;
  for (int k = 0; k < 10; ++k) {
    ASSERT_NO_THROW(sim.step(s, Controls{})) << "step " << k;
    const double u_next = (u + h * v) / (1 + h * h * w * w);
    v = (u_next - u) / h;
    u = u_next;
    EXPECT_NEAR(s.x[3 * skin() + 2] - spec_.rest_length_m, u, 1e-9 * kAmplitude) << "step " << k;
    const double e = total_energy(*m, s);
    if (e_prev > 1e-20 * e0) {  // above the rounding floor
      EXPECT_LT(e, e_prev) << "step " << k;
    }
    e_prev = e;
  }
  EXPECT_LT(e_prev, 1e-6 * e0);
}

// Beyond the explicit limit the explicit integrators blow up; the error keeps the last good state.
TEST_F(SpringOscillator, ExplicitIntegratorsBeyondTheLimitThrowAndKeepTheLastGoodState) {
  for (Integrator in : {Integrator::SymplecticEuler, Integrator::RK4}) {
    auto m = model(in, 100 * 2 / omega());
    Simulator sim(m);
    State s = stretched(*m);
    bool thrown = false;
    for (int k = 0; k < 20 && !thrown; ++k) {
      const State before = s;
      try {
        sim.step(s, Controls{});
      } catch (const SimulationError& e) {
        thrown = true;
        EXPECT_EQ(state_hash(s), state_hash(before)) << to_string(in);
        EXPECT_EQ(e.step, before.step + 1) << to_string(in);
        EXPECT_EQ(e.node, skin()) << to_string(in);
        EXPECT_NE(std::string(e.what()).find("smaller time step"), std::string::npos) << e.what();
      }
    }
    EXPECT_TRUE(thrown) << to_string(in);
    EXPECT_TRUE(s.x.allFinite() && s.v.allFinite()) << to_string(in);
  }
}

// ---------------------------------------------------------------------------------------------
// Energy on the default face (level 0).

// Without damping and restoration symplectic Euler keeps the total energy bounded near its start
// (its error oscillates with O(h)) and does not drift.
TEST(FaceEnergy, SymplecticEulerKeepsTheEnergyBoundedWithoutDrift) {
  // The explicit limit at level 0 is about 2.6e-5 s (the volume term on the lightest lip
  // node); at 2e-5 s a run of this kind blows up after ~1.7e4 steps, so use half of that.
  const double dt = 1e-5;
  const int steps = sanitizer_build() ? 2000 : 10000;
  auto m = make_model(test::face_tissue(0), {}, conservative(Integrator::SymplecticEuler, dt));
  Simulator sim(m);
  State s = rest_state(*m);
  perturb(*m, s, 1e-4, 11);
  const double e0 = total_energy(*m, s);
  ASSERT_GT(e0, 0);
  const int window = steps / 10;
  double lo = e0, hi = e0, first = 0, last = 0;
  ASSERT_TRUE(run_steps(sim, s, Controls{}, steps, [&, k = 0](const StepStats&) mutable {
    const double e = total_energy(*m, s);
    lo = std::min(lo, e);
    hi = std::max(hi, e);
    if (k < window) first += e / window;
    if (k >= steps - window) last += e / window;
    ++k;
  }));
  std::cout << "[ measure ] symplectic Euler dt " << dt << ", " << steps << " steps: energy range "
            << (lo / e0 - 1) * 100 << "% .. " << (hi / e0 - 1) * 100 << "% of " << e0
            << " J; mean of the last tenth vs the first " << (last / first - 1) * 100 << "%\n";
  EXPECT_GT(lo, 0.95 * e0);
  EXPECT_LT(hi, 1.05 * e0);
  EXPECT_LT(std::abs(last - first), 0.02 * e0);
}

// With mass damping backward Euler loses energy at every step.
TEST(FaceEnergy, DampedBackwardEulerLosesEnergyEveryStep) {
  DynamicsOptions o = conservative(Integrator::BackwardEuler, 1e-3);
  o.mass_damping_per_s = 30;
  auto m = make_model(test::face_tissue(0), {}, o);
  Simulator sim(m);
  State s = rest_state(*m);
  perturb(*m, s, 1e-4, 11);
  const double e0 = total_energy(*m, s);
  double prev = e0, worst_ratio = 0;
  const int steps = sanitizer_build() ? 15 : 40;
  ASSERT_TRUE(run_steps(sim, s, Controls{}, steps, [&, k = 0](const StepStats&) mutable {
    const double e = total_energy(*m, s);
    EXPECT_LE(e, prev + 1e-12 * e0) << "step " << k;
    worst_ratio = std::max(worst_ratio, e / prev);
    prev = e;
    ++k;
  }));
  std::cout << "[ measure ] damped backward Euler dt 1e-3: energy " << prev / e0
            << " of its start after " << steps << " steps; largest step ratio " << worst_ratio
            << "\n";
  EXPECT_LT(prev, 0.5 * e0);
}

// ---------------------------------------------------------------------------------------------
// Volume preservation (3): a press on the cheek.

TEST(FaceVolume, FatUnderAPressKeepsItsVolumeOnlyWithTheVolumeTerm) {
  auto t = test::face_tissue(0);
  // Landmark 50 (right cheek). Its level-0 triangles are ~17 mm across, so a 15 mm patch holds
  // only 3 vertices and no whole triangle; 25 mm gives 12 vertices and 12 fat prisms.
  const MuscleLoad press = press_into_bone(*t, 50, 25e-3);
  std::vector<char> loaded(t->num_nodes(), 0);
  for (int q : press.nodes) loaded[q] = 1;
  std::vector<int> under;
  for (int e = 0; e < static_cast<int>(t->prisms.size()); ++e) {
    const Prism& p = t->prisms[e];
    if (p.layer == Layer::Fat && loaded[p.nodes[0]] && loaded[p.nodes[1]] && loaded[p.nodes[2]])
      under.push_back(e);
  }
  ASSERT_GE(under.size(), 6u);
  double rest_volume = 0;
  for (int e : under) rest_volume += prism_volume(t->prisms[e], rest_positions(*t));
  ASSERT_GT(rest_volume, 0);
  double change[2] = {0, 0}, moved[2] = {0, 0};
  for (int on : {1, 0}) {
    DynamicsOptions o = options(Integrator::Static, 1.0 / 60);
    o.volume_fat = on == 1;
    auto m = make_model(t, {press}, o);
    Simulator sim(m);
    State s = rest_state(*m);
    StepStats st;
    ASSERT_NO_THROW(st = sim.solve_static(s, Controls{{1.0}}));
    double v = 0;
    for (int e : under) v += prism_volume(t->prisms[e], s.x);
    change[on] = v / rest_volume - 1;
    moved[on] = max_displacement(*m, s.x);
    std::cout << "[ measure ] 1 N press on " << press.nodes.size() << " nodes, volume_fat " << on
              << ": volume of the " << under.size() << " prisms below " << change[on] * 100
              << "%, largest displacement " << moved[on] * 1e3 << " mm (static: " << st.iterations
              << " iterations, residual " << st.residual_n << " N)\n";
  }
  EXPECT_GT(moved[1], 2e-4);  // the press does move the skin
  EXPECT_LT(std::abs(change[1]), 0.02);
  EXPECT_LT(change[0], 0.0);
  EXPECT_GT(std::abs(change[0]), 3 * std::abs(change[1]));
}

// ---------------------------------------------------------------------------------------------
// Skull non-penetration (4): a strong press into the bone, every integrator.

// Strong enough to press the fascia through the stiff sliding plane onto the bone.
constexpr double kPressN = 20.0;

TEST(FaceSkull, NoNodeEntersTheBoneUnderAStrongPressInAnyIntegrator) {
  auto t = test::face_tissue(0);
  const MuscleLoad press = press_into_bone(*t, 50, 25e-3);
  const double force = kPressN;
  const bool quick = sanitizer_build();
  struct Run {
    Integrator in;
    double dt;
    int steps;
  };
  // Under the sanitizers the explicit runs end at 0.008 s: past their first contact (~0.0036 s)
  // by as long again, the code paths of the contact all taken.
  const Run runs[] = {
      {Integrator::SymplecticEuler, 1e-5, quick ? 800 : 5000},  // 0.05 s
      {Integrator::RK4, 2e-5, quick ? 400 : 2500},              // 0.05 s
      {Integrator::BackwardEuler, 1.0 / 60, quick ? 10 : 30},   // 0.5 s
      {Integrator::Static, 1.0 / 60, 1},
  };
  for (const Run& r : runs) {
    auto m = make_model(t, {press}, options(r.in, r.dt));
    Simulator sim(m);
    State s = rest_state(*m);
    s.muscle[0].force_n = force;  // the full press from the start
    double lowest = lowest_skull_height(*m, s.x);
    int first_contact = -1, worst_contacts = 0;
    std::string first_violation;
    ASSERT_TRUE(run_steps(sim, s, Controls{{force}}, r.steps, [&, k = 0](const StepStats&) mutable {
      int contacts = 0;
      for (int i = 0; i < m->num_nodes(); ++i) {
        if (!m->has_skull[i]) continue;
        const double h = height_above_bone(*m, s.x, i);
        lowest = std::min(lowest, h);
        contacts += h < 1e-6;
        if (h < -1e-9 && first_violation.empty())
          first_violation = "step " + std::to_string(k) + " node " + std::to_string(i) +
                            " height " + std::to_string(h);
      }
      if (contacts > 0 && first_contact < 0) first_contact = k;
      worst_contacts = std::max(worst_contacts, contacts);
      ++k;
    })) << to_string(r.in);
    std::cout << "[ measure ] " << to_string(r.in) << " press: lowest height " << lowest
              << " m, up to " << worst_contacts << " nodes on the bone (first at step "
              << first_contact << "), largest displacement " << max_displacement(*m, s.x) * 1e3
              << " mm\n";
    EXPECT_GE(lowest, -1e-9) << to_string(r.in) << ": first below the bone at " << first_violation;
    EXPECT_GE(first_contact, 0) << to_string(r.in) << ": the press never reached the bone";
  }
}

// With nodes pressed onto the bone both implicit solvers reach the press's equilibrium: the static
// solve converges (its Newton matrix holds the skull stiffness of the nodes within 10 um of the
// bone, the epsilon-active set), and backward Euler's constant-matrix iterations, which keep the
// pressed nodes from moving along the bone normal (an exact low-rank constraint), settle to it
// within 15 s and stay there. Both stalled before (static at 0.05 N, backward Euler at ~0.7-2.8 N
// and moving at 2 cm/s after 2 s), when a node lifted by a micrometre left the set.
// On the homogeneous muscle layer (no sliding plane), where a 5 N press reaches the bone: the
// skull term is under test here; the press through the sliding plane is an open solver question
// (docs/MODEL.md, section 5).
TEST(FaceSkull, ImplicitSolversConvergeWithTheTissueOnTheBone) {
  TissueOptions o;
  o.sliding_plane_young_modulus_pa = -1;
  auto t = std::make_shared<const Tissue>(build_tissue(load_default_face(), o));
  const MuscleLoad press = press_into_bone(*t, 50, 25e-3);
  auto ms = make_model(t, {press}, options(Integrator::Static, 1.0 / 60));
  Simulator ss(ms);
  State xs = rest_state(*ms);
  const StepStats st = ss.solve_static(xs, Controls{{5.0}});
  EXPECT_TRUE(st.converged) << "residual " << st.residual_n << " N";
  EXPECT_GT(max_displacement(*ms, xs.x), 10e-3);  // symplectic Euler's rest: 11.1 mm
  auto mb = make_model(t, {press}, options(Integrator::BackwardEuler, 1.0 / 60));
  Simulator sb(mb);
  State xb = rest_state(*mb);
  int steps = 0, converged_in_a_row = 0;
  double residual = 0;
  // Under the sanitizers the first second on the bone (the code paths; settling takes ~500 steps).
  const int max_steps = sanitizer_build() ? 60 : 900;
  try {
    // 15 s: the settling is the tail of a slow approach to a tolerance, whose step count moves
    // with the solver's rounding.
    for (; steps < max_steps && converged_in_a_row < 10; ++steps) {
      const StepStats s = sb.step(xb, Controls{{5.0}});
      converged_in_a_row = s.converged ? converged_in_a_row + 1 : 0;
      residual = s.residual_n;
    }
  } catch (const SimulationError& e) {
    FAIL() << e.what();
  }
  std::cout << "[ measure ] backward Euler settled after " << steps << " steps (residual "
            << residual << " N), " << max_node_distance(xb.x, xs.x) * 1e6
            << " um from the static solve\n";
  if (sanitizer_build()) return;
  EXPECT_EQ(converged_in_a_row, 10) << "not settled after 15 s: residual " << residual << " N";
  EXPECT_LT(xb.v.lpNorm<Eigen::Infinity>(), 1e-3);
  EXPECT_LT(max_node_distance(xb.x, xs.x), 5e-5);
}

// ---------------------------------------------------------------------------------------------
// Lip contact: the lips pressed against each other do not cross.

// Loads pressing one lip toward the other: its seam copies and their same-lip neighbours, along
// -lip_normal for the upper lip (down) and +lip_normal for the lower lip.
MuscleLoad lip_press(const Model& m, bool upper) {
  const Tissue& t = m.tissue();
  std::vector<Vec3> dir(t.n, Vec3::Zero());
  std::vector<char> seam_other(t.n, 0);
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const int own = upper ? m.lip_pairs[k].first : m.lip_pairs[k].second;
    const int other = upper ? m.lip_pairs[k].second : m.lip_pairs[k].first;
    const Vec3 d = upper ? Vec3(-m.lip_normal[k]) : Vec3(m.lip_normal[k]);
    seam_other[other] = 1;
    dir[own] += d;
    for (int w : t.topology.neighbours[own]) dir[w] += d;
  }
  // Shared vertices (the mouth corners) touch both lips: leave them out.
  std::vector<char> touches_other(t.n, 0);
  for (int v = 0; v < t.n; ++v)
    if (seam_other[v])
      for (int w : t.topology.neighbours[v]) touches_other[w] = 1;
  MuscleLoad mu;
  mu.name = upper ? "press upper lip" : "press lower lip";
  double sum = 0;
  for (int v = 0; v < t.n; ++v) {
    if (dir[v].norm() == 0 || seam_other[v] || touches_other[v] || t.fixed[v]) continue;
    mu.nodes.push_back(v);
    mu.weights.push_back(t.mass[v]);
    mu.directions.push_back(dir[v].normalized());
    sum += t.mass[v];
  }
  for (double& w : mu.weights) w /= sum;
  return mu;
}

TEST(FaceLips, PressedLipsDoNotCrossInTheImplicitAndStaticSolvers) {
  auto t = test::face_tissue(0);
  auto base = make_model(t, {}, {});
  ASSERT_FALSE(base->lip_pairs.empty());
  const MuscleLoad up = lip_press(*base, true), down = lip_press(*base, false);
  ASSERT_GE(up.nodes.size(), base->lip_pairs.size());
  ASSERT_GE(down.nodes.size(), base->lip_pairs.size());
  const double force = 0.5;
  for (Integrator in : {Integrator::BackwardEuler, Integrator::Static}) {
    auto m = make_model(t, {up, down}, options(in, 1.0 / 60));
    Simulator sim(m);
    State s = rest_state(*m);
    s.muscle[0].force_n = s.muscle[1].force_n = force;
    double lowest = lowest_lip_gap(*m, s.x);
    std::string first_violation;
    const int steps = in == Integrator::Static ? 1 : (sanitizer_build() ? 10 : 30);
    ASSERT_TRUE(run_steps(sim, s, Controls{{force, force}}, steps,
                          [&, k = 0](const StepStats&) mutable {
                            for (std::size_t p = 0; p < m->lip_pairs.size(); ++p) {
                              const auto [u, l] = m->lip_pairs[p];
                              const double gap = (at(s.x, u) - at(s.x, l)).dot(m->lip_normal[p]);
                              lowest = std::min(lowest, gap);
                              if (gap < -1e-9 && first_violation.empty())
                                first_violation = "step " + std::to_string(k) + " pair " +
                                                  std::to_string(u) + "-" + std::to_string(l) +
                                                  " gap " + std::to_string(gap);
                            }
                            ++k;
                          }))
        << to_string(in);
    EXPECT_GE(lowest, -1e-9) << to_string(in) << ": the lips crossed at " << first_violation;
    // Without the contact the same loads push the lips through each other.
    DynamicsOptions free_lips = options(in, 1.0 / 60);
    free_lips.lip_contact = false;
    auto mf = make_model(t, {up, down}, free_lips);
    Simulator simf(mf);
    State sf = rest_state(*mf);
    sf.muscle[0].force_n = sf.muscle[1].force_n = force;
    ASSERT_TRUE(run_steps(simf, sf, Controls{{force, force}}, steps, [](const StepStats&) {}));
    std::cout << "[ measure ] " << to_string(in) << " lips pressed together with " << force
              << " N each: lowest seam gap " << lowest * 1e3 << " mm (without contact "
              << lowest_lip_gap(*mf, sf.x) * 1e3 << " mm)\n";
    EXPECT_LT(lowest_lip_gap(*mf, sf.x), -1e-4)
        << to_string(in) << ": the loads do not close the lips";
  }
}

// A contact cache too small for the contact set keeps its bound (vectors beyond it are used once
// and dropped) and moves the face as the default cache does, the steps solved to convergence (a
// step cut short at 4 iterations ends where its directions led it): the memory of a correction
// must not grow with the number of contacts, nor its result depend on the cache.
TEST(FaceContactCache, ACacheSmallerThanTheContactSetKeepsItsBoundAndTheMotion) {
  auto t = test::face_tissue(0);
  auto base = make_model(t, {}, {});
  const MuscleLoad up = lip_press(*base, true), down = lip_press(*base, false);
  const double force = 0.5;
  const int steps = sanitizer_build() ? 6 : 12;
  struct Run {
    State state;
    StageProfile profile;
    double lowest_gap;
  };
  auto run = [&](double cache_vectors) {
    DynamicsOptions o = options(Integrator::BackwardEuler, 1.0 / 60);
    o.constant_max_iterations = 200;
    o.newton_step_tolerance_m = 1e-10;
    if (cache_vectors > 0)
      o.contact_cache_bytes = cache_vectors * 3.0 * sizeof(float) * base->free_nodes.size();
    auto m = make_model(t, {up, down}, o);
    Simulator sim(m);
    State s = rest_state(*m);
    s.muscle[0].force_n = s.muscle[1].force_n = force;
    double lowest = lowest_lip_gap(*m, s.x);
    EXPECT_TRUE(run_steps(sim, s, Controls{{force, force}}, steps, [&](const StepStats&) {
      lowest = std::min(lowest, lowest_lip_gap(*m, s.x));
    }));
    return Run{s, sim.profile(), lowest};
  };
  const Run full = run(0), small = run(4);
  std::cout << "[ measure ] lips pressed, " << steps << " steps: largest contact set "
            << small.profile.largest_contact_set << ", with room for 4 vectors "
            << small.profile.contact_vectors_streamed << " streamed and "
            << small.profile.contact_vectors_dropped
            << " dropped; difference from the default cache "
            << max_node_distance(small.state.x, full.state.x) << " m\n";
  EXPECT_EQ(full.profile.contact_vectors_streamed, 0);
  ASSERT_GT(small.profile.largest_contact_set, 4) << "the press makes too few contacts to test";
  EXPECT_GT(small.profile.contact_vectors_streamed, 0);
  EXPECT_GE(small.lowest_gap, -1e-9) << "the lips crossed with the small cache";
  EXPECT_GT(max_node_distance(full.state.x, rest_state(*base).x), 1e-4)
      << "the press moved nothing";
  EXPECT_LT(max_node_distance(small.state.x, full.state.x), 2e-6);
}

// The bone's constraints are exact: with most of their vectors streamed (a cache for 4 of them),
// no node of a strong press enters the bone, as with the default cache.
TEST(FaceContactCache, StreamedVectorsKeepTheTissueOffTheBone) {
  auto t = test::face_tissue(0);
  const MuscleLoad press = press_into_bone(*t, 50, 25e-3);
  const int steps = sanitizer_build() ? 10 : 30;
  DynamicsOptions o = options(Integrator::BackwardEuler, 1.0 / 60);
  auto base = make_model(t, {press}, o);
  o.contact_cache_bytes = 4 * 3.0 * sizeof(float) * base->free_nodes.size();
  auto m = make_model(t, {press}, o);
  Simulator sim(m);
  State s = rest_state(*m);
  s.muscle[0].force_n = kPressN;
  double lowest = lowest_skull_height(*m, s.x);
  ASSERT_TRUE(run_steps(sim, s, Controls{{kPressN}}, steps, [&](const StepStats&) {
    lowest = std::min(lowest, lowest_skull_height(*m, s.x));
  }));
  std::cout << "[ measure ] press onto the bone, " << steps << " steps, room for 4 vectors: "
            << "largest contact set " << sim.profile().largest_contact_set << ", "
            << sim.profile().contact_vectors_streamed << " streamed; lowest height " << lowest
            << " m\n";
  EXPECT_GT(sim.profile().contact_vectors_streamed, 0);
  EXPECT_GE(lowest, -1e-9);
}

// ---------------------------------------------------------------------------------------------
// Equilibrium: the static solve, backward Euler run to rest and an explicit run to rest agree.

TEST(FaceEquilibrium, StaticBackwardEulerAndSymplecticEulerRestAgree) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  const double force = 0.5;
  // Lip contact off here (ExplicitWithLipContactComesToRest below has it on).
  auto opts = [](Integrator in, double dt) {
    DynamicsOptions o = options(in, dt);
    o.lip_contact = false;
    return o;
  };
  auto ms = make_model(t, {mu}, opts(Integrator::Static, 1.0 / 60));
  Simulator ss(ms);
  State xs = rest_state(*ms);
  StepStats st;
  ASSERT_NO_THROW(st = ss.solve_static(xs, Controls{{force}}));
  EXPECT_TRUE(st.converged) << "static residual " << st.residual_n << " N";
  const double moved = max_displacement(*ms, xs.x);
  EXPECT_GT(moved, 1e-3);

  auto mb = make_model(t, {mu}, opts(Integrator::BackwardEuler, 1.0 / 60));
  Simulator sb(mb);
  State xb = rest_state(*mb);
  const int be_steps = sanitizer_build() ? 60 : 180;  // 1 s or 3 s
  ASSERT_TRUE(run_steps(sb, xb, Controls{{force}}, be_steps, [](const StepStats&) {}));
  const double d_be = max_node_distance(xb.x, xs.x);
  std::cout << "[ measure ] 0.5 N at vertex 61: static moves " << moved * 1e3
            << " mm; backward Euler after " << xb.time_s << " s differs by " << d_be * 1e3
            << " mm (largest speed " << xb.v.lpNorm<Eigen::Infinity>() << " m/s)\n";
  EXPECT_LT(d_be, 5e-5);

  if (sanitizer_build()) return;  // the explicit run takes ~3e4 steps
  // Symplectic Euler below its limit, with the damping that brings the slowest (restoration
  // held) mode near critical; the equilibrium does not depend on the damping.
  DynamicsOptions oe = opts(Integrator::SymplecticEuler, 1.5e-5);
  oe.mass_damping_per_s = 20;
  auto me = make_model(t, {mu}, oe);
  Simulator se(me);
  State xe = rest_state(*me);
  xe.muscle[0].force_n = force;
  ASSERT_TRUE(run_steps(se, xe, Controls{{force}}, 33334, [](const StepStats&) {}));  // 0.5 s
  const double d_se = max_node_distance(xe.x, xs.x), d_be_se = max_node_distance(xe.x, xb.x);
  std::cout << "[ measure ] symplectic Euler after " << xe.time_s << " s differs from static by "
            << d_se * 1e3 << " mm, from backward Euler by " << d_be_se * 1e3
            << " mm (largest speed " << xe.v.lpNorm<Eigen::Infinity>() << " m/s)\n";
  EXPECT_LT(d_se, 5e-5);
  EXPECT_LT(d_be_se, 5e-5);
}

// With lip contact on, symplectic Euler comes to the static equilibrium too (the lip projection
// splits each correction by inverse mass and gives an approaching pair the common, momentum-
// keeping velocity; with equal shares it added energy and the lips never came to rest).
// The lip tie is off here: with it, one deep node (the bone-surface node under seam vertex 468,
// near the right corner, on seven springs) has two equilibria 1.76 mm apart, and the explicit
// run and the static solve settle in different ones (the rest of the face agrees within 0.1 mm).
TEST(FaceEquilibrium, ExplicitWithLipContactComesToRest) {
  if (sanitizer_build()) GTEST_SKIP() << "5e4 explicit steps: Release only";
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  DynamicsOptions os = options(Integrator::Static, 1.0 / 60);
  os.lip_tie_factor = 0;
  auto ms = make_model(t, {mu}, os);
  Simulator ss(ms);
  State xs = rest_state(*ms);
  ASSERT_NO_THROW(ss.solve_static(xs, Controls{{0.5}}));
  DynamicsOptions o = options(Integrator::SymplecticEuler, 1e-5);
  o.mass_damping_per_s = 20;
  o.lip_tie_factor = 0;
  auto m = make_model(t, {mu}, o);
  Simulator sim(m);
  State s = rest_state(*m);
  s.muscle[0].force_n = 0.5;
  ASSERT_TRUE(run_steps(sim, s, Controls{{0.5}}, 50000, [](const StepStats&) {}));  // 0.5 s
  EXPECT_LT(kinetic_energy(*m, s.v), 1e-7);
  EXPECT_LT(s.v.lpNorm<Eigen::Infinity>(), 0.02);
  EXPECT_LT(max_node_distance(s.x, xs.x), 5e-5);
}

// ---------------------------------------------------------------------------------------------
// Stability: backward Euler under a strong load at each level.

void expect_stable_under_strong_load(int level, int steps, bool sudden) {
  auto t = test::face_tissue(level);
  MuscleLoad right = test::patch_muscle(*t, 61, 6e-3, true);
  MuscleLoad left = test::patch_muscle(*t, 291, 6e-3, true);
  left.name = "test left";
  left.point = t->rest[t->node(Surface::Bone, 352)];  // the left cheekbone (mirror of 123)
  auto m = make_model(t, {right, left}, options(Integrator::BackwardEuler, 1.0 / 60));
  Simulator sim(m);
  State s = rest_state(*m);
  if (sudden) s.muscle[0].force_n = s.muscle[1].force_n = 3.0;
  int converged = 0, iterations = 0;
  ASSERT_TRUE(run_steps(sim, s, Controls{{3.0, 3.0}}, steps, [&](const StepStats& st) {
    converged += st.converged;
    iterations += st.iterations;
  }));
  const double moved = max_displacement(*m, s.x);
  std::cout << "[ measure ] level " << level << ", 2 x 3 N for " << s.time_s
            << " s: largest displacement " << moved * 1e3 << " mm; " << converged << " of " << steps
            << " steps converged, " << iterations << " Newton iterations\n";
  EXPECT_TRUE(s.x.allFinite());
  EXPECT_TRUE(s.v.allFinite());
  EXPECT_GT(moved, 1e-3);
  EXPECT_LT(moved, 0.03);
}

TEST(FaceStability, BackwardEulerStrongLoadLevel0) {
  expect_stable_under_strong_load(0, 60, false);
}

TEST(FaceStability, BackwardEulerStrongLoadLevel1) {
  expect_stable_under_strong_load(1, sanitizer_build() ? 10 : 60, false);
}

// Level 2 takes ~3 s per step (Newton hits its iteration limit), so by default it runs two steps
// with the full force applied at once; SABIOM_LONG_TESTS=1 runs the ramped second.
TEST(FaceStability, BackwardEulerStrongLoadLevel2) {
  if (sanitizer_build()) GTEST_SKIP() << "level 2 is skipped in sanitizer builds";
  if (long_tests()) {
    expect_stable_under_strong_load(2, 60, false);
  } else {
    expect_stable_under_strong_load(2, 2, true);
  }
}

// ---------------------------------------------------------------------------------------------
// Determinism: bit-identical states across runs and thread counts.

TEST(FaceDeterminism, BackwardEulerIsBitIdenticalAcrossRunsAndThreadCounts) {
  auto t = test::face_tissue(1);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  const int steps = sanitizer_build() ? 5 : 20;
  auto run = [&](int threads, bool prepare = false) {
    DynamicsOptions o = options(Integrator::BackwardEuler, 1.0 / 60);
    o.threads = threads;
    auto m = make_model(t, {mu}, o);
    Simulator sim(m);
    if (prepare) sim.prepare();  // the factorisation before the first step, not in it
    State s = rest_state(*m);
    std::vector<std::uint64_t> hashes;
    for (int k = 0; k < steps; ++k) {
      sim.step(s, Controls{{0.5}});
      hashes.push_back(state_hash(s));
    }
    return hashes;
  };
  const auto a = run(1), b = run(1), c = run(2), d = run(1, true);
  ASSERT_EQ(a.size(), static_cast<std::size_t>(steps));
  {
    auto m = make_model(t, {mu}, options(Integrator::BackwardEuler, 1.0 / 60));
    EXPECT_NE(a.back(), state_hash(rest_state(*m)));
  }
  for (int k = 0; k < steps; ++k) {
    EXPECT_EQ(a[k], b[k]) << "two runs differ at step " << k + 1;
    EXPECT_EQ(a[k], c[k]) << "1 and 2 threads differ at step " << k + 1;
    EXPECT_EQ(a[k], d[k]) << "with Simulator::prepare the run differs at step " << k + 1;
  }
}

// ---------------------------------------------------------------------------------------------
// Precision of the constant matrix's back-substitutions.

namespace {
struct PrecisionRun {
  State state;
  StageProfile profile;
};
PrecisionRun run_precision(const std::shared_ptr<const Tissue>& t, const MuscleLoad& mu,
                           DynamicsOptions o, SolvePrecision p, int steps, double input_n) {
  o.solve_precision = p;
  auto m = make_model(t, {mu}, o);
  Simulator sim(m);
  State s = rest_state(*m);
  for (int k = 0; k < steps; ++k) sim.step(s, Controls{{input_n}});
  return {s, sim.profile()};
}
double largest_difference_m(const State& a, const State& b) {
  double d = 0;
  for (Eigen::Index i = 0; i < a.x.size() / 3; ++i)
    d = std::max(d, (a.x.segment<3>(3 * i) - b.x.segment<3>(3 * i)).norm());
  return d;
}
}  // namespace

// Converged steps reach the same motion whether the directions come from the single- or the
// double-precision factor: the float direction is only the preconditioner of the iteration.
TEST(FaceSolvePrecision, SingleAndDoubleDirectionsReachTheSameConvergedMotion) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  DynamicsOptions o = options(Integrator::BackwardEuler, 1.0 / 60);
  o.constant_max_iterations = 200;
  o.newton_step_tolerance_m = 1e-10;
  const int steps = 10;
  const PrecisionRun a = run_precision(t, mu, o, SolvePrecision::Single, steps, 0.5);
  const PrecisionRun b = run_precision(t, mu, o, SolvePrecision::Double, steps, 0.5);
  EXPECT_EQ(b.profile.double_fallbacks, 0);
  const auto m = make_model(t, {mu}, o);
  EXPECT_GT(largest_difference_m(a.state, rest_state(*m)), 1e-4) << "the load moved nothing";
  EXPECT_LT(largest_difference_m(a.state, b.state), 1e-6);
}

// A constant-matrix step that ends above DynamicsOptions::tangent_fallback_residual_n is solved
// again with the tangent matrix: with the threshold at nothing, every step is, and the motion is
// the one the tangent matrix gives throughout; at the default threshold a moderate load needs none.
TEST(FaceTangentRedo, StepsLeftFarFromEquilibriumAreSolvedAgainWithTheTangentMatrix) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  const DynamicsOptions o = options(Integrator::BackwardEuler, 1.0 / 60);
  const int steps = 6;
  struct Run {
    State state;
    StageProfile profile;
    int redone = 0, converged = 0;
  };
  auto run = [&](const DynamicsOptions& d) {
    auto m = make_model(t, {mu}, d);
    Simulator sim(m);
    Run r{rest_state(*m), {}};
    for (int k = 0; k < steps; ++k) {
      const StepStats st = sim.step(r.state, Controls{{0.5}});
      r.redone += st.tangent_redo;
      r.converged += st.converged;
    }
    r.profile = sim.profile();
    return r;
  };
  DynamicsOptions always = o;
  always.tangent_fallback_residual_n = 1e-12;
  DynamicsOptions tangent = o;
  tangent.system_matrix = SystemMatrix::Tangent;
  const Run plain = run(o), redone = run(always), reference = run(tangent);
  EXPECT_EQ(plain.redone, 0);
  EXPECT_EQ(plain.profile.tangent_redos, 0);
  EXPECT_EQ(redone.redone, steps);
  EXPECT_EQ(redone.profile.tangent_redos, steps);
  EXPECT_EQ(redone.converged, steps) << "the tangent solves converge";
  EXPECT_EQ(reference.profile.tangent_redos, 0) << "only the constant matrix is redone";
  const auto m = make_model(t, {mu}, o);
  EXPECT_GT(largest_difference_m(redone.state, rest_state(*m)), 1e-4) << "the load moved nothing";
  const double d = largest_difference_m(redone.state, reference.state);
  std::cout << "[ measure ] redone against tangent throughout: " << d * 1e3 << " mm\n";
  EXPECT_LT(d, 1e-6);
}

// ---------------------------------------------------------------------------------------------
// Failures: non-finite state and input.

TEST(FaceFailures, NonFinitePositionThrowsNamingStepTimeNodeAndRemedy) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  const int bad = t->node(Surface::Skin, 300);
  ASSERT_FALSE(t->fixed[bad]);
  for (Integrator in : {Integrator::SymplecticEuler, Integrator::RK4, Integrator::BackwardEuler,
                        Integrator::Static}) {
    const bool explicit_ = in == Integrator::SymplecticEuler || in == Integrator::RK4;
    auto m = make_model(t, {mu}, options(in, explicit_ ? 1e-5 : 1.0 / 60));
    Simulator sim(m);
    State s = rest_state(*m);
    sim.step(s, Controls{{0.2}});
    sim.step(s, Controls{{0.2}});
    s.x[3 * bad + 1] = std::numeric_limits<double>::quiet_NaN();
    const State before = s;
    try {
      sim.step(s, Controls{{0.2}});
      ADD_FAILURE() << to_string(in) << ": no SimulationError for a NaN position";
    } catch (const SimulationError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.step, before.step + 1) << msg;
      EXPECT_NEAR(e.time_s, before.time_s + m->options().time_step_s, 1e-12) << msg;
      EXPECT_GE(e.node, 0) << msg;
      EXPECT_LT(e.node, m->num_nodes()) << msg;
      EXPECT_NE(msg.find("step " + std::to_string(e.step)), std::string::npos) << msg;
      EXPECT_NE(msg.find("t = "), std::string::npos) << msg;
      EXPECT_NE(msg.find("node " + std::to_string(e.node)), std::string::npos) << msg;
      EXPECT_NE(msg.find("non-finite"), std::string::npos) << msg;
      auto has = [&](const char* w) { return msg.find(w) != std::string::npos; };
      EXPECT_TRUE(has("smaller time step") || has("implicit") || has("backward-euler")) << msg;
    }
    EXPECT_EQ(state_hash(s), state_hash(before)) << to_string(in) << ": the state changed";
    EXPECT_EQ(s.step, before.step);
  }
}

// The state and activations of a soak step written by `sabiom_soak --save-blowup` (bench/soak.cpp,
// write_soak_state: "SABSOAK1", then int64 counts and raw doubles).
struct SoakState {
  State state;
  std::vector<double> activations;
};
SoakState read_soak_state(const std::string& path, const Model& m) {
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  char magic[8] = {};
  in.read(magic, 8);
  EXPECT_EQ(std::string(magic, 8), "SABSOAK1") << path;
  auto count = [&] {
    std::int64_t n = 0;
    in.read(reinterpret_cast<char*>(&n), sizeof n);
    return static_cast<std::size_t>(n);
  };
  auto doubles = [&](double* d, std::size_t n) {
    in.read(reinterpret_cast<char*>(d), static_cast<std::streamsize>(n * sizeof(double)));
  };
  SoakState r;
  const std::size_t n = count();
  EXPECT_EQ(n, static_cast<std::size_t>(3 * m.num_nodes())) << path << ": another tissue's state";
  r.state.x.resize(static_cast<Eigen::Index>(n));
  r.state.v.resize(static_cast<Eigen::Index>(n));
  doubles(r.state.x.data(), n);
  doubles(r.state.v.data(), n);
  r.state.muscle.resize(count());
  for (MuscleForceState& mu : r.state.muscle) {
    doubles(&mu.force_n, 1);
    doubles(&mu.rate_n_per_s, 1);
  }
  doubles(&r.state.time_s, 1);
  r.state.step = static_cast<std::int64_t>(count());
  r.activations.resize(count());
  doubles(r.activations.data(), r.activations.size());
  EXPECT_TRUE(in) << path << ": truncated";
  return r;
}

// The soak's step 851 of seed 1 (level 1, every muscle, the jaw at 0.88): after a run of
// unconverged constant-matrix steps a deep upper-lip node slides 24 mm along the teeth at 2 m/s,
// and the constant-matrix step carries it 58 mm from rest, a blow-up. Redone with the tangent
// matrix the step comes back within a few mm, so a constant step that fails the blow-up checks is
// redone before it is reported. (The state: `sabiom_soak --seed 1 --steps 852 --save-blowup F`.)
TEST(FaceFailures, AConstantStepThatFailsTheChecksIsRedoneWithTheTangentMatrix) {
  if (test::sanitizer_build()) GTEST_SKIP() << "level 1 tangent solves are slow under sanitizers";
  const test::FaceRig f = test::face_rig(1);
  const SoakState saved = read_soak_state(
      std::string(SABIOM_SOURCE_DIR) + "/tests/data/soak/seed1_step850.state", *f.model);
  ASSERT_FALSE(HasFailure());
  ASSERT_EQ(saved.activations.size(), f.rig.names().size());
  const Controls controls = make_controls(f.rig, saved.activations);
  DynamicsOptions no_redo = f.model->options();
  no_redo.tangent_fallback_residual_n = 0;
  {
    Simulator sim(std::make_shared<Model>(f.tissue, f.rig.loads(), no_redo, f.rig.teeth));
    State s = saved.state;
    EXPECT_THROW(sim.step(s, controls), SimulationError) << "the saved step no longer blows up";
  }
  Simulator sim(f.model);
  State s = saved.state;
  const StepStats st = sim.step(s, controls);
  EXPECT_TRUE(st.tangent_redo);
  double worst = 0;
  for (int i = 0; i < f.model->num_nodes(); ++i)
    worst = std::max(worst, (Vec3(s.x.segment<3>(3 * i)) - rest_anchor(*f.model, s.x, i)).norm());
  std::printf("    step %lld redone with the tangent matrix: largest distance from rest %.1f mm\n",
              static_cast<long long>(s.step), 1e3 * worst);
  EXPECT_LT(worst, f.model->options().max_displacement_m);
}

TEST(FaceFailures, NonFiniteMuscleInputIsRejectedAndKeepsTheState) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  for (Integrator in : {Integrator::SymplecticEuler, Integrator::RK4, Integrator::BackwardEuler,
                        Integrator::Static}) {
    auto m = make_model(t, {mu}, options(in, 1e-5));
    Simulator sim(m);
    State s = rest_state(*m);
    sim.step(s, Controls{{0.2}});
    const std::uint64_t before = state_hash(s);
    for (double bad :
         {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
      try {
        sim.step(s, Controls{{bad}});
        ADD_FAILURE() << to_string(in) << ": no error for input " << bad;
      } catch (const Error& e) {
        EXPECT_NE(std::string(e.what()).find(mu.name), std::string::npos) << e.what();
      }
      EXPECT_EQ(state_hash(s), before) << to_string(in);
    }
    // A wrong number of inputs is an error too.
    EXPECT_THROW(sim.step(s, Controls{{0.2, 0.2}}), Error);
    EXPECT_EQ(state_hash(s), before) << to_string(in);
  }
}

// Known bug (reported): solve_static does not check its inputs for NaN as step() does; it
// returns a state with a NaN muscle force and no error.
TEST(FaceFailures, SolveStaticRejectsNonFiniteMuscleInput) {
  auto t = test::face_tissue(0);
  const MuscleLoad mu = test::patch_muscle(*t, 61, 6e-3, true);
  auto m = make_model(t, {mu}, options(Integrator::Static, 1.0 / 60));
  Simulator sim(m);
  State s = rest_state(*m);
  const std::uint64_t before = state_hash(s);
  EXPECT_THROW(sim.solve_static(s, Controls{{std::numeric_limits<double>::quiet_NaN()}}), Error);
  EXPECT_EQ(state_hash(s), before);
}

}  // namespace
}  // namespace sabiom
