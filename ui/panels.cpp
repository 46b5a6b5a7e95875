#include "ui/panels.h"

#include "core/io/landmarks.h"

#include <imgui.h>
#include <imgui_stdlib.h>

#include <thread>

#include "core/error.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/face/face_model.h"
#include "core/io/livelink.h"
#include "core/model/arkit.h"
#include "core/pipeline/build_rig.h"
#include "core/register/session_register.h"
#include "core/strings.h"
#include "ui/capture_images.h"
#include "ui/render/scene.h"
#include "ui/sample_person.h"

namespace facerig::ui {

namespace {

// Worker threads for long jobs: one core is left to the UI so that it keeps drawing.
int job_threads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency()) - 1); }

// Whether s.cap_seq, s.cap_frame name a frame of the open session.
bool capture_frame_exists(const EditorState& s) {
  if (!s.session || s.cap_seq < 0 || s.cap_seq >= static_cast<int>(s.session->sequences.size())) return false;
  const auto& frames = s.session->sequences[s.cap_seq].frames;
  return s.cap_frame >= 0 && s.cap_frame < static_cast<int>(frames.size());
}

// A panel's header (a script clicks "header:LABEL"); true while the panel is open.
bool panel_header(EditorState& s, const char* label, ImGuiTreeNodeFlags flags = 0) {
  const bool open = ImGui::CollapsingHeader(label, flags);
  remember_target(s.targets, std::string("header:") + label);
  return open;
}

// A button a script can click: its centre is kept under its label.
bool button(EditorState& s, const char* label) {
  const bool pressed = ImGui::Button(label);
  remember_target(s.targets, label);
  return pressed;
}

// A path field with a "..." button beside it that asks with a dialog of `kind`; the path
// chosen goes into the field, then `then` runs (opening or writing it).
void path_field(EditorState& s, const char* label, std::string& value, const FileKind& kind, const std::function<void()>& then) {
  ImGui::PushID(kind.id.c_str());  // the kinds are unique; labels ("file") are not
  const float button = ImGui::CalcTextSize("...").x + 2 * ImGui::GetStyle().FramePadding.x;
  ImGui::SetNextItemWidth(ImGui::CalcItemWidth() - button - ImGui::GetStyle().ItemInnerSpacing.x);
  ImGui::InputText("##path", &value);
  ImGui::SameLine(0, ImGui::GetStyle().ItemInnerSpacing.x);
  if (ImGui::Button("..."))
    ask_for_path(s, kind, value, [&s, &value, then](const std::string& path) {
      value = path;
      guarded(s, then);
    });
  remember_target(s.targets, "browse:" + kind.id);
  s.path_fields[kind.id] = &value;
  if (ImGui::IsItemHovered()) ImGui::SetTooltip("%s", kind.title.c_str());
  ImGui::SameLine(0, ImGui::GetStyle().ItemInnerSpacing.x);
  ImGui::TextUnformatted(label);
  ImGui::PopID();
}

// Under a field whose file failed to open: what the panel still shows, so that it never
// passes for the file the field names.
void shown_file_note(const std::string& shown, const std::string& field) {
  if (shown.empty() || shown == field) return;
  ImGui::PushStyleColor(ImGuiCol_Text, ImVec4(1, 0.75f, 0.2f, 1));
  ImGui::TextWrapped("Showing %s (the field names another file, not opened)", shown.c_str());
  ImGui::PopStyleColor();
}

// "Save as...": a save dialog of `kind`, then `save` on the path chosen (kept in `value`).
void save_as_button(EditorState& s, std::string& value, const FileKind& kind, const std::function<void()>& save) {
  ImGui::PushID(kind.id.c_str());
  if (ImGui::Button((kind.title + "...").c_str()))
    ask_for_path(s, kind, value, [&s, &value, save](const std::string& path) {
      value = path;
      guarded(s, save);
    });
  remember_target(s.targets, "save-as:" + kind.id);
  ImGui::PopID();
}

void model_panel(EditorState& s) {
  if (!panel_header(s, "Model", ImGuiTreeNodeFlags_DefaultOpen)) return;
  if (s.model) {
    const RigModel& m = *s.model;
    ImGui::TextWrapped("%s", s.model_path.c_str());
    ImGui::Text("%d vertices, %d controls, %s", m.base.num_vertices(), m.num_controls(), to_string(m.method()));
    ImGui::TextWrapped("trained on %d frames (%s), train RMS %.3f mm", m.summary.frames, m.summary.source.c_str(), m.summary.train_rms_mm);
  }
  const auto open = [&s] { set_model(s, std::make_unique<RigModel>(load_model(s.model_file_path)), s.model_file_path); };
  const auto save = [&s] {
    if (!s.model) throw Error("", "Save model", "no model to save yet");
    require_parent_folder(s.model_file_path);
    save_model(s.model_file_path, *s.model);
    s.status = "saved " + s.model_file_path;
  };
  path_field(s, "file", s.model_file_path, {"model", "Open model", DialogMode::Open, {".facerig"}}, open);
  if (button(s, "Open model") && !s.model_file_path.empty()) guarded(s, open);
  ImGui::SameLine();
  if (button(s, "Save model") && !s.model_file_path.empty()) guarded(s, save);
  ImGui::SameLine();
  save_as_button(s, s.model_file_path, {"model", "Save model as", DialogMode::Save, {".facerig"}}, save);
}

