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

BoundedLsq bounded_least_squares(
    const std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::MatrixXd&)>& eval,
    Eigen::VectorXd x, const Eigen::VectorXd& lo, const Eigen::VectorXd& hi, double lambda,
    int max_iterations) {
  const Eigen::Index n = x.size();
  if (lo.size() != n || hi.size() != n) throw Error("bounded_least_squares: bounds of wrong size");
  Eigen::VectorXd reg(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!(lo[i] <= hi[i])) throw Error("bounded_least_squares: empty bounds");
    reg[i] = std::isfinite(lo[i]) && std::isfinite(hi[i]) ? lambda : 0.0;
  }
  auto clamp = [&](Eigen::VectorXd v) {
    for (Eigen::Index i = 0; i < n; ++i) v[i] = std::clamp(v[i], lo[i], hi[i]);
    return v;
  };
  Eigen::VectorXd r;
  Eigen::MatrixXd J;
  auto cost_of = [&](const Eigen::VectorXd& v, Eigen::VectorXd& rv, Eigen::MatrixXd& Jv) {
    eval(v, rv, Jv);
    return 0.5 * rv.squaredNorm() + 0.5 * (reg.array() * v.array().square()).sum();
  };
  x = clamp(x);
  double cost = cost_of(x, r, J);
  BoundedLsq out;
  int it = 0;
  for (; it < max_iterations; ++it) {
    const Eigen::VectorXd g = J.transpose() * r + reg.cwiseProduct(x);
    Eigen::MatrixXd H = J.transpose() * J;
    H.diagonal() += reg;
    std::vector<Eigen::Index> free;
    const double eps = 1e-12;
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool at_lo = x[i] <= lo[i] + eps && g[i] > 0;
      const bool at_hi = x[i] >= hi[i] - eps && g[i] < 0;
      if (!at_lo && !at_hi) free.push_back(i);
    }
    double pg = 0;
    for (Eigen::Index i : free) pg = std::max(pg, std::abs(g[i]));
    if (free.empty() || pg < 1e-14) break;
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
    bool accepted = false;
    Eigen::VectorXd xn, rn;
    Eigen::MatrixXd Jn;
    double cn = cost;
    // Projected Newton step with backtracking; then projected gradient as a fallback.
    for (int pass = 0; pass < 2 && !accepted; ++pass) {
      Eigen::VectorXd dir = d;
      if (pass == 1) {
        dir = -g;
        for (Eigen::Index i = 0; i < n; ++i) {
          if ((x[i] <= lo[i] + eps && g[i] > 0) || (x[i] >= hi[i] - eps && g[i] < 0)) dir[i] = 0;
        }
        const double curv = dir.dot(H * dir);
        if (!(curv > 0)) break;
        dir *= dir.squaredNorm() / curv;
      }
      double t = 1;
      for (int ls = 0; ls < 40; ++ls, t *= 0.5) {
        xn = clamp(x + t * dir);
        cn = cost_of(xn, rn, Jn);
        if (cn <= cost - 1e-4 * std::abs(g.dot(x - xn))) {
          accepted = true;
          break;
        }
      }
    }
    if (!accepted) break;
    const double step = (xn - x).lpNorm<Eigen::Infinity>();
    const double drop = cost - cn;
    x = xn;
    r = rn;
    J = Jn;
    cost = cn;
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

