// Options shared by several commands (commands.hpp).
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sabiom/core/error.hpp>
#include <sstream>

#include "commands.hpp"

namespace sabiom::cli {

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void write_text(const std::string& path, const std::string& text) {
  std::ofstream o(path, std::ios::binary);
  o << text;
  if (!o) throw file_error(path, "cannot write");
}

std::string fixed(double v, int precision) {
  if (!std::isfinite(v)) return "";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", precision, v);
  return b;
}

void add_threads_option(CLI::App& app, int& threads) {
  app.add_option("--threads", threads,
                 "Threads of the force loops and the back-substitutions (0: all cores); the "
                 "result is bit-identical for any count")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
}

DynamicsOptions static_options(double tolerance_n, int max_iterations, int threads) {
  DynamicsOptions o;
  o.integrator = Integrator::Static;
  o.newton_tolerance_n = tolerance_n;
  o.newton_max_iterations = max_iterations;
  o.threads = threads;
  return o;
}

void ActivationArgs::add_to(CLI::App& app) {
  app.add_option(
      "--expression", expression,
      "Expression: a built-in name (neutral, joy, sadness, disgust, kiss) or a JSON file");
  app.add_option("--activate", activate,
                 "MUSCLE=A: hold activation A in [0, 1] from t = 0 (a muscle, or a group such as "
                 "zygomaticus_major for both sides); replaces that muscle's expression track")
      ->take_all();
  app.add_option("--paralyze", paralyze, "Paralyse a whole side: L or R (subject's)")->take_all();
  app.add_option("--weaken", weaken, "MUSCLE=S: scale that muscle's force by S in [0, 1]")
      ->take_all();
}

Expression ActivationArgs::load(const std::string& empty_name) const {
  if (!expression.empty()) return load_expression(find_expression(expression));
  Expression e;
  e.name = empty_name;
  e.source = "--activate";
  e.duration_s = 1.0;
  return e;
}

std::vector<std::pair<std::string, double>> ActivationArgs::activations() const {
  std::vector<std::pair<std::string, double>> acts;
  for (const std::string& s : activate) {
    acts.push_back(parse_assignment(s, "--activate"));
    if (!(acts.back().second >= 0 && acts.back().second <= 1)) {
      std::ostringstream msg;
      msg << "--activate " << s << ": activation " << acts.back().second << " outside [0, 1]";
      throw Error(msg.str());
    }
  }
  return acts;
}

Impairment ActivationArgs::impairment() const {
  Impairment imp;
  for (const std::string& s : weaken) {
    const auto [name, scale] = parse_assignment(s, "--weaken");
    if (!(scale >= 0 && scale <= 1)) {
      std::ostringstream msg;
      msg << "--weaken " << s << ": the force scale " << scale << " lies outside [0, 1]";
      throw Error(msg.str());
    }
    imp.scale[name] = imp.scale.count(name) ? imp.scale[name] * scale : scale;
  }
  for (const std::string& s : paralyze) imp.paralysed_sides.push_back(parse_side(s));
  return imp;
}

Timeline ActivationArgs::timeline(const Rig& rig, const Expression& e) const {
  Timeline t(rig, e);
  for (const auto& [name, value] : activations()) t.set_constant(rig, name, value);
  return t;
}

}  // namespace sabiom::cli
