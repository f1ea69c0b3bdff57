#include <algorithm>
#include <cassert>
#include <cmath>
#include <deque>
#include <iomanip>
#include <limits>
#include <map>
#include <numbers>
#include <queue>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <set>
#include <sstream>
#include <string>

namespace sabiom {

namespace {

bool has_directed(const std::vector<Tri>& tris, int a, int b) {
  for (const Tri& t : tris) {
    for (int k = 0; k < 3; ++k) {
      if (t[k] == a && t[(k + 1) % 3] == b) return true;
    }
  }
  return false;
}

void flip(Tri& t) { std::swap(t[1], t[2]); }

// Floods over edges from `seeds`, never expanding out of a vertex in `walls` (walls are reached
// but not passed).
std::vector<bool> flood(const Topology& topo, const std::vector<int>& seeds,
                        const std::vector<bool>& walls) {
  std::vector<bool> seen(topo.neighbours.size(), false);
  std::deque<int> queue;
  for (int s : seeds) {
    seen[s] = true;
    queue.push_back(s);
  }
  while (!queue.empty()) {
    const int v = queue.front();
    queue.pop_front();
    if (walls[v]) continue;
    for (int w : topo.neighbours[v]) {
      if (!seen[w]) {
        seen[w] = true;
        queue.push_back(w);
      }
    }
  }
  return seen;
}

// Graph distance (edge lengths) from `seeds`, never expanding out of a vertex in `walls`.
std::vector<double> distances(const Topology& topo, const std::vector<Vec3>& P,
                              const std::vector<int>& seeds, const std::vector<bool>& walls,
                              const std::vector<bool>& allowed) {
  const std::size_t n = topo.neighbours.size();
  std::vector<double> d(n, std::numeric_limits<double>::infinity());
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (int s : seeds) {
    d[s] = 0;
    queue.emplace(0.0, s);
  }
  while (!queue.empty()) {
    const auto [dv, v] = queue.top();
    queue.pop();
    if (dv > d[v] || walls[v]) continue;
    for (int w : topo.neighbours[v]) {
      if (!allowed[w]) continue;
      const double nd = dv + (P[w] - P[v]).norm();
      if (nd < d[w]) {
        d[w] = nd;
        queue.emplace(nd, w);
      }
    }
  }
  return d;
}

// The red lip: the ring between the outer lip contour and the mouth opening. A vertex belongs
// to the upper or lower lip by which side of the seam is nearer along the surface.
std::vector<LipPart> mediapipe_lip_parts(const Topology& topo, const std::vector<Vec3>& P,
                                         const std::vector<std::pair<int, int>>& seam) {
  const std::size_t n = topo.neighbours.size();
  std::vector<bool> outer(n, false);
  for (int v : mediapipe::kOuterUpperLip) outer[v] = true;
  for (int v : mediapipe::kOuterLowerLip) outer[v] = true;
  std::vector<int> seeds;
  for (const auto& [u, l] : seam) seeds.push_back(u);
  const auto ring = flood(topo, seeds, outer);
  std::vector<bool> walls(n, false);
  walls[mediapipe::kInnerUpperLip.front()] = true;
  walls[mediapipe::kInnerUpperLip.back()] = true;
  std::vector<int> up_seeds, low_seeds;
  for (const auto& [u, l] : seam) {
    up_seeds.push_back(u);
    low_seeds.push_back(l);
  }
  const auto du = distances(topo, P, up_seeds, walls, ring);
  const auto dl = distances(topo, P, low_seeds, walls, ring);
  std::vector<LipPart> part(n, LipPart::None);
  for (std::size_t v = 0; v < n; ++v) {
    if (!ring[v]) continue;
    if (du[v] < dl[v]) {
      part[v] = LipPart::Upper;
    } else if (dl[v] < du[v]) {
      part[v] = LipPart::Lower;
    } else {
      part[v] = LipPart::Corner;
    }
  }
  part[mediapipe::kInnerUpperLip.front()] = LipPart::Corner;
  part[mediapipe::kInnerUpperLip.back()] = LipPart::Corner;
  part[mediapipe::kOuterUpperLip.front()] = LipPart::Corner;
  part[mediapipe::kOuterUpperLip.back()] = LipPart::Corner;
  return part;
}

using LipContour = std::array<int, 11>;

// The triangles that do not span the mouth (all three vertices on the inner contours, with
// vertices of both the upper and the lower one); the others are counted in `cut`.
std::vector<Tri> triangles_off_the_mouth(int num_vertices, const std::vector<Tri>& triangles,
                                         LipCut& cut) {
  using mediapipe::kInnerLowerLip;
  using mediapipe::kInnerUpperLip;
  std::vector<int> side(num_vertices, 0);  // 1 upper interior, 2 lower interior, 3 corner
  for (std::size_t k = 1; k + 1 < kInnerUpperLip.size(); ++k) side[kInnerUpperLip[k]] = 1;
  for (std::size_t k = 1; k + 1 < kInnerLowerLip.size(); ++k) side[kInnerLowerLip[k]] = 2;
  side[kInnerUpperLip.front()] = 3;
  side[kInnerUpperLip.back()] = 3;
  std::vector<Tri> kept;
  for (const Tri& t : triangles) {
    bool all_in = true, has_up = false, has_low = false;
    for (int v : t) {
      all_in = all_in && side[v] != 0;
      has_up = has_up || side[v] == 1;
      has_low = has_low || side[v] == 2;
    }
    if (all_in && has_up && has_low) {
      ++cut.removed_triangles;
    } else {
      kept.push_back(t);
    }
  }
  return kept;
}

// Two new vertices (upper, lower) between each pair of inner contour points, the corners
// shared: the seam `su` (upper) and `sl` (lower), in contour order.
void add_seam(std::vector<Vec3>& positions, std::vector<Vec2>& uv, std::vector<int>& su,
              std::vector<int>& sl, LipCut& cut) {
  using mediapipe::kInnerLowerLip;
  using mediapipe::kInnerUpperLip;
  const std::size_t m = kInnerUpperLip.size();  // 11 points, 9 interior
  su.assign(m, 0);
  sl.assign(m, 0);
  su[0] = sl[0] = kInnerUpperLip.front();
  su[m - 1] = sl[m - 1] = kInnerUpperLip.back();
  for (std::size_t k = 1; k + 1 < m; ++k) {
    const Vec3 mid = 0.5 * (positions[kInnerUpperLip[k]] + positions[kInnerLowerLip[k]]);
    su[k] = static_cast<int>(positions.size());
    positions.push_back(mid);
    sl[k] = static_cast<int>(positions.size());
    positions.push_back(mid);
    if (!uv.empty()) {
      const Vec2 muv = 0.5 * (uv[kInnerUpperLip[k]] + uv[kInnerLowerLip[k]]);
      uv.push_back(muv);
      uv.push_back(muv);
    }
    cut.seam_pairs.emplace_back(su[k], sl[k]);
  }
}

// The strip of triangles between a lip's inner contour and its side of the seam, oriented as
// the kept triangles.
std::vector<Tri> lip_strip(const LipContour& contour, const std::vector<int>& seam,
                           const std::vector<Tri>& kept) {
  const std::size_t m = contour.size();
  std::vector<Tri> tris;
  tris.push_back({contour[0], contour[1], seam[1]});
  for (std::size_t k = 1; k + 2 < m; ++k) {
    tris.push_back({contour[k], contour[k + 1], seam[k + 1]});
    tris.push_back({contour[k], seam[k + 1], seam[k]});
  }
  tris.push_back({contour[m - 2], contour[m - 1], seam[m - 2]});
  // The kept triangle on the other side of contour edge (c1, c2) must traverse it oppositely.
  if (has_directed(kept, contour[1], contour[2])) {
    for (Tri& t : tris) flip(t);
  }
  return tris;
}

// The inner corners (78, 308) are tucked into a 180-degree fold of the canonical mesh (their
// two lip-side triangles face opposite ways). Open the fold: move each corner halfway from its
// lip-side neighbour toward the first seam vertex, so that the corner is a smooth end of the
// slit that subdivision and the tissue offset can follow.
void open_corner_folds(std::vector<Vec3>& positions, const std::vector<Tri>& kept,
                       const std::vector<int>& su) {
  using mediapipe::kInnerLowerLip;
  using mediapipe::kInnerUpperLip;
  const std::size_t m = kInnerUpperLip.size();
  for (int end = 0; end < 2; ++end) {
    const int c = end == 0 ? kInnerUpperLip.front() : kInnerUpperLip.back();
    const int s1 = end == 0 ? su[1] : su[m - 2];
    const int cu = end == 0 ? kInnerUpperLip[1] : kInnerUpperLip[m - 2];
    const int cl = end == 0 ? kInnerLowerLip[1] : kInnerLowerLip[m - 2];
    Vec3 outside = Vec3::Zero();
    int count = 0;
    for (const Tri& t : kept) {
      const bool has_c = t[0] == c || t[1] == c || t[2] == c;
      if (!has_c) continue;
      for (int v : t) {
        if (v != c && v != cu && v != cl) {
          outside += positions[v];
          ++count;
        }
      }
    }
    if (count > 0) positions[c] = 0.5 * (outside / count + positions[s1]);
  }
}

}  // namespace

LipCut cut_lips(std::vector<Vec3>& positions, std::vector<Vec2>& uv,
                const std::vector<Tri>& triangles) {
  LipCut cut;
  const std::vector<Tri> kept =
      triangles_off_the_mouth(static_cast<int>(positions.size()), triangles, cut);
  std::vector<int> su, sl;
  add_seam(positions, uv, su, sl, cut);
  open_corner_folds(positions, kept, su);
  const auto up = lip_strip(mediapipe::kInnerUpperLip, su, kept);
  const auto low = lip_strip(mediapipe::kInnerLowerLip, sl, kept);
  cut.triangles = kept;
  cut.triangles.insert(cut.triangles.end(), up.begin(), up.end());
  cut.triangles.insert(cut.triangles.end(), low.begin(), low.end());
  return cut;
}

Face mediapipe_face(const TriMesh& canonical, const std::string& source) {
  if (canonical.num_vertices() != mediapipe::kNumVertices) {
    throw file_error(source, "expected " + std::to_string(mediapipe::kNumVertices) +
                                 " vertices for MediaPipe topology, found " +
                                 std::to_string(canonical.num_vertices()));
  }
  Face face;
  face.source = source;
  face.mediapipe_topology = true;
  face.landmark_vertices = mediapipe::kNumVertices;
  face.skin.positions = canonical.positions;
  face.skin.uv = canonical.uv;
  LipCut cut = cut_lips(face.skin.positions, face.skin.uv, canonical.triangles);
  if (cut.removed_triangles != 18) {
    throw file_error(source, "the lip strip between the inner lip contours has " +
                                 std::to_string(cut.removed_triangles) +
                                 " triangles, expected 18: not the MediaPipe canonical topology");
  }
  face.skin.triangles = std::move(cut.triangles);
  face.seam_pairs = std::move(cut.seam_pairs);
  const Topology topo = build_topology(face.skin.triangles, face.skin.num_vertices(), source);
  validate_geometry(face.skin, source);
  face.lip = mediapipe_lip_parts(topo, face.skin.positions, face.seam_pairs);
  for (const auto& lm : mediapipe::kNamedLandmarks) face.landmarks[lm.name] = lm.index;
  return face;
}

Face load_default_face() {
  const std::string dir = mediapipe::default_package_dir();
  return mediapipe_face(mediapipe::load_canonical_mesh(dir), dir + " (MediaPipe canonical face)");
}

namespace {
bool is_mediapipe_topology(const TriMesh& mesh) {
  if (mesh.num_vertices() != mediapipe::kNumVertices ||
      mesh.num_triangles() != mediapipe::kNumTriangles) {
    return false;
  }
  // The inner lip contours must be joined by edges as in the canonical mesh.
  std::set<Edge> edges;
  for (const Tri& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) edges.insert(std::minmax(t[k], t[(k + 1) % 3]));
  }
  for (std::size_t k = 0; k + 1 < mediapipe::kInnerUpperLip.size(); ++k) {
    if (!edges.count(std::minmax(mediapipe::kInnerUpperLip[k], mediapipe::kInnerUpperLip[k + 1])))
      return false;
    if (!edges.count(std::minmax(mediapipe::kInnerLowerLip[k], mediapipe::kInnerLowerLip[k + 1])))
      return false;
  }
  return true;
}
}  // namespace

