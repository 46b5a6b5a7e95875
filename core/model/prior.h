// A prior over the control displacements, learned from the training frames: given some
// coordinates of some controls (what an artist dragged, or the markers a capture kept),
// the most plausible values of all the others. Direct manipulation with a learned prior
// (Lau, Chai, Xu, Shum 2009, "Face Poser"; Lewis & Anjyo 2010).
//
// One family holds the candidates, chosen by cross validation at training (errors counted
// on the face, through the training's own map from controls to motion): the linear
// conditional through the rest pose (a global ridge regression of every coordinate on the
// given ones), a local one (the same regression weighted towards the training frames whose
// given coordinates are near the query, shrunk towards the global one), and the nearest
// training poses (a kernel average). The linear ones go through the origin: controls given
// at rest complete to rest. A drag past the training range keeps growing along the
// direction the nearest poses learnt (as the square root of the overshoot), instead of
// stopping at the last training frame or running away with the drag.
#pragma once
#include <atomic>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace facerig {

enum class PriorFamily { Linear = 0, Local = 1, Nearest = 2 };
std::string to_string(PriorFamily f);

// Local: how each completed coordinate is pulled back towards rest, so that what the
// given coordinates do not tell stays at rest instead of taking a guess.
// - Share: scaled by how much of the near poses' motion there the given coordinates
//   explain (its weighted R², 0..1).
// - Spread: scaled by g² / (g² + s²), g the guess and s² the near poses' weighted mean
//   squared residual about the local regression there (Wiener's shrinkage of a noisy
//   estimate towards the prior's mean, rest): a guess small beside how much the near poses
//   disagree (a smile and a squint both raise the cheeks; only the smile moves the lips)
//   stays near rest, a guess they agree on is kept.
enum class PriorShrink { None = 0, Share = 1, Spread = 2 };
std::string to_string(PriorShrink s);

struct PriorParams {
  PriorFamily family = PriorFamily::Linear;
  double bandwidth_mm = 0;  // kernel width over the given coordinates (RMS per coordinate, mm); Local and Nearest
  double local_share = 0;   // Local: weight of the local moments against the global ones (0..1)
  double ridge_mm2 = 0.25;  // added to the given coordinates' second moments (their noise, mm²)
  PriorShrink shrink = PriorShrink::None;  // Local: how a guess is pulled back towards rest
  // Local and Nearest: how a query far from every training pose is pulled back towards rest
  // (0: not; files before format 6). The guess is scaled by n / (n + novelty_poses), n the
  // training poses near the query (their Gaussian count over the kernel's width, or
  // kNoveltyWidth times the markers' noise where that is wider): a query unlike every training
  // pose (another performer's pucker, its lips 5-6 mm forward as no take showed) stays near
  // rest instead of copying the one nearest pose (a funnel's open jaw).
  double novelty_poses = 0;
  // Controls that, given alone, tell the others too little: the cross validation found the
  // completion from them closes under kQuietGain of the others' error. Constraints on quiet
  // controls only leave the others at rest (a guess from little is worse than none on a
  // face the training never showed). Per control, given in 3D and given in a view plane
  // (fewer axes); empty: none quiet (files from before they were kept).
  std::vector<uint8_t> quiet_3d, quiet_plane;
  // What a control does not tell across takes, coordinate by coordinate:
  // untold_3d[k · 3·controls + c] is 1 when, with whole takes held out, completing
  // coordinate c (3j + axis) from control k alone (given in 3D; untold_plane: in a view
  // plane) left kUntoldLoss times the error on the face of leaving it at rest: a habit of
  // the takes (a performer who frowns as the lower lip drops), not what the face does. Such
  // a coordinate stays at rest unless another given control tells it. Per coordinate, not
  // per control: on development person 31 the lower lip told nothing of the nose wings' rise
  // (the takes' performers sneered by habit) but told their depth, which a gate per control
  // left at rest too (the lower lip pair in 3D: 81 -> 91 % of the gap). Empty: every control
  // told (a single take, or files before format 7; format-7 files, per control, are read as
  // every coordinate of the control).
  std::vector<uint8_t> untold_3d, untold_plane;
  // The same for a mirrored pair given together (as a drag with mirror on gives it), learnt
  // from the pair's own probes: untold_pair_3d[k · 3·controls + c] for the pair (k,
  // mirror[k]), k < mirror[k]. Each of a pair alone may tell a coordinate where together
  // they do not (development person 31's lower lip corners: the right one alone left the
  // nose wings at rest in x, y, the left one completed them, and a held-out take's eyes went
  // 0.07 mm worse). Empty (files before format 8): a pair given together tells what either does.
  std::vector<int> mirror;  // each control's mirror partner or -1
  std::vector<uint8_t> untold_pair_3d, untold_pair_plane;
};
inline constexpr double kQuietGain = 0.2;
// A clear loss, not the noise of a cross validation over a few takes: on development people
// a lower lip completing the brows lost 1.5-2x, a chin completing the lip corners (which
// helped on the held-out take) 1.1-1.5x.
inline constexpr double kUntoldLoss = 1.5;
inline constexpr double kNoveltyWidth = 1.5;

