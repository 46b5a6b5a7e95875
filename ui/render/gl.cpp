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
  if (!(name)) throw facerig::Error("", "OpenGL", "function gl" #name " is not available in this context");
  FACERIG_GL_FUNCTIONS(FACERIG_GL_LOAD)
#undef FACERIG_GL_LOAD
}

GLuint upload_rgba_texture(GLuint texture, int width, int height, const unsigned char* rgba) {
  if (texture == 0) GenTextures(1, &texture);
  BindTexture(GL_TEXTURE_2D, texture);
  TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
  TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
  TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  TexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  PixelStorei(GL_UNPACK_ALIGNMENT, 1);
  TexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, width, height, 0, GL_RGBA, GL_UNSIGNED_BYTE, rgba);
  BindTexture(GL_TEXTURE_2D, 0);
  return texture;
}

}  // namespace facerig::gl
