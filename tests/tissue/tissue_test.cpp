// Tests for the layered tissue: skin, fascia and bone nodes, prisms, springs, masses, depths and
// fixed nodes, on the default face at subdivision levels 0-3.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <map>
#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

using test::contains;
using test::error_of;

// The default tissue at `level`, built once per process.
const Tissue& tissue_at(int level) {
  static std::map<int, std::unique_ptr<Tissue>> cache;
  auto& slot = cache[level];
  if (!slot) {
    TissueOptions o;
    o.subdivision_level = level;
    slot = std::make_unique<Tissue>(build_tissue(test::default_face(), o));
  }
  return *slot;
}

std::pair<int, int> sorted(int a, int b) { return {std::min(a, b), std::max(a, b)}; }

constexpr int kSkinVertices[] = {486, 1888, 7440, 29536};

int count_kind(const Tissue& t, SpringKind kind) {
  return static_cast<int>(std::count_if(t.springs.begin(), t.springs.end(),
                                        [&](const Spring& s) { return s.kind == kind; }));
}

double total_mass(const Tissue& t) {
  double m = 0;
  for (double x : t.mass) m += x;
  return m;
}

double total_volume(const Tissue& t) {
  double v = 0;
  for (const Prism& p : t.prisms) v += p.rest_volume;
  return v;
}

// Sum of 0.5 c (l - l0)^2 over the springs at positions `P`.
double spring_energy(const Tissue& t, const std::vector<Vec3>& P) {
  double u = 0;
  for (const Spring& s : t.springs) {
    const double dl = (P[s.i] - P[s.j]).norm() - s.rest_length;
    u += 0.5 * s.stiffness * dl * dl;
  }
  return u;
}

// The effective Young's modulus of the spring network under a homogeneous 1% stretch along x:
// E_eff = 2 U / (eps^2 V).
double effective_modulus_x(const Tissue& t) {
  constexpr double eps = 0.01;
  std::vector<Vec3> P = t.rest;
  for (Vec3& p : P) p.x() += eps * p.x();
  return 2 * spring_energy(t, P) / (eps * eps * total_volume(t));
}

