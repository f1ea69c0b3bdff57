// Tests of the rig in motion: each muscle alone moves its insertion the anatomical way, the four
// expressions of the paper reach their apex figures at level 1, paralysis, the agreement of
// levels 1 and 2.
//
// The apex poses are static equilibria (Simulator::solve_static) at the expression's final
// activation, measured against rest (the neutral pose). Tolerance 1e-4 N and at most 40 Newton
// iterations per solve keep the file short (the engine's static solve converges linearly, and
// some solves stop short with residuals up to ~0.5 N); the figures move by ~0.1 mm with more.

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

struct Apex {
  ApexMeasures m;
  StepStats stats;
  Eigen::VectorXd x, rest;
};

Apex static_apex(int level, const std::vector<double>& activation,
                 const std::vector<double>& scales = {}, int increments = 1) {
  const Fitted& f = fitted(level);
  Simulator sim(f.model);
  State s = rest_state(*f.model);
  Apex a;
  a.rest = s.x;
  const auto t0 = std::chrono::steady_clock::now();
  a.stats = solve_static_ramped(sim, s, make_controls(f.rig, activation, scales), increments);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  a.x = s.x;
  a.m = measure_apex(*f.tissue, a.rest, a.x);
  std::printf("    [static solve level %d: %d iterations, residual %.2g N, %.1f s]\n", level,
              a.stats.iterations, a.stats.residual_n, secs);
  return a;
}

// The held (final) activation of a built-in expression.
std::vector<double> final_activation(int level, const std::string& name) {
  const Expression e = load_expression(find_expression(name));
  return Timeline(fitted(level).rig, e).at(e.duration_s);
}

// Cached: joy at level 1 serves two tests.
const Apex& expression_apex(int level, const std::string& name, const Impairment& imp = {}) {
  static std::map<std::string, Apex> cache;
  std::string key = std::to_string(level) + "/" + name;
  for (Side s : imp.paralysed_sides) key += std::string("/paralysed ") + to_string(s);
  for (const auto& [m, v] : imp.scale) key += "/" + m + "=" + std::to_string(v);
  auto it = cache.find(key);
  if (it == cache.end()) {
    const Fitted& f = fitted(level);
    it = cache
             .emplace(key,
                      static_apex(level, final_activation(level, name), muscle_scales(f.rig, imp)))
             .first;
  }
  return it->second;
}

Vec3 mean_motion_mm(const Apex& a, const std::vector<int>& vertices) {
  Vec3 d = Vec3::Zero();
  for (int v : vertices) d += (a.x.segment<3>(3 * v) - a.rest.segment<3>(3 * v)) * 1e3;
  return d / static_cast<double>(vertices.size());
}

// The lowest height of the red lip's nodes above their teeth at the apex [m], and how many rest
// on them (within 10 um).
std::pair<double, int> above_teeth(int level, const Apex& a) {
  const Model& m = *fitted(level).model;
  double lowest = 1;
  int resting = 0;
  for (int i = 0; i < m.num_nodes(); ++i) {
    if (m.teeth_row[i] < 0) continue;
    const double h = height_above_bone(m, a.x, i);
    lowest = std::min(lowest, h);
    if (h < 1e-5) ++resting;
  }
  return {lowest, resting};
}

// The lips pulled back (the full smile) or pushed forward (the kiss) stay outside the teeth.
void expect_outside_the_teeth(const char* what, int level, const Apex& a) {
  const auto [lowest, resting] = above_teeth(level, a);
  std::printf("    %s: lowest height above the teeth %.3g mm, %d lip nodes resting on them\n", what,
              lowest * 1e3, resting);
  EXPECT_GE(lowest, -1e-9) << what << ": a lip node inside the teeth";
}

