// The teeth: two rigid rows, the upper on the skull and the lower on the mandible, as the inner
// lips' contact surface (docs/MODEL.md section 3, the teeth) and as geometry to draw.
//
// A row's labial face is a vertical circular cylinder in the face's frame (the dental arch seen
// from above: the incisors in front, curving back to the premolars), from the midline to
// `half_angle_rad` either side; the crowns rise from the incisal edge (upper row) or fall from it
// (lower row). The lips' nodes stay outside their own row's labial face: a one-sided contact like
// the skull's (4), with the cylinder's tangent plane at the node's nearest point.
#pragma once

#include <array>
#include <cstdint>
#include <sabiom/core/types.hpp>
#include <vector>

namespace sabiom {

struct Tissue;

struct TeethRow {
  bool upper = true;  // the crowns rise from the edge (upper) or fall from it (lower)
  // The labial face at the midline, at the incisal edge, at rest [m].
  Vec3 front_m = Vec3::Zero();
  double arch_radius_m = 25e-3;   // radius of the labial face, seen from above [m]
  double half_angle_rad = 1.4;    // the arch's extent either side of the midline [rad]
  double crown_height_m = 10e-3;  // of the central incisors; the others scale from it [m]
  double thickness_m = 7e-3;      // labial to lingual face at the crowns' neck [m]
  // Carried by the mandible: three held bone nodes of jaw weight 1 whose frame gives the row's
  // rotation, and their rest positions (all -1: the row is on the skull).
  std::array<int, 3> frame_nodes{-1, -1, -1};
  std::array<Vec3, 3> frame_rest{Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
  [[nodiscard]] bool on_jaw() const { return frame_nodes[0] >= 0; }
  // The arch's axis: the centre of the labial face's circle at the edge's height [m].
  [[nodiscard]] Vec3 arch_centre() const { return front_m - arch_radius_m * Vec3::UnitZ(); }
};

struct Teeth {
  std::vector<TeethRow> rows;  // 0: upper, 1: lower; empty: no teeth
  [[nodiscard]] bool empty() const { return rows.empty(); }
};

// A row's rigid motion at the positions x (3N): p = rotation p_rest + translation.
struct RowMotion {
  Mat3 rotation = Mat3::Identity();
  Vec3 translation = Vec3::Zero();
};
[[nodiscard]] RowMotion row_motion(const TeethRow& row, const Eigen::VectorXd& x);

// The signed height of p above the row's labial face (moved by `motion`) and the face's outward
// unit normal at its nearest point; false when p lies beyond the arch's ends or on its axis
// (no contact there).
[[nodiscard]] bool labial_height(const TeethRow& row, const RowMotion& motion, const Vec3& p,
                                 double& height_m, Vec3& normal);

// The length of a row's labial face from the midline to the distal side of the second premolar,
// for mean crown widths [m]: the arch's extent is this over its radius.
[[nodiscard]] double arch_length_m(bool upper);

// Per node (3n): the row its lip rests on (0: upper, for the upper lip and the corners; 1: lower,
// for the lower lip), or -1: the free nodes of the red lip within the arch's extent at rest.
[[nodiscard]] std::vector<std::int8_t> teeth_contact_rows(const Tissue& tissue, const Teeth& teeth);

// The row's crowns as a closed triangle mesh (flat-shaded: each face its own vertices), one
// block per tooth from the central incisor to the second premolar, moved by `motion`.
struct TeethMesh {
  std::vector<Vec3> positions;  // [m]
  std::vector<Vec3> normals;    // per vertex
  std::vector<Tri> triangles;   // counter-clockwise seen from outside
};
[[nodiscard]] TeethMesh row_mesh(const TeethRow& row, const RowMotion& motion);

}  // namespace sabiom
