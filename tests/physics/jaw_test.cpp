// Tests of the jaw (docs/MODEL.md section 3, the jaw): its motion, its region and carriers on the
// default face, the rig file's jaw errors, the `open` expression's figures at level 1 (the lips
// part, the chin goes down, no node beneath the bone or inside the teeth, the lips close again
// without crossing), bit-identical reruns with the jaw moving, and the jaw in `sabiom simulate`.

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/rig.hpp>
#include <string>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::run_command;
using test::shell_quote;

constexpr double kDeg = std::numbers::pi / 180;

TEST(JawMotion, RotatesAboutTheAxisThenGlides) {
  JawMotion j;
  j.pivot_m = Vec3(0, 0.01, -0.08);
  j.axis = Vec3::UnitX();
  j.max_angle_rad = 30 * kDeg;
  j.rotation_only_rad = 12 * kDeg;
  j.glide_max_m = 0.015;
  j.glide_direction = Vec3(0, -0.6, 0.8);
  j.boundary_point_m = Vec3(0, -0.02, 0.01);
  j.transition_m = 0.016;
  Mat3 r;
  Vec3 t;
  // Below the rotation-only angle: a pure rotation, the pivot stays, a point ahead goes down.
  j.transform(10 * kDeg, 1.0, r, t);
  EXPECT_LT((r * j.pivot_m + t - j.pivot_m).norm(), 1e-12);
  const Vec3 chin(0, -0.05, 0.02);
  const Vec3 moved = r * chin + t;
  EXPECT_LT(moved.y(), chin.y() - 0.01);
  EXPECT_NEAR((moved - j.pivot_m).norm(), (chin - j.pivot_m).norm(), 1e-12);
  // At the maximal angle the pivot has glided by glide_max along its direction.
  j.transform(30 * kDeg, 1.0, r, t);
  EXPECT_NEAR((r * j.pivot_m + t - j.pivot_m - 0.015 * j.glide_direction).norm(), 0, 1e-12);
  // Weight 0 is the skull: no motion; weight 0.5 half the angle.
  j.transform(30 * kDeg, 0.0, r, t);
  EXPECT_LT((r * chin + t - chin).norm(), 1e-12);
  j.transform(20 * kDeg, 0.5, r, t);
  EXPECT_NEAR(std::acos(std::clamp((r.trace() - 1) / 2, -1.0, 1.0)), 10 * kDeg, 1e-12);
  // The weight: 1 well below the boundary plane, 0 well above, smooth between.
  EXPECT_EQ(j.weight(Vec3(0, -0.06, 0.02)), 1.0);
  EXPECT_EQ(j.weight(Vec3(0, 0.03, 0.02)), 0.0);
  const double mid = j.weight(j.boundary_point_m);
  EXPECT_NEAR(mid, 0.5, 1e-12);
}

using Open = test::FaceRig;

const Open& open_model(int level) {
  static std::map<int, Open> cache;
  auto it = cache.find(level);
  if (it == cache.end()) {
    it = cache.emplace(level, test::face_rig(level)).first;
  }
  return it->second;
}

