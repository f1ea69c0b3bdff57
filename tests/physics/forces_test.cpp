// Every force term's Jacobian against central finite differences (relative error < 1e-5).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <memory>
#include <random>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/forces.hpp>

#include "dynamics_util.hpp"

namespace sabiom {
namespace {

using ForceFn = std::function<void(const Model&, const Eigen::VectorXd&, ForceOutput)>;

// Checks J (exact) against central differences of the force at a perturbed state.
void check_jacobian(const Model& m, const Eigen::VectorXd& x, const ForceFn& fn, const char* what) {
  const int n = static_cast<int>(x.size());
  Triplets trip;
  Eigen::VectorXd f0 = Eigen::VectorXd::Zero(n);
  fn(m, x, ForceOutput{.force = &f0, .jacobian = &trip});
  Eigen::SparseMatrix<double> J(n, n);
  J.setFromTriplets(trip.begin(), trip.end());
  // (columns are read from the sparse matrix)
  const double eps = 1e-7;
  double max_err = 0, max_ref = 0;
  std::mt19937 rng(7);
  std::vector<int> cols;
  for (int k = 0; k < n; ++k)
    if (!m.tissue().fixed[k / 3]) cols.push_back(k);
  std::shuffle(cols.begin(), cols.end(), rng);
  cols.resize(std::min<std::size_t>(cols.size(), 120));
  for (int k : cols) {
    Eigen::VectorXd xp = x, xm = x;
    xp[k] += eps;
    xm[k] -= eps;
    Eigen::VectorXd fp = Eigen::VectorXd::Zero(n), fm = Eigen::VectorXd::Zero(n);
    fn(m, xp, ForceOutput{.force = &fp});
    fn(m, xm, ForceOutput{.force = &fm});
    const Eigen::VectorXd fd = (fp - fm) / (2 * eps);
    max_err = std::max(max_err, (fd - Eigen::VectorXd(J.col(k))).lpNorm<Eigen::Infinity>());
    max_ref = std::max(max_ref, fd.lpNorm<Eigen::Infinity>());
  }
  ASSERT_GT(max_ref, 0) << what;
  EXPECT_LT(max_err / max_ref, 1e-5) << what << ": max error " << max_err << " of " << max_ref;
}

// The energy a force term reports at x.
double energy_of(const Model& m, const Eigen::VectorXd& x, const ForceFn& fn) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
  double e = 0;
  fn(m, x, ForceOutput{.force = &f, .energy = &e});
  return e;
}

class ForcesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    tissue_ = test::small_tissue();
    muscle_ = test::patch_muscle(*tissue_, 61, 6e-3, true);
  }
  std::shared_ptr<Model> model(DynamicsOptions o = {}) {
    return std::make_shared<Model>(tissue_, std::vector<MuscleLoad>{muscle_}, o);
  }
  Eigen::VectorXd deformed(const Model& m, double amp) {
    State s = rest_state(m);
    std::mt19937 rng(3);
    std::normal_distribution<double> g(0, amp);
    for (int i = 0; i < m.num_nodes(); ++i)
      if (!m.tissue().fixed[i])
        for (int r = 0; r < 3; ++r) s.x[3 * i + r] += g(rng);
    return s.x;
  }
  std::shared_ptr<const Tissue> tissue_;
  MuscleLoad muscle_;
};

TEST_F(ForcesTest, SpringJacobianLinearAndBiphasic) {
  for (SpringLaw law : {SpringLaw::Linear, SpringLaw::Biphasic}) {
    DynamicsOptions o;
    o.spring_law = law;
    o.biphasic_strain = 0.02;  // so that the perturbation crosses it
    auto m = model(o);
    check_jacobian(*m, deformed(*m, 3e-4), add_spring_forces, "springs");
  }
}

TEST_F(ForcesTest, VolumeJacobianBothForms) {
  for (VolumeForm form : {VolumeForm::Gradient, VolumeForm::Paper}) {
    DynamicsOptions o;
    o.volume_form = form;
    o.volume_muscle = true;
    auto m = model(o);
    check_jacobian(*m, deformed(*m, 3e-4), add_volume_forces,
                   form == VolumeForm::Paper ? "volume (paper)" : "volume (gradient)");
  }
}

