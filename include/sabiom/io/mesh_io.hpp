// Reading and writing triangle meshes: OBJ, PLY (ASCII and binary little endian), glTF / GLB.
#pragma once

#include <map>
#include <sabiom/core/mesh.hpp>
#include <string>

namespace sabiom {

// Loads a triangle mesh (OBJ, PLY, glTF or GLB, chosen by extension, case-insensitive).
// Polygons are fan-triangulated. For glTF the first mesh's first triangle primitive is read,
// with its node transform applied when present. Coordinates are multiplied by `scale`
// (use 0.01 for centimetre files). Vertices are NOT welded: vertex i of the file is vertex i.
// Throws sabiom::Error naming the file and the problem (missing, truncated, corrupt, empty,
// index out of range, NaN or infinite coordinate).
[[nodiscard]] TriMesh load_mesh(const std::string& path, double scale = 1.0);

// Writes OBJ (with `vt` when uv is present, and with `normals` the area-weighted unit vertex
// normals as `vn`, for smooth shading) or PLY (binary little endian, or ASCII).
// Throws sabiom::Error if the file cannot be written.
void write_obj(const std::string& path, const TriMesh& mesh, const std::string& comment = "",
               bool normals = false);
void write_ply(const std::string& path, const TriMesh& mesh, bool binary = true,
               const std::string& comment = "");

// Landmark file: a JSON object mapping names to vertex indices, e.g. {"cheilion_right": 61}.
// Throws sabiom::Error naming the file, the key and the value when malformed or when an index is
// outside [0, num_vertices).
[[nodiscard]] std::map<std::string, int> load_landmarks(const std::string& path, int num_vertices);

}  // namespace sabiom
