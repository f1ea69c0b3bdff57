// `sabiom view`: the interactive viewer. A GLFW window with a Dear ImGui panel (muscle sliders,
// presets, simulation controls, impairments, layers, camera, read-outs, capture) and the face
// simulated live on its own thread (view_sim.hpp), drawn with sabiom::Renderer from the scenes
// of make_scene. `--script FILE` replays actions (sabiom/render/view_script.hpp) for CI under
// xvfb-run.
#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <backends/imgui_impl_glfw.h>
#include <backends/imgui_impl_opengl3.h>
#include <imgui.h>
#include <imgui_stdlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/render/video.hpp>
#include <sabiom/render/view_script.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "view_gl.hpp"
#include "view_sim.hpp"

namespace sabiom::cli {

namespace {

using Clock = std::chrono::steady_clock;

struct ViewArgs {
  FaceArgs face;
  ActivationArgs pose;
  std::string rig;
  std::string script;
  std::string size = "1280x800";
  int panel = 400;
  std::string integrator = "backward-euler";
  double dt_s = 0;
  double speed = 1.0;
  int threads = 1;
  int msaa = 0;
  double max_fps = 60;
  double script_timeout_s = 300;
  bool profile = false;
};

std::pair<int, int> parse_window_size(const std::string& text) {
  int w = 0, h = 0;
  char x = 0, extra = 0;
  std::istringstream in(text);
  if (!(in >> w >> x >> h) || (x != 'x' && x != 'X') || (in >> extra) || w < 320 || h < 240 ||
      w > 8192 || h > 8192)
    throw Error("--size '" + text +
                "': give WIDTHxHEIGHT in pixels, at least 320x240 (e.g. "
                "1280x800)");
  return {w, h};
}

// Strain colours of the springs: compressed blue, at rest grey, stretched red (+-10 %).
Rgba strain_colour(double strain) {
  const double t = std::clamp(strain / 0.1, -1.0, 1.0);
  const Rgba mid = {70, 70, 76, 255}, hi = {220, 40, 30, 255}, lo = {30, 90, 220, 255};
  const Rgba& e = t >= 0 ? hi : lo;
  const double a = std::abs(t);
  auto ch = [&](std::uint8_t p, std::uint8_t q) {
    return static_cast<std::uint8_t>(std::lround(p + a * (q - p)));
  };
  return {ch(mid.r, e.r), ch(mid.g, e.g), ch(mid.b, e.b), 255};
}

// Movie frames written on their own thread, so that encoding never holds up the interface.
class Recorder {
 public:
  Recorder(const std::string& path, int width, int height, double fps)
      : width_(width), height_(height) {
    MovieOptions mo;
    mo.fps = fps;
    mo.preset = "veryfast";
    writer_ = std::make_unique<VideoWriter>(path, width + (width & 1), height + (height & 1), mo);
    thread_ = std::thread([this] { loop(); });
  }
  ~Recorder() {
    try {
      finish();
    } catch (const std::exception&) {
    }
  }
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;
  void push(Image frame) {
    if (frame.width() != width_ || frame.height() != height_)
      frame = resize(frame, width_, height_);
    const std::lock_guard<std::mutex> lock(mutex_);
    if (queue_.size() < 64) queue_.push_back(std::move(frame));
    ++pushed_;
    cv_.notify_all();
  }
  // Writes what is queued, closes the file; throws the writer's error.
  void finish() {
    {
      const std::lock_guard<std::mutex> lock(mutex_);
      if (done_) return;
      done_ = true;
      cv_.notify_all();
    }
    if (thread_.joinable()) thread_.join();
    writer_->finish();
    if (!error_.empty()) throw Error(error_);
  }
  [[nodiscard]] const std::string& path() const { return writer_->path(); }
  [[nodiscard]] int frames() const { return pushed_; }

 private:
  void loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      cv_.wait(lock, [&] { return done_ || !queue_.empty(); });
      if (queue_.empty() && done_) return;
      Image f = std::move(queue_.front());
      queue_.pop_front();
      lock.unlock();
      try {
        if (f.width() != writer_->coded_width() || f.height() != writer_->coded_height()) {
          Image padded(writer_->coded_width(), writer_->coded_height(), {0, 0, 0, 255});
          blit(padded, f, 0, 0);
          f = std::move(padded);
        }
        if (error_.empty()) writer_->write(f);
      } catch (const std::exception& e) {
        error_ = e.what();
      }
      lock.lock();
    }
  }
  int width_, height_;
  std::unique_ptr<VideoWriter> writer_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<Image> queue_;
  bool done_ = false;
  int pushed_ = 0;
  std::string error_;
  std::thread thread_;
};

struct LayerFlags {
  bool skin = true, fascia = false, bone = false, springs = false, muscles = false, heatmap = false,
       wireframe = false;
  bool* get(const std::string& name) {
    if (name == "skin") return &skin;
    if (name == "fascia") return &fascia;
    if (name == "bone") return &bone;
    if (name == "springs") return &springs;
    if (name == "muscles") return &muscles;
    if (name == "heatmap") return &heatmap;
    if (name == "wireframe") return &wireframe;
    return nullptr;
  }
};

class Viewer {
 public:
  Viewer(const ViewArgs& a, std::shared_ptr<const Tissue> tissue, Rig rig,
         std::optional<ViewScript> script)
      : args_(a), tissue_(std::move(tissue)), rig_(std::move(rig)), script_(std::move(script)) {
    const std::size_t m = rig_.muscles.size();
    slider_.assign(m, 0.0f);
    weak_.assign(m, 1.0f);
    paralysed_.assign(m, false);
    partner_.assign(m, -1);
    for (std::size_t k = 0; k < m; ++k) {
      const Muscle& mu = rig_.muscles[k];
      if (mu.side == Side::Left) partner_[k] = rig_.find(mu.base + ".R");
      if (mu.side == Side::Right) partner_[k] = rig_.find(mu.base + ".L");
    }
    has_measures_ = tissue_->face.landmark_vertices >= 468;
    for (const std::string& name : builtin_expressions()) preset_names_.push_back(name);
  }

  int run();

