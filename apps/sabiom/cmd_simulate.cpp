// `sabiom muscles` (the rig) and `sabiom simulate` (an expression over time, its apex summary).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string join(const std::vector<int>& v) {
  std::string s;
  for (int x : v) s += (s.empty() ? "" : "+") + std::to_string(x);
  return s;
}

Json vec_mm(const Vec3& p) { return Json::array({p.x() * 1e3, p.y() * 1e3, p.z() * 1e3}); }

std::vector<int> surface_counts(const Tissue& t, const MuscleLoad& load) {
  std::vector<int> c(3, 0);
  for (int i : load.nodes) ++c[i / t.n];
  return c;
}

Json muscle_json(const Tissue& t, const Muscle& m) {
  const bool lin = m.kind == MuscleKind::Linear;
  const auto c = surface_counts(t, m.load);
  Json j = {{"name", m.name},
            {"base", m.base},
            {"kind", to_string(m.kind)},
            {"side", to_string(m.side)},
            {"f_max_n", m.f_max_n},
            {"width_mm", m.width_m * 1e3},
            {"thickness_mm", m.thickness_m * 1e3},
            {"radius_mm", m.radius_m * 1e3},
            {"length_mm", (m.b - m.a).norm() * 1e3},
            {"tau_ms", m.load.tau_s * 1e3},
            {"nodes", m.load.nodes.size()},
            {"nodes_per_surface", {{"skin", c[0]}, {"fascia", c[1]}, {"bone", c[2]}}}};
  if (const auto& jaw = m.load.jaw) {
    j["pivot"] = {{"landmarks", m.a_vertices}, {"position_mm", vec_mm(m.a)}};
    j["boundary"] = {{"landmarks", m.b_vertices}, {"position_mm", vec_mm(m.b)}};
    j["max_angle_deg"] = jaw->max_angle_rad * 180 / std::numbers::pi;
    j["rotation_only_deg"] = jaw->rotation_only_rad * 180 / std::numbers::pi;
    j["glide_mm"] = jaw->glide_max_m * 1e3;
    j["transition_mm"] = jaw->transition_m * 1e3;
  } else if (lin) {
    j["origin"] = {{"landmarks", m.a_vertices}, {"position_mm", vec_mm(m.a)}};
    j["insertion"] = {{"landmarks", m.b_vertices}, {"position_mm", vec_mm(m.b)}};
  } else if (!m.contours.empty()) {
    // Fibres along contours: the skin vertex paths, the segments (all surfaces), the forward
    // share.
    j["contours"] = m.contours;
    j["segments"] = m.load.segments.size();
    j["protrusion"] = m.protrusion;
    j["ring_axis"] = {m.ring_axis.x(), m.ring_axis.y(), m.ring_axis.z()};
  } else {
    j["axis"] = Json::array({{{"landmarks", m.a_vertices}, {"position_mm", vec_mm(m.a)}},
                             {{"landmarks", m.b_vertices}, {"position_mm", vec_mm(m.b)}}});
    j["centre"] = {{"position_mm", vec_mm(m.centre)}};
  }
  if (!m.description.empty()) j["description"] = m.description;
  return j;
}

void print_rig(const Tissue& t, const Rig& rig) {
  std::printf("rig %s: %zu muscles on %s (level %d)\n", rig.source.c_str(), rig.muscles.size(),
              t.face.source.c_str(), t.face.subdivision_level);
  std::printf("%-44s %-9s %-4s %7s  %-24s %-24s %5s\n", "name", "kind", "side", "F_max_N",
              "origin (landmarks)", "insertion (landmarks)", "nodes");
  for (const Muscle& m : rig.muscles) {
    const bool lin = m.kind == MuscleKind::Linear;
    const bool along = !m.contours.empty();
    std::string a = lin ? join(m.a_vertices) : (along ? "fibres " : "axis ") + join(m.a_vertices);
    std::string b = lin ? join(m.b_vertices) : "to " + join(m.b_vertices);
    if (m.kind == MuscleKind::Jaw) {
      a = "pivot " + join(m.a_vertices);
      b = "boundary " + join(m.b_vertices);
    }
    if (along) b += " (" + std::to_string(m.contours.size()) + " paths)";
    std::printf("%-44s %-9s %-4s %7.2f  %-24s %-24s %5zu\n", m.name.c_str(), to_string(m.kind),
                m.side == Side::None ? "-" : to_string(m.side), m.f_max_n, a.c_str(), b.c_str(),
                m.load.nodes.size());
  }
}

