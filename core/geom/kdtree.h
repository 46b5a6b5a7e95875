// Nearest-neighbour queries over a point set (nanoflann kd-tree over an Eigen matrix).
#pragma once
#include <memory>
#include <vector>

#include "core/mesh.h"

namespace facerig {

class KdTree {
 public:
  // P: #P by 3; it is copied, so the tree owns its points.
  explicit KdTree(const MatX3& P);
  ~KdTree();
  KdTree(KdTree&&) noexcept;
  KdTree& operator=(KdTree&&) noexcept;

  // Index of the nearest point and its squared distance (-1 for an empty set).
  int nearest(const Vec3& q, double* dist2 = nullptr) const;
  // The k nearest (fewer when the set is smaller), closest first.
  void knn(const Vec3& q, int k, std::vector<int>& idx, std::vector<double>& dist2) const;
  // Every point within `radius`.
  void radius(const Vec3& q, double radius, std::vector<int>& idx) const;
  const MatX3& points() const;
  int size() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Unit normal (either sign) of the plane through the k points of `tree` nearest to q
// (local PCA); zero when fewer than 3 points are found.
Vec3 pca_normal(const KdTree& tree, const Vec3& q, int k = 10);

// Median distance from a point of the set to its nearest other point, over about
// `samples` evenly spaced points: the set's point spacing. 0 for fewer than 2 points.
double median_spacing(const KdTree& tree, int samples = 500);

// Closest points on a dense triangle mesh: looks at the triangles around the k nearest
// vertices, which is exact wherever edges are shorter than the query distance scale.
class MeshDistance {
 public:
  MeshDistance(const MatX3& V, const MatX3i& F, int k = 8);
  struct Hit {
    Vec3 point;
    int face = -1;
    Vec3 bary;
    double distance = 0;
  };
  Hit closest(const Vec3& q) const;

 private:
  MatX3 V_;
  MatX3i F_;
  int k_;
  KdTree tree_;
  std::vector<std::vector<int>> vertex_faces_;
};

}  // namespace facerig
