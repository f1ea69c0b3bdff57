// The muscle rig: the lip muscles of docs/MODEL.md section 3 as data (data/rig/default.json),
// fitted to a tissue by landmark index. Two kinds, after Waters 1987 as used by the paper:
//   - linear: a fixed origin on the bone and a mobile insertion on the lip; the nodes it selects
//     are pulled toward the origin, with the force largest at the insertion and falling to zero
//     at the origin;
//   - sphincter (orbicularis oris): no fixed point; its nodes are pulled toward a centre, all
//     with the full force (or toward an axis through the centre, with a forward tilt: see
//     MuscleSpec::ring_axis).
// Each muscle is a cylinder (axis through its two defining points, radius half its width) that
// selects the nodes it acts on, with a smooth fall-off toward its surface. F_max = stress x
// width x thickness, spread over the selected nodes with weights proportional to nodal mass
// times the fall-off (normalised to sum 1), so that the result hardly depends on the mesh
// resolution.
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <sabiom/physics/model.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

// Jaw: not a muscle but the jaw's channel (JawSpec), an activation like the muscles'.
enum class MuscleKind { Linear, Sphincter, Jaw };
[[nodiscard]] const char* to_string(MuscleKind kind);

// The subject's left (+x) or right (-x); None for midline muscles.
enum class Side { None, Left, Right };
[[nodiscard]] const char* to_string(Side side);  // "", "L", "R"
// Parses "L"/"left" or "R"/"right" (case-insensitive); throws sabiom::Error otherwise.
[[nodiscard]] Side parse_side(const std::string& text);

// A point given by landmarks: the mean of the named vertices on one surface, plus an offset.
struct Anchor {
  // Landmark vertex indices ("61") or landmark names ("cheilion_right"), at least one; resolved
  // against the face when the rig is built.
  std::vector<std::string> landmarks;
  Vec3 offset_m = Vec3::Zero();  // in the face's frame [m]
  Surface surface = Surface::Skin;
};

// One muscle as the rig file describes it (right-side anchors for a mirrored pair).
struct MuscleSpec {
  std::string name;  // base name, e.g. "zygomaticus_major" or "orbicularis_oris.upper"
  MuscleKind kind = MuscleKind::Linear;
  // Sides to make: {None} for a midline muscle; {Right, Left} for a pair, whose anchors are
  // given for `anchor_side` and mirrored (x reflected) for the other.
  std::vector<Side> sides;
  Side anchor_side = Side::Right;
  Anchor a;       // linear: origin (default surface bone); sphincter: first axis point
  Anchor b;       // linear: insertion (default skin); sphincter: second axis point
  Anchor centre;  // sphincter: the point its nodes are pulled toward
  // Sphincter as fibres along the lips instead of a cylinder pulling toward a centre: each
  // contour is a list of landmarks (from the corner to the midline, say) joined by the shortest
  // paths over the skin's edges; the muscle's force is the tension of these paths (shared
  // equally among the contours and `surfaces`), so that it pulls where they curve (the corners
  // inward), and along the lips compresses them, instead of drawing every node to one point.
  // Then 'axis' and 'centre' are not needed.
  std::vector<std::vector<std::string>> contours;
  double width_m = 0, thickness_m = 0;  // cross-section [m]
  double radius_m = 0;                  // cylinder radius (default width / 2) [m]
  // Linear: the cylinder goes on this far past the insertion, the force fading from full at the
  // insertion to zero. Sphincter: the force fades over this length centred on each axis point
  // (half force at the point), so that parts that meet there sum to the full force [m].
  double extend_m = 0;
  // Linear muscles: the force share along the axis is (u / L)^profile_power, u the distance
  // from the origin along the axis, L the origin-insertion length: largest at the insertion,
  // zero at the origin (1: linear; larger: concentrated near the insertion).
  double profile_power = 1.0;
  // How much of the pull's component along the skin normal is kept, in [0, 1]. 1: straight
  // toward the origin (a chord through the tissue); below 1 the line of action at each node is
  // tilted toward the skin's tangent plane (at rest), as for a muscle that lies along the face
  // and wraps over it rather than cutting through it. The force then has a fixed direction per
  // node (MuscleLoad::directions).
  double normal_fraction = 1.0;
  // Sphincter: when non-zero (a unit direction in the face's frame, e.g. +z out of the face),
  // its nodes are pulled toward the line through the centre along this direction instead of
  // toward the centre itself: the ring contracts toward its axis, each node across it, so the
  // mouth narrows and closes without drawing the lips to one point. `protrusion` = sin of the
  // angle by which each node's line of action is tilted forward along the axis (the fibres of
  // pars peripheralis curve forward into the lips: contracting, they evert and protrude them).
  // With contours, the fibres carry (1 - protrusion) of the force and the rest pushes their
  // nodes along the ring axis (mass-weighted).
  Vec3 ring_axis = Vec3::Zero();
  double protrusion = 0;          // [-], in [0, 1), with a ring axis
  double stress_pa = 250e3;       // maximal active stress [Pa]
  double tau_s = 0.026;           // force dynamics (6) [s]
  std::vector<Surface> surfaces;  // which surfaces it acts on (free nodes only)
  std::string description;
};

// The jaw as the rig file describes it (the "jaw" object; see JawMotion in model.hpp). It
// becomes the rig's channel "jaw": activation a opens the jaw by a x max_angle_rad, through the
// dynamics (6) with tau_s.
struct JawSpec {
  Anchor pivot;               // a point on the intercondylar axis (default surface bone)
  Vec3 axis = Vec3::UnitX();  // unit, positive rotation opens
  double max_angle_rad = 0;   // at activation 1 [rad]
  double rotation_only_rad = 0;
  double glide_max_m = 0;
  Vec3 glide_direction = Vec3::UnitZ();  // unit
  Anchor boundary;                       // a point of the mandible's upper boundary plane
  // The plane contains the axis direction and rises backward (toward -z) by this angle: the
  // occlusal plane's slope, front lower [rad].
  double boundary_slope_rad = 0;
  double transition_m = 0;  // [m]
  double tau_s = 0.06;      // [s]
  std::string description;
};

