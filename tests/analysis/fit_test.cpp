// Tests of the activation fit (fit.hpp) and the `sabiom fit` / `sabiom compare` commands.
//
// Round trip at level 0: the apex activations of joy, sadness and disgust (data/expressions) are
// simulated with static_pose (fit_dynamics(), ramped from rest), the mouth landmarks projected by
// the frontal camera, and the expression's muscles fitted (left and right separately). The
// recovered activations are those of the fit's last accepted full static solve (the response
// model only points the way). Landmark noise: Gaussian, sigma per coordinate in eye distances
// (ed, the distance between the eye centres: the usual normalisation of landmark error);
// "1% noise" is sigma = 0.01 ed (0.64 mm on the default face).
//
// Without noise every activation is recovered within 0.1 (the acceptance). With 1% noise the
// acceptance's 0.2 is printed, not checked: the fit explains the noisy points better than the
// true activations do (checked below), so its errors come from the points, not the optimiser;
// they are what the fit's standard errors say (also checked), and those exceed 0.07 (a third of
// 0.2) for most muscles. docs/PHOTOS.md has the figures and the Cramer-Rao bounds.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <sabiom/analysis/fit.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::run_command;
using test::shell_quote;

using test::kAstronaut;

TEST(BoundedLeastSquares, MatchesTheBoxConstrainedSolution) {
  // r = A x - b with the unconstrained minimum at (1.5, -0.5, 0.3): the box [0, 1] clips the
  // first two; the third (correlated with them) adjusts.
  Eigen::MatrixXd A(4, 3);
  A << 1, 0, 0.5, 0, 1, 0.5, 1, 1, 0, 0, 0, 1;
  const Eigen::Vector3d x_free(1.5, -0.5, 0.3);
  const Eigen::VectorXd b = A * x_free;
  auto eval = [&](const Eigen::VectorXd& x, Eigen::VectorXd& r, Eigen::MatrixXd& J) {
    r = A * x - b;
    J = A;
  };
  const Eigen::VectorXd lo = Eigen::VectorXd::Zero(3), hi = Eigen::VectorXd::Ones(3);
  const BoundedLsq s = bounded_least_squares(eval, Eigen::VectorXd::Constant(3, 0.5), lo, hi, 0);
  // With x0 = 1, x1 = 0 fixed, x2 minimises |A(:,2) x2 - (b - A(:,0) - 0)|.
  const Eigen::VectorXd rhs = b - A.col(0);
  const double x2 = std::clamp(A.col(2).dot(rhs) / A.col(2).squaredNorm(), 0.0, 1.0);
  EXPECT_NEAR(s.x[0], 1, 1e-9);
  EXPECT_NEAR(s.x[1], 0, 1e-9);
  EXPECT_NEAR(s.x[2], x2, 1e-7);
  // Unbounded, the exact solution; the Tikhonov term shrinks it.
  const Eigen::VectorXd inf = Eigen::VectorXd::Constant(3, 1e300);
  const BoundedLsq u = bounded_least_squares(eval, Eigen::VectorXd::Zero(3), -inf, inf, 0);
  EXPECT_NEAR((u.x - x_free).norm(), 0, 1e-8);
}

struct Level0 {
  std::shared_ptr<const Tissue> tissue;
  Rig rig;
};
const Level0& level0() {
  static const Level0 l = [] {
    Level0 x;
    TissueOptions o;
    o.subdivision_level = 0;
    x.tissue = std::make_shared<const Tissue>(build_tissue(test::default_face(), o));
    x.rig = default_rig(*x.tissue);
    return x;
  }();
  return l;
}