struct RigArgs {
  std::string rig;
  void add_to(CLI::App& app) {
    app.add_option("--rig", rig, "Rig file (JSON); default: data/rig/default.json");
  }
  [[nodiscard]] Rig build(const Tissue& t) const {
    return build_rig(t, load_rig_spec(rig.empty() ? default_rig_path() : rig));
  }
};

Json measures_json(const ApexMeasures& a) {
  auto motion = [](const LandmarkMotion& m) {
    return Json{{"landmark", m.landmark}, {"dx_mm", m.d_mm.x()},
                {"dy_mm", m.d_mm.y()},    {"dz_mm", m.d_mm.z()},
                {"norm_mm", m.norm_mm},   {"angle_above_lateral_deg", m.angle_deg}};
  };
  return {{"corner_right", motion(a.corner_right)},
          {"corner_left", motion(a.corner_left)},
          {"mouth_width",
           {{"rest_mm", a.width_rest_mm},
            {"apex_mm", a.width_mm},
            {"change_mm", a.width_change_mm},
            {"change_pct", a.width_change_pct}}},
          {"lip_protrusion",
           {{"upper_dz_mm", a.upper_lip_dz_mm},
            {"lower_dz_mm", a.lower_lip_dz_mm},
            {"upper_dy_mm", a.upper_lip_dy_mm},
            {"lower_dy_mm", a.lower_lip_dy_mm}}},
          {"lip_opening",
           {{"mid_13_14_rest_mm", a.opening_mid_rest_mm},
            {"mid_13_14_change_mm", a.opening_mid_change_mm},
            {"left_311_402_rest_mm", a.opening_left_rest_mm},
            {"left_311_402_change_mm", a.opening_left_change_mm},
            {"right_81_178_rest_mm", a.opening_right_rest_mm},
            {"right_81_178_change_mm", a.opening_right_change_mm}}},
          {"upper_lip_rise",
           {{"left_269_270_mm", a.upper_lip_rise_left_mm},
            {"right_39_40_mm", a.upper_lip_rise_right_mm}}},
          {"asymmetry",
           {{"corner_mm", a.corner_asymmetry_mm},
            {"corner_norm_difference_mm", a.corner_norm_difference_mm},
            {"max_landmark_mm", a.max_asymmetry_mm},
            {"max_landmark", a.max_asymmetry_landmark}}}};
}

void print_measures(const ApexMeasures& a) {
  auto corner = [](const char* name, const LandmarkMotion& m) {
    std::printf(
        "  %-22s d = (%+.2f, %+.2f, %+.2f) mm, |d| = %.2f mm, path %.1f deg above lateral\n", name,
        m.d_mm.x(), m.d_mm.y(), m.d_mm.z(), m.norm_mm, m.angle_deg);
  };
  corner("corner right (61)", a.corner_right);
  corner("corner left (291)", a.corner_left);
  std::printf("  %-22s %.2f -> %.2f mm (%+.2f mm, %+.1f %%)\n", "mouth width (61-291)",
              a.width_rest_mm, a.width_mm, a.width_change_mm, a.width_change_pct);
  std::printf("  %-22s upper (0) %+.2f mm, lower (17) %+.2f mm (rise: %+.2f, %+.2f mm)\n",
              "lip protrusion (dz)", a.upper_lip_dz_mm, a.lower_lip_dz_mm, a.upper_lip_dy_mm,
              a.lower_lip_dy_mm);
  std::printf("  %-22s 13-14 %+.2f mm, left 311-402 %+.2f mm, right 81-178 %+.2f mm\n",
              "lip opening", a.opening_mid_change_mm, a.opening_left_change_mm,
              a.opening_right_change_mm);
  std::printf("  %-22s left (269, 270) %+.2f mm, right (39, 40) %+.2f mm\n", "upper lip rise",
              a.upper_lip_rise_left_mm, a.upper_lip_rise_right_mm);
  std::printf("  %-22s corners %.2f mm (|d| left - right %+.2f mm), largest %.2f mm at %d\n",
              "asymmetry", a.corner_asymmetry_mm, a.corner_norm_difference_mm, a.max_asymmetry_mm,
              a.max_asymmetry_landmark);
}