TEST_F(ForcesTest, LipContactJacobian) {
  auto m = model();
  // push the upper lip copies down through the lower ones so that the contact is active
  Eigen::VectorXd x = deformed(*m, 1e-4);
  for (std::size_t k = 0; k < m->lip_pairs.size(); ++k)
    x.segment<3>(3 * m->lip_pairs[k].first) -= 1e-4 * m->lip_normal[k];
  check_jacobian(*m, x, add_lip_contact_forces, "lip contact");
}

TEST_F(ForcesTest, LipTieJacobianAndEnergy) {
  DynamicsOptions o;
  o.lip_tie_factor = 5;
  auto m = model(o);
  ASSERT_GT(m->lip_seam_pairs, 0u);
  const Eigen::VectorXd x = deformed(*m, 3e-4);
  check_jacobian(*m, x, add_lip_tie_forces, "lip tie");
  // The tie acts across the contact normal only: moving a pair's upper copy along its normal
  // changes nothing; across it, the energy rises.
  const auto [u, l] = m->lip_pairs[0];
  const Vec3 n = m->lip_normal[0];
  auto energy = [&](const Eigen::VectorXd& xx) { return energy_of(*m, xx, add_lip_tie_forces); };
  Eigen::VectorXd rest = rest_state(*m).x, along = rest, across = rest;
  along.segment<3>(3 * u) += 1e-3 * n;
  across.segment<3>(3 * u) += 1e-3 * n.unitOrthogonal();
  EXPECT_NEAR(energy(along), 0, 1e-15);
  EXPECT_NEAR(energy(across), 0.5 * m->lip_tie_stiffness[0] * 1e-6, 1e-12);
  EXPECT_GT(m->lip_tie_stiffness[0], 0);
  o.lip_tie_factor = 0;
  EXPECT_EQ(model(o)->lip_tie_stiffness[0], 0);
}

TEST_F(ForcesTest, LipTieReleaseJacobianAndEnergy) {
  DynamicsOptions o;
  o.lip_tie_release_m = 1e-3;
  auto m = model(o);
  // Each pair parted along its normal by a different share of the release, and moved across.
  Eigen::VectorXd x = deformed(*m, 3e-4);
  for (std::size_t k = 0; k < m->lip_seam_pairs; ++k)
    x.segment<3>(3 * m->lip_pairs[k].first) +=
        (0.1 + 0.8 * static_cast<double>(k) / m->lip_seam_pairs) * 1e-3 * m->lip_normal[k];
  check_jacobian(*m, x, add_lip_tie_forces, "lip tie released");
  // Parted beyond the release the tie is gone; in contact it holds as without a release.
  const auto [u, l] = m->lip_pairs[0];
  const Vec3 n = m->lip_normal[0];
  Eigen::VectorXd rest = rest_state(*m).x, parted = rest, across = rest;
  parted.segment<3>(3 * u) += 2e-3 * n + 1e-3 * n.unitOrthogonal();
  across.segment<3>(3 * u) += 1e-3 * n.unitOrthogonal();
  EXPECT_EQ(energy_of(*m, parted, add_lip_tie_forces), 0.0);
  EXPECT_NEAR(energy_of(*m, across, add_lip_tie_forces), 0.5 * m->lip_tie_stiffness[0] * 1e-6,
              1e-12);
}

