#include <dlfcn.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numbers>
#include <optional>
#include <queue>
#include <sabiom/core/error.hpp>
#include <sabiom/rig/rig.hpp>
#include <set>
#include <sstream>

#include "core/json_limits.hpp"

namespace sabiom {

const char* to_string(MuscleKind kind) {
  switch (kind) {
    case MuscleKind::Linear:
      return "linear";
    case MuscleKind::Sphincter:
      return "sphincter";
    case MuscleKind::Jaw:
      return "jaw";
  }
  return "?";
}

const char* to_string(Side side) {
  switch (side) {
    case Side::Left:
      return "L";
    case Side::Right:
      return "R";
    case Side::None:
      break;
  }
  return "";
}

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

using Json = nlohmann::json;

std::string json_text(const Json& j) {
  std::string s = j.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

// Reads a rig file's fields with messages "FILE: muscle 'NAME': field 'F': what".
struct Reader {
  const std::string& source;
  std::string context;  // "muscle 'X'" or "defaults"

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    std::string msg = context;
    if (!field.empty()) msg += (msg.empty() ? "" : ": ") + std::string("field '") + field + "'";
    throw file_error(source, msg + ": " + what);
  }
  const Json& require(const Json& obj, const std::string& field) const {
    auto it = obj.find(field);
    if (it == obj.end()) fail("", "missing field '" + field + "'");
    return *it;
  }
  double number(const Json& v, const std::string& field) const {
    if (!v.is_number()) fail(field, "expected a number, got " + json_text(v));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(field, "not a finite number");
    return d;
  }
  double positive(const Json& obj, const std::string& field, std::optional<double> fallback,
                  bool allow_zero = false) const {
    auto it = obj.find(field);
    if (it == obj.end()) {
      if (!fallback) fail("", "missing field '" + field + "'");
      return *fallback;
    }
    const double d = number(*it, field);
    if (allow_zero ? d < 0 : d <= 0) {
      std::ostringstream s;
      s << "must be " << (allow_zero ? ">= 0" : "> 0") << ", got " << d;
      fail(field, s.str());
    }
    return d;
  }
  std::string string(const Json& v, const std::string& field) const {
    if (!v.is_string()) fail(field, "expected a string, got " + json_text(v));
    return v.get<std::string>();
  }
  void only(const Json& obj, std::initializer_list<const char*> allowed) const {
    // Items, not a structured binding: clang 14 (the fuzz build) cannot capture bindings.
    for (const auto& item : obj.items()) {
      const std::string& key = item.key();
      if (std::none_of(allowed.begin(), allowed.end(), [&](const char* a) { return key == a; })) {
        std::string list;
        for (const char* a : allowed) list += (list.empty() ? "" : ", ") + std::string(a);
        fail("", "unknown field '" + key + "' (known: " + list + ")");
      }
    }
  }

  Surface surface(const Json& v, const std::string& field) const {
    const std::string s = lower(string(v, field));
    if (s == "skin") return Surface::Skin;
    if (s == "fascia") return Surface::Fascia;
    if (s == "bone") return Surface::Bone;
    fail(field, "unknown surface '" + s + "' (skin, fascia or bone)");
  }

  std::string landmark(const Json& v, const std::string& field) const {
    if (v.is_number_integer()) return std::to_string(v.get<long long>());
    if (v.is_string() && !v.get<std::string>().empty()) return v.get<std::string>();
    fail(field, "a landmark is a vertex index or a landmark name, got " + json_text(v));
  }

  // An anchor: 61, "cheilion_right", or {"landmark": 61 | "landmarks": [13, 14],
  // "offset_mm": [x, y, z], "surface": "bone"}.
  Anchor anchor(const Json& v, const std::string& field, Surface default_surface) const {
    Anchor a;
    a.surface = default_surface;
    if (!v.is_object()) {
      a.landmarks.push_back(landmark(v, field));
      return a;
    }
    Reader sub{source, context + ": " + field};
    sub.only(v, {"landmark", "landmarks", "offset_mm", "surface"});
    if (v.contains("landmark") == v.contains("landmarks"))
      sub.fail("", "give exactly one of 'landmark' or 'landmarks'");
    if (v.contains("landmark")) {
      a.landmarks.push_back(sub.landmark(v["landmark"], "landmark"));
    } else {
      const Json& list = v["landmarks"];
      if (!list.is_array() || list.empty())
        sub.fail("landmarks", "expected a non-empty list, got " + json_text(list));
      for (const Json& e : list) a.landmarks.push_back(sub.landmark(e, "landmarks"));
    }
    if (v.contains("offset_mm")) {
      const Json& o = v["offset_mm"];
      if (!o.is_array() || o.size() != 3)
        sub.fail("offset_mm", "expected [x, y, z] in mm, got " + json_text(o));
      for (int k = 0; k < 3; ++k) a.offset_m[k] = sub.number(o[k], "offset_mm") * 1e-3;
    }
    if (v.contains("surface")) a.surface = sub.surface(v["surface"], "surface");
    return a;
  }
};

struct Defaults {
  double stress_pa = 250e3;
  double tau_s = 0.026;
  std::optional<double> thickness_m;
  std::optional<double> extend_factor;  // extend = this x radius, when a muscle gives none
  double profile_power = 1.0;
  double normal_fraction = 1.0;
};

// The muscle's kind, the sides it exists on and the side its anchors are named for.
void parse_kind_and_sides(const Reader& r, const Json& j, MuscleSpec& m) {
  const std::string kind = lower(r.string(r.require(j, "kind"), "kind"));
  if (kind == "linear") {
    m.kind = MuscleKind::Linear;
  } else if (kind == "sphincter") {
    m.kind = MuscleKind::Sphincter;
  } else {
    r.fail("kind", "unknown kind '" + kind + "' (linear or sphincter)");
  }
  const std::string side = lower(r.string(r.require(j, "side"), "side"));
  if (side == "both") {
    m.sides = {Side::Right, Side::Left};
  } else if (side == "none" || side == "midline") {
    m.sides = {Side::None};
  } else if (side == "l" || side == "left") {
    m.sides = {Side::Left};
  } else if (side == "r" || side == "right") {
    m.sides = {Side::Right};
  } else {
    r.fail("side", "unknown side '" + side + "' (both, L, R or none)");
  }
  m.anchor_side = Side::Right;
  if (j.contains("anchor_side")) {
    const std::string as = lower(r.string(j["anchor_side"], "anchor_side"));
    if (as == "l" || as == "left") {
      m.anchor_side = Side::Left;
    } else if (as == "r" || as == "right") {
      m.anchor_side = Side::Right;
    } else {
      r.fail("anchor_side", "unknown side '" + as + "' (L or R)");
    }
  }
  if (m.sides.size() == 1 && m.sides[0] != Side::None) m.anchor_side = m.sides[0];
}

// A linear muscle's origin and insertion; a sphincter's axis and centre, or its contours.
void parse_geometry(const Reader& r, const Json& j, MuscleSpec& m) {
  if (m.kind == MuscleKind::Linear) {
    if (j.contains("axis") || j.contains("centre") || j.contains("contours"))
      r.fail(j.contains("axis")     ? "axis"
             : j.contains("centre") ? "centre"
                                    : "contours",
             "only for a sphincter");
    m.a = r.anchor(r.require(j, "origin"), "origin", Surface::Bone);
    m.b = r.anchor(r.require(j, "insertion"), "insertion", Surface::Skin);
  } else {
    if (j.contains("origin") || j.contains("insertion"))
      r.fail(j.contains("origin") ? "origin" : "insertion",
             "a sphincter has no origin or insertion: give 'axis' and 'centre'");
    if (j.contains("contours")) {
      const Json& c = j["contours"];
      if (!c.is_array() || c.empty())
        r.fail("contours", "expected a non-empty list of landmark lists, got " + json_text(c));
      for (const Json& path : c) {
        if (!path.is_array() || path.size() < 2)
          r.fail("contours",
                 "a contour is a list of at least two landmarks, got " + json_text(path));
        std::vector<std::string> marks;
        for (const Json& e : path) marks.push_back(r.landmark(e, "contours"));
        m.contours.push_back(std::move(marks));
      }
      if (j.contains("axis") || j.contains("centre"))
        r.fail(j.contains("axis") ? "axis" : "centre",
               "a sphincter with contours pulls along them: no axis or centre");
      m.a.landmarks = {m.contours.front().front()};
      m.b.landmarks = {m.contours.front().back()};
      m.centre = m.b;
    } else {
      const Json& axis = r.require(j, "axis");
      if (!axis.is_array() || axis.size() != 2)
        r.fail("axis", "expected two anchors [a, b], got " + json_text(axis));
      m.a = r.anchor(axis[0], "axis", Surface::Skin);
      m.b = r.anchor(axis[1], "axis", Surface::Skin);
      m.centre = r.anchor(r.require(j, "centre"), "centre", Surface::Skin);
    }
  }
}

// A sphincter's ring axis and the protrusion it tilts the pull by.
void parse_ring(const Reader& r, const Json& j, MuscleSpec& m) {
  if (j.contains("ring_axis") || j.contains("protrusion")) {
    if (m.kind != MuscleKind::Sphincter)
      r.fail(j.contains("ring_axis") ? "ring_axis" : "protrusion", "only for a sphincter");
  }
  if (j.contains("ring_axis")) {
    const Json& v = j["ring_axis"];
    bool ok = v.is_array() && v.size() == 3;
    for (std::size_t c = 0; ok && c < 3; ++c) {
      ok = v[c].is_number() && std::isfinite(v[c].get<double>());
      if (ok) m.ring_axis[static_cast<int>(c)] = v[c].get<double>();
    }
    if (!ok || m.ring_axis.norm() < 1e-12)
      r.fail("ring_axis", "expected a non-zero direction [x, y, z], got " + json_text(v));
    m.ring_axis.normalize();
  }
  if (j.contains("protrusion")) {
    m.protrusion = r.positive(j, "protrusion", 0.0, true);
    if (m.protrusion >= 1)
      r.fail("protrusion", "must lie in [0, 1), got " + json_text(j["protrusion"]));
    if (m.protrusion > 0 && !j.contains("ring_axis"))
      r.fail("protrusion", "needs a ring_axis (the direction it tilts the pull toward)");
  }
}

// Sizes, profile, stress and time constant, with the rig's defaults.
void parse_sizes(const Reader& r, const Json& j, const Defaults& d, MuscleSpec& m) {
  m.width_m = r.positive(j, "width_mm", std::nullopt) * 1e-3;
  m.thickness_m =
      r.positive(j, "thickness_mm",
                 d.thickness_m ? std::optional<double>(*d.thickness_m * 1e3) : std::nullopt) *
      1e-3;
  m.radius_m = r.positive(j, "radius_mm", m.width_m * 0.5e3) * 1e-3;
  m.extend_m =
      r.positive(j, "extend_mm", d.extend_factor.value_or(1.0) * m.radius_m * 1e3, true) * 1e-3;
  m.profile_power = r.positive(j, "profile_power", d.profile_power);
  m.normal_fraction = r.positive(j, "normal_fraction",
                                 m.kind == MuscleKind::Linear ? d.normal_fraction : 1.0, true);
  if (m.normal_fraction > 1)
    r.fail("normal_fraction", "must lie in [0, 1], got " + std::to_string(m.normal_fraction));
  if (j.contains("ring_axis") && m.normal_fraction < 1)
    r.fail("ring_axis",
           "needs normal_fraction 1 (the pull is toward the axis, not along the skin)");
  m.stress_pa = r.positive(j, "stress_kpa", d.stress_pa * 1e-3) * 1e3;
  m.tau_s = r.positive(j, "tau_ms", d.tau_s * 1e3) * 1e-3;
}

// The surfaces the muscle acts on (a linear muscle: skin and fascia; a sphincter: all three).
void parse_surfaces(const Reader& r, const Json& j, MuscleSpec& m) {
  if (j.contains("surfaces")) {
    const Json& s = j["surfaces"];
    if (!s.is_array() || s.empty())
      r.fail("surfaces", "expected a non-empty list of skin, fascia, bone");
    for (const Json& e : s) m.surfaces.push_back(r.surface(e, "surfaces"));
    if (m.kind == MuscleKind::Linear &&
        std::find(m.surfaces.begin(), m.surfaces.end(), Surface::Bone) != m.surfaces.end())
      r.fail("surfaces", "a linear (cutaneous) muscle acts on skin and fascia only, not bone");
  } else if (m.kind == MuscleKind::Linear) {
    m.surfaces = {Surface::Skin, Surface::Fascia};
  } else {
    m.surfaces = {Surface::Skin, Surface::Fascia, Surface::Bone};
  }
}

MuscleSpec parse_muscle(const Json& j, const std::string& source, std::size_t index,
                        const Defaults& d) {
  Reader r{source, "muscle " + std::to_string(index)};
  if (!j.is_object()) r.fail("", "expected an object, got " + json_text(j));
  MuscleSpec m;
  m.name = r.string(r.require(j, "name"), "name");
  if (m.name.empty()) r.fail("name", "must not be empty");
  for (char c : m.name) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '.' || c == '-'))
      r.fail("name", "'" + m.name + "': use letters, digits, '_', '-' and '.'");
  }
  r.context = "muscle '" + m.name + "'";
  r.only(j,
         {"name",      "kind",       "side",    "anchor_side", "description",   "origin",
          "insertion", "axis",       "centre",  "width_mm",    "thickness_mm",  "radius_mm",
          "extend_mm", "stress_kpa", "tau_ms",  "surfaces",    "profile_power", "normal_fraction",
          "ring_axis", "protrusion", "contours"});
  parse_kind_and_sides(r, j, m);
  if (j.contains("description")) m.description = r.string(j["description"], "description");
  parse_geometry(r, j, m);
  parse_ring(r, j, m);
  parse_sizes(r, j, d, m);
  parse_surfaces(r, j, m);
  return m;
}

