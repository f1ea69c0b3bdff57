// SVG line plots and `sabiom plot`.
#include <cmath>
#include <limits>
#include <map>
#include <sabiom/render/plot.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

using test::cli;
using test::contains;
using test::fresh_tmp_dir;
using test::read_file;
using test::run_command;
using test::shell_quote;
using test::write_file;

// A minimal XML check: every element closes in order, attributes are quoted, no stray '<' or
// unescaped '&'. Returns "" when well formed, else what is wrong.
std::string xml_problem(const std::string& s) {
  std::vector<std::string> stack;
  std::size_t p = 0;
  int roots = 0;
  while (p < s.size()) {
    if (s[p] != '<') {
      if (s[p] == '&') {
        const std::size_t semi = s.find(';', p);
        const std::string ent = s.substr(p, semi == std::string::npos ? 8 : semi - p + 1);
        if (ent != "&amp;" && ent != "&lt;" && ent != "&gt;" && ent != "&quot;" && ent != "&apos;")
          return "bad entity " + ent + " at " + std::to_string(p);
      }
      if (s[p] == '>') return "stray '>' at " + std::to_string(p);
      ++p;
      continue;
    }
    const std::size_t end = s.find('>', p);
    if (end == std::string::npos) return "unclosed tag at " + std::to_string(p);
    const std::string tag = s.substr(p + 1, end - p - 1);
    p = end + 1;
    if (tag.empty()) return "empty tag";
    if (tag[0] == '?' || tag[0] == '!') continue;
    if (tag.find('<') != std::string::npos) return "'<' inside tag " + tag;
    // Quotes inside a tag come in pairs.
    if (std::count(tag.begin(), tag.end(), '"') % 2 != 0) return "unbalanced quotes: " + tag;
    if (tag[0] == '/') {
      const std::string name = tag.substr(1);
      if (stack.empty() || stack.back() != name)
        return "</" + name + "> closes " + (stack.empty() ? "nothing" : "<" + stack.back() + ">");
      stack.pop_back();
      continue;
    }
    const std::string name = tag.substr(0, tag.find_first_of(" \t\n/"));
    if (stack.empty()) ++roots;
    if (tag.back() != '/') stack.push_back(name);
  }
  if (!stack.empty()) return "<" + stack.back() + "> never closed";
  if (roots != 1) return std::to_string(roots) + " root elements";
  return "";
}

// The value of attribute `name` in the first element of `svg` starting with `start` at or after
// `from`.
std::string attribute(const std::string& svg, const std::string& start, const std::string& name,
                      std::size_t from = 0) {
  const std::size_t e = svg.find(start, from);
  if (e == std::string::npos) return "";
  const std::size_t close = svg.find('>', e);
  const std::string tag = svg.substr(e, close - e);
  const std::size_t a = tag.find(" " + name + "=\"");
  if (a == std::string::npos) return "";
  const std::size_t v = a + name.size() + 3;
  return tag.substr(v, tag.find('"', v) - v);
}

struct Rect {
  double x, y, w, h;
};

std::vector<Rect> plot_areas(const std::string& svg) {
  std::vector<Rect> out;
  const std::string key = "<rect class=\"plot-area\"";
  for (std::size_t p = svg.find(key); p != std::string::npos; p = svg.find(key, p + 1))
    out.push_back({std::stod(attribute(svg, key, "x", p)), std::stod(attribute(svg, key, "y", p)),
                   std::stod(attribute(svg, key, "width", p)),
                   std::stod(attribute(svg, key, "height", p))});
  return out;
}

// The points of every polyline of series `name`, in order.
std::vector<std::vector<std::pair<double, double>>> polylines(const std::string& svg,
                                                              const std::string& name) {
  std::vector<std::vector<std::pair<double, double>>> out;
  const std::string key = "<polyline class=\"series\" data-series=\"" + name + "\"";
  for (std::size_t p = svg.find(key); p != std::string::npos; p = svg.find(key, p + 1)) {
    std::istringstream in(attribute(svg, key, "points", p));
    std::vector<std::pair<double, double>> pts;
    double x, y;
    char comma;
    while (in >> x >> comma >> y) pts.emplace_back(x, y);
    out.push_back(pts);
  }
  return out;
}

