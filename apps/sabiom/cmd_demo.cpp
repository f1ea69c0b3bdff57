// `sabiom demo`: the main job. Builds the default face, plays the paper's four expressions and
// the jaw's `open`, and
// writes into one folder the renders (frontal, lateral, neutral against expression, mouth
// close-ups, heat maps, a grid of all of them), a movie of each (MP4 and GIF), the plots of muscle
// force and landmark displacement over time, the animator exports (.glb with morph targets and
// animations, PC2 point caches) and an index.html that shows it all with the measured figures and
// the face in 3D (three.js, demo_view3d.cpp).
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/plot.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/render/video.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "demo_view3d.hpp"

namespace sabiom::cli {

namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

struct DemoArgs {
  FaceArgs face;
  std::string out = "sabiom-out/demo";
  std::vector<std::string> expressions = {"joy", "sadness", "disgust", "kiss", "open"};
  int size = 480;        // render size [px]
  int movie_size = 360;  // movie frame size [px]
  double fps = 30;
  double dt_s = 1.0 / 60;  // backward Euler step of the movies [s]
  double tolerance_n = 1e-4;
  int max_iterations = 40;
  int threads = 1;  // force loops and back-substitutions (0: all cores)
  bool movies = true;
  bool muscle_targets = true;
  bool quiet = false;
  std::string three;  // the npm package three; empty: $SABIOM_THREE_DIR or setup.sh's
};

// DemoProgress: a bar redrawn in place on a terminal, plain lines otherwise.
class DemoProgress {
 public:
  DemoProgress(int total, bool quiet) : total_(total), quiet_(quiet), tty_(isatty(2) != 0) {}
  void advance(const std::string& what) {
    ++done_;
    if (quiet_) return;
    const double frac = total_ > 0 ? static_cast<double>(done_) / total_ : 1.0;
    char line[256];
    if (tty_) {
      const int w = 30, fill = static_cast<int>(std::lround(frac * w));
      std::snprintf(line, sizeof line, "\r[%-*s] %3d%%  %.1f s  %-44.44s", w,
                    std::string(fill, '#').c_str(), static_cast<int>(std::lround(frac * 100)),
                    seconds_since(t0_), what.c_str());
      std::cerr << line << std::flush;
      if (done_ >= total_) std::cerr << "\n";
    } else {
      std::snprintf(line, sizeof line, "sabiom: demo %d/%d (%.0f%%, %.1f s): %s", done_, total_,
                    frac * 100, seconds_since(t0_), what.c_str());
      std::cerr << line << std::endl;
    }
  }
  void note(const std::string& line) {
    if (quiet_) return;
    if (tty_) std::cerr << "\r" << std::string(100, ' ') << "\r";
    std::cerr << "sabiom: " << line << std::endl;
  }

 private:
  int total_, done_ = 0;
  bool quiet_, tty_;
  Clock::time_point t0_ = Clock::now();
};

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') {
      o += "&lt;";
    } else if (c == '>') {
      o += "&gt;";
    } else if (c == '&') {
      o += "&amp;";
    } else if (c == '"') {
      o += "&quot;";
    } else {
      o += c;
    }
  }
  return o;
}

std::string fmt(double v, int digits = 2) {
  char b[32];
  std::snprintf(b, sizeof b, "%+.*f", digits, v);
  return b;
}

struct ExpressionResult {
  std::string name, description;
  Eigen::VectorXd apex;
  std::vector<double> apex_activation;
  ApexMeasures m;
  StepStats stats;
  std::vector<double> t;
  std::vector<std::vector<double>> activation, force;  // per frame, per muscle
  std::vector<Eigen::VectorXd> frames;                 // full state positions per frame
  double simulate_s = 0;
};

