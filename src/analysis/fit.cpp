// Fitting muscle activations to a mouth shape (fit.hpp).
#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <sabiom/analysis/fit.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sstream>
#include <thread>

namespace sabiom {

namespace {

using Clock = std::chrono::steady_clock;
using Vec40 = Eigen::Matrix<double, 2 * kMouthPoints, 1>;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

Vec40 flatten(const MouthPoints& p) {
  Vec40 v;
  for (int i = 0; i < kMouthPoints; ++i) v.segment<2>(2 * i) = p[i];
  return v;
}

MouthPoints unflatten(const Vec40& v) {
  MouthPoints p;
  for (int i = 0; i < kMouthPoints; ++i) p[i] = v.segment<2>(2 * i);
  return p;
}

// Load increments of at most 1/4 of F_max from the forces `state` holds to `c`.
int increments_to(const Rig& rig, const State& state, const Controls& c) {
  double jump = 0;
  for (std::size_t k = 0; k < c.input_n.size(); ++k)
    jump = std::max(jump, std::abs(c.input_n[k] - state.muscle[k].force_n) /
                              std::max(rig.muscles[k].f_max_n, 1e-12));
  return std::max(1, static_cast<int>(std::ceil(jump / 0.25 - 1e-9)));
}

// A static solve, ramped in `increments` equal load steps from the forces `state` holds (the
// intermediate ones one chunk of the model's newton_max_iterations each); the last runs chunk
// after chunk until the residual converges, a chunk moves no point of `points` by more than
// `settle` [ed], or `cap` iterations have run.
struct Settled {
  StepStats stats;
  int iterations = 0;
};
Settled solve_settled(Simulator& sim, State& state, const Controls& target, int increments,
                      const std::function<Vec40(const State&)>& points, double settle, int cap) {
  const std::size_t nm = target.input_n.size();
  if (state.muscle.size() != nm) throw Error("fit: controls do not match the state");
  std::vector<double> from(nm);
  for (std::size_t k = 0; k < nm; ++k) from[k] = state.muscle[k].force_n;
  Settled out;
  const int inc = std::max(1, increments);
  for (int s = 1; s <= inc; ++s) {
    Controls c;
    c.input_n.resize(nm);
    const double u = static_cast<double>(s) / inc;
    for (std::size_t k = 0; k < nm; ++k) c.input_n[k] = from[k] + u * (target.input_n[k] - from[k]);
    if (s < inc) {
      out.stats = sim.solve_static(state, c);
      out.iterations += out.stats.iterations;
      continue;
    }
    Vec40 before = points(state);
    for (int done = 0; done < cap;) {
      out.stats = sim.solve_static(state, c);
      out.iterations += out.stats.iterations;
      done += std::max(1, out.stats.iterations);
      if (out.stats.converged) break;
      const Vec40 now = points(state);
      double moved = 0;
      for (int i = 0; i < kMouthPoints; ++i)
        moved = std::max(moved, (now.segment<2>(2 * i) - before.segment<2>(2 * i)).norm());
      before = now;
      if (moved < settle) break;
    }
  }
  return out;
}

std::string fmt(double v, int precision = 3) {
  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(precision);
  s << v;
  return s.str();
}

}  // namespace

DynamicsOptions fit_dynamics() {
  DynamicsOptions d;
  d.integrator = Integrator::Static;
  d.newton_tolerance_n = 1e-4;
  d.newton_max_iterations = 40;
  return d;
}

Vec40 MuscleResponse::displacement(double a) const {
  return coefficients[0] * a + coefficients[1] * (a * a) + coefficients[2] * (a * a * a);
}

Vec40 MuscleResponse::derivative(double a) const {
  return coefficients[0] + coefficients[1] * (2 * a) + coefficients[2] * (3 * a * a);
}

const MuscleResponse* ResponseModel::find(const std::string& muscle) const {
  for (const MuscleResponse& m : muscles)
    if (m.muscle == muscle) return &m;
  return nullptr;
}

ResponseModel build_response_model(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                                   const std::vector<int>& muscles, const DynamicsOptions& dynamics,
                                   const Progress& progress, int workers) {
  const auto t0 = Clock::now();
  for (int k : muscles) {
    if (k < 0 || k >= static_cast<int>(rig.muscles.size()))
      throw Error("response model: muscle index " + std::to_string(k) + " out of range");
  }
  if (workers <= 0) workers = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  workers = std::max(1, std::min<int>(workers, static_cast<int>(muscles.size())));
  DynamicsOptions opt = dynamics;
  opt.integrator = Integrator::Static;
  if (workers > 1) opt.threads = 1;  // one muscle per worker, each solve single-threaded
  auto model = rig.model(tissue, opt);
  const Camera cam = frontal_camera(*tissue);
  ResponseModel out;
  out.subdivision_level = tissue->face.subdivision_level;
  const State rest = rest_state(*model);
  out.rest = mouth_shape(*tissue, rest.x, cam, kFrontalSize, kFrontalSize).points;
  const Vec40 rest_v = flatten(out.rest);
  const std::vector<double> levels = {0.5, 1.0};
  out.muscles.resize(muscles.size());
  std::atomic<std::size_t> next{0};
  std::atomic<int> done{0};
  std::mutex mutex;  // progress and the first error
  std::exception_ptr error;
  auto work = [&] {
    Simulator sim(model);
    for (std::size_t q = next++; q < muscles.size(); q = next++) {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (error) return;
      }
      try {
        const int k = muscles[q];
        const auto tm = Clock::now();
        MuscleResponse r;
        r.muscle = rig.muscles[k].name;
        r.levels = levels;
        State st = rest;
        std::vector<double> act(rig.muscles.size(), 0.0);
        Vec40 d[2];
        for (std::size_t l = 0; l < levels.size(); ++l) {
          act[k] = levels[l];
          // From the last level in one step of at most F_max / 2 (the ramp of static_pose
          // with increments of 1/2).
          const StepStats ss = sim.solve_static(st, make_controls(rig, act));
          r.worst_residual_n = std::max(r.worst_residual_n, ss.residual_n);
          d[l] =
              flatten(mouth_shape(*tissue, st.x, cam, kFrontalSize, kFrontalSize).points) - rest_v;
          r.samples.push_back(unflatten(d[l]));
        }
        // The quadratic through zero and the two samples: d(a) = c1 a + c2 a^2.
        r.coefficients[0] = 4 * d[0] - d[1];
        r.coefficients[1] = 2 * d[1] - 4 * d[0];
        r.coefficients[2].setZero();
        r.solve_s = seconds_since(tm);
        const int c = ++done;
        std::lock_guard<std::mutex> lock(mutex);
        if (progress) {
          progress("response model (level " + std::to_string(out.subdivision_level) + "): muscle " +
                   std::to_string(c) + "/" + std::to_string(muscles.size()) + " " + r.muscle +
                   ", " + fmt(r.solve_s, 1) + " s");
        }
        out.muscles[q] = std::move(r);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!error) error = std::current_exception();
        return;
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  out.build_s = seconds_since(t0);
  return out;
}

namespace {

using LsqEval = std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::MatrixXd&)>;

// The problem bounded_least_squares solves: the residuals, the bounds and the Tikhonov weights
// (lambda on the variables bounded on both sides, 0 on the others).
struct LsqProblem {
  const LsqEval& eval;
  const Eigen::VectorXd& lo;
  const Eigen::VectorXd& hi;
  Eigen::VectorXd reg;
  Eigen::Index n;

  LsqProblem(const LsqEval& e, const Eigen::VectorXd& l, const Eigen::VectorXd& h, double lambda,
             Eigen::Index size)
      : eval(e), lo(l), hi(h), reg(size), n(size) {
    if (lo.size() != n || hi.size() != n)
      throw Error("bounded_least_squares: bounds of wrong size");
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!(lo[i] <= hi[i])) throw Error("bounded_least_squares: empty bounds");
      reg[i] = std::isfinite(lo[i]) && std::isfinite(hi[i]) ? lambda : 0.0;
    }
  }

