// The script format of `sabiom view --script FILE` (include/sabiom/render/view_script.hpp).
#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/render/view_script.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

namespace sabiom {

namespace {

struct ActionInfo {
  ViewAction action;
  const char* name;
  int min_args, max_args;
  const char* usage;
};

constexpr std::array<ActionInfo, 22> kActions = {{
    {ViewAction::Set, "set", 2, 2, "set MUSCLE A"},
    {ViewAction::Preset, "preset", 1, 1, "preset NAME|FILE"},
    {ViewAction::Save, "save", 1, 1, "save FILE.json"},
    {ViewAction::Wait, "wait", 1, 1, "wait SECONDS"},
    {ViewAction::WaitSim, "wait-sim", 1, 1, "wait-sim T"},
    {ViewAction::Screenshot, "screenshot", 1, 1, "screenshot FILE.png"},
    {ViewAction::Record, "record", 1, 1, "record FILE.mp4"},
    {ViewAction::StopRecord, "stop-record", 0, 0, "stop-record"},
    {ViewAction::Play, "play", 0, 0, "play"},
    {ViewAction::Pause, "pause", 0, 0, "pause"},
    {ViewAction::Step, "step", 0, 1, "step [N]"},
    {ViewAction::Reset, "reset", 0, 0, "reset"},
    {ViewAction::View, "view", 1, 1, "view frontal|left|right|mouth"},
    {ViewAction::Layer, "layer", 2, 2, "layer NAME on|off"},
    {ViewAction::Integrator, "integrator", 1, 1, "integrator NAME"},
    {ViewAction::Dt, "dt", 1, 1, "dt SECONDS"},
    {ViewAction::Speed, "speed", 1, 1, "speed X"},
    {ViewAction::Paralyze, "paralyze", 1, 2, "paralyze L|R|MUSCLE [on|off]"},
    {ViewAction::Weaken, "weaken", 2, 2, "weaken L|R|MUSCLE S"},
    {ViewAction::Link, "link", 1, 1, "link on|off"},
    {ViewAction::Click, "click", 2, 2, "click X Y"},
    {ViewAction::Quit, "quit", 0, 0, "quit"},
}};

const ActionInfo& info(ViewAction a) {
  for (const ActionInfo& i : kActions)
    if (i.action == a) return i;
  return kActions.back();
}

bool ends_with(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  std::transform(tail.begin(), tail.end(), tail.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return tail == suffix;
}

}  // namespace

const char* to_string(ViewAction action) { return info(action).name; }

std::string view_action_names() {
  std::string s;
  for (const ActionInfo& i : kActions) s += (s.empty() ? "" : ", ") + std::string(i.name);
  return s;
}

const std::vector<std::string>& view_layer_names() {
  static const std::vector<std::string> names = {"skin",    "fascia",  "bone",     "springs",
                                                 "muscles", "heatmap", "wireframe"};
  return names;
}

std::string ViewScript::where(const ViewScriptStep& step) const {
  return source + ":" + std::to_string(step.line) + ": `" + step.text + "`";
}

namespace {

// One step's arguments as read against its action; errors start with `where` and the name.
struct StepArgs {
  ViewScriptStep& step;
  const std::string& where;
  const std::string& name;

