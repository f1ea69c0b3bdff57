// A face: the skin surface with its landmarks and the lip seam. The default face is MediaPipe's
// canonical mesh with the lips cut apart; users can bring their own surface.
#pragma once

#include <cstdint>
#include <map>
#include <sabiom/mesh.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sabiom {

// Which part of the lips a skin vertex belongs to.
enum class LipPart : std::int8_t { None = 0, Upper = 1, Lower = 2, Corner = 3 };

struct Face {
  TriMesh skin;  // metres; +x the subject's left, +y up, +z out of the face
  // Vertices [0, landmark_vertices) are the landmark vertices (the 468 MediaPipe landmarks for
  // the default face), in their original order. Further vertices are seam copies and
  // subdivision vertices.
  int landmark_vertices = 0;
  std::map<std::string, int> landmarks;  // named landmarks (vertex indices)
  // Lip seam: (upper-lip copy, lower-lip copy), coincident at rest.
  std::vector<std::pair<int, int>> seam_pairs;
  // Per vertex: red-lip part (vertices inside the outer lip contour), None elsewhere.
  std::vector<LipPart> lip;
  bool mediapipe_topology = false;
  int subdivision_level = 0;
  std::string source;  // where it came from, for messages
};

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

enum class SubdivisionScheme {
  Butterfly,  // interpolating: every existing vertex keeps its position (default)
  Loop,       // approximating (Loop 1987): smoother, existing vertices move
};

// Subdivides `levels` times (1-to-4 split). Existing vertex indices are kept (new vertices are
// appended), the open boundary and the lip seam use boundary rules, seam pairs, lip parts and
// landmarks are carried over.
[[nodiscard]] Face subdivide(const Face& face, int levels,
                             SubdivisionScheme scheme = SubdivisionScheme::Butterfly);

}  // namespace sabiom
