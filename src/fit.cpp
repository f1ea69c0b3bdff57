// Fitting muscle activations to a mouth shape (fit.hpp).
#include <Eigen/Dense>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <sabiom/error.hpp>
#include <sabiom/expression.hpp>
#include <sabiom/fit.hpp>
#include <sabiom/simulator.hpp>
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
  auto model = std::make_shared<const Model>(tissue, rig.loads(), opt);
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
  auto sim_model = std::make_shared<const Model>(tissue, rig.loads(), opt);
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

  // Refinement with full static solves.
  const auto t_ref = Clock::now();
  State state = rest;
  Vec40 y_full = y0;
  std::vector<double> solved_act(rig.muscles.size(), 0.0);
  res.pose = rest.x;
  // The full solves' Jacobian at x (solved: `state`, `y_full`, activations `act`).
  auto fd_update = [&](const std::vector<double>& act) {
    // The full solves' Jacobian by forward differences (backward near 1), each solve
    // warm-started from this pose; B makes the model's Jacobian at a_ref equal to it.
    const auto tj = Clock::now();
    for (int j = 0; j < m; ++j) {
      const double h = x[j] > 1 - options.fd_step ? -options.fd_step : options.fd_step;
      std::vector<double> ah = act;
      ah[res.muscles[j]] = std::clamp(x[j] + h, 0.0, 1.0);
      State sh = state;
      const Controls ch = make_controls(rig, ah);
      const StepStats sth = solve_static_ramped(sim, sh, ch, increments_to(rig, sh, ch));
      res.worst_residual_n = std::max(res.worst_residual_n, sth.residual_n);
      ++res.jacobian_solves;
      const Vec40 yh = flatten(mouth_shape(*tissue, sh.x, cam, kFrontalSize, kFrontalSize).points);
      B.col(j) = (yh - y_full) / (ah[res.muscles[j]] - x[j]) - resp[j]->derivative(x[j]);
    }
    say("full-solve Jacobian: " + std::to_string(m) + " solves, " + fmt(seconds_since(tj), 1) +
        " s");
  };
  bool polished = false;
  double warm_solve_s = 0;
  for (int s = 0; s < options.max_solves; ++s) {
    if (s > 0 && seconds_since(t0) > options.time_limit_s) {
      say("time limit reached: refinement stopped after " + std::to_string(s) + " full solves");
      break;
    }
    const std::vector<double> act = to_rig(x);
    const Controls c = make_controls(rig, act);
    const auto ts = Clock::now();
    StepStats st;
    try {
      st = solve_static_ramped(sim, state, c, increments_to(rig, state, c));
    } catch (const SimulationError&) {
      state = rest;  // the warm start failed: ramp from rest
      st = solve_static_ramped(sim, state, c, increments_to(rig, state, c));
    }
    ++res.solves;
    res.worst_residual_n = std::max(res.worst_residual_n, st.residual_n);
    solved_act = act;
    res.pose = state.x;
    const Vec40 y_prev = y_full;
    y_full = flatten(mouth_shape(*tissue, state.x, cam, kFrontalSize, kFrontalSize).points);
    if (s > 0 && !options.fd_jacobian) {
      // Broyden: make the corrected model's change from the last solve match the full solves'.
      const Eigen::VectorXd da = x.head(m) - a_ref;
      const double dd = da.squaredNorm();
      if (dd > 1e-12) {
        const Vec40 predicted = raw_model(x) - raw_model(a_ref) + B * da;
        B += (y_full - y_prev - predicted) * da.transpose() / dd;
      }
    }
    a_ref = x.head(m);
    defect = y_full - raw_model(x);
    if (options.fd_jacobian) fd_update(act);
    BoundedLsq next = bounded_least_squares(eval, x, lo, hi, options.regularisation);
    double move = 0;
    for (int j = 0; j < m; ++j) move = std::max(move, std::abs(next.x[j] - x[j]));
    if (s > 0) warm_solve_s = std::max(warm_solve_s, seconds_since(ts));
    if (move < options.tolerance && options.fd_polish && !options.fd_jacobian && !polished &&
        seconds_since(t0) + m * warm_solve_s < options.time_limit_s) {
      // Settled on the model's Jacobian: check with the full solves' own before stopping.
      polished = true;
      fd_update(act);
      next = bounded_least_squares(eval, x, lo, hi, options.regularisation);
      move = 0;
      for (int j = 0; j < m; ++j) move = std::max(move, std::abs(next.x[j] - x[j]));
    }
    {
      Eigen::VectorXd r = sw.cwiseProduct(y_full - tgt);
      if (tr) {
        Eigen::VectorXd rr = r;
        for (int i = 0; i < kMouthPoints; ++i)
          rr.segment<2>(2 * i) += sw.segment<2>(2 * i).cwiseProduct(x.segment<2>(m));
        r = rr;
      }
      say("full solve " + std::to_string(s + 1) + "/" + std::to_string(options.max_solves) + ": " +
          fmt(seconds_since(ts), 1) + " s, residual force " + fmt(st.residual_n, 5) +
          " N, rms misfit " + fmt(std::sqrt(r.squaredNorm() / kMouthPoints), 4) +
          " ed, largest activation change next " + fmt(move, 3));
    }
    if (move < options.tolerance) {
      res.converged = true;
      break;
    }
    x = next.x;
  }
  res.refine_s = seconds_since(t_ref);
  res.activation = res.solves > 0 ? solved_act : res.model_activation;
  if (res.solves == 0) y_full = model_points(x);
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
  return res;
}

}  // namespace sabiom
