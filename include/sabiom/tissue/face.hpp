// A face: the skin surface with its landmarks and the lip seam, and its subdivision. The faces
// themselves come from the readers (sabiom/io/face_io.hpp).
#pragma once

#include <cstdint>
#include <map>
#include <sabiom/core/mesh.hpp>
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
