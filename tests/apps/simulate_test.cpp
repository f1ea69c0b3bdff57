// Tests of the `sabiom simulate`, `sabiom muscles` and `sabiom stiffness` commands: the files they
// write, paralysis and weakness on the command line, and their errors.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/rig.hpp>
#include <sstream>
#include <string>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::run_command;
using test::sanitizer_build;
using test::shell_quote;

using Fitted = test::FaceRig;
const Fitted& fitted(int level) { return test::static_face_rig(level); }

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

TEST(SimulateCli, WritesFramesCsvSummaryAndProfile) {
  const fs::path out = test::fresh_tmp_dir("joy");
  const auto r =
      run_command(cli("simulate --expression joy --subdivide 0 --duration 0.1 --fps 20 --dt 0.01 "
                      "--profile --solver-log --out " +
                      shell_quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.err, "frame")) << "progress on stderr: " << r.err;
  EXPECT_TRUE(contains(r.out, "corner right (61)")) << r.out;
  EXPECT_TRUE(contains(r.out, "forces_s")) << r.out;
  for (const char* f : {"frame_0000.ply", "frame_0001.ply", "frame_0002.ply"})
    EXPECT_TRUE(fs::exists(out / "frames" / f)) << f;
  EXPECT_FALSE(fs::exists(out / "frames" / "frame_0003.ply"));
  const auto lm = read_lines(out / "landmarks.csv");
  ASSERT_FALSE(lm.empty());
  EXPECT_EQ(lm[0], "t_s,landmark,x_mm,y_mm,z_mm");
  EXPECT_EQ(lm.size(), 1u + 3u * 468u);
  EXPECT_EQ(lm[1].rfind("0.0000,0,", 0), 0u) << lm[1];
  EXPECT_EQ(lm[468].rfind("0.0000,467,", 0), 0u) << lm[468];
  const auto mc = read_lines(out / "muscles.csv");
  ASSERT_FALSE(mc.empty());
  EXPECT_EQ(mc[0], "t_s,muscle,input,force_n");
  const int muscles = static_cast<int>(fitted(0).rig.muscles.size());
  EXPECT_EQ(static_cast<int>(mc.size()), 1 + 3 * muscles);
  const auto summary = nlohmann::json::parse(test::read_file(out / "summary.json"));
  EXPECT_EQ(summary.at("expression"), "joy");
  EXPECT_EQ(summary.at("frames"), 3);
  EXPECT_NEAR(summary.at("apex_t_s").get<double>(), 0.1, 1e-9);
  const auto& m = summary.at("measures");
  for (const char* key :
       {"corner_right", "corner_left", "mouth_width", "lip_protrusion", "lip_opening", "asymmetry"})
    EXPECT_TRUE(m.contains(key)) << key;
  EXPECT_TRUE(m.at("corner_left").contains("angle_above_lateral_deg"));
  EXPECT_TRUE(m.at("lip_opening").contains("left_311_402_change_mm"));
  const auto prof = nlohmann::json::parse(test::read_file(out / "profile.json"));
  for (const char* key : {"setup_s", "prepare_s", "simulate_s", "output_s", "steps", "stages"})
    EXPECT_TRUE(prof.contains(key)) << key;
  EXPECT_EQ(prof.at("steps"), 10);
  EXPECT_TRUE(prof.at("stages").contains("factorization_s"));
  // Backward Euler's constant matrix is factorised before the stepping loop (in setup_s), not in
  // it: the loop's stages hold no factorisation.
  EXPECT_EQ(prof.at("factorizations"), 0);
  EXPECT_GT(prof.at("prepare_s").get<double>(), 0.0);
  EXPECT_GE(prof.at("setup_s").get<double>(), prof.at("prepare_s").get<double>());
  // Every iteration evaluates the residual at least once and solves with the factor once.
  EXPECT_GE(prof.at("force_evaluations").get<long long>(),
            prof.at("newton_iterations").get<long long>());
  EXPECT_GE(prof.at("back_substitutions").get<long long>(),
            prof.at("newton_iterations").get<long long>());
  EXPECT_GT(prof.at("newton_iterations").get<long long>(), 0);
  EXPECT_GE(prof.at("double_fallbacks").get<long long>(), 0);
  EXPECT_EQ(prof.at("tangent_redos").get<long long>(), 0) << "a gentle expression at level 0";
  // --solver-log: one row per step, the residual's node named by surface and vertex.
  const auto sl = read_lines(out / "solver.csv");
  ASSERT_EQ(sl.size(), 11u);
  EXPECT_EQ(sl[0],
            "step,t_s,iterations,residual_n,residual_node,residual_at,step_m,converged,"
            "factorizations,constrained,tangent_redo");
  for (std::size_t k = 1; k < sl.size(); ++k) {
    std::vector<std::string> f;
    std::stringstream row(sl[k]);
    for (std::string c; std::getline(row, c, ',');) f.push_back(c);
    ASSERT_EQ(f.size(), 11u) << sl[k];
    EXPECT_EQ(std::stoi(f[0]), static_cast<int>(k)) << sl[k];
    EXPECT_NEAR(std::stod(f[1]), 0.01 * static_cast<double>(k), 1e-9) << sl[k];
    EXPECT_GE(std::stoi(f[2]), 1) << sl[k];
    const int node = std::stoi(f[4]);
    if (node >= 0) {
      const int n = fitted(0).tissue->n;
      const char* surface[] = {"skin", "fascia", "bone"};
      EXPECT_EQ(f[5], std::string(surface[node / n]) + " vertex " + std::to_string(node % n));
    }
  }
  EXPECT_TRUE(summary.at("solver").contains("largest_residual_node"));
  EXPECT_TRUE(summary.at("solver").contains("largest_residual_t_s"));
  // The mesh frames are the skin surface.
  const TriMesh frame = load_mesh((out / "frames" / "frame_0002.ply").string());
  EXPECT_EQ(frame.num_vertices(), fitted(0).tissue->n);
  // Two threads (force loops and back-substitutions) write the same landmarks to the digit.
  const fs::path out2 = test::fresh_tmp_dir("joy-2-threads");
  const auto r2 =
      run_command(cli("simulate --expression joy --subdivide 0 --duration 0.1 --fps 20 --dt 0.01 "
                      "--threads 2 --quiet --out " +
                      shell_quote(out2.string())));
  ASSERT_EQ(r2.exit_code, 0) << r2.output();
  EXPECT_EQ(read_lines(out2 / "landmarks.csv"), lm);
  // Double-precision back-substitutions: the same motion within a micrometre (the two iterations
  // may stop at slightly different points; here they agree to the CSV's 0.01 um).
  const fs::path out3 = test::fresh_tmp_dir("joy-double");
  const auto r3 =
      run_command(cli("simulate --expression joy --subdivide 0 --duration 0.1 --fps 20 --dt 0.01 "
                      "--precision double --profile --quiet --out " +
                      shell_quote(out3.string())));
  ASSERT_EQ(r3.exit_code, 0) << r3.output();
  const auto lm3 = read_lines(out3 / "landmarks.csv");
  ASSERT_EQ(lm3.size(), lm.size());
  double largest_um = 0;
  for (std::size_t k = 1; k < lm.size(); ++k) {
    std::stringstream a(lm[k]), b(lm3[k]);
    std::vector<double> fa, fb;
    for (std::string c; std::getline(a, c, ',');) fa.push_back(std::stod(c));
    for (std::string c; std::getline(b, c, ',');) fb.push_back(std::stod(c));
    ASSERT_EQ(fa.size(), 5u);
    ASSERT_EQ(fb.size(), 5u);
    for (int c = 2; c < 5; ++c) largest_um = std::max(largest_um, 1e3 * std::abs(fa[c] - fb[c]));
  }
  EXPECT_LT(largest_um, 1.0);
  const auto prof3 = nlohmann::json::parse(test::read_file(out3 / "profile.json"));
  EXPECT_EQ(prof3.at("double_fallbacks"), 0);
}

