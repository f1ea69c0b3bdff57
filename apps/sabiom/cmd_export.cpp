// `sabiom export`: the face for animators. Morph targets at the static apex of each expression
// and of each muscle alone at full activation, weight animations, PC2 point caches of simulated
// expressions with the neutral OBJ, and per-frame JSON records (sabiom/io/export.hpp).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct ExportArgs {
  FaceArgs face;
  std::string rig;                       // empty: the default rig
  std::vector<std::string> expressions;  // empty: the shipped ones except neutral
  std::vector<std::string> muscles = {"all"};
  double fps = 30;              // frames per second of the simulated animations [1/s]
  double duration_s = 0;        // 0: each expression's own [s]
  double dt_s = 0.005;          // backward Euler time step, rounded down to divide a frame [s]
  double tolerance_n = 1e-4;    // Newton tolerance, largest residual force [N]
  int max_iterations = 100;     // Newton iterations per solve at most
  std::string weights = "fit";  // fit | activation
  bool arkit = true;
  int threads = 1;  // force loops and back-substitutions (0: all cores)
  bool quiet = false;
  std::string out;
};

// ExportProgress: one rewritten line on a terminal, plain lines otherwise.
class ExportProgress {
 public:
  explicit ExportProgress(bool quiet) : quiet_(quiet), tty_(isatty(fileno(stderr)) != 0) {}
  ExportProgress(const ExportProgress&) = delete;
  ExportProgress& operator=(const ExportProgress&) = delete;
  ~ExportProgress() { end(); }
  void line(const std::string& s) {
    if (quiet_) return;
    end();
    std::cerr << "sabiom: " << s << std::endl;
  }
  // Step `i` (1-based) of `n` of a task; on a terminal a bar, else a line every tenth.
  void step(const std::string& task, int i, int n) {
    if (quiet_) return;
    if (tty_) {
      const int width = 30, fill = n > 0 ? width * i / n : width;
      std::cerr << "\rsabiom: " << task << " [" << std::string(fill, '#')
                << std::string(width - fill, '.') << "] " << i << "/" << n << "\x1b[K"
                << std::flush;
      open_ = true;
      if (i == n) end();
    } else if (i == n || i == 1 || (n >= 10 && i % (n / 10) == 0)) {
      std::cerr << "sabiom: " << task << " " << i << "/" << n << std::endl;
    }
  }

 private:
  void end() {
    if (open_) std::cerr << "\n";
    open_ = false;
  }
  bool quiet_, tty_, open_ = false;
};

struct SolveStats {
  int solves = 0, unconverged = 0;
  double worst_residual_n = 0;
  void note(const StepStats& st) {
    ++solves;
    worst_residual_n = std::max(worst_residual_n, st.residual_n);
    if (!st.converged) ++unconverged;
  }
};

std::string stats_note(const std::string& what, const SolveStats& s, double tolerance) {
  std::ostringstream o;
  o << (s.worst_residual_n > 1e-2 ? "warning: " : "note: ") << what << ": " << s.unconverged
    << " of " << s.solves << " solves stopped short of the Newton tolerance " << tolerance
    << " N (largest residual " << s.worst_residual_n << " N)";
  return o.str();
}

// A morph target to compute: a name and the activation of every rig muscle.
struct TargetSpec {
  std::string name, kind;
  std::vector<double> activation;
  std::vector<double> base;  // non-empty: the target is rest + pose(activation) - pose(base)
};