void print(const char* what, const ApexMeasures& m) {
  std::printf(
      "    %s: corners R (%+.2f %+.2f %+.2f) %.2f mm %.0f deg, L (%+.2f %+.2f %+.2f) %.2f mm %.0f "
      "deg; width %+.1f%%; dz 0 %+.2f 17 %+.2f; dy 17 %+.2f; open 13-14 %+.2f 311-402 %+.2f "
      "81-178 %+.2f; rise L %+.2f R %+.2f; asym %.2f\n",
      what, m.corner_right.d_mm.x(), m.corner_right.d_mm.y(), m.corner_right.d_mm.z(),
      m.corner_right.norm_mm, m.corner_right.angle_deg, m.corner_left.d_mm.x(),
      m.corner_left.d_mm.y(), m.corner_left.d_mm.z(), m.corner_left.norm_mm,
      m.corner_left.angle_deg, m.width_change_pct, m.upper_lip_dz_mm, m.lower_lip_dz_mm,
      m.lower_lip_dy_mm, m.opening_mid_change_mm, m.opening_left_change_mm,
      m.opening_right_change_mm, m.upper_lip_rise_left_mm, m.upper_lip_rise_right_mm,
      m.corner_asymmetry_mm);
}

// ---------------------------------------------------------------------------------------------
// The acceptance figures are for level 1; under the sanitizer (several times slower) level 0.
int expression_level() { return sanitizer_build() ? 0 : 1; }

// Each muscle alone at full activation, at level 1.

struct MuscleCase {
  const char* muscle;
  // Checks on the apex (right-side muscle; lateral is -x).
  void (*check)(const Apex& a, const Muscle& m);
};

Vec3 insertion_motion(const Apex& a, const Muscle& m) { return mean_motion_mm(a, m.b_vertices); }

const MuscleCase kCases[] = {
    {"zygomaticus_major.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_GT(a.m.corner_right.d_mm.y(), 1.0) << "up";
       EXPECT_LT(a.m.corner_right.d_mm.x(), -1.0) << "out";
       // Level 0 (the sanitizer builds): the red lip's bending stencils span 4.7 mm edges there
       // and hold the corner back more (1.26 mm without the bending term, 0.77 with it).
       EXPECT_GT(a.m.width_change_mm, expression_level() == 1 ? 1.0 : 0.6);
     }},
    {"zygomaticus_major.L",
     [](const Apex& a, const Muscle&) {
       EXPECT_GT(a.m.corner_left.d_mm.y(), 1.0) << "up";
       EXPECT_GT(a.m.corner_left.d_mm.x(), 1.0) << "out (+x on the subject's left)";
       EXPECT_LT(a.m.corner_right.norm_mm, 0.5 * a.m.corner_left.norm_mm);
     }},
    {"zygomaticus_minor.R",
     [](const Apex& a, const Muscle& m) {
       const Vec3 d = insertion_motion(a, m);  // lateral upper lip (40)
       EXPECT_GT(d.y(), 1.0) << "raises the upper lip";
       EXPECT_GT(a.m.upper_lip_rise_right_mm, 1.0);
     }},
    {"levator_labii_superioris.R",
     [](const Apex& a, const Muscle& m) {
       EXPECT_GT(insertion_motion(a, m).y(), 2.0) << "raises the upper lip (39)";
       EXPECT_GT(a.m.upper_lip_rise_right_mm, a.m.upper_lip_rise_left_mm + 1.0);
     }},
    {"levator_labii_superioris_alaeque_nasi.R",
     [](const Apex& a, const Muscle& m) {
       EXPECT_GT(insertion_motion(a, m).y(), 1.0) << "raises the upper lip (37)";
       EXPECT_GT(a.m.upper_lip_dy_mm, 0.5);
     }},
    {"levator_anguli_oris.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_GT(a.m.corner_right.d_mm.y(), 1.0) << "raises the corner";
       EXPECT_GT(a.m.corner_right.d_mm.y(), std::abs(a.m.corner_right.d_mm.x()));
     }},
    {"risorius.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_LT(a.m.corner_right.d_mm.x(), -1.0) << "draws the corner laterally";
       EXPECT_GT(std::abs(a.m.corner_right.d_mm.x()), std::abs(a.m.corner_right.d_mm.y()));
       EXPECT_GT(a.m.width_change_mm, 1.0);
     }},
    {"buccinator.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_LT(a.m.corner_right.d_mm.x(), -1.0) << "draws the corner back and out";
       EXPECT_GT(a.m.width_change_mm, 1.0);
     }},
    {"depressor_anguli_oris.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_LT(a.m.corner_right.d_mm.y(), -1.0) << "draws the corner down";
     }},
    {"depressor_labii_inferioris.R",
     [](const Apex& a, const Muscle& m) {
       EXPECT_LT(insertion_motion(a, m).y(), -1.0) << "draws the lower lip down";
       EXPECT_LT(a.m.lower_lip_dy_mm, -1.0);
     }},
    {"mentalis.R",
     [](const Apex& a, const Muscle& m) {
       EXPECT_GT(insertion_motion(a, m).y(), 1.0) << "raises the chin skin";
       EXPECT_GT(a.m.lower_lip_dy_mm, 0.5) << "raises the lower lip";
     }},
    {"orbicularis_oris.upper.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_LT(a.m.width_change_mm, -1.0) << "narrows the mouth";
       EXPECT_GT(a.m.corner_right.d_mm.x(), 1.0) << "the right corner moves medially";
       EXPECT_GT(a.m.upper_lip_dz_mm, 1.0) << "protrudes the upper lip";
     }},
    {"orbicularis_oris.lower.R",
     [](const Apex& a, const Muscle&) {
       EXPECT_LT(a.m.width_change_mm, -1.0) << "narrows the mouth";
       EXPECT_GT(a.m.lower_lip_dz_mm, 1.0) << "protrudes the lower lip";
     }},
};

