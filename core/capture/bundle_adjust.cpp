#include "core/capture/bundle_adjust.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/stats.h"

namespace facerig {

namespace {

Eigen::Matrix3d rotation_of(const Vec3& w) {
  const double a = w.norm();
  if (a < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(a, w / a).toRotationMatrix();
}

// Where the parameters of each camera and view sit in the one parameter vector (-1: held).
struct ParameterLayout {
  std::vector<int> pose, intrinsics, view;
  int size = 0;
};
constexpr int kIntrinsics = 8;  // fx, fy, cx, cy, k1, k2, p1, p2

ParameterLayout make_layout(int cameras, int views, const std::vector<TargetSighting>& sightings, bool intrinsics) {
  ParameterLayout l;
  l.pose.assign(cameras, -1);
  l.intrinsics.assign(cameras, -1);
  l.view.assign(views, -1);
  std::vector<uint8_t> seen(views, 0);
  for (const auto& s : sightings) seen[s.view] = 1;
  for (int c = 0; c < cameras; ++c) {
    if (c > 0) l.pose[c] = l.size, l.size += 6;
    if (intrinsics) l.intrinsics[c] = l.size, l.size += kIntrinsics;
  }
  for (int v = 0; v < views; ++v)
    if (seen[v]) l.view[v] = l.size, l.size += 6;
  return l;
}

void perturb_pose(Eigen::Matrix3d& R, Vec3& t, const double* d) {
  R = rotation_of(Vec3(d[0], d[1], d[2])) * R;
  t += Vec3(d[3], d[4], d[5]);
}

void perturb_intrinsics(Camera& cam, const double* d) {
  cam.K(0, 0) += d[0];
  cam.K(1, 1) += d[1];
  cam.K(0, 2) += d[2];
  cam.K(1, 2) += d[3];
  for (int k = 0; k < 4; ++k) cam.dist[k] += d[4 + k];
}

// The step size of a central difference for each of a block's parameters.
double step_of(int kind, int k) {
  if (kind == 0) return k < 3 ? 1e-6 : 1e-4;                  // a pose: radians, mm
  if (k < 4) return 1e-3;                                      // focal lengths and centre: px
  return k < 6 ? 1e-6 : 1e-7;                                  // radial, tangential
}

// Residuals (pixel minus observed, 2 per point) of a sighting; `ok` marks the points in
// front of the camera.
void residuals(const Camera& cam, const TargetPose& view, const std::vector<Vec3>& target, const TargetSighting& s,
               Eigen::VectorXd& r, std::vector<uint8_t>& ok) {
  const size_t n = target.size();
  r.setZero(2 * n);
  ok.assign(n, 0);
  for (size_t i = 0; i < n; ++i) {
    Eigen::Vector2d p;
    if (!s.pixels[i].allFinite() || !cam.project(view.R * target[i] + view.t, p)) continue;  // NaN: a rejected corner
    r.segment<2>(2 * i) = p - s.pixels[i];
    ok[i] = 1;
  }
}

struct Totals {
  double cost = 0, sq = 0;
  long points = 0;
  std::vector<double> camera_sq;
  std::vector<long> camera_points;
};

double huber(double e, double k) { return e <= k ? 0.5 * e * e : k * (e - 0.5 * k); }

Totals evaluate(const std::vector<Camera>& cams, const std::vector<TargetPose>& views, const std::vector<Vec3>& target,
                const std::vector<TargetSighting>& sightings, double k) {
  Totals t;
  t.camera_sq.assign(cams.size(), 0);
  t.camera_points.assign(cams.size(), 0);
  Eigen::VectorXd r;
  std::vector<uint8_t> ok;
  for (const auto& s : sightings) {
    residuals(cams[s.camera], views[s.view], target, s, r, ok);
    for (size_t i = 0; i < target.size(); ++i) {
      if (!ok[i]) continue;
      const double e2 = r.segment<2>(2 * i).squaredNorm();
      t.cost += huber(std::sqrt(e2), k);
      t.sq += e2;
      ++t.points;
      t.camera_sq[s.camera] += e2;
      ++t.camera_points[s.camera];
    }
  }
  return t;
}

// Gauss-Newton normal equations of the robust cost, Jacobians by central differences
// block by block (a sighting touches its camera's pose and intrinsics and its view).
void normal_equations(const std::vector<Camera>& cams, const std::vector<TargetPose>& views, const std::vector<Vec3>& target,
                      const std::vector<TargetSighting>& sightings, const ParameterLayout& l, double k, Eigen::MatrixXd& H,
                      Eigen::VectorXd& g) {
  H.setZero(l.size, l.size);
  g.setZero(l.size);
  Eigen::VectorXd r0, rp, rm;
  std::vector<uint8_t> ok, okp, okm;
  for (const auto& s : sightings) {
    struct Block {
      int offset, kind, size;
    };
    std::vector<Block> blocks;
    if (l.pose[s.camera] >= 0) blocks.push_back({l.pose[s.camera], 0, 6});
    if (l.intrinsics[s.camera] >= 0) blocks.push_back({l.intrinsics[s.camera], 1, kIntrinsics});
    blocks.push_back({l.view[s.view], 2, 6});
    int m = 0;
    for (const auto& b : blocks) m += b.size;
    const int rows = static_cast<int>(2 * target.size());
    Eigen::MatrixXd J(rows, m);
    std::vector<int> index(m);
    residuals(cams[s.camera], views[s.view], target, s, r0, ok);
    int col = 0;
    for (const auto& b : blocks)
      for (int q = 0; q < b.size; ++q, ++col) {
        index[col] = b.offset + q;
        const double h = step_of(b.kind == 1 ? 1 : 0, q);
        double d[kIntrinsics] = {};
        Camera cp = cams[s.camera], cm = cams[s.camera];
        TargetPose vp = views[s.view], vm = views[s.view];
        d[q] = h;
        if (b.kind == 0) perturb_pose(cp.R, cp.t, d);
        if (b.kind == 1) perturb_intrinsics(cp, d);
        if (b.kind == 2) perturb_pose(vp.R, vp.t, d);
        d[q] = -h;
        if (b.kind == 0) perturb_pose(cm.R, cm.t, d);
        if (b.kind == 1) perturb_intrinsics(cm, d);
        if (b.kind == 2) perturb_pose(vm.R, vm.t, d);
        residuals(cp, vp, target, s, rp, okp);
        residuals(cm, vm, target, s, rm, okm);
        J.col(col) = (rp - rm) / (2 * h);
      }
    // Huber weights per point, from the current residual.
    for (size_t i = 0; i < target.size(); ++i) {
      double w = 0;
      if (ok[i] && okp[i] && okm[i]) {
        const double e = r0.segment<2>(2 * i).norm();
        w = e <= k ? 1.0 : k / e;
      }
      J.row(2 * i) *= std::sqrt(w);
      J.row(2 * i + 1) *= std::sqrt(w);
      r0.segment<2>(2 * i) *= std::sqrt(w);
    }
    const Eigen::MatrixXd JtJ = J.transpose() * J;
    const Eigen::VectorXd Jtr = J.transpose() * r0;
    for (int a = 0; a < m; ++a) {
      g[index[a]] += Jtr[a];
      for (int b = 0; b < m; ++b) H(index[a], index[b]) += JtJ(a, b);
    }
  }
}

void apply_step(std::vector<Camera>& cams, std::vector<TargetPose>& views, const ParameterLayout& l, const Eigen::VectorXd& step) {
  for (size_t c = 0; c < cams.size(); ++c) {
    if (l.pose[c] >= 0) perturb_pose(cams[c].R, cams[c].t, step.data() + l.pose[c]);
    if (l.intrinsics[c] >= 0) perturb_intrinsics(cams[c], step.data() + l.intrinsics[c]);
  }
  for (size_t v = 0; v < views.size(); ++v)
    if (l.view[v] >= 0) perturb_pose(views[v].R, views[v].t, step.data() + l.view[v]);
}

}  // namespace

namespace {

// Levenberg-Marquardt on the Huber cost from where the rig and views are.
BundleReport minimise(std::vector<Camera>& cameras, std::vector<TargetPose>& views, const std::vector<Vec3>& target,
                      const std::vector<TargetSighting>& sightings, const BundleOptions& o) {
  const ParameterLayout l = make_layout(static_cast<int>(cameras.size()), static_cast<int>(views.size()), sightings, o.refine_intrinsics);
  BundleReport rep;
  Totals cur = evaluate(cameras, views, target, sightings, o.huber_px);
  double lambda = 1e-4;
  Eigen::MatrixXd H;
  Eigen::VectorXd g;
  bool rebuild = true;
  for (int it = 0; it < o.max_iterations && l.size > 0; ++it) {
    rep.iterations = it + 1;
    if (rebuild) normal_equations(cameras, views, target, sightings, l, o.huber_px, H, g);
    Eigen::MatrixXd A = H;
    for (int i = 0; i < l.size; ++i) A(i, i) += lambda * std::max(H(i, i), 1e-12) + 1e-12;
    const Eigen::VectorXd step = A.ldlt().solve(-g);
    std::vector<Camera> c2 = cameras;
    std::vector<TargetPose> v2 = views;
    apply_step(c2, v2, l, step);
    const Totals next = evaluate(c2, v2, target, sightings, o.huber_px);
    if (step.allFinite() && next.cost < cur.cost) {
      const double gain = (cur.cost - next.cost) / std::max(cur.cost, 1e-300);
      cameras = std::move(c2);
      views = std::move(v2);
      cur = next;
      lambda = std::max(lambda / 4, 1e-9);
      rebuild = true;
      if (gain < 1e-12 || step.lpNorm<Eigen::Infinity>() < 1e-12) {
        rep.converged = true;
        break;
      }
    } else {
      lambda *= 8;
      rebuild = false;
      if (lambda > 1e8) {  // no step lowers the cost: at the minimum
        rep.converged = true;
        break;
      }
    }
  }
  rep.rms_px = cur.points ? std::sqrt(cur.sq / cur.points) : 0;
  rep.camera_rms_px.resize(cameras.size());
  for (size_t c = 0; c < cameras.size(); ++c)
    rep.camera_rms_px[c] = cur.camera_points[c] ? std::sqrt(cur.camera_sq[c] / cur.camera_points[c]) : 0;
  return rep;
}

}  // namespace

BundleReport adjust_rig(std::vector<Camera>& cameras, std::vector<TargetPose>& views, const std::vector<Vec3>& target,
                        const std::vector<TargetSighting>& sightings, const BundleOptions& o) {
  BundleReport rep = minimise(cameras, views, target, sightings, o);
  // Corners still farther off than the Huber threshold and 6 robust sigmas after the fit
  // are misdetections: dropped, and the fit run again without them. (A Huber weight still
  // lets one 30 px corner move a camera's centre by tenths of a millimetre.)
  std::vector<double> e;
  Eigen::VectorXd r;
  std::vector<uint8_t> ok;
  for (const auto& s : sightings) {
    residuals(cameras[s.camera], views[s.view], target, s, r, ok);
    for (size_t i = 0; i < target.size(); ++i)
      if (ok[i]) e.push_back(r.segment<2>(2 * i).norm());
  }
  if (e.empty()) return rep;
  const double cut = std::max(o.huber_px, 6 * 1.4826 * median(e));
  std::vector<TargetSighting> kept = sightings;
  int rejected = 0;
  for (auto& s : kept) {
    residuals(cameras[s.camera], views[s.view], target, s, r, ok);
    for (size_t i = 0; i < target.size(); ++i)
      if (ok[i] && r.segment<2>(2 * i).norm() > cut) {
        s.pixels[i].setConstant(std::numeric_limits<double>::quiet_NaN());
        ++rejected;
      }
  }
  if (rejected == 0) return rep;
  const int first = rep.iterations;
  rep = minimise(cameras, views, target, kept, o);
  rep.iterations += first;
  rep.rejected = rejected;
  return rep;
}

}  // namespace facerig