// Constraints on control displacements d (3·controls): A d = z, rows of A orthonormal
// (unit axes of some controls, or a drag's two screen axes). #A rows by 3·controls.
struct ControlConstraints {
  Eigen::MatrixXd A;
  Eigen::VectorXd z;
  int rows() const { return static_cast<int>(A.rows()); }
  // Adds "coordinate axis (0..2) of control k equals value".
  void add_axis(int controls, int k, int axis, double value);
  // Adds "the component of control k's displacement along unit direction u equals value".
  void add_direction(int controls, int k, const Eigen::Vector3d& u, double value);
};

// Which coordinates of which control are given: axes bit 0 x, 1 y, 2 z (head frame).
struct GivenAxes {
  int control = -1;
  int axes = 7;
};

class ControlPrior {
 public:
  ControlPrior() = default;
  // samples: training frames by 3·controls (mm), at rest snapped as the regressor sees them.
  ControlPrior(Eigen::MatrixXd samples, PriorParams params);
  bool empty() const { return samples_.rows() == 0; }
  const PriorParams& params() const { return params_; }
  // The most plausible d with A d = z exactly (the given coordinates stay as given). No
  // constraint at all: rest (zero).
  Eigen::VectorXd complete(const ControlConstraints& c) const;
  // Whether every control the constraints touch is quiet for how it is given.
  bool only_quiet(const ControlConstraints& c) const;
  void set_quiet(std::vector<uint8_t> quiet_3d, std::vector<uint8_t> quiet_plane);
  void set_untold(std::vector<uint8_t> untold_3d, std::vector<uint8_t> untold_plane);
  void set_untold_pairs(std::vector<int> mirror, std::vector<uint8_t> untold_pair_3d, std::vector<uint8_t> untold_pair_plane);