  Eigen::VectorXd clamp(Eigen::VectorXd v) const {
    for (Eigen::Index i = 0; i < n; ++i) v[i] = std::clamp(v[i], lo[i], hi[i]);
    return v;
  }

  double cost_of(const Eigen::VectorXd& v, Eigen::VectorXd& rv, Eigen::MatrixXd& Jv) const {
    eval(v, rv, Jv);
    return 0.5 * rv.squaredNorm() + 0.5 * (reg.array() * v.array().square()).sum();
  }

  // Whether variable i is held at a bound: there, with the gradient pushing it outward.
  bool held(const Eigen::VectorXd& x, const Eigen::VectorXd& g, Eigen::Index i) const {
    const double eps = 1e-12;
    return (x[i] <= lo[i] + eps && g[i] > 0) || (x[i] >= hi[i] - eps && g[i] < 0);
  }

  // The Newton step on the free variables (the others held), a little diagonal added.
  Eigen::VectorXd newton_step(const Eigen::MatrixXd& H, const Eigen::VectorXd& g,
                              const std::vector<Eigen::Index>& free) const {
    const Eigen::Index m = static_cast<Eigen::Index>(free.size());
    Eigen::MatrixXd Hf(m, m);
    Eigen::VectorXd gf(m);
    for (Eigen::Index a = 0; a < m; ++a) {
      gf[a] = g[free[a]];
      for (Eigen::Index b = 0; b < m; ++b) Hf(a, b) = H(free[a], free[b]);
    }
    Hf.diagonal().array() += 1e-12 * (Hf.diagonal().maxCoeff() + 1e-30);
    const Eigen::VectorXd df = Hf.ldlt().solve(-gf);
    Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
    for (Eigen::Index a = 0; a < m; ++a) d[free[a]] = df[a];
    return d;
  }
};

