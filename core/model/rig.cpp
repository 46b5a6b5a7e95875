#include "core/model/rig.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "core/io/json.h"
#include "core/geom/closest.h"
#include "core/io/mesh_io.h"
#include "core/model/posing.h"
#include "core/parallel.h"
#include "core/register/registered.h"
#include "core/geom/biharmonic.h"
#include "core/stats.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;
using Eigen::MatrixXd;
using Eigen::VectorXd;
using nlohmann::json;

std::vector<int> controls_from_groups(const Layout& layout, const std::vector<std::string>& groups) {
  std::vector<uint8_t> use(layout.markers.size(), 0);
  for (const auto& g : groups) {
    const int gi = layout.group_index(g);
    if (gi >= 0) {
      for (int m : layout.groups[gi].markers) use[m] = 1;
      continue;
    }
    const int mi = layout.index_of(g);  // one candidate of a group, on its own
    if (mi >= 0 && layout.markers[mi].role == MarkerRole::Candidate) {
      use[mi] = 1;
      continue;
    }
    std::string known;
    for (const auto& lg : layout.groups) known += (known.empty() ? "" : ", ") + lg.name;
    const std::string what = mi >= 0 ? "'" + g + "' is a " + to_string(layout.markers[mi].role) + " marker, not a candidate"
                                     : "no group or candidate marker named '" + g + "'";
    throw Error("", "controls", what + " (groups: " + known + "; or one candidate marker of a group)");
  }
  std::vector<int> out;
  for (size_t i = 0; i < use.size(); ++i)
    if (use[i]) out.push_back(static_cast<int>(i));
  if (out.empty()) throw Error("", "controls", "no control points chosen");
  return out;
}

namespace {

// The head motion of frame fi of seq, and its mesh where vertices are wanted: the truth
// (use_truth), the registration, else (no vertices) the markers' robust fit. False: the
// frame cannot train (counted in ts).
bool frame_head_motion(const Session& s, const Sequence& seq, int fi, const MarkerFrame& bm, const MarkerFrame& mk, const DatasetOptions& o,
                       RigidTransform& rigid, MatX3& V, TrainingSet& ts) {
  const Frame& f = seq.frames[fi];
  if (o.use_truth) {
    if (f.truth.empty() || !f.rigid)
      throw Error(s.path("session.json").string(), seq.name + " frame " + std::to_string(fi),
                  "training on the truth meshes (use_truth) needs truth meshes and rigid motion");
    rigid = RigidTransform::from(*f.rigid);
    if (o.vertices) V = load_truth(s, f).V;
    return true;
  }
  if (has_registered(s, seq.name, fi)) {
    const RegisteredFrame rf = load_registered(s, seq.name, fi);
    rigid = rf.rigid;
    V = rf.V;
    return true;
  }
  if (!o.vertices) {
    const AlignResult a = align_markers(s.layout, bm, mk);
    if (a.ok) {
      rigid = a.rigid;
      return true;
    }
  }
  ++ts.dropped_unregistered;
  return false;
}

// eq. 6: the displacement of each of `markers` in the head frame (NaN where unseen).
VectorXd head_frame_displacements(const MarkerFrame& mk, const RigidTransform& rigid, const MarkerFrame& bm, const std::vector<int>& markers) {
  VectorXd x(3 * markers.size());
  for (size_t k = 0; k < markers.size(); ++k) {
    const int m = markers[k];
    x.segment<3>(3 * k) = mk.seen[m] ? Vec3(rigid.to_base(Vec3(mk.P.row(m))) - Vec3(bm.P.row(m))) : Vec3::Constant(std::nan(""));
  }
  return x;
}

// Rows stacked into a matrix (frames by columns).
MatrixXd stack_rows(const std::vector<VectorXd>& rows, Eigen::Index cols) {
  MatrixXd M(rows.size(), cols);
  for (size_t i = 0; i < rows.size(); ++i) M.row(i) = rows[i].transpose();
  return M;
}

constexpr int kMinTrainingFrames = 5;

// Whether the options' exclude and only lists leave this sequence in.
bool uses_sequence(const DatasetOptions& o, const std::string& name) {
  return std::find(o.exclude.begin(), o.exclude.end(), name) == o.exclude.end() &&
         (o.only.empty() || std::find(o.only.begin(), o.only.end(), name) != o.only.end());
}

[[noreturn]] void too_few_training_frames(const Session& s, long usable, int unregistered) {
  throw Error(s.dir.string(), "frames",
              "only " + std::to_string(usable) + " usable training frames (" + std::to_string(unregistered) +
                  " not registered: register the session first, or train on the truth meshes)");
}

}  // namespace

void require_training_frames(const Session& s, const DatasetOptions& o) {
  int usable = 0, unregistered = 0;
  for (const Sequence& seq : s.sequences) {
    if (!uses_sequence(o, seq.name)) continue;
    for (size_t fi = 0; fi < seq.frames.size() && usable < kMinTrainingFrames; ++fi) {
      const Frame& f = seq.frames[fi];
      const bool ok = o.use_truth ? !f.truth.empty() && f.rigid.has_value() : has_registered(s, seq.name, static_cast<int>(fi));
      ok ? ++usable : ++unregistered;
    }
  }
  if (usable < kMinTrainingFrames) too_few_training_frames(s, usable, unregistered);
}

void require_sequences(const Session& s, const std::vector<std::string>& names, const char* option) {
  for (const auto& n : names) {
    if (s.sequence_index(n) >= 0) continue;
    std::string known;
    for (const auto& q : s.sequences) known += (known.empty() ? "" : ", ") + q.name;
    throw Error(s.path("session.json").string(), option, "no sequence named '" + n + "' (sequences: " + known + ")");
  }
}