namespace {

std::string metres(double v) {
  std::ostringstream s;
  s << std::setprecision(6) << v << " m";
  return s.str();
}

std::string scale_hint(double scale) {
  std::ostringstream s;
  s << " (after --scale " << std::setprecision(6) << scale
    << "; give the factor from the file's units to metres, e.g. 0.01 for centimetres, 0.001 for "
       "millimetres)";
  return s.str();
}

// A coordinate beyond this is not a face in metres (a unit mistake or a corrupt file): refused
// before any geometry is computed on it.
constexpr double kMaxFaceCoordinate_m = 10.0;
// A face's largest extent (bounding box): a wrong --scale is off by a factor of 10 or more.
constexpr double kMinFaceSize_m = 0.05;
constexpr double kMaxFaceSize_m = 1.0;

void check_face_coordinates(const TriMesh& mesh, const std::string& path, double scale) {
  for (std::size_t v = 0; v < mesh.positions.size(); ++v) {
    for (int k = 0; k < 3; ++k) {
      const double c = mesh.positions[v][k];
      if (std::abs(c) > kMaxFaceCoordinate_m) {
        throw file_error(path, "vertex " + std::to_string(v) + ": coordinate " + "xyz"[k] + " = " +
                                   metres(c) + " lies beyond +-" + metres(kMaxFaceCoordinate_m) +
                                   scale_hint(scale));
      }
    }
  }
}

void check_face_size(const TriMesh& mesh, const std::string& path, double scale) {
  Vec3 lo = mesh.positions[0], hi = mesh.positions[0];
  for (const Vec3& p : mesh.positions) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double size = (hi - lo).maxCoeff();
  if (size < kMinFaceSize_m || size > kMaxFaceSize_m) {
    throw file_error(path, "the face is " + metres(size) +
                               " across (its bounding box's largest side), not a face's " +
                               metres(kMinFaceSize_m) + " to " + metres(kMaxFaceSize_m) +
                               scale_hint(scale));
  }
}

}  // namespace

