#include <cassert>
#include <cmath>
#include <sabiom/physics/muscle_dynamics.hpp>

namespace sabiom {

MuscleForceState step_muscle_force(const MuscleForceState& s, double u, double tau, double t) {
  assert(tau > 0 && t >= 0);
  // f(t) = u + (A + B t) e^(-t/tau), A = f0 - u, B = f0' + A / tau.
  const double A = s.force_n - u;
  const double B = s.rate_n_per_s + A / tau;
  const double e = std::exp(-t / tau);
  MuscleForceState out;
  out.force_n = u + (A + B * t) * e;
  out.rate_n_per_s = (B - (A + B * t) / tau) * e;
  return out;
}

}  // namespace sabiom