struct LsqStep {
  bool accepted = false;
  Eigen::VectorXd x, r;
  Eigen::MatrixXd J;
  double cost = 0;
};

// Projected Newton step `d` with backtracking; then projected gradient as a fallback.
LsqStep search_step(const LsqProblem& p, const Eigen::VectorXd& x, const Eigen::VectorXd& g,
                    const Eigen::MatrixXd& H, const Eigen::VectorXd& d, double cost) {
  LsqStep out;
  out.cost = cost;
  for (int pass = 0; pass < 2 && !out.accepted; ++pass) {
    Eigen::VectorXd dir = d;
    if (pass == 1) {
      dir = -g;
      for (Eigen::Index i = 0; i < p.n; ++i) {
        if (p.held(x, g, i)) dir[i] = 0;
      }
      const double curv = dir.dot(H * dir);
      if (!(curv > 0)) break;
      dir *= dir.squaredNorm() / curv;
    }
    double t = 1;
    for (int ls = 0; ls < 40; ++ls, t *= 0.5) {
      out.x = p.clamp(x + t * dir);
      out.cost = p.cost_of(out.x, out.r, out.J);
      if (out.cost <= cost - 1e-4 * std::abs(g.dot(x - out.x))) {
        out.accepted = true;
        break;
      }
    }
  }
  return out;
}

}  // namespace

BoundedLsq bounded_least_squares(const LsqEval& eval, Eigen::VectorXd x, const Eigen::VectorXd& lo,
                                 const Eigen::VectorXd& hi, double lambda, int max_iterations) {
  const LsqProblem p(eval, lo, hi, lambda, x.size());
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  x = p.clamp(x);
  double cost = p.cost_of(x, r, J);
  BoundedLsq out;
  int it = 0;
  for (; it < max_iterations; ++it) {
    const Eigen::VectorXd g = J.transpose() * r + p.reg.cwiseProduct(x);
    Eigen::MatrixXd H = J.transpose() * J;
    H.diagonal() += p.reg;
    std::vector<Eigen::Index> free;
    for (Eigen::Index i = 0; i < p.n; ++i) {
      if (!p.held(x, g, i)) free.push_back(i);
    }
    double pg = 0;
    for (Eigen::Index i : free) pg = std::max(pg, std::abs(g[i]));
    if (free.empty() || pg < 1e-14) break;
    LsqStep s = search_step(p, x, g, H, p.newton_step(H, g, free), cost);
    if (!s.accepted) break;
    const double step = (s.x - x).lpNorm<Eigen::Infinity>();
    const double drop = cost - s.cost;
    x = s.x;
    r = s.r;
    J = s.J;
    cost = s.cost;
    if (step < 1e-10 || drop < 1e-16 * std::max(cost, 1e-30)) {
      ++it;
      break;
    }
  }
  out.x = x;
  out.cost = cost;
  out.iterations = it;
  return out;
}

namespace {

// The workers of the finite-difference Jacobian: the option, or one per core, at most one per
// muscle.
int fd_workers(const FitOptions& o, int m) {
  return std::max(1, std::min(m, o.workers > 0 ? o.workers
                                               : static_cast<int>(std::max(
                                                     1u, std::thread::hardware_concurrency()))));
}

// The full solves of a finite-difference Jacobian, per fitted muscle (`made`: solved).
struct FdSolves {
  std::vector<Vec40> yh;
  std::vector<double> dh;
  std::vector<Settled> stats;
  std::vector<char> made;
  explicit FdSolves(int m) : yh(m), dh(m, 0.0), stats(m), made(m, 0) {}
};

// fit_activations (fit.hpp): the response model's fit, then the refinement with full static
// solves in a trust region; the members are what the stages share.
class ActivationFit {
 public:
  ActivationFit(std::shared_ptr<const Tissue> tissue, const Rig& rig, const FitTarget& target,
                const FitOptions& options)
      : tissue_(std::move(tissue)), rig_(rig), target_(target), o_(options) {}

  FitResult run(const ResponseModel& model) {
    t0_ = Clock::now();
    select_muscles(model);
    make_simulator();
    set_target();
    set_start();
    fit_model();
    refine();
    finish();
    return std::move(res_);
  }

