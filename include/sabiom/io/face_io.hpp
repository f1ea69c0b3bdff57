// The faces SABiom reads: MediaPipe's canonical face (the default face) with the lips cut apart,
// and a user's surface from OBJ/PLY/glTF/GLB with its landmarks.
#pragma once

#include <sabiom/core/mesh.hpp>
#include <sabiom/tissue/face.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sabiom {

// The MediaPipe canonical face with the lips cut apart (see cut_lips).
[[nodiscard]] Face mediapipe_face(const TriMesh& canonical_mesh_m, const std::string& source);

// Loads the default face from the installed npm package (level 0).
[[nodiscard]] Face load_default_face();

// Loads a user face from OBJ/PLY/glTF/GLB. If it has MediaPipe topology (468 vertices, the
// canonical triangles) the lips are cut as for the default face and no landmark file is needed.
// Otherwise `landmarks_path` (JSON, names to vertex indices) is required for the landmarks
// that the rig and the tissue depth need. `scale` converts file units to metres.
[[nodiscard]] Face load_face(const std::string& path, const std::string& landmarks_path = "",
                             double scale = 1.0);

// Cuts the strip of triangles between the inner upper and lower lip contours along its middle:
// a seam of vertices halfway between the contours, duplicated (upper copy, lower copy). The
// corner vertices of the inner contour (78 and 308) stay shared. Returns the new triangle list
// and appends the seam copies to `positions` (and `uv`).
struct LipCut {
  std::vector<Tri> triangles;
  std::vector<std::pair<int, int>> seam_pairs;
  int removed_triangles = 0;
};
[[nodiscard]] LipCut cut_lips(std::vector<Vec3>& positions, std::vector<Vec2>& uv,
                              const std::vector<Tri>& triangles);

}  // namespace sabiom