 private:
  // Set-up and the pieces of a frame.
  void open_window();
  void close_window();
  void bind_script();
  void apply_initial_pose();
  void start_simulation();
  void update_frame();
  void draw_frame();
  void write_screenshots();
  void report();
  void panel();
  void readouts();
  void simulation_panel();
  void expressions_panel();
  void muscles_panel();
  void layers_panel();
  void camera_panel();
  void capture_panel();
  void muscle_sliders(Side side);
  void impairment_panel();
  void mouse();
  void pick(double x, double y);
  void draw_face();
  void render_face(const Camera& cam);
  bool run_script();  // false when the script asked to quit
  // A script step: Done (go on), Hold (not yet: again next frame), Yield (done; go on next
  // frame), Quit, Fail (script_failure_ says why).
  enum class ScriptStep { Done, Hold, Yield, Quit, Fail };
  ScriptStep script_step(const ViewScriptStep& s, Clock::time_point now);
  ScriptStep script_wait(const ViewScriptStep& s, Clock::time_point now);
  void script_action(const ViewScriptStep& s);
  void script_impairment(const ViewScriptStep& s);
  // Actions shared by the panel and the script.
  void set_slider(int k, double a);
  void set_muscles(const std::vector<int>& ks, double a);
  void choose_preset(const std::string& name_or_file);
  void save_expression(const std::string& path);
  void update_scales();
  void set_view(View view);
  void take_screenshot(const std::string& path);
  void start_recording(const std::string& path);
  void stop_recording();
  void set_integrator(Integrator integ, double dt_ms);
  void status(const std::string& line, bool error = false);
  [[nodiscard]] Camera camera() const;
  [[nodiscard]] Timeline timeline_of(const std::string& name_or_file);

  const ViewArgs& args_;
  std::shared_ptr<const Tissue> tissue_;
  Rig rig_;
  std::optional<ViewScript> script_;
  std::map<std::string, Timeline> timelines_;  // presets, by name or file
  std::unique_ptr<SimThread> sim_;
  SimSnapshot snap_;
  GLFWwindow* window_ = nullptr;
  bool imgui_ready_ = false, imgui_gl_ready_ = false;
  std::unique_ptr<Renderer> renderer_;
  std::unique_ptr<ViewTargets> targets_;
  std::unique_ptr<LineRenderer> lines_;
  GlErrorLog gl_errors_;
  int fb_w_ = 0, fb_h_ = 0, panel_w_ = 0, view_w_ = 1, view_h_ = 1;

  // Interface state.
  std::vector<float> slider_, weak_;
  std::vector<bool> paralysed_;
  std::vector<int> partner_;
  bool side_paralysed_[2] = {false, false};  // L, R
  float side_weak_[2] = {1.0f, 1.0f};
  bool link_ = false;
  LayerFlags layers_;
  float heat_max_mm_ = 3.0f;
  float speed_ = 1.0f;
  int integrator_index_ = 0;
  float dt_ms_ = 0;
  int selected_ = -1;
  bool scroll_to_selected_ = false;
  View view_ = View::Frontal;
  double yaw_ = 0, pitch_ = 0, zoom_ = 1;
  Vec3 pan_ = Vec3::Zero();
  std::vector<std::string> preset_names_;
  std::string expression_path_ = "view-expression.json";
  std::string screenshot_path_ = "view.png";
  std::string movie_path_ = "view.mp4";
  std::unique_ptr<Recorder> recorder_;
  double record_next_t_ = 0;
  std::string status_;
  bool status_error_ = false;
  bool has_measures_ = false;
  ApexMeasures measures_;
  std::uint64_t measured_version_ = 0;
  std::vector<std::string> pending_screenshots_;
  // Timing.
  double fps_ = 0, draw_ms_ = 0;
  std::string face_key_;
  std::uint64_t face_version_ = 0;
  Clock::time_point face_time_{};
  std::int64_t face_renders_ = 0;
  double scene_ms_ = 0, face_ms_ = 0, panel_ms_ = 0;  // totals [ms]
  std::int64_t frames_ = 0;
  Clock::time_point start_ = Clock::now();
  // Script.
  std::size_t script_pos_ = 0;
  bool script_waiting_ = false;
  Clock::time_point wait_until_{};
  double wait_sim_t_ = 0;
  Clock::time_point script_start_{};
  bool quit_ = false;
  std::string script_failure_;
};

const char* const kIntegrators[] = {"backward-euler", "static", "symplectic-euler", "rk4"};

Integrator integrator_at(int i) { return parse_integrator(kIntegrators[std::clamp(i, 0, 3)]); }
int integrator_index(Integrator integ) {
  for (int i = 0; i < 4; ++i)
    if (parse_integrator(kIntegrators[i]) == integ) return i;
  return 0;
}

void glfw_error(int code, const char* message) {
  std::fprintf(stderr, "sabiom: GLFW error 0x%x: %s\n", code, message ? message : "?");
}

void Viewer::status(const std::string& line, bool error) {
  status_ = line;
  status_error_ = error;
  std::fprintf(error ? stderr : stdout, "sabiom view: %s\n", line.c_str());
  std::fflush(error ? stderr : stdout);
}

Timeline Viewer::timeline_of(const std::string& name) {
  auto it = timelines_.find(name);
  if (it != timelines_.end()) return it->second;
  Timeline t(rig_, load_expression(find_expression(name)));
  timelines_.emplace(name, t);
  return t;
}

// Every name in the script is checked against the rig and the expression files before the window
// opens: mistakes are reported at once, with the file, line and action.
void Viewer::bind_script() {
  if (!script_) return;
  for (const ViewScriptStep& s : script_->steps) {
    try {
      switch (s.action) {
        case ViewAction::Set:
          (void)rig_.resolve(s.args[0]);
          break;
        case ViewAction::Paralyze:
        case ViewAction::Weaken:
          if (s.args[0] != "L" && s.args[0] != "R") (void)rig_.resolve(s.args[0]);
          break;
        case ViewAction::Preset:
          (void)timeline_of(s.args[0]);
          break;
        default:
          break;
      }
    } catch (const Error& e) {
      throw Error(script_->where(s) + ": " + e.what());
    }
  }
}

