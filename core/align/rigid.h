// Rigid head alignment (paper section 4.3, eq. 5-7) and facerig's robust default.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/io/session.h"
#include "core/mesh.h"

namespace facerig {

// scanner = R · base + T.
struct RigidTransform {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 T = Vec3::Zero();
  Vec3 apply(const Vec3& p) const { return R * p + T; }
  Vec3 to_base(const Vec3& q) const { return R.transpose() * (q - T); }
  MatX3 apply(const MatX3& P) const;    // #P by 3
  MatX3 to_base(const MatX3& Q) const;  // #Q by 3
  static RigidTransform from(const Rigid& m);
  Rigid matrix() const;
  RigidTransform operator*(const RigidTransform& inner) const { return {R * inner.R, R * inner.T + T}; }  // inner first
};

// Weighted least-squares rotation and translation with obs ≈ R·base + T (Kabsch/Umeyama,
// reflection case handled). base, obs: #P by 3; w: #P weights or empty for all ones.
RigidTransform kabsch(const MatX3& base, const MatX3& obs, const Eigen::VectorXd& w = {});

// Robust rigid fit of two point sets in correspondence (obs ≈ R·base + T): Kabsch, then
// Tukey IRLS with the cut-off at tukey_c robust scales (1.4826 x the median residual of all
// the points, never under min_scale_mm): what moved on its own is left out.
RigidTransform robust_kabsch(const MatX3& base, const MatX3& obs, double tukey_c, double min_scale_mm);

// Weighted similarity (Umeyama): dst ≈ s·R·src + T, the reflection case handled.
void umeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, const std::vector<double>& w, double& s, RigidTransform& r);

enum class AlignMode {
  References,  // the paper: the layout's reference markers only
  Robust,      // every marker seen, robustly: RANSAC over triples, then Tukey IRLS
};

struct AlignOptions {
  AlignMode mode = AlignMode::Robust;
  double inlier_mm = 1.0;        // RANSAC inlier distance
  int ransac_trials = 300;       // triples tried (deterministic, seeded)
  double tukey_c = 4.0;          // Tukey cut-off in robust scales
  double min_scale_mm = 0.25;    // floor of the robust scale (marker noise)
  double max_residual_mm = 4.0;  // a frame whose trusted RMS residual exceeds this is refused:
                                 // a strong expression moves so many markers that a good fit
                                 // reaches 3 mm; markers of another head or in other units go
                                 // far beyond
  uint64_t seed = 1;
};

struct AlignResult {
  bool ok = false;
  std::string error;  // why the frame could not be aligned
  RigidTransform rigid;
  double residual_mm = 0;    // RMS over trusted markers
  std::vector<int> trusted;  // layout indices of the markers the fit trusted
  Eigen::VectorXd weights;   // final weight per layout marker (0 unseen or distrusted)
};

// Aligns one frame's markers to the base markers. prior: per layout marker weight from
// learn_marker_rigidity (empty: all 1). Never throws for bad frames: ok=false and error.
AlignResult align_markers(const Layout& layout, const MarkerFrame& base, const MarkerFrame& frame, const AlignOptions& opts = {},
                          const Eigen::VectorXd& prior = {});

// Refines a rigid motion on the parts of the scan that stay rigid: robust point-to-plane
// ICP of the scan (scanner frame) against the base mesh (base frame), Tukey-weighted so
// that what moved with the expression (brows, cheeks, mouth, jaw) drops out and the scalp,
// ears, temples and nose bridge carry the fit. base_normals: #V by 3 unit normals.
// ok=false with the reason when the scan does not confirm a motion: it hardly meets the
// base mesh, its trusted residual is over the limit, or too little of it agrees.
struct ScanRefineOptions {
  int iterations = 20;
  int stride = 4;                      // use every stride-th scan point
  int max_points = 10000;              // and at most about this many
  double max_distance_mm = 4.0;        // pairs farther apart are ignored
  double min_scale_mm = 0.35;          // floor of the robust scale (scan noise)
  double tukey_c = 2.0;                // Tukey cut-off in robust scales (tighter: less pull from skin that slid)
  double max_residual_mm = 2.0;        // a fit whose trusted residual exceeds this is refused
  double min_trusted_fraction = 0.25;  // and one that less than this share of the scan carries
};
struct ScanRefineResult {
  bool ok = false;
  std::string error;  // why the scan does not confirm the motion
  RigidTransform rigid;
  double residual_mm = 0;                 // RMS point-to-plane residual of the trusted pairs
  double trusted_fraction = 0;            // share of the used scan points that carried the fit
  std::vector<uint8_t> trusted_vertices;  // base vertices matched by trusted scan points
};
class KdTree;
ScanRefineResult refine_on_scan(const MatX3& base_V, const MatX3& base_normals, const KdTree& base_tree, const MatX3& scan,
                                const RigidTransform& init, const ScanRefineOptions& opts = {});

// Rigidity learned from a session: markers whose residual after alignment stays small
// over the frames are rigid. residuals: frames by markers (NaN where unseen). Returns a
// weight in [0, 1] per marker, 0.5 where the 80th percentile of the residual is
// rigid_mm * sqrt(ln 2). relative: the scale grows with the residual of the markers that
// ride most rigidly (noisier markers or a looser alignment), never below rigid_mm.
Eigen::VectorXd learn_marker_rigidity(const Eigen::MatrixXd& residuals, double rigid_mm = 0.6, bool relative = false);

}  // namespace facerig
