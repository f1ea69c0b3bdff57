#include <omp.h>

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <sabiom/physics/forces.hpp>
#include <stdexcept>
#include <type_traits>
#include <vector>

namespace sabiom {

namespace {

inline Vec3 node(const Eigen::VectorXd& x, int i) { return x.segment<3>(3 * i); }

inline Mat3 skew(const Vec3& u) {
  Mat3 s;
  s << 0, -u.z(), u.y(), u.z(), 0, -u.x(), -u.y(), u.x(), 0;
  return s;
}

inline bool wants_jacobian(const ForceOutput& out) {
  return out.jacobian != nullptr || out.blocks != nullptr;
}

void add_block(const ForceOutput& out, int i, int j, const Mat3& b) {
  if (out.blocks) out.blocks->add(i, j, b);
  if (out.jacobian) {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) out.jacobian->emplace_back(3 * i + r, 3 * j + c, b(r, c));
  }
}

// The blocks of a force between nodes i and j (f_j = -f_i) whose d f_i / d x_i is -H.
void add_pair_blocks(const ForceOutput& out, int i, int j, const Mat3& H) {
  add_block(out, i, i, -H);
  add_block(out, j, j, -H);
  add_block(out, i, j, H);
  add_block(out, j, i, H);
}

struct SpringEval {
  double tension;  // T [N], positive when stretched
  double slope;    // dT/dl [N/m]
  double energy;   // [J]
};

// Both branches computed, then selected: no branch, so that the spring loop vectorises.
inline SpringEval spring_law(const DynamicsOptions& o, const Spring& s, double l) {
  const double c = s.stiffness, l0 = s.rest_length;
  const double ext = l - l0;
  const double ec = o.biphasic_strain * l0, beyond = ext - ec, cf = c * o.biphasic_factor;
  const bool stiff = static_cast<bool>(static_cast<int>(o.spring_law == SpringLaw::Biphasic) &
                                       static_cast<int>(ext > ec));
  const double t_stiff = c * ec + cf * beyond, t_linear = c * ext;
  const double e_stiff = 0.5 * c * ec * ec + c * ec * beyond + 0.5 * cf * beyond * beyond;
  const double e_linear = 0.5 * c * ext * ext;
  return {stiff ? t_stiff : t_linear, stiff ? cf : c, stiff ? e_stiff : e_linear};
}

}  // namespace

double spring_energy(const DynamicsOptions& o, const Spring& s, double length) {
  return spring_law(o, s, length).energy;
}

BlockJacobian::BlockJacobian(const Model& m) {
  const Tissue& t = m.tissue();
  const int N = t.num_nodes();
  std::vector<std::vector<int>> adj(N);
  auto couple = [&](int i, int j) {
    adj[i].push_back(j);
    adj[j].push_back(i);
  };
  for (int i = 0; i < N; ++i) adj[i].push_back(i);
  for (const Spring& s : t.springs) couple(s.i, s.j);
  for (const Prism& p : t.prisms)
    for (int a = 0; a < 6; ++a)
      for (int b = a + 1; b < 6; ++b) couple(p.nodes[a], p.nodes[b]);
  for (const auto& [u, l] : m.lip_pairs) couple(u, l);
  for (const MuscleLoad& mu : m.muscles())
    for (const auto& [i, j] : mu.segments) couple(i, j);
  for (std::size_t st = 0; st + 1 < m.bend_start.size(); ++st)
    for (int a = m.bend_start[st]; a < m.bend_start[st + 1]; ++a)
      for (int b = a + 1; b < m.bend_start[st + 1]; ++b) couple(m.bend_node[a], m.bend_node[b]);
  row_start.assign(N + 1, 0);
  for (int i = 0; i < N; ++i) {
    auto& r = adj[i];
    std::sort(r.begin(), r.end());
    r.erase(std::unique(r.begin(), r.end()), r.end());
    row_start[i + 1] = row_start[i] + static_cast<int>(r.size());
  }
  col.reserve(row_start[N]);
  for (const auto& r : adj) col.insert(col.end(), r.begin(), r.end());
  values.assign(col.size(), Mat3::Zero());
}

void BlockJacobian::set_zero() { std::fill(values.begin(), values.end(), Mat3::Zero()); }

int BlockJacobian::slot(int i, int j) const {
  const auto b = col.begin() + row_start[i], e = col.begin() + row_start[i + 1];
  const auto it = std::lower_bound(b, e, j);
  return it != e && *it == j ? static_cast<int>(it - col.begin()) : -1;
}

void BlockJacobian::add(int i, int j, const Mat3& b) {
  const int k = slot(i, j);
  assert(k >= 0 && "block outside the model's pattern");
  if (k < 0) throw std::logic_error("BlockJacobian::add: block outside the model's pattern");
  values[k] += b;
}