void write_json(const std::string& path, const Json& j) {
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw file_error(path, "cannot write");
}

struct SimulateArgs {
  FaceArgs face;
  RigArgs rig;
  ActivationArgs pose;
  double duration_s = 0;  // 0: the expression's
  double fps = 30;
  std::string integrator = "backward-euler";
  double dt_s = 0;                   // 0: the integrator's default
  double tolerance_n = 0;            // 0: the engine's default
  double step_tolerance_m = -1;      // < 0: the engine's default
  double tangent_fallback_n = -1;    // < 0: the engine's default
  int max_iterations = 0;            // 0: the engine's default
  int threads = 1;                   // force loops and back-substitutions (0: all cores)
  std::string precision = "single";  // the constant matrix's back-substitutions
  bool profile = false;
  bool solver_log = false;
  std::string format = "ply";
  std::string out;
  bool quiet = false;
};

void progress(const SimulateArgs& a, const std::string& line) {
  if (!a.quiet) std::cerr << "sabiom: " << line << std::endl;
}

// What one `simulate` plays, checked before the tissue is built.
struct Simulation {
  Integrator integ{};
  Expression expr;
  Impairment imp;
  double duration_s = 0;
  int frames = 0;
};

// Everything that can be checked before the tissue is built: a bad argument fails at once.
Simulation check_inputs(const SimulateArgs& a) {
  if (a.pose.expression.empty() && a.pose.activate.empty())
    throw Error("simulate: give --expression NAME|FILE or --activate MUSCLE=A (or both)");
  Simulation s;
  s.integ = parse_integrator(a.integrator);
  if (a.format != "ply" && a.format != "obj")
    throw Error("--format '" + a.format + "': choose ply or obj");
  s.expr = a.pose.load("activate");
  static_cast<void>(a.pose.activations());  // checked here; the timeline sets them
  s.imp = a.pose.impairment();
  s.duration_s = a.duration_s > 0 ? a.duration_s : s.expr.duration_s;
  if (!(a.fps > 0)) throw Error("--fps must be > 0");
  s.frames = static_cast<int>(std::lround(s.duration_s * a.fps)) + 1;
  return s;
}

PlaybackOptions playback_options(const SimulateArgs& a, const Simulation& s) {
  PlaybackOptions po;
  po.duration_s = s.duration_s;
  po.fps = a.fps;
  po.dt_s = a.dt_s;
  po.dynamics.integrator = s.integ;
  if (a.tolerance_n > 0) po.dynamics.newton_tolerance_n = a.tolerance_n;
  if (a.step_tolerance_m >= 0) po.dynamics.newton_step_tolerance_m = a.step_tolerance_m;
  if (a.tangent_fallback_n >= 0) po.dynamics.tangent_fallback_residual_n = a.tangent_fallback_n;
  if (a.max_iterations > 0) {
    po.dynamics.newton_max_iterations = a.max_iterations;
    po.dynamics.constant_max_iterations = a.max_iterations;
  }
  po.dynamics.threads = a.threads;
  if (a.precision == "double") {
    po.dynamics.solve_precision = SolvePrecision::Double;
  } else if (a.precision != "single") {
    throw Error("--precision '" + a.precision + "': choose single or double");
  }
  po.record_steps = a.solver_log;
  if (po.dt_s < 0 || !std::isfinite(po.dt_s)) throw Error("--dt must be > 0");
  return po;
}

namespace fs = std::filesystem;