// The controls: name (select), pinned or free (a click toggles), distance past the range.
void controls_table(EditorState& s, const Extrapolation& ex) {
  const RigModel& m = *s.model;
  if (!ImGui::BeginTable("controls", 3)) return;
  ImGui::TableSetupColumn("control", ImGuiTableColumnFlags_WidthStretch);
  ImGui::TableSetupColumn("pin", ImGuiTableColumnFlags_WidthFixed, 90.0f * s.ui_scale);
  ImGui::TableSetupColumn("range", ImGuiTableColumnFlags_WidthFixed, 70.0f * s.ui_scale);
  for (int k = 0; k < m.num_controls(); ++k) {
    ImGui::PushID(k);
    ImGui::TableNextRow();
    ImGui::TableNextColumn();
    const std::string& name = m.layout.markers[m.controls[k]].name;
    if (ImGui::Selectable(name.c_str(), s.selected == k)) s.selected = k;
    ImGui::TableNextColumn();
    if (following(s)) {
      if (ImGui::SmallButton(pin_label(s.pins[k]).c_str())) toggle_pin(s, k);
    } else {
      ImGui::TextDisabled("pinned");
    }
    ImGui::TableNextColumn();
    if (ex.per_control_mm[k] > 0)
      ImGui::TextColored(ImVec4(1, 0.4f, 0.3f, 1), "+%.1f mm", ex.per_control_mm[k]);
    else
      ImGui::TextDisabled("in range");
    ImGui::PopID();
  }
  ImGui::EndTable();
}

void pose_panel(EditorState& s) {
  if (!s.model || !panel_header(s, "Pose", ImGuiTreeNodeFlags_DefaultOpen)) return;
  const RigModel& m = *s.model;
  ImGui::Checkbox("Mirror left/right", &s.mirror);
  ImGui::SameLine();
  if (ImGui::Checkbox("Soft limits", &s.soft_limits)) update_pose(s);
  if (s.soft_limits) ImGui::SliderFloat("margin (mm)", &s.soft_margin_mm, 0.0f, 10.0f);
  if (!m.prior.empty()) {
    if (ImGui::Checkbox("Follow", &s.follow) && s.follow) {
      push_undo(s);
      refollow(s);
    }
    if (ImGui::IsItemHovered())
      ImGui::SetTooltip("Free handles follow what the face learnt while you drag another (Ctrl+click a handle to pin or free it)");
    ImGui::SameLine();
    if (ImGui::Button("Pin all")) pin_all(s, true);
    ImGui::SameLine();
    if (ImGui::Button("Free all")) pin_all(s, false);
  } else {
    ImGui::TextDisabled("This model has no prior: every handle stays where it is put.");
  }
  const Extrapolation ex = extrapolation(m, s.d);
  ImGui::TextWrapped("Distance to the nearest training frame: %.2f mm per control", ex.nearest_frame_mm);
  // A fixed area: the warning comes and goes without moving anything below it.
  ImGui::BeginChild("range warning", ImVec2(0, 3 * ImGui::GetTextLineHeightWithSpacing()), false, ImGuiWindowFlags_NoScrollbar);
  if (ex.outside)
    ImGui::TextWrapped(
        "! Outside the training range: the model continues its learned motion and the skin follows the handles "
        "(ringed in red)");
  ImGui::EndChild();
  controls_table(s, ex);
  if (s.selected >= 0 && s.selected < m.num_controls()) {
    const int k = s.selected;
    // Where the handle is drawn: a free axis shows where the skin took it.
    const Vec3 shown = drawn_displacement(s, k);
    float v[3] = {float(shown.x()), float(shown.y()), float(shown.z())};
    const float before[3] = {v[0], v[1], v[2]};
    if (ImGui::InputFloat3("x y z (mm)", v, "%.2f"))  // typed straight in, no Ctrl+click first
      for (int a = 0; a < 3; ++a)
        if (v[a] != before[a]) set_control_axis(s, k, a, v[a]);  // the axis typed is pinned
    if (ImGui::IsItemActivated()) push_undo(s);
  }
  if (button(s, "Reset pose")) {
    push_undo(s);
    s.d.setZero();
    if (following(s)) std::fill(s.pins.begin(), s.pins.end(), 0);
    update_pose(s);
  }
  ImGui::SameLine();
  if (ImGui::Button("Undo")) undo(s);
  ImGui::SameLine();
  if (ImGui::Button("Redo")) redo(s);
  ImGui::PushStyleColor(ImGuiCol_Text, ImGui::GetStyle().Colors[ImGuiCol_TextDisabled]);
  ImGui::TextWrapped("Drag a handle; Shift+drag moves it in depth; Ctrl+click pins or frees it. Ctrl+Z / Ctrl+Shift+Z undo, redo.");
  ImGui::PopStyleColor();
}

void poses_panel(EditorState& s) {
  if (!s.model || !panel_header(s, "Pose library")) return;
  ImGui::InputText("name", &s.pose_name);
  if (ImGui::Button("Save current pose")) s.poses.push_back({s.pose_name, drawn_pose(s)});
  for (size_t i = 0; i < s.poses.size(); ++i) {
    ImGui::PushID(static_cast<int>(i));
    if (ImGui::Button("load")) {
      push_undo(s);
      s.d = s.poses[i].d;
      std::fill(s.pins.begin(), s.pins.end(), 7);  // a whole pose, as it was saved
      update_pose(s);
    }
    ImGui::SameLine();
    ImGui::TextUnformatted(s.poses[i].name.c_str());
    ImGui::PopID();
  }
  ImGui::Separator();
  ImGui::TextUnformatted("Presets from the training data:");
  // As many buttons a row as the panel holds: none cut at its edge.
  const float right = ImGui::GetWindowPos().x + ImGui::GetWindowContentRegionMax().x;
  for (size_t i = 0; i < s.presets.size(); ++i) {
    ImGui::PushID(1000 + static_cast<int>(i));
    if (ImGui::SmallButton(s.presets[i].name.c_str())) {
      push_undo(s);
      s.d = s.presets[i].d;
      std::fill(s.pins.begin(), s.pins.end(), 7);
      update_pose(s);
    }
    if (i + 1 < s.presets.size()) {
      const float next = ImGui::CalcTextSize(s.presets[i + 1].name.c_str()).x + 2 * ImGui::GetStyle().FramePadding.x;
      if (ImGui::GetItemRectMax().x + ImGui::GetStyle().ItemSpacing.x + next <= right) ImGui::SameLine();
    }
    ImGui::PopID();
  }
  const auto save = [&s] {
    require_parent_folder(s.pose_file);
    save_pose_document(s.pose_file, pose_document(s));
    s.status = "saved " + s.pose_file;
  };
  const auto load = [&s] {
    const PoseDocument doc = load_pose_document(s.pose_file, *s.model);
    push_undo(s);
    s.poses = doc.poses;
    s.keys = doc.keys;
    s.d = doc.current;
    s.pins = doc.pins;
    update_pose(s);
  };
  path_field(s, "file", s.pose_file, {"poses", "Load poses", DialogMode::Open, {".json"}}, load);
  if (button(s, "Save poses + timeline")) guarded(s, save);
  ImGui::SameLine();
  if (ImGui::Button("Load")) guarded(s, load);
  ImGui::SameLine();
  save_as_button(s, s.pose_file, {"poses", "Save as", DialogMode::Save, {".json"}}, save);
}