void Viewer::open_window() {
  glfwSetErrorCallback(glfw_error);
  if (!glfwInit())
    throw Error(
        "view: cannot open a window: GLFW found no display (is DISPLAY set? Without a screen run "
        "it under `xvfb-run -a -s \"-screen 0 1280x1024x24\" sabiom view ...`)");
  const auto [w, h] = parse_window_size(args_.size);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_OPENGL_DEBUG_CONTEXT, GLFW_TRUE);
  glfwWindowHint(GLFW_SAMPLES, 0);
  glfwWindowHint(GLFW_DOUBLEBUFFER, GLFW_TRUE);
  const std::string title = "SABiom view (level " +
                            std::to_string(tissue_->face.subdivision_level) + ", " +
                            std::to_string(tissue_->num_nodes()) + " nodes)";
  window_ = glfwCreateWindow(w, h, title.c_str(), nullptr, nullptr);
  if (!window_)
    throw Error(
        "view: cannot create a window with an OpenGL 3.3 core context (needs GLX: "
        "apt-get install libgl1 libglx-mesa0 libgl1-mesa-dri)");
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(0);  // the frame rate is capped by --max-fps
  if (epoxy_gl_version() < 33)
    throw Error("view: OpenGL " + std::to_string(epoxy_gl_version() / 10) + "." +
                std::to_string(epoxy_gl_version() % 10) + " is older than 3.3");
  gl_errors_.install();

  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  imgui_ready_ = true;
  ImGuiIO& io = ImGui::GetIO();
  io.IniFilename = nullptr;  // no imgui.ini written into the working folder
  ImGui::StyleColorsDark();
  ImGui::GetStyle().WindowRounding = 0;
  if (!ImGui_ImplGlfw_InitForOpenGL(window_, true))
    throw Error("view: Dear ImGui's GLFW backend failed to start");
  // The OpenGL 3 backend of Debian's libimgui.a loads OpenGL itself (its gl3w copy): it opens
  // libGL.so.1 and asks glXGetProcAddressARB, so it needs a GLX context (GLFW on X11 makes one).
  if (!ImGui_ImplOpenGL3_Init("#version 330 core"))
    throw Error(
        "view: Dear ImGui's OpenGL 3 backend cannot load OpenGL: it needs libGL.so.1 "
        "with GLX (apt-get install libgl1 libglx-mesa0)");
  imgui_gl_ready_ = true;
  renderer_ = std::make_unique<Renderer>();
  targets_ = std::make_unique<ViewTargets>(args_.msaa);
  lines_ = std::make_unique<LineRenderer>();
  gl_errors_.check("after the set-up");
  const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
  const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
  std::printf("sabiom view: OpenGL %s (%s), %s, %dx MSAA\n", version ? version : "?",
              renderer ? renderer : "?",
              gl_errors_.debug() ? "KHR_debug callback on" : "glGetError after each frame",
              targets_->samples());
  std::fflush(stdout);
}

void Viewer::close_window() {
  if (window_) glfwMakeContextCurrent(window_);
  recorder_.reset();
  lines_.reset();
  targets_.reset();
  renderer_.reset();
  if (imgui_gl_ready_) ImGui_ImplOpenGL3_Shutdown();
  if (imgui_ready_) {
    ImGui_ImplGlfw_Shutdown();
    ImGui::DestroyContext();
  }
  imgui_gl_ready_ = imgui_ready_ = false;
  if (window_) glfwDestroyWindow(window_);
  window_ = nullptr;
  glfwTerminate();
}

// ---------------------------------------------------------------------------------------------
// Actions

void Viewer::set_slider(int k, double a) {
  if (k < 0 || k >= static_cast<int>(slider_.size())) return;
  a = std::clamp(a, 0.0, 1.0);
  slider_[k] = static_cast<float>(a);
  sim_->set_activation(k, a);
  if (link_ && partner_[k] >= 0) {
    slider_[partner_[k]] = static_cast<float>(a);
    sim_->set_activation(partner_[k], a);
  }
}

void Viewer::set_muscles(const std::vector<int>& ks, double a) {
  for (int k : ks) set_slider(k, a);
}

void Viewer::choose_preset(const std::string& name) {
  try {
    sim_->start_ramp(timeline_of(name));
    status("expression '" + name + "' ramping in");
  } catch (const Error& e) {
    status(e.what(), true);
  }
}

void Viewer::save_expression(const std::string& path) {
  nlohmann::ordered_json j;
  j["format"] = "sabiom-expression";
  j["name"] = std::filesystem::path(path).stem().string();
  j["description"] = "Activations saved from sabiom view";
  j["duration_s"] = 1.0;
  j["interpolation"] = "smoothstep";
  std::string notes;
  for (int s = 0; s < 2; ++s) {
    if (side_paralysed_[s]) notes += std::string(" Side ") + (s ? "R" : "L") + " paralysed.";
    if (side_weak_[s] < 1)
      notes += std::string(" Side ") + (s ? "R" : "L") + " weakened to " +
               std::to_string(side_weak_[s]) + ".";
  }
  for (std::size_t k = 0; k < slider_.size(); ++k) {
    if (paralysed_[k]) notes += " " + rig_.muscles[k].name + " paralysed.";
    if (weak_[k] < 1)
      notes += " " + rig_.muscles[k].name + " weakened to " + std::to_string(weak_[k]) + ".";
  }
  if (!notes.empty()) j["notes"] = "Impairments when saved (not part of the expression):" + notes;
  nlohmann::ordered_json acts = nlohmann::ordered_json::object();
  for (std::size_t k = 0; k < slider_.size(); ++k) {
    const double a = std::round(static_cast<double>(slider_[k]) * 1e4) / 1e4;
    if (a > 0) acts[rig_.muscles[k].name] = {{0.0, 0.0}, {0.5, a}};
  }
  j["activations"] = acts;
  const std::filesystem::path parent = std::filesystem::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw file_error(path, "cannot write the expression file");
  status("saved the activations to " + path);
}

void Viewer::update_scales() {
  std::vector<double> s(slider_.size(), 1.0);
  for (std::size_t k = 0; k < s.size(); ++k) {
    const Side side = rig_.muscles[k].side;
    const int si = side == Side::Left ? 0 : side == Side::Right ? 1 : -1;
    const bool off = paralysed_[k] || (si >= 0 && side_paralysed_[si]);
    s[k] = off ? 0.0 : static_cast<double>(weak_[k]) * (si >= 0 ? side_weak_[si] : 1.0f);
  }
  sim_->set_scales(s);
}

void Viewer::set_view(View view) {
  view_ = view;
  yaw_ = pitch_ = 0;
  zoom_ = 1;
  pan_ = Vec3::Zero();
}

Camera Viewer::camera() const {
  Camera c = view_camera(*tissue_, view_, static_cast<double>(view_w_) / view_h_);
  const Vec3 d0 = c.eye - c.target;
  // Orbit: yaw about the vertical, pitch about the image's right direction.
  const Eigen::AngleAxisd yaw(yaw_, Vec3::UnitY());
  Vec3 d = yaw * d0;
  const Vec3 right = d.cross(Vec3::UnitY()).normalized();
  d = Eigen::AngleAxisd(pitch_, right) * d;
  c.target += pan_;
  c.eye = c.target + zoom_ * d;
  const double dist = (c.eye - c.target).norm();
  c.near_m = std::max(1e-3, dist - 0.3);
  c.far_m = dist + 0.6;
  return c;
}

void Viewer::take_screenshot(const std::string& path) { pending_screenshots_.push_back(path); }