 private:
  void say(const std::string& s) const {
    if (o_.progress) o_.progress(s);
  }

  // The fitted muscles (all by default), each with its response.
  void select_muscles(const ResponseModel& model) {
    res_.muscles = o_.muscles;
    if (res_.muscles.empty())
      for (int k = 0; k < static_cast<int>(rig_.muscles.size()); ++k) res_.muscles.push_back(k);
    m_ = static_cast<int>(res_.muscles.size());
    for (int k : res_.muscles) {
      if (k < 0 || k >= static_cast<int>(rig_.muscles.size()))
        throw Error("fit: muscle index " + std::to_string(k) + " out of range");
      const MuscleResponse* r = model.find(rig_.muscles[k].name);
      if (r == nullptr)
        throw Error("fit: the response model has no response for muscle '" + rig_.muscles[k].name +
                    "'");
      resp_.push_back(r);
    }
    if (!(o_.regularisation >= 0)) throw Error("fit: the regularisation must be >= 0");
    if (o_.max_solves < 0) throw Error("fit: max_solves must be >= 0");
  }

  // Static solves in chunks of solve_chunk Newton iterations, at most `cap_` per load step.
  void make_simulator() {
    DynamicsOptions opt = o_.dynamics;
    opt.integrator = Integrator::Static;
    cap_ = std::max(1, opt.newton_max_iterations);
    opt.newton_max_iterations = std::clamp(o_.solve_chunk, 1, cap_);
    sim_model_ = rig_.model(tissue_, opt);
    sim_ = std::make_unique<Simulator>(sim_model_);
    rest_ = rest_state(*sim_model_);
    cam_ = frontal_camera(*tissue_);
  }

  // The target points in the simulated face's frame (moved by the photographed neutral's
  // difference from the rest shape when there is one) and the square roots of the weights.
  void set_target() {
    const MouthShape rest_shape = mouth_shape(*tissue_, rest_.x, cam_, kFrontalSize, kFrontalSize);
    y0_ = flatten(rest_shape.points);
    tgt_ = flatten(target_.expression.points);
    if (target_.neutral) tgt_ = y0_ + (tgt_ - flatten(target_.neutral->points));
    res_.target = unflatten(tgt_);
    bool any_weight = false;
    for (double w : target_.weights) any_weight = any_weight || w != 0;
    for (int i = 0; i < kMouthPoints; ++i) {
      const double w = any_weight ? target_.weights[i] : 1.0;
      if (!(w >= 0) || !std::isfinite(w)) throw Error("fit: point weights must be finite, >= 0");
      sw_.segment<2>(2 * i).setConstant(std::sqrt(w));
    }
  }

  // The unknowns: the activations in [0, 1] from 0.1, then the free translation (if any) from 0.
  void set_start() {
    tr_ = target_.free_translation;
    n_ = m_ + (tr_ ? 2 : 0);
    lo_.resize(n_);
    hi_.resize(n_);
    x_.resize(n_);
    for (int j = 0; j < m_; ++j) {
      lo_[j] = 0;
      hi_[j] = 1;
      x_[j] = 0.1;
    }
    for (int j = m_; j < n_; ++j) {
      lo_[j] = -std::numeric_limits<double>::infinity();
      hi_[j] = std::numeric_limits<double>::infinity();
      x_[j] = 0;
    }
    B_ = Eigen::MatrixXd::Zero(2 * kMouthPoints, m_);
    a_ref_ = Eigen::VectorXd::Zero(m_);
  }

  // The model: y0 + sum of the muscles' responses, shifted by the last full solve's misfit
  // (`defect_`) and corrected to first order by `B_` (Broyden updates from the full solves)
  // about the last solved activations `a_ref_`.
  Vec40 raw_model(const Eigen::VectorXd& v) const {
    Vec40 y = y0_;
    for (int j = 0; j < m_; ++j) y += resp_[j]->displacement(v[j]);
    return y;
  }

  Vec40 model_points(const Eigen::VectorXd& v) const {
    return Vec40(raw_model(v) + defect_ + B_ * (v.head(m_) - a_ref_));
  }

  void eval(const Eigen::VectorXd& v, Eigen::VectorXd& r, Eigen::MatrixXd& J) const {
    Vec40 y = model_points(v);
    if (tr_)
      for (int i = 0; i < kMouthPoints; ++i) y.segment<2>(2 * i) += v.segment<2>(m_);
    r = sw_.cwiseProduct(y - tgt_);
    J.setZero(2 * kMouthPoints, n_);
    for (int j = 0; j < m_; ++j)
      J.col(j) = sw_.cwiseProduct(resp_[j]->derivative(v[j]) + B_.col(j));
    if (tr_) {
      for (int i = 0; i < kMouthPoints; ++i) {
        J(2 * i, m_) = sw_[2 * i];
        J(2 * i + 1, m_ + 1) = sw_[2 * i + 1];
      }
    }
  }

