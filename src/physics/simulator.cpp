#include <omp.h>

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <algorithm>
#include <cassert>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <optional>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sstream>

#include "supernodal_solve.hpp"

namespace sabiom {

namespace {

using Clock = std::chrono::steady_clock;
struct Timer {
  double& acc;
  Clock::time_point t0 = Clock::now();
  explicit Timer(double& a) : acc(a) {}
  ~Timer() { acc += std::chrono::duration<double>(Clock::now() - t0).count(); }
};

const char* surface_name(int s) { return s == 0 ? "skin" : s == 1 ? "fascia" : "bone"; }

}  // namespace

// The reduced (free dof) lower triangle of the system matrix with a fixed pattern, and where each
// entry of the model's BlockJacobian goes in it, so that it is refilled in place.
struct ReducedMatrix {
  Eigen::SparseMatrix<double> A;
  std::vector<int> entry;  // per block slot: 9 value indices (row-major in the block), -1: dropped
  std::vector<int> diag;   // per free dof: value index of its diagonal entry

  explicit ReducedMatrix(const Model& m, const BlockJacobian& pattern) {
    const int nf = static_cast<int>(m.free_nodes.size());
    const int N = pattern.num_nodes();
    // Every kept entry (lower triangle of the free dofs) with the block slot it comes from.
    Triplets t;
    std::vector<int> source;  // 9 x block slot + 3 r + c, per triplet
    for (int i = 0; i < N; ++i) {
      const int fi = m.free_index[i];
      if (fi < 0) continue;
      for (int k = pattern.row_start[i]; k < pattern.row_start[i + 1]; ++k) {
        const int fj = m.free_index[pattern.col[k]];
        if (fj < 0) continue;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c)
            if (3 * fi + r >= 3 * fj + c) {
              t.emplace_back(3 * fi + r, 3 * fj + c, 1.0);
              source.push_back(9 * k + 3 * r + c);
            }
      }
    }
    A.resize(3 * nf, 3 * nf);
    A.setFromTriplets(t.begin(), t.end());
    A.makeCompressed();
    auto index = [&](int row, int column) {
      const int* inner = A.innerIndexPtr();
      const int b = A.outerIndexPtr()[column], e = A.outerIndexPtr()[column + 1];
      const int* it = std::lower_bound(inner + b, inner + e, row);
      return it != inner + e && *it == row ? static_cast<int>(it - inner) : -1;
    };
    entry.assign(9 * pattern.col.size(), -1);
    for (std::size_t q = 0; q < t.size(); ++q) entry[source[q]] = index(t[q].row(), t[q].col());
    diag.resize(3 * nf);
    for (int q = 0; q < 3 * nf; ++q) diag[q] = index(q, q);
  }

  // A = diag - J - scale_v Jv (J, Jv: force Jacobians), in place.
  void fill(const BlockJacobian& J, const BlockJacobian* Jv, double scale_v,
            const Eigen::VectorXd& d) {
    double* val = A.valuePtr();
    std::fill(val, val + A.nonZeros(), 0.0);
    for (std::size_t k = 0; k < J.values.size(); ++k) {
      const int* e = &entry[9 * k];
      const Mat3& b = J.values[k];
      for (int q = 0; q < 9; ++q)
        if (e[q] >= 0) val[e[q]] -= b(q / 3, q % 3);
      if (Jv) {
        const Mat3& bv = Jv->values[k];
        for (int q = 0; q < 9; ++q)
          if (e[q] >= 0) val[e[q]] -= scale_v * bv(q / 3, q % 3);
      }
    }
    for (std::size_t q = 0; q < diag.size(); ++q) val[diag[q]] += d[static_cast<int>(q)];
  }
};

// Debian's single-threaded OpenBLAS (libopenblas0-serial) is not safe to call from several threads
// at once (concurrent supernodal factorisations then fail as "not positive definite"): every call
// into the factor goes through this lock, so simulators may run on several threads (the fit's
// workers). The factor's work is then serialised; the force loops are not.
namespace {
// What the implicit solves (Simulator::factor_system and ::minimize) and the explicit
// integrators read from the model, and the profile their stages add to.
struct SolveContext {
  // `tangent_redo`: a constant-matrix step solved again with the tangent matrix.
  SolveContext(const Model& model, bool inertia, StageProfile& profile, bool tangent_redo = false)
      : m(model),
        o(model.options()),
        t(model.tissue()),
        N(t.num_nodes()),
        nf(static_cast<int>(model.free_nodes.size())),
        alpha(o.mass_damping_per_s),
        beta(inertia ? o.stiffness_damping_s : 0.0),
        constant(inertia && !tangent_redo && o.system_matrix == SystemMatrix::Constant),
        mass_diag(3 * nf),
        prof(profile) {
    for (int q = 0; q < nf; ++q)
      mass_diag.segment<3>(3 * q).setConstant(t.mass[model.free_nodes[q]]);
  }
  const Model& m;
  const DynamicsOptions& o;
  const Tissue& t;
  int N;                      // nodes
  int nf;                     // free nodes
  double alpha;               // mass damping [1/s]
  double beta;                // stiffness damping [s] (0 in the static solve)
  bool constant;              // backward Euler with the constant system matrix
  Eigen::VectorXd mass_diag;  // (3 nf) nodal masses per free dof [kg]
  StageProfile& prof;         // the simulator's time per stage
};

std::mutex& factor_mutex() {
  static std::mutex m;
  return m;
}

// Every call into CHOLMOD holds one lock (Debian's serial OpenBLAS fails concurrent supernodal
// factorisations) and makes OpenMP's parallel regions serial (max-active-levels 0): CHOLMOD 3
// runs its supernodal copy loops on 4 threads whatever the machine or OMP_NUM_THREADS, and on a
// few cores their hand-offs cost more than the copies (docs/BENCHMARKS.md, static apex solves).
// libgomp keeps the level process-wide, so a loop of another simulator meanwhile runs on one
// thread: later, but bit-identical (every loop here gives the same result for any thread count).
class CholmodCall {
 public:
  CholmodCall() : lock_(factor_mutex()), levels_(omp_get_max_active_levels()) {
    omp_set_max_active_levels(0);
  }
  CholmodCall(const CholmodCall&) = delete;
  CholmodCall& operator=(const CholmodCall&) = delete;
  ~CholmodCall() { omp_set_max_active_levels(levels_); }

 private:
  std::lock_guard<std::mutex> lock_;
  int levels_;
};
}  // namespace