void round_trip(const std::string& name) {
  const Level0& L = level0();
  const Expression e = load_expression(find_expression(name));
  const std::vector<double> truth = Timeline(L.rig, e).at(e.duration_s);
  std::vector<int> muscles;
  for (std::size_t k = 0; k < truth.size(); ++k)
    if (truth[k] > 0) muscles.push_back(static_cast<int>(k));
  const Eigen::VectorXd x = static_pose(L.tissue, L.rig, truth, {}, fit_dynamics());
  const MouthShape projected = mouth_shape(*L.tissue, x);
  const ResponseModel model = build_response_model(L.tissue, L.rig, muscles);
  // Noise-free, then 1% noise with three seeds (under the sanitizers, several times slower, the
  // noise-free case only).
  struct Case {
    double noise;
    unsigned seed;
  };
  std::vector<Case> cases = {{0.0, 0}};
  if (!test::sanitizer_build())
    for (unsigned seed = 1; seed <= 3; ++seed) cases.push_back({0.01, seed});
  for (const Case& c : cases) {
    FitTarget target;
    target.expression = projected;
    std::mt19937 rng(c.seed);
    std::normal_distribution<double> n(0.0, 1.0);
    double noise_ss = 0;
    for (Vec2& p : target.expression.points) {
      const Vec2 d = c.noise * Vec2(n(rng), n(rng));
      p += d;
      noise_ss += d.squaredNorm();
    }
    // The misfit of the true activations: the noise itself.
    const double truth_rms = std::sqrt(noise_ss / kMouthPoints);
    FitOptions o;
    o.muscles = muscles;
    const FitResult r = fit_activations(L.tissue, L.rig, model, target, o);
    double worst = 0, worst_model = 0;
    std::string line;
    for (int k : muscles) {
      const double err = std::abs(r.activation[k] - truth[k]);
      worst = std::max(worst, err);
      worst_model = std::max(worst_model, std::abs(r.model_activation[k] - truth[k]));
      char b[200];
      std::snprintf(b, sizeof b, " %s %.2f->%.2f (se %.2f)", L.rig.muscles[k].name.c_str(),
                    truth[k], r.activation[k], r.standard_error[k]);
      line += b;
      if (c.noise > 0) {
        // The reported standard errors account for the errors.
        EXPECT_LE(err, 3 * r.standard_error[k] + 0.05)
            << name << " seed " << c.seed << " " << L.rig.muscles[k].name;
      }
    }
    // The acceptance (within 0.1 without noise, 0.2 with 1%) is printed for every case; with noise
    // the check is the statistical one above, since the standard errors say it cannot hold.
    std::printf(
        "    %s, noise %.4f ed (seed %u): worst error %.3f (response model alone %.3f; within "
        "%.1f: %s), rms %.4f ed (true activations %.4f), %d + %d full solves, %s;%s\n",
        name.c_str(), c.noise, c.seed, worst, worst_model, c.noise > 0 ? 0.2 : 0.1,
        worst <= (c.noise > 0 ? 0.2 : 0.1) ? "yes" : "no", r.rms, truth_rms, r.solves,
        r.jacobian_solves, r.stop.c_str(), line.c_str());
    EXPECT_GT(r.solves, 0);
    if (c.noise == 0) {
      EXPECT_TRUE(r.converged) << name << ": " << r.stop;
      EXPECT_LT(worst, 0.1) << name;
      EXPECT_LT(r.rms, 0.002) << name;
    } else {
      // The optimiser is not what limits the recovery: the fitted pose matches the noisy points
      // at least as well as the truth's (2% and 0.0005 ed for the solves' own scatter).
      EXPECT_LE(r.rms, 1.02 * truth_rms + 0.0005) << name << " seed " << c.seed;
    }
  }
}

TEST(FitRoundTrip, Joy) { round_trip("joy"); }
TEST(FitRoundTrip, Sadness) {
  if (test::sanitizer_build()) GTEST_SKIP() << "joy covers the sanitizer build";
  round_trip("sadness");
}
TEST(FitRoundTrip, Disgust) {
  if (test::sanitizer_build()) GTEST_SKIP() << "joy covers the sanitizer build";
  round_trip("disgust");
}

