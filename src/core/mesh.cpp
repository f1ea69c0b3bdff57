#include <algorithm>
#include <cmath>
#include <map>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sstream>

namespace sabiom {

namespace {
std::string tri_str(const Tri& t) {
  std::ostringstream s;
  s << "(" << t[0] << ", " << t[1] << ", " << t[2] << ")";
  return s.str();
}

using DirectedEdges = std::map<std::pair<int, int>, int>;  // (a, b) -> its triangle

// The triangles checked (indices in range, no repeated vertex, no directed edge used twice); each
// vertex's triangles, each directed edge's triangle and each edge's triangle count.
void index_triangles(const std::vector<Tri>& triangles, int n, const std::string& what,
                     Topology& topo, DirectedEdges& directed, std::map<Edge, int>& edge_index) {
  for (int t = 0; t < static_cast<int>(triangles.size()); ++t) {
    const Tri& tri = triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= n) {
        throw file_error(what, "triangle " + std::to_string(t) + " " + tri_str(tri) +
                                   " has vertex index " + std::to_string(tri[k]) +
                                   " out of range [0, " + std::to_string(n) + ")");
      }
    }
    if (tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2]) {
      throw file_error(what, "triangle " + std::to_string(t) + " " + tri_str(tri) +
                                 " repeats a vertex (degenerate)");
    }
    for (int k = 0; k < 3; ++k) {
      const int a = tri[k];
      const int b = tri[(k + 1) % 3];
      topo.vertex_tris[a].push_back(t);
      auto [it, inserted] = directed.emplace(std::make_pair(a, b), t);
      if (!inserted) {
        throw file_error(what, "edge (" + std::to_string(a) + ", " + std::to_string(b) +
                                   ") is used in the same direction by triangles " +
                                   std::to_string(it->second) + " and " + std::to_string(t) +
                                   " (non-manifold or inconsistently oriented mesh)");
      }
      const Edge e = std::minmax(a, b);
      auto [eit, einserted] = edge_index.emplace(e, 0);
      ++eit->second;
      (void)einserted;
    }
  }
}

// The edges (at most two triangles each), their triangle counts and the vertex neighbours.
void collect_edges(const std::map<Edge, int>& edge_index, int n, const std::string& what,
                   Topology& topo) {
  topo.edges.reserve(edge_index.size());
  topo.edge_tri_count.reserve(edge_index.size());
  topo.neighbours.assign(n, {});
  for (const auto& [e, count] : edge_index) {
    if (count > 2) {
      throw file_error(what, "edge (" + std::to_string(e.first) + ", " + std::to_string(e.second) +
                                 ") is shared by " + std::to_string(count) +
                                 " triangles (non-manifold mesh)");
    }
    topo.edges.push_back(e);
    topo.edge_tri_count.push_back(count);
    topo.neighbours[e.first].push_back(e.second);
    topo.neighbours[e.second].push_back(e.first);
  }
  for (auto& nb : topo.neighbours) std::sort(nb.begin(), nb.end());
}

// Boundary: directed half-edges without a twin. Each boundary vertex of a manifold mesh has
// exactly one outgoing boundary half-edge.
void trace_boundary(const DirectedEdges& directed, int n, const std::string& what, Topology& topo) {
  topo.on_boundary.assign(n, false);
  std::vector<int> next(n, -1);
  for (const auto& [de, t] : directed) {
    (void)t;
    if (directed.count({de.second, de.first}) == 0) {
      if (next[de.first] != -1) {
        throw file_error(what, "vertex " + std::to_string(de.first) +
                                   " lies on the boundary twice (non-manifold bow-tie vertex)");
      }
      next[de.first] = de.second;
      topo.on_boundary[de.first] = true;
    }
  }
  std::vector<bool> visited(n, false);
  for (int v = 0; v < n; ++v) {
    if (next[v] == -1 || visited[v]) continue;
    std::vector<int> loop;
    int cur = v;
    while (!visited[cur]) {
      visited[cur] = true;
      loop.push_back(cur);
      cur = next[cur];
      if (cur == -1) throw file_error(what, "open boundary chain (non-manifold mesh)");
    }
    topo.boundary_loops.push_back(std::move(loop));
  }
}

