#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstring>
#include <limits>
#include <queue>
#include <sabiom/core/error.hpp>
#include <sabiom/physics/model.hpp>
#include <sstream>

namespace sabiom {

const char* to_string(Integrator i) {
  switch (i) {
    case Integrator::SymplecticEuler:
      return "symplectic-euler";
    case Integrator::RK4:
      return "rk4";
    case Integrator::BackwardEuler:
      return "backward-euler";
    case Integrator::Static:
      return "static";
  }
  return "?";
}

Integrator parse_integrator(const std::string& name) {
  for (Integrator i : {Integrator::SymplecticEuler, Integrator::RK4, Integrator::BackwardEuler,
                       Integrator::Static}) {
    if (name == to_string(i)) return i;
  }
  throw Error("unknown integrator '" + name +
              "' (choose symplectic-euler, rk4, backward-euler or static)");
}

namespace {
void check(bool ok, const char* field, double value, const char* why) {
  if (!ok) {
    std::ostringstream s;
    s << "dynamics option " << field << " = " << value << ": " << why;
    throw Error(s.str());
  }
}

void check_options(const DynamicsOptions& o) {
  check(o.time_step_s > 0 && std::isfinite(o.time_step_s), "time_step_s", o.time_step_s,
        "must be > 0");
  check(o.volume_modulus_pa >= 0, "volume_modulus_pa", o.volume_modulus_pa, "must be >= 0");
  check(o.shape_modulus_pa >= 0, "shape_modulus_pa", o.shape_modulus_pa, "must be >= 0");
  check(o.restoration_per_kg >= 0, "restoration_per_kg", o.restoration_per_kg, "must be >= 0");
  check(o.mass_damping_per_s >= 0, "mass_damping_per_s", o.mass_damping_per_s, "must be >= 0");
  check(o.stiffness_damping_s >= 0, "stiffness_damping_s", o.stiffness_damping_s, "must be >= 0");
  check(o.biphasic_strain > 0, "biphasic_strain", o.biphasic_strain, "must be > 0");
  check(o.biphasic_factor >= 1, "biphasic_factor", o.biphasic_factor, "must be >= 1");
  check(o.skull_contact_factor > 0, "skull_contact_factor", o.skull_contact_factor, "must be > 0");
  check(o.lip_contact_factor > 0, "lip_contact_factor", o.lip_contact_factor, "must be > 0");
  check(o.lip_tie_factor >= 0, "lip_tie_factor", o.lip_tie_factor, "must be >= 0");
  check(o.lip_tie_release_m >= 0, "lip_tie_release_m", o.lip_tie_release_m, "must be >= 0");
  check(o.lip_bending_factor >= 0, "lip_bending_factor", o.lip_bending_factor, "must be >= 0");
  check(o.lip_bending_corner_radius_m >= 0, "lip_bending_corner_radius_m",
        o.lip_bending_corner_radius_m, "must be >= 0");
  check(o.fibre_active_range >= 0 && o.fibre_active_range < 1, "fibre_active_range",
        o.fibre_active_range, "must lie in [0, 1)");
  check(o.threads >= 0, "threads", o.threads, "must be >= 0 (0: all cores)");
  check(o.newton_tolerance_n > 0, "newton_tolerance_n", o.newton_tolerance_n, "must be > 0");
  check(o.newton_step_tolerance_m >= 0, "newton_step_tolerance_m", o.newton_step_tolerance_m,
        "must be >= 0");
  check(o.newton_max_iterations > 0, "newton_max_iterations", o.newton_max_iterations,
        "must be > 0");
  check(o.contact_cache_bytes > 0 && std::isfinite(o.contact_cache_bytes), "contact_cache_bytes",
        o.contact_cache_bytes, "must be > 0");
  check(o.constant_max_iterations > 0, "constant_max_iterations", o.constant_max_iterations,
        "must be > 0");
  check(o.tangent_fallback_residual_n >= 0, "tangent_fallback_residual_n",
        o.tangent_fallback_residual_n, "must be >= 0 (0: never)");
  check(o.anderson_history >= 0, "anderson_history", o.anderson_history, "must be >= 0 (0: off)");
  check(o.max_displacement_m > 0, "max_displacement_m", o.max_displacement_m, "must be > 0");
  check(o.max_kinetic_energy_j > 0, "max_kinetic_energy_j", o.max_kinetic_energy_j, "must be > 0");
}

void check_muscles(const std::vector<MuscleLoad>& muscles, const Tissue& t) {
  const int N = t.num_nodes();
  for (const auto& mu : muscles) {
    if (mu.nodes.size() != mu.weights.size() ||
        (!mu.toward_point && mu.directions.size() != mu.nodes.size())) {
      throw Error("muscle " + mu.name + ": nodes, weights and directions differ in length");
    }
    check(mu.tau_s > 0, ("muscle " + mu.name + " tau_s").c_str(), mu.tau_s, "must be > 0");
    const double axis_norm = mu.axis.norm();
    check(axis_norm == 0 || std::abs(axis_norm - 1) < 1e-9, ("muscle " + mu.name + " axis").c_str(),
          axis_norm, "must be a unit vector or zero");
    check(mu.protrusion >= 0 && mu.protrusion < 1, ("muscle " + mu.name + " protrusion").c_str(),
          mu.protrusion, "must lie in [0, 1)");
    check(mu.protrusion == 0 || (mu.toward_point && axis_norm > 0),
          ("muscle " + mu.name + " protrusion").c_str(), mu.protrusion,
          "needs a toward-point load with an axis");
    if (mu.carrier_vertex < -1 || mu.carrier_vertex >= t.n)
      throw Error("muscle " + mu.name + ": carrier vertex " + std::to_string(mu.carrier_vertex) +
                  " out of range");
    for (int q : mu.nodes) {
      if (q < 0 || q >= N)
        throw Error("muscle " + mu.name + ": node " + std::to_string(q) + " out of range");
    }
    if (mu.segments.size() != mu.segment_weights.size())
      throw Error("muscle " + mu.name + ": segments and segment weights differ in length");
    for (std::size_t q = 0; q < mu.segments.size(); ++q) {
      const auto [i, j] = mu.segments[q];
      if (i < 0 || i >= N || j < 0 || j >= N || i == j)
        throw Error("muscle " + mu.name + ": segment (" + std::to_string(i) + ", " +
                    std::to_string(j) + ") is not a pair of two nodes of the model");
      if ((t.rest[i] - t.rest[j]).norm() <= 0)
        throw Error("muscle " + mu.name + ": segment (" + std::to_string(i) + ", " +
                    std::to_string(j) + ") has zero length at rest");
      check(mu.segment_weights[q] >= 0 && std::isfinite(mu.segment_weights[q]),
            ("muscle " + mu.name + " segment weight").c_str(), mu.segment_weights[q],
            "must be >= 0");
    }
  }
}

}  // namespace

Model::Model(std::shared_ptr<const Tissue> tissue, std::vector<MuscleLoad> muscles,
             DynamicsOptions options, std::shared_ptr<const Teeth> teeth)
    : tissue_(std::move(tissue)),
      muscles_(std::move(muscles)),
      options_(options),
      teeth_(teeth && options.teeth ? std::move(teeth) : std::make_shared<const Teeth>()) {
  check_options(options_);
  check_muscles(muscles_, *tissue_);
  init_volume_terms();
  init_nodes();
  init_lip_seams();
  if (options_.lip_contact) add_inner_lip_rows();
  init_incidence();
  init_lip_stiffness();
  init_lip_bending();
  init_jaw();
  init_skull_stiffness();
}

// Volume terms per prism.
void Model::init_volume_terms() {
  const DynamicsOptions& o = options_;
  const Tissue& t = *tissue_;
  const std::size_t P = t.prisms.size();
  k1.assign(P, 0.0);
  k2.assign(P, 0.0);
  k1_energy.assign(P, 0.0);
  prism_rest_offset.resize(6 * P);
  prism_tet_local.resize(P);
  for (std::size_t e = 0; e < P; ++e) {
    const Prism& pr = t.prisms[e];
    Vec3 c = Vec3::Zero();
    for (int q : pr.nodes) c += t.rest[q];
    c /= 6.0;
    for (int k = 0; k < 6; ++k) prism_rest_offset[6 * e + k] = t.rest[pr.nodes[k]] - c;
    for (int a = 0; a < 3; ++a) {
      for (int b = 0; b < 4; ++b) {
        const auto* it = std::find(pr.nodes.begin(), pr.nodes.end(), pr.tets[a][b]);
        assert(it != pr.nodes.end() && "a prism's tet uses a node outside the prism");
        prism_tet_local[e][a][b] = static_cast<int>(it - pr.nodes.begin());
      }
    }
    const bool on = pr.layer == Layer::Fat ? o.volume_fat : o.volume_muscle;
    if (!on) continue;
    const double A = triangle_area(t.rest[pr.nodes[0]], t.rest[pr.nodes[1]], t.rest[pr.nodes[2]]);
    k1[e] = o.volume_modulus_pa * A / (3.0 * pr.rest_volume);
    k2[e] = o.shape_modulus_pa * std::cbrt(pr.rest_volume) / 6.0;
    k1_energy[e] = o.volume_modulus_pa / pr.rest_volume;
  }
}

// Restoration, the free nodes and their indices, and the nodes with bone or teeth beneath.
void Model::init_nodes() {
  const DynamicsOptions& o = options_;
  const Tissue& t = *tissue_;
  const int N = t.num_nodes();
  restoration.resize(N);
  for (int i = 0; i < N; ++i) restoration[i] = o.restoration_per_kg * t.mass[i];
  free_index.assign(N, -1);
  for (int i = 0; i < N; ++i) {
    if (!t.fixed[i]) {
      free_index[i] = static_cast<int>(free_nodes.size());
      free_nodes.push_back(i);
    }
  }
  has_skull.assign(N, 0);
  for (int i = 0; i < N; ++i) {
    const int v = i % t.n;
    const int bone = t.node(Surface::Bone, v);
    if (!t.fixed[i] && i != bone && t.fixed[bone]) has_skull[i] = 1;
  }
  teeth_row = teeth_contact_rows(t, *teeth_);
  for (int i = 0; i < N; ++i)
    if (teeth_row[i] >= 0) has_skull[i] = 1;
}

// Lip seam pairs: normal from the lower lip's side to the upper lip's side at rest.
void Model::init_lip_seams() {
  const Tissue& t = *tissue_;
  for (const auto& [u, l] : t.face.seam_pairs) {
    auto side_centre = [&](int v) {
      Vec3 c = Vec3::Zero();
      int k = 0;
      for (int w : t.topology.neighbours[v]) {
        if (!t.topology.on_boundary[w]) {
          c += t.rest[w];
          ++k;
        }
      }
      return k ? Vec3(c / k) : Vec3(t.rest[v]);
    };
    Vec3 nrm = side_centre(u) - side_centre(l);
    if (nrm.norm() < 1e-12) nrm = Vec3::UnitY();
    lip_pairs.emplace_back(u, l);
    lip_normal.push_back(nrm.normalized());
  }
}

// The next rows of the inner lips: from each seam pair outward, the upper vertex's nearest
// neighbour on the upper lip against the lower vertex's nearest on the lower lip, kLipRows
// rows deep. They may close up to the seam but not cross it, so the lips cannot slide through
// each other when pressed together (kiss).
void Model::add_inner_lip_rows() {
  const Tissue& t = *tissue_;
  constexpr int kLipRows = 3;
  std::vector<std::uint8_t> used(t.n, 0);
  for (const auto& [u, l] : t.face.seam_pairs) used[u] = used[l] = 1;
  const std::size_t seams = lip_pairs.size();
  std::vector<std::pair<int, int>> front(lip_pairs.begin(), lip_pairs.end());
  for (int row = 1; row <= kLipRows; ++row) {
    for (std::size_t k = 0; k < seams; ++k) {
      const auto [u, l] = front[k];
      if (u < 0) continue;
      const Vec3 n = lip_normal[k];
      auto nearest = [&](int v, double side) {
        int best = -1;
        double bd = std::numeric_limits<double>::infinity();
        for (int w : t.topology.neighbours[v]) {
          if (used[w] || side * (t.rest[w] - t.rest[v]).dot(n) <= 0) continue;
          const double d = (t.rest[w] - t.rest[v]).squaredNorm();
          if (d < bd) {
            bd = d;
            best = w;
          }
        }
        return best;
      };
      const int a = nearest(u, 1.0), b = nearest(l, -1.0);
      front[k] = {a, b};
      if (a < 0 || b < 0) {
        front[k] = {-1, -1};
        continue;
      }
      used[a] = used[b] = 1;
      lip_pairs.emplace_back(a, b);
      lip_normal.push_back(n);
    }
  }
}

// Spring incidence: per node, the springs at it (CSR), and which end of each it is.
void Model::init_incidence() {
  const Tissue& t = *tissue_;
  const int N = t.num_nodes();
  incidence_start.assign(N + 1, 0);
  for (const auto& s : t.springs) {
    ++incidence_start[s.i + 1];
    ++incidence_start[s.j + 1];
  }
  for (int i = 0; i < N; ++i) incidence_start[i + 1] += incidence_start[i];
  incidence_spring.resize(incidence_start[N]);
  incidence_oriented.resize(incidence_start[N]);
  std::vector<int> fill(incidence_start.begin(), incidence_start.end() - 1);
  for (int k = 0; k < static_cast<int>(t.springs.size()); ++k) {
    incidence_oriented[fill[t.springs[k].i]] = k;
    incidence_spring[fill[t.springs[k].i]++] = k;
    incidence_oriented[fill[t.springs[k].j]] = ~k;
    incidence_spring[fill[t.springs[k].j]++] = k;
  }
}

// Lip contact stiffness: the mean skin-edge stiffness at the pair's nodes, times the factor;
// the seam ties from it.
void Model::init_lip_stiffness() {
  const DynamicsOptions& o = options_;
  const Tissue& t = *tissue_;
  lip_stiffness.assign(lip_pairs.size(), 0.0);
  for (std::size_t k = 0; k < lip_pairs.size(); ++k) {
    double sum = 0;
    int cnt = 0;
    for (int q : {lip_pairs[k].first, lip_pairs[k].second}) {
      for (int e = incidence_start[q]; e < incidence_start[q + 1]; ++e) {
        const Spring& sp = t.springs[incidence_spring[e]];
        if (sp.kind == SpringKind::SkinEdge) {
          sum += sp.stiffness;
          ++cnt;
        }
      }
    }
    lip_stiffness[k] = cnt ? o.lip_contact_factor * sum / cnt : 0.0;
  }
  lip_seam_pairs = t.face.seam_pairs.size();
  lip_tie_stiffness.assign(lip_seam_pairs, 0.0);
  for (std::size_t k = 0; k < lip_seam_pairs; ++k)
    lip_tie_stiffness[k] = o.lip_tie_factor * lip_stiffness[k] / o.lip_contact_factor;
}

// Lip bending stencils: the umbrella Laplacian of each red-lip vertex, on the skin and the
// fascia, except around the inner mouth corners; a vertex on the mouth opening (the seam copies)
// takes its two neighbours along the opening instead (the lip line's own curvature).
void Model::init_lip_bending() {
  const DynamicsOptions& o = options_;
  const Tissue& t = *tissue_;
  if (!(o.lip_bending_factor > 0 && t.face.lip.size() == static_cast<std::size_t>(t.n))) return;
  const Topology& topo = t.topology;
  auto boundary_edge = [&](int a, int b) {
    const Edge e{std::min(a, b), std::max(a, b)};
    const auto it = std::lower_bound(topo.edges.begin(), topo.edges.end(), e);
    return it != topo.edges.end() && *it == e && topo.edge_tri_count[it - topo.edges.begin()] == 1;
  };
  std::vector<int> corners;  // the inner mouth corners: shared by both lips, on the opening
  for (int v = 0; v < t.n; ++v)
    if (t.face.lip[v] == LipPart::Corner && topo.on_boundary[v]) corners.push_back(v);
  for (const Surface surf : {Surface::Skin, Surface::Fascia}) {
    for (int v = 0; v < t.n; ++v) {
      if (t.face.lip[v] == LipPart::None) continue;
      bool commissure = false;
      for (int c : corners)
        commissure |= (t.rest[v] - t.rest[c]).norm() < o.lip_bending_corner_radius_m;
      if (commissure) continue;
      std::vector<int> ring;
      if (topo.on_boundary[v]) {
        for (int w : topo.neighbours[v])
          if (boundary_edge(v, w)) ring.push_back(w);
        if (ring.size() != 2) continue;  // not on a simple boundary curve
      } else {
        ring = topo.neighbours[v];
      }
      if (!ring.empty()) add_bend_stencil(surf, v, ring);
    }
  }
}

// The stencil of vertex v on surface `surf` over `ring`, its stiffness the factor times the mean
// stiffness of the surface's edge springs at the node (none where it has no such spring).
void Model::add_bend_stencil(Surface surf, int v, const std::vector<int>& ring) {
  const Tissue& t = *tissue_;
  const SpringKind edge_kind =
      surf == Surface::Skin ? SpringKind::SkinEdge : SpringKind::FasciaEdge;
  const int centre = t.node(surf, v);
  double sum = 0;
  int cnt = 0;
  for (int e = incidence_start[centre]; e < incidence_start[centre + 1]; ++e) {
    const Spring& sp = t.springs[incidence_spring[e]];
    if (sp.kind == edge_kind) {
      sum += sp.stiffness;
      ++cnt;
    }
  }
  if (cnt == 0) return;
  const double w = 1.0 / static_cast<double>(ring.size());
  Vec3 rest = -t.rest[centre];
  bend_node.push_back(centre);
  bend_coef.push_back(-1.0);
  for (int q : ring) {
    const int nq = t.node(surf, q);
    bend_node.push_back(nq);
    bend_coef.push_back(w);
    rest += w * t.rest[nq];
  }
  bend_start.push_back(static_cast<int>(bend_node.size()));
  bend_rest.push_back(rest);
  bend_stiffness.push_back(options_.lip_bending_factor * sum / cnt);
}

// Skull contact stiffness of the nodes with bone beneath: the factor times the sum of their
// springs' stiffness.
void Model::init_skull_stiffness() {
  const DynamicsOptions& o = options_;
  const Tissue& t = *tissue_;
  const int N = t.num_nodes();
  skull_stiffness.assign(N, 0.0);
  for (int i = 0; i < N; ++i) {
    if (!has_skull[i]) continue;
    double sum = 0;
    for (int e = incidence_start[i]; e < incidence_start[i + 1]; ++e)
      sum += t.springs[incidence_spring[e]].stiffness;
    skull_stiffness[i] = o.skull_contact_factor * sum;
  }
}

double JawMotion::weight(const Vec3& p) const {
  if (transition_m <= 0) return 0;
  const double d = (p - boundary_point_m).dot(boundary_normal);
  const double s = std::clamp((d + 0.5 * transition_m) / transition_m, 0.0, 1.0);
  return s * s * (3 - 2 * s);
}

void JawMotion::transform(double angle_rad, double w, Mat3& rotation, Vec3& translation) const {
  rotation = Eigen::AngleAxisd(w * angle_rad, axis).toRotationMatrix();
  double glide = 0;
  if (max_angle_rad > rotation_only_rad) {
    const double u =
        std::clamp((angle_rad - rotation_only_rad) / (max_angle_rad - rotation_only_rad), 0.0, 1.0);
    glide = glide_max_m * u * u;
  }
  translation = pivot_m - rotation * pivot_m + (w * glide) * glide_direction;
}

namespace {

bool held_bone(const Tissue& t, int v) { return t.fixed[t.node(Surface::Bone, v)] != 0; }

// Carriers: a held bone vertex carries itself; the free bone of the lip ring takes the nearest
// held one along the skin's edges (so the upper lip, across the slit, never takes the lower
// jaw); ties go to the lower vertex index, so the choice is deterministic.
std::vector<int> nearest_held_bone(const Tissue& t) {
  const int n = t.n;
  std::vector<double> dist(n, std::numeric_limits<double>::infinity());
  std::vector<int> source(n, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> queue;
  for (int v = 0; v < n; ++v) {
    if (!held_bone(t, v)) continue;
    dist[v] = 0;
    source[v] = v;
    queue.push({0.0, v});
  }
  while (!queue.empty()) {
    const auto [d, v] = queue.top();
    queue.pop();
    if (d > dist[v]) continue;
    for (int w : t.topology.neighbours[v]) {
      const double nd = d + (t.rest[w] - t.rest[v]).norm();
      if (nd < dist[w] || (nd == dist[w] && source[v] < source[w])) {
        dist[w] = nd;
        source[w] = source[v];
        queue.push({nd, w});
      }
    }
  }
  return source;
}

}  // namespace

void Model::init_jaw() {
  find_jaw_channel();
  if (jaw_channel < 0) return;
  const JawMotion& j = *muscles_[jaw_channel].jaw;
  const Tissue& t = *tissue_;
  const int N = t.num_nodes();
  jaw_weight.assign(N, 0.0);
  for (int i = 0; i < N; ++i) {
    if (!t.fixed[i]) continue;
    const double w = j.weight(t.rest[i]);
    if (w <= 0) continue;
    jaw_weight[i] = w;
    jaw_prescribed.push_back(i);
  }
  init_carriers(j, nearest_held_bone(t));
}

// The jaw channel, at most one, its motion checked.
void Model::find_jaw_channel() {
  for (std::size_t k = 0; k < muscles_.size(); ++k) {
    const MuscleLoad& mu = muscles_[k];
    if (!mu.jaw) continue;
    if (jaw_channel >= 0)
      throw Error("muscle " + mu.name + ": a second jaw channel (the first is " +
                  muscles_[jaw_channel].name + ")");
    if (!mu.nodes.empty() || !mu.segments.empty())
      throw Error("muscle " + mu.name + ": the jaw channel carries no nodes or fibres");
    const JawMotion& j = *mu.jaw;
    check(std::abs(j.axis.norm() - 1) < 1e-9, "jaw axis length", j.axis.norm(), "must be 1");
    check(std::abs(j.glide_direction.norm() - 1) < 1e-9, "jaw glide_direction length",
          j.glide_direction.norm(), "must be 1");
    check(j.max_angle_rad > 0 && j.max_angle_rad < 1.0, "jaw max_angle_rad", j.max_angle_rad,
          "must lie in (0, 1)");
    check(j.rotation_only_rad >= 0 && j.rotation_only_rad <= j.max_angle_rad,
          "jaw rotation_only_rad", j.rotation_only_rad, "must lie in [0, max_angle_rad]");
    check(j.glide_max_m >= 0, "jaw glide_max_m", j.glide_max_m, "must be >= 0");
    check(j.transition_m > 0, "jaw transition_m", j.transition_m, "must be > 0");
    check(std::abs(j.boundary_normal.norm() - 1) < 1e-9, "jaw boundary_normal length",
          j.boundary_normal.norm(), "must be 1");
    jaw_channel = static_cast<int>(k);
  }
}

// Per skin vertex, the held bone vertex that carries its bone (`source`, -1: none) and the frame
// of held neighbours whose rotation it follows.
void Model::init_carriers(const JawMotion& j, const std::vector<int>& source) {
  const Tissue& t = *tissue_;
  const int n = t.n;
  auto held = [&](int v) { return held_bone(t, v); };
  carrier.assign(n, -1);
  carrier_frame.assign(n, {-1, -1, -1});
  carrier_rest_frame.assign(n, Mat3::Identity());
  auto basis = [](const Vec3& c, const Vec3& a, const Vec3& b) {
    const Vec3 e1 = (a - c).normalized();
    const Vec3 e2 = ((b - c) - (b - c).dot(e1) * e1).normalized();
    Mat3 f;
    f << e1, e2, e1.cross(e2);
    return f;
  };
  for (int v = 0; v < n; ++v) {
    const int c = source[v];
    if (c < 0) continue;
    const int cb = t.node(Surface::Bone, c);
    if (j.weight(t.rest[cb]) <= 0) continue;
    // The frame: the two held bone neighbours (one ring, else two) furthest from collinear.
    std::vector<int> ring;
    for (int w : t.topology.neighbours[c])
      if (held(w)) ring.push_back(w);
    if (ring.size() < 2) {
      for (int w : t.topology.neighbours[c])
        for (int w2 : t.topology.neighbours[w])
          if (w2 != c && held(w2) && std::find(ring.begin(), ring.end(), w2) == ring.end())
            ring.push_back(w2);
    }
    double best = 0;
    std::array<int, 3> frame{-1, -1, -1};
    for (std::size_t p = 0; p < ring.size(); ++p) {
      for (std::size_t q = p + 1; q < ring.size(); ++q) {
        const Vec3 a = t.rest[t.node(Surface::Bone, ring[p])] - t.rest[cb];
        const Vec3 b = t.rest[t.node(Surface::Bone, ring[q])] - t.rest[cb];
        const double sine = a.cross(b).norm() / (a.norm() * b.norm());
        if (sine > best) {
          best = sine;
          frame = {cb, t.node(Surface::Bone, ring[p]), t.node(Surface::Bone, ring[q])};
        }
      }
    }
    // A frame needs two held neighbours off one line (a rotation from fewer is undefined).
    if (best < 0.1)
      throw Error("jaw: bone vertex " + std::to_string(c) +
                  " has no two held bone neighbours to carry its rotation");
    carrier[v] = c;
    carrier_frame[v] = frame;
    carrier_rest_frame[v] = basis(t.rest[frame[0]], t.rest[frame[1]], t.rest[frame[2]]);
  }
}

double jaw_opening(const Model& m, const State& s) {
  if (m.jaw_channel < 0) return 0;
  return std::clamp(s.muscle[m.jaw_channel].force_n, 0.0, 1.0);
}

void place_jaw(const Model& m, double opening, Eigen::VectorXd& x) {
  if (m.jaw_channel < 0) return;
  const JawMotion& j = *m.muscles()[m.jaw_channel].jaw;
  const double angle = std::clamp(opening, 0.0, 1.0) * j.max_angle_rad;
  const Tissue& t = m.tissue();
  for (int i : m.jaw_prescribed) {
    Mat3 r;
    Vec3 tr;
    j.transform(angle, m.jaw_weight[i], r, tr);
    x.segment<3>(3 * i) = r * t.rest[i] + tr;
  }
}

namespace {
// True when vertex v has no carrier or its frame's nodes are exactly at rest (the jaw closed):
// then the rest values are used as they are, bit for bit as without a jaw.
bool carried_at_rest(const Model& m, const Eigen::VectorXd& x, int v) {
  if (m.carrier.empty() || m.carrier[v] < 0) return true;
  const Tissue& t = m.tissue();
  for (int q : m.carrier_frame[v])
    if (Vec3(x.segment<3>(3 * q)) != t.rest[q]) return false;
  return true;
}
}  // namespace

Mat3 carrier_rotation(const Model& m, const Eigen::VectorXd& x, int v) {
  if (carried_at_rest(m, x, v)) return Mat3::Identity();
  const auto [c, a, b] = m.carrier_frame[v];
  const Vec3 pc = x.segment<3>(3 * c);
  const Vec3 e1 = (Vec3(x.segment<3>(3 * a)) - pc).normalized();
  const Vec3 d = Vec3(x.segment<3>(3 * b)) - pc;
  const Vec3 e2 = (d - d.dot(e1) * e1).normalized();
  Mat3 f;
  f << e1, e2, e1.cross(e2);
  return f * m.carrier_rest_frame[v].transpose();
}

Vec3 carried_point(const Model& m, const Eigen::VectorXd& x, int v, const Vec3& p) {
  if (carried_at_rest(m, x, v)) return p;
  const Tissue& t = m.tissue();
  const int cb = t.node(Surface::Bone, m.carrier[v]);
  return Vec3(x.segment<3>(3 * cb)) + carrier_rotation(m, x, v) * (p - t.rest[cb]);
}

Vec3 rest_anchor(const Model& m, const Eigen::VectorXd& x, int i) {
  const Tissue& t = m.tissue();
  const int v = i % t.n;
  if (carried_at_rest(m, x, v)) return t.rest[i];
  const int cb = t.node(Surface::Bone, m.carrier[v]);
  return Vec3(x.segment<3>(3 * cb)) + carrier_rotation(m, x, v) * (t.rest[i] - t.rest[cb]);
}

void bone_plane(const Model& m, const Eigen::VectorXd& x, int i, Vec3& point, Vec3& normal) {
  const Tissue& t = m.tissue();
  if (m.teeth_row[i] >= 0) {
    const TeethRow& row = m.teeth().rows[m.teeth_row[i]];
    const Vec3 p = x.segment<3>(3 * i);
    double h;
    if (labial_height(row, row_motion(row, x), p, h, normal)) {
      point = p - h * normal;
    } else {  // beyond the arch's ends: no contact
      normal = Vec3::UnitZ();
      point = p - Vec3(0, 0, 1);
    }
    return;
  }
  const int v = i % t.n;
  const int bone = t.node(Surface::Bone, v);
  if (carried_at_rest(m, x, v)) {
    point = t.rest[bone];
    normal = t.bone_normal[v];
    return;
  }
  point = x.segment<3>(3 * bone);
  normal = carrier_rotation(m, x, v) * t.bone_normal[v];
}

Eigen::VectorXd rest_positions(const Tissue& t) {
  Eigen::VectorXd x(3 * t.num_nodes());
  for (int i = 0; i < t.num_nodes(); ++i) x.segment<3>(3 * i) = t.rest[i];
  return x;
}

State rest_state(const Model& m) {
  State s;
  s.x = rest_positions(m.tissue());
  s.v = Eigen::VectorXd::Zero(s.x.size());
  s.muscle.assign(m.muscles().size(), {});
  return s;
}

std::uint64_t state_hash(const State& s) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  auto mix = [&](const void* data, std::size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) {
      h ^= p[i];
      h *= 1099511628211ull;
    }
  };
  mix(s.x.data(), sizeof(double) * s.x.size());
  mix(s.v.data(), sizeof(double) * s.v.size());
  for (const auto& mu : s.muscle) {
    mix(&mu.force_n, sizeof mu.force_n);
    mix(&mu.rate_n_per_s, sizeof mu.rate_n_per_s);
  }
  mix(&s.time_s, sizeof s.time_s);
  return h;
}

}  // namespace sabiom
