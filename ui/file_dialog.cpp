#include "ui/file_dialog.h"

#include <imgui.h>
#include <imgui_stdlib.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"
#include "ui/editor_state.h"
#include "ui/sample_person.h"

namespace facerig::ui {

namespace fs = std::filesystem;

namespace {

bool has_extension(const std::string& name, const std::vector<std::string>& extensions) {
  const std::string n = ascii_lower(name);
  return std::any_of(extensions.begin(), extensions.end(),
                     [&](const std::string& e) { return n.size() >= e.size() && n.compare(n.size() - e.size(), e.size(), e) == 0; });
}

std::string home_folder() {
  const char* h = std::getenv("HOME");
  return h && *h ? std::string(h) : fs::current_path().string();
}

fs::path folders_file() { return config_dir() / "folders.json"; }

// The kind's last folder, else the folder of the path in its field, else home.
std::string start_folder(const FileDialogs& d, const FileKind& kind, const std::string& current) {
  std::error_code ec;
  if (const auto it = d.last_folder.find(kind.id); it != d.last_folder.end() && fs::is_directory(it->second, ec)) return it->second;
  if (!current.empty()) {
    const fs::path c = fs::absolute(current, ec);
    if (kind.mode == DialogMode::Folder && fs::is_directory(c, ec)) return c.parent_path().string();
    if (fs::is_directory(c.parent_path(), ec)) return c.parent_path().string();
  }
  return home_folder();
}

bool use_native(const FileDialogs& d) {
  if (d.backend == "native") return true;
  if (d.backend == "builtin") return false;
  // A desktop session, whose portal or GTK shows the chooser; a bare X server has none.
  return std::getenv("XDG_CURRENT_DESKTOP") || std::getenv("WAYLAND_DISPLAY") || std::getenv("DBUS_SESSION_BUS_ADDRESS");
}

// A path chosen: remember its folder for the kind, then hand it on (errors to the panel).
void chosen(EditorState& s, const FileKind& kind, const std::string& path, const std::function<void(const std::string&)>& done) {
  s.dialogs.last_folder[kind.id] = fs::path(path).parent_path().string();
  guarded(s, [&] { save_last_folders(s.dialogs); });
  guarded(s, [&] { done(path); });
}

void go_to(FileBrowser& b, const std::string& folder) {
  b.folder = fs::path(folder).lexically_normal().string();
  if (b.folder.size() > 1 && b.folder.back() == '/') b.folder.pop_back();
  b.typed_folder = b.folder;
  b.listed = false;
  b.selected = -1;
}

void relist(FileBrowser& b) {
  b.listed = true;
  b.error.clear();
  try {
    b.entries = list_folder(b.folder, b.kind.extensions, b.show_all);
  } catch (const std::exception& e) {
    b.entries.clear();
    b.error = e.what();
  }
}

// The path the browser's OK button stands for: "" while it only moves into a folder.
std::string accept(FileBrowser& b) {
  const FolderEntry* sel = b.selected >= 0 && b.selected < static_cast<int>(b.entries.size()) ? &b.entries[b.selected] : nullptr;
  std::error_code ec;
  if (b.kind.mode == DialogMode::Folder) return sel && sel->folder ? (fs::path(b.folder) / sel->name).string() : b.folder;
  if (sel && sel->folder) {
    go_to(b, (fs::path(b.folder) / sel->name).string());
    return "";
  }
  if (b.name.empty()) {
    b.error = b.kind.mode == DialogMode::Save ? "type a name for the file" : "choose a file";
    return "";
  }
  fs::path p = fs::path(b.name).is_absolute() ? fs::path(b.name) : fs::path(b.folder) / b.name;
  if (fs::is_directory(p, ec)) {
    go_to(b, p.string());
    b.name.clear();
    return "";
  }
  if (b.kind.mode == DialogMode::Open) {
    if (!fs::exists(p, ec)) b.error = p.string() + " does not exist";
    return b.error.empty() ? p.string() : "";
  }
  if (!b.kind.extensions.empty() && !has_extension(p.string(), b.kind.extensions)) p += b.kind.extensions.front();
  if (fs::exists(p, ec) && b.confirm != p.string()) {  // a second Save replaces it
    b.confirm = p.string();
    b.error = p.filename().string() + " exists: Save again to replace it";
    return "";
  }
  return p.string();
}

// The folder bar: up, home, and the folder as text (Enter goes there).
void folder_bar(FileBrowser& b) {
  if (ImGui::Button("Up")) go_to(b, fs::path(b.folder).parent_path().string());
  remember_target(b.targets, "Up");
  ImGui::SameLine();
  if (ImGui::Button("Home")) go_to(b, home_folder());
  ImGui::SameLine();
  ImGui::SetNextItemWidth(-1);
  if (ImGui::InputText("##folder", &b.typed_folder, ImGuiInputTextFlags_EnterReturnsTrue)) go_to(b, b.typed_folder);
}

// The entries: a click selects (and names a file), a double click opens. True: chosen.
bool entry_list(FileBrowser& b, float footer) {
  bool activated = false;
  ImGui::BeginChild("entries", ImVec2(0, -footer), true);
  for (size_t i = 0; i < b.entries.size(); ++i) {
    const FolderEntry& e = b.entries[i];
    const std::string label = (e.folder ? "[" + e.name + "]" : e.name) + (e.session ? "  (session)" : "");
    if (ImGui::Selectable(label.c_str(), b.selected == static_cast<int>(i), ImGuiSelectableFlags_AllowDoubleClick)) {
      b.selected = static_cast<int>(i);
      if (!e.folder) b.name = e.name;
      activated = ImGui::IsMouseDoubleClicked(0);
    }
    remember_target(b.targets, e.name);
  }
  if (b.entries.empty() && b.error.empty()) ImGui::TextDisabled("(nothing here of this kind)");
  ImGui::EndChild();
  return activated;
}

}  // namespace

void remember_target(std::map<std::string, std::array<float, 2>>& targets, const std::string& key) {
  const ImVec2 lo = ImGui::GetItemRectMin(), hi = ImGui::GetItemRectMax();
  targets[key] = {0.5f * (lo.x + hi.x), 0.5f * (lo.y + hi.y)};
}

std::vector<FolderEntry> list_folder(const std::string& folder, const std::vector<std::string>& extensions, bool all) {
  std::error_code ec;
  fs::directory_iterator it(folder, fs::directory_options::skip_permission_denied, ec);
  if (ec) throw Error(folder, "", "cannot list the folder: " + ec.message());
  std::vector<FolderEntry> out;
  for (; it != fs::directory_iterator(); it.increment(ec)) {
    if (ec) throw Error(folder, "", "cannot list the folder: " + ec.message());
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.') continue;
    FolderEntry e{name, it->is_directory(ec), false};
    if (e.folder) e.session = fs::exists(it->path() / "session.json", ec);
    if (e.folder || all || extensions.empty() || has_extension(name, extensions)) out.push_back(e);
  }
  std::sort(out.begin(), out.end(), [](const FolderEntry& a, const FolderEntry& b) {
    if (a.folder != b.folder) return a.folder;
    return ascii_lower(a.name) < ascii_lower(b.name);
  });
  return out;
}

void load_last_folders(FileDialogs& d) {
  std::error_code ec;
  if (!fs::exists(folders_file(), ec)) return;
  try {
    const nlohmann::json j = parse_json(read_text_file(folders_file()), folders_file().string());
    for (const auto& [k, v] : j.items())
      if (v.is_string()) d.last_folder[k] = v.get<std::string>();
  } catch (const std::exception&) {
    d.last_folder.clear();  // a broken memory of folders is only forgotten
  }
}

void save_last_folders(const FileDialogs& d) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : d.last_folder) j[k] = v;
  std::error_code ec;
  fs::create_directories(folders_file().parent_path(), ec);
  write_file_atomically(folders_file(), j.dump(2) + "\n");
}

