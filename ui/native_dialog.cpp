// The desktop's own file chooser: GtkFileChooserNative, which goes through the desktop
// portal (xdg-desktop-portal) where there is one, and shows GTK's chooser elsewhere.
#include <gtk/gtk.h>

#include "ui/file_dialog.h"

namespace facerig::ui {

namespace {

// GTK once per process. Its setlocale is turned off: numbers in the editor keep the dot.
bool start_gtk(FileDialogs& d) {
  if (d.native < 0) {
    gtk_disable_setlocale();
    d.native = gtk_init_check(nullptr, nullptr) ? 1 : 0;
  }
  return d.native == 1;
}

void add_filters(GtkFileChooser* chooser, const FileKind& kind) {
  if (kind.extensions.empty()) return;
  GtkFileFilter* f = gtk_file_filter_new();
  std::string label;
  for (const auto& e : kind.extensions) {
    gtk_file_filter_add_pattern(f, ("*" + e).c_str());
    label += (label.empty() ? "" : " ") + ("*" + e);
  }
  gtk_file_filter_set_name(f, label.c_str());
  gtk_file_chooser_add_filter(chooser, f);
  GtkFileFilter* all = gtk_file_filter_new();
  gtk_file_filter_add_pattern(all, "*");
  gtk_file_filter_set_name(all, "All files");
  gtk_file_chooser_add_filter(chooser, all);
}

}  // namespace

bool run_native_dialog(FileDialogs& d, const FileKind& kind, const std::string& folder, const std::string& name, std::string& path) {
  path.clear();
  if (!start_gtk(d)) return false;
  const GtkFileChooserAction action = kind.mode == DialogMode::Save     ? GTK_FILE_CHOOSER_ACTION_SAVE
                                      : kind.mode == DialogMode::Folder ? GTK_FILE_CHOOSER_ACTION_SELECT_FOLDER
                                                                        : GTK_FILE_CHOOSER_ACTION_OPEN;
  GtkFileChooserNative* dialog =
      gtk_file_chooser_native_new(kind.title.c_str(), nullptr, action, kind.mode == DialogMode::Save ? "_Save" : "_Open", "_Cancel");
  GtkFileChooser* chooser = GTK_FILE_CHOOSER(dialog);
  gtk_file_chooser_set_do_overwrite_confirmation(chooser, TRUE);
  if (!folder.empty()) gtk_file_chooser_set_current_folder(chooser, folder.c_str());
  if (kind.mode == DialogMode::Save && !name.empty()) gtk_file_chooser_set_current_name(chooser, name.c_str());
  add_filters(chooser, kind);
  if (gtk_native_dialog_run(GTK_NATIVE_DIALOG(dialog)) == GTK_RESPONSE_ACCEPT) {
    if (char* chosen = gtk_file_chooser_get_filename(chooser)) {
      path = chosen;
      g_free(chosen);
    }
  }
  g_object_unref(dialog);
  while (gtk_events_pending()) gtk_main_iteration();  // let the dialog's window go
  return true;
}

}  // namespace facerig::ui