TEST_F(ForcesTest, LipBendingJacobianAndEnergy) {
  auto m = model();
  ASSERT_GT(m->bend_stiffness.size(), 0u) << "the red lip has bending stencils";
  // Skin and fascia stencils over every red-lip vertex; the coefficients annihilate translations.
  int lip_vertices = 0;
  for (LipPart p : m->tissue().face.lip) lip_vertices += p != LipPart::None;
  EXPECT_GE(m->bend_stiffness.size(), static_cast<std::size_t>(lip_vertices));
  for (std::size_t s = 0; s < m->bend_stiffness.size(); ++s) {
    double sum = 0;
    for (int a = m->bend_start[s]; a < m->bend_start[s + 1]; ++a) sum += m->bend_coef[a];
    EXPECT_NEAR(sum, 0, 1e-12);
    EXPECT_GT(m->bend_stiffness[s], 0);
  }
  check_jacobian(*m, deformed(*m, 3e-4), add_lip_bending_forces, "lip bending");
  auto energy = [&](const Eigen::VectorXd& xx) {
    return energy_of(*m, xx, add_lip_bending_forces);
  };
  Eigen::VectorXd rest = rest_state(*m).x, moved = rest, bump = rest;
  for (int i = 0; i < m->num_nodes(); ++i) moved.segment<3>(3 * i) += Vec3(1e-3, -2e-3, 5e-4);
  EXPECT_NEAR(energy(rest), 0, 1e-18);
  EXPECT_NEAR(energy(moved), 0, 1e-15) << "a translation costs nothing";
  // One lip node pushed out alone (the finest crease) costs k (1 + 1/deg) per unit^2 at least.
  const int centre = m->bend_node[m->bend_start[0]];
  bump.segment<3>(3 * centre) += Vec3(0, 0, 1e-4);
  EXPECT_GE(energy(bump), 0.5 * m->bend_stiffness[0] * 1e-8);
  DynamicsOptions o;
  o.lip_bending_factor = 0;
  EXPECT_TRUE(model(o)->bend_stiffness.empty());
  o.lip_bending_factor = -1;
  EXPECT_THROW(model(o), Error);
}

TEST_F(ForcesTest, SlidingPlaneJacobianAndEnergy) {
  auto m = model();
  const Tissue& t = m->tissue();
  int held = 0, v = -1;
  for (int i = 0; i < t.n; ++i) {
    if (t.sliding_plane_stiffness[i] > 0) {
      ++held;
      if (v < 0 && t.ligament_weight[i] == 0) v = i;
    }
  }
  ASSERT_GT(held, 0) << "fascia nodes over fixed bone are held across the plane";
  ASSERT_GE(v, 0);
  check_jacobian(*m, deformed(*m, 3e-4), add_sliding_plane_forces, "sliding plane");
  // Free along the plane, stiff across it.
  auto energy = [&](const Eigen::VectorXd& xx) {
    return energy_of(*m, xx, add_sliding_plane_forces);
  };
  const int f = t.node(Surface::Fascia, v);
  const Vec3 n = t.bone_normal[v];
  Eigen::VectorXd rest = rest_state(*m).x, along = rest, across = rest;
  along.segment<3>(3 * f) += 2e-3 * n.unitOrthogonal();
  across.segment<3>(3 * f) += 1e-3 * n;
  EXPECT_NEAR(energy(along), 0, 1e-15);
  EXPECT_NEAR(energy(across), 0.5 * t.sliding_plane_stiffness[v] * 1e-6, 1e-12);
  // Nodes on the outline and at the lip carry none.
  for (int b : t.outer_boundary) EXPECT_EQ(t.sliding_plane_stiffness[b], 0) << b;
  for (int i = 0; i < t.n; ++i) {
    if (t.face.lip[i] != LipPart::None) {
      EXPECT_EQ(t.sliding_plane_stiffness[i], 0) << i;
    }
  }
}

TEST_F(ForcesTest, RestorationJacobian) {
  auto m = model();
  check_jacobian(*m, deformed(*m, 3e-4), add_restoration_forces, "restoration");
}

TEST_F(ForcesTest, MuscleJacobian) {
  auto m = model();
  const std::vector<double> F = {1.5};
  check_jacobian(
      *m, deformed(*m, 3e-4),
      [&](const Model& mm, const Eigen::VectorXd& x, ForceOutput o) {
        add_muscle_forces(mm, x, F, o);
      },
      "muscle");
}