Json demo_measures_json(const ApexMeasures& a) {
  auto corner = [](const LandmarkMotion& c) {
    return Json{{"landmark", c.landmark},
                {"d_mm", {c.d_mm.x(), c.d_mm.y(), c.d_mm.z()}},
                {"norm_mm", c.norm_mm},
                {"angle_deg", c.angle_deg}};
  };
  return {{"corner_right", corner(a.corner_right)},
          {"corner_left", corner(a.corner_left)},
          {"width_rest_mm", a.width_rest_mm},
          {"width_change_mm", a.width_change_mm},
          {"width_change_pct", a.width_change_pct},
          {"upper_lip_dz_mm", a.upper_lip_dz_mm},
          {"lower_lip_dz_mm", a.lower_lip_dz_mm},
          {"opening_mid_change_mm", a.opening_mid_change_mm},
          {"opening_left_change_mm", a.opening_left_change_mm},
          {"opening_right_change_mm", a.opening_right_change_mm},
          {"upper_lip_rise_left_mm", a.upper_lip_rise_left_mm},
          {"upper_lip_rise_right_mm", a.upper_lip_rise_right_mm},
          {"corner_asymmetry_mm", a.corner_asymmetry_mm},
          {"max_asymmetry_mm", a.max_asymmetry_mm}};
}

Figure forces_figure(const Rig& rig, const ExpressionResult& r) {
  PlotPanel in{
      "Input u_k (activation x F_max)", {"time", "s", {}, {}}, {"input", "N", 0.0, {}}, {}};
  PlotPanel out{
      "Muscle force F_k, equation (6)", {"time", "s", {}, {}}, {"force", "N", 0.0, {}}, {}};
  for (std::size_t k = 0; k < rig.muscles.size(); ++k) {
    bool used = false;
    for (const auto& a : r.activation) used = used || a[k] > 0;
    if (!used) continue;
    PlotSeries su{rig.muscles[k].name, r.t, {}, "", true},
        sf{rig.muscles[k].name, r.t, {}, "", false};
    for (std::size_t f = 0; f < r.t.size(); ++f) {
      su.y.push_back(r.activation[f][k] * rig.muscles[k].f_max_n);
      sf.y.push_back(r.force[f][k]);
    }
    in.series.push_back(std::move(su));
    out.series.push_back(std::move(sf));
  }
  return {"Muscles: " + r.name, {in, out}};
}

Figure landmarks_figure(const Tissue& t, const ExpressionResult& r) {
  PlotPanel p{"Landmark displacement from rest", {"time", "s", {}, {}}, {"|d|", "mm", 0.0, {}}, {}};
  PlotPanel z{"Lip protrusion and opening", {"time", "s", {}, {}}, {"change", "mm", {}, {}}, {}};
  const Eigen::VectorXd& rest = r.frames.front();
  auto disp = [&](int v, std::size_t f) {
    return (r.frames[f].segment<3>(3 * v) - rest.segment<3>(3 * v)).norm() * 1e3;
  };
  const std::pair<int, const char*> corners[] = {{61, "corner right (61)"},
                                                 {291, "corner left (291)"}};
  for (const auto& [v, name] : corners) {
    PlotSeries s{name, r.t, {}, "", false};
    for (std::size_t f = 0; f < r.t.size(); ++f) s.y.push_back(disp(v, f));
    p.series.push_back(std::move(s));
  }
  PlotSeries up{"upper lip dz (0)", r.t, {}, "", false},
      lo{"lower lip dz (17)", r.t, {}, "", false}, op{"opening 13-14", r.t, {}, "", true};
  const double open0 = (rest.segment<3>(3 * 13) - rest.segment<3>(3 * 14)).norm();
  for (std::size_t f = 0; f < r.t.size(); ++f) {
    up.y.push_back((r.frames[f][3 * 0 + 2] - rest[3 * 0 + 2]) * 1e3);
    lo.y.push_back((r.frames[f][3 * 17 + 2] - rest[3 * 17 + 2]) * 1e3);
    op.y.push_back(
        ((r.frames[f].segment<3>(3 * 13) - r.frames[f].segment<3>(3 * 14)).norm() - open0) * 1e3);
  }
  z.series = {up, lo, op};
  (void)t;
  return {"Landmarks: " + r.name, {p, z}};
}

