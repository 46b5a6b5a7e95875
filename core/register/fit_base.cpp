#include "core/register/fit_base.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <map>
#include <memory>
#include <unistd.h>

#include "core/error.h"
#include "core/geom/closest.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/stats.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

RigidTransform rigid_fit(const std::vector<Vec3>& src, const std::vector<Vec3>& dst, const std::vector<double>& w) {  // weighted Kabsch
  MatX3 P(src.size(), 3), Q(src.size(), 3);
  Eigen::VectorXd ww(src.size());
  for (size_t q = 0; q < src.size(); ++q) {
    P.row(q) = src[q].transpose();
    Q.row(q) = dst[q].transpose();
    ww[q] = w[q];
  }
  return kabsch(P, Q, ww);
}

// A template point for each landmark: a vertex (ibugK) or a layout marker's bound point.
struct LandmarkBinding {
  std::vector<std::string> names;
  std::vector<SurfacePoint> points;
  std::vector<Vec3> observed;  // mm, scan frame
};

SurfacePoint vertex_point(const MatX3i& F, int v) {
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k)
      if (F(f, k) == v) {
        SurfacePoint p;
        p.face = static_cast<int>(f);
        p.bary[k] = 1;
        return p;
      }
  return {};
}

LandmarkBinding bind_landmarks(const std::vector<Landmark>& lms, const FaceModel& model, const MatX3& faceV, const MatX3i& F,
                               const Layout& layout, const MarkerFrame& layout_markers, const std::string& file) {
  LandmarkBinding b;
  std::vector<std::string> unknown;
  for (const auto& l : lms) {
    SurfacePoint p;
    if (l.name.rfind("ibug", 0) == 0) {
      int k = -1;
      if (!parse_int(l.name.substr(4), k) || k < 0 || k >= static_cast<int>(model.landmarks.size())) {
        unknown.push_back(l.name);
        continue;
      }
      p = vertex_point(F, model.landmarks[k]);
    } else {
      const int m = layout.index_of(l.name);
      if (m < 0 || !layout_markers.seen[m]) {
        unknown.push_back(l.name);
        continue;
      }
      MatX3 q(1, 3);
      q.row(0) = layout_markers.P.row(m);
      p = bind_to_surface(faceV, F, q)[0];
    }
    if (p.face < 0) {
      unknown.push_back(l.name);
      continue;
    }
    b.names.push_back(l.name);
    b.points.push_back(p);
    b.observed.push_back(l.p);
  }
  if (!unknown.empty()) {
    std::string u;
    for (const auto& n : unknown) u += (u.empty() ? "" : ", ") + n;
    throw Error(file, "landmarks",
                "unknown landmark name(s) " + u + ": use ibug0..ibug67 (docs/landmarks.md) or the layout's marker names");
  }
  if (b.names.size() < 5)
    throw Error(file, "landmarks",
                std::to_string(b.names.size()) +
                    " landmark(s); at least 5 that fix the pose are needed "
                    "(e.g. ibug39, ibug42 inner eye corners, ibug30 nose tip, ibug48, ibug54 mouth corners)");
  return b;
}

Vec3 point_on(const MatX3& V, const MatX3i& F, const SurfacePoint& p) {
  return p.bary[0] * Vec3(V.row(F(p.face, 0))) + p.bary[1] * Vec3(V.row(F(p.face, 1))) + p.bary[2] * Vec3(V.row(F(p.face, 2)));
}

// Unit normals of the scan (any sign): from its faces where it has them, else local PCA.
MatX3 scan_normals(const Mesh& scan, const KdTree& tree) {
  MatX3 N = scan.F.rows() ? vertex_normals(scan.V, scan.F) : MatX3::Zero(scan.V.rows(), 3);
  for (Eigen::Index i = 0; i < scan.V.rows(); ++i)
    if (N.row(i).squaredNorm() <= 0.25) N.row(i) = pca_normal(tree, scan.V.row(i)).transpose();
  return N;
}

const char* unit_name(double scale) { return scale == 1 ? "mm" : scale == 10 ? "cm" : "m"; }

}  // namespace

