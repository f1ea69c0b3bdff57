// OpenGL pieces of the viewer (view_gl.hpp).
#include "view_gl.hpp"

#include <epoxy/gl.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sabiom/core/error.hpp>
#include <string>

namespace sabiom::cli {

// ---------------------------------------------------------------------------------------------
// Framebuffers

void ViewTargets::resolve_and_blit(int x, int y, bool resolve) {
  if (resolve) GlTargets::resolve();
  glBindFramebuffer(GL_READ_FRAMEBUFFER, resolved_framebuffer());
  glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
  glBlitFramebuffer(0, 0, width(), height(), x, y, x + width(), y + height(), GL_COLOR_BUFFER_BIT,
                    GL_NEAREST);
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
}

Image read_window(int width, int height) {
  Image img(width, height);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, img.bytes());
  img.flip_vertically();
  for (Rgba& p : img.pixels()) p.a = 255;  // the window is opaque
  return img;
}

// ---------------------------------------------------------------------------------------------
// Lines

namespace {

constexpr const char* kLineVertex = R"(#version 330 core
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_colour;
uniform mat4 u_mvp;
out vec3 v_colour;
void main() {
  gl_Position = u_mvp * vec4(a_position, 1.0);
  gl_Position.z -= 4e-4 * gl_Position.w;  // in front of the surface the line lies on
  v_colour = a_colour;
}
)";

constexpr const char* kLineFragment = R"(#version 330 core
in vec3 v_colour;
out vec4 frag_colour;
void main() { frag_colour = vec4(v_colour, 1.0); }
)";

GLuint compile(GLenum type, const char* src) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {0};
    glGetShaderInfoLog(s, sizeof log, nullptr, log);
    glDeleteShader(s);
    throw Error(std::string("view: the line shader does not compile: ") + log);
  }
  return s;
}

}  // namespace

LineRenderer::LineRenderer() {
  const GLuint vs = compile(GL_VERTEX_SHADER, kLineVertex);
  const GLuint fs = compile(GL_FRAGMENT_SHADER, kLineFragment);
  program_ = glCreateProgram();
  glAttachShader(program_, vs);
  glAttachShader(program_, fs);
  glLinkProgram(program_);
  glDeleteShader(vs);
  glDeleteShader(fs);
  GLint ok = 0;
  glGetProgramiv(program_, GL_LINK_STATUS, &ok);
  if (!ok) throw Error("view: the line shader does not link");
  mvp_ = glGetUniformLocation(program_, "u_mvp");
  glGenVertexArrays(1, &vao_);
  glGenBuffers(1, &vbo_);
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 6 * sizeof(float),
                        reinterpret_cast<void*>(3 * sizeof(float)));
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
}

LineRenderer::~LineRenderer() {
  if (vbo_) glDeleteBuffers(1, &vbo_);
  if (vao_) glDeleteVertexArrays(1, &vao_);
  if (program_) glDeleteProgram(program_);
}

void LineRenderer::draw(const std::vector<Vec3>& points, const std::vector<Rgba>& colours,
                        const Camera& camera, int width, int height) {
  if (points.empty()) return;
  buffer_.resize(points.size() * 6);
  for (std::size_t i = 0; i < points.size(); ++i) {
    float* v = &buffer_[6 * i];
    const Rgba c = i < colours.size() ? colours[i] : Rgba{60, 60, 60, 255};
    v[0] = static_cast<float>(points[i].x());
    v[1] = static_cast<float>(points[i].y());
    v[2] = static_cast<float>(points[i].z());
    v[3] = c.r / 255.0f;
    v[4] = c.g / 255.0f;
    v[5] = c.b / 255.0f;
  }
  const Eigen::Matrix4f mvp =
      (camera.projection_matrix(static_cast<double>(width) / std::max(height, 1)) *
       camera.view_matrix())
          .cast<float>();
  glUseProgram(program_);
  glUniformMatrix4fv(mvp_, 1, GL_FALSE, mvp.data());
  glBindVertexArray(vao_);
  glBindBuffer(GL_ARRAY_BUFFER, vbo_);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(buffer_.size() * sizeof(float)),
               buffer_.data(), GL_STREAM_DRAW);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LEQUAL);
  glDrawArrays(GL_LINES, 0, static_cast<GLsizei>(points.size()));
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glUseProgram(0);
  glDepthFunc(GL_LESS);
}

// ---------------------------------------------------------------------------------------------
// Errors

namespace {

void GLAPIENTRY debug_callback(GLenum source, GLenum type, GLuint id, GLenum severity,
                               GLsizei length, const GLchar* message, const void* user) {
  (void)source;
  (void)length;
  if (type != GL_DEBUG_TYPE_ERROR && severity != GL_DEBUG_SEVERITY_HIGH) return;
  auto* log = static_cast<GlErrorLog*>(const_cast<void*>(user));
  char head[64];
  std::snprintf(head, sizeof head, "OpenGL debug message %u: ", id);
  log->add(head + std::string(message ? message : "?"));
}

}  // namespace

void GlErrorLog::install() {
  if (epoxy_gl_version() < 43 && !epoxy_has_gl_extension("GL_KHR_debug")) return;
  GLint flags = 0;
  glGetIntegerv(GL_CONTEXT_FLAGS, &flags);
  glEnable(GL_DEBUG_OUTPUT);
  glEnable(GL_DEBUG_OUTPUT_SYNCHRONOUS);
  glDebugMessageCallback(debug_callback, this);
  glDebugMessageControl(GL_DONT_CARE, GL_DONT_CARE, GL_DONT_CARE, 0, nullptr, GL_TRUE);
  debug_ = (flags & GL_CONTEXT_FLAG_DEBUG_BIT) != 0 || glIsEnabled(GL_DEBUG_OUTPUT);
  check("installing the debug callback");
}

void GlErrorLog::add(const std::string& message) {
  ++count_;
  if (messages_.size() < 10) messages_.push_back(message);
}

void GlErrorLog::check(const char* where) {
  for (int guard = 0; guard < 32; ++guard) {
    const GLenum e = glGetError();
    if (e == GL_NO_ERROR) return;
    char buf[128];
    std::snprintf(buf, sizeof buf, "glGetError 0x%04x %s", e, where);
    add(buf);
  }
}

}  // namespace sabiom::cli
