#include "ui/editor.h"

#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>
#include <imgui.h>
#include <imgui_impl_glfw.h>
#include <imgui_impl_opengl3.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <sstream>
#include <stdexcept>

#include "core/error.h"
#include "core/face/face_model.h"
#include "core/geom/kdtree.h"
#include "core/io/image.h"
#include "core/io/landmarks.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"
#include "ui/editor_state.h"
#include "ui/panels.h"
#include "ui/render/gl.h"
#include "ui/render/renderer.h"
#include "ui/render/scene.h"
#include "ui/sample_person.h"

namespace facerig::ui {

namespace fs = std::filesystem;

// ===== state edits

void require_parent_folder(const std::string& path) {
  const fs::path parent = fs::absolute(fs::path(path)).parent_path();
  std::error_code ec;
  if (!fs::is_directory(parent, ec))
    throw Error(path, "", "the folder " + parent.string() + " does not exist: create it, or choose another place");
}

std::string default_save_path(const std::string& name) {
  const char* home = std::getenv("HOME");
  return ((home && *home ? fs::path(home) : fs::current_path()) / name).string();
}

void guarded(EditorState& s, const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::exception& e) { s.error = e.what(); }
}

void set_model(EditorState& s, std::unique_ptr<RigModel> m, const std::string& path) {
  // The timeline and the pose library live in control space: they stay for a model with
  // the same controls (a model retrained in the editor), and go for any other.
  const bool same_controls = s.model && control_names(*s.model) == control_names(*m);
  auto keys = std::move(s.keys);
  auto poses = std::move(s.poses);
  s.model = std::move(m);
  s.model_path = path;
  ++s.model_version;
  s.d = Eigen::VectorXd::Zero(3 * s.model->num_controls());
  s.pins.assign(s.model->num_controls(), s.model->prior.empty() ? 7 : 0);  // a new pose: every handle free to follow
  s.partner = mirror_partners(*s.model);
  s.presets = training_presets(*s.model);
  s.undo.clear();
  s.redo.clear();
  s.keys = same_controls ? std::move(keys) : std::vector<Keyframe>{};
  s.poses = same_controls ? std::move(poses) : std::vector<NamedPose>{};
  s.selected = s.hovered = -1;
  update_pose(s);
  s.camera.frame(bounds(s.V));
}

void push_undo(EditorState& s) {
  s.undo.push_back({s.d, s.pins});
  if (s.undo.size() > 500) s.undo.pop_front();
  s.redo.clear();
}

namespace {

// Moves the current pose onto `to` and takes `from`'s last edit back (undo or redo).
void swap_edit(EditorState& s, std::deque<PoseEdit>& from, std::deque<PoseEdit>& to) {
  if (from.empty()) return;
  to.push_back({s.d, s.pins});
  s.d = from.back().d;
  s.pins = from.back().pins;
  from.pop_back();
  update_pose(s);
}

}  // namespace

void undo(EditorState& s) { swap_edit(s, s.undo, s.redo); }

void redo(EditorState& s) { swap_edit(s, s.redo, s.undo); }

void update_pose(EditorState& s) {
  if (!s.model) return;
  if (s.soft_limits) s.d = clamp_to_training(*s.model, s.d, s.soft_margin_mm);
  const auto t0 = std::chrono::steady_clock::now();
  s.followed = followed_axes(s);
  s.V = s.model->pose(s.d, 0, s.followed.empty() ? nullptr : &s.followed);
  s.skin_moved = s.model->bound_points(s.V) - s.model->bound_points(s.model->base.V);
  s.eval_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ++s.pose_version;
}

Eigen::VectorXd drawn_pose(const EditorState& s) {
  Eigen::VectorXd d = s.d;
  for (int k = 0; s.model && k < s.model->num_controls(); ++k) d.segment<3>(3 * k) = drawn_displacement(s, k);
  return d;
}

void pose_from_timeline(EditorState& s) {
  s.d = sample_timeline(s.keys, s.time);
  std::fill(s.pins.begin(), s.pins.end(), 7);  // each handle where the keys put it
  update_pose(s);
}

Vec3 drawn_displacement(const EditorState& s, int k) {
  Vec3 d = s.d.segment<3>(3 * k);
  if (k < static_cast<int>(s.followed.size()) && k < s.skin_moved.rows())
    for (int a = 0; a < 3; ++a)
      if (!(s.followed[k] >> a & 1)) d[a] = s.skin_moved(k, a);  // a free axis: where the skin took it
  return d;
}

Vec3 handle_position(const EditorState& s, int k) {
  return Vec3(s.model->base_markers.P.row(s.model->controls[k])) + drawn_displacement(s, k);
}

void set_control(EditorState& s, int k, const Vec3& disp) {
  s.d.segment<3>(3 * k) = disp;
  if (s.mirror && s.partner[k] >= 0) s.d.segment<3>(3 * s.partner[k]) = Vec3(-disp.x(), disp.y(), disp.z());
  update_pose(s);
}

PoseDocument pose_document(const EditorState& s) {
  PoseDocument doc;
  doc.controls = control_names(*s.model);
  doc.current = s.d;
  doc.pins = s.pins;
  doc.poses = s.poses;
  doc.keys = s.keys;
  return doc;
}

// ===== New person

const std::vector<std::string>& landmark_vocabulary() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> v = {"ibug39", "ibug42", "ibug30", "ibug48", "ibug54"};
    for (int k = 0; k < 68; ++k)
      if (std::find(v.begin(), v.end(), "ibug" + std::to_string(k)) == v.end()) v.push_back("ibug" + std::to_string(k));
    const Layout layout = read_layout(find_asset_dir() / "layout.json");
    for (const auto& m : layout.markers) v.push_back(m.name);
    return v;
  }();
  return names;
}

void open_person_scan(EditorState& s, const std::string& path) {
  auto& p = s.person;
  p.scan = read_mesh(path);
  p.scan_path = p.scan_file = path;
  p.landmarks.clear();
  p.undo.clear();
  p.fit.reset();
  p.show = p.reveal = true;
  p.next = 0;
  ++p.version;
  s.camera.frame(bounds(p.scan->V));
}

void load_person_landmarks(EditorState& s, const std::string& path) {
  auto lms = read_landmark_rows(path);  // rows without names are named in the panel
  s.person.undo.push_back(s.person.landmarks);
  s.person.landmarks = std::move(lms);
  s.person.landmarks_path = path;
  ++s.person.version;
}

