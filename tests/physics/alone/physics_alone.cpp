// The physics layer alone: this program links sabiom::physics and nothing above it (no readers,
// rig, renderer or photographs). It builds a face-sized curved sheet of skin, the layered tissue
// under it, a model with a zygomaticus major pulling each mouth corner up and out toward its
// origin on the cheekbone, and steps backward Euler for half a second: the corners must rise and
// widen, the motion stay finite, and the state be bit-identical with one and two threads.
#include <cmath>
#include <cstdio>
#include <memory>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <vector>

namespace {

using namespace sabiom;

// A 100 mm x 100 mm patch of a vertical cylinder of radius 90 mm (+z out of the face), on a grid
// of 21 x 21 vertices.
Face sheet_face() {
  constexpr int kSide = 21;
  constexpr double kHalf_m = 0.05, kRadius_m = 0.09;
  Face face;
  for (int r = 0; r < kSide; ++r) {
    for (int c = 0; c < kSide; ++c) {
      const double x = -kHalf_m + 2 * kHalf_m * c / (kSide - 1);
      const double y = -kHalf_m + 2 * kHalf_m * r / (kSide - 1);
      const double a = x / kRadius_m;
      face.skin.positions.emplace_back(kRadius_m * std::sin(a), y, kRadius_m * (std::cos(a) - 1));
    }
  }
  for (int r = 0; r + 1 < kSide; ++r) {
    for (int c = 0; c + 1 < kSide; ++c) {
      // The diagonals mirror each other across x = 0, so that the two sides are mirror images.
      const int v = r * kSide + c;
      if (2 * c + 1 < kSide - 1) {
        face.skin.triangles.push_back({v, v + 1, v + kSide});
        face.skin.triangles.push_back({v + 1, v + kSide + 1, v + kSide});
      } else {
        face.skin.triangles.push_back({v, v + 1, v + kSide + 1});
        face.skin.triangles.push_back({v, v + kSide + 1, v + kSide});
      }
    }
  }
  face.landmark_vertices = face.skin.num_vertices();
  face.lip.assign(face.skin.positions.size(), LipPart::None);
  face.source = "physics_alone sheet";
  return face;
}

// The free skin nodes within `radius_m` of `centre_m`, pulled toward the bone point nearest
// `origin_m`, their shares following their masses.
MuscleLoad zygomaticus(const Tissue& t, const Vec3& centre_m, const Vec3& origin_m, double radius_m,
                       const char* name) {
  MuscleLoad mu;
  mu.name = name;
  mu.toward_point = true;
  int origin = 0;
  for (int v = 0; v < t.n; ++v) {
    const Vec3& b = t.rest[t.node(Surface::Bone, v)];
    if ((b - origin_m).norm() < (t.rest[t.node(Surface::Bone, origin)] - origin_m).norm())
      origin = v;
  }
  mu.point = t.rest[t.node(Surface::Bone, origin)];
  double sum = 0;
  for (int v = 0; v < t.n; ++v) {
    const double d = (t.rest[v] - centre_m).norm();
    if (d < radius_m && !t.fixed[v]) {
      mu.nodes.push_back(v);
      mu.weights.push_back((1 - d / radius_m) * t.mass[v]);
      sum += mu.weights.back();
    }
  }
  for (double& w : mu.weights) w /= sum;
  return mu;
}

// The mean skin position of a muscle's nodes.
Vec3 mean_position(const MuscleLoad& mu, const Eigen::VectorXd& x) {
  Vec3 p = Vec3::Zero();
  for (int v : mu.nodes) p += x.segment<3>(3 * v);
  return p / static_cast<double>(mu.nodes.size());
}

struct Run {
  State state;
  Vec3 left_rest, left_end, right_rest, right_end;
};

Run smile(int threads) {
  TissueOptions to;
  to.ligaments = {};
  to.depth_targets = {};
  auto tissue = std::make_shared<const Tissue>(build_tissue(sheet_face(), to));
  const Tissue& t = *tissue;
  std::vector<MuscleLoad> muscles{
      zygomaticus(t, Vec3(0.025, -0.02, 0), Vec3(0.045, 0.02, 0), 0.008, "zygomaticus_major_L"),
      zygomaticus(t, Vec3(-0.025, -0.02, 0), Vec3(-0.045, 0.02, 0), 0.008, "zygomaticus_major_R")};
  DynamicsOptions o;
  o.threads = threads;
  auto model = std::make_shared<const Model>(tissue, muscles, o);
  Simulator sim(model);
  Run run{rest_state(*model), {}, {}, {}, {}};
  run.left_rest = mean_position(muscles[0], run.state.x);
  run.right_rest = mean_position(muscles[1], run.state.x);
  const Controls controls{{0.4, 0.4}};  // N, a strong smile's zygomaticus force
  for (int s = 0; s < 30; ++s) (void)sim.step(run.state, controls);
  run.left_end = mean_position(muscles[0], run.state.x);
  run.right_end = mean_position(muscles[1], run.state.x);
  return run;
}

}  // namespace

int main() {
  const Run one = smile(1);
  const Run two = smile(2);
  const Vec3 dl = (one.left_end - one.left_rest) * 1e3, dr = (one.right_end - one.right_rest) * 1e3;
  std::printf(
      "physics alone: %d nodes; left corner moved (%.3f, %.3f, %.3f) mm, right (%.3f, "
      "%.3f, %.3f) mm after %.3f s\n",
      static_cast<int>(one.state.x.size() / 3), dl.x(), dl.y(), dl.z(), dr.x(), dr.y(), dr.z(),
      one.state.time_s);
  bool ok = one.state.x.allFinite() && one.state.v.allFinite();
  // Up and outward on each side, by more than a tenth of a millimetre, and the two sides alike
  // within a tenth of the motion (the tetrahedra of the prisms follow the node numbers, not the
  // mirror).
  const Vec3 mirrored_dr(-dr.x(), dr.y(), dr.z());
  ok = ok && dl.y() > 0.1 && dr.y() > 0.1 && dl.x() > 0.1 && dr.x() < -0.1;
  ok = ok && (dl - mirrored_dr).norm() < 0.1 * dl.norm();
  const bool same = state_hash(one.state) == state_hash(two.state);
  std::printf("physics alone: state hash %s with 1 and 2 threads\n", same ? "equal" : "DIFFERENT");
  ok = ok && same;
  std::printf("physics alone: %s\n", ok ? "ok" : "FAIL");
  return ok ? 0 : 1;
}
