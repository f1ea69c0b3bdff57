// Rendering the face: a Scene (what to draw: meshes, cylinders, a colour map) kept apart from the
// OpenGL 3.3 core code (Renderer, which draws a Scene with a Camera into the bound framebuffer,
// so that an interactive viewer can reuse it in its own window), a headless OffscreenRenderer
// (EGL on Mesa's surfaceless platform, a multisampled framebuffer, read back as an Image), and
// the tissue-level helpers: the standard views fitted to the face, skin / fascia / bone / muscle
// layers with a cut-away, displacement heat maps with a colour bar, and grids of poses.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <sabiom/render/image.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <vector>

namespace sabiom {

// ---------------------------------------------------------------------------------------------
// Cameras

// A perspective camera in the face's frame (metres; +x the subject's left, +y up, +z out of the
// face).
struct Camera {
  Vec3 eye = Vec3(0, 0, 0.5);  // [m]
  Vec3 target = Vec3::Zero();  // [m]
  Vec3 up = Vec3::UnitY();
  double fov_y_deg = 20;              // vertical field of view [deg]
  double near_m = 0.01, far_m = 2.0;  // clip distances [m]

  [[nodiscard]] Eigen::Matrix4d view_matrix() const;
  [[nodiscard]] Eigen::Matrix4d projection_matrix(double aspect) const;  // aspect = width / height
  // Pixel position of world point p in a width x height image: x to the right, y down (pixel
  // (i, j) covers [i, i + 1) x [j, j + 1)), z the distance in front of the camera [m].
  [[nodiscard]] Vec3 project(const Vec3& p, int width, int height) const;
  // Unit vectors: the image's right direction and the viewing direction (eye to target).
  [[nodiscard]] Vec3 right() const;
  [[nodiscard]] Vec3 forward() const;
};

enum class View {
  Frontal,  // from +z
  Left,     // the subject's left side (from +x)
  Right,    // the subject's right side (from -x)
  Mouth,    // frontal close-up on the mouth (landmarks 61, 291, 0, 17)
};
[[nodiscard]] const char* to_string(View view);
// "frontal", "left", "right", "mouth"; throws sabiom::Error otherwise.
[[nodiscard]] View parse_view(const std::string& name);

// A camera looking at `points` from the direction of `view` (Mouth: from the front), placed so
// that all of them fit in an image of the given aspect (width / height), `margin` times the
// tightest fit (> 1 leaves a border).
[[nodiscard]] Camera fit_camera(View view, const std::vector<Vec3>& points, double aspect,
                                double fov_y_deg = 20, double margin = 1.1);
// The camera of `view` for a tissue, fitted to its rest skin (the mouth view to the rest mouth
// landmarks with room around them), so that every pose of the face is seen from the same camera.
// Throws sabiom::Error for the mouth view of a face without the mouth landmarks.
[[nodiscard]] Camera view_camera(const Tissue& tissue, View view, double aspect,
                                 double fov_y_deg = 20);

// ---------------------------------------------------------------------------------------------
// Scenes

enum class ColourMap { Viridis, Inferno };
[[nodiscard]] const char* to_string(ColourMap map);
[[nodiscard]] ColourMap parse_colour_map(const std::string& name);  // "viridis", "inferno"
// The colour map at t in [0, 1] (clamped), sRGB.
[[nodiscard]] Rgba colour_map(ColourMap map, double t);

struct SceneMesh {
  std::vector<Vec3> positions;  // [m]
  std::vector<Tri> triangles;   // counter-clockwise seen from the outside
  std::vector<Vec3> normals;    // per vertex; empty: area-weighted normals of the positions
  // Per vertex scalars: when not empty the mesh is coloured by Scene::colour_map over
  // [scalar_min, scalar_max] instead of `colour`.
  std::vector<float> scalars;
  Rgba colour = {226, 180, 158, 255};  // sRGB; alpha is ignored (see opacity)
  std::vector<Rgba> colours;           // per vertex (sRGB), instead of `colour` when not empty
  float opacity = 1;                   // < 1: drawn after the opaque meshes, nearest layer only
  float specular = 0.2f;               // specular strength [-]
  float shininess = 24;                // Blinn-Phong exponent [-]
  float wrap = 0.25f;                  // diffuse wrap-around (soft, skin-like terminator) [-]
  bool wireframe = false;              // overlay the triangle edges
  Rgba wire_colour = {60, 40, 35, 255};
  float wire_width_px = 1.0f;
  // Keep only points p with clip_plane.head<3>() . p + clip_plane[3] >= 0 (a cut-away).
  std::optional<Eigen::Vector4d> clip_plane;
};

// A cylinder (with flat caps) from a to b, for the muscles.
struct SceneCylinder {
  int muscle = -1;  // the rig muscle it draws (a muscle along a contour draws several)
  Vec3 a = Vec3::Zero(), b = Vec3::Zero();
  double radius_m = 1e-3;
  Rgba colour = {130, 150, 180, 255};
  std::optional<Eigen::Vector4d> clip_plane;  // as SceneMesh::clip_plane
};

struct Scene {
  std::vector<SceneMesh> meshes;
  std::vector<SceneCylinder> cylinders;
  ColourMap colour_map = ColourMap::Viridis;
  double scalar_min = 0, scalar_max = 1;
  Rgba background = {255, 255, 255, 255};
  bool lighting = true;  // false: the meshes' colours unlit (exact colour-map colours)
};

// Draws Scenes with OpenGL 3.3 core. Needs a current OpenGL 3.3 core context (loaded with
// libepoxy) when made, when drawing and when destroyed; throws sabiom::Error if the context is
// older or a shader does not compile.
class Renderer {
 public:
  Renderer();
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // Clears and draws into the currently bound framebuffer, viewport (0, 0, width, height).
  void draw(const Scene& scene, const Camera& camera, int width, int height);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// A headless OpenGL 3.3 core context (EGL, Mesa's surfaceless platform: llvmpipe when there is
// no GPU) with a Renderer and a multisampled framebuffer. Throws sabiom::Error when no EGL
// display or context can be made. Make one and reuse it: creating a context is slow. Not
// thread-safe; the context is made current on the calling thread by each call.
class OffscreenRenderer {
 public:
  explicit OffscreenRenderer(int samples = 4);  // MSAA samples (clamped to what GL allows)
  ~OffscreenRenderer();
  OffscreenRenderer(const OffscreenRenderer&) = delete;
  OffscreenRenderer& operator=(const OffscreenRenderer&) = delete;