 private:
  static constexpr double kMinRangeMm = 0.5;  // a given coordinate that moved less in training tells no range
  // How far past the training range z lies along its ray from rest (1: within it); Z: the
  // samples' given coordinates.
  double overshoot(const Eigen::MatrixXd& Z, const Eigen::VectorXd& z) const;
  Eigen::VectorXd complete_within(const Eigen::MatrixXd& A, const Eigen::MatrixXd& Z, const Eigen::VectorXd& z) const;
  // how: per control, how the constraints touch it (0 not, 2 in a plane or fewer axes, 3 in all).
  bool only_quiet(const std::vector<int>& how) const;
  // Sets to rest every coordinate no control the constraints touch tells (untold_3d,
  // untold_plane; a mirrored pair touched alike counts as one, by its pair flags).
  void leave_untold_at_rest(const std::vector<int>& how, Eigen::VectorXd& d) const;
  // The flags by which control k, touched as how says, tells the coordinates (their row k): the
  // pair's where k and its partner are touched alike and k comes first, the single
  // control's where the partner is not; null where k is counted with its partner.
  const std::vector<uint8_t>* told_by(const std::vector<int>& how, int k) const;
  // Local and Nearest: how much of a guess is kept for how few training poses lie near the
  // query (novelty_poses), 0..1; d2: the samples' squared distances to it, per coordinate.
  double novelty_keep(const Eigen::VectorXd& d2) const;
  // Per coordinate, how far a local guess d is kept (0..1), as params_.shrink says.
  Eigen::VectorXd kept_share(const Eigen::MatrixXd& B, const Eigen::MatrixXd& Z, const Eigen::VectorXd& w, const Eigen::MatrixXd& A,
                             const Eigen::VectorXd& d) const;
  // samples_ Aᵀ and samples_ (I - AᵀA), cheaply where A's rows are unit axes.
  Eigen::MatrixXd given_part(const Eigen::MatrixXd& A) const;
  Eigen::MatrixXd free_part(const Eigen::MatrixXd& A) const;
  Eigen::MatrixXd samples_;  // frames by 3·controls
  Eigen::MatrixXd moment_;   // samplesᵀ samples / frames (3·controls square)
  PriorParams params_;
};

// One candidate of the cross validation, and what it scored: the mean over the probe
// sets of the squared error the free coordinates make, relative to leaving them at rest (1: no
// better than rest, 0: exact), and the share of (probe, expression label) pairs it made
// worse than rest, both on the face (through the metric). It is chosen by relative_error
// plus how much it loses on those pairs.
struct PriorCandidate {
  PriorParams params;
  double relative_error = 0, worse_share = 0, score = 0;
};

struct PriorFit {
  ControlPrior prior;
  std::vector<PriorCandidate> tried;  // every candidate, in the order tried (the linear one first)
  size_t chosen = 0;                  // index into tried
};

// The constraints "these coordinates are as in d" (3·controls, mm).
ControlConstraints given_constraints(const std::vector<GivenAxes>& given, const Eigen::VectorXd& d);
// d with every coordinate not given set to 0 (the others at rest).
Eigen::VectorXd only_given(const std::vector<GivenAxes>& given, const Eigen::VectorXd& d);

// What the cross validation asks the prior: each control alone in 3D and in x, y (a front
// view drag), and each mirror pair (partner[k] > k) the same. mirror: index of each
// control's partner or -1.
std::vector<std::vector<GivenAxes>> prior_probe_sets(int controls, const std::vector<int>& mirror);

// Learns the prior from the training frames X (frames by 3·controls, mm), choosing the
// family and its parameters by cross validation over fold (one entry per frame), over
// every other frame of each held-out fold; labels (one per frame, or empty) say which
// expression each frame shows. noise_mm: the markers' noise (the ridge). metric: how an
// error in the controls shows on the face (face_metric; empty: the controls' own squared
// error). The candidates run on `threads` threads (0: all cores); the result does not
// depend on how many. take (one entry per frame, or empty): which take each frame is from;
// where two takes show an expression of the same label, the chosen prior is cross
// validated once more with whole takes held out, on the frames of such expressions, to
// learn what each control does not tell the others (PriorParams::untold_3d). Stops with
// Error "cancelled" once *cancel is set (between candidates; null: runs to the end).
PriorFit learn_control_prior(const Eigen::MatrixXd& X, const std::vector<int>& fold, const std::vector<std::string>& labels,
                             const std::vector<int>& mirror, double noise_mm, int threads = 0, const Eigen::MatrixXd& metric = {},
                             const std::vector<int>& take = {}, const std::atomic<bool>* cancel = nullptr);

// How an error in the controls shows on the face: M (3·controls square) with eᵀ M e the
// mean squared vertex error (mm²) of the linear map from the controls X (frames by
// 3·controls) to the face's motion Y (frames by 3·vertices) that ridge regression finds.
Eigen::MatrixXd face_metric(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y, double ridge_mm2);

}  // namespace facerig