  // The model's optimum from x_ within [lo, hi].
  BoundedLsq model_optimum(const Eigen::VectorXd& lo, const Eigen::VectorXd& hi) const {
    return bounded_least_squares(
        [this](const Eigen::VectorXd& v, Eigen::VectorXd& r, Eigen::MatrixXd& J) { eval(v, r, J); },
        x_, lo, hi, o_.regularisation);
  }

  std::vector<double> to_rig(const Eigen::VectorXd& v) const {
    std::vector<double> a(rig_.muscles.size(), 0.0);
    for (int j = 0; j < m_; ++j) a[res_.muscles[j]] = std::clamp(v[j], 0.0, 1.0);
    return a;
  }

  void fit_model() {
    BoundedLsq fit = model_optimum(lo_, hi_);
    x_ = fit.x;
    res_.model_activation = to_rig(x_);
    {
      Eigen::VectorXd r;
      Eigen::MatrixXd J;
      eval(x_, r, J);
      res_.model_rms = std::sqrt(r.squaredNorm() / kMouthPoints);
    }
    res_.fit_s = seconds_since(t0_);
    say("response-model fit: rms misfit " + fmt(res_.model_rms, 4) + " ed (" +
        std::to_string(fit.iterations) + " iterations, " + fmt(res_.fit_s, 2) + " s)");
  }

  Vec40 points_of(const State& s) const {
    return flatten(mouth_shape(*tissue_, s.x, cam_, kFrontalSize, kFrontalSize).points);
  }

  // A full solve from `s` on `on` (ramped as static_pose, from rest again if the warm start
  // fails).
  Settled solve_on(Simulator& on, State& s, const std::vector<double>& act) const {
    const Controls c = make_controls(rig_, act);
    const auto points = [this](const State& st) { return points_of(st); };
    try {
      return solve_settled(on, s, c, increments_to(rig_, s, c), points, o_.settle_ed, cap_);
    } catch (const SimulationError&) {
      s = rest_;
      return solve_settled(on, s, c, increments_to(rig_, s, c), points, o_.settle_ed, cap_);
    }
  }

  void count(const Settled& st) {
    res_.worst_residual_n = std::max(res_.worst_residual_n, st.stats.residual_n);
    res_.newton_iterations += st.iterations;
  }

  // solve_on on the fit's simulator, counted.
  Settled full_solve(State& s, const std::vector<double>& act) {
    const Settled st = solve_on(*sim_, s, act);
    count(st);
    return st;
  }

  // The full solve's points y at v, moved by v's translation.
  Vec40 translated(const Vec40& y, const Eigen::VectorXd& v) const {
    Vec40 yt = y;
    if (tr_)
      for (int i = 0; i < kMouthPoints; ++i) yt.segment<2>(2 * i) += v.segment<2>(m_);
    return yt;
  }

  // The cost of a full solve's points y at v (the translation and the Tikhonov term from v).
  double actual_cost(const Vec40& y, const Eigen::VectorXd& v) const {
    const Vec40 yt = translated(y, v);
    return 0.5 * sw_.cwiseProduct(yt - tgt_).squaredNorm() +
           0.5 * o_.regularisation * v.head(m_).squaredNorm();
  }

  double rms_of(const Vec40& y, const Eigen::VectorXd& v) const {
    const Vec40 yt = translated(y, v);
    return std::sqrt(sw_.cwiseProduct(yt - tgt_).squaredNorm() / kMouthPoints);
  }

  double largest_change(const Eigen::VectorXd& a, const Eigen::VectorXd& b) const {
    return m_ > 0 ? (a.head(m_) - b.head(m_)).lpNorm<Eigen::Infinity>() : 0.0;
  }

  // The columns to make by finite differences: all with fd_jacobian; otherwise the muscles held
  // firmly at a bound keep the model's column, since a column off by a factor 2 does not turn
  // their gradient around.
  std::vector<int> fd_columns() const {
    std::vector<int> cols;
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    eval(x_, r, J);
    for (int j = 0; j < m_; ++j) {
      const double g = J.col(j).dot(r), h = J.col(j).squaredNorm() + o_.regularisation;
      const double push = x_[j] <= 1e-9 ? g / h : x_[j] >= 1 - 1e-9 ? -g / h : 0.0;
      if (o_.fd_jacobian || !(push > o_.fd_held_push)) cols.push_back(j);
    }
    return cols;
  }