void ask_for_path(EditorState& s, const FileKind& kind, const std::string& current, std::function<void(const std::string&)> done) {
  FileDialogs& d = s.dialogs;
  const std::string folder = start_folder(d, kind, current);
  const std::string name = kind.mode == DialogMode::Save ? fs::path(current).filename().string() : "";
  if (use_native(d)) {
    std::string path;
    if (run_native_dialog(d, kind, folder, name, path)) {
      if (!path.empty()) chosen(s, kind, path, done);
      return;
    }
  }
  FileBrowser& b = d.browser;
  b.open = true;
  b.kind = kind;
  b.name = name;
  b.done = std::move(done);
  b.error.clear();
  b.confirm.clear();
  go_to(b, folder);
}

void draw_file_browser(EditorState& s) {
  FileBrowser& b = s.dialogs.browser;
  if (!b.open) return;
  if (!b.listed) relist(b);
  const ImVec2 display = ImGui::GetIO().DisplaySize;
  ImGui::SetNextWindowSize(ImVec2(display.x * 0.6f, display.y * 0.7f), ImGuiCond_Appearing);
  ImGui::SetNextWindowPos(ImVec2(display.x * 0.5f, display.y * 0.5f), ImGuiCond_Appearing, ImVec2(0.5f, 0.5f));
  const std::string title = b.kind.title + "###file browser";
  if (!ImGui::IsPopupOpen(title.c_str())) ImGui::OpenPopup(title.c_str());
  if (!ImGui::BeginPopupModal(title.c_str(), nullptr, ImGuiWindowFlags_NoSavedSettings)) return;
  b.targets.clear();
  folder_bar(b);
  const float line = ImGui::GetFrameHeightWithSpacing();
  const bool twice = entry_list(b, 3 * line + ImGui::GetTextLineHeightWithSpacing());
  const FolderEntry* sel = b.selected >= 0 && b.selected < static_cast<int>(b.entries.size()) ? &b.entries[b.selected] : nullptr;
  bool ok = twice;
  if (twice && b.kind.mode == DialogMode::Folder && sel && sel->folder && !sel->session) {  // into it; a session is the pick
    go_to(b, (fs::path(b.folder) / sel->name).string());
    ok = false;
  }
  if (b.kind.mode != DialogMode::Folder) ImGui::InputText("name", &b.name);
  if (ImGui::Checkbox("show every file", &b.show_all)) b.listed = false;
  ImGui::TextColored(ImVec4(1, 0.45f, 0.35f, 1), "%s", b.error.c_str());
  const char* verb = b.kind.mode == DialogMode::Save ? "Save" : b.kind.mode == DialogMode::Folder ? "Open this folder" : "Open";
  ok |= ImGui::Button(verb);
  remember_target(b.targets, "OK");
  ImGui::SameLine();
  const bool cancel = ImGui::Button("Cancel") || ImGui::IsKeyPressed(ImGui::GetKeyIndex(ImGuiKey_Escape));
  remember_target(b.targets, "Cancel");
  std::string path;
  if (ok && !cancel) path = accept(b);
  if (cancel || !path.empty()) {
    b.open = false;
    ImGui::CloseCurrentPopup();
  }
  ImGui::EndPopup();
  if (!path.empty()) chosen(s, b.kind, path, b.done);
}

}  // namespace facerig::ui