// The teeth as the rig file describes them (the "teeth" object; see TeethRow in teeth.hpp): per
// row, where its labial face meets the incisal edge at the midline, and the arch's shape. The
// upper row is on the skull; the lower on the mandible when the rig has a jaw.
struct TeethRowSpec {
  Anchor front;                   // the labial face at the incisal edge, midline (default skin)
  double arch_radius_m = 25e-3;   // [m]
  double crown_height_m = 10e-3;  // central incisor [m]
  double thickness_m = 7e-3;      // at the neck [m]
};
struct TeethSpec {
  TeethRowSpec upper, lower;
  std::string description;
};

struct RigSpec {
  std::string source;  // file, for messages
  std::string notes;
  std::vector<MuscleSpec> muscles;
  std::optional<JawSpec> jaw;      // no jaw: the mandible is part of the fixed skull
  std::optional<TeethSpec> teeth;  // no teeth: nothing behind the lips
};

// Parses a rig file (JSON). Throws sabiom::Error naming the file, the muscle and the field when
// malformed: missing or unknown field, bad kind or side, negative or zero width, ...
[[nodiscard]] RigSpec load_rig_spec(const std::string& path);
[[nodiscard]] RigSpec parse_rig_spec(const std::string& json_text, const std::string& source);

// The data folder: $SABIOM_DATA_DIR if set; else share/sabiom of the installation that holds the
// running code (found from the shared library's, the program's or the Python module's file: an
// ancestor up to four levels above its folder with share/sabiom/rig/default.json); else the
// source tree's data/ when it exists; else share/sabiom under the configured install prefix.
[[nodiscard]] std::string data_dir();
// data_dir()/rig/default.json.
[[nodiscard]] std::string default_rig_path();

// A muscle fitted to a tissue.
struct Muscle {
  std::string name;  // e.g. "zygomaticus_major.L"
  std::string base;  // e.g. "zygomaticus_major"
  MuscleKind kind = MuscleKind::Linear;
  Side side = Side::None;
  // Linear: origin (fixed, on the bone) and insertion; sphincter: the two axis points.
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();
  Vec3 centre = Vec3::Zero();               // sphincter
  std::vector<int> a_vertices, b_vertices;  // the landmark vertices used (after mirroring)
  double width_m = 0, thickness_m = 0, radius_m = 0, extend_m = 0, profile_power = 1;
  double normal_fraction = 1;
  Vec3 ring_axis = Vec3::Zero();  // sphincter: see MuscleSpec (after mirroring)
  double protrusion = 0;
  std::vector<std::vector<int>> contours;  // sphincter fibres: skin vertex paths (after mirroring)
  double f_max_n = 0;                      // stress x width x thickness [N]
  MuscleLoad load;                         // the nodes, weights and direction the engine uses
  std::string description;
};

struct Rig {
  std::string source;
  std::string notes;
  std::vector<Muscle> muscles;
  std::shared_ptr<const Teeth> teeth = std::make_shared<const Teeth>();  // empty: none

  // Index of the muscle named `name`, or -1.
  [[nodiscard]] int find(const std::string& name) const;
  // The muscles a name stands for: the muscle of that exact name, or the group of muscles whose
  // names start with "name." (e.g. "zygomaticus_major" for both sides, "orbicularis_oris" for all
  // its parts). Throws sabiom::Error listing the known names when none matches.
  [[nodiscard]] std::vector<int> resolve(const std::string& name,
                                         const std::string& context = "") const;
  [[nodiscard]] std::vector<MuscleLoad> loads() const;
  // The model of this rig on `tissue` (the tissue it was built on): its loads and teeth.
  [[nodiscard]] std::shared_ptr<const Model> model(std::shared_ptr<const Tissue> tissue,
                                                   const DynamicsOptions& options) const;
  [[nodiscard]] std::vector<std::string> names() const;
  // Index of the jaw channel, or -1 when the rig has no jaw.
  [[nodiscard]] int jaw() const;
};

// Mirror vertex of `vertex`: the landmark vertex nearest to its rest skin position with x
// reflected.
[[nodiscard]] int mirror_vertex(const Face& face, int vertex);

// Fits the rig to the tissue. Throws sabiom::Error naming the rig file and the muscle when a
// landmark is unknown for this face or a muscle selects no nodes, and naming the teeth row, the
// lip node and the depth when the teeth reach into the lips at rest.
[[nodiscard]] Rig build_rig(const Tissue& tissue, const RigSpec& spec);
// build_rig(tissue, load_rig_spec(default_rig_path())).
[[nodiscard]] Rig default_rig(const Tissue& tissue);

// Per-muscle force scales: 1 for a healthy muscle, 0 paralysed, s in (0, 1) weakened.
struct Impairment {
  std::vector<Side> paralysed_sides;
  std::map<std::string, double> scale;  // muscle or group name -> force scale in [0, 1]
};
// The scale per rig muscle. Throws sabiom::Error for unknown names or scales outside [0, 1].
[[nodiscard]] std::vector<double> muscle_scales(const Rig& rig, const Impairment& impairment);

// Engine controls: input force u_k = activation_k x F_max_k x scale_k. Activations must lie in
// [0, 1] (sabiom::Error otherwise); `scales` may be empty (all 1).
[[nodiscard]] Controls make_controls(const Rig& rig, const std::vector<double>& activations,
                                     const std::vector<double>& scales = {});

}  // namespace sabiom
