// `sabiom demo`, the main job: it writes every promised file, its index.html refers only to files
// that exist, and the page loads in Debian's headless chromium without console errors, with a
// screenshot that is not blank. (Small sizes and level 0 keep the test short; the README's main
// job runs the same command at level 1.)
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <regex>
#include <sabiom/image.hpp>
#include <set>
#include <string>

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

// ctest runs every test in its own process: one test runs the demo once and checks it all.
const fs::path& demo_dir() {
  static const fs::path dir = [] {
    const fs::path d = fs::path(SABIOM_TEST_TMP) / "demo";
    std::error_code ec;
    fs::remove_all(d, ec);
    const auto r =
        run_command(cli("demo --subdivide 0 --expressions joy,kiss --size 160 "
                        "--movie-size 96 --fps 10 --dt 0.02 --out " +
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
  // Neutral and the two expressions side by side (160 px panels), the mouth grid less tall.
  const Image grid = read_png((d / "grid.png").string());
  const Image mouths = read_png((d / "grid-mouth.png").string());
  EXPECT_GE(grid.width(), 3 * 160);
  EXPECT_LT(grid.width(), 4 * 160);
  EXPECT_EQ(mouths.width(), grid.width());
  EXPECT_LT(mouths.height(), grid.height());
  for (const char* e : {"joy", "kiss"}) {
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
}

}  // namespace
}  // namespace sabiom
