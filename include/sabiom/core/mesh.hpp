// Triangle meshes and their topology (edges, neighbours, boundary loops, manifold checks).
// Geometry (positions) and topology (triangles) are kept apart so that the three tissue surfaces
// can share one topology.
#pragma once

#include <sabiom/core/types.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sabiom {

// A triangle mesh. Positions in metres; `uv` is empty or has one entry per vertex.
struct TriMesh {
  std::vector<Vec3> positions;
  std::vector<Tri> triangles;
  std::vector<Vec2> uv;

  [[nodiscard]] int num_vertices() const { return static_cast<int>(positions.size()); }
  [[nodiscard]] int num_triangles() const { return static_cast<int>(triangles.size()); }
};

// Undirected edge (a < b).
using Edge = std::pair<int, int>;

// Connectivity derived from a triangle list.
struct Topology {
  std::vector<Edge> edges;                       // sorted, unique
  std::vector<std::vector<int>> neighbours;      // per vertex, sorted vertex neighbours
  std::vector<std::vector<int>> vertex_tris;     // per vertex, incident triangles
  std::vector<int> edge_tri_count;               // per edge, how many triangles use it
  std::vector<std::vector<int>> boundary_loops;  // ordered vertex loops along boundary edges
  std::vector<bool> on_boundary;                 // per vertex
};

// Builds the topology. Throws sabiom::Error (naming `what`) if the mesh is not an oriented
// 2-manifold with boundary: an edge in more than two triangles, an edge used twice in the same
// direction, a vertex index out of range, a repeated vertex in a triangle, or a non-manifold
// (bow-tie) vertex.
[[nodiscard]] Topology build_topology(const std::vector<Tri>& triangles, int num_vertices,
                                      const std::string& what = "mesh");

// Checks positions are finite and triangles are not degenerate (area > min_area m^2).
// Throws sabiom::Error naming `what`, the vertex or triangle, and the value.
void validate_geometry(const TriMesh& mesh, const std::string& what = "mesh",
                       double min_area = 1e-14);

// Unit normal and area of a triangle.
[[nodiscard]] Vec3 triangle_normal(const Vec3& a, const Vec3& b, const Vec3& c);
[[nodiscard]] double triangle_area(const Vec3& a, const Vec3& b, const Vec3& c);

// Area-weighted vertex normals (unit length).
[[nodiscard]] std::vector<Vec3> vertex_normals(const std::vector<Vec3>& positions,
                                               const std::vector<Tri>& triangles);

// Mean edge length.
[[nodiscard]] double mean_edge_length(const std::vector<Vec3>& positions,
                                      const std::vector<Edge>& edges);

}  // namespace sabiom