void Viewer::start_recording(const std::string& path) {
  stop_recording();
  try {
    const std::filesystem::path parent = std::filesystem::path(path).parent_path();
    std::error_code ec;
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    recorder_ = std::make_unique<Recorder>(path, view_w_, view_h_, 30.0);
    record_next_t_ = snap_.time_s;
    status("recording the face view to " + path + " (30 frames per simulated second)");
  } catch (const Error& e) {
    status(e.what(), true);
  }
}

void Viewer::stop_recording() {
  if (!recorder_) return;
  try {
    recorder_->finish();
    status("wrote " + recorder_->path() + " (" + std::to_string(recorder_->frames()) + " frames)");
  } catch (const Error& e) {
    status(e.what(), true);
  }
  recorder_.reset();
}

void Viewer::set_integrator(Integrator integ, double dt_ms) {
  integrator_index_ = integrator_index(integ);
  sim_->set_integrator(integ, dt_ms > 0 ? dt_ms * 1e-3 : 0.0);
  dt_ms_ = static_cast<float>(1e3 * (dt_ms > 0 ? dt_ms * 1e-3 : sim_->default_dt(integ)));
}

// ---------------------------------------------------------------------------------------------
// The panel

void Viewer::muscle_sliders(Side side) {
  for (std::size_t k = 0; k < slider_.size(); ++k) {
    const Muscle& mu = rig_.muscles[k];
    if (mu.side != side) continue;
    ImGui::PushID(static_cast<int>(k));
    const bool sel = static_cast<int>(k) == selected_;
    if (sel) {
      ImGui::PushStyleColor(ImGuiCol_FrameBg, ImVec4(0.55f, 0.35f, 0.10f, 0.9f));
      ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.85f, 0.4f, 1.0f));
    }
    float v = slider_[k];
    ImGui::SetNextItemWidth(150);
    if (ImGui::SliderFloat(mu.base.c_str(), &v, 0.0f, 1.0f, "%.2f")) set_slider(int(k), v);
    if (ImGui::IsItemActivated()) selected_ = static_cast<int>(k);
    if (ImGui::IsItemHovered()) {
      char tip[160];
      std::snprintf(tip, sizeof tip, "%s: F_max %.2f N, force scale %.2f", mu.name.c_str(),
                    mu.f_max_n,
                    snap_.activation.size() > k && snap_.activation[k] > 0
                        ? snap_.effective[k] / snap_.activation[k]
                        : 1.0);
      ImGui::SetTooltip("%s", tip);
    }
    if (sel) {
      ImGui::PopStyleColor(2);
      if (scroll_to_selected_) {
        ImGui::SetScrollHereY(0.3f);
        scroll_to_selected_ = false;
      }
    }
    ImGui::PopID();
  }
}

void Viewer::impairment_panel() {
  bool changed = false;
  for (int s = 0; s < 2; ++s) {
    ImGui::PushID(s);
    changed |= ImGui::Checkbox(s == 0 ? "paralyse L" : "paralyse R", &side_paralysed_[s]);
    ImGui::SameLine();
    ImGui::SetNextItemWidth(140);
    changed |= ImGui::SliderFloat("strength", &side_weak_[s], 0.0f, 1.0f, "%.2f");
    ImGui::PopID();
  }
  if (ImGui::TreeNode("per muscle")) {
    for (std::size_t k = 0; k < weak_.size(); ++k) {
      ImGui::PushID(static_cast<int>(k) + 1000);
      bool p = paralysed_[k];
      if (ImGui::Checkbox("##p", &p)) {
        paralysed_[k] = p;
        if (link_ && partner_[k] >= 0) paralysed_[partner_[k]] = p;
        changed = true;
      }
      if (ImGui::IsItemHovered()) ImGui::SetTooltip("paralysed");
      ImGui::SameLine();
      ImGui::SetNextItemWidth(110);
      if (ImGui::SliderFloat(rig_.muscles[k].name.c_str(), &weak_[k], 0.0f, 1.0f, "%.2f")) {
        if (link_ && partner_[k] >= 0) weak_[partner_[k]] = weak_[k];
        changed = true;
      }
      ImGui::PopID();
    }
    ImGui::TreePop();
  }
  if (changed) update_scales();
}

// The figures above the controls: the model, the frame rate, time, mouth measures, errors.
void Viewer::readouts() {
  ImGui::Text("level %d: %d nodes, %zu springs, %zu muscles", tissue_->face.subdivision_level,
              tissue_->num_nodes(), tissue_->springs.size(), rig_.muscles.size());
  // Read-outs.
  ImGui::Text("%.1f fps (draw %.1f ms)   sim %.1f ms/step", fps_, draw_ms_, snap_.step_ms);
  ImGui::Text("t = %.3f s, %lld steps, %.2fx real time%s", snap_.time_s,
              static_cast<long long>(snap_.steps), snap_.speed_achieved,
              snap_.running ? "" : "  (paused)");
  if (has_measures_) {
    ImGui::Text("corners: R %.2f mm (%.0f deg)  L %.2f mm (%.0f deg)",
                measures_.corner_right.norm_mm, measures_.corner_right.angle_deg,
                measures_.corner_left.norm_mm, measures_.corner_left.angle_deg);
    ImGui::Text("mouth width %.2f mm (%+.2f mm, %+.1f %%)", measures_.width_mm,
                measures_.width_change_mm, measures_.width_change_pct);
    ImGui::Text("protrusion: upper %+.2f mm  lower %+.2f mm", measures_.upper_lip_dz_mm,
                measures_.lower_lip_dz_mm);
  } else {
    ImGui::TextDisabled("(mouth measures need a face with MediaPipe topology)");
  }
  if (!snap_.error.empty()) {
    ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.4f, 0.35f, 1.0f));
    ImGui::TextWrapped("simulation stopped: %s", snap_.error.c_str());
    ImGui::PopStyleColor();
  }
  if (!status_.empty()) {
    if (status_error_) ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1.0f, 0.4f, 0.35f, 1.0f));
    ImGui::TextWrapped("%s", status_.c_str());
    if (status_error_) ImGui::PopStyleColor();
  }
}

void Viewer::simulation_panel() {
  if (ImGui::Button(snap_.running ? "Pause" : "Play", ImVec2(60, 0)))
    sim_->set_running(!snap_.running);
  ImGui::SameLine();
  if (ImGui::Button("Step")) sim_->request_steps(1);
  ImGui::SameLine();
  if (ImGui::Button("Reset")) sim_->reset();
  ImGui::SameLine();
  if (ImGui::Button("Zero sliders"))
    for (std::size_t k = 0; k < slider_.size(); ++k) set_slider(static_cast<int>(k), 0.0);
  ImGui::SetNextItemWidth(160);
  if (ImGui::SliderFloat("speed (0: max)", &speed_, 0.0f, 4.0f, "%.2fx")) sim_->set_speed(speed_);
  ImGui::SetNextItemWidth(160);
  if (ImGui::Combo("integrator", &integrator_index_, kIntegrators, 4))
    set_integrator(integrator_at(integrator_index_), 0);
  ImGui::SetNextItemWidth(160);
  ImGui::InputFloat("step [ms]", &dt_ms_, 0, 0, "%.4f");
  if (ImGui::IsItemDeactivatedAfterEdit() && dt_ms_ > 0)
    set_integrator(integrator_at(integrator_index_), dt_ms_);
  if (snap_.rebuilding) ImGui::TextDisabled("setting up the model...");
}

