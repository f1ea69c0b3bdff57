// Tests for the default face (the MediaPipe canonical mesh with the lips cut apart), its
// subdivision and loading user faces.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mediapipe.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/tissue/face.hpp>
#include <set>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::contains;
using test::error_of;

// The boundary loop that holds no seam vertex (the face outline) and the one that does (the
// mouth opening). Fails the test unless there are exactly these two.
struct Loops {
  std::vector<int> outer, mouth;
};
Loops split_loops(const Face& face, const Topology& topo) {
  std::set<int> seam;
  for (const auto& [u, l] : face.seam_pairs) {
    seam.insert(u);
    seam.insert(l);
  }
  Loops loops;
  EXPECT_EQ(topo.boundary_loops.size(), 2u);
  for (const auto& loop : topo.boundary_loops) {
    const bool has_seam =
        std::any_of(loop.begin(), loop.end(), [&](int v) { return seam.count(v); });
    (has_seam ? loops.mouth : loops.outer) = loop;
  }
  EXPECT_FALSE(loops.outer.empty());
  EXPECT_FALSE(loops.mouth.empty());
  return loops;
}

// The mouth loop is exactly the seam copies plus the two inner corners 78 and 308.
void expect_mouth_loop(const Face& face, const std::vector<int>& mouth) {
  std::set<int> expected = {78, 308};
  for (const auto& [u, l] : face.seam_pairs) {
    expected.insert(u);
    expected.insert(l);
  }
  const std::set<int> got(mouth.begin(), mouth.end());
  EXPECT_EQ(got.size(), mouth.size()) << "the mouth loop visits a vertex twice";
  EXPECT_EQ(got, expected);
}

void expect_seam_pairs(const Face& face, double tol) {
  std::set<int> used;
  for (const auto& [u, l] : face.seam_pairs) {
    ASSERT_GE(u, 0);
    ASSERT_LT(u, face.skin.num_vertices());
    ASSERT_GE(l, 0);
    ASSERT_LT(l, face.skin.num_vertices());
    EXPECT_NE(u, l);
    EXPECT_TRUE(used.insert(u).second) << "vertex " << u << " in two seam pairs";
    EXPECT_TRUE(used.insert(l).second) << "vertex " << l << " in two seam pairs";
    EXPECT_LE((face.skin.positions[u] - face.skin.positions[l]).norm(), tol) << u << " " << l;
    EXPECT_EQ(face.lip[u], LipPart::Upper) << "upper seam copy " << u;
    EXPECT_EQ(face.lip[l], LipPart::Lower) << "lower seam copy " << l;
  }
}

TEST(DefaultFace, CountsAfterTheLipCut) {
  const Face& face = test::default_face();
  EXPECT_TRUE(face.mediapipe_topology);
  EXPECT_EQ(face.subdivision_level, 0);
  EXPECT_EQ(face.landmark_vertices, 468);
  EXPECT_EQ(face.skin.num_vertices(), 486);  // 468 + 18 seam copies
  EXPECT_EQ(face.seam_pairs.size(), 9u);
  EXPECT_EQ(face.skin.num_triangles(), 916);  // 898 - 18 bridging + 2 x 18 strip triangles
  EXPECT_EQ(face.skin.uv.size(), 486u);
  EXPECT_EQ(face.lip.size(), 486u);
  EXPECT_TRUE(contains(face.source, test::default_face_dir())) << face.source;
  // The seam copies are the vertices after the landmarks.
  for (const auto& [u, l] : face.seam_pairs) {
    EXPECT_GE(u, 468);
    EXPECT_GE(l, 468);
  }
  for (const auto& lm : mediapipe::kNamedLandmarks) {
    ASSERT_TRUE(face.landmarks.count(lm.name)) << lm.name;
    EXPECT_EQ(face.landmarks.at(lm.name), lm.index) << lm.name;
  }
  validate_geometry(face.skin, "default face");
}