void place_person_landmark(EditorState& s, const std::string& name, const Vec3& at) {
  auto& p = s.person;
  p.undo.push_back(p.landmarks);
  if (p.undo.size() > 200) p.undo.pop_front();
  auto it = std::find_if(p.landmarks.begin(), p.landmarks.end(), [&](const Landmark& l) { return l.name == name; });
  if (it != p.landmarks.end())
    it->p = at;
  else
    p.landmarks.push_back({name, at});
  // The next name not placed yet.
  const auto& voc = landmark_vocabulary();
  for (size_t k = 0; k < voc.size(); ++k) {
    const int c = static_cast<int>((p.next + k) % voc.size());
    if (std::none_of(p.landmarks.begin(), p.landmarks.end(), [&](const Landmark& l) { return l.name == voc[c]; })) {
      p.next = c;
      break;
    }
  }
  ++p.version;
}

void remove_person_landmark(EditorState& s, const std::string& name) {
  const auto& l = s.person.landmarks;
  const auto it = std::find_if(l.begin(), l.end(), [&](const Landmark& x) { return x.name == name; });
  if (it != l.end()) remove_person_landmark_at(s, static_cast<int>(it - l.begin()));
}

void remove_person_landmark_at(EditorState& s, int row) {
  auto& p = s.person;
  if (row < 0 || row >= static_cast<int>(p.landmarks.size())) return;
  p.undo.push_back(p.landmarks);
  p.landmarks.erase(p.landmarks.begin() + row);
  ++p.version;
}

void rename_person_landmark(EditorState& s, int row, const std::string& name) {
  auto& p = s.person;
  if (row < 0 || row >= static_cast<int>(p.landmarks.size())) return;
  p.undo.push_back(p.landmarks);
  for (auto& l : p.landmarks)
    if (l.name == name) l.name.clear();
  p.landmarks[row].name = name;
  ++p.version;
}

void name_person_landmarks(EditorState& s, const std::string& preset) {
  auto& p = s.person;
  std::vector<Landmark> named = p.landmarks;
  name_landmarks(named, preset);
  p.undo.push_back(p.landmarks);
  p.landmarks = std::move(named);
  ++p.version;
}

void undo_person_landmark(EditorState& s) {
  auto& p = s.person;
  if (p.undo.empty()) return;
  p.landmarks = p.undo.back();
  p.undo.pop_back();
  ++p.version;
}

void start_person_fit(EditorState& s) {
  if (!s.person.scan || s.job.busy()) return;
  const auto& l = s.person.landmarks;
  if (const auto n = std::count_if(l.begin(), l.end(), [](const Landmark& x) { return x.name.empty(); }))
    throw Error(s.person.landmarks_path, "", std::to_string(n) + " landmark row(s) have no name yet: name them (a preset, or each row's name) first");
  const Mesh scan = *s.person.scan;
  const std::vector<Landmark> lms = s.person.landmarks;
  FitBaseOptions fo;
  fo.units = s.person.units;
  const std::string name = s.person.scan_path;
  s.job.start("Fitting the base mesh", [&s, scan, lms, fo, name](BackgroundJob& job) -> std::function<void()> {
    const auto assets = find_asset_dir();
    const FaceModel model = load_face_model(assets / "ict-face");
    const Layout layout = read_layout(assets / "layout.json");
    const MarkerFrame markers = read_markers(assets / "sample_markers.csv", layout);
    FitBaseResult r = fit_base(
        scan, lms, model, layout, markers, fo, [&job](const std::string& stage, double f) { job.set_progress(f, stage); }, name);
    // Heatmap: each fitted vertex's distance to the scan's surface (its points for a cloud),
    // mm; the corners of a triangle turned over against the template at the scale's top.
    const MatX3 P = scan.V * r.unit_scale;
    Eigen::VectorXd d(r.base.num_vertices());
    if (scan.F.rows()) {
      const MeshDistance md(P, scan.F);
      for (int v = 0; v < r.base.num_vertices(); ++v) d[v] = md.closest(r.base.V.row(v)).distance;
    } else {
      const KdTree tree(P);
      for (int v = 0; v < r.base.num_vertices(); ++v) {
        double d2;
        tree.nearest(r.base.V.row(v), &d2);
        d[v] = std::sqrt(d2);
      }
    }
    for (int f : r.flipped_faces)  // a turned triangle's corners at the top of any scale
      for (int k = 0; k < 3; ++k) d[r.base.F(f, k)] = 1e6;
    return [&s, r = std::move(r), d] {
      s.person.fit = r;
      s.person.distance = d;
      ++s.person.version;
      s.heatmap = true;
      s.heat_max = 2;
      char buf[200];
      std::snprintf(buf, sizeof buf, "fitted: scan-to-face median %.2f mm, landmarks RMS %.2f mm", r.scan_median_mm, r.landmark_rms_mm);
      s.status = buf;
    };
  });
}

void save_person(EditorState& s, const std::string& dir) {
  if (!s.person.fit) throw Error("", "New person", "fit the base mesh first");
  if (trim(dir).empty()) throw Error("", "session folder", "name the folder to save the new person's session in");
  require_parent_folder(dir);
  write_base_session(dir, *s.person.fit, read_layout(find_asset_dir() / "layout.json"));
  s.person.out_dir = dir;
  s.status = "wrote " + dir;
}