  // One full solve per column, `workers_` at a time, each warm-started from the accepted solve
  // and stopped by the time limit.
  void fd_solves(const std::vector<int>& cols, FdSolves& out) {
    const int nc = static_cast<int>(cols.size());
    std::atomic<int> next{0};
    std::mutex mutex;  // warm_solve_s_ and the first error
    std::exception_ptr error;
    auto work = [&](Simulator& on) {
      for (int q = next++; q < nc; q = next++) {
        const int j = cols[q];
        {
          std::lock_guard<std::mutex> lock(mutex);
          if (error || seconds_since(t0_) + warm_solve_s_ > o_.time_limit_s) return;
        }
        try {
          const double h = x_[j] > 1 - o_.fd_step ? -o_.fd_step : o_.fd_step;
          std::vector<double> ah = acc_act_;
          ah[res_.muscles[j]] = std::clamp(x_[j] + h, 0.0, 1.0);
          State sh = acc_;
          const auto ts = Clock::now();
          out.stats[j] = solve_on(on, sh, ah);
          out.yh[j] = points_of(sh);
          out.dh[j] = ah[res_.muscles[j]] - x_[j];
          out.made[j] = 1;
          std::lock_guard<std::mutex> lock(mutex);
          warm_solve_s_ = std::max(warm_solve_s_, seconds_since(ts));
        } catch (...) {
          std::lock_guard<std::mutex> lock(mutex);
          if (!error) error = std::current_exception();
          return;
        }
      }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers_; ++w) pool.emplace_back(work, std::ref(*fd_sims_[w - 1]));
    work(*sim_);
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
  }

  // The full solves' Jacobian at the accepted point by finite differences (backward near 1),
  // each solve warm-started from it; B_ makes the model's Jacobian at a_ref_ equal to it.
  void fd_update() {
    const auto tj = Clock::now();
    while (static_cast<int>(fd_sims_.size()) + 1 < workers_)
      fd_sims_.push_back(std::make_unique<Simulator>(sim_model_));
    const std::vector<int> cols = fd_columns();
    const int nc = static_cast<int>(cols.size());
    FdSolves fd(m_);
    fd_solves(cols, fd);
    int done = 0;
    for (int j = 0; j < m_; ++j) {
      if (!fd.made[j]) continue;
      count(fd.stats[j]);
      ++res_.jacobian_solves;
      ++done;
      B_.col(j) = (fd.yh[j] - y_acc_) / fd.dh[j] - resp_[j]->derivative(x_[j]);
    }
    x_fd_ = x_;
    say("full-solve Jacobian: " + std::to_string(done) + " solves" +
        (nc < m_ ? ", " + std::to_string(m_ - nc) + " muscles held at a bound keep the model's"
                 : std::string()) +
        (done < nc ? " (time limit: " + std::to_string(nc - done) + " more kept the model's)"
                   : std::string()) +
        ", " + std::to_string(workers_) + " at a time, " + fmt(seconds_since(tj), 1) + " s");
  }

  // Whether a finite-difference Jacobian is worth making now: none yet, or (`moved`) the
  // accepted point has moved by more than fd_step since the last; and the time limit leaves room.
  bool fd_due(bool moved) const {
    return o_.fd_polish && !o_.fd_jacobian && m_ > 0 &&
           (x_fd_.size() == 0 || (moved && largest_change(x_, x_fd_) > o_.fd_step)) &&
           seconds_since(t0_) + (m_ + 1) * warm_solve_s_ < o_.time_limit_s;
  }

  // The candidate after the first solve: the model's optimum, within the trust region; false
  // (with res_.stop) when the refinement has settled.
  bool next_candidate(BoundedLsq& cand, double& predicted) {
    BoundedLsq best = model_optimum(lo_, hi_);
    double move = largest_change(best.x, x_);
    if (move < o_.tolerance && fd_due(true)) {
      // Settled on the model's Jacobian: check with the full solves' own before stopping.
      fd_update();
      best = model_optimum(lo_, hi_);
      move = largest_change(best.x, x_);
    }
    if (move < o_.tolerance) {
      res_.converged = true;
      res_.stop = "settled: the model's optimum is within " + fmt(o_.tolerance, 3) +
                  " of the last accepted solve";
      return false;
    }
    cand = best;
    if (move > radius_) {
      Eigen::VectorXd lo_t = lo_, hi_t = hi_;
      for (int j = 0; j < m_; ++j) {
        lo_t[j] = std::max(lo_[j], x_[j] - radius_);
        hi_t[j] = std::min(hi_[j], x_[j] + radius_);
      }
      cand = model_optimum(lo_t, hi_t);
    }
    predicted = f_acc_ - cand.cost;  // the model matches the accepted solve at x
    if (!(predicted > 1e-14 * std::max(f_acc_, 1e-30))) {
      res_.converged = true;
      res_.stop = "settled: the model predicts no decrease";
      return false;
    }
    return true;
  }

