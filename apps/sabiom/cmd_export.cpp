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

void check_args(const ExportArgs& a) {
  if (a.weights != "fit" && a.weights != "activation")
    throw Error("--weights '" + a.weights + "': choose fit or activation");
  if (!(a.fps > 0) || !std::isfinite(a.fps)) throw Error("--fps must be > 0");
  if (!(a.dt_s > 0) || !std::isfinite(a.dt_s)) throw Error("--dt must be > 0");
  if (!(a.tolerance_n > 0)) throw Error("--tolerance must be > 0");
  if (a.max_iterations < 1) throw Error("--max-iterations must be >= 1");
}

// The expressions, loaded (and their names checked) before the tissue is built.
std::vector<Expression> load_expressions(const ExportArgs& a) {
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
  return exprs;
}

// The muscle (and group) targets of --muscles.
class MuscleTargets {
 public:
  explicit MuscleTargets(const Rig& rig) : rig_(rig) {}
  void add_group(const std::string& name) {
    for (const TargetSpec& t : list)
      if (t.name == name) throw Error("--muscles: muscle '" + name + "' is given twice");
    const std::vector<int> ks = rig_.resolve(name, "--muscles");
    TargetSpec t{name,
                 ks.size() == 1 ? "muscle" : "group",
                 std::vector<double>(rig_.muscles.size(), 0.0),
                 {}};
    for (int k : ks) t.activation[k] = 1.0;
    list.push_back(std::move(t));
  }
  // The groups the ARKit aliases need (mentalis, orbicularis_oris), when the rig has them.
  void add_alias_groups() {
    for (const MorphAlias& al : arkit_alias_table()) {
      if (rig_.find(al.target) >= 0) continue;
      bool known = false;
      for (const Muscle& m : rig_.muscles) known = known || m.name.rfind(al.target + ".", 0) == 0;
      bool have = false;
      for (const TargetSpec& t : list) have = have || t.name == al.target;
      if (known && !have) add_group(al.target);
    }
  }
  // The ARKit shapes that are combinations of muscles, when the rig has their muscles.
  void add_arkit_shapes() {
    for (const ArkitShape& shape : arkit_shape_table()) {
      if (auto act = arkit_shape_activation(rig_, shape))
        list.push_back({shape.name, "arkit", act->activation, act->base});
    }
  }
  // Each muscle alone and, with `arkit`, the groups and shapes above.
  void add_all(bool arkit) {
    for (const Muscle& m : rig_.muscles) add_group(m.name);
    if (arkit) {
      add_alias_groups();
      add_arkit_shapes();
    }
  }
  std::vector<TargetSpec> list;

 private:
  const Rig& rig_;
};

}  // namespace

std::vector<TargetSpec> all_muscle_targets(const Rig& rig) {
  MuscleTargets targets(rig);
  targets.add_all(true);
  return std::move(targets.list);
}

namespace {

std::vector<TargetSpec> muscle_targets(const ExportArgs& a, const Rig& rig,
                                       const std::vector<Expression>& exprs) {
  MuscleTargets targets(rig);
  const bool all = a.muscles.size() == 1 && a.muscles[0] == "all";
  const bool none = a.muscles.size() == 1 && a.muscles[0] == "none";
  if (all) {
    targets.add_all(a.arkit);
  } else if (!none) {
    for (const std::string& n : a.muscles) {
      if (n == "all" || n == "none")
        throw Error("--muscles: '" + n + "' stands alone (all, none, or a list of muscles)");
      targets.add_group(n);
    }
  }
  for (const TargetSpec& t : targets.list) {
    for (const Expression& e : exprs)
      if (e.name == t.name)
        throw Error("expression '" + e.name + "' has the name of a muscle target");
  }
  return std::move(targets.list);
}

// Static apex poses on one simulator, memoised by activation vector (kiss and orbicularis_oris
// coincide).
class ApexPoses {
 public:
  ApexPoses(const Tissue& tissue, const Rig& rig, std::shared_ptr<const Model> model)
      : tissue_(tissue), rig_(rig), sim_(std::move(model)) {}
  const std::vector<Vec3>& operator()(const std::vector<double>& act) {
    auto it = cache_.find(act);
    if (it != cache_.end()) return it->second;
    StepStats st;
    const Eigen::VectorXd x = static_pose(sim_, rig_, act, {}, 0.25, &st);
    stats.note(st);
    return cache_.emplace(act, skin_positions(tissue_, x)).first->second;
  }
  [[nodiscard]] std::size_t solves() const { return cache_.size(); }
  SolveStats stats;