// A direction [x, y, z] (any length but zero), normalised.
Vec3 unit_vector(const Reader& r, const Json& obj, const std::string& field, const Vec3& fallback) {
  if (!obj.contains(field)) return fallback;
  const Json& v = obj[field];
  if (!v.is_array() || v.size() != 3) r.fail(field, "expected [x, y, z], got " + json_text(v));
  Vec3 d;
  for (int k = 0; k < 3; ++k) d[k] = r.number(v[k], field);
  if (!(d.norm() > 1e-9)) r.fail(field, "a direction must not be zero, got " + json_text(v));
  return d.normalized();
}

// A number of `field` within [lo, hi] (or (lo, hi] with `open_low`).
double ranged(const Reader& r, const Json& obj, const std::string& field, double lo, double hi,
              bool open_low, std::optional<double> fallback) {
  const double d = r.positive(obj, field, fallback, true);
  if ((open_low ? d <= lo : d < lo) || d > hi) {
    std::ostringstream s;
    s << "must lie in " << (open_low ? "(" : "[") << lo << ", " << hi << "], got " << d;
    r.fail(field, s.str());
  }
  return d;
}

JawSpec parse_jaw(const Json& j, const std::string& source) {
  Reader r{source, "jaw"};
  if (!j.is_object()) r.fail("", "expected an object, got " + json_text(j));
  r.only(j, {"description", "pivot", "axis", "max_angle_deg", "rotation_only_deg", "glide_mm",
             "glide_direction", "boundary", "boundary_slope_deg", "transition_mm", "tau_ms"});
  JawSpec s;
  if (j.contains("description")) s.description = r.string(j["description"], "description");
  s.pivot = r.anchor(r.require(j, "pivot"), "pivot", Surface::Bone);
  s.boundary = r.anchor(r.require(j, "boundary"), "boundary", Surface::Skin);
  s.axis = unit_vector(r, j, "axis", Vec3::UnitX());
  s.glide_direction = unit_vector(r, j, "glide_direction", Vec3::UnitZ());
  // Adult maximal opening is 40-60 mm at the incisors, about 25-35 deg: 45 deg bounds any jaw.
  const double max_deg = ranged(r, j, "max_angle_deg", 0, 45, true, {});
  const double rot_deg = ranged(r, j, "rotation_only_deg", 0, max_deg, false, max_deg);
  s.max_angle_rad = max_deg * std::numbers::pi / 180;
  s.rotation_only_rad = rot_deg * std::numbers::pi / 180;
  // The condyles glide up to ~15-20 mm along the eminence.
  s.glide_max_m = ranged(r, j, "glide_mm", 0, 25, false, 0.0) * 1e-3;
  s.transition_m = ranged(r, j, "transition_mm", 0, 100, true, {}) * 1e-3;
  if (j.contains("boundary_slope_deg")) {
    const double slope = r.number(j["boundary_slope_deg"], "boundary_slope_deg");
    if (std::abs(slope) > 45) {
      std::ostringstream m;
      m << "must lie in [-45, 45], got " << slope;
      r.fail("boundary_slope_deg", m.str());
    }
    s.boundary_slope_rad = slope * std::numbers::pi / 180;
  }
  s.tau_s = r.positive(j, "tau_ms", 60.0) * 1e-3;
  return s;
}

