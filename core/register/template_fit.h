// Template mesh deformation (paper section 5.2): the base mesh S^b deformed onto one
// noisy scan so that every base vertex gets its position in that frame (eq. 9).
//
// First the markers alone give a smooth guide: the biharmonic interpolation P of their
// displacements over the mesh (it carries the motion along the skin that no scan sees,
// e.g. the forehead sliding up in a brow raise). Then, over vertex positions X (#V by 3,
// mm), alternating correspondences and sparse linear solves with the stiffness relaxed
// coarse to fine:
//   Σ_i a_i w_i |x_i - t_i|²            data: t_i is x_i projected on the plane fitted to
//                                       its nearest scan points (robustly rejected)
// + λ (X - P)ᵀ C (X - P)               membrane (cotangent) regulariser on the departure
//                                       from the guide; fills holes, eyes, mouth, sides
// + μ ā Σ_m |B_m X - h_m|²             the frame's markers at their bound surface points
// + (λ/L²) Σ_i a_i |x_i - p_i|²         a weak pull to the guide: where no data reaches
//                                       (neck under an open jaw, ears, sides) the displacement
//                                       decays to zero instead of being carried along
// Last, a triangle turned over against the base (a sliver the guide dragged across at a
// lip corner or lid margin) is turned back by the smallest move of its vertices that gives
// it a tenth of its base area again (untangle_faces).
#pragma once
#include <Eigen/Sparse>
#include <memory>
#include <vector>

#include "core/geom/biharmonic.h"
#include "core/geom/closest.h"
#include "core/io/session.h"
#include "core/mesh.h"

namespace facerig {

struct RegisterOptions {
  std::vector<double> stiffness = {40, 15, 8, 6, 4};         // λ per level, coarse to fine
  std::vector<double> max_distance_mm = {10, 6, 4, 3, 2.5};  // data rejection per level
  int iterations_per_level = 3;
  double marker_weight = 20;         // μ: one marker against one vertex's data term
  double rest_length_mm = 80;        // L: distance over which unseen departures decay
  double guide_length_mm = 20;       // the guide's own decay away from the markers
  double marker_patch_mm = 0;        // >0: a marker pulls on the vertices within ~2x this (mm)
  int neighbours = 8;                // scan points in a vertex's plane fit
  double max_normal_angle_deg = 60;  // vertex and scan normals must agree this well
  double boundary_ratio = 0.6;       // lateral offset / neighbourhood radius: off the scan's edge
  double outlier_radius_mm = 2.5;    // a scan point with fewer than
  int outlier_min_neighbours = 5;    //   this many others within the radius is an outlier
  double untangle_margin = 0.1;      // a turned-over face is raised to this share of its base area
  double crop_mm = 25;               // scan points farther than this from the guide mesh are not used
};

struct RegisterResult {
  MatX3 V;                      // #V by 3, base vertex order, base frame (mm)
  double data_residual_mm = 0;  // RMS distance of inlier vertices to their scan planes
  double coverage = 0;          // fraction of vertices with a scan correspondence at the end
  int iterations = 0;
  int flipped_triangles = 0;     // faces whose normal turned by more than 90° from the base
  int scan_outliers = 0;         // scan points dropped as outliers
  int untangled = 0;             // vertices moved to turn triangles back over
  std::vector<uint8_t> covered;  // per vertex: had a correspondence at the end
};

// Precomputes on the base mesh once (Laplacian, marker binding, sparsity analysis), then
// registers any number of frames; fit() is const and safe to call from several threads.
class TemplateRegistration {
 public:
  TemplateRegistration(const Mesh& base, const MarkerFrame& base_markers, const RegisterOptions& opts = {});
  ~TemplateRegistration();

  // scan: #S by 3 points in the base frame (where the scanner was is not needed);
  // markers: the frame's markers in the base frame (unseen ones are skipped);
  // scan_normals: #S by 3 normals from the scan's own faces, any sign, zero rows where
  // unknown, or empty (bare point cloud: local PCA). Throws Error when the scan is empty.
  RegisterResult fit(const MatX3& scan, const MarkerFrame& markers, const MatX3& scan_normals = {}) const;

  const Mesh& base() const { return base_; }

 private:
  using SpMat = Eigen::SparseMatrix<double>;
  Mesh base_;
  RegisterOptions opts_;
  std::vector<SurfacePoint> binding_;
  SpMat C_;               // cotangent Laplacian (positive semi-definite)
  SpMat B_;               // markers by vertices, barycentric rows
  Eigen::VectorXd area_;  // vertex areas (one third of the incident faces)
  double mean_area_ = 1;
  SpMat pattern_;  // sparsity of every system matrix: C + I + BᵀB
  std::unique_ptr<BiharmonicInterpolator> guide_;
};

// One-call registration (precomputes and fits once).
RegisterResult register_scan(const Mesh& base, const MarkerFrame& base_markers, const MatX3& scan, const MarkerFrame& markers,
                             const RegisterOptions& opts = {});

// Turns the faces of X that point against their normal on `reference` back over: each is
// raised to margin x its reference area (projected on the reference normal) by the
// smallest move of its vertices, round after round until no face is turned over.
// Returns how many vertices moved.
int untangle_faces(MatX3& X, const MatX3& reference, const MatX3i& F, double margin = 0.1, int max_rounds = 100);

}  // namespace facerig
