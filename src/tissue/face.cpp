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

// One level of subdivision of a face: the edge adjacency of the input, then the new positions
// (old vertices, then one per edge), triangles, lip parts and seam pairs.
class Subdivision {
 public:
  Subdivision(const Face& in, SubdivisionScheme scheme)
      : in_(in),
        P_(in.skin.positions),
        scheme_(scheme),
        n_(in.skin.num_vertices()),
        topo_(build_topology(in.skin.triangles, n_, in.source)),
        ne_(static_cast<int>(topo_.edges.size())) {
    index_edges();
    boundary_neighbours();
  }

  Face run() const {
    Face out;
    out.source = in_.source;
    out.mediapipe_topology = in_.mediapipe_topology;
    out.landmark_vertices = in_.landmark_vertices;
    out.landmarks = in_.landmarks;
    out.subdivision_level = in_.subdivision_level + 1;
    out.skin.positions.resize(n_ + ne_);
    const bool uv = !in_.skin.uv.empty();
    if (uv) out.skin.uv.resize(n_ + ne_);
    for (int v = 0; v < n_; ++v) {
      out.skin.positions[v] = old_vertex(v);
      if (uv) out.skin.uv[v] = in_.skin.uv[v];
    }
    for (int e = 0; e < ne_; ++e) {
      out.skin.positions[n_ + e] = edge_vertex(e);
      if (uv) out.skin.uv[n_ + e] = 0.5 * (in_.skin.uv[info_[e].a] + in_.skin.uv[info_[e].b]);
    }
    out.skin.triangles = triangles();
    out.lip = lip_parts();
    out.seam_pairs = seam_pairs();
    return out;
  }

 private:
  struct EdgeInfo {
    int a, b;
    int opp[2] = {-1, -1};  // vertex opposite the edge in each adjacent triangle
    int tri[2] = {-1, -1};
  };

  void index_edges() {
    for (int e = 0; e < ne_; ++e) edge_id_[topo_.edges[e]] = e;
    info_.resize(ne_);
    for (int e = 0; e < ne_; ++e) {
      info_[e].a = topo_.edges[e].first;
      info_[e].b = topo_.edges[e].second;
    }
    for (int t = 0; t < in_.skin.num_triangles(); ++t) {
      const Tri& tri = in_.skin.triangles[t];
      for (int k = 0; k < 3; ++k) {
        const int e = edge_id_.at(std::minmax(tri[k], tri[(k + 1) % 3]));
        const int slot = info_[e].tri[0] == -1 ? 0 : 1;
        info_[e].tri[slot] = t;
        info_[e].opp[slot] = tri[(k + 2) % 3];
      }
    }
  }
  // Boundary neighbours along each loop (prev, next).
  void boundary_neighbours() {
    bnb_.assign(n_, {-1, -1});
    for (const auto& loop : topo_.boundary_loops) {
      const std::size_t L = loop.size();
      for (std::size_t i = 0; i < L; ++i) {
        bnb_[loop[i]] = {loop[(i + L - 1) % L], loop[(i + 1) % L]};
      }
    }
  }
  [[nodiscard]] bool edge_boundary(int e) const { return info_[e].tri[1] == -1; }
  // Vertex opposite to edge (x, y) across from triangle `t`, -1 if boundary.
  [[nodiscard]] int across(int x, int y, int t) const {
    const int e = edge_id_.at(std::minmax(x, y));
    if (edge_boundary(e)) return -1;
    return info_[e].tri[0] == t ? info_[e].opp[1] : info_[e].opp[0];
  }

  // An old vertex: in place (Butterfly interpolates), else Loop's boundary or interior rule.
  [[nodiscard]] Vec3 old_vertex(int v) const {
    if (scheme_ == SubdivisionScheme::Butterfly || topo_.vertex_tris[v].empty()) return P_[v];
    if (topo_.on_boundary[v]) return 0.75 * P_[v] + 0.125 * (P_[bnb_[v][0]] + P_[bnb_[v][1]]);
    const auto& nb = topo_.neighbours[v];
    const double k = static_cast<double>(nb.size());
    const double c = 0.375 + 0.25 * std::cos(2.0 * std::numbers::pi / k);
    const double beta = (0.625 - c * c) / k;
    Vec3 sum = Vec3::Zero();
    for (int w : nb) sum += P_[w];
    return (1.0 - k * beta) * P_[v] + beta * sum;
  }

