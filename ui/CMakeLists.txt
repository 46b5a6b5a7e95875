# facerig_ui: the editor window and its ImGui panels over facerig_render and facerig_core.
add_subdirectory(render)

add_library(facerig_ui STATIC
  capture_images.cpp
  editor.cpp
  panels.cpp
  file_dialog.cpp
  follow.cpp
  input.cpp
  native_dialog.cpp
  sample_person.cpp
)
target_include_directories(facerig_ui PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(facerig_ui
  PUBLIC facerig_render facerig_core glm::glm
  PRIVATE facerig_warnings facerig::imgui facerig::gtk glfw OpenGL::GL)
# GTK's headers stay in the one file that talks to it.
set_source_files_properties(native_dialog.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUDE ON)
