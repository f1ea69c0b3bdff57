// `sabiom demo`, the main job: it writes every promised file, its index.html refers only to files
// that exist, and the page loads in Debian's headless chromium without console errors, with a
// screenshot that is not blank. (Small sizes and level 0 keep the test short; the README's main
// job runs the same command at level 1.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <sabiom/render/image.hpp>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::read_file;
using test::run_command;
using test::shell_quote;

std::string chromium() {
  for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
    if (fs::exists(p)) return p;
  return "";
}

// The paper's four expressions in Release, where the clients (Blender, three.js) open their
// clips; two under the sanitizers, whose run checks the same code on fewer solves.
const std::vector<std::string>& demo_expressions() {
  static const std::vector<std::string> all{"joy", "sadness", "disgust", "kiss"};
  static const std::vector<std::string> two{"joy", "kiss"};
  return test::sanitizer_build() ? two : all;
}
std::string joined(const std::vector<std::string>& names) {
  std::string s;
  for (const std::string& n : names) s += (s.empty() ? "" : ",") + n;
  return s;
}

// ctest runs every test in its own process: one test runs the demo once and checks it all.
const fs::path& demo_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::path(SABIOM_TEST_TMP) / "demo";
    std::error_code ec;
    fs::remove_all(d, ec);
    // Under the sanitizers without the .glb's single-muscle targets: the same static solves as
    // the apex poses, forty more of them (the Release run checks the targets, in three.js).
    const std::string targets = test::sanitizer_build() ? " --no-muscle-targets" : "";
    const auto r =
        run_command(cli("demo --subdivide 0 --expressions " + joined(demo_expressions()) +
                        " --size 160 --movie-size 96 --fps 10 --dt 0.02" + targets + " --out " +
                        shell_quote(d.string())));
    EXPECT_EQ(r.exit_code, 0) << r.output();
    EXPECT_TRUE(contains(r.output(), "index.html")) << r.output();
    return d;
  }();
  return dir;
}

void check_files() {
  const fs::path& d = demo_dir();
  for (const char* f :
       {"index.html", "summary.json", "grid.png", "grid-mouth.png", "grid-heatmap.png",
        "export/face.glb", "export/neutral.obj", "export/joy.pc2", "export/kiss.pc2"})
    EXPECT_TRUE(fs::exists(d / f)) << f;
  // Neutral and the expressions side by side (160 px panels), the mouth grid less tall.
  const Image grid = read_png((d / "grid.png").string());
  const Image mouths = read_png((d / "grid-mouth.png").string());
  const int panels = static_cast<int>(demo_expressions().size()) + 1;
  EXPECT_GE(grid.width(), panels * 160);
  EXPECT_LT(grid.width(), (panels + 1) * 160);
  EXPECT_EQ(mouths.width(), grid.width());
  EXPECT_LT(mouths.height(), grid.height());
  for (const std::string& name : demo_expressions()) {
    const char* e = name.c_str();
    EXPECT_TRUE(fs::exists(d / "export" / (name + ".pc2"))) << name;
    for (const char* f : {"frontal.png", "compare.png", "lateral.png", "mouth.png", "heatmap.png",
                          "muscles.png", "forces.svg", "landmarks.svg"}) {
      EXPECT_TRUE(fs::exists(d / e / f)) << e << "/" << f;
    }
    EXPECT_GT(fs::file_size(d / e / (std::string(e) + ".mp4")), 1000u) << e;
    EXPECT_GT(fs::file_size(d / e / (std::string(e) + ".gif")), 1000u) << e;
    // Neutral | expression: twice as wide as a single render.
    const Image cmp = read_png((d / e / "compare.png").string());
    EXPECT_GT(cmp.width(), 2 * 160 - 1);
  }
  const auto summary = nlohmann::json::parse(read_file(d / "summary.json"));
  const auto& joy = summary.at("expressions").at("joy").at("measures");
  EXPECT_GT(joy.at("corner_left").at("d_mm")[1].get<double>(), 0.5) << "joy raises the corner";
  const auto& kiss = summary.at("expressions").at("kiss").at("measures");
  EXPECT_LT(kiss.at("width_change_pct").get<double>(), -5) << "the kiss narrows the mouth";
  // The table shows the figures.
  const std::string html = read_file(d / "index.html");
  EXPECT_TRUE(contains(html, "<table id=\"figures\">"));
  EXPECT_TRUE(contains(html, "<td>joy</td>"));
  EXPECT_TRUE(contains(html, "<td>kiss</td>"));
}

