#include "core/align/global_fit.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "core/geom/kdtree.h"
#include "core/stats.h"

namespace facerig {

std::vector<Eigen::Matrix3d> rotation_samples(int directions, int rolls) {
  std::vector<Eigen::Matrix3d> out;
  const double golden = M_PI * (3 - std::sqrt(5.0));
  for (int i = 0; i < directions; ++i) {
    const double z = 1 - 2 * (i + 0.5) / directions, r = std::sqrt(std::max(0.0, 1 - z * z)), phi = golden * i;
    const Vec3 d(r * std::cos(phi), r * std::sin(phi), z);
    Vec3 x = std::abs(d.x()) < 0.9 ? Vec3::UnitX() : Vec3::UnitY();
    x = (x - x.dot(d) * d).normalized();
    Eigen::Matrix3d F;
    F.col(0) = x;
    F.col(1) = d.cross(x);
    F.col(2) = d;
    for (int k = 0; k < rolls; ++k)
      out.push_back(F * Eigen::AngleAxisd(2 * M_PI * k / rolls, Vec3::UnitZ()).toRotationMatrix());
  }
  return out;
}

namespace {

struct Pairs {
  std::vector<Vec3> p, q;
  std::vector<double> d;  // distances
};

void nearest_pairs(const MatX3& P, const KdTree& cloud, const RigidTransform& T, Pairs& out) {
  out.p.clear();
  out.q.clear();
  out.d.clear();
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 x = T.apply(Vec3(P.row(i)));
    double d2 = 0;
    const int k = cloud.nearest(x, &d2);
    if (k < 0) continue;
    out.p.push_back(P.row(i));
    out.q.push_back(cloud.points().row(k));
    out.d.push_back(std::sqrt(d2));
  }
}

// One point-to-point step on the pairs within `keep` (a fraction, the closest first) and
// within `gate` mm.
bool point_step(const Pairs& pr, double keep, double gate, RigidTransform& T) {
  std::vector<size_t> order(pr.d.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return pr.d[a] < pr.d[b]; });
  const size_t n = std::min(order.size(), static_cast<size_t>(std::ceil(keep * order.size())));
  std::vector<size_t> use;
  for (size_t k = 0; k < n; ++k)
    if (pr.d[order[k]] <= gate) use.push_back(order[k]);
  if (use.size() < 3) return false;
  MatX3 A(use.size(), 3), B(use.size(), 3);
  for (size_t k = 0; k < use.size(); ++k) {
    A.row(k) = pr.p[use[k]].transpose();
    B.row(k) = pr.q[use[k]].transpose();
  }
  T = kabsch(A, B);
  return true;
}

// One translation-only step: the mean offset of the closest `keep` share of the pairs
// (a sampled rotation is held while the translation finds its place).
void shift_step(const Pairs& pr, double keep, RigidTransform& T) {
  std::vector<size_t> order(pr.d.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return pr.d[a] < pr.d[b]; });
  const size_t n = std::min(order.size(), static_cast<size_t>(std::ceil(keep * order.size())));
  if (n == 0) return;
  Vec3 s = Vec3::Zero();
  for (size_t k = 0; k < n; ++k) s += pr.q[order[k]] - T.apply(pr.p[order[k]]);
  T.T += s / static_cast<double>(n);
}