TEST(Plot, NiceTicks) {
  const auto t = nice_ticks(0, 0.3, 8);
  ASSERT_EQ(t.size(), 7u);
  EXPECT_NEAR(t[1], 0.05, 1e-12);
  EXPECT_NEAR(t.back(), 0.3, 1e-12);
  const auto u = nice_ticks(0.1, 9.7, 6);
  EXPECT_EQ(u, (std::vector<double>{0, 2, 4, 6, 8, 10}));
  const auto n = nice_ticks(-0.73, 0.18, 8);
  EXPECT_LE(n.front(), -0.73);
  EXPECT_GE(n.back(), 0.18);
  EXPECT_LE(n.size(), 8u);
  const auto flat = nice_ticks(2, 2, 8);  // degenerate: widened around the value
  EXPECT_LT(flat.front(), 2);
  EXPECT_GT(flat.back(), 2);
}

TEST(Plot, SvgIsWellFormedAndNamesEverySeries) {
  Figure fig;
  fig.title = "Forces <joy> & more";
  PlotPanel a;
  a.title = "Panel A";
  a.y = {"force", "N", {}, {}};
  a.series.push_back({"zygomaticus_major.L F", {0, 0.1, 0.2}, {0, 1, 1.5}, "", false});
  a.series.push_back({"zygomaticus_major.L u", {0, 0.1, 0.2}, {0, 2, 2}, "", true});
  PlotPanel b;
  b.y = {"|d|", "mm", {}, {}};
  b.series.push_back({"a<b & \"c\"", {0, 1}, {3, 4}, "", false});
  fig.panels = {a, b};
  const std::string svg = to_svg(fig);
  EXPECT_EQ(xml_problem(svg), "");
  EXPECT_TRUE(contains(svg, "<svg xmlns=\"http://www.w3.org/2000/svg\""));
  EXPECT_TRUE(contains(svg, "Forces &lt;joy&gt; &amp; more"));
  EXPECT_TRUE(contains(svg, ">zygomaticus_major.L F</text>"));
  EXPECT_TRUE(contains(svg, ">zygomaticus_major.L u</text>"));
  EXPECT_TRUE(contains(svg, ">a&lt;b &amp; &quot;c&quot;</text>"));
  EXPECT_TRUE(contains(svg, ">force [N]</text>"));
  EXPECT_TRUE(contains(svg, ">|d| [mm]</text>"));
  EXPECT_TRUE(contains(svg, ">time [s]</text>"));
  EXPECT_TRUE(contains(svg, "stroke-dasharray"));
  EXPECT_EQ(plot_areas(svg).size(), 2u);
  EXPECT_EQ(svg, to_svg(fig));                                    // deterministic
  EXPECT_EQ(xml_problem("<svg><g></svg>"), "</svg> closes <g>");  // the checker itself
}

