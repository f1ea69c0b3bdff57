// Faces in photographs: dlib's frontal face detector (HOG) and its 68-point shape predictor
// (iBUG 300-W layout, Debian's libdlib-data model), with the pose normalised in the image plane:
// the eyes level, the origin halfway between the eye centres, one unit the distance between the
// eye centres, x toward the subject's left (the image's right in an unmirrored photograph) and y
// up, as in the face frame of the simulated face seen from the front.
#pragma once

#include <array>
#include <sabiom/core/types.hpp>
#include <sabiom/render/image.hpp>
#include <string>
#include <vector>

namespace sabiom {

// dlib's 68 points (0-based, as in dlib and iBUG 300-W): 0-16 jaw, 17-26 brows, 27-35 nose,
// 36-41 the subject's right eye (the image's left), 42-47 the left eye, 48-59 the outer lip
// contour (48 the right corner, 51 the top middle, 54 the left corner, 57 the bottom middle),
// 60-67 the inner contour (60 right, 62 top, 64 left, 66 bottom).
inline constexpr int kDlibPoints = 68;

// An image-plane similarity: normalised = scale * R(-roll) * (pixel - origin), y flipped (pixel
// rows go down, normalised y goes up).
struct PlaneTransform {
  Vec2 origin_px = Vec2::Zero();  // between the eye centres [px]
  double roll_rad = 0;            // the eye line's angle in the image (counter-clockwise) [rad]
  double eye_distance_px = 1;     // distance between the eye centres [px]

  [[nodiscard]] Vec2 to_normalised(const Vec2& pixel) const;
  [[nodiscard]] Vec2 to_pixel(const Vec2& normalised) const;
};

// The transform that makes the eyes level: `eye_right` and `eye_left` are the subject's eye
// centres in pixels (the right eye normally on the image's left). Throws sabiom::Error when
// they coincide.
[[nodiscard]] PlaneTransform eye_transform(const Vec2& eye_right_px, const Vec2& eye_left_px);

// One face found in a photograph.
struct PhotoFace {
  std::string source;                          // the file, for messages
  int width = 0, height = 0;                   // image size [px]
  int index = 0;                               // which face (0-based, faces ordered left to right)
  int faces_found = 1;                         // how many faces the detector found
  std::array<int, 4> box{};                    // detection rectangle: left, top, width, height [px]
  double detection_score = 0;                  // the detector's confidence (larger is surer)
  std::array<Vec2, kDlibPoints> pixel{};       // dlib's points [px], x right, y down
  std::array<Vec2, kDlibPoints> normalised{};  // in eye-distance units (see above)
  Vec2 eye_right_px = Vec2::Zero(), eye_left_px = Vec2::Zero();  // eye centres (mean of 6)
  PlaneTransform transform;
};

struct PhotoOptions {
  // dlib's 68-point model; empty: default_predictor_path().
  std::string predictor;
  // Which face when the photograph holds several: 0-based, left to right; -1: exactly one face
  // must be found (sabiom::Error otherwise).
  int person = -1;
  // Upsampling of the image before detection: -1 automatic (none, then once if no face is found
  // in an image under 1200 px a side), else 0-2 times.
  int upsample = -1;
  // Detections below this confidence of dlib's detector (its threshold is 0) are ignored: weak
  // false positives (on the test photograph's suit: docs/PHOTOS.md) would count as further faces.
  double min_score = 0.3;
};

// $SABIOM_DLIB_PREDICTOR if set, else /usr/share/dlib/shape_predictor_68_face_landmarks.dat
// (Debian's libdlib-data).
[[nodiscard]] std::string default_predictor_path();

// Reads a photograph (PNG, JPEG or BMP, by content) as RGBA. Throws sabiom::Error naming the
// file when it is missing, not an image, or cannot be decoded.
[[nodiscard]] Image load_photo(const std::string& path);

// Finds the face and its 68 points. Throws sabiom::Error naming `what` (the file) when no face is
// found, when several are and options.person is -1 (listing where they are), when
// options.person is out of range, or when the model file is missing or corrupt.
[[nodiscard]] PhotoFace detect_face(const Image& image, const std::string& what,
                                    const PhotoOptions& options = {});
// load_photo + detect_face.
[[nodiscard]] PhotoFace detect_face(const std::string& path, const PhotoOptions& options = {});

// Resamples `image` into the normalised frame of `transform`: the output pixel (i, j) shows the
// normalised point (x0 + (i + 0.5) / px_per_unit, y0 - (j + 0.5) / px_per_unit) (bilinear),
// `background` outside the image. Used for eye-level crops at a chosen scale.
[[nodiscard]] Image normalised_crop(const Image& image, const PlaneTransform& transform, double x0,
                                    double y0, double px_per_unit, int width, int height,
                                    Rgba background = {255, 255, 255, 255});

}  // namespace sabiom
