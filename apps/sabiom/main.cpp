// sabiom: biomechanical facial animation from the command line.
#include <cstdio>
#include <exception>
#include <iostream>
#include <sabiom/core/error.hpp>
#include <sabiom/core/version.hpp>
#include <string>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{
      "SABiom: biomechanical facial animation (skin, fascia and bone, driven by lip muscles)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("sabiom ") + sabiom::version());
  std::function<int()> run;
  auto set_run = [&run](std::function<int()> f) { run = std::move(f); };
  sabiom::cli::add_info(app, set_run);
  sabiom::cli::add_tissue(app, set_run);
  sabiom::cli::add_muscles(app, set_run);
  sabiom::cli::add_stiffness(app, set_run);
  sabiom::cli::add_simulate(app, set_run);
  sabiom::cli::add_demo(app, set_run);
  sabiom::cli::add_animate(app, set_run);
  sabiom::cli::add_plot(app, set_run);
  sabiom::cli::add_export(app, set_run);
  sabiom::cli::add_render(app, set_run);
  sabiom::cli::add_compare(app, set_run);
  sabiom::cli::add_fit(app, set_run);
  sabiom::cli::add_view(app, set_run);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    return run ? run() : 0;
  } catch (const sabiom::Error& e) {
    std::cerr << "sabiom: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "sabiom: internal error: " << e.what() << "\n";
    return 2;
  }
}