void check_structure(const Tissue& t, int level) {
  SCOPED_TRACE("level " + std::to_string(level));
  const int n = kSkinVertices[level];
  ASSERT_EQ(t.n, n);
  ASSERT_EQ(t.face.skin.num_vertices(), n);
  EXPECT_EQ(t.face.subdivision_level, level);
  EXPECT_EQ(t.num_nodes(), 3 * n);
  ASSERT_EQ(t.rest.size(), static_cast<std::size_t>(3 * n));
  ASSERT_EQ(t.mass.size(), static_cast<std::size_t>(3 * n));
  ASSERT_EQ(t.fixed.size(), static_cast<std::size_t>(3 * n));
  ASSERT_EQ(t.depth.size(), static_cast<std::size_t>(n));
  ASSERT_EQ(t.bone_normal.size(), static_cast<std::size_t>(n));
  EXPECT_EQ(t.triangles, t.face.skin.triangles);
  const int nt = static_cast<int>(t.triangles.size());
  EXPECT_EQ(nt, 916 << (2 * level));
  for (int i = 0; i < n; ++i) {
    ASSERT_EQ(t.rest[t.node(Surface::Skin, i)], t.face.skin.positions[i]) << i;
    ASSERT_TRUE(t.rest[t.node(Surface::Fascia, i)].allFinite()) << i;
    ASSERT_TRUE(t.rest[t.node(Surface::Bone, i)].allFinite()) << i;
    ASSERT_NEAR(t.depth[i],
                (t.rest[t.node(Surface::Skin, i)] - t.rest[t.node(Surface::Bone, i)]).norm(),
                1e-12);
    ASSERT_GT(t.depth[i], 0) << i;
  }

  // Prisms: one fat and one muscle prism per skin triangle, three positive tets each.
  ASSERT_EQ(t.prisms.size(), static_cast<std::size_t>(2 * nt));
  int fat = 0, bad_tets = 0;
  for (std::size_t p = 0; p < t.prisms.size(); ++p) {
    const Prism& pr = t.prisms[p];
    const Tri& tri = t.triangles[p % nt];
    const bool is_fat = pr.layer == Layer::Fat;
    fat += is_fat;
    const Surface top = is_fat ? Surface::Skin : Surface::Fascia;
    const Surface bot = is_fat ? Surface::Fascia : Surface::Bone;
    double vol = 0;
    for (int k = 0; k < 3; ++k) {
      ASSERT_EQ(pr.nodes[k], t.node(top, tri[k])) << "prism " << p;
      ASSERT_EQ(pr.nodes[k + 3], t.node(bot, tri[k])) << "prism " << p;
    }
    std::set<int> covered;
    for (const auto& tet : pr.tets) {
      for (int q : tet) {
        ASSERT_TRUE(std::find(pr.nodes.begin(), pr.nodes.end(), q) != pr.nodes.end()) << p;
        covered.insert(q);
      }
      const double v = tet_volume(t.rest[tet[0]], t.rest[tet[1]], t.rest[tet[2]], t.rest[tet[3]]);
      if (!(v > 0)) ++bad_tets;
      vol += v;
    }
    EXPECT_EQ(covered.size(), 6u) << "prism " << p;
    ASSERT_GT(pr.rest_volume, 0) << "prism " << p;
    ASSERT_NEAR(pr.rest_volume, vol, 1e-9 * vol) << "prism " << p;
  }
  EXPECT_EQ(bad_tets, 0);
  EXPECT_EQ(fat, nt);

  // Springs.
  const int ne = static_cast<int>(t.topology.edges.size());
  EXPECT_EQ(ne, static_cast<int>(build_topology(t.triangles, n, "tissue").edges.size()));
  EXPECT_EQ(count_kind(t, SpringKind::SkinEdge), ne);
  EXPECT_EQ(count_kind(t, SpringKind::FasciaEdge), ne);
  EXPECT_EQ(count_kind(t, SpringKind::BoneEdge), ne);
  EXPECT_EQ(count_kind(t, SpringKind::FatVertical), n);
  EXPECT_EQ(count_kind(t, SpringKind::MuscleVertical), n);
  EXPECT_EQ(count_kind(t, SpringKind::FatDiagonal), 2 * ne);
  EXPECT_EQ(count_kind(t, SpringKind::MuscleDiagonal), 2 * ne);
  EXPECT_EQ(t.springs.size(), static_cast<std::size_t>(7 * ne + 2 * n));
  std::set<std::pair<int, int>> pairs;
  const std::set<Edge> edges(t.topology.edges.begin(), t.topology.edges.end());
  for (const Spring& s : t.springs) {
    ASSERT_TRUE(s.i >= 0 && s.i < 3 * n && s.j >= 0 && s.j < 3 * n);
    ASSERT_GT(s.rest_length, 0);
    ASSERT_GT(s.stiffness, 0);
    ASSERT_TRUE(std::isfinite(s.stiffness));
    ASSERT_NEAR(s.rest_length, (t.rest[s.i] - t.rest[s.j]).norm(), 1e-15);
    EXPECT_TRUE(pairs.insert(sorted(s.i, s.j)).second) << "duplicate spring " << s.i << " " << s.j;
    const int si = s.i / n, sj = s.j / n, vi = s.i % n, vj = s.j % n;
    switch (s.kind) {
      case SpringKind::SkinEdge:
      case SpringKind::FasciaEdge:
      case SpringKind::BoneEdge:
        ASSERT_EQ(si, static_cast<int>(s.kind));
        ASSERT_EQ(sj, si);
        ASSERT_TRUE(edges.count(sorted(vi, vj)));
        break;
      case SpringKind::FatVertical:
      case SpringKind::MuscleVertical:
        ASSERT_EQ(vi, vj);
        ASSERT_EQ(sorted(si, sj),
                  s.kind == SpringKind::FatVertical ? std::pair(0, 1) : std::pair(1, 2));
        break;
      case SpringKind::FatDiagonal:
      case SpringKind::MuscleDiagonal:
        ASSERT_TRUE(edges.count(sorted(vi, vj)));
        ASSERT_EQ(sorted(si, sj),
                  s.kind == SpringKind::FatDiagonal ? std::pair(0, 1) : std::pair(1, 2));
        break;
      case SpringKind::Count:
        FAIL() << "spring of kind Count";
    }
  }

  // Masses: every node carries some, and they add up to density x volume.
  for (int q = 0; q < 3 * n; ++q) ASSERT_GT(t.mass[q], 0) << "node " << q;
  EXPECT_NEAR(total_mass(t), t.options.density_kg_m3 * total_volume(t), 1e-9 * total_mass(t));
  const TissueSummary s = summarize(t);
  EXPECT_EQ(s.nodes, 3 * n);
  EXPECT_EQ(s.free_nodes + s.fixed_nodes, 3 * n);
  EXPECT_EQ(s.springs, static_cast<int>(t.springs.size()));
  EXPECT_EQ(s.fat_prisms, nt);
  EXPECT_EQ(s.muscle_prisms, nt);
  EXPECT_NEAR(s.mass_kg, total_mass(t), 1e-12);

  // The surfaces as meshes.
  for (Surface surf : {Surface::Skin, Surface::Fascia, Surface::Bone}) {
    const TriMesh m = t.surface(surf);
    ASSERT_EQ(m.num_vertices(), n);
    EXPECT_EQ(m.triangles, t.triangles);
    for (int i = 0; i < n; ++i) ASSERT_EQ(m.positions[i], t.rest[t.node(surf, i)]);
  }
}