namespace {

// A landmark the fitted face passes far from was most likely placed on another point of
// the skin (on the template, a fit leaves landmarks within 2-4 mm): named in the notes.
constexpr double kFarLandmarkMm = 5.0;
void warn_far_landmarks(FitBaseResult& res) {
  for (const auto& [name, e] : res.landmark_error_mm) {
    if (e <= kFarLandmarkMm) continue;
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "warning: landmark %s lies %.1f mm from the fitted face (all landmarks: RMS %.1f mm): check where it was placed",
                  name.c_str(), e, res.landmark_rms_mm);
    res.notes.push_back(buf);
  }
}

}  // namespace

namespace {

// The scan has points enough, all finite.
void check_scan(const Mesh& scan, const std::string& scan_name) {
  if (scan.V.rows() < 100)
    throw Error(scan_name, "scan", "the scan has " + std::to_string(scan.V.rows()) + " points; a face scan has thousands");
  for (Eigen::Index i = 0; i < scan.V.rows(); ++i)
    if (!scan.V.row(i).allFinite()) throw Error(scan_name, "point " + std::to_string(i), "non-finite coordinate");
}

// The landmarks fix a pose: not all on one line.
void check_landmarks_fix_a_pose(const LandmarkBinding& lb, const std::string& scan_name) {
  const int nl = static_cast<int>(lb.observed.size());
  Vec3 c = Vec3::Zero();
  for (const auto& p : lb.observed) c += p;
  c /= nl;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : lb.observed) cov += (p - c) * (p - c).transpose();
  const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(cov).eigenvalues();
  if (!(ev[2] > 0) || ev[1] < 1e-4 * ev[2]) throw Error(scan_name, "landmarks", "the landmarks lie on one line: they do not fix the head's pose");
}

// The scan's units: given, or the one that makes the landmarks a face's size (res.units,
// unit_scale, a note); a face of no plausible size in them is refused.
void choose_units(const std::vector<Vec3>& tmpl, const LandmarkBinding& lb, const FitBaseOptions& o, FitBaseResult& res,
                  const std::string& scan_name) {
  const int nl = static_cast<int>(tmpl.size());
  double s_raw = 1;
  RigidTransform r0;
  umeyama(tmpl, lb.observed, std::vector<double>(nl, 1.0), s_raw, r0);
  if (o.units.empty()) {
    double best = 1, err = 1e300;
    for (double f : {1.0, 10.0, 1000.0})
      if (std::abs(std::log(s_raw * f)) < err) {
        err = std::abs(std::log(s_raw * f));
        best = f;
      }
    res.unit_scale = best;
    res.units_detected = true;
    char buf[200];
    std::snprintf(buf, sizeof buf, "units: %s, detected from the landmarks (they span %.3g times the template's landmarks)",
                  unit_name(best), s_raw);
    res.notes.push_back(buf);
  } else {
    if (o.units != "mm" && o.units != "cm" && o.units != "m") throw Error("", "units", "'" + o.units + "' is not mm, cm or m");
    res.unit_scale = o.units == "mm" ? 1 : o.units == "cm" ? 10 : 1000;
  }
  res.units = unit_name(res.unit_scale);
  const double s_mm = s_raw * res.unit_scale;
  if (s_mm < 0.6 || s_mm > 1.6) {
    char buf[240];
    std::snprintf(buf, sizeof buf, "the landmarks span %.3g times a face at %s: not a face scan in these units (give the scan's units)",
                  s_mm, res.units.c_str());
    throw Error(scan_name, "units", buf);
  }
}

// Landmark l out of the binding and the template's points.
void erase_landmark(LandmarkBinding& lb, std::vector<Vec3>& tmpl, int l) {
  lb.names.erase(lb.names.begin() + l);
  lb.points.erase(lb.points.begin() + l);
  lb.observed.erase(lb.observed.begin() + l);
  tmpl.erase(tmpl.begin() + l);
}

