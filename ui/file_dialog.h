// Open and save dialogs. The desktop's own file chooser (GTK's, through the desktop portal
// where there is one) when there is a desktop; else, and in scripted runs, a plain browser
// drawn in the window. The last folder of each kind of file is remembered between runs.
#pragma once
#include <array>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace facerig::ui {

struct EditorState;

enum class DialogMode { Open, Save, Folder };  // Folder: pick an existing folder

// One kind of file the editor opens or writes.
struct FileKind {
  std::string id;     // the remembered folder's key: "model", "scan", ...
  std::string title;  // "Open model"
  DialogMode mode = DialogMode::Open;
  std::vector<std::string> extensions;  // ".facerig", ...: what the list shows (empty: every file)
};

struct FolderEntry {
  std::string name;
  bool folder = false;
  bool session = false;  // a folder that holds a session.json
};

// The in-window browser: a modal window over the editor.
struct FileBrowser {
  bool open = false;
  FileKind kind;
  std::string folder, typed_folder, name, error;
  std::string confirm;  // a file that exists, named once: the next Save replaces it
  std::vector<FolderEntry> entries;
  bool show_all = false, listed = false;
  int selected = -1;
  std::function<void(const std::string&)> done;
  // Where each entry and button was drawn last frame (window pixels): scripts click there.
  std::map<std::string, std::array<float, 2>> targets;
};

struct FileDialogs {
  std::string backend = "auto";                    // auto (native where there is a desktop) | native | builtin
  int native = -1;                                 // GTK started: -1 not tried yet, 0 no, 1 yes
  std::map<std::string, std::string> last_folder;  // kind id -> folder
  FileBrowser browser;
};

// Asks for a path of `kind`: in its last folder, else the folder of `current`, else home.
// `done` gets the path (at once with the desktop's dialog, a later frame with the browser);
// it is not called when the dialog is cancelled.
void ask_for_path(EditorState& s, const FileKind& kind, const std::string& current, std::function<void(const std::string&)> done);
// Draws the in-window browser while it is open.
void draw_file_browser(EditorState& s);
// Folders first, then files with one of `extensions` (every file when empty or `all`),
// dot files left out, each part by name ignoring case. Throws Error when it cannot be read.
std::vector<FolderEntry> list_folder(const std::string& folder, const std::vector<std::string>& extensions, bool all);
// The centre of the item ImGui drew last, kept under `key`: where a script clicks.
void remember_target(std::map<std::string, std::array<float, 2>>& targets, const std::string& key);
// The remembered folders: read at start, written when a dialog chooses (config_dir()/folders.json).
void load_last_folders(FileDialogs& d);
void save_last_folders(const FileDialogs& d);

// The desktop's dialog (ui/native_dialog.cpp). False when there is none to show (no GTK,
// no display); true with `path` empty when it was cancelled.
bool run_native_dialog(FileDialogs& d, const FileKind& kind, const std::string& folder, const std::string& name, std::string& path);

}  // namespace facerig::ui