void check_references() {
  const fs::path& d = demo_dir();
  const std::string html = read_file(d / "index.html");
  const std::regex ref("(?:src|href)=\"([^\"#:]+)\"");
  int refs = 0;
  for (auto it = std::sregex_iterator(html.begin(), html.end(), ref); it != std::sregex_iterator();
       ++it) {
    ++refs;
    EXPECT_TRUE(fs::exists(d / (*it)[1].str())) << (*it)[1].str();
  }
  EXPECT_GT(refs, 20);
}

void check_chromium() {
  const std::string browser = chromium();
  ASSERT_FALSE(browser.empty())
      << "Debian's chromium is not installed (scripts/setup.sh installs it)";
  const fs::path& d = demo_dir();
  const fs::path shot = fs::path(SABIOM_TEST_TMP) / "demo_screenshot.png";
  const fs::path profile = fs::path(SABIOM_TEST_TMP) / "demo_chromium_profile";
  std::error_code ec;
  fs::remove(shot, ec);
  fs::remove_all(profile, ec);
  const std::string cmd = shell_quote(browser) +
                          " --headless --no-sandbox --disable-gpu --no-first-run "
                          "--disable-dev-shm-usage --hide-scrollbars --enable-logging=stderr "
                          "--v=0 --user-data-dir=" +
                          shell_quote(profile.string()) +
                          " --window-size=1280,1600 --screenshot=" + shell_quote(shot.string()) +
                          " " + shell_quote("file://" + fs::absolute(d / "index.html").string());
  const auto r = run_command(cmd);
  ASSERT_EQ(r.exit_code, 0) << r.output();
  // Console messages are logged as "CONSOLE(line)" / ":CONSOLE:"; errors name the source.
  for (const char* bad :
       {"Uncaught", "ERR_FILE_NOT_FOUND", "Failed to load resource", "console.error"})
    EXPECT_FALSE(contains(r.output(), bad)) << bad << " in:\n" << r.output();
  ASSERT_TRUE(fs::exists(shot)) << r.output();
  const Image img = read_png(shot.string());
  ASSERT_GT(img.width(), 0);
  // Not blank: many distinct colours, and not almost all one colour.
  std::set<std::uint32_t> colours;
  std::size_t white = 0;
  for (const Rgba& p : img.pixels()) {
    colours.insert((p.r >> 3) << 10 | (p.g >> 3) << 5 | (p.b >> 3));
    white += p.r > 245 && p.g > 245 && p.b > 245;
  }
  EXPECT_GT(colours.size(), 200u);
  EXPECT_LT(static_cast<double>(white) / img.pixels().size(), 0.97);
}

// The demo's exports for animators: UVs and no issue in the Khronos validator's report, `vt` and
// `vn` in the OBJ.
void check_export_files() {
  const fs::path& d = demo_dir();
  const std::string obj = read_file(d / "export" / "neutral.obj");
  EXPECT_TRUE(contains(obj, "\nvt ")) << "neutral.obj has no texture coordinates";
  EXPECT_TRUE(contains(obj, "\nvn ")) << "neutral.obj has no normals";
  // Each face corner as v/vt/vn.
  const auto f = obj.find("\nf ");
  ASSERT_NE(f, std::string::npos);
  const std::string face = obj.substr(f + 1, obj.find('\n', f + 1) - f - 1);
  EXPECT_EQ(std::count(face.begin(), face.end(), '/'), 6) << face;
  const char* env = std::getenv("SABIOM_GLTF_VALIDATOR");
  const char* home = std::getenv("HOME");
  const std::string validator = env && *env ? env
                                            : std::string(home ? home : "") +
                                                  "/.cache/sabiom/npm/node_modules/gltf-validator";
  ASSERT_TRUE(fs::exists(fs::path(validator) / "index.js"))
      << "the Khronos glTF validator is not installed in " << validator
      << ": run scripts/setup.sh install (or set SABIOM_GLTF_VALIDATOR)";
  const auto r = run_command(
      "node " + shell_quote(std::string(SABIOM_SOURCE_DIR) + "/scripts/validate_gltf.js") + " " +
      shell_quote((d / "export" / "face.glb").string()) + " --validator " + shell_quote(validator));
  const auto report = nlohmann::json::parse(r.out, nullptr, false);
  ASSERT_TRUE(report.is_object()) << r.output();
  EXPECT_EQ(report["issues"]["numErrors"], 0) << report.dump(2);
  EXPECT_EQ(report["issues"]["numWarnings"], 0) << report.dump(2);
  EXPECT_GE(report["info"].value("maxUVs", 0), 1) << report["info"].dump(2);
}

