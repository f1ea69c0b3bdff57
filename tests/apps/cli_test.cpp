// Tests for the `sabiom` command line: `info` and `tissue`, and its error handling.

#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <sabiom/core/version.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <string>

#include "test_util.hpp"

namespace sabiom {
namespace {

namespace fs = std::filesystem;
using test::cli;
using test::contains;
using test::run_command;
using test::shell_quote;

nlohmann::json run_info_json(const std::string& args) {
  const auto r = run_command(cli("info --json " + args));
  EXPECT_EQ(r.exit_code, 0) << r.output();
  try {
    return nlohmann::json::parse(r.out);
  } catch (const nlohmann::json::exception& e) {
    ADD_FAILURE() << "not JSON (" << e.what() << "): " << r.out;
    return {};
  }
}

// One version, CMake's project(): the library, the command line and the .glb generator.
TEST(Cli, VersionIsTheProjectVersion) {
  EXPECT_STREQ(version(), SABIOM_PROJECT_VERSION);
  const auto r = run_command(cli("--version"));
  EXPECT_EQ(r.exit_code, 0) << r.output();
  EXPECT_EQ(r.out, std::string("sabiom ") + SABIOM_PROJECT_VERSION + "\n");
}

TEST(Cli, InfoJsonLevel0) {
  const nlohmann::json j = run_info_json("--subdivide 0");
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("skin_vertices"), 486);
  EXPECT_EQ(j.at("landmark_vertices"), 468);
  EXPECT_EQ(j.at("seam_pairs"), 9);
  EXPECT_EQ(j.at("skin_triangles"), 916);
  EXPECT_EQ(j.at("nodes"), 1458);
  EXPECT_EQ(j.at("subdivision_level"), 0);
  ASSERT_TRUE(j.at("free_nodes").is_number_integer());
  EXPECT_GT(j.at("free_nodes").get<int>(), 0);
  EXPECT_EQ(j.at("free_nodes").get<int>() + j.at("fixed_nodes").get<int>(), 1458);
  const auto& springs = j.at("springs");
  ASSERT_TRUE(springs.at("total").is_number_integer());
  int sum = 0;
  for (const auto& [kind, count] : springs.items()) {
    if (kind != "total") sum += count.get<int>();
  }
  EXPECT_EQ(springs.at("total").get<int>(), sum);
  EXPECT_EQ(springs.at("fat_vertical"), 486);
  EXPECT_EQ(springs.at("skin_edge").get<int>() * 2, springs.at("fat_diagonal").get<int>());
  ASSERT_TRUE(j.contains("prisms"));
  EXPECT_EQ(j.at("prisms").at("total"), 2 * 916);
  const double mass = j.at("mass_kg").get<double>();
  EXPECT_GT(mass, 0.1);
  EXPECT_LT(mass, 0.6);
  const double edge = j.at("mean_edge_m").get<double>();
  EXPECT_GT(edge, 1e-3);  // about 9 mm at level 0
  EXPECT_LT(edge, 20e-3);
  const double dmin = j.at("depth_min_m").get<double>(), dmax = j.at("depth_max_m").get<double>();
  EXPECT_GT(dmin, 0);
  EXPECT_LT(dmin, dmax);
  EXPECT_LT(dmax, 0.05);
}

TEST(Cli, InfoJsonLevel2) {
  const nlohmann::json j = run_info_json("--subdivide 2");
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("landmark_vertices"), 468);
  const int n = j.at("skin_vertices").get<int>();
  EXPECT_GE(n, 7000);
  EXPECT_LE(n, 7800);
  EXPECT_EQ(j.at("nodes"), 3 * n);
  EXPECT_EQ(j.at("subdivision_level"), 2);
  EXPECT_EQ(j.at("seam_pairs"), 39);
}

TEST(Cli, InfoText) {
  const auto r = run_command(cli("info --subdivide 0"));
  EXPECT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.out, "486 vertices")) << r.out;
  EXPECT_TRUE(contains(r.out, "916 triangles")) << r.out;
}