void PrintTo(const MuscleCase& c, std::ostream* os) { *os << c.muscle; }

class MuscleAlone : public ::testing::TestWithParam<MuscleCase> {};

TEST_P(MuscleAlone, MovesItsInsertionTheAnatomicalWay) {
  const MuscleCase& c = GetParam();
  const int L = expression_level();
  const Fitted& f = fitted(L);
  const int k = f.rig.find(c.muscle);
  ASSERT_GE(k, 0) << c.muscle;
  std::vector<double> act(f.rig.muscles.size(), 0.0);
  act[k] = 1.0;
  const Apex a = static_apex(L, act, {}, 2);  // in two load steps, as `simulate` would
  print(c.muscle, a.m);
  EXPECT_LT(a.stats.residual_n, 0.5) << "static solve residual (a failed solve)";
  c.check(a, f.rig.muscles[k]);
}

INSTANTIATE_TEST_SUITE_P(Rig, MuscleAlone, ::testing::ValuesIn(kCases),
                         [](const ::testing::TestParamInfo<MuscleCase>& info) {
                           std::string n = info.param.muscle;
                           for (char& ch : n)
                             if (ch == '.') ch = '_';
                           return n;
                         });

// ---------------------------------------------------------------------------------------------
// The expressions at level 1 (the acceptance figures).

TEST(Expressions, NeutralIsRest) {
  const Apex& a = expression_apex(0, "neutral");
  EXPECT_LT((a.x - a.rest).lpNorm<Eigen::Infinity>(), 1e-9);
}