// The constant matrix's contact vectors z = A0^-1 u (single precision, like the factor they come
// from): per lip pair (u: +n on the upper node, -n on the lower) and per node pressed onto the bone
// (u = n e_i), each made on its first use and kept while the factor stays. At most `capacity`
// are kept, so that memory stays bounded however many nodes the motion presses onto the bone:
// before new ones are made those unused longest (then the lowest index) are dropped, and a
// correction with more constraints than the cache holds makes the rest for itself alone.
struct ContactVectors {
  std::vector<Eigen::VectorXf> lip_z;    // per lip pair (3 nf), or empty
  std::vector<Eigen::VectorXf> skull_z;  // per node (3 nf), or empty
  std::vector<Vec3> skull_z_normal;      // per node: the normal its skull_z was made for
  std::vector<std::int64_t> lip_used;    // per lip pair: the step it was last used in
  std::vector<std::int64_t> skull_used;  // per node: the step it was last used in
  std::int64_t kept = 0;                 // vectors held
  std::int64_t capacity = 0;             // vectors held at most after a step
  // The storage of the corrections' dense system (na x na, one row per constraint), kept for the
  // next: a fresh allocation of that size each time would be mapped anew while the allocator's
  // heap keeps the pages of the smaller ones.
  std::vector<double> system;

  // Storage for an na x na system; grows (the old storage freed first) but never shrinks.
  double* system_storage(int na) {
    const std::size_t n = static_cast<std::size_t>(na) * static_cast<std::size_t>(na);
    if (system.size() < n) {
      system = std::vector<double>();
      system.resize(n);
    }
    return system.data();
  }

  // Empties the cache for a new factor of 3 nf dofs with room for `bytes`.
  void reset(std::size_t lip_pairs, int nodes, int nf, double bytes) {
    lip_z.assign(lip_pairs, Eigen::VectorXf());
    skull_z.assign(nodes, Eigen::VectorXf());
    skull_z_normal.assign(nodes, Vec3::Zero());
    lip_used.assign(lip_pairs, -1);
    skull_used.assign(nodes, -1);
    kept = 0;
    capacity = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(bytes / (sizeof(float) * 3.0 * std::max(nf, 1))));
  }
  // Drops the vectors unused longest, but none last used in step `keep_step`, until `incoming`
  // more fit within `capacity`; returns how many.
  std::int64_t trim(std::int64_t incoming, std::int64_t keep_step) {
    if (kept + incoming <= capacity) return 0;
    std::vector<std::pair<std::int64_t, int>> held;  // (last use, slot): lips first, then nodes
    const int nl = static_cast<int>(lip_z.size());
    for (int k = 0; k < nl; ++k)
      if (lip_z[k].size() > 0 && lip_used[k] != keep_step) held.emplace_back(lip_used[k], k);
    for (int i = 0; i < static_cast<int>(skull_z.size()); ++i)
      if (skull_z[i].size() > 0 && skull_used[i] != keep_step)
        held.emplace_back(skull_used[i], nl + i);
    std::sort(held.begin(), held.end());
    std::int64_t dropped = 0;
    for (std::size_t k = 0; k < held.size() && kept + incoming > capacity; ++k) {
      const int slot = held[k].second;
      Eigen::VectorXf& z = slot < nl ? lip_z[slot] : skull_z[slot - nl];
      z = Eigen::VectorXf();
      --kept;
      ++dropped;
    }
    return dropped;
  }
};

struct Simulator::Impl {
  using SpMat = Eigen::SparseMatrix<double>;
  // Supernodal: its dense blocks go through BLAS/LAPACK, which scripts/setup.sh makes OpenBLAS
  // (libopenblas0-serial: single-threaded, so deterministic); with it the supernodal factor
  // solves faster than the simplicial one (docs/BENCHMARKS.md, static apex solves).
  struct Llt : Eigen::CholmodSupernodalLLT<SpMat, Eigen::Lower> {
    [[nodiscard]] const cholmod_factor& factor() const { return *this->m_cholmodFactor; }
  };
  // A factor and whether its pattern is analysed (the ordering is chosen once per pattern).
  struct Factor {
    Llt llt;
    bool analysed = false;
  };
  // Backward Euler's and the static solve's factors, and that of the constant-matrix steps redone
  // with the tangent matrix (DynamicsOptions::tangent_fallback_residual_n), kept apart from the
  // constant factor that the other steps reuse.
  Factor implicit, static_solve, tangent;
  // The constant matrix's factor in single precision: its back-substitutions, bound by memory
  // traffic, read half the bytes (supernodal_solve.hpp).
  SupernodalSolve<float> fast;
  std::unique_ptr<BlockJacobian> jx, jv;
  std::unique_ptr<ReducedMatrix> system;
  // Constant matrix: the lip contact and the skull's epsilon-active set enter as a low-rank update
  // (Woodbury), so the factor holds no contact stiffness.
  ContactVectors contact;
  bool factored = false;
  // The factor of a solve: the static one, a tangent redo's, or backward Euler's.
  Factor& factor_for(bool inertia, bool tangent_redo) {
    return !inertia ? static_solve : tangent_redo ? tangent : implicit;
  }
  double factored_h = 0;

  void assemble_jacobians(const SolveContext& ctx, const Eigen::VectorXd& x_at,
                          const std::vector<double>& F);
  static void factorize(Factor& factor, const SpMat& A, std::int64_t step, double time_s);
};

Simulator::Simulator(std::shared_ptr<const Model> model)
    : model_(std::move(model)), impl_(std::make_unique<Impl>()) {}
Simulator::~Simulator() = default;

