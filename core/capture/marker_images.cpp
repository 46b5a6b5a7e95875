#include "core/capture/marker_images.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/capture/sensor_noise.h"

namespace facerig {

namespace {

// Depth (camera z, mm) and shading of the nearest surface at every pixel.
struct Raster {
  int w = 0, h = 0;
  std::vector<float> depth, shade;  // depth: inf where no face
};

Raster rasterize(const Camera& cam, const MatX3& V, const MatX3i& F) {
  Raster r;
  r.w = cam.width;
  r.h = cam.height;
  r.depth.assign(static_cast<size_t>(r.w) * r.h, std::numeric_limits<float>::infinity());
  r.shade.assign(r.depth.size(), 0.f);
  std::vector<Eigen::Vector2d> px(V.rows());
  std::vector<double> z(V.rows());
  std::vector<uint8_t> ok(V.rows());
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    ok[i] = cam.project(V.row(i), px[i]);
    z[i] = cam.to_camera(V.row(i)).z();
  }
  const Vec3 C = cam.center();
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    if (!ok[a] || !ok[b] || !ok[c]) continue;
    const Vec3 pa = V.row(a), pb = V.row(b), pc = V.row(c);
    Vec3 n = (pb - pa).cross(pc - pa);
    if (n.norm() < 1e-12) continue;
    n.normalize();
    const Vec3 to_cam = (C - (pa + pb + pc) / 3).normalized();
    const double facing = n.dot(to_cam);
    if (facing <= 0) continue;  // back face
    // The UV lamps sit by the cameras: light from the viewing direction.
    const float s = static_cast<float>(0.25 + 0.75 * facing);
    const Eigen::Vector2d A = px[a], B = px[b], Cc = px[c];
    const double area = (B - A).x() * (Cc - A).y() - (B - A).y() * (Cc - A).x();
    if (std::abs(area) < 1e-12) continue;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({A.x(), B.x(), Cc.x()})))),
              x1 = std::min(r.w - 1, static_cast<int>(std::ceil(std::max({A.x(), B.x(), Cc.x()})))),
              y0 = std::max(0, static_cast<int>(std::floor(std::min({A.y(), B.y(), Cc.y()})))),
              y1 = std::min(r.h - 1, static_cast<int>(std::ceil(std::max({A.y(), B.y(), Cc.y()}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d p(x, y);  // pixel centres at whole numbers, as OpenCV has them
        const double w0 = ((B - p).x() * (Cc - p).y() - (B - p).y() * (Cc - p).x()) / area;
        const double w1 = ((Cc - p).x() * (A - p).y() - (Cc - p).y() * (A - p).x()) / area;
        const double w2 = 1 - w0 - w1;
        if (w0 < 0 || w1 < 0 || w2 < 0) continue;
        // Perspective-correct depth: 1/z is linear in the image.
        const double inv = w0 / z[a] + w1 / z[b] + w2 / z[c];
        const float d = static_cast<float>(1 / inv);
        const size_t k = static_cast<size_t>(y) * r.w + x;
        if (d < r.depth[k]) {
          r.depth[k] = d;
          r.shade[k] = s;
        }
      }
  }
  return r;
}

// Normal at a surface point: the nearest vertex's.
Vec3 nearest_normal(const MatX3& V, const MatX3& N, const Vec3& p) {
  Eigen::Index best = 0;
  (V.rowwise() - p.transpose()).rowwise().squaredNorm().minCoeff(&best);
  return N.row(best).transpose();
}

}  // namespace

namespace {

// Dot m's brightness share (MarkerImageOptions::dot_brightness_min).
double dot_glow(const MarkerImageOptions& o, Eigen::Index m) {
  if (o.dot_brightness_min >= 1.0) return 1.0;
  std::mt19937_64 rng(o.dot_seed * 0x9E3779B97F4A7C15ull + static_cast<uint64_t>(m));
  return std::uniform_real_distribution<double>(std::max(0.0, o.dot_brightness_min), 1.0)(rng);
}

// The light (BGR floats) as a single-sensor camera delivers it: sampled through an RGGB
// mosaic, noise on the samples, demosaiced (OpenCV's bilinear demosaicing).
Image bayer_image(const cv::Mat& img, float exposure, SensorNoise& noise) {
  cv::Mat raw(img.rows, img.cols, CV_8UC1);
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const int ch = (y % 2 == 0) ? (x % 2 == 0 ? 2 : 1) : (x % 2 == 0 ? 1 : 0);  // R G / G B, as BGR indices
      raw.at<uint8_t>(y, x) = to_8bit(exposure * img.at<cv::Vec3f>(y, x)[ch] + noise());
    }
  cv::Mat rgb;
  cv::cvtColor(raw, rgb, cv::COLOR_BayerBG2RGB);  // OpenCV names an RGGB mosaic by its second row's B G
  Image out;
  out.width = img.cols;
  out.height = img.rows;
  out.rgba.resize(static_cast<size_t>(img.cols) * img.rows * 4);
  cv::Mat rgba(img.rows, img.cols, CV_8UC4, out.rgba.data());
  cv::cvtColor(rgb, rgba, cv::COLOR_RGB2RGBA);
  return out;
}

}  // namespace

