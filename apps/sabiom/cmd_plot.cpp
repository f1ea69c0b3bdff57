// `sabiom plot`: muscle forces and landmark displacements of a `sabiom simulate` run as SVG.
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/render/plot.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

namespace fs = std::filesystem;

struct PlotArgs {
  std::string run;
  std::string out;  // empty: the run folder
  std::vector<std::string> muscles;
  std::vector<std::string> landmarks;
  std::string title;
};

// A CSV file with a fixed header: rows of fields with their line numbers.
struct CsvRow {
  int line = 0;
  std::vector<std::string> fields;
};

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::string join(const std::vector<std::string>& v, const std::string& sep) {
  std::string s;
  for (const std::string& x : v) s += (s.empty() ? "" : sep) + x;
  return s;
}

std::vector<CsvRow> read_csv(const std::string& path, const std::vector<std::string>& header) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw file_error(path, "cannot open (write it with `sabiom simulate --out " +
                               fs::path(path).parent_path().string() + "`)");
  std::string line;
  int number = 0;
  const std::string want = join(header, ",");
  std::vector<CsvRow> rows;
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (number == 1) {
      if (line != want)
        throw file_error(path + ":1", "header '" + line + "', expected '" + want + "'");
      continue;
    }
    if (line.empty()) continue;
    CsvRow row{number, split(line, ',')};
    if (row.fields.size() != header.size()) {
      std::ostringstream s;
      s << row.fields.size() << " fields, expected " << header.size() << " (" << want << ")";
      throw file_error(path + ":" + std::to_string(number), s.str());
    }
    rows.push_back(std::move(row));
  }
  if (number == 0) throw file_error(path, "empty file, expected the header '" + want + "'");
  return rows;
}

double number_field(const std::string& path, const CsvRow& row, std::size_t col,
                    const std::string& name) {
  const std::string& f = row.fields[col];
  double v = 0;
  const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
  if (ec != std::errc() || end != f.data() + f.size() || f.empty() || !std::isfinite(v))
    throw file_error(path + ":" + std::to_string(row.line), "field '" + name + "' (column " +
                                                                std::to_string(col + 1) + "): '" +
                                                                f + "' is not a finite number");
  return v;
}

int index_field(const std::string& path, const CsvRow& row, std::size_t col,
                const std::string& name) {
  const std::string& f = row.fields[col];
  int v = 0;
  const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
  if (ec != std::errc() || end != f.data() + f.size() || f.empty() || v < 0)
    throw file_error(path + ":" + std::to_string(row.line), "field '" + name + "' (column " +
                                                                std::to_string(col + 1) + "): '" +
                                                                f + "' is not a landmark index");
  return v;
}

struct MuscleTrack {
  std::string name;
  std::vector<double> t, input, force_n;
};

std::vector<MuscleTrack> read_muscles(const std::string& path) {
  std::vector<MuscleTrack> tracks;
  std::map<std::string, std::size_t> index;
  for (const CsvRow& row : read_csv(path, {"t_s", "muscle", "input", "force_n"})) {
    const double t = number_field(path, row, 0, "t_s");
    const std::string& name = row.fields[1];
    if (name.empty())
      throw file_error(path + ":" + std::to_string(row.line), "field 'muscle' (column 2) is empty");
    const double u = number_field(path, row, 2, "input");
    const double f = number_field(path, row, 3, "force_n");
    auto [it, added] = index.emplace(name, tracks.size());
    if (added) tracks.push_back({name, {}, {}, {}});
    MuscleTrack& m = tracks[it->second];
    m.t.push_back(t);
    m.input.push_back(u);
    m.force_n.push_back(f);
  }
  if (tracks.empty()) throw file_error(path, "no rows below the header");
  return tracks;
}

struct LandmarkTrack {
  std::vector<double> t;
  std::vector<std::array<double, 3>> p_mm;
};

std::map<int, LandmarkTrack> read_landmarks(const std::string& path) {
  std::map<int, LandmarkTrack> tracks;
  for (const CsvRow& row : read_csv(path, {"t_s", "landmark", "x_mm", "y_mm", "z_mm"})) {
    const double t = number_field(path, row, 0, "t_s");
    const int v = index_field(path, row, 1, "landmark");
    LandmarkTrack& l = tracks[v];
    l.t.push_back(t);
    l.p_mm.push_back({number_field(path, row, 2, "x_mm"), number_field(path, row, 3, "y_mm"),
                      number_field(path, row, 4, "z_mm")});
  }
  if (tracks.empty()) throw file_error(path, "no rows below the header");
  return tracks;
}