// A performance's ARKit curves as the timeline (core's take_keyframes, as `facerig drive`
// poses them), replacing its keys; undo keeps the pose, the keys are the take's.
void import_take(EditorState& s, const std::string& path) {
  const LiveLinkTake take = read_livelink_take(path);
  const ArkitControls ac = arkit_controls(*s.model, find_asset_dir(), take.shapes);
  s.keys = take_keyframes(ac, take, 0.2);
  s.time = 0;
  s.take_note = std::to_string(take.weights.rows()) + " tracked rows (" + std::to_string(take.lost) + " lost) as " +
                std::to_string(s.keys.size()) + " keyframes over " + std::to_string(std::lround(s.keys.back().time)) + " s" +
                (ac.silent.empty() ? "" : "; no control moves with " + join(ac.silent, ", "));
  s.status = "imported " + path;
}

void timeline_panel(EditorState& s) {
  if (!s.model || !panel_header(s, "Timeline")) return;
  float t = static_cast<float>(s.time);
  const float end = s.keys.empty() ? 5.0f : std::max(1.0f, float(s.keys.back().time));
  if (ImGui::SliderFloat("time (s)", &t, 0.0f, end)) {
    s.time = t;
    if (s.keys.size() >= 2) pose_from_timeline(s);
  }
  // A mark under the slider at every keyframe.
  const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
  const float width = ImGui::CalcItemWidth(), pad = ImGui::GetStyle().GrabMinSize * 0.5f;
  for (const Keyframe& k : s.keys) {
    const float x = lo.x + pad + (width - 2 * pad) * static_cast<float>(k.time / end);
    ImGui::GetWindowDrawList()->AddTriangleFilled(ImVec2(x, hi.y - 5), ImVec2(x - 4, hi.y + 2), ImVec2(x + 4, hi.y + 2),
                                                  IM_COL32(255, 200, 60, 255));
  }
  if (ImGui::Button("Set keyframe")) {
    std::erase_if(s.keys, [&](const Keyframe& k) { return std::abs(k.time - s.time) < 1e-3; });
    s.keys.push_back({s.time, drawn_pose(s)});
    std::sort(s.keys.begin(), s.keys.end(), [](const Keyframe& a, const Keyframe& b) { return a.time < b.time; });
  }
  ImGui::SameLine();
  if (button(s, s.playing ? "Stop" : "Play")) s.playing = !s.playing;
  ImGui::SameLine();
  if (ImGui::Button("Clear")) s.keys.clear();
  ImGui::Text("%zu keyframes", s.keys.size());
  const auto import = [&s] { import_take(s, s.take_path); };
  path_field(s, "take", s.take_path, {"take", "Import a Live Link Face take", DialogMode::Open, {".csv"}}, import);
  if (button(s, "Import take as keyframes")) guarded(s, import);
  if (ImGui::IsItemHovered())
    ImGui::SetTooltip("A Live Link Face CSV: its ARKit curves drive the controls (as facerig drive), thinned to 0.2 mm");
  if (!s.take_note.empty()) ImGui::TextWrapped("%s", s.take_note.c_str());
}

void export_panel(EditorState& s) {
  if (!s.model || !panel_header(s, "Export")) return;
  const auto pose = [&s] {
    require_parent_folder(s.export_path);
    export_pose(s.export_path, *s.model, s.V, std::filesystem::path(s.model_path).filename().string(), "posed in the facerig editor");
    s.status = "exported " + s.export_path;
  };
  const auto timeline = [&s] {
    require_parent_folder(s.timeline_path);
    export_timeline_gltf(s.timeline_path, *s.model, s.keys);
    s.status = "exported " + s.timeline_path;
  };
  path_field(s, "pose file", s.export_path, {"export", "Export pose", DialogMode::Save, {".glb", ".gltf", ".obj", ".ply"}}, pose);
  if (button(s, "Export pose (.glb/.obj/.ply)")) guarded(s, pose);
  path_field(s, "timeline file", s.timeline_path, {"timeline", "Export timeline", DialogMode::Save, {".glb", ".gltf"}}, timeline);
  if (button(s, "Export timeline as glTF animation")) guarded(s, timeline);
}