namespace {

// Per node, the sum of its springs' forces (fx, fy, fz: on each spring's first node), in the
// incidence order whatever the thread count.
void gather_spring_forces(const Model& m, const double* fx, const double* fy, const double* fz,
                          Eigen::VectorXd& f, int threads) {
  const int N = m.num_nodes();
#pragma omp parallel for schedule(static) num_threads(threads) if (N > 4096)
  for (int i = 0; i < N; ++i) {
    double sx = 0, sy = 0, sz = 0;
    for (int q = m.incidence_start[i]; q < m.incidence_start[i + 1]; ++q) {
      // incidence_oriented: k where the node is the spring's first end, ~k at its second
      const int e = m.incidence_oriented[q];
      const int k = e >= 0 ? e : ~e;
      const double sign = e >= 0 ? 1.0 : -1.0;
      sx += sign * fx[k];
      sy += sign * fy[k];
      sz += sign * fz[k];
    }
    f[3 * i] += sx;
    f[3 * i + 1] += sy;
    f[3 * i + 2] += sz;
  }
}

void add_spring_jacobian(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  const DynamicsOptions& o = m.options();
  for (const Spring& s : m.tissue().springs) {
    const Vec3 d = node(x, s.i) - node(x, s.j);
    const double l = d.norm();
    if (l <= 0) continue;
    const Vec3 u = d / l;
    const SpringEval e = spring_law(o, s, l);
    const Mat3 uu = u * u.transpose();
    double transverse = e.tension / l;
    if (out.definite && transverse < 0) transverse = 0;
    const Mat3 H = out.isotropic ? Mat3(e.slope * Mat3::Identity())
                                 : Mat3(e.slope * uu + transverse * (Mat3::Identity() - uu));
    add_pair_blocks(out, s.i, s.j, H);
  }
}

}  // namespace

void add_spring_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  const auto& springs = m.tissue().springs;
  const int S = static_cast<int>(springs.size());
  const DynamicsOptions& o = m.options();
  // Per-spring force on its first node, evaluated in parallel, then gathered per node in a
  // fixed order, so the result is bit-identical for any number of threads.
  // Scratch kept per calling thread, not allocated per call: a fresh vector of this size (1 MB at
  // level 1) makes the allocator grow and trim its heap every time, and its page faults cost as
  // much as the springs (docs/BENCHMARKS.md, force evaluation).
  // (Named through pointers inside the parallel loops: there a thread_local name would be the
  // worker thread's own, empty, buffer.)
  thread_local std::vector<double> fs_buffer, es_buffer;
  if (fs_buffer.size() < 3 * static_cast<std::size_t>(S)) fs_buffer.resize(3 * S);
  if (out.energy && es_buffer.size() < static_cast<std::size_t>(S)) es_buffer.resize(S);
  // Structure of arrays (the x, y and z components of the springs' forces), so that the loop
  // below runs on the vector units.
  double* const fx = fs_buffer.data();
  double* const fy = fx + S;
  double* const fz = fy + S;
  double* const es = es_buffer.data();
  const double* const xp = x.data();
  const Spring* const sp = springs.data();
  const bool energy = out.energy != nullptr;
  const int threads = m.options().threads > 0 ? m.options().threads : omp_get_max_threads();
  // Blocks of springs, each vectorised on its own: a spring takes the same path (vector lanes or
  // the block's scalar remainder) whatever the thread count, so the bits do not depend on it.
  constexpr int kBlock = 256;
  const int blocks = (S + kBlock - 1) / kBlock;
  auto block = [&](int b, auto with_energy) {
    const int k1 = std::min(S, (b + 1) * kBlock);
#pragma omp simd
    for (int k = b * kBlock; k < k1; ++k) {
      const Spring& s = sp[k];
      const double dx = xp[3 * s.i] - xp[3 * s.j];
      const double dy = xp[3 * s.i + 1] - xp[3 * s.j + 1];
      const double dz = xp[3 * s.i + 2] - xp[3 * s.j + 2];
      const double l = std::sqrt(dx * dx + dy * dy + dz * dz);
      const SpringEval e = spring_law(o, s, l);
      const double g = -e.tension / (l > 0 ? l : 1.0);  // (l = 0: d = 0, no force)
      fx[k] = g * dx;
      fy[k] = g * dy;
      fz[k] = g * dz;
      if constexpr (decltype(with_energy)::value) es[k] = e.energy;
    }
  };
#pragma omp parallel for schedule(static) num_threads(threads) if (S > 4096)
  for (int b = 0; b < blocks; ++b) {
    if (energy) {
      block(b, std::true_type{});
    } else {
      block(b, std::false_type{});
    }
  }
  gather_spring_forces(m, fx, fy, fz, *out.force, threads);
  if (energy) {
    double e = 0;
    for (int k = 0; k < S; ++k) e += es[k];
    *out.energy += e;
  }
  if (wants_jacobian(out)) add_spring_jacobian(m, x, out);
}

