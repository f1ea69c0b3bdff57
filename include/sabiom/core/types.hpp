// Basic numeric types used throughout SABiom. All quantities are SI (metres, kilograms, seconds,
// newtons) unless a name says otherwise (for example `_mm`).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <vector>

namespace sabiom {

using Vec3 = Eigen::Vector3d;
using Vec2 = Eigen::Vector2d;
using Mat3 = Eigen::Matrix3d;
using Tri = std::array<int, 3>;

}  // namespace sabiom
