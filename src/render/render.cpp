// Cameras, colour maps and the scenes of the face (layers, cut-away, muscles, heat map), and the
// views and grids drawn with the shared offscreen renderer.
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sabiom/render/render.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace sabiom {

// ---------------------------------------------------------------------------------------------
// Cameras

Vec3 Camera::forward() const { return (target - eye).normalized(); }

Vec3 Camera::right() const {
  const Vec3 r = forward().cross(up);
  return r.norm() > 1e-12 ? r.normalized() : forward().unitOrthogonal();
}

Eigen::Matrix4d Camera::view_matrix() const {
  const Vec3 f = forward(), s = right(), u = s.cross(f);
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.block<1, 3>(0, 0) = s.transpose();
  m.block<1, 3>(1, 0) = u.transpose();
  m.block<1, 3>(2, 0) = -f.transpose();
  m(0, 3) = -s.dot(eye);
  m(1, 3) = -u.dot(eye);
  m(2, 3) = f.dot(eye);
  return m;
}

Eigen::Matrix4d Camera::projection_matrix(double aspect) const {
  const double f = 1.0 / std::tan(0.5 * fov_y_deg * std::numbers::pi / 180.0);
  Eigen::Matrix4d p = Eigen::Matrix4d::Zero();
  p(0, 0) = f / aspect;
  p(1, 1) = f;
  p(2, 2) = (far_m + near_m) / (near_m - far_m);
  p(2, 3) = 2 * far_m * near_m / (near_m - far_m);
  p(3, 2) = -1;
  return p;
}

Vec3 Camera::project(const Vec3& p, int width, int height) const {
  const Eigen::Vector4d v = view_matrix() * p.homogeneous();
  const Eigen::Vector4d c = projection_matrix(static_cast<double>(width) / height) * v;
  const double nx = c.x() / c.w(), ny = c.y() / c.w();
  return {(0.5 * nx + 0.5) * width, (0.5 - 0.5 * ny) * height, -v.z()};
}

const char* to_string(View view) {
  switch (view) {
    case View::Frontal:
      return "frontal";
    case View::Left:
      return "left";
    case View::Right:
      return "right";
    case View::Mouth:
      return "mouth";
  }
  return "?";
}

View parse_view(const std::string& name) {
  for (View v : {View::Frontal, View::Left, View::Right, View::Mouth})
    if (name == to_string(v)) return v;
  throw Error("unknown view '" + name + "': choose frontal, left, right or mouth");
}

Camera fit_camera(View view, const std::vector<Vec3>& points, double aspect, double fov_y_deg,
                  double margin) {
  Camera cam;
  cam.fov_y_deg = fov_y_deg;
  const Vec3 back = view == View::Left    ? Vec3::UnitX()
                    : view == View::Right ? Vec3(-Vec3::UnitX())
                                          : Vec3::UnitZ();
  cam.up = Vec3::UnitY();
  const Vec3 s = (-back).cross(cam.up).normalized(), u = cam.up;
  if (points.empty()) {
    cam.target = Vec3::Zero();
    cam.eye = back * 0.5;
    return cam;
  }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (const Vec3& p : points) {
    const Vec3 q(p.dot(s), p.dot(u), p.dot(back));
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  const Vec3 c = 0.5 * (lo + hi);
  cam.target = c.x() * s + c.y() * u + c.z() * back;
  const double ty = std::tan(0.5 * fov_y_deg * std::numbers::pi / 180.0) / std::max(margin, 1e-3);
  const double tx = ty * aspect;
  double distance = 1e-3, nearest = 1e300, farthest = -1e300;
  for (const Vec3& p : points) {
    const Vec3 q = p - cam.target;
    const double a = std::abs(q.dot(s)), b = std::abs(q.dot(u)), e = q.dot(back);
    distance = std::max({distance, e + a / tx, e + b / ty});
    nearest = std::min(nearest, -e);
    farthest = std::max(farthest, -e);
  }
  cam.eye = cam.target + distance * back;
  const double extent = (hi - lo).norm();
  cam.near_m = std::max(1e-4, 0.5 * (distance + nearest));
  cam.far_m = distance + farthest + extent + 0.1;
  return cam;
}

namespace {

std::vector<Vec3> rest_skin(const Tissue& t) {
  return std::vector<Vec3>(t.rest.begin(), t.rest.begin() + t.n);
}

int landmark(const Tissue& t, const char* name) {
  const auto it = t.face.landmarks.find(name);
  return it == t.face.landmarks.end() ? -1 : it->second;
}

}  // namespace

Camera view_camera(const Tissue& tissue, View view, double aspect, double fov_y_deg) {
  if (view != View::Mouth) return fit_camera(view, rest_skin(tissue), aspect, fov_y_deg, 1.08);
  std::vector<Vec3> mouth;
  for (const char* name :
       {"cheilion_right", "cheilion_left", "labrale_superius", "labrale_inferius"}) {
    const int v = landmark(tissue, name);
    if (v < 0 || v >= tissue.n)
      throw Error("the mouth view needs the landmark '" + std::string(name) + "' (face " +
                  tissue.face.source + ")");
    mouth.push_back(tissue.rest[v]);
  }
  return fit_camera(View::Mouth, mouth, aspect, fov_y_deg, 1.6);
}

// ---------------------------------------------------------------------------------------------
// Colours

const char* to_string(ColourMap map) { return map == ColourMap::Inferno ? "inferno" : "viridis"; }

ColourMap parse_colour_map(const std::string& name) {
  if (name == "viridis") return ColourMap::Viridis;
  if (name == "inferno") return ColourMap::Inferno;
  throw Error("unknown colour map '" + name + "': choose viridis or inferno");
}

Rgba colour_map(ColourMap map, double t) {
  // Nine evenly spaced stops of each map (sRGB), interpolated linearly.
  static constexpr std::array<std::array<int, 3>, 9> kViridis = {{{68, 1, 84},
                                                                  {71, 44, 122},
                                                                  {59, 81, 139},
                                                                  {44, 113, 142},
                                                                  {33, 144, 141},
                                                                  {39, 173, 129},
                                                                  {92, 200, 99},
                                                                  {170, 220, 50},
                                                                  {253, 231, 37}}};
  static constexpr std::array<std::array<int, 3>, 9> kInferno = {{{0, 0, 4},
                                                                  {31, 12, 72},
                                                                  {85, 15, 109},
                                                                  {136, 34, 106},
                                                                  {186, 54, 85},
                                                                  {227, 89, 51},
                                                                  {249, 142, 9},
                                                                  {249, 203, 53},
                                                                  {252, 255, 164}}};
  const auto& stops = map == ColourMap::Inferno ? kInferno : kViridis;
  if (!(t >= 0)) t = 0;  // NaN too
  t = std::min(t, 1.0) * 8.0;
  const int i = std::min(static_cast<int>(t), 7);
  const double f = t - i;
  auto ch = [&](int k) {
    return static_cast<std::uint8_t>(
        std::lround(stops[i][k] + f * (stops[i + 1][k] - stops[i][k])));
  };
  return {ch(0), ch(1), ch(2), 255};
}

Rgba activation_colour(double a) {
  a = std::clamp(std::isfinite(a) ? a : 0.0, 0.0, 1.0);
  const std::array<double, 3> rest = {128, 146, 176}, active = {214, 34, 30};
  Rgba c;
  for (int k = 0; k < 3; ++k) {
    const double lo = std::pow(rest[k] / 255.0, 2.2), hi = std::pow(active[k] / 255.0, 2.2);
    const double v = std::pow(lo + a * (hi - lo), 1 / 2.2);
    (k == 0 ? c.r : k == 1 ? c.g : c.b) = static_cast<std::uint8_t>(std::lround(255 * v));
  }
  return c;
}

namespace {

// The smallest m x 10^k (m one of `steps`, ascending, ending in 10) not below v.
double ceiling_of(double v, std::initializer_list<double> steps) {
  if (!(v > 0) || !std::isfinite(v)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(v)));
  for (double m : steps)
    if (m * p >= v * (1 - 1e-9)) return m * p;
  return 10 * p;
}

// Tick spacing: 1, 2, 2.5 or 5 x 10^k.
double tick_ceiling(double v) { return ceiling_of(v, {1.0, 2.0, 2.5, 5.0, 10.0}); }

}  // namespace

double nice_ceiling(double v) {
  return ceiling_of(v, {1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0});
}

// ---------------------------------------------------------------------------------------------
// Layers

Layers parse_layers(const std::string& list) {
  Layers l{false, false, false, false};
  std::stringstream ss(list);
  std::string item;
  bool any = false;
  while (std::getline(ss, item, ',')) {
    item.erase(0, item.find_first_not_of(" \t"));
    item.erase(item.find_last_not_of(" \t") + 1);
    if (item.empty()) continue;
    any = true;
    if (item == "skin") {
      l.skin = true;
    } else if (item == "fascia") {
      l.fascia = true;
    } else if (item == "bone") {
      l.bone = true;
    } else if (item == "muscles" || item == "muscle") {
      l.muscles = true;
    } else if (item == "all") {
      l = {true, true, true, true};
    } else {
      throw Error("unknown layer '" + item + "' in '" + list +
                  "': choose from skin, fascia, bone, muscles (or all)");
    }
  }
  if (!any) throw Error("no layer in '" + list + "': choose from skin, fascia, bone, muscles");
  return l;
}

std::string to_string(const Layers& l) {
  std::string s;
  auto add = [&](bool on, const char* name) {
    if (on) s += (s.empty() ? "" : ",") + std::string(name);
  };
  add(l.skin, "skin");
  add(l.fascia, "fascia");
  add(l.bone, "bone");
  add(l.muscles, "muscles");
  return s;
}

Cutaway parse_cutaway(const std::string& name) {
  for (Cutaway c : {Cutaway::Auto, Cutaway::Clip, Cutaway::Transparent, Cutaway::None})
    if (name == to_string(c)) return c;
  throw Error("unknown cut-away '" + name + "': choose auto, clip, transparent or none");
}

const char* to_string(Cutaway c) {
  switch (c) {
    case Cutaway::Auto:
      return "auto";
    case Cutaway::Clip:
      return "clip";
    case Cutaway::Transparent:
      return "transparent";
    case Cutaway::None:
      return "none";
  }
  return "?";
}

// ---------------------------------------------------------------------------------------------
// Scenes of the face

namespace {

void check_pose(const Tissue& t, const Eigen::VectorXd& x, const char* what) {
  if (x.size() != 3 * static_cast<Eigen::Index>(t.num_nodes())) {
    std::ostringstream s;
    s << "render: the " << what << " has " << x.size() << " coordinates, the tissue needs 3 x "
      << t.num_nodes() << " = " << 3 * t.num_nodes();
    throw Error(s.str());
  }
}

std::vector<Vec3> surface_positions(const Tissue& t, const Eigen::VectorXd& x, Surface s) {
  std::vector<Vec3> p(t.n);
  const int base = t.node(s, 0);
  for (int v = 0; v < t.n; ++v) p[v] = x.segment<3>(3 * (base + v));
  return p;
}

std::vector<double> surface_displacement_mm(const Tissue& t, const Eigen::VectorXd& x,
                                            const Eigen::VectorXd& ref, Surface s) {
  std::vector<double> d(t.n);
  const int base = t.node(s, 0);
  for (int v = 0; v < t.n; ++v)
    d[v] = 1e3 * (x.segment<3>(3 * (base + v)) - ref.segment<3>(3 * (base + v))).norm();
  return d;
}

// The displacement of a muscle end: the mean over its landmark vertices of the displacement of
// the layer node nearest to the end's rest position.
Vec3 anchor_shift(const Tissue& t, const Eigen::VectorXd& x, const Vec3& rest_point,
                  const std::vector<int>& vertices) {
  Vec3 sum = Vec3::Zero();
  int n = 0;
  for (int v : vertices) {
    if (v < 0 || v >= t.n) continue;
    int best = -1;
    double best_d = 1e300;
    for (Surface s : {Surface::Skin, Surface::Fascia, Surface::Bone}) {
      const int node = t.node(s, v);
      const double d = (t.rest[node] - rest_point).squaredNorm();
      if (d < best_d) {
        best_d = d;
        best = node;
      }
    }
    sum += x.segment<3>(3 * best) - t.rest[best];
    ++n;
  }
  return n > 0 ? Vec3(sum / n) : Vec3::Zero();
}

// A ribbon behind the lip seam, sloping back from it, so that parted lips show a dark mouth.
SceneMesh mouth_cavity(const Tissue& t, const std::vector<Vec3>& skin,
                       const std::vector<Vec3>& normals) {
  SceneMesh m;
  m.colour = {58, 22, 24, 255};
  m.specular = 0.0f;
  m.wrap = 0.5f;
  std::vector<std::pair<double, std::pair<int, int>>> seam;
  for (const auto& [u, l] : t.face.seam_pairs) seam.push_back({t.rest[u].x(), {u, l}});
  if (seam.size() < 2) return m;
  std::sort(seam.begin(), seam.end());
  // The seam line from mouth corner to mouth corner: the shared corner vertex next to both copies
  // of each end pair (when there is one), then the pairs' midpoints.
  auto corner_of = [&](const std::pair<int, int>& end, double side) {
    int best = -1;
    if (end.first >= static_cast<int>(t.topology.neighbours.size())) return best;
    const auto& nu = t.topology.neighbours[end.first];
    const auto& nl = t.topology.neighbours[end.second];
    for (int w : nu) {
      if (!std::binary_search(nl.begin(), nl.end(), w)) continue;
      if ((t.rest[w].x() - t.rest[end.first].x()) * side <= 0) continue;
      if (best < 0 || (t.rest[w].x() - t.rest[best].x()) * side > 0) best = w;
    }
    return best;
  };
  std::vector<Vec3> line, line_n;
  std::vector<double> gap;  // how far the lips part there [m]
  auto add = [&](const Vec3& p, Vec3 n, double g) {
    line.push_back(p);
    line_n.push_back(n.norm() > 1e-12 ? Vec3(n.normalized()) : Vec3::UnitZ());
    gap.push_back(g);
  };
  const int first = corner_of(seam.front().second, -1), last = corner_of(seam.back().second, 1);
  if (first >= 0) add(skin[first], normals[first], 0);
  for (const auto& entry : seam) {
    const auto& [u, l] = entry.second;
    add(0.5 * (skin[u] + skin[l]), normals[u] + normals[l], (skin[u] - skin[l]).norm());
  }
  if (last >= 0) add(skin[last], normals[last], 0);
  // A little past the corners, which the offset below would otherwise pull inward.
  const Vec3 head = line.front() + 2.5e-3 * (line.front() - line[1]).normalized();
  const Vec3 tail = line.back() + 2.5e-3 * (line.back() - line[line.size() - 2]).normalized();
  line.insert(line.begin(), head);
  line_n.insert(line_n.begin(), line_n.front());
  gap.insert(gap.begin(), gap.front());
  line.push_back(tail);
  line_n.push_back(line_n.back());
  gap.push_back(gap.back());
  // Arc length, for a cavity tallest in the middle, lower at the corners.
  std::vector<double> s(line.size(), 0.0);
  for (std::size_t i = 1; i < line.size(); ++i) s[i] = s[i - 1] + (line[i] - line[i - 1]).norm();
  const double total = std::max(s.back(), 1e-9);
  const double h = 6e-3, back = 2.0e-3;
  for (std::size_t i = 0; i < line.size(); ++i) {
    // Facing the front (the lip normals at the seam can tilt far up or down when the lips part).
    const Vec3 n = (line_n[i] + 2 * Vec3::UnitZ()).normalized();
    const Vec3 up = (Vec3::UnitY() - n * n.y()).normalized();
    const double u = 2 * s[i] / total - 1;
    // Tall enough to fill the opening, however far the lips part.
    const double hi =
        std::max(h * (0.4 + 0.6 * std::sqrt(std::max(0.0, 1 - u * u))), 0.8 * gap[i] + 2e-3);
    const Vec3 core = line[i] - back * n;
    m.positions.push_back(core + hi * up - hi * n);
    m.positions.push_back(core);
    m.positions.push_back(core - hi * up - hi * n);
  }
  const int k = static_cast<int>(line.size());
  for (int i = 0; i + 1 < k; ++i) {
    for (int r = 0; r < 2; ++r) {
      const int a = 3 * i + r, b = 3 * (i + 1) + r;
      m.triangles.push_back({a, a + 1, b});
      m.triangles.push_back({b, a + 1, b + 1});
    }
  }
  return m;
}

// The mouth behind the teeth: a dark wall around the back of the arch, behind both rows' lingual
// faces and as wide as the mouth, from above the upper crowns to below the lower ones. Its top
// stays with the skull and its bottom moves with the lower row (the jaw), so that it fills any
// opening and stays inside the head, where the skin hides it.
SceneMesh mouth_interior(const Teeth& teeth, const Eigen::VectorXd& x) {
  SceneMesh m;
  m.colour = {58, 22, 24, 255};
  m.specular = 0.0f;
  m.wrap = 0.5f;
  const TeethRow& up = teeth.rows.front();
  const TeethRow& low = teeth.rows.back();
  const RowMotion jaw = row_motion(low, x);
  const Vec3 c = up.arch_centre();
  const double depth = up.arch_radius_m - up.thickness_m - 3e-3, width = 30e-3;
  const double top = up.front_m.y() + up.crown_height_m + 5e-3;
  const double middle = 0.5 * (up.front_m.y() + low.front_m.y());
  const double bottom = low.front_m.y() - low.crown_height_m - 8e-3;
  constexpr int kColumns = 32;
  for (int j = 0; j <= kColumns; ++j) {
    const double th = std::numbers::pi * (static_cast<double>(j) / kColumns - 0.5);
    const Vec3 n = Vec3(depth * std::sin(th), 0, width * std::cos(th)).normalized();
    for (int r = 0; r < 3; ++r) {
      const double y = r == 0 ? top : r == 1 ? middle : bottom;
      const Vec3 p(c.x() + width * std::sin(th), y, c.z() + depth * std::cos(th));
      m.positions.push_back(r == 2 ? Vec3(jaw.rotation * p + jaw.translation) : p);
      m.normals.push_back(r == 2 ? Vec3(jaw.rotation * n) : n);
    }
  }
  for (int j = 0; j < kColumns; ++j) {
    for (int r = 0; r < 2; ++r) {
      const int a = 3 * j + r, b = 3 * (j + 1) + r;
      m.triangles.push_back({a, a + 1, b + 1});
      m.triangles.push_back({a, b + 1, b});
    }
  }
  return m;
}

Rgba mix(Rgba a, Rgba b, double t) {
  auto ch = [&](std::uint8_t x, std::uint8_t y) {
    return static_cast<std::uint8_t>(std::lround(x + t * (y - x)));
  };
  return {ch(a.r, b.r), ch(a.g, b.g), ch(a.b, b.b), 255};
}

// Skin colour per vertex: the red lip in `lip`, its one-ring outside half-way blended.
std::vector<Rgba> lip_colours(const Tissue& t, Rgba skin, Rgba lip) {
  std::vector<Rgba> c(t.n, skin);
  for (int v = 0; v < t.n; ++v) {
    if (t.face.lip[v] != LipPart::None) {
      c[v] = lip;
      continue;
    }
    if (v < static_cast<int>(t.topology.neighbours.size())) {
      for (int w : t.topology.neighbours[v]) {
        if (w < t.n && t.face.lip[w] != LipPart::None) {
          c[v] = mix(skin, lip, 0.35);
          break;
        }
      }
    }
  }
  return c;
}

}  // namespace

std::vector<double> skin_displacement_mm(const Tissue& tissue, const Eigen::VectorXd& x,
                                         const Eigen::VectorXd& reference) {
  check_pose(tissue, x, "pose");
  check_pose(tissue, reference, "reference pose");
  return surface_displacement_mm(tissue, x, reference, Surface::Skin);
}

Camera render_camera(const Tissue& tissue, const RenderOptions& o, int width, int height) {
  if (o.camera) return *o.camera;
  return view_camera(tissue, o.view, static_cast<double>(width) / std::max(height, 1), o.fov_y_deg);
}

namespace {

void check_scene_inputs(const Tissue& t, const Eigen::VectorXd& x, const Eigen::VectorXd* reference,
                        const Rig* rig, const std::vector<double>* activations,
                        const RenderOptions& o) {
  check_pose(t, x, "pose");
  if (reference) check_pose(t, *reference, "reference pose");
  if (o.heatmap && !reference)
    throw Error("render: the displacement heat map needs a reference pose");
  if (rig && activations && activations->size() != rig->muscles.size()) {
    std::ostringstream s;
    s << "render: " << activations->size() << " activations for a rig of " << rig->muscles.size()
      << " muscles";
    throw Error(s.str());
  }
}

// Background, lighting and the heat map's range (from the skin's largest displacement when the
// options give none).
Scene empty_scene(const Tissue& t, const Eigen::VectorXd& x, const Eigen::VectorXd* reference,
                  const RenderOptions& o) {
  Scene scene;
  scene.background = o.background;
  scene.lighting = o.lighting;
  scene.colour_map = o.colour_map;
  scene.scalar_min = o.heat_min_mm;
  scene.scalar_max = o.heat_max_mm;
  if (o.heatmap && !(o.heat_max_mm > o.heat_min_mm)) {
    const auto d = surface_displacement_mm(t, x, *reference, Surface::Skin);
    scene.scalar_min = 0;
    scene.scalar_max = nice_ceiling(d.empty() ? 0.0 : *std::max_element(d.begin(), d.end()));
  }
  return scene;
}

// Clip planes through the camera's target, normal to the image's right direction: the outer
// surface loses the image's right half, each deeper one a band further out.
struct CutPlanes {
  Vec3 into;  // the image direction of the cut-away side
  Vec3 target;
  double half_width = 0;

  // `into`: the image's right (the subject's left) in the frontal views and custom cameras, the
  // face's front in the lateral ones.
  CutPlanes(const Tissue& t, const Camera& camera, const RenderOptions& o)
      : into(camera.right()), target(camera.target) {
    if (!o.camera && (o.view == View::Left || o.view == View::Right)) {
      const Vec3 f = camera.forward();
      const Vec3 front = Vec3::UnitZ() - f * f.z();
      if (front.norm() > 1e-6) into = front.normalized();
    }
    for (int v = 0; v < t.n; ++v)
      half_width = std::max(half_width, (t.rest[v] - camera.target).dot(into));
  }

  Eigen::Vector4d at(int step) const {
    const double offset = step * 0.35 * half_width;
    // (Element by element: GCC 12 with AVX reports the comma initialiser's 4-wide packet
    // reads of a Vec3 as out of bounds.)
    Eigen::Vector4d plane(-into.x(), -into.y(), -into.z(), into.dot(target) + offset);
    return plane;
  }
};

struct SurfaceLayer {
  Surface surface;
  bool shown, has_below;
  Rgba colour;
  float specular, shininess, wrap;
};

// The skin as drawn, for the mouth cavity; `opaque_uncut`: whether it hides what is inside.
struct SkinShown {
  std::vector<Vec3> positions, normals;
  bool opaque_uncut = false;
};

// The shown surfaces, bone first; the ones with something deeper shown are cut away.
SkinShown add_surfaces(Scene& scene, const Tissue& t, const Eigen::VectorXd& x,
                       const Eigen::VectorXd* reference, const RenderOptions& o, bool muscles,
                       Cutaway cut, const CutPlanes& planes) {
  const Layers& L = o.layers;
  const bool below_skin = L.fascia || L.bone || muscles;
  const bool below_fascia = L.bone || muscles;
  const std::array<SurfaceLayer, 3> layers = {{
      {Surface::Bone, L.bone, false, {214, 205, 182, 255}, 0.1f, 16.0f, 0.05f},
      {Surface::Fascia, L.fascia, below_fascia, {214, 168, 120, 255}, 0.18f, 20.0f, 0.2f},
      {Surface::Skin, L.skin, below_skin, o.skin_colour, 0.22f, 24.0f, 0.3f},
  }};
  int outer_rank = 0;  // clip step of the next surface from the outside
  std::array<int, 3> rank{};
  for (int i = 2; i >= 0; --i) {
    if (layers[i].shown && layers[i].has_below) rank[i] = outer_rank++;
  }
  SkinShown skin;
  for (int i = 0; i < 3; ++i) {
    const SurfaceLayer& layer = layers[i];
    if (!layer.shown) continue;
    SceneMesh m;
    m.positions = surface_positions(t, x, layer.surface);
    m.triangles = t.triangles;
    m.normals = vertex_normals(m.positions, m.triangles);
    m.colour = layer.colour;
    m.specular = layer.specular;
    m.shininess = layer.shininess;
    m.wrap = layer.wrap;
    m.wireframe = o.wireframe;
    if (o.heatmap) {
      const auto d = surface_displacement_mm(t, x, *reference, layer.surface);
      m.scalars.assign(d.begin(), d.end());
    }
    if (layer.has_below && cut == Cutaway::Clip) m.clip_plane = planes.at(rank[i]);
    if (layer.has_below && cut == Cutaway::Transparent) m.opacity = i == 2 ? 0.55f : 0.65f;
    if (layer.surface == Surface::Skin && !o.heatmap &&
        t.face.lip.size() == static_cast<std::size_t>(t.n))
      m.colours = lip_colours(t, o.skin_colour, o.lip_colour);
    if (layer.surface == Surface::Skin) {
      skin.positions = m.positions;
      skin.normals = m.normals;
      skin.opaque_uncut = !m.clip_plane && m.opacity >= 1.0f;
    }
    scene.meshes.push_back(std::move(m));
  }
  return skin;
}

// The teeth rows, drawn first.
void add_teeth(Scene& scene, const Teeth& teeth, const Eigen::VectorXd& x, const RenderOptions& o) {
  for (const TeethRow& row : teeth.rows) {
    TeethMesh tm = row_mesh(row, row_motion(row, x));
    SceneMesh m;
    m.positions = std::move(tm.positions);
    m.normals = std::move(tm.normals);
    m.triangles = std::move(tm.triangles);
    m.colour = o.teeth_colour;
    m.specular = 0.35f;
    m.shininess = 40;
    m.wrap = 0.2f;
    scene.meshes.insert(scene.meshes.begin(), std::move(m));
  }
}

// A cylinder per muscle (the lip muscles: a chain along their middle contour), coloured by
// activation; `keep` clips them to one side.
void add_muscles(Scene& scene, const Tissue& t, const Eigen::VectorXd& x, const Rig& rig,
                 const std::vector<double>* activations, const RenderOptions& o,
                 const std::optional<Eigen::Vector4d>& keep) {
  for (std::size_t k = 0; k < rig.muscles.size(); ++k) {
    const Muscle& mu = rig.muscles[k];
    if (mu.kind == MuscleKind::Jaw) continue;  // a channel, not a muscle to draw
    auto add = [&](const Vec3& a, const Vec3& b, double radius_m) {
      SceneCylinder c;
      c.muscle = static_cast<int>(k);
      c.a = a;
      c.b = b;
      c.radius_m = o.muscle_radius_scale * radius_m;
      c.colour = activation_colour(activations ? (*activations)[k] : 0.0);
      c.clip_plane = keep;
      scene.cylinders.push_back(c);
    };
    if (mu.contours.empty()) {
      add(mu.a + anchor_shift(t, x, mu.a, mu.a_vertices),
          mu.b + anchor_shift(t, x, mu.b, mu.b_vertices),
          mu.radius_m > 0 ? mu.radius_m : 0.5 * mu.width_m);
      continue;
    }
    // Fibres along the lips: the middle contour, as a chain of thin cylinders on the fascia.
    const std::vector<int>& path = mu.contours[mu.contours.size() / 2];
    for (std::size_t q = 1; q < path.size(); ++q)
      add(x.segment<3>(3 * t.node(Surface::Fascia, path[q - 1])),
          x.segment<3>(3 * t.node(Surface::Fascia, path[q])), 0.5 * mu.thickness_m);
  }
}

}  // namespace

Scene make_scene(const Tissue& t, const Eigen::VectorXd& x, const Eigen::VectorXd* reference,
                 const Rig* rig, const std::vector<double>* activations, const RenderOptions& o,
                 const Camera& camera) {
  check_scene_inputs(t, x, reference, rig, activations, o);
  const Layers& L = o.layers;
  const bool muscles = L.muscles && rig != nullptr;
  Scene scene = empty_scene(t, x, reference, o);

  // Which shown surfaces have something deeper shown (and so get cut away).
  const bool below_fascia = L.bone || muscles;
  Cutaway cut = o.cutaway;
  if (cut == Cutaway::Auto) {
    cut = (L.skin && (L.fascia || L.bone)) || (!L.skin && L.fascia && below_fascia) ? Cutaway::Clip
          : (muscles && (L.skin || L.fascia)) ? Cutaway::Transparent
                                              : Cutaway::None;
  }
  const CutPlanes planes(t, camera, o);
  const SkinShown skin = add_surfaces(scene, t, x, reference, o, muscles, cut, planes);
  const bool teeth = o.teeth && rig && !rig->teeth->empty() && L.skin && skin.opaque_uncut;
  if (teeth) add_teeth(scene, *rig->teeth, x, o);
  if (o.mouth_cavity && L.skin && skin.opaque_uncut) {
    // Behind the teeth when there are some (a cavity in front of them would hide them).
    SceneMesh cavity =
        teeth ? mouth_interior(*rig->teeth, x) : mouth_cavity(t, skin.positions, skin.normals);
    if (!cavity.triangles.empty()) scene.meshes.insert(scene.meshes.begin(), std::move(cavity));
  }
  if (muscles) {
    std::optional<Eigen::Vector4d> keep;   // only on the cut-away side: elsewhere they would
    if (cut == Cutaway::Clip && L.skin) {  // poke through the skin
      const Vec3& into = planes.into;
      keep = Eigen::Vector4d(into.x(), into.y(), into.z(), -into.dot(camera.target));
    }
    add_muscles(scene, t, x, *rig, activations, o, keep);
  }
  return scene;
}

// ---------------------------------------------------------------------------------------------
// Colour bar, views and grids

namespace {

std::string format_tick(double v, int decimals) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

int text_scale_for(int height) {
  return std::max(1, static_cast<int>(std::lround(height / 320.0)));
}

}  // namespace

Image colour_bar(ColourMap map, double min_mm, double max_mm, int height, Rgba background, int s) {
  s = std::max(s, 1);
  if (!(max_mm > min_mm)) max_mm = min_mm + 1;
  const double step = tick_ceiling((max_mm - min_mm) / 5.0);
  int decimals = 0;
  while (decimals < 3 && std::abs(step * std::pow(10.0, decimals) -
                                  std::round(step * std::pow(10.0, decimals))) > 1e-6) {
    ++decimals;
  }
  if (std::abs(min_mm * std::pow(10.0, decimals) - std::round(min_mm * std::pow(10.0, decimals))) >
      1e-6)
    decimals = std::min(3, decimals + 1);
  std::vector<double> ticks;
  for (double v = std::ceil(min_mm / step - 1e-9) * step; v <= max_mm + 1e-9 * step; v += step)
    ticks.push_back(std::abs(v) < 1e-9 * step ? 0.0 : v);  // no "-0"
  int label_w = 0;
  for (double v : ticks) label_w = std::max(label_w, text_size(format_tick(v, decimals), s).width);
  const std::string unit = "mm";
  const TextSize unit_size = text_size(unit, s);
  const int pad = 4 * s, bar_w = 14 * s, tick_w = 4 * s, gap = 3 * s;
  const int glyph_h = text_size("0", s).height;
  const int width = pad + bar_w + tick_w + gap + std::max(label_w, unit_size.width) + pad;
  Image img(width, std::max(height, 1), background);
  const int y0 = pad + unit_size.height + 2 * pad;                // top of the bar (max)
  const int y1 = std::max(y0 + 2, img.height() - pad - glyph_h);  // bottom (min)
  const Rgba ink = {40, 40, 40, 255};
  draw_text(img, pad, pad, unit, ink, s);
  const int x0 = pad;
  for (int y = y0; y <= y1; ++y) {
    const double t = static_cast<double>(y1 - y) / std::max(y1 - y0, 1);
    fill_rect(img, x0, y, bar_w, 1, colour_map(map, t));
  }
  // Frame.
  fill_rect(img, x0, y0, bar_w, 1, ink);
  fill_rect(img, x0, y1, bar_w, 1, ink);
  fill_rect(img, x0, y0, 1, y1 - y0 + 1, ink);
  fill_rect(img, x0 + bar_w - 1, y0, 1, y1 - y0 + 1, ink);
  for (double v : ticks) {
    const double t = (v - min_mm) / (max_mm - min_mm);
    const int y = static_cast<int>(std::lround(y1 - t * (y1 - y0)));
    fill_rect(img, x0 + bar_w, y - (s - 1) / 2, tick_w, s, ink);
    const std::string label = format_tick(v, decimals);
    draw_text(img, x0 + bar_w + tick_w + gap, y - text_size("0", s).height / 2 + s, label, ink, s);
  }
  return img;
}

Image render_view(const Tissue& tissue, const Eigen::VectorXd& x, const Eigen::VectorXd* reference,
                  const Rig* rig, const std::vector<double>* activations, const RenderOptions& o) {
  if (o.width < 16 || o.height < 16 || o.width > 8192 || o.height > 8192)
    throw Error("render: image size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                " is invalid (16 to 8192 pixels a side)");
  const int s = text_scale_for(o.height);
  Image bar;
  RenderOptions opt = o;
  if (o.heatmap && o.colour_bar) {
    if (!reference) throw Error("render: the displacement heat map needs a reference pose");
    if (!(opt.heat_max_mm > opt.heat_min_mm)) {
      const auto d = skin_displacement_mm(tissue, x, *reference);
      opt.heat_min_mm = 0;
      opt.heat_max_mm = nice_ceiling(d.empty() ? 0.0 : *std::max_element(d.begin(), d.end()));
    }
    bar = colour_bar(o.colour_map, opt.heat_min_mm, opt.heat_max_mm, o.height, o.background, s);
  }
  const int scene_w = std::max(16, o.width - bar.width());
  const Camera cam = render_camera(tissue, opt, scene_w, o.height);
  const Scene scene = make_scene(tissue, x, reference, rig, activations, opt, cam);
  Image img = shared_offscreen_renderer().render(scene, cam, scene_w, o.height);
  if (!bar.empty()) {
    Image out(o.width, o.height, o.background);
    blit(out, img, 0, 0);
    blit(out, bar, scene_w, 0);
    img = std::move(out);
  }
  if (!o.title.empty()) {
    const TextSize ts = text_size(o.title, s);
    draw_text(img, (img.width() - bar.width() - ts.width) / 2, 6 * s, o.title, {40, 40, 40, 255},
              s);
  }
  return img;
}

Image render_grid(const Tissue& tissue, const std::vector<RenderPanel>& panels,
                  const Eigen::VectorXd* reference, const Rig* rig, const RenderOptions& o,
                  int columns) {
  RenderOptions opt = o;
  opt.colour_bar = false;
  opt.title.clear();
  if (o.heatmap) {
    if (!reference) throw Error("render: the displacement heat map needs a reference pose");
    if (!(opt.heat_max_mm > opt.heat_min_mm)) {
      double worst = 0;
      for (const RenderPanel& p : panels) {
        if (!p.x) continue;
        const auto d = skin_displacement_mm(tissue, *p.x, *reference);
        if (!d.empty()) worst = std::max(worst, *std::max_element(d.begin(), d.end()));
      }
      opt.heat_min_mm = 0;
      opt.heat_max_mm = nice_ceiling(worst);
    }
  }
  const int s = text_scale_for(o.height);
  std::vector<Image> images;
  for (const RenderPanel& p : panels) {
    if (!p.x) throw Error("render: grid panel '" + p.title + "' has no pose");
    Image img = render_view(tissue, *p.x, reference, rig, p.activations, opt);
    images.push_back(p.title.empty() ? std::move(img)
                                     : titled(img, p.title, s, {40, 40, 40, 255}, o.background));
  }
  Image g = grid(images, columns, 4 * s, o.background);
  if (o.heatmap && o.colour_bar) {
    const Image bar =
        colour_bar(o.colour_map, opt.heat_min_mm, opt.heat_max_mm, o.height, o.background, s);
    g = hstack({g, bar}, 0, o.background);
  }
  if (!o.title.empty()) g = titled(g, o.title, s + 1, {30, 30, 30, 255}, o.background);
  return g;
}

}  // namespace sabiom