namespace {

// Internal + muscle forces (no damping).
void forces(const SolveContext& c, const Eigen::VectorXd& x, const std::vector<double>& F,
            Eigen::VectorXd& f, Triplets* jac) {
  Timer t(c.prof.forces_s);
  f.setZero(x.size());
  ForceOutput out{.force = &f, .jacobian = jac, .definite = true};
  add_tissue_forces(c.m, x, out);
  add_muscle_forces(c.m, x, F, out);
  add_lip_contact_forces(c.m, x, out);
}

// A node within this of its bone plane is on the bone [m]: the bone carries the inward part of
// its residual, and the tangent solves give it the skull stiffness (the epsilon-active set of a
// projected Newton method, Bertsekas 1982). Wide enough that a node a step lifts slightly stays
// in the set (nodes cycling in and out of a narrower one stall the static solves); a node in
// the set rests at most this far above the bone.
constexpr double kOnBoneM = 1e-5;

// The outward bone normal beneath node i at x (rotated with the jaw where it carries the bone).
Vec3 bone_normal_at(const Model& m, const Eigen::VectorXd& x, int i) {
  Vec3 p, n;
  bone_plane(m, x, i, p, n);
  return n;
}

// The Newton matrix of the tangent solves gets, at each node on the bone that the force `f`
// presses into it, the stiffness skull_stiffness n n^T along the bone normal: the step then
// slides the node along the bone instead of pushing it in, to be projected back (a direction
// that ignores the constraint fails the line search at the nodes on the bone). The force `f`
// holds no inertia or damping terms.
void add_skull_active_set(const Model& m, const Eigen::VectorXd& x, const Eigen::VectorXd& f,
                          BlockJacobian& jac) {
  const Tissue& t = m.tissue();
  if (!m.options().skull) return;
  for (int i = 0; i < t.num_nodes(); ++i) {
    if (!m.has_skull[i] || t.fixed[i] || height_above_bone(m, x, i) > kOnBoneM) continue;
    const Vec3 n = bone_normal_at(m, x, i);
    if (f.segment<3>(3 * i).dot(n) >= 0) continue;
    jac.add(i, i, -m.skull_stiffness[i] * n * n.transpose());
  }
}

// Removes from the residual the part that active constraints carry (contact reactions).
// `pressed`, if given, gets the nodes whose inward residual the bone carries.
void filter_residual(const Model& m, const Eigen::VectorXd& x, Eigen::VectorXd& r,
                     std::vector<int>* pressed = nullptr) {
  const Tissue& t = m.tissue();
  if (pressed) pressed->clear();
  if (m.options().skull) {
    for (int i = 0; i < t.num_nodes(); ++i) {
      if (!m.has_skull[i] || t.fixed[i] || height_above_bone(m, x, i) > kOnBoneM) continue;
      const Vec3 n = bone_normal_at(m, x, i);
      const double rn = r.segment<3>(3 * i).dot(n);
      if (rn > 0) {
        r.segment<3>(3 * i) -= rn * n;  // the bone pushes back
        if (pressed) pressed->push_back(i);
      }
    }
  }
}

void zero_fixed(const Model& m, Eigen::VectorXd& r) {
  const Tissue& t = m.tissue();
  for (int i = 0; i < t.num_nodes(); ++i)
    if (t.fixed[i]) r.segment<3>(3 * i).setZero();
}

// What makes a state a blow-up: the node and what it did.
struct StateFailure {
  int node = -1;
  std::string what;
};

// The first check that state `s` fails (non-finite, beyond DynamicsOptions::max_displacement_m
// from its rest anchor, kinetic energy beyond max_kinetic_energy_j), or nothing.
std::optional<StateFailure> find_failure(const Model& m, const State& s) {
  const Tissue& t = m.tissue();
  const DynamicsOptions& o = m.options();
  double ke = 0;
  int worst = -1;
  double worst_d = 0;
  for (int i = 0; i < t.num_nodes(); ++i) {
    const Vec3 p = s.x.segment<3>(3 * i), v = s.v.segment<3>(3 * i);
    if (!p.allFinite()) return StateFailure{i, "has a non-finite position"};
    if (!v.allFinite()) return StateFailure{i, "has a non-finite velocity"};
    const double d = (p - rest_anchor(m, s.x, i)).norm();  // the jaw's nodes from the jaw's rest
    if (d > worst_d) {
      worst_d = d;
      worst = i;
    }
    ke += 0.5 * t.mass[i] * v.squaredNorm();
  }
  if (worst_d > o.max_displacement_m) {
    std::ostringstream w;
    w << "moved " << worst_d * 1e3 << " mm from rest (limit " << o.max_displacement_m * 1e3
      << " mm)";
    return StateFailure{worst, w.str()};
  }
  if (ke > o.max_kinetic_energy_j) {
    int fastest = 0;
    double vmax = 0;
    for (int i = 0; i < t.num_nodes(); ++i) {
      const double sp = s.v.segment<3>(3 * i).norm();
      if (sp > vmax) {
        vmax = sp;
        fastest = i;
      }
    }
    std::ostringstream w;
    w << "is the fastest (" << vmax << " m/s) with the kinetic energy at " << ke << " J (limit "
      << o.max_kinetic_energy_j << " J: runaway energy)";
    return StateFailure{fastest, w.str()};
  }
  return std::nullopt;
}

// Throws SimulationError, with where and when and the remedies, when `s` fails find_failure.
void check_state(const Model& m, const State& prev, const State& s, double& acc) {
  Timer timer(acc);
  const std::optional<StateFailure> f = find_failure(m, s);
  if (!f) return;
  const Tissue& t = m.tissue();
  const DynamicsOptions& o = m.options();
  std::ostringstream msg;
  msg << "simulation blew up at step " << s.step << " (t = " << s.time_s << " s): node " << f->node
      << " (" << surface_name(f->node / t.n) << " vertex " << f->node % t.n << ") " << f->what
      << "; the last good state (t = " << prev.time_s << " s) is kept. Remedy: a smaller time "
      << "step (now " << o.time_step_s << " s)"
      << (o.integrator == Integrator::SymplecticEuler || o.integrator == Integrator::RK4
              ? " or the implicit integrator (backward-euler)"
              : ", smaller loads, or the tangent system matrix");
  throw SimulationError(msg.str(), s.step, s.time_s, f->node);
}

// Throws sabiom::Error for controls that do not fit the model or are not finite.
void check_controls(const Model& m, const Controls& controls) {
  if (controls.input_n.size() != m.muscles().size()) {
    throw Error("controls hold " + std::to_string(controls.input_n.size()) +
                " muscle inputs, the model has " + std::to_string(m.muscles().size()) + " muscles");
  }
  for (std::size_t k = 0; k < controls.input_n.size(); ++k) {
    if (!std::isfinite(controls.input_n[k])) {
      throw Error("muscle " + m.muscles()[k].name + ": input force is not finite");
    }
  }
}

std::vector<double> advance_muscles(const Model& m, State& s, const Controls& c, double h) {
  std::vector<double> F(m.muscles().size());
  for (std::size_t k = 0; k < F.size(); ++k) {
    s.muscle[k] = step_muscle_force(s.muscle[k], c.input_n[k], m.muscles()[k].tau_s, h);
    F[k] = s.muscle[k].force_n;
  }
  return F;
}

}  // namespace

StepStats Simulator::step(State& state, const Controls& controls) {
  const Model& m = *model_;
  const DynamicsOptions& o = m.options();
  check_controls(m, controls);
  if (o.integrator == Integrator::Static) return solve_static(state, controls);
  const double h = o.time_step_s;
  State next = state;
  next.step = state.step + 1;
  next.time_s = state.time_s + h;
  std::vector<double> F1;
  {
    Timer tm(profile_.muscles_s);
    F1 = advance_muscles(m, next, controls, h);
  }
  // The prescribed jaw nodes at the jaw of the step's end (the solves leave held nodes as given).
  place_jaw(m, jaw_opening(m, next), next.x);
  const StepStats stats = o.integrator == Integrator::BackwardEuler
                              ? implicit_step(state, next, F1)
                              : explicit_step(state, next, controls, F1);
  check_state(m, state, next, profile_.checks_s);
  ++profile_.steps;
  state = std::move(next);
  return stats;
}