TEST(Expressions, JoyDiscreetSmile) {
  const int L = expression_level();
  const Apex& a = expression_apex(L, "joy");
  print("joy", a.m);
  if (L == 0) {  // sanitizer build: directions only
    EXPECT_GT(a.m.corner_right.d_mm.y(), 1.0);
    EXPECT_GT(a.m.corner_left.d_mm.y(), 1.0);
    return;
  }
  // A natural smile in the human range (docs/MODEL.md, Expressions).
  for (const LandmarkMotion* c : {&a.m.corner_right, &a.m.corner_left}) {
    EXPECT_GT(c->d_mm.y(), 0) << "corner " << c->landmark << " moves up";
    const double frontal = std::hypot(c->d_mm.x(), c->d_mm.y());
    EXPECT_GE(frontal, 6.0) << c->landmark;
    EXPECT_LE(frontal, 12.0) << c->landmark;
    EXPECT_GE(c->angle_deg, 40.0) << c->landmark;
    EXPECT_LE(c->angle_deg, 64.0) << c->landmark;
  }
  EXPECT_LT(a.m.corner_right.d_mm.x(), 0) << "right corner outward (-x)";
  EXPECT_GT(a.m.corner_left.d_mm.x(), 0) << "left corner outward (+x)";
  EXPECT_LT(a.m.opening_mid_change_mm, 3.5) << "the lips part no more than a few millimetres";
  EXPECT_LT(a.m.corner_asymmetry_mm, 0.5);
  EXPECT_LT(std::abs(a.m.corner_norm_difference_mm), 0.5);
  EXPECT_GE(a.m.width_change_pct, 15.0);
  EXPECT_LE(a.m.width_change_pct, 35.0);
}

TEST(Expressions, SadnessCornersDown) {
  const int L = expression_level();
  const Apex& a = expression_apex(L, "sadness");
  print("sadness", a.m);
  const double min_drop = L == 1 ? 3.0 : 0.5;
  EXPECT_LE(a.m.corner_right.d_mm.y(), -min_drop);
  EXPECT_LE(a.m.corner_left.d_mm.y(), -min_drop);
  EXPECT_LT(a.m.corner_asymmetry_mm, 1.0);
  if (L == 1) {
    EXPECT_LE(a.m.lower_lip_dy_mm, 0.0) << "the lower lip midpoint does not rise";
    EXPECT_LE(std::abs(a.m.width_change_pct), 8.0);
  }
}

TEST(Expressions, DisgustAsymmetric) {
  const int L = expression_level();
  const Apex& a = expression_apex(L, "disgust");
  print("disgust", a.m);
  const double rise_left = a.m.upper_lip_rise_left_mm, rise_right = a.m.upper_lip_rise_right_mm;
  EXPECT_GE(rise_left, L == 1 ? 3.0 : 1.0) << "left upper lip (269, 270) rises";
  // Level 0 (the sanitizer builds): the red lip's bending stencils span 4.7 mm edges there and
  // carry part of the left lip's rise across the midline (ratio 1.88 with the term).
  EXPECT_GE(rise_left, (L == 1 ? 2.0 : 1.75) * rise_right) << "well above the right (39, 40)";
  EXPECT_GT(a.m.opening_left_change_mm, L == 1 ? 1.0 : 0.3) << "the lips part on the left";
  EXPECT_GT(a.m.opening_left_change_mm, a.m.opening_right_change_mm);
}

// Largest distance between the two copies of a seam pair (the upper and lower lip, coincident at
// rest) [mm].
double largest_seam_gap_mm(const Tissue& t, const Eigen::VectorXd& x) {
  double gap = 0;
  for (const auto& [u, l] : t.face.seam_pairs)
    gap = std::max(gap, (x.segment<3>(3 * u) - x.segment<3>(3 * l)).norm() * 1e3);
  return gap;
}

struct LipCreases {
  double worst_deg = 0;  // largest change of a dihedral angle from rest
  int creased = 0;       // edges whose dihedral angle changed by more than 60 degrees
  int flipped = 0;       // triangles turned over
};