TEST(Jaw, DefaultRigCarriesTheChinAndLowerLipNotTheUpperFace) {
  const Open& o = open_model(1);
  const Tissue& t = *o.tissue;
  const Model& m = *o.model;
  const int k = o.rig.jaw();
  ASSERT_GE(k, 0);
  EXPECT_EQ(o.rig.muscles[k].name, "jaw");
  EXPECT_EQ(o.rig.muscles[k].kind, MuscleKind::Jaw);
  EXPECT_EQ(m.jaw_channel, k);
  ASSERT_NE(m.muscles()[k].jaw, nullptr);
  EXPECT_NEAR(m.muscles()[k].jaw->max_angle_rad, 30 * kDeg, 1e-12);
  // The chin's (152) and the lower lip's (17) bone move fully with the jaw, the nose (1), the
  // cheekbones (123) and the forehead (10) not at all.
  auto w = [&](int v) { return m.jaw_weight[t.node(Surface::Bone, v)]; };
  EXPECT_EQ(w(152), 1.0);
  EXPECT_EQ(w(10), 0.0);
  EXPECT_EQ(w(1), 0.0);
  EXPECT_EQ(w(123), 0.0);
  EXPECT_EQ(w(352), 0.0);
  // The lip ring's free bone: the lower lip (17, 14) is carried by the jaw, the upper (0, 13)
  // by the skull, though the seam copies of the two lips coincide.
  EXPECT_GE(m.carrier[17], 0);
  EXPECT_GE(m.carrier[14], 0);
  EXPECT_EQ(m.carrier[0], -1);
  EXPECT_EQ(m.carrier[13], -1);
  // Along the seam: the upper copies are carried less than the lower ones beside them, and not at
  // all in the middle of the mouth (the corners lie in the band between the two bones).
  auto carried = [&](int v) {
    return m.carrier[v] < 0 ? 0.0 : m.jaw_weight[t.node(Surface::Bone, m.carrier[v])];
  };
  for (const auto& [u, l] : t.face.seam_pairs) {
    EXPECT_LT(carried(u), carried(l)) << "seam pair " << u << "/" << l;
    EXPECT_EQ(carried(l) > 0.99 || std::abs(t.rest[l].x()) > 0.01, true) << "lower copy " << l;
    if (std::abs(t.rest[u].x()) < 0.01) {
      EXPECT_EQ(carried(u), 0.0) << "upper copy " << u;
    }
  }
  // With the jaw closed, the jaw's nodes, the anchors and the bone planes are the rest values bit
  // for bit (a default-rig model moves as it did without a jaw).
  State s = rest_state(m);
  Eigen::VectorXd placed = s.x;
  place_jaw(m, 0.0, placed);
  ASSERT_EQ(placed, s.x);
  for (int i = 0; i < t.num_nodes(); ++i) {
    ASSERT_EQ(rest_anchor(m, s.x, i), t.rest[i]) << i;
    if (m.teeth_row[i] >= 0) continue;  // the teeth's plane (teeth_test.cpp)
    Vec3 p, n;
    bone_plane(m, s.x, i, p, n);
    ASSERT_EQ(n, t.bone_normal[i % t.n]) << i;
  }
}

// Lowest height above the bone over the nodes with bone beneath (for the red lip's nodes: above
// their row of teeth), and the most crossed lip pair.
struct Contact {
  double min_height_m = 0;
  double min_lip_gap_m = 0;
};
Contact contact(const Model& m, const Eigen::VectorXd& x) {
  Contact c{1, 1};
  for (int i = 0; i < m.num_nodes(); ++i)
    if (m.has_skull[i]) c.min_height_m = std::min(c.min_height_m, height_above_bone(m, x, i));
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const auto [u, l] = m.lip_pairs[k];
    c.min_lip_gap_m =
        std::min(c.min_lip_gap_m, (x.segment<3>(3 * u) - x.segment<3>(3 * l)).dot(m.lip_normal[k]));
  }
  return c;
}

double distance_mm(const Eigen::VectorXd& x, int a, int b) {
  return (x.segment<3>(3 * a) - x.segment<3>(3 * b)).norm() * 1e3;
}

