// A session's markers from its camera images (the optional camera-images extension of
// docs/capture-format.md): detection, triangulation and naming, frame by frame.
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/capture/detect_markers.h"
#include "core/io/session.h"

namespace facerig {

// The extension as read from session.json; version 0 when the session has none.
struct CameraImages {
  int version = 0;
  std::string rig;                   // rig file, relative to the session
  std::vector<std::string> cameras;  // camera names, the order of every frame's "images"
};
inline constexpr int kCameraImagesVersion = 1;
CameraImages camera_images(const Session& s);  // throws Error when the extension is malformed

struct FrameMarkersReport {
  std::string sequence;
  int frame = 0;
  int spots = 0;   // over every image
  int points = 0;  // triangulated
  int found = 0, missing = 0, ambiguous = 0, unassigned_points = 0;
  double mean_reprojection_px = 0;
  std::vector<std::string> flags;
};

struct MarkersFromImagesOptions {
  std::vector<std::string> sequences;  // empty: all
  int threads = 0;                     // sequences in parallel; 0: all cores
  bool use = false;                    // point the session's frames to the new files
  int overlay_every = 0;               // > 0: every n-th frame's images with the detections drawn (overlay/CAM/FRAME.png)
  bool keep_rig_frame = false;         // trust the rig's frame to be the scans' (no check, no placement)
  DetectOptions detect;
  TriangulateOptions triangulate;
  LabelOptions label;
};

// Where the rig was found to sit against the scans. The format wants the rig in the
// session's frame; a rig calibrated in its first camera's frame is not, so its markers
// are checked against the scans of a few frames and, when they lie off them, the rig is
// placed by the rigid motion that puts them on the scans (searched over all rotations).
// Detections may be sparse and noisy: a rig is kept as given when most points lie on the
// scans, or when no placement fits and still 20 points and a tenth of them do.
struct RigPlacement {
  int frames = 0;                    // frames checked (0: no scans to check against)
  double median_before_mm = 0;       // markers to the scans, the rig as given
  bool moved = false;                // the rig was placed on the scans
  RigidTransform session_from_rig;   // the motion applied
  double median_after_mm = 0;        // markers to the scans, as used
  double inlier_fraction = 0;        // share of markers within 1.5 mm of the scans, as used
  int points = 0, points_on_scans = 0;  // points triangulated in the frames checked, and those within 1.5 mm
  double runner_up_fraction = 0;     // the best other placement's share (a symmetric doubt)
  std::string rig_file;              // the placed rig, relative to the session ("" when not moved)
};
struct MarkersFromImagesResult {
  std::vector<FrameMarkersReport> frames;
  RigPlacement placement;
  double placement_seconds = 0, frames_seconds = 0;  // wall time: checking the rig, then the frames
  int threads = 1;                                   // sequences run at once
};

// Writes SESSION/markers-from-images/SEQ/STEM.csv (STEM: frame_stem) and SEQ/report.csv (and rig.yml when the
// rig was placed); returns every frame's report. progress(done, total) after each frame.
// Throws Error when the markers lie off the scans however the rig is placed.
MarkersFromImagesResult markers_from_images(Session& s, const MarkersFromImagesOptions& o,
                                            const std::function<void(int, int)>& progress = {});

// The rig a session's images are seen through, cameras in the order of every frame's
// images, in mm: markers-from-images/rig.yml where facerig markers placed the rig on the
// scans, else the session's own.
CameraRig session_camera_rig(const Session& s, const CameraImages& ci);
// One frame's images, one per camera; throws Error naming the frame when they are not there.
std::vector<Image> frame_images(const Session& s, const Sequence& seq, size_t frame, const CameraImages& ci);
// A frame's own name: its scan's file stem (the frame's index added where two frames of the
// sequence share one).
std::string frame_stem(const Sequence& seq, size_t frame);
// Where facerig markers writes a frame's markers (SESSION/markers-from-images/SEQ/STEM.csv,
// STEM the frame's own name).
std::filesystem::path image_markers_file(const Session& s, const Sequence& seq, size_t frame);

// A name fixed by hand, as the paper's capture has a person correct what detection got
// wrong: marker m is at X (mm), and any other marker on the same point (within 0.5 mm)
// loses its name, so that no point carries two.
void set_marker_by_hand(MarkerFrame& f, int m, const Vec3& X);

// One frame: spots in each camera's image, points, names. `predicted` as label_points takes it.
struct FrameMarkers {
  std::vector<std::vector<Spot>> spots;
  std::vector<TriangulatedPoint> points;
  LabelResult labels;
};
// Two markers of the layout under 7 mm apart (0.6 of its spacing on a denser one) are named
// together or not at all: a marker named while its partner is not loses its name (left
// unsure), unless a spot no point took lies where the partner would be had it moved as
// the named one did (within a fifth of their distance, in any camera): a partner too dim
// for a second camera, not one whose dot the named marker took.
void drop_lone_close_pairs(FrameMarkers& fm, const CameraRig& rig, const MatX3& base_markers);
// Where the `missing` markers (rows of base_markers) are, when a region moved farther since
// the last frame than the layout's spacing (a jaw that dropped 10-15 mm in one frame, its
// markers 7 mm apart): each prediction moved by a smooth field (Gaussian over the base) of
// how the markers near it moved against their own predictions: the `named` ones where they
// were named, the missing ones towards the free `points` near them, each point shared
// among the markers it could be (soft matches whose width shrinks from half the spacing to
// 1 mm, as coherent point drift does), so that the field is followed from the named edges
// inwards. A marker's own match is left out of the field at it. Rows of `missing`.
MatX3 follow_face(const MatX3& predicted, const MatX3& base_markers, const MarkerFrame& named, const std::vector<Vec3>& points,
                  const std::vector<int>& missing);
FrameMarkers frame_markers(const CameraRig& rig, const std::vector<Image>& images, const MatX3& base_markers, const MatX3* predicted,
                           const MarkersFromImagesOptions& o);

// A camera image with what was found drawn over it: every spot circled, each named
// marker's spot in green with its name, spots no marker took in red.
Image detection_overlay(const Image& img, const std::vector<Spot>& spots, const FrameMarkers& fm, int camera, const Layout& layout);

}  // namespace facerig