// Two further muscle forms: toward the line through a point along an axis, tilted forward
// (protrusion), and fibre segments under tension along a path of skin edges (the sphincter along
// the lips, MuscleSpec::contours). Their Jacobians against finite differences, and the energy
// they report against the work of their forces.
std::vector<MuscleLoad> axis_and_fibre_muscles(const Tissue& t) {
  MuscleLoad axis = test::patch_muscle(t, 61, 6e-3, true);
  axis.point = t.rest[13];
  axis.axis = Vec3(0.1, 0.2, 1).normalized();
  axis.protrusion = 0.4;
  MuscleLoad fibres;
  fibres.name = "fibres";
  // A path of skin edges from vertex 61 on: always to the neighbour farthest along +x.
  int v = 61;
  for (int q = 0; q < 6; ++q) {
    int next = -1;
    for (int w : t.topology.neighbours[v])
      if (next < 0 || t.rest[w].x() > t.rest[next].x()) next = w;
    for (Surface surf : {Surface::Skin, Surface::Fascia}) {
      fibres.segments.push_back({t.node(surf, v), t.node(surf, next)});
      fibres.segment_weights.push_back(0.1 + 0.05 * q);
    }
    v = next;
  }
  return {axis, fibres};
}

TEST_F(ForcesTest, MuscleJacobianTowardAnAxisAndAlongFibres) {
  auto m = std::make_shared<Model>(tissue_, axis_and_fibre_muscles(*tissue_), DynamicsOptions{});
  const std::vector<double> F = {1.5, 2.0};
  const Eigen::VectorXd x = deformed(*m, 3e-4);
  for (int k = 0; k < 2; ++k) {
    std::vector<double> Fk = {k == 0 ? F[0] : 0.0, k == 1 ? F[1] : 0.0};
    check_jacobian(
        *m, x,
        [&](const Model& mm, const Eigen::VectorXd& xx, ForceOutput o) {
          add_muscle_forces(mm, xx, Fk, o);
        },
        k == 0 ? "muscle toward an axis" : "muscle fibres");
  }
  // Energy: dE/dx . dir = -f . dir.
  auto energy = [&](const Eigen::VectorXd& xx) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(xx.size());
    double e = 0;
    add_muscle_forces(*m, xx, F, ForceOutput{.force = &f, .energy = &e});
    return std::make_pair(e, f);
  };
  Eigen::VectorXd dir = Eigen::VectorXd::Zero(x.size());
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 1);
  for (int i = 0; i < m->num_nodes(); ++i)
    if (!m->tissue().fixed[i])
      for (int r = 0; r < 3; ++r) dir[3 * i + r] = g(rng);
  const double h = 1e-8;
  const double dE = (energy(x + h * dir).first - energy(x - h * dir).first) / (2 * h);
  const double work = energy(x).second.dot(dir);
  ASSERT_GT(std::abs(work), 0);
  EXPECT_NEAR(dE, -work, 1e-5 * std::abs(work));
  // The fibres' forces are internal: they sum to zero.
  Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
  add_muscle_forces(*m, x, {0.0, F[1]}, ForceOutput{.force = &f});
  Vec3 total = Vec3::Zero();
  for (int i = 0; i < m->num_nodes(); ++i) total += f.segment<3>(3 * i);
  EXPECT_LT(total.norm(), 1e-12 * f.lpNorm<Eigen::Infinity>() * m->num_nodes());
  EXPECT_GT(f.lpNorm<Eigen::Infinity>(), 0.1);
  // The axis form pulls across the axis plus the protrusion share along it.
  const MuscleLoad& a = m->muscles()[0];
  f.setZero();
  add_muscle_forces(*m, x, {1.0, 0.0}, ForceOutput{.force = &f});
  double along = 0, weight = 0;
  for (std::size_t q = 0; q < a.nodes.size(); ++q) {
    along += f.segment<3>(3 * a.nodes[q]).dot(a.axis);
    weight += a.weights[q];
    EXPECT_NEAR(f.segment<3>(3 * a.nodes[q]).norm(), a.weights[q], 1e-12);
  }
  EXPECT_NEAR(along, a.protrusion * weight, 1e-12);
}

