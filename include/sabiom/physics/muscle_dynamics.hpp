// Muscle force dynamics, equation (6) of docs/MODEL.md (Lucero & Munhall 1999):
//   tau^2 f'' + 2 tau f' + f = u
// a critically damped response of the muscle force f to the input force u. Stepped with its
// exact solution for piecewise-constant input, so it is exact at any step size.
#pragma once

namespace sabiom {

struct MuscleForceState {
  double force_n = 0;       // f [N]
  double rate_n_per_s = 0;  // f' [N/s]
};

// Advances (f, f') by dt [s] under constant input u [N] with time constant tau [s] > 0.
[[nodiscard]] MuscleForceState step_muscle_force(const MuscleForceState& s, double input_n,
                                                 double tau_s, double dt_s);

}  // namespace sabiom
