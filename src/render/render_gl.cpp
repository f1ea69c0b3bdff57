// The OpenGL 3.3 core renderer of Scenes: smooth-shaded meshes (key, fill and rim lights with a
// hemisphere ambient, mild Blinn-Phong specular, two-sided for cut-aways), an optional wireframe
// (edge distances from a geometry shader), colour-mapped scalars, clip planes, cylinders, and
// see-through meshes drawn as their nearest layer only.
#include <epoxy/gl.h>

#include <array>
#include <cmath>
#include <numbers>
#include <sabiom/core/error.hpp>
#include <sabiom/core/mesh.hpp>
#include <sabiom/render/render.hpp>
#include <string>
#include <vector>

namespace sabiom {

namespace {

constexpr const char* kVertexShader = R"(
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in float a_scalar;
layout(location = 3) in vec3 a_colour;
uniform mat4 u_view;
uniform mat4 u_projection;
out VertexData {
  vec3 world;
  vec3 normal;
  vec3 view_position;
  float scalar;
  vec3 colour;
} vs_out;
invariant gl_Position;
void main() {
  vec4 p = u_view * vec4(a_position, 1.0);
  vs_out.world = a_position;
  vs_out.normal = mat3(u_view) * a_normal;
  vs_out.view_position = p.xyz;
  vs_out.scalar = a_scalar;
  vs_out.colour = a_colour;
  gl_Position = u_projection * p;
}
)";

// Distances of each fragment to the triangle's edges in pixels, for the wireframe overlay.
constexpr const char* kGeometryShader = R"(
layout(triangles) in;
layout(triangle_strip, max_vertices = 3) out;
uniform vec2 u_viewport;
in VertexData {
  vec3 world;
  vec3 normal;
  vec3 view_position;
  float scalar;
  vec3 colour;
} gs_in[];
out VertexData {
  vec3 world;
  vec3 normal;
  vec3 view_position;
  float scalar;
  vec3 colour;
} gs_out;
noperspective out vec3 g_edge;
void main() {
  vec2 p0 = u_viewport * gl_in[0].gl_Position.xy / gl_in[0].gl_Position.w;
  vec2 p1 = u_viewport * gl_in[1].gl_Position.xy / gl_in[1].gl_Position.w;
  vec2 p2 = u_viewport * gl_in[2].gl_Position.xy / gl_in[2].gl_Position.w;
  vec2 e0 = p2 - p1, e1 = p2 - p0, e2 = p1 - p0;
  float area = abs(e1.x * e2.y - e1.y * e2.x);
  vec3 h = vec3(area / max(length(e0), 1e-6), area / max(length(e1), 1e-6),
                area / max(length(e2), 1e-6));
  for (int i = 0; i < 3; ++i) {
    gs_out.world = gs_in[i].world;
    gs_out.normal = gs_in[i].normal;
    gs_out.view_position = gs_in[i].view_position;
    gs_out.scalar = gs_in[i].scalar;
    gs_out.colour = gs_in[i].colour;
    g_edge = vec3(i == 0 ? h.x : 0.0, i == 1 ? h.y : 0.0, i == 2 ? h.z : 0.0);
    gl_Position = gl_in[i].gl_Position;
    EmitVertex();
  }
  EndPrimitive();
}
)";

constexpr const char* kFragmentShader = R"(
in VertexData {
  vec3 world;
  vec3 normal;
  vec3 view_position;
  float scalar;
  vec3 colour;
} fs_in;
#ifdef WIREFRAME
noperspective in vec3 g_edge;
uniform vec3 u_wire_colour;
uniform float u_wire_width;
#endif
uniform vec3 u_colour;        // linear
uniform float u_opacity;
uniform float u_specular;
uniform float u_shininess;
uniform float u_wrap;
uniform int u_use_scalar;
uniform int u_use_vertex_colour;
uniform int u_lighting;
uniform vec2 u_scalar_range;
uniform sampler2D u_colour_map;  // sRGB texels
uniform int u_use_clip;
uniform vec4 u_clip;
out vec4 frag_colour;

