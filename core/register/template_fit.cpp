#include "core/register/template_fit.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "core/error.h"
#include "core/geom/kdtree.h"

namespace facerig {

using SpMat = Eigen::SparseMatrix<double>;
using Trip = Eigen::Triplet<double>;



int untangle_faces(MatX3& X, const MatX3& reference, const MatX3i& F, double margin, int max_rounds) {
  // Per face, s = ((b - a) x (c - a)) . n_ref is twice its area projected on its reference
  // normal; s < 0 is a turned-over triangle. s is linear in each vertex (ds/da = n x (c - b),
  // cyclically), so a Gauss-Newton step along those gradients raises it to the margin while
  // moving the three vertices as little as possible; faces around them that this turns over
  // in turn are caught by the next round.
  const Eigen::Index nf = F.rows();
  std::vector<Vec3> n(nf);
  std::vector<double> target(nf);
  for (Eigen::Index f = 0; f < nf; ++f) {
    const Vec3 a = reference.row(F(f, 0)), b = reference.row(F(f, 1)), c = reference.row(F(f, 2));
    const Vec3 cr = (b - a).cross(c - a);
    const double a2 = cr.norm();
    n[f] = a2 > 0 ? Vec3(cr / a2) : Vec3::Zero();
    target[f] = margin * a2;
  }
  auto signed_area = [&](Eigen::Index f) {
    const Vec3 a = X.row(F(f, 0)), b = X.row(F(f, 1)), c = X.row(F(f, 2));
    return (b - a).cross(c - a).dot(n[f]);
  };
  int moved = 0;
  std::vector<uint8_t> touched(X.rows(), 0);
  for (int round = 0; round < max_rounds; ++round) {
    bool any = false;
    for (Eigen::Index f = 0; f < nf; ++f) {
      if (n[f].isZero()) continue;
      const double s = signed_area(f);
      const bool turned = s <= 0;
      const bool left_thin = s < 0.9 * target[f] && (touched[F(f, 0)] || touched[F(f, 1)] || touched[F(f, 2)]);  // by a repair
      if (!turned && !left_thin) continue;
      const Vec3 p[3] = {X.row(F(f, 0)), X.row(F(f, 1)), X.row(F(f, 2))};
      Vec3 g[3];
      double gg = 0;
      for (int k = 0; k < 3; ++k) {
        g[k] = n[f].cross(p[(k + 2) % 3] - p[(k + 1) % 3]);
        gg += g[k].squaredNorm();
      }
      if (gg < 1e-18) continue;
      const double step = (target[f] - s) / gg;
      for (int k = 0; k < 3; ++k) {
        X.row(F(f, k)) += (step * g[k]).transpose();
        moved += !touched[F(f, k)];
        touched[F(f, k)] = 1;
      }
      any = true;
    }
    if (!any) break;
  }
  return moved;
}


TemplateRegistration::TemplateRegistration(const Mesh& base, const MarkerFrame& base_markers, const RegisterOptions& o)
    : base_(base), opts_(o) {
  const int n = base.num_vertices();
  C_ = cotangent_laplacian(base.V, base.F);
  area_ = vertex_areas(base);
  mean_area_ = area_.mean();
  binding_ = bind_to_surface(base.V, base.F, base_markers.P);
  B_ = binding_matrix(base.V, base.F, binding_, o.marker_patch_mm);
  SpMat I(n, n);
  I.setIdentity();
  const SpMat pattern = C_ + I + SpMat(B_.transpose() * B_);
  pattern_ = pattern;
  guide_ = std::make_unique<BiharmonicInterpolator>(base_, binding_, o.guide_length_mm, o.marker_patch_mm);
}

namespace {

// The scan as the fit uses it: inlier points near the face and a tree over them. A point's
// unit normal is made when a vertex first looks at it (most points of a dense scan are
// never among a vertex's nearest): the scan's own face normal where the file has one, else
// local PCA over its nearest inliers; its sign from the nearest vertex of the guide (the
// base mesh already moved by the markers), whose outside is known. Nothing here knows
// where the scanner was.
struct ScanData {
  static constexpr int kNormalNeighbours = 10;
  MatX3 P;  // inlier points near the face
  std::unique_ptr<KdTree> tree;
  int outliers = 0;
  MatX3 file_N;                   // the file's normal of each point, or no rows
  std::vector<int> guide_vertex;  // the guide vertex nearest each point
  MatX3 guide_N;                  // the guide's vertex normals