// Symplectic Euler or RK4 from `state` to `next`, the muscle forces F1 at the step's end; the
// constraints projected after.
StepStats Simulator::explicit_step(const State& state, State& next, const Controls& controls,
                                   const std::vector<double>& F1) {
  const Model& m = *model_;
  const DynamicsOptions& o = m.options();
  const SolveContext c(m, false, profile_);
  const Tissue& t = m.tissue();
  const int N = t.num_nodes();
  const double h = o.time_step_s;
  std::vector<double> F0(m.muscles().size());
  for (std::size_t k = 0; k < F0.size(); ++k) F0[k] = state.muscle[k].force_n;
  Eigen::VectorXd f(3 * N);
  auto accel = [&](const Eigen::VectorXd& x, const Eigen::VectorXd& v, const std::vector<double>& F,
                   Eigen::VectorXd& a) {
    forces(c, x, F, f, nullptr);
    {
      Timer tm(profile_.forces_s);
      ForceOutput out{.force = &f};
      add_damping_forces(m, x, v, out);
    }
    {
      Timer tm(profile_.constraints_s);
      apply_skull_force_filter(m, x, f);
    }
    a.setZero(3 * N);
    for (int i = 0; i < N; ++i)
      if (!t.fixed[i]) a.segment<3>(3 * i) = f.segment<3>(3 * i) / t.mass[i];
  };
  if (o.integrator == Integrator::SymplecticEuler) {
    Eigen::VectorXd a;
    accel(state.x, state.v, F0, a);
    next.v = state.v + h * a;
    next.x = state.x + h * next.v;
  } else {
    // Muscle forces at the stage times from the exact solution of (6).
    std::vector<double> Fh(F0.size());
    for (std::size_t k = 0; k < F0.size(); ++k) {
      Fh[k] = step_muscle_force(state.muscle[k], controls.input_n[k], m.muscles()[k].tau_s, 0.5 * h)
                  .force_n;
    }
    Eigen::VectorXd a1, a2, a3, a4;
    const Eigen::VectorXd& x0 = state.x;
    const Eigen::VectorXd& v0 = state.v;
    accel(x0, v0, F0, a1);
    const Eigen::VectorXd v1 = v0 + 0.5 * h * a1;
    accel(x0 + 0.5 * h * v0, v1, Fh, a2);
    const Eigen::VectorXd v2 = v0 + 0.5 * h * a2;
    accel(x0 + 0.5 * h * v1, v2, Fh, a3);
    const Eigen::VectorXd v3 = v0 + h * a3;
    accel(x0 + h * v2, v3, F1, a4);
    next.x = x0 + (h / 6.0) * (v0 + 2 * v1 + 2 * v2 + v3);
    next.v = v0 + (h / 6.0) * (a1 + 2 * a2 + 2 * a3 + a4);
  }
  place_jaw(m, jaw_opening(m, next), next.x);
  StepStats stats;
  {
    Timer tm(profile_.constraints_s);
    stats.constrained = project_constraints(m, next.x, &next.v);
  }
  for (int i : m.jaw_prescribed)  // the jaw's own velocity over the step
    next.v.segment<3>(3 * i) = (next.x.segment<3>(3 * i) - state.x.segment<3>(3 * i)) / h;
  return stats;
}

// Backward Euler from `state` to `next`: the incremental potential minimised. A constant-matrix
// step that ends far from its equilibrium, or in a state that fails the blow-up checks, is
// solved again with the tangent matrix: its error would otherwise enter the next step's start
// through the velocity, and under sustained fast loading grow step by step into a blow-up; the
// checks then judge the exact Newton step, which alone can be reported as one.
StepStats Simulator::implicit_step(const State& state, State& next, const std::vector<double>& F1) {
  const DynamicsOptions& o = model_->options();
  const double h = o.time_step_s;
  const Eigen::VectorXd x_start = next.x;
  StepStats stats = minimize(state, next, F1, h, true);
  const double redo_n = o.tangent_fallback_residual_n;
  if (o.system_matrix == SystemMatrix::Constant && redo_n > 0 &&
      (stats.residual_n > redo_n || find_failure(*model_, next))) {
    next.x = x_start;
    const StepStats constant_try = stats;
    stats = minimize(state, next, F1, h, true, true);
    stats.iterations += constant_try.iterations;
    stats.factorizations += constant_try.factorizations;
    stats.tangent_redo = true;
    ++profile_.tangent_redos;
  }
  return stats;
}

void Simulator::prepare() {
  const Model& m = *model_;
  const DynamicsOptions& o = m.options();
  if (o.integrator != Integrator::BackwardEuler || o.system_matrix != SystemMatrix::Constant)
    return;
  if (impl_->factored && impl_->factored_h == o.time_step_s) return;
  const State rest = rest_state(m);
  factor_system(rest.x, std::vector<double>(m.muscles().size(), 0.0), o.time_step_s, true, 0,
                rest.step, rest.time_s);
}

StepStats Simulator::solve_static(State& state, const Controls& controls) {
  const Model& m = *model_;
  const DynamicsOptions& o = m.options();
  check_controls(m, controls);
  State next = state;
  next.step = state.step + 1;
  next.time_s = state.time_s + o.time_step_s;
  std::vector<double> F(m.muscles().size());
  for (std::size_t k = 0; k < F.size(); ++k) {
    next.muscle[k] = {controls.input_n[k], 0.0};
    F[k] = controls.input_n[k];
  }
  place_jaw(m, jaw_opening(m, next), next.x);
  const StepStats stats = minimize(state, next, F, o.time_step_s, false);
  next.v.setZero();
  check_state(m, state, next, profile_.checks_s);
  ++profile_.steps;
  state = std::move(next);
  return stats;
}

// The system matrix of `minimize` at `x_at` (with the constant matrix: at rest, whatever x_at),
// assembled and factorised; `reg` is the static solve's Levenberg-Marquardt term [1/s^2].
// The stiffness (and, with stiffness damping, the damping) Jacobian blocks at x_at, or at rest for
// the constant matrix, which leaves the muscles and contacts out (contact: a low-rank update).
void Simulator::Impl::assemble_jacobians(const SolveContext& ctx, const Eigen::VectorXd& x_at,
                                         const std::vector<double>& F) {
  const auto& [m, o, t, N, nf, alpha, beta, constant, mass_diag, prof] = ctx;
  if (!jx) {
    jx = std::make_unique<BlockJacobian>(m);
    system = std::make_unique<ReducedMatrix>(m, *jx);
  }
  BlockJacobian& kx = *jx;
  if (beta > 0 && !jv) jv = std::make_unique<BlockJacobian>(m);
  Timer tm(prof.forces_s);
  kx.set_zero();
  Eigen::VectorXd ftmp = Eigen::VectorXd::Zero(3 * N);
  ForceOutput out{.force = &ftmp, .definite = true, .isotropic = constant, .blocks = &kx};
  const Eigen::VectorXd x = constant ? rest_state(m).x : x_at;
  add_tissue_forces(m, x, out);
  if (!constant) {
    add_muscle_forces(m, x, F, out);
    add_lip_contact_forces(m, x, out);
    add_skull_active_set(m, x, ftmp, kx);
  }
  if (beta > 0) {
    BlockJacobian& kv = *jv;
    kv.set_zero();
    Eigen::VectorXd fd = Eigen::VectorXd::Zero(3 * N);
    ForceOutput dout{.force = &fd, .definite = true, .blocks = &kv};
    add_damping_forces(m, x, Eigen::VectorXd::Zero(3 * N), dout);
    for (int i = 0; i < N; ++i) {  // keep only the stiffness-proportional part
      const double g = alpha * t.mass[i];
      if (g != 0) kv.add(i, i, g * Mat3::Identity());
    }
  }
}

