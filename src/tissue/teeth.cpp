#include <algorithm>
#include <cmath>
#include <sabiom/tissue/teeth.hpp>
#include <sabiom/tissue/tissue.hpp>

namespace sabiom {

namespace {

// An orthonormal basis from three points: e1 along a - c, e2 in the plane toward b.
Mat3 basis(const Vec3& c, const Vec3& a, const Vec3& b) {
  const Vec3 e1 = (a - c).normalized();
  const Vec3 e2 = ((b - c) - (b - c).dot(e1) * e1).normalized();
  Mat3 f;
  f << e1, e2, e1.cross(e2);
  return f;
}

// One tooth of a row, from the midline back: its width along the labial face, its crown height
// relative to the central incisor's, and its thickness at the edge relative to that at the neck.
struct ToothShape {
  double width_m;
  double height;
  double edge_thickness;
};
// Mean permanent crown dimensions (Wheeler's Dental Anatomy, 9th ed., tables of mesiodistal
// widths and cervico-incisal heights): central and lateral incisors, canine, two premolars.
constexpr std::array<ToothShape, 5> kUpperTeeth{{{8.5e-3, 1.0, 0.2},
                                                 {6.5e-3, 0.86, 0.22},
                                                 {7.5e-3, 0.95, 0.4},
                                                 {7.0e-3, 0.81, 0.8},
                                                 {6.5e-3, 0.74, 0.8}}};
constexpr std::array<ToothShape, 5> kLowerTeeth{{{5.0e-3, 1.0, 0.22},
                                                 {5.5e-3, 1.05, 0.22},
                                                 {7.0e-3, 1.2, 0.4},
                                                 {7.0e-3, 0.95, 0.8},
                                                 {7.0e-3, 0.9, 0.8}}};

const std::array<ToothShape, 5>& tooth_table(const TeethRow& row) {
  return row.upper ? kUpperTeeth : kLowerTeeth;
}

}  // namespace

double arch_length_m(bool upper) {
  double s = 0;
  for (const ToothShape& t : upper ? kUpperTeeth : kLowerTeeth) s += t.width_m;
  return s;
}

RowMotion row_motion(const TeethRow& row, const Eigen::VectorXd& x) {
  RowMotion m;
  if (!row.on_jaw()) return m;
  std::array<Vec3, 3> now;
  bool at_rest = true;
  for (int k = 0; k < 3; ++k) {
    now[k] = x.segment<3>(3 * row.frame_nodes[k]);
    if (now[k] != row.frame_rest[k]) at_rest = false;
  }
  // Exactly the rest pose with the jaw closed: the same bits as a row on the skull.
  if (at_rest) return m;
  m.rotation = basis(now[0], now[1], now[2]) *
               basis(row.frame_rest[0], row.frame_rest[1], row.frame_rest[2]).transpose();
  m.translation = now[0] - m.rotation * row.frame_rest[0];
  return m;
}

bool labial_height(const TeethRow& row, const RowMotion& motion, const Vec3& p, double& height_m,
                   Vec3& normal) {
  const Vec3 q = motion.rotation.transpose() * (p - motion.translation);
  const Vec3 c = row.arch_centre();
  const double dx = q.x() - c.x(), dz = q.z() - c.z();
  const double r = std::hypot(dx, dz);
  if (r < 1e-9) return false;
  if (std::abs(std::atan2(dx, dz)) > row.half_angle_rad) return false;
  height_m = r - row.arch_radius_m;
  normal = motion.rotation * Vec3(dx / r, 0, dz / r);
  return true;
}

std::vector<std::int8_t> teeth_contact_rows(const Tissue& tissue, const Teeth& teeth) {
  std::vector<std::int8_t> row(tissue.num_nodes(), -1);
  if (teeth.empty() || tissue.face.lip.size() != static_cast<std::size_t>(tissue.n)) return row;
  for (int v = 0; v < tissue.n; ++v) {
    const LipPart part = tissue.face.lip[v];
    if (part == LipPart::None) continue;
    // The corners rest where the upper row's arch passes them (they move with the upper lip).
    const int want = part == LipPart::Lower ? 1 : 0;
    if (want >= static_cast<int>(teeth.rows.size())) continue;
    for (Surface s : {Surface::Skin, Surface::Fascia, Surface::Bone}) {
      const int i = tissue.node(s, v);
      if (tissue.fixed[i]) continue;
      double h;
      Vec3 n;
      if (labial_height(teeth.rows[want], RowMotion{}, tissue.rest[i], h, n))
        row[i] = static_cast<std::int8_t>(want);
    }
  }
  return row;
}

TeethMesh row_mesh(const TeethRow& row, const RowMotion& motion) {
  TeethMesh mesh;
  const auto& table = tooth_table(row);
  double total = 0;
  for (const ToothShape& t : table) total += t.width_m;
  const double R = row.arch_radius_m;
  const double scale = row.half_angle_rad * R / total;  // the teeth fill the arch's extent
  const Vec3 c = row.arch_centre();
  const double y_edge = row.front_m.y(), dir = row.upper ? 1.0 : -1.0;
  const double gap = 0.35e-3;  // between neighbouring crowns [m]
  auto point = [&](double theta, double r, double y) {
    return Vec3(c.x() + r * std::sin(theta), y, c.z() + r * std::cos(theta));
  };
  // A quad with its triangles wound counter-clockwise seen from the side n points to.
  auto quad = [&](const Vec3& a, const Vec3& b, const Vec3& cc, const Vec3& d, const Vec3& n) {
    const int k = static_cast<int>(mesh.positions.size());
    for (const Vec3* p : {&a, &b, &cc, &d}) {
      mesh.positions.push_back(motion.rotation * *p + motion.translation);
      mesh.normals.push_back(motion.rotation * n);
    }
    if ((b - a).cross(cc - a).dot(n) >= 0) {
      mesh.triangles.push_back({k, k + 1, k + 2});
      mesh.triangles.push_back({k, k + 2, k + 3});
    } else {
      mesh.triangles.push_back({k, k + 2, k + 1});
      mesh.triangles.push_back({k, k + 3, k + 2});
    }
  };
  constexpr int kColumns = 4;  // facets across a crown's curved faces
  for (int side : {1, -1}) {
    double s0 = 0;
    for (const ToothShape& tooth : table) {
      const double w = tooth.width_m * scale;
      const double a0 = (s0 + 0.5 * gap) / R, a1 = (s0 + w - 0.5 * gap) / R;
      s0 += w;
      const double h = tooth.height * row.crown_height_m;
      const double neck = row.thickness_m, edge = tooth.edge_thickness * row.thickness_m;
      const double y0 = y_edge, y1 = y_edge + dir * h;
      // Corners at angle th: labial edge, labial neck, lingual neck, lingual edge.
      auto corner = [&](double th, int which) {
        const double t = side * th;
        switch (which) {
          case 0:
            return point(t, R, y0);
          case 1:
            return point(t, R, y1);
          case 2:
            return point(t, R - neck, y1);
          default:
            return point(t, R - edge, y0);
        }
      };
      for (int j = 0; j < kColumns; ++j) {
        const double t0 = a0 + (a1 - a0) * j / kColumns, t1 = a0 + (a1 - a0) * (j + 1) / kColumns;
        const double tm = side * 0.5 * (t0 + t1);
        const Vec3 radial(std::sin(tm), 0, std::cos(tm));
        // The lingual face leans toward the labial one at the edge.
        const Vec3 lingual = (-radial * h - Vec3(0, dir, 0) * (neck - edge)).normalized();
        const Vec3 along = Vec3(std::cos(tm), 0, -std::sin(tm)) * side;
        std::array<Vec3, 4> p0, p1;
        for (int q = 0; q < 4; ++q) {
          p0[q] = corner(t0, q);
          p1[q] = corner(t1, q);
        }
        quad(p0[0], p1[0], p1[1], p0[1], radial);                        // labial
        quad(p0[2], p1[2], p1[3], p0[3], lingual);                       // lingual
        quad(p0[3], p1[3], p1[0], p0[0], Vec3(0, -dir, 0));              // incisal edge
        quad(p0[1], p1[1], p1[2], p0[2], Vec3(0, dir, 0));               // neck
        if (j == 0) quad(p0[0], p0[1], p0[2], p0[3], -along);            // mesial side
        if (j == kColumns - 1) quad(p1[3], p1[2], p1[1], p1[0], along);  // distal side
      }
    }
  }
  return mesh;
}

}  // namespace sabiom