TEST(Tissue, StructureLevel0) { check_structure(tissue_at(0), 0); }
TEST(Tissue, StructureLevel1) { check_structure(tissue_at(1), 1); }
TEST(Tissue, StructureLevel2) { check_structure(tissue_at(2), 2); }

TEST(Tissue, StructureAndMassLevel3) {
  if (test::sanitizer_build()) GTEST_SKIP() << "level 3 is too slow under the sanitizers";
  const Tissue& t = tissue_at(3);
  check_structure(t, 3);
  const double m0 = total_mass(tissue_at(0)), m3 = total_mass(t);
  std::cout << "mass level 3: " << m3 << " kg\n";
  ::testing::Test::RecordProperty("mass_kg_level3", std::to_string(m3));
  EXPECT_NEAR(m3, m0, 0.05 * m0);
}

TEST(Tissue, DepthAtLandmarksMatchesTargets) {
  const std::vector<std::string> names = {"labrale_superius", "pogonion", "cheek_right",
                                          "forehead"};
  std::map<std::string, double> target;
  for (const DepthTarget& d : default_depth_targets()) target[d.landmark] = d.depth_m;
  const std::map<std::string, int> expected_index = {
      {"labrale_superius", 0}, {"pogonion", 175}, {"cheek_right", 187}, {"forehead", 10}};
  for (int level = 0; level <= 2; ++level) {
    const Tissue& t = tissue_at(level);
    for (const std::string& name : names) {
      SCOPED_TRACE(name + " at level " + std::to_string(level));
      ASSERT_TRUE(target.count(name));
      ASSERT_TRUE(t.face.landmarks.count(name));
      const int i = t.face.landmarks.at(name);
      EXPECT_EQ(i, expected_index.at(name));
      const double d = (t.rest[t.node(Surface::Skin, i)] - t.rest[t.node(Surface::Bone, i)]).norm();
      std::cout << "level " << level << " depth " << name << " " << d * 1e3 << " mm (target "
                << target.at(name) * 1e3 << " mm)\n";
      ::testing::Test::RecordProperty("depth_mm_" + name + "_level" + std::to_string(level),
                                      std::to_string(d * 1e3));
      EXPECT_NEAR(d, target.at(name), 1e-3);
    }
  }
}

// A face mask of soft tissue about 15 cm x 20 cm x 1 cm at 1040 kg/m^3 weighs about 0.3 kg.
TEST(Tissue, MassIsPlausibleAndIndependentOfTheLevel) {
  std::vector<double> masses;
  for (int level = 0; level <= 2; ++level) {
    const double m = total_mass(tissue_at(level));
    std::cout << "mass level " << level << ": " << m << " kg, volume "
              << total_volume(tissue_at(level)) * 1e6 << " cm^3\n";
    ::testing::Test::RecordProperty("mass_kg_level" + std::to_string(level), std::to_string(m));
    EXPECT_GT(m, 0.1);
    EXPECT_LT(m, 0.6);
    masses.push_back(m);
  }
  for (double m : masses) EXPECT_NEAR(m, masses[0], 0.05 * masses[0]);
  // Mass scales with density.
  TissueOptions o;
  o.density_kg_m3 = 2080;
  EXPECT_NEAR(total_mass(build_tissue(test::default_face(), o)), 2 * masses[0], 1e-9);
}

