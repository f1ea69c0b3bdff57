// Mouth-shape measures shared by photographs and the simulated face (mouth_shape.hpp).
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <numbers>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/core/error.hpp>

namespace sabiom {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDeg = 180.0 / std::numbers::pi;

void check_mediapipe(const Tissue& t) {
  if (!t.face.mediapipe_topology || t.face.landmark_vertices < 468 || t.n < 468)
    throw Error(t.face.source +
                ": the mouth-shape measures need a face with MediaPipe topology (the landmarks "
                "of docs/PHOTOS.md)");
}

// 2a of the least-squares parabola y = a x^2 + b x + c through the points.
double parabola_curvature(const std::vector<Vec2>& p) {
  Eigen::MatrixXd A(p.size(), 3);
  Eigen::VectorXd y(p.size());
  // Centre x for conditioning (a does not change).
  double mx = 0;
  for (const Vec2& q : p) mx += q.x();
  mx /= static_cast<double>(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) {
    const double x = p[i].x() - mx;
    A.row(static_cast<Eigen::Index>(i)) << x * x, x, 1.0;
    y[static_cast<Eigen::Index>(i)] = p[i].y();
  }
  const Eigen::Vector3d c = A.colPivHouseholderQr().solve(y);
  return 2 * c[0];
}

double upper_curvature(const MouthShape& s) {
  std::vector<Vec2> p;
  for (int i = 0; i <= 6; ++i) p.push_back(s.points[i]);
  return parabola_curvature(p);
}

double lower_curvature(const MouthShape& s) {
  std::vector<Vec2> p;
  for (int i = 6; i <= 11; ++i) p.push_back(s.points[i]);
  p.push_back(s.points[0]);
  return parabola_curvature(p);
}

double gap(const MouthShape& s, int upper, int lower) {
  return s.points[upper].y() - s.points[lower].y();
}

}  // namespace

int dlib_mouth_point(int i) { return kDlibFirstMouthPoint + i; }

std::string mouth_point_label(int i) {
  return std::to_string(dlib_mouth_point(i)) + " (" + std::to_string(kMouthLandmarks.at(i)) + ")";
}

MouthShape mouth_shape(const PhotoFace& face, double eye_distance_mm) {
  MouthShape s;
  s.source = face.source;
  for (int i = 0; i < kMouthPoints; ++i) {
    s.points[i] = face.normalised[kDlibFirstMouthPoint + i];
    s.pixel[i] = face.pixel[kDlibFirstMouthPoint + i];
  }
  for (int i = 0; i < 12; ++i) s.eye_pixel[i] = face.pixel[36 + i];
  s.transform = face.transform;
  s.mm_per_unit = eye_distance_mm > 0 ? eye_distance_mm : 0;
  return s;
}

Camera frontal_camera(const Tissue& tissue) { return view_camera(tissue, View::Frontal, 1.0); }

double eye_distance_mm(const Tissue& tissue) {
  check_mediapipe(tissue);
  Vec3 r = Vec3::Zero(), l = Vec3::Zero();
  for (int i = 0; i < 6; ++i) {
    r += tissue.rest[kEyeLandmarks[i]];
    l += tissue.rest[kEyeLandmarks[6 + i]];
  }
  return (l - r).norm() / 6.0 * 1e3;
}

MouthShape mouth_shape(const Tissue& tissue, const Eigen::VectorXd& x, const Camera& camera,
                       int width, int height) {
  check_mediapipe(tissue);
  if (x.size() != 3 * tissue.num_nodes())
    throw Error("mouth_shape: the pose has " + std::to_string(x.size()) + " values, the tissue " +
                std::to_string(3 * tissue.num_nodes()));
  auto project = [&](int v) {
    const Vec3 p = camera.project(x.segment<3>(3 * v), width, height);
    return Vec2(p.x(), p.y());
  };
  MouthShape s;
  s.source = "simulation";
  Vec2 er = Vec2::Zero(), el = Vec2::Zero();
  for (int i = 0; i < 12; ++i) {
    s.eye_pixel[i] = project(kEyeLandmarks[i]);
    (i < 6 ? er : el) += s.eye_pixel[i] / 6.0;
  }
  s.transform = eye_transform(er, el);
  for (int i = 0; i < kMouthPoints; ++i) {
    s.pixel[i] = project(kMouthLandmarks[i]);
    s.points[i] = s.transform.to_normalised(s.pixel[i]);
  }
  s.mm_per_unit = eye_distance_mm(tissue);
  return s;
}

MouthShape mouth_shape(const Tissue& tissue, const Eigen::VectorXd& x) {
  return mouth_shape(tissue, x, frontal_camera(tissue), kFrontalSize, kFrontalSize);
}

const MouthMeasure* MouthMeasures::find(const std::string& name) const {
  for (const MouthMeasure& m : items)
    if (m.name == name) return &m;
  return nullptr;
}

