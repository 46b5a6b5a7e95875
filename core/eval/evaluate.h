// Evaluating the model (paper section 6): leave-one-sequence-out cross validation, the
// scan error E(t)_i (eq. 10) and, where truth exists, vertex error, always beside two
// baselines: no motion (the base mesh) and biharmonic handle deformation of the control
// displacements (what an artist has without a learned model).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "core/io/session.h"
#include "core/model/rig.h"
#include "core/search/search.h"

namespace facerig {

// eq. 10: for each scan point, the distance to the nearest point of the reconstruction
// (V, F). Points farther than max_mm or nearest to a boundary triangle (the scan goes on
// past the mesh: neck, shoulders) are left out. Returns the distances kept.
std::vector<double> scan_errors(const MatX3& scan, const MatX3& V, const MatX3i& F, double max_mm = 15.0, int stride = 1);

struct Reconstruction {
  double scan_median_mm = 0;                                              // median E(t)_i over the frame's scan points
  double truth_mean_mm = NAN, truth_median_mm = NAN, truth_p95_mm = NAN;  // vertex error to truth
};

// Every test frame is reconstructed exactly as `facerig pose` does it: the head motion from
// the frame's markers alone (never the registration of the test scan), eq. 6, imputation
// of unseen controls, and the model. The scan is brought into the base frame by that same
// motion for E(t).
struct EvalFrame {
  std::string sequence, label;
  int frame = 0;
  Reconstruction model, biharmonic, no_motion;
  // With EvalOptions::only: model is the prior's completion of what is given; beside it
  // the others left at rest, and every control given (the model as pose_markers has it).
  Reconstruction at_rest, all_given;
  // Mean vertex error to the truth per head region (EvalReport::per_region), empty without truth.
  std::vector<double> model_region, biharmonic_region, no_motion_region;
  // The frame's own registration (what training would learn from it), in the true head
  // frame where the motion is known; NaN / empty when the frame is not registered. A
  // reference only: posing never reads it.
  double registration_mm = NAN;
  std::vector<double> registration_region;
  // With EvalOptions::only: every control's displacement (3 per control, head frame, mm) as
  // the completion has it, and as every marker gives it (pose_markers).
  Eigen::VectorXd completed_d, markers_d;
};

// Head regions for per-region figures, from the base mesh and the layout alone: a vertex
// within 20 mm of a marker belongs to the group of its nearest candidate marker (the face
// each group moves); the rest is "around the face" (20-60 mm from every marker) or
// "beyond the face" (scalp, back of head, neck: farther). Over those, the head in thirds
// by height (head_up): the markers' extent along it cut in three, what lies above the
// highest marker in the top third, below the lowest in the bottom one. A vertex is in one
// of the first regions and in one third.
struct HeadRegions {
  std::vector<std::string> names;
  std::vector<std::vector<int>> members;  // per region, its vertices
};
HeadRegions head_regions(const Mesh& base, const Layout& layout, const MarkerFrame& base_markers);

// The head's up direction in the base frame, from the layout alone (the format states no
// axis): from the markers of the groups acting the jaw and chin (AU17, AU26, AU27) to those
// of the brows (AU1, AU2, AU4). A layout without both kinds: the base frame's +y.
Vec3 head_up(const Layout& layout, const MarkerFrame& base_markers);

struct RegionSummary {
  std::string name;
  int vertices = 0;
  double model_mm = NAN, biharmonic_mm = NAN, no_motion_mm = NAN;  // mean over frames of the region's mean error
  double registration_mm = NAN;                                     // the same over the registered frames
};

struct EvalSummary {
  std::string label;  // "" = all frames
  int frames = 0;
  Reconstruction model, biharmonic, no_motion;  // medians over frames (truth: means)
  Reconstruction at_rest, all_given;            // with EvalOptions::only
};

struct EvalReport {
  std::vector<EvalFrame> frames;
  std::vector<EvalSummary> per_label;  // sorted by label
  EvalSummary overall;
  double registration_mm = NAN;  // mean vertex error of the frames' own registration (those registered)
  int registered_frames = 0;
  std::vector<RegionSummary> per_region;
  std::vector<std::string> unposable;  // "sequence frame: why" for frames whose markers could not be aligned
  std::vector<std::string> flagged;    // "sequence frame: why" for frames posed with a warning (MarkerPose::warning)
  std::vector<std::string> folds;      // per trained model: its sequences, controls and hyperparameters
  bool only = false;                   // posed from some controls only (EvalOptions::only)
  std::vector<std::string> control_names;  // with only: the model's controls, in order
  std::vector<int> given_axes;             // with only: per control, its given axes (bit 0 x, 1 y, 2 z; 0: completed)
};

struct EvalOptions {
  TrainOptions train;         // method, hyperparameters, data
  std::vector<int> controls;  // layout indices (cross validation without choose_controls)
  // Cross validation: choose the control points inside each fold by the search, on the
  // fold's training sequences only, as `train --controls auto` does.
  bool choose_controls = false;
  SearchOptions search;
  int scan_stride = 4;               // use every k-th scan point for E(t)_i
  bool allow_training_data = false;  // evaluate a model on sequences it was trained on
  // Non-empty: only these coordinates are read off the markers and the model's prior
  // completes the rest (evaluate_model only).
  std::vector<GivenAxes> only;
  // With only: complete each frame by the model's prior family learnt on its own take's
  // other frames (every marker's controls) instead of the training takes, and without what
  // those said of quiet or untold controls. A reference, not a way to pose: what a prior
  // that knew the evaluated performer's habits would give.
  bool own_take_prior = false;
};

// The sequences of `sequences` the model was trained on, when the session is the model's
// person (same base mesh); empty when none.
std::vector<std::string> training_overlap(const RigModel& model, const Session& s, const std::vector<std::string>& sequences);

// Leave-one-sequence-out: for each sequence, a model trained on the others reconstructs it.
// With choose_hyper the hyperparameters are chosen inside each fold (nested), and with
// choose_controls the control points too: nothing is picked by looking at the test take.
// opts.train.cancel stops the training, the search and the posing of each fold.
EvalReport evaluate_cross_validation(const Session& s, const EvalOptions& opts, const std::function<void(const std::string&)>& log = {});
// A trained model reconstructing the given sequences. Throws Error for sequences the model
// was trained on unless allow_training_data, and Error "cancelled" once opts.train.cancel
// is set (between frames).
EvalReport evaluate_model(const RigModel& model, const Session& s, const std::vector<std::string>& sequences, const EvalOptions& opts);

std::string eval_csv(const EvalReport& r);
std::string eval_labels_csv(const EvalReport& r);
std::string eval_regions_csv(const EvalReport& r);
// With EvalOptions::only: a row per frame and control, its given axes, the completion and
// what every marker says; empty (header only) otherwise.
std::string eval_controls_csv(const EvalReport& r);
std::string eval_chart_svg(const EvalReport& r);

}  // namespace facerig
