// `sabiom info` and `sabiom tissue`: the face and its layered tissue.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/tissue/face.hpp>

#include "commands.hpp"

namespace sabiom::cli {

void FaceArgs::add_to(CLI::App& app, int default_level) {
  subdivide = default_level;
  app.add_option("--face", face, "Skin surface (OBJ, PLY, glTF, GLB); default: MediaPipe face");
  app.add_option("--landmarks", landmarks,
                 "Landmark file (JSON: names to vertex indices) for a face without MediaPipe "
                 "topology");
  app.add_option("--scale", scale, "Factor from file units to metres (0.01 for centimetres)")
      ->check(CLI::PositiveNumber);
  app.add_option("--subdivide", subdivide, "Subdivision level")
      ->check(CLI::Range(0, 3))
      ->capture_default_str();
}

Tissue FaceArgs::build(TissueOptions o) const {
  const Face base = face.empty() ? load_default_face() : load_face(face, landmarks, scale);
  o.subdivision_level = subdivide;
  return build_tissue(base, o);
}

namespace {

nlohmann::json summary_json(const Tissue& t) {
  const TissueSummary s = summarize(t);
  nlohmann::json springs = nlohmann::json::object();
  for (int k = 0; k < static_cast<int>(SpringKind::Count); ++k) {
    springs[to_string(static_cast<SpringKind>(k))] = s.springs_by_kind[k];
  }
  springs["total"] = s.springs;
  return {
      {"source", t.face.source},
      {"subdivision_level", t.face.subdivision_level},
      {"skin_vertices", s.skin_vertices},
      {"landmark_vertices", s.landmark_vertices},
      {"seam_pairs", s.seam_pairs},
      {"skin_triangles", s.skin_triangles},
      {"nodes", s.nodes},
      {"nodes_per_surface",
       {{"skin", s.nodes_per_surface[0]},
        {"fascia", s.nodes_per_surface[1]},
        {"bone", s.nodes_per_surface[2]}}},
      {"free_nodes", s.free_nodes},
      {"fixed_nodes", s.fixed_nodes},
      {"springs", springs},
      {"prisms",
       {{"fat", s.fat_prisms},
        {"muscle", s.muscle_prisms},
        {"total", s.fat_prisms + s.muscle_prisms}}},
      {"mass_kg", s.mass_kg},
      {"free_mass_kg", s.free_mass_kg},
      {"fat_volume_m3", s.fat_volume_m3},
      {"muscle_volume_m3", s.muscle_volume_m3},
      {"mean_edge_m", s.mean_edge_m},
      {"depth_min_m", s.depth_min_m},
      {"depth_max_m", s.depth_max_m},
  };
}

void print_summary(const Tissue& t) {
  const TissueSummary s = summarize(t);
  std::printf("face            %s (subdivision level %d)\n", t.face.source.c_str(),
              t.face.subdivision_level);
  std::printf("skin            %d vertices (%d landmark vertices, %d seam pairs), %d triangles\n",
              s.skin_vertices, s.landmark_vertices, s.seam_pairs, s.skin_triangles);
  std::printf("nodes           %d (skin %d, fascia %d, bone %d): %d free, %d fixed\n", s.nodes,
              s.nodes_per_surface[0], s.nodes_per_surface[1], s.nodes_per_surface[2], s.free_nodes,
              s.fixed_nodes);
  std::printf("springs         %d:", s.springs);
  for (int k = 0; k < static_cast<int>(SpringKind::Count); ++k) {
    std::printf(" %s %d", to_string(static_cast<SpringKind>(k)), s.springs_by_kind[k]);
  }
  std::printf("\nprisms          fat %d (%.1f cm^3), muscle %d (%.1f cm^3)\n", s.fat_prisms,
              s.fat_volume_m3 * 1e6, s.muscle_prisms, s.muscle_volume_m3 * 1e6);
  std::printf("mass            %.4f kg (free nodes %.4f kg)\n", s.mass_kg, s.free_mass_kg);
  std::printf("mean edge       %.2f mm\n", s.mean_edge_m * 1e3);
  std::printf("tissue depth    %.2f - %.2f mm\n", s.depth_min_m * 1e3, s.depth_max_m * 1e3);
}

}  // namespace

void add_info(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand("info", "Print the counts of the face and its tissue");
  auto args = std::make_shared<FaceArgs>();
  auto json = std::make_shared<bool>(false);
  args->add_to(*cmd, 0);
  cmd->add_flag("--json", *json, "Print one JSON object");
  cmd->callback([=] {
    set_run([=] {
      const Tissue t = args->build();
      if (*json) {
        std::cout << summary_json(t).dump(2) << "\n";
      } else {
        print_summary(t);
      }
      return 0;
    });
  });
}

void add_tissue(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand("tissue", "Write the skin, fascia and bone surfaces (PLY, OBJ)");
  auto args = std::make_shared<FaceArgs>();
  auto out = std::make_shared<std::string>();
  args->add_to(*cmd, 1);
  cmd->add_option("--out", *out, "Output folder")->required();
  cmd->callback([=] {
    set_run([=] {
      const Tissue t = args->build();
      std::error_code ec;
      std::filesystem::create_directories(*out, ec);
      if (ec) throw file_error(*out, "cannot create output folder: " + ec.message());
      print_summary(t);
      for (auto [s, name] : {std::pair{Surface::Skin, "skin"}, std::pair{Surface::Fascia, "fascia"},
                             std::pair{Surface::Bone, "bone"}}) {
        const TriMesh m = t.surface(s);
        const std::string base = *out + "/" + name;
        write_ply(base + ".ply", m, true, std::string("SABiom ") + name + " surface, metres");
        write_obj(base + ".obj", m, std::string("SABiom ") + name + " surface, metres");
        std::printf("wrote %s.ply and %s.obj\n", base.c_str(), base.c_str());
      }
      std::ofstream js(*out + "/tissue.json");
      js << summary_json(t).dump(2) << "\n";
      if (!js) throw file_error(*out + "/tissue.json", "cannot write");
      std::printf("wrote %s/tissue.json\n", out->c_str());
      return 0;
    });
  });
}

}  // namespace sabiom::cli
