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

namespace facerig {

// eq. 10: for each scan point, the distance to the nearest point of the reconstruction
// (V, F). Points farther than max_mm or nearest to a boundary triangle (the scan goes on
// past the mesh: neck, shoulders) are left out. Returns the distances kept.
std::vector<double> scan_errors(const MatX3& scan, const MatX3& V, const MatX3i& F, double max_mm = 15.0, int stride = 1);

struct Reconstruction {
  double scan_median_mm = 0;          // median E(t)_i over the frame's scan points
  double truth_mean_mm = NAN, truth_median_mm = NAN, truth_p95_mm = NAN;  // vertex error to truth
};

struct EvalFrame {
  std::string sequence, label;
  int frame = 0;
  Reconstruction model, biharmonic, no_motion;
};

struct EvalSummary {
  std::string label;  // "" = all frames
  int frames = 0;
  Reconstruction model, biharmonic, no_motion;  // medians over frames (truth: means)
};

struct EvalReport {
  std::vector<EvalFrame> frames;
  std::vector<EvalSummary> per_label;  // sorted by label
  EvalSummary overall;
};

struct EvalOptions {
  TrainOptions train;            // method, hyperparameters, data
  std::vector<int> controls;     // layout indices
  int scan_stride = 4;           // use every k-th scan point for E(t)_i
};

// Leave-one-sequence-out: for each sequence, a model trained on the others reconstructs it.
EvalReport evaluate_cross_validation(const Session& s, const EvalOptions& opts,
                                     const std::function<void(const std::string&)>& log = {});
// A trained model reconstructing the given sequences.
EvalReport evaluate_model(const RigModel& model, const Session& s, const std::vector<std::string>& sequences,
                          const EvalOptions& opts);

std::string eval_csv(const EvalReport& r);
std::string eval_labels_csv(const EvalReport& r);
std::string eval_chart_svg(const EvalReport& r);

}  // namespace facerig
