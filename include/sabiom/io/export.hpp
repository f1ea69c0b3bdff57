// Exports for animators: the skin as a glTF 2.0 binary (.glb) with named morph targets and weight
// animations, Blender point caches (PC2) with an OBJ of the same vertex order, and per-frame JSON
// records. The writers take plain data (positions, triangles, named targets, weights over time),
// never a simulation: poses computed any way can be written. `sabiom export` (docs/CLI.md)
// computes them with the physics and calls write_animator_export().
//
// Frame: metres, the face frame of the tissue (subject's left +x, up +y, toward the viewer +z),
// which is glTF's frame as it is.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <sabiom/core/types.hpp>
#include <sabiom/physics/model.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <utility>
#include <vector>

namespace sabiom {

// ---- glTF 2.0 binary with morph targets ----

// A named shape of the whole mesh: the position of every vertex at full weight [m].
struct MorphTarget {
  std::string name;             // e.g. "joy", "zygomaticus_major.L"
  std::vector<Vec3> positions;  // one per mesh vertex [m]
  std::string kind;             // optional: "expression", "muscle", "group", "arkit" (mesh extras)
};

// A second name for a target (e.g. the ARKit "mouthSmileLeft" for "zygomaticus_major.L").
// Written as a morph target of its own, named `name`, whose POSITION (and NORMAL) accessors are
// the ones of `target`: no data is duplicated, and tools that look targets up by name (three.js
// morphTargetDictionary, Blender shape keys, Unreal's ARKit / Live Link mapping) find it. The
// mapping is also listed in mesh.extras.aliases. Do not drive an alias and its target at once:
// their deltas add up.
struct MorphAlias {
  std::string name;
  std::string target;  // name of a MorphTarget
};

// Morph target weights over time: one glTF animation whose "weights" channel (LINEAR) drives the
// mesh's node.
struct WeightAnimation {
  std::string name;
  std::vector<double> times_s;  // from >= 0, strictly increasing [s]
  // Per time, one weight per MorphMesh::targets (aliases are written with weight 0) [-].
  std::vector<std::vector<double>> weights;
};

// A rigid part written as a mesh and node of its own beside the face (the teeth): flat-shaded
// (per-vertex normals given), with at most one morph target, named `target_name`, for a part
// that moves with a face target (the lower teeth with the face's "jaw").
struct RigidPart {
  std::string name;                                        // mesh and node name, e.g. "teeth_upper"
  std::vector<Vec3> positions;                             // [m]
  std::vector<Vec3> normals;                               // one per vertex, unit
  std::vector<Tri> triangles;                              // counter-clockwise seen from outside
  std::array<double, 4> colour = {0.93, 0.91, 0.84, 1.0};  // linear RGBA base colour
  std::string target_name;                                 // empty: no morph target
  std::vector<Vec3> target_positions, target_normals;      // the part at full target weight
};

struct MorphMesh {
  std::string name = "face";
  std::vector<Vec3> positions;  // the neutral shape [m]
  std::vector<Tri> triangles;   // counter-clockwise seen from outside
  std::vector<Vec2> uv;         // empty or one per vertex, OBJ convention (v up); the .glb gets
                                // TEXCOORD_0 = (u, 1 - v)
  std::vector<MorphTarget> targets;
  std::vector<MorphAlias> aliases;
  std::vector<WeightAnimation> animations;
  bool target_normals = true;    // write NORMAL deltas per target (for shading)
  std::vector<RigidPart> parts;  // further meshes, each its own node (not animated)
};

// Writes `mesh` as one glTF 2.0 binary: a scene with one node and one mesh (POSITION, NORMAL,
// TEXCOORD_0 when uv is given, uint32 indices), the targets then the aliases as morph targets
// (POSITION deltas with exact min/max, optional NORMAL deltas) named in mesh.extras.targetNames
// (the convention three.js and Blender read), mesh.extras.aliases {alias: target} and
// mesh.extras.targetKinds {name: kind}, and each animation as a glTF animation. Throws
// sabiom::Error naming the file and the field: no vertices or triangles, an index out of range,
// a non-finite value, a target or alias or animation with an empty or repeated name, a target
// with the wrong number of positions, an alias of an unknown target, times not strictly
// increasing, weights of the wrong size, or a file that cannot be written.
void write_glb(const std::string& path, const MorphMesh& mesh);

// ---- PC2 point caches (Blender's Mesh Cache modifier, 3ds Max) ----

// Layout (little endian): char[12] "POINTCACHE2\0", int32 version 1, int32 number of points,
// float32 start frame, float32 sample rate (frames per sample), int32 number of samples, then
// per sample, per point, float32 x, y, z.
struct PointCache {
  double start_frame = 0;                 // the frame of the first sample [frames]
  double sample_rate = 1;                 // frames from one sample to the next [frames]
  std::vector<std::vector<Vec3>> frames;  // per sample, one position per point [m]
};

// Throws sabiom::Error naming the file: no samples or points, samples of different sizes, a
// non-finite value, sample_rate <= 0, or a file that cannot be written.
void write_pc2(const std::string& path, const PointCache& cache);
// Reads a PC2 file back; throws sabiom::Error naming the file when it is missing, truncated or
// has a bad header.
[[nodiscard]] PointCache read_pc2(const std::string& path);

// ---- per-frame records (JSON) ----

struct FrameRecord {
  double t_s = 0;
  std::vector<double> activation;  // per muscle, in FrameLog::muscles order [0, 1]
  std::vector<double> force_n;     // per muscle: the force state [N]
  std::vector<Vec3> landmarks;     // the landmark vertices of the skin [m]
  double weight = 0;               // the expression's morph target weight in the .glb [-]
};

struct FrameLog {
  std::string expression;
  std::string source;  // the expression's file
  double fps = 30;     // [1/s]
  std::vector<std::string> muscles;
  std::vector<FrameRecord> frames;
};

// Writes the log as JSON (format "sabiom-frames", version 1; see docs/CLI.md, `sabiom export`):
// positions rounded to 0.1 um, activations and forces to 1e-6. Throws sabiom::Error naming the
// file and the field: empty expression name, fps <= 0, per-frame sizes that differ from the
// muscle count or between frames, non-finite values, or a file that cannot be written.
void write_frames_json(const std::string& path, const FrameLog& log);

// ---- a face export: everything for one folder ----

// An expression computed elsewhere (e.g. static equilibrium and a simulation).
struct ExpressionPoses {
  std::string name;                       // the target's name and the files' stem
  std::vector<Vec3> apex;                 // skin at the apex [m]: the morph target
  double fps = 30;                        // of `frames` [1/s]
  std::vector<std::vector<Vec3>> frames;  // skin per frame from t = 0 [m]; empty: no PC2, no
                                          // animation
  // Target weight per frame; empty: fitted (fit_weight) to each frame.
  std::vector<double> weights;
  FrameLog log;  // its frames (when any) must match `frames`; empty: no frames.json
};

struct FaceExport {
  std::vector<Vec3> neutral;  // skin at rest [m]
  std::vector<Tri> triangles;
  std::vector<Vec2> uv;  // optional (OBJ convention)
  std::vector<ExpressionPoses> expressions;
  std::vector<MorphTarget> muscles;  // single-muscle (or muscle-group) targets
  bool arkit_aliases = true;         // add the arkit_alias_table() entries whose target exists
  bool target_normals = true;
  std::vector<RigidPart> parts;  // e.g. teeth_parts(): written into face.glb beside the face
};

// The rig's teeth as parts of a face export: "teeth_upper" at rest (fixed to the skull) and
// "teeth_lower" at rest with the target "jaw", the row at the jaw's maximal opening (the face's
// "jaw" target at weight 1 is that opening: drive both), when the rig has a jaw. Empty without
// teeth.
[[nodiscard]] std::vector<RigidPart> teeth_parts(const Model& model, const Rig& rig);

// The glTF content of a face export: the expression targets (kind "expression"), then the muscle
// targets, the ARKit aliases, and one animation per expression with frames, named after it, in
// which only its own target moves, with the given or fitted weights at t = frame / fps.
[[nodiscard]] MorphMesh face_morph_mesh(const FaceExport& e);

// Writes DIR/face.glb (face_morph_mesh), DIR/neutral.obj (the neutral skin: vertex i of the OBJ
// is point i of every PC2), and per expression with frames DIR/NAME.pc2 (start frame 0, one
// sample per frame) and, when its log has frames, DIR/NAME.frames.json. Creates DIR. Returns
// the paths written, in that order. Throws sabiom::Error as the writers do, and for expression
// names that are empty, repeated or not usable as a file name.
std::vector<std::string> write_animator_export(const std::string& dir, const FaceExport& e);

// ---- helpers ----

// The ARKit blendshape names that match a rig muscle (or group) at full activation, by the FACS
// action unit each stands for: mouthSmile (AU12, zygomaticus major), mouthFrown (AU15, depressor
// anguli oris), mouthStretch (AU20, risorius), mouthUpperUp (AU10, levator labii superioris),
// mouthLowerDown (AU16, depressor labii inferioris), mouthDimple (AU14, buccinator), noseSneer
// (AU9, levator labii superioris alaeque nasi), each Left (.L, the subject's left: ARKit's left
// is the face's own left) and Right (.R); mouthShrugLower (AU17, "mentalis", both sides) and
// mouthPucker (AU18, "orbicularis_oris", all four quadrants); jawOpen (AU27, the rig's jaw
// channel at its maximal opening). The mouth shapes that need several muscles are in
// arkit_shape_table(); eyes, brows and cheeks are not modelled.
[[nodiscard]] const std::vector<MorphAlias>& arkit_alias_table();

// The ARKit blendshapes that the rig makes as a combination of muscles (docs/CLI.md lists them
// with their FACS meaning): mouthFunnel, mouthClose, mouthPressLeft/Right, mouthShrugUpper,
// mouthLeft/Right. Not mouthRollUpper/Lower: the rig's sphincter pushes the lips forward, and
// nothing in it curls them in over the teeth. Each is computed by a static solve and written as a
// morph target of kind "arkit". A shape with a `base` is relative: its target is rest +
// pose(activation) - pose(base), so that it adds to another shape at weight 1 (ARKit's mouthClose
// closes the lips of jawOpen's open mouth).
struct ArkitShape {
  std::string name;                                        // the ARKit blendshape
  std::string facs;                                        // action unit(s), what moves
  std::vector<std::pair<std::string, double>> activation;  // muscles or groups (Rig::resolve)
  std::vector<std::pair<std::string, double>> base;        // empty: relative to rest
};
[[nodiscard]] const std::vector<ArkitShape>& arkit_shape_table();

// The activation vectors (one entry per rig muscle) of a shape; `base` empty when the shape has
// none. std::nullopt when the rig lacks one of its muscles or groups.
struct ArkitShapeActivation {
  std::vector<double> activation, base;
};
[[nodiscard]] std::optional<ArkitShapeActivation> arkit_shape_activation(const Rig& rig,
                                                                         const ArkitShape& shape);

// The skin vertex positions (nodes 0 .. n-1) of the 3N node positions x [m].
[[nodiscard]] std::vector<Vec3> skin_positions(const Tissue& tissue, const Eigen::VectorXd& x);

// The least-squares weight w of a pose: the w minimising |neutral + w (apex - neutral) - pose|
// over all vertices, <pose - neutral, apex - neutral> / |apex - neutral|^2; 0 when the apex is
// the neutral shape.
[[nodiscard]] double fit_weight(const std::vector<Vec3>& neutral, const std::vector<Vec3>& apex,
                                const std::vector<Vec3>& pose);

// |activation| / |apex activation| (Euclidean norms over the muscles); 0 when the apex is zero.
[[nodiscard]] double activation_weight(const std::vector<double>& activation,
                                       const std::vector<double>& apex_activation);

}  // namespace sabiom