double MouthMeasures::value(const std::string& name) const {
  const MouthMeasure* m = find(name);
  if (m == nullptr) throw Error("unknown mouth measure '" + name + "'");
  return m->value;
}

std::vector<std::string> MouthMeasures::unavailable() const {
  std::vector<std::string> out;
  for (const MouthMeasure& m : items)
    if (!m.available) out.push_back(m.name);
  return out;
}

namespace {

// Appends measures to `out`; the ones that need a reference are NaN without one.
struct MeasureList {
  MouthMeasures& out;
  bool has_reference;

  void add(const std::string& name, const std::string& unit, bool relative, double v,
           const std::string& what) {
    MouthMeasure x;
    x.name = name;
    x.unit = unit;
    x.description = what;
    x.needs_reference = relative;
    x.available = !relative || has_reference;
    x.value = x.available ? v : kNaN;
    const double s = out.mm_per_unit;
    if (!x.available || s <= 0) {
      x.mm = kNaN;
    } else if (unit == "ed") {
      x.mm = v * s;
    } else if (unit == "1/ed") {
      x.mm = v / s;
    } else {
      x.mm = kNaN;
    }
    out.items.push_back(x);
  }

  // The motion of corner `i` of `e` from `r`; `outward`: the sign of x that points away from
  // the mouth.
  void corner(const MouthShape& e, const MouthShape& r, const char* side, int i, double outward) {
    const Vec2 d = e.points[i] - r.points[i];
    const double lateral = outward * d.x();
    const std::string s = side;
    add("corner_" + s + "_lateral", "ed", true, lateral,
        "outward motion of the " + s + " mouth corner");
    add("corner_" + s + "_vertical", "ed", true, d.y(), "upward motion of the " + s + " corner");
    add("corner_" + s + "_displacement", "ed", true, d.norm(),
        "length of the " + s + " corner's motion");
    add("corner_" + s + "_angle", "deg", true, std::atan2(d.y(), lateral) * kDeg,
        "path angle of the " + s + " corner above lateral");
  }

  // Width, height and the lips' curvature.
  void size(const MouthShape& e, const MouthShape& r) {
    namespace m = mouth;
    auto width = [](const MouthShape& s) {
      return (s.points[m::kCornerLeft] - s.points[m::kCornerRight]).norm();
    };
    auto height = [](const MouthShape& s) {
      return (s.points[m::kUpperMid] - s.points[m::kLowerMid]).norm();
    };
    add("width", "ed", false, width(e), "mouth width, corner to corner (48-54)");
    add("width_change", "ed", true, width(e) - width(r), "change of the mouth width");
    add("width_change_pct", "%", true, 100.0 * (width(e) - width(r)) / width(r),
        "change of the mouth width, per cent of the neutral");
    add("height", "ed", false, height(e), "mouth height, outer lip middles (51-57)");
    add("height_change", "ed", true, height(e) - height(r), "change of the mouth height");
    add("upper_lip_curvature", "1/ed", false, upper_curvature(e),
        "curvature of the outer upper lip (48-54; > 0: bent up at the ends)");
    add("upper_lip_curvature_change", "1/ed", true, upper_curvature(e) - upper_curvature(r),
        "change of the upper lip curvature");
    add("lower_lip_curvature", "1/ed", false, lower_curvature(e),
        "curvature of the outer lower lip (54-59, 48)");
    add("lower_lip_curvature_change", "1/ed", true, lower_curvature(e) - lower_curvature(r),
        "change of the lower lip curvature");
  }

  void opening(const MouthShape& e, const MouthShape& r) {
    namespace m = mouth;
    const double open_mid = gap(e, m::kInnerUpperMid, m::kInnerLowerMid);
    add("opening", "ed", false, open_mid, "lip opening at the middle (inner 62-66)");
    add("opening_left", "ed", false, gap(e, m::kInnerUpperLeft, m::kInnerLowerLeft),
        "lip opening on the left (inner 63-65)");
    add("opening_right", "ed", false, gap(e, m::kInnerUpperRight, m::kInnerLowerRight),
        "lip opening on the right (inner 61-67)");
    add("opening_change", "ed", true, open_mid - gap(r, m::kInnerUpperMid, m::kInnerLowerMid),
        "change of the lip opening at the middle");
  }

  void symmetry(const MouthShape& e, const MouthShape& r) {
    namespace m = mouth;
    const Vec2 cl = e.points[m::kCornerLeft], cr = e.points[m::kCornerRight];
    add("corner_height_difference", "ed", false, cl.y() - cr.y(),
        "left corner height minus right corner height");
    add("corner_tilt", "deg", false, std::atan2(cl.y() - cr.y(), cl.x() - cr.x()) * kDeg,
        "angle of the corner-to-corner line above the eye line (> 0: left corner higher)");
    const Vec2 dr = e.points[m::kCornerRight] - r.points[m::kCornerRight];
    const Vec2 dl = e.points[m::kCornerLeft] - r.points[m::kCornerLeft];
    add("corner_asymmetry", "ed", true, (dl - Vec2(-dr.x(), dr.y())).norm(),
        "|left corner motion - mirrored right corner motion|");
    add("corner_vertical_asymmetry", "ed", true, dl.y() - dr.y(),
        "left corner rise minus right corner rise");
  }
};

}  // namespace