TEST(DefaultFace, IsManifoldWithOutlineAndMouthOpening) {
  const Face& face = test::default_face();
  const Topology topo = build_topology(face.skin.triangles, face.skin.num_vertices(), "face");
  ASSERT_EQ(topo.boundary_loops.size(), 2u);
  const Loops loops = split_loops(face, topo);
  expect_mouth_loop(face, loops.mouth);
  EXPECT_EQ(loops.mouth.size(), 20u);
  // The outline is the canonical mesh's single boundary loop.
  const TriMesh& canon = test::canonical_mesh();
  const Topology ct = build_topology(canon.triangles, canon.num_vertices(), "canonical");
  ASSERT_EQ(ct.boundary_loops.size(), 1u);
  EXPECT_EQ(std::set<int>(loops.outer.begin(), loops.outer.end()),
            std::set<int>(ct.boundary_loops[0].begin(), ct.boundary_loops[0].end()));
  // No vertex is left without triangles.
  for (int v = 0; v < face.skin.num_vertices(); ++v) EXPECT_FALSE(topo.vertex_tris[v].empty()) << v;
}

TEST(DefaultFace, SeamCopiesCoincideAndSplitUpperFromLower) {
  const Face& face = test::default_face();
  ASSERT_EQ(face.seam_pairs.size(), 9u);
  expect_seam_pairs(face, 0.0);
  const TriMesh& canon = test::canonical_mesh();
  const Topology topo = build_topology(face.skin.triangles, face.skin.num_vertices(), "face");
  auto adjacent = [&](int a, int b) {
    const auto& nb = topo.neighbours[a];
    return std::binary_search(nb.begin(), nb.end(), b);
  };
  for (std::size_t k = 0; k < face.seam_pairs.size(); ++k) {
    const auto [u, l] = face.seam_pairs[k];
    const int cu = mediapipe::kInnerUpperLip[k + 1], cl = mediapipe::kInnerLowerLip[k + 1];
    // Halfway between the inner contours.
    const Vec3 mid = 0.5 * (canon.positions[cu] + canon.positions[cl]);
    EXPECT_LT((face.skin.positions[u] - mid).norm(), 1e-12) << k;
    // The upper copy belongs to the upper lip's triangles only, the lower copy to the lower's.
    EXPECT_TRUE(adjacent(u, cu)) << k;
    EXPECT_TRUE(adjacent(l, cl)) << k;
    for (int v : mediapipe::kInnerLowerLip) {
      if (v != 78 && v != 308) {
        EXPECT_FALSE(adjacent(u, v)) << u << " " << v;
      }
    }
    for (int v : mediapipe::kInnerUpperLip) {
      if (v != 78 && v != 308) {
        EXPECT_FALSE(adjacent(l, v)) << l << " " << v;
      }
    }
    EXPECT_FALSE(adjacent(u, l));
  }
  // The inner upper and lower contours are no longer joined.
  for (int a : mediapipe::kInnerUpperLip) {
    for (int b : mediapipe::kInnerLowerLip) {
      if (a == 78 || a == 308 || b == 78 || b == 308) continue;
      EXPECT_FALSE(adjacent(a, b)) << a << " " << b;
    }
  }
}