namespace {

constexpr int kPanelWidth = 360;   // at scale 1
constexpr float kFontPixels = 13;  // ImGui's default font at scale 1

// Text, spacing and panels at `scale` (a HiDPI monitor's content scale, 1.5 or 2): a
// fresh style scaled, the default font rasterised at its size (sharp, not stretched).
void apply_ui_scale(EditorState& s, float scale) {
  scale = std::clamp(scale, 0.5f, 4.0f);
  s.ui_scale = scale;
  s.panel_width = static_cast<int>(std::lround(kPanelWidth * scale));
  ImGuiStyle style;
  ImGui::StyleColorsDark(&style);
  style.ScaleAllSizes(scale);
  ImGui::GetStyle() = style;
  ImGuiIO& io = ImGui::GetIO();
  io.Fonts->Clear();
  ImFontConfig font;
  font.SizePixels = kFontPixels * scale;
  io.Fonts->AddFontDefault(&font);
  ImGui_ImplOpenGL3_DestroyFontsTexture();
  ImGui_ImplOpenGL3_CreateFontsTexture();
}

fs::path running_marker() { return cache_dir() / "editor.running"; }

// ===== viewport geometry

struct ViewGeometry {
  glm::mat4 view, proj;
  int x0, w, h;  // viewport in framebuffer pixels
  double scale;  // framebuffer pixels per window pixel
};

ViewGeometry geometry(const EditorState& s, int fb_w, int fb_h, int win_w) {
  ViewGeometry g;
  g.scale = win_w > 0 ? double(fb_w) / win_w : 1.0;
  g.x0 = static_cast<int>(s.panel_width * g.scale);
  g.w = std::max(1, fb_w - g.x0);
  g.h = std::max(1, fb_h);
  g.view = s.camera.view();
  g.proj = s.camera.projection(double(g.w) / g.h);
  return g;
}

// Window pixel of a point, and its depth (NDC z); false when behind the camera.
bool project(const ViewGeometry& g, const Vec3& p, double& x, double& y) {
  const glm::vec4 c = g.proj * g.view * glm::vec4(p.x(), p.y(), p.z(), 1.0f);
  if (c.w <= 0) return false;
  x = (g.x0 + (c.x / c.w * 0.5 + 0.5) * g.w) / g.scale;
  y = ((1 - (c.y / c.w * 0.5 + 0.5)) * g.h) / g.scale;
  return true;
}

// The ray through a window pixel: origin and direction in model space.
void pixel_ray(const ViewGeometry& g, double x, double y, Vec3& o, Vec3& dir) {
  const double nx = ((x * g.scale - g.x0) / g.w) * 2 - 1, ny = 1 - (y * g.scale / g.h) * 2;
  const glm::mat4 inv = glm::inverse(g.proj * g.view);
  glm::vec4 a = inv * glm::vec4(nx, ny, -1, 1), b = inv * glm::vec4(nx, ny, 1, 1);
  a /= a.w;
  b /= b.w;
  o = Vec3(a.x, a.y, a.z);
  dir = Vec3(b.x - a.x, b.y - a.y, b.z - a.z).normalized();
}

int pick_handle(const EditorState& s, const ViewGeometry& g, double x, double y) {
  if (!s.model) return -1;
  int best = -1;
  double bd = 14;  // pixels
  for (int k = 0; k < s.model->num_controls(); ++k) {
    double px, py;
    if (!project(g, handle_position(s, k), px, py)) continue;
    const double d = std::hypot(px - x, py - y);
    if (d < bd) {
      bd = d;
      best = k;
    }
  }
  return best;
}

// The scan point under a window pixel: of the points within 8 pixels, the nearest to the eye.
int pick_scan_point(const MatX3& P, const ViewGeometry& g, const Vec3& eye, double x, double y) {
  int best = -1;
  double best_depth = 1e300;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    double px, py;
    if (!project(g, P.row(i), px, py) || std::hypot(px - x, py - y) > 8) continue;
    const double depth = (Vec3(P.row(i)) - eye).norm();
    if (depth < best_depth) {
      best_depth = depth;
      best = static_cast<int>(i);
    }
  }
  return best;
}

bool ray_plane(const Vec3& o, const Vec3& dir, const Vec3& p, const Vec3& n, Vec3& hit) {
  const double den = dir.dot(n);
  if (std::abs(den) < 1e-9) return false;
  hit = o + dir * ((p - o).dot(n) / den);
  return true;
}

// ===== mouse in the viewport (only when ImGui does not want it)

// Millimetres the drag plane moves under one pixel of the cursor, at the grabbed handle.
double mm_per_pixel(const EditorState& s, const ViewGeometry& g) {
  Vec3 o0, d0, o1, d1, h0, h1;
  pixel_ray(g, s.input.x, s.input.y, o0, d0);
  pixel_ray(g, s.input.x, s.input.y + 1, o1, d1);
  if (!ray_plane(o0, d0, s.drag.plane_point, s.drag.plane_normal, h0) || !ray_plane(o1, d1, s.drag.plane_point, s.drag.plane_normal, h1))
    return s.camera.distance * 0.001;
  return (h1 - h0).norm();
}

// Where the ray through window pixel (x, y) meets the plane through the view's centre
// facing the camera.
bool focus_plane_hit(const EditorState& s, const ViewGeometry& g, double x, double y, Vec3& hit) {
  const Vec3 focus = s.camera.target + s.camera.pan;
  Vec3 o, dir;
  pixel_ray(g, x, y, o, dir);
  return ray_plane(o, dir, focus, (s.camera.eye() - focus).normalized(), hit);
}

// The wheel zooms towards the point under the cursor, which stays where it is on screen.
void zoom_at_cursor(EditorState& s, const ViewGeometry& g, double clicks) {
  const double f = std::pow(0.9, clicks);
  Vec3 p;
  if (focus_plane_hit(s, g, s.input.x, s.input.y, p)) s.camera.pan += (p - (s.camera.target + s.camera.pan)) * (1 - f);
  s.camera.distance *= f;
}

// One step of a handle drag: in the plane facing the camera, or with Shift along the view
// direction, as many mm per pixel as in the plane.
void drag_handle(EditorState& s, const ViewGeometry& g, double dy) {
  const int k = s.drag.handle;
  Vec3 target = handle_position(s, k);
  if (s.input.shift) {
    target += s.drag.plane_normal * (dy * mm_per_pixel(s, g));
    s.drag.plane_point = target;
    s.drag.depth = true;
  } else {
    Vec3 o, dir, hit;
    pixel_ray(g, s.input.x, s.input.y, o, dir);
    if (ray_plane(o, dir, s.drag.plane_point, s.drag.plane_normal, hit)) target = hit + s.drag.grab_offset;
  }
  drag_control(s, k, target - Vec3(s.model->base_markers.P.row(s.model->controls[k])), s.drag.plane_normal, s.input.shift);
}

