// Scripts of `sabiom view --script FILE`: a plain-text list of viewer actions, one a line, replayed
// by the viewer (for tests, CI under xvfb-run and demonstrations). See docs/CLI.md, "sabiom view".
//
//   # comment (also after an action); blank lines are skipped
//   preset joy                 ramp in a built-in expression or an expression file
//   set zygomaticus_major.L 0.6  set a slider (a muscle or a group such as zygomaticus_major)
//   wait 0.5                   wait 0.5 s of wall-clock time
//   wait-sim 0.4               wait until the simulation reached t = 0.4 s (since the start or
//                              the last reset); wait-sim +0.4: 0.4 simulated seconds from now
//   screenshot out/joy.png     the whole window (panel and face) as PNG
//   quit                       close the viewer (exit status 0 unless an OpenGL error occurred)
//
// The parser checks every action's name and the number and form of its arguments; names that
// need the rig (muscles) are checked by the viewer before the window opens.
#pragma once

#include <string>
#include <vector>

namespace sabiom {

enum class ViewAction {
  Set,         // set MUSCLE A           activation A in [0, 1] (a muscle or a group)
  Preset,      // preset NAME|FILE       ramp in an expression from the current activations
  Save,        // save FILE.json         the current activations as an expression file
  Wait,        // wait S                 wall-clock seconds
  WaitSim,     // wait-sim T|+T          until simulation time >= T [s] (+T: T s from now)
  Screenshot,  // screenshot FILE.png    the window (panel and face)
  Record,      // record FILE.mp4        start recording the face view
  StopRecord,  // stop-record
  Play,        // play
  Pause,       // pause
  Step,        // step [N]               N single steps (default 1), pauses first
  Reset,       // reset                  rest pose, time 0
  View,        // view frontal|left|right|mouth
  Layer,       // layer NAME on|off      skin, fascia, bone, springs, muscles, heatmap, wireframe
  Integrator,  // integrator NAME        backward-euler, static, symplectic-euler, rk4
  Dt,          // dt S                   time step [s]
  Speed,       // speed X                simulated seconds per wall second (0: as fast as it can)
  Paralyze,    // paralyze L|R|MUSCLE [on|off]
  Weaken,      // weaken L|R|MUSCLE S    force scale S in [0, 1]
  Link,        // link on|off            sliders of symmetric pairs move together
  Click,       // click X Y              left click at window pixel (X, Y) (selects a muscle)
  Quit,        // quit
};
[[nodiscard]] const char* to_string(ViewAction action);  // "set", "wait-sim", ...
// The action names, comma-separated (for messages and --help).
[[nodiscard]] std::string view_action_names();

struct ViewScriptStep {
  int line = 0;  // 1-based line in the file
  ViewAction action = ViewAction::Quit;
  std::string text;               // the line as written (without comment), for messages
  std::vector<std::string> args;  // the words after the action
  double number = 0;      // the numeric argument (set: A; wait, wait-sim, dt, speed: the value;
                          // weaken: S; step: N; click: X)
  double number2 = 0;     // click: Y
  bool on = true;         // layer, paralyze, link: on or off
  bool relative = false;  // wait-sim +T
};

struct ViewScript {
  std::string source;  // file name, for messages
  std::vector<ViewScriptStep> steps;
  // "FILE:LINE: `TEXT`: what" for errors found when the script is bound or run.
  [[nodiscard]] std::string where(const ViewScriptStep& step) const;
};

// The layer names of the `layer` action: skin, fascia, bone, springs, muscles, heatmap, wireframe.
[[nodiscard]] const std::vector<std::string>& view_layer_names();

// Parses a script. Throws sabiom::Error "SOURCE:LINE: ..." naming the action and the bad word:
// an unknown action (listing the known ones), a missing or extra argument, a number that is not
// finite or out of range, an unknown view, layer, integrator or on/off word.
[[nodiscard]] ViewScript parse_view_script(const std::string& text, const std::string& source);
// Reads and parses a script file (sabiom::Error naming the file when it cannot be read).
[[nodiscard]] ViewScript load_view_script(const std::string& path);

}  // namespace sabiom
