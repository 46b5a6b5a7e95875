#include "ui/render/offscreen.h"

// glcorearb.h first: osmesa.h pulls in GL/gl.h, whose 1.1 guards would hide the core
// typedefs our loader needs.
#include "core/error.h"
#include "ui/render/gl.h"

#include <GL/osmesa.h>

#include <stdexcept>
#include <vector>

#include "ui/render/renderer.h"

namespace facerig::ui {

struct OffscreenContext::Impl {
  OSMesaContext ctx = nullptr;
  std::vector<unsigned char> buffer;
};

OffscreenContext::OffscreenContext(int width, int height) : impl_(std::make_unique<Impl>()), w_(width), h_(height) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384)
    throw Error("", "size", "image size out of range (1 to 16384 pixels a side)");
  const int attribs[] = {OSMESA_FORMAT,
                         OSMESA_RGBA,
                         OSMESA_DEPTH_BITS,
                         24,
                         OSMESA_STENCIL_BITS,
                         0,
                         OSMESA_PROFILE,
                         OSMESA_CORE_PROFILE,
                         OSMESA_CONTEXT_MAJOR_VERSION,
                         3,
                         OSMESA_CONTEXT_MINOR_VERSION,
                         3,
                         0};
  impl_->ctx = OSMesaCreateContextAttribs(attribs, nullptr);
  if (!impl_->ctx) throw Error("", "", "OSMesa cannot create an OpenGL 3.3 core context (is libosmesa6 installed?)");
  impl_->buffer.resize(static_cast<size_t>(width) * height * 4);
  if (!OSMesaMakeCurrent(impl_->ctx, impl_->buffer.data(), GL_UNSIGNED_BYTE, width, height)) {
    OSMesaDestroyContext(impl_->ctx);
    throw Error("", "", "OSMesaMakeCurrent failed");
  }
  gl::load([](const char* name) { return reinterpret_cast<void*>(OSMesaGetProcAddress(name)); });
}

OffscreenContext::~OffscreenContext() {
  if (impl_->ctx) OSMesaDestroyContext(impl_->ctx);
}

Image OffscreenContext::read() const {
  gl::Finish();
  return Image{w_, h_, read_pixels_rgba(w_, h_), {}};
}

}  // namespace facerig::ui