Image render_marker_image(const Camera& cam, const MatX3& V, const MatX3i& F, const MatX3& dots, const MarkerImageOptions& o, uint64_t seed,
                          std::vector<uint8_t>* visible) {
  const Raster r = rasterize(cam, V, F);
  // Skin under UV light: dim, bluish. Background: black. Channels B, G, R as floats.
  cv::Mat img(r.h, r.w, CV_32FC3, cv::Scalar(4, 4, 4));
  for (int y = 0; y < r.h; ++y)
    for (int x = 0; x < r.w; ++x) {
      const size_t k = static_cast<size_t>(y) * r.w + x;
      if (std::isfinite(r.depth[k])) img.at<cv::Vec3f>(y, x) = cv::Vec3f(70, 38, 52) * r.shade[k];
    }
  const MatX3 N = vertex_normals(V, F);
  if (visible) visible->assign(dots.rows(), 0);
  const Vec3 C = cam.center();
  for (Eigen::Index m = 0; m < dots.rows(); ++m) {
    const Vec3 P = dots.row(m);
    if (!P.allFinite()) continue;
    Eigen::Vector2d c;
    if (!cam.project(P, c)) continue;
    const int cx = static_cast<int>(std::lround(c.x())), cy = static_cast<int>(std::lround(c.y()));
    if (cx < 2 || cy < 2 || cx >= r.w - 2 || cy >= r.h - 2) continue;
    const Vec3 n = nearest_normal(V, N, P);
    const Vec3 view = (C - P).normalized();
    if (n.dot(view) < 0.2) continue;  // grazing or facing away
    // Hidden by the face: something clearly nearer at the dot's pixel.
    const double zc = cam.to_camera(P).z();
    if (r.depth[static_cast<size_t>(cy) * r.w + cx] < zc - 1.0) continue;
    if (visible) (*visible)[m] = 1;
    // The dot is a disc in the surface's tangent plane: its image through the local
    // Jacobian of the projection, covered at 4 x 4 samples a pixel.
    const Vec3 e1 = n.unitOrthogonal(), e2 = n.cross(e1);
    Eigen::Vector2d p1, p2;
    cam.project(P + 0.1 * e1, p1);
    cam.project(P + 0.1 * e2, p2);
    Eigen::Matrix2d J;
    J.col(0) = (p1 - c) / 0.1;
    J.col(1) = (p2 - c) / 0.1;
    const Eigen::Matrix2d Ji = J.inverse();
    const double reach = o.dot_radius_mm * J.colwise().norm().maxCoeff() + 2;
    const double glow = dot_glow(o, m);
    const int xa = std::max(0, static_cast<int>(c.x() - reach)), xb = std::min(r.w - 1, static_cast<int>(c.x() + reach));
    const int ya = std::max(0, static_cast<int>(c.y() - reach)), yb = std::min(r.h - 1, static_cast<int>(c.y() + reach));
    for (int y = ya; y <= yb; ++y)
      for (int x = xa; x <= xb; ++x) {
        int inside = 0;
        for (int sy = 0; sy < 4; ++sy)
          for (int sx = 0; sx < 4; ++sx) {
            const Eigen::Vector2d u = Ji * (Eigen::Vector2d(x - 0.5 + (sx + 0.5) / 4, y - 0.5 + (sy + 0.5) / 4) - c);
            inside += u.squaredNorm() <= o.dot_radius_mm * o.dot_radius_mm;
          }
        if (!inside) continue;
        const float cover = static_cast<float>(glow) * inside / 16.f;
        cv::Vec3f& v = img.at<cv::Vec3f>(y, x);
        v = (1 - cover) * v + cover * cv::Vec3f(60, 235, 90);
      }
  }
  if (o.blur_px > 0) cv::GaussianBlur(img, img, cv::Size(0, 0), o.blur_px);
  SensorNoise noise(seed, static_cast<float>(o.noise));
  if (o.bayer) return bayer_image(img, static_cast<float>(o.exposure), noise);
  Image out;
  out.width = r.w;
  out.height = r.h;
  out.rgba.resize(static_cast<size_t>(r.w) * r.h * 4);
  for (int y = 0; y < r.h; ++y)
    for (int x = 0; x < r.w; ++x) {
      const cv::Vec3f v = img.at<cv::Vec3f>(y, x);
      unsigned char* q = &out.rgba[(static_cast<size_t>(y) * r.w + x) * 4];
      for (int ch = 0; ch < 3; ++ch) q[ch] = to_8bit(static_cast<float>(o.exposure) * v[2 - ch] + noise());  // RGBA from BGR
      q[3] = 255;
    }
  return out;
}

}  // namespace facerig