FitResult fit_activations(std::shared_ptr<const Tissue> tissue, const Rig& rig,
                          const ResponseModel& model, const FitTarget& target,
                          const FitOptions& options) {
  const auto t0 = Clock::now();
  auto say = [&](const std::string& s) {
    if (options.progress) options.progress(s);
  };
  FitResult res;
  res.muscles = options.muscles;
  if (res.muscles.empty())
    for (int k = 0; k < static_cast<int>(rig.muscles.size()); ++k) res.muscles.push_back(k);
  const int m = static_cast<int>(res.muscles.size());
  std::vector<const MuscleResponse*> resp;
  for (int k : res.muscles) {
    if (k < 0 || k >= static_cast<int>(rig.muscles.size()))
      throw Error("fit: muscle index " + std::to_string(k) + " out of range");
    const MuscleResponse* r = model.find(rig.muscles[k].name);
    if (r == nullptr)
      throw Error("fit: the response model has no response for muscle '" + rig.muscles[k].name +
                  "'");
    resp.push_back(r);
  }
  if (!(options.regularisation >= 0)) throw Error("fit: the regularisation must be >= 0");
  if (options.max_solves < 0) throw Error("fit: max_solves must be >= 0");

  DynamicsOptions opt = options.dynamics;
  opt.integrator = Integrator::Static;
  const int cap = std::max(1, opt.newton_max_iterations);  // per load step
  opt.newton_max_iterations = std::clamp(options.solve_chunk, 1, cap);
  auto sim_model = rig.model(tissue, opt);
  Simulator sim(sim_model);
  const State rest = rest_state(*sim_model);
  const Camera cam = frontal_camera(*tissue);
  const MouthShape rest_shape = mouth_shape(*tissue, rest.x, cam, kFrontalSize, kFrontalSize);
  const Vec40 y0 = flatten(rest_shape.points);
  Vec40 tgt = flatten(target.expression.points);
  if (target.neutral) tgt = y0 + (tgt - flatten(target.neutral->points));
  res.target = unflatten(tgt);
  Vec40 sw;
  bool any_weight = false;
  for (double w : target.weights) any_weight = any_weight || w != 0;
  for (int i = 0; i < kMouthPoints; ++i) {
    const double w = any_weight ? target.weights[i] : 1.0;
    if (!(w >= 0) || !std::isfinite(w)) throw Error("fit: point weights must be finite, >= 0");
    sw.segment<2>(2 * i).setConstant(std::sqrt(w));
  }
  const bool tr = target.free_translation;
  const int n = m + (tr ? 2 : 0);
  Eigen::VectorXd lo(n), hi(n), x(n);
  for (int j = 0; j < m; ++j) {
    lo[j] = 0;
    hi[j] = 1;
    x[j] = 0.1;
  }
  for (int j = m; j < n; ++j) {
    lo[j] = -std::numeric_limits<double>::infinity();
    hi[j] = std::numeric_limits<double>::infinity();
    x[j] = 0;
  }
  // The model: y0 + sum of the muscles' responses, shifted by the last full solve's misfit
  // (`defect`) and corrected to first order by `B` (Broyden updates from the full solves) about
  // the last solved activations `a_ref`.
  Vec40 defect = Vec40::Zero();
  Eigen::MatrixXd B = Eigen::MatrixXd::Zero(2 * kMouthPoints, m);
  Eigen::VectorXd a_ref = Eigen::VectorXd::Zero(m);
  auto raw_model = [&](const Eigen::VectorXd& v) {
    Vec40 y = y0;
    for (int j = 0; j < m; ++j) y += resp[j]->displacement(v[j]);
    return y;
  };
  auto model_points = [&](const Eigen::VectorXd& v) {
    return Vec40(raw_model(v) + defect + B * (v.head(m) - a_ref));
  };
  auto eval = [&](const Eigen::VectorXd& v, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
    Vec40 y = model_points(v);
    if (tr)
      for (int i = 0; i < kMouthPoints; ++i) y.segment<2>(2 * i) += v.segment<2>(m);
    r = sw.cwiseProduct(y - tgt);
    J.setZero(2 * kMouthPoints, n);
    for (int j = 0; j < m; ++j) J.col(j) = sw.cwiseProduct(resp[j]->derivative(v[j]) + B.col(j));
    if (tr) {
      for (int i = 0; i < kMouthPoints; ++i) {
        J(2 * i, m) = sw[2 * i];
        J(2 * i + 1, m + 1) = sw[2 * i + 1];
      }
    }
  };
  auto to_rig = [&](const Eigen::VectorXd& v) {
    std::vector<double> a(rig.muscles.size(), 0.0);
    for (int j = 0; j < m; ++j) a[res.muscles[j]] = std::clamp(v[j], 0.0, 1.0);
    return a;
  };
  BoundedLsq fit = bounded_least_squares(eval, x, lo, hi, options.regularisation);
  x = fit.x;
  res.model_activation = to_rig(x);
  {
    Eigen::VectorXd r;
    Eigen::MatrixXd J;
    eval(x, r, J);
    res.model_rms = std::sqrt(r.squaredNorm() / kMouthPoints);
  }
  res.fit_s = seconds_since(t0);
  say("response-model fit: rms misfit " + fmt(res.model_rms, 4) + " ed (" +
      std::to_string(fit.iterations) + " iterations, " + fmt(res.fit_s, 2) + " s)");

  // Refinement with full static solves (see fit.hpp).
  const auto t_ref = Clock::now();
  auto points_of = [&](const State& s) {
    return flatten(mouth_shape(*tissue, s.x, cam, kFrontalSize, kFrontalSize).points);
  };
  // A full solve from `s` (ramped as static_pose, from rest again if the warm start fails).
  // A full solve from `s` on `on` (ramped as static_pose, from rest again if the warm start
  // fails); `full_solve` on the fit's simulator, counted.
  auto solve_on = [&](Simulator& on, State& s, const std::vector<double>& act) {
    const Controls c = make_controls(rig, act);
    try {
      return solve_settled(on, s, c, increments_to(rig, s, c), points_of, options.settle_ed, cap);
    } catch (const SimulationError&) {
      s = rest;
      return solve_settled(on, s, c, increments_to(rig, s, c), points_of, options.settle_ed, cap);
    }
  };
  auto count = [&](const Settled& st) {
    res.worst_residual_n = std::max(res.worst_residual_n, st.stats.residual_n);
    res.newton_iterations += st.iterations;
  };
  auto full_solve = [&](State& s, const std::vector<double>& act) {
    const Settled st = solve_on(sim, s, act);
    count(st);
    return st;
  };
  // The cost of a full solve's points y at x (the translation and the Tikhonov term from x).
  auto actual_cost = [&](const Vec40& y, const Eigen::VectorXd& v) {
    Vec40 yt = y;
    if (tr)
      for (int i = 0; i < kMouthPoints; ++i) yt.segment<2>(2 * i) += v.segment<2>(m);
    return 0.5 * sw.cwiseProduct(yt - tgt).squaredNorm() +
           0.5 * options.regularisation * v.head(m).squaredNorm();
  };
  auto rms_of = [&](const Vec40& y, const Eigen::VectorXd& v) {
    Vec40 yt = y;
    if (tr)
      for (int i = 0; i < kMouthPoints; ++i) yt.segment<2>(2 * i) += v.segment<2>(m);
    return std::sqrt(sw.cwiseProduct(yt - tgt).squaredNorm() / kMouthPoints);
  };
  auto largest_change = [&](const Eigen::VectorXd& a, const Eigen::VectorXd& b) {
    return m > 0 ? (a.head(m) - b.head(m)).lpNorm<Eigen::Infinity>() : 0.0;
  };
  State acc = rest;  // the last accepted full solve
  Vec40 y_acc = y0;
  std::vector<double> acc_act(rig.muscles.size(), 0.0);
  double f_acc = 0;
  res.pose = rest.x;
  double warm_solve_s = 0;  // the slowest warm-started solve so far
  Eigen::VectorXd x_fd;     // where the finite-difference Jacobian was last made (empty: not yet)
  // The full solves' Jacobian at the accepted point by finite differences (backward near 1),
  // each solve warm-started from it; B makes the model's Jacobian at a_ref equal to it.
  const int workers = std::max(
      1, std::min(m, options.workers > 0
                         ? options.workers
                         : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()))));
  std::vector<std::unique_ptr<Simulator>> fd_sims;  // for the workers beyond the first
  auto fd_update = [&] {
    const auto tj = Clock::now();
    while (static_cast<int>(fd_sims.size()) + 1 < workers)
      fd_sims.push_back(std::make_unique<Simulator>(sim_model));
    // The muscles held firmly at a bound keep the model's column: a column off by a factor 2
    // does not turn their gradient around.
    std::vector<int> cols;
    {
      Eigen::VectorXd r;
      Eigen::MatrixXd J;
      eval(x, r, J);
      for (int j = 0; j < m; ++j) {
        const double g = J.col(j).dot(r), h = J.col(j).squaredNorm() + options.regularisation;
        const double push = x[j] <= 1e-9 ? g / h : x[j] >= 1 - 1e-9 ? -g / h : 0.0;
        if (options.fd_jacobian || !(push > options.fd_held_push)) cols.push_back(j);
      }
    }
    const int nc = static_cast<int>(cols.size());
    std::vector<Vec40> yh(m);
    std::vector<double> dh(m, 0.0);
    std::vector<Settled> stats(m);
    std::vector<char> made(m, 0);
    std::atomic<int> next{0};
    std::mutex mutex;  // warm_solve_s and the first error
    std::exception_ptr error;
    auto work = [&](Simulator& on) {
      for (int q = next++; q < nc; q = next++) {
        const int j = cols[q];
        {
          std::lock_guard<std::mutex> lock(mutex);
          if (error || seconds_since(t0) + warm_solve_s > options.time_limit_s) return;
        }
        try {
          const double h = x[j] > 1 - options.fd_step ? -options.fd_step : options.fd_step;
          std::vector<double> ah = acc_act;
          ah[res.muscles[j]] = std::clamp(x[j] + h, 0.0, 1.0);
          State sh = acc;
          const auto ts = Clock::now();
          stats[j] = solve_on(on, sh, ah);
          yh[j] = points_of(sh);
          dh[j] = ah[res.muscles[j]] - x[j];
          made[j] = 1;
          std::lock_guard<std::mutex> lock(mutex);
          warm_solve_s = std::max(warm_solve_s, seconds_since(ts));
        } catch (...) {
          std::lock_guard<std::mutex> lock(mutex);
          if (!error) error = std::current_exception();
          return;
        }
      }
    };
    std::vector<std::thread> pool;
    for (int w = 1; w < workers; ++w) pool.emplace_back(work, std::ref(*fd_sims[w - 1]));
    work(sim);
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
    int done = 0;
    for (int j = 0; j < m; ++j) {
      if (!made[j]) continue;
      count(stats[j]);
      ++res.jacobian_solves;
      ++done;
      B.col(j) = (yh[j] - y_acc) / dh[j] - resp[j]->derivative(x[j]);
    }
    x_fd = x;
    say("full-solve Jacobian: " + std::to_string(done) + " solves" +
        (nc < m ? ", " + std::to_string(m - nc) + " muscles held at a bound keep the model's"
                : std::string()) +
        (done < nc ? " (time limit: " + std::to_string(nc - done) + " more kept the model's)"
                   : std::string()) +
        ", " + std::to_string(workers) + " at a time, " + fmt(seconds_since(tj), 1) + " s");
  };
  // Whether a finite-difference Jacobian is worth making now: none yet, or (`moved`) the
  // accepted point has moved by more than fd_step since the last; and the time limit leaves room.
  auto fd_due = [&](bool moved) {
    return options.fd_polish && !options.fd_jacobian && m > 0 &&
           (x_fd.size() == 0 || (moved && largest_change(x, x_fd) > options.fd_step)) &&
           seconds_since(t0) + (m + 1) * warm_solve_s < options.time_limit_s;
  };
  double radius = std::max(options.trust_radius, options.tolerance);
  res.stop = "no full solve (max_solves 0)";
  for (int s = 0; s < options.max_solves; ++s) {
    if (s > 0 && seconds_since(t0) + warm_solve_s > options.time_limit_s) {
      res.stop = "the time limit (" + fmt(options.time_limit_s, 0) + " s)";
      say("time limit reached: refinement stopped after " + std::to_string(s) + " full solves");
      break;
    }
    // The candidate: the model's optimum, within the trust region once a solve is accepted.
    BoundedLsq cand;
    double move = 0, predicted = 0;
    if (s > 0) {
      BoundedLsq best = bounded_least_squares(eval, x, lo, hi, options.regularisation);
      move = largest_change(best.x, x);
      if (move < options.tolerance && fd_due(true)) {
        // Settled on the model's Jacobian: check with the full solves' own before stopping.
        fd_update();
        best = bounded_least_squares(eval, x, lo, hi, options.regularisation);
        move = largest_change(best.x, x);
      }
      if (move < options.tolerance) {
        res.converged = true;
        res.stop = "settled: the model's optimum is within " + fmt(options.tolerance, 3) +
                   " of the last accepted solve";
        break;
      }
      cand = best;
      if (move > radius) {
        Eigen::VectorXd lo_t = lo, hi_t = hi;
        for (int j = 0; j < m; ++j) {
          lo_t[j] = std::max(lo[j], x[j] - radius);
          hi_t[j] = std::min(hi[j], x[j] + radius);
        }
        cand = bounded_least_squares(eval, x, lo_t, hi_t, options.regularisation);
      }
      predicted = f_acc - cand.cost;  // the model matches the accepted solve at x
      if (!(predicted > 1e-14 * std::max(f_acc, 1e-30))) {
        res.converged = true;
        res.stop = "settled: the model predicts no decrease";
        break;
      }
    } else {
      cand.x = x;
    }
    const std::vector<double> act = to_rig(cand.x);
    State trial = acc;
    const auto ts = Clock::now();
    const Settled st = full_solve(trial, act);
    ++res.solves;
    const double solve_s = seconds_since(ts);
    if (s > 0) warm_solve_s = std::max(warm_solve_s, solve_s);
    const Vec40 y_new = points_of(trial);
    const double f_new = actual_cost(y_new, cand.x);
    const double step = largest_change(cand.x, x);
    bool accept = s == 0;
    double rho = 1;
    if (s > 0) {
      if (!options.fd_jacobian) {
        // Broyden: make the corrected model's change from the accepted solve match the full
        // solves'.
        const Eigen::VectorXd da = cand.x.head(m) - a_ref;
        const double dd = da.squaredNorm();
        if (dd > 1e-12) {
          const Vec40 predicted_change = raw_model(cand.x) - raw_model(a_ref) + B * da;
          B += (y_new - y_acc - predicted_change) * da.transpose() / dd;
        }
      }
      rho = (f_acc - f_new) / predicted;
      accept = rho > 0.1;
      if (rho < 0.25)
        radius = 0.5 * step;
      else if (rho > 0.75 && step > 0.9 * radius)
        radius = std::min(1.0, 2 * radius);
    }
    say("full solve " + std::to_string(s + 1) + "/" + std::to_string(options.max_solves) + ": " +
        fmt(solve_s, 1) + " s (" + std::to_string(st.iterations) + " Newton iterations, residual " +
        fmt(st.stats.residual_n, 5) + " N), rms misfit " + fmt(rms_of(y_new, cand.x), 4) + " ed" +
        (s == 0 ? std::string()
                : ", largest activation change " + fmt(step, 3) + ", actual/predicted decrease " +
                      fmt(rho, 2) + (accept ? ": accepted" : ": rejected") + ", trust radius " +
                      fmt(radius, 3)));
    if (accept) {
      ++res.accepted;
      x = cand.x;
      acc = std::move(trial);
      y_acc = y_new;
      acc_act = act;
      f_acc = f_new;
      a_ref = x.head(m);
      defect = y_acc - raw_model(x);
      res.pose = acc.x;
      // The response model's Jacobian can be off by up to a factor 2 (another subdivision level,
      // muscles that interact): the full solves' own from the start.
      if (options.fd_jacobian || (s == 0 && fd_due(false))) fd_update();
    }
    if (radius < options.tolerance && fd_due(false)) {
      // Steps fail on the model's Jacobian: the full solves' own, and a fresh trust region.
      fd_update();
      radius = std::max(options.trust_radius, options.tolerance);
    }
    if (radius < options.tolerance) {
      res.converged = true;
      res.stop = "settled: no step larger than " + fmt(options.tolerance, 3) +
                 " lowers the full solves' misfit (trust radius " + fmt(radius, 4) + ")";
      break;
    }
    if (s + 1 == options.max_solves) res.stop = "the solve budget (" + std::to_string(s + 1) + ")";
  }
  say("refinement: " + res.stop);
  res.refine_s = seconds_since(t_ref);
  res.activation = res.solves > 0 ? acc_act : res.model_activation;
  const Vec40 y_full = res.solves > 0 ? y_acc : Vec40(model_points(x));
  // The translation that best fits the final pose.
  Vec2 t = Vec2::Zero();
  if (tr) {
    Vec2 num = Vec2::Zero(), den = Vec2::Zero();
    for (int i = 0; i < kMouthPoints; ++i) {
      const Vec2 w = sw.segment<2>(2 * i).array().square();
      num += w.cwiseProduct(tgt.segment<2>(2 * i) - y_full.segment<2>(2 * i));
      den += w;
    }
    t = num.cwiseQuotient(den.cwiseMax(1e-30));
  }
  res.translation = t;
  res.simulated = mouth_shape(*tissue, res.pose, cam, kFrontalSize, kFrontalSize);
  if (res.solves == 0) res.simulated.points = unflatten(y_full);
  double ss = 0;
  for (int i = 0; i < kMouthPoints; ++i) {
    res.residual[i] = (y_full.segment<2>(2 * i) + t - tgt.segment<2>(2 * i)).norm();
    ss += res.residual[i] * res.residual[i];
  }
  res.rms = std::sqrt(ss / kMouthPoints);
  // Standard errors from the final Jacobian (the translation as fitted to the final pose).
  res.standard_error.assign(rig.muscles.size(), std::numeric_limits<double>::quiet_NaN());
  {
    Eigen::VectorXd xs = x, r;
    if (tr) xs.segment<2>(m) = t;
    Eigen::MatrixXd J;
    eval(xs, r, J);
    Vec40 rf = y_full - tgt;
    for (int i = 0; i < kMouthPoints; ++i) rf.segment<2>(2 * i) += t;
    rf = sw.cwiseProduct(rf);
    const int dof = 2 * kMouthPoints - n;
    res.sigma =
        dof > 0 ? std::sqrt(rf.squaredNorm() / dof) : std::numeric_limits<double>::quiet_NaN();
    if (dof > 0 && m > 0) {
      Eigen::MatrixXd H = J.transpose() * J;
      for (int j = 0; j < m; ++j) H(j, j) += options.regularisation;
      const Eigen::MatrixXd C = H.completeOrthogonalDecomposition().pseudoInverse();
      for (int j = 0; j < m; ++j)
        res.standard_error[res.muscles[j]] = res.sigma * std::sqrt(std::max(0.0, C(j, j)));
    }
  }
  return res;
}

}  // namespace sabiom