// One expression's pictures, movie and plots.
void expression_html(std::ostringstream& h, const DemoArgs& a, const ExpressionResult& r) {
  const std::string n = html_escape(r.name);
  h << "<h2 id=\"" << n << "\">" << n << "</h2>\n<p>" << html_escape(r.description) << "</p>\n";
  h << "<div class=\"row\">\n";
  auto fig = [&](const std::string& file, const std::string& caption) {
    h << "<figure><img src=\"" << n << "/" << file << "\" alt=\"" << n << " " << caption
      << "\"><figcaption>" << caption << "</figcaption></figure>\n";
  };
  fig("compare.png", "neutral | " + r.name);
  fig("lateral.png", "lateral (subject's right)");
  fig("mouth.png", "mouth close-up: neutral | " + r.name);
  fig("heatmap.png", "displacement from rest (mm)");
  fig("muscles.png", "muscles, coloured by activation");
  if (a.movies) {
    h << "<figure><video src=\"" << n << "/" << n
      << ".mp4\" controls loop muted playsinline width=\"" << a.movie_size << "\"></video>"
      << "<figcaption>movie (<a href=\"" << n << "/" << n << ".gif\">GIF</a>)</figcaption>"
      << "</figure>\n";
  }
  h << "</div>\n<div class=\"row\">\n";
  fig("forces.svg", "muscle input and force over time");
  fig("landmarks.svg", "landmark displacement over time");
  h << "</div>\n";
}

// `view3d`: the 3D view's section (view3d_html).
std::string index_html(const DemoArgs& a, const Tissue& tissue,
                       const std::vector<ExpressionResult>& res,
                       const std::vector<std::string>& exports, double total_s,
                       const std::string& view3d) {
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
       "<title>SABiom demo</title>\n<link rel=\"icon\" href=\"data:,\">\n<style>\n"
       "body{font-family:sans-serif;margin:2em;color:#222;max-width:1400px}\n"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:4px 8px;"
       "text-align:right}th{background:#eee}td:first-child{text-align:left}\n"
       "img,video{max-width:100%;border:1px solid #ddd}figure{display:inline-block;margin:0 1em "
       "1em 0;vertical-align:top}figcaption{font-size:90%;color:#555}\n"
       ".row{display:flex;flex-wrap:wrap;gap:1em}\n"
       ".view3d{display:flex;flex-wrap:wrap;gap:1em;align-items:flex-start}"
       ".view3d canvas{border:1px solid #ddd;max-width:100%;height:auto;touch-action:none}"
       "#view3d-controls{flex:1;min-width:320px;max-height:480px;overflow-y:auto;font-size:90%}"
       ".view3d-player{display:flex;gap:.5em;align-items:center;margin-bottom:.5em}"
       ".view3d-slider{display:grid;grid-template-columns:15em 1fr 3em;gap:.5em;"
       "align-items:center}\n</style>\n</head>\n<body>\n";
  h << "<h1>SABiom: the paper's four expressions and the open jaw</h1>\n<p>Default face (MediaPipe "
       "canonical "
       "face), subdivision level "
    << tissue.face.subdivision_level << ", " << tissue.num_nodes()
    << " nodes. Apex figures: static equilibrium at each expression's final activation, against "
       "rest (the neutral face). Movies: backward Euler at "
    << html_escape(fmt(a.dt_s * 1e3, 2).substr(1)) << " ms steps, " << a.fps
    << " frames per second. Made in " << html_escape(fmt(total_s, 0).substr(1)) << " s.</p>\n";
  h << "<h2>Measured figures</h2>\n<table id=\"figures\">\n<tr><th>expression</th><th>corner R "
       "(61) |d| mm</th><th>angle R deg</th><th>corner L (291) |d| mm</th><th>angle L "
       "deg</th><th>mouth width change</th><th>protrusion 0 / 17 (dz mm)</th><th>stomion gap "
       "13-14 change mm</th><th>opening L / R mm</th><th>asymmetry mm</th></tr>\n";
  for (const auto& r : res) {
    const ApexMeasures& m = r.m;
    h << "<tr><td>" << html_escape(r.name) << "</td><td>" << fmt(m.corner_right.norm_mm)
      << "</td><td>" << fmt(m.corner_right.angle_deg, 0) << "</td><td>"
      << fmt(m.corner_left.norm_mm) << "</td><td>" << fmt(m.corner_left.angle_deg, 0) << "</td><td>"
      << fmt(m.width_change_mm) << " mm (" << fmt(m.width_change_pct, 1) << " %)</td><td>"
      << fmt(m.upper_lip_dz_mm) << " / " << fmt(m.lower_lip_dz_mm) << "</td><td>"
      << fmt(m.opening_mid_change_mm) << "</td><td>" << fmt(m.opening_left_change_mm) << " / "
      << fmt(m.opening_right_change_mm) << "</td><td>" << fmt(m.corner_asymmetry_mm)
      << "</td></tr>\n";
  }
  h << "</table>\n<p>Corner angle: the path above lateral in the frontal plane. Asymmetry: "
       "|d_left - mirror(d_right)| at the corners. All figures are also in "
       "<a href=\"summary.json\">summary.json</a>.</p>\n";
  h << view3d;
  h << "<h2>All expressions</h2>\n<figure><img src=\"grid.png\" alt=\"neutral and the "
       "expressions\"><figcaption>Frontal view: neutral and each expression at its "
       "apex</figcaption></figure>\n<figure><img src=\"grid-mouth.png\" alt=\"mouth close-ups of "
       "neutral and the expressions\"><figcaption>Mouth close-ups</figcaption></figure>\n"
       "<figure><img src=\"grid-heatmap.png\" alt=\"the expressions, heat map\">"
       "<figcaption>Displacement from rest at the apex (mm), one colour scale</figcaption>"
       "</figure>\n";
  for (const auto& r : res) expression_html(h, a, r);
  h << "<h2>Exports</h2>\n<ul>\n";
  for (const std::string& p : exports) {
    const std::string rel = fs::path(p).filename().string();
    h << "<li><a href=\"export/" << html_escape(rel) << "\">" << html_escape(rel) << "</a></li>\n";
  }
  h << "</ul>\n<p><code>face.glb</code>: glTF 2.0 with one morph target per expression apex and "
       "per muscle at full activation, the ARKit mouth shapes the rig makes (aliases and "
       "combinations of muscles), texture coordinates, and each expression's timeline as an "
       "animation. <code>*.pc2</code> with <code>neutral.obj</code> (with uv and normals): point "
       "caches for Blender's Mesh Cache modifier, played with its default axes (docs/CLI.md)."
       "</p>\n</body>\n</html>\n";
  return h.str();
}