TEST(Plot, PolylineCoordinatesMapTheData) {
  Figure fig;
  PlotPanel p;
  p.x = {"time", "s", 0.0, 2.0};
  p.y = {"force", "N", -1.0, 3.0};
  p.series.push_back({"s", {0, 1, 2, 0.5}, {-1, 1, 3, 0}, "", false});
  PlotPanel q;  // ranges from the data: y in [0.1, 9.7] gives the axis [0, 10]
  q.series.push_back({"auto", {0, 0.25, 0.5}, {0.1, 5, 9.7}, "", false});
  fig.panels = {p, q};
  fig.title = "T";
  PlotOptions o;
  o.max_ticks = 6;
  const std::string svg = to_svg(fig, o);
  const auto areas = plot_areas(svg);
  ASSERT_EQ(areas.size(), 2u);
  const Rect r = areas[0];
  const auto lines = polylines(svg, "s");
  ASSERT_EQ(lines.size(), 1u);
  ASSERT_EQ(lines[0].size(), 4u);
  const double want[4][2] = {{r.x, r.y + r.h},
                             {r.x + r.w / 2, r.y + r.h / 2},
                             {r.x + r.w, r.y},
                             {r.x + r.w / 4, r.y + r.h * 0.75}};
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR(lines[0][i].first, want[i][0], 0.006) << "point " << i;
    EXPECT_NEAR(lines[0][i].second, want[i][1], 0.006) << "point " << i;
  }
  const Rect r2 = areas[1];
  EXPECT_GT(r2.y, r.y + r.h);  // stacked below
  const auto autos = polylines(svg, "auto");
  ASSERT_EQ(autos.size(), 1u);
  ASSERT_EQ(autos[0].size(), 3u);
  EXPECT_NEAR(autos[0][0].first, r2.x, 0.006);
  EXPECT_NEAR(autos[0][2].first, r2.x + r2.w, 0.006);       // x axis [0, 0.5]
  EXPECT_NEAR(autos[0][1].second, r2.y + r2.h / 2, 0.006);  // 5 is the middle of [0, 10]
  EXPECT_NEAR(autos[0][0].second, r2.y + r2.h * 0.99, 0.006);
  // The layout agrees.
  const auto layout = layout_figure(fig, o);
  ASSERT_EQ(layout.size(), 2u);
  EXPECT_EQ(layout[1].y_min, 0);
  EXPECT_EQ(layout[1].y_max, 10);
  EXPECT_NEAR(layout[0].map_y(1), r.y + r.h / 2, 1e-9);
}

TEST(Plot, NonFiniteValuesBreakTheLine) {
  Figure fig;
  PlotPanel p;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  p.series.push_back({"gap", {0, 1, 2, 3, 4}, {1, 2, nan, 3, 4}, "", false});
  fig.panels = {p};
  const auto lines = polylines(to_svg(fig), "gap");
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].size(), 2u);
  EXPECT_EQ(lines[1].size(), 2u);
}

TEST(Plot, Errors) {
  Figure fig;
  PlotPanel p;
  p.series.push_back({"bad", {0, 1, 2}, {1, 2}, "", false});
  fig.panels = {p};
  test::expect_error([&] { (void)to_svg(fig); }, {"bad", "3 x values", "2 y values"});
  fig.panels[0].series[0].y.push_back(3);
  fig.panels[0].y.min = 2.0;
  fig.panels[0].y.max = 1.0;
  test::expect_error([&] { (void)to_svg(fig); }, {"empty"});
  fig.panels[0].y = {};
  const auto dir = fresh_tmp_dir();
  const std::string path = (dir / "missing" / "a.svg").string();
  test::expect_error([&] { write_svg(path, fig); }, {path});
}

// ---------------------------------------------------------------------------------------------
// `sabiom plot`

// A synthetic run: two muscles (one idle), landmarks 0, 13, 14, 17, 61, 291 over three frames;
// landmark 61 moves (3, 4, 0) mm by the last frame, 13-14 open by 2 mm.
void write_run(const test::fs::path& dir) {
  test::fs::create_directories(dir);
  write_file(dir / "muscles.csv",
             "t_s,muscle,input,force_n\n"
             "0.0000,zygomaticus_major.L,0,0\n0.0000,mentalis,0,0\n"
             "0.5000,zygomaticus_major.L,0.5,0.4\n0.5000,mentalis,0,0\n"
             "1.0000,zygomaticus_major.L,1,0.9\n1.0000,mentalis,0,0\n");
  std::string lm = "t_s,landmark,x_mm,y_mm,z_mm\n";
  for (int f = 0; f < 3; ++f) {
    const double s = f / 2.0;
    for (int v : {0, 13, 14, 17, 61, 291}) {
      double x = v == 13 || v == 14 ? 0 : v, y = 0, z = 0;
      if (v == 61) {
        x += 3 * s;
        y += 4 * s;
      }
      if (v == 13) y += 1 * s;
      if (v == 14) y -= 1 * s;
      std::ostringstream row;
      row << s << "," << v << "," << x << "," << y << "," << z << "\n";
      lm += row.str();
    }
  }
  write_file(dir / "landmarks.csv", lm);
}