// Point-to-plane refinement over every set (pairs within `gate`), small-angle steps.
void plane_refine(const std::vector<MatX3>& sets, const std::vector<const KdTree*>& clouds, double gate, int iterations,
                  RigidTransform& T) {
  for (int it = 0; it < iterations; ++it) {
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    int n = 0;
    for (size_t s = 0; s < sets.size(); ++s)
      for (Eigen::Index i = 0; i < sets[s].rows(); ++i) {
        const Vec3 x = T.apply(Vec3(sets[s].row(i)));
        double d2 = 0;
        const int k = clouds[s]->nearest(x, &d2);
        if (k < 0 || d2 > gate * gate) continue;
        const Vec3 nrm = pca_normal(*clouds[s], clouds[s]->points().row(k), 10);
        if (nrm.squaredNorm() < 0.5) continue;
        const double r = nrm.dot(x - Vec3(clouds[s]->points().row(k)));
        Eigen::Matrix<double, 6, 1> J;
        J << x.cross(nrm), nrm;  // d r / d (w, t) for x -> x + w × x + t
        A += J * J.transpose();
        b -= J * r;
        ++n;
      }
    if (n < 6) return;
    const Eigen::Matrix<double, 6, 1> step = A.ldlt().solve(b);
    if (!step.allFinite()) return;
    const Vec3 w = step.head<3>();
    const Eigen::Matrix3d dR = w.norm() > 1e-15 ? Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix()
                                                : Eigen::Matrix3d::Identity();
    T.R = dR * T.R;
    T.T = dR * T.T + step.tail<3>();
    if (step.norm() < 1e-9) return;
  }
}

struct Scored {
  RigidTransform T;
  double inliers = 0;
};

double inlier_share(const MatX3& P, const KdTree& cloud, const RigidTransform& T, double mm) {
  Pairs pr;
  nearest_pairs(P, cloud, T, pr);
  if (P.rows() == 0) return 0;
  return static_cast<double>(std::count_if(pr.d.begin(), pr.d.end(), [&](double d) { return d <= mm; })) / P.rows();
}

// The translation most pairs of a few points and a thinned cloud vote for once the points
// are turned by R0: a Hough transform over 10 mm cells (the clouds need not be alike in
// extent, a scan holds the neck and shoulders where the markers hold the face).
Vec3 voted_translation(const MatX3& ps, const MatX3& cs, const Eigen::Matrix3d& R0, std::vector<int64_t>& keys) {
  constexpr double kCell = 10.0;
  keys.clear();
  for (Eigen::Index i = 0; i < ps.rows(); ++i) {
    const Vec3 rp = R0 * Vec3(ps.row(i));
    for (Eigen::Index j = 0; j < cs.rows(); ++j) {
      const Vec3 v = (Vec3(cs.row(j)) - rp) / kCell;
      const int64_t ix = static_cast<int64_t>(std::floor(v.x())) + (1 << 20), iy = static_cast<int64_t>(std::floor(v.y())) + (1 << 20),
                    iz = static_cast<int64_t>(std::floor(v.z())) + (1 << 20);
      keys.push_back(ix << 42 | iy << 21 | iz);
    }
  }
  std::sort(keys.begin(), keys.end());
  int64_t best_key = 0;
  size_t best_run = 0;
  for (size_t i = 0; i < keys.size();) {
    size_t j = i;
    while (j < keys.size() && keys[j] == keys[i]) ++j;
    if (j - i > best_run) best_run = j - i, best_key = keys[i];
    i = j;
  }
  const int64_t mask = (1 << 21) - 1;
  return kCell * (Vec3(static_cast<double>((best_key >> 42 & mask) - (1 << 20)), static_cast<double>((best_key >> 21 & mask) - (1 << 20)),
                       static_cast<double>((best_key & mask) - (1 << 20))) +
                  Vec3::Constant(0.5));
}

// At most n rows of P, evenly spaced through it.
MatX3 thinned(const MatX3& P, Eigen::Index n) {
  if (P.rows() <= n) return P;
  MatX3 out(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) out.row(k) = P.row(k * P.rows() / n);
  return out;
}

