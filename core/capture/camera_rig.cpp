#include "core/capture/camera_rig.h"

#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>

#include "core/error.h"
#include "core/io/mesh_io.h"

namespace facerig {

Eigen::Vector2d Camera::distort(const Eigen::Vector2d& xn) const {
  const double x = xn.x(), y = xn.y(), r2 = x * x + y * y;
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3], k3 = dist[4];
  const double radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3));
  return {x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x), y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y};
}

bool Camera::project(const Vec3& X, Eigen::Vector2d& px) const {
  const Vec3 c = to_camera(X);
  if (c.z() <= 1e-9) return false;
  const Eigen::Vector2d d = distort({c.x() / c.z(), c.y() / c.z()});
  px = {K(0, 0) * d.x() + K(0, 1) * d.y() + K(0, 2), K(1, 1) * d.y() + K(1, 2)};
  return true;
}

int CameraRig::index(const std::string& name) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i].name == name) return static_cast<int>(i);
  return -1;
}

void write_rig(const std::filesystem::path& path, const CameraRig& rig) {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  fs << "camera_count" << static_cast<int>(rig.cameras.size());
  for (size_t i = 0; i < rig.cameras.size(); ++i) {
    const Camera& c = rig.cameras[i];
    const std::string p = "camera_" + std::to_string(i) + "_";
    cv::Mat K, D, R, t;
    cv::eigen2cv(c.K, K);
    Eigen::Matrix<double, 1, 5> d = c.dist.transpose();
    cv::eigen2cv(d, D);
    cv::eigen2cv(c.R, R);
    cv::eigen2cv(c.t, t);
    fs << p + "name" << c.name << p + "K" << K << p + "distortion" << D << p + "R" << R << p + "t" << t << p + "image_size"
       << cv::Size(c.width, c.height);
  }
  write_file_atomically(path, fs.releaseAndGetString());
}

CameraRig read_rig(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string text = read_text_file(path);
  CameraRig rig;
  try {
    cv::FileStorage fs(text, cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML);
    if (!fs.isOpened()) throw Error(file, "", "not an OpenCV FileStorage YAML file");
    auto need = [&](const std::string& key) {
      cv::FileNode n = fs[key];
      if (n.empty()) throw Error(file, key, "missing");
      return n;
    };
    const int n = static_cast<int>(need("camera_count"));
    if (n < 1 || n > 256) throw Error(file, "camera_count", std::to_string(n) + " cameras (1 to 256 expected)");
    for (int i = 0; i < n; ++i) {
      const std::string p = "camera_" + std::to_string(i) + "_";
      Camera c;
      c.name = static_cast<std::string>(need(p + "name"));
      cv::Mat K, D, R, t;
      need(p + "K") >> K;
      need(p + "distortion") >> D;
      need(p + "R") >> R;
      need(p + "t") >> t;
      cv::Size size;
      need(p + "image_size") >> size;
      if (K.rows != 3 || K.cols != 3) throw Error(file, p + "K", "must be 3x3");
      if (D.total() < 4 || D.total() > 5) throw Error(file, p + "distortion", "must hold 4 or 5 coefficients (k1 k2 p1 p2 [k3])");
      if (R.rows != 3 || R.cols != 3) throw Error(file, p + "R", "must be 3x3");
      if (t.total() != 3) throw Error(file, p + "t", "must hold 3 numbers");
      K.convertTo(K, CV_64F);
      D.convertTo(D, CV_64F);
      R.convertTo(R, CV_64F);
      t.convertTo(t, CV_64F);
      cv::cv2eigen(K, c.K);
      cv::cv2eigen(R, c.R);
      for (int k = 0; k < static_cast<int>(D.total()); ++k) c.dist[k] = D.at<double>(k);
      for (int k = 0; k < 3; ++k) c.t[k] = t.at<double>(k);
      c.width = size.width;
      c.height = size.height;
      if (c.width <= 0 || c.height <= 0) throw Error(file, p + "image_size", "must be positive");
      if (!c.K.allFinite() || !c.R.allFinite() || !c.t.allFinite() || !c.dist.allFinite())
        throw Error(file, p + "K", "camera " + c.name + " has a number that is not finite");
      if ((c.R.transpose() * c.R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-4 || c.R.determinant() < 0)
        throw Error(file, p + "R", "camera " + c.name + "'s R is not a rotation");
      rig.cameras.push_back(c);
    }
  } catch (const cv::Exception& e) { throw Error(file, "", std::string("unreadable rig file: ") + e.msg); }
  return rig;
}

CameraRig ring_rig(int n, const Vec3& target, const Vec3& forward, double distance_mm, double spread_deg, int w, int h, double field_mm) {
  CameraRig rig;
  const Vec3 back = -forward.normalized();  // from the face towards the scanner
  Vec3 up = Vec3::UnitY() - Vec3::UnitY().dot(back) * back;
  if (up.norm() < 1e-6) up = Vec3::UnitZ() - Vec3::UnitZ().dot(back) * back;
  up.normalize();
  const Vec3 side = up.cross(back);
  const double f = h * distance_mm / field_mm;
  for (int i = 0; i < n; ++i) {
    const double a = n > 1 ? (-0.5 + double(i) / (n - 1)) * spread_deg * M_PI / 180 : 0.0;
    const double e = (i % 2 ? 1 : -1) * 12.0 * M_PI / 180;  // alternately above and below
    const Vec3 dir = (std::cos(e) * (std::cos(a) * back + std::sin(a) * side) + std::sin(e) * up).normalized();
    const Vec3 C = target + distance_mm * dir;
    Camera c;
    c.name = "cam" + std::to_string(i);
    const Vec3 z = (target - C).normalized();  // looks at the face
    const Vec3 x = z.cross(up).normalized();   // image x to the right
    const Vec3 y = z.cross(x);                 // image y down
    c.R.row(0) = x.transpose();
    c.R.row(1) = y.transpose();
    c.R.row(2) = z.transpose();
    c.t = -c.R * C;
    c.K << f, 0, 0.5 * w + 3.5 * (i % 3 - 1), 0, f, 0.5 * h - 2.5 * (i % 2), 0, 0, 1;
    c.dist << -0.08 + 0.01 * (i % 3), 0.05, 0.0004 * (i % 2 ? 1 : -1), -0.0003, 0;
    c.width = w;
    c.height = h;
    rig.cameras.push_back(c);
  }
  return rig;
}

}  // namespace facerig
