// A face export for animators: morph targets and animations from poses, ARKit aliases, the
// per-frame JSON records, and the folder of files (face.glb, neutral.obj, NAME.pc2,
// NAME.frames.json).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sabiom/core/error.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/tissue/teeth.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace sabiom {
namespace {

using Json = nlohmann::json;
namespace fs = std::filesystem;

// v rounded to 1 / scale (scale a power of ten): an integer divided by scale, so that it prints
// short (0.6, not 0.6000000000000001).
double round_to(double v, double scale) { return std::round(v * scale) / scale; }

std::string quoted(const std::string& s) { return "'" + s + "'"; }

// A name usable as a file stem on every common file system.
bool file_stem_ok(const std::string& s) {
  if (s.empty() || s == "." || s == ".." || s[0] == '.' || s[0] == '-') return false;
  for (char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || c == '/' || c == '\\' || c == ':' || c == '*' || c == '?' || c == '"' ||
        c == '<' || c == '>' || c == '|')
      return false;
  }
  return true;
}

}  // namespace

const std::vector<MorphAlias>& arkit_alias_table() {
  static const std::vector<MorphAlias> table = {
      {"mouthSmileLeft", "zygomaticus_major.L"},
      {"mouthSmileRight", "zygomaticus_major.R"},
      {"mouthFrownLeft", "depressor_anguli_oris.L"},
      {"mouthFrownRight", "depressor_anguli_oris.R"},
      {"mouthStretchLeft", "risorius.L"},
      {"mouthStretchRight", "risorius.R"},
      {"mouthUpperUpLeft", "levator_labii_superioris.L"},
      {"mouthUpperUpRight", "levator_labii_superioris.R"},
      {"mouthLowerDownLeft", "depressor_labii_inferioris.L"},
      {"mouthLowerDownRight", "depressor_labii_inferioris.R"},
      {"mouthDimpleLeft", "buccinator.L"},
      {"mouthDimpleRight", "buccinator.R"},
      {"noseSneerLeft", "levator_labii_superioris_alaeque_nasi.L"},
      {"noseSneerRight", "levator_labii_superioris_alaeque_nasi.R"},
      {"mouthShrugLower", "mentalis"},
      {"mouthPucker", "orbicularis_oris"},
      {"jawOpen", "jaw"},
  };
  return table;
}

const std::vector<ArkitShape>& arkit_shape_table() {
  // Activations are fractions of each muscle's F_max; the jaw's, of its maximal opening.
  static const std::vector<ArkitShape> table = {
      {"mouthFunnel",
       "AU22 + AU25 lip funneler, lips parted: the lips pushed forward into a funnel, the upper "
       "raised (AU10) and the lower lowered (AU16) to open it",
       {{"orbicularis_oris", 0.8},
        {"levator_labii_superioris", 0.8},
        {"depressor_labii_inferioris", 0.8}},
       {}},
      {"mouthClose",
       "AU24 with AU26 (ARKit's mouthClose): the lips closed over a jaw held open; relative to "
       "the open jaw",
       {{"jaw", 0.25}, {"orbicularis_oris", 0.8}, {"mentalis", 0.5}},
       {{"jaw", 0.25}}},
      {"mouthPressLeft",
       "AU24 lip presser, the subject's left half: the lower lip pressed up against the upper",
       {{"mentalis.L", 0.8}, {"risorius.L", 0.3}},
       {}},
      {"mouthPressRight",
       "AU24 lip presser, the subject's right half",
       {{"mentalis.R", 0.8}, {"risorius.R", 0.3}},
       {}},
      {"mouthShrugUpper",
       "AU17 chin raiser with the upper lip: the lower lip pushes the upper lip up",
       {{"mentalis", 1.0}, {"orbicularis_oris.lower", 0.4}},
       {}},
      {"mouthLeft",
       "AU14 + AU20 on the subject's left: the mouth pulled sideways to the left",
       {{"risorius.L", 1.0}, {"buccinator.L", 0.6}},
       {}},
      {"mouthRight",
       "AU14 + AU20 on the subject's right: the mouth pulled sideways to the right",
       {{"risorius.R", 1.0}, {"buccinator.R", 0.6}},
       {}},
  };
  return table;
}

