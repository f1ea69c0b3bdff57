// The offscreen render targets (gl_targets.hpp).
#include <epoxy/gl.h>

#include <algorithm>
#include <cstdio>
#include <sabiom/core/error.hpp>
#include <sabiom/render/gl_targets.hpp>
#include <string>

namespace sabiom {

namespace {

// A framebuffer with colour and depth renderbuffers of `samples` samples (0: single-sampled).
void make_target(GLuint& fbo, GLuint& colour, GLuint& depth, int samples, int width, int height) {
  glGenFramebuffers(1, &fbo);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo);
  glGenRenderbuffers(1, &colour);
  glBindRenderbuffer(GL_RENDERBUFFER, colour);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour);
  glGenRenderbuffers(1, &depth);
  glBindRenderbuffer(GL_RENDERBUFFER, depth);
  glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24, width, height);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth);
  glBindRenderbuffer(GL_RENDERBUFFER, 0);
  const GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (status != GL_FRAMEBUFFER_COMPLETE) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "offscreen framebuffer incomplete (status 0x%04x)", status);
    throw Error(buf);
  }
}

}  // namespace

GlTargets::GlTargets(int samples) {
  GLint max_samples = 0;
  glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
  samples_ = std::clamp(samples, 0, static_cast<int>(max_samples));
  if (samples_ == 1) samples_ = 0;
}

GlTargets::~GlTargets() { free(); }

void GlTargets::free() {
  if (fbo_ms_) glDeleteFramebuffers(1, &fbo_ms_);
  if (fbo_) glDeleteFramebuffers(1, &fbo_);
  for (GLuint rb : {colour_ms_, depth_ms_, colour_, depth_})
    if (rb) glDeleteRenderbuffers(1, &rb);
  fbo_ms_ = colour_ms_ = depth_ms_ = fbo_ = colour_ = depth_ = 0;
  width_ = height_ = 0;
}

void GlTargets::bind(int width, int height) {
  if (width != width_ || height != height_) {
    free();
    GLint max_size = 0;
    glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
    if (width > max_size || height > max_size)
      throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                  " exceeds the OpenGL limit of " + std::to_string(max_size) + " pixels a side");
    if (samples_ > 1) make_target(fbo_ms_, colour_ms_, depth_ms_, samples_, width, height);
    make_target(fbo_, colour_, depth_, 0, width, height);
    width_ = width;
    height_ = height;
  }
  glBindFramebuffer(GL_FRAMEBUFFER, samples_ > 1 ? fbo_ms_ : fbo_);
}

void GlTargets::resolve() const {
  if (samples_ > 1) {
    glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_ms_);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, fbo_);
    glBlitFramebuffer(0, 0, width_, height_, 0, 0, width_, height_, GL_COLOR_BUFFER_BIT,
                      GL_NEAREST);
  }
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
}

Image GlTargets::read() const {
  Image img(width_, height_);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, img.bytes());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  img.flip_vertically();
  return img;
}

}  // namespace sabiom
