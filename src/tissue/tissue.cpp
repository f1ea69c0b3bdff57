#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <map>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <sstream>
#include <unordered_map>

namespace sabiom {

const char* to_string(SpringKind kind) {
  switch (kind) {
    case SpringKind::SkinEdge:
      return "skin_edge";
    case SpringKind::FasciaEdge:
      return "fascia_edge";
    case SpringKind::BoneEdge:
      return "bone_edge";
    case SpringKind::FatVertical:
      return "fat_vertical";
    case SpringKind::FatDiagonal:
      return "fat_diagonal";
    case SpringKind::MuscleVertical:
      return "muscle_vertical";
    case SpringKind::MuscleDiagonal:
      return "muscle_diagonal";
    case SpringKind::Count:
      break;
  }
  return "?";
}

std::vector<DepthTarget> default_depth_targets() {
  // docs/MODEL.md section 2: Rhine 1983, FSI 2018. Midpoints of the published ranges.
  return {
      {"forehead", 4.25e-3},       {"glabella", 4.25e-3},       {"nasion", 6.5e-3},
      {"rhinion", 2.75e-3},        {"subnasale", 15.6e-3},      {"mid_philtrum", 11e-3},
      {"labrale_superius", 11e-3}, {"labrale_inferius", 12e-3}, {"pogonion", 12e-3},
      {"cheek_right", 17.5e-3},    {"cheek_left", 17.5e-3},     {"cheekbone_right", 7e-3},
      {"cheekbone_left", 7e-3},
  };
}

std::vector<RetainingLigament> default_retaining_ligaments() {
  // Right-side landmarks of the MediaPipe face, mirrored for the left.
  return {
      {"zygomatic", {"123", "147"}, 8e-3, true},  // lower border of the zygoma's body
      {"masseteric_upper", {"213"}, 8e-3, true},  // anterior border of the masseter
      {"masseteric_lower", {"138"}, 8e-3, true},
      {"mandibular", {"170"}, 8e-3, true},             // anterior third of the mandible
      {"orbital", {"117", "118", "119"}, 8e-3, true},  // the lower orbital rim
  };
}

double tet_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d) {
  return (b - a).cross(c - a).dot(d - a) / 6.0;
}

TriMesh Tissue::surface(Surface s, const std::vector<Vec3>* positions) const {
  const std::vector<Vec3>& P = positions ? *positions : rest;
  TriMesh m;
  m.positions.assign(P.begin() + node(s, 0), P.begin() + node(s, 0) + n);
  m.triangles = triangles;
  m.uv = face.skin.uv;
  return m;
}