std::optional<ArkitShapeActivation> arkit_shape_activation(const Rig& rig,
                                                           const ArkitShape& shape) {
  const auto has = [&](const std::string& name) {
    if (rig.find(name) >= 0) return true;
    for (const Muscle& m : rig.muscles)
      if (m.name.size() > name.size() && m.name.compare(0, name.size(), name) == 0 &&
          m.name[name.size()] == '.')
        return true;
    return false;
  };
  const auto fill = [&](const std::vector<std::pair<std::string, double>>& list,
                        std::vector<double>& out) {
    out.assign(rig.muscles.size(), 0.0);
    for (const auto& [name, a] : list)
      for (int k : rig.resolve(name, "ARKit shape " + shape.name)) out[k] = a;
  };
  for (const auto& [name, a] : shape.activation)
    if (!has(name)) return std::nullopt;
  for (const auto& [name, a] : shape.base)
    if (!has(name)) return std::nullopt;
  ArkitShapeActivation out;
  fill(shape.activation, out.activation);
  if (!shape.base.empty()) fill(shape.base, out.base);
  return out;
}

std::vector<Vec3> skin_positions(const Tissue& tissue, const Eigen::VectorXd& x) {
  if (x.size() != 3 * static_cast<Eigen::Index>(tissue.num_nodes())) {
    throw Error("skin_positions: " + std::to_string(x.size()) + " coordinates for a tissue of " +
                std::to_string(tissue.num_nodes()) + " nodes");
  }
  std::vector<Vec3> p(tissue.n);
  for (int v = 0; v < tissue.n; ++v) p[v] = x.segment<3>(3 * tissue.node(Surface::Skin, v));
  return p;
}

double fit_weight(const std::vector<Vec3>& neutral, const std::vector<Vec3>& apex,
                  const std::vector<Vec3>& pose) {
  if (apex.size() != neutral.size() || pose.size() != neutral.size()) {
    throw Error("fit_weight: " + std::to_string(apex.size()) + " apex and " +
                std::to_string(pose.size()) + " pose positions for " +
                std::to_string(neutral.size()) + " neutral ones");
  }
  double num = 0, den = 0;
  for (std::size_t v = 0; v < neutral.size(); ++v) {
    const Vec3 d = apex[v] - neutral[v];
    num += d.dot(pose[v] - neutral[v]);
    den += d.squaredNorm();
  }
  return den > 0 ? num / den : 0.0;
}

double activation_weight(const std::vector<double>& activation,
                         const std::vector<double>& apex_activation) {
  if (activation.size() != apex_activation.size()) {
    throw Error("activation_weight: " + std::to_string(activation.size()) + " activations for " +
                std::to_string(apex_activation.size()) + " apex activations");
  }
  double a = 0, b = 0;
  for (std::size_t k = 0; k < activation.size(); ++k) {
    a += activation[k] * activation[k];
    b += apex_activation[k] * apex_activation[k];
  }
  return b > 0 ? std::sqrt(a / b) : 0.0;
}

