// Tests of the mouth-shape measures (mouth_shape.hpp): the dlib-MediaPipe mapping checked by
// running dlib on a render of the rest face, the measures' invariance to the photograph's pose,
// and their signs on a simulated muscle.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sabiom/analysis/fit.hpp>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>

#include "test_util.hpp"

namespace sabiom {
namespace {

std::shared_ptr<const Tissue> level0_tissue() {
  static std::shared_ptr<const Tissue> t = [] {
    TissueOptions o;
    o.subdivision_level = 0;
    return std::make_shared<const Tissue>(build_tissue(test::default_face(), o));
  }();
  return t;
}

Eigen::VectorXd rest_pose(const Tissue& t) { return rest_positions(t); }

// dlib, run on the frontal render of the rest face, finds the face; its mouth and eye points lie
// where the mapped MediaPipe landmarks project. Writes the picture of docs/PHOTOS.md (mapped
// landmarks blue, dlib's points green).
TEST(MouthShape, DlibOnTheRenderedFaceAgreesWithTheMapping) {
  const Tissue& t = *level0_tissue();
  const Eigen::VectorXd x = rest_pose(t);
  const Image render = render_frontal(t, x);
  const PhotoFace f = detect_face(render, "rest render");
  const MouthShape dlib_shape = mouth_shape(f);
  const MouthShape mapped = mouth_shape(t, x);
  EXPECT_NEAR(f.transform.eye_distance_px, mapped.transform.eye_distance_px,
              0.05 * mapped.transform.eye_distance_px);
  double mean = 0, worst = 0;
  for (int i = 0; i < kMouthPoints; ++i) {
    const double e = (dlib_shape.points[i] - mapped.points[i]).norm();
    mean += e / kMouthPoints;
    worst = std::max(worst, e);
  }
  // The order matters more than the offset: the same points must be nearest each other.
  for (int i = 0; i < 12; ++i) {
    int nearest = -1;
    double best = 1e9;
    for (int j = 0; j < 12; ++j) {
      const double e = (dlib_shape.points[i] - mapped.points[j]).norm();
      if (e < best) best = e, nearest = j;
    }
    EXPECT_EQ(nearest, i) << "dlib point " << 48 + i;
  }
  double eye = 0;
  for (int i = 0; i < 12; ++i)
    eye = std::max(
        eye, (f.pixel[36 + i] - mapped.eye_pixel[i]).norm() / mapped.transform.eye_distance_px);
  std::printf(
      "    dlib vs mapped MediaPipe on the rest render: mouth mean %.3f ed, worst %.3f ed; "
      "eyes worst %.3f ed\n",
      mean, worst, eye);
  EXPECT_LT(mean, 0.09);
  EXPECT_LT(worst, 0.15);
  EXPECT_LT(eye, 0.12);
  Image pic = render;
  // Draw in image pixels: a crop that is the identity on the render.
  for (int i = 0; i < 12; ++i) {
    draw_disc(pic, mapped.eye_pixel[i], 4, {40, 90, 220, 255});
    draw_disc(pic, f.pixel[36 + i], 3, {40, 200, 60, 255});
  }
  for (int i = 0; i < kMouthPoints; ++i) {
    draw_disc(pic, mapped.pixel[i], 4, {40, 90, 220, 255});
    draw_disc(pic, dlib_shape.pixel[i], 3, {40, 200, 60, 255});
  }
  write_png((test::fresh_tmp_dir() / "mapping.png").string(), crop(pic, 192, 192, 640, 720));
}

// The measures do not change when the photograph is moved, turned in the image plane or scaled.
TEST(MouthShape, MeasuresIgnoreThePhotographsPose) {
  const Tissue& t = *level0_tissue();
  const MouthShape rest = mouth_shape(t, rest_pose(t));
  MouthShape expr = rest;
  expr.points[mouth::kCornerLeft] += Vec2(0.05, 0.04);
  expr.points[mouth::kCornerRight] += Vec2(-0.03, 0.05);
  // Synthetic photographs: the points in pixels under some similarity.
  auto photo = [&](const MouthShape& s, double scale, double angle, const Vec2& shift) {
    PhotoFace f;
    f.source = "synthetic";
    const double c = std::cos(angle), sn = std::sin(angle);
    auto to_px = [&](const Vec2& n) -> Vec2 {
      const Vec2 q(n.x(), -n.y());
      return Vec2(c * q.x() - sn * q.y(), sn * q.x() + c * q.y()) * scale + shift;
    };
    for (int i = 0; i < 68; ++i) f.pixel[i] = to_px(Vec2(0, 0));
    for (int i = 0; i < 6; ++i) {
      f.pixel[36 + i] = to_px(Vec2(-0.5, 0));
      f.pixel[42 + i] = to_px(Vec2(0.5, 0));
    }
    for (int i = 0; i < kMouthPoints; ++i) f.pixel[48 + i] = to_px(s.points[i]);
    f.eye_right_px = f.pixel[36];
    f.eye_left_px = f.pixel[42];
    f.transform = eye_transform(f.eye_right_px, f.eye_left_px);
    for (int i = 0; i < 68; ++i) f.normalised[i] = f.transform.to_normalised(f.pixel[i]);
    return mouth_shape(f);
  };
  const MouthShape n1 = photo(rest, 80, 0.0, Vec2(300, 200)),
                   e1 = photo(expr, 80, 0.0, Vec2(300, 200));
  const MouthShape n2 = photo(rest, 200, 0.3, Vec2(50, 900)),
                   e2 = photo(expr, 123, -0.2, Vec2(10, 10));
  const MouthMeasures direct = measure_mouth(expr, &rest);
  const MouthMeasures m1 = measure_mouth(e1, &n1), m2 = measure_mouth(e2, &n2);
  for (const MouthMeasure& m : direct.items) {
    EXPECT_NEAR(m1.value(m.name), m.value, 1e-9) << m.name;
    EXPECT_NEAR(m2.value(m.name), m.value, 1e-9) << m.name;
  }
  EXPECT_NEAR(direct.value("corner_left_lateral"), 0.05, 1e-12);
  EXPECT_NEAR(direct.value("corner_right_lateral"), 0.03, 1e-12);
  EXPECT_NEAR(direct.value("corner_vertical_asymmetry"), -0.01, 1e-12);
  EXPECT_NEAR(direct.value("corner_left_angle"), std::atan2(0.04, 0.05) * 180 / M_PI, 1e-9);
  // The canonical neutral's lips: an arched upper lip, a lower lip bent up.
  const MouthMeasures r = measure_mouth(rest);
  EXPECT_LT(r.value("upper_lip_curvature"), -0.5);
  EXPECT_GT(r.value("lower_lip_curvature"), 0.5);
  EXPECT_NEAR(r.value("corner_tilt"), 0, 1e-6);  // the face is symmetric
  EXPECT_NEAR(r.mm_per_unit, eye_distance_mm(t), 1e-12);
  EXPECT_NEAR(r.find("width")->mm, r.value("width") * r.mm_per_unit, 1e-9);
}

// A muscle on the simulated face: the left zygomaticus major moves the left corner up and out
// and widens the mouth, the measures in ed and mm agree with each other.
TEST(MouthShape, SimulatedZygomaticusRaisesTheLeftCorner) {
  auto t = level0_tissue();
  const Rig rig = default_rig(*t);
  std::vector<double> act(rig.muscles.size(), 0.0);
  act[rig.find("zygomaticus_major.L")] = 1.0;
  const Eigen::VectorXd x = static_pose(t, rig, act, {}, fit_dynamics());
  const MouthMeasures m = measure_mouth(mouth_shape(*t, x), nullptr);
  const MouthShape rest = mouth_shape(*t, rest_pose(*t));
  const MouthMeasures d = measure_mouth(mouth_shape(*t, x), &rest);
  std::printf(
      "    zygomaticus_major.L: left corner %+.3f ed out, %+.3f ed up (%.2f mm, %.0f deg); "
      "width %+.1f%%\n",
      d.value("corner_left_lateral"), d.value("corner_left_vertical"),
      d.find("corner_left_displacement")->mm, d.value("corner_left_angle"),
      d.value("width_change_pct"));
  EXPECT_GT(d.value("corner_left_lateral"), 0.005);
  EXPECT_GT(d.value("corner_left_vertical"), 0.005);
  EXPECT_GT(d.value("width_change"), 0.005);
  EXPECT_GT(d.value("corner_vertical_asymmetry"), 0.005);
  EXPECT_GT(d.value("corner_tilt"), 0);
  EXPECT_GT(d.value("upper_lip_curvature_change"), 0);
  EXPECT_LT(std::abs(d.value("corner_right_displacement")), d.value("corner_left_displacement"));
  EXPECT_NEAR(d.find("corner_left_displacement")->mm,
              d.value("corner_left_displacement") * eye_distance_mm(*t), 1e-9);
  EXPECT_FALSE(m.has_reference);
  test::expect_error([&] { (void)mouth_shape(*t, Eigen::VectorXd::Zero(3)); }, {"pose"});
}

}  // namespace
}  // namespace sabiom