namespace {

void check_option(bool ok, const std::string& field, double value, const std::string& why) {
  if (!ok) {
    std::ostringstream s;
    s << "tissue option " << field << " = " << value << ": " << why;
    throw Error(s.str());
  }
}

// A uniform hash grid over points, for radius queries.
struct Grid {
  double cell;
  std::unordered_map<long long, std::vector<int>> cells;
  static long long key(int x, int y, int z) {
    return (static_cast<long long>(x) * 73856093) ^ (static_cast<long long>(y) * 19349663) ^
           (static_cast<long long>(z) * 83492791);
  }
  Grid(const std::vector<Vec3>& P, double c) : cell(c) {
    for (int i = 0; i < static_cast<int>(P.size()); ++i) {
      cells[key(cx(P[i].x()), cx(P[i].y()), cx(P[i].z()))].push_back(i);
    }
  }
  // Cell index, clamped to +-2^30 so that neither the cast nor the neighbours' +-1 overflow (and
  // NaN maps to a cell too): far points share the end cells, radius tests still use distances.
  [[nodiscard]] int cx(double v) const {
    constexpr double kLimit = 1 << 30;
    const double c = std::floor(v / cell);
    if (!(c > -kLimit)) return -(1 << 30);
    if (c > kLimit) return 1 << 30;
    return static_cast<int>(c);
  }
  template <class F>
  void near(const Vec3& p, F&& f) const {
    const int x = cx(p.x()), y = cx(p.y()), z = cx(p.z());
    for (int i = x - 1; i <= x + 1; ++i)
      for (int j = y - 1; j <= y + 1; ++j)
        for (int k = z - 1; k <= z + 1; ++k) {
          auto it = cells.find(key(i, j, k));
          if (it == cells.end()) continue;
          for (int q : it->second) f(q);
        }
  }
};

std::vector<Vec3> smoothed_normals(const std::vector<Vec3>& P, const std::vector<Tri>& T,
                                   double sigma) {
  // Area-weighted vertex normal vectors (length = 3 x vertex area) smoothed by a Gaussian of
  // radius sigma in space, so that the result does not depend on the mesh resolution.
  std::vector<Vec3> an(P.size(), Vec3::Zero());
  for (const Tri& t : T) {
    const Vec3 c = 0.5 * (P[t[1]] - P[t[0]]).cross(P[t[2]] - P[t[0]]);
    for (int k = 0; k < 3; ++k) an[t[k]] += c;
  }
  const double r = 3 * sigma;
  Grid grid(P, r);
  std::vector<Vec3> out(P.size());
  for (int i = 0; i < static_cast<int>(P.size()); ++i) {
    Vec3 sum = Vec3::Zero();
    grid.near(P[i], [&](int j) {
      const double d2 = (P[j] - P[i]).squaredNorm();
      if (d2 < r * r) sum += std::exp(-d2 / (2 * sigma * sigma)) * an[j];
    });
    out[i] = sum.normalized();
  }
  return out;
}

// Orientation sign of the offset triangle relative to the skin triangle, and its area ratio.
bool triangle_folds(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& a2, const Vec3& b2,
                    const Vec3& c2) {
  const Vec3 n1 = (b - a).cross(c - a);
  const Vec3 n2 = (b2 - a2).cross(c2 - a2);
  return n1.dot(n2) < 0.1 * n1.squaredNorm();
}

// The three tetrahedra of the prism over `tri` (top positions T, bottom positions B, indexed by
// vertex), split by global vertex order so that neighbours split shared quads alike: sort
// (a < b < c), tets (a b c a') (b c a' b') (c a' b' c'), with a = 0..2 and a' = 3..5 as local
// prism corners, then oriented so that a non-folded prism has three positive tets.
std::array<std::array<int, 4>, 3> prism_split(const Tri& tri) {
  std::array<int, 3> s = {0, 1, 2};
  std::sort(s.begin(), s.end(), [&](int x, int y) { return tri[x] < tri[y]; });
  std::array<std::array<int, 4>, 3> tets = {{{s[0], s[1], s[2], s[0] + 3},
                                             {s[1], s[2], s[0] + 3, s[1] + 3},
                                             {s[2], s[0] + 3, s[1] + 3, s[2] + 3}}};
  // With the top wound like the skin (normal away from the bone) the tet (a b c a') is
  // negative; the sort's parity tells whether (A B C) keeps that winding.
  const bool even =
      (s[0] == 0 && s[1] == 1) || (s[0] == 1 && s[1] == 2) || (s[0] == 2 && s[1] == 0);
  if (even) {
    for (auto& tet : tets) std::swap(tet[0], tet[1]);
  }
  return tets;
}

double min_tet_volume(const std::array<Vec3, 6>& corners, const Tri& tri) {
  double m = std::numeric_limits<double>::infinity();
  for (const auto& tet : prism_split(tri)) {
    m = std::min(m, tet_volume(corners[tet[0]], corners[tet[1]], corners[tet[2]], corners[tet[3]]));
  }
  return m;
}

// Per vertex, the direction most normal to all incident triangles (maximises the smallest
// cosine), found by pushing from the vertex normal toward the worst triangle.
std::vector<Vec3> most_normal_directions(const std::vector<Vec3>& S, const std::vector<Tri>& T,
                                         const Topology& topo, const std::vector<Vec3>& Nv,
                                         std::vector<double>& best_cos) {
  const int n = static_cast<int>(S.size());
  std::vector<Vec3> tri_n(T.size());
  for (std::size_t t = 0; t < T.size(); ++t)
    tri_n[t] = triangle_normal(S[T[t][0]], S[T[t][1]], S[T[t][2]]);
  std::vector<Vec3> Nb(n);
  best_cos.assign(n, 1.0);
  for (int i = 0; i < n; ++i) {
    Vec3 d = Nv[i];
    auto worst = [&](const Vec3& v, int& which) {
      double m = 2;
      for (int t : topo.vertex_tris[i]) {
        const double c = v.dot(tri_n[t]);
        if (c < m) {
          m = c;
          which = t;
        }
      }
      return m;
    };
    for (int it = 0; it < 40; ++it) {
      int w = -1;
      const double m = worst(d, w);
      if (w < 0 || m > 0.5) break;
      d = (d + 0.2 * tri_n[w]).normalized();
    }
    int dummy = -1;
    Nb[i] = d;
    best_cos[i] = worst(d, dummy);
  }
  return Nb;
}

// Per skin vertex, the largest raised-cosine weight of the ligaments whose landmarks the face has
// (a ligament with an unknown landmark is skipped, as depth targets are).
std::vector<double> ligament_weights(const Face& face, const std::vector<Vec3>& S,
                                     const std::vector<RetainingLigament>& ligaments) {
  const int n = static_cast<int>(S.size());
  std::vector<double> w(n, 0.0);
  for (const auto& l : ligaments) {
    Vec3 c = Vec3::Zero();
    int found = 0;
    for (const std::string& name : l.landmarks) {
      int v = -1;
      if (auto it = face.landmarks.find(name); it != face.landmarks.end()) {
        v = it->second;
      } else if (!name.empty() && name.find_first_not_of("0123456789") == std::string::npos &&
                 name.size() < 9) {
        v = std::stoi(name);
        if (v >= face.landmark_vertices) v = -1;
      }
      if (v < 0) break;
      c += S[v];
      ++found;
    }
    if (found == 0 || found != static_cast<int>(l.landmarks.size())) continue;
    c /= found;
    std::vector<Vec3> centres{c};
    if (l.mirrored) centres.emplace_back(-c.x(), c.y(), c.z());
    for (const Vec3& cc : centres) {
      for (int i = 0; i < n; ++i) {
        const double r = (S[i] - cc).norm() / l.radius_m;
        if (r < 1) w[i] = std::max(w[i], 0.5 * (1 + std::cos(std::numbers::pi * r)));
      }
    }
  }
  return w;
}

}  // namespace