void write_frames_json(const std::string& path, const FrameLog& log) {
  if (log.expression.empty()) throw file_error(path, "frame log: empty expression name");
  if (!(log.fps > 0) || !std::isfinite(log.fps)) {
    std::ostringstream s;
    s << "frame log of " << quoted(log.expression) << ": fps = " << log.fps << " must be > 0";
    throw file_error(path, s.str());
  }
  for (std::size_t k = 0; k < log.muscles.size(); ++k) {
    if (log.muscles[k].empty())
      throw file_error(path, "frame log: muscle " + std::to_string(k) + " has an empty name");
  }
  const std::size_t m = log.muscles.size();
  const std::size_t landmarks = log.frames.empty() ? 0 : log.frames[0].landmarks.size();
  Json frames = Json::array();
  for (std::size_t f = 0; f < log.frames.size(); ++f) {
    const FrameRecord& r = log.frames[f];
    const std::string where =
        "frame log of " + quoted(log.expression) + " frame " + std::to_string(f);
    if (r.activation.size() != m || r.force_n.size() != m) {
      throw file_error(path, where + ": " + std::to_string(r.activation.size()) +
                                 " activations and " + std::to_string(r.force_n.size()) +
                                 " forces for " + std::to_string(m) + " muscles");
    }
    if (r.landmarks.size() != landmarks) {
      throw file_error(path, where + ": " + std::to_string(r.landmarks.size()) +
                                 " landmarks, frame 0 has " + std::to_string(landmarks));
    }
    auto finite_or_throw = [&](double v, const std::string& field) {
      if (!std::isfinite(v)) throw file_error(path, where + ": " + field + " is not finite");
      return v;
    };
    Json act = Json::array(), force = Json::array(), lm = Json::array();
    for (std::size_t k = 0; k < m; ++k) {
      act.push_back(
          round_to(finite_or_throw(r.activation[k], "activation of " + log.muscles[k]), 1e6));
      force.push_back(round_to(finite_or_throw(r.force_n[k], "force of " + log.muscles[k]), 1e6));
    }
    for (std::size_t v = 0; v < landmarks; ++v) {
      const Vec3& p = r.landmarks[v];
      const std::string field = "landmark " + std::to_string(v);
      lm.push_back({round_to(finite_or_throw(p.x(), field), 1e7),
                    round_to(finite_or_throw(p.y(), field), 1e7),
                    round_to(finite_or_throw(p.z(), field), 1e7)});
    }
    frames.push_back({{"frame", f},
                      {"t_s", round_to(finite_or_throw(r.t_s, "t_s"), 1e9)},
                      {"weight", round_to(finite_or_throw(r.weight, "weight"), 1e6)},
                      {"activation", act},
                      {"force_n", force},
                      {"landmarks_m", lm}});
  }
  const Json j = {
      {"format", "sabiom-frames"},
      {"version", 1},
      {"expression", log.expression},
      {"source", log.source},
      {"fps", log.fps},
      {"frame_count", log.frames.size()},
      {"muscles", log.muscles},
      {"landmark_count", landmarks},
      {"units",
       {{"t_s", "s"},
        {"weight", "morph target weight of the expression in face.glb"},
        {"activation", "[0, 1] per muscle, in the order of 'muscles'"},
        {"force_n", "N per muscle (force state)"},
        {"landmarks_m", "m, skin landmark vertices 0 .. landmark_count - 1, face frame"}}},
      {"frames", frames}};
  std::ofstream out(path, std::ios::trunc);
  if (!out) throw file_error(path, "cannot write");
  out << j.dump(1) << "\n";
  out.close();
  if (!out) throw file_error(path, "error while writing file");
}

std::vector<RigidPart> teeth_parts(const Model& model, const Rig& rig) {
  std::vector<RigidPart> parts;
  if (!rig.teeth || rig.teeth->empty()) return parts;
  const Eigen::VectorXd rest = rest_state(model).x;
  Eigen::VectorXd open = rest;
  const bool jaw = rig.jaw() >= 0;
  if (jaw) place_jaw(model, 1.0, open);
  for (const TeethRow& row : rig.teeth->rows) {
    const TeethMesh at_rest = row_mesh(row, row_motion(row, rest));
    RigidPart p;
    p.name = row.upper ? "teeth_upper" : "teeth_lower";
    p.positions = at_rest.positions;
    p.normals = at_rest.normals;
    p.triangles = at_rest.triangles;
    if (!row.upper && jaw) {
      const TeethMesh moved = row_mesh(row, row_motion(row, open));
      p.target_name = "jaw";
      p.target_positions = moved.positions;
      p.target_normals = moved.normals;
    }
    parts.push_back(std::move(p));
  }
  return parts;
}