TEST(DefaultFace, LipPartsAndLandmarkPositions) {
  const Face& face = test::default_face();
  EXPECT_EQ(face.lip[0], LipPart::Upper);    // labrale superius
  EXPECT_EQ(face.lip[13], LipPart::Upper);   // stomion, upper
  EXPECT_EQ(face.lip[17], LipPart::Lower);   // labrale inferius
  EXPECT_EQ(face.lip[14], LipPart::Lower);   // stomion, lower
  EXPECT_EQ(face.lip[61], LipPart::Corner);  // cheilion
  EXPECT_EQ(face.lip[291], LipPart::Corner);
  EXPECT_EQ(face.lip[78], LipPart::Corner);
  EXPECT_EQ(face.lip[308], LipPart::Corner);
  EXPECT_EQ(face.lip[10], LipPart::None);   // forehead
  EXPECT_EQ(face.lip[1], LipPart::None);    // nose tip
  EXPECT_EQ(face.lip[152], LipPart::None);  // menton
  for (std::size_t k = 1; k + 1 < mediapipe::kInnerUpperLip.size(); ++k) {
    EXPECT_EQ(face.lip[mediapipe::kInnerUpperLip[k]], LipPart::Upper);
    EXPECT_EQ(face.lip[mediapipe::kInnerLowerLip[k]], LipPart::Lower);
  }
  // The stomion landmarks are about 5.8 mm apart in the canonical face.
  const double gap = (face.skin.positions[13] - face.skin.positions[14]).norm();
  std::cout << "stomion 13-14 distance " << gap * 1e3 << " mm\n";
  EXPECT_GT(gap, 5e-3);
  EXPECT_LT(gap, 7e-3);
  // The landmark vertices keep their canonical positions, except the inner mouth corners, which
  // the cut moves out of the canonical mesh's fold.
  const TriMesh& canon = test::canonical_mesh();
  for (int v = 0; v < 468; ++v) {
    if (v == 78 || v == 308) continue;
    EXPECT_EQ(face.skin.positions[v], canon.positions[v]) << v;
    EXPECT_EQ(face.skin.uv[v], canon.uv[v]) << v;
  }
  for (int c : {78, 308}) {
    const double moved = (face.skin.positions[c] - canon.positions[c]).norm();
    EXPECT_LT(moved, 5e-3) << c;
  }
  // Mirror symmetry survives the cut: the corners are mirror images.
  EXPECT_NEAR(face.skin.positions[78].x(), -face.skin.positions[308].x(), 1e-6);
  EXPECT_NEAR(face.skin.positions[78].y(), face.skin.positions[308].y(), 1e-6);
}

// --- Subdivision

struct LevelCounts {
  int level, vertices, seam_pairs;
};

void check_subdivided(const Face& coarse, const Face& fine, const LevelCounts& c,
                      bool interpolating) {
  SCOPED_TRACE("level " + std::to_string(c.level));
  EXPECT_EQ(fine.subdivision_level, c.level);
  EXPECT_EQ(fine.skin.num_vertices(), c.vertices);
  EXPECT_EQ(fine.skin.num_triangles(), 916 << (2 * c.level));
  EXPECT_EQ(fine.seam_pairs.size(), static_cast<std::size_t>(c.seam_pairs));
  EXPECT_EQ(fine.skin.uv.size(), fine.skin.positions.size());
  EXPECT_EQ(fine.lip.size(), fine.skin.positions.size());
  EXPECT_EQ(fine.landmark_vertices, 468);
  EXPECT_EQ(fine.landmarks, coarse.landmarks);
  EXPECT_TRUE(fine.mediapipe_topology);
  if (interpolating) {
    // Every coarse vertex keeps its exact position (and so do the landmarks).
    int moved = 0;
    for (int v = 0; v < coarse.skin.num_vertices(); ++v) {
      moved += fine.skin.positions[v] != coarse.skin.positions[v];
    }
    EXPECT_EQ(moved, 0);
  }
  for (int v = 0; v < coarse.skin.num_vertices(); ++v) {
    ASSERT_EQ(fine.skin.uv[v], coarse.skin.uv[v]) << v;
    ASSERT_EQ(fine.lip[v], coarse.lip[v]) << v;
  }
  for (std::size_t k = 0; k < coarse.seam_pairs.size(); ++k) {
    EXPECT_EQ(fine.seam_pairs[k], coarse.seam_pairs[k]);  // old pairs are kept, in order
  }
  const Topology topo = build_topology(fine.skin.triangles, fine.skin.num_vertices(), "fine");
  ASSERT_EQ(topo.boundary_loops.size(), 2u);
  const Loops loops = split_loops(fine, topo);
  expect_mouth_loop(fine, loops.mouth);
  EXPECT_EQ(loops.mouth.size(), static_cast<std::size_t>(2 * c.seam_pairs + 2));
  expect_seam_pairs(fine, 1e-12);
  validate_geometry(fine.skin, "fine", 1e-14);
}