  // Unit normal of point j, oriented like the guide's surface.
  Vec3 normal(int j) const {
    if (has_N_[j]) return Vec3(N_.row(j));
    Vec3 n = file_N.rows() ? Vec3(file_N.row(j)) : Vec3::Zero();
    if (!(n.squaredNorm() > 0.25)) n = pca_normal(*tree, P.row(j), kNormalNeighbours);  // no usable normal from the file's faces
    n.normalize();
    if (n.dot(Vec3(guide_N.row(guide_vertex[j]))) < 0) n = -n;
    N_.row(j) = n.transpose();
    has_N_[j] = 1;
    return n;
  }
  void reset_normals() {
    N_.resize(P.rows(), 3);
    has_N_.assign(P.rows(), 0);
  }

 private:
  mutable MatX3 N_;
  mutable std::vector<uint8_t> has_N_;
};

// The scan points within crop_mm of the guide mesh, and the guide vertex nearest each.
void crop_to_guide(const MatX3& scan, const MatX3& guide, double crop_mm, std::vector<int>& near, std::vector<int>& near_vertex) {
  const KdTree guide_tree(guide);
  near.reserve(scan.rows());
  near_vertex.reserve(scan.rows());
  const double crop2 = crop_mm * crop_mm;
  for (Eigen::Index i = 0; i < scan.rows(); ++i) {
    double d2;
    const int v = guide_tree.nearest(scan.row(i), &d2);
    if (v >= 0 && d2 <= crop2) {
      near.push_back(static_cast<int>(i));
      near_vertex.push_back(v);
    }
  }
}

// The points of C that are not outliers (an outlier has min_neighbours others or fewer
// within radius of it), in order.
std::vector<int> inliers(const MatX3& C, const KdTree& tree, double radius, int min_neighbours) {
  const int need = std::max(1, min_neighbours + 1);  // itself and more than min_neighbours others
  std::vector<int> keep, idx;
  std::vector<double> d2;
  keep.reserve(C.rows());
  for (Eigen::Index i = 0; i < C.rows(); ++i) {
    tree.knn(C.row(i), need, idx, d2);
    if (static_cast<int>(d2.size()) == need && d2[need - 1] < radius * radius) keep.push_back(static_cast<int>(i));
  }
  return keep;
}

// The scan as the fit uses it: points near the guide mesh (shoulders, hair and the far
// background cannot be matched and only cost time), outliers dropped.
ScanData prepare_scan(const MatX3& scan, const MatX3& scan_normals, const MatX3& guide, const MatX3& guide_N, const RegisterOptions& o) {
  ScanData sd;
  std::vector<int> near, near_vertex;
  crop_to_guide(scan, guide, o.crop_mm, near, near_vertex);
  MatX3 C(near.size(), 3);
  for (size_t k = 0; k < near.size(); ++k) C.row(k) = scan.row(near[k]);
  const KdTree all(C);
  // An outlier has few neighbours for the scan's own density: a decimated or coarse scan
  // (points 3 mm apart) must not lose every point to a radius tuned for 1 mm spacing.
  const double spacing = C.rows() >= 2 ? median_spacing(all) : 1.0;
  const double radius = std::max(o.outlier_radius_mm, 2.5 * spacing);
  const std::vector<int> keep = inliers(C, all, radius, o.outlier_min_neighbours);
  const Eigen::Index n = static_cast<Eigen::Index>(keep.size());
  sd.outliers = static_cast<int>(C.rows() - n);
  sd.P.resize(n, 3);
  sd.guide_vertex.resize(n);
  const bool has_normals = scan_normals.rows() == scan.rows();
  if (has_normals) sd.file_N.resize(n, 3);
  for (Eigen::Index k = 0; k < n; ++k) {
    sd.P.row(k) = C.row(keep[k]);
    sd.guide_vertex[k] = near_vertex[keep[k]];
    if (has_normals) sd.file_N.row(k) = scan_normals.row(near[keep[k]]);
  }
  sd.guide_N = guide_N;
  sd.tree = std::make_unique<KdTree>(sd.P);
  sd.reset_normals();
  return sd;
}

// The k nearest scan points of x: their centroid and mean unit normal; false where the
// normals cancel out.
bool patch_of(const ScanData& sd, const std::vector<int>& idx, Vec3& c, Vec3& nn) {
  if (idx.empty()) return false;
  c.setZero();
  nn.setZero();
  for (int j : idx) {
    c += Vec3(sd.P.row(j));
    nn += sd.normal(j);
  }
  c /= idx.size();
  if (nn.norm() < 1e-9) return false;
  nn.normalize();
  return true;
}

bool scan_patch(const ScanData& sd, const Vec3& x, int k, std::vector<int>& idx, std::vector<double>& d2, Vec3& c, Vec3& nn) {
  sd.tree->knn(x, k, idx, d2);
  return patch_of(sd, idx, c, nn);
}

// Each vertex's k nearest scan points, kept from one iteration to the next: a vertex that
// moved less than half the gap between its k-th and (k+1)-th nearest point has the same k
// nearest, so its search is skipped (exact; late iterations move most vertices a few
// hundredths of a mm).
class NeighbourCache {
 public:
  NeighbourCache(Eigen::Index n, int k) : k_(k), at_(n, 3), slack_(Eigen::VectorXd::Constant(n, -1)), idx_(n * k) {}