void check_fixed(const Tissue& t) {
  const int n = t.n;
  const Topology& topo = t.topology;
  // The outer boundary is the boundary loop without seam vertices.
  std::set<int> seam;
  for (const auto& [u, l] : t.face.seam_pairs) {
    seam.insert(u);
    seam.insert(l);
  }
  ASSERT_EQ(topo.boundary_loops.size(), 2u);
  ASSERT_FALSE(t.outer_boundary.empty());
  for (int v : t.outer_boundary) ASSERT_FALSE(seam.count(v)) << v;
  const std::set<int> outer(t.outer_boundary.begin(), t.outer_boundary.end());
  int boundary_vertices = 0;
  for (int v = 0; v < n; ++v) boundary_vertices += topo.on_boundary[v];
  EXPECT_EQ(static_cast<int>(outer.size()) + static_cast<int>(seam.size()) + 2,
            boundary_vertices);  // outline + seam copies + the two mouth corners
  int free_lip_bone = 0;
  for (int v = 0; v < n; ++v) {
    const bool on_outline = outer.count(v) > 0;
    const bool lip = t.face.lip[v] != LipPart::None;
    // Skin and fascia are held on the outline only; bone everywhere except under the red lip.
    EXPECT_EQ(t.fixed[t.node(Surface::Skin, v)], on_outline ? 1 : 0) << v;
    EXPECT_EQ(t.fixed[t.node(Surface::Fascia, v)], on_outline ? 1 : 0) << v;
    EXPECT_EQ(t.fixed[t.node(Surface::Bone, v)], (on_outline || !lip) ? 1 : 0) << v;
    free_lip_bone += lip && !t.fixed[t.node(Surface::Bone, v)];
  }
  EXPECT_GT(free_lip_bone, 0);
  // The mouth seam moves freely, on all three surfaces.
  for (int v : seam) {
    for (Surface s : {Surface::Skin, Surface::Fascia, Surface::Bone}) {
      EXPECT_EQ(t.fixed[t.node(s, v)], 0) << "seam vertex " << v;
    }
  }
  for (int v : {0, 13, 14, 17, 61, 291}) {  // lips and mouth corners
    EXPECT_EQ(t.fixed[t.node(Surface::Skin, v)], 0) << v;
  }
  for (int v : {1, 9, 168, 175}) {  // nose tip, glabella, nasion, pogonion: bone held, skin free
    EXPECT_EQ(t.fixed[t.node(Surface::Bone, v)], 1) << v;
    EXPECT_EQ(t.fixed[t.node(Surface::Skin, v)], 0) << v;
  }
}

TEST(Tissue, FixedNodes) {
  for (int level = 0; level <= 1; ++level) {
    SCOPED_TRACE("level " + std::to_string(level));
    check_fixed(tissue_at(level));
  }
  const Tissue& t0 = tissue_at(0);
  const TriMesh& canon = test::canonical_mesh();
  const Topology ct = build_topology(canon.triangles, canon.num_vertices(), "canonical");
  ASSERT_EQ(ct.boundary_loops.size(), 1u);
  EXPECT_EQ(std::set<int>(t0.outer_boundary.begin(), t0.outer_boundary.end()),
            std::set<int>(ct.boundary_loops[0].begin(), ct.boundary_loops[0].end()));
  {
    TissueOptions o;
    o.hold_boundary = false;
    o.free_lip_bone = false;
    const Tissue t = build_tissue(test::default_face(), o);
    for (int v = 0; v < t.n; ++v) {
      EXPECT_EQ(t.fixed[t.node(Surface::Skin, v)], 0) << v;
      EXPECT_EQ(t.fixed[t.node(Surface::Fascia, v)], 0) << v;
      EXPECT_EQ(t.fixed[t.node(Surface::Bone, v)], 1) << v;
    }
  }
}