// Interior vertices must have a single closed fan; boundary ones a single open fan. A vertex
// fan is a single fan iff #edges around == #tris (closed) or #tris + 1 (open).
void check_fans(int n, const std::string& what, const Topology& topo) {
  for (int v = 0; v < n; ++v) {
    const auto ntri = topo.vertex_tris[v].size();
    const auto nedge = topo.neighbours[v].size();
    if (ntri == 0) continue;  // isolated vertices are allowed (reported by callers if needed)
    const auto expected = topo.on_boundary[v] ? ntri + 1 : ntri;
    if (nedge != expected) {
      throw file_error(
          what, "vertex " + std::to_string(v) + " has a non-manifold neighbourhood (several fans)");
    }
  }
}

}  // namespace

Topology build_topology(const std::vector<Tri>& triangles, int num_vertices,
                        const std::string& what) {
  Topology topo;
  const int n = num_vertices;
  topo.vertex_tris.assign(n, {});
  std::map<Edge, int> edge_index;
  DirectedEdges directed;
  index_triangles(triangles, n, what, topo, directed, edge_index);
  collect_edges(edge_index, n, what, topo);
  trace_boundary(directed, n, what, topo);
  check_fans(n, what, topo);
  return topo;
}

void validate_geometry(const TriMesh& mesh, const std::string& what, double min_area) {
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    const Vec3& p = mesh.positions[i];
    if (!p.allFinite()) {
      std::ostringstream s;
      s << "vertex " << i << " has a non-finite coordinate (" << p.x() << ", " << p.y() << ", "
        << p.z() << ")";
      throw file_error(what, s.str());
    }
  }
  for (int t = 0; t < mesh.num_triangles(); ++t) {
    const Tri& tri = mesh.triangles[t];
    for (int k = 0; k < 3; ++k) {
      if (tri[k] < 0 || tri[k] >= mesh.num_vertices()) {
        throw file_error(what, "triangle " + std::to_string(t) + " has vertex index " +
                                   std::to_string(tri[k]) + " out of range");
      }
    }
    const double a =
        triangle_area(mesh.positions[tri[0]], mesh.positions[tri[1]], mesh.positions[tri[2]]);
    if (!(a > min_area)) {
      std::ostringstream s;
      s << "triangle " << t << " " << tri_str(tri) << " is degenerate (area " << a << " m^2)";
      throw file_error(what, s.str());
    }
  }
}

Vec3 triangle_normal(const Vec3& a, const Vec3& b, const Vec3& c) {
  return (b - a).cross(c - a).normalized();
}

double triangle_area(const Vec3& a, const Vec3& b, const Vec3& c) {
  return 0.5 * (b - a).cross(c - a).norm();
}

std::vector<Vec3> vertex_normals(const std::vector<Vec3>& positions,
                                 const std::vector<Tri>& triangles) {
  std::vector<Vec3> n(positions.size(), Vec3::Zero());
  for (const Tri& t : triangles) {
    const Vec3 c = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    for (int k = 0; k < 3; ++k) n[t[k]] += c;  // |c| = 2 area: area weighting
  }
  for (auto& v : n) {
    const double len = v.norm();
    if (len > 0) v /= len;
  }
  return n;
}

double mean_edge_length(const std::vector<Vec3>& positions, const std::vector<Edge>& edges) {
  if (edges.empty()) return 0.0;
  double sum = 0;
  for (const auto& [a, b] : edges) sum += (positions[a] - positions[b]).norm();
  return sum / static_cast<double>(edges.size());
}

}  // namespace sabiom