Tissue build_tissue(const Face& face, const TissueOptions& o) {
  check_option(o.fat_fraction > 0 && o.fat_fraction < 1, "fat_fraction", o.fat_fraction,
               "must lie in (0, 1)");
  check_option(o.skin_young_modulus_pa >= 0 && std::isfinite(o.skin_young_modulus_pa),
               "skin_young_modulus_pa", o.skin_young_modulus_pa, "must be >= 0");
  check_option(o.fat_young_modulus_pa > 0 && std::isfinite(o.fat_young_modulus_pa),
               "fat_young_modulus_pa", o.fat_young_modulus_pa, "must be > 0");
  check_option(o.muscle_young_modulus_pa > 0 && std::isfinite(o.muscle_young_modulus_pa),
               "muscle_young_modulus_pa", o.muscle_young_modulus_pa, "must be > 0");
  check_option(o.density_kg_m3 > 0 && std::isfinite(o.density_kg_m3), "density_kg_m3",
               o.density_kg_m3, "must be > 0");
  check_option(o.normal_smoothing_radius_m > 0, "normal_smoothing_radius_m",
               o.normal_smoothing_radius_m, "must be > 0");
  check_option(o.edge_share > 0 && o.vertical_share > 0 && o.diagonal_share >= 0 &&
                   std::abs(o.edge_share + o.vertical_share + o.diagonal_share - 1) < 1e-9,
               "edge_share", o.edge_share,
               "edge_share, vertical_share, diagonal_share must be positive and sum to 1");
  check_option(o.subdivision_level >= 0 && o.subdivision_level <= 4, "subdivision_level",
               o.subdivision_level, "must lie in [0, 4]");
  check_option(o.skin_thickness_m >= 0 && std::isfinite(o.skin_thickness_m), "skin_thickness_m",
               o.skin_thickness_m, "must be >= 0");
  check_option(o.min_depth_m > 0 && o.min_depth_m < 0.05, "min_depth_m", o.min_depth_m,
               "must lie in (0, 0.05) m");
  check_option(o.default_depth_m > 0 && o.default_depth_m < 0.05, "default_depth_m",
               o.default_depth_m, "must lie in (0, 0.05) m");
  check_option(o.max_depth_curvature > 0 && std::isfinite(o.max_depth_curvature),
               "max_depth_curvature", o.max_depth_curvature, "must be > 0");
  check_option(o.depth_interpolation_power > 0 && std::isfinite(o.depth_interpolation_power),
               "depth_interpolation_power", o.depth_interpolation_power, "must be > 0");
  check_option(std::isfinite(o.sliding_plane_young_modulus_pa), "sliding_plane_young_modulus_pa",
               o.sliding_plane_young_modulus_pa, "must be finite");
  for (const auto& l : o.ligaments) {
    check_option(l.radius_m > 0 && l.radius_m < 0.05, "ligaments." + l.name + ".radius_m",
                 l.radius_m, "must lie in (0, 0.05) m");
  }
  for (const auto& t : o.depth_targets) {
    check_option(t.depth_m > 0 && t.depth_m < 0.05, "depth_targets." + t.landmark, t.depth_m,
                 "must lie in (0, 0.05) m");
  }

  Tissue tissue;
  tissue.face = face;
  tissue.options = o;
  int n = face.skin.num_vertices();
  tissue.n = n;
  tissue.triangles = face.skin.triangles;
  tissue.topology = build_topology(tissue.triangles, n, face.source);
  std::vector<Vec3> S = face.skin.positions;

  // --- Tissue depth: inverse-distance interpolation of the landmark targets.
  std::vector<std::pair<Vec3, double>> targets;
  for (const auto& t : o.depth_targets) {
    auto it = face.landmarks.find(t.landmark);
    if (it != face.landmarks.end()) targets.emplace_back(S[it->second], t.depth_m);
  }
  std::vector<double> depth(n, o.default_depth_m);
  if (!targets.empty()) {
    for (int i = 0; i < n; ++i) {
      double wsum = 0, dsum = 0;
      bool exact = false;
      for (const auto& [p, d] : targets) {
        const double r = (S[i] - p).norm();
        if (r < 1e-9) {
          depth[i] = d;
          exact = true;
          break;
        }
        const double w = std::pow(r, -o.depth_interpolation_power);
        wsum += w;
        dsum += w * d;
      }
      if (!exact) depth[i] = dsum / wsum;
    }
  }

  // --- Offset directions: the smoothed normal, bent toward the local vertex normal where the
  // surface turns away from it (the lips' under- and upper sides), so that every prism keeps a
  // positive height over its skin triangle.
  const std::vector<Vec3> Ns = smoothed_normals(S, tissue.triangles, o.normal_smoothing_radius_m);
  const std::vector<Vec3> Nv = vertex_normals(S, tissue.triangles);
  std::vector<Vec3> tri_n(tissue.triangles.size());
  for (std::size_t t = 0; t < tissue.triangles.size(); ++t) {
    const Tri& tri = tissue.triangles[t];
    tri_n[t] = triangle_normal(S[tri[0]], S[tri[1]], S[tri[2]]);
  }
  std::vector<double> best_cos;
  const std::vector<Vec3> Nb =
      most_normal_directions(S, tissue.triangles, tissue.topology, Nv, best_cos);
  constexpr double kMinCos = 0.3;
  std::vector<double> blend(n, 0.0);
  auto direction = [&](int i, double w) {
    return Vec3(((1 - w) * Ns[i] + w * Nb[i]).normalized());
  };
  for (int i = 0; i < n; ++i) {
    const double target = std::min(kMinCos, 0.7 * best_cos[i]);
    for (int step = 0; step <= 20; ++step) {
      const double w = 0.05 * step;
      const Vec3 d = direction(i, w);
      bool ok = true;
      for (int t : tissue.topology.vertex_tris[i]) ok = ok && d.dot(tri_n[t]) >= target;
      blend[i] = w;
      if (ok) break;
    }
  }
  for (int iter = 0; iter < 4; ++iter) {  // widen the bent zone smoothly
    std::vector<double> next = blend;
    for (int i = 0; i < n; ++i) {
      double sum = blend[i];
      for (int j : tissue.topology.neighbours[i]) sum += blend[j];
      next[i] =
          std::max(blend[i], sum / static_cast<double>(tissue.topology.neighbours[i].size() + 1));
    }
    blend = next;
  }
  std::vector<Vec3> N(n);
  for (int i = 0; i < n; ++i) N[i] = direction(i, blend[i]);

  // --- Curvature limit: the offset x - d n(x) folds where d exceeds 1 / |dn/dx|.
  std::vector<bool> limited(n, false);
  for (int i = 0; i < n; ++i) {
    double kappa = 0;
    for (int j : tissue.topology.neighbours[i]) {
      kappa = std::max(kappa, (N[j] - N[i]).norm() / (S[j] - S[i]).norm());
    }
    if (kappa > 0 && depth[i] > o.max_depth_curvature / kappa) {
      depth[i] = std::max(o.min_depth_m, o.max_depth_curvature / kappa);
      limited[i] = true;
    }
  }
  // --- Fold check: reduce the depth where an offset triangle would flip or a prism's
  // tetrahedra would lose their orientation.
  auto offset = [&](double frac, int i) { return Vec3(S[i] - frac * depth[i] * N[i]); };
  for (int iter = 0; iter < 100; ++iter) {
    std::vector<bool> bad(n, false);
    bool any = false;
    for (const Tri& t : tissue.triangles) {
      bool fold = false;
      for (double frac : {o.fat_fraction, 1.0}) {
        const Vec3 a = offset(frac, t[0]), b = offset(frac, t[1]), c = offset(frac, t[2]);
        fold = fold || triangle_folds(S[t[0]], S[t[1]], S[t[2]], a, b, c);
        // prism height over the skin triangle, at each corner
        const Vec3 nt = (S[t[1]] - S[t[0]]).cross(S[t[2]] - S[t[0]]).normalized();
        for (int k = 0; k < 3; ++k) {
          const Vec3 top = S[t[k]];
          const Vec3 bot = offset(frac, t[k]);
          fold = fold || (top - bot).dot(nt) < 0.05 * frac * depth[t[k]];
        }
      }
      // Both layers' tetrahedra must be positive.
      const double f = o.fat_fraction;
      const std::array<Vec3, 6> fat_c = {S[t[0]],         S[t[1]],         S[t[2]],
                                         offset(f, t[0]), offset(f, t[1]), offset(f, t[2])};
      const std::array<Vec3, 6> mus_c = {offset(f, t[0]), offset(f, t[1]), offset(f, t[2]),
                                         offset(1, t[0]), offset(1, t[1]), offset(1, t[2])};
      fold = fold || !(min_tet_volume(fat_c, t) > 0) || !(min_tet_volume(mus_c, t) > 0);
      if (fold) {
        for (int v : t) bad[v] = true;
        any = true;
      }
    }
    if (!any) break;
    if (iter == 99) {
      std::string where;
      for (int i = 0; i < n && where.size() < 80; ++i)
        if (bad[i]) where += " " + std::to_string(i);
      throw file_error(face.source,
                       "cannot build fold-free tissue surfaces (the face is too "
                       "sharply curved for its tissue depth) near vertices" +
                           where);
    }
    for (int i = 0; i < n; ++i) {
      if (bad[i]) {
        depth[i] = std::max(0.5 * o.min_depth_m, 0.85 * depth[i]);
        limited[i] = true;
        // Bend the direction further toward the most normal one.
        blend[i] = std::min(1.0, blend[i] + 0.1);
        N[i] = direction(i, blend[i]);
      }
    }
  }
  for (int i = 0; i < n; ++i)
    if (limited[i]) tissue.depth_limited.push_back(i);

  // --- Subdivide the three surfaces together: the fascia and bone of a finer level are the
  // subdivided coarse ones, so that every level has the same tissue (and the same depth at
  // the landmark vertices, which the interpolating scheme keeps in place).
  const double fat = o.fat_fraction;
  std::vector<Vec3> F(n), B(n);
  for (int i = 0; i < n; ++i) {
    F[i] = offset(fat, i);
    B[i] = offset(1, i);
  }
  if (o.subdivision_level > 0) {
    Face fine = subdivide(face, o.subdivision_level, o.scheme);
    Face tmp = face;
    tmp.skin.positions = F;
    F = subdivide(tmp, o.subdivision_level, o.scheme).skin.positions;
    tmp.skin.positions = B;
    B = subdivide(tmp, o.subdivision_level, o.scheme).skin.positions;
    tissue.face = std::move(fine);
    n = tissue.face.skin.num_vertices();
    tissue.n = n;
    tissue.triangles = tissue.face.skin.triangles;
    tissue.topology = build_topology(tissue.triangles, n, face.source);
    S = tissue.face.skin.positions;
  }
  // Repair at the fine level: where a subdivided prism lost its orientation (thin tissue near
  // sharp features), smooth the offset vectors there and shorten them.
  std::vector<double> fine_cos;
  const std::vector<Vec3> Nb_fine =
      o.subdivision_level > 0
          ? most_normal_directions(S, tissue.triangles, tissue.topology,
                                   vertex_normals(S, tissue.triangles), fine_cos)
          : std::vector<Vec3>();
  for (int iter = 0; iter <= 200 && o.subdivision_level > 0; ++iter) {
    std::vector<bool> bad(n, false);
    bool any = false;
    for (const Tri& t : tissue.triangles) {
      const std::array<Vec3, 6> fat_c = {S[t[0]], S[t[1]], S[t[2]], F[t[0]], F[t[1]], F[t[2]]};
      const std::array<Vec3, 6> mus_c = {F[t[0]], F[t[1]], F[t[2]], B[t[0]], B[t[1]], B[t[2]]};
      if (!(min_tet_volume(fat_c, t) > 0) || !(min_tet_volume(mus_c, t) > 0)) {
        for (int v : t) bad[v] = true;
        any = true;
      }
    }
    if (!any) break;
    if (iter == 200) {
      throw file_error(face.source,
                       "cannot build fold-free tissue surfaces at subdivision "
                       "level " +
                           std::to_string(o.subdivision_level));
    }
    std::vector<Vec3> off(n);
    for (int i = 0; i < n; ++i) off[i] = S[i] - B[i];
    for (int i = 0; i < n; ++i) {
      if (!bad[i]) continue;
      const double len = off[i].norm();
      // First turn toward the most normal direction; shorten only if that is not enough.
      const double shrink = iter < 20 ? 1.0 : 0.9;
      const Vec3 v = shrink * len * (0.5 * off[i] / len + 0.5 * Nb_fine[i]).normalized();
      B[i] = S[i] - v;
      F[i] = S[i] - fat * v;
    }
  }
  tissue.depth.resize(n);
  for (int i = 0; i < n; ++i) tissue.depth[i] = (S[i] - B[i]).norm();

  // --- Nodes.
  tissue.rest.resize(3 * n);
  for (int i = 0; i < n; ++i) {
    tissue.rest[tissue.node(Surface::Skin, i)] = S[i];
    tissue.rest[tissue.node(Surface::Fascia, i)] = F[i];
    tissue.rest[tissue.node(Surface::Bone, i)] = B[i];
  }
  tissue.bone_normal = vertex_normals(
      std::vector<Vec3>(tissue.rest.begin() + 2 * n, tissue.rest.end()), tissue.triangles);

  tissue.ligament_weight = ligament_weights(tissue.face, S, o.ligaments);
  const bool sliding = o.sliding_plane_young_modulus_pa >= 0;
  // The red lip's muscle layer is the orbicularis itself, with no bone to slide on.
  std::vector<double> held = tissue.ligament_weight;
  for (int i = 0; i < n; ++i) {
    if (!tissue.face.lip.empty() && tissue.face.lip[i] != LipPart::None) held[i] = 1;
  }
  // Modulus of a muscle-layer edge or diagonal between skin vertices a and b.
  auto plane_modulus = [&](int a, int b) {
    if (!sliding) return o.muscle_young_modulus_pa;
    const double w = 0.5 * (held[a] + held[b]);
    return o.sliding_plane_young_modulus_pa +
           w * (o.muscle_young_modulus_pa - o.sliding_plane_young_modulus_pa);
  };

  // --- Prisms, tets, masses and spring volume shares.
  tissue.mass.assign(3 * n, 0.0);
  std::map<std::pair<int, int>, double> share;       // node pair -> volume share x modulus
  const double kappa3 = 8.0 / (3.0 * o.edge_share);  // in-plane calibration (see docs/MODEL.md)
  auto add_share = [&](int a, int b, double v) { share[std::minmax(a, b)] += v; };
  for (int layer = 0; layer < 2; ++layer) {
    const Surface top = layer == 0 ? Surface::Skin : Surface::Fascia;
    const Surface bot = layer == 0 ? Surface::Fascia : Surface::Bone;
    const double E = layer == 0 ? o.fat_young_modulus_pa : o.muscle_young_modulus_pa;
    for (int t = 0; t < static_cast<int>(tissue.triangles.size()); ++t) {
      const Tri& tri = tissue.triangles[t];
      Prism pr;
      pr.layer = static_cast<Layer>(layer);
      for (int k = 0; k < 3; ++k) {
        pr.nodes[k] = tissue.node(top, tri[k]);
        pr.nodes[k + 3] = tissue.node(bot, tri[k]);
      }
      const auto split = prism_split(tri);
      for (int q = 0; q < 3; ++q) {
        for (int k = 0; k < 4; ++k) pr.tets[q][k] = pr.nodes[split[q][k]];
      }
      double vol = 0;
      for (const auto& tet : pr.tets) {
        const auto& R = tissue.rest;
        const double v = tet_volume(R[tet[0]], R[tet[1]], R[tet[2]], R[tet[3]]);
        if (!(v > 0)) {
          throw file_error(face.source, "tissue prism over skin triangle " + std::to_string(t) +
                                            " has a tetrahedron of non-positive volume " +
                                            std::to_string(v) + " m^3 (folded offset)");
        }
        vol += v;
      }
      pr.rest_volume = vol;
      for (const auto& tet : pr.tets) {
        const auto& R = tissue.rest;
        const double v = tet_volume(R[tet[0]], R[tet[1]], R[tet[2]], R[tet[3]]);
        for (int q : tet) tissue.mass[q] += o.density_kg_m3 * v / 4.0;
      }
      const double ev = E * vol;
      for (int k = 0; k < 3; ++k) {
        const int a = tri[k], b = tri[(k + 1) % 3];
        const double sv = layer == 0 ? ev : plane_modulus(a, b) * vol;  // along the plane
        add_share(tissue.node(top, a), tissue.node(top, b), o.edge_share * sv / 6.0);
        add_share(tissue.node(bot, a), tissue.node(bot, b), o.edge_share * sv / 6.0);
        const double vv = layer == 0 ? ev : plane_modulus(a, a) * vol;
        add_share(tissue.node(top, a), tissue.node(bot, a), o.vertical_share * vv / 3.0);
        if (o.diagonal_share > 0) {
          const double dv = sv;
          add_share(tissue.node(top, a), tissue.node(bot, b), o.diagonal_share * dv / 6.0);
          add_share(tissue.node(top, b), tissue.node(bot, a), o.diagonal_share * dv / 6.0);
        }
      }
      tissue.prisms.push_back(pr);
    }
  }
  // Skin membrane: each skin triangle's area x thickness, shared by its three edges.
  std::map<std::pair<int, int>, double> membrane;
  if (o.skin_young_modulus_pa > 0 && o.skin_thickness_m > 0) {
    for (const Tri& tri : tissue.triangles) {
      const double A = triangle_area(S[tri[0]], S[tri[1]], S[tri[2]]);
      for (int k = 0; k < 3; ++k) {
        membrane[std::minmax(tri[k], tri[(k + 1) % 3])] +=
            o.skin_young_modulus_pa * A * o.skin_thickness_m / 3.0;
      }
    }
  }
  tissue.springs.reserve(share.size());
  for (const auto& [key, ev] : share) {
    Spring sp;
    sp.i = key.first;
    sp.j = key.second;
    sp.rest_length = (tissue.rest[sp.i] - tissue.rest[sp.j]).norm();
    const int si = sp.i / n, sj = sp.j / n, vi = sp.i % n, vj = sp.j % n;
    double c = kappa3 * ev / (sp.rest_length * sp.rest_length);
    if (si == sj) {
      sp.kind = si == 0   ? SpringKind::SkinEdge
                : si == 1 ? SpringKind::FasciaEdge
                          : SpringKind::BoneEdge;
      if (si == 0) {
        auto it = membrane.find(std::minmax(vi, vj));
        if (it != membrane.end()) c += (8.0 / 3.0) * it->second / (sp.rest_length * sp.rest_length);
      }
    } else {
      const bool fat_layer = std::min(si, sj) == 0;
      if (vi == vj) {
        sp.kind = fat_layer ? SpringKind::FatVertical : SpringKind::MuscleVertical;
      } else {
        sp.kind = fat_layer ? SpringKind::FatDiagonal : SpringKind::MuscleDiagonal;
      }
    }
    sp.stiffness = c;
    tissue.springs.push_back(sp);
  }

  // --- Fixed nodes: the bone (except under the red lip) and the face outline.
  tissue.fixed.assign(3 * n, 0);
  for (int i = 0; i < n; ++i) {
    const bool lip = !tissue.face.lip.empty() && tissue.face.lip[i] != LipPart::None;
    if (!(lip && o.free_lip_bone)) tissue.fixed[tissue.node(Surface::Bone, i)] = 1;
  }
  // Across the sliding plane: a fascia node over fixed bone is held at its height by a column of
  // the muscle layer (E A / h, A its third of the adjacent fascia triangles), less where the
  // springs themselves still hold it (ligaments, the lip).
  tissue.sliding_plane_stiffness.assign(n, 0.0);
  if (sliding) {
    std::vector<double> area(n, 0.0);
    for (const Tri& tri : tissue.triangles) {
      const double A = triangle_area(F[tri[0]], F[tri[1]], F[tri[2]]);
      for (int k = 0; k < 3; ++k) area[tri[k]] += A / 3.0;
    }
    for (int i = 0; i < n; ++i) {
      if (!tissue.fixed[tissue.node(Surface::Bone, i)]) continue;
      const double h = (F[i] - B[i]).norm();
      tissue.sliding_plane_stiffness[i] = (1 - held[i]) * o.muscle_young_modulus_pa * area[i] / h;
    }
  }
  // The outer boundary: the longest loop that holds no seam vertex.
  std::vector<bool> seam(n, false);
  for (const auto& [u, l] : tissue.face.seam_pairs) seam[u] = seam[l] = true;
  const std::vector<int>* outer = nullptr;
  for (const auto& loop : tissue.topology.boundary_loops) {
    const bool has_seam = std::any_of(loop.begin(), loop.end(), [&](int v) { return seam[v]; });
    if (!has_seam && (!outer || loop.size() > outer->size())) outer = &loop;
  }
  if (outer) tissue.outer_boundary = *outer;
  if (o.hold_boundary) {
    for (int v : tissue.outer_boundary) {
      for (int s = 0; s < 3; ++s) tissue.fixed[s * n + v] = 1;
    }
  }
  for (int i = 0; i < n; ++i) {
    if (tissue.fixed[tissue.node(Surface::Fascia, i)]) tissue.sliding_plane_stiffness[i] = 0;
  }
  return tissue;
}

