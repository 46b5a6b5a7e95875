#include "core/capture/checkerboard.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/capture/sensor_noise.h"

namespace facerig {

std::vector<BoardPose> board_poses(int n, const Vec3& target, const Vec3& toward, const Checkerboard& b, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  const Vec3 z = -toward.normalized();  // the board's z points away from the cameras
  Vec3 y = Vec3::UnitY() - Vec3::UnitY().dot(z) * z;
  if (y.norm() < 1e-6) y = Vec3::UnitX() - Vec3::UnitX().dot(z) * z;
  y = -y.normalized();  // board y down, like an image's
  const Vec3 x = y.cross(z);
  Eigen::Matrix3d R0;
  R0.col(0) = x;
  R0.col(1) = y;
  R0.col(2) = z;
  const Vec3 centre_b(0.5 * (b.cols - 1) * b.square_mm, 0.5 * (b.rows - 1) * b.square_mm, 0);
  std::vector<BoardPose> out;
  for (int k = 0; k < n; ++k) {
    const Vec3 axis = Vec3(u(rng), u(rng), 0.3 * u(rng)).normalized();
    const double angle = 35.0 * M_PI / 180 * std::abs(u(rng));
    BoardPose p;
    p.R = R0 * Eigen::AngleAxisd(angle, axis).toRotationMatrix() * Eigen::AngleAxisd(0.3 * u(rng), Vec3::UnitZ()).toRotationMatrix();
    const Vec3 centre = target + 60 * u(rng) * x + 45 * u(rng) * y + 60 * u(rng) * z;  // over most of the field of view
    p.t = centre - p.R * centre_b;
    out.push_back(p);
  }
  return out;
}

namespace {

// Undistorted normalised coordinates of a distorted one (fixed-point iteration, as
// OpenCV's undistortPoints does).
Eigen::Vector2d undistort_normalized(const Camera& cam, const Eigen::Vector2d& xd) {
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 5; ++it) {
    const Eigen::Vector2d d = cam.distort(x);
    x += xd - d;
  }
  return x;
}

}  // namespace

CheckerboardRenderer::CheckerboardRenderer(const Camera& cam) : cam_(cam) {
  // The undistorted ray of 2 x 2 samples a pixel (pixel centres at whole numbers, as
  // OpenCV has them), computed once for every view.
  const double fx = cam.K(0, 0), fy = cam.K(1, 1), cx = cam.K(0, 2), cy = cam.K(1, 2), skew = cam.K(0, 1);
  rays_.resize(static_cast<size_t>(cam.width) * cam.height * 4);
  for (int y = 0; y < cam.height; ++y)
    for (int x = 0; x < cam.width; ++x)
      for (int s = 0; s < 4; ++s) {
        const int row = s / 2, col = s % 2;  // the sample's place in its pixel
        const double py = (y - 0.25 + 0.5 * row - cy) / fy;
        const double px = (x - 0.25 + 0.5 * col - cx - skew * py) / fx;
        rays_[(static_cast<size_t>(y) * cam.width + x) * 4 + s] = undistort_normalized(cam, {px, py});
      }
}

Image CheckerboardRenderer::render(const Checkerboard& b, const BoardPose& pose, uint64_t seed) const {
  const int w = cam_.width, h = cam_.height;
  cv::Mat img(h, w, CV_32F, cv::Scalar(70));
  // The board plane in the camera: n·X = d.
  const Eigen::Matrix3d Rc = cam_.R * pose.R;
  const Vec3 tc = cam_.R * pose.t + cam_.t;
  const Vec3 n = Rc.col(2);
  const double d = n.dot(tc);
  const double sq = b.square_mm;
  auto value = [&](const Eigen::Vector2d& xn) -> float {
    const Vec3 ray(xn.x(), xn.y(), 1);
    const double denom = n.dot(ray);
    if (std::abs(denom) < 1e-9) return 70;
    const double s = d / denom;
    if (s <= 0) return 70;
    const Vec3 pb = Rc.transpose() * (s * ray - tc);  // board coordinates, mm
    const double i = std::floor(pb.x() / sq) + 1, j = std::floor(pb.y() / sq) + 1;
    if (i < -1 || j < -1 || i > b.cols + 1 || j > b.rows + 1) return 70;           // beyond the board
    if (i < 0 || j < 0 || i > b.cols || j > b.rows) return 205;                    // the white border
    return (static_cast<long>(i) + static_cast<long>(j)) % 2 == 0 ? 205.f : 25.f;  // squares
  };
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Eigen::Vector2d* r = &rays_[(static_cast<size_t>(y) * w + x) * 4];
      img.at<float>(y, x) = (value(r[0]) + value(r[1]) + value(r[2]) + value(r[3])) / 4;
    }
  cv::GaussianBlur(img, img, cv::Size(0, 0), 0.7);
  SensorNoise noise(seed, 2.f);
  Image out;
  out.width = w;
  out.height = h;
  out.rgba.resize(static_cast<size_t>(w) * h * 4);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const uint8_t v = to_8bit(img.at<float>(y, x) + noise());
      unsigned char* q = &out.rgba[(static_cast<size_t>(y) * w + x) * 4];
      q[0] = q[1] = q[2] = v;
      q[3] = 255;
    }
  return out;
}

}  // namespace facerig