void viewport_mouse(EditorState& s, const ViewGeometry& g, bool imgui_wants) {
  const Input& in = s.input;
  const Input& last = s.last_input;
  const double dx = in.x - last.x, dy = in.y - last.y;
  const bool pressed = in.left && !last.left, released = !in.left && last.left;
  if (s.input.scroll != 0) {
    if (!imgui_wants) zoom_at_cursor(s, g, s.input.scroll);
    s.input.scroll = 0;
  }
  if (shows_person(s) && s.person.placing && pressed && !imgui_wants) {  // a click places a landmark
    const int i = pick_scan_point(s.person.scan->V, g, s.camera.eye(), in.x, in.y);
    if (i >= 0) place_person_landmark(s, landmark_vocabulary()[s.person.next], s.person.scan->V.row(i));
    return;
  }
  if (s.drag.handle >= 0) {
    if (released) {
      pin_dragged(s, s.drag.handle, s.drag.plane_normal, s.drag.depth);
      s.drag.handle = -1;
      return;
    }
    drag_handle(s, g, dy);
    return;
  }
  if (imgui_wants) return;
  s.hovered = pick_handle(s, g, in.x, in.y);
  if (pressed && s.hovered >= 0 && in.ctrl) {  // Ctrl+click: pin or free the handle
    s.selected = s.hovered;
    toggle_pin(s, s.hovered);
    return;
  }
  if (pressed && s.hovered >= 0) {
    push_undo(s);
    s.selected = s.hovered;
    s.drag.handle = s.hovered;
    s.drag.depth = false;
    const Vec3 p = handle_position(s, s.hovered);
    s.drag.plane_point = p;
    s.drag.plane_normal = (s.camera.eye() - (s.camera.target + s.camera.pan)).normalized();
    Vec3 o, dir, hit;
    pixel_ray(g, in.x, in.y, o, dir);
    s.drag.grab_offset = ray_plane(o, dir, p, s.drag.plane_normal, hit) ? Vec3(p - hit) : Vec3::Zero();
    return;
  }
  if (in.left && !pressed && s.hovered < 0) {
    s.camera.yaw -= dx * 0.4;
    s.camera.pitch = std::clamp(s.camera.pitch + dy * 0.4, -89.0, 89.0);
  } else if (in.right) {  // the point under the cursor stays under it: the view moves 1:1 with the mouse
    Vec3 a, b;
    if (focus_plane_hit(s, g, last.x, last.y, a) && focus_plane_hit(s, g, in.x, in.y, b)) s.camera.pan += a - b;
  }
}

// ===== scripted input for tests: one command a line
//   wait N | move X Y | grab HANDLE | drag DX DY | drag-shift DX DY | ctrl-click | follow on|off |
//   set-axis HANDLE x|y|z MM | key KEY (through ImGui: ctrl+z, ctrl+shift+z, 1, 3, f, w) | dump FILE.ply
//   export FILE | keyframe T | export-timeline FILE | screenshot FILE.png | quit
//   person-open SCAN | person-landmarks CSV | person-remove NAME | person-place NAME |
//   move-to X Y Z | click | person-fit | person-save DIR
//   capture-open SESSION | capture-frame SEQ_INDEX FRAME | images-camera NAME |
//   images-click X Y (image pixels) | images-name MARKER | images-clear MARKER | images-save
//   click-at TARGET (a button or browser entry drawn last frame: browse:model, save-as:poses,
//   OK, Cancel, Up, an entry's name) | browser-name NAME | browser-list FILE |
//   set-field KIND VALUE (model, scan, landmarks, session, ...) | log-panel FILE | error-text FILE |
//   person-name PRESET | person-rename ROW NAME | while-busy (the script goes on through the
//   next background job, which it otherwise waits out: to press the Working box's Cancel)
struct Script {
  std::vector<std::string> lines;
  size_t next = 0;
  int wait = 0;
  int drag_steps = 0;
  double drag_dx = 0, drag_dy = 0;
  bool drag_shift = false, click_ctrl = false;  // modifiers held through a drag or a click
  std::string click_target;                     // click-at: scrolled into view, hovered, then pressed
  int click_phase = 0;
  bool while_busy = false, saw_busy = false;  // while-busy: set until a job has run and ended
  bool active() const { return next < lines.size() || wait > 0 || drag_steps > 0 || !click_target.empty(); }
};

Script load_script(const std::string& path) {
  Script sc;
  std::ifstream in(path);
  if (!in) throw Error(path, "", "cannot read the editor script");
  for (std::string l; std::getline(in, l);)
    if (!l.empty() && l[0] != '#') sc.lines.push_back(l);
  return sc;
}

// click-at, a frame at a time: the side panel scrolled to bring the target into view, the
// mouse over it (ImGui sees the hover), then the press (released on the next frame).
bool continue_click_at(Script& sc, EditorState& s) {
  const FileBrowser& b = s.dialogs.browser;
  const auto& targets = b.open ? b.targets : s.targets;
  const auto it = targets.find(sc.click_target);
  if (it == targets.end()) {
    if (sc.click_phase++ < 3) return true;  // a panel may draw it a frame late
    throw Error("", "script", "nothing named '" + sc.click_target + "' was drawn" + (b.open ? " in the file browser" : ""));
  }
  const float h = ImGui::GetIO().DisplaySize.y, y = it->second[1];
  if (!b.open && (y < 40 || y > h - 40) && sc.click_phase < 6) {
    s.panel_scroll_by = y - 0.5f * h;
    sc.click_phase = 6;  // scrolled once; its new place shows next frame
    return true;
  }
  s.input.x = it->second[0];
  s.input.y = y;
  if (sc.click_phase < 8) {
    sc.click_phase = 8;  // hovered this frame
    return true;
  }
  s.input.left = true;
  sc.wait = -1;
  sc.click_target.clear();
  return true;
}

// A press held, a drag under way or a wait: this frame's input, true while one lasts.
bool continue_script_input(Script& sc, EditorState& s) {
  s.input.shift = sc.drag_steps > 0 && sc.drag_shift;
  s.input.ctrl = sc.wait == -1 && sc.click_ctrl;
  if (!sc.click_target.empty()) return continue_click_at(sc, s);
  if (sc.drag_steps > 0) {  // press, then move over several frames, then release
    s.input.left = true;
    s.input.x += sc.drag_dx;
    s.input.y += sc.drag_dy;
    if (--sc.drag_steps == 0) sc.wait = -1;  // release on the next frame
    return true;
  }
  if (sc.wait == -1) {
    s.input.left = false;
    sc.click_ctrl = false;
    sc.wait = 2;
    return true;
  }
  if (sc.wait > 0) {
    --sc.wait;
    return true;
  }
  return false;
}

// Index of the control named `name`, -1 when the model has none.
int control_named(const EditorState& s, const std::string& name) {
  for (int k = 0; s.model && k < s.model->num_controls(); ++k)
    if (s.model->layout.markers[s.model->controls[k]].name == name) return k;
  return -1;
}

// A key as a script names it (ctrl+shift+z, 3, f: a letter or digit after any of ctrl+
// and shift+) into the press begin_imgui_frame hands to ImGui.
void scripted_key(const std::string& spec, Input& in) {
  std::string rest = spec;
  in.key_ctrl = in.key_shift = false;
  for (std::string mod : {"ctrl+", "shift+"})
    while (rest.rfind(mod, 0) == 0) {
      (mod == "ctrl+" ? in.key_ctrl : in.key_shift) = true;
      rest.erase(0, mod.size());
    }
  if (rest.size() != 1 || !std::isalnum(static_cast<unsigned char>(rest[0])))
    throw Error("", "script", "unknown key '" + spec + "' (a letter or digit, after any of ctrl+ and shift+)");
  in.key = std::toupper(static_cast<unsigned char>(rest[0]));
}