TEST(Subdivision, ButterflyLevels1To3) {
  const Face& face = test::default_face();
  const std::vector<LevelCounts> counts = {{1, 1888, 19}, {2, 7440, 39}, {3, 29536, 79}};
  Face prev = face;
  for (const LevelCounts& c : counts) {
    Face fine = subdivide(prev, 1);
    // Subdividing once more equals subdividing the base `level` times.
    if (c.level <= 2) {
      const Face direct = subdivide(face, c.level);
      EXPECT_EQ(direct.skin.positions, fine.skin.positions);
      EXPECT_EQ(direct.skin.triangles, fine.skin.triangles);
    }
    check_subdivided(prev, fine, c, true);
    for (int v = 0; v < 468; ++v) ASSERT_EQ(fine.skin.positions[v], face.skin.positions[v]) << v;
    if (c.level == 2) {
      EXPECT_GE(fine.skin.num_vertices(), 7000);
      EXPECT_LE(fine.skin.num_vertices(), 7800);
    }
    prev = std::move(fine);
  }
}

TEST(Subdivision, LoopMovesInteriorVerticesAndKeepsCounts) {
  const Face& face = test::default_face();
  const Face b1 = subdivide(face, 1, SubdivisionScheme::Butterfly);
  const Face l1 = subdivide(face, 1, SubdivisionScheme::Loop);
  check_subdivided(face, l1, {1, 1888, 19}, false);
  EXPECT_EQ(l1.skin.triangles, b1.skin.triangles);  // same connectivity
  const Topology topo = build_topology(face.skin.triangles, face.skin.num_vertices(), "face");
  int interior = 0, moved = 0;
  for (int v = 0; v < face.skin.num_vertices(); ++v) {
    if (topo.on_boundary[v]) continue;
    ++interior;
    moved += (l1.skin.positions[v] - face.skin.positions[v]).norm() > 1e-7;
  }
  std::cout << "Loop level 1 moved " << moved << " of " << interior << " interior vertices\n";
  EXPECT_GT(moved, interior * 9 / 10);
  // Loop smooths: the new vertices differ from Butterfly's, but stay close (< 5 mm).
  double largest = 0;
  int differ = 0;
  for (int v = face.skin.num_vertices(); v < l1.skin.num_vertices(); ++v) {
    const double d = (l1.skin.positions[v] - b1.skin.positions[v]).norm();
    largest = std::max(largest, d);
    differ += d > 1e-9;
  }
  EXPECT_GT(differ, 0);
  EXPECT_LT(largest, 5e-3);
  const Face l2 = subdivide(face, 2, SubdivisionScheme::Loop);
  check_subdivided(l1, l2, {2, 7440, 39}, false);
}

TEST(Subdivision, LevelZeroIsIdentityAndBadLevelsThrow) {
  const Face& face = test::default_face();
  const Face same = subdivide(face, 0);
  EXPECT_EQ(same.skin.positions, face.skin.positions);
  EXPECT_EQ(same.skin.triangles, face.skin.triangles);
  EXPECT_EQ(same.seam_pairs, face.seam_pairs);
  EXPECT_THROW((void)subdivide(face, -1), Error);
  const std::string msg = error_of([&] { (void)subdivide(face, 5); });
  EXPECT_TRUE(contains(msg, "5")) << msg;
}

// --- Loading user faces