MouthMeasures measure_mouth(const MouthShape& e, const MouthShape* n) {
  MouthMeasures out;
  out.has_reference = n != nullptr;
  out.mm_per_unit = e.mm_per_unit;
  if (n != nullptr && e.mm_per_unit > 0 && n->mm_per_unit > 0 &&
      std::abs(e.mm_per_unit - n->mm_per_unit) > 1e-9 * e.mm_per_unit)
    throw Error("measure_mouth: the neutral and the expression have different eye distances");
  const MouthShape& r = n ? *n : e;  // reference (changes are NaN without one)
  MeasureList list{out, n != nullptr};
  list.corner(e, r, "right", mouth::kCornerRight, -1);
  list.corner(e, r, "left", mouth::kCornerLeft, +1);
  list.size(e, r);
  list.opening(e, r);
  list.symmetry(e, r);
  return out;
}

}  // namespace sabiom

namespace sabiom {

Vec2 MouthCrop::to_pixel(const Vec2& n) const {
  return Vec2((n.x() - x0) * px_per_unit, (y0 - n.y()) * px_per_unit);
}

MouthCrop mouth_crop(const std::vector<MouthPoints>& shapes, double px_per_unit, double margin) {
  if (!(px_per_unit > 0)) throw Error("mouth_crop: the scale must be > 0");
  Vec2 lo(1e300, 1e300), hi(-1e300, -1e300);
  for (const MouthPoints& s : shapes) {
    for (const Vec2& p : s) {
      lo = lo.cwiseMin(p);
      hi = hi.cwiseMax(p);
    }
  }
  if (shapes.empty()) lo = hi = Vec2(0, -1);
  MouthCrop c;
  c.px_per_unit = px_per_unit;
  c.x0 = lo.x() - margin;
  c.y0 = hi.y() + margin;
  c.width = std::max(16, static_cast<int>(std::ceil((hi.x() - lo.x() + 2 * margin) * px_per_unit)));
  c.height =
      std::max(16, static_cast<int>(std::ceil((hi.y() - lo.y() + 2 * margin) * px_per_unit)));
  return c;
}

Image mouth_crop_image(const Image& image, const MouthShape& shape, const MouthCrop& crop) {
  return normalised_crop(image, shape.transform, crop.x0, crop.y0, crop.px_per_unit, crop.width,
                         crop.height);
}

Image render_frontal(const Tissue& tissue, const Eigen::VectorXd& x) {
  RenderOptions ro;
  ro.width = ro.height = kFrontalSize;
  ro.camera = frontal_camera(tissue);
  return render_view(tissue, x, nullptr, nullptr, nullptr, ro);
}

void draw_disc(Image& image, const Vec2& c, double radius, Rgba colour) {
  const int x0 = static_cast<int>(std::floor(c.x() - radius)),
            x1 = static_cast<int>(std::ceil(c.x() + radius));
  const int y0 = static_cast<int>(std::floor(c.y() - radius)),
            y1 = static_cast<int>(std::ceil(c.y() + radius));
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      if (!image.contains(x, y)) continue;
      if ((Vec2(x + 0.5, y + 0.5) - c).squaredNorm() <= radius * radius)
        fill_rect(image, x, y, 1, 1, colour);
    }
  }
}

void draw_line(Image& image, const Vec2& a, const Vec2& b, Rgba colour, int width) {
  const double len = (b - a).norm();
  const int steps = std::max(1, static_cast<int>(std::ceil(len * 2)));
  for (int i = 0; i <= steps; ++i) {
    const Vec2 p = a + (b - a) * (static_cast<double>(i) / steps);
    if (width <= 1) {
      const int x = static_cast<int>(std::floor(p.x())), y = static_cast<int>(std::floor(p.y()));
      if (image.contains(x, y)) image.at(x, y) = colour;
    } else {
      draw_disc(image, p, 0.5 * width, colour);
    }
  }
}

void draw_mouth(Image& image, const MouthPoints& points, const MouthCrop& crop, Rgba colour,
                int dot_radius) {
  auto px = [&](int i) { return crop.to_pixel(points[i]); };
  for (int i = 0; i < 12; ++i) draw_line(image, px(i), px((i + 1) % 12), colour, 2);
  for (int i = 12; i < 20; ++i) draw_line(image, px(i), px(i == 19 ? 12 : i + 1), colour, 1);
  for (int i = 0; i < kMouthPoints; ++i) draw_disc(image, px(i), dot_radius, colour);
}

}  // namespace sabiom