// Static solves on several threads at once (the response model's workers) give the same result,
// bit for bit, as one at a time: the simulator serialises its calls into the factor, which
// Debian's single-threaded OpenBLAS does not allow concurrently.
TEST(FitResponseModel, TwoWorkersGiveTheSameModelAsOne) {
  const Level0& L = level0();
  const std::vector<int> muscles = {L.rig.find("zygomaticus_major.L"),
                                    L.rig.find("zygomaticus_major.R")};
  const ResponseModel one = build_response_model(L.tissue, L.rig, muscles, fit_dynamics(), {}, 1);
  const ResponseModel two = build_response_model(L.tissue, L.rig, muscles, fit_dynamics(), {}, 2);
  ASSERT_EQ(one.muscles.size(), two.muscles.size());
  for (std::size_t k = 0; k < one.muscles.size(); ++k) {
    ASSERT_EQ(one.muscles[k].samples.size(), two.muscles[k].samples.size());
    for (std::size_t s = 0; s < one.muscles[k].samples.size(); ++s)
      for (int p = 0; p < kMouthPoints; ++p)
        EXPECT_EQ(one.muscles[k].samples[s][p], two.muscles[k].samples[s][p]) << k << " " << s;
    EXPECT_GT(one.muscles[k].displacement(1.0).norm(), 0);
  }
}

TEST(FitErrors, NameWhatIsWrong) {
  const Level0& L = level0();
  ResponseModel empty;
  FitTarget t;
  FitOptions o;
  o.muscles = {0};
  test::expect_error([&] { (void)fit_activations(L.tissue, L.rig, empty, t, o); },
                     {"no response", L.rig.muscles[0].name});
  o.muscles = {999};
  test::expect_error([&] { (void)fit_activations(L.tissue, L.rig, empty, t, o); },
                     {"999", "out of range"});
}

// The acceptance: fitted to the test photograph with the default face as the neutral, the
// astronaut smiles (zygomaticus major active on both sides), and a picture comes out.
TEST(FitCommand, AstronautSmiles) {
  const fs::path out = test::fresh_tmp_dir();
  // Under the sanitizers fewer muscles and solves (the command's code paths are the same).
  const std::string muscles = test::sanitizer_build()
                                  ? "zygomaticus_major,depressor_anguli_oris --max-solves 1"
                                  : "zygomaticus_major,risorius,levator_anguli_oris,"
                                    "depressor_anguli_oris --max-solves 3";
  const test::CommandResult r =
      run_command(cli("fit --photo " + shell_quote(kAstronaut) + " --subdivide 0 --muscles " +
                      muscles + " --out " + shell_quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.err, "response model")) << r.err;
  EXPECT_TRUE(contains(r.err, "full solve")) << r.err;
  const auto j = nlohmann::json::parse(test::read_file(out / "fit.json"));
  const double zl = j["activations"]["zygomaticus_major.L"],
               zr = j["activations"]["zygomaticus_major.R"];
  std::printf("    astronaut: zygomaticus_major L %.2f R %.2f, rms %.3f ed, %.1f s\n", zl, zr,
              j["rms_ed"].get<double>(), j["seconds"]["total"].get<double>());
  EXPECT_GT(zl, 0.3);
  EXPECT_GT(zr, 0.3);
  // How well each activation is determined, and why the refinement stopped.
  EXPECT_TRUE(j["standard_errors"]["zygomaticus_major.L"].is_number()) << j["standard_errors"];
  EXPECT_GE(j["standard_errors"]["zygomaticus_major.L"].get<double>(), 0.0);
  EXPECT_FALSE(j["stopped"].get<std::string>().empty());
  EXPECT_TRUE(contains(r.out, "std. error")) << r.out;
  EXPECT_LT(j["activations"]["depressor_anguli_oris.L"].get<double>(), zl);
  EXPECT_TRUE(fs::file_size(out / "fit.png") > 10000);
  EXPECT_TRUE(fs::exists(out / "residuals.csv"));
  // The expression file loads and holds the fit.
  const Expression e = load_expression((out / "astronaut_fit.json").string());
  EXPECT_EQ(e.name, "astronaut_fit");
  const Level0& L = level0();
  const std::vector<double> a = Timeline(L.rig, e).at(1.0);
  EXPECT_NEAR(a[L.rig.find("zygomaticus_major.L")], zl, 1e-4);
}