// Fibre tension follows the ascending limb of the active force-length curve
// (DynamicsOptions::fibre_active_range w = 0.5): full at and beyond the rest length, 1 - ((1 -
// s) / w)^2 at the stretch s below it, none below 1 - w. The kiss's commissures drew fibre
// segments to zero length under the constant tension (a kink in E = T l where the solves
// stalled). Checked on the fibre path shrunk about its centre, against finite differences of the
// force and the energy, on the path's own coordinates.
TEST_F(ForcesTest, FibreTensionFollowsTheForceLengthCurve) {
  const std::vector<MuscleLoad> mus = axis_and_fibre_muscles(*tissue_);
  auto m = std::make_shared<Model>(tissue_, mus, DynamicsOptions{});
  const MuscleLoad& fib = m->muscles()[1];
  const std::vector<double> F = {0.0, 2.0};
  std::vector<int> path;
  for (const auto& sg : fib.segments)
    for (int i : sg)
      if (std::find(path.begin(), path.end(), i) == path.end()) path.push_back(i);
  const Eigen::VectorXd rest = rest_state(*m).x;
  auto shrunk = [&](double s) {  // every segment's length times s
    Eigen::VectorXd x = rest;
    Vec3 c = Vec3::Zero();
    for (int i : path) c += rest.segment<3>(3 * i);
    c /= static_cast<double>(path.size());
    for (int i : path) x.segment<3>(3 * i) = c + s * (rest.segment<3>(3 * i) - c);
    return x;
  };
  auto force_of = [&](const Eigen::VectorXd& x, double* e = nullptr, Triplets* j = nullptr) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
    add_muscle_forces(*m, x, F, ForceOutput{.force = &f, .energy = e, .jacobian = j});
    return f;
  };
  // The first segment's end node 61 (skin) pulls only along its one segment: |f| = T f(s).
  const int end = fib.segments[0][0];
  const double T = F[1] * fib.segment_weights[0];
  for (const auto& [s, expected] : std::vector<std::pair<double, double>>{{1.2, 1.0},
                                                                          {1.0, 1.0},
                                                                          {0.9, 0.96},
                                                                          {0.75, 0.75},
                                                                          {0.6, 0.36},
                                                                          {0.5, 0.0},
                                                                          {0.3, 0.0}}) {
    EXPECT_NEAR(force_of(shrunk(s)).segment<3>(3 * end).norm(), T * expected, 1e-12 * T)
        << "stretch " << s;
  }
  // Jacobian and energy on the ascending limb (s = 0.7) and the plateau (s = 1.1).
  for (double s : {0.7, 1.1}) {
    const Eigen::VectorXd x = shrunk(s);
    Triplets trip;
    double e0 = 0;
    const Eigen::VectorXd f0 = force_of(x, &e0, &trip);
    Eigen::SparseMatrix<double> J(x.size(), x.size());
    J.setFromTriplets(trip.begin(), trip.end());
    double max_err = 0, max_ref = 0, energy_err = 0;
    const double eps = 1e-8;
    for (int i : path)
      for (int r = 0; r < 3; ++r) {
        const int k = 3 * i + r;
        Eigen::VectorXd xp = x, xm = x;
        xp[k] += eps;
        xm[k] -= eps;
        double ep = 0, em = 0;
        const Eigen::VectorXd fd = (force_of(xp, &ep) - force_of(xm, &em)) / (2 * eps);
        max_err = std::max(max_err, (fd - Eigen::VectorXd(J.col(k))).lpNorm<Eigen::Infinity>());
        max_ref = std::max(max_ref, fd.lpNorm<Eigen::Infinity>());
        energy_err = std::max(energy_err, std::abs((ep - em) / (2 * eps) + f0[k]));
      }
    ASSERT_GT(max_ref, 0);
    EXPECT_LT(max_err / max_ref, 1e-5) << "stretch " << s;
    EXPECT_LT(energy_err, 1e-6 * f0.lpNorm<Eigen::Infinity>()) << "stretch " << s;
  }
  // Constant tension when switched off.
  DynamicsOptions off;
  off.fibre_active_range = 0;
  auto m0 = std::make_shared<Model>(tissue_, mus, off);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(rest.size());
  add_muscle_forces(*m0, shrunk(0.3), F, ForceOutput{.force = &f});
  EXPECT_NEAR(f.segment<3>(3 * end).norm(), T, 1e-12 * T);
  off.fibre_active_range = 1.0;
  EXPECT_THROW(Model(tissue_, mus, off), Error);
}

