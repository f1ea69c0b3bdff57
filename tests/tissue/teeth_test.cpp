// Tests of the teeth (docs/MODEL.md section 3, the teeth): the labial face's geometry and its
// rigid motion, the default rig's rows on the default face (the lips rest on them), the rig
// file's teeth errors (a row reaching into the lips at rest), and teeth in the picture of an open
// mouth.

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sabiom/physics/forces.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/teeth.hpp>
#include <string>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

using test::contains;

constexpr double kDeg = std::numbers::pi / 180;

TeethRow test_row() {
  TeethRow row;
  row.front_m = Vec3(0, -0.04, 0.05);
  row.arch_radius_m = 0.025;
  row.half_angle_rad = 1.4;
  return row;
}

TEST(TeethRow, LabialHeightIsTheDistanceFromTheArch) {
  const TeethRow row = test_row();
  double h = 0;
  Vec3 n;
  ASSERT_TRUE(labial_height(row, {}, Vec3(0, -0.037, 0.052), h, n));
  EXPECT_NEAR(h, 0.002, 1e-12);
  EXPECT_NEAR((n - Vec3::UnitZ()).norm(), 0, 1e-12);
  // 30 deg round the arch, 1 mm inside its labial face.
  const Vec3 radial(std::sin(30 * kDeg), 0, std::cos(30 * kDeg));
  const Vec3 p = row.arch_centre() + 0.024 * radial + Vec3(0, 0.004, 0);
  ASSERT_TRUE(labial_height(row, {}, p, h, n));
  EXPECT_NEAR(h, -0.001, 1e-12);
  EXPECT_NEAR((n - radial).norm(), 0, 1e-12);
  // Beyond the arch's ends (and on its axis) there is no contact.
  const Vec3 behind = row.arch_centre() + 0.03 * Vec3(std::sin(1.5), 0, std::cos(1.5));
  EXPECT_FALSE(labial_height(row, {}, behind, h, n));
  EXPECT_FALSE(labial_height(row, {}, row.arch_centre(), h, n));
  // Moved rigidly (the lower row with the jaw): the same height, the normal turned with it.
  RowMotion m;
  m.rotation = Eigen::AngleAxisd(0.2, Vec3::UnitX()).toRotationMatrix();
  m.translation = Vec3(0.001, -0.01, 0.002);
  ASSERT_TRUE(labial_height(row, m, m.rotation * p + m.translation, h, n));
  EXPECT_NEAR(h, -0.001, 1e-12);
  EXPECT_NEAR((n - m.rotation * radial).norm(), 0, 1e-12);
}

TEST(TeethRow, MotionFollowsItsFrameNodes) {
  TeethRow row = test_row();
  row.frame_nodes = {0, 1, 2};
  row.frame_rest = {Vec3(0, -0.08, 0.03), Vec3(0.02, -0.08, 0.02), Vec3(0, -0.06, 0.03)};
  Eigen::VectorXd x(9);
  for (int k = 0; k < 3; ++k) x.segment<3>(3 * k) = row.frame_rest[k];
  const RowMotion still = row_motion(row, x);
  EXPECT_EQ(still.rotation, Mat3::Identity()) << "exactly at rest, bit for bit";
  EXPECT_EQ(still.translation, Vec3::Zero());
  const Mat3 R = Eigen::AngleAxisd(12 * kDeg, Vec3::UnitX()).toRotationMatrix();
  const Vec3 t(0, -0.003, -0.004);
  for (int k = 0; k < 3; ++k) x.segment<3>(3 * k) = R * row.frame_rest[k] + t;
  const RowMotion moved = row_motion(row, x);
  EXPECT_LT((moved.rotation - R).norm(), 1e-12);
  EXPECT_LT((moved.translation - t).norm(), 1e-12);
}