TEST(Jaw, OpenPartsTheLipsAndClosesThemAgainLevel1) {
  // Its figures are level 1's; under the sanitizers the level-0 tests below and JawCli step the
  // same code (the jaw's placement, skull and lip contact, the `open` timeline).
  if (test::sanitizer_build()) GTEST_SKIP() << "level 1 only; level 0 covers the code";
  const Open& o = open_model(1);
  const Model& m = *o.model;
  const Expression e = load_expression(find_expression("open"));
  const Timeline tl(o.rig, e);
  Simulator sim(o.model);
  State s = rest_state(m);
  const Eigen::VectorXd rest = s.x;
  const double h = m.options().time_step_s;
  const int steps = static_cast<int>(std::lround(e.duration_s / h));
  Contact worst{1, 1};
  for (int q = 0; q < steps; ++q) {
    sim.step(s, make_controls(o.rig, tl.at(s.time_s + h)));
    const Contact c = contact(m, s.x);
    worst.min_height_m = std::min(worst.min_height_m, c.min_height_m);
    worst.min_lip_gap_m = std::min(worst.min_lip_gap_m, c.min_lip_gap_m);
  }
  const double angle_deg = jaw_opening(m, s) * m.muscles()[m.jaw_channel].jaw->max_angle_rad / kDeg;
  const double lips_mm = distance_mm(s.x, 13, 14);
  const Vec3 chin_mm = (s.x.segment<3>(3 * 152) - rest.segment<3>(3 * 152)) * 1e3;
  std::printf(
      "    [open, level 1, %.1f s: jaw %.2f deg, 13-14 %.2f mm apart, chin 152 moved "
      "(%+.2f %+.2f %+.2f) mm, lowest height above the bone %.3g mm, lowest lip gap "
      "%.3g mm]\n",
      s.time_s, angle_deg, lips_mm, chin_mm.x(), chin_mm.y(), chin_mm.z(), worst.min_height_m * 1e3,
      worst.min_lip_gap_m * 1e3);
  EXPECT_NEAR(angle_deg, 12.0, 0.1);
  EXPECT_GE(lips_mm, 12.0);
  EXPECT_LT(chin_mm.y(), -10.0);
  EXPECT_GE(worst.min_height_m, -1e-9) << "a node beneath the bone or inside the teeth";
  EXPECT_GE(worst.min_lip_gap_m, -1e-9) << "lips crossed";
  // Symmetric: the mouth opens in the middle, no sideways drift of the chin.
  EXPECT_LT(std::abs(chin_mm.x()), 0.5);

  // Closing again (the jaw back to 0 over 0.5 s, then held): the lips meet again as at rest and
  // do not cross.
  const Timeline close(
      o.rig, parse_expression(R"({"activations": {"jaw": [[0, 0.4], [0.5, 0]]}})", "close.json"));
  const double t_open = s.time_s;
  for (int q = 0; q < 90; ++q) {
    sim.step(s, make_controls(o.rig, close.at(s.time_s + h - t_open)));
    const Contact c = contact(m, s.x);
    worst.min_height_m = std::min(worst.min_height_m, c.min_height_m);
    worst.min_lip_gap_m = std::min(worst.min_lip_gap_m, c.min_lip_gap_m);
  }
  const double closed_mm = distance_mm(s.x, 13, 14);
  double seam_gap = 0;
  for (std::size_t k = 0; k < m.lip_seam_pairs; ++k) {
    const auto [u, l] = m.lip_pairs[k];
    seam_gap = std::max(seam_gap, distance_mm(s.x, u, l));
  }
  std::printf(
      "    [closed again after 1.5 s: 13-14 %.2f mm apart (rest %.2f), largest seam-pair gap "
      "%.2f mm, lowest lip gap %.3g mm]\n",
      closed_mm, distance_mm(rest, 13, 14), seam_gap, worst.min_lip_gap_m * 1e3);
  EXPECT_GE(worst.min_height_m, -1e-9);
  EXPECT_GE(worst.min_lip_gap_m, -1e-9);
  EXPECT_NEAR(closed_mm, distance_mm(rest, 13, 14), 0.5);
  EXPECT_LT(seam_gap, 1.0);
}

TEST(Jaw, BitIdenticalWithOneAndTwoThreadsWhileTheJawMoves) {
  const Open& o = open_model(0);
  std::vector<std::uint64_t> hashes;
  for (int threads : {1, 2, 1}) {
    DynamicsOptions d;
    d.threads = threads;
    auto m = std::make_shared<Model>(o.tissue, o.rig.loads(), d, o.rig.teeth);
    Simulator sim(m);
    State s = rest_state(*m);
    std::vector<double> a(o.rig.muscles.size(), 0.0);
    a[o.rig.jaw()] = 0.6;
    a[o.rig.find("zygomaticus_major.L")] = 0.5;
    for (int q = 0; q < 20; ++q) sim.step(s, make_controls(o.rig, a));
    EXPECT_GT(jaw_opening(*m, s), 0.1);
    hashes.push_back(state_hash(s));
  }
  EXPECT_EQ(hashes[0], hashes[1]);
  EXPECT_EQ(hashes[0], hashes[2]);
}