TEST(Cli, TissueWritesTheThreeSurfaces) {
  const fs::path dir = test::fresh_tmp_dir() / "out";  // created by the command
  const auto r = run_command(cli("tissue --out " + shell_quote(dir.string()) + " --subdivide 0"));
  ASSERT_EQ(r.exit_code, 0) << r.output();
  TriMesh meshes[3];
  int k = 0;
  for (const char* name : {"skin", "fascia", "bone"}) {
    SCOPED_TRACE(name);
    for (const char* ext : {".ply", ".obj"}) {
      const std::string path = (dir / (std::string(name) + ext)).string();
      ASSERT_TRUE(fs::exists(path)) << path;
      const TriMesh m = load_mesh(path);
      EXPECT_EQ(m.num_vertices(), 486);
      EXPECT_EQ(m.num_triangles(), 916);
      if (std::string(ext) == ".ply") meshes[k] = m;
    }
    ++k;
  }
  // The skin is the default face (float precision); bone lies about 1 cm under it.
  const Face& face = test::default_face();
  EXPECT_EQ(meshes[0].triangles, face.skin.triangles);
  double mean_depth = 0;
  for (int i = 0; i < 486; ++i) {
    EXPECT_LT((meshes[0].positions[i] - face.skin.positions[i]).norm(), 1e-6) << i;
    mean_depth += (meshes[0].positions[i] - meshes[2].positions[i]).norm() / 486;
  }
  EXPECT_GT(mean_depth, 2e-3);
  EXPECT_LT(mean_depth, 20e-3);
  const std::string summary = test::read_file(dir / "tissue.json");
  const auto j = nlohmann::json::parse(summary, nullptr, false);
  ASSERT_FALSE(j.is_discarded()) << summary;
  EXPECT_EQ(j.at("skin_vertices"), 486);
}

TEST(Cli, MissingFaceFileIsNamed) {
  const std::string missing = (test::fresh_tmp_dir() / "no_such_face.obj").string();
  const auto r = run_command(cli("info --face " + shell_quote(missing)));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.err, missing)) << r.output();
}

TEST(Cli, FaceWithoutMediaPipeTopologyNeedsLandmarks) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "tri.obj").string();
  test::write_file(path, "v 0 0 0\nv 0.01 0 0\nv 0 0.01 0\nf 1 2 3\n");
  const auto r = run_command(cli("info --face " + shell_quote(path)));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.err, "--landmarks")) << r.output();
}

TEST(Cli, UserMediaPipeFace) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string path = (dir / "canonical.obj").string();
  write_obj(path, test::canonical_mesh());
  const nlohmann::json j = run_info_json("--subdivide 0 --face " + shell_quote(path));
  ASSERT_TRUE(j.is_object());
  EXPECT_EQ(j.at("skin_vertices"), 486);
  EXPECT_EQ(j.at("seam_pairs"), 9);
  EXPECT_EQ(j.at("source"), path);
}

TEST(Cli, BadCommandLines) {
  {
    const auto r = run_command(cli("info --subdivide 9"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(contains(r.output(), "--subdivide")) << r.output();
    EXPECT_TRUE(contains(r.output(), "9")) << r.output();
  }
  {
    const auto r = run_command(cli("info --no-such-option"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(contains(r.output(), "--no-such-option")) << r.output();
  }
  {
    const auto r = run_command(cli("frobnicate"));  // not a subcommand
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(contains(r.output(), "subcommand")) << r.output();
  }
  {
    const auto r = run_command(cli(""));  // a subcommand is required
    EXPECT_NE(r.exit_code, 0);
    EXPECT_FALSE(r.output().empty());
  }
  {
    const auto r = run_command(cli("tissue --subdivide 0"));  // --out is required
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(contains(r.output(), "--out")) << r.output();
  }
  {
    const auto r = run_command(cli("info --scale -1"));
    EXPECT_NE(r.exit_code, 0);
    EXPECT_TRUE(contains(r.output(), "--scale")) << r.output();
  }
}

TEST(Cli, UnwritableOutputFolder) {
  const fs::path dir = test::fresh_tmp_dir();
  const std::string file = (dir / "a_file").string();
  test::write_file(file, "x");
  const std::string out = file + "/sub";
  const auto r = run_command(cli("tissue --subdivide 0 --out " + shell_quote(out)));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.err, out)) << r.output();
}

TEST(Cli, MissingFaceAssetMentionsSetupScript) {
  const auto r = run_command("SABIOM_FACE_MESH_DIR=/nonexistent " + cli("info --subdivide 0"));
  EXPECT_NE(r.exit_code, 0);
  EXPECT_TRUE(contains(r.err, "setup.sh")) << r.output();
  EXPECT_TRUE(contains(r.err, "/nonexistent")) << r.output();
}

TEST(Cli, Version) {
  const auto r = run_command(cli("--version"));
  EXPECT_EQ(r.exit_code, 0) << r.output();
  EXPECT_TRUE(contains(r.output(), "sabiom")) << r.output();
}

}  // namespace
}  // namespace sabiom