// The mouse and the keys: wait, move, grab, drag, click, key, move-to. False: not one.
bool run_input_command(const std::string& cmd, std::istringstream& ls, Script& sc, EditorState& s, const ViewGeometry& g) {
  std::string arg;
  if (cmd == "wait") {
    ls >> sc.wait;
  } else if (cmd == "move") {
    ls >> s.input.x >> s.input.y;
  } else if (cmd == "grab") {
    ls >> arg;
    if (const int k = control_named(s, arg); k >= 0) project(g, handle_position(s, k), s.input.x, s.input.y);
    sc.wait = 2;
  } else if (cmd == "drag" || cmd == "drag-shift") {
    double dx, dy;
    ls >> dx >> dy;
    s.input.left = true;
    sc.drag_shift = cmd == "drag-shift";
    sc.drag_steps = 10;
    sc.drag_dx = dx / 10;
    sc.drag_dy = dy / 10;
  } else if (cmd == "click" || cmd == "ctrl-click") {
    s.input.left = true;
    s.input.ctrl = sc.click_ctrl = cmd == "ctrl-click";
    sc.wait = -1;
  } else if (cmd == "key") {
    ls >> arg;
    scripted_key(arg, s.input);
    sc.wait = 2;
  } else if (cmd == "move-to") {  // the mouse over a point (scan units)
    Vec3 p;
    ls >> p.x() >> p.y() >> p.z();
    project(g, p, s.input.x, s.input.y);
  } else {
    return false;
  }
  return true;
}

// The pose and its files: dump, export, keyframe, export-timeline, screenshot, save-poses,
// follow, set-axis, quit. False: not one.
bool run_pose_command(const std::string& cmd, std::istringstream& ls, EditorState& s,
                      const std::function<void(const std::string&)>& screenshot) {
  std::string arg;
  if (cmd == "dump") {
    ls >> arg;
    Mesh m;
    m.V = s.V;
    m.F = s.model->base.F;
    MeshWriteOptions o;
    o.double_precision = true;
    write_mesh(arg, m, o);
  } else if (cmd == "export") {
    ls >> arg;
    export_pose(arg, *s.model, s.V, std::filesystem::path(s.model_path).filename().string(), "posed in the facerig editor");
  } else if (cmd == "keyframe") {
    double t;
    ls >> t;
    s.keys.push_back({t, drawn_pose(s)});
    std::sort(s.keys.begin(), s.keys.end(), [](auto& a, auto& b) { return a.time < b.time; });
  } else if (cmd == "export-timeline") {
    ls >> arg;
    export_timeline_gltf(arg, *s.model, s.keys);
  } else if (cmd == "screenshot") {
    ls >> arg;
    screenshot(arg);
  } else if (cmd == "save-poses") {  // the pose document: current pose, pins, poses, timeline
    ls >> arg;
    save_pose_document(arg, pose_document(s));
  } else if (cmd == "follow") {  // on | off
    ls >> arg;
    s.follow = arg == "on";
  } else if (cmd == "set-axis") {  // NAME AXIS(x|y|z) MM: the number field
    std::string axis;
    double v;
    ls >> arg >> axis >> v;
    if (const int k = control_named(s, arg); k >= 0 && !axis.empty()) set_control_axis(s, k, axis[0] - 'x', v);
  } else if (cmd == "quit") {
    s.quit = true;
  } else {
    return false;
  }
  return true;
}

// The New person and Capture panels: person-*, capture-*, images-*. False: not one.
bool run_panel_command(const std::string& cmd, std::istringstream& ls, Script& sc, EditorState& s) {
  std::string arg;
  if (cmd == "person-open") {
    ls >> arg;
    open_person_scan(s, arg);
    sc.wait = 2;
  } else if (cmd == "person-landmarks") {
    ls >> arg;
    load_person_landmarks(s, arg);
  } else if (cmd == "person-remove") {
    ls >> arg;
    remove_person_landmark(s, arg);
  } else if (cmd == "person-place") {  // the next click places this name
    ls >> arg;
    const auto& voc = landmark_vocabulary();
    s.person.next = static_cast<int>(std::find(voc.begin(), voc.end(), arg) - voc.begin()) % static_cast<int>(voc.size());
    s.person.placing = true;
  } else if (cmd == "person-fit") {
    start_person_fit(s);
    sc.wait = 2;
  } else if (cmd == "person-save") {
    ls >> arg;
    save_person(s, arg);
  } else if (cmd == "capture-open") {
    ls >> arg;
    open_capture_session(s, arg);
  } else if (cmd == "capture-frame") {  // sequence index, frame
    ls >> s.cap_seq >> s.cap_frame;
    load_capture_frame(s);
  } else if (cmd == "images-camera") {
    ls >> arg;
    const auto it = std::find(s.images.cameras.begin(), s.images.cameras.end(), arg);
    if (it == s.images.cameras.end()) throw Error("", "script", "no camera named '" + arg + "'");
    s.images.camera = static_cast<int>(it - s.images.cameras.begin());
    sc.wait = 2;
  } else if (cmd == "images-click") {  // a click on the image window at image pixel (x, y)
    double x, y;
    ls >> x >> y;
    s.input.x = s.images.origin_x + x * s.images.scale;
    s.input.y = s.images.origin_y + y * s.images.scale;
    s.input.left = true;
    sc.wait = -1;
  } else if (cmd == "images-name") {
    ls >> arg;
    name_selected_point(s, arg);
  } else if (cmd == "images-clear") {
    ls >> arg;
    clear_marker_name(s, arg);
  } else if (cmd == "images-save") {
    save_image_markers(s);
  } else {
    return false;
  }
  return true;
}