// Landmarks far from the scan: most of them means another file (refused); a few (a
// jaw-line point on the hidden side of a turned head) are left out, and said so.
void drop_far_landmarks(LandmarkBinding& lb, std::vector<Vec3>& tmpl, const Mesh& scan, const KdTree& scan_tree, const FitBaseOptions& o,
                        FitBaseResult& res, const std::string& scan_name) {
  const int nl = static_cast<int>(lb.names.size());
  // To the surface where the scan is a mesh: a low-resolution mesh's vertices lie 5-10 mm apart.
  std::unique_ptr<MeshDistance> surface;
  if (!scan.is_point_cloud()) surface = std::make_unique<MeshDistance>(scan.V, scan.F);
  std::vector<int> far;
  std::string far_names;
  for (int l = 0; l < nl; ++l) {
    double d2;
    scan_tree.nearest(lb.observed[l], &d2);
    const double d = surface ? std::min(std::sqrt(d2), surface->closest(lb.observed[l]).distance) : std::sqrt(d2);
    if (d <= o.max_landmark_scan_mm) continue;
    far.push_back(l);
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s%s (%.1f mm)", far_names.empty() ? "" : ", ", lb.names[l].c_str(), d);
    far_names += buf;
  }
  if (!far.empty() && (2 * far.size() > static_cast<size_t>(nl) || nl - static_cast<int>(far.size()) < 5)) {
    char buf[160];
    std::snprintf(buf, sizeof buf, " from the scan (limit %.0f mm): landmarks of another file, or other units?", o.max_landmark_scan_mm);
    throw Error(scan_name, "landmarks", "landmark " + far_names + buf);
  }
  for (auto it = far.rbegin(); it != far.rend(); ++it) erase_landmark(lb, tmpl, *it);
  if (!far.empty()) res.notes.push_back("left out, too far from the scan: " + far_names);
}

bool on_jaw_line(const std::string& name) {
  int k = -1;
  return name.rfind("ibug", 0) == 0 && parse_int(name.substr(4), k) && k >= 0 && k <= 16;
}

// The jaw line of a 68-point markup (ibug0-16) follows the outline of the face in the
// annotated image, not fixed skin points: on a turned head it lies 7-50 mm from the
// template's jaw points. Pulled to as fixed points it would drag the chin and cheeks, so
// whenever 5 other landmarks remain it is set aside as a contour (the face passes through
// it, anywhere along the outline) and measured against the fitted surface; with fewer it
// stays in as points at a quarter weight.
std::vector<Landmark> set_aside_contour(LandmarkBinding& lb, std::vector<Vec3>& tmpl, FitBaseResult& res) {
  std::vector<Landmark> contour;
  size_t others = 0;
  for (const auto& n : lb.names) others += on_jaw_line(n) ? 0 : 1;
  if (others < 5 || others == lb.names.size()) return contour;
  std::string names;
  for (size_t l = lb.names.size(); l-- > 0;) {
    if (!on_jaw_line(lb.names[l])) continue;
    contour.insert(contour.begin(), {lb.names[l], lb.observed[l]});
    names = lb.names[l] + (names.empty() ? "" : ", ") + names;
    erase_landmark(lb, tmpl, static_cast<int>(l));
  }
  const std::string why = "it follows the image's outline; the face passes through it";
  res.notes.push_back("jaw line used as a contour, not as fixed points (" + why + "): " + names);
  return contour;
}

// What the identity fit works on: the template, its modes, the scan (mm) and the landmarks.
struct IdentityProblem {
  const MatX3& T0;  // template face, #face vertices by 3
  const MatX3i& F;
  std::vector<const MatX3*> modes;
  const Mesh& scan;
  const KdTree& tree;
  const MatX3& SN;  // scan normals
  double spacing;   // how far beyond the scan's edge a foot point may fall
  const LandmarkBinding& lb;
  std::vector<Vec3> contour;  // jaw-line landmarks (mm, scan frame): on the surface, not at a skin point
  MatX3 shape(const Eigen::VectorXd& w) const {
    MatX3 S = T0;
    for (size_t k = 0; k < modes.size(); ++k) S += w[k] * modes[k]->topRows(T0.rows());
    return S;
  }
};

const double kCosMaxNormal = std::cos(60 * M_PI / 180);  // a scan normal further off the face's is no match

struct Correspondence {
  int v;
  Vec3 n, p;
  double r;
};

