// The editor's application state, owned by run_editor (no globals, no function statics),
// and the edits on it that undo knows about.
#pragma once
#include <array>
#include <chrono>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/capture/markers_from_images.h"
#include "core/eval/evaluate.h"
#include "core/model/posing.h"
#include "core/model/rig.h"
#include "core/register/fit_base.h"
#include "core/register/session_register.h"
#include "core/search/search.h"
#include "ui/file_dialog.h"
#include "ui/jobs.h"
#include "ui/render/renderer.h"

struct GLFWwindow;

namespace facerig::ui {

struct Input {
  double x = 0, y = 0;  // pixels, window coordinates
  bool left = false, right = false, shift = false, ctrl = false;
  double scroll = 0;  // wheel clicks since the viewport last took them
  // A scripted key press (GLFW's code: 'A'-'Z', '0'-'9'), handed to ImGui for one frame
  // with its modifiers as a real press is; key_held: the one to release next frame.
  int key = 0, key_held = 0;
  bool key_ctrl = false, key_shift = false;
};

// Input events between frames (ui/input.cpp): a release that arrives in the frame of its
// press is held for the next frame, so a quick tap or click is never lost.
struct InputQueue {
  std::vector<int> keys_pressed, buttons_pressed;  // pressed since the last frame
  std::vector<std::array<int, 3>> key_releases;    // key, scancode, mods: for the next frame
  std::vector<int> button_releases;                // GLFW mouse buttons
  bool woken = false;                              // an event came since the last frame
  int quiet_frames = 0;                            // frames since the last event
};

struct Drag {
  int handle = -1;
  Vec3 plane_point, plane_normal;  // the plane facing the camera through the grabbed handle
  Vec3 grab_offset;                // handle minus the first hit point
  double last_y = 0;
  bool depth = false;  // shift: move along the view direction
};

// What undo takes back: the pose and which handle axes were pinned.
struct PoseEdit {
  Eigen::VectorXd d;
  std::vector<int> pins;
};

struct EditorState {
  // model and pose
  std::unique_ptr<RigModel> model;
  std::string model_path;
  Eigen::VectorXd d;    // control displacements (3·controls, mm)
  // Per handle, its pinned head-frame axes (bit 0 x, 1 y, 2 z): a pinned axis stays where
  // the artist put it; with follow on, every free axis follows the model's prior over what
  // is pinned and what is being dragged. A model without a prior: every axis pinned.
  std::vector<int> pins;
  bool follow = true;
  MatX3 V;              // posed vertices
  std::vector<int> followed;  // per handle the axes V's skin follows exactly (empty: all); see followed_axes
  MatX3 skin_moved;           // per handle, how far its bound skin point moved in V (mm)
  MatX3 placeholder_V;  // the neutral sample face shown while the sample model is built
  MatX3i placeholder_F;
  std::vector<int> partner;
  std::deque<PoseEdit> undo, redo;
  double eval_ms = 0;
  int pose_version = 0;   // bumped whenever V changes, so the viewport uploads only then
  int model_version = 0;  // bumped when another model (maybe another mesh) is loaded
  // view
  Camera camera;
  RenderOptions render;
  bool heatmap = false;
  float heat_max = 8.0f;
  int selected = -1, hovered = -1;
  Drag drag;
  bool mirror = true, soft_limits = false;
  float soft_margin_mm = 2.0f;
  Input input, last_input;
  InputQueue queue;
  int panel_width = 360;       // window pixels: kPanelWidth times ui_scale
  float ui_scale = 1;          // the monitor's content scale (or --ui-scale): fonts, spacing, panels
  float pending_ui_scale = 0;  // set when the window moves to a monitor with another scale
  // poses and timeline
  std::vector<NamedPose> poses, presets;
  std::vector<Keyframe> keys;
  double time = 0;
  bool playing = false;
  std::string pose_name = "pose 1", pose_file, export_path, timeline_path, model_file_path, session_path;
  std::string take_path, take_note;  // a Live Link Face take imported into the timeline
  // capture and training
  std::optional<Session> session;
  std::string session_dir;  // the session open (session_path is the field)
  int cap_seq = 0, cap_frame = 0;
  bool show_capture = false, show_scan = true;
  MatX3 capture_V, capture_points;
  MatX3i capture_F;
  Eigen::VectorXd capture_error;  // registered vs truth where both exist (mm), else empty
  int capture_version = 0;        // bumped when the capture frame shown changes
  // The frame's camera images (the capture format's camera-images extension): spots,
  // points, and the names facerig markers gave them, which a person can fix by hand.
  struct CameraImagesView {
    bool available = false, show = true, all_names = false;
    std::vector<std::string> cameras;
    CameraRig rig;                                // as session_camera_rig gives it (mm)
    std::vector<Image> images;                    // the frame's, one per camera
    std::vector<std::vector<Spot>> spots;         // per camera
    std::vector<TriangulatedPoint> points;        // the frame's triangulated spots
    MarkerFrame markers;                          // the frame's names (markers-from-images), mm
    bool have_markers = false, edited = false;    // the file exists; unsaved fixes
    int seq = -1, frame = -1;                     // the frame these belong to
    int camera = 0, selected = -1, name = 0;      // camera shown, point selected, name to give
    unsigned texture = 0;                         // GL texture of the camera shown
    int uploaded = -1, version = 0;               // which version the texture holds
    float origin_x = 0, origin_y = 0, scale = 1;  // where the image was drawn (window pixels per image pixel)
  } images;
  // "New person": a neutral scan, its landmarks (placed by clicking or loaded), the fit
  struct NewPerson {
    std::optional<Mesh> scan;                                    // as read (the scan's units)
    std::string scan_path, landmarks_path, out_dir, units;  // units empty: detect
    std::string scan_file;                                       // the scan shown (scan_path is the field)
    std::vector<Landmark> landmarks;
    std::deque<std::vector<Landmark>> undo;  // landmark edits
    int next = 0;                            // index into landmark_vocabulary()
    bool show = false, placing = false;
    bool panel_open = false, reveal = false;  // the panel is open; open it on the next frame
    std::optional<FitBaseResult> fit;
    Eigen::VectorXd distance;  // per fitted vertex: mm to the nearest scan point
    int version = 0;           // bumped when what the viewport shows changes
  } person;
  std::optional<SessionRegisterReport> registration;  // the last registration run: flagged and refused frames
  std::optional<SearchResult> search;
  std::string search_note;  // which controls the last search chose, and why
  std::string build_summary;  // the last Build: a line a stage
  std::optional<EvalReport> evaluation;
  int train_method = 1;  // svr, svr-fast, krr, linear
  std::string train_controls = "inner_brows,cheeks,lip_corners";
  bool train_use_truth = false;  // set from the session when it opens
  BackgroundJob job;
  FileDialogs dialogs;
  std::map<std::string, std::array<float, 2>> targets;  // buttons drawn last frame (remember_target)
  std::map<std::string, std::string*> path_fields;     // the path fields drawn last frame, by kind id
  float panel_scroll_by = 0;                            // a script's click-at scrolls the side panel
  std::string log_panel_to;                             // a script's log-panel: the next frame's panel text goes there
  // messages, autosave
  std::string error, status;
  std::chrono::steady_clock::time_point last_autosave = std::chrono::steady_clock::now();
  bool offer_recovery = false;
  double frame_ms = 0;
  bool quit = false;
};

// Refuses (Error naming it) a path whose folder does not exist: a save never creates
// folders unasked.
void require_parent_folder(const std::string& path);
// name in the user's home folder (the current folder without one): where saves go first.
std::string default_save_path(const std::string& name);
// Runs fn; an error it throws is shown in the editor instead of ending it.
void guarded(EditorState& s, const std::function<void()>& fn);
// Whether the viewport shows the New person panel's scan (the panel open, "show" ticked).
inline bool shows_person(const EditorState& s) { return s.person.show && s.person.panel_open && s.person.scan.has_value(); }
// Puts the model in place: zero pose, partners, presets, camera framed.
void set_model(EditorState& s, std::unique_ptr<RigModel> m, const std::string& path);
// A pose change that undo can take back (drag starts, numeric edits, loads, resets).
void push_undo(EditorState& s);
void undo(EditorState& s);
void redo(EditorState& s);
// Re-evaluates the model for s.d (timed for the status bar).
void update_pose(EditorState& s);
// Moves control k to base + disp, with its mirror partner when mirror mode is on.
void set_control(EditorState& s, int k, const Vec3& disp);

// ===== following (ui/follow.cpp): free handles follow the model's prior
// Whether free handles follow: follow on and a model with a prior.
bool following(const EditorState& s);
// Handle k dragged to disp: in the view plane (normal n, towards the eye) only the two
// screen axes are given and the depth follows unless pinned; in_depth gives all three.
// The mirror partner counts as dragged. Without following: set_control.
void drag_control(EditorState& s, int k, const Vec3& disp, const Vec3& n, bool in_depth);
// After a drag of k: the axes it set are pinned (the screen axes; every axis after a drag
// in depth), the partner's too.
void pin_dragged(EditorState& s, int k, const Vec3& n, bool in_depth);
// The axes a drag in the plane of normal n sets: those the view plane shows (all in depth).
int dragged_axes(const Vec3& n, bool in_depth);
// The axes the skin follows exactly (RigModel::pose's exact): the pinned ones and the axes
// being dragged, mirror partner included; empty (all of them) without following. A free
// axis rides the skin, and its handle is drawn where the skin took it.
std::vector<int> followed_axes(const EditorState& s);
// Axis `axis` of control k set by hand (the number field): set and pinned; the rest follows.
void set_control_axis(EditorState& s, int k, int axis, double value);
// Pins every axis of k (nothing moves) or frees them all (k follows the others), the
// partner too with mirror on; undoable.
void toggle_pin(EditorState& s, int k);
void pin_all(EditorState& s, bool pinned);
// The free axes recomputed from the pinned ones (after a pin changes, or follow turns on).
void refollow(EditorState& s);
// "xyz", "xy", "free": what the list shows for a handle.
std::string pin_label(int pins);
// Handle k's displacement as drawn: its own, a free axis where the skin took it.
Vec3 drawn_displacement(const EditorState& s, int k);
// Where handle k is drawn: its base position plus drawn_displacement.
Vec3 handle_position(const EditorState& s, int k);
// Every handle as drawn (3·controls): what a keyframe or a saved pose keeps, so that posing
// it with every handle held shows what the artist saw.
Eigen::VectorXd drawn_pose(const EditorState& s);
// The timeline's pose at s.time, every handle pinned where the keys put it.
void pose_from_timeline(EditorState& s);
PoseDocument pose_document(const EditorState& s);

// ===== New person (fit-base in the editor)
// Names a landmark can take, the usual five first: ibug39, ibug42, ibug30, ibug48, ibug54,
// then ibug0..ibug67, then the layout's markers.
const std::vector<std::string>& landmark_vocabulary();
void open_person_scan(EditorState& s, const std::string& path);
void load_person_landmarks(EditorState& s, const std::string& path);
// Places (or moves) the landmark `name` at p (scan units), undoable; the next name advances.
void place_person_landmark(EditorState& s, const std::string& name, const Vec3& p);
void remove_person_landmark(EditorState& s, const std::string& name);
void remove_person_landmark_at(EditorState& s, int row);
// Gives row `row` the name (a row that had it loses it: a name is given once), undoable.
void rename_person_landmark(EditorState& s, int row, const std::string& name);
// Names every row in order: a preset id or a comma list (core's name_landmarks), undoable.
void name_person_landmarks(EditorState& s, const std::string& preset);
void undo_person_landmark(EditorState& s);
// Runs fit_base off the UI thread; the result shows as a heatmap of the scan distance.
void start_person_fit(EditorState& s);
void save_person(EditorState& s, const std::string& dir);

// ===== Capture (panels.cpp, capture_images.cpp)
void open_capture_session(EditorState& s, const std::string& dir);
// Shows frame s.cap_frame of sequence s.cap_seq: its scan, registration and camera images.
void load_capture_frame(EditorState& s);
// Reads the frame's images, finds spots and points, reads its markers-from-images names.
// Names fixed by hand on the frame shown before are saved first (nothing is lost).
void load_capture_images(EditorState& s);
// Selects the point whose spot in the camera shown is nearest image pixel (x, y), within 12 px.
void select_image_spot(EditorState& s, double x, double y);
// Gives the selected point the layout marker's name (by hand; undone by reloading the frame).
void name_selected_point(EditorState& s, const std::string& marker);
void clear_marker_name(EditorState& s, const std::string& marker);
void save_image_markers(EditorState& s);

// ===== input (ui/input.cpp)
// The key, mouse-button, cursor and character callbacks, chained to ImGui's.
void install_input_callbacks(GLFWwindow* win);
// After a frame: the releases held back for it go out.
void end_input_frame(GLFWwindow* win, EditorState& s);
// Polls events, or while nothing is animating and no event came for a few frames sleeps
// until one comes (at most half a second).
void wait_for_events(GLFWwindow* win, EditorState& s, bool animating);

}  // namespace facerig::ui