  // Broyden: make the corrected model's change from the accepted solve match the full solves'.
  void broyden_update(const Eigen::VectorXd& v, const Vec40& y_new) {
    const Eigen::VectorXd da = v.head(m_) - a_ref_;
    const double dd = da.squaredNorm();
    if (dd > 1e-12) {
      const Vec40 predicted_change = raw_model(v) - raw_model(a_ref_) + B_ * da;
      B_ += (y_new - y_acc_ - predicted_change) * da.transpose() / dd;
    }
  }

  void accept(int s, const Eigen::VectorXd& v, State&& trial, const Vec40& y_new,
              const std::vector<double>& act, double f_new) {
    ++res_.accepted;
    x_ = v;
    acc_ = std::move(trial);
    y_acc_ = y_new;
    acc_act_ = act;
    f_acc_ = f_new;
    a_ref_ = x_.head(m_);
    defect_ = y_acc_ - raw_model(x_);
    res_.pose = acc_.x;
    // The response model's Jacobian can be off by up to a factor 2 (another subdivision level,
    // muscles that interact): the full solves' own from the start.
    if (o_.fd_jacobian || (s == 0 && fd_due(false))) fd_update();
  }

  // Full solve s at the candidate, accepted on the actual against the predicted decrease, the
  // trust radius adapted; false (with res_.stop) when no step can lower the misfit.
  bool try_candidate(int s, const BoundedLsq& cand, double predicted) {
    const std::vector<double> act = to_rig(cand.x);
    State trial = acc_;
    const auto ts = Clock::now();
    const Settled st = full_solve(trial, act);
    ++res_.solves;
    const double solve_s = seconds_since(ts);
    if (s > 0) warm_solve_s_ = std::max(warm_solve_s_, solve_s);
    const Vec40 y_new = points_of(trial);
    const double f_new = actual_cost(y_new, cand.x);
    const double step = largest_change(cand.x, x_);
    bool accepted = s == 0;
    double rho = 1;
    if (s > 0) {
      if (!o_.fd_jacobian) broyden_update(cand.x, y_new);
      rho = (f_acc_ - f_new) / predicted;
      accepted = rho > 0.1;
      if (rho < 0.25)
        radius_ = 0.5 * step;
      else if (rho > 0.75 && step > 0.9 * radius_)
        radius_ = std::min(1.0, 2 * radius_);
    }
    say("full solve " + std::to_string(s + 1) + "/" + std::to_string(o_.max_solves) + ": " +
        fmt(solve_s, 1) + " s (" + std::to_string(st.iterations) + " Newton iterations, residual " +
        fmt(st.stats.residual_n, 5) + " N), rms misfit " + fmt(rms_of(y_new, cand.x), 4) + " ed" +
        (s == 0 ? std::string()
                : ", largest activation change " + fmt(step, 3) + ", actual/predicted decrease " +
                      fmt(rho, 2) + (accepted ? ": accepted" : ": rejected") + ", trust radius " +
                      fmt(radius_, 3)));
    if (accepted) accept(s, cand.x, std::move(trial), y_new, act, f_new);
    if (radius_ < o_.tolerance && fd_due(false)) {
      // Steps fail on the model's Jacobian: the full solves' own, and a fresh trust region.
      fd_update();
      radius_ = std::max(o_.trust_radius, o_.tolerance);
    }
    if (radius_ < o_.tolerance) {
      res_.converged = true;
      res_.stop = "settled: no step larger than " + fmt(o_.tolerance, 3) +
                  " lowers the full solves' misfit (trust radius " + fmt(radius_, 4) + ")";
      return false;
    }
    return true;
  }

  // Refinement with full static solves (see fit.hpp).
  void refine() {
    const auto t_ref = Clock::now();
    acc_ = rest_;
    y_acc_ = y0_;
    acc_act_.assign(rig_.muscles.size(), 0.0);
    res_.pose = rest_.x;
    workers_ = fd_workers(o_, m_);
    radius_ = std::max(o_.trust_radius, o_.tolerance);
    res_.stop = "no full solve (max_solves 0)";
    for (int s = 0; s < o_.max_solves; ++s) {
      if (s > 0 && seconds_since(t0_) + warm_solve_s_ > o_.time_limit_s) {
        res_.stop = "the time limit (" + fmt(o_.time_limit_s, 0) + " s)";
        say("time limit reached: refinement stopped after " + std::to_string(s) + " full solves");
        break;
      }
      BoundedLsq cand;
      double predicted = 0;
      if (s > 0) {
        if (!next_candidate(cand, predicted)) break;
      } else {
        cand.x = x_;
      }
      if (!try_candidate(s, cand, predicted)) break;
      if (s + 1 == o_.max_solves) res_.stop = "the solve budget (" + std::to_string(s + 1) + ")";
    }
    say("refinement: " + res_.stop);
    res_.refine_s = seconds_since(t_ref);
  }