TEST(Jaw, StaticAndExplicitIntegratorsPlaceTheJaw) {
  const Open& o = open_model(0);
  std::vector<double> a(o.rig.muscles.size(), 0.0);
  a[o.rig.jaw()] = 0.4;
  for (Integrator in : {Integrator::Static, Integrator::SymplecticEuler}) {
    DynamicsOptions d;
    d.integrator = in;
    if (in == Integrator::SymplecticEuler) d.time_step_s = 1e-5;  // its stable step at level 0
    auto m = std::make_shared<Model>(o.tissue, o.rig.loads(), d, o.rig.teeth);
    Simulator sim(m);
    State s = rest_state(*m);
    const int steps = in == Integrator::Static ? 1 : 2000;
    for (int q = 0; q < steps; ++q) sim.step(s, make_controls(o.rig, a));
    Eigen::VectorXd placed = s.x;
    place_jaw(*m, jaw_opening(*m, s), placed);
    EXPECT_EQ((placed - s.x).norm(), 0.0) << to_string(in) << ": the jaw's nodes off the jaw";
    const int chin = o.tissue->node(Surface::Bone, 152);
    EXPECT_LT(s.x[3 * chin + 1], o.tissue->rest[chin].y()) << to_string(in);
    EXPECT_GE(contact(*m, s.x).min_height_m, -1e-9) << to_string(in);
  }
}

TEST(Jaw, MuscleOriginsOnTheMandibleMoveWithTheJaw) {
  const Open& o = open_model(0);
  const Model& m = *o.model;
  const int dao = o.rig.find("depressor_anguli_oris.R");
  const int zyg = o.rig.find("zygomaticus_major.R");
  ASSERT_GE(dao, 0);
  ASSERT_GE(zyg, 0);
  auto force = [&](const Eigen::VectorXd& x, int k) {
    std::vector<double> f(o.rig.muscles.size(), 0.0);
    f[k] = 1.0;
    Eigen::VectorXd out = Eigen::VectorXd::Zero(x.size());
    add_muscle_forces(m, x, f, ForceOutput{.force = &out});
    return out;
  };
  const Eigen::VectorXd rest = rest_state(m).x;
  Eigen::VectorXd open = rest;
  place_jaw(m, 0.4, open);
  // The depressor's origin (the mandible's oblique line) turns with the jaw: its pull on each of
  // its nodes turns by the jaw's rotation; the zygomaticus' origin (the cheekbone) stays.
  const Mat3 turn = carrier_rotation(m, open, m.muscles()[dao].carrier_vertex);
  EXPECT_GT(std::acos(std::clamp((turn.trace() - 1) / 2, -1.0, 1.0)), 11 * kDeg);
  const Eigen::VectorXd f0 = force(rest, dao), f1 = force(open, dao);
  for (int i : m.muscles()[dao].nodes)
    EXPECT_LT((Vec3(f1.segment<3>(3 * i)) - turn * f0.segment<3>(3 * i)).norm(), 1e-9) << i;
  EXPECT_EQ(force(rest, zyg), force(open, zyg));
}

// A copy of the default rig with its "jaw" object edited (or removed with a null).
std::string rig_with_jaw(const nlohmann::json& jaw) {
  nlohmann::json j = nlohmann::json::parse(test::read_file(default_rig_path()));
  if (jaw.is_null()) {
    j.erase("jaw");
  } else {
    for (const auto& [key, value] : jaw.items()) j["jaw"][key] = value;
  }
  return j.dump();
}