Face load_face(const std::string& path, const std::string& landmarks_path, double scale) {
  TriMesh mesh = load_mesh(path, scale);
  check_face_coordinates(mesh, path, scale);
  validate_geometry(mesh, path);
  (void)build_topology(mesh.triangles, mesh.num_vertices(), path);
  Face face;
  if (is_mediapipe_topology(mesh)) {
    check_face_size(mesh, path, scale);
    face = mediapipe_face(mesh, path);
    if (!landmarks_path.empty()) {
      for (const auto& [name, idx] : load_landmarks(landmarks_path, mediapipe::kNumVertices))
        face.landmarks[name] = idx;
    }
    return face;
  }
  if (landmarks_path.empty()) {
    throw file_error(path, "has " + std::to_string(mesh.num_vertices()) + " vertices and " +
                               std::to_string(mesh.num_triangles()) +
                               " triangles, not MediaPipe topology: give a landmark file "
                               "(--landmarks FILE, JSON names to vertex indices)");
  }
  check_face_size(mesh, path, scale);
  face.source = path;
  face.skin = std::move(mesh);
  face.landmark_vertices = face.skin.num_vertices();
  face.landmarks = load_landmarks(landmarks_path, face.skin.num_vertices());
  face.lip.assign(face.skin.num_vertices(), LipPart::None);
  return face;
}

}  // namespace sabiom
