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

void check_options(const TissueOptions& o) {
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
}

// Tissue depth per skin vertex: inverse-distance interpolation of the landmark targets.
std::vector<double> interpolated_depth(const Face& face, const std::vector<Vec3>& S,
                                       const TissueOptions& o) {
  std::vector<std::pair<Vec3, double>> targets;
  for (const auto& t : o.depth_targets) {
    auto it = face.landmarks.find(t.landmark);
    if (it != face.landmarks.end()) targets.emplace_back(S[it->second], t.depth_m);
  }
  std::vector<double> depth(S.size(), o.default_depth_m);
  if (targets.empty()) return depth;
  for (std::size_t i = 0; i < S.size(); ++i) {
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
  return depth;
}

// One build_tissue: the skin S and, per skin vertex, the tissue depth and the offset direction at
// the face's own level, then the fascia F and bone B at the requested level, then the nodes,
// prisms, springs and fixed nodes. Each stage reads what the ones before it made.
class TissueBuilder {
 public:
  TissueBuilder(const Face& face, const TissueOptions& o) : face_(face), o_(o) {
    t_.face = face;
    t_.options = o;
    n_ = face.skin.num_vertices();
    t_.n = n_;
    t_.triangles = face.skin.triangles;
    t_.topology = build_topology(t_.triangles, n_, face.source);
    S_ = face.skin.positions;
  }

  Tissue build() && {
    depth_ = interpolated_depth(face_, S_, o_);
    choose_directions();
    limit_depth_by_curvature();
    remove_folds();
    subdivide_surfaces();
    repair_fine_folds();
    place_nodes();
    hold_weights();
    const auto shares = prism_shares();
    make_springs(shares, membrane_shares());
    fix_nodes();
    return std::move(t_);
  }

 private:
  using PairShares = std::map<std::pair<int, int>, double>;

  // Offset direction of vertex i, blended by w from the smoothed normal to the most normal one.
  [[nodiscard]] Vec3 direction(int i, double w) const {
    return Vec3(((1 - w) * Ns_[i] + w * Nb_[i]).normalized());
  }
  // The point at `frac` of the tissue depth beneath skin vertex i.
  [[nodiscard]] Vec3 offset(double frac, int i) const {
    return Vec3(S_[i] - frac * depth_[i] * N_[i]);
  }

  // Offset directions: the smoothed normal, bent toward the local vertex normal where the surface
  // turns away from it (the lips' under- and upper sides), so that every prism keeps a positive
  // height over its skin triangle.
  void choose_directions() {
    const auto& topo = t_.topology;
    Ns_ = smoothed_normals(S_, t_.triangles, o_.normal_smoothing_radius_m);
    const std::vector<Vec3> Nv = vertex_normals(S_, t_.triangles);
    std::vector<Vec3> tri_n(t_.triangles.size());
    for (std::size_t t = 0; t < t_.triangles.size(); ++t) {
      const Tri& tri = t_.triangles[t];
      tri_n[t] = triangle_normal(S_[tri[0]], S_[tri[1]], S_[tri[2]]);
    }
    std::vector<double> best_cos;
    Nb_ = most_normal_directions(S_, t_.triangles, topo, Nv, best_cos);
    constexpr double kMinCos = 0.3;
    blend_.assign(n_, 0.0);
    for (int i = 0; i < n_; ++i) {
      const double target = std::min(kMinCos, 0.7 * best_cos[i]);
      for (int step = 0; step <= 20; ++step) {
        const double w = 0.05 * step;
        const Vec3 d = direction(i, w);
        bool ok = true;
        for (int t : topo.vertex_tris[i]) ok = ok && d.dot(tri_n[t]) >= target;
        blend_[i] = w;
        if (ok) break;
      }
    }
    for (int iter = 0; iter < 4; ++iter) {  // widen the bent zone smoothly
      std::vector<double> next = blend_;
      for (int i = 0; i < n_; ++i) {
        double sum = blend_[i];
        for (int j : topo.neighbours[i]) sum += blend_[j];
        next[i] = std::max(blend_[i], sum / static_cast<double>(topo.neighbours[i].size() + 1));
      }
      blend_ = next;
    }
    N_.resize(n_);
    for (int i = 0; i < n_; ++i) N_[i] = direction(i, blend_[i]);
  }

  // Curvature limit: the offset x - d n(x) folds where d exceeds 1 / |dn/dx|.
  void limit_depth_by_curvature() {
    limited_.assign(n_, false);
    for (int i = 0; i < n_; ++i) {
      double kappa = 0;
      for (int j : t_.topology.neighbours[i]) {
        kappa = std::max(kappa, (N_[j] - N_[i]).norm() / (S_[j] - S_[i]).norm());
      }
      if (kappa > 0 && depth_[i] > o_.max_depth_curvature / kappa) {
        depth_[i] = std::max(o_.min_depth_m, o_.max_depth_curvature / kappa);
        limited_[i] = true;
      }
    }
  }

  // Whether the offsets over skin triangle t flip, come too close to the skin, or give a prism
  // tetrahedron of either layer a non-positive volume.
  [[nodiscard]] bool folds(const Tri& t) const {
    bool fold = false;
    for (double frac : {o_.fat_fraction, 1.0}) {
      const Vec3 a = offset(frac, t[0]), b = offset(frac, t[1]), c = offset(frac, t[2]);
      fold = fold || triangle_folds(S_[t[0]], S_[t[1]], S_[t[2]], a, b, c);
      // prism height over the skin triangle, at each corner
      const Vec3 nt = (S_[t[1]] - S_[t[0]]).cross(S_[t[2]] - S_[t[0]]).normalized();
      for (int k = 0; k < 3; ++k) {
        const Vec3 top = S_[t[k]];
        const Vec3 bot = offset(frac, t[k]);
        fold = fold || (top - bot).dot(nt) < 0.05 * frac * depth_[t[k]];
      }
    }
    const double f = o_.fat_fraction;
    const std::array<Vec3, 6> fat_c = {S_[t[0]],        S_[t[1]],        S_[t[2]],
                                       offset(f, t[0]), offset(f, t[1]), offset(f, t[2])};
    const std::array<Vec3, 6> mus_c = {offset(f, t[0]), offset(f, t[1]), offset(f, t[2]),
                                       offset(1, t[0]), offset(1, t[1]), offset(1, t[2])};
    return fold || !(min_tet_volume(fat_c, t) > 0) || !(min_tet_volume(mus_c, t) > 0);
  }

  // Fold check: reduce the depth where an offset triangle would flip or a prism's tetrahedra
  // would lose their orientation, and bend the direction further toward the most normal one.
  void remove_folds() {
    for (int iter = 0; iter < 100; ++iter) {
      std::vector<bool> bad(n_, false);
      bool any = false;
      for (const Tri& t : t_.triangles) {
        if (!folds(t)) continue;
        for (int v : t) bad[v] = true;
        any = true;
      }
      if (!any) break;
      if (iter == 99) {
        std::string where;
        for (int i = 0; i < n_ && where.size() < 80; ++i)
          if (bad[i]) where += " " + std::to_string(i);
        throw file_error(face_.source,
                         "cannot build fold-free tissue surfaces (the face is too "
                         "sharply curved for its tissue depth) near vertices" +
                             where);
      }
      for (int i = 0; i < n_; ++i) {
        if (!bad[i]) continue;
        depth_[i] = std::max(0.5 * o_.min_depth_m, 0.85 * depth_[i]);
        limited_[i] = true;
        blend_[i] = std::min(1.0, blend_[i] + 0.1);
        N_[i] = direction(i, blend_[i]);
      }
    }
    for (int i = 0; i < n_; ++i)
      if (limited_[i]) t_.depth_limited.push_back(i);
  }

  // Subdivide the three surfaces together: the fascia and bone of a finer level are the
  // subdivided coarse ones, so that every level has the same tissue (and the same depth at the
  // landmark vertices, which the interpolating scheme keeps in place).
  void subdivide_surfaces() {
    F_.resize(n_);
    B_.resize(n_);
    for (int i = 0; i < n_; ++i) {
      F_[i] = offset(o_.fat_fraction, i);
      B_[i] = offset(1, i);
    }
    if (o_.subdivision_level == 0) return;
    Face fine = subdivide(face_, o_.subdivision_level, o_.scheme);
    Face tmp = face_;
    tmp.skin.positions = F_;
    F_ = subdivide(tmp, o_.subdivision_level, o_.scheme).skin.positions;
    tmp.skin.positions = B_;
    B_ = subdivide(tmp, o_.subdivision_level, o_.scheme).skin.positions;
    t_.face = std::move(fine);
    n_ = t_.face.skin.num_vertices();
    t_.n = n_;
    t_.triangles = t_.face.skin.triangles;
    t_.topology = build_topology(t_.triangles, n_, face_.source);
    S_ = t_.face.skin.positions;
  }

  // Repair at the fine level: where a subdivided prism lost its orientation (thin tissue near
  // sharp features), turn the offset vectors there toward the most normal direction, and shorten
  // them only if that is not enough.
  void repair_fine_folds() {
    if (o_.subdivision_level == 0) return;
    std::vector<double> fine_cos;
    const std::vector<Vec3> Nb_fine = most_normal_directions(
        S_, t_.triangles, t_.topology, vertex_normals(S_, t_.triangles), fine_cos);
    for (int iter = 0; iter <= 200; ++iter) {
      std::vector<bool> bad(n_, false);
      bool any = false;
      for (const Tri& t : t_.triangles) {
        const std::array<Vec3, 6> fat_c = {S_[t[0]], S_[t[1]], S_[t[2]],
                                           F_[t[0]], F_[t[1]], F_[t[2]]};
        const std::array<Vec3, 6> mus_c = {F_[t[0]], F_[t[1]], F_[t[2]],
                                           B_[t[0]], B_[t[1]], B_[t[2]]};
        if (!(min_tet_volume(fat_c, t) > 0) || !(min_tet_volume(mus_c, t) > 0)) {
          for (int v : t) bad[v] = true;
          any = true;
        }
      }
      if (!any) break;
      if (iter == 200) {
        throw file_error(face_.source,
                         "cannot build fold-free tissue surfaces at subdivision "
                         "level " +
                             std::to_string(o_.subdivision_level));
      }
      std::vector<Vec3> off(n_);
      for (int i = 0; i < n_; ++i) off[i] = S_[i] - B_[i];
      for (int i = 0; i < n_; ++i) {
        if (!bad[i]) continue;
        const double len = off[i].norm();
        const double shrink = iter < 20 ? 1.0 : 0.9;
        const Vec3 v = shrink * len * (0.5 * off[i] / len + 0.5 * Nb_fine[i]).normalized();
        B_[i] = S_[i] - v;
        F_[i] = S_[i] - o_.fat_fraction * v;
      }
    }
  }

  // The nodes of the three surfaces, the final depth and the bone normals.
  void place_nodes() {
    t_.depth.resize(n_);
    for (int i = 0; i < n_; ++i) t_.depth[i] = (S_[i] - B_[i]).norm();
    t_.rest.resize(3 * n_);
    for (int i = 0; i < n_; ++i) {
      t_.rest[t_.node(Surface::Skin, i)] = S_[i];
      t_.rest[t_.node(Surface::Fascia, i)] = F_[i];
      t_.rest[t_.node(Surface::Bone, i)] = B_[i];
    }
    t_.bone_normal =
        vertex_normals(std::vector<Vec3>(t_.rest.begin() + 2 * n_, t_.rest.end()), t_.triangles);
  }

  // How firmly each vertex's muscle layer is held to the bone (1: no sliding): the ligaments,
  // and the red lip, whose muscle layer is the orbicularis itself, with no bone to slide on.
  void hold_weights() {
    t_.ligament_weight = ligament_weights(t_.face, S_, o_.ligaments);
    held_ = t_.ligament_weight;
    for (int i = 0; i < n_; ++i) {
      if (!t_.face.lip.empty() && t_.face.lip[i] != LipPart::None) held_[i] = 1;
    }
  }
  [[nodiscard]] bool sliding() const { return o_.sliding_plane_young_modulus_pa >= 0; }
  // Modulus of a muscle-layer edge or diagonal between skin vertices a and b.
  [[nodiscard]] double plane_modulus(int a, int b) const {
    if (!sliding()) return o_.muscle_young_modulus_pa;
    const double w = 0.5 * (held_[a] + held_[b]);
    return o_.sliding_plane_young_modulus_pa +
           w * (o_.muscle_young_modulus_pa - o_.sliding_plane_young_modulus_pa);
  }

  // The prism of `layer` over skin triangle t, its tetrahedra split alike with its neighbours'.
  [[nodiscard]] Prism make_prism(int layer, int t) const {
    const Tri& tri = t_.triangles[t];
    const Surface top = layer == 0 ? Surface::Skin : Surface::Fascia;
    const Surface bot = layer == 0 ? Surface::Fascia : Surface::Bone;
    Prism pr;
    pr.layer = static_cast<Layer>(layer);
    for (int k = 0; k < 3; ++k) {
      pr.nodes[k] = t_.node(top, tri[k]);
      pr.nodes[k + 3] = t_.node(bot, tri[k]);
    }
    const auto split = prism_split(tri);
    for (int q = 0; q < 3; ++q) {
      for (int k = 0; k < 4; ++k) pr.tets[q][k] = pr.nodes[split[q][k]];
    }
    return pr;
  }

  // Prisms, tets and masses; returns each node pair's spring share of volume x modulus.
  PairShares prism_shares() {
    t_.mass.assign(3 * n_, 0.0);
    PairShares share;
    auto add_share = [&](int a, int b, double v) { share[std::minmax(a, b)] += v; };
    const auto& R = t_.rest;
    for (int layer = 0; layer < 2; ++layer) {
      const Surface top = layer == 0 ? Surface::Skin : Surface::Fascia;
      const Surface bot = layer == 0 ? Surface::Fascia : Surface::Bone;
      const double E = layer == 0 ? o_.fat_young_modulus_pa : o_.muscle_young_modulus_pa;
      for (int t = 0; t < static_cast<int>(t_.triangles.size()); ++t) {
        const Tri& tri = t_.triangles[t];
        Prism pr = make_prism(layer, t);
        double vol = 0;
        for (const auto& tet : pr.tets) {
          const double v = tet_volume(R[tet[0]], R[tet[1]], R[tet[2]], R[tet[3]]);
          if (!(v > 0)) {
            throw file_error(face_.source, "tissue prism over skin triangle " + std::to_string(t) +
                                               " has a tetrahedron of non-positive volume " +
                                               std::to_string(v) + " m^3 (folded offset)");
          }
          vol += v;
        }
        pr.rest_volume = vol;
        for (const auto& tet : pr.tets) {
          const double v = tet_volume(R[tet[0]], R[tet[1]], R[tet[2]], R[tet[3]]);
          for (int q : tet) t_.mass[q] += o_.density_kg_m3 * v / 4.0;
        }
        const double ev = E * vol;
        for (int k = 0; k < 3; ++k) {
          const int a = tri[k], b = tri[(k + 1) % 3];
          const double sv = layer == 0 ? ev : plane_modulus(a, b) * vol;  // along the plane
          add_share(t_.node(top, a), t_.node(top, b), o_.edge_share * sv / 6.0);
          add_share(t_.node(bot, a), t_.node(bot, b), o_.edge_share * sv / 6.0);
          const double vv = layer == 0 ? ev : plane_modulus(a, a) * vol;
          add_share(t_.node(top, a), t_.node(bot, a), o_.vertical_share * vv / 3.0);
          if (o_.diagonal_share > 0) {
            add_share(t_.node(top, a), t_.node(bot, b), o_.diagonal_share * sv / 6.0);
            add_share(t_.node(top, b), t_.node(bot, a), o_.diagonal_share * sv / 6.0);
          }
        }
        t_.prisms.push_back(pr);
      }
    }
    return share;
  }

  // Skin membrane: each skin triangle's area x thickness x modulus, shared by its three edges.
  [[nodiscard]] PairShares membrane_shares() const {
    PairShares membrane;
    if (!(o_.skin_young_modulus_pa > 0 && o_.skin_thickness_m > 0)) return membrane;
    for (const Tri& tri : t_.triangles) {
      const double A = triangle_area(S_[tri[0]], S_[tri[1]], S_[tri[2]]);
      for (int k = 0; k < 3; ++k) {
        membrane[std::minmax(tri[k], tri[(k + 1) % 3])] +=
            o_.skin_young_modulus_pa * A * o_.skin_thickness_m / 3.0;
      }
    }
    return membrane;
  }

  // One spring per node pair with a share, its stiffness calibrated in-plane (docs/MODEL.md).
  void make_springs(const PairShares& share, const PairShares& membrane) {
    const double kappa3 = 8.0 / (3.0 * o_.edge_share);
    t_.springs.reserve(share.size());
    for (const auto& [key, ev] : share) {
      Spring sp;
      sp.i = key.first;
      sp.j = key.second;
      sp.rest_length = (t_.rest[sp.i] - t_.rest[sp.j]).norm();
      const int si = sp.i / n_, sj = sp.j / n_, vi = sp.i % n_, vj = sp.j % n_;
      double c = kappa3 * ev / (sp.rest_length * sp.rest_length);
      if (si == sj) {
        sp.kind = si == 0   ? SpringKind::SkinEdge
                  : si == 1 ? SpringKind::FasciaEdge
                            : SpringKind::BoneEdge;
        if (si == 0) {
          auto it = membrane.find(std::minmax(vi, vj));
          if (it != membrane.end())
            c += (8.0 / 3.0) * it->second / (sp.rest_length * sp.rest_length);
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
      t_.springs.push_back(sp);
    }
  }

  // Fixed nodes: the bone (except under the red lip) and the face outline; and across the
  // sliding plane, the stiffness that holds each fascia node over fixed bone at its height.
  void fix_nodes() {
    t_.fixed.assign(3 * n_, 0);
    for (int i = 0; i < n_; ++i) {
      const bool lip = !t_.face.lip.empty() && t_.face.lip[i] != LipPart::None;
      if (!(lip && o_.free_lip_bone)) t_.fixed[t_.node(Surface::Bone, i)] = 1;
    }
    t_.sliding_plane_stiffness = sliding_plane_stiffness();
    t_.outer_boundary = outer_boundary();
    if (o_.hold_boundary) {
      for (int v : t_.outer_boundary) {
        for (int s = 0; s < 3; ++s) t_.fixed[s * n_ + v] = 1;
      }
    }
    for (int i = 0; i < n_; ++i) {
      if (t_.fixed[t_.node(Surface::Fascia, i)]) t_.sliding_plane_stiffness[i] = 0;
    }
  }

  // A fascia node over fixed bone is held at its height by a column of the muscle layer (E A / h,
  // A its third of the adjacent fascia triangles), less where the springs themselves still hold
  // it (ligaments, the lip).
  [[nodiscard]] std::vector<double> sliding_plane_stiffness() const {
    std::vector<double> k(n_, 0.0);
    if (!sliding()) return k;
    std::vector<double> area(n_, 0.0);
    for (const Tri& tri : t_.triangles) {
      const double A = triangle_area(F_[tri[0]], F_[tri[1]], F_[tri[2]]);
      for (int c = 0; c < 3; ++c) area[tri[c]] += A / 3.0;
    }
    for (int i = 0; i < n_; ++i) {
      if (!t_.fixed[t_.node(Surface::Bone, i)]) continue;
      const double h = (F_[i] - B_[i]).norm();
      k[i] = (1 - held_[i]) * o_.muscle_young_modulus_pa * area[i] / h;
    }
    return k;
  }

  // The outer boundary: the longest loop that holds no seam vertex.
  [[nodiscard]] std::vector<int> outer_boundary() const {
    std::vector<bool> seam(n_, false);
    for (const auto& [u, l] : t_.face.seam_pairs) seam[u] = seam[l] = true;
    const std::vector<int>* outer = nullptr;
    for (const auto& loop : t_.topology.boundary_loops) {
      const bool has_seam = std::any_of(loop.begin(), loop.end(), [&](int v) { return seam[v]; });
      if (!has_seam && (!outer || loop.size() > outer->size())) outer = &loop;
    }
    return outer ? *outer : std::vector<int>();
  }

  const Face& face_;
  const TissueOptions& o_;
  Tissue t_;
  int n_ = 0;                  // skin vertices at the current level
  std::vector<Vec3> S_;        // (n) skin positions [m]
  std::vector<double> depth_;  // (n, face level) tissue depth [m]
  std::vector<Vec3> Ns_, Nb_;  // (n, face level) smoothed normal; most normal direction
  std::vector<double> blend_;  // (n, face level) weight of Nb_ in the offset direction
  std::vector<Vec3> N_;        // (n, face level) offset direction (unit)
  std::vector<bool> limited_;  // (n, face level) depth cut by curvature or folds
  std::vector<Vec3> F_, B_;    // (n) fascia and bone positions [m]
  std::vector<double> held_;   // (n) 1: muscle layer held to the bone; 0: free to slide
};

}  // namespace

Tissue build_tissue(const Face& face, const TissueOptions& o) {
  check_options(o);
  return TissueBuilder(face, o).build();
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
