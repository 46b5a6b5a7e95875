#include "core/geom/kdtree.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <nanoflann.hpp>

#include "core/geom/closest.h"
#include "core/stats.h"

namespace facerig {

namespace {
struct Cloud {
  MatX3 P;
  size_t kdtree_get_point_count() const { return static_cast<size_t>(P.rows()); }
  double kdtree_get_pt(size_t i, size_t d) const { return P(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d)); }
  template <class B>
  bool kdtree_get_bbox(B&) const {
    return false;
  }
};
using Tree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<double, Cloud>, Cloud, 3, uint32_t>;
}  // namespace

struct KdTree::Impl {
  Cloud cloud;
  std::unique_ptr<Tree> tree;
};

KdTree::KdTree(const MatX3& P) : impl_(std::make_unique<Impl>()) {
  impl_->cloud.P = P;
  impl_->tree = std::make_unique<Tree>(3, impl_->cloud, nanoflann::KDTreeSingleIndexAdaptorParams(12));
}
KdTree::~KdTree() = default;
KdTree::KdTree(KdTree&&) noexcept = default;
KdTree& KdTree::operator=(KdTree&&) noexcept = default;

const MatX3& KdTree::points() const { return impl_->cloud.P; }
int KdTree::size() const { return static_cast<int>(impl_->cloud.P.rows()); }

int KdTree::nearest(const Vec3& q, double* dist2) const {
  if (size() == 0) return -1;
  uint32_t i = 0;
  double d = 0;
  impl_->tree->knnSearch(q.data(), 1, &i, &d);
  if (dist2) *dist2 = d;
  return static_cast<int>(i);
}

void KdTree::knn(const Vec3& q, int k, std::vector<int>& idx, std::vector<double>& dist2) const {
  k = std::max(0, std::min(k, size()));
  idx.resize(k);
  dist2.resize(k);
  // Straight into the caller's buffers (int and uint32_t may alias): no allocation a query.
  const size_t n = k > 0 ? impl_->tree->knnSearch(q.data(), k, reinterpret_cast<uint32_t*>(idx.data()), dist2.data()) : 0;
  idx.resize(n);
  dist2.resize(n);
}

void KdTree::radius(const Vec3& q, double r, std::vector<int>& idx) const {
  std::vector<std::pair<uint32_t, double>> hits;
  nanoflann::SearchParams params;
  params.sorted = false;
  impl_->tree->radiusSearch(q.data(), r * r, hits, params);  // nanoflann's L2 radius is squared
  idx.clear();
  for (auto& h : hits) idx.push_back(static_cast<int>(h.first));
}

MeshDistance::MeshDistance(const MatX3& V, const MatX3i& F, int k) : V_(V), F_(F), k_(k), tree_(V), vertex_faces_(V.rows()) {
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) vertex_faces_[F(f, c)].push_back(static_cast<int>(f));
}

MeshDistance::Hit MeshDistance::closest(const Vec3& q) const {
  std::vector<int> idx;
  std::vector<double> d2;
  tree_.knn(q, k_, idx, d2);
  Hit best;
  best.distance = std::numeric_limits<double>::infinity();
  // A face around several of the nearest vertices is tested once (the first time: the
  // same hit as testing it again, which could not be strictly closer).
  std::array<int, 96> tested;
  size_t n_tested = 0;
  for (int v : idx)
    for (int f : vertex_faces_[v]) {
      if (std::find(tested.begin(), tested.begin() + n_tested, f) != tested.begin() + n_tested) continue;
      if (n_tested < tested.size()) tested[n_tested++] = f;
      Vec3 bary;
      const Vec3 p = closest_point_on_triangle(q, V_.row(F_(f, 0)), V_.row(F_(f, 1)), V_.row(F_(f, 2)), &bary);
      const double d = (p - q).norm();
      if (d < best.distance) best = {p, f, bary, d};
    }
  if (best.face < 0 && !idx.empty()) best = {V_.row(idx[0]), -1, Vec3::Zero(), std::sqrt(d2[0])};  // isolated vertex
  return best;
}

Vec3 pca_normal(const KdTree& tree, const Vec3& q, int k) {
  thread_local std::vector<int> idx;  // kept from call to call: no allocation a normal
  thread_local std::vector<double> d2;
  tree.knn(q, k, idx, d2);
  if (idx.size() < 3) return Vec3::Zero();
  const MatX3& P = tree.points();
  Vec3 c = Vec3::Zero();
  for (int j : idx) c += Vec3(P.row(j));
  c /= static_cast<double>(idx.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (int j : idx) cov += (Vec3(P.row(j)) - c) * (Vec3(P.row(j)) - c).transpose();
  return Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvectors().col(0);
}

double median_spacing(const KdTree& tree, int samples) {
  const MatX3& P = tree.points();
  std::vector<int> idx;
  std::vector<double> d2, gaps;
  for (Eigen::Index i = 0; i < P.rows(); i += std::max<Eigen::Index>(1, P.rows() / std::max(1, samples))) {
    tree.knn(P.row(i), 2, idx, d2);
    if (d2.size() == 2) gaps.push_back(std::sqrt(d2[1]));
  }
  return median(gaps);
}

}  // namespace facerig
