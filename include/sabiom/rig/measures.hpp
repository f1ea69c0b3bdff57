// Figures of a pose against a reference (rest or neutral) pose, on the MediaPipe landmarks:
// mouth corners, width, lip protrusion and opening, left-right asymmetry.
#pragma once

#include <Eigen/Core>
#include <sabiom/tissue/tissue.hpp>
#include <vector>

namespace sabiom {

// Displacement of one skin landmark [mm]; `angle_deg` is the path angle above lateral in the
// frontal plane: atan2(dy, lateral dx), lateral being -x for the subject's right, +x for the left.
struct LandmarkMotion {
  int landmark = -1;
  Vec3 d_mm = Vec3::Zero();
  double norm_mm = 0;
  double angle_deg = 0;
};

struct ApexMeasures {
  LandmarkMotion corner_right;             // 61
  LandmarkMotion corner_left;              // 291
  double width_rest_mm = 0, width_mm = 0;  // 61-291
  double width_change_mm = 0, width_change_pct = 0;
  double upper_lip_dz_mm = 0, lower_lip_dz_mm = 0;            // protrusion of 0 and 17 (+z forward)
  double upper_lip_dy_mm = 0, lower_lip_dy_mm = 0;            // rise of 0 and 17
  double opening_mid_rest_mm = 0, opening_mid_change_mm = 0;  // 13-14
  double opening_left_rest_mm = 0, opening_left_change_mm = 0;     // 311-402
  double opening_right_rest_mm = 0, opening_right_change_mm = 0;   // 81-178
  double upper_lip_rise_left_mm = 0, upper_lip_rise_right_mm = 0;  // mean dy of 269, 270 / 39, 40
  // Left-right asymmetry: |d_left - mirror(d_right)| at the corners and |d_left| - |d_right|.
  double corner_asymmetry_mm = 0, corner_norm_difference_mm = 0;
  // The largest |d(v) - mirror(d(mirror v))| over all landmark vertices [mm].
  double max_asymmetry_mm = 0;
  int max_asymmetry_landmark = -1;
};

// Measures the skin pose `x` (3N, the state's positions) against `reference` (3N). Needs a face
// with MediaPipe topology (sabiom::Error otherwise).
[[nodiscard]] ApexMeasures measure_apex(const Tissue& tissue, const Eigen::VectorXd& reference,
                                        const Eigen::VectorXd& x);

// Displacement of skin vertex `v` [mm] between the poses, with the frontal-plane angle.
[[nodiscard]] LandmarkMotion landmark_motion(const Tissue& tissue, const Eigen::VectorXd& reference,
                                             const Eigen::VectorXd& x, int v);

}  // namespace sabiom