// Debian's Blender 3.4, headless, imports the demo's .glb (shape keys, actions and their frame
// ranges) and its OBJ with each .pc2 on a Mesh Cache modifier (tests/clients/blender_check.py).
void check_blender() {
  ASSERT_TRUE(fs::exists("/usr/bin/blender"))
      << "Debian's blender is not installed (scripts/setup.sh installs it)";
  const auto r = run_command(
      "/usr/bin/blender -b --factory-startup --python-exit-code 1 --python " +
      shell_quote(std::string(SABIOM_SOURCE_DIR) + "/tests/clients/blender_check.py") + " -- " +
      shell_quote((demo_dir() / "export").string()) + " " + joined(demo_expressions()));
  EXPECT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.out, "blender_check: passed")) << r.output();
}

// three.js (the npm package that scripts/setup.sh installs, pinned by its SHA-256) loads the .glb
// with GLTFLoader in headless chromium, lists its morph targets and clips, plays the first clip
// to its middle with AnimationMixer and renders it (tests/clients/three_check.html).
void check_threejs() {
  const std::string browser = chromium();
  ASSERT_FALSE(browser.empty()) << "Debian's chromium is not installed";
  const char* env = std::getenv("SABIOM_THREE_DIR");
  const char* home = std::getenv("HOME");
  const std::string three =
      env && *env ? env : std::string(home ? home : "") + "/.cache/sabiom/npm/node_modules/three";
  ASSERT_TRUE(fs::exists(fs::path(three) / "build" / "three.module.js"))
      << "three.js is not installed in " << three
      << ": run scripts/setup.sh install (or set SABIOM_THREE_DIR)";
  const fs::path dir = fs::path(SABIOM_TEST_TMP) / "demo_three";
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir);
  std::string page = read_file(fs::path(SABIOM_SOURCE_DIR) / "tests/clients/three_check.html");
  page = std::regex_replace(page, std::regex("@THREE@"), "file://" + fs::absolute(three).string());
  page = std::regex_replace(page, std::regex("@GLB@"),
                            "file://" + fs::absolute(demo_dir() / "export" / "face.glb").string());
  test::write_file(dir / "page.html", page);
  const fs::path shot = dir / "shot.png";
  const auto r = run_command(
      shell_quote(browser) +
      " --headless --no-sandbox --no-first-run --disable-dev-shm-usage --hide-scrollbars "
      "--allow-file-access-from-files --enable-unsafe-swiftshader --use-angle=swiftshader "
      "--enable-logging=stderr --v=0 --virtual-time-budget=10000 --window-size=640,640 "
      "--user-data-dir=" +
      shell_quote((dir / "profile").string()) + " --screenshot=" + shell_quote(shot.string()) +
      " " + shell_quote("file://" + (dir / "page.html").string()));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  for (const char* bad : {"Uncaught", "Failed to load resource", "cannot load"})
    EXPECT_FALSE(contains(r.output(), bad)) << bad << " in:\n" << r.output();
  std::smatch m;
  const std::string out = r.output();
  ASSERT_TRUE(std::regex_search(out, m, std::regex("three_check: (\\{.*\\})\", source"))) << out;
  const auto j = nlohmann::json::parse(m[1].str());
  std::vector<std::string> targets = j["morphTargets"];
  EXPECT_EQ(targets.front(), "joy");
  for (const char* name : {"kiss", "zygomaticus_major.L", "mouthSmileLeft", "jawOpen",
                           "mouthPucker", "mouthFunnel", "mouthLeft"})
    EXPECT_NE(std::find(targets.begin(), targets.end(), name), targets.end()) << name;
  ASSERT_EQ(j["clips"].size(), demo_expressions().size());
  for (std::size_t k = 0; k < demo_expressions().size(); ++k)
    EXPECT_EQ(j["clips"][k]["name"], demo_expressions()[k]);
  EXPECT_GT(j["weights"][0].get<double>(), 0.05) << "joy half-way in its clip";
  EXPECT_TRUE(j["hasUv"].get<bool>());
  // The screenshot: not blank, the face (non-white pixels) in frame, away from the edges.
  const Image img = read_png(shot.string());
  ASSERT_EQ(img.width(), 640);
  int x0 = img.width(), x1 = -1, y0 = img.height(), y1 = -1;
  std::set<std::uint32_t> colours;
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x) {
      const Rgba& p = img.at(x, y);
      if (p.r > 245 && p.g > 245 && p.b > 245) continue;
      colours.insert((p.r >> 3) << 10 | (p.g >> 3) << 5 | (p.b >> 3));
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  EXPECT_GT(colours.size(), 100u) << "a shaded face, not a flat silhouette";
  EXPECT_GT(x0, 0);
  EXPECT_LT(x1, img.width() - 1);
  EXPECT_GT(y0, 0);
  EXPECT_LT(y1, img.height() - 1);
  EXPECT_GT(y1 - y0, 2 * img.height() / 5) << "the face fills much of the frame";
}

