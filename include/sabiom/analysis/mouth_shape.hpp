// Mouth-shape measures that are the same for a photograph and for the simulated face: the 20
// mouth points of dlib's 68-point layout (and its 12 eye points, for the pose), in the image
// plane, normalised by the eyes (photo.hpp: the eyes level, the origin between the eye centres,
// one unit the distance between the eye centres, x toward the subject's left, y up). On the
// simulated face the points are MediaPipe landmarks (the mapping below, docs/PHOTOS.md) projected
// by a frontal camera; in a photograph they are dlib's points.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

inline constexpr int kMouthPoints = 20;  // dlib 48-67
inline constexpr int kDlibFirstMouthPoint = 48;

// MediaPipe landmark of dlib's mouth point 48 + i (outer contour 48-59 clockwise in the image
// from the subject's right corner, inner contour 60-67). See docs/PHOTOS.md.
inline constexpr std::array<int, kMouthPoints> kMouthLandmarks = {
    61, 39, 37, 0,   267, 269, 291, 405, 314, 17, 84, 181,  // outer: 48-59
    78, 82, 13, 312, 308, 317, 14,  87};                    // inner: 60-67
// MediaPipe landmark of dlib's eye point 36 + i: the subject's right eye (36 outer corner, 37-38
// upper lid, 39 inner corner, 40-41 lower lid), then the left eye (42 inner corner, 43-44 upper
// lid, 45 outer corner, 46-47 lower lid).
inline constexpr std::array<int, 12> kEyeLandmarks = {33,  160, 158, 133, 153, 144,
                                                      362, 385, 387, 263, 373, 380};
// Indices into MouthShape::points of named points.
namespace mouth {
inline constexpr int kCornerRight = 0;  // dlib 48, cheilion right (61)
inline constexpr int kUpperMid = 3;     // dlib 51, labrale superius (0)
inline constexpr int kCornerLeft = 6;   // dlib 54, cheilion left (291)
inline constexpr int kLowerMid = 9;     // dlib 57, labrale inferius (17)
inline constexpr int kInnerRight = 12;  // dlib 60
inline constexpr int kInnerUpperRight = 13, kInnerUpperMid = 14, kInnerUpperLeft = 15;  // 61-63
inline constexpr int kInnerLeft = 16;                                                   // dlib 64
inline constexpr int kInnerLowerLeft = 17, kInnerLowerMid = 18, kInnerLowerRight = 19;  // 65-67
}  // namespace mouth
// The dlib number (48-67) of mouth point i, and a short label ("48 (61)").
[[nodiscard]] int dlib_mouth_point(int i);
[[nodiscard]] std::string mouth_point_label(int i);

using MouthPoints = std::array<Vec2, kMouthPoints>;

// The mouth in the normalised image plane.
struct MouthShape {
  std::string source;                       // file or "simulation", for messages
  std::array<Vec2, kMouthPoints> points{};  // normalised [eye distances], dlib 48-67 order
  std::array<Vec2, kMouthPoints> pixel{};   // the same in the image [px]
  std::array<Vec2, 12> eye_pixel{};         // the 12 eye points [px]
  PlaneTransform transform;                 // image -> normalised
  double mm_per_unit = 0;                   // the face's eye distance [mm]; 0: unknown
};

// From a photograph (`eye_distance_mm`: the person's distance between the eye centres if known,
// else 0).
[[nodiscard]] MouthShape mouth_shape(const PhotoFace& face, double eye_distance_mm = 0);

// The camera the simulated measures use: frontal (view_camera(tissue, View::Frontal, 1)), fitted to
// the rest face, for a kFrontalSize x kFrontalSize image.
inline constexpr int kFrontalSize = 1024;
[[nodiscard]] Camera frontal_camera(const Tissue& tissue);
// The distance between the eye centres (means of the six eye landmarks each) of the rest face
// [mm]. Throws sabiom::Error for a face without MediaPipe topology.
[[nodiscard]] double eye_distance_mm(const Tissue& tissue);
// From a simulated pose (x: all 3N node positions, State::x), projected by `camera` into a
// width x height image; normalised by the projected eye centres. Throws sabiom::Error for a face
// without MediaPipe topology or a pose of the wrong size.
[[nodiscard]] MouthShape mouth_shape(const Tissue& tissue, const Eigen::VectorXd& x,
                                     const Camera& camera, int width, int height);