// Each crown is a closed block whose faces wind counter-clockwise seen from outside, with the
// normals on the outside: the divergence theorem gives the blocks' volume, positive, and close
// to the crowns' nominal size.
TEST(TeethRow, MeshIsClosedAndFacesOutward) {
  for (bool upper : {true, false}) {
    TeethRow row = test_row();
    row.upper = upper;
    row.half_angle_rad = arch_length_m(upper) / row.arch_radius_m;
    const TeethMesh mesh = row_mesh(row, {});
    ASSERT_FALSE(mesh.triangles.empty());
    double volume = 0;
    for (const Tri& f : mesh.triangles) {
      const Vec3 &a = mesh.positions[f[0]], &b = mesh.positions[f[1]], &c = mesh.positions[f[2]];
      volume += a.dot(b.cross(c)) / 6;
      const Vec3 g = (b - a).cross(c - a);
      for (int k : f) EXPECT_GT(g.dot(mesh.normals[k]), 0) << "a normal on the inside";
    }
    // Ten crowns of about the arch length x crown height x mean thickness.
    const double nominal =
        2 * arch_length_m(upper) * 0.85 * row.crown_height_m * 0.6 * row.thickness_m;
    std::printf("    %s row: %zu triangles, volume %.2f cm^3 (nominal %.2f)\n",
                upper ? "upper" : "lower", mesh.triangles.size(), volume * 1e6, nominal * 1e6);
    EXPECT_GT(volume, 0.6 * nominal);
    EXPECT_LT(volume, 1.4 * nominal);
  }
}

// The default rig's teeth on the default face: the upper row on the skull, the lower on the
// mandible; the red lip's free nodes lie outside them at rest and its deepest ones rest on them.
TEST(Teeth, TheLipsRestOnTheDefaultRigsTeeth) {
  for (int level : {0, 1}) {
    const test::FaceRig f = test::face_rig(level);
    const Teeth& teeth = *f.rig.teeth;
    ASSERT_EQ(teeth.rows.size(), 2u);
    EXPECT_FALSE(teeth.rows[0].on_jaw());
    EXPECT_TRUE(teeth.rows[1].on_jaw());
    const Model& m = *f.model;
    std::array<int, 2> nodes{};
    std::array<double, 2> gap{1, 1};
    const Eigen::VectorXd x = rest_state(m).x;
    for (int i = 0; i < m.num_nodes(); ++i) {
      if (m.teeth_row[i] < 0) continue;
      EXPECT_TRUE(m.has_skull[i]);
      ++nodes[m.teeth_row[i]];
      gap[m.teeth_row[i]] = std::min(gap[m.teeth_row[i]], height_above_bone(m, x, i));
    }
    std::printf(
        "    level %d: %d nodes on the upper teeth (nearest %.2f mm), %d on the lower (%.2f mm)\n",
        level, nodes[0], gap[0] * 1e3, nodes[1], gap[1] * 1e3);
    for (int r = 0; r < 2; ++r) {
      EXPECT_GT(nodes[r], 10) << "row " << r;
      EXPECT_GE(gap[r], 0) << "row " << r << " reaches into the lips at rest";
      EXPECT_LT(gap[r], 3.5e-3) << "row " << r << ": the lips do not rest on it";
    }
    // Off (DynamicsOptions::teeth), the lips have nothing beneath them.
    DynamicsOptions off;
    off.teeth = false;
    const Model bare(f.tissue, f.rig.loads(), off, f.rig.teeth);
    EXPECT_TRUE(bare.teeth().empty());
    for (int i = 0; i < bare.num_nodes(); ++i) ASSERT_LT(bare.teeth_row[i], 0);
  }
}

