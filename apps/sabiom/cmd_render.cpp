// `sabiom render`: the apex pose of an expression (static equilibrium at its last keyframe's
// activations) rendered headless to a PNG: a view, layers, muscles, a displacement heat map, or
// neutral and expression side by side.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct RenderArgs {
  FaceArgs face;
  std::string rig;
  ActivationArgs pose;
  std::string view = "frontal";
  bool compare = false, heatmap = false, wireframe = false;
  std::string layers = "skin";
  std::string cutaway = "auto";
  std::string colour_map = "viridis";
  double heat_max_mm = 0;  // 0: automatic
  std::string size = "640x640";
  std::string title;
  std::string eye, target;    // "X,Y,Z" in mm; empty: the view's
  double fov_deg = 0;         // 0: the default
  double tolerance_n = 1e-4;  // static solve: largest residual force [N]
  int max_iterations = 60;    // Newton iterations per load increment
  int increments = 0;         // 0: a quarter of F_max per increment at most
  int threads = 1;            // force loops (0: all cores)
  std::string out;
  bool quiet = false;
};

std::pair<int, int> parse_size(const std::string& text) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  std::istringstream in(text);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || (in >> extra) || w < 16 || h < 16 ||
      w > 8192 || h > 8192) {
    throw Error("--size '" + text +
                "': give WIDTHxHEIGHT in pixels, 16 to 8192 each (e.g. 640x640)");
  }
  return {w, h};
}

Vec3 parse_point_mm(const std::string& text, const std::string& option) {
  Vec3 p;
  char c1 = 0, c2 = 0, extra = 0;
  std::istringstream in(text);
  if (!(in >> p.x() >> c1 >> p.y() >> c2 >> p.z()) || c1 != ',' || c2 != ',' || (in >> extra) ||
      !p.allFinite())
    throw Error(option + " '" + text + "': give X,Y,Z in millimetres (e.g. 0,-20,400)");
  return p * 1e-3;
}

void render_progress(const RenderArgs& a, const std::string& line) {
  if (!a.quiet) std::cerr << "sabiom: " << line << std::endl;
}

// The picture's options from the flags (the camera aside).
RenderOptions render_options(const RenderArgs& a) {
  RenderOptions ro;
  std::tie(ro.width, ro.height) = parse_size(a.size);
  ro.view = parse_view(a.view);
  ro.layers = parse_layers(a.layers);
  ro.cutaway = parse_cutaway(a.cutaway);
  ro.colour_map = parse_colour_map(a.colour_map);
  ro.heatmap = a.heatmap;
  ro.wireframe = a.wireframe;
  ro.heat_max_mm = a.heat_max_mm;
  ro.title = a.title;
  if (a.fov_deg > 0) {
    if (!(a.fov_deg < 170))
      throw Error("--fov " + std::to_string(a.fov_deg) + ": give (0, 170) degrees");
    ro.fov_y_deg = a.fov_deg;
  }
  return ro;
}

// The static equilibrium of the apex activations `act`, from rest `state` (updated).
void solve_apex(const RenderArgs& a, std::shared_ptr<const Model> model, const Rig& rig,
                const std::string& name, double t_apex, const std::vector<double>& act,
                const std::vector<double>& scales, State& state) {
  Simulator sim(model);
  const Controls c = make_controls(rig, act, scales);
  const int inc = a.increments > 0 ? a.increments : static_increments(rig, c, state);
  std::ostringstream s;
  s << "static equilibrium of '" << name << "' at t = " << t_apex << " s ("
    << model->tissue().num_nodes() << " nodes, " << inc << " load increments)";
  render_progress(a, s.str());
  const auto t0 = Clock::now();
  const StepStats st = solve_static_ramped(sim, state, c, inc);
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::ostringstream r;
  r << "solved in " << secs << " s, residual " << st.residual_n << " N";
  if (!st.converged)
    r << " (" << (st.residual_n > 1e-2 ? "warning" : "note") << ": short of the tolerance "
      << a.tolerance_n << " N)";
  render_progress(a, r.str());
}

// --eye and --target: the view's camera moved to them.
Camera custom_camera(const RenderArgs& a, const Tissue& tissue, const RenderOptions& ro,
                     const Vec3& eye, const Vec3& target) {
  Camera c = view_camera(tissue, ro.view, static_cast<double>(ro.width) / ro.height, ro.fov_y_deg);
  if (!a.eye.empty()) c.eye = eye;
  if (!a.target.empty()) c.target = target;
  if ((c.eye - c.target).norm() < 1e-6) throw Error("--eye and --target coincide");
  c.near_m = std::min(0.01, 0.5 * (c.eye - c.target).norm());
  c.far_m = (c.eye - c.target).norm() + 1.0;
  return c;
}