TissueSummary summarize(const Tissue& t) {
  TissueSummary s;
  s.skin_vertices = t.n;
  s.landmark_vertices = t.face.landmark_vertices;
  s.seam_pairs = static_cast<int>(t.face.seam_pairs.size());
  s.skin_triangles = static_cast<int>(t.triangles.size());
  s.nodes = t.num_nodes();
  s.nodes_per_surface = {t.n, t.n, t.n};
  for (int i = 0; i < s.nodes; ++i) {
    if (t.fixed[i]) {
      ++s.fixed_nodes;
    } else {
      ++s.free_nodes;
      s.free_mass_kg += t.mass[i];
    }
    s.mass_kg += t.mass[i];
  }
  for (const auto& sp : t.springs) ++s.springs_by_kind[static_cast<int>(sp.kind)];
  s.springs = static_cast<int>(t.springs.size());
  for (const auto& p : t.prisms) {
    if (p.layer == Layer::Fat) {
      ++s.fat_prisms;
      s.fat_volume_m3 += p.rest_volume;
    } else {
      ++s.muscle_prisms;
      s.muscle_volume_m3 += p.rest_volume;
    }
  }
  for (double w : t.ligament_weight) s.ligament_vertices += w > 0.5;
  s.mean_edge_m = mean_edge_length(t.face.skin.positions, t.topology.edges);
  s.depth_min_m = *std::min_element(t.depth.begin(), t.depth.end());
  s.depth_max_m = *std::max_element(t.depth.begin(), t.depth.end());
  return s;
}

}  // namespace sabiom