// Each vertex of the posed face Y and its nearest scan point within tau, facing alike and
// not off the scan's edge.
std::vector<Correspondence> identity_correspondences(const IdentityProblem& q, const MatX3& Y, double tau) {
  const MatX3 YN = vertex_normals(Y, q.F);
  std::vector<Correspondence> corr;
  corr.reserve(Y.rows());
  for (int v = 0; v < Y.rows(); ++v) {
    double d2;
    const int j = q.tree.nearest(Y.row(v), &d2);
    if (j < 0 || d2 > tau * tau) continue;
    Vec3 n = q.SN.row(j);
    if (std::abs(n.dot(Vec3(YN.row(v)))) < kCosMaxNormal) continue;
    const Vec3 d = Vec3(q.scan.V.row(j)) - Vec3(Y.row(v));
    const double along = d.dot(n);
    if ((d - along * n).norm() > 2 * q.spacing) continue;  // off the scan's edge
    corr.push_back({v, n, q.scan.V.row(j), along});
  }
  return corr;
}

// Landmarks' weights, robustly once there are enough to outvote one: a detector's point on
// a turned head's jaw line (ibug0-16 follow the silhouette, not the bone) or a wrong click
// must not drag the fit. Jaw-line points count a quarter.
std::vector<double> landmark_weights(const IdentityProblem& q, const MatX3& S, const RigidTransform& R, double sigma_mm) {
  const LandmarkBinding& lb = q.lb;
  const int nl = static_cast<int>(lb.names.size());
  std::vector<double> lres(nl), lw(nl, 1.0);
  for (int l = 0; l < nl; ++l) lres[l] = (R.R * point_on(S, q.F, lb.points[l]) + R.T - lb.observed[l]).norm();
  if (nl >= 8) {
    const double c = 4.685 * std::max(sigma_mm, 1.4826 * median(lres));
    for (int l = 0; l < nl; ++l) lw[l] = lres[l] < c ? std::pow(1 - std::pow(lres[l] / c, 2), 2) : 0.0;
  }
  for (int l = 0; l < nl; ++l)
    if (on_jaw_line(lb.names[l])) lw[l] *= 0.25;
  return lw;
}

// The normal equations' scan term: point-to-plane, Tukey-weighted, the pose turning about c0.
void add_scan_term(const IdentityProblem& q, const std::vector<Correspondence>& corr, const MatX3& Y, const RigidTransform& R,
                   const Vec3& c0, Eigen::MatrixXd& A, Eigen::VectorXd& b) {
  const int K = static_cast<int>(q.modes.size());
  std::vector<double> ar;
  for (const auto& c : corr) ar.push_back(std::abs(c.r));
  const double cut = 3.0 * std::max(0.5, 1.4826 * median(ar));
  const double alpha = 4.0 * std::min(1.0, 1000.0 / corr.size());  // 1 / (0.5 mm)^2, ~1000 independent pairs
  Eigen::VectorXd J(A.rows());
  for (const auto& c : corr) {
    if (std::abs(c.r) >= cut) continue;
    const double tw = alpha * std::pow(1 - std::pow(c.r / cut, 2), 2);
    const Vec3 y = Y.row(c.v);
    const Vec3 nt = R.R.transpose() * c.n;  // the normal pulled back into the template frame
    J.head<3>() = (y - c0).cross(c.n);
    J.segment<3>(3) = c.n;
    for (int k = 0; k < K; ++k) J[6 + k] = nt.dot(Vec3(q.modes[k]->row(c.v)));
    const double r0 = c.n.dot(y - c.p);
    A.noalias() += tw * J * J.transpose();
    b.noalias() -= tw * J * r0;
  }
}

// How a point bound to the face moves with the pose (turning about c0) and the modes:
// 3 by (6 + modes).
Eigen::MatrixXd surface_point_jacobian(const IdentityProblem& q, const Vec3& y, const RigidTransform& R, const Vec3& c0,
                                       const SurfacePoint& p, int nx) {
  const int K = static_cast<int>(q.modes.size());
  Eigen::MatrixXd JL(3, nx);
  Eigen::Matrix3d X;
  X << 0, (y - c0).z(), -(y - c0).y(), -(y - c0).z(), 0, (y - c0).x(), (y - c0).y(), -(y - c0).x(), 0;  // d(ω x (y-c))/dω
  JL.leftCols<3>() = X;
  JL.block<3, 3>(0, 3).setIdentity();
  for (int k = 0; k < K; ++k) {
    Vec3 m = Vec3::Zero();
    for (int t = 0; t < 3; ++t) m += p.bary[t] * Vec3(q.modes[k]->row(q.F(p.face, t)));
    JL.col(6 + k) = R.R * m;
  }
  return JL;
}