// Coarse: for every sampled rotation, the voted translation, then a few steps of trimmed
// ICP on the first set; best first by their share of points within 3 mm. The ICP runs on
// at most 200 of the points (a frame with stray spots triangulates a thousand or more):
// enough to rank 512 starts, which the fine stage then refines on all of them.
std::vector<Scored> coarse_poses(const MatX3& all, const KdTree& C) {
  const MatX3 P = thinned(all, 200), ps = thinned(all, 30), cs = thinned(C.points(), 800);
  std::vector<Scored> coarse;
  Pairs pr;
  std::vector<int64_t> keys;
  for (const auto& R0 : rotation_samples()) {
    RigidTransform T;
    T.R = R0;
    T.T = voted_translation(ps, cs, R0, keys);
    for (int it = 0; it < 4; ++it) {
      nearest_pairs(P, C, T, pr);
      shift_step(pr, 0.6, T);
    }
    for (double keep : {0.6, 0.7}) {
      nearest_pairs(P, C, T, pr);
      if (!point_step(pr, keep, 1e9, T)) break;
    }
    coarse.push_back({T, inlier_share(P, C, T, 3.0)});
  }
  std::sort(coarse.begin(), coarse.end(), [](const Scored& a, const Scored& b) { return a.inliers > b.inliers; });
  return coarse;
}

bool apart(const RigidTransform& a, const RigidTransform& b) { return Eigen::AngleAxisd(a.R.transpose() * b.R).angle() > 15 * M_PI / 180; }

// Fine: the best few coarse poses, kept apart by 15° at least, refined on every set and
// scored by their share of inliers over all of them; best first.
std::vector<Scored> fine_poses(const std::vector<Scored>& coarse, const std::vector<MatX3>& points, const std::vector<const KdTree*>& clouds,
                               const CloudFitOptions& o) {
  std::vector<Scored> fine;
  Pairs pr;
  for (const auto& c : coarse) {
    if (static_cast<int>(fine.size()) >= o.keep_best) break;
    if (!std::all_of(fine.begin(), fine.end(), [&](const Scored& f) { return apart(f.T, c.T); })) continue;
    RigidTransform T = c.T;
    for (double gate : {20.0, 10.0, 6.0, 4.0, 3.0, 3.0}) {
      nearest_pairs(points[0], *clouds[0], T, pr);
      if (!point_step(pr, 0.9, gate, T)) break;
    }
    plane_refine(points, clouds, 3.0, 15, T);
    double share = 0;
    long n = 0;
    for (size_t s = 0; s < points.size(); ++s) {
      share += inlier_share(points[s], *clouds[s], T, o.inlier_mm) * points[s].rows();
      n += points[s].rows();
    }
    fine.push_back({T, n ? share / n : 0});
  }
  std::sort(fine.begin(), fine.end(), [](const Scored& a, const Scored& b) { return a.inliers > b.inliers; });
  return fine;
}

}  // namespace

CloudFit fit_points_to_clouds(const std::vector<MatX3>& points, const std::vector<const KdTree*>& clouds, const CloudFitOptions& o) {
  CloudFit fit;
  if (points.empty() || points.size() != clouds.size() || points[0].rows() < 6 || clouds[0]->size() < 6) return fit;
  const std::vector<Scored> fine = fine_poses(coarse_poses(points[0], *clouds[0]), points, clouds, o);
  if (fine.empty()) return fit;
  fit.T = fine[0].T;
  // The chosen pose refined on towards convergence: 15 steps, enough to rank the starts,
  // left a calibrated 8-camera rig's markers 0.47 mm off (0.07 mm after these).
  plane_refine(points, clouds, 3.0, 30, fit.T);
  fit.inlier_fraction = fine[0].inliers;
  for (size_t k = 1; k < fine.size(); ++k)
    if (apart(fine[k].T, fit.T)) {
      fit.runner_up_fraction = fine[k].inliers;
      break;
    }
  std::vector<double> d;
  Pairs pr;
  for (size_t s = 0; s < points.size(); ++s) {
    nearest_pairs(points[s], *clouds[s], fit.T, pr);
    d.insert(d.end(), pr.d.begin(), pr.d.end());
  }
  fit.median_mm = median(d, std::numeric_limits<double>::infinity());
  fit.ok = fit.median_mm <= o.inlier_mm && fit.inlier_fraction >= 0.6;
  return fit;
}

}  // namespace facerig