// The whole pipeline in one job (core's build_rig, as `facerig build`): markers from the
// images where there are some, registration, search, training; the rig is then loaded.
void start_build(EditorState& s) {
  const std::filesystem::path dir = s.session->dir;
  BuildOptions bo;
  bo.out = default_save_path(dir.filename().string() + ".facerig");
  std::error_code ec;
  for (int k = 2; std::filesystem::exists(bo.out, ec); ++k)  // an earlier rig stays
    bo.out = default_save_path(dir.filename().string() + "-" + std::to_string(k) + ".facerig");
  bo.reg.jobs = bo.markers.threads = bo.search.jobs = bo.train.threads = job_threads();
  bo.search.use_truth = bo.train.data.use_truth = s.train_use_truth;
  bo.train.method = static_cast<Method>(s.train_method);
  s.job.start("Building the rig", [&s, dir, bo](BackgroundJob& job) -> std::function<void()> {
    const BuildReport r = build_rig(
        dir, bo, [&job](const std::string& stage, double f, const std::string& detail) { job.set_progress(f, stage + ": " + detail); },
        job.cancel_flag());
    auto m = std::make_shared<RigModel>(load_model(bo.out));
    auto ses = std::make_shared<Session>(read_session(dir));  // its frames may point to new markers now
    return [&s, r, m, ses, bo] {
      s.session = std::move(*ses);
      s.registration = r.registration;
      s.train_controls = join(r.controls, ",");
      s.build_summary.clear();
      for (const auto& st : r.stages) s.build_summary += st.name + " (" + std::to_string(std::lround(st.seconds)) + " s): " + st.summary + "\n";
      set_model(s, std::make_unique<RigModel>(std::move(*m)), bo.out.string());
      s.model_file_path = bo.out.string();
      s.show_capture = false;
      s.status = "built " + bo.out.string();
    };
  });
}

void capture_panel(EditorState& s) {
  if (!panel_header(s, "Capture")) return;
  const auto open = [&s] { open_capture_session(s, s.session_path); };
  path_field(s, "session", s.session_path, {"session", "Open session folder", DialogMode::Folder, {}}, open);
  if (button(s, "Open session")) guarded(s, open);
  if (!s.session) return;
  shown_file_note(s.session_dir, s.session_path);
  const Session& ses = *s.session;
  ImGui::Text("%zu sequences, %zu frames", ses.sequences.size(), ses.frame_count());
  if (!capture_frame_exists(s)) {
    ImGui::TextWrapped(
        "No frames to show yet: this session holds the person's base mesh only. Record sequences into it "
        "(docs/capture-format.md), then open it again.");
    return;
  }
  ImGui::Checkbox("Show capture in the viewport", &s.show_capture);
  ImGui::SameLine();
  if (ImGui::Checkbox("scan points", &s.show_scan)) ++s.capture_version;
  const char* cur = ses.sequences[s.cap_seq].name.c_str();
  if (ImGui::BeginCombo("sequence", cur)) {
    for (size_t i = 0; i < ses.sequences.size(); ++i)
      if (ImGui::Selectable(ses.sequences[i].name.c_str(), static_cast<int>(i) == s.cap_seq)) {
        s.cap_seq = static_cast<int>(i);
        s.cap_frame = 0;
        guarded(s, [&] { load_capture_frame(s); });
      }
    ImGui::EndCombo();
  }
  const int nfr = static_cast<int>(ses.sequences[s.cap_seq].frames.size());
  if (ImGui::SliderInt("frame", &s.cap_frame, 0, nfr - 1)) guarded(s, [&] { load_capture_frame(s); });
  ImGui::TextUnformatted(ses.sequences[s.cap_seq].frames[s.cap_frame].label.c_str());
  if (s.capture_error.size()) ImGui::TextWrapped("registration error to truth: mean %.3f mm (Heatmap shows it)", s.capture_error.mean());
  camera_images_section(s);
  if (button(s, "Register session") && !s.job.busy()) {
    const Session copy = ses;
    s.job.start("Registering frames", [&s, copy](BackgroundJob& job) -> std::function<void()> {
      SessionRegisterOptions ro;
      ro.jobs = job_threads();
      const SessionRegisterReport r = register_session(
          copy, ro, [&job](int d, int t) { job.set_progress(double(d) / t, std::to_string(d) + "/" + std::to_string(t) + " frames"); },
          job.cancel_flag());
      return [&s, r] {
        s.status = "registered " + std::to_string(r.done) + ", kept " + std::to_string(r.kept) + ", refused " + std::to_string(r.failed);
        s.registration = r;
        guarded(s, [&] { load_capture_frame(s); });
      };
    });
  }
  ImGui::SameLine();
  if (button(s, "Build the rig") && !s.job.busy()) start_build(s);
  if (ImGui::IsItemHovered())
    ImGui::SetTooltip("Markers from the images (where there are some), registration, the control search and training in one go; "
                      "the rig is saved in your home folder and loaded. Finished stages are kept.");
  if (!s.build_summary.empty()) ImGui::TextWrapped("%s", s.build_summary.c_str());
  // What the last run flagged or refused, a click away from the frame itself.
  if (s.registration) {
    const SessionRegisterReport& r = *s.registration;
    for (const auto& w : r.warnings) ImGui::TextColored(ImVec4(1, 0.75f, 0.2f, 1), "%s", w.c_str());
    int listed = 0;
    for (const auto& fr : r.frames) listed += fr.status == "failed" || !fr.flags.empty();
    if (listed && ImGui::TreeNode("registration", "%d frame(s) flagged or refused", listed)) {
      for (const auto& fr : r.frames) {
        if (fr.status != "failed" && fr.flags.empty()) continue;
        std::string what = fr.status == "failed" ? "refused" : "";
        for (const auto& f : fr.flags) what += (what.empty() ? "" : ", ") + f;
        const std::string label =
            fr.sequence + " " + std::to_string(fr.frame) + ": " + what + "##" + fr.sequence + std::to_string(fr.frame);
        if (ImGui::Selectable(label.c_str())) {
          const int q = ses.sequence_index(fr.sequence);
          if (q >= 0) {
            s.cap_seq = q;
            s.cap_frame = fr.frame;
            guarded(s, [&] { load_capture_frame(s); });
          }
        }
        if (ImGui::IsItemHovered())
          ImGui::SetTooltip("%s", (fr.status == "failed" ? fr.error : fr.warnings.empty() ? std::string() : fr.warnings.back()).c_str());
      }
      ImGui::TreePop();
    }
  }
}