// The normal equations' landmark term: point-to-point, each landmark by its weight lw.
void add_landmark_term(const IdentityProblem& q, const MatX3& S, const RigidTransform& R, const Vec3& c0, const std::vector<double>& lw,
                       double beta, Eigen::MatrixXd& A, Eigen::VectorXd& b) {
  for (size_t l = 0; l < lw.size(); ++l) {
    if (lw[l] <= 0) continue;
    const auto& p = q.lb.points[l];
    const Vec3 y = R.R * point_on(S, q.F, p) + R.T;
    const Eigen::MatrixXd JL = surface_point_jacobian(q, y, R, c0, p, static_cast<int>(A.rows()));
    const Vec3 r0 = y - q.lb.observed[l];
    A.noalias() += lw[l] * beta * JL.transpose() * JL;
    b.noalias() -= lw[l] * beta * JL.transpose() * r0;
  }
}

// The contour term: a jaw-line landmark lies on the face's surface, anywhere along it
// (point-to-plane at its closest point on the posed face Y, within tau). Where the scan
// does not reach under a turned jaw, it still says where the surface is.
void add_contour_term(const IdentityProblem& q, const MatX3& Y, const RigidTransform& R, const Vec3& c0, double tau, double beta,
                      Eigen::MatrixXd& A, Eigen::VectorXd& b) {
  if (q.contour.empty()) return;
  const MeshDistance md(Y, q.F);
  for (const Vec3& obs : q.contour) {
    const MeshDistance::Hit h = md.closest(obs);
    if (h.face < 0 || h.distance > tau) continue;
    const Vec3 a = Y.row(q.F(h.face, 0)), e1 = Vec3(Y.row(q.F(h.face, 1))) - a, e2 = Vec3(Y.row(q.F(h.face, 2))) - a;
    const Vec3 n = e1.cross(e2).normalized();
    const Eigen::RowVectorXd J = n.transpose() * surface_point_jacobian(q, h.point, R, c0, {h.face, h.bary}, static_cast<int>(A.rows()));
    const double r0 = n.dot(h.point - obs);
    A.noalias() += 0.25 * beta * J.transpose() * J;
    b.noalias() -= 0.25 * beta * J.transpose() * r0;
  }
}

// Identity weights w and pose R by Gauss-Newton on both together (alternating them
// zigzags along the skin), correspondences renewed each step with a shrinking radius.
void fit_identity(const IdentityProblem& q, const FitBaseOptions& o, Eigen::VectorXd& w, RigidTransform& R,
                  const std::function<void(const std::string&, double)>& report, const std::string& scan_name) {
  const int K = static_cast<int>(q.modes.size()), nx = 6 + K;
  for (int it = 0; it < o.iterations; ++it) {
    report("identity fit", double(it) / o.iterations);
    const double tau = 15.0 * std::pow(3.0 / 15.0, double(it) / std::max(1, o.iterations - 1));  // 15 -> 3 mm
    const MatX3 S = q.shape(w);
    MatX3 Y = (S * R.R.transpose()).rowwise() + R.T.transpose();
    const std::vector<Correspondence> corr = identity_correspondences(q, Y, tau);
    if (corr.size() < 200) {
      if (it == 0)
        throw Error(scan_name, "scan",
                    "the scan hardly meets the face the landmarks place (" + std::to_string(corr.size()) + " vertices within " +
                        std::to_string(int(tau)) + " mm): landmarks of another scan?");
      break;
    }
    // Unknowns x = (ω, t, dw); a unit-variance prior on w + dw.
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(nx, nx);
    Eigen::VectorXd b = Eigen::VectorXd::Zero(nx);
    A.bottomRightCorner(K, K).setIdentity();
    b.tail(K) = -w;
    const Vec3 c0 = Y.colwise().mean().transpose();
    add_scan_term(q, corr, Y, R, c0, A, b);
    const double beta = 1.0 / (o.landmark_fit_sigma_mm * o.landmark_fit_sigma_mm);
    add_landmark_term(q, S, R, c0, landmark_weights(q, S, R, o.landmark_sigma_mm), beta, A, b);
    add_contour_term(q, Y, R, c0, tau, beta, A, b);
    const Eigen::VectorXd x = A.ldlt().solve(b);
    const Vec3 omega = x.head<3>(), t = x.segment<3>(3);
    const double angle = omega.norm();
    const Eigen::Matrix3d dR = angle > 1e-15 ? Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix() : Eigen::Matrix3d::Identity();
    R.R = dR * R.R;
    R.T = dR * (R.T - c0) + c0 + t;
    w += x.tail(K);
  }
}