// What the stages of one demo share.
struct Demo {
  const DemoArgs& a;
  DemoProgress& progress;
  std::shared_ptr<const Tissue> tissue;
  const Rig& rig;
  Eigen::VectorXd rest;
  fs::path out;
};

void check_args(const DemoArgs& a) {
  if (a.expressions.empty()) throw Error("demo: --expressions is empty");
  if (a.size < 64 || a.size > 4096) throw Error("demo: --size must be 64-4096 px");
  if (a.movie_size < 64 || a.movie_size > 4096)
    throw Error("demo: --movie-size must be 64-4096 px");
}

// The apex (the static equilibrium at the final activation) and the motion over time.
ExpressionResult simulate(const Demo& d, Simulator& apex_sim, const Expression& e,
                          const Timeline& tl) {
  ExpressionResult r;
  r.name = e.name;
  r.description = e.description;
  r.apex_activation = tl.at(std::max(tl.last_key_s(), e.duration_s));
  r.apex = static_pose(apex_sim, d.rig, r.apex_activation, {}, 0.25, &r.stats);
  r.m = measure_apex(*d.tissue, d.rest, r.apex);
  if (!r.stats.converged)
    d.progress.note(e.name + ": the apex solve stopped at a residual of " +
                    fmt(r.stats.residual_n, 4).substr(1) + " N");
  d.progress.advance(e.name + ": apex");
  PlaybackOptions po;
  po.duration_s = e.duration_s;
  po.fps = d.a.fps;
  po.dt_s = d.a.dt_s;
  po.dynamics.integrator = Integrator::BackwardEuler;
  po.dynamics.threads = d.a.threads;
  const PlaybackResult run = play(d.tissue, d.rig, tl, {}, po, [&](const PlaybackFrame& f) {
    r.t.push_back(f.t_s);
    r.activation.push_back(f.activation);
    r.force.emplace_back();
    for (const auto& ms : f.state->muscle) r.force.back().push_back(ms.force_n);
    r.frames.push_back(f.state->x);
  });
  r.simulate_s = run.simulate_s;
  d.progress.advance(e.name + ": motion (" + std::to_string(run.frames) + " frames)");
  return r;
}