  // The k nearest scan points of vertex i, now at x, into idx (in no particular order when
  // reused), and the squared distance of the closest into nearest_d2.
  void get(const ScanData& sd, Eigen::Index i, const Vec3& x, std::vector<int>& idx, double& nearest_d2) {
    if (slack_[i] >= 0 && (x - Vec3(at_.row(i))).norm() <= slack_[i]) {
      idx.assign(idx_.begin() + i * k_, idx_.begin() + (i + 1) * k_);
      nearest_d2 = std::numeric_limits<double>::infinity();
      for (int j : idx) nearest_d2 = std::min(nearest_d2, (Vec3(sd.P.row(j)) - x).squaredNorm());
      return;
    }
    sd.tree->knn(x, k_ + 1, idx, d2_);
    const size_t k = static_cast<size_t>(k_);
    slack_[i] = idx.size() == k + 1 ? 0.5 * (std::sqrt(d2_[k]) - std::sqrt(d2_[k - 1])) : -1;
    if (idx.size() > k) idx.resize(k);
    nearest_d2 = d2_.empty() ? std::numeric_limits<double>::infinity() : d2_[0];
    at_.row(i) = x.transpose();
    if (slack_[i] >= 0) std::copy(idx.begin(), idx.end(), idx_.begin() + i * k_);
  }