namespace {

// One prism's state at x: its corners, their centroid, the volume's change and gradient, and (the
// paper's form) its top and bottom triangles' normals.
struct PrismState {
  std::array<Vec3, 6> p;   // corners [m]
  Vec3 c = Vec3::Zero();   // centroid [m]
  double dV = 0;           // volume less the rest volume [m^3]
  std::array<Vec3, 6> g;   // d volume / d corner [m^2]
  Vec3 wt = Vec3::Zero();  // top triangle's (away from the bone) edge cross product [m^2]
  Vec3 wb = Vec3::Zero();  // bottom triangle's [m^2]
  Vec3 nt = Vec3::Zero();  // top unit normal
  Vec3 nb = Vec3::Zero();  // bottom unit normal, toward the bone
};

PrismState prism_state(const Model& m, const Eigen::VectorXd& x, int e, bool paper) {
  const Prism& pr = m.tissue().prisms[e];
  PrismState s;
  for (int k = 0; k < 6; ++k) {
    s.p[k] = node(x, pr.nodes[k]);
    s.c += s.p[k];
  }
  s.c /= 6.0;
  // Volume and its gradient (local corners 0..5).
  double V = 0;
  s.g.fill(Vec3::Zero());
  for (const auto& tet : m.prism_tet_local[e]) {
    const int a = tet[0], b = tet[1], cc = tet[2], d = tet[3];
    const Vec3 e1 = s.p[b] - s.p[a], e2 = s.p[cc] - s.p[a], e3 = s.p[d] - s.p[a];
    V += e1.cross(e2).dot(e3) / 6.0;
    const Vec3 gb = e2.cross(e3) / 6.0, gc = e3.cross(e1) / 6.0, gd = e1.cross(e2) / 6.0;
    s.g[b] += gb;
    s.g[cc] += gc;
    s.g[d] += gd;
    s.g[a] -= gb + gc + gd;
  }
  s.dV = V - pr.rest_volume;
  if (paper) {
    s.wt = (s.p[1] - s.p[0]).cross(s.p[2] - s.p[0]);
    s.wb = (s.p[4] - s.p[3]).cross(s.p[5] - s.p[3]);
    s.nt = s.wt.normalized();
    s.nb = -s.wb.normalized();
  }
  return s;
}

// Hessian of the prism volume, H[a][b] = d g_a / d p_b, summed over its tets.
void prism_volume_hessian(const Model& m, int e, const PrismState& s,
                          std::array<std::array<Mat3, 6>, 6>& H) {
  for (auto& row : H) row.fill(Mat3::Zero());
  for (const auto& tet : m.prism_tet_local[e]) {
    const int id[4] = {tet[0], tet[1], tet[2], tet[3]};
    const Vec3 e1 = s.p[id[1]] - s.p[id[0]], e2 = s.p[id[2]] - s.p[id[0]],
               e3 = s.p[id[3]] - s.p[id[0]];
    Mat3 h[4][4];
    for (auto& row : h)
      for (auto& b : row) b.setZero();
    h[1][2] = -skew(e3) / 6.0;
    h[1][3] = skew(e2) / 6.0;
    h[2][1] = skew(e3) / 6.0;
    h[2][3] = -skew(e1) / 6.0;
    h[3][1] = -skew(e2) / 6.0;
    h[3][2] = skew(e1) / 6.0;
    for (int a = 1; a < 4; ++a) h[a][0] = -(h[a][1] + h[a][2] + h[a][3]);
    for (int b = 0; b < 4; ++b) h[0][b] = -(h[1][b] + h[2][b] + h[3][b]);
    for (int a = 0; a < 4; ++a)
      for (int b = 0; b < 4; ++b) H[id[a]][id[b]] += h[a][b];
  }
}

// d n / d corner for the top (corners 0,1,2) and bottom (3,4,5) triangles.
Mat3 normal_derivative(const Vec3& w, const Vec3& a, const Vec3& b, const Vec3& c2, int which) {
  const double len = w.norm();
  const Vec3 n = w / len;
  const Mat3 P = (Mat3::Identity() - n * n.transpose()) / len;
  const Vec3 u = which == 0 ? Vec3(c2 - b) : which == 1 ? Vec3(a - c2) : Vec3(b - a);
  return Mat3(P * skew(u));
}

// The Jacobian blocks of prism e's volume and shape forces.
void add_prism_jacobian(const Model& m, int e, const PrismState& s, bool paper, ForceOutput out) {
  const Prism& pr = m.tissue().prisms[e];
  const double k1 = m.k1[e], k2 = m.k2[e], kE = m.k1_energy[e];
  std::array<std::array<Mat3, 6>, 6> H;
  if (!out.definite && !paper && s.dV != 0) prism_volume_hessian(m, e, s, H);
  for (int i = 0; i < 6; ++i) {
    const Vec3 ni = i < 3 ? s.nt : s.nb;
    for (int j = 0; j < 6; ++j) {
      Mat3 J;
      if (out.definite || out.isotropic) {
        J = -kE * s.g[i] * s.g[j].transpose();
      } else if (!paper) {
        J = -kE * s.g[i] * s.g[j].transpose();
        if (s.dV != 0) J += -kE * s.dV * H[i][j];
      } else {
        J = -k1 * ni * s.g[j].transpose();
        const bool same = (i < 3) == (j < 3);
        if (same && s.dV != 0) {
          const int base = i < 3 ? 0 : 3;
          const Mat3 D = normal_derivative(i < 3 ? s.wt : s.wb, s.p[base], s.p[base + 1],
                                           s.p[base + 2], j - base);
          J += -k1 * s.dV * (i < 3 ? D : Mat3(-D));
        }
      }
      J -= k2 * ((i == j ? 1.0 : 0.0) - 1.0 / 6.0) * Mat3::Identity();
      add_block(out, pr.nodes[i], pr.nodes[j], J);
    }
  }
}

}  // namespace

