// The README's library example: load the default face, build the tissue (level 0 for speed) and
// the default muscle rig, activate the left zygomaticus major, take 30 backward Euler steps and
// write the skin surface. Usage: example_basic OUTPUT_FOLDER
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sabiom/core/error.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s OUTPUT_FOLDER\n", argv[0]);
    return 2;
  }
  try {
    using namespace sabiom;
    TissueOptions options;
    options.subdivision_level = 0;
    auto tissue = std::make_shared<const Tissue>(build_tissue(load_default_face(), options));
    const Rig rig = default_rig(*tissue);  // data/rig/default.json fitted to this face
    std::printf("rig: %s\n", default_rig_path().c_str());

    DynamicsOptions dynamics;
    dynamics.integrator = Integrator::BackwardEuler;
    dynamics.time_step_s = 0.01;
    auto model = rig.model(tissue, dynamics);
    Simulator sim(model);
    State state = rest_state(*model);

    std::vector<double> activation(rig.muscles.size(), 0.0);
    activation[rig.find("zygomaticus_major.L")] = 0.8;  // input force = 0.8 x F_max
    const Controls controls = make_controls(rig, activation);
    for (int step = 0; step < 30; ++step) sim.step(state, controls);

    std::vector<Vec3> positions(tissue->num_nodes());
    for (int i = 0; i < tissue->num_nodes(); ++i) positions[i] = state.x.segment<3>(3 * i);
    const Vec3 corner = (positions[291] - tissue->rest[291]) * 1e3;
    std::printf("t = %.2f s: left mouth corner (291) moved (%.2f, %.2f, %.2f) mm\n", state.time_s,
                corner.x(), corner.y(), corner.z());

    std::filesystem::create_directories(argv[1]);
    const std::string path = std::string(argv[1]) + "/skin.ply";
    write_ply(path, tissue->surface(Surface::Skin, &positions));
    std::printf("wrote %s\n", path.c_str());
    return corner.y() > 0 ? 0 : 1;  // the smile muscle raises the corner
  } catch (const sabiom::Error& e) {
    std::fprintf(stderr, "error: %s\n", e.what());
    return 1;
  }
}
