// Expressions as data (data/expressions/*.json): a timeline of muscle activations in [0, 1],
// given as keyframes per muscle (or muscle group), interpolated smoothly between keys (the
// paper's gradual rise) and held after the last key.
#pragma once

#include <map>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>
#include <vector>

namespace sabiom {

enum class Interpolation {
  Smoothstep,  // 3u^2 - 2u^3 between keys (zero slope at each key; default)
  Linear,
  Step,  // hold each key's value until the next
};
[[nodiscard]] const char* to_string(Interpolation i);

struct Keyframe {
  double t_s = 0;
  double activation = 0;  // [0, 1]
};

// The activation of one muscle or muscle group ("zygomaticus_major" stands for both sides).
struct Track {
  std::string muscle;
  std::vector<Keyframe> keys;  // times non-decreasing
  // Activation at time t: the first key's value before it, the last key's after it.
  [[nodiscard]] double at(double t_s, Interpolation interpolation) const;
};

struct Expression {
  std::string name;
  std::string description;
  std::string source;       // file, for messages
  double duration_s = 1.0;  // default length of a simulation
  Interpolation interpolation = Interpolation::Smoothstep;
  std::vector<Track> tracks;
};

// Parses an expression file. Format:
//   {"name": "joy", "description": "...", "duration_s": 1.2, "interpolation": "smoothstep",
//    "activations": {"zygomaticus_major": [[0, 0], [0.5, 0.45]], "risorius.L": 0.1}}
// A track is a list of [t_s, activation] keys (or {"t_s": .., "activation": ..} objects) or a
// number (constant from t = 0). Throws sabiom::Error naming the file, the track and the field.
[[nodiscard]] Expression parse_expression(const std::string& json_text, const std::string& source);
[[nodiscard]] Expression load_expression(const std::string& path);
// NAME (a file in data_dir()/expressions, e.g. "joy") or a path to a JSON file.
[[nodiscard]] std::string find_expression(const std::string& name_or_path);
// Names of the expression files shipped in data_dir()/expressions.
[[nodiscard]] std::vector<std::string> builtin_expressions();

// An expression bound to a rig: the activation of every rig muscle at any time.
class Timeline {
 public:
  Timeline() = default;
  // Throws sabiom::Error (naming the expression's file) for tracks that name no rig muscle.
  Timeline(const Rig& rig, const Expression& expression);
  // Sets muscle (or group) `name` to a constant activation from t = 0, replacing its track.
  void set_constant(const Rig& rig, const std::string& name, double activation);
  // Per rig muscle; tracks that name the same muscle (e.g. "risorius" and "risorius.L") add
  // up, clamped to 1.
  [[nodiscard]] std::vector<double> at(double t_s) const;
  [[nodiscard]] double last_key_s() const;

 private:
  struct Bound {
    Track track;
    std::vector<int> muscles;
  };
  std::vector<Bound> bound_;
  std::size_t n_ = 0;
  Interpolation interpolation_ = Interpolation::Smoothstep;
};

// The static equilibrium under `target`, reached in `increments` equal load steps from the
// muscle forces the state holds (continuation), each solve warm-started from the last: more
// robust than one solve when skull contact engages. Returns the last solve's stats.
StepStats solve_static_ramped(Simulator& sim, State& state, const Controls& target,
                              int increments = 1);

// Parses "NAME=VALUE" (for --activate and --weaken); throws sabiom::Error naming `option`.
[[nodiscard]] std::pair<std::string, double> parse_assignment(const std::string& text,
                                                              const std::string& option);

}  // namespace sabiom