vec3 to_linear(vec3 c) { return pow(c, vec3(2.2)); }

void main() {
  if (u_use_clip == 1 && dot(u_clip.xyz, fs_in.world) + u_clip.w < 0.0) discard;
  vec3 n = normalize(fs_in.normal);
  bool inside = !gl_FrontFacing;
  if (inside) n = -n;
  vec3 v = normalize(-fs_in.view_position);
  vec3 base = u_use_vertex_colour == 1 ? fs_in.colour : u_colour;
  float flat_share = 0.0;
  if (u_use_scalar == 1) {
    float t = clamp((fs_in.scalar - u_scalar_range.x) / max(u_scalar_range.y - u_scalar_range.x,
                    1e-12), 0.0, 1.0);
    base = to_linear(texture(u_colour_map, vec2(t * 255.0 / 256.0 + 0.5 / 256.0, 0.5)).rgb);
    flat_share = 0.5;
  }
  if (inside) base *= 0.45;  // the inner side of a cut surface, darker

  // Lights in view space (the camera looks down -z): warm key from the upper left, cool fill from
  // the right, rim from above and behind; hemisphere ambient (sky above, warm ground below).
  const vec3 key_dir = normalize(vec3(-0.6, 0.6, 0.6));
  const vec3 fill_dir = normalize(vec3(0.8, -0.05, 0.55));
  const vec3 rim_dir = normalize(vec3(0.2, 0.6, -0.8));
  const vec3 key_col = vec3(1.00, 0.95, 0.88) * 1.0;
  const vec3 fill_col = vec3(0.78, 0.86, 1.00) * 0.32;
  const vec3 rim_col = vec3(1.00, 1.00, 1.00) * 0.30;
  const vec3 sky = vec3(0.30, 0.32, 0.36);
  const vec3 ground = vec3(0.17, 0.13, 0.11);

  vec3 ambient = mix(ground, sky, 0.5 + 0.5 * n.y);
  float w = u_wrap;
  float dk = max((dot(n, key_dir) + w) / (1.0 + w), 0.0);
  float df = max((dot(n, fill_dir) + w) / (1.0 + w), 0.0);
  float dr = max(dot(n, rim_dir), 0.0);
  vec3 diffuse = ambient + key_col * dk + fill_col * df + rim_col * dr * 0.6;
  // Blinn-Phong specular with a Schlick-like rise at grazing angles.
  float fresnel = 0.6 + 0.4 * pow(1.0 - max(dot(n, v), 0.0), 5.0);
  vec3 hk = normalize(key_dir + v), hf = normalize(fill_dir + v);
  float sk = pow(max(dot(n, hk), 0.0), u_shininess) * step(0.0, dot(n, key_dir));
  float sf = pow(max(dot(n, hf), 0.0), u_shininess) * step(0.0, dot(n, fill_dir));
  vec3 specular = u_specular * fresnel * (key_col * sk + fill_col * sf);
  if (u_use_scalar == 1) specular *= 0.3;  // highlights would read as values
  // Rim light at the silhouette (view-dependent), soft.
  float rim = pow(1.0 - max(dot(n, v), 0.0), 3.0) * max(dr, 0.25);
  vec3 colour = base * diffuse + specular + rim_col * rim * 0.25 * base;
  colour = mix(colour, base, flat_share);
  if (u_lighting == 0) colour = base;
#ifdef WIREFRAME
  float d = min(g_edge.x, min(g_edge.y, g_edge.z));
  float line = 1.0 - smoothstep(u_wire_width - 0.5, u_wire_width + 0.5, d);
  colour = mix(colour, u_wire_colour, line * 0.85);
#endif
  colour = pow(clamp(colour, 0.0, 1.0), vec3(1.0 / 2.2));
  frag_colour = vec4(colour, u_opacity);
}
)";

// Floats per vertex: position, normal, scalar, linear colour.
constexpr int kStride = 10;