void add_volume_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  const auto& prisms = m.tissue().prisms;
  const int P = static_cast<int>(prisms.size());
  const bool paper = m.options().volume_form == VolumeForm::Paper;
  Eigen::VectorXd& f = *out.force;
  double energy = 0;
  for (int e = 0; e < P; ++e) {
    const double k1 = m.k1[e], k2 = m.k2[e], kE = m.k1_energy[e];
    if (k1 == 0 && k2 == 0 && kE == 0) continue;
    const Prism& pr = prisms[e];
    const PrismState s = prism_state(m, x, e, paper);
    for (int k = 0; k < 6; ++k) {
      const Vec3 dev = s.p[k] - s.c - m.prism_rest_offset[6 * e + k];
      const Vec3 q = paper ? Vec3(k1 * s.dV * (k < 3 ? s.nt : s.nb)) : Vec3(kE * s.dV * s.g[k]);
      f.segment<3>(3 * pr.nodes[k]) += -q - k2 * dev;
      energy += 0.5 * k2 * dev.squaredNorm();
    }
    energy += 0.5 * kE * s.dV * s.dV;
    if (wants_jacobian(out)) add_prism_jacobian(m, e, s, paper, out);
  }
  if (out.energy) *out.energy += energy;
}

void add_restoration_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  const Tissue& t = m.tissue();
  double energy = 0;
  for (int i = 0; i < t.num_nodes(); ++i) {
    const double k = m.restoration[i];
    if (k == 0 || t.fixed[i]) continue;
    // The anchor rides on the bone beneath (the jaw's tissue is restored toward the opened jaw).
    const Vec3 d = node(x, i) - rest_anchor(m, x, i);
    out.force->segment<3>(3 * i) -= k * d;
    energy += 0.5 * k * d.squaredNorm();
    if (wants_jacobian(out)) add_block(out, i, i, -k * Mat3::Identity());
  }
  if (out.energy) *out.energy += energy;
}

