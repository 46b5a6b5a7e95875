// The per-person face deformation model M (paper sections 2, 4.2, 5.3): training data
// from a session, training, posing, and the model file.
#pragma once
#include <algorithm>
#include <atomic>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/geom/closest.h"
#include "core/io/session.h"
#include "core/mesh.h"
#include "core/model/prior.h"
#include "core/model/regressor.h"

namespace facerig {

// ===== training data

struct DatasetOptions {
  bool use_truth = false;              // truth meshes and rigid motion instead of registrations
  std::vector<std::string> exclude;    // sequences left out
  std::vector<std::string> only;       // if given, just these sequences
  bool vertices = true;                // build Y (vertex displacements); false: dense markers only
  bool keep_missing_controls = false;  // keep frames with a control unseen (NaN in X) instead of dropping them
  bool fill_dense_from_mesh = false;   // dense_targets: an unseen dense marker read off the frame's registered mesh
  const std::atomic<bool>* cancel = nullptr;  // once set, reading stops at the next frame (Error "cancelled")
};

struct TrainingSet {
  std::vector<int> controls;  // layout indices of the control markers
  Eigen::MatrixXd X;          // frames by 3·controls: D_H, eq. 6 (mm)
  Eigen::MatrixXd Y;          // frames by 3N: D_S, eq. 9 (mm)
  Eigen::MatrixXd dense;      // frames by 3·dense: aligned dense-marker displacements (NaN unseen)
  // dense, where fill_dense_from_mesh gives unseen markers the frame's mesh under them
  // (targets to train on; scores keep to `dense`, what was seen). Else the same as dense.
  Eigen::MatrixXd dense_targets;
  std::vector<int> fold;      // the sequence of each frame
  std::vector<std::string> labels;
  std::vector<std::pair<int, int>> frames;  // (sequence, frame)
  std::vector<RigidTransform> rigid;        // the head motion used for each frame
  int dropped_missing = 0;                  // frames dropped for a missing control marker (only without vertices)
  int filled_missing = 0;                   // frames whose missing control markers were read off their mesh
  int dropped_unregistered = 0;             // frames without a registration (or truth)
};

// The stretch of time (0..blocks-1) a frame falls in: frame f of a sequence of n frames.
// Cross validation inside training and the control search both fold by it.
inline int time_block(int f, int n, int blocks) { return std::min(blocks - 1, f * blocks / std::max(1, n)); }

// Control markers of the named groups (every candidate in each) and single candidate
// markers, once each in layout order. Throws Error for a name that is neither.
std::vector<int> controls_from_groups(const Layout& layout, const std::vector<std::string>& groups);

// Throws Error naming the session file and `option` for a name in `names` that is no
// sequence of s: a misspelt held-out take would otherwise train the model on it, unsaid.
// build_training_set checks its exclude and only lists so.
void require_sequences(const Session& s, const std::vector<std::string>& names, const char* option);

// Throws the Error training would (fewer than 5 frames it can train on: registered ones,
// or with use_truth ones with a truth mesh and motion) from which files exist alone, so
// that a minute's search before training (train --controls auto, a fold of leave-one-out)
// does not run for nothing.
void require_training_frames(const Session& s, const DatasetOptions& opts);

// Rigid motion per frame: the registration's when the frame is registered, the recorded
// truth with use_truth, else the robust marker alignment.
TrainingSet build_training_set(const Session& s, const std::vector<int>& controls, const DatasetOptions& opts = {});

// ===== the model

struct TrainingSummary {
  int frames = 0, dropped_missing = 0, filled_missing = 0;
  double cv_rms_mm = -1;    // cross-validation RMS of vertex displacement (-1: not run)
  double train_rms_mm = 0;  // RMS on the training frames
  double seconds = 0;       // how long training took (not written to the file: the same training, the same bytes)
  std::string source;                 // "registered" or "truth"
  int problems = 0, unconverged = 0;  // SVR problems solved, and those stopped at the iteration cap
};

// What posing from markers used: the head motion found from the markers, the control
// displacements (eq. 6, missing ones imputed) and which controls were seen.
struct MarkerPose {
  MatX3 V;
  RigidTransform rigid;
  Eigen::VectorXd d;
  std::vector<uint8_t> seen;
  std::string warning;  // non-empty: posed, but the head motion deserves a look (why)
};

// Markers that fit a rigid motion worse than AlignOptions::max_residual_mm (a very strong
// expression moves most of them) are still posed, with a warning, up to this RMS
// residual; past it they are not one head's markers in the layout's units.
constexpr double kPosableMarkerResidualMm = 10.0;

struct RigModel {
  Mesh base;  // S^b, mm
  Layout layout;
  MarkerFrame base_markers;   // H^b
  std::vector<int> controls;  // layout indices of the control points
  std::string units = "mm";
  int file_format = 0;  // the format version of the file it was loaded from (0: not loaded)
  Hyper hyper;
  TrainingSummary summary;
  Eigen::MatrixXd train_inputs;              // frames by 3·controls: the training D_H (ranges, imputation)
  std::vector<std::string> train_labels;     // the label of each training frame
  std::vector<std::string> train_sequences;  // the sequences it was trained on
  // Per layout marker, 0..1: how rigidly it rides with the head, learned from the training
  // frames' own head motion (registration on the scan, or the truth). Posing from markers
  // aligns on these, so that a jaw or a brow in motion does not tilt the head. Empty: the
  // robust alignment on every marker seen.
  Eigen::VectorXd marker_prior;
  std::unique_ptr<Regressor> regressor;