// The frames of `simulate` as they come: a skin mesh each, a row per landmark in landmarks.csv
// and per muscle in muscles.csv, and a progress line every tenth of the run.
class FrameWriter {
 public:
  FrameWriter(const SimulateArgs& a, const Tissue& tissue, const Rig& rig, const Simulation& s)
      : a_(a),
        tissue_(tissue),
        rig_(rig),
        sim_(s),
        report_every_(std::max(1, (s.frames - 1) / 10)) {
    std::error_code ec;
    fs::create_directories(fs::path(a.out) / "frames", ec);
    if (ec) throw file_error(a.out, "cannot create output folder: " + ec.message());
    lm_.open(fs::path(a.out) / "landmarks.csv");
    mc_.open(fs::path(a.out) / "muscles.csv");
    if (!lm_) throw file_error((fs::path(a.out) / "landmarks.csv").string(), "cannot write");
    if (!mc_) throw file_error((fs::path(a.out) / "muscles.csv").string(), "cannot write");
    lm_ << "t_s,landmark,x_mm,y_mm,z_mm\n";
    mc_ << "t_s,muscle,input,force_n\n";
  }
  // The loop's clock starts here (the progress lines' "so far").
  void start() { t_loop_ = Clock::now(); }
  void write(const PlaybackFrame& fr) {
    activation_ = fr.activation;
    write_mesh(fr);
    write_rows(fr);
    if (fr.index % report_every_ == 0 || fr.index == sim_.frames - 1) {
      char line[128];
      std::snprintf(line, sizeof line, "frame %d/%d (t = %.3f s), %.1f s so far", fr.index + 1,
                    sim_.frames, fr.t_s, seconds_since(t_loop_));
      progress(a_, line);
    }
  }
  // Throws when the CSV files could not be written.
  void close() {
    lm_.close();
    mc_.close();
    if (!lm_ || !mc_) throw file_error(a_.out, "cannot write the CSV files");
  }
  // The last frame's activation per rig muscle.
  [[nodiscard]] const std::vector<double>& activation() const { return activation_; }

 private:
  void write_mesh(const PlaybackFrame& fr) const {
    char name[64];
    std::snprintf(name, sizeof name, "frame_%04d.%s", fr.index, a_.format.c_str());
    const std::string path = (fs::path(a_.out) / "frames" / name).string();
    std::vector<Vec3> pos(tissue_.num_nodes());
    for (int i = 0; i < tissue_.num_nodes(); ++i) pos[i] = fr.state->x.segment<3>(3 * i);
    const TriMesh skin = tissue_.surface(Surface::Skin, &pos);
    char comment[96];
    std::snprintf(comment, sizeof comment, "SABiom %s t = %.4f s, skin, metres",
                  sim_.expr.name.c_str(), fr.t_s);
    if (a_.format == "ply") {
      write_ply(path, skin, true, comment);
    } else {
      write_obj(path, skin, comment);
    }
  }
  void write_rows(const PlaybackFrame& fr) {
    const State& state = *fr.state;
    char buf[160];
    for (int v = 0; v < tissue_.face.landmark_vertices; ++v) {
      const Vec3 p = state.x.segment<3>(3 * v) * 1e3;
      std::snprintf(buf, sizeof buf, "%.4f,%d,%.5f,%.5f,%.5f\n", fr.t_s, v, p.x(), p.y(), p.z());
      lm_ << buf;
    }
    for (std::size_t k = 0; k < rig_.muscles.size(); ++k) {
      std::snprintf(buf, sizeof buf, "%.4f,%s,%.6g,%.6g\n", fr.t_s, rig_.muscles[k].name.c_str(),
                    fr.activation[k], state.muscle[k].force_n);
      mc_ << buf;
    }
  }

  const SimulateArgs& a_;
  const Tissue& tissue_;
  const Rig& rig_;
  const Simulation& sim_;
  const int report_every_;
  std::ofstream lm_, mc_;
  std::vector<double> activation_;
  Clock::time_point t_loop_ = Clock::now();
};

// A node as the user knows it: its surface and vertex (node = surface x n + vertex).
std::string node_name(const Tissue& t, int node) {
  static const char* names[] = {"skin", "fascia", "bone"};
  return std::string(names[node / t.n]) + " vertex " + std::to_string(node % t.n);
}

std::string unconverged_note(const Tissue& t, const PlaybackResult& run, double tolerance_n) {
  // The implicit integrator may end fast-moving steps short of the tolerance by design (its
  // reused matrix); residuals above 10 mN mean a pose to treat with care.
  std::ostringstream s;
  s << (run.worst_residual_n > 1e-2 ? "warning: " : "note: ") << run.unconverged << " of "
    << run.steps << " solves stopped short of the Newton tolerance " << tolerance_n
    << " N (largest residual " << run.worst_residual_n << " N";
  if (run.worst_residual_node >= 0)
    s << " at " << node_name(t, run.worst_residual_node) << ", t = " << run.worst_residual_t_s
      << " s";
  s << ")";
  return s.str();
}