  [[nodiscard]] Image render(const Scene& scene, const Camera& camera, int width, int height);
  // The OpenGL renderer and version strings, e.g. "llvmpipe (LLVM 15.0.6, 256 bits), 4.5 ...".
  [[nodiscard]] std::string device() const;
  [[nodiscard]] int samples() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The process-wide OffscreenRenderer (4x MSAA) used by render_view and render_grid, made on first
// use and kept until exit (one EGL context for all renders). Throws sabiom::Error when it cannot
// be made (and again on the next call).
[[nodiscard]] OffscreenRenderer& shared_offscreen_renderer();

// ---------------------------------------------------------------------------------------------
// The face

struct Layers {
  bool skin = true, fascia = false, bone = false, muscles = false;
};
// A comma-separated list of skin, fascia, bone, muscles (or "all"); throws sabiom::Error naming
// an unknown layer.
[[nodiscard]] Layers parse_layers(const std::string& list);
[[nodiscard]] std::string to_string(const Layers& layers);

enum class Cutaway {
  Auto,         // Clip when fascia or bone is shown under the skin, Transparent when only muscles
  Clip,         // the skin cut away on the image's right half (lateral views: the face's front
                // half), the fascia a band further out (steps)
  Transparent,  // the skin see-through (nearest layer only)
  None,
};
[[nodiscard]] Cutaway parse_cutaway(const std::string& name);  // auto, clip, transparent, none
[[nodiscard]] const char* to_string(Cutaway cutaway);

struct RenderOptions {
  int width = 640, height = 640;  // image size, colour bar included [px]
  View view = View::Frontal;
  std::optional<Camera> camera;  // overrides `view` (its aspect is the image's)
  double fov_y_deg = 20;         // of the fitted view cameras [deg]
  Layers layers;
  Cutaway cutaway = Cutaway::Auto;
  bool wireframe = false;  // the skin's triangle edges (of the outermost shown surface)
  // Heat map of the skin displacement |x - reference| [mm] (needs a reference pose).
  bool heatmap = false;
  ColourMap colour_map = ColourMap::Viridis;
  double heat_min_mm = 0;  // [mm]
  double heat_max_mm = 0;  // [mm]; <= heat_min_mm: automatic (the largest displacement, rounded
                           // up by nice_ceiling; shared by the panels of a grid)
  bool colour_bar = true;  // with the heat map: a bar with its range in mm on the right
  // A dark mouth cavity behind the lips (behind the teeth, when the rig has them), seen when they
  // part (the skin keeps the slit open).
  bool mouth_cavity = true;
  bool teeth = true;  // the rig's teeth, moved with the jaw, with the skin (opaque and uncut)
  double muscle_radius_scale = 0.6;  // drawn cylinder radius / the muscle's radius [-]
  bool lighting = true;  // false: flat, unlit colours (exact heat-map colours, for measuring)
  std::string title;     // drawn at the top of the image when not empty
  Rgba background = {255, 255, 255, 255};
  Rgba skin_colour = {226, 180, 158, 255};
  Rgba lip_colour = {200, 122, 116, 255};  // the red lip (Face::lip), blended at its edge
  Rgba teeth_colour = {238, 232, 214, 255};
};

// The per-vertex skin displacement |x - reference| in mm, n values.
[[nodiscard]] std::vector<double> skin_displacement_mm(const Tissue& tissue,
                                                       const Eigen::VectorXd& x,
                                                       const Eigen::VectorXd& reference);
// The colour of a muscle at activation a in [0, 1]: grey-blue (0) to red (1), sRGB.
[[nodiscard]] Rgba activation_colour(double activation);
// The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 x 10^k not below v (v > 0; 1 for v <= 0): the
// automatic top of the heat map's range.
[[nodiscard]] double nice_ceiling(double v);

// The camera of options.camera, or of options.view fitted to the tissue, for a width x height
// image.
[[nodiscard]] Camera render_camera(const Tissue& tissue, const RenderOptions& options, int width,
                                   int height);
// The scene of a pose: x holds all 3N node positions (State::x). `reference` (the same size;
// may be null) is what the heat map measures from; `rig` and `activations` (one per rig muscle;
// null: all 0) give the muscles' cylinders and colours. Throws sabiom::Error for sizes that do
// not match the tissue or a heat map without a reference.
[[nodiscard]] Scene make_scene(const Tissue& tissue, const Eigen::VectorXd& x,
                               const Eigen::VectorXd* reference, const Rig* rig,
                               const std::vector<double>* activations, const RenderOptions& options,
                               const Camera& camera);
// A vertical colour bar of `height` px for [min_mm, max_mm] with ticks and numbers in mm.
[[nodiscard]] Image colour_bar(ColourMap map, double min_mm, double max_mm, int height,
                               Rgba background = {255, 255, 255, 255}, int text_scale = 1);

// Renders one view of a pose with the shared renderer (options.width x options.height pixels, the
// colour bar included).
[[nodiscard]] Image render_view(const Tissue& tissue, const Eigen::VectorXd& x,
                                const Eigen::VectorXd* reference, const Rig* rig,
                                const std::vector<double>* activations,
                                const RenderOptions& options);

// One panel of a grid: a pose, its title and muscle activations (null: all 0).
struct RenderPanel {
  std::string title;
  const Eigen::VectorXd* x = nullptr;
  const std::vector<double>* activations = nullptr;
};
// The panels (each options.width x options.height, titled) in a grid of `columns` columns, with
// one heat-map range (automatic: the largest over the panels) and one colour bar at the right.
[[nodiscard]] Image render_grid(const Tissue& tissue, const std::vector<RenderPanel>& panels,
                                const Eigen::VectorXd* reference, const Rig* rig,
                                const RenderOptions& options, int columns);

}  // namespace sabiom