// Factorises A into `factor`, its ordering the better of minimum degree (AMD) and nested
// dissection (which fills less on the finer faces), chosen on the first use.
void Simulator::Impl::factorize(Factor& factor, const SpMat& A, std::int64_t step, double time_s) {
  auto& llt = factor.llt;
  if (!factor.analysed) {
    llt.cholmod().nmethods = 2;
    llt.cholmod().method[0].ordering = CHOLMOD_AMD;
    llt.cholmod().method[1].ordering = CHOLMOD_NESDIS;
    const CholmodCall call;
    llt.analyzePattern(A);
    factor.analysed = true;
  }
  {
    const CholmodCall call;
    llt.factorize(A);
  }
  if (llt.info() != Eigen::Success) {
    throw SimulationError("sparse Cholesky factorisation failed at step " + std::to_string(step) +
                              " (t = " + std::to_string(time_s) +
                              " s): the system matrix is not positive definite",
                          step, time_s, -1);
  }
}

void Simulator::factor_system(const Eigen::VectorXd& x_at, const std::vector<double>& F, double h,
                              bool inertia, double reg, std::int64_t step, double time_s,
                              bool tangent_redo) {
  const SolveContext ctx(*model_, inertia, profile_, tangent_redo);
  impl_->assemble_jacobians(ctx, x_at, F);
  {
    Timer tm(profile_.assembly_s);
    // The static solve's Levenberg-Marquardt term: mass x reg, a pseudo-inertia [1/s^2].
    const Eigen::VectorXd diag =
        inertia ? Eigen::VectorXd(ctx.mass_diag * (1.0 / (h * h) + ctx.alpha / h))
                : Eigen::VectorXd(ctx.mass_diag * reg);
    impl_->system->fill(*impl_->jx, ctx.beta > 0 ? impl_->jv.get() : nullptr,
                        inertia ? 1.0 / h : 0.0, diag);
  }
  Timer tm(profile_.factorization_s);
  Impl::Factor& factor = impl_->factor_for(inertia, tangent_redo);
  Impl::factorize(factor, impl_->system->A, step, time_s);
  if (inertia && !tangent_redo) {
    impl_->factored = true;
    impl_->factored_h = h;
  }
  if (ctx.constant) {
    impl_->fast.assign(factor.llt.factor());
    impl_->contact.reset(ctx.m.lip_pairs.size(), ctx.N, ctx.nf, ctx.o.contact_cache_bytes);
  }
  ++profile_.factorizations;
}

namespace {

// Phi of Simulator::minimize and its gradient, the residual, with the contact reactions removed.
class Merit {
 public:
  Merit(const SolveContext& c, const State& state, const std::vector<double>& F, double h,
        bool inertia)
      : c_(c), state_(state), F_(F), h_(h), inertia_(inertia), y_(state.x + h * state.v) {}
  // The inertial target x_n + h v_n.
  [[nodiscard]] const Eigen::VectorXd& target() const { return y_; }
  // The residual at x into `res` and Phi into `phi`; `pressed` gets the nodes whose inward
  // residual the bone carries. Returns the residual's largest entry [N].
  double evaluate(const Eigen::VectorXd& x, Eigen::VectorXd& res, double& phi,
                  std::vector<int>& pressed) {
    const auto& [m, o, t, N, nf, alpha, beta, constant, mass_diag, prof] = c_;
    double e = 0;
    ++prof.force_evaluations;
    {
      Timer tm(prof.forces_s);
      f_.setZero(3 * N);
      ForceOutput out{.force = &f_, .energy = &e};
      add_tissue_forces(m, x, out);
      add_muscle_forces(m, x, F_, out);
      add_lip_contact_forces(m, x, out);
      if (inertia_) add_inertia(x, e);
      res = -f_;
    }
    Timer tm(prof.constraints_s);
    zero_fixed(m, res);
    filter_residual(m, x, res, &pressed);
    phi = e;
    return res.lpNorm<Eigen::Infinity>();
  }

 private:
  // Damping forces and the inertial terms of Phi and its gradient.
  void add_inertia(const Eigen::VectorXd& x, double& e) {
    const auto& [m, o, t, N, nf, alpha, beta, constant, mass_diag, prof] = c_;
    const Eigen::VectorXd vnew = (x - state_.x) / h_;
    ForceOutput damp{.force = &f_};
    add_damping_forces(m, x, vnew, damp);
    for (int i = 0; i < N; ++i) {
      if (t.fixed[i]) continue;
      const double mi = t.mass[i];
      const Vec3 dy = x.segment<3>(3 * i) - y_.segment<3>(3 * i);
      const Vec3 dn = x.segment<3>(3 * i) - state_.x.segment<3>(3 * i);
      e += mi * (dy.squaredNorm() / (2 * h_ * h_) + alpha * dn.squaredNorm() / (2 * h_));
      f_.segment<3>(3 * i) -= mi * dy / (h_ * h_);
    }
  }
  const SolveContext& c_;
  const State& state_;
  const std::vector<double>& F_;
  double h_;
  bool inertia_;
  Eigen::VectorXd y_;  // (3N) inertial target [m]
  Eigen::VectorXd f_;  // (3N) force work vector [N]
};

// The constant matrix's step with the active contacts: (A0 + sum_active k_c u u^T)^-1 b from
// y = A0^-1 b (Woodbury over the lip pairs in contact and the nodes pressed onto the bone), the
// vectors A0^-1 u kept across steps until the factor changes.
class ContactCorrection {
 public:
  // `step`: the time step the corrections belong to (the cache's use stamps).
  ContactCorrection(const SolveContext& c, const SupernodalSolve<float>& factor,
                    ContactVectors& vectors, std::int64_t step, int threads)
      : c_(c), factor_(factor), v_(vectors), step_(step), threads_(threads) {}

  // Corrects the step `dx` (3 nf) at `x` for the lip contacts and the nodes `pressed` onto the
  // bone; then nodes that the corrected step would push through the bone (outside the
  // epsilon-active set) land on it instead, since the projection would otherwise shorten the
  // step there and spoil its descent.
  void apply(const Eigen::VectorXd& x, Eigen::VectorXd& dx, const std::vector<int>& pressed) {
    const SolveContext& c = c_;
    const Eigen::VectorXd y0 = dx;
    correct(x, dx, pressed, {});
    std::vector<int> landing;
    if (c.o.skull) {
      for (int q = 0; q < c.nf; ++q) {
        const int i = c.m.free_nodes[q];
        if (!c.m.has_skull[i]) continue;
        const double hgt = height_above_bone(c.m, x, i);
        if (hgt > kOnBoneM && hgt + bone_normal_at(c.m, x, i).dot(dx.segment<3>(3 * q)) < 0)
          landing.push_back(i);
      }
    }
    if (!landing.empty()) {
      dx = y0;
      correct(x, dx, pressed, landing);
    }
  }