int run_export(const ExportArgs& a) {
  const auto t_start = Clock::now();
  ExportProgress progress(a.quiet);
  if (a.weights != "fit" && a.weights != "activation")
    throw Error("--weights '" + a.weights + "': choose fit or activation");
  if (!(a.fps > 0) || !std::isfinite(a.fps)) throw Error("--fps must be > 0");
  if (!(a.dt_s > 0) || !std::isfinite(a.dt_s)) throw Error("--dt must be > 0");
  if (!(a.tolerance_n > 0)) throw Error("--tolerance must be > 0");
  if (a.max_iterations < 1) throw Error("--max-iterations must be >= 1");

  // Expressions: loaded (and their names checked) before the tissue is built.
  std::vector<std::string> expr_names = a.expressions;
  if (expr_names.empty()) {
    for (const std::string& n : builtin_expressions())
      if (n != "neutral") expr_names.push_back(n);
  }
  std::vector<Expression> exprs;
  std::set<std::string> seen;
  for (const std::string& n : expr_names) {
    if (n.empty()) throw Error("--expressions: empty name in the list");
    exprs.push_back(load_expression(find_expression(n)));
    if (!seen.insert(exprs.back().name).second)
      throw Error("--expressions: expression '" + exprs.back().name + "' is given twice");
  }

  progress.line("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<Tissue>(a.face.build());
  const Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  const std::size_t nm = rig.muscles.size();
  std::vector<Timeline> timelines;
  for (const Expression& e : exprs) timelines.emplace_back(rig, e);

  // Muscle (and group) targets.
  std::vector<TargetSpec> muscle_targets;
  auto add_group = [&](const std::string& name, const std::string& context) {
    for (const TargetSpec& t : muscle_targets)
      if (t.name == name) throw Error(context + ": muscle '" + name + "' is given twice");
    const std::vector<int> ks = rig.resolve(name, context);
    TargetSpec t{name, ks.size() == 1 ? "muscle" : "group", std::vector<double>(nm, 0.0), {}};
    for (int k : ks) t.activation[k] = 1.0;
    muscle_targets.push_back(std::move(t));
  };
  const bool all = a.muscles.size() == 1 && a.muscles[0] == "all";
  const bool none = a.muscles.size() == 1 && a.muscles[0] == "none";
  if (all) {
    for (const Muscle& m : rig.muscles) add_group(m.name, "--muscles");
    if (a.arkit) {
      // The groups the ARKit aliases need (mentalis, orbicularis_oris), when the rig has them.
      for (const MorphAlias& al : arkit_alias_table()) {
        if (rig.find(al.target) >= 0) continue;
        bool known = false;
        for (const Muscle& m : rig.muscles) known = known || m.name.rfind(al.target + ".", 0) == 0;
        bool have = false;
        for (const TargetSpec& t : muscle_targets) have = have || t.name == al.target;
        if (known && !have) add_group(al.target, "--muscles");
      }
      // The ARKit shapes that are combinations of muscles, when the rig has their muscles.
      for (const ArkitShape& shape : arkit_shape_table()) {
        if (auto act = arkit_shape_activation(rig, shape))
          muscle_targets.push_back({shape.name, "arkit", act->activation, act->base});
      }
    }
  } else if (!none) {
    for (const std::string& n : a.muscles) {
      if (n == "all" || n == "none")
        throw Error("--muscles: '" + n + "' stands alone (all, none, or a list of muscles)");
      add_group(n, "--muscles");
    }
  }
  for (const TargetSpec& t : muscle_targets) {
    for (const Expression& e : exprs)
      if (e.name == t.name)
        throw Error("expression '" + e.name + "' has the name of a muscle target");
  }

  // Static apex poses, memoised by activation vector (kiss and orbicularis_oris coincide).
  auto static_model = rig.model(tissue, static_options(a.tolerance_n, a.max_iterations, a.threads));
  Simulator static_sim(static_model);
  std::map<std::vector<double>, std::vector<Vec3>> apex_cache;
  SolveStats static_stats;
  auto apex = [&](const std::vector<double>& act) -> const std::vector<Vec3>& {
    auto it = apex_cache.find(act);
    if (it != apex_cache.end()) return it->second;
    StepStats st;
    const Eigen::VectorXd x = static_pose(static_sim, rig, act, {}, 0.25, &st);
    static_stats.note(st);
    return apex_cache.emplace(act, skin_positions(*tissue, x)).first->second;
  };

  const auto t_static = Clock::now();
  progress.line("static apex poses: " + std::to_string(exprs.size()) + " expressions, " +
                std::to_string(muscle_targets.size()) + " muscle targets, " +
                std::to_string(tissue->num_nodes()) + " nodes");
  FaceExport fx;
  const TriMesh skin = tissue->surface(Surface::Skin);
  fx.neutral = skin.positions;
  fx.triangles = skin.triangles;
  fx.uv = skin.uv;
  fx.arkit_aliases = a.arkit;
  fx.parts = teeth_parts(*static_model, rig);
  const int total_static = static_cast<int>(exprs.size() + muscle_targets.size());
  int done = 0;
  std::vector<std::vector<double>> apex_acts;
  for (std::size_t e = 0; e < exprs.size(); ++e) {
    apex_acts.push_back(timelines[e].at(timelines[e].last_key_s()));
    ExpressionPoses p;
    p.name = exprs[e].name;
    p.apex = apex(apex_acts.back());
    fx.expressions.push_back(std::move(p));
    progress.step("apex poses", ++done, total_static);
  }
  for (const TargetSpec& t : muscle_targets) {
    std::vector<Vec3> pose = apex(t.activation);
    if (!t.base.empty()) {
      const std::vector<Vec3>& base = apex(t.base);
      for (std::size_t v = 0; v < pose.size(); ++v) pose[v] = fx.neutral[v] + pose[v] - base[v];
    }
    fx.muscles.push_back({t.name, std::move(pose), t.kind});
    progress.step("apex poses", ++done, total_static);
  }
  {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%zu static solves in %.1f s", apex_cache.size(),
                  seconds_since(t_static));
    progress.line(buf);
  }
  if (static_stats.unconverged > 0)
    progress.line(stats_note("static apex poses", static_stats, a.tolerance_n));

  // Simulated animations (backward Euler), one per expression.
  const double frame_dt = 1.0 / a.fps;
  const int steps_per_frame = std::max(1, static_cast<int>(std::ceil(frame_dt / a.dt_s - 1e-9)));
  DynamicsOptions dopt;
  dopt.integrator = Integrator::BackwardEuler;
  dopt.time_step_s = frame_dt / steps_per_frame;
  dopt.newton_tolerance_n = a.tolerance_n;
  dopt.newton_max_iterations = a.max_iterations;
  dopt.threads = a.threads;
  auto model = rig.model(tissue, dopt);
  Simulator sim(model);
  sim.prepare();
  const int landmarks = tissue->face.landmark_vertices;
  std::vector<std::string> muscle_names = rig.names();
  for (std::size_t e = 0; e < exprs.size(); ++e) {
    const auto t0 = Clock::now();
    const double duration = a.duration_s > 0 ? a.duration_s : exprs[e].duration_s;
    const int frames = std::max(1, static_cast<int>(std::lround(duration * a.fps))) + 1;
    {
      std::ostringstream s;
      s << "simulating '" << exprs[e].name << "': " << frames << " frames over " << duration
        << " s at " << a.fps << " fps, backward Euler with dt = " << dopt.time_step_s * 1e3
        << " ms";
      progress.line(s.str());
    }
    ExpressionPoses& p = fx.expressions[e];
    p.fps = a.fps;
    p.log.expression = exprs[e].name;
    p.log.source = exprs[e].source;
    p.log.fps = a.fps;
    p.log.muscles = muscle_names;
    State state = rest_state(*model);
    SolveStats stats;
    for (int f = 0; f < frames; ++f) {
      const double t_frame = f * frame_dt;
      if (f > 0) {
        for (int s = 0; s < steps_per_frame; ++s) {
          const std::vector<double> act = timelines[e].at(state.time_s + 0.5 * dopt.time_step_s);
          stats.note(sim.step(state, make_controls(rig, act)));
        }
      }
      const std::vector<double> act = timelines[e].at(t_frame);
      p.frames.push_back(skin_positions(*tissue, state.x));
      FrameRecord r;
      r.t_s = t_frame;
      r.activation = act;
      for (std::size_t k = 0; k < nm; ++k) r.force_n.push_back(state.muscle[k].force_n);
      r.landmarks.assign(p.frames.back().begin(), p.frames.back().begin() + landmarks);
      p.log.frames.push_back(std::move(r));
      if (a.weights == "activation") p.weights.push_back(activation_weight(act, apex_acts[e]));
      progress.step("simulating '" + exprs[e].name + "'", f + 1, frames);
    }
    if (stats.unconverged > 0)
      progress.line(stats_note("'" + exprs[e].name + "'", stats, a.tolerance_n));
    char buf[96];
    std::snprintf(buf, sizeof buf, "'%s' simulated in %.1f s", exprs[e].name.c_str(),
                  seconds_since(t0));
    progress.line(buf);
  }

  const std::vector<std::string> written = write_animator_export(a.out, fx);
  const MorphMesh mesh = face_morph_mesh(fx);
  std::printf(
      "face.glb: %d vertices, %d triangles, %zu morph targets (%zu expressions, %zu "
      "muscle targets, %zu ARKit aliases), %zu animations\n",
      static_cast<int>(fx.neutral.size()), static_cast<int>(fx.triangles.size()),
      mesh.targets.size() + mesh.aliases.size(), fx.expressions.size(), fx.muscles.size(),
      mesh.aliases.size(), mesh.animations.size());
  for (const std::string& w : written) std::printf("wrote %s\n", w.c_str());
  std::printf("export done in %.1f s\n", seconds_since(t_start));
  return 0;
}

}  // namespace

