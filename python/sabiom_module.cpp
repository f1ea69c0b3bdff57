// The Python module `sabiom` (pybind11): faces, tissue, rig, expressions, the simulator, the
// measures, renders, exports and the photograph fit (docs/PYTHON.md).
//
// Arrays: positions are float64 (N, 3) numpy arrays and images uint8 (H, W, 4); those that live
// in a C++ object (Tissue.rest, State.x, State.v, Face.positions, rendered images) are views
// into it without a copy, keeping the object alive. Errors: sabiom::Error is sabiom.Error (a
// RuntimeError) and SimulationError is sabiom.SimulationError (a subclass), with the library's
// message. The long calls (tissue, step, static solves, renders, the fit) release the GIL.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <algorithm>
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

DynamicsOptions dynamics(const std::string& integrator, double time_step_s, double tolerance_n,
                         int max_iterations, int threads) {
  DynamicsOptions o;
  o.integrator = parse_integrator(integrator);
  o.time_step_s = time_step_s;
  o.newton_tolerance_n = tolerance_n;
  o.newton_max_iterations = max_iterations;
  o.threads = threads;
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
      [](std::shared_ptr<Face> face, int level) {
        TissueOptions o;
        o.subdivision_level = level;
        py::gil_scoped_release release;
        return std::make_shared<Tissue>(build_tissue(*face, o));
      },
      py::arg("face"), py::arg("level") = 1, "The tissue over a face, subdivided `level` times");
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

  py::class_<PySimulator>(m, "Simulator", "The physics of a tissue and rig")
      .def(py::init([](std::shared_ptr<Tissue> tissue, std::shared_ptr<Rig> rig,
                       const std::string& integrator, double time_step_s, double tolerance_n,
                       int max_iterations, int threads) {
             return std::make_unique<PySimulator>(
                 tissue, *rig,
                 dynamics(integrator, time_step_s, tolerance_n, max_iterations, threads));
           }),
           py::arg("tissue"), py::arg("rig"), py::arg("integrator") = "backward-euler",
           py::arg("time_step_s") = 1.0 / 60.0, py::arg("tolerance_n") = 1e-5,
           py::arg("max_iterations") = 100, py::arg("threads") = 1)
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
         std::shared_ptr<Rig> rig, std::optional<std::vector<double>> activation, int width,
         int height, const std::string& view, bool heatmap, const std::string& title) {
        const Eigen::VectorXd xv = to_nodes(t, x, "x");
        std::optional<Eigen::VectorXd> ref;
        if (reference) ref = to_nodes(t, *reference, "reference");
        RenderOptions o;
        o.width = width;
        o.height = height;
        o.view = parse_view(view);
        o.heatmap = heatmap;
        o.title = title;
        Image img;
        {
          py::gil_scoped_release release;
          img = render_view(t, xv, ref ? &*ref : nullptr, rig.get(),
                            activation ? &*activation : nullptr, o);
        }
        return image_array(std::move(img));
      },
      py::arg("tissue"), py::arg("x"), py::arg("reference") = py::none(), py::arg("rig") = nullptr,
      py::arg("activation") = py::none(), py::arg("width") = 640, py::arg("height") = 640,
      py::arg("view") = "frontal", py::arg("heatmap") = false, py::arg("title") = "",
      "A (height, width, 4) uint8 image of the pose (headless OpenGL)");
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
  bind_tissue(m);
  bind_rig(m);
  bind_expressions(m);
  bind_simulator(m);
  bind_measures(m);
  bind_render(m);
  bind_exports(m);
  bind_fit(m);
}
