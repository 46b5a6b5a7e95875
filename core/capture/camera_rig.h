// Calibrated cameras around the scanner, as the paper's capture rig has them (section 4.3),
// and their rig file: OpenCV FileStorage YAML that any OpenCV program reads.
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <string>
#include <vector>

#include "core/mesh.h"

namespace facerig {

// A pinhole camera with OpenCV's conventions: x_cam = R X + t (X in the session's frame,
// mm), z forward, pixel = K (distort(x/z, y/z)), distortion (k1, k2, p1, p2, k3).
struct Camera {
  std::string name;
  Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 5, 1> dist = Eigen::Matrix<double, 5, 1>::Zero();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Vec3 t = Vec3::Zero();
  int width = 0, height = 0;

  Vec3 to_camera(const Vec3& X) const { return R * X + t; }
  Vec3 center() const { return -R.transpose() * t; }
  // Pixel of X (distortion applied); false behind the camera.
  bool project(const Vec3& X, Eigen::Vector2d& px) const;
  // The lens model alone: normalised coordinates to distorted normalised coordinates.
  Eigen::Vector2d distort(const Eigen::Vector2d& xn) const;
};

struct CameraRig {
  std::vector<Camera> cameras;
  int index(const std::string& name) const;  // -1 when absent
};

// rig.yml: camera_count, then per camera i: camera_i_name, camera_i_K (3x3),
// camera_i_distortion (1x5), camera_i_R (3x3), camera_i_t (3x1, mm), camera_i_image_size
// (width, height). Written atomically; reading names the file and the missing key.
void write_rig(const std::filesystem::path& path, const CameraRig& rig);
CameraRig read_rig(const std::filesystem::path& path);

// A rig like the paper's: n cameras on an arc around the scanner, all looking at `target`
// (the face, in the session's frame) from `distance_mm`, spread over `spread_deg` left to
// right and a little up and down, image size w x h, focal length so that a face of
// `field_mm` fills the image height; slight lens distortion.
CameraRig ring_rig(int n, const Vec3& target, const Vec3& forward, double distance_mm, double spread_deg, int w, int h, double field_mm);

}  // namespace facerig
