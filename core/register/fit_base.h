// A new person's base mesh (the paper's base frame S^b) from one neutral scan and a few
// landmarks: `facerig fit-base`. The sample face's topology is fitted to the scan in three
// steps: a similarity from the landmarks, the identity modes fitted to scan and landmarks
// (regularised, robust), then the registration core's non-rigid refinement on the face
// area. The result is a capture session with a base and no sequences yet.
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/face/face_model.h"
#include "core/io/landmarks.h"
#include "core/io/session.h"
#include "core/register/template_fit.h"

namespace facerig {

struct FitBaseOptions {
  std::string units;                   // "mm", "cm" or "m"; empty: detected from the landmarks' size
  int identity_modes = 100;            // identity modes fitted (at most what the template holds)
  int iterations = 30;                 // identity/similarity rounds
  double landmark_fit_sigma_mm = 0.6;  // a landmark's weight in the identity fit (σ per coordinate, mm)
  double landmark_sigma_mm = 2;        // the refinement's dead zone: a detector's or a click's error
  double max_landmark_scan_mm = 10;    // a landmark farther from the scan belongs to another file
  double landmark_weight = 20;         // a landmark against one vertex's scan term in the refinement
  double landmark_patch_mm = 4;        // and the skin around it that it pulls (a detector's point is not a vertex)
  RegisterOptions refine;              // the non-rigid refinement (the registration core)
};

struct FitBaseResult {
  Mesh base;            // face area, sample face vertex order, mm, scan frame
  MarkerFrame markers;  // every layout marker at its bound point on `base`
  std::string units;    // the scan's units
  bool units_detected = false;
  double unit_scale = 1;  // scan units -> mm
  RigidTransform rigid;   // template frame -> scan frame (mm), with `scale`
  double scale = 1;
  std::vector<double> identity;                                   // fitted identity weights
  std::vector<std::pair<std::string, double>> landmark_error_mm;  // each landmark's distance to the fitted face
  double landmark_rms_mm = 0;
  double scan_median_mm = 0, scan_p95_mm = 0;  // scan points to the fitted face where they overlap
  int overlap_points = 0;
  double coverage = 0;             // face vertices the refinement found scan under
  int flipped = 0;                 // triangles turned over against the template (posed as the fit placed it): what a viewer sees as folds
  std::vector<int> flipped_faces;  // which (rows of base.F)
  int untangled = 0;               // vertices moved to turn folds (against the template) back over, before and after the refinement
  std::vector<std::pair<std::string, double>> contour_landmark_mm;  // jaw-line landmarks used as a contour: distance to the fitted surface
  double seconds = 0;
  std::vector<std::string> notes;   // what was decided (units, ...)
  std::vector<Landmark> landmarks;  // as given (the scan's units)
};

// scan: the neutral scan as read (any units, mesh or point cloud); model: the template
// (sample face); layout and layout_markers: the marker layout and its positions on the
// template's neutral face. progress(stage, fraction). Throws Error naming the problem.
FitBaseResult fit_base(const Mesh& scan, const std::vector<Landmark>& landmarks, const FaceModel& model, const Layout& layout,
                       const MarkerFrame& layout_markers, const FitBaseOptions& opts = {},
                       const std::function<void(const std::string&, double)>& progress = {}, const std::string& scan_name = "scan");

// Writes DIR/{base.ply, base_markers.csv, layout.json, fit.json, session.json}: all or
// nothing (built in a sibling folder, then renamed). DIR must be absent or empty.
void write_base_session(const std::filesystem::path& dir, const FitBaseResult& fit, const Layout& layout, const std::string& subject = "");

}  // namespace facerig