TeethRowSpec parse_teeth_row(const Reader& parent, const Json& j, const std::string& field,
                             const TeethRowSpec& fallback) {
  Reader r{parent.source, parent.context + ": " + field};
  if (!j.is_object()) r.fail("", "expected an object, got " + json_text(j));
  r.only(j, {"front", "arch_radius_mm", "crown_height_mm", "thickness_mm"});
  TeethRowSpec s = fallback;
  s.front = r.anchor(r.require(j, "front"), "front", Surface::Skin);
  // Human dental arches: labial radii of 15-40 mm, crowns of 5-15 mm, 4-10 mm thick at the neck.
  s.arch_radius_m =
      ranged(r, j, "arch_radius_mm", 10, 60, false, fallback.arch_radius_m * 1e3) * 1e-3;
  s.crown_height_m =
      ranged(r, j, "crown_height_mm", 3, 20, false, fallback.crown_height_m * 1e3) * 1e-3;
  s.thickness_m = ranged(r, j, "thickness_mm", 2, 15, false, fallback.thickness_m * 1e3) * 1e-3;
  return s;
}

TeethSpec parse_teeth(const Json& j, const std::string& source) {
  Reader r{source, "teeth"};
  if (!j.is_object()) r.fail("", "expected an object, got " + json_text(j));
  r.only(j, {"description", "upper", "lower"});
  TeethSpec s;
  if (j.contains("description")) s.description = r.string(j["description"], "description");
  TeethRowSpec lower_default;
  lower_default.arch_radius_m = 22e-3;
  lower_default.crown_height_m = 9e-3;
  lower_default.thickness_m = 6e-3;
  s.upper = parse_teeth_row(r, r.require(j, "upper"), "upper", TeethRowSpec{});
  s.lower = parse_teeth_row(r, r.require(j, "lower"), "lower", lower_default);
  return s;
}

}  // namespace