namespace {

// A muscle's loads on its nodes at activation force Fk: toward its point (or the line through it)
// or along fixed directions.
void add_muscle_loads(const Model& m, const Eigen::VectorXd& x, const MuscleLoad& mu, double Fk,
                      ForceOutput out, double& energy) {
  // An origin on the mandible moves with the jaw: its point and directions with the carrier.
  Vec3 point = mu.point;
  Mat3 turn = Mat3::Identity();
  const bool carried = mu.carrier_vertex >= 0 && !m.carrier.empty();
  if (carried) {
    point = carried_point(m, x, mu.carrier_vertex, mu.point);
    turn = carrier_rotation(m, x, mu.carrier_vertex);
  }
  for (std::size_t q = 0; q < mu.nodes.size(); ++q) {
    const int i = mu.nodes[q];
    const double a = Fk * mu.weights[q];
    if (mu.toward_point) {
      // Toward the point, or toward the line through it along the axis: r is the offset
      // across the axis (P r, P = I - axis axis^T), E = a (c |P r| - p axis.x) with
      // c = sqrt(1 - p^2), so f = a (c d + p axis) and df/dx = -(a c / |P r|)(P - d d^T).
      const bool along = mu.axis.squaredNorm() > 0;
      Vec3 r = point - node(x, i);
      if (along) r -= r.dot(mu.axis) * mu.axis;
      const double len = r.norm();
      if (len < 1e-9) continue;
      const Vec3 d = r / len;
      const double p = along ? mu.protrusion : 0.0;
      const double c = std::sqrt(1 - p * p);
      out.force->segment<3>(3 * i) += a * (c * d + p * mu.axis);
      energy += a * (c * len - p * mu.axis.dot(node(x, i)));
      if (wants_jacobian(out)) {
        Mat3 P = Mat3::Identity();
        if (along) P -= mu.axis * mu.axis.transpose();
        add_block(out, i, i, -(a * c / len) * (P - d * d.transpose()));
      }
    } else {
      const Vec3 dir = carried ? Vec3(turn * mu.directions[q]) : mu.directions[q];
      out.force->segment<3>(3 * i) += a * dir;
      energy -= a * dir.dot(node(x, i));
    }
  }
}

// Fibre segments under tension T f(l / l0), f the ascending limb of the active force-length
// curve (DynamicsOptions::fibre_active_range w): f = 1 - ((1 - s) / w)^2 for s = l / l0 in
// (1 - w, 1), 1 above, 0 below. E = T l0 P(s) with P' = f: P = w (2/3 - a + a^3 / 3),
// a = (1 - s) / w, below the rest length, P = 2w/3 + s - 1 above; with w = 0, E = T l.
// f_i = -T f u, f_j = T f u (u from j to i), and
// df_i/dx_i = -(T f' / l0) u u^T - (T f / l)(I - u u^T), both parts definite (f' >= 0).
void add_fibre_segments(const Model& m, const Eigen::VectorXd& x, const MuscleLoad& mu, double Fk,
                        ForceOutput out, double& energy) {
  const double w = m.options().fibre_active_range;
  for (std::size_t q = 0; q < mu.segments.size(); ++q) {
    const auto [i, j] = mu.segments[q];
    const double T = Fk * mu.segment_weights[q];
    const Vec3 d = node(x, i) - node(x, j);
    const double l = d.norm();
    if (l < 1e-12 || T == 0) continue;
    double fl = 1, dfl = 0, l0 = 0;  // f, df/ds
    if (w > 0) {
      l0 = (m.tissue().rest[i] - m.tissue().rest[j]).norm();
      const double s = l / l0, a = (1 - s) / w;
      if (s <= 1 - w) continue;  // no active tension, no energy
      if (s < 1) {
        fl = 1 - a * a;
        dfl = 2 * a / w;
        energy += T * l0 * w * (2.0 / 3.0 - a + a * a * a / 3);
      } else {
        energy += T * l0 * (2 * w / 3 + s - 1);
      }
    } else {
      energy += T * l;
    }
    const Vec3 u = d / l;
    out.force->segment<3>(3 * i) -= T * fl * u;
    out.force->segment<3>(3 * j) += T * fl * u;
    if (wants_jacobian(out)) {
      const Mat3 uu = u * u.transpose();
      Mat3 H = (T * fl / l) * (Mat3::Identity() - uu);
      if (dfl > 0) H += (T * dfl / l0) * uu;
      add_pair_blocks(out, i, j, H);
    }
  }
}

}  // namespace

void add_muscle_forces(const Model& m, const Eigen::VectorXd& x, const std::vector<double>& F,
                       ForceOutput out) {
  const auto& muscles = m.muscles();
  double energy = 0;
  for (std::size_t k = 0; k < muscles.size(); ++k) {
    const double Fk = k < F.size() ? F[k] : 0.0;
    if (Fk == 0) continue;
    add_muscle_loads(m, x, muscles[k], Fk, out, energy);
    add_fibre_segments(m, x, muscles[k], Fk, out, energy);
  }
  if (out.energy) *out.energy += energy;
}

void add_damping_forces(const Model& m, const Eigen::VectorXd& x, const Eigen::VectorXd& v,
                        ForceOutput out) {
  const Tissue& t = m.tissue();
  const double alpha = m.options().mass_damping_per_s;
  for (int i = 0; i < t.num_nodes(); ++i) {
    const double g = alpha * t.mass[i];
    out.force->segment<3>(3 * i) -= g * v.segment<3>(3 * i);
    if (wants_jacobian(out) && g != 0) add_block(out, i, i, -g * Mat3::Identity());
  }
  const double beta = m.options().stiffness_damping_s;
  if (beta > 0) {
    for (const Spring& s : t.springs) {
      const Vec3 d = node(x, s.i) - node(x, s.j);
      const double l = d.norm();
      if (l <= 0) continue;
      const Vec3 u = d / l;
      const double rate = u.dot(v.segment<3>(3 * s.i) - v.segment<3>(3 * s.j));
      const Vec3 fi = -beta * s.stiffness * rate * u;
      out.force->segment<3>(3 * s.i) += fi;
      out.force->segment<3>(3 * s.j) -= fi;
      if (wants_jacobian(out)) {
        const Mat3 H = beta * s.stiffness * u * u.transpose();
        add_pair_blocks(out, s.i, s.j, H);
      }
    }
  }
}

void add_lip_contact_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  if (!m.options().lip_contact) return;
  double energy = 0;
  for (std::size_t k = 0; k < m.lip_pairs.size(); ++k) {
    const auto [u, l] = m.lip_pairs[k];
    const Vec3& n = m.lip_normal[k];
    const double kc = m.lip_stiffness[k];
    const double g = (node(x, u) - node(x, l)).dot(n);
    const bool active = g < 0;
    if (active) {
      out.force->segment<3>(3 * u) -= kc * g * n;
      out.force->segment<3>(3 * l) += kc * g * n;
      energy += 0.5 * kc * g * g;
    }
    if (wants_jacobian(out)) {
      // Always emitted (zero when apart) so that the sparsity pattern does not change.
      const Mat3 H = out.isotropic ? Mat3(kc * Mat3::Identity())
                     : active      ? Mat3(kc * n * n.transpose())
                                   : Mat3::Zero();
      add_pair_blocks(out, u, l, H);
    }
  }
  if (out.energy) *out.energy += energy;
}