// The expression's pictures (frontal, compare, lateral, mouth, heat map, muscles) and plots.
void write_pictures(const Demo& d, const ExpressionResult& r, const fs::path& dir) {
  const Tissue& tissue = *d.tissue;
  const Rig& rig = d.rig;
  const Eigen::VectorXd& rest = d.rest;
  RenderOptions ro;
  ro.width = ro.height = d.a.size;
  const std::vector<double> zero(rig.muscles.size(), 0.0);
  ro.title = "neutral";
  const Image neutral = render_view(tissue, rest, nullptr, &rig, &zero, ro);
  ro.title = r.name;
  const Image apex = render_view(tissue, r.apex, nullptr, &rig, &r.apex_activation, ro);
  write_png((dir / "frontal.png").string(), apex);
  write_png((dir / "compare.png").string(), hstack({neutral, apex}, 8, {255, 255, 255, 255}));
  ro.view = View::Right;
  write_png((dir / "lateral.png").string(),
            render_view(tissue, r.apex, nullptr, &rig, &r.apex_activation, ro));
  ro.view = View::Mouth;
  ro.title = "neutral";
  const Image mouth0 = render_view(tissue, rest, nullptr, &rig, &zero, ro);
  ro.title = r.name;
  const Image mouth1 = render_view(tissue, r.apex, nullptr, &rig, &r.apex_activation, ro);
  write_png((dir / "mouth.png").string(), hstack({mouth0, mouth1}, 8, {255, 255, 255, 255}));
  ro.view = View::Frontal;
  ro.heatmap = true;
  ro.title = r.name + ": |d| from rest";
  write_png((dir / "heatmap.png").string(),
            render_view(tissue, r.apex, &rest, &rig, &r.apex_activation, ro));
  ro.heatmap = false;
  ro.layers = parse_layers("skin,muscles");
  ro.title = r.name + ": muscles";
  write_png((dir / "muscles.png").string(),
            render_view(tissue, r.apex, nullptr, &rig, &r.apex_activation, ro));
  write_svg((dir / "forces.svg").string(), forces_figure(rig, r));
  write_svg((dir / "landmarks.svg").string(), landmarks_figure(tissue, r));
}

// The motion as an MP4 and a GIF.
void write_movie(const Demo& d, const ExpressionResult& r, const fs::path& dir) {
  RenderOptions mo;
  mo.width = mo.height = d.a.movie_size;
  MovieOptions vo;
  vo.fps = d.a.fps;
  MovieSet movie({(dir / (r.name + ".mp4")).string(), (dir / (r.name + ".gif")).string()},
                 d.a.movie_size, d.a.movie_size, vo);
  for (std::size_t f = 0; f < r.frames.size(); ++f) {
    char title[64];
    std::snprintf(title, sizeof title, "%s  t = %.2f s", r.name.c_str(), r.t[f]);
    mo.title = title;
    movie.write(render_view(*d.tissue, r.frames[f], nullptr, &d.rig, &r.activation[f], mo));
  }
  movie.finish();
}

Json summary_entry(const Expression& e, const ExpressionResult& r) {
  return {{"source", e.source},
          {"measures", demo_measures_json(r.m)},
          {"apex_solve",
           {{"iterations", r.stats.iterations},
            {"residual_n", r.stats.residual_n},
            {"converged", r.stats.converged}}},
          {"motion_simulate_s", r.simulate_s},
          {"frames", r.frames.size()}};
}

// Each expression: its folder, apex, motion, pictures, plots and movie.
std::vector<ExpressionResult> run_expressions(const Demo& d, const std::vector<Expression>& exprs,
                                              Simulator& apex_sim, Json& summary_expressions) {
  std::vector<ExpressionResult> results;
  for (const Expression& e : exprs) {
    const Timeline tl(d.rig, e);
    const fs::path dir = d.out / e.name;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) throw file_error(dir.string(), "cannot create folder: " + ec.message());
    ExpressionResult r = simulate(d, apex_sim, e, tl);
    write_pictures(d, r, dir);
    d.progress.advance(e.name + ": pictures and plots");
    if (d.a.movies) write_movie(d, r, dir);
    d.progress.advance(e.name + ": movie");
    summary_expressions[e.name] = summary_entry(e, r);
    results.push_back(std::move(r));
  }
  return results;
}

