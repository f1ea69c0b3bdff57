#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/expression.hpp>
#include <sstream>

#include "core/json_limits.hpp"

namespace sabiom {

const char* to_string(Interpolation i) {
  switch (i) {
    case Interpolation::Smoothstep:
      return "smoothstep";
    case Interpolation::Linear:
      return "linear";
    case Interpolation::Step:
      return "step";
  }
  return "?";
}

double Track::at(double t, Interpolation interp) const {
  if (keys.empty()) return 0;
  if (t <= keys.front().t_s) return keys.front().activation;
  if (t >= keys.back().t_s) return keys.back().activation;
  // The last key at or before t.
  auto it = std::upper_bound(keys.begin(), keys.end(), t,
                             [](double tt, const Keyframe& k) { return tt < k.t_s; });
  const Keyframe& k1 = *it;
  const Keyframe& k0 = *(it - 1);
  const double span = k1.t_s - k0.t_s;
  if (span <= 0 || interp == Interpolation::Step) return k0.activation;
  double u = (t - k0.t_s) / span;
  if (interp == Interpolation::Smoothstep) u = u * u * (3 - 2 * u);
  return k0.activation + u * (k1.activation - k0.activation);
}

namespace {

using Json = nlohmann::json;

std::string short_json(const Json& j) {
  std::string s = j.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

double finite_number(const Json& v, const std::string& source, const std::string& where) {
  if (!v.is_number()) throw file_error(source, where + ": expected a number, got " + short_json(v));
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw file_error(source, where + ": not a finite number");
  return d;
}

double activation_value(const Json& v, const std::string& source, const std::string& where) {
  const double a = finite_number(v, source, where);
  if (a < 0 || a > 1) {
    std::ostringstream s;
    s << where << ": activation " << a << " outside [0, 1]";
    throw file_error(source, s.str());
  }
  return a;
}

// The expression's own fields: format, name (else the file's stem), description, interpolation.
void parse_header(const Json& j, const std::string& source, Expression& e) {
  if (j.contains("format") && j["format"] != "sabiom-expression")
    throw file_error(
        source, "field 'format': expected \"sabiom-expression\", got " + short_json(j["format"]));
  if (j.contains("name")) {
    if (!j["name"].is_string()) throw file_error(source, "field 'name': expected a string");
    e.name = j["name"].get<std::string>();
  } else {
    e.name = std::filesystem::path(source).stem().string();
  }
  if (j.contains("description")) {
    if (!j["description"].is_string())
      throw file_error(source, "field 'description': expected a string");
    e.description = j["description"].get<std::string>();
  }
  if (j.contains("interpolation")) {
    const Json& v = j["interpolation"];
    const std::string s = v.is_string() ? v.get<std::string>() : "";
    if (s == "smoothstep") {
      e.interpolation = Interpolation::Smoothstep;
    } else if (s == "linear") {
      e.interpolation = Interpolation::Linear;
    } else if (s == "step") {
      e.interpolation = Interpolation::Step;
    } else {
      throw file_error(source, "field 'interpolation': unknown value " + short_json(v) +
                                   " (smoothstep, linear or step)");
    }
  }
}

// One keyframe, [t_s, activation] or {"t_s": .., "activation": ..}; `kw` names it in errors.
Keyframe parse_keyframe(const Json& key, const std::string& source, const std::string& kw) {
  Keyframe f;
  if (key.is_array() && key.size() == 2) {
    f.t_s = finite_number(key[0], source, kw + ": time");
    f.activation = activation_value(key[1], source, kw);
  } else if (key.is_object() && key.contains("t_s") && key.contains("activation") &&
             key.size() == 2) {
    f.t_s = finite_number(key["t_s"], source, kw + ": t_s");
    f.activation = activation_value(key["activation"], source, kw);
  } else {
    throw file_error(source, kw +
                                 ": expected [t_s, activation] or {\"t_s\": .., "
                                 "\"activation\": ..}, got " +
                                 short_json(key));
  }
  if (f.t_s < 0) throw file_error(source, kw + ": time must be >= 0");
  return f;
}

// One muscle's track: a constant activation or a list of keyframes in time order.
Track parse_track(const std::string& muscle, const Json& keys, const std::string& source) {
  const std::string where = "activations: muscle '" + muscle + "'";
  Track tr;
  tr.muscle = muscle;
  if (keys.is_number()) {
    tr.keys.push_back({0.0, activation_value(keys, source, where)});
  } else if (keys.is_array() && !keys.empty()) {
    for (std::size_t k = 0; k < keys.size(); ++k) {
      const std::string kw = where + ": key " + std::to_string(k);
      const Keyframe f = parse_keyframe(keys[k], source, kw);
      if (!tr.keys.empty() && f.t_s < tr.keys.back().t_s)
        throw file_error(source, kw + ": times must not decrease");
      tr.keys.push_back(f);
    }
  } else {
    throw file_error(
        source,
        where + ": expected a list of [t_s, activation] keys or a number, got " + short_json(keys));
  }
  return tr;
}

}  // namespace

Expression parse_expression(const std::string& text, const std::string& source) {
  Json j = parse_json_limited(text, source, "not valid JSON");
  if (!j.is_object())
    throw file_error(source, "an expression file is a JSON object with an 'activations' object");
  // Items, not a structured binding: clang 14 (the fuzz build) cannot capture bindings.
  for (const auto& item : j.items()) {
    const std::string& key = item.key();
    static const char* known[] = {"format",        "name",        "description", "duration_s",
                                  "interpolation", "activations", "notes"};
    if (std::none_of(std::begin(known), std::end(known), [&](const char* k) { return key == k; }))
      throw file_error(source, "unknown field '" + key +
                                   "' (known: format, name, description, duration_s, "
                                   "interpolation, activations, notes)");
  }
  Expression e;
  e.source = source;
  parse_header(j, source, e);
  if (!j.contains("activations")) throw file_error(source, "missing field 'activations'");
  const Json& acts = j["activations"];
  if (!acts.is_object())
    throw file_error(source,
                     "field 'activations': expected an object of muscle names to keyframes, got " +
                         short_json(acts));
  double last = 0;
  for (const auto& [muscle, keys] : acts.items()) {
    e.tracks.push_back(parse_track(muscle, keys, source));
    last = std::max(last, e.tracks.back().keys.back().t_s);
  }
  if (j.contains("duration_s")) {
    e.duration_s = finite_number(j["duration_s"], source, "field 'duration_s'");
    if (e.duration_s <= 0) throw file_error(source, "field 'duration_s': must be > 0");
  } else {
    e.duration_s = last + 0.5;
  }
  return e;
}

Expression load_expression(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw file_error(path, "cannot open expression file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_expression(ss.str(), path);
}

std::vector<std::string> builtin_expressions() {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(fs::path(data_dir()) / "expressions", ec)) {
    if (entry.path().extension() == ".json") out.push_back(entry.path().stem().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

std::string find_expression(const std::string& name) {
  namespace fs = std::filesystem;
  const bool looks_like_path = name.find('/') != std::string::npos ||
                               (name.size() > 5 && name.substr(name.size() - 5) == ".json");
  if (looks_like_path || fs::is_regular_file(name)) {
    if (!fs::exists(name)) throw file_error(name, "expression file not found");
    return name;
  }
  const fs::path p = fs::path(data_dir()) / "expressions" / (name + ".json");
  if (fs::exists(p)) return p.string();
  std::string list;
  for (const std::string& b : builtin_expressions()) list += (list.empty() ? "" : ", ") + b;
  throw Error("unknown expression '" + name + "' (built in: " + list +
              "; or give the path of a JSON file)");
}

Timeline::Timeline(const Rig& rig, const Expression& e)
    : n_(rig.muscles.size()), interpolation_(e.interpolation) {
  for (const Track& tr : e.tracks) {
    if (tr.muscle == "jaw" && rig.jaw() < 0) {
      std::ostringstream s;
      s << "activations: field 'jaw' = [";
      for (std::size_t k = 0; k < tr.keys.size(); ++k)
        s << (k ? ", " : "") << "[" << tr.keys[k].t_s << ", " << tr.keys[k].activation << "]";
      s << "]: the rig " << rig.source << " has no jaw (give it a \"jaw\" object)";
      throw file_error(e.source, s.str());
    }
    Bound b;
    b.track = tr;
    b.muscles = rig.resolve(tr.muscle, e.source + ": activations");
    bound_.push_back(std::move(b));
  }
}

void Timeline::set_constant(const Rig& rig, const std::string& name, double a) {
  if (!(a >= 0 && a <= 1)) {
    std::ostringstream s;
    s << "activation of '" << name << "' = " << a << ": outside [0, 1]";
    throw Error(s.str());
  }
  n_ = rig.muscles.size();
  const std::vector<int> ks = rig.resolve(name, "--activate");
  for (Bound& b : bound_) {  // remove these muscles from earlier tracks
    b.muscles.erase(
        std::remove_if(b.muscles.begin(), b.muscles.end(),
                       [&](int k) { return std::find(ks.begin(), ks.end(), k) != ks.end(); }),
        b.muscles.end());
  }
  Bound b;
  b.track.muscle = name;
  b.track.keys = {{0.0, a}};
  b.muscles = ks;
  bound_.push_back(std::move(b));
}

std::vector<double> Timeline::at(double t) const {
  std::vector<double> a(n_, 0.0);
  for (const Bound& b : bound_) {
    const double v = b.track.at(t, interpolation_);
    for (int k : b.muscles) a[k] = std::min(1.0, a[k] + v);
  }
  return a;
}

double Timeline::last_key_s() const {
  double t = 0;
  for (const Bound& b : bound_)
    if (!b.track.keys.empty()) t = std::max(t, b.track.keys.back().t_s);
  return t;
}

std::pair<std::string, double> parse_assignment(const std::string& text,
                                                const std::string& option) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw Error(option + " '" + text + "': expected MUSCLE=VALUE, e.g. zygomaticus_major.L=0.6");
  const std::string name = text.substr(0, eq), value = text.substr(eq + 1);
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != value.size() || !std::isfinite(v))
    throw Error(option + " '" + text + "': '" + value + "' is not a number");
  return {name, v};
}

}  // namespace sabiom