// The info log of a shader or program (`get_iv`, `get_log`: its glGet*iv and glGet*InfoLog).
template <class GetIv, class GetLog>
std::string info_log(GLuint id, GetIv get_iv, GetLog get_log) {
  GLint len = 0;
  get_iv(id, GL_INFO_LOG_LENGTH, &len);
  std::string log(static_cast<std::size_t>(std::max(len, 1)), '\0');
  get_log(id, len, nullptr, log.data());
  return log;
}

GLuint compile(GLenum type, const std::string& source, const char* what) {
  const GLuint s = glCreateShader(type);
  const char* src = source.c_str();
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    const std::string log = info_log(s, glGetShaderiv, glGetShaderInfoLog);
    glDeleteShader(s);
    throw Error(std::string("renderer: the ") + what + " shader does not compile: " + log);
  }
  return s;
}

struct Program {
  GLuint id = 0;
  GLint view = -1, projection = -1, viewport = -1, colour = -1, opacity = -1, specular = -1,
        shininess = -1, wrap = -1, use_scalar = -1, scalar_range = -1, colour_map = -1,
        use_clip = -1, clip = -1, wire_colour = -1, wire_width = -1, use_vertex_colour = -1,
        lighting = -1;

  void build(bool wireframe) {
    const std::string header =
        std::string("#version 330 core\n") + (wireframe ? "#define WIREFRAME 1\n" : "");
    const GLuint vs = compile(GL_VERTEX_SHADER, header + kVertexShader, "vertex");
    const GLuint fs = compile(GL_FRAGMENT_SHADER, header + kFragmentShader, "fragment");
    const GLuint gs =
        wireframe ? compile(GL_GEOMETRY_SHADER, header + kGeometryShader, "geometry") : 0;
    id = glCreateProgram();
    glAttachShader(id, vs);
    glAttachShader(id, fs);
    if (gs) glAttachShader(id, gs);
    glLinkProgram(id);
    glDeleteShader(vs);
    glDeleteShader(fs);
    if (gs) glDeleteShader(gs);
    GLint ok = 0;
    glGetProgramiv(id, GL_LINK_STATUS, &ok);
    if (!ok) {
      const std::string log = info_log(id, glGetProgramiv, glGetProgramInfoLog);
      glDeleteProgram(id);
      id = 0;
      throw Error("renderer: the shader program does not link: " + log);
    }
    auto loc = [&](const char* name) { return glGetUniformLocation(id, name); };
    view = loc("u_view");
    projection = loc("u_projection");
    viewport = loc("u_viewport");
    colour = loc("u_colour");
    opacity = loc("u_opacity");
    specular = loc("u_specular");
    shininess = loc("u_shininess");
    wrap = loc("u_wrap");
    use_scalar = loc("u_use_scalar");
    scalar_range = loc("u_scalar_range");
    colour_map = loc("u_colour_map");
    use_clip = loc("u_use_clip");
    clip = loc("u_clip");
    wire_colour = loc("u_wire_colour");
    wire_width = loc("u_wire_width");
    use_vertex_colour = loc("u_use_vertex_colour");
    lighting = loc("u_lighting");
  }
};

float srgb_to_linear(std::uint8_t c) { return std::pow(c / 255.0f, 2.2f); }