void add_export(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "export",
      "Write the face for animators: glTF (.glb) morph targets and weight animations, PC2 point "
      "caches with the neutral OBJ, per-frame JSON");
  auto a = std::make_shared<ExportArgs>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  cmd->add_option("--expressions", a->expressions,
                  "Comma-separated expressions (built-in names or JSON files); default: the "
                  "shipped ones except neutral")
      ->delimiter(',');
  cmd->add_option("--muscles", a->muscles,
                  "Muscle targets: all (each muscle alone, plus the groups the ARKit aliases "
                  "need), none, or a comma-separated list of muscles or groups (a group, e.g. "
                  "mentalis, gives one target with all its muscles)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--fps", a->fps, "Frames per second of the simulated animations")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--duration", a->duration_s,
                  "Seconds to simulate per expression (default: the expression's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--dt", a->dt_s,
                  "Backward Euler time step [s], rounded down to divide the frame interval")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--tolerance", a->tolerance_n,
                  "Newton tolerance: the largest residual force [N] (static and dynamic solves)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-iterations", a->max_iterations, "Newton iterations per solve at most")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--weights", a->weights,
                  "Expression target weight over time: fit (least squares to the simulated "
                  "frame) or activation (|a(t)| / |a(apex)|)")
      ->capture_default_str();
  cmd->add_flag("!--no-arkit", a->arkit, "No ARKit-named alias targets");
  add_threads_option(*cmd, a->threads);
  cmd->add_flag("--quiet", a->quiet, "No progress on stderr");
  cmd->add_option("--out", a->out, "Output folder")->required();
  cmd->callback([=] { set_run([=] { return run_export(*a); }); });
}

}  // namespace sabiom::cli
