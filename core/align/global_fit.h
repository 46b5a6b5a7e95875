// Rigid alignment from no prior pose: nothing is assumed about how two frames are turned
// against each other (a camera rig calibrated in its first camera's frame, a scanner
// placed anyhow), so the search starts from rotations spread over all of SO(3).
#pragma once
#include <Eigen/Core>
#include <vector>

#include "core/align/rigid.h"
#include "core/mesh.h"

namespace facerig {

class KdTree;

// Rotations covering SO(3): `directions` axes on a Fibonacci sphere (where the rotation
// sends z), each with `rolls` turns about it; 64 x 8 leaves no rotation more than ~25°
// from a sample. Deterministic.
std::vector<Eigen::Matrix3d> rotation_samples(int directions = 64, int rolls = 8);

struct CloudFitOptions {
  double inlier_mm = 1.5;  // a point this close to the cloud lies on it
  int keep_best = 16;      // coarse starts refined in full (with 6, a calibrated 8-camera rig's true placement, ranked
                           // 9th-16th by the coarse score on one frame, was missed and the rig refused)
};
struct CloudFit {
  bool ok = false;
  RigidTransform T;             // cloud frame = T.apply(points' frame)
  double median_mm = 0;         // distance of the moved points to their clouds (all frames)
  double inlier_fraction = 0;   // share within inlier_mm
  double runner_up_fraction = 0;  // the best fit turned more than 15° from this one (0 when none)
};

// The rigid motion that puts unordered points onto point clouds, one cloud per set (the
// same motion for every set: markers and the scan of several frames, taken by fixed
// devices). The search runs on the first set; the fit is refined on all of them by
// trimmed point-to-point, then point-to-plane ICP. clouds[k] is the kd-tree of set k's cloud.
CloudFit fit_points_to_clouds(const std::vector<MatX3>& points, const std::vector<const KdTree*>& clouds,
                              const CloudFitOptions& o = {});

}  // namespace facerig