TrainingSet build_training_set(const Session& s, const std::vector<int>& controls, const DatasetOptions& o) {
  require_sequences(s, o.exclude, "exclude");
  require_sequences(s, o.only, "sequences");
  TrainingSet ts;
  ts.controls = controls;
  const Mesh base = load_base_mesh(s);
  const MarkerFrame bm = load_base_markers(s);
  const auto dense = s.layout.with_role(MarkerRole::Dense);
  const int nc = static_cast<int>(controls.size()), nd = static_cast<int>(dense.size()), nv = base.num_vertices();
  std::vector<VectorXd> xs, ys, ds;
  // Where each control's marker sits on the skin: a control whose marker a frame misses is
  // read off that frame's mesh there, so the frame still trains the model.
  MatX3 control_rest(nc, 3);
  for (int k = 0; k < nc; ++k) control_rest.row(k) = bm.P.row(controls[k]);
  const std::vector<SurfacePoint> binding = bind_to_surface(base.V, base.F, control_rest);
  const MatX3 bound_rest = surface_positions(base.V, base.F, binding);
  MatX3 dense_rest(nd, 3);
  for (int k = 0; k < nd; ++k) dense_rest.row(k) = bm.P.row(dense[k]);
  const std::vector<SurfacePoint> dense_binding =
      o.fill_dense_from_mesh ? bind_to_surface(base.V, base.F, dense_rest) : std::vector<SurfacePoint>{};
  const MatX3 dense_bound_rest = o.fill_dense_from_mesh ? surface_positions(base.V, base.F, dense_binding) : MatX3();
  std::vector<VectorXd> dts;
  for (size_t si = 0; si < s.sequences.size(); ++si) {
    const auto& seq = s.sequences[si];
    if (!uses_sequence(o, seq.name)) continue;
    for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
      throw_if_cancelled(o.cancel, "training");
      const Frame& f = seq.frames[fi];
      const MarkerFrame mk = load_markers(s, f);
      bool missing = false;
      for (int c : controls) missing |= !mk.seen[c];
      if (missing && !o.keep_missing_controls && !o.vertices) {
        ++ts.dropped_missing;
        continue;
      }
      RigidTransform rigid;
      MatX3 V;
      if (!frame_head_motion(s, seq, static_cast<int>(fi), bm, mk, o, rigid, V, ts)) continue;
      VectorXd x = head_frame_displacements(mk, rigid, bm, controls);
      if (missing && !o.keep_missing_controls) {  // o.vertices: the mesh has the skin under the missing marker
        if (V.rows() != nv) throw Error(s.path(f.scan).string(), "registered", "vertex count differs from the base mesh");
        const MatX3 bound = surface_positions(V, base.F, binding);
        for (int k = 0; k < nc; ++k)
          if (!mk.seen[controls[k]]) x.segment<3>(3 * k) = (bound.row(k) - bound_rest.row(k)).transpose();
        ++ts.filled_missing;
      }
      xs.push_back(x);
      ds.push_back(head_frame_displacements(mk, rigid, bm, dense));
      dts.push_back(ds.back());
      if (o.fill_dense_from_mesh && V.rows() == nv && !ds.back().allFinite()) {  // registered: the skin under the unseen ones
        const MatX3 under = surface_positions(V, base.F, dense_binding);
        for (int k = 0; k < nd; ++k)
          if (!mk.seen[dense[k]]) dts.back().segment<3>(3 * k) = (under.row(k) - dense_bound_rest.row(k)).transpose();
      }
      if (o.vertices) {
        if (V.rows() != nv) throw Error(s.path(f.scan).string(), "registered", "vertex count differs from the base mesh");
        const MatX3 D = V - base.V;  // eq. 9
        ys.push_back(Eigen::Map<const VectorXd>(D.data(), D.size()));
      }
      ts.fold.push_back(static_cast<int>(si));
      ts.labels.push_back(f.label);
      ts.frames.emplace_back(static_cast<int>(si), static_cast<int>(fi));
      ts.rigid.push_back(rigid);
    }
  }
  // Folds numbered 0..k-1 over the sequences present.
  std::vector<int> ids = ts.fold;
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  for (int& f : ts.fold) f = static_cast<int>(std::lower_bound(ids.begin(), ids.end(), f) - ids.begin());
  ts.X = stack_rows(xs, 3 * nc);
  ts.dense = stack_rows(ds, 3 * nd);
  ts.dense_targets = stack_rows(dts, 3 * nd);
  if (o.vertices) ts.Y = stack_rows(ys, 3 * nv);
  return ts;
}

// ===== the model

MatX3 RigModel::control_base_positions() const {
  MatX3 P(controls.size(), 3);
  for (size_t k = 0; k < controls.size(); ++k) P.row(k) = base_markers.P.row(controls[k]);
  return P;
}

void RigModel::prepare_posing() {
  rest_offset.resize(0);
  skin_basis.resize(0, 0);
  skin_energy.resize(0, 0);
  control_binding.clear();
  if (!regressor) return;
  if (anchored_at_rest) regressor->predict(VectorXd::Zero(3 * controls.size()), rest_offset);
  prepare_input_bound();
  control_binding = bind_to_surface(base.V, base.F, control_base_positions());
  if (skin_follows_handles) {
    const BiharmonicInterpolator skin(base, control_binding, 30.0);
    skin_basis = skin.exact_basis();
    skin_energy = skin.exact_energy();
  }
  if (reach.size() == skin_basis.rows()) skin_basis.array().colwise() *= reach.array();  // still beyond the reach, whatever the handles do
}

MatX3 RigModel::bound_points(const MatX3& V) const { return surface_positions(V, base.F, control_binding); }

void RigModel::prepare_input_bound() {
  input_axes.resize(0, 0);
  input_edges.resize(0, 0);
  if (train_inputs.rows() < 2) return;
  const Eigen::SelfAdjointEigenSolver<MatrixXd> es(train_inputs.transpose() * train_inputs / static_cast<double>(train_inputs.rows()));
  input_axes = es.eigenvectors();
  const double floor = std::max(control_noise_mm(), kInputEdgeFloorMm);
  const MatrixXd P = train_inputs * input_axes;
  input_edges.resize(2, P.cols());
  input_edges.row(0) = P.colwise().maxCoeff().array().max(floor) * kInputReach;
  input_edges.row(1) = (-P).colwise().maxCoeff().array().max(floor) * kInputReach;
}

VectorXd RigModel::bounded_input(const VectorXd& d) const {
  if (input_axes.rows() != d.size()) return d;
  VectorXd p = input_axes.transpose() * d;
  bool bounded = false;
  for (Eigen::Index k = 0; k < p.size(); ++k) {
    const double a = std::abs(p[k]), e = input_edges(p[k] > 0 ? 0 : 1, k);
    if (a <= e) continue;
    p[k] = std::copysign(e * std::sqrt(a / e), p[k]);
    bounded = true;
  }
  return bounded ? VectorXd(input_axes * p) : d;  // within every edge: d itself, to the bit
}

namespace {

// The residuals (#controls by 3) of the coordinates not in exact replaced, axis by axis, by
// those of least energy E given the others: R_f = -E_ff⁻¹ E_fe R_e.
void free_residuals(const MatrixXd& E, const std::vector<int>& exact, MatX3& R) {
  const auto n = static_cast<Eigen::Index>(exact.size());
  for (int a = 0; a < 3; ++a) {
    std::vector<Eigen::Index> held, left;
    for (Eigen::Index k = 0; k < n; ++k) (exact[static_cast<size_t>(k)] >> a & 1 ? held : left).push_back(k);
    if (left.empty()) continue;
    VectorXd r_held(static_cast<Eigen::Index>(held.size()));
    for (size_t i = 0; i < held.size(); ++i) r_held[static_cast<Eigen::Index>(i)] = R(held[i], a);
    const VectorXd r_left = -E(left, left).ldlt().solve(E(left, held) * r_held);
    for (size_t i = 0; i < left.size(); ++i) R(left[i], a) = r_left[static_cast<Eigen::Index>(i)];
  }
}

bool every_axis(const std::vector<int>* exact) {
  return !exact || std::all_of(exact->begin(), exact->end(), [](int m) { return (m & 7) == 7; });
}

}  // namespace