int run_render(const RenderArgs& a) {
  // Everything that can be checked before the tissue is built.
  RenderOptions ro = render_options(a);
  const Vec3 eye = a.eye.empty() ? Vec3::Zero() : parse_point_mm(a.eye, "--eye");
  const Vec3 target = a.target.empty() ? Vec3::Zero() : parse_point_mm(a.target, "--target");
  if (a.out.size() < 4 || a.out.substr(a.out.size() - 4) != ".png")
    throw file_error(a.out, "--out must name a .png file");
  const bool posed = !a.pose.expression.empty() || !a.pose.activate.empty();
  const Expression expr = a.pose.load(a.pose.activate.empty() ? "neutral" : "activate");
  const Impairment imp = a.pose.impairment();

  render_progress(a, "building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<Tissue>(a.face.build());
  const Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  const Timeline timeline = a.pose.timeline(rig, expr);
  const std::vector<double> scales = muscle_scales(rig, imp);
  const double t_apex = timeline.last_key_s();
  const std::vector<double> act = timeline.at(t_apex);
  std::vector<double> effective(act.size());
  for (std::size_t k = 0; k < act.size(); ++k) effective[k] = act[k] * scales[k];

  auto model = rig.model(tissue, static_options(a.tolerance_n, a.max_iterations, a.threads));
  State state = rest_state(*model);
  const Eigen::VectorXd rest = state.x;
  bool moved = false;
  for (double e : effective) moved = moved || e > 0;
  if (posed && moved) solve_apex(a, model, rig, expr.name, t_apex, act, scales, state);

  if (!a.eye.empty() || !a.target.empty()) ro.camera = custom_camera(a, *tissue, ro, eye, target);
  render_progress(a, "rendering " +
                         (ro.camera ? std::string("custom") : std::string(to_string(ro.view))) +
                         " view " + a.size);
  Image img;
  if (a.compare) {
    const std::vector<double> zero(rig.muscles.size(), 0.0);
    const std::vector<RenderPanel> panels = {{"neutral", &rest, &zero},
                                             {expr.name, &state.x, &effective}};
    img = render_grid(*tissue, panels, &rest, &rig, ro, 2);
  } else {
    img = render_view(*tissue, state.x, &rest, &rig, &effective, ro);
  }
  write_png(a.out, img);
  std::printf("wrote %s (%dx%d, %s)\n", a.out.c_str(), img.width(), img.height(),
              shared_offscreen_renderer().device().c_str());
  return 0;
}

}  // namespace

void add_render(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "render", "Render the apex pose of an expression (or the neutral face) to a PNG, headless");
  auto a = std::make_shared<RenderArgs>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  a->pose.add_to(*cmd);
  cmd->add_option("--view", a->view, "frontal, left, right (the subject's sides) or mouth")
      ->capture_default_str();
  cmd->add_flag("--compare", a->compare, "Neutral and the expression side by side");
  cmd->add_flag("--heatmap", a->heatmap,
                "Colour the skin by its displacement from neutral [mm], with a colour bar");
  cmd->add_option("--heat-max", a->heat_max_mm,
                  "Top of the heat map's range [mm] (default: the largest displacement, rounded "
                  "up)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--colour-map", a->colour_map, "Heat map colours: viridis or inferno")
      ->capture_default_str();
  cmd->add_flag("--wireframe", a->wireframe, "Overlay the triangle edges");
  cmd->add_option("--layers", a->layers,
                  "Comma-separated layers: skin, fascia, bone, muscles (or all)")
      ->capture_default_str();
  cmd->add_option("--cutaway", a->cutaway,
                  "How the skin shows deeper layers: auto, clip (cut away on the image's right), "
                  "transparent or none")
      ->capture_default_str();
  cmd->add_option("--size", a->size, "Image size WIDTHxHEIGHT in pixels (per panel with --compare)")
      ->capture_default_str();
  cmd->add_option("--title", a->title, "Title drawn at the top of the image");
  cmd->add_option("--eye", a->eye,
                  "Camera position X,Y,Z [mm] (face frame: +x the subject's left, +y up, +z out "
                  "of the face); default: the view's, fitted to the face");
  cmd->add_option("--target", a->target, "Point the camera looks at, X,Y,Z [mm]");
  cmd->add_option("--fov", a->fov_deg, "Vertical field of view [deg] (default 20)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--tolerance", a->tolerance_n, "Static solve: the largest residual force [N]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-iterations", a->max_iterations,
                  "Static solve: Newton iterations per load increment at most")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  add_threads_option(*cmd, a->threads);
  cmd->add_option("--increments", a->increments,
                  "Static solve: load increments (default: steps of at most F_max / 4)")
      ->check(CLI::PositiveNumber);
  cmd->add_flag("--quiet", a->quiet, "No progress lines on stderr");
  cmd->add_option("--out", a->out, "Output PNG file")->required();
  cmd->callback([=] { set_run([=] { return run_render(*a); }); });
}

}  // namespace sabiom::cli
