// The `sabiom` command line: each subcommand registers itself on the CLI11 app.
#pragma once

#include <CLI/CLI.hpp>
#include <chrono>
#include <functional>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sabiom::cli {

using Clock = std::chrono::steady_clock;
// Seconds of wall time since t0.
[[nodiscard]] double seconds_since(Clock::time_point t0);
// Writes `text` to the file (binary), throwing sabiom::Error naming it when it cannot.
void write_text(const std::string& path, const std::string& text);
// `v` with `precision` digits after the point ("%.*f"); empty when not finite (a CSV cell left
// blank, a measure that could not be made).
[[nodiscard]] std::string fixed(double v, int precision = 4);

// --threads N of the commands that simulate: the force loops and the back-substitutions (0: all
// cores); the result is bit-identical for any count.
void add_threads_option(CLI::App& app, int& threads);
// The static solve's options from the flags --tolerance, --max-iterations and --threads.
[[nodiscard]] DynamicsOptions static_options(double tolerance_n, int max_iterations, int threads);

// Options shared by the commands that build a face: --face, --landmarks, --scale, --subdivide.
struct FaceArgs {
  std::string face;       // empty: the default MediaPipe face
  std::string landmarks;  // JSON landmark file for a face without MediaPipe topology
  double scale = 1.0;     // file units to metres
  int subdivide = 1;      // subdivision level 0-3
  void add_to(CLI::App& app, int default_level);
  // The tissue with `options` (their subdivision level replaced by --subdivide).
  [[nodiscard]] Tissue build(TissueOptions options = {}) const;
};

// Options shared by the commands that pose the face: --expression, --activate, --paralyze,
// --weaken (apps/sabiom/args.cpp).
struct ActivationArgs {
  std::string expression;  // built-in name or file; empty: --activate alone (or neutral)
  std::vector<std::string> activate, paralyze, weaken;
  void add_to(CLI::App& app);
  // The expression, or an empty one named `empty_name` when only --activate (or nothing) is
  // given. Throws sabiom::Error for a missing or malformed file.
  [[nodiscard]] Expression load(const std::string& empty_name) const;
  // --activate NAME=A pairs, each A checked to lie in [0, 1] (sabiom::Error naming it).
  [[nodiscard]] std::vector<std::pair<std::string, double>> activations() const;
  // --paralyze and --weaken (scales checked to lie in [0, 1]).
  [[nodiscard]] Impairment impairment() const;
  // The expression bound to the rig, with the --activate tracks set.
  [[nodiscard]] Timeline timeline(const Rig& rig, const Expression& expression) const;
};

// Options shared by the commands that read photographs (`compare`, `fit`; cmd_compare.cpp):
// --person, --eye-distance, --predictor, --upsample.
struct PhotoArgs {
  int person = 0;              // 1-based; 0: the photograph must hold exactly one face
  double eye_distance_mm = 0;  // the person's distance between the eye centres; 0: unknown
  std::string predictor;       // dlib's 68-point model; empty: the default
  int upsample = -1;
  void add_to(CLI::App& app);
  [[nodiscard]] PhotoOptions options() const;
};
// Titled panels side by side (the paper-style mouth pictures of `compare` and `fit`).
[[nodiscard]] Image side_by_side(const std::vector<std::pair<std::string, Image>>& panels);

// A morph target to compute: a name, its kind (muscle, group, arkit) and the activation of every
// rig muscle.
struct TargetSpec {
  std::string name, kind;
  std::vector<double> activation;
  std::vector<double> base;  // non-empty: the target is rest + pose(activation) - pose(base)
};
// The muscle targets of `sabiom export --muscles all` (cmd_export.cpp): each muscle alone, the
// groups the ARKit aliases need and the ARKit shapes that are combinations of muscles, those the
// rig has.
[[nodiscard]] std::vector<TargetSpec> all_muscle_targets(const Rig& rig);

// Each returns the command's exit code when it runs.
void add_info(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_tissue(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_muscles(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_simulate(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_demo(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_animate(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_plot(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_export(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_render(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_stiffness(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_compare(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_fit(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_view(CLI::App& app, std::function<void(std::function<int()>)> set_run);

}  // namespace sabiom::cli