// File dialogs and landmark names: click-at, browser-*, person-name, person-rename. False: not one.
bool run_dialog_command(const std::string& cmd, std::istringstream& ls, Script& sc, EditorState& s) {
  std::string arg;
  FileBrowser& b = s.dialogs.browser;
  if (cmd == "click-at") {
    std::getline(ls >> std::ws, sc.click_target);
    sc.click_phase = 0;
  } else if (cmd == "set-field") {  // ID VALUE: types VALUE into the path field of that kind
    ls >> arg;
    const auto it = s.path_fields.find(arg);
    if (it == s.path_fields.end()) throw Error("", "script", "no path field '" + arg + "' was drawn");
    std::getline(ls >> std::ws, *it->second);
  } else if (cmd == "browser-name") {
    std::getline(ls >> std::ws, b.name);
  } else if (cmd == "browser-list") {  // FILE: the folder, then an entry a line (folders end in /)
    ls >> arg;
    std::string out = b.folder + "\n" + (b.error.empty() ? "" : "error: " + b.error + "\n");
    for (const auto& e : b.entries) out += e.name + (e.folder ? "/" : "") + (e.session ? " session" : "") + "\n";
    write_file_atomically(arg, out);
  } else if (cmd == "while-busy") {
    sc.while_busy = true;
    sc.saw_busy = false;
  } else if (cmd == "log-panel") {  // FILE: the side panel's text, as the next frame draws it
    ls >> s.log_panel_to;
    std::error_code ec;
    fs::remove(s.log_panel_to, ec);  // ImGui's log appends
    sc.wait = 2;
  } else if (cmd == "error-text") {  // FILE: the message the error box shows ("" when none)
    ls >> arg;
    write_file_atomically(arg, s.error);
  } else if (cmd == "person-name") {
    ls >> arg;
    name_person_landmarks(s, arg);
  } else if (cmd == "person-rename") {
    int row;
    ls >> row >> arg;
    rename_person_landmark(s, row, arg);
  } else {
    return false;
  }
  return true;
}

void step_script(Script& sc, EditorState& s, const ViewGeometry& g, const std::function<void(const std::string&)>& screenshot) {
  if (continue_script_input(sc, s) || sc.next >= sc.lines.size()) return;
  std::istringstream ls(sc.lines[sc.next++]);
  std::string cmd;
  ls >> cmd;
  if (!run_input_command(cmd, ls, sc, s, g) && !run_pose_command(cmd, ls, s, screenshot) && !run_panel_command(cmd, ls, sc, s) &&
      !run_dialog_command(cmd, ls, sc, s))
    throw Error("", "script", "unknown command '" + cmd + "'");
}

void keyboard(GLFWwindow* win, EditorState& s) {
  const ImGuiIO& io = ImGui::GetIO();
  if (io.WantCaptureKeyboard || !s.model) return;
  const bool ctrl = io.KeyCtrl, shift = io.KeyShift;
  if (ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Z)) && ctrl) {
    if (s.person.show && s.person.placing)
      undo_person_landmark(s);
    else
      shift ? redo(s) : undo(s);
  }
  if (ImGui::IsKeyPressed('F', false)) s.camera.frame(bounds(s.V));
  if (ImGui::IsKeyPressed('1', false)) s.camera.set_view("front");
  if (ImGui::IsKeyPressed('3', false)) s.camera.set_view("left");
  if (ImGui::IsKeyPressed('W', false) && !ctrl) s.render.wireframe = !s.render.wireframe;
  (void)win;
}

}  // namespace

