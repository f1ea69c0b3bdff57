// The headless OpenGL context (EGL on Mesa's surfaceless platform) and the offscreen framebuffer.
#include <dlfcn.h>
#include <epoxy/egl.h>
#include <epoxy/gl.h>

#include <algorithm>
#include <cstdio>
#include <memory>
#include <mutex>
#include <sabiom/core/error.hpp>
#include <sabiom/render/gl_targets.hpp>
#include <sabiom/render/render.hpp>
#include <string>

namespace sabiom {

namespace {

std::string egl_error_name(EGLint e) {
  switch (e) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    default: {
      char buf[32];
      std::snprintf(buf, sizeof buf, "EGL error 0x%04x", static_cast<unsigned>(e));
      return buf;
    }
  }
}

constexpr const char* kInstallHint =
    " (headless rendering needs EGL and Mesa: apt-get install libegl1 libegl-mesa0 "
    "libgl1-mesa-dri)";

[[noreturn]] void egl_fail(const std::string& what) {
  throw Error("cannot create a headless OpenGL context: " + what + kInstallHint);
}

}  // namespace

struct OffscreenRenderer::Impl {
  EGLDisplay display = EGL_NO_DISPLAY;
  EGLContext context = EGL_NO_CONTEXT;
  int samples = 0;
  std::unique_ptr<GlTargets> targets;  // made with the context
  std::unique_ptr<Renderer> renderer;
  std::string device;

  void make_current() const {
    if (eglGetCurrentContext() == context) return;
    if (!eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context))
      throw Error("cannot make the headless OpenGL context current: " +
                  egl_error_name(eglGetError()));
  }
  // Deletes the GL objects (with their context current: they belong to it), the context and
  // the display's connection; for the destructor and a constructor that failed part-way.
  void release() {
    if (context != EGL_NO_CONTEXT) {
      if (eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, context)) {
        renderer.reset();
        targets.reset();
      }
      eglMakeCurrent(display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
      eglDestroyContext(display, context);
    }
    eglTerminate(display);
    eglReleaseThread();
  }
};

OffscreenRenderer::OffscreenRenderer(int samples) : impl_(std::make_unique<Impl>()) {
  // libepoxy aborts when it cannot load libEGL; check first so that the user gets an Error.
  if (dlopen("libEGL.so.1", RTLD_NOW | RTLD_GLOBAL) == nullptr) egl_fail("libEGL.so.1 not found");
  Impl& m = *impl_;
  if (epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_EXT_platform_base") &&
      epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) {
    m.display =
        eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  }
  if (m.display == EGL_NO_DISPLAY)
    egl_fail("no EGL display on the surfaceless platform (EGL_MESA_platform_surfaceless)");
  EGLint major = 0, minor = 0;
  if (!eglInitialize(m.display, &major, &minor)) {
    const std::string e = egl_error_name(eglGetError());
    m.display = EGL_NO_DISPLAY;
    egl_fail("eglInitialize failed: " + e);
  }
  try {
    if (!eglBindAPI(EGL_OPENGL_API)) egl_fail("the EGL display has no desktop OpenGL");
    EGLConfig config = nullptr;
    const EGLint config_attribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(m.display, config_attribs, &config, 1, &n) || n < 1) {
      if (!epoxy_has_egl_extension(m.display, "EGL_KHR_no_config_context"))
        egl_fail("no EGL config for desktop OpenGL");
      config = EGL_NO_CONFIG_KHR;
    }
    const EGLint context_attribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                      3,
                                      EGL_CONTEXT_MINOR_VERSION,
                                      3,
                                      EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                      EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                      EGL_NONE};
    m.context = eglCreateContext(m.display, config, EGL_NO_CONTEXT, context_attribs);
    if (m.context == EGL_NO_CONTEXT)
      egl_fail("no OpenGL 3.3 core context: " + egl_error_name(eglGetError()));
    m.make_current();
    if (epoxy_gl_version() < 33)
      egl_fail("OpenGL " + std::to_string(epoxy_gl_version() / 10) + "." +
               std::to_string(epoxy_gl_version() % 10) + " is older than 3.3");
    m.targets = std::make_unique<GlTargets>(samples);
    m.samples = m.targets->samples();
    const auto* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    const auto* version = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    m.device = std::string(renderer ? renderer : "?") + ", OpenGL " + (version ? version : "?");
    m.renderer = std::make_unique<Renderer>();
  } catch (...) {
    m.release();
    throw;
  }
}

OffscreenRenderer::~OffscreenRenderer() { impl_->release(); }

Image OffscreenRenderer::render(const Scene& scene, const Camera& camera, int width, int height) {
  if (width < 1 || height < 1)
    throw Error("image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is invalid (at least 1x1)");
  Impl& m = *impl_;
  m.make_current();
  m.targets->bind(width, height);
  m.renderer->draw(scene, camera, width, height);
  m.targets->resolve();
  Image out = m.targets->read();
  glBindFramebuffer(GL_FRAMEBUFFER, 0);
  const GLenum err = glGetError();
  if (err != GL_NO_ERROR) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "OpenGL error 0x%04x while rendering", err);
    throw Error(buf);
  }
  return out;
}

std::string OffscreenRenderer::device() const { return impl_->device; }
int OffscreenRenderer::samples() const { return impl_->samples; }

OffscreenRenderer& shared_offscreen_renderer() {
  // Made once and never destroyed: at exit Mesa's own handlers may already have stopped its
  // threads, so the context is left to the process's end.
  static std::mutex mutex;
  static OffscreenRenderer* shared = nullptr;
  const std::lock_guard<std::mutex> lock(mutex);
  if (shared == nullptr) shared = new OffscreenRenderer(4);
  return *shared;
}

}  // namespace sabiom
