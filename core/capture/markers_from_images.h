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
  int overlay_every = 0;               // > 0: every n-th frame's images with the detections drawn (overlay/CAM/NNNN.png)
  DetectOptions detect;
  TriangulateOptions triangulate;
  LabelOptions label;
};

// Writes SESSION/markers-from-images/SEQ/NNNN.csv and SEQ/report.csv; returns every
// frame's report. progress(done, total) after each frame.
std::vector<FrameMarkersReport> markers_from_images(Session& s, const MarkersFromImagesOptions& o,
                                                    const std::function<void(int, int)>& progress = {});

// One frame: spots in each camera's image, points, names. `predicted` as label_points takes it.
struct FrameMarkers {
  std::vector<std::vector<Spot>> spots;
  std::vector<TriangulatedPoint> points;
  LabelResult labels;
};
FrameMarkers frame_markers(const CameraRig& rig, const std::vector<Image>& images, const MatX3& base_markers, const MatX3* predicted,
                           const MarkersFromImagesOptions& o);

// A camera image with what was found drawn over it: every spot circled, each named
// marker's spot in green with its name, spots no marker took in red.
Image detection_overlay(const Image& img, const std::vector<Spot>& spots, const FrameMarkers& fm, int camera, const Layout& layout);

}  // namespace facerig
