// Camera calibration from checkerboard views (OpenCV): per camera intrinsics and lens
// distortion, then every camera's pose relative to a reference through views they share,
// then all of it adjusted together over every corner (bundle adjustment).
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/capture/camera_rig.h"
#include "core/io/image.h"

namespace facerig {

struct Checkerboard {
  int cols = 9, rows = 6;  // inner corners
  double square_mm = 20;
};

// ---- synthetic views, for tests and synth

// Board pose: board point (x, y, 0) in mm (origin at the first inner corner) maps to
// R (x, y, 0) + t in the rig's frame.
struct BoardPose {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
};
// `n` board poses spread around `target`, tilted up to 35° towards `toward` (a unit
// vector from the target to the cameras); deterministic for a seed.
std::vector<BoardPose> board_poses(int n, const Vec3& target, const Vec3& toward, const Checkerboard& b, uint64_t seed);
// The camera's images of the board (white squares on black, one square's border of white
// around the corners), grey, with sensor noise and blur, under normal light. Holds the
// camera's undistorted rays (2 x 2 samples a pixel), so each further view is cheap.
class CheckerboardRenderer {
 public:
  explicit CheckerboardRenderer(const Camera& cam);
  Image render(const Checkerboard& b, const BoardPose& pose, uint64_t seed) const;

 private:
  Camera cam_;
  std::vector<Eigen::Vector2d> rays_;
};

// ---- calibration

struct CameraCalibration {
  std::string name;
  int views = 0;                   // images where the board was found and used
  int dropped = 0;                 // images where its corners were found wrongly (left out)
  int images = 0;                  // images offered
  double reprojection_px = 0;      // RMS over its views through the adjusted rig
  double single_camera_px = 0;     // RMS of calibrateCamera on its views alone
  std::vector<std::string> found;  // file names of the views used
};
struct CalibrationResult {
  CameraRig rig;  // in the reference camera's frame (the first camera)
  std::vector<CameraCalibration> cameras;
  double rig_reprojection_px = 0;  // every corner of every view through the adjusted rig
  bool converged = true;           // the joint adjustment stopped at a minimum, not its cap
  int rejected_corners = 0;        // corners the adjustment dropped as misdetected
};
// dir: one folder per camera (its name), each holding images of the board; images with the
// same file name were taken at the same instant (the shared views that relate the
// cameras). Throws Error naming the folder when a camera has too few views or shares none.
CalibrationResult calibrate_rig(const std::filesystem::path& dir, const Checkerboard& b,
                                const std::function<void(const std::string&)>& log = {});

}  // namespace facerig