// The jaw's opening at the apex and the chin's (152) motion; null when the rig has no jaw.
Json jaw_json(const Rig& rig, const PlaybackResult& run, const std::vector<double>& act) {
  const int k = rig.jaw();
  if (k < 0) return {};
  const State& state = run.final_state;
  const double opening = std::clamp(state.muscle[k].force_n, 0.0, 1.0);
  const double angle_deg =
      opening * rig.muscles[k].load.jaw->max_angle_rad * 180 / std::numbers::pi;
  const Vec3 chin = (state.x.segment<3>(3 * 152) - run.rest_state.x.segment<3>(3 * 152)) * 1e3;
  return {{"activation", act[k]},   {"opening", opening},     {"angle_deg", angle_deg},
          {"chin_dx_mm", chin.x()}, {"chin_dy_mm", chin.y()}, {"chin_dz_mm", chin.z()}};
}

Json muscles_json(const Rig& rig, const std::vector<double>& act, const std::vector<double>& scales,
                  const State& state) {
  Json muscles = Json::array();
  for (std::size_t k = 0; k < rig.muscles.size(); ++k) {
    muscles.push_back({{"name", rig.muscles[k].name},
                       {"activation", act[k]},
                       {"scale", scales[k]},
                       {"f_max_n", rig.muscles[k].f_max_n},
                       {"force_n", state.muscle[k].force_n}});
  }
  return muscles;
}

// What summary.json holds beside the run's own figures.
struct SummaryInputs {
  const SimulateArgs& a;
  const Simulation& sim;
  const Tissue& tissue;
  const Rig& rig;
  const std::vector<double>& scales;
  const std::vector<double>& activation;  // the last frame's
};

Json summary_json(const SummaryInputs& in, const PlaybackResult& run, const ApexMeasures& m,
                  const Json& jaw) {
  const Simulation& s = in.sim;
  const State& state = run.final_state;
  Json paralysed = Json::array();
  for (Side side : s.imp.paralysed_sides) paralysed.push_back(to_string(side));
  Json summary = {
      {"expression", s.expr.name},
      {"expression_source", s.expr.source},
      {"rig", in.rig.source},
      {"face", in.tissue.face.source},
      {"subdivision_level", in.tissue.face.subdivision_level},
      {"integrator", to_string(s.integ)},
      {"time_step_s", run.time_step_s},
      {"duration_s", s.duration_s},
      {"fps", in.a.fps},
      {"frames", s.frames},
      {"apex_t_s", state.time_s},
      {"apex", s.integ == Integrator::Static ? "static equilibrium at the final activation"
                                             : "final frame"},
      {"reference", "rest (the neutral pose: no activation)"},
      {"paralysed", paralysed},
      {"weakened", s.imp.scale},
      {"solver",
       {{"unconverged_solves", run.unconverged},
        {"largest_residual_n", run.worst_residual_n},
        {"largest_residual_node", run.worst_residual_node >= 0
                                      ? Json(node_name(in.tissue, run.worst_residual_node))
                                      : Json()},
        {"largest_residual_t_s", run.worst_residual_t_s}}},
      {"measures", measures_json(m)},
      {"muscles", muscles_json(in.rig, in.activation, in.scales, state)}};
  if (!jaw.is_null()) summary["jaw"] = jaw;
  return summary;
}

void write_solver_log(const std::string& path, const Tissue& t, const PlaybackResult& run) {
  std::ofstream sl(path);
  sl << "step,t_s,iterations,residual_n,residual_node,residual_at,step_m,converged,"
        "factorizations,constrained,tangent_redo\n";
  char buf[256];
  for (const StepRecord& rec : run.step_log) {
    const StepStats& st = rec.stats;
    std::snprintf(buf, sizeof buf, "%lld,%.6f,%d,%.6g,%d,%s,%.6g,%d,%d,%d,%d\n",
                  static_cast<long long>(rec.step), rec.t_s, st.iterations, st.residual_n,
                  st.residual_node,
                  st.residual_node >= 0 ? node_name(t, st.residual_node).c_str() : "", st.step_m,
                  st.converged ? 1 : 0, st.factorizations, st.constrained, st.tangent_redo ? 1 : 0);
    sl << buf;
  }
  if (!sl) throw file_error(path, "cannot write");
}