TEST(SimulateCli, StaticWithActivationParalysisAndWeakness) {
  const fs::path out = test::fresh_tmp_dir("act");
  const auto r = run_command(
      cli("simulate --activate zygomaticus_major=0.8 --paralyze R --weaken risorius.L=0.5 "
          "--subdivide 0 --integrator static --duration 0.5 --fps 2 --format obj --quiet "
          "--out " +
          shell_quote(out.string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(r.err.empty()) << "--quiet: " << r.err;
  EXPECT_TRUE(fs::exists(out / "frames" / "frame_0001.obj"));
  const auto s = nlohmann::json::parse(test::read_file(out / "summary.json"));
  const auto& m = s.at("measures");
  // Level 0, 0.8 activation: the healthy corner rises; the paralysed one is only dragged along.
  EXPECT_GT(m.at("corner_left").at("dy_mm").get<double>(), 0.8);
  EXPECT_LT(m.at("corner_right").at("norm_mm").get<double>(),
            0.4 * m.at("corner_left").at("norm_mm").get<double>());
  EXPECT_GT(m.at("asymmetry").at("corner_mm").get<double>(), 1.0);
  EXPECT_EQ(s.at("paralysed"), nlohmann::json::array({"R"}));
  EXPECT_EQ(s.at("integrator"), "static");
  bool found = false;
  for (const auto& mu : s.at("muscles")) {
    if (mu.at("name") == "zygomaticus_major.R") {
      EXPECT_EQ(mu.at("scale"), 0.0);
      EXPECT_EQ(mu.at("force_n"), 0.0);
      found = true;
    }
    if (mu.at("name") == "zygomaticus_major.L") {
      EXPECT_NEAR(mu.at("activation").get<double>(), 0.8, 1e-12);  // constant from t = 0
      EXPECT_NEAR(mu.at("force_n").get<double>(), 0.8 * mu.at("f_max_n").get<double>(), 1e-9);
    }
  }
  EXPECT_TRUE(found);
}

TEST(MusclesCli, ListsTheRig) {
  const auto r = run_command(cli("muscles --subdivide 0 --json"));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  const auto j = nlohmann::json::parse(r.out);
  const auto& list = j.at("muscles");
  EXPECT_GE(list.size(), 21u);
  bool zm = false;
  for (const auto& m : list) {
    for (const char* key : {"name", "kind", "side", "f_max_n", "nodes"})
      EXPECT_TRUE(m.contains(key)) << key;
    if (m.at("name") == "zygomaticus_major.L") {
      zm = true;
      EXPECT_EQ(m.at("kind"), "linear");
      EXPECT_EQ(m.at("side"), "L");
      EXPECT_NEAR(m.at("f_max_n").get<double>(), 6.375, 1e-9);
      EXPECT_EQ(m.at("origin").at("landmarks"), nlohmann::json::array({352}));
      EXPECT_EQ(m.at("insertion").at("landmarks"), nlohmann::json::array({291}));
      EXPECT_GT(m.at("nodes").get<int>(), 0);
    }
  }
  EXPECT_TRUE(zm);
  const auto text = run_command(cli("muscles --subdivide 0"));
  ASSERT_EQ(text.exit_code, 0) << text.output();
  EXPECT_TRUE(contains(text.out, "orbicularis_oris.upper.L")) << text.out;
  EXPECT_TRUE(contains(text.out, "sphincter")) << text.out;
}

// `sabiom stiffness`: the corners' stiffness under a smile, its energy split by term.
TEST(StiffnessCli, SplitsTheCornerStiffnessByTerm) {
  const auto r = run_command(cli("stiffness --subdivide 0 --json"));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_GT(j.at("stiffness_n_per_mm").get<double>(), 0.05);
  EXPECT_LT(j.at("stiffness_n_per_mm").get<double>(), 10);
  EXPECT_TRUE(j.at("converged").get<bool>());
  double sum = 0;
  for (const auto& [k, v] : j.at("energy_by_term_j").items()) sum += v.get<double>();
  EXPECT_NEAR(sum, j.at("energy_j").get<double>(), 1e-12);
  EXPECT_GT(j.at("energy_by_term_j").at("sliding_plane").get<double>(), 0);
  const auto bad = run_command(cli("stiffness --subdivide 0 --muscles nosuchmuscle"));
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_TRUE(contains(bad.err, "nosuchmuscle")) << bad.err;
}

TEST(SimulateCli, Errors) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string out = " --subdivide 0 --out " + shell_quote((dir / "out").string());
  auto expect_fail = [&](const std::string& args, std::initializer_list<std::string> needles) {
    const auto r = run_command(cli("simulate " + args + out));
    EXPECT_EQ(r.exit_code, 1) << args << ": " << r.output();
    for (const std::string& n : needles)
      EXPECT_TRUE(contains(r.err, n)) << args << ": stderr lacks \"" << n << "\": " << r.err;
  };
  expect_fail("--activate nosuch_muscle.L=0.5", {"unknown muscle 'nosuch_muscle.L'"});
  expect_fail("--activate zygomaticus_major.L=1.5", {"zygomaticus_major.L", "outside [0, 1]"});
  expect_fail("--activate zygomaticus_major.L=-0.2", {"outside [0, 1]"});
  expect_fail("--activate zygomaticus_major.L", {"expected MUSCLE=VALUE"});
  expect_fail("--expression grumpy", {"unknown expression 'grumpy'"});
  expect_fail("--expression joy --weaken risorius.L=2", {"--weaken", "[0, 1]"});
  expect_fail("--expression joy --paralyze X", {"unknown side 'X'"});
  expect_fail("--expression joy --integrator leapfrog", {"unknown integrator 'leapfrog'"});
  expect_fail("", {"--expression"});
  const fs::path bad_expr = dir / "bad_expression.json";
  test::write_file(bad_expr, R"({"activations": {"zygomaticus_major.L": [[0, 0], [0.5, 2]]}})");
  expect_fail("--expression " + shell_quote(bad_expr.string()),
              {"bad_expression.json", "outside [0, 1]"});
  const fs::path broken = dir / "broken.json";
  test::write_file(broken, "{\"activations\": ");
  expect_fail("--expression " + shell_quote(broken.string()), {"broken.json", "not valid JSON"});
  const fs::path unknown = dir / "unknown_muscle.json";
  test::write_file(unknown, R"({"activations": {"nasalis.L": 0.5}})");
  expect_fail("--expression " + shell_quote(unknown.string()),
              {"unknown_muscle.json", "unknown muscle 'nasalis.L'"});
  const fs::path bad_rig = dir / "bad_rig.json";
  test::write_file(bad_rig, R"({"muscles": [{"name": "m", "kind": "linear", "side": "R",
      "origin": 123, "insertion": 61, "width_mm": -2, "thickness_mm": 2}]})");
  expect_fail("--expression joy --rig " + shell_quote(bad_rig.string()),
              {"bad_rig.json", "muscle 'm'", "width_mm"});
  const auto r = run_command(cli("muscles --subdivide 0 --rig /no/such/rig.json"));
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_TRUE(contains(r.err, "/no/such/rig.json")) << r.err;
  // CLI11 usage errors: missing --out.
  const auto usage = run_command(cli("simulate --expression joy"));
  EXPECT_NE(usage.exit_code, 0);
  EXPECT_TRUE(contains(usage.output(), "--out")) << usage.output();
  const auto threads = run_command(cli("simulate --expression joy --threads -2 --out /tmp/x"));
  EXPECT_NE(threads.exit_code, 0);
  EXPECT_TRUE(contains(threads.output(), "--threads")) << threads.output();
  const auto precision =
      run_command(cli("simulate --expression joy --precision half --out /tmp/x"));
  EXPECT_NE(precision.exit_code, 0);
  EXPECT_TRUE(contains(precision.output(), "--precision 'half'")) << precision.output();
}

}  // namespace
}  // namespace sabiom
