// Muscle force dynamics, equation (6): tau^2 f'' + 2 tau f' + f = u, stepped with its exact
// solution for piecewise-constant input.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <sabiom/physics/muscle_dynamics.hpp>
#include <sabiom/physics/simulator.hpp>
#include <vector>

#include "synthetic_tissue.hpp"

namespace sabiom {
namespace {

// The closed form of (6) from (f0, f0') under constant u.
MuscleForceState exact(const MuscleForceState& s0, double u, double tau, double t) {
  const double A = s0.force_n - u;
  const double B = s0.rate_n_per_s + A / tau;
  const double e = std::exp(-t / tau);
  return {u + (A + B * t) * e, (B - (A + B * t) / tau) * e};
}

struct Case {
  MuscleForceState s0;
  double u, tau;
};

// Starting states and inputs: from rest, relaxing, with a rate, negative, large.
std::vector<Case> cases() {
  return {
      {{0.0, 0.0}, 1.0, 0.026},    {{0.0, 0.0}, 2.5, 0.01},  {{1.5, 0.0}, 0.0, 0.026},
      {{0.3, 40.0}, 1.0, 0.026},   {{2.0, -80.0}, 0.5, 0.1}, {{-1.0, 5.0}, -3.0, 0.05},
      {{0.0, 0.0}, 1000.0, 0.026},
  };
}

const std::vector<double> kSteps = {1e-4, 1e-3, 0.01, 0.026, 0.1, 0.5};

// Tolerance: 1e-9 of the case's force scale (forces of order 1 N get 1e-9 N).
double scale_of(const Case& c) {
  return std::max(
      {1.0, std::abs(c.u), std::abs(c.s0.force_n), std::abs(c.s0.rate_n_per_s) * c.tau});
}

TEST(MuscleDynamics, OneStepMatchesTheClosedFormAndItsDerivative) {
  for (const Case& c : cases()) {
    const double tol = 1e-9 * scale_of(c);
    for (double dt : kSteps) {
      const MuscleForceState got = step_muscle_force(c.s0, c.u, c.tau, dt);
      const MuscleForceState want = exact(c.s0, c.u, c.tau, dt);
      EXPECT_NEAR(got.force_n, want.force_n, tol)
          << "u " << c.u << " tau " << c.tau << " dt " << dt;
      EXPECT_NEAR(got.rate_n_per_s * c.tau, want.rate_n_per_s * c.tau, tol)
          << "u " << c.u << " tau " << c.tau << " dt " << dt;
    }
  }
}

TEST(MuscleDynamics, ZeroStepKeepsTheState) {
  const MuscleForceState s0{0.7, -3.0};
  const MuscleForceState s = step_muscle_force(s0, 2.0, 0.026, 0.0);
  EXPECT_DOUBLE_EQ(s.force_n, s0.force_n);
  EXPECT_DOUBLE_EQ(s.rate_n_per_s, s0.rate_n_per_s);
}

// Exact at any step size: many small steps land where one big step does (and on the closed
// form), so the result does not depend on the simulator's time step.
TEST(MuscleDynamics, ManySmallStepsEqualOneBigStep) {
  for (const Case& c : cases()) {
    const double tol = 1e-9 * scale_of(c);
    for (double total : {0.05, 0.2, 0.5}) {
      for (int parts : {2, 10, 1000}) {
        MuscleForceState s = c.s0;
        for (int k = 0; k < parts; ++k) s = step_muscle_force(s, c.u, c.tau, total / parts);
        const MuscleForceState big = step_muscle_force(c.s0, c.u, c.tau, total);
        const MuscleForceState want = exact(c.s0, c.u, c.tau, total);
        EXPECT_NEAR(s.force_n, big.force_n, tol) << "total " << total << " parts " << parts;
        EXPECT_NEAR(s.force_n, want.force_n, tol) << "total " << total << " parts " << parts;
        EXPECT_NEAR(s.rate_n_per_s * c.tau, want.rate_n_per_s * c.tau, tol)
            << "total " << total << " parts " << parts;
      }
    }
  }
}

// Piecewise-constant input: stepping across the switch at any step size matches the closed
// form restarted at the switch.
TEST(MuscleDynamics, PiecewiseConstantInputIsExactAcrossTheSwitch) {
  const double tau = 0.026, t_switch = 0.06, t_end = 0.2;
  const MuscleForceState at_switch = exact({0, 0}, 2.0, tau, t_switch);
  const MuscleForceState want = exact(at_switch, 0.5, tau, t_end - t_switch);
  for (int per_segment : {1, 3, 600}) {
    MuscleForceState s{0, 0};
    for (int k = 0; k < per_segment; ++k)
      s = step_muscle_force(s, 2.0, tau, t_switch / per_segment);
    for (int k = 0; k < per_segment; ++k)
      s = step_muscle_force(s, 0.5, tau, (t_end - t_switch) / per_segment);
    EXPECT_NEAR(s.force_n, want.force_n, 1e-9) << per_segment;
    EXPECT_NEAR(s.rate_n_per_s * tau, want.rate_n_per_s * tau, 1e-9) << per_segment;
  }
}

// Critically damped: a step of the input from rest rises monotonically to it without
// overshoot, and relaxing from a held force to zero never undershoots.
TEST(MuscleDynamics, CriticallyDampedStepHasNoOvershoot) {
  const double tau = 0.026, dt = 1e-4;
  for (double u : {1.0, -2.0, 250.0}) {
    MuscleForceState s{0, 0};
    double prev = 0;
    for (int k = 0; k < 20000; ++k) {  // 2 s, ~77 tau
      s = step_muscle_force(s, u, tau, dt);
      ASSERT_LE(std::abs(s.force_n), std::abs(u) * (1 + 1e-12)) << "u " << u << " step " << k;
      ASSERT_GE(std::abs(s.force_n), std::abs(prev) * (1 - 1e-12)) << "u " << u << " step " << k;
      ASSERT_GE(s.rate_n_per_s * u, -1e-12 * u * u) << "u " << u << " step " << k;
      prev = s.force_n;
    }
    EXPECT_NEAR(s.force_n, u, 1e-9 * std::abs(u));
    // Half-rise time of a critically damped response: 1.678 tau.
    const double half = step_muscle_force({0, 0}, u, tau, 1.6783469900166603 * tau).force_n;
    EXPECT_NEAR(half, 0.5 * u, 1e-9 * std::abs(u));
  }
  MuscleForceState s{1.5, 0};
  for (int k = 0; k < 20000; ++k) {
    s = step_muscle_force(s, 0.0, tau, dt);
    ASSERT_GE(s.force_n, 0.0) << "step " << k;
  }
}

// The stepped solution satisfies the ODE: central differences of the sampled force.
TEST(MuscleDynamics, SteppedSolutionSatisfiesTheOde) {
  const double d = 1e-4;  // sampling step [s]
  for (const Case& c : cases()) {
    std::vector<MuscleForceState> f(3001);
    f[0] = c.s0;
    for (std::size_t k = 1; k < f.size(); ++k) f[k] = step_muscle_force(f[k - 1], c.u, c.tau, d);
    const double scale = scale_of(c);
    double worst_ode = 0, worst_rate = 0;
    for (std::size_t k = 1; k + 1 < f.size(); ++k) {
      const double fp = (f[k + 1].force_n - f[k - 1].force_n) / (2 * d);
      const double fpp = (f[k + 1].force_n - 2 * f[k].force_n + f[k - 1].force_n) / (d * d);
      worst_ode = std::max(
          worst_ode, std::abs(c.tau * c.tau * fpp + 2 * c.tau * fp + f[k].force_n - c.u) / scale);
      worst_rate = std::max(worst_rate, std::abs(fp - f[k].rate_n_per_s) * c.tau / scale);
    }
    // Central differences are second order: their error is a few (d / tau)^2 of the scale.
    const double tol = 5 * (d / c.tau) * (d / c.tau);
    EXPECT_LT(worst_ode, tol) << "u " << c.u << " tau " << c.tau;
    EXPECT_LT(worst_rate, tol) << "u " << c.u << " tau " << c.tau;
  }
}

// The simulator advances each muscle's force state with (6): after any number of steps of any
// size, the state holds the closed form at the state's time.
TEST(MuscleDynamics, SimulatorStepsTheForceStateExactly) {
  auto tissue = test::spring_tissue();
  MuscleLoad mu;
  mu.name = "lift";
  mu.nodes = {tissue->node(Surface::Skin, 0)};
  mu.weights = {1.0};
  mu.directions = {Vec3::UnitX()};
  mu.tau_s = 0.02;
  for (Integrator in : {Integrator::SymplecticEuler, Integrator::RK4, Integrator::BackwardEuler}) {
    for (double dt : {1e-4, 1e-3}) {
      DynamicsOptions o;
      o.integrator = in;
      o.time_step_s = dt;
      o.skull = false;
      auto m = std::make_shared<Model>(tissue, std::vector<MuscleLoad>{mu}, o);
      Simulator sim(m);
      State s = rest_state(*m);
      const int steps = static_cast<int>(std::lround(0.03 / dt));
      for (int k = 0; k < steps; ++k) sim.step(s, Controls{{1e-3}});
      const MuscleForceState want = exact({0, 0}, 1e-3, mu.tau_s, s.time_s);
      EXPECT_NEAR(s.muscle[0].force_n, want.force_n, 1e-12) << to_string(in) << " dt " << dt;
      EXPECT_NEAR(s.muscle[0].rate_n_per_s, want.rate_n_per_s, 1e-9) << to_string(in) << " " << dt;
    }
  }
}

}  // namespace
}  // namespace sabiom
