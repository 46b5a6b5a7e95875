// Mesh operators shared by the registration, the rig and the evaluation: the cotangent
// Laplacian, vertex areas, the binding of surface points to vertices, and biharmonic
// interpolation of point displacements over a mesh.
#pragma once
#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <vector>

#include "core/geom/closest.h"
#include "core/io/session.h"
#include "core/mesh.h"

namespace facerig {

// Cotangent Laplacian (#V by #V, positive semi-definite, negative cotangents clamped).
Eigen::SparseMatrix<double> cotangent_laplacian(const MatX3& V, const MatX3i& F);

// Area of each vertex: a third of its faces' areas (at least 1e-6).
Eigen::VectorXd vertex_areas(const Mesh& m);

// Rows of weights such that (B X) are the bound points' positions for vertices X. With
// patch_mm > 0 each point is spread over the vertices within twice that of it (Gaussian
// weights; barycentric when fewer than 3), so that a marker on a sliver cannot flip it.
Eigen::SparseMatrix<double> binding_matrix(const MatX3& V, const MatX3i& F, const std::vector<SurfacePoint>& binding, double patch_mm);

// Biharmonic interpolation of point displacements over a mesh (the registration's guide
// and the training-free "handle deformation" baseline): D (#V by 3) with B D ≈ H - B X_b
// at the seen points, smooth elsewhere (minimal ∫|ΔD|²), decaying to zero over decay_mm.
//
// The system of a frame, (A0 + w B_sᵀB_s) D = w B_sᵀ c over the seen points s, is solved
// through its small side: with Z = A0⁻¹Bᵀ (#V by #points, computed once) and G = B Z,
// D = Z_s (I/w + G_ss)⁻¹ c. One sparse factorisation in all, however many frames and
// whichever points each one saw; a frame costs a #seen-square dense solve.
class BiharmonicInterpolator {
 public:
  // patch_mm: each point's constraint is spread over the vertices around it (0: its triangle).
  BiharmonicInterpolator(const Mesh& base, const std::vector<SurfacePoint>& binding, double decay_mm = 25, double patch_mm = 0);
  // points: positions of the bound points (rows as in binding; unseen ones skipped).
  // Const and safe to call from several threads.
  MatX3 displacement(const MarkerFrame& points) const;
  // With every point seen: G (#V by #points) such that D = G R moves each bound point by
  // exactly its row of R (#points by 3) and the rest of the mesh smoothly, decaying away.
  Eigen::MatrixXd exact_basis() const;
  // The smoothness energy of that field per coordinate, Rᵀ E R (#points square, E = G⁻¹):
  // what the points' values cost together, so that values left free can be chosen to cost
  // the least given the others (a field held only at those others).
  Eigen::MatrixXd exact_energy() const;

 private:
  MatX3 rest_points_;      // B X_b: the bound points on the base
  Eigen::MatrixXd Z_;      // A0⁻¹ Bᵀ
  Eigen::MatrixXd G_;      // B Z
  double inv_weight_ = 1;  // 1/w: the constraints are soft but nearly interpolating
};

}  // namespace facerig