// F_max x scale per muscle from the run's summary.json, when it has them.
std::map<std::string, double> input_scales(const fs::path& summary, std::string& expression) {
  std::map<std::string, double> out;
  std::ifstream in(summary);
  if (!in) return out;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.contains("expression") && j["expression"].is_string())
      expression = j["expression"].get<std::string>();
    for (const auto& m : j.at("muscles"))
      out[m.at("name").get<std::string>()] = m.at("f_max_n").get<double>() * m.value("scale", 1.0);
  } catch (const nlohmann::json::exception& e) {
    std::cerr << "sabiom: note: " << summary.string() << ": " << e.what()
              << "; plotting the input as activation\n";
    out.clear();
  }
  return out;
}

std::string landmark_name(int v) {
  static const std::map<int, std::string> names = {
      {61, "corner right"},       {291, "corner left"},      {0, "upper lip"}, {17, "lower lip"},
      {13, "upper lip, inner"},   {14, "lower lip, inner"},  {1, "nose tip"},  {152, "chin"},
      {78, "inner corner right"}, {308, "inner corner left"}};
  const auto it = names.find(v);
  return it == names.end() ? std::to_string(v) : std::to_string(v) + " (" + it->second + ")";
}

const LandmarkTrack& find_landmark(const std::map<int, LandmarkTrack>& tracks, int v,
                                   const std::string& path) {
  const auto it = tracks.find(v);
  if (it == tracks.end()) {
    std::ostringstream s;
    s << "--landmarks: landmark " << v << " is not in the file (it has " << tracks.begin()->first
      << "-" << tracks.rbegin()->first << ")";
    throw file_error(path, s.str());
  }
  return it->second;
}

int parse_landmark(const std::string& text) {
  int v = -1;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || text.empty() || v < 0)
    throw Error("--landmarks '" + text + "': expected a landmark index (61) or a pair (13-14)");
  return v;
}

Figure forces_figure(const std::vector<MuscleTrack>& all, const std::vector<std::string>& wanted,
                     const std::map<std::string, double>& scale, const std::string& title,
                     const std::string& path) {
  std::vector<const MuscleTrack*> chosen;
  if (!wanted.empty()) {
    for (const std::string& w : wanted) {
      bool found = false;
      for (const MuscleTrack& m : all) {
        if (m.name == w || m.name.rfind(w + ".", 0) == 0) {
          if (std::find(chosen.begin(), chosen.end(), &m) == chosen.end()) chosen.push_back(&m);
          found = true;
        }
      }
      if (!found) {
        std::vector<std::string> names;
        for (const MuscleTrack& m : all) names.push_back(m.name);
        throw file_error(path,
                         "--muscles: no muscle '" + w + "' (muscles: " + join(names, ", ") + ")");
      }
    }
  } else {
    for (const MuscleTrack& m : all) {
      bool active = false;
      for (double u : m.input) active = active || u != 0;
      if (active) chosen.push_back(&m);
    }
    if (chosen.empty())
      for (const MuscleTrack& m : all) chosen.push_back(&m);
  }
  bool in_newtons = true;
  for (const MuscleTrack* m : chosen) in_newtons = in_newtons && scale.count(m->name) > 0;

  Figure fig;
  fig.title = title;
  PlotPanel force;
  force.y = {"force", "N", {}, {}};
  static const std::array<const char*, 10> colours = {"#1f77b4", "#ff7f0e", "#2ca02c", "#d62728",
                                                      "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
                                                      "#bcbd22", "#17becf"};
  PlotPanel input;
  input.title = "Input u (activation, 0-1)";
  input.y = {"activation", "", {}, {}};
  for (std::size_t k = 0; k < chosen.size(); ++k) {
    const MuscleTrack& m = *chosen[k];
    const std::string colour = colours[k % colours.size()];
    force.series.push_back({m.name + " F", m.t, m.force_n, colour, false});
    std::vector<double> u = m.input;
    if (in_newtons) {
      for (double& x : u) x *= scale.at(m.name);
      force.series.push_back({m.name + " u", m.t, u, colour, true});
    } else {
      input.series.push_back({m.name, m.t, u, colour, false});
    }
  }
  if (in_newtons) {
    force.title = "Muscle force F (solid) following its input u (dashed), equation 6";
  } else {
    force.title = "Muscle force F";
    fig.panels.push_back(input);
  }
  fig.panels.push_back(force);
  return fig;
}

