#include "core/align/rigid.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>

#include "core/geom/kdtree.h"
#include "core/stats.h"

namespace facerig {

MatX3 RigidTransform::apply(const MatX3& P) const { return MatX3((P * R.transpose()).rowwise() + T.transpose()); }
MatX3 RigidTransform::to_base(const MatX3& Q) const { return MatX3((Q.rowwise() - T.transpose()) * R); }

RigidTransform RigidTransform::from(const Rigid& m) {
  RigidTransform r;
  r.R = m.leftCols<3>();
  r.T = m.col(3);
  return r;
}

Rigid RigidTransform::matrix() const {
  Rigid m;
  m.leftCols<3>() = R;
  m.col(3) = T;
  return m;
}

RigidTransform kabsch(const MatX3& base, const MatX3& obs, const Eigen::VectorXd& w_in) {
  const Eigen::Index n = base.rows();
  const Eigen::VectorXd w = w_in.size() == n ? w_in : Eigen::VectorXd::Ones(n);
  const double sw = w.sum();
  RigidTransform r;
  if (n == 0 || sw <= 0) return r;
  const Vec3 cb = (base.transpose() * w) / sw, co = (obs.transpose() * w) / sw;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  for (Eigen::Index i = 0; i < n; ++i) H += w[i] * (Vec3(base.row(i)) - cb) * (Vec3(obs.row(i)) - co).transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) D(2, 2) = -1;  // no reflections
  r.R = svd.matrixV() * D * svd.matrixU().transpose();
  r.T = co - r.R * cb;
  return r;
}

namespace {

// Smallest singular value of the centred points over their spread: ~0 for collinear sets.
double flatness(const MatX3& P) {
  if (P.rows() < 3) return 0;
  const MatX3 C = P.rowwise() - P.colwise().mean();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(C);
  const auto& s = svd.singularValues();
  return s[0] > 0 ? s[1] / s[0] : 0;
}

}  // namespace

namespace {

// Each marker's distance from where the motion r takes its base position.
Eigen::VectorXd marker_residuals(const MatX3& B, const MatX3& O, const RigidTransform& r) {
  Eigen::VectorXd e(B.rows());
  for (Eigen::Index k = 0; k < B.rows(); ++k) e[k] = (r.apply(Vec3(B.row(k))) - Vec3(O.row(k))).norm();
  return e;
}

// RANSAC over marker triples: the rigid majority wins even when many markers move. Returns
// `r` itself when no triple scores.
RigidTransform ransac_triples(const MatX3& B, const MatX3& O, const Eigen::VectorXd& pw, const AlignOptions& o, RigidTransform r) {
  const Eigen::Index n = B.rows();
  std::mt19937_64 rng(o.seed);
  std::uniform_int_distribution<Eigen::Index> pick(0, n - 1);
  double best_score = -1;
  for (int t = 0; t < o.ransac_trials; ++t) {
    const Eigen::Index a = pick(rng), b = pick(rng), c = pick(rng);
    if (a == b || b == c || a == c) continue;
    MatX3 b3(3, 3), o3(3, 3);
    b3 << B.row(a), B.row(b), B.row(c);
    o3 << O.row(a), O.row(b), O.row(c);
    if (flatness(b3) < 0.05) continue;
    const RigidTransform cand = kabsch(b3, o3);
    const Eigen::VectorXd e = marker_residuals(B, O, cand);
    double score = 0;
    for (Eigen::Index k = 0; k < n; ++k)
      if (e[k] < o.inlier_mm) score += pw[k] * (1 - std::pow(e[k] / o.inlier_mm, 2));
    if (score > best_score) {
      best_score = score;
      r = cand;
    }
  }
  return r;
}

// Tukey IRLS from r: the weights w (prior pw times Tukey's) and the motion they give.
// The scale comes from the points still weighed (scale_from_all: from every point).
RigidTransform tukey_irls(const MatX3& B, const MatX3& O, const Eigen::VectorXd& pw, const AlignOptions& o, RigidTransform r,
                          Eigen::VectorXd& w, bool scale_from_all = false) {
  const Eigen::Index n = B.rows();
  for (int it = 0; it < 30; ++it) {
    const Eigen::VectorXd e = marker_residuals(B, O, r);
    std::vector<double> ev;
    for (Eigen::Index k = 0; k < n; ++k)
      if (w[k] > 0 || it == 0 || scale_from_all) ev.push_back(e[k]);
    const double s = std::max(o.min_scale_mm, 1.4826 * median(ev));
    const double c = o.tukey_c * s;
    for (Eigen::Index k = 0; k < n; ++k) w[k] = e[k] < c ? pw[k] * std::pow(1 - std::pow(e[k] / c, 2), 2) : 0.0;
    if (w.sum() <= 0) break;
    const RigidTransform next = kabsch(B, O, w);
    const double change = (next.R - r.R).norm() * 100 + (next.T - r.T).norm();
    r = next;
    if (change < 1e-9) break;
  }
  return r;
}

}  // namespace