// Vertices of a capped cylinder: a ring of `segments` quads plus two fans.
void cylinder_mesh(const SceneCylinder& c, int segments, std::vector<float>& v,
                   std::vector<unsigned>& idx) {
  Vec3 axis = c.b - c.a;
  const double len = axis.norm();
  if (len < 1e-12) return;
  axis /= len;
  const Vec3 u = axis.unitOrthogonal(), w = axis.cross(u);
  auto push = [&](const Vec3& p, const Vec3& n) {
    v.insert(v.end(),
             {static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()),
              static_cast<float>(n.x()), static_cast<float>(n.y()), static_cast<float>(n.z()), 0.0f,
              0.0f, 0.0f, 0.0f});
    return static_cast<unsigned>(v.size() / kStride - 1);
  };
  std::vector<Vec3> dirs(segments);
  for (int k = 0; k < segments; ++k) {
    const double t = 2 * std::numbers::pi * k / segments;
    dirs[k] = std::cos(t) * u + std::sin(t) * w;
  }
  const unsigned side0 = static_cast<unsigned>(v.size() / kStride);
  for (int k = 0; k < segments; ++k) {
    push(c.a + c.radius_m * dirs[k], dirs[k]);
    push(c.b + c.radius_m * dirs[k], dirs[k]);
  }
  for (int k = 0; k < segments; ++k) {
    const unsigned a0 = side0 + 2 * k, b0 = a0 + 1;
    const unsigned a1 = side0 + 2 * ((k + 1) % segments), b1 = a1 + 1;
    idx.insert(idx.end(), {a0, a1, b1, a0, b1, b0});
  }
  for (int end = 0; end < 2; ++end) {
    const Vec3 centre = end == 0 ? c.a : c.b;
    const Vec3 n = end == 0 ? Vec3(-axis) : axis;
    const unsigned mid = push(centre, n);
    const unsigned first = static_cast<unsigned>(v.size() / kStride);
    for (int k = 0; k < segments; ++k) push(centre + c.radius_m * dirs[k], n);
    for (int k = 0; k < segments; ++k) {
      const unsigned p0 = first + k, p1 = first + (k + 1) % segments;
      if (end == 0) {
        idx.insert(idx.end(), {mid, p1, p0});
      } else {
        idx.insert(idx.end(), {mid, p0, p1});
      }
    }
  }
}

}  // namespace

struct Renderer::Impl {
  Program solid, wire;
  // The per-frame uniforms.
  struct Frame {
    Eigen::Matrix4f view = Eigen::Matrix4f::Identity(), projection = Eigen::Matrix4f::Identity();
    float width = 1, height = 1;
    bool lighting = true;
  } frame;
  GLuint vao = 0, vbo = 0, ebo = 0, colour_map_tex = 0;
  int colour_map_loaded = -1;
  std::vector<float> vertices;
  std::vector<unsigned> indices;

  void set_frame(const Program& p) const {
    glUseProgram(p.id);
    // Column-major, as Eigen stores them.
    glUniformMatrix4fv(p.view, 1, GL_FALSE, frame.view.data());
    glUniformMatrix4fv(p.projection, 1, GL_FALSE, frame.projection.data());
    glUniform1i(p.colour_map, 0);
    glUniform1i(p.lighting, frame.lighting ? 1 : 0);
    if (p.viewport >= 0) glUniform2f(p.viewport, 0.5f * frame.width, 0.5f * frame.height);
  }