Figure landmarks_figure(const std::map<int, LandmarkTrack>& tracks,
                        const std::vector<std::string>& list, const std::string& title,
                        const std::string& path) {
  std::vector<int> singles;
  std::vector<std::pair<int, int>> pairs;
  for (const std::string& item : list) {
    const std::size_t dash = item.find('-');
    if (dash != std::string::npos) {
      pairs.emplace_back(parse_landmark(item.substr(0, dash)),
                         parse_landmark(item.substr(dash + 1)));
    } else {
      singles.push_back(parse_landmark(item));
    }
  }
  Figure fig;
  fig.title = title;
  PlotPanel norm, dz, dist;
  norm.title = "Displacement |d| against the first frame";
  norm.y = {"|d|", "mm", {}, {}};
  dz.title = "Forward displacement dz (protrusion) against the first frame";
  dz.y = {"dz", "mm", {}, {}};
  dist.title = "Change of distance against the first frame (lip opening for 13-14)";
  dist.y = {"distance change", "mm", {}, {}};
  for (int v : singles) {
    const LandmarkTrack& l = find_landmark(tracks, v, path);
    PlotSeries n{landmark_name(v), l.t, {}, "", false}, z{landmark_name(v), l.t, {}, "", false};
    const auto& p0 = l.p_mm.front();
    for (const auto& p : l.p_mm) {
      const double dx = p[0] - p0[0], dy = p[1] - p0[1], dzv = p[2] - p0[2];
      n.y.push_back(std::sqrt(dx * dx + dy * dy + dzv * dzv));
      z.y.push_back(dzv);
    }
    norm.series.push_back(std::move(n));
    dz.series.push_back(std::move(z));
  }
  for (const auto& [a, b] : pairs) {
    const LandmarkTrack& la = find_landmark(tracks, a, path);
    const LandmarkTrack& lb = find_landmark(tracks, b, path);
    if (la.t.size() != lb.t.size())
      throw file_error(path, "landmarks " + std::to_string(a) + " and " + std::to_string(b) +
                                 " have different numbers of frames");
    PlotSeries s{std::to_string(a) + "-" + std::to_string(b), la.t, {}, "", false};
    double d0 = 0;
    for (std::size_t i = 0; i < la.t.size(); ++i) {
      const auto& p = la.p_mm[i];
      const auto& q = lb.p_mm[i];
      const double d = std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                 (p[2] - q[2]) * (p[2] - q[2]));
      if (i == 0) d0 = d;
      s.y.push_back(d - d0);
    }
    dist.series.push_back(std::move(s));
  }
  if (!singles.empty()) {
    fig.panels.push_back(std::move(norm));
    fig.panels.push_back(std::move(dz));
  }
  if (!pairs.empty()) fig.panels.push_back(std::move(dist));
  return fig;
}

int run_plot(const PlotArgs& a) {
  const fs::path run(a.run);
  if (!fs::is_directory(run)) throw file_error(a.run, "--run: not a folder");
  const fs::path out = a.out.empty() ? run : fs::path(a.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw file_error(out.string(), "cannot create output folder: " + ec.message());

  const std::string muscles_csv = (run / "muscles.csv").string();
  const std::string landmarks_csv = (run / "landmarks.csv").string();
  // Read both before writing anything, so that a bad file leaves no half-written plots.
  const std::vector<MuscleTrack> muscles = read_muscles(muscles_csv);
  const std::map<int, LandmarkTrack> landmarks = read_landmarks(landmarks_csv);
  std::string expression;
  const std::map<std::string, double> scale = input_scales(run / "summary.json", expression);
  std::string name = a.title;
  if (name.empty()) name = expression.empty() ? run.filename().string() : expression;

  const Figure forces = forces_figure(muscles, a.muscles, scale, "Muscles: " + name, muscles_csv);
  const std::vector<std::string> list =
      a.landmarks.empty() ? std::vector<std::string>{"61", "291", "0", "17", "13-14"} : a.landmarks;
  const Figure lms = landmarks_figure(landmarks, list, "Landmarks: " + name, landmarks_csv);
  const std::string forces_svg = (out / "forces.svg").string();
  const std::string landmarks_svg = (out / "landmarks.svg").string();
  write_svg(forces_svg, forces);
  write_svg(landmarks_svg, lms);
  std::size_t plotted = 0;
  for (const PlotSeries& s : forces.panels.back().series) plotted += s.dashed ? 0 : 1;
  std::printf("wrote %s (%zu muscles) and %s (%zu landmarks and pairs)\n", forces_svg.c_str(),
              plotted, landmarks_svg.c_str(), list.size());
  return 0;
}

}  // namespace

void add_plot(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "plot", "Plot muscle forces and landmark displacements of a `simulate` run as SVG");
  auto a = std::make_shared<PlotArgs>();
  cmd->add_option("--run", a->run, "Folder of a `sabiom simulate --out DIR` run")->required();
  cmd->add_option("--out", a->out,
                  "Output folder for forces.svg and landmarks.svg (default: the "
                  "run folder)");
  cmd->add_option("--muscles", a->muscles,
                  "Muscles to plot, comma-separated (a name such as zygomaticus_major picks both "
                  "sides); default: those with a non-zero input")
      ->delimiter(',');
  cmd->add_option("--landmarks", a->landmarks,
                  "Landmarks (61) and pairs (13-14), comma-separated; default: 61,291,0,17,13-14")
      ->delimiter(',');
  cmd->add_option("--title", a->title, "Figure titles (default: the run's expression)");
  cmd->callback([=] { set_run([=] { return run_plot(*a); }); });
}

}  // namespace sabiom::cli
