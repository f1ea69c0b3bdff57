// The Python module `sabiom` (pybind11): faces, the options structs, tissue, rig, expressions,
// the simulator and playback, the measures, renders, exports and the photograph fit
// (docs/PYTHON.md).
//
// Arrays: positions are float64 (N, 3) numpy arrays and images uint8 (H, W, 4); those that live
// in a C++ object (Tissue.rest, State.x, State.v, Face.positions, rendered images) are views
// into it without a copy, keeping the object alive. Errors: sabiom::Error is sabiom.Error (a
// RuntimeError) and SimulationError is sabiom.SimulationError (a subclass), with the library's
// message. The long calls (tissue, step, static solves, play, renders, the fit) release the GIL.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <functional>
#include <memory>
#include <optional>
#include <sabiom/analysis/fit.hpp>
#include <sabiom/analysis/mouth_shape.hpp>
#include <sabiom/analysis/photo.hpp>
#include <sabiom/core/error.hpp>
#include <sabiom/core/version.hpp>
#include <sabiom/io/export.hpp>
#include <sabiom/io/face_io.hpp>
#include <sabiom/io/mesh_io.hpp>
#include <sabiom/physics/simulator.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <sabiom/rig/expression.hpp>
#include <sabiom/rig/measures.hpp>
#include <sabiom/rig/playback.hpp>
#include <sabiom/rig/rig.hpp>
#include <sabiom/tissue/face.hpp>
#include <sabiom/tissue/tissue.hpp>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace py = pybind11;
using namespace sabiom;