  void upload_colour_map(ColourMap map) {
    if (colour_map_loaded == static_cast<int>(map)) return;
    std::vector<std::uint8_t> texels(256 * 4);
    for (int i = 0; i < 256; ++i) {
      const Rgba c = colour_map(map, i / 255.0);
      texels[4 * i] = c.r;
      texels[4 * i + 1] = c.g;
      texels[4 * i + 2] = c.b;
      texels[4 * i + 3] = 255;
    }
    glBindTexture(GL_TEXTURE_2D, colour_map_tex);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, 256, 1, 0, GL_RGBA, GL_UNSIGNED_BYTE, texels.data());
    colour_map_loaded = static_cast<int>(map);
  }

  // Uploads the current `vertices` / `indices` and draws them with `p`.
  void draw_arrays(const Program& p) {
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(float)),
                 vertices.data(), GL_STREAM_DRAW);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ebo);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER,
                 static_cast<GLsizeiptr>(indices.size() * sizeof(unsigned)), indices.data(),
                 GL_STREAM_DRAW);
    glUseProgram(p.id);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(indices.size()), GL_UNSIGNED_INT, nullptr);
  }

  void set_material(const Program& p, Rgba colour, float opacity, float specular, float shininess,
                    float wrap, bool scalars, const std::optional<Eigen::Vector4d>& clip) {
    glUseProgram(p.id);
    glUniform3f(p.colour, srgb_to_linear(colour.r), srgb_to_linear(colour.g),
                srgb_to_linear(colour.b));
    glUniform1f(p.opacity, opacity);
    glUniform1f(p.specular, specular);
    glUniform1f(p.shininess, shininess);
    glUniform1f(p.wrap, wrap);
    glUniform1i(p.use_scalar, scalars ? 1 : 0);
    glUniform1i(p.use_clip, clip ? 1 : 0);
    if (clip) {
      glUniform4f(p.clip, static_cast<float>((*clip)[0]), static_cast<float>((*clip)[1]),
                  static_cast<float>((*clip)[2]), static_cast<float>((*clip)[3]));
    }
  }

  void load_mesh(const SceneMesh& m) {
    const int nv = static_cast<int>(m.positions.size());
    const std::vector<Vec3> computed = m.normals.size() == m.positions.size()
                                           ? std::vector<Vec3>{}
                                           : vertex_normals(m.positions, m.triangles);
    const std::vector<Vec3>& normals = computed.empty() ? m.normals : computed;
    const bool scalars = m.scalars.size() == m.positions.size();
    const bool colours = m.colours.size() == m.positions.size();
    vertices.resize(static_cast<std::size_t>(nv) * kStride);
    for (int i = 0; i < nv; ++i) {
      float* v = &vertices[static_cast<std::size_t>(i) * kStride];
      for (int k = 0; k < 3; ++k) {
        v[k] = static_cast<float>(m.positions[i][k]);
        v[3 + k] = static_cast<float>(normals[i][k]);
      }
      v[6] = scalars ? m.scalars[i] : 0.0f;
      v[7] = colours ? srgb_to_linear(m.colours[i].r) : 0.0f;
      v[8] = colours ? srgb_to_linear(m.colours[i].g) : 0.0f;
      v[9] = colours ? srgb_to_linear(m.colours[i].b) : 0.0f;
    }
    indices.clear();
    indices.reserve(m.triangles.size() * 3);
    for (const Tri& t : m.triangles) {
      if (t[0] < 0 || t[1] < 0 || t[2] < 0 || t[0] >= nv || t[1] >= nv || t[2] >= nv) continue;
      indices.insert(indices.end(), {static_cast<unsigned>(t[0]), static_cast<unsigned>(t[1]),
                                     static_cast<unsigned>(t[2])});
    }
  }

  void draw_mesh(const SceneMesh& m, const Scene& scene) {
    if (m.positions.empty() || m.triangles.empty()) return;
    if (m.wireframe && wire.id == 0) {
      wire.build(true);
      set_frame(wire);
    }
    const Program& p = m.wireframe ? wire : solid;
    const bool scalars = m.scalars.size() == m.positions.size();
    set_material(p, m.colour, m.opacity, m.specular, m.shininess, m.wrap, scalars, m.clip_plane);
    glUniform1i(p.use_vertex_colour, m.colours.size() == m.positions.size() ? 1 : 0);
    if (scalars) {
      glUniform2f(p.scalar_range, static_cast<float>(scene.scalar_min),
                  static_cast<float>(scene.scalar_max));
    }
    if (m.wireframe) {
      glUniform3f(p.wire_colour, srgb_to_linear(m.wire_colour.r), srgb_to_linear(m.wire_colour.g),
                  srgb_to_linear(m.wire_colour.b));
      glUniform1f(p.wire_width, m.wire_width_px);
    }
    load_mesh(m);
    draw_arrays(p);
  }
};

