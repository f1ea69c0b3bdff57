// solve_static_ramped (declared in expression.hpp): apart from the expression reader so that the
// reader links without the solver (the fuzz targets build the readers alone).
#include <algorithm>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <vector>

namespace sabiom {

StepStats solve_static_ramped(Simulator& sim, State& state, const Controls& target,
                              int increments) {
  const std::size_t n = target.input_n.size();
  if (state.muscle.size() != n) throw Error("solve_static_ramped: controls do not match the state");
  std::vector<double> from(n);
  for (std::size_t k = 0; k < n; ++k) from[k] = state.muscle[k].force_n;
  StepStats st;
  const int inc = std::max(1, increments);
  for (int s = 1; s <= inc; ++s) {
    Controls c;
    c.input_n.resize(n);
    const double u = static_cast<double>(s) / inc;
    for (std::size_t k = 0; k < n; ++k) c.input_n[k] = from[k] + u * (target.input_n[k] - from[k]);
    st = sim.solve_static(state, c);
  }
  return st;
}

}  // namespace sabiom