MatX3 RigModel::pose(const VectorXd& d, double tolerance_mm, const std::vector<int>* exact) const {
  VectorXd y;
  regressor->predict(bounded_input(d), y);
  if (rest_offset.size() == y.size()) y -= rest_offset;
  MatX3 V = base.V;
  if (reach.size() == V.rows())
    V.array() += Eigen::Map<const MatX3>(y.data(), base.V.rows(), 3).array().colwise() * reach.array();
  else
    V += Eigen::Map<const MatX3>(y.data(), base.V.rows(), 3);
  if (skin_basis.cols() == num_controls() && skin_basis.rows() == V.rows()) {
    // Residual of each control: how far its bound skin point is from following the handle.
    const bool some_free =
        !every_axis(exact) && exact->size() == static_cast<size_t>(num_controls()) && skin_energy.rows() == num_controls();
    MatX3 R = bound_points(V) - bound_points(base.V);
    for (int k = 0; k < num_controls(); ++k) {
      R.row(k) = d.segment<3>(3 * k).transpose() - R.row(k);
      if (some_free)  // the threshold on the held axes only: a free one has no handle to miss
        for (int a = 0; a < 3; ++a)
          if (!((*exact)[static_cast<size_t>(k)] >> a & 1)) R(k, a) = 0;
      const double r = R.row(k).norm();
      R.row(k) *= r > tolerance_mm ? 1 - tolerance_mm / r : 0.0;  // soft threshold
    }
    if (some_free) free_residuals(skin_energy, *exact, R);
    V.noalias() += skin_basis * R;
  }
  return V;
}

VectorXd RigModel::impute(const VectorXd& d, const std::vector<uint8_t>& seen) const {
  VectorXd out = d;
  bool any_missing = false;
  for (auto s : seen) any_missing |= !s;
  if (!any_missing || train_inputs.rows() == 0) {
    for (size_t k = 0; k < seen.size(); ++k)
      if (!seen[k]) out.segment<3>(3 * k).setZero();
    return out;
  }
  std::vector<std::pair<double, int>> dist;
  for (Eigen::Index i = 0; i < train_inputs.rows(); ++i) {
    double s2 = 0;
    for (size_t k = 0; k < seen.size(); ++k)
      if (seen[k]) s2 += (train_inputs.row(i).segment<3>(3 * k).transpose() - d.segment<3>(3 * k)).squaredNorm();
    dist.emplace_back(s2, static_cast<int>(i));
  }
  const size_t kn = std::min<size_t>(5, dist.size());
  std::partial_sort(dist.begin(), dist.begin() + kn, dist.end());
  for (size_t k = 0; k < seen.size(); ++k) {
    if (seen[k]) continue;
    Vec3 m = Vec3::Zero();
    for (size_t j = 0; j < kn; ++j) m += train_inputs.row(dist[j].second).segment<3>(3 * k).transpose();
    out.segment<3>(3 * k) = m / kn;
  }
  return out;
}

VectorXd distance_to_markers(const MatX3& V, const MarkerFrame& bm) {
  VectorXd d = VectorXd::Constant(V.rows(), std::numeric_limits<double>::infinity());
  for (Eigen::Index m = 0; m < bm.P.rows(); ++m) {
    if (m >= static_cast<Eigen::Index>(bm.seen.size()) || !bm.seen[m]) continue;
    d = d.cwiseMin((V.rowwise() - bm.P.row(m)).rowwise().norm());
  }
  return d;
}

VectorXd motion_reach(const VectorXd& marker_distance, const VectorXd& motion_rms, double noise_mm) {
  VectorXd g(marker_distance.size());
  for (Eigen::Index v = 0; v < g.size(); ++v) {
    const double t = std::clamp((marker_distance[v] - kReachFullMm) / (kReachNoneMm - kReachFullMm), 0.0, 1.0);
    const double near = 0.5 * (1 + std::cos(M_PI * t));
    const double moves = noise_mm > 0 && v < motion_rms.size() ? std::clamp((motion_rms[v] - noise_mm) / noise_mm, 0.0, 1.0) : 0.0;
    g[v] = std::max(near, moves);
  }
  return g;
}

VectorXd snap_to_rest(const VectorXd& d, double tau) {
  if (!(tau > 0)) return d;
  double largest = 0;
  for (Eigen::Index k = 0; k + 2 < d.size(); k += 3) largest = std::max(largest, d.segment<3>(k).norm());
  return d * std::clamp((largest - tau) / tau, 0.0, 1.0);
}

MatrixXd snap_to_rest(const MatrixXd& D, double tau) {
  MatrixXd out(D.rows(), D.cols());
  for (Eigen::Index i = 0; i < D.rows(); ++i) out.row(i) = snap_to_rest(VectorXd(D.row(i).transpose()), tau).transpose();
  return out;
}

double RigModel::control_noise_mm() const { return denoise_controls ? marker_noise_mm : 0.0; }

VectorXd RigModel::measure_controls(const MarkerFrame& mk, RigidTransform* rigid, std::vector<uint8_t>* seen, std::string* warning) const {
  if (mk.seen.size() != layout.markers.size()) throw Error("", "markers", "marker frame does not match the model's layout");
  // On the rigid markers; on every marker, robustly, when too few rigid ones are seen.
  std::vector<AlignResult> tries = {align_markers(layout, base_markers, mk, {}, marker_prior)};
  if (!tries[0].ok && marker_prior.size()) tries.push_back(align_markers(layout, base_markers, mk));
  auto ok = std::find_if(tries.begin(), tries.end(), [](const AlignResult& r) { return r.ok; });
  if (ok == tries.end()) {  // past the aligner's limit: the best fit that is still one head's
    ok = std::min_element(tries.begin(), tries.end(), [](const AlignResult& x, const AlignResult& y) {
      const bool fx = x.trusted.size() >= 3, fy = y.trusted.size() >= 3;
      return fx != fy ? fx : x.residual_mm < y.residual_mm;
    });
    if (ok->trusted.size() < 3 || !(ok->residual_mm <= kPosableMarkerResidualMm))
      throw Error("", "markers", "cannot align the markers: " + tries.back().error);
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "the markers fit a rigid motion poorly (residual %.2f mm, over %.1f mm): posed, but check the head motion",
                  ok->residual_mm, AlignOptions().max_residual_mm);
    if (warning) *warning = buf;
  }
  const AlignResult& a = *ok;
  *rigid = a.rigid;
  VectorXd d = VectorXd::Zero(3 * controls.size());
  seen->assign(controls.size(), 0);
  for (size_t k = 0; k < controls.size(); ++k) {
    (*seen)[k] = mk.seen[controls[k]];
    if ((*seen)[k]) d.segment<3>(3 * k) = a.rigid.to_base(Vec3(mk.P.row(controls[k]))) - Vec3(base_markers.P.row(controls[k]));
  }
  return d;
}