// The page's 3D view in headless chromium with WebGL (SwiftShader): `url` loaded once, its
// screenshot and the view's "sabiom_view: {json}" report. `flags`: more of chromium's. `serve`:
// the folder to serve over HTTP on a free port of 127.0.0.1 for the run (`url` then names the
// port as @PORT@).
struct ViewRun {
  test::CommandResult r;
  nlohmann::json report;
  Image shot;
};

ViewRun view3d_run(const std::string& url, const std::string& name, const std::string& flags = "",
                   const fs::path& serve = {}) {
  const fs::path dir = fs::path(SABIOM_TEST_TMP) / "demo_view3d";
  const fs::path shot = dir / (name + ".png"), profile = dir / (name + "_profile");
  std::error_code ec;
  fs::create_directories(dir, ec);
  fs::remove(shot, ec);
  fs::remove_all(profile, ec);
  std::string cmd = shell_quote(chromium()) +
                    " --headless --no-sandbox --no-first-run --disable-dev-shm-usage "
                    "--hide-scrollbars --enable-unsafe-swiftshader --use-angle=swiftshader "
                    "--enable-logging=stderr --v=0 --virtual-time-budget=10000 "
                    "--window-size=1280,1400 " +
                    flags + " --user-data-dir=" + shell_quote(profile.string()) +
                    " --screenshot=" + shell_quote(shot.string()) + " " + shell_quote(url);
  if (!serve.empty()) {
    // A static server in the same process as the browser's launcher: it ends with the browser.
    const std::string py =
        "import functools,http.server,subprocess,sys,threading\n"
        "h=functools.partial(http.server.SimpleHTTPRequestHandler,directory=sys.argv[1])\n"
        "s=http.server.ThreadingHTTPServer(('127.0.0.1',0),h)\n"
        "threading.Thread(target=s.serve_forever,daemon=True).start()\n"
        "sys.exit(subprocess.call(sys.argv[2].replace('@PORT@',str(s.server_port)),shell=True))\n";
    cmd = "python3 -c " + shell_quote(py) + " " + shell_quote(serve.string()) + " " +
          shell_quote(cmd);
  }
  ViewRun v;
  v.r = run_command(cmd);
  EXPECT_EQ(v.r.exit_code, 0) << v.r.output();
  const std::string out = v.r.output();
  for (const char* bad : {"Uncaught", "ERR_FILE_NOT_FOUND", "Failed to load resource",
                          "console.error", "cannot start", "code 404"})
    EXPECT_FALSE(contains(out, bad)) << bad << " in:\n" << out;
  std::smatch m;
  if (std::regex_search(out, m, std::regex("sabiom_view: (\\{.*\\})\", source")))
    v.report = nlohmann::json::parse(m[1].str(), nullptr, false);
  EXPECT_TRUE(v.report.is_object()) << "no sabiom_view report in:\n" << out;
  if (fs::exists(shot)) v.shot = read_png(shot.string());
  EXPECT_GT(v.shot.width(), 0) << out;
  return v;
}

