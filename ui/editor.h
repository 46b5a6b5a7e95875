// The editor window: GLFW + OpenGL 3.3 core + Dear ImGui over core/.
#pragma once
#include <string>

namespace facerig::ui {

struct EditorOptions {
  std::string model_path;  // "" = the bundled sample person (trained and cached on first start)
  int width = 1280;        // window size, pixels
  int height = 800;
  std::string screenshot;  // write a PNG of the window after max_frames frames ("" = none)
  int max_frames = 0;      // quit after this many frames (0 = run until closed)
  std::string script;      // scripted input for tests (see editor.cpp); quits when it ends
  std::string file_dialog = "auto";  // auto | native (GTK) | builtin (drawn in the window)
  float ui_scale = 0;      // size of text and panels; 0 = the monitor's content scale (HiDPI)
};

// Runs the editor until the window closes. Returns the process exit status.
int run_editor(const EditorOptions& opts);

}  // namespace facerig::ui
