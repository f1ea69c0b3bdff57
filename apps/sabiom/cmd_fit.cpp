// `sabiom fit`: the muscle activations whose simulated frontal mouth shape best matches a
// photograph's (fit.hpp), written as an expression file, with the residual per landmark and the
// side-by-side picture.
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
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"

namespace sabiom::cli {

namespace {

using Json = nlohmann::json;
using Clock = std::chrono::steady_clock;
namespace fs = std::filesystem;

struct FitArgs {
  FaceArgs face;
  std::string rig;
  PhotoArgs photo;
  std::string neutral;
  std::string photo_file;
  std::string muscles = "all";
  std::string name;
  int model_level = 0;
  int workers = kFitWorkers;
  double regularisation = 1e-6;
  int max_solves = 30;
  double time_limit_s = 100;
  bool translation = false, no_translation = false;
  bool fd_jacobian = false;
  int px_per_unit = 300;
  std::string out;
  bool quiet = false;
};

std::vector<int> resolve_muscles(const Rig& rig, const std::string& list) {
  if (list == "all") {
    std::vector<int> all(rig.muscles.size());
    for (std::size_t k = 0; k < all.size(); ++k) all[k] = static_cast<int>(k);
    return all;
  }
  std::set<int> picked;
  std::stringstream in(list);
  std::string name;
  while (std::getline(in, name, ',')) {
    if (name.empty()) continue;
    for (int k : rig.resolve(name, "--muscles")) picked.insert(k);
  }
  if (picked.empty()) throw Error("--muscles '" + list + "': no muscle named");
  return {picked.begin(), picked.end()};
}

void check_args(const FitArgs& a) {
  if (a.model_level < 0 || a.model_level > 3)
    throw Error("--model-level " + std::to_string(a.model_level) + ": give 0-3");
  if (a.translation && a.no_translation)
    throw Error("--translation and --no-translation exclude each other");
  if (a.px_per_unit < 50 || a.px_per_unit > 2000)
    throw Error("--scale-px " + std::to_string(a.px_per_unit) + ": give 50 to 2000");
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec) throw file_error(a.out, "cannot create output folder: " + ec.message());
}

// The photograph and the neutral one (when given) with their dlib landmarks.
struct FitPhotos {
  Image photo_img;
  PhotoFace photo_face;
  std::optional<Image> neutral_img;
  std::optional<PhotoFace> neutral_face;
};

FitPhotos read_photos(const FitArgs& a, const Progress& progress) {
  const PhotoOptions po = a.photo.options();
  progress("landmarks of " + a.photo_file);
  FitPhotos p{load_photo(a.photo_file), {}, {}, {}};
  p.photo_face = detect_face(p.photo_img, a.photo_file, po);
  if (!a.neutral.empty()) {
    progress("landmarks of the neutral photograph " + a.neutral);
    p.neutral_img = load_photo(a.neutral);
    p.neutral_face = detect_face(*p.neutral_img, a.neutral, po);
  }
  return p;
}

// The linear response model of the fitted muscles, on the tissue of --model-level (built again
// when it differs from the face's).
ResponseModel response_model(const FitArgs& a, std::shared_ptr<const Tissue> tissue,
                             const RigSpec& spec, const Rig& rig, const std::vector<int>& muscles,
                             const Progress& progress) {
  std::shared_ptr<const Tissue> model_tissue = std::move(tissue);
  Rig model_rig = rig;
  if (a.model_level != a.face.subdivide) {
    progress("building the response model's tissue (level " + std::to_string(a.model_level) + ")");
    FaceArgs mf = a.face;
    mf.subdivide = a.model_level;
    model_tissue = std::make_shared<const Tissue>(mf.build());
    model_rig = build_rig(*model_tissue, spec);
  }
  std::vector<int> model_muscles;
  for (int k : muscles) {
    const int j = model_rig.find(rig.muscles[k].name);
    if (j < 0) throw Error("muscle " + rig.muscles[k].name + " missing on the model's tissue");
    model_muscles.push_back(j);
  }
  progress("response model: " + std::to_string(muscles.size()) +
           " muscles, two static solves each (activation 0.5 from rest, then 1)");
  ResponseModel model = build_response_model(model_tissue, model_rig, model_muscles, fit_dynamics(),
                                             progress, a.workers);
  progress("response model built in " + fixed(model.build_s, 1) + " s");
  return model;
}

FitTarget fit_target(const FitArgs& a, const FitPhotos& p) {
  FitTarget target;
  target.expression = mouth_shape(p.photo_face, a.photo.eye_distance_mm);
  if (p.neutral_face) target.neutral = mouth_shape(*p.neutral_face, a.photo.eye_distance_mm);
  target.free_translation = p.neutral_face ? a.translation : !a.no_translation;
  return target;
}

FitOptions fit_options(const FitArgs& a, const std::vector<int>& muscles, double elapsed_s,
                       const Progress& progress) {
  FitOptions fo;
  fo.muscles = muscles;
  fo.regularisation = a.regularisation;
  fo.max_solves = a.max_solves;
  fo.time_limit_s = std::max(0.0, a.time_limit_s - elapsed_s);
  fo.fd_jacobian = a.fd_jacobian;
  fo.workers = a.workers;
  fo.progress = progress;
  return fo;
}

// The expression file (expression.hpp format): the fitted activations held from t = 0.5 s.
// Returns its path.
std::string write_expression(const FitArgs& a, const Rig& rig, const std::vector<int>& muscles,
                             const FitResult& fit) {
  const std::string name =
      a.name.empty() ? fs::path(a.photo_file).stem().string() + "_fit" : a.name;
  Json acts = Json::object();
  for (int k : muscles)
    acts[rig.muscles[k].name] = Json::array(
        {Json::array({0.0, 0.0}), Json::array({0.5, std::round(fit.activation[k] * 1e4) / 1e4})});
  const Json expr = {{"format", "sabiom-expression"},
                     {"name", name},
                     {"description", "Fitted by sabiom fit to " + a.photo_file +
                                         (a.neutral.empty() ? "" : " (neutral " + a.neutral + ")")},
                     {"duration_s", 1.0},
                     {"interpolation", "smoothstep"},
                     {"activations", acts}};
  const std::string expr_path = (fs::path(a.out) / (name + ".json")).string();
  write_text(expr_path, expr.dump(2) + "\n");
  return expr_path;
}

// residuals.csv; returns the residuals for fit.json. `mm`: millimetres per eye distance.
Json write_residuals(const FitArgs& a, const FitResult& fit, double mm) {
  std::string csv = "point,dlib,mediapipe,residual_ed,residual_mm,target_x,target_y,fit_x,fit_y\n";
  Json res = Json::array();
  for (int i = 0; i < kMouthPoints; ++i) {
    const Vec2 f = fit.simulated.points[i] + fit.translation;
    csv += std::to_string(i) + "," + std::to_string(dlib_mouth_point(i)) + "," +
           std::to_string(kMouthLandmarks[i]) + "," + fixed(fit.residual[i], 6) + "," +
           fixed(fit.residual[i] * mm, 4) + "," + fixed(fit.target[i].x(), 6) + "," +
           fixed(fit.target[i].y(), 6) + "," + fixed(f.x(), 6) + "," + fixed(f.y(), 6) + "\n";
    res.push_back({{"dlib", dlib_mouth_point(i)},
                   {"mediapipe", kMouthLandmarks[i]},
                   {"residual_ed", fit.residual[i]},
                   {"residual_mm", fit.residual[i] * mm}});
  }
  write_text((fs::path(a.out) / "residuals.csv").string(), csv);
  return res;
}

// The picture: photograph (dlib points, green) next to the fitted simulation (its points blue,
// the target in the simulated frame green).
void write_picture(const FitArgs& a, const Tissue& tissue, const FitPhotos& photos,
                   const FitTarget& target, const FitResult& fit) {
  const MouthShape photo_shape = target.expression;
  MouthPoints shifted_target = fit.target;
  for (Vec2& p : shifted_target) p -= fit.translation;
  const MouthCrop crop =
      mouth_crop({photo_shape.points, fit.simulated.points, shifted_target}, a.px_per_unit);
  Image pc = mouth_crop_image(photos.photo_img, photo_shape, crop);
  draw_mouth(pc, photo_shape.points, crop, {40, 200, 60, 255});
  Image sc = mouth_crop_image(render_frontal(tissue, fit.pose), fit.simulated, crop);
  draw_mouth(sc, shifted_target, crop, {40, 200, 60, 255}, 2);
  draw_mouth(sc, fit.simulated.points, crop, {40, 90, 220, 255});
  std::vector<std::pair<std::string, Image>> panels;
  if (photos.neutral_face) {
    const MouthShape ns = *target.neutral;
    Image nc = mouth_crop_image(*photos.neutral_img, ns, crop);
    draw_mouth(nc, ns.points, crop, {40, 200, 60, 255});
    panels.push_back({"neutral photo", nc});
  }
  panels.push_back({"photo", pc});
  panels.push_back({"SABiom fit", sc});
  write_png((fs::path(a.out) / "fit.png").string(), side_by_side(panels));
}

// What fit.json holds beside the fit's own figures.
struct FitReport {
  const FitArgs& a;
  const Tissue& tissue;
  const Rig& rig;
  const std::vector<int>& muscles;
  const ResponseModel& model;
  const FitTarget& target;
  double mm;  // millimetres per eye distance
};

Json fit_json(const FitReport& r, const FitResult& fit, const Json& residuals,
              const std::string& expr_path, double total_s) {
  const FitArgs& a = r.a;
  Json fitted = Json::object(), model_only = Json::object(), errors = Json::object();
  for (int k : r.muscles) {
    fitted[r.rig.muscles[k].name] = fit.activation[k];
    model_only[r.rig.muscles[k].name] = fit.model_activation[k];
    const double se = fit.standard_error[k];
    errors[r.rig.muscles[k].name] = std::isfinite(se) ? Json(se) : Json(nullptr);
  }
  return {{"photo", a.photo_file},
          {"neutral", a.neutral.empty() ? Json(nullptr) : Json(a.neutral)},
          {"reference", a.neutral.empty() ? "the simulated face's rest (no neutral photograph)"
                                          : "the neutral photograph"},
          {"subdivision_level", r.tissue.face.subdivision_level},
          {"model_level", r.model.subdivision_level},
          {"regularisation", a.regularisation},
          {"free_translation", r.target.free_translation},
          {"translation_ed", {fit.translation.x(), fit.translation.y()}},
          {"activations", fitted},
          {"model_activations", model_only},
          {"standard_errors", errors},
          {"sigma_ed", std::isfinite(fit.sigma) ? Json(fit.sigma) : Json(nullptr)},
          {"rms_ed", fit.rms},
          {"rms_mm", fit.rms * r.mm},
          {"model_rms_ed", fit.model_rms},
          {"residuals", residuals},
          {"full_solves", fit.solves},
          {"accepted_solves", fit.accepted},
          {"jacobian_solves", fit.jacobian_solves},
          {"newton_iterations", fit.newton_iterations},
          {"converged", fit.converged},
          {"stopped", fit.stop},
          {"solver_worst_residual_n", fit.worst_residual_n},
          {"activations_from",
           fit.solves > 0 ? "the last full static solve" : "the response model alone"},
          {"seconds",
           {{"response_model", r.model.build_s},
            {"fit", fit.fit_s},
            {"refinement", fit.refine_s},
            {"total", total_s}}},
          {"expression_file", expr_path}};
}

void print_fit(const Rig& rig, const std::vector<int>& muscles, const FitResult& fit, double mm) {
  std::printf(
      "fitted activations (%s; rms misfit %.4f ed = %.2f mm; %d full solves + %d for the "
      "Jacobian; %s: %s):\n",
      fit.solves > 0 ? "from the last accepted full static solve" : "from the response model",
      fit.rms, fit.rms * mm, fit.solves, fit.jacobian_solves,
      fit.converged ? "converged" : "not converged", fit.stop.c_str());
  std::printf("  %-44s %s  %s   %s\n", "muscle", "activation", "std. error", "response model");
  for (int k : muscles) {
    if (fit.activation[k] < 0.005 && fit.model_activation[k] < 0.005) continue;
    const double e = fit.standard_error[k];
    const std::string se = !std::isfinite(e) ? "n/a" : e > 1 ? "> 1" : fixed(e, 3);
    std::printf("  %-44s %10.3f  %10s   %14.3f\n", rig.muscles[k].name.c_str(), fit.activation[k],
                se.c_str(), fit.model_activation[k]);
  }
  std::printf(
      "  (standard errors from the final Jacobian and the residual's %.4f ed per coordinate, "
      "> 1: not determined by the points; muscles below 0.005 not listed)\n",
      fit.sigma);
}

int run_fit(const FitArgs& a) {
  const auto t_start = Clock::now();
  const Progress progress = [&](const std::string& line) {
    if (!a.quiet) std::cerr << "sabiom: " << line << std::endl;
  };
  check_args(a);
  const FitPhotos photos = read_photos(a, progress);
  progress("building the tissue (level " + std::to_string(a.face.subdivide) + ")");
  auto tissue = std::make_shared<const Tissue>(a.face.build());
  const RigSpec spec = load_rig_spec(a.rig.empty() ? default_rig_path() : a.rig);
  const Rig rig = build_rig(*tissue, spec);
  const std::vector<int> muscles = resolve_muscles(rig, a.muscles);
  const ResponseModel model = response_model(a, tissue, spec, rig, muscles, progress);

  const FitTarget target = fit_target(a, photos);
  const FitOptions fo = fit_options(a, muscles, seconds_since(t_start), progress);
  progress("fitting " + std::to_string(muscles.size()) + " activations in [0, 1]" +
           (target.neutral ? " to the change from the neutral photograph"
                           : " to the photograph's mouth against the simulated face's neutral") +
           (target.free_translation ? ", with a free translation of the mouth" : ""));
  const FitResult fit = fit_activations(tissue, rig, model, target, fo);

  const std::string expr_path = write_expression(a, rig, muscles, fit);
  const double mm = tissue->face.mediapipe_topology ? eye_distance_mm(*tissue) : 0;
  const Json residuals = write_residuals(a, fit, mm);
  write_picture(a, *tissue, photos, target, fit);
  const FitReport report{a, *tissue, rig, muscles, model, target, mm};
  write_text((fs::path(a.out) / "fit.json").string(),
             fit_json(report, fit, residuals, expr_path, seconds_since(t_start)).dump(2) + "\n");
  print_fit(rig, muscles, fit, mm);
  std::printf("wrote %s, residuals.csv, fit.json and fit.png to %s in %.1f s\n",
              fs::path(expr_path).filename().c_str(), a.out.c_str(), seconds_since(t_start));
  return 0;
}

}  // namespace

