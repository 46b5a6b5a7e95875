// Input that no quick tap loses, and a window that sleeps when nothing moves. ImGui 1.86's
// GLFW backend writes a key's state as it arrives, so a key pressed and released between
// two frames (a tap under a slow renderer, 50-100 ms a frame) never reaches a frame; the
// viewport polled the mouse buttons once a frame, with the same effect on a quick click.
// Here a release that comes in the frame of its press waits for the next frame.
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>

#include <algorithm>

#include "ui/editor_state.h"

namespace facerig::ui {

namespace {

EditorState& state(GLFWwindow* w) { return *static_cast<EditorState*>(glfwGetWindowUserPointer(w)); }

bool& button_state(EditorState& s, int button) { return button == GLFW_MOUSE_BUTTON_LEFT ? s.input.left : s.input.right; }

}  // namespace

void install_input_callbacks(GLFWwindow* win) {
  glfwSetKeyCallback(win, [](GLFWwindow* w, int key, int scancode, int action, int mods) {
    EditorState& s = state(w);
    s.queue.woken = true;
    auto& pressed = s.queue.keys_pressed;
    if (action == GLFW_RELEASE && std::find(pressed.begin(), pressed.end(), key) != pressed.end()) {
      s.queue.key_releases.push_back({key, scancode, mods});  // pressed this frame: released in the next
      return;
    }
    if (action == GLFW_PRESS) pressed.push_back(key);
    ImGui_ImplGlfw_KeyCallback(w, key, scancode, action, mods);
  });
  glfwSetMouseButtonCallback(win, [](GLFWwindow* w, int button, int action, int mods) {
    ImGui_ImplGlfw_MouseButtonCallback(w, button, action, mods);  // ImGui keeps a click itself
    EditorState& s = state(w);
    s.queue.woken = true;
    if (button != GLFW_MOUSE_BUTTON_LEFT && button != GLFW_MOUSE_BUTTON_RIGHT) return;
    auto& pressed = s.queue.buttons_pressed;
    if (action == GLFW_PRESS) {
      button_state(s, button) = true;
      pressed.push_back(button);
    } else if (std::find(pressed.begin(), pressed.end(), button) != pressed.end()) {
      s.queue.button_releases.push_back(button);
    } else {
      button_state(s, button) = false;
    }
  });
  glfwSetCursorPosCallback(win, [](GLFWwindow* w, double, double) { state(w).queue.woken = true; });
  glfwSetCharCallback(win, [](GLFWwindow* w, unsigned c) {
    ImGui_ImplGlfw_CharCallback(w, c);
    state(w).queue.woken = true;
  });
}

void end_input_frame(GLFWwindow* win, EditorState& s) {
  InputQueue& q = s.queue;
  q.keys_pressed.clear();
  q.buttons_pressed.clear();
  for (const auto& k : q.key_releases) ImGui_ImplGlfw_KeyCallback(win, k[0], k[1], GLFW_RELEASE, k[2]);
  for (int b : q.button_releases) button_state(s, b) = false;
  q.key_releases.clear();
  q.button_releases.clear();
}

void wait_for_events(GLFWwindow* win, EditorState& s, bool animating) {
  // Two frames more after the last event, for ImGui to settle (hover, closing popups).
  s.queue.quiet_frames = s.queue.woken ? 0 : s.queue.quiet_frames + 1;
  s.queue.woken = false;
  if (animating || s.queue.quiet_frames < 3 || !s.queue.key_releases.empty() || !s.queue.button_releases.empty())
    glfwPollEvents();
  else
    glfwWaitEventsTimeout(0.5);  // wakes for autosave and status
}

}  // namespace facerig::ui