namespace {

// A model file named on the command line (a bad one fails before any window opens, with
// its message), else the sample face as a placeholder while the sample model loads.
void open_initial_model(EditorState& s, const EditorOptions& o) {
  if (!o.model_path.empty()) {
    const std::string ext = fs::path(o.model_path).extension().string();
    if (ext == ".ply" || ext == ".obj" || ext == ".glb" || ext == ".gltf")
      throw Error(o.model_path, "", "is a mesh; the editor opens a trained model (facerig train --out MODEL)");
    set_model(s, std::make_unique<RigModel>(load_model(o.model_path)), o.model_path);
  } else {
    const FaceModel face = load_face_model(find_asset_dir() / "ict-face");
    s.placeholder_V = face.head.V.topRows(face.face_vertices);
    s.placeholder_F = face.face_faces();
    s.camera.frame(bounds(s.placeholder_V));
  }
}

// The window, its OpenGL 3.3 core context, ImGui at the monitor's content scale, and the
// callbacks that need the editor state.
GLFWwindow* open_window(EditorState& s, const EditorOptions& o, bool vsync) {
  glfwSetErrorCallback([](int code, const char* msg) { std::fprintf(stderr, "GLFW error %d: %s\n", code, msg); });
  if (!glfwInit()) throw Error("", "", "cannot initialise GLFW (is there a display? set DISPLAY or run under Xvfb)");
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  GLFWwindow* win = glfwCreateWindow(o.width, o.height, "facerig", nullptr, nullptr);
  if (!win) {
    glfwTerminate();
    throw Error("", "", "cannot open an OpenGL 3.3 core window");
  }
  glfwMakeContextCurrent(win);
  glfwSwapInterval(vsync ? 1 : 0);
  gl::load(reinterpret_cast<gl::ProcLoader>(glfwGetProcAddress));
  IMGUI_CHECKVERSION();
  ImGui::CreateContext();
  ImGui::GetIO().IniFilename = nullptr;
  ImGui_ImplGlfw_InitForOpenGL(win, true);
  ImGui_ImplOpenGL3_Init("#version 330 core");
  float sx = 1, sy = 1;
  glfwGetWindowContentScale(win, &sx, &sy);
  apply_ui_scale(s, o.ui_scale > 0 ? o.ui_scale : std::max(sx, sy));
  glfwSetWindowUserPointer(win, &s);
  if (o.ui_scale <= 0)
    glfwSetWindowContentScaleCallback(win, [](GLFWwindow* w, float x, float y) {
      static_cast<EditorState*>(glfwGetWindowUserPointer(w))->pending_ui_scale = std::max(x, y);
    });
  install_input_callbacks(win);
  glfwSetScrollCallback(win, [](GLFWwindow* w, double dx, double dy) {
    ImGui_ImplGlfw_ScrollCallback(w, dx, dy);
    static_cast<EditorState*>(glfwGetWindowUserPointer(w))->queue.woken = true;
    if (ImGui::GetIO().WantCaptureMouse) return;
    static_cast<EditorState*>(glfwGetWindowUserPointer(w))->input.scroll += dy;  // zoomed at the cursor by viewport_mouse
  });
  return win;
}

void close_window(GLFWwindow* win) {
  ImGui_ImplOpenGL3_Shutdown();
  ImGui_ImplGlfw_Shutdown();
  ImGui::DestroyContext();
  glfwDestroyWindow(win);
  glfwTerminate();
}

// The bundled sample person: loaded from the cache, else trained by the pipeline in the
// background (first start only).
void start_sample_model(EditorState& s) {
  std::error_code ec;
  const fs::path cached = sample_model_path();
  if (fs::exists(cached, ec)) {
    try {
      set_model(s, std::make_unique<RigModel>(load_model(cached)), cached.string());
      return;
    } catch (const Error& e) { s.status = std::string("cached sample model unusable, rebuilding: ") + e.what(); }
  }
  s.job.start("Building the sample person's model (first start only)", [&s, cached](BackgroundJob& job) -> std::function<void()> {
    auto m = std::make_shared<RigModel>(
        build_sample_model(find_asset_dir(), cached, [&job](double p, const std::string& w) { job.set_progress(p, w); }));
    return [&s, m, cached] { set_model(s, std::make_unique<RigModel>(std::move(*m)), cached.string()); };
  });
}

void read_mouse(GLFWwindow* win, EditorState& s) {
  double x, y;
  glfwGetCursorPos(win, &x, &y);
  s.input.x = x;
  s.input.y = y;
  // The buttons come from the callbacks (ui/input.cpp), which keep a quick click.
  s.input.shift = glfwGetKey(win, GLFW_KEY_LEFT_SHIFT) == GLFW_PRESS || glfwGetKey(win, GLFW_KEY_RIGHT_SHIFT) == GLFW_PRESS;
  s.input.ctrl = glfwGetKey(win, GLFW_KEY_LEFT_CONTROL) == GLFW_PRESS || glfwGetKey(win, GLFW_KEY_RIGHT_CONTROL) == GLFW_PRESS;
}

// Handles past the training range get a ring as well as their colour (colour-blind safe).
void out_of_range_rings(const EditorState& s, const ViewGeometry& g) {
  if (!s.model || shows_person(s) || s.show_capture) return;
  const Extrapolation ex = extrapolation(*s.model, s.d);
  ImDrawList* dl = ImGui::GetBackgroundDrawList();
  for (int k = 0; k < s.model->num_controls(); ++k) {
    double px, py;
    if (ex.per_control_mm[k] > 0.5 && project(g, handle_position(s, k), px, py))
      dl->AddCircle(ImVec2(static_cast<float>(px), static_cast<float>(py)), 11.0f * s.ui_scale, IM_COL32(235, 30, 30, 255), 24, 2.5f);
  }
}

// What the renderer holds now, so that a frame uploads only what changed.
struct Shown {
  enum class What { Nothing, Model, Capture, Placeholder, Person } what = What::Nothing;
  int capture = -1, pose = -1, model = -1, person = -1;
  bool heat = false;
};

// The viewport's content: the New person panel's scan (or the fit over it) and its
// landmarks, or the capture frame, or the posed model and its handles, or the placeholder.
std::vector<Sphere> update_viewport(const EditorState& s, Renderer& renderer, Shown& shown) {
  std::vector<Sphere> spheres;
  if (shows_person(s)) {
    const auto& p = s.person;
    if (shown.what != Shown::What::Person || shown.person != p.version) {
      const double to_scan = p.fit ? 1.0 / p.fit->unit_scale : 1.0;  // everything in the scan's units
      if (p.fit) {
        renderer.set_mesh(p.fit->base.V * to_scan, p.fit->base.F);
        renderer.set_scalar(p.distance);
        renderer.set_points(p.scan->V);
      } else if (p.scan->F.rows()) {
        renderer.set_mesh(p.scan->V, p.scan->F);
        renderer.set_points(MatX3());
      } else {
        renderer.set_mesh(MatX3(), MatX3i());
        renderer.set_points(p.scan->V);
      }
      shown.what = Shown::What::Person;
      shown.person = p.version;
    }
    const double r = s.camera.distance * 0.005;
    for (const auto& l : p.landmarks)
      spheres.push_back(
          {l.p, r, l.name == landmark_vocabulary()[p.next] ? Eigen::Vector3f(1.0f, 0.85f, 0.2f) : Eigen::Vector3f(0.2f, 0.8f, 0.9f)});
  } else if (s.show_capture && s.capture_V.rows()) {
    if (shown.what != Shown::What::Capture || shown.capture != s.capture_version) {
      renderer.set_mesh(s.capture_V, s.capture_F);
      renderer.set_points(s.show_scan ? s.capture_points : MatX3());
      if (s.capture_error.size()) renderer.set_scalar(s.capture_error);
      shown.what = Shown::What::Capture;
      shown.capture = s.capture_version;
    }
  } else if (s.model) {
    if (shown.what != Shown::What::Model || shown.model != s.model_version) {
      renderer.set_mesh(s.V, s.model->base.F);
      shown.model = s.model_version;
      renderer.set_points(MatX3());
      shown.what = Shown::What::Model;
      shown.pose = s.pose_version;
      shown.heat = false;
    } else if (shown.pose != s.pose_version) {  // normals recomputed with every change
      renderer.update_positions(s.V);
      shown.pose = s.pose_version;
      shown.heat = false;
    }
    if (s.heatmap && !shown.heat) {
      renderer.set_scalar((s.V - s.model->base.V).rowwise().norm());
      shown.heat = true;
    }
    const double r = s.camera.distance * 0.006;
    const Extrapolation ex = extrapolation(*s.model, s.d);
    for (int k = 0; k < s.model->num_controls(); ++k) {
      // Its group's colour (red beyond the training data); the selected one larger, a free
      // one (following the others) smaller and paler.
      Eigen::Vector3f c = k == s.hovered ? Eigen::Vector3f(1.0f, 1.0f, 1.0f)
                                         : group_color(s.model->layout.group_index(s.model->layout.markers[s.model->controls[k]].group));
      if (ex.per_control_mm[k] > 0.5) c = Eigen::Vector3f(0.95f, 0.1f, 0.1f);
      double rk = k == s.selected ? 1.4 * r : r;
      if (following(s) && k < static_cast<int>(s.pins.size()) && s.pins[k] == 0) {
        c = 0.45f * c + Eigen::Vector3f::Constant(0.55f);
        rk *= 0.7;
      }
      spheres.push_back({handle_position(s, k), rk, c});
    }
    for (int m : s.model->layout.with_role(MarkerRole::Reference))  // drawn, never dragged
      spheres.push_back({Vec3(s.model->base_markers.P.row(m)), r * 0.6, {0.95f, 0.95f, 0.95f}});
  } else if (s.placeholder_V.rows() && shown.what != Shown::What::Placeholder) {
    renderer.set_mesh(s.placeholder_V, s.placeholder_F);
    shown.what = Shown::What::Placeholder;
  }
  return spheres;
}

void autosave(EditorState& s) {
  try {
    save_pose_document(autosave_path(), pose_document(s));
  } catch (const Error& e) { s.status = std::string("autosave failed: ") + e.what(); }
}

}  // namespace