void print_apex(const Simulation& s, const Tissue& t, const PlaybackResult& run,
                const ApexMeasures& m, const Json& jaw) {
  std::printf("apex of '%s' at t = %.3f s (%s, level %d), against rest:\n", s.expr.name.c_str(),
              run.final_state.time_s, to_string(s.integ), t.face.subdivision_level);
  print_measures(m);
  if (!jaw.is_null())
    std::printf("  jaw: opened %.2f deg (activation %.2f), chin 152 moved (%+.2f %+.2f %+.2f) mm\n",
                jaw["angle_deg"].get<double>(), jaw["activation"].get<double>(),
                jaw["chin_dx_mm"].get<double>(), jaw["chin_dy_mm"].get<double>(),
                jaw["chin_dz_mm"].get<double>());
}

// profile.json and its lines: setup_s is reading, building the tissue and the model, and
// prepare_s (the constant system matrix's factorisation, before the stepping loop); stages: the
// stepping loop alone.
void write_profile(const std::string& out, const PlaybackResult& run, double setup_s,
                   double output_s) {
  const StageProfile& p = run.profile;
  const Json stages = {{"forces_s", p.forces_s},
                       {"assembly_s", p.assembly_s},
                       {"factorization_s", p.factorization_s},
                       {"solve_s", p.solve_s},
                       {"constraints_s", p.constraints_s},
                       {"muscles_s", p.muscles_s},
                       {"checks_s", p.checks_s}};
  const Json prof = {{"setup_s", setup_s + run.prepare_s},
                     {"prepare_s", run.prepare_s},
                     {"simulate_s", run.simulate_s},
                     {"output_s", output_s},
                     {"steps", p.steps},
                     {"newton_iterations", p.newton_iterations},
                     {"factorizations", p.factorizations},
                     {"force_evaluations", p.force_evaluations},
                     {"back_substitutions", p.back_substitutions},
                     {"double_fallbacks", p.double_fallbacks},
                     {"tangent_redos", p.tangent_redos},
                     {"contact_vectors_dropped", p.contact_vectors_dropped},
                     {"contact_vectors_streamed", p.contact_vectors_streamed},
                     {"largest_contact_set", p.largest_contact_set},
                     {"stages", stages}};
  write_json((fs::path(out) / "profile.json").string(), prof);
  std::printf(
      "profile: setup %.3f s (of which %.3f s prepare the solver), simulate %.3f s (%lld steps, "
      "%lld Newton iterations, %lld factorisations, %lld force evaluations, %lld "
      "back-substitutions), output %.3f s\n",
      setup_s + run.prepare_s, run.prepare_s, run.simulate_s, static_cast<long long>(p.steps),
      static_cast<long long>(p.newton_iterations), static_cast<long long>(p.factorizations),
      static_cast<long long>(p.force_evaluations), static_cast<long long>(p.back_substitutions),
      output_s);
  for (const auto& [stage, secs] : stages.items())
    std::printf("  %-16s %.3f s\n", stage.c_str(), secs.get<double>());
}

int run_simulate(const SimulateArgs& a) {
  const auto t_setup = Clock::now();
  const Simulation s = check_inputs(a);
  progress(a, "building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<Tissue>(a.face.build());
  const Rig rig = a.rig.build(*tissue);
  const Timeline timeline = a.pose.timeline(rig, s.expr);
  const std::vector<double> scales = muscle_scales(rig, s.imp);
  const PlaybackOptions po = playback_options(a, s);
  {
    std::ostringstream line;
    line << "expression '" << s.expr.name << "', " << rig.muscles.size() << " muscles, "
         << tissue->num_nodes() << " nodes, " << a.integrator << ", " << s.frames << " frames over "
         << s.duration_s << " s";
    progress(a, line.str());
  }
  FrameWriter writer(a, *tissue, rig, s);
  const double setup_s = seconds_since(t_setup);
  writer.start();
  const auto t_loop = Clock::now();
  const PlaybackResult run =
      play(tissue, rig, timeline, scales, po, [&](const PlaybackFrame& fr) { writer.write(fr); });
  double output_s = seconds_since(t_loop) - run.simulate_s - run.prepare_s;

  const auto t_out = Clock::now();
  writer.close();
  const ApexMeasures m = measure_apex(*tissue, run.rest_state.x, run.final_state.x);
  if (run.unconverged > 0)
    progress(a, unconverged_note(*tissue, run, po.dynamics.newton_tolerance_n));
  const Json jaw = jaw_json(rig, run, writer.activation());
  const SummaryInputs in{a, s, *tissue, rig, scales, writer.activation()};
  write_json((fs::path(a.out) / "summary.json").string(), summary_json(in, run, m, jaw));
  if (a.solver_log) write_solver_log((fs::path(a.out) / "solver.csv").string(), *tissue, run);
  output_s += seconds_since(t_out);
  print_apex(s, *tissue, run, m, jaw);
  std::printf("wrote %d frames, landmarks.csv, muscles.csv%s and summary.json to %s\n", s.frames,
              a.solver_log ? ", solver.csv" : "", a.out.c_str());
  if (a.profile) write_profile(a.out, run, setup_s, output_s);
  return 0;
}

}  // namespace