void add_lip_tie_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  if (!m.options().lip_contact) return;
  const double release = m.options().lip_tie_release_m;
  double energy = 0;
  for (std::size_t k = 0; k < m.lip_seam_pairs; ++k) {
    const double kt = m.lip_tie_stiffness[k];
    if (kt == 0) continue;
    const auto [u, l] = m.lip_pairs[k];
    const Vec3& n = m.lip_normal[k];
    const Mat3 P = Mat3::Identity() - n * n.transpose();
    const Vec3 r = node(x, u) - node(x, l);
    const Vec3 d = P * r;
    // The tie holds lips in contact; parted (the jaw open) it lets go, smoothly over `release`:
    // s(g) = 1 - smoothstep(g / release) of the gap g along the normal.
    double s = 1, ds = 0, dds = 0;
    const double g = r.dot(n);
    if (release > 0 && g > 0) {
      const double t = std::min(g / release, 1.0);
      s = 1 - t * t * (3 - 2 * t);
      ds = g < release ? -6 * t * (1 - t) / release : 0.0;
      dds = g < release ? -6 * (1 - 2 * t) / (release * release) : 0.0;
    }
    if (s == 0) continue;
    const double d2 = d.squaredNorm();
    const Vec3 f = kt * s * d + 0.5 * kt * d2 * ds * n;
    out.force->segment<3>(3 * u) -= f;
    out.force->segment<3>(3 * l) += f;
    energy += 0.5 * kt * s * d2;
    if (wants_jacobian(out)) {
      // The constant matrix (isotropic) keeps the contact's k_t P: the tie at rest, its lips in
      // contact; the definite form drops the release's indefinite terms.
      Mat3 H = kt * (out.isotropic ? 1.0 : s) * P;
      if (!out.definite && !out.isotropic)
        H += kt * ds * (d * n.transpose() + n * d.transpose()) +
             0.5 * kt * d2 * dds * n * n.transpose();
      add_pair_blocks(out, u, l, H);
    }
  }
  if (out.energy) *out.energy += energy;
}

void add_lip_bending_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  double energy = 0;
  const bool jac = wants_jacobian(out);
  for (std::size_t st = 0; st < m.bend_stiffness.size(); ++st) {
    const int b = m.bend_start[st], e = m.bend_start[st + 1];
    const double k = m.bend_stiffness[st];
    Vec3 d = -m.bend_rest[st];
    for (int a = b; a < e; ++a) d += m.bend_coef[a] * node(x, m.bend_node[a]);
    energy += 0.5 * k * d.squaredNorm();
    for (int a = b; a < e; ++a) out.force->segment<3>(3 * m.bend_node[a]) -= k * m.bend_coef[a] * d;
    if (jac) {
      for (int a = b; a < e; ++a)
        for (int c = b; c < e; ++c)
          add_block(out, m.bend_node[a], m.bend_node[c],
                    Mat3::Identity() * (-k * m.bend_coef[a] * m.bend_coef[c]));
    }
  }
  if (out.energy) *out.energy += energy;
}

void add_sliding_plane_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  const Tissue& t = m.tissue();
  if (t.sliding_plane_stiffness.empty()) return;
  double energy = 0;
  const bool jac = wants_jacobian(out);
  for (int v = 0; v < t.n; ++v) {
    const double k = t.sliding_plane_stiffness[v];
    if (k == 0) continue;
    const int i = t.node(Surface::Fascia, v);
    Vec3 p, n;
    bone_plane(m, x, i, p, n);  // moves with the jaw; n depends on held nodes only
    const double h0 = (t.rest[i] - t.rest[t.node(Surface::Bone, v)]).dot(t.bone_normal[v]);
    const double dh = (node(x, i) - p).dot(n) - h0;  // the change of its height
    out.force->segment<3>(3 * i) -= k * dh * n;
    energy += 0.5 * k * dh * dh;
    if (jac) add_block(out, i, i, Mat3(-k * n * n.transpose()));
  }
  if (out.energy) *out.energy += energy;
}

void add_skull_contact_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  if (!m.options().skull) return;
  const Tissue& t = m.tissue();
  double energy = 0;
  for (int i = 0; i < t.num_nodes(); ++i) {
    if (!m.has_skull[i]) continue;
    Vec3 p, n;
    bone_plane(m, x, i, p, n);
    const double h = (node(x, i) - p).dot(n);
    const double k = m.skull_stiffness[i];
    if (h < 0) {
      out.force->segment<3>(3 * i) -= k * h * n;
      energy += 0.5 * k * h * h;
    }
    if (wants_jacobian(out) && (h < 0 || out.isotropic)) {
      add_block(out, i, i,
                out.isotropic ? Mat3(-k * Mat3::Identity()) : Mat3(-k * n * n.transpose()));
    }
  }
  if (out.energy) *out.energy += energy;
}

