#include "core/geom/biharmonic.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace facerig {

using SpMat = Eigen::SparseMatrix<double>;
using Trip = Eigen::Triplet<double>;

SpMat cotangent_laplacian(const MatX3& V, const MatX3i& F) {
  std::vector<Trip> t;
  t.reserve(F.rows() * 12);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int i = F(f, k), j = F(f, (k + 1) % 3), o = F(f, (k + 2) % 3);
      const Vec3 a = Vec3(V.row(i)) - Vec3(V.row(o)), b = Vec3(V.row(j)) - Vec3(V.row(o));
      const double cr = a.cross(b).norm();
      const double w = cr > 1e-12 ? std::max(0.0, 0.5 * a.dot(b) / cr) : 0.0;  // half cot of the angle at o
      t.emplace_back(i, j, -w);
      t.emplace_back(j, i, -w);
      t.emplace_back(i, i, w);
      t.emplace_back(j, j, w);
    }
  SpMat L(V.rows(), V.rows());
  L.setFromTriplets(t.begin(), t.end());
  return L;
}

Eigen::VectorXd vertex_areas(const Mesh& m) {
  Eigen::VectorXd a = Eigen::VectorXd::Zero(m.num_vertices());
  for (Eigen::Index f = 0; f < m.F.rows(); ++f) {
    const Vec3 p = m.V.row(m.F(f, 0)), q = m.V.row(m.F(f, 1)), r = m.V.row(m.F(f, 2));
    const double ar = 0.5 * (q - p).cross(r - p).norm() / 3;
    for (int k = 0; k < 3; ++k) a[m.F(f, k)] += ar;
  }
  return a.cwiseMax(1e-6);
}

SpMat binding_matrix(const MatX3& V, const MatX3i& F, const std::vector<SurfacePoint>& binding, double radius) {
  std::vector<Trip> bt;
  const MatX3 P = surface_positions(V, F, binding);
  std::vector<std::vector<int>> near(binding.size());
  for (Eigen::Index v = 0; v < V.rows(); ++v)
    for (size_t m = 0; m < binding.size(); ++m)
      if ((Vec3(V.row(v)) - Vec3(P.row(m))).squaredNorm() < 4 * radius * radius) near[m].push_back(static_cast<int>(v));
  for (size_t m = 0; m < binding.size(); ++m) {
    std::vector<std::pair<int, double>> w;
    for (int k = 0; k < 3; ++k) w.emplace_back(F(binding[m].face, k), binding[m].bary[k]);
    if (radius > 0 && near[m].size() >= 3) {
      w.clear();
      for (int v : near[m]) w.emplace_back(v, std::exp(-(Vec3(V.row(v)) - Vec3(P.row(m))).squaredNorm() / (2 * radius * radius)));
    }
    double sum = 0;
    for (auto& [v, x] : w) sum += x;
    for (auto& [v, x] : w) bt.emplace_back(static_cast<int>(m), v, x / sum);
  }
  SpMat B(static_cast<Eigen::Index>(binding.size()), V.rows());
  B.setFromTriplets(bt.begin(), bt.end());
  return B;
}

BiharmonicInterpolator::BiharmonicInterpolator(const Mesh& base, const std::vector<SurfacePoint>& binding, double decay_mm,
                                               double patch_mm) {
  const int n = base.num_vertices();
  const Eigen::VectorXd area = vertex_areas(base);
  const SpMat C = cotangent_laplacian(base.V, base.F);
  const SpMat B = binding_matrix(base.V, base.F, binding, patch_mm);
  // ∫|ΔD|² against γ∫|D|²: the displacement decays over ~γ^(-1/4).
  const double gamma = 1.0 / std::pow(decay_mm, 4);
  SpMat D(n, n);
  D.reserve(Eigen::VectorXi::Constant(n, 1));
  for (int i = 0; i < n; ++i) D.insert(i, i) = gamma * area[i];
  const SpMat A0 = SpMat(C * area.cwiseInverse().asDiagonal() * C) + D;
  Eigen::SimplicialLDLT<SpMat> ldlt(A0);
  if (ldlt.info() != Eigen::Success) throw Error("", "interpolation", "the biharmonic system could not be factorised");
  Z_ = ldlt.solve(Eigen::MatrixXd(B.transpose()));
  G_ = B * Z_;
  rest_points_ = B * base.V;
  inv_weight_ = 1.0 / (1e3 * area.mean());
}

MatX3 BiharmonicInterpolator::displacement(const MarkerFrame& pts) const {
  std::vector<Eigen::Index> s;
  for (Eigen::Index m = 0; m < rest_points_.rows(); ++m)
    if (m < static_cast<Eigen::Index>(pts.seen.size()) && pts.seen[m]) s.push_back(m);
  if (s.empty()) return MatX3::Zero(Z_.rows(), 3);
  const auto k = static_cast<Eigen::Index>(s.size());
  Eigen::MatrixXd M(k, k), c(k, 3), Zs(Z_.rows(), k);
  for (Eigen::Index a = 0; a < k; ++a) {
    for (Eigen::Index b = 0; b < k; ++b) M(a, b) = G_(s[a], s[b]);
    M(a, a) += inv_weight_;
    c.row(a) = pts.P.row(s[a]) - rest_points_.row(s[a]);
    Zs.col(a) = Z_.col(s[a]);
  }
  return Zs * M.llt().solve(c);
}

Eigen::MatrixXd BiharmonicInterpolator::exact_basis() const {
  // The interpolating limit w → ∞ of the system with every point seen: D = Z G⁻¹ R,
  // so that B D = R exactly.
  return G_.partialPivLu().solve(Z_.transpose()).transpose();
}

Eigen::MatrixXd BiharmonicInterpolator::exact_energy() const {
  // D = Z λ, Z = A0⁻¹ Bᵀ, has energy Dᵀ A0 D = λᵀ B A0⁻¹ Bᵀ λ = λᵀ G λ, and B D = R gives
  // λ = G⁻¹ R: Rᵀ G⁻¹ R.
  return G_.partialPivLu().inverse();
}

}  // namespace facerig