// A vocabulary name with where it is on the face, for lists and tooltips.
std::string landmark_label(const std::string& name) {
  const std::string d = landmark_description(name);
  return d.empty() ? name + "  (layout marker, assets/layout.json)" : name + "  " + d;
}

// A row's name: a combo over the vocabulary, each entry saying where it is.
void landmark_name_combo(EditorState& s, int row) {
  const std::string& name = s.person.landmarks[row].name;
  ImGui::SetNextItemWidth(-1);
  if (ImGui::BeginCombo("##name", name.empty() ? "(name it)" : name.c_str(), ImGuiComboFlags_HeightLarge)) {
    for (const auto& v : landmark_vocabulary())
      if (ImGui::Selectable(landmark_label(v).c_str(), v == name)) rename_person_landmark(s, row, v);
    ImGui::EndCombo();
  }
  if (!name.empty() && ImGui::IsItemHovered()) ImGui::SetTooltip("%s", landmark_label(name).c_str());
}

// The landmarks: name, position, remove. Rows of a file that names none start unnamed; a
// preset names them all in order, each row's combo one at a time.
void landmark_table(EditorState& s) {
  auto& p = s.person;
  const int unnamed = static_cast<int>(std::count_if(p.landmarks.begin(), p.landmarks.end(), [](const Landmark& l) { return l.name.empty(); }));
  if (unnamed) {
    ImGui::TextColored(ImVec4(1, 0.75f, 0.2f, 1), "%d of %zu rows have no name: name them in order with a preset, or one by one", unnamed,
                       p.landmarks.size());
    bool any = false;
    for (const auto& pr : landmark_presets())
      if (pr.names.size() == p.landmarks.size()) {
        if (ImGui::Button(pr.label.c_str())) guarded(s, [&] { name_person_landmarks(s, pr.id); });
        remember_target(s.targets, "preset:" + pr.id);
        ImGui::SameLine();
        any = true;
      }
    if (!any) ImGui::TextDisabled("(no preset has %zu rows)", p.landmarks.size());
    ImGui::NewLine();
  }
  if (p.landmarks.empty() || !ImGui::BeginTable("landmarks", 3, ImGuiTableFlags_RowBg)) return;
  ImGui::TableSetupColumn("name", ImGuiTableColumnFlags_WidthStretch);
  ImGui::TableSetupColumn("x y z", ImGuiTableColumnFlags_WidthFixed, 150.0f * s.ui_scale);
  ImGui::TableSetupColumn("", ImGuiTableColumnFlags_WidthFixed, 20.0f * s.ui_scale);
  int remove = -1;
  for (int k = 0; k < static_cast<int>(p.landmarks.size()); ++k) {
    ImGui::PushID(k);
    ImGui::TableNextRow();
    ImGui::TableNextColumn();
    landmark_name_combo(s, k);
    ImGui::TableNextColumn();
    const Vec3& x = p.landmarks[k].p;
    ImGui::Text("%.1f %.1f %.1f", x.x(), x.y(), x.z());
    ImGui::TableNextColumn();
    if (ImGui::SmallButton("x")) remove = k;
    ImGui::PopID();
  }
  ImGui::EndTable();
  if (remove >= 0) remove_person_landmark_at(s, remove);
}

// Placing landmarks by clicking on the scan: which name the next click gives, and where it is.
void landmark_placing(EditorState& s) {
  auto& p = s.person;
  ImGui::Checkbox("click on the scan to place", &p.placing);
  const auto& voc = landmark_vocabulary();
  if (ImGui::BeginCombo("next", voc[p.next].c_str(), ImGuiComboFlags_HeightLarge)) {
    for (size_t k = 0; k < voc.size(); ++k)
      if (ImGui::Selectable(landmark_label(voc[k]).c_str(), static_cast<int>(k) == p.next)) p.next = static_cast<int>(k);
    ImGui::EndCombo();
  }
  ImGui::PushStyleColor(ImGuiCol_Text, ImGui::GetStyle().Colors[ImGuiCol_TextDisabled]);
  ImGui::TextWrapped("%s", landmark_label(voc[p.next]).c_str());
  ImGui::PopStyleColor();
  if (ImGui::Button("Undo landmark (Ctrl+Z while placing)")) undo_person_landmark(s);
}

// What the fit gave, its warnings, and where to save the new session.
void person_fit_result(EditorState& s) {
  auto& p = s.person;
  const FitBaseResult& r = *p.fit;
  ImGui::TextWrapped(
      "units %s%s, scale %.3f; scan to face median %.2f mm (p95 %.2f); landmarks RMS %.2f mm; "
      "%d triangles turned over; %.1f s. The heatmap is each vertex's distance to the scan (a turned triangle's corners at "
      "its top colour).",
      r.units.c_str(), r.units_detected ? " (detected)" : "", r.scale, r.scan_median_mm, r.scan_p95_mm, r.landmark_rms_mm, r.flipped,
      r.seconds);
  for (const auto& n : r.notes)
    if (n.rfind("warning:", 0) == 0) ImGui::TextColored(ImVec4(1, 0.75f, 0.2f, 1), "%s", n.c_str());
  const auto save = [&s] { save_person(s, s.person.out_dir); };
  path_field(s, "session folder", p.out_dir, {"person-session", "Save the new session as", DialogMode::Save, {}}, save);
  if (button(s, "Save session")) guarded(s, save);
}