 private:
  struct Active {
    Eigen::VectorXf* z;
    int a, b;  // free-dof nodes of u = n e_a - n e_b (-1: none)
    Vec3 n;
    double inv_k;   // 1 / stiffness [m/N]; 0: an exact constraint u . step = target
    double target;  // [m]
  };

  // `landing`: nodes whose step would cross the bone, held to land on it (u . step = -height).
  void correct(const Eigen::VectorXd& x_at, Eigen::VectorXd& yv, const std::vector<int>& pressed,
               const std::vector<int>& landing) {
    const Model& m = c_.m;
    std::vector<Active> active;
    for (std::size_t k = 0; k < v_.lip_z.size(); ++k) {
      const auto [a, b] = m.lip_pairs[k];
      const double gap = (x_at.segment<3>(3 * a) - x_at.segment<3>(3 * b)).dot(m.lip_normal[k]);
      if (gap < 0 && m.lip_stiffness[k] > 0) {
        v_.lip_used[k] = step_;
        active.push_back({&v_.lip_z[k], m.free_index[a], m.free_index[b], m.lip_normal[k],
                          1.0 / m.lip_stiffness[k], 0.0});
      }
    }
    // A node pressed onto the bone does not move along its normal at all in the step, so that
    // the step is a descent direction of Phi itself and not only of the filtered residual.
    auto hold_on_bone = [&](int i, double target) {
      const Vec3 n = bone_normal_at(m, x_at, i);
      // A vector made for another normal (the jaw turned the bone since) is made again.
      if (v_.skull_z[i].size() > 0 && v_.skull_z_normal[i] != n) {
        v_.skull_z[i] = Eigen::VectorXf();
        --v_.kept;
      }
      v_.skull_z_normal[i] = n;
      v_.skull_used[i] = step_;
      active.push_back({&v_.skull_z[i], m.free_index[i], -1, n, 0.0, target});
    };
    for (int i : pressed) hold_on_bone(i, 0.0);
    for (int i : landing) hold_on_bone(i, -height_above_bone(m, x_at, i));
    if (active.empty()) return;
    c_.prof.largest_contact_set =
        std::max(c_.prof.largest_contact_set, static_cast<std::int64_t>(active.size()));
    auto udot = [&](const Active& c, const auto& v) {
      double s = 0;
      if (c.a >= 0) s += c.n.dot(v.template segment<3>(3 * c.a).template cast<double>());
      if (c.b >= 0) s -= c.n.dot(v.template segment<3>(3 * c.b).template cast<double>());
      return s;
    };
    const int na = static_cast<int>(active.size());
    Eigen::Map<Eigen::MatrixXd> S(v_.system_storage(na), na, na);
    // Columns of S for the constraints whose vectors are not kept (the cache full): filled, and
    // flagged, as those vectors are made.
    std::vector<char> streamed(static_cast<std::size_t>(na), 0);
    const Groups unkept = make_vectors(active, [&](int q, const Eigen::VectorXf& z) {
      for (int p = 0; p < na; ++p) S(p, q) = udot(active[p], z);
      streamed[q] = 1;
    });
    Eigen::VectorXd w(na);
    for (int p = 0; p < na; ++p) {
      w[p] = udot(active[p], yv) - active[p].target;
      for (int q = 0; q < na; ++q)
        if (!streamed[q]) S(p, q) = udot(active[p], *active[q].z);
      S(p, p) += active[p].inv_k;
    }
    // Factorised in place: S can be large (one row per contact) and is not needed after.
    const Eigen::LDLT<Eigen::Ref<Eigen::MatrixXd>> ldlt(S);
    const Eigen::VectorXd coef = ldlt.solve(w);
    for (int p = 0; p < na; ++p)
      if (!streamed[p]) yv -= coef[p] * active[p].z->cast<double>();
    // The vectors not kept are made again, bit for bit, and dropped: the step must use the very
    // vectors of S's columns, or the exact constraints (the bone) hold only to the solve's
    // rounding times S's condition.
    solve_vectors(active, unkept, [&](std::size_t g, const Eigen::VectorXf& z) {
      for (int q : unkept[g]) yv -= coef[q] * z.cast<double>();
    });
    c_.prof.back_substitutions += static_cast<std::int64_t>(unkept.size());
  }

  // Constraints that share one vector (its first constraint gives u), one group per vector.
  using Groups = std::vector<std::vector<int>>;

  // The vectors of `groups`, A0^-1 u, in batches of at most kBatch columns (the solve's work
  // buffers grow to the widest batch and stay; each column's arithmetic is the same in any
  // batch), each handed to `use(group, z)` in single precision.
  template <class Use>
  void solve_vectors(const std::vector<Active>& active, const Groups& groups, Use&& use) {
    constexpr std::size_t kBatch = 32;
    Eigen::VectorXf z;
    for (std::size_t first = 0; first < groups.size(); first += kBatch) {
      const std::size_t count = std::min(kBatch, groups.size() - first);
      Eigen::MatrixXd U = Eigen::MatrixXd::Zero(3 * c_.nf, static_cast<int>(count));
      for (std::size_t k = 0; k < count; ++k) {
        const Active& c = active[groups[first + k].front()];
        const int col = static_cast<int>(k);
        if (c.a >= 0) U.block<3, 1>(3 * c.a, col) = c.n;
        if (c.b >= 0) U.block<3, 1>(3 * c.b, col) = -c.n;
      }
      Eigen::MatrixXd Z;
      factor_.solve(U, Z, threads_);
      for (std::size_t k = 0; k < count; ++k) {
        z = Z.col(static_cast<int>(k)).cast<float>();
        use(first + k, z);
      }
    }
  }

  // The vectors of the constraints new since the factorisation, solved together. Those that fit
  // in the cache are kept; the others are handed to `stream(q, z)` for each constraint q they
  // belong to, then dropped, and returned as groups.
  template <class Stream>
  Groups make_vectors(const std::vector<Active>& active, Stream&& stream) {
    Groups fresh;  // per vector to make: every constraint it belongs to
    for (int q = 0; q < static_cast<int>(active.size()); ++q) {
      const Active& c = active[q];
      if (c.z->size() != 0) continue;
      const auto it = std::find_if(fresh.begin(), fresh.end(),
                                   [&](const auto& g) { return active[g.front()].z == c.z; });
      if (it == fresh.end()) {
        fresh.push_back({q});
      } else {
        it->push_back(q);
      }
    }
    const auto count_fresh = static_cast<std::int64_t>(fresh.size());
    c_.prof.contact_vectors_dropped += v_.trim(count_fresh, step_);
    const std::int64_t keep = std::clamp<std::int64_t>(v_.capacity - v_.kept, 0, count_fresh);
    solve_vectors(active, fresh, [&](std::size_t g, const Eigen::VectorXf& z) {
      if (static_cast<std::int64_t>(g) < keep) {
        *active[fresh[g].front()].z = z;
      } else {
        for (int q : fresh[g]) stream(q, z);
      }
    });
    v_.kept += keep;
    c_.prof.contact_vectors_streamed += count_fresh - keep;
    c_.prof.back_substitutions += count_fresh;
    assert(v_.kept <= v_.capacity);
    return Groups(fresh.begin() + keep, fresh.end());
  }