// Solver and blow-up options out of range: an error naming the field and the value.
TEST_F(ForcesTest, SolverOptionsOutOfRangeNameTheFieldAndTheValue) {
  const std::vector<MuscleLoad> mus = axis_and_fibre_muscles(*tissue_);
  const std::vector<std::pair<const char*, void (*)(DynamicsOptions&)>> bad = {
      {"constant_max_iterations = 0", [](DynamicsOptions& o) { o.constant_max_iterations = 0; }},
      {"tangent_fallback_residual_n = -1",
       [](DynamicsOptions& o) { o.tangent_fallback_residual_n = -1; }},
      {"anderson_history = -2", [](DynamicsOptions& o) { o.anderson_history = -2; }},
      {"max_displacement_m = 0", [](DynamicsOptions& o) { o.max_displacement_m = 0; }},
      {"max_kinetic_energy_j = -3", [](DynamicsOptions& o) { o.max_kinetic_energy_j = -3; }}};
  for (const auto& [expected, edit] : bad) {
    DynamicsOptions o;
    edit(o);
    try {
      Model(tissue_, mus, o);
      ADD_FAILURE() << expected << ": accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(expected), std::string::npos) << e.what();
    }
  }
}

TEST_F(ForcesTest, MuscleFormsThatAreNotValidAreRejected) {
  std::vector<MuscleLoad> mus = axis_and_fibre_muscles(*tissue_);
  mus[0].axis = Vec3(0, 0, 2);
  EXPECT_THROW(Model(tissue_, mus, {}), Error);
  mus = axis_and_fibre_muscles(*tissue_);
  mus[0].protrusion = 1.0;
  EXPECT_THROW(Model(tissue_, mus, {}), Error);
  mus = axis_and_fibre_muscles(*tissue_);
  mus[1].segments.push_back({3, 3});
  mus[1].segment_weights.push_back(0.1);
  EXPECT_THROW(Model(tissue_, mus, {}), Error);
  mus = axis_and_fibre_muscles(*tissue_);
  mus[1].segment_weights.pop_back();
  EXPECT_THROW(Model(tissue_, mus, {}), Error);
}

TEST_F(ForcesTest, DampingJacobianInVelocity) {
  DynamicsOptions o;
  o.stiffness_damping_s = 0.03;
  auto m = model(o);
  const Eigen::VectorXd x = deformed(*m, 3e-4);
  check_jacobian(
      *m, deformed(*m, 1e-2) - rest_state(*m).x,
      [&](const Model& mm, const Eigen::VectorXd& v, ForceOutput out) {
        add_damping_forces(mm, x, v, out);
      },
      "damping");
}

TEST_F(ForcesTest, GradientFormIsTheEnergyGradient) {
  // The tissue forces (springs, volume in its gradient form, restoration, lip tie and bending)
  // and the lip contact are minus the gradient of the energy they report.
  DynamicsOptions o;
  o.volume_muscle = true;
  auto m = model(o);
  const Eigen::VectorXd x = deformed(*m, 3e-4);
  Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
  double e = 0;
  ForceOutput out{.force = &f, .energy = &e};
  add_tissue_forces(*m, x, out);
  add_lip_contact_forces(*m, x, out);
  std::mt19937 rng(11);
  Eigen::VectorXd dir = Eigen::VectorXd::Zero(x.size());
  std::normal_distribution<double> g(0, 1);
  for (int i = 0; i < m->num_nodes(); ++i)
    if (!m->tissue().fixed[i])
      for (int r = 0; r < 3; ++r) dir[3 * i + r] = g(rng);
  const double h = 1e-8;
  const double dE =
      (potential_energy(*m, x + h * dir) - potential_energy(*m, x - h * dir)) / (2 * h);
  EXPECT_NEAR(dE, -f.dot(dir), 1e-5 * std::abs(f.dot(dir)) + 1e-12);
}