// The report lists the .glb's targets by group and its clips, with WebGL on.
void check_view3d_report(const nlohmann::json& j) {
  ASSERT_TRUE(j.is_object());
  EXPECT_TRUE(j.value("webgl", false)) << j.dump();
  const std::vector<std::string> targets = j.value("targets", std::vector<std::string>{});
  for (const char* name : {"joy", "kiss", "zygomaticus_major.L", "jaw", "jawOpen", "mouthFunnel"})
    EXPECT_NE(std::find(targets.begin(), targets.end(), name), targets.end()) << name;
  EXPECT_EQ(j["groups"].value("Expressions", 0), static_cast<int>(demo_expressions().size()))
      << j["groups"].dump();
  EXPECT_GT(j["groups"].value("Muscles", 0), 10) << j["groups"].dump();
  EXPECT_GT(j["groups"].value("ARKit shapes", 0), 10) << j["groups"].dump();
  ASSERT_EQ(j["clips"].size(), demo_expressions().size()) << j.dump();
  for (std::size_t k = 0; k < demo_expressions().size(); ++k)
    EXPECT_EQ(j["clips"][k]["name"], demo_expressions()[k]);
}

// Pixels of `a` and `b` that differ (by more than 24 in the sum of the channels), inside the
// rectangle [x, x + w) x [y, y + h) and outside it.
std::pair<long, long> changed_pixels(const Image& a, const Image& b, int x, int y, int w, int h) {
  long in = 0, out = 0;
  for (int py = 0; py < a.height(); ++py)
    for (int px = 0; px < a.width(); ++px) {
      const Rgba &p = a.at(px, py), &q = b.at(px, py);
      const int d = std::abs(p.r - q.r) + std::abs(p.g - q.g) + std::abs(p.b - q.b);
      if (d <= 24) continue;
      (px >= x && px < x + w && py >= y && py < y + h ? in : out) += 1;
    }
  return {in, out};
}

// The 3D view from file:// without --allow-file-access-from-files (three.js and the .glb come as
// classic scripts), at rest and with #morph=joy:1, which moves the joy slider by its own input
// event: the face changes in the canvas and nearly nothing else on the page does. Then once
// from a static server.
void check_view3d() {
  const fs::path& d = demo_dir();
  ASSERT_TRUE(fs::exists(d / "viewer" / "three-src.js")) << "the demo found no three.js";
  ASSERT_TRUE(fs::exists(d / "viewer" / "face-glb.js"));
  const std::string url = "file://" + fs::absolute(d / "index.html").string();
  const ViewRun rest = view3d_run(url, "rest");
  const ViewRun joy = view3d_run(url + "#morph=joy:1", "joy");
  check_view3d_report(rest.report);
  check_view3d_report(joy.report);
  EXPECT_TRUE(rest.report["weights"].empty()) << rest.report.dump();
  EXPECT_EQ(joy.report["applied"].value("joy", 0.0), 1.0) << joy.report.dump();
  EXPECT_EQ(joy.report["weights"].value("joy", 0.0), 1.0) << joy.report.dump();
  EXPECT_EQ(joy.report["weights"].size(), 1u) << joy.report.dump();
  ASSERT_EQ(rest.report["canvas"], joy.report["canvas"]);
  const std::vector<int> c = rest.report["canvas"];
  ASSERT_EQ(c.size(), 4u);
  ASSERT_EQ(rest.shot.width(), joy.shot.width());
  ASSERT_EQ(rest.shot.height(), joy.shot.height());
  ASSERT_LE(c[0] + c[2], rest.shot.width()) << "the canvas is in the screenshot";
  ASSERT_LE(c[1] + c[3], rest.shot.height()) << "the canvas is in the screenshot";
  // The canvas shows a shaded face: many colours (smooth shading: 8 bits per channel).
  std::set<std::uint32_t> colours;
  for (int y = c[1]; y < c[1] + c[3]; ++y)
    for (int x = c[0]; x < c[0] + c[2]; ++x) {
      const Rgba& p = rest.shot.at(x, y);
      colours.insert(static_cast<std::uint32_t>(p.r) << 16 | p.g << 8 | p.b);
    }
  const auto [in, out] = changed_pixels(rest.shot, joy.shot, c[0], c[1], c[2], c[3]);
  const long canvas_area = static_cast<long>(c[2]) * c[3];
  const long page_area = static_cast<long>(rest.shot.width()) * rest.shot.height() - canvas_area;
  std::printf(
      "view3d: canvas %dx%d at (%d, %d), %zu colours; joy:1 changes %ld of its %ld pixels "
      "(%.2f %%) and %ld of the %ld outside (%.3f %%)\n",
      c[2], c[3], c[0], c[1], colours.size(), in, canvas_area, 100.0 * in / canvas_area, out,
      page_area, 100.0 * out / page_area);
  EXPECT_GT(colours.size(), 300u) << "a shaded face in the canvas";
  EXPECT_GT(in, canvas_area / 100) << "joy at weight 1 changes the face";
  // Outside the canvas only the joy slider's row changes.
  EXPECT_LT(out, page_area / 200) << "the rest of the page stays the same";
  // From a static server (python3's http.server), as a page on the web is opened.
  const ViewRun served =
      view3d_run("http://127.0.0.1:@PORT@/index.html#morph=kiss:0.5", "served", "", d);
  check_view3d_report(served.report);
  EXPECT_EQ(served.report["weights"].value("kiss", 0.0), 0.5) << served.report.dump();
  // Without WebGL: a message on the page and a report, no error.
  const ViewRun off = view3d_run(url + "#morph=joy:1", "off", "--disable-3d-apis");
  EXPECT_FALSE(off.report.value("webgl", true)) << off.report.dump();
}