// Non-rigid refinement of the fitted face on the scan with the registration core. A few
// landmarks join as markers: the scan fixes the surface, they fix where along it the eye
// and mouth corners lie, which a plane fit cannot see. A landmark is only as exact as its
// detector or click: residuals up to landmark_sigma_mm are left alone (dead zone), larger
// ones are pulled back to that distance.
void refine_face(const Mesh& fitted, const MatX3& posed_template, const IdentityProblem& q, const FitBaseOptions& o, const Layout& layout,
                 const MarkerFrame& layout_markers, FitBaseResult& res) {
  const int nl = static_cast<int>(q.lb.names.size());
  const std::vector<SurfacePoint> binding = bind_to_surface(q.T0, q.F, layout_markers.P);
  MarkerFrame on_fitted = MarkerFrame::unseen(static_cast<int>(layout.markers.size()));
  on_fitted.P = surface_positions(fitted.V, q.F, binding);
  std::fill(on_fitted.seen.begin(), on_fitted.seen.end(), 1);
  MarkerFrame lm_base = MarkerFrame::unseen(nl), lm_obs = MarkerFrame::unseen(nl);
  for (int l = 0; l < nl; ++l) {
    const Vec3 at = point_on(fitted.V, q.F, q.lb.points[l]), r = q.lb.observed[l] - at;
    lm_base.P.row(l) = at.transpose();
    lm_base.seen[l] = 1;
    const double dz = o.landmark_sigma_mm;
    // A detector's many points are already weighed (robustly) by the identity fit; pulled
    // here one by one, their noise would dent the surface. A few placed points are each trusted.
    if (nl >= 8 || r.norm() <= dz) continue;
    lm_obs.P.row(l) = (at + r * (1 - dz / r.norm())).transpose();
    lm_obs.seen[l] = 1;
  }
  RegisterOptions ro = o.refine;
  ro.marker_weight = o.landmark_weight;
  ro.marker_patch_mm = o.landmark_patch_mm;
  const TemplateRegistration solver(fitted, lm_base, ro);
  const RegisterResult rr = solver.fit(q.scan.V, lm_obs, q.SN);
  res.base.V = rr.V;
  res.base.F = q.F;
  res.untangled += untangle_faces(res.base.V, posed_template, q.F);  // a sliver the refinement turned over
  res.coverage = rr.coverage;
  res.markers = on_fitted;
  res.markers.P = surface_positions(res.base.V, q.F, binding);
}