  const SolveContext& c_;
  const SupernodalSolve<float>& factor_;
  ContactVectors& v_;
  std::int64_t step_;
  int threads_;
};

// Anderson acceleration of the fixed-point map x -> x + dx(x) over the free dofs: the
// combination of the last iterates whose steps cancel best.
class AndersonMixing {
 public:
  explicit AndersonMixing(int history) : history_(history) {}
  [[nodiscard]] bool enabled() const { return history_ > 0; }
  // Adds the iterate `xf` and its step `dx` (3 nf each); the mixed iterate into `xa`, false
  // while the history holds a single pair.
  bool mix(const Eigen::VectorXd& xf, const Eigen::VectorXd& dx, Eigen::VectorXd& xa) {
    hist_x_.push_back(xf);
    hist_g_.push_back(dx);
    if (static_cast<int>(hist_x_.size()) > history_ + 1) {
      hist_x_.erase(hist_x_.begin());
      hist_g_.erase(hist_g_.begin());
    }
    const int k = static_cast<int>(hist_x_.size()) - 1;
    if (k < 1) return false;
    const Eigen::Index n = xf.size();
    Eigen::MatrixXd dF(n, k), dG(n, k);
    for (int j = 0; j < k; ++j) {
      dF.col(j) = hist_g_[j + 1] - hist_g_[j];
      dG.col(j) = hist_x_[j + 1] + hist_g_[j + 1] - hist_x_[j] - hist_g_[j];
    }
    Eigen::MatrixXd FtF = dF.transpose() * dF;
    FtF.diagonal().array() += 1e-12 * FtF.trace() + 1e-300;
    const Eigen::VectorXd gamma = FtF.ldlt().solve(dF.transpose() * dx);
    xa = xf + dx - dG * gamma;
    return true;
  }
  // Forgets the history (after a mixed iterate that did not lower Phi).
  void restart() {
    hist_x_.clear();
    hist_g_.clear();
  }

 private:
  int history_;
  std::vector<Eigen::VectorXd> hist_x_, hist_g_;  // free-dof iterates and their steps
};

using CholmodLlt = Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>, Eigen::Lower>;

// An iterate of the solve: positions, residual, Phi and the residual's largest entry.
struct Iterate {
  Eigen::VectorXd x, r;
  double phi = 0, norm = 0;
  std::vector<int> pressed;  // nodes whose inward residual the bone carries
};

// `x` with the free dofs' `dx` (3 nf) scaled by `step` added.
Eigen::VectorXd along(const Model& m, const Eigen::VectorXd& x, const Eigen::VectorXd& dx,
                      double step) {
  Eigen::VectorXd xt = x;
  const int nf = static_cast<int>(m.free_nodes.size());
  for (int q = 0; q < nf; ++q) xt.segment<3>(3 * m.free_nodes[q]) += step * dx.segment<3>(3 * q);
  return xt;
}

// The warm start: the inertial target (backward Euler) or the last state (static), the jaw's
// prescribed nodes where the step puts them, the constraints projected.
Eigen::VectorXd start_point(const SolveContext& c, const State& state, const State& next,
                            const Eigen::VectorXd& target, bool inertia) {
  const Model& m = c.m;
  Eigen::VectorXd x = inertia ? target : state.x;
  for (int i : m.jaw_prescribed) x.segment<3>(3 * i) = next.x.segment<3>(3 * i);
  if (!inertia && !m.jaw_prescribed.empty()) {
    // The static solve starts the jaw's tissue where the jaw has taken its anchors (far closer
    // to the equilibrium than where it was, with the bone moved beneath it).
    for (int i : m.free_nodes)
      if (m.carrier[i % c.t.n] >= 0)
        x.segment<3>(3 * i) += rest_anchor(m, x, i) - rest_anchor(m, state.x, i);
  }
  Timer tm(c.prof.constraints_s);
  project_constraints(m, x, nullptr, false);
  return x;
}

// The Newton direction (3 nf) for the free-dof residual `rf`: from the constant matrix's
// single-precision factor `fast` (when given) or the double-precision `llt`, and with the
// constant matrix corrected for the contacts at the iterate `cur`.
Eigen::VectorXd direction(const SolveContext& c, const Eigen::VectorXd& rf,
                          const SupernodalSolve<float>* fast, const CholmodLlt& llt,
                          ContactCorrection& contacts, const Iterate& cur) {
  Timer tm(c.prof.solve_s);
  Eigen::VectorXd dx;
  if (fast) {
    fast->solve(-rf, dx, c.o.threads > 0 ? c.o.threads : omp_get_max_threads());
  } else {
    const CholmodCall call;
    dx = llt.solve(-rf);
  }
  ++c.prof.back_substitutions;
  if (c.constant) contacts.apply(cur.x, dx, cur.pressed);
  return dx;
}

// The direction at `cur` (direction()), its free-dof residual gathered into `rf`; the largest
// node step of it into `stats.step_m`.
Eigen::VectorXd newton_direction(const SolveContext& c, const Iterate& cur,
                                 const SupernodalSolve<float>* fast, const CholmodLlt& llt,
                                 ContactCorrection& contacts, Eigen::VectorXd& rf,
                                 StepStats& stats) {
  for (int q = 0; q < c.nf; ++q) rf.segment<3>(3 * q) = cur.r.segment<3>(3 * c.m.free_nodes[q]);
  Eigen::VectorXd dx = direction(c, rf, fast, llt, contacts, cur);
  stats.step_m = 0;
  for (int q = 0; q < c.nf; ++q) stats.step_m = std::max(stats.step_m, dx.segment<3>(3 * q).norm());
  return dx;
}

// Evaluates the projected trial point `trial.x`.
void evaluate_trial(const SolveContext& c, Merit& merit, Iterate& trial, StepStats& stats) {
  {
    Timer tm(c.prof.constraints_s);
    stats.constrained = project_constraints(c.m, trial.x, nullptr, false);
  }
  trial.norm = merit.evaluate(trial.x, trial.r, trial.phi, trial.pressed);
}

// The Anderson-mixed iterate into `trial`, kept when it lowers Phi (else the history restarts).
bool try_anderson(const SolveContext& c, AndersonMixing& anderson, Merit& merit, const Iterate& cur,
                  const Eigen::VectorXd& dx, Iterate& trial, StepStats& stats) {
  const Model& m = c.m;
  Eigen::VectorXd xf(3 * c.nf), xa;
  for (int q = 0; q < c.nf; ++q) xf.segment<3>(3 * q) = cur.x.segment<3>(3 * m.free_nodes[q]);
  if (!anderson.mix(xf, dx, xa)) return false;
  trial.x = cur.x;
  for (int q = 0; q < c.nf; ++q) trial.x.segment<3>(3 * m.free_nodes[q]) = xa.segment<3>(3 * q);
  evaluate_trial(c, merit, trial, stats);
  if (trial.phi < cur.phi) return true;
  anderson.restart();
  return false;
}

// Backtracking from `step` along `dx` (halving, at most 12 tries): Armijo on Phi where Phi is
// the exact potential of the residual, else a decrease of the residual. The accepted point into
// `trial`, its length into `step`.
bool line_search(const SolveContext& c, Merit& merit, const Iterate& cur, double slope,
                 const Eigen::VectorXd& dx, double& step, Iterate& trial, StepStats& stats) {
  const bool exact_merit = c.o.volume_form == VolumeForm::Gradient && c.beta == 0;
  for (int ls = 0; ls < 12; ++ls) {
    trial.x = along(c.m, cur.x, dx, step);
    evaluate_trial(c, merit, trial, stats);
    const bool ok = exact_merit ? trial.phi <= cur.phi + 1e-4 * step * slope ||
                                      trial.norm < c.o.newton_tolerance_n
                                : trial.norm < cur.norm;
    if (ok) return true;
    step *= 0.5;
  }
  return false;
}

// The solve's end: the figures of the last iterate, the lips' exact non-crossing, the new
// positions and velocities into `next`.
StepStats finish(const SolveContext& c, const State& state, State& next, double h, Iterate cur,
                 bool step_converged, StepStats stats) {
  stats.residual_n = cur.norm;
  for (int i = 0; i < c.N && cur.norm > 0; ++i)
    if (cur.r.segment<3>(3 * i).lpNorm<Eigen::Infinity>() == cur.norm) {
      stats.residual_node = i;
      break;
    }
  stats.converged = cur.norm < c.o.newton_tolerance_n || step_converged;
  {
    Timer tm(c.prof.constraints_s);
    project_constraints(c.m, cur.x, nullptr, true);  // exact non-crossing of the lips
  }
  next.x = std::move(cur.x);
  next.v = (next.x - state.x) / h;
  c.prof.newton_iterations += stats.iterations;
  return stats;
}

}  // namespace