// A new person's base mesh from a neutral scan and landmarks (facerig fit-base).
void person_panel(EditorState& s) {
  if (s.person.reveal) ImGui::SetNextItemOpen(true);
  s.person.reveal = false;
  s.person.panel_open = panel_header(s, "New person");  // closed: the viewport shows the rig again
  if (!s.person.panel_open) return;
  auto& p = s.person;
  ImGui::TextWrapped("A neutral scan and at least 5 landmarks (docs/landmarks.md) make the person's base mesh and a new session.");
  const auto open = [&s] { open_person_scan(s, s.person.scan_path); };
  path_field(s, "scan", p.scan_path, {"scan", "Open scan", DialogMode::Open, {".ply", ".obj", ".glb", ".gltf"}}, open);
  if (button(s, "Open scan")) guarded(s, open);
  if (!p.scan) return;
  ImGui::SameLine();
  ImGui::Checkbox("show in the viewport", &p.show);
  shown_file_note(p.scan_file, p.scan_path);
  ImGui::Text("%d points, %d triangles", p.scan->num_vertices(), p.scan->num_faces());
  const auto load = [&s] { load_person_landmarks(s, s.person.landmarks_path); };
  const auto save = [&s] {
    write_landmarks(s.person.landmarks_path, s.person.landmarks);
    s.status = "wrote " + s.person.landmarks_path;
  };
  path_field(s, "landmarks", p.landmarks_path, {"landmarks", "Load landmarks", DialogMode::Open, {".csv"}}, load);
  if (button(s, "Load landmarks")) guarded(s, load);
  ImGui::SameLine();
  if (button(s, "Save landmarks")) guarded(s, save);
  ImGui::SameLine();
  save_as_button(s, p.landmarks_path, {"landmarks", "Save as", DialogMode::Save, {".csv"}}, save);
  landmark_placing(s);
  landmark_table(s);
  const char* units[] = {"detect", "mm", "cm", "m"};
  int u = p.units.empty() ? 0 : p.units == "mm" ? 1 : p.units == "cm" ? 2 : 3;
  if (ImGui::Combo("scan units", &u, units, 4)) p.units = u == 0 ? "" : units[u];
  if (button(s, "Fit base mesh") && !s.job.busy()) guarded(s, [&] { start_person_fit(s); });
  if (p.fit) person_fit_result(s);
}

// Per label: the model beside its two baselines, and where it is worse than one, that it is.
void evaluation_table(const EvalReport& r) {
  const bool truth = std::isfinite(r.overall.model.truth_mean_mm);
  ImGui::TextWrapped("%s per expression (mm), leave one sequence out:",
                     truth ? "Mean vertex error to the truth" : "Median scan error E(t)");
  int worse = 0;
  if (ImGui::BeginTable("evaluation", 4, ImGuiTableFlags_RowBg | ImGuiTableFlags_SizingStretchProp)) {
    for (const char* h : {"label", "model", "biharmonic", "no motion"}) ImGui::TableSetupColumn(h);
    ImGui::TableHeadersRow();
    auto row = [&](const EvalSummary& e) {
      const auto pick = [&](const Reconstruction& x) { return truth ? x.truth_mean_mm : x.scan_median_mm; };
      const double m = pick(e.model), b = pick(e.biharmonic), n = pick(e.no_motion);
      const bool bad = m > b || m > n;
      worse += bad;
      ImGui::TableNextRow();
      ImGui::TableNextColumn();
      ImGui::TextUnformatted(e.label.empty() ? "(all)" : e.label.c_str());
      ImGui::TableNextColumn();
      if (bad)
        ImGui::TextColored(ImVec4(1, 0.4f, 0.3f, 1), "%.3f !", m);
      else
        ImGui::Text("%.3f", m);
      ImGui::TableNextColumn();
      ImGui::Text("%.3f", b);
      ImGui::TableNextColumn();
      ImGui::Text("%.3f", n);
    };
    for (const auto& e : r.per_label) row(e);
    row(r.overall);
    ImGui::EndTable();
  }
  if (worse) ImGui::TextColored(ImVec4(1, 0.4f, 0.3f, 1), "! %d row(s): the model is worse than a baseline there", worse);
}