// A flat n x n grid of vertices 3 cm apart in the z = 0 plane, facing +z (from 3 x 3 on, at
// least the 5 cm across that load_face asks of a face).
TriMesh grid(int n) {
  TriMesh m;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) m.positions.emplace_back(0.03 * i, 0.03 * j, 0.0);
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i, b = a + 1, c = a + n, d = c + 1;
      m.triangles.push_back({a, b, d});
      m.triangles.push_back({a, d, c});
    }
  }
  return m;
}

TEST(LoadFace, MediaPipeObjNeedsNoLandmarks) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "canonical.obj").string();
  write_obj(path, test::canonical_mesh());
  const Face face = load_face(path);
  const Face& def = test::default_face();
  EXPECT_TRUE(face.mediapipe_topology);
  EXPECT_EQ(face.source, path);
  EXPECT_EQ(face.skin.num_vertices(), 486);
  EXPECT_EQ(face.skin.num_triangles(), 916);
  EXPECT_EQ(face.seam_pairs, def.seam_pairs);
  EXPECT_EQ(face.skin.triangles, def.skin.triangles);
  EXPECT_EQ(face.lip, def.lip);
  EXPECT_EQ(face.landmarks, def.landmarks);
  for (int v = 0; v < face.skin.num_vertices(); ++v) {
    EXPECT_LT((face.skin.positions[v] - def.skin.positions[v]).norm(), 1e-8) << v;
  }
  // The same face in centimetres, with --scale 0.01, plus an extra landmark.
  TriMesh cm = test::canonical_mesh();
  for (Vec3& p : cm.positions) p *= 100.0;
  const std::string cm_path = (dir / "canonical_cm.ply").string();
  write_ply(cm_path, cm);
  const std::string lm_path = (dir / "extra.json").string();
  test::write_file(lm_path, R"({"nose_bridge": 6})");
  const Face f2 = load_face(cm_path, lm_path, 0.01);
  EXPECT_TRUE(f2.mediapipe_topology);
  EXPECT_EQ(f2.skin.num_vertices(), 486);
  EXPECT_EQ(f2.landmarks.at("nose_bridge"), 6);
  EXPECT_EQ(f2.landmarks.at("cheilion_right"), 61);
  EXPECT_NEAR((f2.skin.positions[61] - f2.skin.positions[291]).norm(), 0.049, 0.003);
}

TEST(LoadFace, OtherMeshNeedsLandmarkFile) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "grid.obj").string();
  write_obj(path, grid(5));
  const std::string msg = error_of([&] { (void)load_face(path); });
  EXPECT_TRUE(contains(msg, path)) << msg;
  EXPECT_TRUE(contains(msg, "--landmarks")) << msg;

  const std::string lm_path = (dir / "grid.json").string();
  test::write_file(lm_path, R"({"forehead": 0, "pogonion": 24, "cheek_right": 12})");
  const Face face = load_face(path, lm_path);
  EXPECT_FALSE(face.mediapipe_topology);
  EXPECT_EQ(face.skin.num_vertices(), 25);
  EXPECT_EQ(face.skin.num_triangles(), 32);
  EXPECT_EQ(face.landmark_vertices, 25);
  EXPECT_TRUE(face.seam_pairs.empty());
  ASSERT_EQ(face.lip.size(), 25u);
  for (LipPart p : face.lip) EXPECT_EQ(p, LipPart::None);
  EXPECT_EQ(face.landmarks.size(), 3u);
  EXPECT_EQ(face.landmarks.at("pogonion"), 24);
  EXPECT_EQ(face.skin.positions[24], Vec3(0.12, 0.12, 0));
  // A user face subdivides too (one boundary loop, no seam).
  const Face fine = subdivide(face, 1);
  EXPECT_EQ(fine.skin.num_vertices(), 25 + 56);
  EXPECT_EQ(fine.landmarks.at("pogonion"), 24);
  EXPECT_EQ(fine.skin.positions[24], face.skin.positions[24]);
}

