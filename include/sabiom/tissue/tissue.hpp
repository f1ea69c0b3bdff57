// The layered tissue: skin, fascia and bone surfaces (one topology, three node layers) enclosing
// the fat layer (skin over fascia) and the muscle layer (fascia over bone), tied by springs.
#pragma once

#include <array>
#include <cstdint>
#include <sabiom/tissue/face.hpp>
#include <string>
#include <vector>

namespace sabiom {

enum class Surface : std::uint8_t { Skin = 0, Fascia = 1, Bone = 2 };
enum class Layer : std::uint8_t { Fat = 0, Muscle = 1 };

enum class SpringKind : std::uint8_t {
  SkinEdge = 0,    // edges of the skin surface
  FasciaEdge,      // edges of the fascia surface
  BoneEdge,        // edges of the bone surface
  FatVertical,     // skin vertex to its fascia counterpart
  FatDiagonal,     // skin vertex to the neighbours of its fascia counterpart, and back
  MuscleVertical,  // fascia vertex to its bone counterpart
  MuscleDiagonal,  // fascia vertex to the neighbours of its bone counterpart, and back
  Count
};
[[nodiscard]] const char* to_string(SpringKind kind);

struct Spring {
  int i = 0, j = 0;        // node indices
  double rest_length = 0;  // m
  double stiffness = 0;    // N/m
  SpringKind kind = SpringKind::SkinEdge;
};

// A triangular prism: top triangle (a, b, c) over bottom (a', b', c'): nodes[0..2] top,
// nodes[3..5] bottom, in the skin triangle's winding. Split into three tetrahedra (tets) by the
// global-index rule, so that neighbouring prisms split their shared quad the same way.
struct Prism {
  std::array<int, 6> nodes{};
  std::array<std::array<int, 4>, 3> tets{};  // node indices, each positively oriented at rest
  double rest_volume = 0;                    // m^3
  Layer layer = Layer::Fat;
};

// Tissue depth targets (skin to bone) at named landmarks, in metres.
struct DepthTarget {
  std::string landmark;
  double depth_m;
};
// The default targets of docs/MODEL.md section 2 (Rhine 1983 and others), by landmark name.
[[nodiscard]] std::vector<DepthTarget> default_depth_targets();

// A retaining ligament: where the superficial layers are tied to the bone through the sliding
// plane. Its centre is the mean rest skin position of `landmarks` (vertex indices such as "123",
// or landmark names); with `mirrored` a second ligament sits at the x-reflected centre.
struct RetainingLigament {
  std::string name;
  std::vector<std::string> landmarks;
  double radius_m = 8e-3;  // the tie fades from full at the centre to none here [m]
  bool mirrored = true;
};
// The zygomatic, masseteric, mandibular and orbital retaining ligaments on the MediaPipe
// landmarks (Furnas 1989; Stuzin et al. 1992; docs/MODEL.md section 2).
[[nodiscard]] std::vector<RetainingLigament> default_retaining_ligaments();

struct TissueOptions {
  int subdivision_level = 0;  // 0-3 (4 allowed): subdivisions of the face before meshing [-]
  SubdivisionScheme scheme = SubdivisionScheme::Butterfly;
  double fat_fraction = 0.45;             // share of the tissue depth that is fat [-]
  double skin_young_modulus_pa = 35e3;    // skin membrane, in vivo (Luboz et al.) [Pa]
  double skin_thickness_m = 1.5e-3;       // skin membrane thickness [m]
  double fat_young_modulus_pa = 15e3;     // fat layer (ArtiSynth soft tissue) [Pa]
  double muscle_young_modulus_pa = 15e3;  // muscle layer, passive [Pa]
  // The sliding plane: over the bone, the superficial layers glide on loose areolar tissue
  // (Mitz & Peyronie 1976; Stuzin et al. 1992), so the muscle layer's springs (edges, verticals,
  // diagonals) take this modulus (areolar tissue, Iatridis et al. 2003: 2.75 kPa at
  // equilibrium) and each fascia node is held across the plane by its own term
  // (Tissue::sliding_plane_stiffness, muscle_young_modulus_pa): stiff across, soft along.
  // Springs keep the muscle layer's modulus at the retaining ligaments and in the red lip (the
  // orbicularis, no bone beneath). Negative: no sliding plane, the muscle layer is homogeneous
  // [Pa].
  double sliding_plane_young_modulus_pa = 2.75e3;
  std::vector<RetainingLigament> ligaments = default_retaining_ligaments();
  double density_kg_m3 = 1040;              // soft tissue [kg/m^3]
  double normal_smoothing_radius_m = 8e-3;  // Gaussian radius for the offset directions [m]
  double depth_interpolation_power = 2.0;   // inverse-distance weighting exponent [-]
  double default_depth_m = 10e-3;           // when a face has no depth landmarks [m]
  double min_depth_m = 1.5e-3;       // floor of the curvature limit [m]; the fold repair may go
                                     // thinner at sharp features (the mouth corners)
  double max_depth_curvature = 0.7;  // depth <= this / curvature of the offset field [-]
  // Shares of each prism's volume given to its springs (edges, verticals, diagonals).
  double edge_share = 0.5, vertical_share = 0.3, diagonal_share = 0.2;
  bool hold_boundary = true;  // clamp all three surfaces on the face outline
  bool free_lip_bone = true;  // the red lip has no bone: its deep nodes are free
  std::vector<DepthTarget> depth_targets = default_depth_targets();
};

struct Tissue {
  Face face;                   // the skin surface, landmarks and lip seam
  int n = 0;                   // vertices per surface; node = surface * n + vertex
  std::vector<Tri> triangles;  // topology shared by the three surfaces
  Topology topology;
  std::vector<Vec3> rest;           // 3n rest positions [m]
  std::vector<double> mass;         // 3n lumped masses [kg]
  std::vector<std::uint8_t> fixed;  // 3n, 1 if the node is held in place
  std::vector<double> depth;        // n, skin-to-bone depth [m]
  std::vector<Vec3> bone_normal;    // n, outward unit normal of the bone surface at rest
  std::vector<Spring> springs;
  std::vector<Prism> prisms;
  std::vector<int> outer_boundary;      // skin vertices of the face outline
  std::vector<int> depth_limited;       // vertices whose depth the fold limit reduced
  std::vector<double> ligament_weight;  // n, 1 at a retaining ligament, 0 on the sliding plane
  // n, per fascia node: stiffness of its height above the bone's tangent plane at its bone
  // vertex (0: none; free along the plane) [N/m]
  std::vector<double> sliding_plane_stiffness;
  TissueOptions options;