MarkerPose RigModel::pose_markers(const MarkerFrame& mk) const {
  MarkerPose p;
  const VectorXd d = measure_controls(mk, &p.rigid, &p.seen, &p.warning);
  p.d = snap_to_rest(impute(d, p.seen), control_noise_mm());
  p.V = pose(p.d, kMarkerSkinTolerance * marker_noise_mm);
  return p;
}

VectorXd RigModel::complete(const ControlConstraints& c) const {
  if (prior.empty())
    throw Error("", "prior",
                "this model has no prior over its controls (a model file older than format 4, or trained without one): retrain it to "
                "complete controls");
  return prior.complete(c);
}

MarkerPose RigModel::pose_markers_given(const MarkerFrame& mk, const std::vector<GivenAxes>& given, bool complete_others,
                                        const ControlPrior* other) const {
  if (complete_others && !other && prior.empty()) complete(ControlConstraints{});  // the model's error, before any work
  MarkerPose p;
  const VectorXd d = measure_controls(mk, &p.rigid, &p.seen, &p.warning);
  std::vector<GivenAxes> seen_given;
  for (const GivenAxes& g : given)
    if (g.control >= 0 && g.control < num_controls() && p.seen[g.control]) seen_given.push_back(g);
  // What the markers give, at rest within their noise as pose_markers has it.
  const VectorXd dg = snap_to_rest(only_given(seen_given, d), control_noise_mm());
  if (!complete_others) {  // the others at rest, held there as the editor holds untouched handles without Follow
    p.d = dg;
    p.V = pose(p.d, kMarkerSkinTolerance * marker_noise_mm);
    return p;
  }
  p.d = other ? other->complete(given_constraints(seen_given, dg)) : complete(given_constraints(seen_given, dg));
  std::vector<int> exact(static_cast<size_t>(num_controls()), 0);  // the completed coordinates follow the prior
  for (const GivenAxes& g : seen_given) exact[static_cast<size_t>(g.control)] |= g.axes;
  p.V = pose(p.d, kMarkerSkinTolerance * marker_noise_mm, &exact);
  return p;
}

namespace {

// Which markers ride rigidly with the head, from the training frames' own head motion;
// empty when fewer than 6 do (then posing aligns robustly on every marker).
VectorXd training_marker_prior(const Session& s, const TrainingSet& ts, const MarkerFrame& bm, double* noise_mm) {
  const int nm = static_cast<int>(s.layout.markers.size());
  MatrixXd resid(ts.frames.size(), nm);
  for (size_t i = 0; i < ts.frames.size(); ++i) {
    const auto [si, fi] = ts.frames[i];
    const MarkerFrame mk = load_markers(s, s.sequences[si].frames[fi]);
    for (int m = 0; m < nm; ++m)
      resid(i, m) = mk.seen[m] && bm.seen[m] ? (ts.rigid[i].apply(Vec3(bm.P.row(m))) - Vec3(mk.P.row(m))).norm() : std::nan("");
  }
  VectorXd prior = learn_marker_rigidity(resid, 0.6, true);
  std::vector<double> rigid;
  for (Eigen::Index i = 0; i < resid.rows(); ++i)
    for (int m = 0; m < nm; ++m)
      if (prior[m] > 0.5 && std::isfinite(resid(i, m))) rigid.push_back(resid(i, m));
  *noise_mm = 2 * median(rigid, 0.0);
  if ((prior.array() > 0.5).count() < 6) return {};
  for (int m = 0; m < nm; ++m)
    if (prior[m] < 0.05) prior[m] = 0;  // clearly moving: left out
  return prior;
}

}  // namespace

void RigModel::control_ranges(VectorXd& lo, VectorXd& hi) const {
  if (train_inputs.rows() == 0) {
    lo = hi = VectorXd::Zero(3 * controls.size());
    return;
  }
  lo = train_inputs.colwise().minCoeff().transpose();
  hi = train_inputs.colwise().maxCoeff().transpose();
}