  // The new vertex of edge e.
  [[nodiscard]] Vec3 edge_vertex(int e) const {
    const EdgeInfo& E = info_[e];
    if (edge_boundary(e)) return boundary_edge_vertex(E);
    const int a = E.a, b = E.b, c = E.opp[0], d = E.opp[1];
    const Vec3 loop = 0.375 * (P_[a] + P_[b]) + 0.125 * (P_[c] + P_[d]);
    if (scheme_ != SubdivisionScheme::Butterfly) return loop;
    const int w1 = across(a, c, E.tri[0]);
    const int w2 = across(b, c, E.tri[0]);
    const int w3 = across(a, d, E.tri[1]);
    const int w4 = across(b, d, E.tri[1]);
    if (w1 < 0 || w2 < 0 || w3 < 0 || w4 < 0) return loop;
    return 0.5 * (P_[a] + P_[b]) + 0.125 * (P_[c] + P_[d]) -
           0.0625 * ((P_[w1] + P_[w2]) + (P_[w3] + P_[w4]));
  }
  // Boundary: orient (a, b) along the loop, then the 4-point rule (Butterfly) or the midpoint
  // (Loop). The 4-point rule only where the boundary turns gently at both ends (not across the
  // cusps at the corners of the mouth slit).
  [[nodiscard]] Vec3 boundary_edge_vertex(const EdgeInfo& E) const {
    int a = E.a, b = E.b;
    if (bnb_[a][1] != b) std::swap(a, b);
    auto gentle = [&](int prev, int x, int y) { return (P_[x] - P_[prev]).dot(P_[y] - P_[x]) > 0; };
    if (scheme_ == SubdivisionScheme::Butterfly && bnb_[a][0] != -1 && bnb_[b][1] != -1 &&
        bnb_[a][0] != b && bnb_[b][1] != a && gentle(bnb_[a][0], a, b) &&
        gentle(a, b, bnb_[b][1])) {
      return 0.5625 * (P_[a] + P_[b]) - 0.0625 * (P_[bnb_[a][0]] + P_[bnb_[b][1]]);
    }
    return 0.5 * (P_[a] + P_[b]);
  }

  [[nodiscard]] std::vector<Tri> triangles() const {
    std::vector<Tri> out;
    out.reserve(4 * in_.skin.triangles.size());
    for (const Tri& t : in_.skin.triangles) {
      const int ab = n_ + edge_id_.at(std::minmax(t[0], t[1]));
      const int bc = n_ + edge_id_.at(std::minmax(t[1], t[2]));
      const int ca = n_ + edge_id_.at(std::minmax(t[2], t[0]));
      out.push_back({t[0], ab, ca});
      out.push_back({t[1], bc, ab});
      out.push_back({t[2], ca, bc});
      out.push_back({ab, bc, ca});
    }
    return out;
  }

  // Lip parts: a new vertex is inside the lip region iff both ends of its edge are.
  [[nodiscard]] std::vector<LipPart> lip_parts() const {
    if (in_.lip.empty()) return {};
    std::vector<LipPart> out(n_ + ne_, LipPart::None);
    for (int v = 0; v < n_; ++v) out[v] = in_.lip[v];
    for (int e = 0; e < ne_; ++e) {
      const LipPart pa = in_.lip[info_[e].a], pb = in_.lip[info_[e].b];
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
      out[n_ + e] = q;
    }
    return out;
  }

  // Seam pairs: old pairs stay; the midpoints of twin seam edges pair up, each twin pair counted
  // once, from the upper side (the side holding the first copy).
  [[nodiscard]] std::vector<std::pair<int, int>> seam_pairs() const {
    if (in_.seam_pairs.empty()) return {};
    std::vector<int> twin(n_, -1);
    for (const auto& [u, l] : in_.seam_pairs) {
      twin[u] = l;
      twin[l] = u;
    }
    std::vector<std::pair<int, int>> out = in_.seam_pairs;
    for (int e = 0; e < ne_; ++e) {
      if (!edge_boundary(e)) continue;
      const int a = info_[e].a, b = info_[e].b;
      const int ta = twin[a] >= 0 ? twin[a] : a;
      const int tb = twin[b] >= 0 ? twin[b] : b;
      if (twin[a] < 0 && twin[b] < 0) continue;  // not a seam edge
      const auto it = edge_id_.find(std::minmax(ta, tb));
      if (it == edge_id_.end() || it->second == e) continue;
      const bool a_upper = std::any_of(in_.seam_pairs.begin(), in_.seam_pairs.end(),
                                       [&](const auto& p) { return p.first == a || p.first == b; });
      if (a_upper) out.emplace_back(n_ + e, n_ + it->second);
    }
    return out;
  }

  const Face& in_;
  const std::vector<Vec3>& P_;  // (n) input positions [m]
  SubdivisionScheme scheme_;
  int n_;  // input vertices
  Topology topo_;
  int ne_;  // input edges: the new vertex n + e sits on edge e
  std::map<Edge, int> edge_id_;
  std::vector<EdgeInfo> info_;           // (ne)
  std::vector<std::array<int, 2>> bnb_;  // (n) boundary neighbours (prev, next), or -1
};

Face subdivide_once(const Face& in, SubdivisionScheme scheme) {
  return Subdivision(in, scheme).run();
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
