#include "mesh.h"

#include <Eigen/Geometry>

namespace facerig {

MatX3 vertex_normals(const MatX3& V, const MatX3i& F) {
  MatX3 N = MatX3::Zero(V.rows(), 3);
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const Vec3 a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
    const Vec3 n = (b - a).cross(c - a);  // length = 2 * area: area weighting for free
    for (int k = 0; k < 3; ++k) N.row(F(f, k)) += n.transpose();
  }
  for (Eigen::Index i = 0; i < N.rows(); ++i) {
    const double len = N.row(i).norm();
    if (len > 0) N.row(i) /= len;
  }
  return N;
}

Bounds bounds(const MatX3& V) {
  Bounds b;
  if (V.rows() == 0) return b;
  b.min = V.colwise().minCoeff().transpose();
  b.max = V.colwise().maxCoeff().transpose();
  return b;
}

MatX3i faces_within(const MatX3i& F, int n) {
  std::vector<int> keep;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (F.row(f).maxCoeff() < n) keep.push_back(static_cast<int>(f));
  MatX3i out(keep.size(), 3);
  for (size_t k = 0; k < keep.size(); ++k) out.row(k) = F.row(keep[k]);
  return out;
}

std::vector<int> flipped_faces(const MatX3& V, const MatX3& R, const MatX3i& F) {
  auto normal = [&F](const MatX3& X, Eigen::Index f) {
    const Vec3 a = X.row(F(f, 0)), b = X.row(F(f, 1)), c = X.row(F(f, 2));
    return Vec3((b - a).cross(c - a));
  };
  std::vector<int> out;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    if (normal(V, f).dot(normal(R, f)) < 0) out.push_back(static_cast<int>(f));
  return out;
}

void scale_mesh(Mesh& mesh, double factor) {
  mesh.V *= factor;
  for (auto& t : mesh.targets) t.delta *= factor;
}

}  // namespace facerig