namespace {

// The training frames' control displacements as pose_markers measures them (head frame
// from the markers alone); a control a frame does not see keeps the value read off its
// mesh, and a frame whose markers do not align keeps the registration's head frame.
// measured: the frames measured in full.
MatrixXd measure_training_inputs(const Session& s, const TrainingSet& ts, const RigModel& m, int* measured) {
  MatrixXd Xa = ts.X;
  *measured = 0;
  for (size_t i = 0; i < ts.frames.size(); ++i) {
    const auto [si, fi] = ts.frames[i];
    RigidTransform rigid;
    std::vector<uint8_t> seen;
    VectorXd d;
    try {
      d = m.measure_controls(load_markers(s, s.sequences[si].frames[fi]), &rigid, &seen);
    } catch (const Error&) { continue; }
    bool all_seen = true;
    for (size_t k = 0; k < seen.size(); ++k) {
      if (seen[k])
        Xa.row(i).segment<3>(3 * k) = d.segment<3>(3 * k).transpose();
      else
        all_seen = false;
    }
    *measured += all_seen;
  }
  return Xa;
}

// How far the model's motion reaches (RigModel::reach), from the markers and from how much
// each vertex moves in the training poses P (frames by 3·vertices, at rest subtracted),
// which it scales to the reach.
void fit_reach(RigModel& m, MatrixXd& P, const std::function<void(const std::string&)>& say) {
  const Eigen::Index nv = m.base.V.rows();
  VectorXd motion_rms(nv);  // P: frames by outputs, vertex v in columns 3v..3v+2
  for (Eigen::Index v = 0; v < nv; ++v)
    motion_rms[v] = std::sqrt(P.middleCols<3>(3 * v).squaredNorm() / std::max<Eigen::Index>(1, P.rows()));
  m.reach = motion_reach(distance_to_markers(m.base.V, m.base_markers), motion_rms, m.marker_noise_mm);
  m.prepare_posing();  // the skin correction stays within the reach too
  for (Eigen::Index v = 0; v < nv; ++v) P.middleCols<3>(3 * v) *= m.reach[v];
  char buf[200];
  std::snprintf(buf, sizeof buf, "%d of %d vertices lie beyond the markers' reach (%.0f-%.0f mm) and hardly move: their motion fades out",
                static_cast<int>((m.reach.array() < 1).count()), static_cast<int>(nv), kReachFullMm, kReachNoneMm);
  say(buf);
}

// The axes ("xz") of control j that row k of the flags u (k · 3·controls + 3j + axis) marks.
std::string marked_axes(const std::vector<uint8_t>& u, size_t k, size_t j, size_t n) {
  std::string axes;
  for (size_t a = 0; a < 3; ++a)
    if (u[k * 3 * n + 3 * j + a]) axes += "xyz"[a];
  return axes;
}

// "given -> completed.axes" for every control with coordinates untold in 3D or in a view
// plane, e.g. "lip_lower_R -> nose_wing_R.y" (the same both ways), "lip_lower_R ->
// nose_wing_L.xz (3D), .y (x, y)"; with mirror (pair flags, row k for the pair k and
// mirror[k]) "lip_lower_R+lip_lower_L -> nose_wing_R.y"; "" when none.
std::string untold_pairs(const RigModel& m, const std::vector<uint8_t>& u3, const std::vector<uint8_t>& u2,
                         const std::vector<int>& mirror = {}) {
  const size_t n = m.controls.size();
  if (u3.size() != 3 * n * n || u2.size() != 3 * n * n) return "";
  const auto name = [&](size_t k) { return m.layout.markers[m.controls[k]].name; };
  std::vector<std::string> out;
  for (size_t k = 0; k < n; ++k) {
    if (!mirror.empty() && (k >= mirror.size() || mirror[k] < 0)) continue;
    const std::string given = name(k) + (mirror.empty() ? "" : "+" + name(static_cast<size_t>(mirror[k])));
    for (size_t j = 0; j < n; ++j) {
      const std::string a3 = marked_axes(u3, k, j, n), a2 = marked_axes(u2, k, j, n);
      if (a3.empty() && a2.empty()) continue;
      const std::string both = a3 == a2 ? "." + a3 : "";
      const std::string in_3d = both.empty() && !a3.empty() ? "." + a3 + " (3D)" : "";
      const std::string in_plane = both.empty() && !a2.empty() ? (in_3d.empty() ? "." : ", .") + a2 + " (x, y)" : "";
      out.push_back(given + " -> " + name(j) + both + in_3d + in_plane);
    }
  }
  return join(out, ", ");
}

// The prior over the controls, by cross validation over the regressor's folds, its errors
// measured on the face (Y: the training frames' motion).
void fit_prior(RigModel& m, const MatrixXd& X, const MatrixXd& Y, const std::vector<int>& fold, const std::vector<int>& take, int threads,
               const std::atomic<bool>* cancel, const std::function<void(const std::string&)>& say) {
  const double noise = m.control_noise_mm();
  say("learning the prior over the controls (its candidates by cross validation)");
  const MatrixXd metric = face_metric(X, Y, std::max(0.01, noise * noise));  // floored: a control that never moved leaves no singular map
  const PriorFit pf = learn_control_prior(X, fold, m.train_labels, mirror_partners(m), noise, threads, metric, take, cancel);
  m.prior = pf.prior;
  m.prior_tried = pf.tried;
  const PriorParams& p = pf.prior.params();
  const std::string shrunk = p.shrink == PriorShrink::Share    ? ", shrunk where the given tell little"
                             : p.shrink == PriorShrink::Spread ? ", shrunk where the near poses disagree"
                                                               : "";
  char buf[400];
  std::snprintf(
      buf, sizeof buf,
      "prior over the controls: %s (bandwidth %.2f mm%s), chosen of %zu candidates by cross validation: a control or pair "
      "given completes the others with %.0f%% of the face's squared error of leaving them at rest (linear: %.0f%%), worse than rest "
      "on %.0f%% of (given, expression) pairs",
      to_string(p.family).c_str(), p.bandwidth_mm, shrunk.c_str(), pf.tried.size(), 100 * pf.tried[pf.chosen].relative_error,
      100 * pf.tried.front().relative_error, 100 * pf.tried[pf.chosen].worse_share);
  say(buf);
  std::vector<std::string> quiet;
  for (size_t k = 0; k < m.controls.size() && k < p.quiet_3d.size(); ++k)
    if (p.quiet_3d[k] || p.quiet_plane[k])
      quiet.push_back(m.layout.markers[m.controls[k]].name + (p.quiet_3d[k] && p.quiet_plane[k] ? "" : p.quiet_3d[k] ? " (3D)" : " (x, y)"));
  if (!quiet.empty())
    say("given alone, these tell the others too little (under " + std::to_string(static_cast<int>(100 * kQuietGain)) +
        "% of their error): the others stay at rest when only they are given: " + join(quiet, ", "));
  const std::string untold = untold_pairs(m, p.untold_3d, p.untold_plane);
  if (!untold.empty()) {
    char loss[32];
    std::snprintf(loss, sizeof loss, "%.1fx", kUntoldLoss);
    say("with whole takes held out, completing these from the control given left over " + std::string(loss) +
        " the error of rest (a habit of the takes): they stay at rest unless another given control tells them: " + untold);
  }
  const std::string untold_together = untold_pairs(m, p.untold_pair_3d, p.untold_pair_plane, p.mirror);
  if (!untold_together.empty()) say("the same for mirrored pairs given together (as a drag with mirror on gives them): " + untold_together);
}

// The cross validation's fold of each training frame: its sequence, or (the default) its
// stretch of time within it.
std::vector<int> training_folds(const Session& s, const TrainingSet& ts, const TrainOptions& o) {
  std::vector<int> fold = ts.fold;
  if (o.cv_by_sequence) return fold;
  const int k = std::max(2, o.cv_blocks);
  for (size_t i = 0; i < ts.frames.size(); ++i) {
    const auto [si, fi] = ts.frames[i];
    fold[i] = time_block(fi, static_cast<int>(s.sequences[si].frames.size()), k);
  }
  return fold;
}

}  // namespace

