// Camera calibration from checkerboard views (OpenCV): per camera intrinsics and lens
// distortion, then every camera's pose relative to a reference through views they share,
// then all of it adjusted together over every corner (bundle adjustment).
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/capture/camera_rig.h"
#include "core/capture/checkerboard.h"
#include "core/io/image.h"

namespace facerig {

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
