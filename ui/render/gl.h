// Our own small OpenGL loader: the functions the renderer uses, resolved at run time from
// whichever context is current (GLFW window or OSMesa), so one renderer serves both.
#pragma once
#include <GL/glcorearb.h>

#define FACERIG_GL_FUNCTIONS(X)                                                                                                           \
  X(PFNGLCLEARPROC, Clear)                                                                                                                \
  X(PFNGLCLEARCOLORPROC, ClearColor) X(PFNGLENABLEPROC, Enable) X(PFNGLDISABLEPROC, Disable) X(PFNGLVIEWPORTPROC, Viewport)               \
      X(PFNGLDEPTHFUNCPROC, DepthFunc) X(PFNGLPOLYGONMODEPROC, PolygonMode) X(PFNGLPOLYGONOFFSETPROC, PolygonOffset)                      \
          X(PFNGLREADPIXELSPROC, ReadPixels) X(PFNGLPIXELSTOREIPROC, PixelStorei) X(PFNGLGETERRORPROC, GetError) X(                       \
              PFNGLGETSTRINGPROC, GetString) X(PFNGLFINISHPROC, Finish) X(PFNGLBLENDFUNCPROC, BlendFunc) X(PFNGLDEPTHMASKPROC, DepthMask) \
              X(PFNGLDRAWELEMENTSPROC, DrawElements) X(PFNGLDRAWARRAYSPROC, DrawArrays) X(PFNGLGENVERTEXARRAYSPROC, GenVertexArrays)      \
                  X(PFNGLBINDVERTEXARRAYPROC, BindVertexArray) X(PFNGLDELETEVERTEXARRAYSPROC, DeleteVertexArrays) X(                      \
                      PFNGLGENBUFFERSPROC, GenBuffers) X(PFNGLBINDBUFFERPROC, BindBuffer) X(PFNGLBUFFERDATAPROC, BufferData)              \
                      X(PFNGLBUFFERSUBDATAPROC, BufferSubData) X(PFNGLDELETEBUFFERSPROC, DeleteBuffers) X(                                \
                          PFNGLVERTEXATTRIBPOINTERPROC, VertexAttribPointer) X(PFNGLENABLEVERTEXATTRIBARRAYPROC, EnableVertexAttribArray) \
                          X(PFNGLDISABLEVERTEXATTRIBARRAYPROC, DisableVertexAttribArray) X(PFNGLVERTEXATTRIB1FPROC, VertexAttrib1f)       \
                              X(PFNGLCREATESHADERPROC, CreateShader) X(PFNGLSHADERSOURCEPROC, ShaderSource)                               \
                                  X(PFNGLCOMPILESHADERPROC, CompileShader) X(PFNGLGETSHADERIVPROC, GetShaderiv)                           \
                                      X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog) X(PFNGLDELETESHADERPROC, DeleteShader)               \
                                          X(PFNGLCREATEPROGRAMPROC, CreateProgram) X(PFNGLATTACHSHADERPROC, AttachShader)                 \
                                              X(PFNGLLINKPROGRAMPROC, LinkProgram) X(PFNGLGETPROGRAMIVPROC, GetProgramiv) X(              \
                                                  PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog) X(PFNGLDELETEPROGRAMPROC, DeleteProgram) \
                                                  X(PFNGLUSEPROGRAMPROC, UseProgram) X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)   \
                                                      X(PFNGLUNIFORMMATRIX4FVPROC, UniformMatrix4fv)                                      \
                                                          X(PFNGLUNIFORMMATRIX3FVPROC, UniformMatrix3fv)                                  \
                                                              X(PFNGLUNIFORM3FVPROC, Uniform3fv) X(PFNGLUNIFORM4FVPROC, Uniform4fv)       \
                                                                  X(PFNGLUNIFORM1FPROC, Uniform1f) X(PFNGLUNIFORM1IPROC, Uniform1i)       \
                                                                      X(PFNGLUNIFORM2FPROC, Uniform2f) X(PFNGLGENTEXTURESPROC, GenTextures) \
                                                                          X(PFNGLBINDTEXTUREPROC, BindTexture)                            \
                                                                              X(PFNGLTEXIMAGE2DPROC, TexImage2D)                          \
                                                                                  X(PFNGLTEXPARAMETERIPROC, TexParameteri)                \
                                                                                      X(PFNGLDELETETEXTURESPROC, DeleteTextures)

namespace facerig::gl {

#define FACERIG_GL_DECLARE(type, name) extern type name;
FACERIG_GL_FUNCTIONS(FACERIG_GL_DECLARE)
#undef FACERIG_GL_DECLARE

using ProcLoader = void* (*)(const char* name);

// Resolves every function through `loader` (e.g. glfwGetProcAddress, OSMesaGetProcAddress).
// Throws facerig::Error naming the first function the context lacks.
void load(ProcLoader loader);

// An RGBA8 image as a 2D texture (linear filtering), into `texture` when it is one already
// (0: a new one); returns the texture.
GLuint upload_rgba_texture(GLuint texture, int width, int height, const unsigned char* rgba);

}  // namespace facerig::gl