TEST(Tissue, FasciaLiesBetweenSkinAndBone) {
  for (int level = 0; level <= 2; ++level) {
    SCOPED_TRACE("level " + std::to_string(level));
    const Tissue& t = tissue_at(level);
    const double f = t.options.fat_fraction;
    const std::vector<Vec3> skin_n = vertex_normals(t.face.skin.positions, t.triangles);
    int inward = 0;
    double worst = 0;
    for (int i = 0; i < t.n; ++i) {
      const Vec3 S = t.rest[t.node(Surface::Skin, i)];
      const Vec3 F = t.rest[t.node(Surface::Fascia, i)];
      const Vec3 B = t.rest[t.node(Surface::Bone, i)];
      const double sb = (S - B).norm();
      // fascia = skin - fat_fraction (skin - bone)
      EXPECT_NEAR((S - F).norm() / sb, f, 1e-6) << i;
      EXPECT_NEAR((F - B).norm() / sb, 1 - f, 1e-6) << i;
      worst = std::max(worst, (F - (S - f * (S - B))).norm());
      inward += (B - S).dot(skin_n[i]) < 0;  // the bone lies under the skin
    }
    EXPECT_LT(worst, 1e-9);
    EXPECT_GT(inward, t.n * 95 / 100);
  }
  TissueOptions o;
  o.fat_fraction = 0.3;
  const Tissue t = build_tissue(test::default_face(), o);
  for (int i = 0; i < t.n; ++i) {
    const Vec3 S = t.rest[t.node(Surface::Skin, i)];
    const Vec3 F = t.rest[t.node(Surface::Fascia, i)];
    const Vec3 B = t.rest[t.node(Surface::Bone, i)];
    EXPECT_NEAR((S - F).norm() / (S - B).norm(), 0.3, 1e-6) << i;
  }
}

TEST(Tissue, EffectiveStiffnessDoesNotDependOnTheLevel) {
  std::vector<double> e;
  for (int level = 0; level <= 2; ++level) {
    const double v = effective_modulus_x(tissue_at(level));
    std::cout << "E_eff (1% stretch along x) at level " << level << ": " << v << " Pa\n";
    ::testing::Test::RecordProperty("E_eff_Pa_level" + std::to_string(level), std::to_string(v));
    e.push_back(v);
  }
  EXPECT_GT(e[1], 0);
  EXPECT_NEAR(e[2], e[1], 0.1 * e[1]);
  // Of the order of the tissue moduli (15 kPa fat and muscle, 35 kPa skin).
  EXPECT_GT(e[1], 1e3);
  EXPECT_LT(e[1], 1e6);
  // Doubling every modulus doubles it.
  TissueOptions o;
  o.subdivision_level = 1;
  o.fat_young_modulus_pa *= 2;
  o.muscle_young_modulus_pa *= 2;
  o.skin_young_modulus_pa *= 2;
  o.sliding_plane_young_modulus_pa *= 2;
  EXPECT_NEAR(effective_modulus_x(build_tissue(test::default_face(), o)), 2 * e[1], 1e-6 * e[1]);
}

// The muscle layer's springs take the sliding plane's modulus, except at the ligaments (the
// layer's own) and in the red lip; without the plane the layer is homogeneous.
TEST(Tissue, SlidingPlaneSoftensTheMuscleLayerExceptAtTheLigaments) {
  TissueOptions plain;
  plain.subdivision_level = 1;
  plain.sliding_plane_young_modulus_pa = -1;
  const Tissue& t = tissue_at(1);
  const Tissue h = build_tissue(test::default_face(), plain);
  ASSERT_EQ(t.springs.size(), h.springs.size());
  EXPECT_GT(summarize(t).ligament_vertices, 4);
  for (double k : h.sliding_plane_stiffness) EXPECT_EQ(k, 0);
  const double ratio = t.options.sliding_plane_young_modulus_pa / t.options.muscle_young_modulus_pa;
  int soft = 0, kept = 0;
  for (std::size_t k = 0; k < t.springs.size(); ++k) {
    const Spring& a = t.springs[k];
    const Spring& b = h.springs[k];
    ASSERT_EQ(a.i, b.i);
    ASSERT_EQ(a.j, b.j);
    if (a.kind != SpringKind::MuscleVertical && a.kind != SpringKind::MuscleDiagonal) continue;
    const int u = a.i % t.n, w = a.j % t.n;
    const bool free_plane = t.ligament_weight[u] == 0 && t.ligament_weight[w] == 0 &&
                            t.face.lip[u] == LipPart::None && t.face.lip[w] == LipPart::None;
    if (free_plane) {
      EXPECT_NEAR(a.stiffness, ratio * b.stiffness, 1e-9 * b.stiffness) << k;
      ++soft;
    } else if (t.ligament_weight[u] == 1 && t.ligament_weight[w] == 1) {
      EXPECT_NEAR(a.stiffness, b.stiffness, 1e-9 * b.stiffness) << k;
      ++kept;
    }
  }
  EXPECT_GT(soft, 1000);
  std::printf("muscle-layer springs on the plane %d, at ligament centres %d\n", soft, kept);
  // The ligaments are mirrored: a vertex and its mirror have the same weight.
  for (int v = 0; v < 468; ++v) {
    const Vec3 p = t.rest[v];
    int mirror = -1;
    double best = 1e9;
    for (int w = 0; w < 468; ++w) {
      const double d = (t.rest[w] - Vec3(-p.x(), p.y(), p.z())).norm();
      if (d < best) {
        best = d;
        mirror = w;
      }
    }
    if (best < 1e-9) {
      EXPECT_NEAR(t.ligament_weight[v], t.ligament_weight[mirror], 1e-9) << v;
    }
  }
  TissueOptions bad;
  bad.ligaments[0].radius_m = 0;
  EXPECT_THROW(static_cast<void>(build_tissue(test::default_face(), bad)), Error);
}

