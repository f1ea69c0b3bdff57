// OpenGL pieces of the viewer (on a GLFW window's context, loaded with libepoxy): the face view's
// framebuffers, the spring lines, and the record of OpenGL errors (a KHR_debug callback where the
// context has it, and glGetError once a frame).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <sabiom/render/gl_targets.hpp>
#include <sabiom/render/image.hpp>
#include <sabiom/render/render.hpp>
#include <string>
#include <vector>

namespace sabiom::cli {

// The face view's render targets, copied into the window.
class ViewTargets : public GlTargets {
 public:
  using GlTargets::GlTargets;
  // Binds the drawing framebuffer of a width x height view (at least 1 x 1).
  void bind(int width, int height) { GlTargets::bind(std::max(width, 1), std::max(height, 1)); }
  // Resolves the samples into the single-sampled framebuffer and copies it into the default
  // framebuffer at (x, y) (lower left corner, GL window coordinates).
  // `resolve` false: the last resolved picture is copied again.
  void resolve_and_blit(int x, int y, bool resolve = true);
};

// Line segments with per-vertex colours (sRGB), depth-tested, drawn slightly in front of the
// surfaces they lie on.
class LineRenderer {
 public:
  LineRenderer();
  ~LineRenderer();
  LineRenderer(const LineRenderer&) = delete;
  LineRenderer& operator=(const LineRenderer&) = delete;
  // `points` holds 2 per segment; `colours` one per point.
  void draw(const std::vector<Vec3>& points, const std::vector<Rgba>& colours, const Camera& camera,
            int width, int height);

 private:
  unsigned program_ = 0, vao_ = 0, vbo_ = 0;
  int mvp_ = -1;
  std::vector<float> buffer_;
};

// OpenGL errors seen on the current context.
class GlErrorLog {
 public:
  // Installs the KHR_debug callback when the context has it (debug() tells).
  void install();
  // glGetError until it returns GL_NO_ERROR, each recorded with `where`.
  void check(const char* where);
  [[nodiscard]] bool debug() const { return debug_; }
  [[nodiscard]] int count() const { return count_; }
  [[nodiscard]] const std::vector<std::string>& messages() const { return messages_; }
  void add(const std::string& message);

 private:
  bool debug_ = false;
  int count_ = 0;
  std::vector<std::string> messages_;  // the first few
};

// The whole default framebuffer (the back buffer, before the swap), top row first.
[[nodiscard]] Image read_window(int width, int height);

}  // namespace sabiom::cli