// Backward Euler (inertia on) and the static solve (inertia off) both minimise
//   Phi(x) = sum_i m_i (|x_i - x_n - h v_n|^2 / (2 h^2) + gamma |x_i - x_n|^2 / (2 h)) + E(x)
// (E: springs, volume, restoration, lip contact, muscle potentials), whose gradient is the
// backward Euler residual. Newton directions come from a sparse Cholesky factorisation of the
// (semi-definite part of the) Hessian, reused across iterations and steps while it keeps
// converging fast, with a backtracking line search on Phi and the skull projection. The stages:
// the start (warm start, constraints, factor), then per iteration the direction (with the
// contact correction), Anderson mixing, the line search and the refactorisation policy.
StepStats Simulator::minimize(const State& state, State& next, const std::vector<double>& F,
                              double h, bool inertia, bool tangent_redo) {
  const SolveContext ctx(*model_, inertia, profile_, tangent_redo);
  const auto& [m, o, t, N, nf, alpha, beta, constant, mass_diag, prof] = ctx;
  StepStats stats;
  Merit merit(ctx, state, F, h, inertia);
  ContactCorrection contacts(ctx, impl_->fast, impl_->contact, next.step,
                             o.threads > 0 ? o.threads : omp_get_max_threads());
  // With the constant matrix a step does at most `constant_max_iterations` (the
  // projective-dynamics trade: a step may end unconverged during fast motion and the iteration
  // goes on from there in the next step, so a held pose still converges to its equilibrium).
  AndersonMixing anderson(constant ? o.anderson_history : 0);
  // Static solve: when a Newton step makes no progress (its Hessian is modified to be definite,
  // and contact switches on and off), the matrix gets a growing multiple of the mass matrix
  // (Levenberg-Marquardt: shorter, more gradient-like steps), relaxed again after good steps.
  double reg = 0;
  auto refactor = [&](const Eigen::VectorXd& x_at) {
    factor_system(x_at, F, h, inertia, reg, next.step, next.time_s, tangent_redo);
    ++stats.factorizations;
  };
  Iterate cur;
  cur.x = start_point(ctx, state, next, merit.target(), inertia);
  if (!inertia || tangent_redo || !impl_->factored || impl_->factored_h != h) refactor(cur.x);
  cur.norm = merit.evaluate(cur.x, cur.r, cur.phi, cur.pressed);
  int fresh = 0;  // iterations since the last factorisation
  const int max_it = constant ? o.constant_max_iterations : o.newton_max_iterations;
  bool step_converged = false;
  // With the constant matrix the directions come from its single-precision factor, unless one
  // of them failed the line search: then from the double-precision one for the rest of the step.
  bool exact = o.solve_precision == SolvePrecision::Double;
  double last_step = 1.0;  // the line search's last accepted step length
  Eigen::VectorXd rf(3 * nf);
  for (int it = 0; it < max_it && (cur.norm >= o.newton_tolerance_n || (inertia && it == 0));
       ++it) {
    stats.iterations = it + 1;
    const Eigen::VectorXd dx =
        newton_direction(ctx, cur, constant && !exact ? &impl_->fast : nullptr,
                         impl_->factor_for(inertia, tangent_redo).llt, contacts, rf, stats);
    // (Not while the static solve's Levenberg-Marquardt term shortens the steps.)
    if (it > 0 && stats.step_m < o.newton_step_tolerance_m && reg == 0) {
      step_converged = true;
      break;
    }
    // With the constant matrix the line search starts at twice the step length last accepted in
    // this solve, where the matrix is far too soft for the motion it accepts short steps.
    double step = constant ? std::min(1.0, 2 * last_step) : 1.0;
    Iterate trial;
    const bool mixed =
        anderson.enabled() && try_anderson(ctx, anderson, merit, cur, dx, trial, stats);
    const bool accepted = mixed || line_search(ctx, merit, cur, rf.dot(dx), dx, step, trial, stats);
    ++fresh;
    if (!accepted && constant && !exact) {
      exact = true;
      ++prof.double_fallbacks;
      continue;
    }
    if (!accepted) {
      if (!inertia && reg < 1e12) {
        reg = reg == 0 ? 1e5 : 10 * reg;
        refactor(cur.x);
        fresh = 0;
        continue;
      }
      if (fresh > 1 && !constant) {  // a stale factorisation: refresh it here and try again
        refactor(cur.x);
        fresh = 0;
        continue;
      }
      break;  // no progress even with a fresh Hessian
    }
    const double ratio = trial.norm / cur.norm;
    if (!inertia && reg > 0 && step == 1.0) reg = reg <= 1e5 ? 0 : reg / 10;
    last_step = mixed ? 1.0 : step;
    cur = std::move(trial);
    // Refactor when the reused matrix converges slowly (or always, for the static solve).
    if (!constant && cur.norm >= o.newton_tolerance_n &&
        (!inertia || step < 1.0 || (fresh >= 2 && ratio > 0.25))) {
      refactor(cur.x);
      fresh = 0;
    }
  }
  return finish(ctx, state, next, h, std::move(cur), step_converged, stats);
}

}  // namespace sabiom
