// Off-screen OpenGL 3.3 core through OSMesa (Mesa's llvmpipe): no display, no window.
#pragma once
#include <memory>

#include "core/io/image.h"

namespace facerig::ui {

class OffscreenContext {
 public:
  // Creates a context with a width x height RGBA + depth buffer and makes it current
  // (gl::load included). Throws facerig::Error when OSMesa cannot give GL 3.3 core.
  OffscreenContext(int width, int height);
  ~OffscreenContext();
  OffscreenContext(const OffscreenContext&) = delete;
  OffscreenContext& operator=(const OffscreenContext&) = delete;

  int width() const { return w_; }
  int height() const { return h_; }
  Image read() const;  // what has been drawn, top row first

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int w_, h_;
};

}  // namespace facerig::ui