TEST(Tissue, RigidMotionsStoreNoEnergy) {
  const Tissue& t = tissue_at(1);
  std::vector<Vec3> stretched = t.rest;
  for (Vec3& p : stretched) p.x() *= 1.01;
  const double u_stretch = spring_energy(t, stretched);
  EXPECT_GT(u_stretch, 0);
  // At rest only the rounding of the lengths, which the library and this file compute with
  // other optimisations.
  EXPECT_LT(spring_energy(t, t.rest), 1e-20 * u_stretch);
  std::vector<Vec3> moved = t.rest;
  for (Vec3& p : moved) p += Vec3(0.01, -0.02, 0.03);
  EXPECT_LT(spring_energy(t, moved), 1e-12 * u_stretch);
  const Mat3 R = Eigen::AngleAxisd(0.3, Vec3(1, 2, 3).normalized()).toRotationMatrix();
  std::vector<Vec3> rotated = t.rest;
  for (Vec3& p : rotated) p = R * p;
  EXPECT_LT(spring_energy(t, rotated), 1e-12 * u_stretch);
}

TEST(Tissue, InvalidOptionsNameTheField) {
  const Face& face = test::default_face();
  auto expect_bad = [&](const std::string& field, auto&& set) {
    SCOPED_TRACE(field);
    TissueOptions o;
    set(o);
    const std::string msg = error_of([&] { (void)build_tissue(face, o); });
    EXPECT_TRUE(contains(msg, field)) << msg;
  };
  expect_bad("fat_fraction", [](TissueOptions& o) { o.fat_fraction = 1.5; });
  expect_bad("fat_fraction", [](TissueOptions& o) { o.fat_fraction = 0; });
  expect_bad("fat_fraction", [](TissueOptions& o) { o.fat_fraction = std::nan(""); });
  expect_bad("fat_young_modulus_pa", [](TissueOptions& o) { o.fat_young_modulus_pa = -15e3; });
  expect_bad("muscle_young_modulus_pa", [](TissueOptions& o) { o.muscle_young_modulus_pa = -1; });
  expect_bad("skin_young_modulus_pa", [](TissueOptions& o) { o.skin_young_modulus_pa = -35e3; });
  expect_bad("density_kg_m3", [](TissueOptions& o) { o.density_kg_m3 = 0; });
  expect_bad("normal_smoothing_radius_m",
             [](TissueOptions& o) { o.normal_smoothing_radius_m = -1; });
  expect_bad("edge_share", [](TissueOptions& o) { o.edge_share = 0.9; });
  expect_bad("depth_targets.pogonion", [](TissueOptions& o) {
    o.depth_targets = {{"pogonion", -0.01}};
  });
  {
    TissueOptions o;
    o.subdivision_level = 7;
    const std::string msg = error_of([&] { (void)build_tissue(face, o); });
    EXPECT_TRUE(contains(msg, "subdivision")) << msg;
  }
}

TEST(Tissue, FaceWithoutDepthLandmarksUsesTheDefaultDepth) {
  TissueOptions o;
  o.depth_targets.clear();
  const Tissue t = build_tissue(test::default_face(), o);
  int at_default = 0;
  for (int i = 0; i < t.n; ++i) {
    EXPECT_LE(t.depth[i], o.default_depth_m + 1e-12) << i;
    at_default += std::abs(t.depth[i] - o.default_depth_m) < 1e-9;
  }
  // Only where the fold limit reduced it does the depth differ from 10 mm.
  EXPECT_EQ(at_default + static_cast<int>(t.depth_limited.size()), t.n);
  EXPECT_GT(at_default, t.n / 2);
}

}  // namespace
}  // namespace sabiom
