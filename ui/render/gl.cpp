#include "ui/render/gl.h"

#include <stdexcept>
#include <string>

#include "core/error.h"

namespace facerig::gl {

#define FACERIG_GL_DEFINE(type, name) type name = nullptr;
FACERIG_GL_FUNCTIONS(FACERIG_GL_DEFINE)
#undef FACERIG_GL_DEFINE

void load(ProcLoader loader) {
#define FACERIG_GL_LOAD(type, name)                  \
  name = reinterpret_cast<type>(loader("gl" #name)); \
  if (!name) throw facerig::Error("", "OpenGL", "function gl" #name " is not available in this context");
  FACERIG_GL_FUNCTIONS(FACERIG_GL_LOAD)
#undef FACERIG_GL_LOAD
}

}  // namespace facerig::gl