void Viewer::expressions_panel() {
  for (std::size_t i = 0; i < preset_names_.size(); ++i) {
    if (i > 0) ImGui::SameLine();
    if (ImGui::Button(preset_names_[i].c_str())) choose_preset(preset_names_[i]);
  }
  ImGui::SetNextItemWidth(200);
  ImGui::InputText("##expr", &expression_path_);
  ImGui::SameLine();
  if (ImGui::Button("Save")) {
    try {
      save_expression(expression_path_);
    } catch (const Error& e) {
      status(e.what(), true);
    }
  }
  ImGui::SameLine();
  if (ImGui::Button("Load")) choose_preset(expression_path_);
}

void Viewer::muscles_panel() {
  ImGui::Checkbox("link symmetric pairs", &link_);
  ImGui::SameLine();
  ImGui::TextDisabled("(click a muscle in the picture)");
  const Side sides[3] = {Side::Left, Side::Right, Side::None};
  const char* names[3] = {"Left side (L, the subject's)", "Right side (R)", "Midline"};
  for (int s = 0; s < 3; ++s) {
    bool any = false;
    for (const Muscle& mu : rig_.muscles) any = any || mu.side == sides[s];
    if (!any) continue;
    if (scroll_to_selected_ && selected_ >= 0 && rig_.muscles[selected_].side == sides[s])
      ImGui::SetNextItemOpen(true);
    if (ImGui::TreeNodeEx(names[s], s == 0 ? ImGuiTreeNodeFlags_DefaultOpen : 0)) {
      muscle_sliders(sides[s]);
      ImGui::TreePop();
    }
  }
}

void Viewer::layers_panel() {
  ImGui::Checkbox("skin", &layers_.skin);
  ImGui::SameLine();
  ImGui::Checkbox("fascia", &layers_.fascia);
  ImGui::SameLine();
  ImGui::Checkbox("bone", &layers_.bone);
  ImGui::SameLine();
  ImGui::Checkbox("springs", &layers_.springs);
  ImGui::Checkbox("muscles", &layers_.muscles);
  ImGui::SameLine();
  ImGui::Checkbox("heat map", &layers_.heatmap);
  ImGui::SameLine();
  ImGui::Checkbox("wireframe", &layers_.wireframe);
  if (layers_.heatmap) {
    ImGui::SetNextItemWidth(160);
    ImGui::SliderFloat("heat max [mm]", &heat_max_mm_, 0.25f, 10.0f, "%.2f");
  }
}

void Viewer::camera_panel() {
  if (ImGui::Button("Frontal")) set_view(View::Frontal);
  ImGui::SameLine();
  if (ImGui::Button("Left")) set_view(View::Left);
  ImGui::SameLine();
  if (ImGui::Button("Right")) set_view(View::Right);
  ImGui::SameLine();
  if (ImGui::Button("Mouth")) set_view(View::Mouth);
  ImGui::TextDisabled("drag: orbit, right/shift-drag: pan, wheel: zoom");
}

void Viewer::capture_panel() {
  ImGui::SetNextItemWidth(200);
  ImGui::InputText("##png", &screenshot_path_);
  ImGui::SameLine();
  if (ImGui::Button("Screenshot")) take_screenshot(screenshot_path_);
  ImGui::SetNextItemWidth(200);
  ImGui::InputText("##mp4", &movie_path_);
  ImGui::SameLine();
  if (!recorder_) {
    if (ImGui::Button("Record")) start_recording(movie_path_);
  } else if (ImGui::Button("Stop")) {
    stop_recording();
  }
  if (recorder_) ImGui::Text("recording: %d frames", recorder_->frames());
}

void Viewer::panel() {
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(static_cast<float>(panel_w_), static_cast<float>(fb_h_)));
  ImGui::Begin("SABiom", nullptr,
               ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse |
                   ImGuiWindowFlags_NoSavedSettings);
  readouts();
  ImGui::Separator();
  // The controls scroll below the read-outs, which stay in sight.
  ImGui::BeginChild("controls");
  if (ImGui::CollapsingHeader("Simulation", ImGuiTreeNodeFlags_DefaultOpen)) {
    simulation_panel();
  }
  if (ImGui::CollapsingHeader("Expressions", ImGuiTreeNodeFlags_DefaultOpen)) {
    expressions_panel();
  }
  if (ImGui::CollapsingHeader("Muscles", ImGuiTreeNodeFlags_DefaultOpen)) {
    muscles_panel();
  }
  if (ImGui::CollapsingHeader("Paralysis and weakness")) impairment_panel();
  if (ImGui::CollapsingHeader("Layers", ImGuiTreeNodeFlags_DefaultOpen)) {
    layers_panel();
  }
  if (ImGui::CollapsingHeader("Camera", ImGuiTreeNodeFlags_DefaultOpen)) {
    camera_panel();
  }
  if (ImGui::CollapsingHeader("Capture")) {
    capture_panel();
  }
  ImGui::EndChild();
  ImGui::End();
}

// ---------------------------------------------------------------------------------------------
// Mouse and picking

void Viewer::mouse() {
  ImGuiIO& io = ImGui::GetIO();
  const ImVec2 p = io.MousePos;
  const bool in_view = p.x >= panel_w_ && p.x < fb_w_ && p.y >= 0 && p.y < fb_h_;
  if (io.WantCaptureMouse) return;
  if (in_view && io.MouseWheel != 0)
    zoom_ = std::clamp(zoom_ * std::pow(0.9, io.MouseWheel), 0.05, 5.0);
  const ImVec2 d = io.MouseDelta;
  const bool pan_drag = ImGui::IsMouseDragging(ImGuiMouseButton_Right) ||
                        ImGui::IsMouseDragging(ImGuiMouseButton_Middle) ||
                        (io.KeyShift && ImGui::IsMouseDragging(ImGuiMouseButton_Left));
  if (pan_drag) {
    const Camera c = camera();
    const double scale = 2 * (c.eye - c.target).norm() *
                         std::tan(0.5 * c.fov_y_deg * std::numbers::pi / 180) / view_h_;
    const Vec3 up = c.right().cross(c.forward());
    pan_ += (-d.x * c.right() + d.y * up) * scale;
  } else if (ImGui::IsMouseDragging(ImGuiMouseButton_Left)) {
    yaw_ -= 0.01 * d.x;
    pitch_ = std::clamp(pitch_ - 0.01 * d.y, -1.4, 1.4);
  }
  if (in_view && ImGui::IsMouseReleased(ImGuiMouseButton_Left)) {
    const ImVec2 drag = ImGui::GetMouseDragDelta(ImGuiMouseButton_Left, 0.0f);
    if (std::hypot(drag.x, drag.y) < 3) pick(p.x, p.y);
  }
}