// The figures: each landmark's distance to the face, and the scan points' where the two
// overlap (not at the face's edge, normals alike).
void measure_fit(const IdentityProblem& q, FitBaseResult& res) {
  const int nl = static_cast<int>(q.lb.names.size());
  const MatX3i& F = q.F;
  double sq = 0;
  for (int l = 0; l < nl; ++l) {
    const double e = (point_on(res.base.V, F, q.lb.points[l]) - q.lb.observed[l]).norm();
    res.landmark_error_mm.emplace_back(q.lb.names[l], e);
    sq += e * e;
  }
  res.landmark_rms_mm = std::sqrt(sq / nl);
  warn_far_landmarks(res);
  std::vector<uint8_t> boundary(q.T0.rows(), 0);
  {
    std::map<std::pair<int, int>, int> edges;
    for (Eigen::Index f = 0; f < F.rows(); ++f)
      for (int k = 0; k < 3; ++k) {
        const int a = F(f, k), c = F(f, (k + 1) % 3);
        ++edges[{std::min(a, c), std::max(a, c)}];
      }
    for (const auto& [e, n] : edges)
      if (n == 1) boundary[e.first] = boundary[e.second] = 1;
  }
  const MeshDistance md(res.base.V, F);
  const MatX3 BN = vertex_normals(res.base.V, F);
  std::vector<double> dist;
  for (Eigen::Index i = 0; i < q.scan.V.rows(); ++i) {
    const MeshDistance::Hit h = md.closest(q.scan.V.row(i));
    if (h.face < 0 || h.distance > 10) continue;
    bool edge = false;
    for (int k = 0; k < 3; ++k) edge |= boundary[F(h.face, k)] != 0;
    if (edge) continue;
    if (std::abs(Vec3(q.SN.row(i)).dot(Vec3(BN.row(F(h.face, 0))))) < kCosMaxNormal) continue;
    dist.push_back(h.distance);
  }
  res.overlap_points = static_cast<int>(dist.size());
  res.scan_median_mm = median(dist);
  if (!dist.empty()) {
    std::nth_element(dist.begin(), dist.begin() + dist.size() * 95 / 100, dist.end());
    res.scan_p95_mm = dist[dist.size() * 95 / 100];
  }
}

// Each contour landmark's distance to the fitted face (it may lie anywhere along the outline).
void measure_contour(const Mesh& base, const std::vector<Landmark>& contour, FitBaseResult& res) {
  if (contour.empty()) return;
  const MeshDistance md(base.V, base.F);
  for (const auto& l : contour) res.contour_landmark_mm.emplace_back(l.name, md.closest(l.p).distance);
}

}  // namespace

