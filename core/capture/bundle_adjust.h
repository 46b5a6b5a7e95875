// Joint refinement of a camera rig over every view of a known planar target (bundle
// adjustment): every camera's intrinsics and lens, every camera's pose but the first's
// (the gauge), and every view's board pose, by Levenberg-Marquardt on the reprojection
// error of all corners at once. Per-camera calibration followed by averaging of board
// poses leaves each camera's pose as good as its own depth estimate of the board; the
// joint fit lets every camera that saw a view pin it.
#pragma once
#include <Eigen/Core>
#include <vector>

#include "core/capture/camera_rig.h"

namespace facerig {

struct TargetPose {  // target point p maps to R p + t in the rig's frame
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
};

// One camera's sight of one view: the pixel of every target point (same order as the
// target's points).
struct TargetSighting {
  int camera = 0, view = 0;
  std::vector<Eigen::Vector2d> pixels;
};

struct BundleOptions {
  bool refine_intrinsics = true;  // fx, fy, cx, cy, k1, k2, p1, p2 (skew and k3 held)
  int max_iterations = 100;
  double huber_px = 1.0;  // corners farther off than this weigh less, and past it and 6 robust
                          // sigmas after the fit they are dropped (a misdetected corner)
};

struct BundleReport {
  double rms_px = 0;                  // over every corner kept, every sighting
  int rejected = 0;                   // corners dropped as misdetected (past huber_px and 6 robust sigmas)
  std::vector<double> camera_rms_px;  // per camera, over its sightings
  int iterations = 0;
  bool converged = false;
};

// Refines `cameras` (camera 0's pose held) and `views` in place. Sightings name a camera
// and a view by index; a view seen by no camera is left as it is.
BundleReport adjust_rig(std::vector<Camera>& cameras, std::vector<TargetPose>& views, const std::vector<Vec3>& target,
                        const std::vector<TargetSighting>& sightings, const BundleOptions& options = {});

}  // namespace facerig
