#include <cmath>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/rig.hpp>

namespace sabiom {

namespace {
Vec3 pos(const Eigen::VectorXd& x, int v) { return x.segment<3>(3 * v); }
double dist(const Eigen::VectorXd& x, int a, int b) { return (pos(x, a) - pos(x, b)).norm(); }
}  // namespace

LandmarkMotion landmark_motion(const Tissue& t, const Eigen::VectorXd& ref,
                               const Eigen::VectorXd& x, int v) {
  LandmarkMotion m;
  m.landmark = v;
  m.d_mm = (pos(x, v) - pos(ref, v)) * 1e3;
  m.norm_mm = m.d_mm.norm();
  const double lateral = t.rest[v].x() < 0 ? -m.d_mm.x() : m.d_mm.x();
  m.angle_deg = std::atan2(m.d_mm.y(), lateral) * 180.0 / std::numbers::pi;
  return m;
}

ApexMeasures measure_apex(const Tissue& t, const Eigen::VectorXd& ref, const Eigen::VectorXd& x) {
  if (!t.face.mediapipe_topology || t.face.landmark_vertices < 468)
    throw Error(t.face.source + ": the apex measures need a face with MediaPipe topology");
  if (ref.size() != 3 * t.num_nodes() || x.size() != 3 * t.num_nodes())
    throw Error("measure_apex: poses do not match the tissue");
  ApexMeasures a;
  a.corner_right = landmark_motion(t, ref, x, 61);
  a.corner_left = landmark_motion(t, ref, x, 291);
  a.width_rest_mm = dist(ref, 61, 291) * 1e3;
  a.width_mm = dist(x, 61, 291) * 1e3;
  a.width_change_mm = a.width_mm - a.width_rest_mm;
  a.width_change_pct = 100.0 * a.width_change_mm / a.width_rest_mm;
  const Vec3 d0 = (pos(x, 0) - pos(ref, 0)) * 1e3, d17 = (pos(x, 17) - pos(ref, 17)) * 1e3;
  a.upper_lip_dz_mm = d0.z();
  a.lower_lip_dz_mm = d17.z();
  a.upper_lip_dy_mm = d0.y();
  a.lower_lip_dy_mm = d17.y();
  auto opening = [&](int u, int l, double& rest, double& change) {
    rest = dist(ref, u, l) * 1e3;
    change = dist(x, u, l) * 1e3 - rest;
  };
  opening(13, 14, a.opening_mid_rest_mm, a.opening_mid_change_mm);
  opening(311, 402, a.opening_left_rest_mm, a.opening_left_change_mm);
  opening(81, 178, a.opening_right_rest_mm, a.opening_right_change_mm);
  auto rise = [&](int p, int q) {
    return 0.5e3 * ((pos(x, p) - pos(ref, p)).y() + (pos(x, q) - pos(ref, q)).y());
  };
  a.upper_lip_rise_left_mm = rise(269, 270);
  a.upper_lip_rise_right_mm = rise(39, 40);
  const Vec3 dr = a.corner_right.d_mm, dl = a.corner_left.d_mm;
  a.corner_asymmetry_mm = (dl - Vec3(-dr.x(), dr.y(), dr.z())).norm();
  a.corner_norm_difference_mm = a.corner_left.norm_mm - a.corner_right.norm_mm;
  for (int v = 0; v < t.face.landmark_vertices; ++v) {
    if (t.rest[v].x() <= 0) continue;  // each pair once, from the left
    const int w = mirror_vertex(t.face, v);
    const Vec3 dv = (pos(x, v) - pos(ref, v)) * 1e3, dw = (pos(x, w) - pos(ref, w)) * 1e3;
    const double asym = (dv - Vec3(-dw.x(), dw.y(), dw.z())).norm();
    if (asym > a.max_asymmetry_mm) {
      a.max_asymmetry_mm = asym;
      a.max_asymmetry_landmark = v;
    }
  }
  return a;
}

}  // namespace sabiom