// The seam's normal leans into the teeth (the lips meet over them), so separating a crossed
// pair along it alone would push the upper lip into the upper teeth: every pair of the default
// face, set on its teeth and crossed by 0.5 mm while closing, comes out with the seam closed,
// both nodes out of the teeth, no approaching or inward velocity, and no further move than it
// needs.
TEST(Teeth, SeparatingCrossedLipsKeepsThemOutOfTheTeeth) {
  const test::FaceRig f = test::face_rig(1);
  const Model& m = *f.model;
  Eigen::VectorXd x = rest_state(m).x;
  Eigen::VectorXd v = Eigen::VectorXd::Zero(x.size());
  int into_teeth = 0;  // pairs whose seam-only separation would end in the teeth
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const auto [u, l] = m.lip_pairs[k];
    ASSERT_GE(m.teeth_row[u], 0);
    Vec3 p, nu;
    bone_plane(m, x, u, p, nu);
    x.segment<3>(3 * u) -= height_above_bone(m, x, u) * nu;  // on the teeth
    const Vec3& n = m.lip_normal[k];
    const double gap = (Vec3(x.segment<3>(3 * u)) - Vec3(x.segment<3>(3 * l))).dot(n);
    x.segment<3>(3 * l) += (gap + 5e-4) * n;  // 0.5 mm across
    v.segment<3>(3 * u) = -0.1 * n;           // closing at 0.2 m/s
    v.segment<3>(3 * l) = 0.1 * n;
    if (n.dot(nu) < 0) ++into_teeth;
  }
  const Eigen::VectorXd before = x;
  ASSERT_GT(into_teeth, 0);
  project_constraints(m, x, &v, true);
  double lowest_gap = 1, lowest_height = 1, largest_move = 0, approach = 0, inward = 0;
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const auto [u, l] = m.lip_pairs[k];
    const Vec3& n = m.lip_normal[k];
    lowest_gap =
        std::min(lowest_gap, (Vec3(x.segment<3>(3 * u)) - Vec3(x.segment<3>(3 * l))).dot(n));
    approach = std::min(approach, (Vec3(v.segment<3>(3 * u)) - Vec3(v.segment<3>(3 * l))).dot(n));
    for (int i : {u, l}) {
      largest_move = std::max(largest_move, (x - before).segment<3>(3 * i).norm());
      const double h = height_above_bone(m, x, i);
      lowest_height = std::min(lowest_height, h);
      Vec3 p, nb;
      bone_plane(m, x, i, p, nb);
      if (h < 1e-9) inward = std::min(inward, Vec3(v.segment<3>(3 * i)).dot(nb));
    }
  }
  std::printf(
      "    %zu pairs crossed by 0.5 mm (%d would go into the teeth along the seam): lowest gap "
      "%.3g m, lowest height %.3g m, largest move %.3f mm\n",
      m.lip_pairs.size(), into_teeth, lowest_gap, lowest_height, 1e3 * largest_move);
  EXPECT_GE(lowest_gap, -1e-12);
  EXPECT_GE(lowest_height, -1e-12);
  EXPECT_GE(approach, -1e-12);
  EXPECT_GE(inward, -1e-12);
  EXPECT_LT(largest_move, 1.5e-3) << "the nodes go no further than the constraints need";
}

// A copy of the default rig with its "teeth" object's row `row` edited.
std::string rig_with_teeth(const std::string& row, const nlohmann::json& edit) {
  nlohmann::json j = nlohmann::json::parse(test::read_file(default_rig_path()));
  for (const auto& [key, value] : edit.items()) j["teeth"][row][key] = value;
  return j.dump();
}

TEST(TeethFile, ErrorsNameTheFileTheFieldAndTheValue) {
  auto expect = [](const std::string& row, const nlohmann::json& edit,
                   std::initializer_list<std::string> needles) {
    const std::string err =
        test::error_of([&] { (void)parse_rig_spec(rig_with_teeth(row, edit), "my_rig.json"); });
    for (const std::string& n : needles)
      EXPECT_TRUE(contains(err, n)) << edit.dump() << ": \"" << err << "\" lacks " << n;
  };
  expect("upper", {{"arch_radius_mm", 80}},
         {"my_rig.json", "teeth: upper", "arch_radius_mm", "80"});
  expect("lower", {{"crown_height_mm", 0}}, {"my_rig.json", "teeth: lower", "crown_height_mm"});
  expect("upper", {{"thickness_mm", "7"}}, {"my_rig.json", "thickness_mm", "\"7\""});
  expect("lower", {{"molars", 2}}, {"my_rig.json", "teeth: lower", "unknown field 'molars'"});
  expect("upper", {{"front", {{"landmarks", nlohmann::json::array()}}}},
         {"my_rig.json", "teeth: upper: front", "landmarks"});
  EXPECT_TRUE(parse_rig_spec(rig_with_teeth("upper", nlohmann::json::object()), "ok.json")
                  .teeth.has_value());
}