  // The translation that best fits the points y (zero unless free).
  Vec2 best_translation(const Vec40& y) const {
    Vec2 t = Vec2::Zero();
    if (tr_) {
      Vec2 num = Vec2::Zero(), den = Vec2::Zero();
      for (int i = 0; i < kMouthPoints; ++i) {
        const Vec2 w = sw_.segment<2>(2 * i).array().square();
        num += w.cwiseProduct(tgt_.segment<2>(2 * i) - y.segment<2>(2 * i));
        den += w;
      }
      t = num.cwiseQuotient(den.cwiseMax(1e-30));
    }
    return t;
  }

  // Standard errors from the final Jacobian (the translation as fitted to the final pose).
  void standard_errors(const Vec40& y_full, const Vec2& t) {
    res_.standard_error.assign(rig_.muscles.size(), std::numeric_limits<double>::quiet_NaN());
    Eigen::VectorXd xs = x_, r;
    if (tr_) xs.segment<2>(m_) = t;
    Eigen::MatrixXd J;
    eval(xs, r, J);
    Vec40 rf = y_full - tgt_;
    for (int i = 0; i < kMouthPoints; ++i) rf.segment<2>(2 * i) += t;
    rf = sw_.cwiseProduct(rf);
    const int dof = 2 * kMouthPoints - n_;
    res_.sigma =
        dof > 0 ? std::sqrt(rf.squaredNorm() / dof) : std::numeric_limits<double>::quiet_NaN();
    if (dof > 0 && m_ > 0) {
      Eigen::MatrixXd H = J.transpose() * J;
      for (int j = 0; j < m_; ++j) H(j, j) += o_.regularisation;
      const Eigen::MatrixXd C = H.completeOrthogonalDecomposition().pseudoInverse();
      for (int j = 0; j < m_; ++j)
        res_.standard_error[res_.muscles[j]] = res_.sigma * std::sqrt(std::max(0.0, C(j, j)));
    }
  }

  // The result: the last accepted solve (the model's fit without one), its residuals and the
  // standard errors.
  void finish() {
    res_.activation = res_.solves > 0 ? acc_act_ : res_.model_activation;
    const Vec40 y_full = res_.solves > 0 ? y_acc_ : Vec40(model_points(x_));
    const Vec2 t = best_translation(y_full);
    res_.translation = t;
    res_.simulated = mouth_shape(*tissue_, res_.pose, cam_, kFrontalSize, kFrontalSize);
    if (res_.solves == 0) res_.simulated.points = unflatten(y_full);
    double ss = 0;
    for (int i = 0; i < kMouthPoints; ++i) {
      res_.residual[i] = (y_full.segment<2>(2 * i) + t - tgt_.segment<2>(2 * i)).norm();
      ss += res_.residual[i] * res_.residual[i];
    }
    res_.rms = std::sqrt(ss / kMouthPoints);
    standard_errors(y_full, t);
  }

  const std::shared_ptr<const Tissue> tissue_;
  const Rig& rig_;
  const FitTarget& target_;
  const FitOptions& o_;
  Clock::time_point t0_;
  FitResult res_;
  std::vector<const MuscleResponse*> resp_;
  int m_ = 0, n_ = 0;  // fitted muscles; unknowns (with the translation)
  bool tr_ = false;    // free translation
  int cap_ = 1;
  std::shared_ptr<const Model> sim_model_;
  std::unique_ptr<Simulator> sim_;
  State rest_;
  Camera cam_;
  Vec40 y0_, tgt_, sw_;
  Eigen::VectorXd lo_, hi_, x_;
  Vec40 defect_ = Vec40::Zero();
  Eigen::MatrixXd B_;
  Eigen::VectorXd a_ref_;
  // The refinement.
  State acc_;  // the last accepted full solve
  Vec40 y_acc_;
  std::vector<double> acc_act_;
  double f_acc_ = 0;
  double warm_solve_s_ = 0;  // the slowest warm-started solve so far
  Eigen::VectorXd x_fd_;     // where the finite-difference Jacobian was last made (empty: not yet)
  int workers_ = 1;
  std::vector<std::unique_ptr<Simulator>> fd_sims_;  // for the workers beyond the first
  double radius_ = 0;
};

}  // namespace

FitResult fit_activations(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                          const ResponseModel& model, const FitTarget& target,
                          const FitOptions& options) {
  return ActivationFit(std::move(tissue), rig, target, options).run(model);
}

}  // namespace sabiom