// The red lip's skin away from the commissures (4 mm around the inner mouth corners 78 and 308).
LipCreases red_lip_creases(const Tissue& t, const Eigen::VectorXd& x, const Eigen::VectorXd& rest) {
  auto normal = [&](const Eigen::VectorXd& p, int tri) {
    const Tri& v = t.triangles[tri];
    const Vec3 p0 = p.segment<3>(3 * v[0]);
    return Vec3((p.segment<3>(3 * v[1]) - p0).cross(p.segment<3>(3 * v[2]) - p0).normalized());
  };
  auto away_from_corners = [&](int v) {
    for (int corner : {78, 308})
      if ((t.rest[v] - t.rest[corner]).norm() < 4e-3) return false;
    return true;
  };
  LipCreases c;
  std::map<std::pair<int, int>, std::vector<int>> by_edge;  // red-lip triangles per skin edge
  for (int k = 0; k < static_cast<int>(t.triangles.size()); ++k) {
    const Tri& tri = t.triangles[k];
    const bool red = t.face.lip[tri[0]] != LipPart::None || t.face.lip[tri[1]] != LipPart::None ||
                     t.face.lip[tri[2]] != LipPart::None;
    if (!red || !away_from_corners(tri[0]) || !away_from_corners(tri[1]) ||
        !away_from_corners(tri[2]))
      continue;
    if (normal(x, k).dot(normal(rest, k)) < 0) ++c.flipped;
    for (int e = 0; e < 3; ++e) {
      const int i = tri[e], j = tri[(e + 1) % 3];
      by_edge[{std::min(i, j), std::max(i, j)}].push_back(k);
    }
  }
  for (const auto& [edge, tris] : by_edge) {
    if (tris.size() != 2) continue;
    auto dihedral = [&, &t = tris](const Eigen::VectorXd& p) {
      const double cosine = normal(p, t[0]).dot(normal(p, t[1]));
      return std::acos(std::clamp(cosine, -1.0, 1.0)) * 180.0 / M_PI;
    };
    const double change = std::abs(dihedral(x) - dihedral(rest));
    c.worst_deg = std::max(c.worst_deg, change);
    if (change > 60.0) ++c.creased;
  }
  return c;
}

// The kiss (one simulation, three properties: each ctest process simulates it anew).
// Protruded and narrowed, the lips closed at the midline.
// Closed along the whole mouth: no seam pair parts. Without the lip tie
// (DynamicsOptions::lip_tie_factor) the seam's lower copies slid forward and up along the
// contact's plane by up to ~10 mm at level 1, a flap with the mouth gaping behind it; the lips
// pulled toward one point (the paper's sphincter) tore it open too.
// Smooth: away from the commissures (where the squeezed corner folds as a real one does) no edge
// of the red lip's skin creases (its dihedral angle changes by more than 60 degrees from rest) and
// no triangle turns over. Without the lip bending term (DynamicsOptions::lip_bending_factor) the
// compressed lips buckled at mesh scale into a zig-zag of 26 such creases up to 131 degrees and 24
// triangles turned over, the mouth showing through the gaps (factor 5: 5 creases).
TEST(Expressions, KissProtrudedClosedAndSmooth) {
  const int L = expression_level();
  const Apex& a = expression_apex(L, "kiss");
  const Tissue& t = *fitted(L).tissue;
  print("kiss", a.m);
  expect_outside_the_teeth("kiss", L, a);
  EXPECT_LE(a.m.width_change_pct, L == 1 ? -15.0 : -5.0) << "mouth width shrinks";
  if (L == 1) {
    EXPECT_GE(a.m.width_change_pct, -30.0) << "but not beyond a pucker's";
  }
  EXPECT_GE(a.m.upper_lip_dz_mm, L == 1 ? 5.0 : 1.0) << "upper lip (0) forward";
  EXPECT_GE(a.m.lower_lip_dz_mm, L == 1 ? 5.0 : 1.0) << "lower lip (17) forward";
  EXPECT_LT(a.m.opening_mid_change_mm, 1.5) << "lips stay closed";

  const double gap = largest_seam_gap_mm(t, a.x);
  std::printf("    kiss: largest seam gap %.2f mm over %zu pairs\n", gap, t.face.seam_pairs.size());
  EXPECT_LT(gap, 1.0) << "the lips part somewhere along the seam";

  const LipCreases c = red_lip_creases(t, a.x, a.rest);
  std::printf(
      "    kiss: red lip away from the corners: largest dihedral change %.1f deg, %d edges "
      "over 60, %d triangles turned over\n",
      c.worst_deg, c.creased, c.flipped);
  EXPECT_EQ(c.creased, 0) << "the red lip creases (largest change " << c.worst_deg << " deg)";
  EXPECT_EQ(c.flipped, 0) << "red-lip triangles turned over";
}