// On a face whose lips are thinner than the rig assumes (here: the default face with the upper
// row 5 mm further forward), the teeth would start inside the lips: the rig names the row, the
// field and its value, the lip node and how deep it lies.
TEST(TeethFile, TeethInsideTheLipsAtRestIsAnError) {
  const test::FaceRig f = test::face_rig(0);
  const std::string err = test::error_of([&] {
    (void)build_rig(
        *f.tissue,
        parse_rig_spec(
            rig_with_teeth("upper",
                           {{"front", {{"landmarks", {13, 14}}, {"offset_mm", {0, -2, -7}}}}}),
            "thin_lips_rig.json"));
  });
  for (const char* n :
       {"thin_lips_rig.json", "teeth: upper", "field 'front'", "mm inside the lip", "vertex"})
    EXPECT_TRUE(contains(err, n)) << err << " lacks " << n;
  std::printf("    %s\n", err.c_str());
}

// Static apex solves as the acceptance figures are made (docs/MODEL.md section 5).
DynamicsOptions apex_options() {
  DynamicsOptions d;
  d.integrator = Integrator::Static;
  d.newton_tolerance_n = 1e-4;
  d.newton_max_iterations = 60;
  return d;
}

// (The lips pulled back in the full smile and pushed forward in the kiss stay outside the teeth:
// tests/simulate_test.cpp, on the apexes it solves anyway.)

// Pixels of the teeth's colour (light, unsaturated: not skin, lip, cavity or shadow) within the
// box of the parted inner lips (13 to 14, 78 to 308), and the box's area [px].
struct TeethPixels {
  int count = 0;
  double box = 0;
};
TeethPixels teeth_pixels(const Image& img, const Camera& cam, const Eigen::VectorXd& x) {
  auto at = [&](int v) { return cam.project(x.segment<3>(3 * v), img.width(), img.height()); };
  const Vec3 top = at(13), bottom = at(14), left = at(78), right = at(308);
  TeethPixels t;
  t.box = (bottom.y() - top.y()) * (right.x() - left.x());
  for (int y = static_cast<int>(top.y()); y <= static_cast<int>(bottom.y()); ++y)
    for (int px = static_cast<int>(left.x()); px <= static_cast<int>(right.x()); ++px) {
      if (!img.contains(px, y)) continue;
      const Rgba p = img.at(px, y);
      if (p.r > 150 && p.g > 140 && p.r - p.b < 45 && !(p.r == 255 && p.g == 255 && p.b == 255))
        ++t.count;
    }
  return t;
}

// The acceptance: the mouth view of `open` shows teeth between the parted lips; without them
// (RenderOptions::teeth off) the same box is the dark cavity.
TEST(RenderTeeth, OpenMouthShowsTheTeeth) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "level 1 static solves are slow under the sanitizers";
  const test::FaceRig f = test::face_rig(1);
  const Expression e = load_expression(find_expression("open"));
  const Timeline tl(f.rig, e);
  const Eigen::VectorXd x =
      static_pose(f.tissue, f.rig, tl.at(tl.last_key_s()), {}, apex_options());
  RenderOptions o;
  o.view = View::Mouth;
  o.width = o.height = 320;
  const Camera cam = render_camera(*f.tissue, o, o.width, o.height);
  const Image with = render_view(*f.tissue, x, nullptr, &f.rig, nullptr, o);
  o.teeth = false;
  const Image without = render_view(*f.tissue, x, nullptr, &f.rig, nullptr, o);
  const TeethPixels with_teeth = teeth_pixels(with, cam, x);
  const TeethPixels without_teeth = teeth_pixels(without, cam, x);
  std::printf(
      "    open, mouth view %dx%d: teeth pixels %d with teeth, %d without, of %.0f in the box of "
      "the parted lips\n",
      o.width, o.height, with_teeth.count, without_teeth.count, with_teeth.box);
  EXPECT_GT(with_teeth.box, 100) << "the lips part";
  EXPECT_GT(with_teeth.count, 0.03 * with_teeth.box);
  EXPECT_LT(without_teeth.count, 0.002 * with_teeth.box);
}

}  // namespace
}  // namespace sabiom