TEST(LoadFace, BadInputsNameTheFile) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string grid_path = (dir / "grid.obj").string();
  write_obj(grid_path, grid(3));
  {
    SCOPED_TRACE("landmark index out of range");
    const std::string lm = (dir / "out_of_range.json").string();
    test::write_file(lm, R"({"forehead": 9})");  // 9 vertices: [0, 9)
    const std::string msg = error_of([&] { (void)load_face(grid_path, lm); });
    EXPECT_TRUE(contains(msg, lm)) << msg;
    EXPECT_TRUE(contains(msg, "forehead")) << msg;
    EXPECT_TRUE(contains(msg, "out of range")) << msg;
  }
  {
    SCOPED_TRACE("landmark index out of range for a MediaPipe face");
    const std::string obj = (dir / "canonical.obj").string();
    write_obj(obj, test::canonical_mesh());
    const std::string lm = (dir / "mp_out_of_range.json").string();
    test::write_file(lm, R"({"extra": 468})");
    const std::string msg = error_of([&] { (void)load_face(obj, lm); });
    EXPECT_TRUE(contains(msg, lm)) << msg;
  }
  {
    SCOPED_TRACE("NaN coordinate");
    const std::string obj = (dir / "nan.obj").string();
    test::write_file(obj, "v 0 0 0\nv 1 0 0\nv nan 1 0\nf 1 2 3\n");
    const std::string lm = (dir / "nan.json").string();
    test::write_file(lm, R"({"forehead": 0})");
    const std::string msg = error_of([&] { (void)load_face(obj, lm); });
    EXPECT_TRUE(contains(msg, obj)) << msg;
  }
  {
    SCOPED_TRACE("edge shared by three triangles");
    const std::string obj = (dir / "fin.obj").string();
    test::write_file(obj,
                     "v 0 0 0\nv 1 0 0\nv 0.5 1 0\nv 0.5 -1 0\nv 0.5 0 1\n"
                     "f 1 2 3\nf 2 1 4\nf 1 2 5\n");
    const std::string lm = (dir / "fin.json").string();
    test::write_file(lm, R"({"forehead": 0})");
    const std::string msg = error_of([&] { (void)load_face(obj, lm); });
    EXPECT_TRUE(contains(msg, obj)) << msg;
    EXPECT_TRUE(contains(msg, "non-manifold")) << msg;
  }
  {
    SCOPED_TRACE("bow-tie vertex");
    const std::string obj = (dir / "bowtie.obj").string();
    test::write_file(obj, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv -1 0 0\nv -1 -1 0\nf 1 2 3\nf 1 4 5\n");
    const std::string lm = (dir / "bowtie.json").string();
    test::write_file(lm, R"({"forehead": 0})");
    const std::string msg = error_of([&] { (void)load_face(obj, lm); });
    EXPECT_TRUE(contains(msg, obj)) << msg;
    EXPECT_TRUE(contains(msg, "non-manifold")) << msg;
  }
  {
    SCOPED_TRACE("degenerate triangle");
    const std::string obj = (dir / "degenerate.obj").string();
    test::write_file(obj, "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n");
    const std::string lm = (dir / "degenerate.json").string();
    test::write_file(lm, R"({"forehead": 0})");
    const std::string msg = error_of([&] { (void)load_face(obj, lm); });
    EXPECT_TRUE(contains(msg, obj)) << msg;
    EXPECT_TRUE(contains(msg, "degenerate")) << msg;
  }
  {
    SCOPED_TRACE("missing file");
    const std::string obj = (dir / "missing.obj").string();
    const std::string msg = error_of([&] { (void)load_face(obj); });
    EXPECT_TRUE(contains(msg, obj)) << msg;
  }
}

TEST(LoadFace, MediaPipeFaceNeeds468Vertices) {
  const std::string msg = error_of([] { (void)mediapipe_face(grid(4), "grid4"); });
  EXPECT_TRUE(contains(msg, "grid4")) << msg;
  EXPECT_TRUE(contains(msg, "468")) << msg;
}

}  // namespace
}  // namespace sabiom