 private:
  int k_;
  MatX3 at_;
  Eigen::VectorXd slack_;  // -1: nothing kept
  std::vector<int> idx_;
  std::vector<double> d2_;
};

// Point-to-plane correspondences of every vertex of X: its target T.row(i) on the plane
// of the nearby scan and weight w[i] (the vertex area), or weight 0 where the scan does
// not hold it (too far, normals disagree, beyond the scan's edge or a hole).
void find_correspondences(const MatX3& X, const MatX3i& F, const ScanData& sd, const Eigen::VectorXd& area, double tau,
                          const RegisterOptions& o, NeighbourCache& cache, Eigen::VectorXd& w, MatX3& T) {
  const double cos_max = std::cos(o.max_normal_angle_deg * M_PI / 180);
  const MatX3 VN = vertex_normals(X, F);
  std::vector<int> idx;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const Vec3 x = X.row(i);
    w[i] = 0;
    T.row(i) = x.transpose();
    Vec3 c, nn;
    double nearest_d2;
    cache.get(sd, i, x, idx, nearest_d2);
    if (!patch_of(sd, idx, c, nn) || nearest_d2 > 4 * tau * tau) continue;
    if (VN.row(i).dot(nn) < cos_max) continue;  // normals disagree (other side, fold)
    double r2 = 0;
    for (int j : idx) r2 += (Vec3(sd.P.row(j)) - c).squaredNorm();
    const double radius = std::sqrt(r2 / idx.size());
    const Vec3 d = c - x;
    const double along = d.dot(nn);
    const Vec3 lateral = d - along * nn;
    if (std::abs(along) > tau) continue;
    if (lateral.norm() > o.boundary_ratio * radius + 0.5) continue;  // beyond the scan's edge or a hole
    w[i] = area[i];
    T.row(i) = (x + along * nn).transpose();
  }
}

// The system of one stiffness step, λ C + D(w) + BᵀWB, whose pattern is the same at every
// iteration: ordered and analysed once a frame. Within one level the matrix changes only
// where a vertex gains or loses its correspondence (a few vertices of thousands an
// iteration), so the factor is kept while under 1 % of the vertices did since it was made:
// a vertex that lost its correspondence keeps pulling to its last target, one that gained
// it waits for the next level. Each level starts from a fresh factor.
class StepSolver {
 public:
  using SpMat = Eigen::SparseMatrix<double>;
  StepSolver(const SpMat& C, const SpMat& B, const Eigen::VectorXd& area, const SpMat& pattern, const Eigen::VectorXd& marker_w,
             const MatX3& marker_targets, const MatX3& guide, double rest_length_mm)
      : C_(C), area_(area), P_(guide), CP_(C * guide), rest_length_(rest_length_mm) {
    BtWB_ = B.transpose() * marker_w.asDiagonal() * B;
    BtWH_ = B.transpose() * marker_w.asDiagonal() * marker_targets;
    ldlt_.analyzePattern(pattern);
  }

  // X minimising λ|X - P|²_C + Σ w|X - T|² + marker terms + a weak pull to P.
  void solve(double lambda, const Eigen::VectorXd& w, const MatX3& T, MatX3& X) {
    const Eigen::Index n = P_.rows();
    // The decay keeps its length as the stiffness relaxes; it also keeps A definite.
    const double rest = std::max(lambda / (rest_length_ * rest_length_), 1e-9);
    if (lambda != lambda_ || changed_since_factor(w) * 100 > n) factorize(lambda, rest, w);
    for (Eigen::Index i = 0; i < n; ++i)
      if (w_[i] > 0 && w[i] > 0) T_.row(i) = T.row(i);
    MatX3 rhs = lambda * CP_ + BtWH_;
    for (Eigen::Index i = 0; i < n; ++i) rhs.row(i) += w_[i] * T_.row(i) + rest * area_[i] * P_.row(i);
    X = ldlt_.solve(Eigen::MatrixXd(rhs));
  }

 private:
  Eigen::Index changed_since_factor(const Eigen::VectorXd& w) const {
    Eigen::Index changed = 0;
    for (Eigen::Index i = 0; i < w.size(); ++i) changed += (w[i] > 0) != (w_[i] > 0);
    return changed;
  }

  void factorize(double lambda, double rest, const Eigen::VectorXd& w) {
    const Eigen::Index n = P_.rows();
    SpMat D(n, n);
    D.reserve(Eigen::VectorXi::Constant(n, 1));
    for (Eigen::Index i = 0; i < n; ++i) D.insert(i, i) = w[i] + rest * area_[i];
    ldlt_.factorize(SpMat(lambda * C_ + D + BtWB_));
    if (ldlt_.info() != Eigen::Success) throw Error("", "registration", "the linear system could not be factorised");
    lambda_ = lambda;
    w_ = w;
    T_ = MatX3::Zero(n, 3);  // set row by row by solve(); a row of weight 0 must not be garbage (0 x NaN)
  }