namespace {

using Positions = py::array_t<double, py::array::c_style | py::array::forcecast>;

static_assert(sizeof(Vec3) == 3 * sizeof(double), "Vec3 must be three packed doubles");
static_assert(sizeof(Tri) == 3 * sizeof(int), "Tri must be three packed ints");
static_assert(sizeof(Rgba) == 4, "Rgba must be four bytes");

// An (n, 3) float64 view of n packed Vec3 (or 3n doubles) owned by `owner`.
py::array view3(const double* data, py::ssize_t n, py::handle owner, bool writable) {
  py::array a(py::dtype::of<double>(), {n, py::ssize_t{3}},
              {py::ssize_t{3 * sizeof(double)}, py::ssize_t{sizeof(double)}}, data, owner);
  if (!writable) a.attr("setflags")(py::arg("write") = false);
  return a;
}

py::array triangles_view(const std::vector<Tri>& t, py::handle owner) {
  py::array a(py::dtype::of<int>(), {static_cast<py::ssize_t>(t.size()), py::ssize_t{3}},
              {py::ssize_t{3 * sizeof(int)}, py::ssize_t{sizeof(int)}},
              reinterpret_cast<const int*>(t.data()), owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

// An array of shape (n, 3) as positions; `what` names the argument in the error.
std::vector<Vec3> to_positions(const Positions& a, const std::string& what) {
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw Error(what + ": expected an array of shape (n, 3), got " + std::to_string(a.ndim()) +
                " dimensions");
  std::vector<Vec3> p(static_cast<std::size_t>(a.shape(0)));
  const auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) p[i] = Vec3(r(i, 0), r(i, 1), r(i, 2));
  return p;
}

// All 3N node coordinates of `tissue` from an (N, 3) array.
Eigen::VectorXd to_nodes(const Tissue& tissue, const Positions& a, const std::string& what) {
  const std::vector<Vec3> p = to_positions(a, what);
  if (static_cast<int>(p.size()) != tissue.num_nodes())
    throw Error(what + ": " + std::to_string(p.size()) + " rows for a tissue of " +
                std::to_string(tissue.num_nodes()) + " nodes");
  Eigen::VectorXd x(3 * p.size());
  for (std::size_t i = 0; i < p.size(); ++i) x.segment<3>(3 * i) = p[i];
  return x;
}

py::array positions_copy(const std::vector<Vec3>& p) {
  py::array_t<double> a({static_cast<py::ssize_t>(p.size()), py::ssize_t{3}});
  std::copy_n(reinterpret_cast<const double*>(p.data()), 3 * p.size(), a.mutable_data());
  return a;
}

py::array doubles(const std::vector<double>& v) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// A rendered image as a (height, width, 4) uint8 array that owns it (no copy).
py::array image_array(Image&& img) {
  auto* owned = new Image(std::move(img));
  py::capsule free_it(owned, [](void* p) { delete static_cast<Image*>(p); });
  return py::array(py::dtype::of<std::uint8_t>(),
                   {static_cast<py::ssize_t>(owned->height()),
                    static_cast<py::ssize_t>(owned->width()), py::ssize_t{4}},
                   {static_cast<py::ssize_t>(4 * owned->width()), py::ssize_t{4}, py::ssize_t{1}},
                   owned->bytes(), free_it);
}

Image to_image(const py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>& a) {
  if (a.ndim() != 3 || (a.shape(2) != 4 && a.shape(2) != 3))
    throw Error("image: expected an array of shape (height, width, 4) or (height, width, 3)");
  Image img(static_cast<int>(a.shape(1)), static_cast<int>(a.shape(0)));
  const auto r = a.unchecked<3>();
  for (int y = 0; y < img.height(); ++y)
    for (int x = 0; x < img.width(); ++x)
      img.at(x, y) = {r(y, x, 0), r(y, x, 1), r(y, x, 2),
                      a.shape(2) == 4 ? r(y, x, 3) : std::uint8_t{255}};
  return img;
}

// The simulator with its tissue, rig and model: what Python steps.
struct PySimulator {
  std::shared_ptr<const Tissue> tissue;
  Rig rig;
  DynamicsOptions options;
  std::shared_ptr<const Model> model;
  std::unique_ptr<Simulator> sim;

  PySimulator(std::shared_ptr<const Tissue> t, Rig r, DynamicsOptions o)
      : tissue(std::move(t)), rig(std::move(r)), options(o) {
    model = rig.model(tissue, options);
    sim = std::make_unique<Simulator>(model);
  }
  // Controls from activations (one per rig muscle, in [0, 1]).
  Controls controls(const std::vector<double>& activation) const {
    if (activation.size() != rig.muscles.size())
      throw Error("activation: " + std::to_string(activation.size()) + " values for a rig of " +
                  std::to_string(rig.muscles.size()) + " muscles (Rig.names)");
    return make_controls(rig, activation);
  }
};

// The Simulator's options: `options` (or the defaults) with the keywords given overriding its
// fields, so that the keywords of before DynamicsOptions keep their meaning.
DynamicsOptions dynamics(std::optional<DynamicsOptions> options,
                         const std::optional<std::string>& integrator,
                         std::optional<double> time_step_s, std::optional<double> tolerance_n,
                         std::optional<int> max_iterations, std::optional<int> threads) {
  DynamicsOptions o = options.value_or(DynamicsOptions{});
  if (integrator) o.integrator = parse_integrator(*integrator);
  if (time_step_s) o.time_step_s = *time_step_s;
  if (tolerance_n) o.newton_tolerance_n = *tolerance_n;
  if (max_iterations) o.newton_max_iterations = *max_iterations;
  if (threads) o.threads = *threads;
  return o;
}

py::dict measures_dict(const ApexMeasures& m) {
  const auto motion = [](const LandmarkMotion& l) {
    py::dict d;
    d["landmark"] = l.landmark;
    d["d_mm"] = py::make_tuple(l.d_mm.x(), l.d_mm.y(), l.d_mm.z());
    d["norm_mm"] = l.norm_mm;
    d["angle_deg"] = l.angle_deg;
    return d;
  };
  py::dict d;
  d["corner_right"] = motion(m.corner_right);
  d["corner_left"] = motion(m.corner_left);
  d["width_rest_mm"] = m.width_rest_mm;
  d["width_mm"] = m.width_mm;
  d["width_change_mm"] = m.width_change_mm;
  d["width_change_pct"] = m.width_change_pct;
  d["upper_lip_dz_mm"] = m.upper_lip_dz_mm;
  d["lower_lip_dz_mm"] = m.lower_lip_dz_mm;
  d["upper_lip_dy_mm"] = m.upper_lip_dy_mm;
  d["lower_lip_dy_mm"] = m.lower_lip_dy_mm;
  d["opening_mid_rest_mm"] = m.opening_mid_rest_mm;
  d["opening_mid_change_mm"] = m.opening_mid_change_mm;
  d["corner_asymmetry_mm"] = m.corner_asymmetry_mm;
  d["max_asymmetry_mm"] = m.max_asymmetry_mm;
  return d;
}

// The string names of an enum's values, as the CLI and the module's keywords take them.
template <class E>
using Choices = std::vector<std::pair<E, std::string>>;

template <class E>
std::string choice_name(const Choices<E>& choices, E value) {
  for (const auto& [v, name] : choices)
    if (v == value) return name;
  return "?";
}

// "a, b or c": the names for a message.
template <class E>
std::string choice_list(const Choices<E>& choices) {
  std::string s;
  for (std::size_t i = 0; i < choices.size(); ++i)
    s += (i == 0 ? "" : i + 1 == choices.size() ? " or " : ", ") + choices[i].second;
  return s;
}

template <class E>
E parse_choice(const Choices<E>& choices, const std::string& where, const std::string& name) {
  for (const auto& [v, n] : choices)
    if (n == name) return v;
  throw Error(where + ": unknown value '" + name + "' (choose " + choice_list(choices) + ")");
}

Choices<Integrator> integrator_choices() {
  Choices<Integrator> c;
  for (Integrator i : {Integrator::SymplecticEuler, Integrator::RK4, Integrator::BackwardEuler,
                       Integrator::Static})
    c.emplace_back(i, to_string(i));
  return c;
}

// The Python class of an options struct: every field read-write by name, a keyword constructor
// (an unknown keyword is a TypeError naming it), __repr__ with the fields that differ from the
// defaults, __eq__, copy(), and the class attributes `fields` (the names in order) and `choices`
// (the names each enum field takes). Enum fields are strings, as the module's keywords are.
template <class T>
class OptionsClass {
 public:
  OptionsClass(py::module_& m, const char* name, const char* doc)
      : name_(name), cls_(m, name, doc), fields_(std::make_shared<std::vector<Field>>()) {}

  template <class F>
  OptionsClass& field(const char* name, F T::*member, const char* doc) {
    cls_.def_readwrite(name, member, doc);
    fields_->push_back({name, [member](const T& t) { return py::cast(t.*member); },
                        [member](T& t, py::handle v) { t.*member = v.cast<F>(); }});
    return *this;
  }

  template <class E>
  OptionsClass& choice(const char* name, E T::*member, const Choices<E>& choices,
                       const std::string& doc) {
    const std::string where = name_ + "." + name;
    const auto get = [member, choices](const T& t) {
      return py::cast(choice_name(choices, t.*member));
    };
    const auto set = [member, choices, where](T& t, const std::string& v) {
      t.*member = parse_choice(choices, where, v);
    };
    cls_.def_property(name, get, set, (doc + " (" + choice_list(choices) + ")").c_str());
    py::list names;
    for (const auto& c : choices) names.append(c.second);
    choices_[name] = py::tuple(names);
    fields_->push_back({name, get, [set](T& t, py::handle v) { set(t, v.cast<std::string>()); }});
    return *this;
  }

  // A field seen from Python as a V (a string, a tuple) through `get` and `set`.
  template <class V, class Get, class Set>
  OptionsClass& converted(const char* name, Get get, Set set, const char* doc) {
    cls_.def_property(
        name, [get](const T& t) { return get(t); }, [set](T& t, const V& v) { set(t, v); }, doc);
    fields_->push_back({name, [get](const T& t) { return py::cast(get(t)); },
                        [set](T& t, py::handle v) { set(t, v.cast<V>()); }});
    return *this;
  }

  // The constructor and the methods over all fields; call after the last field.
  void finish() {
    const auto fields = fields_;
    const std::string name = name_;
    cls_.def(py::init([fields, name](const py::kwargs& kw) {
               T t{};
               for (const auto& [key, value] : kw) set(*fields, name, t, py::str(key), value);
               return t;
             }),
             "The defaults, with the fields given as keywords");
    cls_.def("__repr__", [fields, name](const T& t) {
      const T defaults{};
      std::string s;
      for (const Field& f : *fields) {
        const py::object v = f.get(t);
        if (v.equal(f.get(defaults))) continue;
        s += (s.empty() ? "" : ", ") + f.name + "=" + std::string(py::repr(v));
      }
      return name + "(" + s + ")";
    });
    // Another type (None for an optional camera) is not equal, as Python's own objects.
    cls_.def("__eq__", [fields](const T& a, const py::object& other) -> py::object {
      if (!py::isinstance<T>(other)) return py::reinterpret_borrow<py::object>(Py_NotImplemented);
      const T& b = other.cast<const T&>();
      return py::bool_(std::all_of(fields->begin(), fields->end(),
                                   [&](const Field& f) { return f.get(a).equal(f.get(b)); }));
    });
    cls_.def("copy", [](const T& t) { return T(t); });
    py::list names;
    for (const Field& f : *fields) names.append(f.name);
    cls_.attr("fields") = py::tuple(names);
    cls_.attr("choices") = choices_;
  }

 private:
  struct Field {
    std::string name;
    std::function<py::object(const T&)> get;
    std::function<void(T&, py::handle)> set;
  };

  static void set(const std::vector<Field>& fields, const std::string& name, T& t,
                  const std::string& key, py::handle value) {
    for (const Field& f : fields) {
      if (f.name != key) continue;
      try {
        f.set(t, value);
      } catch (const py::cast_error&) {
        throw py::type_error(name + "(): " + key + " cannot be a " +
                             std::string(py::str(value.attr("__class__").attr("__name__"))));
      }
      return;
    }
    throw py::type_error(name + "() got an unexpected keyword argument '" + key + "'");
  }

  std::string name_;
  py::class_<T> cls_;
  std::shared_ptr<std::vector<Field>> fields_;
  py::dict choices_;
};

// DynamicsOptions: the integrator and the material terms of the force model.
void dynamics_material_fields(OptionsClass<DynamicsOptions>& c) {
  using O = DynamicsOptions;
  c.choice("integrator", &O::integrator, integrator_choices(), "The time integrator")
      .field("time_step_s", &O::time_step_s, "Time step [s]")
      .choice("spring_law", &O::spring_law,
              Choices<SpringLaw>{{SpringLaw::Linear, "linear"}, {SpringLaw::Biphasic, "biphasic"}},
              "Spring law: linear g = c (l - l0), or biphasic (stiffer beyond a strain)")
      .field("biphasic_strain", &O::biphasic_strain, "Strain where the stiffness rises [-]")
      .field("biphasic_factor", &O::biphasic_factor, "Stiffness multiplier beyond it [-]")
      .choice("volume_form", &O::volume_form,
              Choices<VolumeForm>{{VolumeForm::Gradient, "gradient"}, {VolumeForm::Paper, "paper"}},
              "Volume preservation force: the energy's gradient (conservative) or the paper's "
              "k1 (V - V0) n_i (not conservative, slower to converge)")
      .field("volume_fat", &O::volume_fat, "Volume preservation in the fat layer")
      .field("volume_muscle", &O::volume_muscle, "Volume preservation in the muscle layer")
      .field("volume_modulus_pa", &O::volume_modulus_pa,
             "k1 = this x A / (3 V0) per prism: a pressure times area share [Pa]")
      .field("shape_modulus_pa", &O::shape_modulus_pa, "k2 = this x V0^(1/3) / 6 [Pa]")
      .field("restoration_per_kg", &O::restoration_per_kg,
             "Restoration k_h = this x nodal mass [N/m/kg = 1/s^2]")
      .field("mass_damping_per_s", &O::mass_damping_per_s, "Damping gamma = this x mass [1/s]")
      .field("stiffness_damping_s", &O::stiffness_damping_s, "Rayleigh stiffness damping [s]");
}

// DynamicsOptions: the skull, teeth and lip contacts and the fibres' force-length curve.
void dynamics_contact_fields(OptionsClass<DynamicsOptions>& c) {
  using O = DynamicsOptions;
  c.field("skull", &O::skull, "Non-penetration of the skull")
      .field("teeth", &O::teeth, "The lips rest on the teeth, when the model has them")
      .field("lip_contact", &O::lip_contact, "Seam pairs may part but not cross")
      .field("lip_contact_factor", &O::lip_contact_factor,
             "Lip penalty / mean skin spring stiffness at the pair [-]")
      .field("lip_tie_factor", &O::lip_tie_factor,
             "Tie of each seam pair across its contact normal / mean skin spring stiffness at "
             "the pair [-] (0: off)")
      .field("lip_tie_release_m", &O::lip_tie_release_m,
             "The tie fades to zero as the pair's gap along its normal grows to this [m] "
             "(0: the tie always holds)")
      .field("lip_bending_factor", &O::lip_bending_factor,
             "Red-lip bending stiffness / mean edge spring stiffness at the vertex [-] (0: off)")
      .field("lip_bending_corner_radius_m", &O::lip_bending_corner_radius_m,
             "No bending stencils within this distance of the inner mouth corners [m]")
      .field("fibre_active_range", &O::fibre_active_range,
             "Fibre segments: tension falls as 1 - ((1 - s) / w)^2 with the stretch s, to none "
             "below s = 1 - w, w this [-] (0: constant tension)")
      .field("skull_contact_factor", &O::skull_contact_factor,
             "Implicit skull penalty / node's spring stiffness [-]");
}

// DynamicsOptions: the implicit solver, blow-up detection and threads.
void dynamics_solver_fields(OptionsClass<DynamicsOptions>& c) {
  using O = DynamicsOptions;
  c.choice("system_matrix", &O::system_matrix,
           Choices<SystemMatrix>{{SystemMatrix::Constant, "constant"},
                                 {SystemMatrix::Tangent, "tangent"}},
           "Newton's matrix: the rest-shape matrix factorised once, or the tangent matrix")
      .choice("solve_precision", &O::solve_precision,
              Choices<SolvePrecision>{{SolvePrecision::Single, "single"},
                                      {SolvePrecision::Double, "double"}},
              "Arithmetic of the constant matrix's back-substitutions")
      .field("newton_tolerance_n", &O::newton_tolerance_n,
             "Newton stops when the largest residual force is below this [N]")
      .field("newton_step_tolerance_m", &O::newton_step_tolerance_m,
             "... or when the largest node displacement of a step is below this [m] (0: off)")
      .field("newton_max_iterations", &O::newton_max_iterations, "Newton iterations at most")
      .field("constant_max_iterations", &O::constant_max_iterations,
             "Iterations per step at most with the constant matrix")
      .field("tangent_fallback_residual_n", &O::tangent_fallback_residual_n,
             "A constant-matrix step ending above this residual is solved again with the tangent "
             "matrix [N] (0: never)")
      .field("anderson_history", &O::anderson_history,
             "Past iterates combined by Anderson acceleration with the constant matrix (0: off)")
      .field("contact_cache_bytes", &O::contact_cache_bytes,
             "Memory of the kept contact vectors with the constant matrix [bytes]")
      .field("max_displacement_m", &O::max_displacement_m,
             "Blow-up detection: largest displacement from rest [m]")
      .field("max_kinetic_energy_j", &O::max_kinetic_energy_j,
             "Blow-up detection: largest kinetic energy [J]")
      .field("threads", &O::threads, "Threads of the force loops (0: all cores)");
}

void bind_dynamics_options(py::module_& m) {
  OptionsClass<DynamicsOptions> c(
      m, "DynamicsOptions",
      "The simulation model's parameters (include/sabiom/physics/model.hpp), checked when a "
      "Simulator or play() uses them");
  dynamics_material_fields(c);
  dynamics_contact_fields(c);
  dynamics_solver_fields(c);
  c.finish();
}

// TissueOptions with RetainingLigament and DepthTarget, its list fields.
void bind_tissue_parts(py::module_& m) {
  using L = RetainingLigament;
  OptionsClass<L>(m, "RetainingLigament", "A retaining ligament: superficial layers tied to bone")
      .field("name", &L::name, "Its name")
      .field("landmarks", &L::landmarks,
             "Its centre is the mean rest skin position of these (vertex indices or names)")
      .field("radius_m", &L::radius_m, "The tie fades from full at the centre to none here [m]")
      .field("mirrored", &L::mirrored, "A second ligament at the x-reflected centre")
      .finish();
  OptionsClass<DepthTarget>(m, "DepthTarget", "A tissue depth (skin to bone) at a landmark")
      .field("landmark", &DepthTarget::landmark, "The landmark's name")
      .field("depth_m", &DepthTarget::depth_m, "Depth [m]")
      .finish();
}

void tissue_layer_fields(OptionsClass<TissueOptions>& c) {
  using O = TissueOptions;
  c.field("subdivision_level", &O::subdivision_level,
          "Subdivisions of the face before meshing, 0-3 (4 allowed) [-]")
      .choice("scheme", &O::scheme,
              Choices<SubdivisionScheme>{{SubdivisionScheme::Butterfly, "butterfly"},
                                         {SubdivisionScheme::Loop, "loop"}},
              "Subdivision: butterfly (interpolating) or loop (approximating, smoother)")
      .field("fat_fraction", &O::fat_fraction, "Share of the tissue depth that is fat [-]")
      .field("skin_young_modulus_pa", &O::skin_young_modulus_pa, "Skin membrane, in vivo [Pa]")
      .field("skin_thickness_m", &O::skin_thickness_m, "Skin membrane thickness [m]")
      .field("fat_young_modulus_pa", &O::fat_young_modulus_pa, "Fat layer [Pa]")
      .field("muscle_young_modulus_pa", &O::muscle_young_modulus_pa, "Muscle layer, passive [Pa]")
      .field("sliding_plane_young_modulus_pa", &O::sliding_plane_young_modulus_pa,
             "The muscle layer's springs over the bone (the sliding plane, areolar tissue) "
             "[Pa]; negative: no sliding plane, the muscle layer is homogeneous")
      .field("ligaments", &O::ligaments,
             "The retaining ligaments (a list of RetainingLigament; a copy: assign a new list)")
      .field("density_kg_m3", &O::density_kg_m3, "Soft tissue density [kg/m^3]");
}

void tissue_shape_fields(OptionsClass<TissueOptions>& c) {
  using O = TissueOptions;
  c.field("normal_smoothing_radius_m", &O::normal_smoothing_radius_m,
          "Gaussian radius for the offset directions [m]")
      .field("depth_interpolation_power", &O::depth_interpolation_power,
             "Inverse-distance weighting exponent [-]")
      .field("default_depth_m", &O::default_depth_m, "Depth when a face has no depth landmarks [m]")
      .field("min_depth_m", &O::min_depth_m, "Floor of the curvature limit [m]")
      .field("max_depth_curvature", &O::max_depth_curvature,
             "Depth <= this / curvature of the offset field [-]")
      .field("edge_share", &O::edge_share, "Share of each prism's volume given to edges [-]")
      .field("vertical_share", &O::vertical_share, "... to verticals [-]")
      .field("diagonal_share", &O::diagonal_share, "... to diagonals [-]")
      .field("hold_boundary", &O::hold_boundary, "Clamp all three surfaces on the face outline")
      .field("free_lip_bone", &O::free_lip_bone, "The red lip has no bone: its deep nodes are free")
      .field("depth_targets", &O::depth_targets,
             "Depth targets at landmarks (a list of DepthTarget; a copy: assign a new list)");
}

void bind_tissue_options(py::module_& m) {
  bind_tissue_parts(m);
  OptionsClass<TissueOptions> c(
      m, "TissueOptions",
      "How the tissue is built (include/sabiom/tissue/tissue.hpp), checked by build_tissue");
  tissue_layer_fields(c);
  tissue_shape_fields(c);
  c.finish();
}

using Triple = std::tuple<double, double, double>;
using Colour = std::tuple<int, int, int, int>;

// A Vec3 member as an (x, y, z) tuple.
template <class T>
auto vec3_get(Vec3 T::*member) {
  return [member](const T& t) { return Triple{(t.*member).x(), (t.*member).y(), (t.*member).z()}; };
}
template <class T>
auto vec3_set(Vec3 T::*member) {
  return [member](T& t, const Triple& v) {
    t.*member = Vec3(std::get<0>(v), std::get<1>(v), std::get<2>(v));
  };
}

// An Rgba member as an (r, g, b, a) tuple of 0-255; other values are sabiom.Error naming it.
template <class T>
auto rgba_get(Rgba T::*member) {
  return [member](const T& t) {
    const Rgba c = t.*member;
    return Colour{c.r, c.g, c.b, c.a};
  };
}
template <class T>
auto rgba_set(Rgba T::*member, std::string where) {
  return [member, where](T& t, const Colour& v) {
    const std::array<int, 4> c{std::get<0>(v), std::get<1>(v), std::get<2>(v), std::get<3>(v)};
    for (int x : c)
      if (x < 0 || x > 255) throw Error(where + ": " + std::to_string(x) + " outside 0-255");
    t.*member = {static_cast<std::uint8_t>(c[0]), static_cast<std::uint8_t>(c[1]),
                 static_cast<std::uint8_t>(c[2]), static_cast<std::uint8_t>(c[3])};
  };
}

// Camera, RenderOptions::camera.
void bind_camera(py::module_& m) {
  OptionsClass<Camera>(m, "Camera", "A perspective camera in the face's frame")
      .converted<Triple>("eye", vec3_get(&Camera::eye), vec3_set(&Camera::eye), "Eye [m]")
      .converted<Triple>("target", vec3_get(&Camera::target), vec3_set(&Camera::target),
                         "The point looked at [m]")
      .converted<Triple>("up", vec3_get(&Camera::up), vec3_set(&Camera::up), "Up direction")
      .field("fov_y_deg", &Camera::fov_y_deg, "Vertical field of view [deg]")
      .field("near_m", &Camera::near_m, "Near clip distance [m]")
      .field("far_m", &Camera::far_m, "Far clip distance [m]")
      .finish();
}

// RenderOptions: the camera, the layers and the heat map.
void render_view_fields(OptionsClass<RenderOptions>& c) {
  using O = RenderOptions;
  c.field("width", &O::width, "Image width, colour bar included [px]")
      .field("height", &O::height, "Image height [px]")
      .choice("view", &O::view,
              Choices<View>{{View::Frontal, to_string(View::Frontal)},
                            {View::Left, to_string(View::Left)},
                            {View::Right, to_string(View::Right)},
                            {View::Mouth, to_string(View::Mouth)}},
              "The standard view fitted to the face")
      .field("camera", &O::camera, "A Camera, overriding `view` (its aspect is the image's)")
      .field("fov_y_deg", &O::fov_y_deg, "Field of view of the fitted view cameras [deg]")
      .converted<std::string>(
          "layers", [](const O& o) { return to_string(o.layers); },
          [](O& o, const std::string& v) { o.layers = parse_layers(v); },
          "The layers shown: a comma-separated list of skin, fascia, bone, muscles (or all)")
      .choice("cutaway", &O::cutaway,
              Choices<Cutaway>{{Cutaway::Auto, to_string(Cutaway::Auto)},
                               {Cutaway::Clip, to_string(Cutaway::Clip)},
                               {Cutaway::Transparent, to_string(Cutaway::Transparent)},
                               {Cutaway::None, to_string(Cutaway::None)}},
              "How the skin shows the layers beneath")
      .field("wireframe", &O::wireframe, "The skin's triangle edges")
      .field("heatmap", &O::heatmap,
             "Heat map of the skin displacement |x - reference| [mm] (needs a reference)")
      .choice("colour_map", &O::colour_map,
              Choices<ColourMap>{{ColourMap::Viridis, to_string(ColourMap::Viridis)},
                                 {ColourMap::Inferno, to_string(ColourMap::Inferno)}},
              "The heat map's colours")
      .field("heat_min_mm", &O::heat_min_mm, "Bottom of the heat map's range [mm]")
      .field("heat_max_mm", &O::heat_max_mm,
             "Top of the heat map's range [mm]; <= heat_min_mm: automatic")
      .field("colour_bar", &O::colour_bar, "With the heat map: a bar with its range in mm");
}

// RenderOptions: what else is drawn and the colours.
void render_look_fields(OptionsClass<RenderOptions>& c) {
  using O = RenderOptions;
  c.field("mouth_cavity", &O::mouth_cavity, "A dark mouth cavity behind the lips")
      .field("teeth", &O::teeth, "The rig's teeth, moved with the jaw")
      .field("muscle_radius_scale", &O::muscle_radius_scale,
             "Drawn cylinder radius / the muscle's radius [-]")
      .field("lighting", &O::lighting, "False: flat, unlit colours (exact heat-map colours)")
      .field("title", &O::title, "Drawn at the top of the image when not empty")
      .converted<Colour>("background", rgba_get(&O::background),
                         rgba_set(&O::background, "RenderOptions.background"),
                         "Background (r, g, b, a), sRGB 0-255")
      .converted<Colour>("skin_colour", rgba_get(&O::skin_colour),
                         rgba_set(&O::skin_colour, "RenderOptions.skin_colour"),
                         "Skin (r, g, b, a), sRGB 0-255")
      .converted<Colour>("lip_colour", rgba_get(&O::lip_colour),
                         rgba_set(&O::lip_colour, "RenderOptions.lip_colour"),
                         "The red lip (r, g, b, a), sRGB 0-255")
      .converted<Colour>("teeth_colour", rgba_get(&O::teeth_colour),
                         rgba_set(&O::teeth_colour, "RenderOptions.teeth_colour"),
                         "Teeth (r, g, b, a), sRGB 0-255");
}

void bind_render_options(py::module_& m) {
  bind_camera(m);
  OptionsClass<RenderOptions> c(
      m, "RenderOptions",
      "How render() draws a pose (include/sabiom/render/render.hpp), checked by render()");
  render_view_fields(c);
  render_look_fields(c);
  c.finish();
}

// Face, default_face and load_face.
void bind_faces(py::module_& m) {
  py::class_<Face, std::shared_ptr<Face>>(m, "Face", "A skin surface with landmarks and lip seam")
      .def_property_readonly("num_vertices", [](const Face& f) { return f.skin.num_vertices(); })
      .def_property_readonly("landmark_vertices", [](const Face& f) { return f.landmark_vertices; })
      .def_readonly("source", &Face::source)
      .def_readonly("landmarks", &Face::landmarks)
      .def_property_readonly("positions",
                             [](py::object self) {
                               const Face& f = self.cast<const Face&>();
                               return view3(f.skin.positions.front().data(), f.skin.num_vertices(),
                                            self, false);
                             })
      .def_property_readonly("triangles",
                             [](py::object self) {
                               return triangles_view(self.cast<const Face&>().skin.triangles, self);
                             })
      .def("__repr__", [](const Face& f) {
        return "<sabiom.Face " + f.source + ": " + std::to_string(f.skin.num_vertices()) +
               " vertices>";
      });
  m.def(
      "default_face", [] { return std::make_shared<Face>(load_default_face()); },
      "The MediaPipe canonical face with the lips cut apart ($SABIOM_FACE_MESH_DIR)");
  m.def(
      "load_face",
      [](const std::string& path, const std::string& landmarks, double scale) {
        return std::make_shared<Face>(load_face(path, landmarks, scale));
      },
      py::arg("path"), py::arg("landmarks") = "", py::arg("scale") = 1.0,
      "A face from OBJ/PLY/glTF/GLB; `landmarks` (JSON) unless it has MediaPipe topology");
}

// Tissue, build_tissue and skin_positions.
void bind_tissue(py::module_& m) {
  py::class_<Tissue, std::shared_ptr<Tissue>>(m, "Tissue", "Skin, fascia and bone layers")
      .def_readonly("n", &Tissue::n, "vertices per surface (skin node i is node i)")
      .def_property_readonly("num_nodes", &Tissue::num_nodes)
      .def_property_readonly("level", [](const Tissue& t) { return t.face.subdivision_level; })
      .def_property_readonly(
          "rest",
          [](py::object self) {
            const Tissue& t = self.cast<const Tissue&>();
            return view3(t.rest.front().data(), t.num_nodes(), self, false);
          },
          "(num_nodes, 3) rest positions [m], skin, fascia then bone")
      .def_property_readonly("triangles",
                             [](py::object self) {
                               return triangles_view(self.cast<const Tissue&>().triangles, self);
                             })
      .def_property_readonly("uv", [](const Tissue& t) {
        py::array_t<double> a({static_cast<py::ssize_t>(t.face.skin.uv.size()), py::ssize_t{2}});
        std::copy_n(reinterpret_cast<const double*>(t.face.skin.uv.data()),
                    2 * t.face.skin.uv.size(), a.mutable_data());
        return a;
      });
  m.def(
      "build_tissue",
      [](std::shared_ptr<Face> face, std::optional<int> level,
         std::optional<TissueOptions> options) {
        TissueOptions o = options.value_or(TissueOptions{});
        // Without options the level is 1, the level of before TissueOptions; given, it wins.
        if (level || !options) o.subdivision_level = level.value_or(1);
        py::gil_scoped_release release;
        return std::make_shared<Tissue>(build_tissue(*face, o));
      },
      py::arg("face"), py::arg("level") = py::none(), py::arg("options") = py::none(),
      "The tissue over a face, subdivided `level` times (default: options.subdivision_level "
      "with options, else 1); `level` overrides options.subdivision_level");
  m.def(
      "skin_positions",
      [](const Tissue& t, const Positions& x) {
        return positions_copy(skin_positions(t, to_nodes(t, x, "x")));
      },
      py::arg("tissue"), py::arg("x"), "The skin rows (n, 3) of all node positions x");
}

// Rig, default_rig and load_rig.
void bind_rig(py::module_& m) {
  py::class_<Rig, std::shared_ptr<Rig>>(m, "Rig",
                                        "Muscles (and the jaw channel) fitted to a tissue")
      .def_property_readonly("names", &Rig::names)
      .def_property_readonly("size", [](const Rig& r) { return r.muscles.size(); })
      .def_readonly("source", &Rig::source)
      .def("find", &Rig::find, "Index of a muscle, or -1")
      .def(
          "resolve", [](const Rig& r, const std::string& n) { return r.resolve(n, "Rig.resolve"); },
          "Indices of a muscle or group (e.g. 'zygomaticus_major'); sabiom.Error when unknown")
      .def(
          "activation",
          [](const Rig& r, const std::map<std::string, double>& values) {
            std::vector<double> a(r.muscles.size(), 0.0);
            for (const auto& [name, v] : values)
              for (int k : r.resolve(name, "Rig.activation")) a[k] = v;
            return doubles(a);
          },
          "A full activation vector from {muscle or group: activation}")
      .def_property_readonly("f_max_n", [](const Rig& r) {
        std::vector<double> f;
        for (const Muscle& mu : r.muscles) f.push_back(mu.f_max_n);
        return doubles(f);
      });
  m.def(
      "default_rig", [](const Tissue& t) { return std::make_shared<Rig>(default_rig(t)); },
      py::arg("tissue"), "data/rig/default.json fitted to the tissue");
  m.def(
      "load_rig",
      [](const Tissue& t, const std::string& path) {
        return std::make_shared<Rig>(build_rig(t, load_rig_spec(path)));
      },
      py::arg("tissue"), py::arg("path"), "A rig file (JSON) fitted to the tissue");
}

// Expression, Timeline and the expression loaders.
void bind_expressions(py::module_& m) {
  py::class_<Expression>(m, "Expression", "Activation tracks over time")
      .def_readonly("name", &Expression::name)
      .def_readonly("description", &Expression::description)
      .def_readonly("source", &Expression::source)
      .def_readonly("duration_s", &Expression::duration_s);
  m.def(
      "load_expression",
      [](const std::string& name_or_path) {
        return load_expression(find_expression(name_or_path));
      },
      py::arg("name_or_path"), "A built-in expression (joy, kiss, ...) or an expression file");
  m.def("builtin_expressions", &builtin_expressions);
  py::class_<Timeline>(m, "Timeline", "An expression bound to a rig")
      .def(py::init<const Rig&, const Expression&>(), py::arg("rig"), py::arg("expression"))
      .def(
          "at", [](const Timeline& t, double s) { return doubles(t.at(s)); }, py::arg("t_s"),
          "Activation per rig muscle at time t")
      .def_property_readonly("last_key_s", &Timeline::last_key_s);
}

// The frames of a playback, gathered in C++ (no Python per frame): the times, the positions of
// the first `rows` nodes (all, or the skin's) and the activations of each frame.
struct Frames {
  py::ssize_t rows = 0;
  std::vector<double> t_s, x, activation;
  void add(const PlaybackFrame& f) {
    t_s.push_back(f.t_s);
    x.insert(x.end(), f.state->x.data(), f.state->x.data() + 3 * rows);
    activation.insert(activation.end(), f.activation.begin(), f.activation.end());
  }
};

// A float64 array of `shape` that owns `v` (no copy).
py::array owned_array(std::vector<double>&& v, std::vector<py::ssize_t> shape) {
  auto* owned = new std::vector<double>(std::move(v));
  py::capsule free_it(owned, [](void* p) { delete static_cast<std::vector<double>*>(p); });
  return py::array_t<double>(std::move(shape), owned->data(), free_it);
}

py::dict playback_dict(PlaybackResult&& r, Frames&& f, const Tissue& tissue, const Rig& rig) {
  const auto n = static_cast<py::ssize_t>(f.t_s.size());
  py::dict d;
  d["t_s"] = owned_array(std::move(f.t_s), {n});
  d["x"] = owned_array(std::move(f.x), {n, f.rows, py::ssize_t{3}});
  d["activation"] =
      owned_array(std::move(f.activation), {n, static_cast<py::ssize_t>(rig.muscles.size())});
  d["final_state"] = std::move(r.final_state);
  d["steps"] = r.steps;
  d["time_step_s"] = r.time_step_s;
  d["unconverged"] = r.unconverged;
  d["worst_residual_n"] = r.worst_residual_n;
  d["worst_residual_node"] = r.worst_residual_node;
  d["worst_residual_t_s"] = r.worst_residual_t_s;
  d["prepare_s"] = r.prepare_s;
  d["simulate_s"] = r.simulate_s;
  if (tissue.face.mediapipe_topology) d["apex"] = measures_dict(r.apex);
  return d;
}

PlaybackOptions playback_options(double duration_s, double fps, double static_increment) {
  PlaybackOptions po;
  po.duration_s = duration_s;
  po.fps = fps;
  po.static_increment = static_increment;
  return po;
}

constexpr const char* kPlayReturns =
    "; returns a dict: t_s (frames,), x (frames, nodes, 3) positions [m] (the skin's n rows with "
    "skin_only), activation (frames, muscles), final_state, steps, time_step_s, unconverged, "
    "worst_residual_n, worst_residual_node, worst_residual_t_s, prepare_s, simulate_s and apex "
    "(the final frame's measures, MediaPipe faces)";

// play on a simulator of its own and Simulator.play on a prepared one (rig/playback.hpp).
void bind_playback(py::module_& m) {
  m.def(
      "play",
      [](std::shared_ptr<Tissue> tissue, std::shared_ptr<Rig> rig, const Timeline& timeline,
         double duration_s, double fps, std::optional<DynamicsOptions> options, double dt_s,
         double static_increment, const std::vector<double>& scales, bool skin_only) {
        PlaybackOptions po = playback_options(duration_s, fps, static_increment);
        po.dynamics = options.value_or(DynamicsOptions{});
        po.dt_s = dt_s;
        Frames f{skin_only ? tissue->n : tissue->num_nodes(), {}, {}, {}};
        PlaybackResult r;
        {
          py::gil_scoped_release release;
          r = play(tissue, *rig, timeline, scales, po,
                   [&f](const PlaybackFrame& fr) { f.add(fr); });
        }
        return playback_dict(std::move(r), std::move(f), *tissue, *rig);
      },
      py::arg("tissue"), py::arg("rig"), py::arg("timeline"), py::arg("duration_s") = 1.0,
      py::arg("fps") = 30.0, py::arg("options") = py::none(), py::arg("dt_s") = 0.0,
      py::arg("static_increment") = 0.25, py::arg("scales") = std::vector<double>{},
      py::arg("skin_only") = false,
      (std::string("Plays a timeline from rest for duration_s, frames 0..round(duration_s x fps); "
                   "the step: dt_s (0: 1/60 s for backward Euler, a stable one for the explicit "
                   "integrators) rounded down to divide the frame interval, replacing "
                   "options.time_step_s") +
       kPlayReturns)
          .c_str());
}

void bind_simulator_play(py::class_<PySimulator>& c) {
  c.def(
      "play",
      [](PySimulator& s, const Timeline& timeline, double duration_s, double fps,
         double static_increment, const std::vector<double>& scales, bool skin_only) {
        const PlaybackOptions po = playback_options(duration_s, fps, static_increment);
        Frames f{skin_only ? s.tissue->n : s.tissue->num_nodes(), {}, {}, {}};
        PlaybackResult r;
        {
          py::gil_scoped_release release;
          r = play(*s.sim, s.rig, timeline, scales, po,
                   [&f](const PlaybackFrame& fr) { f.add(fr); });
        }
        return playback_dict(std::move(r), std::move(f), *s.tissue, s.rig);
      },
      py::arg("timeline"), py::arg("duration_s") = 1.0, py::arg("fps") = 30.0,
      py::arg("static_increment") = 0.25, py::arg("scales") = std::vector<double>{},
      py::arg("skin_only") = false,
      (std::string("Plays a timeline from rest on this simulator (its factorisations reused), "
                   "round(frame interval / time_step_s) steps per frame") +
       kPlayReturns)
          .c_str());
}

// State and Simulator.
void bind_simulator(py::module_& m) {
  py::class_<State>(m, "State", "Positions, velocities and muscle forces at a time")
      .def_property(
          "x",
          [](py::object self) {
            State& s = self.cast<State&>();
            return view3(s.x.data(), s.x.size() / 3, self, true);
          },
          [](State& s, const Positions& a) {
            const std::vector<Vec3> p = to_positions(a, "State.x");
            if (3 * static_cast<Eigen::Index>(p.size()) != s.x.size())
              throw Error("State.x: " + std::to_string(p.size()) + " rows for " +
                          std::to_string(s.x.size() / 3) + " nodes");
            for (std::size_t i = 0; i < p.size(); ++i) s.x.segment<3>(3 * i) = p[i];
          },
          "(num_nodes, 3) positions [m], a view into the state")
      .def_property_readonly(
          "v",
          [](py::object self) {
            State& s = self.cast<State&>();
            return view3(s.v.data(), s.v.size() / 3, self, true);
          },
          "(num_nodes, 3) velocities [m/s], a view into the state")
      .def_readonly("time_s", &State::time_s)
      .def_readonly("step", &State::step)
      .def("copy", [](const State& s) { return State(s); });

  py::class_<PySimulator> sim(m, "Simulator", "The physics of a tissue and rig");
  sim.def(py::init([](std::shared_ptr<Tissue> tissue, std::shared_ptr<Rig> rig,
                      std::optional<std::string> integrator, std::optional<double> time_step_s,
                      std::optional<double> tolerance_n, std::optional<int> max_iterations,
                      std::optional<int> threads, std::optional<DynamicsOptions> options) {
            return std::make_unique<PySimulator>(
                tissue, *rig,
                dynamics(std::move(options), integrator, time_step_s, tolerance_n, max_iterations,
                         threads));
          }),
          py::arg("tissue"), py::arg("rig"), py::arg("integrator") = py::none(),
          py::arg("time_step_s") = py::none(), py::arg("tolerance_n") = py::none(),
          py::arg("max_iterations") = py::none(), py::arg("threads") = py::none(),
          py::arg("options") = py::none(),
          "`options` (a DynamicsOptions; default: its defaults), with the keywords given "
          "overriding its fields integrator, time_step_s, newton_tolerance_n (tolerance_n), "
          "newton_max_iterations (max_iterations) and threads")
      .def_property_readonly(
          "options", [](const PySimulator& s) { return s.model->options(); },
          "A copy of the model's DynamicsOptions")
      .def("rest_state", [](const PySimulator& s) { return rest_state(*s.model); })
      .def(
          "step",
          [](PySimulator& s, State& state, const std::vector<double>& activation) {
            const Controls c = s.controls(activation);
            py::gil_scoped_release release;
            s.sim->step(state, c);
          },
          py::arg("state"), py::arg("activation"),
          "One time step under the activations (one per rig muscle, in [0, 1])")
      .def(
          "static_pose",
          [](PySimulator& s, const std::vector<double>& activation, double increment) {
            const Controls c = s.controls(activation);
            py::gil_scoped_release release;
            DynamicsOptions o = s.options;
            o.integrator = Integrator::Static;
            State st = rest_state(*s.model);
            st.x = static_pose(s.tissue, s.rig, activation, {}, o, increment);
            return st;
          },
          py::arg("activation"), py::arg("increment") = 0.25,
          "The static equilibrium for held activations, from rest in load steps of `increment`")
      .def_property_readonly("time_step_s",
                             [](const PySimulator& s) { return s.options.time_step_s; });
  bind_simulator_play(sim);
}

// measure: the mouth measures of a pose.
void bind_measures(py::module_& m) {
  m.def(
      "measure",
      [](const Tissue& t, const Positions& reference, const Positions& x) {
        return measures_dict(
            measure_apex(t, to_nodes(t, reference, "reference"), to_nodes(t, x, "x")));
      },
      py::arg("tissue"), py::arg("reference"), py::arg("x"),
      "Mouth measures of pose x against reference (corners, width, lips, opening) [mm]");
}

// render, write_png and read_png.
void bind_render(py::module_& m) {
  m.def(
      "render",
      [](const Tissue& t, const Positions& x, std::optional<Positions> reference,
         std::shared_ptr<Rig> rig, std::optional<std::vector<double>> activation,
         std::optional<int> width, std::optional<int> height, std::optional<std::string> view,
         std::optional<bool> heatmap, std::optional<std::string> title,
         std::optional<RenderOptions> options) {
        const Eigen::VectorXd xv = to_nodes(t, x, "x");
        std::optional<Eigen::VectorXd> ref;
        if (reference) ref = to_nodes(t, *reference, "reference");
        // The keywords given override the options' fields, as in Simulator.
        RenderOptions o = options.value_or(RenderOptions{});
        if (width) o.width = *width;
        if (height) o.height = *height;
        if (view) o.view = parse_view(*view);
        if (heatmap) o.heatmap = *heatmap;
        if (title) o.title = *title;
        Image img;
        {
          py::gil_scoped_release release;
          img = render_view(t, xv, ref ? &*ref : nullptr, rig.get(),
                            activation ? &*activation : nullptr, o);
        }
        return image_array(std::move(img));
      },
      py::arg("tissue"), py::arg("x"), py::arg("reference") = py::none(), py::arg("rig") = nullptr,
      py::arg("activation") = py::none(), py::arg("width") = py::none(),
      py::arg("height") = py::none(), py::arg("view") = py::none(), py::arg("heatmap") = py::none(),
      py::arg("title") = py::none(), py::arg("options") = py::none(),
      "A (height, width, 4) uint8 image of the pose (headless OpenGL): `options` (a "
      "RenderOptions; default: 640 x 640, frontal), with the keywords given overriding its "
      "fields");
  m.def(
      "write_png",
      [](const std::string& path,
         const py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>& image) {
        write_png(path, to_image(image));
      },
      py::arg("path"), py::arg("image"));
  m.def(
      "read_png", [](const std::string& path) { return image_array(read_png(path)); },
      py::arg("path"));
}

// write_obj, write_pc2, read_pc2 and export_face.
void bind_exports(py::module_& m) {
  m.def(
      "write_obj",
      [](const std::string& path, const Tissue& t, std::optional<Positions> skin) {
        TriMesh mesh = t.surface(Surface::Skin);
        if (skin) {
          mesh.positions = to_positions(*skin, "skin");
          if (static_cast<int>(mesh.positions.size()) != t.n)
            throw Error("skin: " + std::to_string(mesh.positions.size()) + " rows for " +
                        std::to_string(t.n) + " skin vertices");
        }
        write_obj(path, mesh, "SABiom skin, metres", /*normals=*/true);
      },
      py::arg("path"), py::arg("tissue"), py::arg("skin") = py::none(),
      "The skin (rest, or an (n, 3) pose) as OBJ with uv and normals");
  m.def(
      "write_pc2",
      [](const std::string& path, const std::vector<Positions>& frames, double start_frame,
         double sample_rate) {
        PointCache c;
        c.start_frame = start_frame;
        c.sample_rate = sample_rate;
        for (const Positions& f : frames) c.frames.push_back(to_positions(f, "frames"));
        write_pc2(path, c);
      },
      py::arg("path"), py::arg("frames"), py::arg("start_frame") = 0.0,
      py::arg("sample_rate") = 1.0, "A point cache of (n, 3) frames (Blender's Mesh Cache)");
  m.def(
      "read_pc2",
      [](const std::string& path) {
        const PointCache c = read_pc2(path);
        py::list frames;
        for (const auto& f : c.frames) frames.append(positions_copy(f));
        return frames;
      },
      py::arg("path"));
  m.def(
      "export_face",
      [](const std::string& dir, const Tissue& t,
         const std::map<std::string, Positions>& expressions,
         const std::map<std::string, std::vector<Positions>>& frames, double fps,
         const std::map<std::string, Positions>& muscles) {
        FaceExport fe;
        const TriMesh skin = t.surface(Surface::Skin);
        fe.neutral = skin.positions;
        fe.triangles = skin.triangles;
        fe.uv = skin.uv;
        for (const auto& [name, apex] : expressions) {
          ExpressionPoses p;
          p.name = name;
          p.apex = skin_positions(t, to_nodes(t, apex, "expressions['" + name + "']"));
          p.fps = fps;
          if (auto it = frames.find(name); it != frames.end())
            for (const Positions& f : it->second)
              p.frames.push_back(skin_positions(t, to_nodes(t, f, "frames['" + name + "']")));
          fe.expressions.push_back(std::move(p));
        }
        for (const auto& [name, x] : muscles)
          fe.muscles.push_back(
              {name, skin_positions(t, to_nodes(t, x, "muscles['" + name + "']")), "muscle"});
        return write_animator_export(dir, fe);
      },
      py::arg("dir"), py::arg("tissue"), py::arg("expressions"),
      py::arg("frames") = std::map<std::string, std::vector<Positions>>{}, py::arg("fps") = 30.0,
      py::arg("muscles") = std::map<std::string, Positions>{},
      "face.glb, neutral.obj and a .pc2 per expression with frames, from (num_nodes, 3) poses");
}

// fit_photo: the photograph fit.
void bind_fit(py::module_& m) {
  m.def(
      "fit_photo",
      [](std::shared_ptr<Tissue> tissue, std::shared_ptr<Rig> rig, const std::string& photo,
         std::optional<std::string> neutral, std::vector<std::string> muscles, int max_solves,
         double eye_distance_mm) {
        std::vector<int> ks;
        for (const std::string& n : muscles)
          for (int k : rig->resolve(n, "fit_photo muscles")) ks.push_back(k);
        FitResult fit;
        {
          py::gil_scoped_release release;
          const PhotoFace face = detect_face(photo);
          FitTarget target;
          target.expression = mouth_shape(face, eye_distance_mm);
          if (neutral) target.neutral = mouth_shape(detect_face(*neutral), eye_distance_mm);
          target.free_translation = !neutral;
          if (ks.empty())
            for (int k = 0; k < static_cast<int>(rig->muscles.size()); ++k) ks.push_back(k);
          const ResponseModel model = build_response_model(tissue, *rig, ks);
          FitOptions o;
          o.muscles = ks;
          o.max_solves = max_solves;
          fit = fit_activations(tissue, *rig, model, target, o);
        }
        py::dict d;
        d["activation"] = doubles(fit.activation);
        d["muscles"] = ks;
        d["rms_ed"] = fit.rms;
        d["model_rms_ed"] = fit.model_rms;
        d["converged"] = fit.converged;
        d["stop"] = fit.stop;
        d["solves"] = fit.solves;
        d["standard_error"] = doubles(fit.standard_error);
        std::vector<Vec3> pose(fit.pose.size() / 3);
        for (std::size_t i = 0; i < pose.size(); ++i) pose[i] = fit.pose.segment<3>(3 * i);
        d["x"] = positions_copy(pose);
        return d;
      },
      py::arg("tissue"), py::arg("rig"), py::arg("photo"), py::arg("neutral") = py::none(),
      py::arg("muscles") = std::vector<std::string>{}, py::arg("max_solves") = 30,
      py::arg("eye_distance_mm") = 0.0,
      "Fits muscle activations to the mouth of a photograph (dlib's 68 points)");
}

}  // namespace

PYBIND11_MODULE(sabiom, m) {
  m.doc() = "SABiom: biomechanical facial animation (mass-spring tissue, muscles, jaw, teeth)";
  auto error = py::register_exception<Error>(m, "Error", PyExc_RuntimeError);
  py::register_exception<SimulationError>(m, "SimulationError", error.ptr());

  m.attr("__version__") = version();
  m.def("data_dir", &data_dir, "The data folder (rig, expressions) the library reads");
  // Classes before the functions that take them, so their signatures name them.
  bind_faces(m);
  bind_dynamics_options(m);
  bind_tissue_options(m);
  bind_render_options(m);
  bind_tissue(m);
  bind_rig(m);
  bind_expressions(m);
  bind_simulator(m);
  bind_playback(m);
  bind_measures(m);
  bind_render(m);
  bind_exports(m);
  bind_fit(m);
}