void add_muscles(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand("muscles", "List the muscle rig fitted to the face");
  auto face = std::make_shared<FaceArgs>();
  auto rig = std::make_shared<RigArgs>();
  auto json = std::make_shared<bool>(false);
  face->add_to(*cmd, 1);
  rig->add_to(*cmd);
  cmd->add_flag("--json", *json, "Print one JSON object");
  cmd->callback([=] {
    set_run([=] {
      const Tissue t = face->build();
      const Rig r = rig->build(t);
      if (*json) {
        Json list = Json::array();
        for (const Muscle& m : r.muscles) list.push_back(muscle_json(t, m));
        std::cout << Json{{"rig", r.source},
                          {"subdivision_level", t.face.subdivision_level},
                          {"muscles", list}}
                         .dump(2)
                  << "\n";
      } else {
        print_rig(t, r);
      }
      return 0;
    });
  });
}

void add_simulate(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "simulate", "Play an expression (or held activations) and write frames and the apex summary");
  auto a = std::make_shared<SimulateArgs>();
  a->face.add_to(*cmd, 1);
  a->rig.add_to(*cmd);
  a->pose.add_to(*cmd);
  cmd->add_option("--duration", a->duration_s, "Seconds to simulate (default: the expression's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--fps", a->fps, "Frames per second written")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--integrator", a->integrator,
                  "backward-euler, static (quasi-static frames), symplectic-euler or rk4")
      ->capture_default_str();
  cmd->add_option("--dt", a->dt_s,
                  "Time step [s] (default 1/60 for backward-euler, a stable estimate for the "
                  "explicit ones); rounded down to divide the frame interval")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--tolerance", a->tolerance_n,
                  "Newton tolerance: the largest residual force [N] (backward-euler, static)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--step-tolerance", a->step_tolerance_m,
                  "Newton tolerance on the step: stop when no node moves more than this in an "
                  "iteration [m] (default 1e-7; 0: the residual test alone)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--tangent-fallback", a->tangent_fallback_n,
                  "Backward Euler with the constant matrix: a step that ends with a residual "
                  "above this [N] is solved again with the tangent matrix (default 10; 0: never)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--max-iterations", a->max_iterations,
                  "Newton iterations per solve at most (backward-euler, static)")
      ->check(CLI::PositiveNumber);
  add_threads_option(*cmd, a->threads);
  cmd->add_option("--precision", a->precision,
                  "Back-substitutions of backward Euler's constant matrix: single (its float "
                  "copy, a direction that fails the line search redone in double) or double")
      ->capture_default_str();
  cmd->add_option("--format", a->format, "Frame mesh format: ply or obj")->capture_default_str();
  cmd->add_flag("--profile", a->profile, "Print and write the time per stage (profile.json)");
  cmd->add_flag("--solver-log", a->solver_log,
                "Write solver.csv: per step the iterations, the final largest residual and the "
                "node where it is, the last step length, converged or not");
  cmd->add_flag("--quiet", a->quiet, "No progress lines on stderr");
  cmd->add_option("--out", a->out, "Output folder")->required();
  cmd->callback([=] { set_run([=] { return run_simulate(*a); }); });
}

}  // namespace sabiom::cli