TEST_F(ForcesTest, BlockJacobianHoldsTheSameMatrixAsTheTriplets) {
  // The implicit solvers assemble into the model's fixed block pattern; every term (exact and
  // definite forms, muscle layer on) must land in it with the same values as the triplets.
  DynamicsOptions o;
  o.volume_muscle = true;
  o.stiffness_damping_s = 0.02;
  auto m = model(o);
  const Eigen::VectorXd x = deformed(*m, 3e-4);
  const std::vector<double> F = {1.5};
  for (bool definite : {false, true}) {
    Triplets trip;
    BlockJacobian blocks(*m);
    Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
    ForceOutput out{.force = &f, .jacobian = &trip, .definite = definite, .blocks = &blocks};
    add_spring_forces(*m, x, out);
    add_volume_forces(*m, x, out);
    add_restoration_forces(*m, x, out);
    add_muscle_forces(*m, x, F, out);
    add_lip_contact_forces(*m, x, out);
    add_lip_tie_forces(*m, x, out);
    add_lip_bending_forces(*m, x, out);
    add_damping_forces(*m, x, x - rest_state(*m).x, out);
    const int n = static_cast<int>(x.size());
    Eigen::SparseMatrix<double> J(n, n), B(n, n);
    J.setFromTriplets(trip.begin(), trip.end());
    Triplets from_blocks;
    for (int i = 0; i < blocks.num_nodes(); ++i)
      for (int k = blocks.row_start[i]; k < blocks.row_start[i + 1]; ++k)
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c)
            from_blocks.emplace_back(3 * i + r, 3 * blocks.col[k] + c, blocks.values[k](r, c));
    B.setFromTriplets(from_blocks.begin(), from_blocks.end());
    ASSERT_GT(J.norm(), 0);
    EXPECT_LT((J - B).norm(), 1e-12 * J.norm()) << (definite ? "definite" : "exact");
    EXPECT_LT(blocks.col.size(), 60u * static_cast<std::size_t>(m->num_nodes())) << "sparse";
  }
}

// The residual's force-only path gives the forces and energy of the Jacobian path to rounding, and
// the same bits for one and two threads (level 1, the muscle layer's prisms on).
TEST(ForcesVolume, ForceOnlyPathAgreesWithTheJacobianPathAndAcrossThreads) {
  auto t = test::face_tissue(1);
  DynamicsOptions o1, o2;
  o1.threads = 1;
  o2.threads = 2;
  o1.volume_muscle = o2.volume_muscle = true;
  const Model m1(t, {}, o1), m2(t, {}, o2);
  Eigen::VectorXd x = rest_state(m1).x;
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 3e-4);
  for (int i = 0; i < m1.num_nodes(); ++i)
    if (!t->fixed[i])
      for (int r = 0; r < 3; ++r) x[3 * i + r] += g(rng);
  auto forces = [&](const Model& m, bool jacobian, double& e) {
    Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
    Triplets trip;
    e = 0;
    add_volume_forces(
        m, x, ForceOutput{.force = &f, .energy = &e, .jacobian = jacobian ? &trip : nullptr});
    return f;
  };
  double e1 = 0, e2 = 0, ej = 0;
  const Eigen::VectorXd f1 = forces(m1, false, e1), f2 = forces(m2, false, e2),
                        fj = forces(m1, true, ej);
  ASSERT_GT(f1.lpNorm<Eigen::Infinity>(), 0);
  EXPECT_EQ(f1, f2) << "one and two threads differ";
  EXPECT_EQ(e1, e2);
  EXPECT_LT((f1 - fj).lpNorm<Eigen::Infinity>(), 1e-12 * f1.lpNorm<Eigen::Infinity>());
  EXPECT_NEAR(e1, ej, 1e-12 * std::abs(ej));
  EXPECT_GT(ej, 0);
}

}  // namespace
}  // namespace sabiom