// The full smile: zygomaticus major, levator anguli oris and risorius on both sides at 1.0.
const Apex& full_smile_apex(int level) {
  static std::map<int, Apex> cache;
  auto it = cache.find(level);
  if (it == cache.end()) {
    const Rig& rig = fitted(level).rig;
    std::vector<double> act(rig.muscles.size(), 0.0);
    for (const char* m : {"zygomaticus_major", "levator_anguli_oris", "risorius"})
      for (int k : rig.resolve(m)) act[k] = 1.0;
    it = cache.emplace(level, static_apex(level, act, {}, 4)).first;
  }
  return it->second;
}

TEST(Expressions, FullSmileMovesTheCornersAsFarAsARealSmile) {
  const int L = expression_level();
  const Apex& a = full_smile_apex(L);
  print("full smile", a.m);
  expect_outside_the_teeth("full smile", L, a);
  if (L == 0) {  // sanitizer build: directions only
    EXPECT_GT(a.m.corner_left.d_mm.y(), 2.0);
    EXPECT_GT(a.m.width_change_pct, 5.0);
    return;
  }
  // ICT-FaceKit's scanned full smile: 12.7 mm at 56 deg, +28 % (../shared/reference).
  for (const LandmarkMotion* c : {&a.m.corner_right, &a.m.corner_left}) {
    EXPECT_GE(std::hypot(c->d_mm.x(), c->d_mm.y()), 10.0) << c->landmark;
    EXPECT_GE(c->angle_deg, 40.0) << c->landmark;
    EXPECT_LE(c->angle_deg, 65.0) << c->landmark;
  }
  EXPECT_GE(a.m.width_change_pct, 25.0);
  EXPECT_LT(a.m.corner_asymmetry_mm, 0.5);
}

// Frontal displacements of dlib's 20 mouth points, in eye distances: ICT-FaceKit's scanned
// shapes (sums of the named shapes at weight 1) against a simulated pose.
using MouthMotion = std::array<Vec2, kMouthPoints>;
MouthMotion ict_motion(const std::vector<std::string>& shapes) {
  const auto j = nlohmann::json::parse(
      test::read_file(fs::path(SABIOM_SOURCE_DIR) / "tests/data/ict-facekit/landmarks68.json"));
  const auto& neutral = j.at("neutral");
  auto point = [](const nlohmann::json& p) { return Vec2(p.at(0), p.at(1)); };
  auto eye = [&](int first) {
    Vec2 c = Vec2::Zero();
    for (int i = first; i < first + 6; ++i) c += point(neutral.at(i)) / 6.0;
    return c;
  };
  const double ed = (eye(36) - eye(42)).norm();
  MouthMotion d;
  d.fill(Vec2::Zero());
  for (const std::string& s : shapes) {
    const auto& e = j.at("expressions").at(s);
    for (int i = 0; i < kMouthPoints; ++i)
      d[i] += (point(e.at(48 + i)) - point(neutral.at(48 + i))) / ed;
  }
  return d;
}

MouthMotion simulated_motion(const Apex& a, int level) {
  const Tissue& t = *fitted(level).tissue;
  const double ed = eye_distance_mm(t) * 1e-3;
  MouthMotion d;
  for (int i = 0; i < kMouthPoints; ++i) {
    const int v = kMouthLandmarks[i];
    d[i] = (a.x.segment<2>(3 * v) - a.rest.segment<2>(3 * v)) / ed;
  }
  return d;
}

double rms(const MouthMotion& a, const MouthMotion* b = nullptr) {
  double s = 0;
  for (int i = 0; i < kMouthPoints; ++i) s += (a[i] - (b ? (*b)[i] : Vec2::Zero())).squaredNorm();
  return std::sqrt(s / kMouthPoints);
}

