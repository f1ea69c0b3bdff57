// `sabiom compare`: mouth-shape measures of photographs (dlib landmarks) next to SABiom's
// simulation of the same expressions, with their differences, a JSON and a CSV of them, and a
// picture in the paper's style (the photograph's mouth crop next to the simulated one, at the
// same scale, landmarks drawn on both).
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sabiom/analysis/fit.hpp>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

void PhotoArgs::add_to(CLI::App& app) {
  app.add_option("--person", person,
                 "Which face when a photograph holds several (1 = leftmost); default: a "
                 "photograph must hold exactly one")
      ->check(CLI::PositiveNumber);
  app.add_option("--eye-distance", eye_distance_mm,
                 "The person's distance between the eye centres [mm], for measures in mm "
                 "(default: eye-distance units only)")
      ->check(CLI::PositiveNumber);
  app.add_option("--predictor", predictor,
                 "dlib's 68-point shape predictor (default: $SABIOM_DLIB_PREDICTOR or "
                 "/usr/share/dlib/shape_predictor_68_face_landmarks.dat)");
  app.add_option("--upsample", upsample,
                 "Upsample the photograph 0-2 times before face detection (default: automatic)")
      ->check(CLI::Range(0, 2));
}

namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

Json number(double v) { return std::isfinite(v) ? Json(v) : Json(nullptr); }

struct CompareArgs {
  FaceArgs face;
  std::string rig;
  PhotoArgs photo;
  std::string neutral;
  std::vector<std::string> photos;  // EXPR=FILE
  int px_per_unit = 300;
  std::string out;
  bool quiet = false;
};

struct PhotoPair {
  std::string expression, file;
};

std::vector<PhotoPair> parse_photos(const std::vector<std::string>& list) {
  std::vector<PhotoPair> out;
  for (const std::string& s : list) {
    const auto eq = s.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == s.size())
      throw Error("--photo '" + s + "': give EXPRESSION=FILE (e.g. joy=smile.jpg)");
    out.push_back({s.substr(0, eq), s.substr(eq + 1)});
  }
  return out;
}

}  // namespace

PhotoOptions PhotoArgs::options() const {
  PhotoOptions o;
  o.predictor = predictor;
  o.person = person - 1;
  o.upsample = upsample;
  return o;
}

Image side_by_side(const std::vector<std::pair<std::string, Image>>& panels) {
  std::vector<Image> titled_panels;
  for (const auto& [title, img] : panels) titled_panels.push_back(titled(img, title, 2));
  return hstack(titled_panels, 8);
}