Side parse_side(const std::string& text) {
  const std::string s = lower(text);
  if (s == "l" || s == "left") return Side::Left;
  if (s == "r" || s == "right") return Side::Right;
  throw Error("unknown side '" + text + "' (L or R: the subject's left or right)");
}

RigSpec parse_rig_spec(const std::string& text, const std::string& source) {
  Json j = parse_json_limited(text, source, "not valid JSON");
  Reader r{source, ""};
  if (!j.is_object()) r.fail("", "a rig file is a JSON object with a 'muscles' list");
  r.only(j, {"format", "version", "notes", "defaults", "muscles", "jaw", "teeth"});
  if (j.contains("format") && j["format"] != "sabiom-rig")
    r.fail("format", "expected \"sabiom-rig\", got " + json_text(j["format"]));
  RigSpec spec;
  spec.source = source;
  if (j.contains("notes")) {
    const Json& n = j["notes"];
    if (n.is_string()) {
      spec.notes = n.get<std::string>();
    } else if (n.is_array()) {
      for (const Json& line : n) spec.notes += r.string(line, "notes") + "\n";
    } else {
      r.fail("notes", "expected a string or a list of strings");
    }
  }
  Defaults d;
  if (j.contains("defaults")) {
    const Json& dj = j["defaults"];
    Reader dr{source, "defaults"};
    if (!dj.is_object()) dr.fail("", "expected an object");
    dr.only(dj, {"stress_kpa", "tau_ms", "thickness_mm", "extend_radii", "profile_power",
                 "normal_fraction"});
    d.normal_fraction = dr.positive(dj, "normal_fraction", 1.0, true);
    if (d.normal_fraction > 1) dr.fail("normal_fraction", "must lie in [0, 1]");
    d.profile_power = dr.positive(dj, "profile_power", 1.0);
    d.stress_pa = dr.positive(dj, "stress_kpa", 250.0) * 1e3;
    d.tau_s = dr.positive(dj, "tau_ms", 26.0) * 1e-3;
    if (dj.contains("thickness_mm")) d.thickness_m = dr.positive(dj, "thickness_mm", {}) * 1e-3;
    if (dj.contains("extend_radii")) d.extend_factor = dr.positive(dj, "extend_radii", {}, true);
  }
  const Json& muscles = r.require(j, "muscles");
  if (!muscles.is_array() || muscles.empty()) r.fail("muscles", "expected a non-empty list");
  std::set<std::string> names;
  for (std::size_t k = 0; k < muscles.size(); ++k) {
    MuscleSpec m = parse_muscle(muscles[k], source, k, d);
    for (Side s : m.sides) {
      const std::string full = s == Side::None ? m.name : m.name + "." + to_string(s);
      if (!names.insert(full).second)
        throw file_error(source, "muscle '" + full + "' is defined twice");
    }
    spec.muscles.push_back(std::move(m));
  }
  if (j.contains("jaw")) {
    if (names.count("jaw")) throw file_error(source, "muscle 'jaw': the name is the jaw channel's");
    spec.jaw = parse_jaw(j["jaw"], source);
  }
  if (j.contains("teeth")) spec.teeth = parse_teeth(j["teeth"], source);
  return spec;
}