void training_panel(EditorState& s) {
  if (!panel_header(s, "Training")) return;
  if (!s.session) {
    ImGui::TextDisabled("open a session in Capture first");
    return;
  }
  const Session ses = *s.session;
  if (button(s, "Search control points (511 combinations)") && !s.job.busy())
    s.job.start("Control-point search", [&s, ses](BackgroundJob& job) -> std::function<void()> {
      SearchOptions o;
      o.use_truth = s.train_use_truth;
      o.jobs = job_threads();
      const SearchResult r = search_controls(
          ses, o, [&job](int d, int t) { job.set_progress(double(d) / t, std::to_string(d) + "/" + std::to_string(t)); },
          job.cancel_flag());
      return [&s, r, ses] {
        s.search = r;
        const std::string before = s.train_controls;
        s.train_controls = join(group_names(ses.layout, r.recommended.groups), ",");
        char why[200];
        std::snprintf(why, sizeof why, "%d points, E(H) %.3f mm: the fewest within %.0f %% of the best with at most %d",
                      r.recommended.points, r.recommended.error_mm, 100 * SearchOptions{}.tolerance, SearchOptions{}.max_points);
        s.search_note = "The search chose " + s.train_controls + " (" + why + ")" +
                        (before != s.train_controls ? "; it replaced " + before + " in the controls field" : "");
      };
    });
  if (s.search) {
    std::vector<float> e;
    for (const auto& c : s.search->best_per_points) e.push_back(static_cast<float>(c.error_mm));
    ImGui::TextUnformatted("Best E(H) (mm) against the number of points:");
    ImGui::SetNextItemWidth(-1);
    ImGui::PlotLines("##best", e.data(), static_cast<int>(e.size()), 0, nullptr, 0.0f, FLT_MAX, ImVec2(0, 70));
    ImGui::TextWrapped("%s", s.search_note.c_str());
  }
  const char* methods[] = {"svr", "svr-fast", "krr", "linear"};
  ImGui::Combo("method", &s.train_method, methods, 4);
  ImGui::InputText("controls", &s.train_controls);
  ImGui::Checkbox("train on truth (synthetic sessions)", &s.train_use_truth);
  auto options = [&s]() {
    TrainOptions to;
    to.method = static_cast<Method>(s.train_method);
    to.data.use_truth = s.train_use_truth;
    to.threads = job_threads();
    return to;
  };
  if (button(s, "Train and load") && !s.job.busy()) {
    TrainOptions to = options();
    const std::string groups = s.train_controls;
    s.job.start("Training", [&s, ses, to, groups](BackgroundJob& job) mutable -> std::function<void()> {
      const std::vector<std::string> names = split_list(groups);
      to.cancel = job.cancel_flag();
      job.set_progress(0.05, "reading the training frames");
      // Each stage's line as it starts; the share of the bar is a rough guide (the cross
      // validation and the fit take most of the time).
      auto m = std::make_shared<RigModel>(train_model(ses, controls_from_groups(ses.layout, names), to, [&job](const std::string& line) {
        job.set_progress(std::min(0.9, job.progress() + 0.1), line);
      }));
      return [&s, m] {
        set_model(s, std::make_unique<RigModel>(std::move(*m)), "(trained in the editor)");
        s.show_capture = false;
      };
    });
  }
  if (button(s, "Evaluate (leave one sequence out)") && !s.job.busy()) {
    EvalOptions eo;
    eo.train = options();
    const std::string groups = s.train_controls;
    s.job.start("Evaluation", [&s, ses, eo, groups](BackgroundJob& job) mutable -> std::function<void()> {
      const std::vector<std::string> names = split_list(groups);
      eo.controls = controls_from_groups(ses.layout, names);
      eo.train.cancel = job.cancel_flag();
      const double step = 0.9 / static_cast<double>(std::max<size_t>(1, ses.sequences.size()));  // a line a fold
      auto r = std::make_shared<EvalReport>(evaluate_cross_validation(
          ses, eo, [&job, step](const std::string& l) { job.set_progress(std::min(0.9, job.progress() + step), l); }));
      return [&s, r] { s.evaluation = *r; };
    });
  }
  if (s.evaluation) evaluation_table(*s.evaluation);
}

void view_panel(EditorState& s) {
  if (!panel_header(s, "View", ImGuiTreeNodeFlags_DefaultOpen)) return;
  if (ImGui::Button("Front")) s.camera.set_view("front");
  ImGui::SameLine();
  if (ImGui::Button("Left")) s.camera.set_view("left");
  ImGui::SameLine();
  if (ImGui::Button("Right")) s.camera.set_view("right");
  ImGui::SameLine();
  if (ImGui::Button("Frame all") && (s.V.rows() || s.placeholder_V.rows())) s.camera.frame(bounds(s.V.rows() ? s.V : s.placeholder_V));
  ImGui::Checkbox("Wireframe", &s.render.wireframe);
  ImGui::SameLine();
  ImGui::Checkbox("Flat", &s.render.flat);
  ImGui::SameLine();
  ImGui::Checkbox("Heatmap", &s.heatmap);
  if (s.heatmap) ImGui::SliderFloat("scale (mm)", &s.heat_max, 1.0f, 30.0f);
}

void heat_legend(EditorState& s) {
  if (!s.heatmap || (s.show_capture && s.capture_error.size() == 0)) return;
  const ImGuiViewport* vp = ImGui::GetMainViewport();
  ImGui::SetNextWindowPos(ImVec2(vp->Size.x - 90 * s.ui_scale, 20 * s.ui_scale));
  ImGui::Begin("legend", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_AlwaysAutoResize | ImGuiWindowFlags_NoInputs);
  ImDrawList* dl = ImGui::GetWindowDrawList();
  const ImVec2 p = ImGui::GetCursorScreenPos();
  const ImU32 cols[] = {IM_COL32(41, 61, 158, 255), IM_COL32(26, 179, 204, 255), IM_COL32(250, 217, 64, 255), IM_COL32(217, 38, 31, 255)};
  for (int i = 0; i < 3; ++i)
    dl->AddRectFilledMultiColor(ImVec2(p.x, p.y + 60 * (2 - i)), ImVec2(p.x + 16, p.y + 60 * (3 - i)), cols[i + 1], cols[i + 1], cols[i],
                                cols[i]);
  ImGui::Dummy(ImVec2(20, 180));
  ImGui::SameLine();
  ImGui::BeginGroup();
  ImGui::Text("%.0f mm", s.heat_max);
  ImGui::Dummy(ImVec2(0, 140));
  ImGui::Text("0 mm");
  ImGui::EndGroup();
  ImGui::End();
}

// One line, or as many as a long message needs: the whole of it stays readable.
void status_bar(EditorState& s) {
  const ImGuiViewport* vp = ImGui::GetMainViewport();
  char timing[96];
  std::snprintf(timing, sizeof timing, "frame %.1f ms | model evaluation %.3f ms | ", s.frame_ms, s.eval_ms);
  const std::string text = timing + s.status;
  const float width = vp->Size.x - static_cast<float>(s.panel_width), pad = ImGui::GetStyle().WindowPadding.x;
  const float lines = ImGui::CalcTextSize(text.c_str(), nullptr, false, width - 2 * pad).y;
  const float bar = std::max(26 * s.ui_scale, lines + 2 * ImGui::GetStyle().WindowPadding.y);
  ImGui::SetNextWindowPos(ImVec2(static_cast<float>(s.panel_width), vp->Size.y - bar));
  ImGui::SetNextWindowSize(ImVec2(width, bar));
  ImGui::Begin("status", nullptr, ImGuiWindowFlags_NoDecoration | ImGuiWindowFlags_NoInputs);
  ImGui::TextWrapped("%s", text.c_str());
  ImGui::End();
}