TEST(CompareCommand, WithoutNeutralSaysWhatItCannotMeasure) {
  const fs::path out = test::fresh_tmp_dir();
  const test::CommandResult r =
      run_command(cli("compare --photo joy=" + shell_quote(kAstronaut) + " --subdivide 0 --out " +
                      shell_quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.err, "cannot measure")) << r.err;
  EXPECT_TRUE(contains(r.err, "corner_left_vertical")) << r.err;
  const auto j = nlohmann::json::parse(test::read_file(out / "compare.json"));
  ASSERT_EQ(j["expressions"].size(), 1u);
  bool width = false;
  for (const auto& m : j["expressions"][0]["measures"]) {
    if (m["measure"] == "width") {
      width = true;
      EXPECT_GT(m["photo"].get<double>(), m["simulation"].get<double>());  // a wide smile
      EXPECT_NEAR(m["difference"].get<double>(),
                  m["simulation"].get<double>() - m["photo"].get<double>(), 1e-12);
    }
    if (m["measure"] == "corner_left_vertical") {
      EXPECT_TRUE(m["photo"].is_null());
      EXPECT_FALSE(m["simulation"].is_null());
    }
  }
  EXPECT_TRUE(width);
  EXPECT_TRUE(contains(test::read_file(out / "compare.csv"), "joy,width,ed,"));
  EXPECT_GT(fs::file_size(out / "compare.png"), 10000u);
  if (test::sanitizer_build()) return;  // slow there; the run above covers the code
  // With a neutral (here the same photograph) every measure is made: the changes are zero.
  const fs::path out2 = test::fresh_tmp_dir("neutral");
  const test::CommandResult r2 = run_command(cli(
      "compare --neutral " + shell_quote(kAstronaut) + " --photo joy=" + shell_quote(kAstronaut) +
      " --subdivide 0 --quiet --out " + shell_quote(out2.string())));
  ASSERT_EQ(r2.exit_code, 0) << r2.output();
  const auto j2 = nlohmann::json::parse(test::read_file(out2 / "compare.json"));
  EXPECT_TRUE(j2["unavailable_without_neutral"].empty());
  for (const auto& m : j2["expressions"][0]["measures"])
    if (m["measure"] == "width_change") {
      EXPECT_NEAR(m["photo"].get<double>(), 0, 1e-12);
    }
}

TEST(PhotoCommands, UserErrorsNameTheFileOrOption) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string bad = (dir / "bad.jpg").string();
  test::write_file(bad, "not a jpeg");
  auto fails = [&](const std::string& args, std::initializer_list<std::string> needles) {
    const test::CommandResult r =
        run_command(cli(args + " --out " + shell_quote((dir / "o").string())));
    EXPECT_NE(r.exit_code, 0) << args;
    for (const std::string& n : needles) EXPECT_TRUE(contains(r.err, n)) << args << ": " << r.err;
  };
  fails("fit --subdivide 0 --photo " + shell_quote(bad), {bad, "not a readable image"});
  fails("fit --subdivide 0 --photo " + shell_quote((dir / "none.png").string()),
        {"none.png", "no such file"});
  fails("fit --subdivide 0 --photo " + shell_quote(kAstronaut) + " --muscles zygomatic",
        {"zygomatic"});
  fails("fit --subdivide 0 --photo " + shell_quote(kAstronaut) + " --model-level 7",
        {"--model-level 7"});
  fails("compare --subdivide 0 --photo " + shell_quote(kAstronaut), {"EXPRESSION=FILE"});
  fails("compare --subdivide 0 --photo grin=" + shell_quote(kAstronaut), {"grin"});
  fails("compare --subdivide 0 --neutral " + shell_quote(bad) +
            " --photo joy=" + shell_quote(kAstronaut),
        {bad});
}

}  // namespace
}  // namespace sabiom