RigSpec load_rig_spec(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw file_error(path, "cannot open rig file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_rig_spec(ss.str(), path);
}

namespace {

// share/sabiom of the installation holding the file this code runs from (the shared library,
// the program or the Python module that links the static library): the nearest of its folder's
// first four ancestors with share/sabiom/rig/default.json, so that an installed package finds
// its data wherever `cmake --install --prefix` put it. Empty when none has it.
std::string installed_data_dir_beside_binary() {
  namespace fs = std::filesystem;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&installed_data_dir_beside_binary), &info) == 0 ||
      info.dli_fname == nullptr)
    return {};
  std::error_code ec;
  fs::path dir = fs::canonical(info.dli_fname, ec).parent_path();
  if (ec) return {};
  for (int up = 0; up < 4 && !dir.empty(); ++up, dir = dir.parent_path()) {
    const fs::path data = dir / "share" / "sabiom";
    if (fs::exists(data / "rig" / "default.json", ec)) return data.string();
    if (dir == dir.root_path()) break;
  }
  return {};
}

}  // namespace

std::string data_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("SABIOM_DATA_DIR"); env && *env) return env;
  if (std::string beside = installed_data_dir_beside_binary(); !beside.empty()) return beside;
#ifdef SABIOM_SOURCE_DATA_DIR
  if (fs::exists(fs::path(SABIOM_SOURCE_DATA_DIR) / "rig" / "default.json"))
    return SABIOM_SOURCE_DATA_DIR;
#endif
#ifdef SABIOM_DATA_DIR
  return SABIOM_DATA_DIR;
#else
  return "data";
#endif
}

std::string default_rig_path() { return data_dir() + "/rig/default.json"; }

// ---------------------------------------------------------------------------------------------

int Rig::find(const std::string& name) const {
  for (std::size_t k = 0; k < muscles.size(); ++k)
    if (muscles[k].name == name) return static_cast<int>(k);
  return -1;
}

std::vector<int> Rig::resolve(const std::string& name, const std::string& context) const {
  std::vector<int> out;
  if (const int k = find(name); k >= 0) return {k};
  for (std::size_t k = 0; k < muscles.size(); ++k) {
    const std::string& n = muscles[k].name;
    if (n.size() > name.size() && n.compare(0, name.size(), name) == 0 && n[name.size()] == '.')
      out.push_back(static_cast<int>(k));
  }
  if (out.empty()) {
    std::string list;
    std::set<std::string> bases;
    for (const Muscle& m : muscles) bases.insert(m.base);
    for (const std::string& b : bases) list += (list.empty() ? "" : ", ") + b;
    throw Error((context.empty() ? "" : context + ": ") + "unknown muscle '" + name +
                "' (the rig has: " + list + "; add .L or .R for one side)");
  }
  return out;
}

std::vector<MuscleLoad> Rig::loads() const {
  std::vector<MuscleLoad> out;
  out.reserve(muscles.size());
  for (const Muscle& m : muscles) out.push_back(m.load);
  return out;
}

int Rig::jaw() const {
  for (std::size_t k = 0; k < muscles.size(); ++k)
    if (muscles[k].kind == MuscleKind::Jaw) return static_cast<int>(k);
  return -1;
}

std::vector<std::string> Rig::names() const {
  std::vector<std::string> out;
  for (const Muscle& m : muscles) out.push_back(m.name);
  return out;
}

int mirror_vertex(const Face& face, int vertex) {
  const Vec3& p = face.skin.positions.at(vertex);
  const Vec3 q(-p.x(), p.y(), p.z());
  int best = -1;
  double bd = std::numeric_limits<double>::infinity();
  const int n = face.landmark_vertices > 0 ? face.landmark_vertices : face.skin.num_vertices();
  for (int v = 0; v < n; ++v) {
    const double d = (face.skin.positions[v] - q).squaredNorm();
    if (d < bd) {
      bd = d;
      best = v;
    }
  }
  return best;
}

