// The offscreen render targets of an OpenGL 3.3 context, shared by the headless renderer and the
// viewer.
#pragma once

#include <sabiom/render/image.hpp>

namespace sabiom {

// A colour (RGBA8) and depth (24-bit) framebuffer, multisampled when samples > 1, and the
// single-sampled one it resolves into. Every member, the destructor included, needs the context
// it was made in to be current.
class GlTargets {
 public:
  // `samples` is clamped to the context's GL_MAX_SAMPLES; 1 means none.
  explicit GlTargets(int samples);
  ~GlTargets();
  GlTargets(const GlTargets&) = delete;
  GlTargets& operator=(const GlTargets&) = delete;

  // Binds the drawing framebuffer of a width x height picture, made or remade at that size.
  // Throws sabiom::Error for a size beyond GL_MAX_RENDERBUFFER_SIZE or an incomplete framebuffer.
  void bind(int width, int height);
  // Resolves the samples into the single-sampled framebuffer (when multisampled) and binds that
  // one for reading.
  void resolve() const;
  // The single-sampled picture, top row first (after resolve).
  [[nodiscard]] Image read() const;
  // Deletes the framebuffers (bind makes them again).
  void free();

  [[nodiscard]] int samples() const { return samples_; }
  [[nodiscard]] int width() const { return width_; }
  [[nodiscard]] int height() const { return height_; }
  // The single-sampled framebuffer's name.
  [[nodiscard]] unsigned resolved_framebuffer() const { return fbo_; }

 private:
  int samples_ = 0, width_ = 0, height_ = 0;
  unsigned fbo_ms_ = 0, colour_ms_ = 0, depth_ms_ = 0;  // multisampled target
  unsigned fbo_ = 0, colour_ = 0, depth_ = 0;           // resolved, or drawn into directly
};

}  // namespace sabiom