// The grids of all expressions: skin-shaded with neutral first (frontal, and the mouth close-up
// the paper compares), and the heat maps on one colour scale.
void write_grids(const Demo& d, const std::vector<ExpressionResult>& results) {
  std::vector<RenderPanel> panels{{"neutral", &d.rest, nullptr}};
  for (const auto& r : results) panels.push_back({r.name, &r.apex, &r.apex_activation});
  const int columns = static_cast<int>(panels.size());
  RenderOptions go;
  go.width = go.height = d.a.size;
  write_png((d.out / "grid.png").string(),
            render_grid(*d.tissue, panels, &d.rest, &d.rig, go, columns));
  go.view = View::Mouth;
  go.height = d.a.size * 3 / 4;
  write_png((d.out / "grid-mouth.png").string(),
            render_grid(*d.tissue, panels, &d.rest, &d.rig, go, columns));
  go.view = View::Frontal;
  go.height = d.a.size;
  go.heatmap = true;
  panels.erase(panels.begin());
  write_png((d.out / "grid-heatmap.png").string(),
            render_grid(*d.tissue, panels, &d.rest, &d.rig, go, std::min<int>(4, panels.size())));
}

// The muscle targets of the .glb as `sabiom export` makes them (docs/CLI.md), solved with a
// looser tolerance.
void add_muscle_targets(const Demo& d, const DynamicsOptions& stat, FaceExport& fe) {
  const Tissue& tissue = *d.tissue;
  DynamicsOptions loose = stat;
  loose.newton_tolerance_n = std::max(d.a.tolerance_n, 1e-3);
  loose.newton_max_iterations = std::min(d.a.max_iterations, 20);
  Simulator sim(d.rig.model(d.tissue, loose));
  auto pose = [&](const std::vector<double>& act) {
    return skin_positions(tissue, static_pose(sim, d.rig, act, {}, 0.5));
  };
  for (const TargetSpec& t : all_muscle_targets(d.rig)) {
    std::vector<Vec3> p = pose(t.activation);
    if (!t.base.empty()) {
      const std::vector<Vec3> base = pose(t.base);
      for (std::size_t v = 0; v < p.size(); ++v) p[v] = fe.neutral[v] + p[v] - base[v];
    }
    fe.muscles.push_back({t.name, std::move(p), t.kind});
  }
}

// Exports: expression targets and animations, single-muscle targets.
std::vector<std::string> write_exports(const Demo& d, const std::vector<ExpressionResult>& results,
                                       const Simulator& apex_sim, const DynamicsOptions& stat) {
  const Tissue& tissue = *d.tissue;
  FaceExport fe;
  fe.neutral = skin_positions(tissue, d.rest);
  fe.triangles = tissue.face.skin.triangles;
  fe.uv = tissue.face.skin.uv;
  fe.parts = teeth_parts(apex_sim.model(), d.rig);
  for (const auto& r : results) {
    ExpressionPoses p;
    p.name = r.name;
    p.apex = skin_positions(tissue, r.apex);
    p.fps = d.a.fps;
    for (const auto& x : r.frames) p.frames.push_back(skin_positions(tissue, x));
    fe.expressions.push_back(std::move(p));
  }
  if (d.a.muscle_targets) add_muscle_targets(d, stat, fe);
  return write_animator_export((d.out / "export").string(), fe);
}

// The jaw opening per unit weight of each .glb target that opens the jaw: the 3D view moves the
// lower teeth (their one target is the fully open jaw) by the weighted sum.
Json jaw_openings(const Demo& d, const std::vector<ExpressionResult>& results) {
  Json j = Json::object();
  const int jaw = d.rig.jaw();
  if (jaw < 0) return j;
  for (const auto& r : results)
    if (r.apex_activation[jaw] != 0) j[r.name] = r.apex_activation[jaw];
  if (!d.a.muscle_targets) return j;
  for (const TargetSpec& t : all_muscle_targets(d.rig)) {
    const double opening = t.activation[jaw] - (t.base.empty() ? 0.0 : t.base[jaw]);
    if (opening != 0) j[t.name] = opening;
  }
  return j;
}