void popups(EditorState& s) {
  if (s.job.busy()) { ImGui::OpenPopup("Working"); }
  if (ImGui::BeginPopupModal("Working", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    ImGui::TextUnformatted(s.job.label().c_str());
    // The stage under the bar, wrapped: training's lines are longer than the bar is wide.
    const float width = 360 * s.ui_scale;
    ImGui::ProgressBar(static_cast<float>(s.job.progress()), ImVec2(width, 0));
    ImGui::PushTextWrapPos(ImGui::GetCursorPosX() + width);
    ImGui::TextUnformatted(s.job.detail().c_str());
    ImGui::PopTextWrapPos();
    if (button(s, "Cancel")) {
      s.job.cancel();
      s.status = s.job.label() + " cancelled";
    }
    if (!s.job.busy()) ImGui::CloseCurrentPopup();
    ImGui::EndPopup();
  }
  if (!s.error.empty()) ImGui::OpenPopup("Error");
  if (ImGui::BeginPopupModal("Error", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    ImGui::PushTextWrapPos(480);
    ImGui::TextUnformatted(s.error.c_str());
    ImGui::PopTextWrapPos();
    if (ImGui::Button("OK")) {
      s.error.clear();
      ImGui::CloseCurrentPopup();
    }
    remember_target(s.targets, "error:OK");
    ImGui::EndPopup();
  }
  if (s.offer_recovery && s.model) ImGui::OpenPopup("Recover");
  if (ImGui::BeginPopupModal("Recover", nullptr, ImGuiWindowFlags_AlwaysAutoResize)) {
    ImGui::TextUnformatted("facerig did not close cleanly last time.\nRecover the autosaved pose and timeline?");
    if (ImGui::Button("Recover")) {
      guarded(s, [&] {
        const PoseDocument doc = load_pose_document(autosave_path(), *s.model);
        s.d = doc.current;
        s.pins = doc.pins;
        s.poses = doc.poses;
        s.keys = doc.keys;
        update_pose(s);
      });
      s.offer_recovery = false;
      ImGui::CloseCurrentPopup();
    }
    ImGui::SameLine();
    if (ImGui::Button("Discard")) {
      s.offer_recovery = false;
      ImGui::CloseCurrentPopup();
    }
    ImGui::EndPopup();
  }
}

}  // namespace

void load_capture_frame(EditorState& s) {
  const Session& ses = *s.session;
  if (!capture_frame_exists(s)) {  // a new person's session has no sequence yet: nothing to show
    s.capture_V.resize(0, 3);
    s.capture_F.resize(0, 3);
    s.capture_points.resize(0, 3);
    s.capture_error.resize(0);
    ++s.capture_version;
    return;
  }
  const auto& seq = ses.sequences[s.cap_seq];
  const Frame& f = seq.frames[s.cap_frame];
  SceneOptions so;
  so.scan = true;
  so.error = has_registered(ses, seq.name, s.cap_frame) && !f.truth.empty() && f.rigid;
  const Scene scene = session_frame_scene(ses, s.cap_seq, s.cap_frame, so);
  s.capture_V = scene.V;
  s.capture_F = scene.F;
  s.capture_points = scene.points;
  s.capture_error = scene.scalar ? *scene.scalar : Eigen::VectorXd();
  ++s.capture_version;
  load_capture_images(s);
}

void open_capture_session(EditorState& s, const std::string& dir) {
  Session next = read_session(dir);
  if (s.images.available && s.images.edited) save_image_markers(s);  // the session left behind keeps its fixes
  s.images.available = false;
  s.session = std::move(next);
  // Training defaults follow the session: the truth only where it has one (synthetic).
  s.train_use_truth = false;
  for (const auto& q : s.session->sequences)
    for (const auto& f : q.frames) s.train_use_truth |= !f.truth.empty();
  s.session_path = s.session_dir = dir;
  s.cap_seq = s.cap_frame = 0;
  load_capture_frame(s);
  s.show_capture = true;
}

void draw_panels(EditorState& s) {
  const ImGuiViewport* vp = ImGui::GetMainViewport();
  ImGui::SetNextWindowPos(ImVec2(0, 0));
  ImGui::SetNextWindowSize(ImVec2(static_cast<float>(s.panel_width), vp->Size.y));
  ImGui::Begin("facerig", nullptr, ImGuiWindowFlags_NoMove | ImGuiWindowFlags_NoResize | ImGuiWindowFlags_NoCollapse);
  s.targets.clear();
  s.path_fields.clear();
  if (s.panel_scroll_by != 0) ImGui::SetScrollY(ImGui::GetScrollY() + s.panel_scroll_by);  // a script's click-at
  s.panel_scroll_by = 0;
  if (!s.log_panel_to.empty()) ImGui::LogToFile(-1, s.log_panel_to.c_str());  // the panel's text, for a script
  if (!s.model) ImGui::TextWrapped("Loading the sample person...");
  model_panel(s);
  pose_panel(s);
  poses_panel(s);
  timeline_panel(s);
  export_panel(s);
  person_panel(s);
  capture_panel(s);
  training_panel(s);
  view_panel(s);
  if (!s.log_panel_to.empty()) ImGui::LogFinish();
  s.log_panel_to.clear();
  ImGui::End();
  if (s.model && s.hovered >= 0 && !ImGui::GetIO().WantCaptureMouse && !shows_person(s) && !s.show_capture)
    ImGui::SetTooltip("%s", s.model->layout.markers[s.model->controls[s.hovered]].name.c_str());
  camera_images_window(s);
  heat_legend(s);
  status_bar(s);
  popups(s);
  draw_file_browser(s);
}

}  // namespace facerig::ui