TEST(PlotCli, SyntheticRunMapsTheValues) {
  const auto dir = fresh_tmp_dir();
  write_run(dir / "run");
  const auto r = run_command(cli("plot --run " + shell_quote((dir / "run").string()) + " --out " +
                                 shell_quote((dir / "plots").string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  const std::string forces = read_file(dir / "plots" / "forces.svg");
  const std::string lms = read_file(dir / "plots" / "landmarks.svg");
  EXPECT_EQ(xml_problem(forces), "");
  EXPECT_EQ(xml_problem(lms), "");
  // No summary.json: the input is plotted as activation in its own panel; idle muscles are left
  // out by default.
  EXPECT_TRUE(contains(forces, ">zygomaticus_major.L F</text>"));
  EXPECT_TRUE(contains(forces, ">activation</text>"));
  EXPECT_FALSE(contains(forces, "mentalis"));
  // |d| of 61 reaches 5 mm at t = 1 s: the top right corner of the axis [0, 5] x [0, 1].
  const auto areas = plot_areas(lms);
  ASSERT_EQ(areas.size(), 3u);
  const auto corner = polylines(lms, "61 (corner right)");
  ASSERT_EQ(corner.size(), 2u);  // |d| and dz panels
  ASSERT_EQ(corner[0].size(), 3u);
  EXPECT_NEAR(corner[0][2].first, areas[0].x + areas[0].w, 0.006);
  EXPECT_NEAR(corner[0][2].second, areas[0].y, 0.006);
  EXPECT_NEAR(corner[0][1].second, areas[0].y + areas[0].h / 2, 0.006);  // 2.5 mm
  const auto opening = polylines(lms, "13-14");
  ASSERT_EQ(opening.size(), 1u);
  EXPECT_NEAR(opening[0][2].second, areas[2].y, 0.006);  // +2 mm, the axis [0, 2]

  // With summary.json, u is in newtons (activation x F_max x scale) beside F.
  write_file(dir / "run" / "summary.json",
             R"({"expression": "test", "muscles": [{"name": "zygomaticus_major.L",
                 "f_max_n": 2.0, "scale": 0.5}, {"name": "mentalis", "f_max_n": 1, "scale": 1}]})");
  const auto r2 = run_command(cli("plot --run " + shell_quote((dir / "run").string()) +
                                  " --muscles mentalis,zygomaticus_major --landmarks 291"));
  ASSERT_EQ(r2.exit_code, 0) << r2.output();
  const std::string f2 = read_file(dir / "run" / "forces.svg");
  EXPECT_TRUE(contains(f2, "Muscles: test"));
  EXPECT_TRUE(contains(f2, ">mentalis F</text>"));
  const auto u = polylines(f2, "zygomaticus_major.L u");
  const auto a2 = plot_areas(f2);
  ASSERT_EQ(a2.size(), 1u);
  ASSERT_EQ(u.size(), 1u);
  EXPECT_NEAR(u[0][2].second, a2[0].y, 0.006);  // u = 1 x 2 x 0.5 = 1 N, the axis [0, 1]
  const std::string l2 = read_file(dir / "run" / "landmarks.svg");
  EXPECT_TRUE(contains(l2, "291 (corner left)"));
  EXPECT_FALSE(contains(l2, "61 (corner right)"));
}