void add_fit(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "fit", "Fit muscle activations to a photograph's mouth shape; write an expression file");
  auto a = std::make_shared<FitArgs>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  a->photo.add_to(*cmd);
  cmd->add_option("--photo", a->photo_file, "Photograph of the expression (PNG, JPEG or BMP)")
      ->required();
  cmd->add_option("--neutral", a->neutral,
                  "Photograph of the same person's neutral face: the fit matches the change from "
                  "it (default: the simulated face's own neutral is the reference)");
  cmd->add_option("--muscles", a->muscles,
                  "Comma-separated muscles or groups to fit (e.g. zygomaticus_major,risorius.L), "
                  "or all; the others stay at 0")
      ->capture_default_str();
  cmd->add_option("--name", a->name, "Name of the expression written (default: PHOTO_fit)");
  cmd->add_option("--model-level", a->model_level,
                  "Subdivision level of the response model's tissue (the refinement's full "
                  "solves use --subdivide)")
      ->capture_default_str();
  cmd->add_option("--workers", a->workers,
                  "Static solves at a time for the response model and the finite-difference "
                  "Jacobian (0: one per hardware thread); more than one needs a thread-safe BLAS "
                  "(docs/PHOTOS.md)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--regularisation", a->regularisation,
                  "Tikhonov weight on the sum of squared activations [ed^2]")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--max-solves", a->max_solves,
                  "Full static solves in the refinement at most (0: the response model alone)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--time-limit", a->time_limit_s,
                  "Start no refinement solve that would end after this many seconds from the "
                  "start (judged by the slowest warm-started solve so far) [s]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--translation", a->translation,
                "With --neutral: also fit a free translation of the mouth");
  cmd->add_flag("--no-translation", a->no_translation,
                "Without --neutral: no free translation of the mouth (default: fitted, as the "
                "mouth's place below the eyes differs between people)");
  cmd->add_flag("--fd-jacobian", a->fd_jacobian,
                "Refine with finite differences of full solves (one solve per muscle per step: "
                "exact, slow at level 1)");
  cmd->add_option("--scale-px", a->px_per_unit, "Pixels per eye distance in the picture")
      ->capture_default_str();
  cmd->add_flag("--quiet", a->quiet, "No progress lines on stderr");
  cmd->add_option("--out", a->out, "Output folder")->required();
  cmd->callback([=] { set_run([=] { return run_fit(*a); }); });
}

}  // namespace sabiom::cli