void print_table(const std::vector<ExpressionResult>& results) {
  std::printf("%-10s %9s %9s %9s %9s %9s %9s\n", "expression", "corner R", "corner L", "width %",
              "dz 0", "dz 17", "gap 13-14");
  for (const auto& r : results)
    std::printf("%-10s %9.2f %9.2f %9.1f %9.2f %9.2f %9.2f\n", r.name.c_str(),
                r.m.corner_right.norm_mm, r.m.corner_left.norm_mm, r.m.width_change_pct,
                r.m.upper_lip_dz_mm, r.m.lower_lip_dz_mm, r.m.opening_mid_change_mm);
}

int run_demo(const DemoArgs& a) {
  const auto t_start = Clock::now();
  check_args(a);
  std::string three_warning;
  const std::optional<ThreeJs> three = find_three(a.three, three_warning);
  if (!three_warning.empty()) std::cerr << "sabiom: warning: " << three_warning << std::endl;
  std::vector<Expression> exprs;
  for (const std::string& e : a.expressions) exprs.push_back(load_expression(find_expression(e)));
  const fs::path out(a.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw file_error(a.out, "cannot create output folder: " + ec.message());

  DemoProgress progress(static_cast<int>(exprs.size()) * 4 + 4, a.quiet);
  progress.note("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<const Tissue>(a.face.build());
  const Rig rig = default_rig(*tissue);
  const DynamicsOptions stat = static_options(a.tolerance_n, a.max_iterations, a.threads);
  const Demo d{a, progress, tissue, rig, rest_positions(*tissue), out};
  // One simulator for the apex solves: they share its symbolic factorisation.
  Simulator apex_sim(rig.model(tissue, stat));
  progress.advance("tissue and rig");

  Json summary_expressions = Json::object();
  const std::vector<ExpressionResult> results =
      run_expressions(d, exprs, apex_sim, summary_expressions);
  write_grids(d, results);
  progress.advance("grids");
  const std::vector<std::string> exports = write_exports(d, results, apex_sim, stat);
  if (three) write_view3d_files(out, *three, out / "export" / "face.glb");
  progress.advance("exports");

  const double total_s = seconds_since(t_start);
  Json summary = {{"face", tissue->face.source},
                  {"subdivision_level", tissue->face.subdivision_level},
                  {"nodes", tissue->num_nodes()},
                  {"rig", rig.source},
                  {"reference", "rest (the neutral pose: no activation)"},
                  {"apex", "static equilibrium at the final activation"},
                  {"expressions", summary_expressions},
                  {"total_s", total_s}};
  write_text(out / "summary.json", summary.dump(2) + "\n");
  write_text(out / "index.html", index_html(a, *tissue, results, exports, total_s,
                                            view3d_html(three, jaw_openings(d, results))));
  progress.advance("index.html");
  print_table(results);
  std::printf("demo done in %.0f s: open %s\n", total_s,
              fs::absolute(out / "index.html").lexically_normal().c_str());
  return 0;
}

}  // namespace

void add_demo(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand("demo",
                                 "The main job: the four expressions of the paper and open as "
                                 "pictures, movies, plots, exports and "
                                 "an index.html");
  auto a = std::make_shared<DemoArgs>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--out", a->out, "Output folder")->capture_default_str();
  cmd->add_option("--expressions", a->expressions, "Expressions (names or files)")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--size", a->size, "Picture size [px]")->capture_default_str();
  cmd->add_option("--movie-size", a->movie_size, "Movie frame size [px]")->capture_default_str();
  cmd->add_option("--fps", a->fps, "Movie frames per second")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--dt", a->dt_s, "Backward Euler time step of the movies [s]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--tolerance", a->tolerance_n, "Static solve tolerance [N]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-iterations", a->max_iterations, "Static solve iterations at most")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("!--no-movies", a->movies, "Skip the MP4 and GIF movies");
  cmd->add_flag("!--no-muscle-targets", a->muscle_targets,
                "Skip the single-muscle morph targets of the .glb");
  add_threads_option(*cmd, a->threads);
  cmd->add_option("--three", a->three,
                  "The npm package three for the page's 3D view (default: $SABIOM_THREE_DIR, "
                  "else where scripts/setup.sh installs it)");
  cmd->add_flag("--quiet", a->quiet, "No progress output");
  cmd->callback([=] { set_run([=] { return run_demo(*a); }); });
}

}  // namespace sabiom::cli