TEST(PlotCli, ErrorsNameTheFileLineAndField) {
  const auto dir = fresh_tmp_dir();
  const test::fs::path run = dir / "run";
  auto plot = [&](const std::string& extra = "") {
    return run_command(cli("plot --run " + shell_quote(run.string()) + " " + extra));
  };
  test::fs::create_directories(run);
  auto r = plot();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "muscles.csv: cannot open")) << r.err;

  write_run(run);
  write_file(run / "muscles.csv", "time,muscle,input,force\n0,a,0,0\n");
  r = plot();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "muscles.csv:1: header 'time,muscle,input,force'")) << r.err;

  write_file(run / "muscles.csv", "t_s,muscle,input,force_n\n0,a,0,0\n0.1,a,0.5,abc\n");
  r = plot();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "muscles.csv:3: field 'force_n' (column 4): 'abc'")) << r.err;

  write_file(run / "muscles.csv", "t_s,muscle,input,force_n\n0,a,0,0\n0.1,a,0.5\n");
  r = plot();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "muscles.csv:3: 3 fields, expected 4")) << r.err;

  write_run(run);
  write_file(run / "landmarks.csv", "t_s,landmark,x_mm,y_mm,z_mm\n0,61,1,2,3\n0,x,1,2,3\n");
  r = plot();
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "landmarks.csv:3: field 'landmark' (column 2): 'x'")) << r.err;

  write_run(run);
  r = plot("--muscles buccinator");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "no muscle 'buccinator'")) << r.err;
  EXPECT_TRUE(contains(r.err, "zygomaticus_major.L")) << r.err;
  r = plot("--landmarks 61,400");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "landmarks.csv")) << r.err;
  EXPECT_TRUE(contains(r.err, "landmark 400")) << r.err;
  r = plot("--landmarks 6a");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "--landmarks '6a'")) << r.err;
  r = run_command(cli("plot --run " + shell_quote((dir / "nothing").string())));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "nothing: --run: not a folder")) << r.err;
}

TEST(PlotCli, PlotsASimulateRun) {
  const auto dir = fresh_tmp_dir();
  const std::string run = (dir / "joy").string();
  auto r =
      run_command(cli("simulate --expression joy --subdivide 0 --duration 0.1 --fps 30 "
                      "--integrator static --tolerance 1e-3 --max-iterations 20 --quiet "
                      "--out " +
                      shell_quote(run)));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  r = run_command(cli("plot --run " + shell_quote(run)));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.out, "forces.svg")) << r.out;
  const std::string forces = read_file(dir / "joy" / "forces.svg");
  const std::string lms = read_file(dir / "joy" / "landmarks.svg");
  EXPECT_EQ(xml_problem(forces), "");
  EXPECT_EQ(xml_problem(lms), "");
  EXPECT_TRUE(contains(forces, "Muscles: joy"));
  EXPECT_TRUE(contains(forces, ">zygomaticus_major.L F</text>"));
  EXPECT_TRUE(contains(forces, ">zygomaticus_major.L u</text>"));
  // Muscles joy leaves idle are not plotted.
  const std::string csv = read_file(dir / "joy" / "muscles.csv");
  std::map<std::string, bool> active;
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) {
    const auto a = line.find(','), b = line.find(',', a + 1), c = line.find(',', b + 1);
    const std::string name = line.substr(a + 1, b - a - 1);
    active[name] = active[name] || std::stod(line.substr(b + 1, c - b - 1)) != 0;
  }
  int idle = 0;
  for (const auto& [name, on] : active) {
    EXPECT_EQ(contains(forces, ">" + name + " F</text>"), on) << name;
    idle += on ? 0 : 1;
  }
  EXPECT_GT(idle, 0);
  for (const char* s : {"61 (corner right)", "291 (corner left)", "0 (upper lip)", "17 (lower lip)",
                        ">13-14</text>"})
    EXPECT_TRUE(contains(lms, s)) << s;
}

}  // namespace
}  // namespace sabiom
