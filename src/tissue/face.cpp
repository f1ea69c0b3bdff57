#include <algorithm>
#include <cassert>
#include <cmath>
#include <map>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/tissue/face.hpp>
#include <string>
#include <vector>

namespace sabiom {

// ---------------------------------------------------------------------------------------------
// Subdivision

namespace {

struct EdgeInfo {
  int a, b;
  int opp[2] = {-1, -1};  // vertex opposite the edge in each adjacent triangle
  int tri[2] = {-1, -1};
};

Face subdivide_once(const Face& in, SubdivisionScheme scheme) {
  const auto& P = in.skin.positions;
  const int n = in.skin.num_vertices();
  const Topology topo = build_topology(in.skin.triangles, n, in.source);
  std::map<Edge, int> edge_id;
  for (int e = 0; e < static_cast<int>(topo.edges.size()); ++e) edge_id[topo.edges[e]] = e;
  std::vector<EdgeInfo> info(topo.edges.size());
  for (int e = 0; e < static_cast<int>(topo.edges.size()); ++e) {
    info[e].a = topo.edges[e].first;
    info[e].b = topo.edges[e].second;
  }
  for (int t = 0; t < in.skin.num_triangles(); ++t) {
    const Tri& tri = in.skin.triangles[t];
    for (int k = 0; k < 3; ++k) {
      const int e = edge_id.at(std::minmax(tri[k], tri[(k + 1) % 3]));
      const int slot = info[e].tri[0] == -1 ? 0 : 1;
      info[e].tri[slot] = t;
      info[e].opp[slot] = tri[(k + 2) % 3];
    }
  }
  // Boundary neighbours along each loop (prev, next).
  std::vector<std::array<int, 2>> bnb(n, {-1, -1});
  for (const auto& loop : topo.boundary_loops) {
    const std::size_t L = loop.size();
    for (std::size_t i = 0; i < L; ++i) {
      bnb[loop[i]] = {loop[(i + L - 1) % L], loop[(i + 1) % L]};
    }
  }
  auto edge_boundary = [&](int e) { return info[e].tri[1] == -1; };
  // Vertex opposite to edge (x, y) across from triangle `t`, -1 if boundary.
  auto across = [&](int x, int y, int t) {
    const int e = edge_id.at(std::minmax(x, y));
    if (edge_boundary(e)) return -1;
    return info[e].tri[0] == t ? info[e].opp[1] : info[e].opp[0];
  };

  Face out;
  out.source = in.source;
  out.mediapipe_topology = in.mediapipe_topology;
  out.landmark_vertices = in.landmark_vertices;
  out.landmarks = in.landmarks;
  out.subdivision_level = in.subdivision_level + 1;
  const int ne = static_cast<int>(topo.edges.size());
  out.skin.positions.resize(n + ne);
  if (!in.skin.uv.empty()) out.skin.uv.resize(n + ne);

  // Old vertices.
  for (int v = 0; v < n; ++v) {
    if (scheme == SubdivisionScheme::Butterfly || topo.vertex_tris[v].empty()) {
      out.skin.positions[v] = P[v];
    } else if (topo.on_boundary[v]) {
      out.skin.positions[v] = 0.75 * P[v] + 0.125 * (P[bnb[v][0]] + P[bnb[v][1]]);
    } else {
      const auto& nb = topo.neighbours[v];
      const double k = static_cast<double>(nb.size());
      const double c = 0.375 + 0.25 * std::cos(2.0 * std::numbers::pi / k);
      const double beta = (0.625 - c * c) / k;
      Vec3 sum = Vec3::Zero();
      for (int w : nb) sum += P[w];
      out.skin.positions[v] = (1.0 - k * beta) * P[v] + beta * sum;
    }
    if (!in.skin.uv.empty()) out.skin.uv[v] = in.skin.uv[v];
  }
  // Edge vertices.
  for (int e = 0; e < ne; ++e) {
    const EdgeInfo& E = info[e];
    const int idx = n + e;
    Vec3 p;
    if (edge_boundary(e)) {
      // Boundary: orient (a, b) along the loop, then 4-point rule (Butterfly) or midpoint (Loop).
      int a = E.a, b = E.b;
      if (bnb[a][1] != b) std::swap(a, b);
      // The 4-point rule only where the boundary turns gently at both ends (not across the
      // cusps at the corners of the mouth slit).
      auto gentle = [&](int prev, int x, int y) { return (P[x] - P[prev]).dot(P[y] - P[x]) > 0; };
      if (scheme == SubdivisionScheme::Butterfly && bnb[a][0] != -1 && bnb[b][1] != -1 &&
          bnb[a][0] != b && bnb[b][1] != a && gentle(bnb[a][0], a, b) && gentle(a, b, bnb[b][1])) {
        p = 0.5625 * (P[a] + P[b]) - 0.0625 * (P[bnb[a][0]] + P[bnb[b][1]]);
      } else {
        p = 0.5 * (P[a] + P[b]);
      }
    } else {
      const int a = E.a, b = E.b, c = E.opp[0], d = E.opp[1];
      const Vec3 loop = 0.375 * (P[a] + P[b]) + 0.125 * (P[c] + P[d]);
      if (scheme == SubdivisionScheme::Butterfly) {
        const int w1 = across(a, c, E.tri[0]);
        const int w2 = across(b, c, E.tri[0]);
        const int w3 = across(a, d, E.tri[1]);
        const int w4 = across(b, d, E.tri[1]);
        if (w1 >= 0 && w2 >= 0 && w3 >= 0 && w4 >= 0) {
          p = 0.5 * (P[a] + P[b]) + 0.125 * (P[c] + P[d]) -
              0.0625 * ((P[w1] + P[w2]) + (P[w3] + P[w4]));
        } else {
          p = loop;
        }
      } else {
        p = loop;
      }
    }
    out.skin.positions[idx] = p;
    if (!in.skin.uv.empty()) out.skin.uv[idx] = 0.5 * (in.skin.uv[E.a] + in.skin.uv[E.b]);
  }
  // Triangles.
  out.skin.triangles.reserve(4 * in.skin.triangles.size());
  for (const Tri& t : in.skin.triangles) {
    const int ab = n + edge_id.at(std::minmax(t[0], t[1]));
    const int bc = n + edge_id.at(std::minmax(t[1], t[2]));
    const int ca = n + edge_id.at(std::minmax(t[2], t[0]));
    out.skin.triangles.push_back({t[0], ab, ca});
    out.skin.triangles.push_back({t[1], bc, ab});
    out.skin.triangles.push_back({t[2], ca, bc});
    out.skin.triangles.push_back({ab, bc, ca});
  }
  // Lip parts: a new vertex is inside the lip region iff both ends of its edge are.
  if (!in.lip.empty()) {
    out.lip.resize(n + ne, LipPart::None);
    for (int v = 0; v < n; ++v) out.lip[v] = in.lip[v];
    for (int e = 0; e < ne; ++e) {
      const LipPart pa = in.lip[info[e].a], pb = in.lip[info[e].b];
      LipPart q = LipPart::None;
      if (pa != LipPart::None && pb != LipPart::None) {
        if (pa == pb) {
          q = pa;
        } else if (pa == LipPart::Corner) {
          q = pb;
        } else if (pb == LipPart::Corner) {
          q = pa;
        } else {
          q = LipPart::Corner;
        }
      }
      out.lip[n + e] = q;
    }
  }
  // Seam pairs: old pairs stay; the midpoints of twin seam edges pair up.
  if (!in.seam_pairs.empty()) {
    std::vector<int> twin(n, -1);
    for (const auto& [u, l] : in.seam_pairs) {
      twin[u] = l;
      twin[l] = u;
    }
    out.seam_pairs = in.seam_pairs;
    for (int e = 0; e < ne; ++e) {
      if (!edge_boundary(e)) continue;
      const int a = info[e].a, b = info[e].b;
      const int ta = twin[a] >= 0 ? twin[a] : a;
      const int tb = twin[b] >= 0 ? twin[b] : b;
      if (twin[a] < 0 && twin[b] < 0) continue;  // not a seam edge
      const auto it = edge_id.find(std::minmax(ta, tb));
      if (it == edge_id.end() || it->second == e) continue;
      // Count each twin pair once: from the upper side (the side holding the first copy).
      bool a_upper = false;
      for (const auto& [u, l] : in.seam_pairs) {
        if (u == a || u == b) a_upper = true;
        (void)l;
      }
      if (a_upper) out.seam_pairs.emplace_back(n + e, n + it->second);
    }
  }
  return out;
}

}  // namespace

Face subdivide(const Face& face, int levels, SubdivisionScheme scheme) {
  if (levels < 0 || levels > 4) {
    throw Error("subdivision level " + std::to_string(levels) + " out of range [0, 4]");
  }
  Face f = face;
  for (int i = 0; i < levels; ++i) f = subdivide_once(f, scheme);
  return f;
}

}  // namespace sabiom
