#include "ui/editor.h"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <cstdio>
#include <memory>
#include <stdexcept>

#include "core/error.h"
#include "core/face/face_model.h"
#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "ui/gl.h"
#include "ui/renderer.h"

namespace facerig::ui {

namespace {

// Everything the editor shows and edits, owned by run_editor (no function-local statics).
struct EditorState {
  std::string title;
  Mesh mesh;
  Camera camera;
  RenderOptions render;
  bool show_panel = true;
  double last_x = 0, last_y = 0;
};

Mesh load_subject(const EditorOptions& o, std::string& title) {
  if (!o.model_path.empty()) {
    title = o.model_path;
    return read_mesh(o.model_path);
  }
  const FaceModel face = load_face_model(find_asset_dir() / "ict-face");
  Mesh m;
  m.V = face.head.V.topRows(face.face_vertices);
  m.F = face.face_faces();
  title = "sample person (ICT-FaceKit)";
  return m;
}

void handle_mouse(GLFWwindow* win, EditorState& s) {
  double x, y;
  glfwGetCursorPos(win, &x, &y);
  const double dx = x - s.last_x, dy = y - s.last_y;
  s.last_x = x;
  s.last_y = y;
  if (ImGui::GetIO().WantCaptureMouse) return;
  if (glfwGetMouseButton(win, GLFW_MOUSE_BUTTON_LEFT) == GLFW_PRESS) {
    s.camera.yaw -= dx * 0.4;
    s.camera.pitch = std::clamp(s.camera.pitch + dy * 0.4, -89.0, 89.0);
  } else if (glfwGetMouseButton(win, GLFW_MOUSE_BUTTON_RIGHT) == GLFW_PRESS) {
    const double k = s.camera.distance * 0.0015;
    const double yaw = s.camera.yaw * M_PI / 180;
    s.camera.pan += Vec3(-std::cos(yaw) * dx * k, dy * k, std::sin(yaw) * dx * k);
  }
}

void build_panel(EditorState& s) {
  ImGui::SetNextWindowPos(ImVec2(10, 10), ImGuiCond_FirstUseEver);
  ImGui::SetNextWindowSize(ImVec2(300, 0), ImGuiCond_FirstUseEver);
  ImGui::Begin("facerig");
  ImGui::TextUnformatted(s.title.c_str());
  ImGui::Text("%d vertices, %d triangles", s.mesh.num_vertices(), s.mesh.num_faces());
  ImGui::Separator();
  if (ImGui::Button("Front")) s.camera.set_view("front");
  ImGui::SameLine();
  if (ImGui::Button("Left")) s.camera.set_view("left");
  ImGui::SameLine();
  if (ImGui::Button("Right")) s.camera.set_view("right");
  ImGui::SameLine();
  if (ImGui::Button("Frame all")) s.camera.frame(bounds(s.mesh.V));
  ImGui::Checkbox("Wireframe", &s.render.wireframe);
  ImGui::SameLine();
  ImGui::Checkbox("Flat shading", &s.render.flat);
  ImGui::Separator();
  ImGui::Text("%.1f ms/frame", 1000.0f / std::max(1.0f, ImGui::GetIO().Framerate));
  ImGui::End();
}

}  // namespace

int run_editor(const EditorOptions& o) {
  EditorState s;
  s.mesh = load_subject(o, s.title);  // before the window: a bad file fails fast with its message
  if (s.mesh.is_point_cloud()) throw Error(o.model_path, "", "is a point cloud; the editor needs a triangle mesh");

  glfwSetErrorCallback([](int code, const char* msg) { std::fprintf(stderr, "GLFW error %d: %s\n", code, msg); });
  if (!glfwInit()) throw std::runtime_error("cannot initialise GLFW (is there a display? set DISPLAY or run under Xvfb)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  GLFWwindow* win = glfwCreateWindow(o.width, o.height, ("facerig — " + s.title).c_str(), nullptr, nullptr);
  if (!win) {
    glfwTerminate();
    throw std::runtime_error("cannot open an OpenGL 3.3 core window");
  }
  glfwMakeContextCurrent(win);
  glfwSwapInterval(1);
  gl::load(reinterpret_cast<gl::ProcLoader>(glfwGetProcAddress));

  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;  // layout is not persisted between runs
  ImGui::StyleColorsDark();
  ImGui_ImplGlfw_InitForOpenGL(win, true);
  ImGui_ImplOpenGL3_Init("#version 330 core");
  glfwSetWindowUserPointer(win, &s);
  glfwSetScrollCallback(win, [](GLFWwindow* w, double, double dy) {
    ImGui_ImplGlfw_ScrollCallback(w, 0, dy);
    if (ImGui::GetIO().WantCaptureMouse) return;
    auto* st = static_cast<EditorState*>(glfwGetWindowUserPointer(w));
    st->camera.distance *= std::pow(0.9, dy);
  });

  int status = 0;
  {
    Renderer renderer;
    renderer.set_mesh(s.mesh.V, s.mesh.F);
    s.camera.frame(bounds(s.mesh.V));
    int frame = 0;
    while (!glfwWindowShouldClose(win)) {
      glfwPollEvents();
      handle_mouse(win, s);
      ImGui_ImplOpenGL3_NewFrame();
      ImGui_ImplGlfw_NewFrame();
      ImGui::NewFrame();
      if (s.show_panel) build_panel(s);
      ImGui::Render();
      int fw, fh;
      glfwGetFramebufferSize(win, &fw, &fh);
      renderer.draw(s.camera, fw, fh, s.render);
      ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
      ++frame;
      if (o.max_frames > 0 && frame >= o.max_frames) {
        if (!o.screenshot.empty()) {
          Image img{fw, fh, read_pixels_rgba(fw, fh)};
          write_png(o.screenshot, img);
          std::fprintf(stderr, "wrote %s (%dx%d)\n", o.screenshot.c_str(), fw, fh);
        }
        break;
      }
      glfwSwapBuffers(win);
    }
  }
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(win);
  glfwTerminate();
  return status;
}

}  // namespace facerig::ui