MorphMesh face_morph_mesh(const FaceExport& e) {
  MorphMesh m;
  m.parts = e.parts;
  m.positions = e.neutral;
  m.triangles = e.triangles;
  m.uv = e.uv;
  m.target_normals = e.target_normals;
  for (const ExpressionPoses& x : e.expressions)
    m.targets.push_back({x.name, x.apex, "expression"});
  for (const MorphTarget& t : e.muscles) {
    m.targets.push_back(t);
    if (m.targets.back().kind.empty()) m.targets.back().kind = "muscle";
  }
  if (e.arkit_aliases) {
    std::set<std::string> names;
    for (const MorphTarget& t : m.targets) names.insert(t.name);
    for (const MorphAlias& a : arkit_alias_table()) {
      if (names.count(a.target) && !names.count(a.name)) m.aliases.push_back(a);
    }
  }
  for (std::size_t k = 0; k < e.expressions.size(); ++k) {
    const ExpressionPoses& x = e.expressions[k];
    if (x.frames.empty()) continue;
    if (!(x.fps > 0) || !std::isfinite(x.fps)) {
      std::ostringstream s;
      s << "expression " << quoted(x.name) << ": fps = " << x.fps << " must be > 0";
      throw Error(s.str());
    }
    if (!x.weights.empty() && x.weights.size() != x.frames.size()) {
      throw Error("expression " + quoted(x.name) + ": " + std::to_string(x.weights.size()) +
                  " weights for " + std::to_string(x.frames.size()) + " frames");
    }
    WeightAnimation a;
    a.name = x.name;
    for (std::size_t f = 0; f < x.frames.size(); ++f) {
      a.times_s.push_back(static_cast<double>(f) / x.fps);
      std::vector<double> w(m.targets.size(), 0.0);
      w[k] = x.weights.empty() ? fit_weight(e.neutral, x.apex, x.frames[f]) : x.weights[f];
      a.weights.push_back(std::move(w));
    }
    m.animations.push_back(std::move(a));
  }
  return m;
}

std::vector<std::string> write_animator_export(const std::string& dir, const FaceExport& e) {
  std::set<std::string> stems;
  for (const ExpressionPoses& x : e.expressions) {
    if (!file_stem_ok(x.name))
      throw Error("expression name " + quoted(x.name) + " is not usable as a file name");
    if (!stems.insert(x.name).second)
      throw Error("expression name " + quoted(x.name) + " is repeated");
    for (std::size_t f = 0; f < x.frames.size(); ++f) {
      if (x.frames[f].size() != e.neutral.size()) {
        throw Error("expression " + quoted(x.name) + " frame " + std::to_string(f) + " has " +
                    std::to_string(x.frames[f].size()) + " positions for a mesh of " +
                    std::to_string(e.neutral.size()) + " vertices");
      }
    }
    if (!x.log.frames.empty() && x.log.frames.size() != x.frames.size()) {
      throw Error("expression " + quoted(x.name) + ": its log has " +
                  std::to_string(x.log.frames.size()) + " frames, its point cache " +
                  std::to_string(x.frames.size()));
    }
  }
  const MorphMesh mesh = face_morph_mesh(e);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw file_error(dir, "cannot create output folder: " + ec.message());
  std::vector<std::string> written;
  const std::string glb = (fs::path(dir) / "face.glb").string();
  write_glb(glb, mesh);
  written.push_back(glb);
  const std::string obj = (fs::path(dir) / "neutral.obj").string();
  TriMesh neutral;
  neutral.positions = e.neutral;
  neutral.triangles = e.triangles;
  neutral.uv = e.uv;
  write_obj(obj, neutral, "SABiom neutral skin, metres; vertex i is point i of every .pc2",
            /*normals=*/true);
  written.push_back(obj);
  std::size_t anim = 0;
  for (const ExpressionPoses& x : e.expressions) {
    if (x.frames.empty()) continue;
    const WeightAnimation& a = mesh.animations[anim++];
    const std::size_t target = &x - e.expressions.data();
    PointCache c;
    c.frames = x.frames;
    const std::string pc2 = (fs::path(dir) / (x.name + ".pc2")).string();
    write_pc2(pc2, c);
    written.push_back(pc2);
    if (!x.log.frames.empty()) {
      FrameLog log = x.log;
      if (log.expression.empty()) log.expression = x.name;
      log.fps = x.fps;
      for (std::size_t f = 0; f < log.frames.size(); ++f)
        log.frames[f].weight = a.weights[f][target];
      const std::string js = (fs::path(dir) / (x.name + ".frames.json")).string();
      write_frames_json(js, log);
      written.push_back(js);
    }
  }
  return written;
}

}  // namespace sabiom
