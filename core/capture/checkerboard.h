// The calibration chart: a checkerboard's geometry, and synthetic views of it through a
// camera (for tests and synth), the images facerig calibrate reads.
#pragma once
#include <cstdint>
#include <vector>

#include "core/capture/camera_rig.h"
#include "core/io/image.h"

namespace facerig {

struct Checkerboard {
  int cols = 9, rows = 6;  // inner corners
  double square_mm = 20;
};

// ---- synthetic views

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

}  // namespace facerig
