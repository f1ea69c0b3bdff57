// The default face: MediaPipe's canonical face mesh, read out of the npm package
// @mediapipe/face_mesh (Apache-2.0), which the set-up script installs into a cache outside the
// source tree. Nothing is fetched at run time.
#pragma once

#include <array>
#include <cstdint>
#include <sabiom/core/mesh.hpp>
#include <span>
#include <string>

namespace sabiom::mediapipe {

inline constexpr const char* kPackage = "@mediapipe/face_mesh";
inline constexpr const char* kVersion = "0.4.1657299874";
// SHA-256 of the npm tarball, checked by scripts/setup.sh.
inline constexpr const char* kTarballSha256 =
    "c08a7e0742a326285da666cf81d77c8b6f3a181a2ee948cadaf166008e0d3bc7";
inline constexpr const char* kMetadataFile =
    "/third_party/mediapipe/modules/face_geometry/data/"
    "geometry_pipeline_metadata_landmarks.binarypb";

inline constexpr int kNumVertices = 468;
inline constexpr int kNumTriangles = 898;

// Lip contours, from the subject's right corner to the left corner.
inline constexpr std::array<int, 11> kOuterUpperLip = {61,  185, 40,  39,  37, 0,
                                                       267, 269, 270, 409, 291};
inline constexpr std::array<int, 11> kOuterLowerLip = {61,  146, 91,  181, 84, 17,
                                                       314, 405, 321, 375, 291};
inline constexpr std::array<int, 11> kInnerUpperLip = {78,  191, 80,  81,  82, 13,
                                                       312, 311, 310, 415, 308};
inline constexpr std::array<int, 11> kInnerLowerLip = {78,  95,  88,  178, 87, 14,
                                                       317, 402, 318, 324, 308};

// Named landmarks of the canonical face (see docs/MODEL.md).
struct NamedLandmark {
  const char* name;
  int index;
};
inline constexpr std::array<NamedLandmark, 23> kNamedLandmarks = {{
    {"cheilion_right", 61},   {"cheilion_left", 291},   {"labrale_superius", 0},
    {"labrale_inferius", 17}, {"stomion_upper", 13},    {"stomion_lower", 14},
    {"pronasale", 1},         {"subnasale", 2},         {"menton", 152},
    {"forehead", 10},         {"glabella", 9},          {"nasion", 168},
    {"pogonion", 175},        {"cheekbone_right", 123}, {"cheekbone_left", 352},
    {"eye_outer_right", 33},  {"eye_outer_left", 263},  {"eye_inner_right", 133},
    {"eye_inner_left", 362},  {"rhinion", 195},         {"mid_philtrum", 164},
    {"cheek_right", 187},     {"cheek_left", 411},
}};

// Where the installed package is looked for: $SABIOM_FACE_MESH_DIR if set, else
// ${XDG_CACHE_HOME:-$HOME/.cache}/sabiom/npm/node_modules/@mediapipe/face_mesh.
[[nodiscard]] std::string default_package_dir();

// Parses a GeometryPipelineMetadata message and returns its canonical mesh, in the file's units
// (centimetres). `what` names the source in error messages.
[[nodiscard]] TriMesh parse_geometry_metadata(std::span<const std::uint8_t> bytes,
                                              const std::string& what);

// Reads the canonical mesh out of the package's packed assets (byte range from the loader
// script), converted to metres. Throws sabiom::Error naming the file when the package is
// missing (with the command that installs it), truncated or corrupt.
[[nodiscard]] TriMesh load_canonical_mesh(const std::string& package_dir = default_package_dir());

}  // namespace sabiom::mediapipe