 private:
  const Tissue& tissue_;
  const Rig& rig_;
  Simulator sim_;
  std::map<std::vector<double>, std::vector<Vec3>> cache_;
};

// What the stages of one export share.
struct ExportRun {
  const ExportArgs& a;
  ExportProgress& progress;
  std::shared_ptr<Tissue> tissue;
  const Rig& rig;
  const std::vector<Expression>& exprs;
  std::vector<Timeline> timelines;
  std::vector<std::vector<double>> apex_acts;  // per expression, the activation at its apex
  FaceExport fx;
};

// The static apex of each expression and each muscle target, and the neutral face.
void static_targets(ExportRun& r, const std::vector<TargetSpec>& targets) {
  const ExportArgs& a = r.a;
  auto static_model =
      r.rig.model(r.tissue, static_options(a.tolerance_n, a.max_iterations, a.threads));
  ApexPoses apex(*r.tissue, r.rig, static_model);
  const auto t_static = Clock::now();
  r.progress.line("static apex poses: " + std::to_string(r.exprs.size()) + " expressions, " +
                  std::to_string(targets.size()) + " muscle targets, " +
                  std::to_string(r.tissue->num_nodes()) + " nodes");
  FaceExport& fx = r.fx;
  const TriMesh skin = r.tissue->surface(Surface::Skin);
  fx.neutral = skin.positions;
  fx.triangles = skin.triangles;
  fx.uv = skin.uv;
  fx.arkit_aliases = a.arkit;
  fx.parts = teeth_parts(*static_model, r.rig);
  const int total_static = static_cast<int>(r.exprs.size() + targets.size());
  int done = 0;
  for (std::size_t e = 0; e < r.exprs.size(); ++e) {
    r.apex_acts.push_back(r.timelines[e].at(r.timelines[e].last_key_s()));
    ExpressionPoses p;
    p.name = r.exprs[e].name;
    p.apex = apex(r.apex_acts.back());
    fx.expressions.push_back(std::move(p));
    r.progress.step("apex poses", ++done, total_static);
  }
  for (const TargetSpec& t : targets) {
    std::vector<Vec3> pose = apex(t.activation);
    if (!t.base.empty()) {
      const std::vector<Vec3>& base = apex(t.base);
      for (std::size_t v = 0; v < pose.size(); ++v) pose[v] = fx.neutral[v] + pose[v] - base[v];
    }
    fx.muscles.push_back({t.name, std::move(pose), t.kind});
    r.progress.step("apex poses", ++done, total_static);
  }
  char buf[96];
  std::snprintf(buf, sizeof buf, "%zu static solves in %.1f s", apex.solves(),
                seconds_since(t_static));
  r.progress.line(buf);
  if (apex.stats.unconverged > 0)
    r.progress.line(stats_note("static apex poses", apex.stats, a.tolerance_n));
}

// Expression `e` simulated from rest (backward Euler on the prepared `sim`): its frames, their
// records and, with --weights activation, its weights.
void animate(ExportRun& r, Simulator& sim, std::size_t e) {
  const ExportArgs& a = r.a;
  const Expression& expr = r.exprs[e];
  const auto t0 = Clock::now();
  const double frame_dt = 1.0 / a.fps;
  const double duration = a.duration_s > 0 ? a.duration_s : expr.duration_s;
  const int frames = std::max(1, static_cast<int>(std::lround(duration * a.fps))) + 1;
  {
    std::ostringstream s;
    s << "simulating '" << expr.name << "': " << frames << " frames over " << duration << " s at "
      << a.fps << " fps, backward Euler with dt = " << sim.model().options().time_step_s * 1e3
      << " ms";
    r.progress.line(s.str());
  }
  ExpressionPoses& p = r.fx.expressions[e];
  p.fps = a.fps;
  p.log.expression = expr.name;
  p.log.source = expr.source;
  p.log.fps = a.fps;
  p.log.muscles = r.rig.names();
  PlaybackOptions po;
  po.fps = a.fps;
  po.duration_s = std::max(duration, frame_dt);  // an animation: a frame after the first at least
  const int landmarks = r.tissue->face.landmark_vertices;
  const PlaybackResult run = play(sim, r.rig, r.timelines[e], {}, po, [&](const PlaybackFrame& fr) {
    // The frame's own time, f / fps, rather than the steps' sum.
    const double t_frame = fr.index * frame_dt;
    const std::vector<double> act = r.timelines[e].at(t_frame);
    p.frames.push_back(skin_positions(*r.tissue, fr.state->x));
    FrameRecord rec;
    rec.t_s = t_frame;
    rec.activation = act;
    for (std::size_t k = 0; k < r.rig.muscles.size(); ++k)
      rec.force_n.push_back(fr.state->muscle[k].force_n);
    rec.landmarks.assign(p.frames.back().begin(), p.frames.back().begin() + landmarks);
    p.log.frames.push_back(std::move(rec));
    if (a.weights == "activation") p.weights.push_back(activation_weight(act, r.apex_acts[e]));
    r.progress.step("simulating '" + expr.name + "'", fr.index + 1, frames);
  });
  const SolveStats stats{static_cast<int>(run.steps), run.unconverged, run.worst_residual_n};
  if (stats.unconverged > 0)
    r.progress.line(stats_note("'" + expr.name + "'", stats, a.tolerance_n));
  char buf[96];
  std::snprintf(buf, sizeof buf, "'%s' simulated in %.1f s", expr.name.c_str(), seconds_since(t0));
  r.progress.line(buf);
}

// The simulated animations (backward Euler), one per expression, on one prepared simulator.
void animations(ExportRun& r) {
  const ExportArgs& a = r.a;
  const double frame_dt = 1.0 / a.fps;
  const int steps_per_frame = std::max(1, static_cast<int>(std::ceil(frame_dt / a.dt_s - 1e-9)));
  DynamicsOptions dopt;
  dopt.integrator = Integrator::BackwardEuler;
  dopt.time_step_s = frame_dt / steps_per_frame;
  dopt.newton_tolerance_n = a.tolerance_n;
  dopt.newton_max_iterations = a.max_iterations;
  dopt.threads = a.threads;
  Simulator sim(r.rig.model(r.tissue, dopt));
  sim.prepare();
  for (std::size_t e = 0; e < r.exprs.size(); ++e) animate(r, sim, e);
}

void print_written(const FaceExport& fx, const std::vector<std::string>& written) {
  const MorphMesh mesh = face_morph_mesh(fx);
  std::printf(
      "face.glb: %d vertices, %d triangles, %zu morph targets (%zu expressions, %zu "
      "muscle targets, %zu ARKit aliases), %zu animations\n",
      static_cast<int>(fx.neutral.size()), static_cast<int>(fx.triangles.size()),
      mesh.targets.size() + mesh.aliases.size(), fx.expressions.size(), fx.muscles.size(),
      mesh.aliases.size(), mesh.animations.size());
  for (const std::string& w : written) std::printf("wrote %s\n", w.c_str());
}

int run_export(const ExportArgs& a) {
  const auto t_start = Clock::now();
  ExportProgress progress(a.quiet);
  check_args(a);
  const std::vector<Expression> exprs = load_expressions(a);
  progress.line("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<Tissue>(a.face.build());
  const Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  ExportRun r{a, progress, tissue, rig, exprs, {}, {}, {}};
  for (const Expression& e : exprs) r.timelines.emplace_back(rig, e);
  static_targets(r, muscle_targets(a, rig, exprs));
  animations(r);
  print_written(r.fx, write_animator_export(a.out, r.fx));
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
