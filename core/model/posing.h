// What the editor needs of a model beyond posing: left/right partners, how far a pose is
// from the training data, a timeline of keyframes in control space, named poses and
// their files, presets from the training data, and the exports of a pose.
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/model/rig.h"

namespace facerig {

// Index of each control's mirror partner (_L <-> _R by name, else the control nearest to
// its mirror image across x = 0 within 5 mm), -1 when it has none.
std::vector<int> mirror_partners(const RigModel& m);

// How far control displacements d lie from the training data.
struct Extrapolation {
  std::vector<double> per_control_mm;  // distance outside the training range box, per control
  double nearest_frame_mm = 0;         // RMS per control to the nearest training frame
  bool outside = false;                // any control outside its range
};
Extrapolation extrapolation(const RigModel& m, const Eigen::VectorXd& d);
// Clamps d into the training ranges widened by margin_mm (soft limits).
Eigen::VectorXd clamp_to_training(const RigModel& m, const Eigen::VectorXd& d, double margin_mm);

struct NamedPose {
  std::string name;
  Eigen::VectorXd d;  // 3·controls, mm
};

struct Keyframe {
  double time = 0;    // seconds
  Eigen::VectorXd d;  // 3·controls, mm
};

// A cubic through the keyframes (sorted by time), clamped at the ends, that never
// overshoots them: each coordinate is a monotone piecewise Hermite curve (Fritsch and
// Butland's tangents, for keys at any spacing), flat at a key that is a peak, a trough or
// equal to a neighbour (two equal keys hold), and flat at the first and last key (the
// motion eases in and out). Between keys on a straight line, away from the ends, it is
// that line.
Eigen::VectorXd sample_timeline(const std::vector<Keyframe>& keys, double t);

// Poses and a timeline as JSON, tied to the model's control names (the file refuses to
// load against a model with other controls).
struct PoseDocument {
  std::vector<std::string> controls;
  Eigen::VectorXd current;
  // Per control, which head-frame axes the artist pinned (bit 0 x, 1 y, 2 z); the others
  // follow the model's prior. Files from before pins: every axis pinned.
  std::vector<int> pins;
  std::vector<NamedPose> poses;
  std::vector<Keyframe> keys;
};
void save_pose_document(const std::filesystem::path& p, const PoseDocument& doc);
PoseDocument load_pose_document(const std::filesystem::path& p, const RigModel& m);
std::vector<std::string> control_names(const RigModel& m);

// "NAME" or "NAME:AXES" items, comma separated (AXES among x, y, z: head-frame axes, so
// lip_corner_L:xy is a drag in the front view): which coordinates of which controls are
// given. Throws Error (field "only") for an unknown name, bad axes or an empty list.
std::vector<GivenAxes> parse_given_controls(const RigModel& m, const std::string& spec);

// The pose with the pinned axes as in d and every other axis as the prior completes it
// (d itself when everything is pinned). Throws Error when something is free and the model
// has no prior.
Eigen::VectorXd complete_pins(const RigModel& m, const Eigen::VectorXd& d, const std::vector<int>& pins);
std::vector<GivenAxes> pinned_axes(const std::vector<int>& pins);

// For each training label, the frame that represents it best: the one with the largest
// control displacement (the expression at its peak).
std::vector<NamedPose> training_presets(const RigModel& m);

// A posed mesh for export, the one writer of the CLI and the editor: glTF in metres (its
// convention) with normals, saying in asset.extras what it holds (units, model, pose);
// OBJ and PLY in mm, saying so in a comment. model_name and pose: free text for the file.
void export_pose(const std::filesystem::path& p, const RigModel& m, const MatX3& V, const std::string& model_name = "",
                 const std::string& pose = "");
inline constexpr double kMaxTimelineSeconds = 3600;  // keyframe times: 0 to an hour

// The timeline as a glTF animation: `samples` frames as morph targets of the base mesh
// (metres) with weights animated in time, one target at full weight per sample.
void export_timeline_gltf(const std::filesystem::path& p, const RigModel& m, const std::vector<Keyframe>& keys,
                          int samples_per_second = 10);

}  // namespace facerig