// Selects the muscle whose cylinder, projected to the screen, passes nearest the point (window
// pixels); nothing when none passes within a few pixels.
void Viewer::pick(double wx, double wy) {
  const double x = wx - panel_w_, y = wy;
  if (x < 0 || x >= view_w_ || y < 0 || y >= view_h_) return;
  RenderOptions o;
  o.layers = Layers{false, false, false, true};
  const Camera cam = camera();
  const Scene s = make_scene(*tissue_, snap_.x, nullptr, &rig_, nullptr, o, cam);
  const double f_px = 0.5 * view_h_ / std::tan(0.5 * cam.fov_y_deg * std::numbers::pi / 180);
  int best = -1;
  double best_score = 1e300;
  for (std::size_t k = 0; k < s.cylinders.size(); ++k) {
    const SceneCylinder& c = s.cylinders[k];
    const Vec3 a = cam.project(c.a, view_w_, view_h_), b = cam.project(c.b, view_w_, view_h_);
    if (a.z() <= 0 || b.z() <= 0) continue;
    const Eigen::Vector2d pa(a.x(), a.y()), pb(b.x(), b.y()), q(x, y);
    const Eigen::Vector2d ab = pb - pa;
    const double t = std::clamp((q - pa).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
    const double dist = (pa + t * ab - q).norm();
    const double depth = a.z() + t * (b.z() - a.z());
    const double r_px = std::max(4.0, c.radius_m * f_px / depth);
    const double score = dist - r_px + 1e-3 * depth;  // inside the cylinder: < 0; nearer wins ties
    if (score < best_score) {
      best_score = score;
      best = c.muscle;
    }
  }
  if (best >= 0 && best_score <= 3) {
    selected_ = best;
    scroll_to_selected_ = true;
    status("selected " + rig_.muscles[best].name);
  }
}

// ---------------------------------------------------------------------------------------------
// Drawing

void Viewer::draw_face() {
  const Camera cam = camera();
  // The face is drawn again only when something it shows changed; otherwise the last picture
  // is copied (the panel is drawn every frame).
  // What the simulation changes is drawn at most 30 times a second (the rest of the frames go to
  // the panel); what the user changes (camera, layers, size) at once.
  const auto now = Clock::now();
  if (snap_.version != face_version_ &&
      (seconds(now - face_time_) >= 1.0 / 30 || recorder_ || !pending_screenshots_.empty())) {
    face_version_ = snap_.version;
  }
  std::ostringstream key;
  key.precision(17);
  key << face_version_ << ' ' << view_w_ << ' ' << view_h_ << ' ' << cam.eye.transpose() << ' '
      << cam.target.transpose() << ' ' << layers_.skin << layers_.fascia << layers_.bone
      << layers_.springs << layers_.muscles << layers_.heatmap << layers_.wireframe << ' '
      << heat_max_mm_;
  const bool redraw = key.str() != face_key_;
  if (redraw) {
    face_key_ = key.str();
    face_time_ = now;
    render_face(cam);
    ++face_renders_;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  glViewport(0, 0, fb_w_, fb_h_);
  glDisable(GL_SCISSOR_TEST);
  glClearColor(0.12f, 0.12f, 0.13f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  targets_->resolve_and_blit(panel_w_, 0, redraw);
  if (recorder_) {
    // A frame per 1/30 s of simulated time: the movie plays the motion at its real speed.
    int n = 0;
    while (snap_.time_s + 1e-9 >= record_next_t_ && n < 8) {
      ++n;
      record_next_t_ += 1.0 / 30.0;
    }
    if (snap_.time_s + 1e-9 >= record_next_t_) record_next_t_ = snap_.time_s + 1.0 / 30.0;
    if (n > 0) {
      const Image frame = targets_->read();
      for (int i = 0; i < n; ++i) recorder_->push(frame);
    }
  }
}

void Viewer::render_face(const Camera& cam) {
  const auto t0 = Clock::now();
  RenderOptions o;
  o.layers = Layers{layers_.skin, layers_.fascia, layers_.bone, layers_.muscles};
  o.heatmap = layers_.heatmap;
  o.heat_min_mm = 0;
  o.heat_max_mm = heat_max_mm_;
  o.wireframe = layers_.wireframe;
  o.background = {236, 238, 242, 255};
  const Eigen::VectorXd& rest = sim_->rest();
  Scene scene = make_scene(*tissue_, snap_.x, &rest, &rig_, &snap_.effective, o, cam);
  const auto t1 = Clock::now();
  targets_->bind(view_w_, view_h_);
  renderer_->draw(scene, cam, view_w_, view_h_);
  if (layers_.springs) {
    std::vector<Vec3> pts;
    std::vector<Rgba> cols;
    pts.reserve(2 * tissue_->springs.size());
    cols.reserve(2 * tissue_->springs.size());
    for (const Spring& sp : tissue_->springs) {
      const Vec3 a = snap_.x.segment<3>(3 * sp.i), b = snap_.x.segment<3>(3 * sp.j);
      const Rgba c = strain_colour((a - b).norm() / std::max(sp.rest_length, 1e-12) - 1.0);
      pts.push_back(a);
      pts.push_back(b);
      cols.push_back(c);
      cols.push_back(c);
    }
    lines_->draw(pts, cols, cam, view_w_, view_h_);
  }
  if (args_.profile) glFinish();
  const auto t2 = Clock::now();
  scene_ms_ += 1e3 * seconds(t1 - t0);
  face_ms_ += 1e3 * seconds(t2 - t1);
}

// ---------------------------------------------------------------------------------------------
// Scripts

// A wait of the script: Hold until it is over (Fail when the simulation stopped first).
Viewer::ScriptStep Viewer::script_wait(const ViewScriptStep& s, Clock::time_point now) {
  if (s.action == ViewAction::Wait) {
    if (!script_waiting_) {
      script_waiting_ = true;
      wait_until_ = now + std::chrono::microseconds(static_cast<long long>(s.number * 1e6));
    }
    if (now < wait_until_) return ScriptStep::Hold;
    script_waiting_ = false;
    return ScriptStep::Done;
  }
  if (!script_waiting_) {
    script_waiting_ = true;
    wait_sim_t_ = s.relative ? sim_->snapshot().time_s + s.number : s.number;
  }
  if (snap_.time_s + 1e-9 < wait_sim_t_) {
    if (!snap_.error.empty()) {
      script_failure_ = script_->where(s) +
                        ": the simulation stopped at t = " + std::to_string(snap_.time_s) +
                        " s: " + snap_.error;
      return ScriptStep::Fail;
    }
    return ScriptStep::Hold;
  }
  script_waiting_ = false;
  return ScriptStep::Done;
}

void Viewer::script_impairment(const ViewScriptStep& s) {
  const bool par = s.action == ViewAction::Paralyze;
  if (s.args[0] == "L" || s.args[0] == "R") {
    const int si = s.args[0] == "L" ? 0 : 1;
    if (par)
      side_paralysed_[si] = s.on;
    else
      side_weak_[si] = static_cast<float>(s.number);
  } else {
    for (int k : rig_.resolve(s.args[0])) {
      if (par)
        paralysed_[k] = s.on;
      else
        weak_[k] = static_cast<float>(s.number);
    }
  }
  update_scales();
}

// The script's actions that act at once (the waits, screenshots and quitting aside).
void Viewer::script_action(const ViewScriptStep& s) {
  switch (s.action) {
    case ViewAction::Set:
      set_muscles(rig_.resolve(s.args[0]), s.number);
      break;
    case ViewAction::Preset:
      choose_preset(s.args[0]);
      break;
    case ViewAction::Save:
      save_expression(s.args[0]);
      break;
    case ViewAction::Record:
      start_recording(s.args[0]);
      break;
    case ViewAction::StopRecord:
      stop_recording();
      break;
    case ViewAction::Play:
      sim_->set_running(true);
      snap_.running = true;
      break;
    case ViewAction::Pause:
      sim_->set_running(false);
      snap_.running = false;
      break;
    case ViewAction::Step:
      sim_->request_steps(static_cast<int>(s.number));
      snap_.running = false;
      break;
    case ViewAction::Reset:
      sim_->reset();
      snap_.time_s = 0;
      break;
    case ViewAction::View:
      set_view(parse_view(s.args[0]));
      break;
    case ViewAction::Layer:
      *layers_.get(s.args[0]) = s.on;
      break;
    case ViewAction::Integrator:
      set_integrator(parse_integrator(s.args[0]), 0);
      break;
    case ViewAction::Dt:
      set_integrator(integrator_at(integrator_index_), s.number * 1e3);
      break;
    case ViewAction::Speed:
      speed_ = static_cast<float>(s.number);
      sim_->set_speed(s.number);
      break;
    case ViewAction::Link:
      link_ = s.on;
      break;
    case ViewAction::Click:
      pick(s.number, s.number2);
      break;
    default:  // script_step's own
      break;
  }
}

Viewer::ScriptStep Viewer::script_step(const ViewScriptStep& s, Clock::time_point now) {
  switch (s.action) {
    case ViewAction::Wait:
    case ViewAction::WaitSim:
      return script_wait(s, now);
    case ViewAction::Screenshot:
      // Taken at the end of this frame; the script goes on in the next one.
      take_screenshot(s.args[0]);
      return ScriptStep::Yield;
    case ViewAction::Paralyze:
    case ViewAction::Weaken:
      script_impairment(s);
      return ScriptStep::Done;
    case ViewAction::Quit:
      return ScriptStep::Quit;
    default:
      script_action(s);
      return ScriptStep::Done;
  }
}

bool Viewer::run_script() {
  if (!script_ || script_pos_ >= script_->steps.size()) return true;
  const auto now = Clock::now();
  if (seconds(now - script_start_) > args_.script_timeout_s) {
    const ViewScriptStep& s = script_->steps[script_pos_];
    std::ostringstream m;
    m << script_->where(s) << ": timed out after " << args_.script_timeout_s
      << " s (--script-timeout) with the simulation at t = " << snap_.time_s << " s";
    script_failure_ = m.str();
    return false;
  }
  while (script_pos_ < script_->steps.size()) {
    const ScriptStep r = script_step(script_->steps[script_pos_], now);
    if (r == ScriptStep::Hold) return true;
    if (r == ScriptStep::Fail) return false;
    ++script_pos_;
    if (r == ScriptStep::Yield) return true;
    if (r == ScriptStep::Quit) return false;
  }
  return true;
}

void Viewer::apply_initial_pose() {
  const ActivationArgs& p = args_.pose;
  if (!p.expression.empty()) choose_preset(p.expression);
  for (const auto& [name, value] : p.activations())
    set_muscles(rig_.resolve(name, "--activate"), value);
  const Impairment imp = p.impairment();
  for (Side s : imp.paralysed_sides) side_paralysed_[s == Side::Left ? 0 : 1] = true;
  const std::vector<double> scales = muscle_scales(rig_, Impairment{{}, imp.scale});
  for (std::size_t k = 0; k < scales.size(); ++k) weak_[k] = static_cast<float>(scales[k]);
  update_scales();
}

// The simulation thread, with the options checked before the window opens, too.
void Viewer::start_simulation() {
  (void)args_.pose.activations();
  (void)args_.pose.impairment();
  if (!args_.pose.expression.empty()) (void)timeline_of(args_.pose.expression);
  DynamicsOptions base;
  base.integrator = parse_integrator(args_.integrator);
  base.time_step_s = args_.dt_s;
  base.threads = args_.threads;
  sim_ = std::make_unique<SimThread>(tissue_, rig_, base);
  snap_ = sim_->snapshot();
  integrator_index_ = integrator_index(base.integrator);
  dt_ms_ = static_cast<float>(1e3 * snap_.dt_s);
  speed_ = static_cast<float>(args_.speed);
  sim_->set_speed(args_.speed);
}

// The frame's layout, the latest snapshot, the sliders that follow it and the mouth measures.
void Viewer::update_frame() {
  panel_w_ = std::clamp(args_.panel, 0, fb_w_ / 2);
  view_w_ = std::max(fb_w_ - panel_w_, 16);
  view_h_ = std::max(fb_h_, 16);
  sim_->update(snap_);
  for (std::size_t k = 0; k < slider_.size() && k < snap_.activation.size(); ++k)
    slider_[k] = static_cast<float>(snap_.activation[k]);
  if (has_measures_ && measured_version_ != snap_.version) {
    try {
      measures_ = measure_apex(*tissue_, sim_->rest(), snap_.x);
    } catch (const Error&) {
      has_measures_ = false;
    }
    measured_version_ = snap_.version;
  }
}

// The screenshots asked for in this frame, read back from the window.
void Viewer::write_screenshots() {
  for (const std::string& path : pending_screenshots_) {
    try {
      const std::filesystem::path parent = std::filesystem::path(path).parent_path();
      std::error_code ec;
      if (!parent.empty()) std::filesystem::create_directories(parent, ec);
      write_png(path, read_window(fb_w_, fb_h_));
      char line[256];
      std::snprintf(line, sizeof line, "screenshot %s (%dx%d, t = %.3f s)", path.c_str(), fb_w_,
                    fb_h_, snap_.time_s);
      status(line);
    } catch (const Error& e) {
      if (script_) script_failure_ = e.what();
      status(e.what(), true);
    }
  }
  pending_screenshots_.clear();
}

void Viewer::draw_frame() {
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  ImGui::NewFrame();
  panel();
  mouse();
  ImGui::Render();
  draw_face();
  const auto panel_t0 = Clock::now();
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
  if (args_.profile) glFinish();
  panel_ms_ += 1e3 * seconds(Clock::now() - panel_t0);
  write_screenshots();
  gl_errors_.check("in a frame");
  glfwSwapBuffers(window_);
  ++frames_;
}

// The closing lines; throws when the script failed or OpenGL reported errors.
void Viewer::report() {
  const double wall = seconds(Clock::now() - start_);
  const SimSnapshot last = sim_->snapshot();
  std::printf(
      "sabiom view: %lld frames in %.2f s: %.1f fps (%.1f ms to draw a frame); simulation: "
      "%lld steps to t = %.3f s, %.1f ms per step (%s, dt %.4g s, %d thread%s); OpenGL errors: "
      "%d\n",
      static_cast<long long>(frames_), wall, wall > 0 ? frames_ / wall : 0.0, draw_ms_,
      static_cast<long long>(last.steps), last.time_s, last.step_ms, to_string(last.integrator),
      last.dt_s, args_.threads, args_.threads == 1 ? "" : "s", gl_errors_.count());
  std::fflush(stdout);
  if (args_.profile && frames_ > 0)
    std::printf(
        "sabiom view: face drawn %lld times: scene %.1f ms, OpenGL %.1f ms each; panel "
        "%.1f ms a frame\n",
        static_cast<long long>(face_renders_), scene_ms_ / std::max<double>(face_renders_, 1),
        face_ms_ / std::max<double>(face_renders_, 1), panel_ms_ / frames_);
  if (!script_failure_.empty()) throw Error(script_failure_);
  if (gl_errors_.count() > 0) {
    std::string m = "view: " + std::to_string(gl_errors_.count()) + " OpenGL error(s):";
    for (const std::string& e : gl_errors_.messages()) m += "\n  " + e;
    throw Error(m);
  }
}

int Viewer::run() {
  bind_script();
  start_simulation();
  struct Closer {
    Viewer* v;
    ~Closer() {
      v->sim_.reset();
      v->close_window();
    }
  } closer{this};
  open_window();
  apply_initial_pose();
  sim_->set_running(true);  // from the first frame on (not while the window opens)
  script_start_ = Clock::now();
  start_ = Clock::now();
  auto last_frame = Clock::now();
  double frame_budget = args_.max_fps > 0 ? 1.0 / args_.max_fps : 0.0;
  bool script_done = false;
  while (!glfwWindowShouldClose(window_)) {
    const auto frame_start = Clock::now();
    glfwPollEvents();
    glfwGetFramebufferSize(window_, &fb_w_, &fb_h_);
    if (fb_w_ <= 0 || fb_h_ <= 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      continue;
    }
    update_frame();
    if (!script_done && !run_script()) {
      script_done = true;
      quit_ = true;
    }
    draw_frame();
    const auto end = Clock::now();
    draw_ms_ = 0.9 * draw_ms_ + 0.1 * 1e3 * seconds(end - frame_start);
    const double dt = seconds(end - last_frame);
    last_frame = end;
    if (dt > 0) fps_ = fps_ > 0 ? 0.95 * fps_ + 0.05 / dt : 1.0 / dt;
    if (quit_ || !script_failure_.empty()) break;
    const double left = frame_budget - seconds(Clock::now() - frame_start);
    if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
  }
  stop_recording();
  report();
  return 0;
}

int run_view(const ViewArgs& a) {
  std::optional<ViewScript> script;
  if (!a.script.empty()) script = load_view_script(a.script);
  (void)parse_window_size(a.size);
  (void)parse_integrator(a.integrator);
  if (a.msaa < 0 || a.msaa > 16) throw Error("--msaa " + std::to_string(a.msaa) + ": give 0-16");
  std::fprintf(stderr, "sabiom: building the tissue (level %d)\n", a.face.subdivide);
  auto tissue = std::make_shared<const Tissue>(a.face.build());
  Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  Viewer viewer(a, tissue, std::move(rig), std::move(script));
  return viewer.run();
}

}  // namespace

void add_view(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "view", "Interactive viewer: muscle sliders, presets and the face simulated live");
  auto a = std::make_shared<ViewArgs>();
  a->face.add_to(*cmd, 1);
  a->pose.add_to(*cmd);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  cmd->add_option("--script", a->script,
                  "Replay the actions of this file (" + view_action_names() + "); see docs/CLI.md");
  cmd->add_option("--script-timeout", a->script_timeout_s,
                  "Fail a script that has not finished after this many seconds")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--size", a->size, "Window size WIDTHxHEIGHT [px]")->capture_default_str();
  cmd->add_option("--panel", a->panel, "Width of the panel on the left [px]")
      ->check(CLI::Range(0, 4096))
      ->capture_default_str();
  cmd->add_option("--integrator", a->integrator, "backward-euler, static, symplectic-euler, rk4")
      ->capture_default_str();
  cmd->add_option("--dt", a->dt_s, "Time step [s] (default: the integrator's)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--speed", a->speed,
                  "Simulated seconds per wall-clock second (0: as fast as it can)")
      ->check(CLI::Range(0.0, 100.0))
      ->capture_default_str();
  cmd->add_option("--threads", a->threads,
                  "OpenMP threads of the simulation (the interface keeps the rest)")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  cmd->add_option("--msaa", a->msaa, "Multisampling of the face view (0: off)")
      ->capture_default_str();
  cmd->add_option("--max-fps", a->max_fps, "Frame rate cap of the interface (0: none)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  cmd->add_flag("--profile", a->profile,
                "Print the time to build and draw the face and the panel (waits for OpenGL)");
  cmd->callback([=] { set_run([=] { return run_view(*a); }); });
}

}  // namespace sabiom::cli
