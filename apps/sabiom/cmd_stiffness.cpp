// `sabiom stiffness`: what holds the mouth corners back (corner stiffness, energy by term).
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/stiffness.hpp>
#include <sstream>

#include "commands.hpp"

namespace sabiom::cli {

void add_stiffness(CLI::App& app, std::function<void(std::function<int()>)> set_run) {
  auto* cmd = app.add_subcommand(
      "stiffness", "Stiffness of the mouth corners under a smile's muscles, split by force term");
  struct Args {
    FaceArgs face;
    std::string rig, muscles = "zygomaticus_major,levator_anguli_oris,risorius";
    double activation = 0.05;
    double sliding_plane_kpa = TissueOptions{}.sliding_plane_young_modulus_pa * 1e-3;
    double stress_scale = 1.0;
    bool json = false;
  };
  auto a = std::make_shared<Args>();
  a->face.add_to(*cmd, 1);
  cmd->add_option("--rig", a->rig, "Rig file (JSON); default: data/rig/default.json");
  cmd->add_option("--muscles", a->muscles,
                  "Comma-separated muscles or groups that load the corners")
      ->capture_default_str();
  cmd->add_option("--activation", a->activation, "Their activation (small: the linear regime)")
      ->check(CLI::Range(1e-6, 1.0))
      ->capture_default_str();
  cmd->add_option("--sliding-plane-kpa", a->sliding_plane_kpa,
                  "Modulus of the muscle layer along the sliding plane [kPa]; negative: no plane")
      ->capture_default_str();
  cmd->add_option("--stress-scale", a->stress_scale, "Factor on every muscle's F_max")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--json", a->json, "Print one JSON object");
  cmd->callback([=] {
    set_run([=] {
      TissueOptions to;
      to.sliding_plane_young_modulus_pa = a->sliding_plane_kpa * 1e3;
      auto tissue = std::make_shared<const Tissue>(a->face.build(to));
      Rig rig = build_rig(*tissue, load_rig_spec(a->rig.empty() ? default_rig_path() : a->rig));
      for (Muscle& m : rig.muscles) m.f_max_n *= a->stress_scale;
      CornerStiffnessOptions o;
      o.activation = a->activation;
      o.muscles.clear();
      std::stringstream list(a->muscles);
      for (std::string m; std::getline(list, m, ',');)
        if (!m.empty()) o.muscles.push_back(m);
      const CornerStiffness r = corner_stiffness(tissue, rig, o);
      if (a->json) {
        nlohmann::json terms = nlohmann::json::object();
        for (const TermEnergy& e : r.terms) terms[e.term] = e.energy_j;
        std::cout << nlohmann::json{{"force_per_side_n", r.force_per_side_n},
                                    {"corner_motion_mm", r.corner_motion_mm},
                                    {"stiffness_n_per_mm", r.stiffness_n_per_mm},
                                    {"energy_j", r.energy_j},
                                    {"energy_by_term_j", terms},
                                    {"residual_n", r.stats.residual_n},
                                    {"converged", r.stats.converged}}
                         .dump(2)
                  << "\n";
        return 0;
      }
      std::printf(
          "corners: %.3f N a side, %.3f mm in the frontal plane: %.3f N/mm (residual %.1e N)\n",
          r.force_per_side_n, r.corner_motion_mm, r.stiffness_n_per_mm, r.stats.residual_n);
      std::printf("%-16s %9s %7s %9s\n", "term", "energy_uJ", "share", "N/mm");
      for (const TermEnergy& e : r.terms) {
        const double share = r.energy_j > 0 ? e.energy_j / r.energy_j : 0;
        std::printf("%-16s %9.3f %6.1f%% %9.4f\n", e.term.c_str(), e.energy_j * 1e6, 100 * share,
                    share * r.stiffness_n_per_mm);
      }
      return 0;
    });
  });
}

}  // namespace sabiom::cli