double height_above_bone(const Model& m, const Eigen::VectorXd& x, int i) {
  Vec3 p, n;
  bone_plane(m, x, i, p, n);
  return (node(x, i) - p).dot(n);
}

void apply_skull_force_filter(const Model& m, const Eigen::VectorXd& x, Eigen::VectorXd& force) {
  if (!m.options().skull) return;
  const Tissue& t = m.tissue();
  for (int i = 0; i < t.num_nodes(); ++i) {
    if (!m.has_skull[i]) continue;
    Vec3 p, n;
    bone_plane(m, x, i, p, n);
    if ((node(x, i) - p).dot(n) > 0) continue;
    const double fn = force.segment<3>(3 * i).dot(n);
    if (fn < 0) force.segment<3>(3 * i) -= fn * n;  // s_i = -(f . n) n
  }
}

namespace {

// Constraints on the move (d_u, d_l) of one lip seam pair: row j holds while
// value_j + grad_j . d >= 0.
struct PairConstraints {
  int count = 0;
  Eigen::Matrix<double, 3, 6> grad = Eigen::Matrix<double, 3, 6>::Zero();
  std::array<double, 3> value{};

  void add(const Vec3& on_u, const Vec3& on_l, double v) {
    grad.block<1, 3>(count, 0) = on_u.transpose();
    grad.block<1, 3>(count, 3) = on_l.transpose();
    value[count++] = v;
  }
  // Whether every constraint holds after the move d (to within `slack`).
  bool holds(const Eigen::Matrix<double, 6, 1>& d, double slack) const {
    for (int j = 0; j < count; ++j)
      if (value[j] + grad.row(j).dot(d) < -slack) return false;
    return true;
  }
};

// A node within this of the bone after a pair's move is on it [m]: the move lands it on the bone
// to within the curvature of the teeth's arch, relinearised away.
constexpr double kPairOnBoneM = 1e-9;

// Pair k's constraints at x: on its positions (v null), linearised at x, the seam
// (x_u - x_l) . n >= 0 and, where the skull is on, each node's height above the bone or teeth
// beneath it; on its velocities v, that the seam does not close and that a node on the bone does
// not move into it.
PairConstraints pair_constraints(const Model& m, const Eigen::VectorXd& x, const Eigen::VectorXd* v,
                                 std::size_t k) {
  const auto [u, l] = m.lip_pairs[k];
  const Vec3& n = m.lip_normal[k];
  const Eigen::VectorXd& y = v ? *v : x;  // what is constrained
  PairConstraints c;
  c.add(n, -n, (node(y, u) - node(y, l)).dot(n));
  const Vec3 zero = Vec3::Zero();
  for (const int i : {u, l}) {
    if (!m.options().skull || !m.has_skull[i]) continue;
    Vec3 p, nb;
    bone_plane(m, x, i, p, nb);
    const double h = (node(x, i) - p).dot(nb);
    if (v && h > kPairOnBoneM) continue;
    c.add(i == u ? nb : zero, i == u ? zero : nb, v ? node(*v, i).dot(nb) : h);
  }
  return c;
}

// The smallest mass-weighted change d of the pair's positions or velocities that satisfies `c`
// (min sum m_i |d_i|^2 / 2 subject to value + grad d >= 0), found by trying the active sets in
// turn (at most three constraints): the one whose multipliers are non-negative and whose change
// satisfies every constraint is the unique KKT point of the convex problem. Without the seam's
// neighbours this is the seam's own projection: inverse-mass weights, momentum kept (an
// inelastic impact for velocities). False if no active set qualifies (the constraints
// contradict each other).
bool pair_change(const PairConstraints& c, double wu, double wl, Eigen::Matrix<double, 6, 1>& d) {
  Eigen::Matrix<double, 6, 1> w;
  w << wu, wu, wu, wl, wl, wl;  // inverse masses (0 for a fixed node)
  for (int set = 1; set < (1 << c.count); ++set) {
    std::vector<int> act;
    for (int j = 0; j < c.count; ++j)
      if (set & (1 << j)) act.push_back(j);
    const int na = static_cast<int>(act.size());
    Eigen::MatrixXd a(na, 6);
    Eigen::VectorXd b(na);
    for (int r = 0; r < na; ++r) {
      a.row(r) = c.grad.row(act[r]);
      b[r] = -c.value[act[r]];
    }
    const Eigen::MatrixXd s = a * w.asDiagonal() * a.transpose();
    const Eigen::LDLT<Eigen::MatrixXd> ldlt(s);
    const Eigen::VectorXd pivots = ldlt.vectorD().cwiseAbs();
    if (ldlt.info() != Eigen::Success || pivots.minCoeff() <= 1e-12 * pivots.maxCoeff()) continue;
    const Eigen::VectorXd lambda = ldlt.solve(b);
    if (lambda.minCoeff() < 0) continue;
    d = w.asDiagonal() * (a.transpose() * lambda);
    if (c.holds(d, 1e-15)) return true;
  }
  return false;
}

// The seam's constraint alone (c's first row), when the pair's constraints contradict each other:
// the lips must not cross.
Eigen::Matrix<double, 6, 1> seam_change(const PairConstraints& c, double wu, double wl) {
  const double g = std::min(c.value[0], 0.0);
  Eigen::Matrix<double, 6, 1> d;
  d << -(wu / (wu + wl)) * g * c.grad.block<1, 3>(0, 0).transpose(),
      (wl / (wu + wl)) * g * c.grad.block<1, 3>(0, 0).transpose();
  return d;
}

// Separates crossed lip seam pair k without pushing either node into the bone or the teeth
// beneath it (the seam's normal leans into the teeth, so a move along it alone would): the
// pair's constraints together, relinearised until they hold (the teeth's arch is curved); then
// the same for the velocities, where `v` is given. Returns whether the pair moved.
bool separate_lip_pair(const Model& m, Eigen::VectorXd& x, Eigen::VectorXd* v, std::size_t k) {
  const Tissue& t = m.tissue();
  const int u = m.lip_pairs[k].first,
            l = m.lip_pairs[k].second;  // not a binding: clang 14 cannot capture one
  const double wu = t.fixed[u] ? 0.0 : 1.0 / t.mass[u];
  const double wl = t.fixed[l] ? 0.0 : 1.0 / t.mass[l];
  if ((node(x, u) - node(x, l)).dot(m.lip_normal[k]) >= 0 || wu + wl == 0) return false;
  const auto apply = [&](Eigen::VectorXd& y, const Eigen::Matrix<double, 6, 1>& d) {
    y.segment<3>(3 * u) += d.head<3>();
    y.segment<3>(3 * l) += d.tail<3>();
  };
  Eigen::Matrix<double, 6, 1> d;
  for (int round = 0; round < 4; ++round) {
    const PairConstraints c = pair_constraints(m, x, nullptr, k);
    if (c.holds(Eigen::Matrix<double, 6, 1>::Zero(), 0)) break;
    const bool joint = pair_change(c, wu, wl, d);
    apply(x, joint ? d : seam_change(c, wu, wl));
    if (!joint) break;
  }
  if (!v) return true;
  const PairConstraints c = pair_constraints(m, x, v, k);
  if (!c.holds(Eigen::Matrix<double, 6, 1>::Zero(), 0))
    apply(*v, pair_change(c, wu, wl, d) ? d : seam_change(c, wu, wl));
  return true;
}

}  // namespace