// mouth_shape(tissue, x, frontal_camera(tissue), kFrontalSize, kFrontalSize).
[[nodiscard]] MouthShape mouth_shape(const Tissue& tissue, const Eigen::VectorXd& x);

// One measure. Lengths are in eye distances ("ed"), curvatures in 1/ed, angles in degrees,
// ratios in %; `mm` holds the value in mm (1/mm for curvatures) when the face's scale is known
// (NaN otherwise, and for angles and ratios).
struct MouthMeasure {
  std::string name;
  std::string unit;  // "ed", "1/ed", "deg", "%"
  std::string description;
  bool needs_reference = false;  // a change from the neutral pose
  bool available = true;         // false: no reference (value NaN)
  double value = 0;
  double mm = 0;
};

struct MouthMeasures {
  double mm_per_unit = 0;  // 0: unknown
  bool has_reference = false;
  std::vector<MouthMeasure> items;
  // The measure of that name, or null.
  [[nodiscard]] const MouthMeasure* find(const std::string& name) const;
  // Its value; throws sabiom::Error for an unknown name, NaN when unavailable.
  [[nodiscard]] double value(const std::string& name) const;
  // Names of the measures that need a neutral pose (those unavailable without one).
  [[nodiscard]] std::vector<std::string> unavailable() const;
};

// The measures of `expression`, against `neutral` when given (else the changes are unavailable):
//   corner_{right,left}_{lateral,vertical,displacement} [ed], corner_{right,left}_angle [deg]
//     (path angle above lateral; lateral is outward on each side);
//   width, height [ed] (48-54, 51-57), width_change, height_change [ed], width_change_pct [%];
//   upper_lip_curvature, lower_lip_curvature [1/ed] (2a of the least-squares parabola
//     y = a x^2 + b x + c through the outer upper 48-54 or lower 54-59, 48 contour; > 0 bends
//     up, as in a smile) and their changes;
//   opening, opening_left, opening_right [ed] (inner 62-66, 63-65, 61-67) and opening_change;
//   corner_height_difference [ed] (left minus right corner height), corner_tilt [deg];
//   corner_asymmetry [ed] (|d_left - mirror(d_right)|, mirror: x -> -x) and
//   corner_vertical_asymmetry [ed] (dy_left - dy_right).
[[nodiscard]] MouthMeasures measure_mouth(const MouthShape& expression,
                                          const MouthShape* neutral = nullptr);

// ---------------------------------------------------------------------------------------------
// Pictures: eye-level mouth crops at a common scale, landmarks drawn on them.

// A window of the normalised plane: its top-left corner (x0, y0), px_per_unit pixels per eye
// distance, width x height pixels.
struct MouthCrop {
  double x0 = 0, y0 = 0, px_per_unit = 300;
  int width = 0, height = 0;
  [[nodiscard]] Vec2 to_pixel(const Vec2& normalised) const;
};
// The window around all the shapes' mouths, `margin` eye distances on each side.
[[nodiscard]] MouthCrop mouth_crop(const std::vector<MouthPoints>& shapes, double px_per_unit = 300,
                                   double margin = 0.25);
// The crop of `image` (a photograph, or a render from the camera that made `shape`) in the
// normalised frame of `shape`.
[[nodiscard]] Image mouth_crop_image(const Image& image, const MouthShape& shape,
                                     const MouthCrop& crop);
// The simulated pose rendered by the frontal camera (kFrontalSize square, lit skin), for
// mouth_crop_image with the pose's mouth_shape.
[[nodiscard]] Image render_frontal(const Tissue& tissue, const Eigen::VectorXd& x);
// Draws the outer and inner lip contours through `points` (normalised) and a dot at each point.
void draw_mouth(Image& image, const MouthPoints& points, const MouthCrop& crop, Rgba colour,
                int dot_radius = 3);
// A line (anti-aliasing free, `width` px) and a filled disc.
void draw_line(Image& image, const Vec2& a, const Vec2& b, Rgba colour, int width = 1);
void draw_disc(Image& image, const Vec2& centre, double radius, Rgba colour);

}  // namespace sabiom