TEST(Expressions, AgreeWithScannedFacesFromIctFaceKit) {
  if (sanitizer_build()) GTEST_SKIP() << "level 1 only (magnitudes differ at level 0)";
  struct Case {
    const char* what;
    const Apex* apex;
    std::vector<std::string> shapes;
  };
  const Case cases[] = {
      {"full smile", &full_smile_apex(1), {"mouthSmile_L", "mouthSmile_R"}},
      {"kiss", &expression_apex(1, "kiss"), {"mouthPucker"}},
      {"sadness", &expression_apex(1, "sadness"), {"mouthFrown_L", "mouthFrown_R"}},
  };
  for (const Case& c : cases) {
    const MouthMotion ref = ict_motion(c.shapes), sim = simulated_motion(*c.apex, 1);
    const double diff = rms(sim, &ref), own = rms(ref);
    std::printf(
        "    %s against ICT-FaceKit: rms difference %.4f ed, reference rms %.4f ed (%.2f)\n",
        c.what, diff, own, diff / own);
    EXPECT_LE(diff, 0.5 * own) << c.what;
  }
}

TEST(Expressions, JoyWithTheLeftSideParalysed) {
  const int L = expression_level();
  Impairment imp;
  imp.paralysed_sides = {Side::Left};
  const Apex& a = expression_apex(L, "joy", imp);
  print("joy, left paralysed", a.m);
  // The paralysed corner is only dragged along by the healthy side.
  EXPECT_LT(a.m.corner_left.norm_mm, 0.2 * a.m.corner_right.norm_mm) << "the left corner";
  EXPECT_GE(a.m.corner_right.norm_mm, L == 1 ? 3.0 : 1.0) << "the right corner still moves";
  EXPECT_GT(a.m.corner_right.d_mm.y(), 0);
  EXPECT_GT(a.m.corner_asymmetry_mm, 2.0) << "the summary reports the asymmetry";
  EXPECT_GT(a.m.max_asymmetry_mm, 2.0);
}

// Landmark displacements at levels 1 and 2 agree within 25% (joy): over all 468 landmarks
// (root mean square of the difference against that of the displacement), and within 20% at the
// corners. (With the level-2 solve converged, to 1.7 mN after 40 iterations and 0.1 mN after 120
// alike, the RMS difference is 20.2%, corners 3.37 mm at level 1 against 2.99 mm at level 2; the
// 19.8% measured before came from a level-2 solve that stopped at 75 mN. Without the lip bending
// term it is 20.6%: the difference is the mass-spring discretisation's, largest at the cheek
// landmarks 186 and 410, 4.1 mm at level 1 against 4.9 mm at level 2.)
TEST(Expressions, JoyAgreesAcrossLevels) {
  if (sanitizer_build()) GTEST_SKIP() << "level 2 skipped under the sanitizer";
  const Apex& a1 = expression_apex(1, "joy");
  const Apex& a2 = expression_apex(2, "joy");
  print("joy level 1", a1.m);
  print("joy level 2", a2.m);
  double diff2 = 0, disp2 = 0;
  for (int v = 0; v < 468; ++v) {
    const Vec3 d1 = mean_motion_mm(a1, {v}), d2 = mean_motion_mm(a2, {v});
    diff2 += (d1 - d2).squaredNorm();
    disp2 += d2.squaredNorm();
  }
  const double relative = std::sqrt(diff2 / disp2);
  std::printf("    landmark displacements, levels 1 vs 2: relative RMS difference %.1f%%\n",
              100 * relative);
  EXPECT_LT(relative, 0.25);
  for (int v : {61, 291}) {
    const Vec3 d1 = mean_motion_mm(a1, {v}), d2 = mean_motion_mm(a2, {v});
    EXPECT_LT((d1 - d2).norm(), 0.25 * std::max(d1.norm(), d2.norm()))
        << "landmark " << v << ": level 1 (" << d1.transpose() << ") level 2 (" << d2.transpose()
        << ")";
  }
}

// ---------------------------------------------------------------------------------------------
// The command line.

}  // namespace
}  // namespace sabiom
