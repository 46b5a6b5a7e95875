# facerig_ui: renderer, viewport and ImGui panels over facerig_core.
add_library(facerig_ui STATIC
  gl.cpp
  renderer.cpp
  editor.cpp
  panels.cpp
  offscreen.cpp
  scene.cpp
)
target_include_directories(facerig_ui PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_definitions(facerig_ui PRIVATE FACERIG_SOURCE_SHADER_DIR="${FACERIG_SHADER_DIR}")
target_link_libraries(facerig_ui
  PUBLIC facerig_core glm::glm
  PRIVATE facerig_warnings facerig::imgui facerig::osmesa glfw OpenGL::GL)