namespace {

// The photographs with their dlib landmarks: their errors are the user's and cheap to find.
struct ComparePhotos {
  std::optional<PhotoFace> neutral_face;
  std::optional<Image> neutral_img;
  std::vector<Image> imgs;
  std::vector<PhotoFace> faces;
};

ComparePhotos read_photos(const CompareArgs& a, const std::vector<PhotoPair>& pairs,
                          const Progress& progress) {
  const PhotoOptions po = a.photo.options();
  ComparePhotos p;
  if (!a.neutral.empty()) {
    progress("landmarks of the neutral photograph " + a.neutral);
    p.neutral_img = load_photo(a.neutral);
    p.neutral_face = detect_face(*p.neutral_img, a.neutral, po);
  }
  for (const PhotoPair& pair : pairs) {
    progress("landmarks of " + pair.file + " (" + pair.expression + ")");
    p.imgs.push_back(load_photo(pair.file));
    p.faces.push_back(detect_face(p.imgs.back(), pair.file, po));
  }
  return p;
}

// What the stages of one comparison share.
struct Comparison {
  const CompareArgs& a;
  const Progress& progress;
  std::shared_ptr<const Tissue> tissue;
  const Rig& rig;
  MouthShape sim_rest;
  std::optional<MouthShape> photo_neutral;
  Image rest_render;
  Json results = Json::array();
  std::string csv =
      "expression,measure,unit,photo,simulation,difference,photo_mm,simulation_mm,"
      "difference_mm\n";
  std::vector<Image> rows = {};
  std::vector<std::string> unavailable = {};
};

// One expression's measures: printed, and added to compare.json's items and compare.csv.
Json measure_items(Comparison& c, const std::string& name, const MouthMeasures& pm,
                   const MouthMeasures& sm) {
  Json items = Json::array();
  for (const MouthMeasure& p : pm.items) {
    const MouthMeasure* s = sm.find(p.name);
    const double diff = s->value - p.value;
    const double diff_mm = s->mm - p.mm;
    items.push_back({{"measure", p.name},
                     {"unit", p.unit},
                     {"description", p.description},
                     {"photo", number(p.value)},
                     {"simulation", number(s->value)},
                     {"difference", number(diff)},
                     {"photo_mm", number(p.mm)},
                     {"simulation_mm", number(s->mm)},
                     {"difference_mm", number(diff_mm)},
                     {"needs_neutral", p.needs_reference},
                     {"available", p.available}});
    c.csv += name + "," + p.name + "," + p.unit + "," + fixed(p.value, 6) + "," +
             fixed(s->value, 6) + "," + fixed(diff, 6) + "," + fixed(p.mm, 4) + "," +
             fixed(s->mm, 4) + "," + fixed(diff_mm, 4) + "\n";
    std::printf("  %-28s %-5s %10s %10s %10s\n", p.name.c_str(), p.unit.c_str(),
                p.available ? fixed(p.value).c_str() : "n/a", fixed(s->value).c_str(),
                p.available ? fixed(diff).c_str() : "n/a");
  }
  return items;
}

// The picture's row: the photograph's mouth crop next to the simulated one, same scale.
Image picture_row(const Comparison& c, const ComparePhotos& photos, std::size_t e,
                  const std::string& name, const MouthShape& photo_e, const MouthShape& sim_e,
                  const Eigen::VectorXd& x) {
  std::vector<MouthPoints> all = {photo_e.points, sim_e.points, c.sim_rest.points};
  if (c.photo_neutral) all.push_back(c.photo_neutral->points);
  const MouthCrop crop = mouth_crop(all, c.a.px_per_unit);
  Image pc = mouth_crop_image(photos.imgs[e], photo_e, crop);
  draw_mouth(pc, photo_e.points, crop, {40, 200, 60, 255});
  Image sc = mouth_crop_image(render_frontal(*c.tissue, x), sim_e, crop);
  draw_mouth(sc, sim_e.points, crop, {40, 90, 220, 255});
  std::vector<std::pair<std::string, Image>> panels;
  if (c.photo_neutral) {
    Image nc = mouth_crop_image(*photos.neutral_img, *c.photo_neutral, crop);
    draw_mouth(nc, c.photo_neutral->points, crop, {40, 200, 60, 255});
    Image rc = mouth_crop_image(c.rest_render, c.sim_rest, crop);
    draw_mouth(rc, c.sim_rest.points, crop, {40, 90, 220, 255});
    panels.push_back({"neutral: photo", nc});
    panels.push_back({"neutral: SABiom", rc});
  }
  panels.push_back({name + ": photo", pc});
  panels.push_back({name + ": SABiom", sc});
  return side_by_side(panels);
}

// Expression `e`: its static apex, its measures against the photograph's, its picture row.
void compare_expression(Comparison& c, Simulator& sim, const ComparePhotos& photos,
                        const Expression& ex, const PhotoPair& pair, std::size_t e) {
  const Timeline tl(c.rig, ex);
  const std::vector<double> act = tl.at(tl.last_key_s());
  c.progress("simulating '" + ex.name + "' (static equilibrium at its apex activations, " +
             std::to_string(c.tissue->num_nodes()) + " nodes)");
  const auto ts = Clock::now();
  StepStats st;
  const Eigen::VectorXd x = static_pose(sim, c.rig, act, {}, 0.25, &st);
  c.progress("  solved in " + fixed(seconds_since(ts), 1) + " s, residual " +
             fixed(st.residual_n, 6) + " N");
  const MouthShape sim_e = mouth_shape(*c.tissue, x);
  const MouthShape photo_e = mouth_shape(photos.faces[e], c.a.photo.eye_distance_mm);
  const MouthMeasures pm = measure_mouth(photo_e, c.photo_neutral ? &*c.photo_neutral : nullptr);
  const MouthMeasures sm = measure_mouth(sim_e, &c.sim_rest);
  if (e == 0) c.unavailable = pm.unavailable();
  std::printf("%s (%s):\n  %-28s %-5s %10s %10s %10s\n", ex.name.c_str(), pair.file.c_str(),
              "measure", "unit", "photo", "SABiom", "difference");
  const Json items = measure_items(c, ex.name, pm, sm);
  Json acts = Json::object();
  for (std::size_t k = 0; k < act.size(); ++k)
    if (act[k] > 0) acts[c.rig.muscles[k].name] = act[k];
  c.results.push_back({{"expression", ex.name},
                       {"photo", pair.file},
                       {"face_box", photos.faces[e].box},
                       {"simulated_activations", acts},
                       {"solver_residual_n", st.residual_n},
                       {"measures", items}});
  c.rows.push_back(picture_row(c, photos, e, ex.name, photo_e, sim_e, x));
}

Json compare_json(const Comparison& c, double seconds) {
  Json unav = Json::array();
  for (const std::string& n : c.unavailable) unav.push_back(n);
  return {{"neutral_photo", c.a.neutral.empty() ? Json(nullptr) : Json(c.a.neutral)},
          {"units",
           "ed: eye distances (between the eye centres), 1/ed, deg, %; *_mm where the scale is "
           "known (simulation: the face's eye distance; photos: --eye-distance)"},
          {"difference", "simulation - photo"},
          {"simulation_eye_distance_mm", c.sim_rest.mm_per_unit},
          {"photo_eye_distance_mm",
           c.a.photo.eye_distance_mm > 0 ? Json(c.a.photo.eye_distance_mm) : Json(nullptr)},
          {"subdivision_level", c.tissue->face.subdivision_level},
          {"unavailable_without_neutral", unav},
          {"expressions", c.results},
          {"seconds", seconds}};
}

int run_compare(const CompareArgs& a) {
  const auto t_start = Clock::now();
  const Progress progress = [&](const std::string& line) {
    if (!a.quiet) std::cerr << "sabiom: " << line << std::endl;
  };
  if (a.photos.empty()) throw Error("compare: give at least one --photo EXPRESSION=FILE");
  const std::vector<PhotoPair> pairs = parse_photos(a.photos);
  std::vector<Expression> exprs;
  for (const PhotoPair& p : pairs) exprs.push_back(load_expression(find_expression(p.expression)));
  if (a.px_per_unit < 50 || a.px_per_unit > 2000)
    throw Error("--scale-px " + std::to_string(a.px_per_unit) + ": give 50 to 2000");
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) throw file_error(a.out, "cannot create output folder: " + ec.message());
  const ComparePhotos photos = read_photos(a, pairs, progress);