RigModel train_model(const Session& s, const std::vector<int>& controls, const TrainOptions& o,
                     const std::function<void(const std::string&)>& log) {
  auto say = [&](const std::string& m) {
    throw_if_cancelled(o.cancel, "training");
    if (log) log(m);
  };
  const auto t0 = std::chrono::steady_clock::now();
  DatasetOptions data = o.data;
  data.cancel = o.cancel;
  const TrainingSet ts = build_training_set(s, controls, data);
  if (ts.X.rows() < kMinTrainingFrames) too_few_training_frames(s, ts.X.rows(), ts.dropped_unregistered);
  say("training on " + std::to_string(ts.X.rows()) + " frames (" + std::to_string(ts.filled_missing) +
      " missing a control marker, read there off the frame's mesh)");
  RigModel m;
  m.base = load_base_mesh(s);
  m.layout = s.layout;
  m.base_markers = load_base_markers(s);
  m.controls = controls;
  m.train_inputs = ts.X;
  m.train_labels = ts.labels;
  for (const auto& [si, fi] : ts.frames)
    if (m.train_sequences.empty() || m.train_sequences.back() != s.sequences[si].name) m.train_sequences.push_back(s.sequences[si].name);
  m.marker_prior = training_marker_prior(s, ts, m.base_markers, &m.marker_noise_mm);
  say(m.marker_prior.size()
          ? std::to_string((m.marker_prior.array() > 0.5).count()) + " markers ride rigidly with the head: posing aligns on them"
          : std::string("fewer than 6 markers ride rigidly with the head: posing aligns robustly on all"));
  // What the regressor learns from: the control displacements as pose_markers will see
  // them, head frame from the markers alone, not the registration's (which also had the
  // scan). The targets stay in the registration's frame, so the regressor learns to look
  // past the head-frame error of its inputs (development person 77, --intensity 1.3,
  // scanner turned: held-out take 0.455 -> 0.425 mm).
  m.denoise_controls = o.denoise_controls;
  int measured = 0;
  const MatrixXd Xa = measure_training_inputs(s, ts, m, &measured);
  if (measured < Xa.rows())
    say(std::to_string(Xa.rows() - measured) +
        " training frames keep the registration's head frame for some control (markers that do not align, or a control read off "
        "the mesh)");
  m.train_inputs = Xa;
  const MatrixXd X = snap_to_rest(Xa, m.control_noise_mm());
  if (m.denoise_controls) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "a face whose controls all move within %.2f mm (the markers' noise) is at rest", m.control_noise_mm());
    say(buf);
  }
  const std::vector<int> cv_fold = training_folds(s, ts, o);
  const int folds = cv_fold.empty() ? 0 : *std::max_element(cv_fold.begin(), cv_fold.end()) + 1;
  if (o.prior && folds >= 2) fit_prior(m, X, ts.Y, cv_fold, ts.fold, o.threads, o.cancel, say);
  Hyper h = o.hyper;
  if (o.choose_hyper && folds >= 2) {
    say(o.cv_by_sequence
            ? "choosing hyperparameters by leave-one-sequence-out cross validation"
            : "choosing hyperparameters by " + std::to_string(folds) + "-fold cross validation over stretches of every sequence");
    const CvResult cv = choose_hyperparameters(o.method, X, ts.Y, cv_fold, o.hyper, o.threads, o.cancel);
    h = cv.best;
    m.summary.cv_rms_mm = cv.rms;
  } else if (o.choose_hyper) {
    say("too few frames for cross validation: default hyperparameters");
  }
  m.hyper = h;
  m.regressor = make_regressor(o.method, h);
  m.regressor->threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  say(std::string("fitting ") + to_string(o.method));
  m.regressor->cancel = o.cancel;
  m.regressor->fit(X, ts.Y);
  m.regressor->cancel = nullptr;  // the model outlives the flag
  m.prepare_posing();
  m.summary.problems = m.regressor->problems;
  m.summary.unconverged = m.regressor->unconverged;
  if (m.summary.unconverged > 0)
    say("warning: " + std::to_string(m.summary.unconverged) + " of " + std::to_string(m.summary.problems) +
        " SVR problems stopped at the solver's iteration cap before its tolerance (try a smaller C)");
  m.summary.frames = static_cast<int>(ts.X.rows());
  m.summary.dropped_missing = ts.dropped_missing;
  m.summary.filled_missing = ts.filled_missing;
  {
    MatrixXd P = m.regressor->predict_all(X);
    if (m.rest_offset.size()) P.rowwise() -= m.rest_offset.transpose();
    if (o.reach && !o.data.use_truth) fit_reach(m, P, say);  // the truth's motion is real everywhere: no fade for it
    m.summary.train_rms_mm = std::sqrt((P - ts.Y).squaredNorm() / ts.Y.size());
  }
  m.summary.source = o.data.use_truth ? "truth" : "registered";
  m.summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

// ===== file