namespace {

// Crash recovery: a marker left by a run that did not close cleanly offers the autosave.
void mark_running(EditorState& s, const EditorOptions& o) {
  std::error_code ec;
  fs::create_directories(running_marker().parent_path(), ec);
  s.offer_recovery = o.script.empty() && fs::exists(running_marker(), ec) && fs::exists(autosave_path(), ec);
  std::ofstream(running_marker()) << "facerig editor\n";
}

// Starts ImGui's frame; scripted input goes to ImGui first, as real input does (a key is
// down for one frame, its modifiers with it).
void begin_imgui_frame(EditorState& s, bool scripted) {
  ImGui_ImplOpenGL3_NewFrame();
  ImGui_ImplGlfw_NewFrame();
  if (scripted) {
    ImGuiIO& io = ImGui::GetIO();
    io.MousePos = ImVec2(static_cast<float>(s.input.x), static_cast<float>(s.input.y));
    io.MouseDown[0] = s.input.left;
    // The script is the window's only input whoever has the X focus: another window opening
    // on the display (tests run side by side) would otherwise make ImGui drop the key held.
    io.AppFocusLost = false;
    Input& in = s.input;
    if (in.key_held) io.KeysDown[in.key_held] = io.KeyCtrl = io.KeyShift = false;
    in.key_held = 0;
    if (in.key) {
      io.KeysDown[in.key] = true;
      io.KeyCtrl = in.key_ctrl;
      io.KeyShift = in.key_shift;
      in.key_held = in.key;  // released on the next frame
      in.key = 0;
    }
  }
  ImGui::NewFrame();
}

// The timeline plays in a loop.
void advance_playback(EditorState& s) {
  if (!s.playing || s.keys.size() < 2) return;
  s.time += ImGui::GetIO().DeltaTime;
  if (s.time > s.keys.back().time) s.time = s.keys.front().time;
  pose_from_timeline(s);
}

// The 3D view (the heat map where there is an error to show), then the panels over it.
void render_frame(EditorState& s, Renderer& renderer, Shown& shown, const ViewGeometry& g, int fw, int fh) {
  const std::vector<Sphere> spheres = update_viewport(s, renderer, shown);
  const bool person = shows_person(s);
  RenderOptions ro = s.render;
  ro.heatmap = s.heatmap && (person                                 ? s.person.fit.has_value()
                             : s.show_capture && s.capture_V.rows() ? s.capture_error.size() > 0
                                                                    : s.model != nullptr);
  ro.heat_max_mm = s.heat_max;
  renderer.draw(s.camera, g.w, g.h, ro, spheres, g.x0, true);
  gl::Viewport(0, 0, fw, fh);
  ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
}

}  // namespace

int run_editor(const EditorOptions& o) {
  EditorState s;
  s.export_path = default_save_path("facerig-pose.glb");
  s.timeline_path = default_save_path("facerig-timeline.glb");
  s.pose_file = default_save_path("facerig-poses.json");
  s.dialogs.backend = o.file_dialog;
  load_last_folders(s.dialogs);
  open_initial_model(s, o);
  Script script;
  if (!o.script.empty()) script = load_script(o.script);
  GLFWwindow* win = open_window(s, o, !(script.active() || o.max_frames));
  mark_running(s, o);
  if (!s.model) start_sample_model(s);

  {
    Renderer renderer;
    Shown shown;
    int frame = 0;
    auto last = std::chrono::steady_clock::now();
    while (!glfwWindowShouldClose(win) && !s.quit) {
      // Asleep while nothing moves: no script, playback, job or drag.
      wait_for_events(win, s, script.active() || o.max_frames > 0 || s.playing || s.job.busy() || s.drag.handle >= 0 || s.offer_recovery);
      if (s.pending_ui_scale > 0) {
        apply_ui_scale(s, s.pending_ui_scale);
        s.pending_ui_scale = 0;
      }
      if (const std::string err = s.job.poll(); !err.empty()) s.error = err;
      int fw, fh, ww, wh;
      glfwGetFramebufferSize(win, &fw, &fh);
      glfwGetWindowSize(win, &ww, &wh);
      const ViewGeometry g = geometry(s, fw, fh, ww);
      auto take_screenshot = [&](const std::string& path) { write_png(path, Image{fw, fh, read_pixels_rgba(fw, fh), {}}); };
      std::string pending_shot;
      if (script.active()) {  // scripts wait for the model (the sample model may be building)
        if (script.while_busy && s.job.busy()) script.saw_busy = true;
        if (script.while_busy && !s.job.busy() && script.saw_busy) script.while_busy = script.saw_busy = false;
        if (s.model && (!s.job.busy() || script.while_busy)) step_script(script, s, g, [&](const std::string& p) { pending_shot = p; });
      } else {
        read_mouse(win, s);
      }
      begin_imgui_frame(s, !o.script.empty());
      const bool imgui_wants = ImGui::GetIO().WantCaptureMouse;
      if (s.model)
        viewport_mouse(s, g, imgui_wants);
      else
        s.input.scroll = 0;
      keyboard(win, s);
      advance_playback(s);
      draw_panels(s);
      out_of_range_rings(s, g);
      ImGui::Render();
      render_frame(s, renderer, shown, g, fw, fh);
      if (!pending_shot.empty()) take_screenshot(pending_shot);
      ++frame;
      const auto now = std::chrono::steady_clock::now();
      s.frame_ms = std::chrono::duration<double, std::milli>(now - last).count();
      last = now;
      s.last_input = s.input;
      if (s.model && now - s.last_autosave > std::chrono::seconds(60)) {
        autosave(s);
        s.last_autosave = now;
      }
      if (o.max_frames > 0 && frame >= o.max_frames && !script.active() && !s.job.busy()) {
        if (!o.screenshot.empty()) {
          take_screenshot(o.screenshot);
          std::fprintf(stderr, "wrote %s (%dx%d)\n", o.screenshot.c_str(), fw, fh);
        }
        break;
      }
      if (!o.script.empty() && !script.active() && !s.job.busy()) break;
      glfwSwapBuffers(win);
      end_input_frame(win, s);
    }
  }
  s.job.cancel();
  std::error_code ec;
  if (s.model) autosave(s);
  fs::remove(running_marker(), ec);  // a clean exit: nothing to recover next time
  close_window(win);
  return 0;
}

}  // namespace facerig::ui