  progress("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<const Tissue>(a.face.build());
  const Rig rig = build_rig(*tissue, load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig));
  const Eigen::VectorXd rest = rest_positions(*tissue);
  std::optional<MouthShape> photo_neutral;
  if (photos.neutral_face)
    photo_neutral = mouth_shape(*photos.neutral_face, a.photo.eye_distance_mm);
  Comparison c{a,
               progress,
               tissue,
               rig,
               mouth_shape(*tissue, rest),
               photo_neutral,
               render_frontal(*tissue, rest)};
  Simulator sim(rig.model(tissue, fit_dynamics()));  // one symbolic factorisation for all
  for (std::size_t e = 0; e < pairs.size(); ++e)
    compare_expression(c, sim, photos, exprs[e], pairs[e], e);
  if (!c.unavailable.empty()) {
    std::string list;
    for (const std::string& n : c.unavailable) list += (list.empty() ? "" : ", ") + n;
    progress("no neutral photograph (--neutral): cannot measure " + list +
             " for the photographs (changes from neutral); the simulation's are against its rest");
  }
  const Image picture = vstack(c.rows, 8);
  write_png((fs::path(a.out) / "compare.png").string(), picture);
  write_text((fs::path(a.out) / "compare.json").string(),
             compare_json(c, seconds_since(t_start)).dump(2) + "\n");
  write_text((fs::path(a.out) / "compare.csv").string(), c.csv);
  std::printf("wrote compare.json, compare.csv and compare.png (%dx%d) to %s in %.1f s\n",
              picture.width(), picture.height(), a.out.c_str(), seconds_since(t_start));
  return 0;
}

}  // namespace

void add_compare(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "compare",
      "Mouth-shape measures of photographs next to SABiom's simulation of the same expressions");
  auto a = std::make_shared<CompareArgs>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  a->photo.add_to(*cmd);
  cmd->add_option("--neutral", a->neutral,
                  "Photograph of the person's neutral face (PNG, JPEG or BMP); without it the "
                  "changes from neutral cannot be measured for the photographs");
  cmd->add_option("--photo", a->photos,
                  "EXPRESSION=FILE: a photograph of the expression (built-in name or expression "
                  "file, simulated by SABiom); repeatable")
      ->take_all();
  cmd->add_option("--scale-px", a->px_per_unit, "Pixels per eye distance in the picture's crops")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No progress lines on stderr");
  cmd->add_option("--out", a->out, "Output folder")->required();
  cmd->callback([=] { set_run([=] { return run_compare(*a); }); });
}

}  // namespace sabiom::cli