int project_constraints(const Model& m, Eigen::VectorXd& x, Eigen::VectorXd* v, bool lips) {
  const Tissue& t = m.tissue();
  int moved = 0;
  if (m.options().skull) {
    for (int i = 0; i < t.num_nodes(); ++i) {
      if (!m.has_skull[i]) continue;
      Vec3 p, n;
      bone_plane(m, x, i, p, n);
      const double h = (node(x, i) - p).dot(n);
      if (h >= 0) continue;
      x.segment<3>(3 * i) -= h * n;
      if (v) {
        const double vn = v->segment<3>(3 * i).dot(n);
        if (vn < 0) v->segment<3>(3 * i) -= vn * n;
      }
      ++moved;
    }
  }
  if (lips && m.options().lip_contact) {
    for (std::size_t k = 0; k < m.lip_pairs.size(); ++k)
      if (separate_lip_pair(m, x, v, k)) ++moved;
  }
  return moved;
}

void add_tissue_forces(const Model& m, const Eigen::VectorXd& x, ForceOutput out) {
  add_spring_forces(m, x, out);
  add_volume_forces(m, x, out);
  add_restoration_forces(m, x, out);
  add_lip_tie_forces(m, x, out);
  add_lip_bending_forces(m, x, out);
  add_sliding_plane_forces(m, x, out);
}

double potential_energy(const Model& m, const Eigen::VectorXd& x) {
  Eigen::VectorXd f = Eigen::VectorXd::Zero(x.size());
  double e = 0;
  ForceOutput out{.force = &f, .energy = &e};
  add_tissue_forces(m, x, out);
  add_lip_contact_forces(m, x, out);
  add_skull_contact_forces(m, x, out);
  return e;
}

double kinetic_energy(const Model& m, const Eigen::VectorXd& v) {
  const Tissue& t = m.tissue();
  double e = 0;
  for (int i = 0; i < t.num_nodes(); ++i) e += 0.5 * t.mass[i] * v.segment<3>(3 * i).squaredNorm();
  return e;
}

}  // namespace sabiom
