// `sabiom animate`: a simulation rendered frame by frame into MP4 and/or GIF movies.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/render/video.hpp>
#include <sabiom/rig/playback.hpp>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

struct AnimateArgs {
  FaceArgs face;
  ActivationArgs pose;
  std::string rig;
  double duration_s = 0;  // 0: the expression's
  double fps = 30;
  double dt_s = 0;  // 0: the integrator's default
  std::string integrator = "backward-euler";
  std::string view = "frontal";
  std::string layers = "skin";
  bool heatmap = false;
  bool wireframe = false;
  int size = 480;
  std::vector<std::string> out;
  int threads = 1;  // force loops and back-substitutions (0: all cores)
  bool quiet = false;
};

int run_animate(const AnimateArgs& a) {
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  if (a.out.empty()) throw Error("animate: give --out FILE.mp4 and/or FILE.gif");
  for (const std::string& p : a.out) {
    const auto dot = p.rfind('.');
    const std::string ext = dot == std::string::npos ? "" : p.substr(dot);
    if (ext != ".mp4" && ext != ".gif" && ext != ".m4v" && ext != ".mov")
      throw file_error(p, "--out: the movie must end in .mp4, .m4v, .mov or .gif");
    const std::filesystem::path parent = std::filesystem::path(p).parent_path();
    std::error_code ec;
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    if (ec) throw file_error(parent.string(), "cannot create the folder: " + ec.message());
  }
  if (a.size < 16 || a.size > 4096) throw Error("--size " + std::to_string(a.size) + ": 16-4096");
  RenderOptions ro;
  ro.width = ro.height = a.size;
  ro.view = parse_view(a.view);
  ro.layers = parse_layers(a.layers);
  ro.heatmap = a.heatmap;
  ro.wireframe = a.wireframe;
  PlaybackOptions po;
  po.dynamics.integrator = parse_integrator(a.integrator);
  po.dynamics.threads = a.threads;
  po.fps = a.fps;
  po.dt_s = a.dt_s;
  const Expression expr = a.pose.load(a.pose.activate.empty() ? "neutral" : "activate");
  po.duration_s = a.duration_s > 0 ? a.duration_s : expr.duration_s;
  const Impairment imp = a.pose.impairment();
  auto say = [&](const std::string& s) {
    if (!a.quiet) std::cerr << "sabiom: " << s << std::endl;
  };
  say("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<const Tissue>(a.face.build());
  const Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  const Timeline timeline = a.pose.timeline(rig, expr);
  const std::vector<double> scales = muscle_scales(rig, imp);
  MovieOptions mo;
  mo.fps = a.fps;
  MovieSet movie(a.out, a.size, a.size, mo);
  const int frames = static_cast<int>(std::lround(po.duration_s * po.fps)) + 1;
  const bool tty = isatty(2) != 0;
  Eigen::VectorXd rest;
  const PlaybackResult run = play(tissue, rig, timeline, scales, po, [&](const PlaybackFrame& f) {
    if (f.index == 0) rest = f.state->x;
    std::vector<double> shown(f.activation.size());
    for (std::size_t k = 0; k < shown.size(); ++k) shown[k] = f.activation[k] * scales[k];
    char title[96];
    std::snprintf(title, sizeof title, "%s  t = %.2f s", expr.name.c_str(), f.t_s);
    RenderOptions fo = ro;
    fo.title = title;
    movie.write(render_view(*tissue, f.state->x, a.heatmap ? &rest : nullptr, &rig, &shown, fo));
    if (a.quiet) return;
    const double done = static_cast<double>(f.index + 1) / frames;
    if (tty) {
      const int w = 30, fill = static_cast<int>(std::lround(done * w));
      std::fprintf(stderr, "\r[%-*s] frame %d/%d", w, std::string(fill, '#').c_str(), f.index + 1,
                   frames);
      if (f.index + 1 == frames) std::fprintf(stderr, "\n");
    } else if ((f.index + 1) % std::max(1, frames / 10) == 0 || f.index + 1 == frames) {
      std::fprintf(stderr, "sabiom: frame %d/%d (t = %.3f s)\n", f.index + 1, frames, f.t_s);
    }
  });
  movie.finish();
  if (run.unconverged > 0 && run.worst_residual_n > 1e-2) {
    say("warning: " + std::to_string(run.unconverged) + " solves stopped short (largest residual " +
        std::to_string(run.worst_residual_n) + " N)");
  }
  const double total = std::chrono::duration<double>(Clock::now() - t0).count();
  for (const std::string& p : a.out) std::printf("wrote %s\n", p.c_str());
  std::printf("%d frames of '%s' (%s, level %d) in %.1f s (simulation %.1f s)\n", frames,
              expr.name.c_str(), a.integrator.c_str(), tissue->face.subdivision_level, total,
              run.simulate_s);
  return 0;
}

}  // namespace

void add_animate(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "animate", "Simulate an expression (or held activations) and write it as MP4 and/or GIF");
  auto a = std::make_shared<AnimateArgs>();
  a->face.add_to(*cmd, 1);
  a->pose.add_to(*cmd);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  cmd->add_option("--duration", a->duration_s, "Seconds to simulate (default: the expression's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--fps", a->fps, "Frames per second")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--dt", a->dt_s, "Time step [s] (default: the integrator's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--integrator", a->integrator, "backward-euler, static, symplectic-euler, rk4")
      ->capture_default_str();
  cmd->add_option("--view", a->view, "frontal, left, right or mouth")->capture_default_str();
  cmd->add_option("--layers", a->layers, "skin, fascia, bone, muscles (comma-separated) or all")
      ->capture_default_str();
  cmd->add_flag("--heatmap", a->heatmap, "Colour the skin by its displacement from rest (mm)");
  cmd->add_flag("--wireframe", a->wireframe, "Draw the triangle edges");
  cmd->add_option("--size", a->size, "Frame width and height [px]")->capture_default_str();
  cmd->add_option("--out", a->out, "Movie files: .mp4 (H.264) and/or .gif; repeatable")
      ->required()
      ->take_all();
  add_threads_option(*cmd, a->threads);
  cmd->add_flag("--quiet", a->quiet, "No progress output");
  cmd->callback([=] { set_run([=] { return run_animate(*a); }); });
}

}  // namespace sabiom::cli