Renderer::Renderer() : impl_(std::make_unique<Impl>()) {
  if (epoxy_gl_version() < 33)
    throw Error("renderer: OpenGL 3.3 core is needed, the current context has " +
                std::to_string(epoxy_gl_version() / 10) + "." +
                std::to_string(epoxy_gl_version() % 10));
  Impl& m = *impl_;
  m.solid.build(false);  // the wireframe program is built on first use
  glGenVertexArrays(1, &m.vao);
  glBindVertexArray(m.vao);
  glGenBuffers(1, &m.vbo);
  glGenBuffers(1, &m.ebo);
  glBindBuffer(GL_ARRAY_BUFFER, m.vbo);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, m.ebo);
  const GLsizei stride = kStride * sizeof(float);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, stride, nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, stride,
                        reinterpret_cast<void*>(3 * sizeof(float)));
  glEnableVertexAttribArray(2);
  glVertexAttribPointer(2, 1, GL_FLOAT, GL_FALSE, stride,
                        reinterpret_cast<void*>(6 * sizeof(float)));
  glEnableVertexAttribArray(3);
  glVertexAttribPointer(3, 3, GL_FLOAT, GL_FALSE, stride,
                        reinterpret_cast<void*>(7 * sizeof(float)));
  glBindVertexArray(0);
  glGenTextures(1, &m.colour_map_tex);
  glBindTexture(GL_TEXTURE_2D, m.colour_map_tex);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

Renderer::~Renderer() {
  Impl& m = *impl_;
  if (m.solid.id) glDeleteProgram(m.solid.id);
  if (m.wire.id) glDeleteProgram(m.wire.id);
  if (m.vbo) glDeleteBuffers(1, &m.vbo);
  if (m.ebo) glDeleteBuffers(1, &m.ebo);
  if (m.vao) glDeleteVertexArrays(1, &m.vao);
  if (m.colour_map_tex) glDeleteTextures(1, &m.colour_map_tex);
}

void Renderer::draw(const Scene& scene, const Camera& camera, int width, int height) {
  Impl& m = *impl_;
  glViewport(0, 0, width, height);
  glClearColor(scene.background.r / 255.0f, scene.background.g / 255.0f,
               scene.background.b / 255.0f, scene.background.a / 255.0f);
  glClearDepth(1.0);
  glDepthMask(GL_TRUE);
  glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glDisable(GL_CULL_FACE);
  glDisable(GL_BLEND);
  glEnable(GL_MULTISAMPLE);

  const Eigen::Matrix4f view = camera.view_matrix().cast<float>();
  const Eigen::Matrix4f proj =
      camera.projection_matrix(static_cast<double>(width) / std::max(height, 1)).cast<float>();
  glActiveTexture(GL_TEXTURE0);
  m.upload_colour_map(scene.colour_map);
  glBindTexture(GL_TEXTURE_2D, m.colour_map_tex);
  m.frame = {view, proj, static_cast<float>(width), static_cast<float>(height), scene.lighting};
  m.set_frame(m.solid);
  if (m.wire.id != 0) m.set_frame(m.wire);
  glBindVertexArray(m.vao);

  // Opaque meshes, then the cylinders.
  for (const SceneMesh& mesh : scene.meshes)
    if (mesh.opacity >= 1.0f) m.draw_mesh(mesh, scene);
  for (const SceneCylinder& c : scene.cylinders) {
    m.vertices.clear();
    m.indices.clear();
    cylinder_mesh(c, 20, m.vertices, m.indices);
    if (m.indices.empty()) continue;
    m.set_material(m.solid, c.colour, 1.0f, 0.35f, 40.0f, 0.1f, false, c.clip_plane);
    glUniform1i(m.solid.use_vertex_colour, 0);
    m.draw_arrays(m.solid);
  }
  // See-through meshes: a depth pre-pass keeps only their nearest layer, then it is blended.
  for (const SceneMesh& mesh : scene.meshes) {
    if (mesh.opacity >= 1.0f) continue;
    glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_FALSE);
    m.draw_mesh(mesh, scene);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDepthMask(GL_FALSE);
    glDepthFunc(GL_LEQUAL);
    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    m.draw_mesh(mesh, scene);
    glDisable(GL_BLEND);
    glDepthFunc(GL_LESS);
    glDepthMask(GL_TRUE);
  }
  glBindVertexArray(0);
  glUseProgram(0);
}

}  // namespace sabiom