RigidTransform robust_kabsch(const MatX3& base, const MatX3& obs, double tukey_c, double min_scale_mm) {
  AlignOptions o;
  o.tukey_c = tukey_c;
  o.min_scale_mm = min_scale_mm;
  const Eigen::VectorXd ones = Eigen::VectorXd::Ones(base.rows());
  Eigen::VectorXd w = ones;
  return tukey_irls(base, obs, ones, o, kabsch(base, obs), w, true);
}

AlignResult align_markers(const Layout& layout, const MarkerFrame& base, const MarkerFrame& frame, const AlignOptions& o,
                          const Eigen::VectorXd& prior) {
  AlignResult res;
  const int nm = static_cast<int>(layout.markers.size());
  res.weights = Eigen::VectorXd::Zero(nm);
  std::vector<int> use;
  for (int i = 0; i < nm; ++i) {
    if (!frame.seen[i] || !base.seen[i]) continue;
    if (o.mode == AlignMode::References && layout.markers[i].role != MarkerRole::Reference) continue;
    if (prior.size() == nm && prior[i] <= 0) continue;
    use.push_back(i);
  }
  if (use.size() < 3) {
    res.error = "fewer than 3 usable markers (" + std::to_string(use.size()) + ")";
    return res;
  }
  MatX3 B(use.size(), 3), O(use.size(), 3);
  Eigen::VectorXd pw(use.size());
  for (size_t k = 0; k < use.size(); ++k) {
    B.row(k) = base.P.row(use[k]);
    O.row(k) = frame.P.row(use[k]);
    pw[k] = prior.size() == nm ? prior[use[k]] : 1.0;
  }
  if (flatness(B) < 1e-3) {
    res.error = "the usable markers are degenerate (collinear)";
    return res;
  }
  const Eigen::Index n = B.rows();
  Eigen::VectorXd w = pw;
  RigidTransform r = kabsch(B, O, w);
  if (o.mode == AlignMode::Robust && n > 3) r = tukey_irls(B, O, pw, o, ransac_triples(B, O, pw, o, r), w);
  const Eigen::VectorXd e = marker_residuals(B, O, r);
  double sq = 0, sw = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    res.weights[use[k]] = w[k];
    if (w[k] > 0.5 * pw[k] && w[k] > 0) {
      res.trusted.push_back(use[k]);
      sq += e[k] * e[k];
      sw += 1;
    }
  }
  if (res.trusted.size() < 3) {
    res.error = "fewer than 3 markers agree on a rigid motion";
    return res;
  }
  res.rigid = r;
  res.residual_mm = std::sqrt(sq / sw);
  if (res.residual_mm > o.max_residual_mm) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "alignment residual %.2f mm exceeds %.2f mm", res.residual_mm, o.max_residual_mm);
    res.error = buf;
    return res;
  }
  res.ok = true;
  return res;
}