  const SpMat& C_;
  const Eigen::VectorXd& area_;
  const MatX3& P_;
  MatX3 CP_;  // C P
  double rest_length_;
  SpMat BtWB_;
  MatX3 BtWH_;
  Eigen::SimplicialLDLT<SpMat> ldlt_;
  double lambda_ = -1;  // of the factor
  Eigen::VectorXd w_;   // the data weights in the factor
  MatX3 T_;             // each weighted vertex's target: the latest it had
};

// RMS point-to-plane distance of the covered vertices to the scan.
double data_residual(const MatX3& X, const ScanData& sd, const std::vector<uint8_t>& covered, int k) {
  std::vector<int> idx;
  std::vector<double> d2;
  double sq = 0;
  int cnt = 0;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    if (!covered[i]) continue;
    ++cnt;
    const Vec3 x = X.row(i);
    Vec3 c, nn;
    if (scan_patch(sd, x, k, idx, d2, c, nn)) sq += std::pow((c - x).dot(nn), 2);
  }
  return cnt ? std::sqrt(sq / cnt) : 0;
}

}  // namespace

RegisterResult TemplateRegistration::fit(const MatX3& scan, const MarkerFrame& markers, const MatX3& scan_normals) const {
  if (scan.rows() < 100) throw Error("", "scan", "the scan is empty or nearly so (" + std::to_string(scan.rows()) + " points)");
  const RegisterOptions& o = opts_;
  const int n = base_.num_vertices();
  // The guide: biharmonic interpolation of the marker displacements.
  const MatX3 P = base_.V + guide_->displacement(markers);
  ScanData sd = prepare_scan(scan, scan_normals, P, vertex_normals(P, base_.F), o);
  if (sd.P.rows() < 100)
    throw Error("", "scan",
                "hardly any of the scan lies near the face once outliers are removed (" + std::to_string(sd.P.rows()) + " points within " +
                    std::to_string(int(o.crop_mm)) + " mm)");

  // Seen markers and their targets.
  Eigen::VectorXd mw = Eigen::VectorXd::Zero(B_.rows());
  MatX3 H = MatX3::Zero(B_.rows(), 3);
  for (Eigen::Index m = 0; m < B_.rows(); ++m)
    if (m < static_cast<Eigen::Index>(markers.seen.size()) && markers.seen[m]) {
      mw[m] = o.marker_weight * mean_area_;
      H.row(m) = markers.P.row(m);
    }
  StepSolver solver(C_, B_, area_, pattern_, mw, H, P, o.rest_length_mm);

  // Non-rigid ICP: stiffness relaxes level by level, the distance gate with it.
  RegisterResult res;
  MatX3 X = P;
  Eigen::VectorXd w(n);
  MatX3 T(n, 3);
  NeighbourCache cache(n, o.neighbours);
  for (size_t level = 0; level < o.stiffness.size(); ++level) {
    const double tau = o.max_distance_mm[std::min(level, o.max_distance_mm.size() - 1)];
    for (int it = 0; it < o.iterations_per_level; ++it) {
      find_correspondences(X, base_.F, sd, area_, tau, o, cache, w, T);
      solver.solve(o.stiffness[level], w, T, X);
      ++res.iterations;
    }
  }
  // Untangle: a triangle turned over against the base is a sliver (at a lip corner or a
  // lid margin) that the marker guide dragged across where no scan point holds it.
  res.untangled = untangle_faces(X, base_.V, base_.F, o.untangle_margin);
  // Report on the final correspondences.
  res.covered.assign(n, 0);
  for (int i = 0; i < n; ++i) res.covered[i] = w[i] > 0;
  const int cnt = static_cast<int>(std::count(res.covered.begin(), res.covered.end(), 1));
  res.data_residual_mm = data_residual(X, sd, res.covered, o.neighbours);
  res.coverage = double(cnt) / n;
  res.scan_outliers = sd.outliers;
  res.flipped_triangles = static_cast<int>(flipped_faces(X, base_.V, base_.F).size());
  res.V = std::move(X);
  return res;
}

TemplateRegistration::~TemplateRegistration() = default;



RegisterResult register_scan(const Mesh& base, const MarkerFrame& base_markers, const MatX3& scan, const MarkerFrame& markers,
                             const RegisterOptions& opts) {
  return TemplateRegistration(base, base_markers, opts).fit(scan, markers);
}

}  // namespace facerig