TEST(JawFile, ErrorsNameTheFileTheFieldAndTheValue) {
  auto expect = [](const nlohmann::json& edit, std::initializer_list<std::string> needles) {
    const std::string err =
        test::error_of([&] { (void)parse_rig_spec(rig_with_jaw(edit), "my_rig.json"); });
    for (const std::string& n : needles)
      EXPECT_TRUE(contains(err, n)) << edit.dump() << ": \"" << err << "\" lacks " << n;
  };
  expect({{"max_angle_deg", 60}}, {"my_rig.json", "jaw", "max_angle_deg", "60"});
  expect({{"max_angle_deg", -5}}, {"my_rig.json", "jaw", "max_angle_deg", "-5"});
  expect({{"rotation_only_deg", 40}}, {"my_rig.json", "rotation_only_deg", "40"});
  expect({{"glide_mm", 90}}, {"my_rig.json", "glide_mm", "90"});
  expect({{"transition_mm", 0}}, {"my_rig.json", "transition_mm", "0"});
  expect({{"axis", {0, 0, 0}}}, {"my_rig.json", "axis", "[0,0,0]"});
  expect({{"hinge", 1}}, {"my_rig.json", "jaw", "unknown field 'hinge'"});
  const std::string landmark = test::error_of([&] {
    (void)build_rig(
        *open_model(0).tissue,
        parse_rig_spec(rig_with_jaw({{"pivot", {{"landmarks", {9999}}}}}), "my_rig.json"));
  });
  for (const char* n : {"my_rig.json", "jaw: pivot", "9999"})
    EXPECT_TRUE(contains(landmark, n)) << landmark << " lacks " << n;
  // Well-formed: the default rig's jaw parses.
  EXPECT_TRUE(parse_rig_spec(rig_with_jaw(nlohmann::json::object()), "ok.json").jaw.has_value());
}

TEST(JawFile, JawChannelWithARigWithoutAJawNamesFileFieldAndValue) {
  const Tissue& t = *open_model(0).tissue;
  const Rig no_jaw = build_rig(t, parse_rig_spec(rig_with_jaw(nullptr), "no_jaw_rig.json"));
  EXPECT_EQ(no_jaw.jaw(), -1);
  const Expression e =
      parse_expression(R"({"activations": {"jaw": [[0, 0], [0.5, 0.4]]}})", "my_open.json");
  const std::string err = test::error_of([&] { (void)Timeline(no_jaw, e); });
  for (const char* n : {"my_open.json", "'jaw'", "0.4", "no_jaw_rig.json", "has no jaw"})
    EXPECT_TRUE(contains(err, n)) << err << " lacks " << n;
}

TEST(JawFile, JawActivationOutsideItsRangeIsAnError) {
  const Open& o = open_model(0);
  std::vector<double> a(o.rig.muscles.size(), 0.0);
  a[o.rig.jaw()] = 1.5;
  const std::string err = test::error_of([&] { (void)make_controls(o.rig, a); });
  for (const char* n : {"jaw", "1.5", "outside [0, 1]", "30 deg"})
    EXPECT_TRUE(contains(err, n)) << err << " lacks " << n;
  const std::string file_err = test::error_of([] {
    (void)parse_expression(R"({"activations": {"jaw": [[0, 0], [0.5, 1.4]]}})", "wide.json");
  });
  for (const char* n : {"wide.json", "'jaw'", "1.4", "outside [0, 1]"})
    EXPECT_TRUE(contains(file_err, n)) << file_err << " lacks " << n;
}

TEST(JawCli, SimulateOpenReportsTheJaw) {
  const fs::path dir = test::fresh_tmp_dir();
  const auto r = run_command(cli("simulate --expression open --subdivide 0 --duration 0.6 --out " +
                                 shell_quote((dir / "out").string())));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.out, "jaw")) << r.out;
  const auto summary = nlohmann::json::parse(test::read_file(dir / "out" / "summary.json"));
  ASSERT_TRUE(summary.contains("jaw")) << summary.dump();
  EXPECT_GT(summary["jaw"]["angle_deg"].get<double>(), 11.0);
  EXPECT_LT(summary["jaw"]["chin_dy_mm"].get<double>(), -5.0);
  const auto a =
      run_command(cli("simulate --activate jaw=0.2 --integrator static --subdivide 0 "
                      "--out " +
                      shell_quote((dir / "a").string())));
  ASSERT_EQ(a.exit_code, 0) << a.output();
  const auto sa = nlohmann::json::parse(test::read_file(dir / "a" / "summary.json"));
  EXPECT_NEAR(sa["jaw"]["angle_deg"].get<double>(), 6.0, 1e-6);
  const auto bad = run_command(
      cli("simulate --activate jaw=1.3 --subdivide 0 --out " + shell_quote((dir / "b").string())));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_TRUE(contains(bad.err, "jaw")) << bad.err;
}

}  // namespace
}  // namespace sabiom