  [[nodiscard]] int node(Surface s, int vertex) const { return static_cast<int>(s) * n + vertex; }
  [[nodiscard]] int num_nodes() const { return 3 * n; }
  [[nodiscard]] TriMesh surface(Surface s, const std::vector<Vec3>* positions = nullptr) const;
};

// Builds the tissue over `face` (taken as the coarse level: the tissue offsets are made on it,
// then the three surfaces are subdivided together `options.subdivision_level` times). Throws
// sabiom::Error on invalid options (naming the field and value) or if the offset surfaces cannot be
// made fold-free.
[[nodiscard]] Tissue build_tissue(const Face& face, const TissueOptions& options = {});

// Signed volume of a tetrahedron (positive when (b-a, c-a, d-a) is right-handed).
[[nodiscard]] double tet_volume(const Vec3& a, const Vec3& b, const Vec3& c, const Vec3& d);

// Counts and figures for `sabiom info`.
struct TissueSummary {
  int skin_vertices = 0, landmark_vertices = 0, seam_pairs = 0, skin_triangles = 0;
  int nodes = 0, free_nodes = 0, fixed_nodes = 0;
  std::array<int, 3> nodes_per_surface{};
  std::array<int, static_cast<int>(SpringKind::Count)> springs_by_kind{};
  int springs = 0;
  int fat_prisms = 0, muscle_prisms = 0;
  int ligament_vertices = 0;  // vertices with a ligament weight above one half
  double mass_kg = 0, free_mass_kg = 0, mean_edge_m = 0, depth_min_m = 0, depth_max_m = 0;
  double fat_volume_m3 = 0, muscle_volume_m3 = 0;
};
[[nodiscard]] TissueSummary summarize(const Tissue& tissue);

}  // namespace sabiom
