// `facerig synth`: a synthetic capture session of a virtual person built from the
// bundled face, recorded the way the paper's rig records one (section 5, Table 1).
#pragma once
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/face/face_model.h"
#include "core/io/landmarks.h"
#include "core/io/session.h"
#include "core/capture/checkerboard.h"
#include "core/capture/marker_images.h"
#include "core/synth/scanner.h"

namespace facerig {

struct SynthOptions {
  uint64_t seed = 1;               // identity, expressions, head motion and scans all follow it
  int sequences = 4;               // sequences (the paper's evaluation: 4)
  int frames = 100;                // frames per sequence (~13 s at 7.5 fps)
  double fps = 7.5;                // capture rate
  int identity_modes = 30;         // identity modes sampled (at most what assets hold)
  double identity_scale = 0.8;     // σ of the identity weights
  double base_jaw = 0.1;           // base pose: mouth slightly open (jawOpen weight)
  double base_eyes = 0.15;         // base pose: eyes slightly wide (eyeWide weight)
  double head_rotation_deg = 3;    // amplitude of the smooth head rotation
  double head_translation_mm = 3;  // amplitude of the smooth head translation
  // A seated person's sudden moves: each frame's pose also moved at random, by this σ in
  // mm on each axis, and turned by as much at 100 mm from the pivot (0: smooth motion only).
  double head_jerk_mm = 0;
  double marker_noise_mm = 0.15;   // σ of the marker positions
  double marker_miss_rate = 0.01;  // chance that a candidate marker is missed in a frame
  bool truth = true;               // write truth meshes and rigid motion (evaluation only)
  double intensity = 1.0;          // expression strength: 1 the catalogue's, 1.4 stronger (weights past 1 extrapolate)
  ScannerOptions scanner;          // the scanner (spacing, noise, holes, outliers, grid mesh, projection)
  // Where the scanner sits in the frame the session is written in (a rig or world frame):
  // the camera's position and viewing direction, and the direction that is up in its image.
  // The default is the scanner's own frame: camera at the origin looking down -z, +y up.
  Vec3 camera_position = Vec3::Zero();
  Vec3 camera_direction = Vec3(0, 0, -1);
  Vec3 camera_up = Vec3(0, 1, 0);
  std::vector<std::string> labels;  // expressions to cycle through ("" = the default plan)
  // Sequences driven by real performances (Live Link Face takes, core/io/livelink.h): the
  // first performances.size() sequences take their expression weights from the take's
  // ARKit curves (mapped onto the kit's shapes of the same names) instead of the plan, over
  // [start_s, end_s] of it (end_s < 0: to its end), `frames` of its tracked rows spread
  // evenly; each frame's label is its strongest shape ("neutral" under 0.15).
  struct Performance {
    std::filesystem::path take;
    double start_s = 0, end_s = -1;
  };
  std::vector<Performance> performances;
  // Camera images as the paper's rig takes them (the camera-images extension of the capture
  // format): image_cameras cameras on an arc around the scanner, one PNG each a frame, of
  // the face with its dots (the markers' true positions, noise-free), and rig.yml.
  bool images = false;
  int image_cameras = 8;
  int image_width = 1280, image_height = 1024;
  MarkerImageOptions image;
  int calibration_views = 12;  // with images: checkerboard views for facerig calibrate (calibration/CAM/NN.png)
  Checkerboard board;          // 9 x 6 inner corners, 20 mm squares
};

struct SynthReport {
  int frames = 0;
  long points = 0;
  int missed_markers = 0;
};

// Writes a complete session into `out` (created; must be empty or absent). The result is
// byte-identical for the same model, layout and options. progress(done, total) is called
// after each frame.
SynthReport synthesize_session(const FaceModel& model, const Layout& layout, const MarkerFrame& layout_markers,
                               const std::filesystem::path& out, const SynthOptions& opts = {},
                               const std::function<void(int, int)>& progress = {});

// One neutral scan of a new person, as a studio starts a capture: the person from the
// model's identity modes, turned a little toward or away from the scanner, scanned (head,
// neck, holes, noise), then placed anyhow in a rig frame, with a few noisy landmarks.
// Deterministic for a seed. For `facerig fit-base` tests and benchmarks.
struct NeutralScanOptions {
  double identity_scale = 0.8;  // σ of the identity weights (every mode the model holds)
  double yaw_sigma_deg = 20;    // σ of the head's turn about the vertical
  double pitch_sigma_deg = 8;   // and about the ear-to-ear axis
  double yaw_deg = 0;           // a turn added to the random one (a head turned on purpose)
  RigidTransform placement = RigidTransform::from((Rigid() << 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0).finished());  // scanner -> output frame
  std::vector<int> landmarks = {39, 42, 30, 48, 54};  // iBUG indices: inner eye corners, nose tip, mouth corners
  double landmark_noise_mm = 1.0;                     // σ per coordinate
  // The jaw line (ibug0-16) as a 2D annotation of the camera's image lifted onto the scan:
  // on the surface the camera sees in front of the jaw, not on fixed skin points.
  bool jaw_on_outline = false;
  bool whole_head = false;  // the scan is the head's whole surface (a photogrammetry or 360° mesh), not a scanner's view
  int decimate_to = 0;      // a low-resolution scan: its mesh reduced to this many vertices (a scanner's needs scanner.grid_mesh)
  ScannerOptions scanner;
};
struct NeutralScan {
  Mesh scan;                        // in the output frame, mm
  std::vector<Landmark> landmarks;  // `ibugK` in the output frame, with noise
  MatX3 truth;                      // the face area (model.face_vertices rows) in the output frame
};
NeutralScan synthesize_neutral_scan(const FaceModel& model, uint64_t seed, const NeutralScanOptions& opts = {});

// The rigid map from the scanner's own frame (camera at the origin looking down -z, +y up)
// to the frame of the session, for a camera at `position` looking along `direction`.
RigidTransform scanner_placement(const Vec3& position, const Vec3& direction, const Vec3& up);

// The expression plan: for each sequence, the labels it cycles through.
std::vector<std::vector<std::string>> default_sequence_plan(int sequences);

}  // namespace facerig