namespace {

const char kMagic[12] = {'F', 'A', 'C', 'E', 'R', 'I', 'G', '\x01', 'M', 'O', 'D', 'L'};

uint32_t crc32(const char* data, size_t n) {
  // Built once, thread-safely (a function-local static), however many threads save.
  static const std::array<uint32_t, 256> table = [] {
    std::array<uint32_t, 256> t{};
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = c & 1 ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < n; ++i) c = table[(c ^ static_cast<unsigned char>(data[i])) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

// The prior's parameters; its samples are the training inputs the file keeps, at rest as
// the regressor saw them. null: no prior.
json prior_header(const RigModel& m) {
  if (m.prior.empty()) return nullptr;
  const PriorParams& p = m.prior.params();
  json h;
  h["family"] = to_string(p.family);
  h["bandwidth_mm"] = p.bandwidth_mm;
  h["local_share"] = p.local_share;
  h["shrink"] = to_string(p.shrink);
  h["ridge_mm2"] = p.ridge_mm2;
  h["novelty_poses"] = p.novelty_poses;
  h["quiet_3d"] = p.quiet_3d;
  h["quiet_plane"] = p.quiet_plane;
  if (!p.untold_3d.empty()) h["untold_3d"] = p.untold_3d;
  if (!p.untold_plane.empty()) h["untold_plane"] = p.untold_plane;
  if (!p.untold_pair_3d.empty()) h["untold_pair_3d"] = p.untold_pair_3d;
  if (!p.untold_pair_plane.empty()) h["untold_pair_plane"] = p.untold_pair_plane;
  return h;
}

// The value of `all` whose name (to_string) is `name`; Error naming the file, the key and
// what it is if none.
template <class E>
E named_value(const std::string& name, std::initializer_list<E> all, const std::string& file, const std::string& key,
              const std::string& what) {
  for (E e : all)
    if (name == to_string(e)) return e;
  throw Error(file, key, "unknown " + what + " '" + name + "'");
}

// Format 4 says whether the guess is shrunk (true: by the share explained); 5 how.
PriorShrink read_shrink(const json& h, const std::string& file) {
  if (!h.contains("shrink")) return PriorShrink::None;
  if (h["shrink"].is_boolean()) return h["shrink"].get<bool>() ? PriorShrink::Share : PriorShrink::None;
  const std::string name = h["shrink"].is_string() ? h["shrink"].get<std::string>() : "";
  return named_value(name, {PriorShrink::None, PriorShrink::Share, PriorShrink::Spread}, file, "prior.shrink", "shrink");
}

// A 0/1 list of the prior's header, `count` entries (one `what`); absent: empty.
std::vector<uint8_t> read_flags(const json& h, const std::string& key, size_t count, const std::string& what, const std::string& file) {
  std::vector<uint8_t> out;
  if (!h.contains(key)) return out;
  if (!h[key].is_array() || h[key].size() != count)
    throw Error(file, "prior." + key, "needs one entry " + what + " (" + std::to_string(count) + ")");
  for (const auto& v : h[key]) out.push_back(v.is_number() && v.get<double>() != 0 ? 1 : 0);
  return out;
}

// Flags a control by a control (k · n + j over n controls, format 7) as the same flag on
// each of control j's coordinates (k · 3n + 3j + axis).
std::vector<uint8_t> every_coordinate(const std::vector<uint8_t>& per_control, size_t n) {
  std::vector<uint8_t> out(3 * per_control.size(), 0);
  for (size_t i = 0; i < per_control.size(); ++i)
    for (size_t a = 0; a < 3; ++a) out[(i / n) * 3 * n + 3 * (i % n) + a] = per_control[i];
  return out;
}

ControlPrior read_prior(const json& h, const RigModel& m, const std::string& file) {
  if (!h.is_object()) return {};
  PriorParams p;
  p.family = named_value(h.value("family", ""), {PriorFamily::Linear, PriorFamily::Local, PriorFamily::Nearest}, file, "prior.family",
                         "prior family");
  p.bandwidth_mm = h.value("bandwidth_mm", 0.0);
  p.local_share = h.value("local_share", 0.0);
  p.ridge_mm2 = h.value("ridge_mm2", 0.0);
  p.shrink = read_shrink(h, file);
  p.novelty_poses = h.value("novelty_poses", 0.0);  // absent before format 6: no pull-back
  // Quiet controls (absent in files written before they were kept: none quiet); what a
  // control does not tell the others' coordinates across takes (absent before format 7, or
  // with a single take: every control told; format 7 says it a control by a control).
  const size_t n = m.controls.size();
  p.quiet_3d = read_flags(h, "quiet_3d", n, "a control", file);
  p.quiet_plane = read_flags(h, "quiet_plane", n, "a control", file);
  const bool per_control = m.file_format < 8;
  const size_t count = per_control ? n * n : 3 * n * n;
  const std::string what = per_control ? "a pair of controls" : "a control and a coordinate";
  p.untold_3d = read_flags(h, "untold_3d", count, what, file);
  p.untold_plane = read_flags(h, "untold_plane", count, what, file);
  if (per_control) {
    p.untold_3d = every_coordinate(p.untold_3d, n);
    p.untold_plane = every_coordinate(p.untold_plane, n);
  }
  // The same for mirrored pairs given together (absent before format 8: told where either is).
  p.untold_pair_3d = read_flags(h, "untold_pair_3d", 3 * n * n, what, file);
  p.untold_pair_plane = read_flags(h, "untold_pair_plane", 3 * n * n, what, file);
  if (!p.untold_pair_3d.empty()) p.mirror = mirror_partners(m);
  if (!(p.ridge_mm2 > 0) || (p.family != PriorFamily::Linear && !(p.bandwidth_mm > 0)) || !(p.local_share >= 0 && p.local_share <= 1) ||
      !(p.novelty_poses >= 0))
    throw Error(file, "prior", "parameters out of range");
  return ControlPrior(snap_to_rest(m.train_inputs, m.control_noise_mm()), p);
}

json model_header(const RigModel& m) {
  json ctrl = json::array();
  VectorXd lo, hi;
  m.control_ranges(lo, hi);
  for (size_t k = 0; k < m.controls.size(); ++k) {
    const auto& lm = m.layout.markers[m.controls[k]];
    ctrl.push_back({{"name", lm.name},
                    {"group", lm.group},
                    {"range_mm", {{lo[3 * k], hi[3 * k]}, {lo[3 * k + 1], hi[3 * k + 1]}, {lo[3 * k + 2], hi[3 * k + 2]}}}});
  }
  return {{"format", "facerig-model"},
          {"version", kModelFormatVersion},
          {"units", m.units},
          {"method", to_string(m.method())},
          {"vertices", m.base.num_vertices()},
          {"triangles", m.base.num_faces()},
          {"controls", ctrl},
          {"hyperparameters",
           {{"C", m.hyper.C},
            {"epsilon", m.hyper.epsilon},
            {"gamma", m.hyper.gamma},
            {"lambda", m.hyper.lambda},
            {"pca_rank", m.hyper.pca_rank},
            {"linear_trend", m.hyper.linear_trend}}},
          {"anchored_at_rest", m.anchored_at_rest},
          {"skin_follows_handles", m.skin_follows_handles},
          {"denoise_controls", m.denoise_controls},
          {"training",
           {{"frames", m.summary.frames},
            {"dropped_missing_controls", m.summary.dropped_missing},
            {"filled_missing_controls", m.summary.filled_missing},
            {"cv_rms_mm", std::isfinite(m.summary.cv_rms_mm) ? m.summary.cv_rms_mm : -1.0},
            {"train_rms_mm", m.summary.train_rms_mm},
            {"source", m.summary.source},
            {"svr_problems", m.summary.problems},
            {"svr_unconverged", m.summary.unconverged},
            {"sequences", m.train_sequences},
            {"marker_noise_mm", m.marker_noise_mm}}},
          {"frame_labels", m.train_labels},
          {"prior", prior_header(m)}};
}

}  // namespace

void save_model(const fs::path& path, const RigModel& m) {
  ByteWriter w;
  const std::string header = model_header(m).dump();
  w.put_string(header);
  w.put_matrix(m.base.V);
  w.put_matrix(m.base.F.cast<double>());
  w.put_matrix(m.base_markers.P);
  // The layout as its own JSON file would be, for the editor's names and groups.
  w.put_string(layout_json(m.layout));
  Eigen::VectorXd ctrl(m.controls.size());
  for (size_t k = 0; k < m.controls.size(); ++k) ctrl[k] = m.controls[k];
  w.put_matrix(ctrl);
  w.put_matrix(m.train_inputs);
  w.put<int32_t>(static_cast<int32_t>(m.method()));
  m.regressor->save(w);
  w.put_matrix(m.marker_prior);
  w.put_matrix(m.reach);
  std::string out(kMagic, sizeof kMagic);
  const uint32_t version = kModelFormatVersion;
  out.append(reinterpret_cast<const char*>(&version), 4);
  out += w.bytes();
  const uint32_t crc = crc32(out.data(), out.size());
  out.append(reinterpret_cast<const char*>(&crc), 4);
  write_file_atomically(path, out);
}

bool is_model_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  char magic[sizeof kMagic] = {};
  in.read(magic, sizeof kMagic);
  return in.gcount() == sizeof kMagic && std::string(magic, sizeof kMagic) == std::string(kMagic, sizeof kMagic);
}

RigModel load_model(const fs::path& path) {
  return reading_json(path.string(), [&] {
    const std::string file = path.string();
    const std::string b = read_file_bytes(path);
    if (b.size() < sizeof kMagic + 8 || b.compare(0, sizeof kMagic, std::string(kMagic, sizeof kMagic)) != 0)
      throw Error(file, "header", "not a facerig model (wrong magic)");
    uint32_t version, crc;
    std::memcpy(&version, b.data() + sizeof kMagic, 4);
    if (version > kModelFormatVersion)
      throw Error(
          file, "version",
          "model format " + std::to_string(version) + " is newer than this facerig reads (" + std::to_string(kModelFormatVersion) + ")");
    std::memcpy(&crc, b.data() + b.size() - 4, 4);
    if (crc32(b.data(), b.size() - 4) != crc) throw Error(file, "checksum", "the file is damaged or truncated (CRC-32 mismatch)");
    ByteReader r(b, sizeof kMagic + 4, b.size() - 4, file);
    RigModel m;
    m.file_format = static_cast<int>(version);
    const json header = parse_json(r.get_string(), file, "header");
    m.units = header.value("units", "mm");
    m.base.V = r.get_matrix();
    m.base.F = r.get_matrix().cast<int>();
    m.base_markers.P = r.get_matrix();
    try {
      m.layout = parse_layout(r.get_string(), file);
    } catch (const Error& e) { throw Error(file, "layout", e.reason()); }
    m.base_markers.seen.assign(m.base_markers.P.rows(), 1);
    const Eigen::VectorXd ctrl = r.get_matrix().col(0);
    for (Eigen::Index k = 0; k < ctrl.size(); ++k) m.controls.push_back(static_cast<int>(ctrl[k]));
    m.train_inputs = r.get_matrix();
    const int method = r.get<int32_t>();
    if (method < 0 || method > 3) throw Error(file, "method", "unknown regressor");
    m.regressor = make_regressor(static_cast<Method>(method));
    m.regressor->load(r, static_cast<int>(version));
    if (version >= 2) { m.marker_prior = r.get_matrix().col(0); }
    if (version >= 3) { m.reach = r.get_matrix().col(0); }  // older files: the motion everywhere
    const auto& hp = header["hyperparameters"];
    m.hyper.C = hp.value("C", 0.0);
    m.hyper.epsilon = hp.value("epsilon", 0.0);
    m.hyper.gamma = hp.value("gamma", 0.0);
    m.hyper.lambda = hp.value("lambda", 0.0);
    m.hyper.pca_rank = hp.value("pca_rank", 0);
    m.hyper.linear_trend = hp.value("linear_trend", false);
    m.anchored_at_rest = header.value("anchored_at_rest", version >= 2);
    m.skin_follows_handles = header.value("skin_follows_handles", false);
    m.denoise_controls = header.value("denoise_controls", false);  // older files: inputs as measured
    const auto& tr = header["training"];
    m.summary.frames = tr.value("frames", 0);
    m.summary.dropped_missing = tr.value("dropped_missing_controls", 0);
    m.summary.filled_missing = tr.value("filled_missing_controls", 0);
    m.summary.cv_rms_mm = tr.value("cv_rms_mm", -1.0);
    m.summary.train_rms_mm = tr.value("train_rms_mm", 0.0);
    m.summary.seconds = tr.value("seconds", 0.0);  // older files only: the time is not written, so the same training writes the same bytes
    m.summary.source = tr.value("source", "");
    m.summary.problems = tr.value("svr_problems", 0);
    m.summary.unconverged = tr.value("svr_unconverged", 0);
    m.train_sequences = tr.value("sequences", std::vector<std::string>{});
    m.marker_noise_mm = tr.value("marker_noise_mm", 0.0);
    m.train_labels = header.value("frame_labels", std::vector<std::string>{});
    if (!m.train_labels.empty() && static_cast<Eigen::Index>(m.train_labels.size()) != m.train_inputs.rows())
      throw Error(file, "frame_labels", "count differs from the training frames");
    if (version >= 4 && header.contains("prior")) m.prior = read_prior(header["prior"], m, file);
    validate_mesh(m.base, path);
    if (m.marker_prior.size() && m.marker_prior.size() != static_cast<Eigen::Index>(m.layout.markers.size()))
      throw Error(file, "marker rigidity", "count differs from the layout");
    for (int c : m.controls)
      if (c < 0 || c >= static_cast<int>(m.layout.markers.size())) throw Error(file, "controls", "control index out of range");
    if (m.reach.size() && m.reach.size() != m.base.V.rows()) throw Error(file, "reach", "count differs from the base vertices");
    if (m.base_markers.P.rows() != static_cast<Eigen::Index>(m.layout.markers.size()))
      throw Error(file, "markers", "count differs from the layout");
    m.prepare_posing();
    return m;
  });
}

std::string describe_model(const fs::path& path) {
  const RigModel m = load_model(path);
  std::ostringstream o;
  std::error_code ec;
  o << path.string() << ": facerig model (format " << m.file_format << ", " << fs::file_size(path, ec) / 1024 << " KiB"
    << (m.file_format < kModelFormatVersion ? ", written by an older facerig: read as that format says" : "") << ")\n"
    << "  method:    " << to_string(m.method()) << " (C " << m.hyper.C << ", epsilon " << m.hyper.epsilon << ", gamma " << m.hyper.gamma
    << ", lambda " << m.hyper.lambda << ")\n"
    << "  base:      " << m.base.num_vertices() << " vertices, " << m.base.num_faces() << " triangles, " << m.units << "\n"
    << "  controls:  " << m.controls.size() << ":";
  for (int c : m.controls) o << " " << m.layout.markers[c].name;
  o << "\n  training:  " << m.summary.frames << " frames from " << m.summary.source << " (";
  if (m.summary.dropped_missing > 0) o << m.summary.dropped_missing << " dropped for a missing control, ";
  o << m.summary.filled_missing << " with a missing control read off their mesh), train RMS " << m.summary.train_rms_mm << " mm, ";
  if (m.summary.cv_rms_mm >= 0)
    o << "CV RMS " << m.summary.cv_rms_mm << " mm";
  else
    o << "hyperparameters given (no CV)";
  if (m.summary.seconds > 0) o << ", " << m.summary.seconds << " s";  // older files recorded the time
  o << "\n";
  if (!m.train_sequences.empty()) {
    o << "  sequences:";
    for (const auto& q : m.train_sequences) o << " " << q;
    o << "\n";
  }
  if (m.marker_prior.size())
    o << "  alignment: on the " << (m.marker_prior.array() > 0.5).count() << " markers that ride rigidly with the head\n";
  if (m.control_noise_mm() > 0) {
    char buf[120];
    std::snprintf(buf, sizeof buf, "  rest:      a face whose controls move within %.2f mm (the markers' noise) is at rest\n",
                  m.control_noise_mm());
    o << buf;
  }
  if (m.reach.size()) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "  reach:     %d vertices beyond the markers' reach hardly move, and stay still\n",
                  static_cast<int>((m.reach.array() < 1).count()));
    o << buf;
  }
  if (!m.prior.empty()) {
    const PriorParams& p = m.prior.params();
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "  prior:     %s over the controls (bandwidth %.2f mm): handles not given follow what the face learnt%s\n",
                  to_string(p.family).c_str(), p.bandwidth_mm,
                  p.novelty_poses > 0 && p.family != PriorFamily::Linear ? ", nearer rest far from every training pose" : "");
    o << buf;
    // (given, completed) pairs with a coordinate marked in 3D, in a view plane or both, once each (as train lists them)
    const auto marked = [](const std::vector<uint8_t>& u3, const std::vector<uint8_t>& u2) {
      long count = 0;
      for (size_t i = 0; i + 2 < u3.size() && i + 2 < u2.size(); i += 3)
        count += (u3[i] | u3[i + 1] | u3[i + 2] | u2[i] | u2[i + 1] | u2[i + 2]) != 0;
      return count;
    };
    const long untold = marked(p.untold_3d, p.untold_plane) + marked(p.untold_pair_3d, p.untold_pair_plane);
    if (untold > 0) {
      std::snprintf(
          buf, sizeof buf,
          "             %ld (given, completed) pairs of controls with coordinates that told nothing across takes: they stay at rest\n",
          untold);
      o << buf;
    }
  }
  if (m.summary.unconverged > 0)
    o << "  warning:   " << m.summary.unconverged << " of " << m.summary.problems << " SVR problems stopped at the iteration cap\n";
  return o.str();
}

}  // namespace facerig
