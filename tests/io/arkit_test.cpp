// The ARKit shapes that are combinations of muscles (arkit_shape_table): each, solved statically on
// the level-0 face, moves the lips the way its FACS action unit says.
#include <gtest/gtest.h>

#include <cstdio>
#include <sabiom/io/export.hpp>
#include <sabiom/rig/playback.hpp>
#include <string>
#include <vector>

#include "dynamics_util.hpp"
#include "test_util.hpp"

namespace sabiom {
namespace {

// MediaPipe landmarks: outer upper / lower lip midpoints, inner upper / lower midpoints, corners.
constexpr int kUpper = 0, kLower = 17, kInnerUpper = 13, kInnerLower = 14;
constexpr int kCornerR = 61, kCornerL = 291;

struct Solved {
  std::vector<Vec3> rest, pose, base;  // skin [m]; base: rest when the shape has none
};

Solved solve(const std::string& name) {
  const auto tissue = test::face_tissue(0);
  static const Rig rig = default_rig(*tissue);
  const ArkitShape* shape = nullptr;
  for (const ArkitShape& s : arkit_shape_table())
    if (s.name == name) shape = &s;
  EXPECT_NE(shape, nullptr) << name;
  const auto act = arkit_shape_activation(rig, *shape);
  EXPECT_TRUE(act.has_value()) << name << ": the default rig has its muscles";
  DynamicsOptions o;
  o.newton_tolerance_n = 1e-3;
  Solved s;
  s.rest = tissue->rest;
  s.rest.resize(tissue->n);
  s.pose = skin_positions(*tissue, static_pose(tissue, rig, act->activation, {}, o, 0.5));
  s.base = act->base.empty()
               ? s.rest
               : skin_positions(*tissue, static_pose(tissue, rig, act->base, {}, o, 0.5));
  return s;
}

// Displacement of vertex v from the base pose [mm].
Vec3 d_mm(const Solved& s, int v) { return (s.pose[v] - s.base[v]) * 1e3; }
double gap_mm(const std::vector<Vec3>& x) { return (x[kInnerUpper] - x[kInnerLower]).norm() * 1e3; }

void print(const std::string& name, const Solved& s) {
  for (int v : {kUpper, kLower, kInnerUpper, kInnerLower, kCornerR, kCornerL}) {
    const Vec3 d = d_mm(s, v);
    std::printf("%s: vertex %d moves (%.2f, %.2f, %.2f) mm\n", name.c_str(), v, d.x(), d.y(),
                d.z());
  }
  std::printf("%s: inner lip gap %.2f mm (base %.2f mm)\n", name.c_str(), gap_mm(s.pose),
              gap_mm(s.base));
}

TEST(ArkitShapes, TableNamesAreUniqueAndNotAliases) {
  std::vector<std::string> names;
  for (const ArkitShape& s : arkit_shape_table()) {
    EXPECT_FALSE(s.facs.empty()) << s.name;
    for (const std::string& n : names) EXPECT_NE(n, s.name);
    for (const MorphAlias& a : arkit_alias_table()) EXPECT_NE(a.name, s.name);
    names.push_back(s.name);
  }
  EXPECT_EQ(names.size(), 7u);
}

TEST(ArkitShapes, FunnelPushesTheLipsForwardAndApart) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "Release only: the demo test computes every shape under the sanitizers";
  const Solved s = solve("mouthFunnel");
  print("mouthFunnel", s);
  EXPECT_GT(d_mm(s, kUpper).z(), 0.5);
  EXPECT_GT(d_mm(s, kLower).z(), 0.5);
  EXPECT_GT(gap_mm(s.pose), gap_mm(s.rest) + 1.0);
  // The corners come in (a funnel, not a smile).
  EXPECT_LT((s.pose[kCornerL] - s.pose[kCornerR]).norm(),
            (s.rest[kCornerL] - s.rest[kCornerR]).norm());
}

TEST(ArkitShapes, CloseNarrowsTheOpenJawsLipGap) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "Release only: the demo test computes every shape under the sanitizers";
  const Solved s = solve("mouthClose");
  print("mouthClose", s);
  EXPECT_LT(gap_mm(s.pose), gap_mm(s.base) - 1.0);
}

TEST(ArkitShapes, PressClosesItsOwnSide) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "Release only: the demo test computes every shape under the sanitizers";
  // The inner lip gaps of each side: 311-402 (left), 81-178 (right).
  const auto side_gap = [](const std::vector<Vec3>& x, int up, int low) {
    return (x[up] - x[low]).norm() * 1e3;
  };
  const Solved l = solve("mouthPressLeft");
  print("mouthPressLeft", l);
  const double left = side_gap(l.pose, 311, 402) - side_gap(l.rest, 311, 402);
  const double right = side_gap(l.pose, 81, 178) - side_gap(l.rest, 81, 178);
  std::printf("mouthPressLeft: left gap %+.2f mm, right gap %+.2f mm\n", left, right);
  EXPECT_LT(left, -0.3) << "the left lips close";
  EXPECT_LT(left, right);
  EXPECT_GT(d_mm(l, 402).y(), d_mm(l, 178).y()) << "the left lower lip rises more";
  const Solved r = solve("mouthPressRight");
  EXPECT_LT(side_gap(r.pose, 81, 178) - side_gap(r.rest, 81, 178),
            side_gap(r.pose, 311, 402) - side_gap(r.rest, 311, 402));
}

TEST(ArkitShapes, ShrugUpperRaisesTheLips) {
  if (test::sanitizer_build())
    GTEST_SKIP() << "Release only: the demo test computes every shape under the sanitizers";
  const Solved s = solve("mouthShrugUpper");
  print("mouthShrugUpper", s);
  EXPECT_GT(d_mm(s, kLower).y(), 0.5);
  EXPECT_GT(d_mm(s, kUpper).y(), 0.2);
}

TEST(ArkitShapes, LeftAndRightMoveBothCornersSideways) {
  const Solved l = solve("mouthLeft");
  print("mouthLeft", l);
  EXPECT_GT(d_mm(l, kCornerL).x(), 1.0) << "+x is the subject's left";
  EXPECT_GT(d_mm(l, kCornerR).x(), 0.0);
  const Solved r = solve("mouthRight");
  print("mouthRight", r);
  EXPECT_LT(d_mm(r, kCornerR).x(), -1.0);
  EXPECT_LT(d_mm(r, kCornerL).x(), 0.0);
}

}  // namespace
}  // namespace sabiom