  Method method() const { return regressor->method(); }
  int num_controls() const { return static_cast<int>(controls.size()); }
  // Positions of the control points on the base (#controls by 3).
  MatX3 control_base_positions() const;
  // Vertex positions for control displacements d (3·controls, mm): S^b + M(d), where with
  // anchored_at_rest M(d) = f(d) - f(0) for the regressor f: the base mesh is the face at
  // rest, so controls at rest give exactly the base (registration's bias at rest, which
  // every training frame shares, cancels too).
  // tolerance_mm: how far the bound skin point may stay from a handle; 0 (the default, a
  // handle an artist placed) makes it follow exactly. Markers measured in a capture carry
  // their noise and the head-frame error of an alignment on markers alone, which the
  // regressor learnt to look past (its training inputs were measured the same way):
  // pose_markers passes kMarkerSkinTolerance times marker_noise_mm, so that the skin is
  // pulled only where the model missed a marker by more than that (at once the noise, on
  // development person 37 the correction cost 10 % of the held-out error: 0.354 -> 0.389 mm).
  // exact (optional, per control an axis mask: 1 x, 2 y, 4 z): the coordinates the skin
  // follows; the others are handles that follow the prior (the editor's free handles), and
  // there the skin takes what the followed ones' smooth field gives, as if they were not
  // there, instead of being held at a guess: a lip corner dragged past the cheek's free
  // handle then lifts the cheek instead of folding the skin between them. Null, or every
  // axis of every control: each handle is followed, as always.
  MatX3 pose(const Eigen::VectorXd& d, double tolerance_mm = 0, const std::vector<int>* exact = nullptr) const;
  static constexpr double kMarkerSkinTolerance = 4.0;
  double marker_noise_mm = 0;  // twice the median residual of the rigid markers in training
  // A face whose controls all move within the markers' noise is at rest: its control
  // displacements measured from markers become 0 before the regressor sees them
  // (snap_to_rest with marker_noise_mm), in training and in pose_markers alike, so
  // a face at rest poses as the base mesh instead of the noise the markers carry. Handles
  // an artist places (pose()) are taken as they are.
  bool denoise_controls = true;
  double control_noise_mm() const;  // the shrinkage's tau: marker_noise_mm, or 0 when off
  bool anchored_at_rest = true;
  Eigen::VectorXd rest_offset;  // f(0); set by prepare_posing()
  // The skin follows the handles: the surface point bound to each control moves by
  // exactly its control displacement in every pose, in the training range and past it.
  // The regressor's prediction is corrected by a smooth, local field (biharmonic over
  // the mesh, decaying over about 30 mm) that interpolates the controls' residual; its
  // basis is precomputed, so a pose costs one small matrix product more.
  bool skin_follows_handles = true;
  // Per base vertex, 0..1: how much of the regressor's motion the vertex takes (empty: all
  // of it). Where no marker is near, the capture measures no sliding of the skin and the
  // scan's motion is at its noise level; there the registration the model learnt from is
  // worse than no motion at all, so the model's motion fades out (motion_reach).
  Eigen::VectorXd reach;
  // Past twice the training range along a direction the training inputs span (their
  // principal directions about rest, each way its largest projection, at least the
  // markers' noise), the regressor's input grows as the square root of the overshoot: a
  // drag along what the training showed, or a stronger expression, continues linearly up
  // to twice as far as any frame went, while a combination no frame came near (lip corners
  // pulled with the cheeks held, Follow off) no longer runs the linear trend out into a
  // muzzle. The skin still follows every handle exactly (skin_basis takes the rest).
  Eigen::MatrixXd input_axes;   // 3·controls square, columns the directions; set by prepare_posing()
  Eigen::MatrixXd input_edges;  // 2 by directions: kInputReach times its range each way (+, -; mm)
  static constexpr double kInputReach = 2.0;
  static constexpr double kInputEdgeFloorMm = 0.25;  // also with no marker noise (truth training)
  // d as the regressor takes it (d itself when within every edge).
  Eigen::VectorXd bounded_input(const Eigen::VectorXd& d) const;
  void prepare_input_bound();
  std::vector<SurfacePoint> control_binding;  // set by prepare_posing()
  Eigen::MatrixXd skin_basis;                 // #V by #controls; set by prepare_posing()
  Eigen::MatrixXd skin_energy;                // #controls square: the field's energy (BiharmonicInterpolator::exact_energy)
  // Precomputes what pose() needs (after training or loading).
  void prepare_posing();
  // Where each control's bound skin point is on V (#controls by 3).
  MatX3 bound_points(const MatX3& V) const;
  // Missing controls (seen[k] = 0) are filled by the documented rule: the mean of the 5
  // training frames nearest in the controls that are present.
  Eigen::VectorXd impute(const Eigen::VectorXd& d, const std::vector<uint8_t>& seen) const;
  // The head motion from the markers alone (on the markers that ride rigidly, weighted by
  // marker_prior; robustly on all when too few of those are seen) and the control
  // displacements in that head frame (eq. 6; 0 where unseen, seen says which). Nothing
  // imputed or snapped. Training measures its inputs with it too, so the regressor learns
  // from the displacements pose_markers will give it, head-frame error included.
  // warning (optional): set when the fit is past the aligner's limit but posable.
  // Throws Error when the markers cannot be aligned.
  Eigen::VectorXd measure_controls(const MarkerFrame& scanner_markers, RigidTransform* rigid, std::vector<uint8_t>* seen,
                                   std::string* warning = nullptr) const;
  // From marker positions in scanner coordinates: measure_controls, imputation, snap to
  // rest and pose.
  MarkerPose pose_markers(const MarkerFrame& scanner_markers) const;
  // The prior over the controls (empty for models trained before it, or without it).
  ControlPrior prior;
  std::vector<PriorCandidate> prior_tried;  // what its cross validation measured (training only)
  // The most plausible control displacements where only c is known. Throws Error when the
  // model has no prior.
  Eigen::VectorXd complete(const ControlConstraints& c) const;
  // Posing from markers where only the given coordinates are read off them (those of a
  // control the frame does not see count as not given); the others are completed by the
  // prior, or with complete = false left at rest (the baseline). A non-null prior completes
  // them instead of the model's (evaluate's reference of a prior learnt elsewhere).
  MarkerPose pose_markers_given(const MarkerFrame& scanner_markers, const std::vector<GivenAxes>& given, bool complete = true,
                                const ControlPrior* prior = nullptr) const;
  MatX3 pose_from_markers(const MarkerFrame& scanner_markers) const { return pose_markers(scanner_markers).V; }
  // Per control coordinate, min and max of the training displacements.
  void control_ranges(Eigen::VectorXd& lo, Eigen::VectorXd& hi) const;
};

// Distance from each vertex of V to the nearest seen marker of bm.
Eigen::VectorXd distance_to_markers(const MatX3& V, const MarkerFrame& bm);

// How far a model's motion reaches (RigModel::reach). Per vertex: 1 within
// kReachFullMm of the nearest marker, fading (a half cosine) to 0 at kReachNoneMm; but a
// vertex whose motion over the training frames (motion_rms, mm) clearly exceeds the
// markers' noise keeps it however far it is (1 from 2 noise_mm, 0 under noise_mm), so a
// sparse layout keeps the motion the scans measured between its markers. On the
// development persons (77, 101) the model adds error from about 60 mm from every marker
// and none within 50.
constexpr double kReachFullMm = 50.0, kReachNoneMm = 70.0;
Eigen::VectorXd motion_reach(const Eigen::VectorXd& marker_distance, const Eigen::VectorXd& motion_rms, double noise_mm);

// The face at rest, within the markers' noise tau: when no control (3 coordinates) moves
// more than tau, every displacement becomes 0; when one moves 2 tau or more, d stays as it
// is; in between d is scaled down linearly (continuous, and nothing changes once the face
// clearly moves, so combinations and the trend keep their proportions).
Eigen::VectorXd snap_to_rest(const Eigen::VectorXd& d, double tau);
Eigen::MatrixXd snap_to_rest(const Eigen::MatrixXd& D, double tau);  // each row

struct TrainOptions {
  Method method = Method::SvrFast;
  // Hyperparameters are chosen by cross validation inside the training data. Folds: each sequence cut into cv_blocks stretches of time,
  // fold k holding the k-th stretch of every sequence, so that every fold sees every kind of expression (a take of its own per expression
  // family would otherwise be unpredictable from the others, and the choice would shrink the model); or, with cv_by_sequence, one fold per
  // sequence.
  bool choose_hyper = true;
  int cv_blocks = 5;
  bool cv_by_sequence = false;
  Hyper hyper;  // used as given when choose_hyper is false
  DatasetOptions data;
  int threads = 0;               // 0 = all cores
  bool denoise_controls = true;  // RigModel::denoise_controls
  bool reach = true;             // RigModel::reach, for registered targets (false, or the truth: the motion everywhere)
  bool prior = true;             // RigModel::prior, chosen by cross validation over the same folds
  // Once set, training stops at its next step (each stage, cross-validation solve and SVR
  // problem) with Error "cancelled"; the model being trained is dropped.
  const std::atomic<bool>* cancel = nullptr;
};

RigModel train_model(const Session& s, const std::vector<int>& controls, const TrainOptions& opts = {},
                     const std::function<void(const std::string&)>& log = {});

// Model file: magic "FACERIG\x01MODEL", version, a JSON header (everything a person may
// want to read), a binary payload and a CRC-32 of it all; written atomically.
// 2: linear trend, marker rigidity, training sequences; 3: reach; 4: prior; 5: the prior's shrink by name;
// 6: the prior's pull-back of a novel query; 7: what each control does not tell the others across takes;
// 8: the same coordinate by coordinate, and for mirrored pairs given together
inline constexpr int kModelFormatVersion = 8;
void save_model(const std::filesystem::path& path, const RigModel& model);
bool is_model_file(const std::filesystem::path& path);   // starts with the model magic
RigModel load_model(const std::filesystem::path& path);  // throws Error for damaged or foreign files
std::string describe_model(const std::filesystem::path& path);

}  // namespace facerig