namespace {

struct Fitted {
  Vec3 point;
  std::vector<int> vertices;
};

Fitted fit_anchor(const Tissue& t, const Anchor& a, bool mirror, const std::string& source,
                  const std::string& where) {
  Fitted f;
  f.point.setZero();
  const Face& face = t.face;
  for (const std::string& ref : a.landmarks) {
    int v = -1;
    const bool digits =
        !ref.empty() && std::all_of(ref.begin(), ref.end(), [](char c) { return std::isdigit(c); });
    if (digits) {
      const long long idx = std::atoll(ref.c_str());
      if (ref.size() > 9 || idx >= face.landmark_vertices)
        throw file_error(source, where + ": unknown landmark " + ref + " (the face has " +
                                     std::to_string(face.landmark_vertices) + " landmarks, 0.." +
                                     std::to_string(face.landmark_vertices - 1) + ")");
      v = static_cast<int>(idx);
    } else {
      auto it = face.landmarks.find(ref);
      if (it == face.landmarks.end()) {
        throw file_error(source, where + ": unknown landmark '" + ref +
                                     "' (give a vertex index or a name the face defines)");
      }
      v = it->second;
    }
    if (mirror) v = mirror_vertex(face, v);
    f.vertices.push_back(v);
    f.point += t.rest[t.node(a.surface, v)];
  }
  f.point /= static_cast<double>(f.vertices.size());
  Vec3 off = a.offset_m;
  if (mirror) off.x() = -off.x();
  f.point += off;
  return f;
}

// Smooth fall-off from 1 at x = 0 to 0 at x = 1 (zero slope at both ends).
double fade(double x) {
  if (x <= 0) return 1;
  if (x >= 1) return 0;
  return 0.5 * (1 + std::cos(std::numbers::pi * x));
}

// The shortest path over the skin's edges (rest lengths) from vertex a to b, both included.
std::vector<int> skin_path(const Tissue& t, int a, int b) {
  std::vector<double> dist(t.n, std::numeric_limits<double>::infinity());
  std::vector<int> from(t.n, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<>> open;
  dist[a] = 0;
  open.push({0.0, a});
  while (!open.empty()) {
    const auto [d, v] = open.top();
    open.pop();
    if (d > dist[v]) continue;
    if (v == b) break;
    for (int w : t.topology.neighbours[v]) {
      const double nd = d + (t.rest[w] - t.rest[v]).norm();
      if (nd < dist[w]) {
        dist[w] = nd;
        from[w] = v;
        open.push({nd, w});
      }
    }
  }
  std::vector<int> path;
  if (from[b] < 0 && a != b) return path;
  for (int v = b; v != -1; v = from[v]) path.push_back(v);
  std::reverse(path.begin(), path.end());
  return path;
}

// A sphincter along contours (MuscleSpec::contours): the fibre segments on each surface and
// the protrusion share on their free nodes.
void fit_contours(const Tissue& t, const MuscleSpec& s, Muscle& m, bool mirror,
                  const std::string& source, const std::string& where) {
  MuscleLoad& load = m.load;
  for (std::size_t c = 0; c < s.contours.size(); ++c) {
    std::vector<int> path;
    for (std::size_t q = 0; q < s.contours[c].size(); ++q) {
      Anchor a;
      a.landmarks = {s.contours[c][q]};
      const int v = fit_anchor(t, a, mirror, source, where + ": contour " + std::to_string(c + 1))
                        .vertices.front();
      if (path.empty()) {
        path.push_back(v);
        continue;
      }
      const std::vector<int> leg = skin_path(t, path.back(), v);
      if (leg.empty())
        throw file_error(source, where + ": contour " + std::to_string(c + 1) +
                                     ": no path over the skin from vertex " +
                                     std::to_string(path.back()) + " to " + std::to_string(v));
      path.insert(path.end(), leg.begin() + 1, leg.end());
    }
    if (path.size() < 2)
      throw file_error(source, where + ": contour " + std::to_string(c + 1) +
                                   " has a single vertex: give two distinct landmarks at least");
    m.contours.push_back(std::move(path));
  }
  const double chains = static_cast<double>(m.contours.size() * s.surfaces.size());
  std::vector<int> nodes;
  for (Surface surf : s.surfaces) {
    for (const std::vector<int>& path : m.contours) {
      for (std::size_t q = 0; q < path.size(); ++q) {
        const int i = t.node(surf, path[q]);
        if (!t.fixed[i]) nodes.push_back(i);
        if (q == 0) continue;
        const int h = t.node(surf, path[q - 1]);
        if (t.fixed[h] && t.fixed[i]) continue;
        load.segments.push_back({h, i});
        load.segment_weights.push_back((1 - m.protrusion) / chains);
      }
    }
  }
  std::sort(nodes.begin(), nodes.end());
  nodes.erase(std::unique(nodes.begin(), nodes.end()), nodes.end());
  if (load.segments.empty())
    throw file_error(source, where + ": its contours join no free node of this tissue");
  double mass = 0;
  for (int i : nodes) mass += t.mass[i];
  load.toward_point = false;
  for (int i : nodes) {
    load.nodes.push_back(i);
    load.weights.push_back(m.protrusion * t.mass[i] / mass);
    load.directions.push_back(m.ring_axis.squaredNorm() > 0 ? m.ring_axis : Vec3::Zero());
  }
}

// A node's weight along the muscle's axis at u along it (L the muscle's length); none outside.
std::optional<double> axial_weight(const MuscleSpec& s, const Muscle& m, double u, double L) {
  if (s.kind == MuscleKind::Linear) {
    if (u <= 0) return std::nullopt;
    return u <= L ? std::pow(u / L, s.profile_power)
                  : (m.extend_m > 0 ? fade((u - L) / m.extend_m) : 0.0);
  }
  // Full force along the axis, fading over `extend` centred on each axis point (0.5 there), so
  // that two parts meeting at a point (the quadrants at the midline and the corners) add up to
  // the full force where they overlap.
  const double E = m.extend_m;
  const double out = std::max({0.5 * E - u, u - (L - 0.5 * E), 0.0});
  if (E > 0 ? out >= E : (u < 0 || u > L)) return std::nullopt;
  return E > 0 ? fade(out / E) : 1.0;
}

// The free nodes of the muscle's surfaces within its cylinder (axis from m.a along e, length L)
// into `load`, weighted by mass, axial and radial profile; returns the weights' sum.
double select_cylinder_nodes(const Tissue& t, const MuscleSpec& s, const Muscle& m, double L,
                             const Vec3& e, const std::vector<Vec3>& skin_normals,
                             MuscleLoad& load) {
  double sum = 0;
  for (Surface surf : s.surfaces) {
    for (int v = 0; v < t.n; ++v) {
      const int i = t.node(surf, v);
      if (t.fixed[i]) continue;
      const Vec3 r = t.rest[i] - m.a;
      const double u = r.dot(e);
      const double rho = (r - u * e).norm();
      if (rho >= m.radius_m) continue;
      const std::optional<double> axial = axial_weight(s, m, u, L);
      if (!axial) continue;
      const double w = t.mass[i] * *axial * fade(rho / m.radius_m);
      if (!(w > 0)) continue;
      if ((t.rest[i] - load.point).norm() < 1e-9) continue;
      load.nodes.push_back(i);
      load.weights.push_back(w);
      sum += w;
      if (s.normal_fraction < 1) {
        const Vec3& nrm = skin_normals[v];
        Vec3 d = load.point - t.rest[i];
        d -= (1 - s.normal_fraction) * d.dot(nrm) * nrm;
        load.directions.push_back(d.norm() > 1e-12 ? Vec3(d.normalized()) : Vec3::Zero());
      }
    }
  }
  return sum;
}

Muscle fit_muscle(const Tissue& t, const MuscleSpec& s, Side side, const std::string& source,
                  const std::vector<Vec3>& skin_normals) {
  Muscle m;
  m.base = s.name;
  m.side = side;
  m.name = side == Side::None ? s.name : s.name + "." + to_string(side);
  m.kind = s.kind;
  m.description = s.description;
  const bool mirror = side != Side::None && side != s.anchor_side;
  const std::string where = "muscle '" + m.name + "'";
  const bool lin = s.kind == MuscleKind::Linear;
  const char* part_a = lin ? "origin" : s.contours.empty() ? "axis" : "contour 1";
  const char* part_b = lin ? "insertion" : s.contours.empty() ? "axis" : "contour 1";
  const Fitted fa = fit_anchor(t, s.a, mirror, source, where + ": " + part_a);
  const Fitted fb = fit_anchor(t, s.b, mirror, source, where + ": " + part_b);
  m.a = fa.point;
  m.b = fb.point;
  m.a_vertices = fa.vertices;
  m.b_vertices = fb.vertices;
  if (!lin) m.centre = fit_anchor(t, s.centre, mirror, source, where + ": centre").point;
  m.width_m = s.width_m;
  m.thickness_m = s.thickness_m;
  m.radius_m = s.radius_m;
  m.extend_m = s.extend_m;
  m.profile_power = s.profile_power;
  m.normal_fraction = s.normal_fraction;
  m.ring_axis = s.ring_axis;
  if (mirror) m.ring_axis.x() = -m.ring_axis.x();
  m.protrusion = s.protrusion;
  m.f_max_n = s.stress_pa * s.width_m * s.thickness_m;
  const double L = (m.b - m.a).norm();
  if (L < 1e-6) throw file_error(source, where + ": its two defining points coincide");
  const Vec3 e = (m.b - m.a) / L;
  MuscleLoad& load = m.load;
  load.name = m.name;
  load.tau_s = s.tau_s;
  if (!s.contours.empty()) {
    fit_contours(t, s, m, mirror, source, where);
    return m;
  }
  load.toward_point = true;
  load.point = lin ? m.a : m.centre;
  // A linear muscle's origin is on the bone: where that is the mandible it moves with the jaw.
  if (lin) load.carrier_vertex = m.a_vertices.front();
  const double sum = select_cylinder_nodes(t, s, m, L, e, skin_normals, load);
  if (load.nodes.empty() || !(sum > 0)) {
    std::ostringstream msg;
    msg << where << ": its cylinder (radius " << m.radius_m * 1e3 << " mm, length " << L * 1e3
        << " mm) selects no free node of this tissue: widen it (radius_mm) or move its anchors";
    throw file_error(source, msg.str());
  }
  for (double& w : load.weights) w /= sum;
  load.toward_point = s.normal_fraction >= 1;
  if (load.toward_point) {
    load.axis = m.ring_axis;
    load.protrusion = m.protrusion;
  }
  return m;
}

// Three held bone nodes wholly on the mandible (jaw weight 1), nearest to `near` and far from
// collinear: the frame that carries the lower teeth.
std::array<int, 3> mandible_frame(const Tissue& t, const JawMotion& jaw, const Vec3& near,
                                  const std::string& source) {
  std::vector<std::pair<double, int>> cand;
  for (int v = 0; v < t.n; ++v) {
    const int b = t.node(Surface::Bone, v);
    if (t.fixed[b] && jaw.weight(t.rest[b]) >= 1.0) cand.push_back({(t.rest[b] - near).norm(), b});
  }
  std::sort(cand.begin(), cand.end());
  for (std::size_t p = 1; p < cand.size(); ++p) {
    for (std::size_t q = p + 1; q < cand.size(); ++q) {
      const Vec3 a = t.rest[cand[p].second] - t.rest[cand[0].second];
      const Vec3 c = t.rest[cand[q].second] - t.rest[cand[0].second];
      if (a.norm() > 5e-3 && c.norm() > 5e-3 && a.cross(c).norm() > 0.5 * a.norm() * c.norm())
        return {cand[0].second, cand[p].second, cand[q].second};
    }
  }
  throw file_error(source, "teeth: lower: the jaw carries no three bone nodes to hold the row");
}

Teeth build_teeth(const Tissue& tissue, const Rig& rig, const RigSpec& spec) {
  const TeethSpec& ts = *spec.teeth;
  Teeth teeth;
  const JawMotion* jaw = rig.jaw() >= 0 ? rig.muscles[rig.jaw()].load.jaw.get() : nullptr;
  for (int k = 0; k < 2; ++k) {
    const TeethRowSpec& rs = k == 0 ? ts.upper : ts.lower;
    const std::string where = k == 0 ? "teeth: upper" : "teeth: lower";
    TeethRow row;
    row.upper = k == 0;
    row.front_m = fit_anchor(tissue, rs.front, false, spec.source, where + ": front").point;
    row.arch_radius_m = rs.arch_radius_m;
    row.half_angle_rad = arch_length_m(row.upper) / rs.arch_radius_m;
    row.crown_height_m = rs.crown_height_m;
    row.thickness_m = rs.thickness_m;
    if (!row.upper && jaw) {
      row.frame_nodes = mandible_frame(tissue, *jaw, row.front_m, spec.source);
      for (int q = 0; q < 3; ++q) row.frame_rest[q] = tissue.rest[row.frame_nodes[q]];
    }
    teeth.rows.push_back(row);
  }
  // The lips rest on the teeth: none of their nodes may start inside its row's labial face.
  const std::vector<std::int8_t> rows = teeth_contact_rows(tissue, teeth);
  int worst = -1;
  double worst_h = 0;
  for (int i = 0; i < tissue.num_nodes(); ++i) {
    if (rows[i] < 0) continue;
    double h;
    Vec3 n;
    if (labial_height(teeth.rows[rows[i]], RowMotion{}, tissue.rest[i], h, n) && h < worst_h) {
      worst_h = h;
      worst = i;
    }
  }
  if (worst >= 0) {
    std::ostringstream msg;
    const Vec3 f = 1e3 * teeth.rows[rows[worst]].front_m;
    msg.precision(3);
    msg << "teeth: " << (rows[worst] == 0 ? "upper" : "lower") << ": field 'front' = [" << f.x()
        << ", " << f.y() << ", " << f.z() << "] mm: the labial face lies " << -1e3 * worst_h
        << " mm inside the lip at rest ("
        << std::array<const char*, 3>{"skin", "fascia", "bone"}[worst / tissue.n] << " vertex "
        << worst % tissue.n << "): the teeth must lie behind the lips; move the "
        << "row back (offset_mm) or give it a larger 'arch_radius_mm'";
    throw file_error(spec.source, msg.str());
  }
  return teeth;
}

}  // namespace

Rig build_rig(const Tissue& tissue, const RigSpec& spec) {
  Rig rig;
  rig.source = spec.source;
  rig.notes = spec.notes;
  const std::vector<Vec3> normals = vertex_normals(
      std::vector<Vec3>(tissue.rest.begin(), tissue.rest.begin() + tissue.n), tissue.triangles);
  for (const MuscleSpec& s : spec.muscles) {
    for (Side side : s.sides)
      rig.muscles.push_back(fit_muscle(tissue, s, side, spec.source, normals));
  }
  if (spec.jaw) {
    const JawSpec& js = *spec.jaw;
    Muscle m;
    m.name = m.base = "jaw";
    m.kind = MuscleKind::Jaw;
    const Fitted pivot = fit_anchor(tissue, js.pivot, false, spec.source, "jaw: pivot");
    const Fitted boundary = fit_anchor(tissue, js.boundary, false, spec.source, "jaw: boundary");
    m.a = pivot.point;
    m.b = boundary.point;
    m.a_vertices = pivot.vertices;
    m.b_vertices = boundary.vertices;
    // Into the mandible: down, tilted back by the slope, across the axis.
    Vec3 down(0, -std::cos(js.boundary_slope_rad), -std::sin(js.boundary_slope_rad));
    down -= down.dot(js.axis) * js.axis;
    if (down.norm() < 1e-6)
      throw file_error(spec.source, "jaw: field 'axis': must not be vertical");
    m.f_max_n = 1;  // the channel's input is the opening fraction itself
    m.description = js.description;
    auto motion = std::make_shared<JawMotion>();
    motion->pivot_m = m.a;
    motion->axis = js.axis;
    motion->max_angle_rad = js.max_angle_rad;
    motion->rotation_only_rad = js.rotation_only_rad;
    motion->glide_max_m = js.glide_max_m;
    motion->glide_direction = js.glide_direction;
    motion->boundary_point_m = m.b;
    motion->boundary_normal = down.normalized();
    motion->transition_m = js.transition_m;
    m.load.name = m.name;
    m.load.tau_s = js.tau_s;
    m.load.jaw = std::move(motion);
    rig.muscles.push_back(std::move(m));
  }
  if (spec.teeth) rig.teeth = std::make_shared<const Teeth>(build_teeth(tissue, rig, spec));
  return rig;
}

std::shared_ptr<const Model> Rig::model(std::shared_ptr<const Tissue> tissue,
                                        const DynamicsOptions& options) const {
  return std::make_shared<const Model>(std::move(tissue), loads(), options, teeth);
}

Rig default_rig(const Tissue& tissue) {
  return build_rig(tissue, load_rig_spec(default_rig_path()));
}

std::vector<double> muscle_scales(const Rig& rig, const Impairment& imp) {
  std::vector<double> scale(rig.muscles.size(), 1.0);
  for (Side s : imp.paralysed_sides) {
    if (s == Side::None) throw Error("paralysis: give a side, L or R");
    for (std::size_t k = 0; k < rig.muscles.size(); ++k)
      if (rig.muscles[k].side == s) scale[k] = 0;
  }
  for (const auto& [name, value] : imp.scale) {
    if (!(value >= 0 && value <= 1)) {
      std::ostringstream msg;
      msg << "weakness of '" << name << "' = " << value << ": a force scale lies in [0, 1]";
      throw Error(msg.str());
    }
    for (int k : rig.resolve(name, "weakness")) scale[k] *= value;
  }
  return scale;
}

Controls make_controls(const Rig& rig, const std::vector<double>& activations,
                       const std::vector<double>& scales) {
  if (activations.size() != rig.muscles.size() ||
      (!scales.empty() && scales.size() != rig.muscles.size())) {
    throw Error("controls: " + std::to_string(activations.size()) + " activations for " +
                std::to_string(rig.muscles.size()) + " muscles");
  }
  Controls c;
  c.input_n.resize(activations.size());
  for (std::size_t k = 0; k < activations.size(); ++k) {
    const double a = activations[k];
    if (!(a >= 0 && a <= 1)) {
      std::ostringstream msg;
      msg << "muscle " << rig.muscles[k].name << ": activation " << a << " outside [0, 1]";
      if (const auto& jaw = rig.muscles[k].load.jaw)
        msg << " (1 opens the jaw by its maximal " << jaw->max_angle_rad * 180 / std::numbers::pi
            << " deg)";
      throw Error(msg.str());
    }
    c.input_n[k] = a * rig.muscles[k].f_max_n * (scales.empty() ? 1.0 : scales[k]);
  }
  return c;
}

}  // namespace sabiom