  double number(int k, const char* what, double lo, double hi) const {
    const std::string& s = step.args[k];
    double v = 0;
    std::size_t used = 0;
    try {
      v = std::stod(s, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != s.size() || !std::isfinite(v))
      throw Error(where + name + ": '" + s + "' is not a number (" + what + ")");
    if (v < lo || v > hi) {
      std::ostringstream m;
      m << where << name << ": " << what << " " << s << " lies outside [" << lo << ", " << hi
        << "]";
      throw Error(m.str());
    }
    return v;
  }

  bool on_off(int k) const {
    const std::string& s = step.args[k];
    if (s == "on" || s == "1" || s == "true") return true;
    if (s == "off" || s == "0" || s == "false") return false;
    throw Error(where + name + ": '" + s + "' is neither on nor off");
  }

  // The first argument must parse with `parse` (parse_view, parse_integrator).
  template <class Parse>
  void parses(Parse parse) const {
    try {
      (void)parse(step.args[0]);
    } catch (const Error& e) {
      throw Error(where + name + ": " + e.what());
    }
  }

  void layer() const {
    const auto& names = view_layer_names();
    if (std::find(names.begin(), names.end(), step.args[0]) == names.end()) {
      std::string list;
      for (const auto& l : names) list += (list.empty() ? "" : ", ") + l;
      throw Error(where + "layer: unknown layer '" + step.args[0] + "' (layers: " + list + ")");
    }
    step.on = on_off(1);
  }

  void wait_sim() const {
    if (step.args[0].size() > 1 && step.args[0][0] == '+') {
      step.relative = true;
      step.args[0].erase(0, 1);
    }
    step.number = number(0, "simulation time [s]", 0, 1e6);
  }

  void steps() const {
    step.number = step.args.empty() ? 1 : number(0, "steps", 1, 1e6);
    if (step.number != std::floor(step.number))
      throw Error(where + "step: '" + step.args[0] + "' is not a whole number of steps");
  }
};

// Reads and checks the arguments of `step` for its action.
void read_args(const StepArgs& a) {
  ViewScriptStep& step = a.step;
  const std::string& where = a.where;
  switch (step.action) {
    case ViewAction::Set:
      step.number = a.number(1, "activation", 0, 1);
      break;
    case ViewAction::Wait:
      step.number = a.number(0, "seconds", 0, 3600);
      break;
    case ViewAction::WaitSim:
      a.wait_sim();
      break;
    case ViewAction::Dt:
      step.number = a.number(0, "time step [s]", 1e-7, 1);
      if (!(step.number > 0)) throw Error(where + "dt: the time step must be positive");
      break;
    case ViewAction::Speed:
      step.number = a.number(0, "speed", 0, 100);
      break;
    case ViewAction::Weaken:
      step.number = a.number(1, "force scale", 0, 1);
      break;
    case ViewAction::Step:
      a.steps();
      break;
    case ViewAction::Click:
      step.number = a.number(0, "x [px]", 0, 1e5);
      step.number2 = a.number(1, "y [px]", 0, 1e5);
      break;
    case ViewAction::View:
      a.parses(parse_view);
      break;
    case ViewAction::Integrator:
      a.parses(parse_integrator);
      break;
    case ViewAction::Layer:
      a.layer();
      break;
    case ViewAction::Paralyze:
      step.on = step.args.size() < 2 || a.on_off(1);
      break;
    case ViewAction::Link:
      step.on = a.on_off(0);
      break;
    case ViewAction::Screenshot:
      if (!ends_with(step.args[0], ".png"))
        throw Error(where + "screenshot: '" + step.args[0] + "' must name a .png file");
      break;
    case ViewAction::Record:
      if (!ends_with(step.args[0], ".mp4") && !ends_with(step.args[0], ".m4v") &&
          !ends_with(step.args[0], ".mov"))
        throw Error(where + "record: '" + step.args[0] + "' must name a .mp4 (.m4v, .mov) file");
      break;
    case ViewAction::Save:
      if (!ends_with(step.args[0], ".json"))
        throw Error(where + "save: '" + step.args[0] + "' must name a .json file");
      break;
    default:
      break;
  }
}

// The words of a script line, the comment (from '#') and a trailing CR removed.
std::vector<std::string> script_words(const std::string& raw) {
  const auto hash = raw.find('#');
  std::string line = hash == std::string::npos ? raw : raw.substr(0, hash);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  std::istringstream words(line);
  std::vector<std::string> w;
  for (std::string word; words >> word;) w.push_back(word);
  return w;
}

}  // namespace

ViewScript parse_view_script(const std::string& text, const std::string& source) {
  ViewScript script;
  script.source = source;
  std::istringstream in(text);
  std::string raw;
  int line_no = 0;
  while (std::getline(in, raw)) {
    ++line_no;
    const std::vector<std::string> w = script_words(raw);
    if (w.empty()) continue;
    ViewScriptStep step;
    step.line = line_no;
    for (std::size_t i = 0; i < w.size(); ++i) step.text += (i ? " " : "") + w[i];
    const std::string where = source + ":" + std::to_string(line_no) + ": ";
    const ActionInfo* found = nullptr;
    for (const ActionInfo& i : kActions)
      if (w[0] == i.name) found = &i;
    if (!found)
      throw Error(where + "unknown action '" + w[0] + "' (actions: " + view_action_names() + ")");
    step.action = found->action;
    step.args.assign(w.begin() + 1, w.end());
    const int n = static_cast<int>(step.args.size());
    const std::string name = found->name;
    if (n < found->min_args || n > found->max_args)
      throw Error(where + name + ": " +
                  (n < found->min_args ? "missing argument" : "extra argument") + " in '" +
                  step.text + "' (usage: " + found->usage + ")");
    read_args(StepArgs{step, where, name});
    script.steps.push_back(std::move(step));
  }
  return script;
}

ViewScript load_view_script(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw file_error(path, "cannot open the view script");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw file_error(path, "cannot read the view script");
  return parse_view_script(ss.str(), path);
}

}  // namespace sabiom