FitBaseResult fit_base(const Mesh& scan_in, const std::vector<Landmark>& lms, const FaceModel& model, const Layout& layout,
                       const MarkerFrame& layout_markers, const FitBaseOptions& o,
                       const std::function<void(const std::string&, double)>& progress, const std::string& scan_name) {
  const auto t0 = std::chrono::steady_clock::now();
  auto report = [&](const std::string& stage, double f) {
    if (progress) progress(stage, f);
  };
  FitBaseResult res;
  res.landmarks = lms;
  const int nf = model.face_vertices;
  const MatX3i F = model.face_faces();
  const MatX3 T0 = model.head.V.topRows(nf);
  const int K = std::min<int>(o.identity_modes, static_cast<int>(model.identities.size()));
  check_scan(scan_in, scan_name);
  LandmarkBinding lb = bind_landmarks(lms, model, T0, F, layout, layout_markers, scan_name);
  check_landmarks_fix_a_pose(lb, scan_name);
  std::vector<Vec3> tmpl;
  for (const auto& p : lb.points) tmpl.push_back(point_on(T0, F, p));
  choose_units(tmpl, lb, o, res, scan_name);
  Mesh scan = scan_in;
  scan.V *= res.unit_scale;
  for (auto& p : lb.observed) p *= res.unit_scale;
  const KdTree scan_tree(scan.V);
  drop_far_landmarks(lb, tmpl, scan, scan_tree, o, res, scan_name);
  const std::vector<Landmark> contour = set_aside_contour(lb, tmpl, res);
  const MatX3 SN = scan_normals(scan, scan_tree);
  IdentityProblem q{T0, F, {}, scan, scan_tree, SN, std::max(0.5, median_spacing(scan_tree)), lb, {}};
  for (const auto& l : contour) q.contour.push_back(l.p);
  for (int k = 0; k < K; ++k) q.modes.push_back(&model.identities[k].delta);

  // The landmarks' similarity places the template (its scale says how big the person is
  // against the template); then rigid: the person's size is the identity modes' to
  // explain (a free scale slides the template's features along the skin, which a scan
  // cannot see).
  const int nl = static_cast<int>(lb.names.size());
  Eigen::VectorXd w = Eigen::VectorXd::Zero(K);
  RigidTransform R;
  umeyama(tmpl, lb.observed, std::vector<double>(nl, 1.0), res.scale, R);
  R = rigid_fit(tmpl, lb.observed, std::vector<double>(nl, 1.0));
  fit_identity(q, o, w, R, report, scan_name);
  res.identity.assign(w.data(), w.data() + K);
  res.rigid = R;
  Mesh fitted;
  fitted.V = (q.shape(w) * R.R.transpose()).rowwise() + R.T.transpose();
  fitted.F = F;
  // The modes can turn slivers over at the lid margins and lip corners where the scan pulls
  // them: turned back against the template here and after the refinement, so that the
  // count below is what a viewer would see turned over.
  const MatX3 posed_template = (T0 * R.R.transpose()).rowwise() + R.T.transpose();
  res.untangled = untangle_faces(fitted.V, posed_template, F);

  report("refinement", 0);
  refine_face(fitted, posed_template, q, o, layout, layout_markers, res);
  report("refinement", 1);
  res.flipped_faces = flipped_faces(res.base.V, posed_template, F);
  res.flipped = static_cast<int>(res.flipped_faces.size());
  measure_fit(q, res);
  measure_contour(res.base, contour, res);
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

void write_base_session(const fs::path& dir, const FitBaseResult& fit, const Layout& layout, const std::string& subject) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !(fs::is_directory(dir, ec) && fs::is_empty(dir, ec)))
    throw Error(dir.string(), "out", "exists and is not empty; fit-base writes a new session (choose another folder)");
  const fs::path parent = dir.has_parent_path() ? dir.parent_path() : fs::path(".");
  fs::create_directories(parent);
  const fs::path tmp = temporary_path_for(dir);  // facerig's own name: removing it touches nothing else
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp);
  try {
    Session s;
    s.dir = tmp;
    s.units = "mm";
    s.subject = subject.empty() ? dir.filename().string() : subject;
    s.layout = layout;
    s.extra["generator"] = {{"tool", "facerig fit-base"}};
    MeshWriteOptions exact;
    exact.double_precision = true;
    write_mesh(tmp / s.base_mesh, fit.base, exact);
    write_markers(tmp / s.base_markers, layout, fit.markers);
    json j;
    j["units"] = fit.units;
    j["units_detected"] = fit.units_detected;
    j["unit_scale_to_mm"] = fit.unit_scale;
    j["scale"] = fit.scale;
    j["rigid"] = json::array();
    const Rigid m = fit.rigid.matrix();
    for (int q = 0; q < 12; ++q) j["rigid"].push_back(m(q / 4, q % 4));
    j["identity"] = fit.identity;
    j["landmark_error_mm"] = json::object();
    for (const auto& [n, e] : fit.landmark_error_mm) j["landmark_error_mm"][n] = e;
    j["landmark_rms_mm"] = fit.landmark_rms_mm;
    j["landmarks"] = json::object();  // as given, in the scan's units
    for (const auto& l : fit.landmarks) j["landmarks"][l.name] = {l.p.x(), l.p.y(), l.p.z()};
    j["scan_to_face_median_mm"] = fit.scan_median_mm;
    j["scan_to_face_p95_mm"] = fit.scan_p95_mm;
    j["overlap_points"] = fit.overlap_points;
    j["coverage"] = fit.coverage;
    j["flipped_triangles"] = fit.flipped;  // against the template as the fit posed it
    j["flipped_faces"] = fit.flipped_faces;
    j["untangled_vertices"] = fit.untangled;
    j["contour_landmarks_to_face_mm"] = json::object();
    for (const auto& [n, e] : fit.contour_landmark_mm) j["contour_landmarks_to_face_mm"][n] = e;
    j["seconds"] = fit.seconds;
    j["notes"] = fit.notes;
    write_file_atomically(tmp / "fit.json", j.dump(1) + "\n");
    write_session(s);                              // writes session.json and layout.json
    if (fs::exists(dir, ec)) fs::remove(dir, ec);  // the empty folder it replaces
    fs::rename(tmp, dir);
  } catch (...) {
    fs::remove_all(tmp, ec);
    throw;
  }
}

}  // namespace facerig
