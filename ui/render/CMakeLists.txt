# facerig_render: the renderer, the GL loader and the OSMesa off-screen context over
# facerig_core. OpenGL and OSMesa only: `facerig render` and the render tests need no
# window system, GLFW or ImGui.
add_library(facerig_render STATIC
  gl.cpp
  renderer.cpp
  offscreen.cpp
  scene.cpp
)
target_include_directories(facerig_render PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(facerig_render PRIVATE FACERIG_SOURCE_SHADER_DIR="${FACERIG_SHADER_DIR}")
target_link_libraries(facerig_render
  PUBLIC facerig_core glm::glm
  PRIVATE facerig_warnings facerig::osmesa OpenGL::GL)
