#include "ui/capture_images.h"

#include <imgui.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>

#include "core/error.h"
#include "ui/render/gl.h"

namespace facerig::ui {

namespace {

// The point carrying marker m's name (the nearest within 0.5 mm), -1 when none.
int point_of_marker(const EditorState::CameraImagesView& v, int m) {
  if (!v.markers.seen[m]) return -1;
  int best = -1;
  double bd = 0.5;
  for (size_t k = 0; k < v.points.size(); ++k) {
    const double d = (v.points[k].X - Vec3(v.markers.P.row(m))).norm();
    if (d < bd) bd = d, best = static_cast<int>(k);
  }
  return best;
}

// The layout marker named on each point (-1: none).
std::vector<int> names_of_points(const EditorState::CameraImagesView& v) {
  std::vector<int> name(v.points.size(), -1);
  for (Eigen::Index m = 0; m < v.markers.P.rows(); ++m) {
    const int k = point_of_marker(v, static_cast<int>(m));
    if (k >= 0) name[k] = static_cast<int>(m);
  }
  return name;
}

int spot_point(const EditorState::CameraImagesView& v, int camera, int spot) {
  for (size_t k = 0; k < v.points.size(); ++k)
    for (const View& w : v.points[k].views)
      if (w.camera == camera && w.spot == spot) return static_cast<int>(k);
  return -1;
}

}  // namespace

void load_capture_images(EditorState& s) {
  auto& v = s.images;
  if (v.available && v.edited) save_image_markers(s);  // the frame left behind keeps its fixes
  const int keep_camera = v.camera;
  const bool keep_show = v.show, keep_names = v.all_names;
  const unsigned texture = v.texture;
  const int version = v.version;
  v = EditorState::CameraImagesView{};
  v.show = keep_show;
  v.all_names = keep_names;
  v.texture = texture;
  v.version = version;
  if (!s.session) return;
  const Session& ses = *s.session;
  const CameraImages ci = camera_images(ses);
  if (ci.version == 0) return;
  const Sequence& seq = ses.sequences[s.cap_seq];
  v.cameras = ci.cameras;
  v.camera = std::clamp(keep_camera, 0, static_cast<int>(ci.cameras.size()) - 1);
  v.rig = session_camera_rig(ses, ci);
  v.images = frame_images(ses, seq, s.cap_frame, ci);
  v.spots.resize(v.rig.cameras.size());
  for (size_t c = 0; c < v.rig.cameras.size() && c < v.images.size(); ++c) v.spots[c] = detect_spots(v.images[c], v.rig.cameras[c]);
  v.points = triangulate_spots(v.rig, v.spots);
  const auto file = image_markers_file(ses, seq, s.cap_frame);
  v.have_markers = std::filesystem::exists(file);
  v.markers = v.have_markers ? read_markers(file, ses.layout, ses.to_mm()) : MarkerFrame::unseen(static_cast<int>(ses.layout.markers.size()));
  v.seq = s.cap_seq;
  v.frame = s.cap_frame;
  v.available = true;
  ++v.version;
}

void select_image_spot(EditorState& s, double x, double y) {
  auto& v = s.images;
  v.selected = -1;
  if (!v.available) return;
  double best = 12;
  for (size_t i = 0; i < v.spots[v.camera].size(); ++i) {
    const double d = (v.spots[v.camera][i].px - Eigen::Vector2d(x, y)).norm();
    const int k = spot_point(v, v.camera, static_cast<int>(i));
    if (d < best && k >= 0) best = d, v.selected = k;
  }
  const auto names = names_of_points(v);
  if (v.selected >= 0 && names[v.selected] >= 0) v.name = names[v.selected];
}

void name_selected_point(EditorState& s, const std::string& marker) {
  auto& v = s.images;
  if (!v.available || v.selected < 0 || !s.session) return;
  const int m = s.session->layout.index_of(marker);
  if (m < 0) throw Error("", "marker", "the layout has no marker named '" + marker + "'");
  set_marker_by_hand(v.markers, m, v.points[v.selected].X);
  v.edited = true;
  s.status = marker + " set by hand on point " + std::to_string(v.selected);
}

void clear_marker_name(EditorState& s, const std::string& marker) {
  auto& v = s.images;
  if (!v.available || !s.session) return;
  const int m = s.session->layout.index_of(marker);
  if (m < 0) throw Error("", "marker", "the layout has no marker named '" + marker + "'");
  v.markers.seen[m] = 0;
  v.edited = true;
  s.status = marker + " left missing";
}

void save_image_markers(EditorState& s) {
  auto& v = s.images;
  if (!v.available || !s.session) return;
  const Session& ses = *s.session;
  const auto file = image_markers_file(ses, ses.sequences[v.seq], v.frame);
  std::filesystem::create_directories(file.parent_path());
  write_markers(file, ses.layout, v.markers, 1.0 / ses.to_mm());
  v.have_markers = true;
  v.edited = false;
  s.status = "wrote " + file.string();
}

void camera_images_section(EditorState& s) {
  auto& v = s.images;
  if (!v.available || !s.session) return;
  const Layout& layout = s.session->layout;
  ImGui::Separator();
  ImGui::TextUnformatted("Camera images");
  ImGui::Checkbox("show the image window", &v.show);
  ImGui::SameLine();
  ImGui::Checkbox("every name", &v.all_names);
  if (ImGui::BeginCombo("camera", v.cameras[v.camera].c_str())) {
    for (size_t c = 0; c < v.cameras.size(); ++c)
      if (ImGui::Selectable(v.cameras[c].c_str(), static_cast<int>(c) == v.camera)) {
        v.camera = static_cast<int>(c);
        v.selected = -1;
      }
    ImGui::EndCombo();
  }
  ImGui::Text("%zu spots here, %zu points over the cameras, %d named", v.spots[v.camera].size(), v.points.size(), v.markers.count_seen());
  if (!v.have_markers)
    ImGui::TextWrapped("No names yet for this frame: run 'facerig markers SESSION' (names by tracking), or give them here.");
  if (v.selected < 0) {
    ImGui::TextDisabled("click a spot in the image to select its point");
  } else {
    const TriangulatedPoint& p = v.points[v.selected];
    const auto names = names_of_points(v);
    ImGui::Text("point %d: %zu views, %.2f px; %s", v.selected, p.views.size(), p.rms_px,
                names[v.selected] >= 0 ? layout.markers[names[v.selected]].name.c_str() : "no name");
    if (ImGui::BeginCombo("name", layout.markers[v.name].name.c_str())) {
      for (size_t m = 0; m < layout.markers.size(); ++m)
        if (ImGui::Selectable(layout.markers[m].name.c_str(), static_cast<int>(m) == v.name)) v.name = static_cast<int>(m);
      ImGui::EndCombo();
    }
    if (ImGui::Button("Give it this name")) guarded(s, [&] { name_selected_point(s, layout.markers[v.name].name); });
    if (names[v.selected] >= 0) {
      ImGui::SameLine();
      if (ImGui::Button("Clear its name")) guarded(s, [&] { clear_marker_name(s, layout.markers[names[v.selected]].name); });
    }
  }
  if (v.edited) {
    if (ImGui::Button("Save names")) guarded(s, [&] { save_image_markers(s); });
    ImGui::SameLine();
    if (ImGui::Button("Revert")) guarded(s, [&] { load_capture_images(s); });
  }
}

void camera_images_window(EditorState& s) {
  auto& v = s.images;
  if (!v.available || !v.show || !s.session) return;
  const Image& img = v.images[v.camera];
  if (v.uploaded != v.version * 1000 + v.camera) {
    std::vector<unsigned char> shown = img.rgba;  // the UV-lit skin is dark: brightened for the eye
    for (size_t i = 0; i < shown.size(); ++i)
      if (i % 4 != 3) shown[i] = static_cast<unsigned char>(std::min(255, shown[i] * 5 / 2));
    v.texture = gl::upload_rgba_texture(v.texture, img.width, img.height, shown.data());
    v.uploaded = v.version * 1000 + v.camera;
  }
  ImGui::SetNextWindowPos(ImVec2(static_cast<float>(s.panel_width) + 12, 12), ImGuiCond_FirstUseEver);
  ImGui::SetNextWindowSize(ImVec2(660, 580), ImGuiCond_FirstUseEver);
  const std::string title = "Camera " + v.cameras[v.camera] + "###camera image";
  if (!ImGui::Begin(title.c_str(), &v.show)) {
    ImGui::End();
    return;
  }
  const ImVec2 avail = ImGui::GetContentRegionAvail();
  v.scale = std::max(0.05f, std::min(avail.x / img.width, avail.y / img.height));
  const ImVec2 origin = ImGui::GetCursorScreenPos();
  v.origin_x = origin.x;
  v.origin_y = origin.y;
  // ImGui takes a GL texture name as its pointer-sized ID.
  // NOLINTNEXTLINE(performance-no-int-to-ptr)
  ImGui::Image(reinterpret_cast<ImTextureID>(static_cast<intptr_t>(v.texture)), ImVec2(img.width * v.scale, img.height * v.scale));
  if (ImGui::IsItemClicked(ImGuiMouseButton_Left)) {
    const ImVec2 m = ImGui::GetMousePos();
    select_image_spot(s, (m.x - origin.x) / v.scale, (m.y - origin.y) / v.scale);
  }
  const ImVec2 mouse = ImGui::GetMousePos();
  const bool over = ImGui::IsItemHovered();
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const auto names = names_of_points(v);
  const Layout& layout = s.session->layout;
  for (size_t i = 0; i < v.spots[v.camera].size(); ++i) {
    const Eigen::Vector2d& px = v.spots[v.camera][i].px;
    const ImVec2 c(origin.x + static_cast<float>(px.x()) * v.scale, origin.y + static_cast<float>(px.y()) * v.scale);
    const int k = spot_point(v, v.camera, static_cast<int>(i));
    const int m = k >= 0 ? names[k] : -1;
    const bool selected = k >= 0 && k == v.selected;
    const ImU32 colour = selected ? IM_COL32(255, 220, 40, 255) : m >= 0 ? IM_COL32(90, 255, 90, 255) : IM_COL32(255, 70, 70, 255);
    dl->AddCircle(c, selected ? 9.f : 6.f, colour, 0, selected ? 2.5f : 1.f);
    const bool hovered = over && std::hypot(mouse.x - c.x, mouse.y - c.y) < 8;
    if (m >= 0 && (v.all_names || selected || hovered)) dl->AddText(ImVec2(c.x + 7, c.y - 6), colour, layout.markers[m].name.c_str());
  }
  ImGui::End();
}

}  // namespace facerig::ui