TEST(Demo, MainJobWritesEverythingAndItsPageLoadsInChromium) {
  {
    SCOPED_TRACE("files");
    check_files();
  }
  {
    SCOPED_TRACE("references");
    check_references();
  }
  {
    SCOPED_TRACE("chromium");
    check_chromium();
  }
  {
    SCOPED_TRACE("export files");
    check_export_files();
  }
  // The clients read the same files in both builds: once, in the normal build.
  if (!test::sanitizer_build()) {
    {
      SCOPED_TRACE("blender");
      check_blender();
    }
    {
      SCOPED_TRACE("three.js");
      check_threejs();
    }
    {
      SCOPED_TRACE("3D view");
      check_view3d();
    }
  }
}

// Without three.js the demo still succeeds: one warning line, and the page's 3D view section
// says how to get three.js and refers to no viewer file.
TEST(Demo, WithoutThreeJsItWarnsAndThePageSaysHowToGetIt) {
  const fs::path d = fs::path(SABIOM_TEST_TMP) / "demo_no_three";
  std::error_code ec;
  fs::remove_all(d, ec);
  const auto r = run_command(
      "SABIOM_THREE_DIR=" + shell_quote((d / "no_three").string()) + " " +
      cli("demo --subdivide 0 --expressions joy --size 64 --fps 5 --dt 0.05 --no-movies "
          "--no-muscle-targets --quiet --out " +
          shell_quote(d.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.err, "sabiom: warning: three.js not found (" +
                                  (d / "no_three" / "build" / "three.module.min.js").string()))
      << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  const std::string html = read_file(d / "index.html");
  EXPECT_TRUE(contains(html, "The 3D view needs three.js")) << html;
  EXPECT_FALSE(contains(html, "viewer/")) << html;
  EXPECT_FALSE(fs::exists(d / "viewer"));
}

TEST(Demo, BadArgumentsGiveClearErrors) {
  auto r = run_command(cli("demo --expressions nosuch --out " +
                           shell_quote((fs::path(SABIOM_TEST_TMP) / "demo_bad").string())));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.output(), "nosuch")) << r.output();
  r = run_command(cli("demo --size 10 --out " +
                      shell_quote((fs::path(SABIOM_TEST_TMP) / "demo_bad").string())));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.output(), "--size")) << r.output();
  r = run_command(cli("demo --three /no/such --out " +
                      shell_quote((fs::path(SABIOM_TEST_TMP) / "demo_bad").string())));
  EXPECT_EQ(r.exit_code, 1) << r.output();
  EXPECT_TRUE(contains(r.output(), "/no/such/build/three.module.min.js")) << r.output();
}

}  // namespace
}  // namespace sabiom
