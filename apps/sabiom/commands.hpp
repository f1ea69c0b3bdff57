// The `sabiom` command line: each subcommand registers itself on the CLI11 app.
#pragma once

#include <CLI/CLI.hpp>
#include <functional>
#include <sabiom/tissue.hpp>
#include <string>

namespace sabiom::cli {

// Options shared by the commands that build a face: --face, --landmarks, --scale, --subdivide.
struct FaceArgs {
  std::string face;       // empty: the default MediaPipe face
  std::string landmarks;  // JSON landmark file for a face without MediaPipe topology
  double scale = 1.0;     // file units to metres
  int subdivide = 1;      // subdivision level 0-3
  void add_to(CLI::App& app, int default_level);
  [[nodiscard]] Tissue build() const;
};

// Each returns the command's exit code when it runs.
void add_info(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_tissue(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_muscles(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_simulate(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_demo(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_plot(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_export(CLI::App& app, std::function<void(std::function<int()>)> set_run);
void add_render(CLI::App& app, std::function<void(std::function<int()>)> set_run);

}  // namespace sabiom::cli