ScanRefineResult refine_on_scan(const MatX3& base_V, const MatX3& base_N, const KdTree& tree, const MatX3& scan, const RigidTransform& init,
                                const ScanRefineOptions& o) {
  ScanRefineResult res;
  // M maps scanner to base: q = Rm p + tm.
  Eigen::Matrix3d Rm = init.R.transpose();
  Vec3 tm = -init.R.transpose() * init.T;
  // Denser scans are subsampled further: the fit needs a few thousand well-spread pairs.
  const int stride = std::max({1, o.stride, static_cast<int>((scan.rows() + o.max_points - 1) / std::max(1, o.max_points))});
  std::vector<double> resid;
  for (int it = 0; it < o.iterations; ++it) {
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    resid.clear();
    struct Pair {
      Vec3 q, c, n;
      double r;
    };
    std::vector<Pair> pairs;
    pairs.reserve(scan.rows() / stride + 1);
    for (Eigen::Index i = 0; i < scan.rows(); i += stride) {
      const Vec3 q = Rm * Vec3(scan.row(i)) + tm;
      double d2;
      const int v = tree.nearest(q, &d2);
      if (v < 0 || d2 > o.max_distance_mm * o.max_distance_mm) continue;
      const Vec3 c = base_V.row(v), n = base_N.row(v);
      const double r = n.dot(q - c);
      pairs.push_back({q, c, n, r});
      resid.push_back(std::abs(r));
    }
    if (pairs.size() < 50) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "the scan hardly meets the base mesh (%zu points within %.1f mm of it)", pairs.size(),
                    o.max_distance_mm);
      res.error = buf;
      return res;
    }
    std::vector<double> tmp = resid;
    std::nth_element(tmp.begin(), tmp.begin() + tmp.size() / 2, tmp.end());
    const double scale = std::max(o.min_scale_mm, 1.4826 * tmp[tmp.size() / 2]);
    const double c = o.tukey_c * scale;
    double sq = 0, sw = 0;
    int trusted = 0;
    for (const auto& p : pairs) {
      if (std::abs(p.r) >= c) continue;
      const double w = std::pow(1 - std::pow(p.r / c, 2), 2);
      Eigen::Matrix<double, 6, 1> J;
      J << p.q.cross(p.n), p.n;  // d r / d(omega, t) for q + omega x q + t
      A += w * J * J.transpose();
      b -= w * J * p.r;
      sq += w * p.r * p.r;
      sw += w;
      ++trusted;
    }
    if (sw <= 0) break;
    const Eigen::Matrix<double, 6, 1> x = A.ldlt().solve(b);
    const Vec3 omega = x.head<3>(), t = x.tail<3>();
    const double angle = omega.norm();
    const Eigen::Matrix3d dR = angle > 1e-15 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    Rm = dR * Rm;
    tm = dR * tm + t;
    res.residual_mm = std::sqrt(sq / sw);
    res.trusted_fraction = double(trusted) / pairs.size();
    // Converged: the step moves no point of a head (~100 mm out) by 0.1 µm. The steps shrink
    // geometrically (about 0.4x an iteration), so what is left is of that order.
    if (angle < 1e-6 && t.norm() < 1e-4) break;
  }
  res.rigid.R = Rm.transpose();
  res.rigid.T = -Rm.transpose() * tm;
  char buf[160];
  if (res.residual_mm > o.max_residual_mm) {
    std::snprintf(buf, sizeof buf, "the rigid parts of the scan fit with a residual of %.2f mm, over %.2f mm", res.residual_mm,
                  o.max_residual_mm);
    res.error = buf;
  } else if (res.trusted_fraction < o.min_trusted_fraction) {
    std::snprintf(buf, sizeof buf, "only %.0f %% of the scan agrees on one rigid motion (%.0f %% needed)", 100 * res.trusted_fraction,
                  100 * o.min_trusted_fraction);
    res.error = buf;
  }
  res.trusted_vertices.assign(base_V.rows(), 0);
  for (Eigen::Index i = 0; i < scan.rows(); ++i) {  // every point: the mask is the frame's report
    const Vec3 q = Rm * Vec3(scan.row(i)) + tm;
    double d2;
    const int v = tree.nearest(q, &d2);
    if (v >= 0 && std::abs(Vec3(base_N.row(v)).dot(q - Vec3(base_V.row(v)))) < 1.0 && d2 < 4.0) res.trusted_vertices[v] = 1;
  }
  res.ok = res.error.empty();
  return res;
}

Eigen::VectorXd learn_marker_rigidity(const Eigen::MatrixXd& residuals, double rigid_mm, bool relative) {
  // The 80th percentile of each marker's residual: a marker that moves in a fifth of the
  // frames is not rigid.
  Eigen::VectorXd q = Eigen::VectorXd::Constant(residuals.cols(), std::nan(""));
  std::vector<double> seen_q;
  for (Eigen::Index m = 0; m < residuals.cols(); ++m) {
    std::vector<double> v;
    for (Eigen::Index f = 0; f < residuals.rows(); ++f)
      if (std::isfinite(residuals(f, m))) v.push_back(residuals(f, m));
    if (v.empty()) continue;
    std::nth_element(v.begin(), v.begin() + v.size() * 8 / 10, v.end());
    q[m] = v[v.size() * 8 / 10];
    seen_q.push_back(q[m]);
  }
  if (relative && seen_q.size() >= 8) {
    // What noise and the alignment's own error leave on the markers that ride most
    // rigidly (the median of the 8 lowest): a marker is rigid up to 1.2 times that, and
    // never needs to be tighter than rigid_mm says.
    std::sort(seen_q.begin(), seen_q.end());
    const double floor_mm = 0.5 * (seen_q[3] + seen_q[4]);
    rigid_mm = std::max(rigid_mm, 1.2 * floor_mm / std::sqrt(std::log(2.0)));
  }
  Eigen::VectorXd w(residuals.cols());
  for (Eigen::Index m = 0; m < residuals.cols(); ++m) w[m] = std::isfinite(q[m]) ? std::exp(-std::pow(q[m] / rigid_mm, 2)) : 0.0;
  return w;
}

void umeyama(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, const std::vector<double>& w, double& s, RigidTransform& r) {
  double sw = 0;
  Vec3 ms = Vec3::Zero(), md = Vec3::Zero();
  for (size_t i = 0; i < src.size(); ++i) {
    sw += w[i];
    ms += w[i] * src[i];
    md += w[i] * dst[i];
  }
  ms /= sw;
  md /= sw;
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  double vs = 0;
  for (size_t i = 0; i < src.size(); ++i) {
    C += w[i] * (dst[i] - md) * (src[i] - ms).transpose();
    vs += w[i] * (src[i] - ms).squaredNorm();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(C, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) D(2, 2) = -1;
  r.R = svd.matrixU() * D * svd.matrixV().transpose();
  s = (svd.singularValues().asDiagonal() * D).trace() / std::max(vs, 1e-12);
  r.T = md - s * r.R * ms;
}

}  // namespace facerig
