// Tests of faces in photographs (photo.hpp): dlib finds the face in the test photograph (a NASA
// portrait shipped by Debian's python3-skimage), the pose normalisation, and clear errors for
// files that are not images, images without a face and images with two faces.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/render/image.hpp>
#include <string>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::contains;
using test::expect_error;

using test::kAstronaut;

// The photograph, once per process.
const Image& astronaut() {
  static const Image img = load_photo(kAstronaut);
  return img;
}

TEST(PhotoTransform, EyesLevelOriginBetweenTheEyesUnitEyeDistance) {
  // Right eye (image left) at (100, 220), left eye at (180, 200): tilted, 82.5 px apart.
  const Vec2 r(100, 220), l(180, 200);
  const PlaneTransform t = eye_transform(r, l);
  EXPECT_NEAR((t.to_normalised(r) - Vec2(-0.5, 0)).norm(), 0, 1e-12);
  EXPECT_NEAR((t.to_normalised(l) - Vec2(0.5, 0)).norm(), 0, 1e-12);
  // A point below the eyes in the image is below (y < 0) in the normalised frame.
  EXPECT_LT(t.to_normalised(Vec2(140, 300)).y(), -0.5);
  const Vec2 p(123, 456);
  EXPECT_NEAR((t.to_pixel(t.to_normalised(p)) - p).norm(), 0, 1e-9);
  expect_error([] { (void)eye_transform(Vec2(1, 1), Vec2(1, 1)); }, {"coincide"});
}

TEST(Photo, FindsTheAstronautsFaceAndItsLandmarks) {
  const PhotoFace f = detect_face(astronaut(), kAstronaut);
  EXPECT_EQ(f.faces_found, 1);
  EXPECT_EQ(f.width, 512);
  EXPECT_EQ(f.height, 512);
  // The face is in the upper middle of the portrait, ~90 px across.
  EXPECT_GT(f.box[0], 120);
  EXPECT_LT(f.box[0] + f.box[2], 330);
  EXPECT_GT(f.box[2], 60);
  EXPECT_LT(f.box[2], 140);
  // Eyes level and one unit apart after normalisation; the mouth below them, nose between.
  EXPECT_NEAR(f.transform.eye_distance_px, 44, 6);
  const Vec2 er = (f.normalised[36] + f.normalised[39]) / 2,
             el = (f.normalised[42] + f.normalised[45]) / 2;
  EXPECT_NEAR(er.y(), el.y(), 0.05);
  EXPECT_LT(er.x(), el.x());
  const MouthShape m = mouth_shape(f);
  EXPECT_LT(m.points[mouth::kCornerRight].x(), -0.3);  // the subject's right is -x
  EXPECT_GT(m.points[mouth::kCornerLeft].x(), 0.3);
  EXPECT_LT(m.points[mouth::kUpperMid].y(), -0.6);
  EXPECT_GT(m.points[mouth::kUpperMid].y(), m.points[mouth::kLowerMid].y());
  // She smiles: the mouth corners sit as high as the upper lip's middle, unlike a neutral mouth,
  // whose corners lie below it; the mouth is wide (about one eye distance) and the lips part
  // (teeth show).
  const MouthMeasures mm = measure_mouth(m);
  std::printf(
      "    astronaut: width %.3f ed, height %.3f, opening %.3f, upper curvature %.2f, "
      "lower %.2f, corner tilt %.1f deg\n",
      mm.value("width"), mm.value("height"), mm.value("opening"), mm.value("upper_lip_curvature"),
      mm.value("lower_lip_curvature"), mm.value("corner_tilt"));
  EXPECT_GT(mm.value("width"), 0.85);
  EXPECT_GT(mm.value("opening"), 0.05);
  // Nearly straight upper lip (the canonical neutral face's is about -1.7: an arch).
  EXPECT_GT(mm.value("upper_lip_curvature"), -0.5);
  EXPECT_GT(mm.value("lower_lip_curvature"), 0.5);
  EXPECT_LT(std::abs(mm.value("corner_tilt")), 10);
  // Without a neutral the changes are unavailable (NaN), and they are listed.
  EXPECT_TRUE(std::isnan(mm.value("corner_left_vertical")));
  EXPECT_FALSE(mm.unavailable().empty());
  EXPECT_TRUE(std::isnan(mm.find("width")->mm));  // no scale given
  const MouthMeasures scaled = measure_mouth(mouth_shape(f, 63.0));
  EXPECT_NEAR(scaled.find("width")->mm, 63.0 * mm.value("width"), 1e-9);
  // Against itself every change is zero.
  const MouthMeasures same = measure_mouth(m, &m);
  EXPECT_NEAR(same.value("corner_left_displacement"), 0, 1e-12);
  EXPECT_NEAR(same.value("width_change_pct"), 0, 1e-12);
  EXPECT_TRUE(same.unavailable().empty());
}

TEST(Photo, ClearErrorsForBadImages) {
  const fs::path dir = test::fresh_tmp_dir();
  // Not an image.
  const std::string text = (dir / "notes.png").string();
  test::write_file(text, "these are not the pixels you are looking for\n");
  expect_error([&] { (void)load_photo(text); }, {text, "not a readable image"});
  const std::string empty = (dir / "empty.jpg").string();
  test::write_file(empty, "");
  expect_error([&] { (void)load_photo(empty); }, {empty, "empty"});
  expect_error([&] { (void)load_photo((dir / "missing.jpg").string()); },
               {"missing.jpg", "no such file"});
  // No face: the photograph's lower left corner (the flag and the suit), then a plain image.
  const Image suit = crop(astronaut(), 0, 300, 200, 200);
  expect_error([&] { (void)detect_face(suit, "suit.png"); }, {"suit.png", "no face found"});
  // Two faces: the photograph twice, side by side.
  const Image two = hstack({astronaut(), astronaut()});
  const std::string two_path = (dir / "two.png").string();
  write_png(two_path, two);
  expect_error([&] { (void)detect_face(two_path); }, {two_path, "2 faces found", "--person"});
  // ... unless one is chosen (left to right).
  PhotoOptions o;
  o.person = 1;
  const PhotoFace right = detect_face(two, "two", o);
  EXPECT_EQ(right.faces_found, 2);
  EXPECT_GT(right.box[0], 512);
  o.person = 2;
  expect_error([&] { (void)detect_face(two, "two", o); }, {"--person 3", "only 2 faces"});
  // A model file that is not one.
  PhotoOptions bad;
  bad.predictor = text;
  expect_error([&] { (void)detect_face(astronaut(), "a", bad); }, {text, "shape predictor"});
}

}  // namespace
}  // namespace sabiom
