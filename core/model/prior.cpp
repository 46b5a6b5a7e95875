#include "core/model/prior.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>
#include <utility>

#include "core/error.h"
#include "core/parallel.h"

namespace facerig {

using Eigen::MatrixXd;
using Eigen::VectorXd;

std::string to_string(PriorFamily f) {
  switch (f) {
    case PriorFamily::Linear:
      return "linear";
    case PriorFamily::Local:
      return "local linear";
    case PriorFamily::Nearest:
      return "nearest poses";
  }
  return "?";
}

std::string to_string(PriorShrink s) {
  switch (s) {
    case PriorShrink::None:
      return "none";
    case PriorShrink::Share:
      return "share";
    case PriorShrink::Spread:
      return "spread";
  }
  return "?";
}

void ControlConstraints::add_direction(int controls, int k, const Eigen::Vector3d& u, double value) {
  const Eigen::Index r = A.rows();
  if (A.cols() != 3 * controls) A.resize(0, 3 * controls);
  A.conservativeResize(r + 1, 3 * controls);
  A.row(r).setZero();
  A.row(r).segment<3>(3 * k) = u.normalized().transpose();
  z.conservativeResize(r + 1);
  z[r] = value;
}

void ControlConstraints::add_axis(int controls, int k, int axis, double value) {
  add_direction(controls, k, Eigen::Vector3d::Unit(axis), value);
}

ControlPrior::ControlPrior(MatrixXd samples, PriorParams params) : samples_(std::move(samples)), params_(std::move(params)) {
  moment_ = samples_.transpose() * samples_ / std::max<Eigen::Index>(1, samples_.rows());
}

namespace {

// Squared distances of the samples (rows of Z, their given coordinates) to z, per coordinate.
VectorXd query_distances2(const MatrixXd& Z, const VectorXd& z) {
  return (Z.rowwise() - z.transpose()).rowwise().squaredNorm() / static_cast<double>(std::max<Eigen::Index>(1, z.size()));
}

// Kernel weights of the samples at squared distances d2 (query_distances2), summing to 1. Relative to the nearest sample, so
// that a query far past the training range still weighs its nearest poses instead of
// underflowing to nothing.
VectorXd kernel_weights(const VectorXd& d2, double bandwidth_mm) {
  const double h2 = 2 * bandwidth_mm * bandwidth_mm;
  VectorXd w = (-(d2.array() - d2.minCoeff()) / h2).exp();
  return w / w.sum();
}

// The coordinate each row of A gives when every row is a unit axis (the constraints
// given_constraints builds, as the cross validation's probes are); empty otherwise.
std::vector<Eigen::Index> axis_rows(const MatrixXd& A) {
  std::vector<Eigen::Index> axes;
  for (Eigen::Index r = 0; r < A.rows(); ++r) {
    Eigen::Index j = 0;
    A.row(r).maxCoeff(&j);
    if (A(r, j) != 1.0 || (A.row(r).array() != 0).count() != 1) return {};
    axes.push_back(j);
  }
  return axes;
}

}  // namespace

// S Aᵀ (frames by constraints) and S (I - AᵀA) (the free coordinates), for samples S: for
// unit-axis constraints the columns themselves, bit for bit what the products give, at
// a fraction of their cost (they were most of the prior's cross validation).
MatrixXd ControlPrior::given_part(const MatrixXd& A) const {
  const std::vector<Eigen::Index> axes = axis_rows(A);
  if (axes.empty() && A.rows() > 0) return samples_ * A.transpose();
  return samples_(Eigen::all, axes);
}

MatrixXd ControlPrior::free_part(const MatrixXd& A) const {
  const std::vector<Eigen::Index> axes = axis_rows(A);
  if (axes.empty() && A.rows() > 0) return samples_ * (MatrixXd::Identity(A.cols(), A.cols()) - A.transpose() * A);
  MatrixXd U = samples_;
  for (Eigen::Index j : axes) U.col(j).setZero();
  return U;
}

// Per coordinate, how far the local regression B's guess d is kept: its weighted R² over
// the free part of the near poses (Share: 1 where the given coordinates explain their other
// motion, 0 where they tell nothing about it), or d² against the near poses' mean squared
// residual about B (Spread).
VectorXd ControlPrior::kept_share(const MatrixXd& B, const MatrixXd& Z, const VectorXd& w, const MatrixXd& A, const VectorXd& d) const {
  const MatrixXd P = MatrixXd::Identity(A.cols(), A.cols()) - A.transpose() * A;  // onto the free coordinates
  const MatrixXd U = free_part(A), R = U - Z * (P * B).transpose();
  const VectorXd total = U.array().square().matrix().transpose() * w, resid = R.array().square().matrix().transpose() * w;
  VectorXd share(total.size());
  for (Eigen::Index j = 0; j < share.size(); ++j) {
    if (params_.shrink == PriorShrink::Spread)
      share[j] = d[j] * d[j] + resid[j] > 1e-12 ? d[j] * d[j] / (d[j] * d[j] + resid[j]) : 0.0;
    else
      share[j] = total[j] > 1e-12 ? std::clamp(1 - resid[j] / total[j], 0.0, 1.0) : 0.0;
  }
  return share;
}

void ControlPrior::set_quiet(std::vector<uint8_t> quiet_3d, std::vector<uint8_t> quiet_plane) {
  params_.quiet_3d = std::move(quiet_3d);
  params_.quiet_plane = std::move(quiet_plane);
}

void ControlPrior::set_untold(std::vector<uint8_t> untold_3d, std::vector<uint8_t> untold_plane) {
  params_.untold_3d = std::move(untold_3d);
  params_.untold_plane = std::move(untold_plane);
}

namespace {

// Per control, how the constraints A touch it: 0 not at all, 2 in fewer than three
// independent directions (a view plane, one axis), 3 in all three.
std::vector<int> touched_axes(const MatrixXd& A, Eigen::Index controls) {
  std::vector<int> how(controls, 0);
  for (Eigen::Index k = 0; k < controls; ++k) {
    const MatrixXd Ak = A.middleCols(3 * k, 3);
    if (Ak.norm() < 1e-9) continue;
    const Eigen::JacobiSVD<MatrixXd> svd(Ak);
    how[k] = (svd.singularValues().array() > 1e-6).count() >= 3 ? 3 : 2;
  }
  return how;
}

}  // namespace

bool ControlPrior::only_quiet(const ControlConstraints& c) const { return only_quiet(touched_axes(c.A, samples_.cols() / 3)); }

bool ControlPrior::only_quiet(const std::vector<int>& how) const {
  const auto controls = static_cast<Eigen::Index>(how.size());
  if (params_.quiet_3d.size() != static_cast<size_t>(controls) || params_.quiet_plane.size() != static_cast<size_t>(controls)) return false;
  bool touched = false;
  for (Eigen::Index k = 0; k < controls; ++k) {
    if (!how[k]) continue;
    touched = true;
    if (!(how[k] == 3 ? params_.quiet_3d[k] : params_.quiet_plane[k])) return false;
  }
  return touched;
}

void ControlPrior::set_untold_pairs(std::vector<int> mirror, std::vector<uint8_t> untold_pair_3d, std::vector<uint8_t> untold_pair_plane) {
  params_.mirror = std::move(mirror);
  params_.untold_pair_3d = std::move(untold_pair_3d);
  params_.untold_pair_plane = std::move(untold_pair_plane);
}

const std::vector<uint8_t>* ControlPrior::told_by(const std::vector<int>& how, int k) const {
  const auto n = how.size();
  const int m = static_cast<size_t>(k) < params_.mirror.size() ? params_.mirror[k] : -1;
  const bool pairs = params_.untold_pair_3d.size() == 3 * n * n && params_.untold_pair_plane.size() == 3 * n * n;
  if (pairs && m >= 0 && static_cast<size_t>(m) < n && how[m] == how[k]) {
    if (m < k) return nullptr;  // counted with its partner
    return how[k] == 3 ? &params_.untold_pair_3d : &params_.untold_pair_plane;
  }
  return how[k] == 3 ? &params_.untold_3d : &params_.untold_plane;
}

void ControlPrior::leave_untold_at_rest(const std::vector<int>& how, VectorXd& d) const {
  const Eigen::Index n = d.size() / 3, m = d.size();
  const auto flags = static_cast<size_t>(n * m);
  if (params_.untold_3d.size() != flags || params_.untold_plane.size() != flags) return;
  for (Eigen::Index c = 0; c < m; ++c) {
    bool told = false;
    for (Eigen::Index k = 0; k < n && !told; ++k) {
      const std::vector<uint8_t>* u = how[k] ? told_by(how, static_cast<int>(k)) : nullptr;
      told = u && !(*u)[static_cast<size_t>(k * m + c)];
    }
    if (!told) d[c] = 0;
  }
}

VectorXd ControlPrior::complete(const ControlConstraints& c) const {
  const Eigen::Index n = samples_.cols();
  if (c.rows() == 0 || empty()) return VectorXd::Zero(n);
  const std::vector<int> how = touched_axes(c.A, n / 3);
  if (only_quiet(how)) return c.A.transpose() * c.z;  // the given coordinates, the others at rest
  const MatrixXd Z = given_part(c.A);                 // frames by constraints
  // Past the training range the completion is taken at the range's edge along the same
  // ray from rest and grows from there as the square root of the overshoot: it keeps
  // growing with the drag along what was learnt, but slower than the drag, so a handle
  // pulled far out does not drive the others (a lip corner's depth) out of the face.
  const double s = overshoot(Z, c.z);
  VectorXd d = complete_within(c.A, Z, c.z / s) * std::sqrt(s);
  leave_untold_at_rest(how, d);
  d += c.A.transpose() * (c.z - c.A * d);  // the given coordinates exactly as given
  return d;
}

double ControlPrior::novelty_keep(const VectorXd& d2) const {
  if (!(params_.novelty_poses > 0)) return 1;
  const double h = std::max(params_.bandwidth_mm, kNoveltyWidth * std::sqrt(params_.ridge_mm2));
  const double near = (-d2.array() / (2 * h * h)).exp().sum();
  return near / (near + params_.novelty_poses);
}

double ControlPrior::overshoot(const MatrixXd& Z, const VectorXd& z) const {
  double s = 1;
  for (Eigen::Index j = 0; j < z.size(); ++j) {
    const double edge = z[j] > 0 ? Z.col(j).maxCoeff() : -Z.col(j).minCoeff();
    if (edge > kMinRangeMm) s = std::max(s, std::abs(z[j]) / edge);
  }
  return s;
}

VectorXd ControlPrior::complete_within(const MatrixXd& A, const MatrixXd& Z, const VectorXd& z) const {
  if (params_.family == PriorFamily::Linear) {
    const MatrixXd Cdz = moment_ * A.transpose();
    MatrixXd Czz = A * Cdz;
    Czz.diagonal().array() += params_.ridge_mm2;
    return Cdz * Czz.ldlt().solve(z);
  }
  const VectorXd d2 = query_distances2(Z, z);
  const VectorXd w = kernel_weights(d2, params_.bandwidth_mm);
  const double keep = novelty_keep(d2);
  if (params_.family == PriorFamily::Nearest) return samples_.transpose() * w * keep;
  const double a = params_.local_share;
  const MatrixXd Cdz = (1 - a) * (samples_.transpose() * (w.asDiagonal() * Z)) + a * (moment_ * A.transpose());
  MatrixXd Czz = (1 - a) * (Z.transpose() * (w.asDiagonal() * Z)) + a * (A * moment_ * A.transpose());
  Czz.diagonal().array() += params_.ridge_mm2;
  const MatrixXd B = Czz.ldlt().solve(Cdz.transpose()).transpose();  // 3·controls by constraints
  VectorXd d = B * z;
  if (params_.shrink != PriorShrink::None) d = d.cwiseProduct(kept_share(B, Z, w, A, d));
  return d * keep;
}

ControlConstraints given_constraints(const std::vector<GivenAxes>& given, const VectorXd& d) {
  const int controls = static_cast<int>(d.size() / 3);
  ControlConstraints c;
  c.A.resize(0, d.size());
  for (const GivenAxes& g : given)
    for (int a = 0; a < 3; ++a)
      if (g.axes & (1 << a)) c.add_axis(controls, g.control, a, d[3 * g.control + a]);
  return c;
}

VectorXd only_given(const std::vector<GivenAxes>& given, const VectorXd& d) {
  VectorXd out = VectorXd::Zero(d.size());
  for (const GivenAxes& g : given)
    for (int a = 0; a < 3; ++a)
      if (g.axes & (1 << a)) out[3 * g.control + a] = d[3 * g.control + a];
  return out;
}

std::vector<std::vector<GivenAxes>> prior_probe_sets(int controls, const std::vector<int>& mirror) {
  std::vector<std::vector<GivenAxes>> sets;
  for (int mask : {7, 3}) {  // 3D; x and y
    for (int k = 0; k < controls; ++k) sets.push_back({{k, mask}});
    for (int k = 0; k < controls; ++k)
      if (k < static_cast<int>(mirror.size()) && mirror[k] > k) sets.push_back({{k, mask}, {mirror[k], mask}});
  }
  return sets;
}

namespace {

// A query with a quarter of a training pose near it keeps half its guess.
constexpr double kNoveltyPoses = 0.25;

std::vector<PriorParams> prior_candidates(double noise_mm) {
  const double ridge = std::max(0.01, noise_mm * noise_mm);
  std::vector<PriorParams> out;
  auto add = [&](PriorFamily family, double bandwidth_mm, double local_share, PriorShrink shrink) {
    out.push_back({.family = family,
                   .bandwidth_mm = bandwidth_mm,
                   .local_share = local_share,
                   .ridge_mm2 = ridge,
                   .shrink = shrink,
                   .novelty_poses = kNoveltyPoses,
                   .quiet_3d = {},
                   .quiet_plane = {},
                   .untold_3d = {},
                   .untold_plane = {},
                   .mirror = {},
                   .untold_pair_3d = {},
                   .untold_pair_plane = {}});
  };
  add(PriorFamily::Linear, 0, 1, PriorShrink::None);
  for (double h : {0.4, 0.75, 1.5, 3.0})
    for (double share : {0.0, 0.25})
      for (PriorShrink shrink : {PriorShrink::None, PriorShrink::Spread}) add(PriorFamily::Local, h, share, shrink);
  for (double h : {0.4, 0.75, 1.5}) add(PriorFamily::Nearest, h, 0, PriorShrink::None);
  return out;
}

// Squared error on the face per probe and label (probe-major: q * labels + l), summed over
// the held-out frames, for one candidate: an error e in the controls counts as eᵀ M e
// (M: the metric, empty for the controls' own squared error). rest gets the same sums
// with the free coordinates at rest.
struct ProbeErrors {
  std::vector<double> err, rest;
  // Per probe and coordinate (probe-major: q * 3·controls + c), the same sums for
  // coordinate c's own share of the error (its diagonal entry of the metric).
  std::vector<double> coord_err, coord_rest;
};

double face_error(const MatrixXd& metric, const VectorXd& e) { return metric.size() ? e.dot(metric * e) : e.squaredNorm(); }

// scored (empty: every frame): the held-out frames that count; with it, the per-coordinate sums too.
ProbeErrors probe_errors(const MatrixXd& X, const std::vector<int>& fold, const std::vector<int>& label, int labels, const PriorParams& p,
                         const std::vector<std::vector<GivenAxes>>& probes, const MatrixXd& metric,
                         const std::vector<uint8_t>& scored = {}) {
  const int folds = fold.empty() ? 0 : *std::max_element(fold.begin(), fold.end()) + 1;
  const Eigen::Index nc = scored.empty() ? 0 : X.cols();  // coordinates summed one by one
  const size_t per_coord = probes.size() * static_cast<size_t>(nc);
  ProbeErrors pe{std::vector<double>(probes.size() * labels, 0.0), std::vector<double>(probes.size() * labels, 0.0),
                 std::vector<double>(per_coord, 0.0), std::vector<double>(per_coord, 0.0)};
  VectorXd weight = VectorXd::Ones(nc);
  if (metric.size() && nc) weight = metric.diagonal();
  for (int f = 0; f < folds; ++f) {
    std::vector<Eigen::Index> train, test;
    for (Eigen::Index i = 0; i < X.rows(); ++i) (fold[i] == f ? test : train).push_back(i);
    if (train.size() < 5 || test.empty()) continue;
    const ControlPrior prior(X(train, Eigen::all), p);
    for (size_t t = 0; t < test.size(); t += 2) {
      if (!scored.empty() && !scored[test[t]]) continue;
      const VectorXd x = X.row(test[t]).transpose();
      for (size_t q = 0; q < probes.size(); ++q) {
        const size_t at = q * labels + label[test[t]];
        const VectorXd ec = prior.complete(given_constraints(probes[q], x)) - x, er = only_given(probes[q], x) - x;
        pe.err[at] += face_error(metric, ec);
        pe.rest[at] += face_error(metric, er);
        for (Eigen::Index c = 0; c < nc; ++c) {
          const size_t qc = q * static_cast<size_t>(nc) + static_cast<size_t>(c);
          pe.coord_err[qc] += weight[c] * ec[c] * ec[c];
          pe.coord_rest[qc] += weight[c] * er[c] * er[c];
        }
      }
    }
  }
  return pe;
}

// A candidate's score from its errors: the mean over probes of the error relative to rest,
// and the share of (probe, label) pairs it makes worse than rest.
PriorCandidate score_candidate(const PriorParams& p, const ProbeErrors& pe, size_t probes, int labels) {
  PriorCandidate c{p, 0, 0, 0};
  int counted = 0, pairs = 0;
  double excess = 0;
  for (size_t q = 0; q < probes; ++q) {
    double e = 0, r = 0;
    for (int l = 0; l < labels; ++l) {
      const double el = pe.err[q * labels + l], rl = pe.rest[q * labels + l];
      e += el;
      r += rl;
      if (rl <= 1e-9) continue;
      ++pairs;
      c.worse_share += el > rl;
      excess += std::max(0.0, el / rl - 1);
    }
    if (r > 1e-12) {
      c.relative_error += e / r;
      ++counted;
    }
  }
  c.relative_error = counted ? c.relative_error / counted : 1.0;
  c.worse_share = pairs ? c.worse_share / pairs : 0.0;
  c.score = c.relative_error + (pairs ? excess / pairs : 0.0);  // a label made worse than rest costs as much as it loses
  return c;
}

// The controls that, given alone, tell the others less than kQuietGain of their error in
// the chosen family's cross validation (a single control's probes; pairs tell no more
// here: a pair is quiet when both its controls are).
void mark_quiet(ControlPrior& prior, int controls, const ProbeErrors& pe, const std::vector<std::vector<GivenAxes>>& probes, int labels) {
  std::vector<uint8_t> q3(controls, 0), q2(controls, 0);
  for (size_t q = 0; q < probes.size(); ++q) {
    if (probes[q].size() != 1) continue;
    double e = 0, r = 0;
    for (int l = 0; l < labels; ++l) e += pe.err[q * labels + l], r += pe.rest[q * labels + l];
    const int k = probes[q][0].control;
    (probes[q][0].axes == 7 ? q3 : q2)[k] = r > 1e-12 && e > (1 - kQuietGain) * r;
  }
  prior.set_quiet(std::move(q3), std::move(q2));
}

// Per frame, whether another take shows its expression (a label, not empty): held out with
// its take, only such a frame says whether what the other takes learnt holds in a new take;
// a frame of an expression only its own take shows (a scripted session's take per
// expression family) says only that an unseen expression is unseen, and an unlabelled one
// does not say which it is.
std::vector<uint8_t> shown_elsewhere(const std::vector<std::string>& labels, const std::vector<int>& take) {
  std::map<std::string, std::set<int>> takes_of;
  for (size_t i = 0; i < labels.size(); ++i) takes_of[labels[i]].insert(take[i]);
  std::vector<uint8_t> out(take.size(), 0);
  for (size_t i = 0; i < labels.size(); ++i) out[i] = !labels[i].empty() && takes_of[labels[i]].size() >= 2;
  return out;
}

// What each control given alone, and each mirrored pair given together (probes, as
// prior_probe_sets makes them), does not tell each coordinate of the others, from a cross
// validation with whole takes held out (pe): completing it left kUntoldLoss times the error
// of rest.
void mark_untold(ControlPrior& prior, int controls, const ProbeErrors& pe, const std::vector<std::vector<GivenAxes>>& probes,
                 const std::vector<int>& mirror) {
  const auto n = static_cast<size_t>(controls), m = 3 * n;
  std::vector<uint8_t> u3(n * m, 0), u2(n * m, 0), p3(n * m, 0), p2(n * m, 0);
  for (size_t q = 0; q < probes.size(); ++q) {
    const auto k = static_cast<size_t>(probes[q][0].control);  // a pair's first control
    const bool in_3d = probes[q][0].axes == 7;
    std::vector<uint8_t>& u = probes[q].size() == 1 ? (in_3d ? u3 : u2) : (in_3d ? p3 : p2);
    for (size_t c = 0; c < m; ++c) {
      const double e = pe.coord_err[q * m + c], r = pe.coord_rest[q * m + c];
      u[k * m + c] = r > 1e-12 && e > kUntoldLoss * r;
    }
  }
  prior.set_untold(std::move(u3), std::move(u2));
  prior.set_untold_pairs(mirror, std::move(p3), std::move(p2));
}

}  // namespace

MatrixXd face_metric(const MatrixXd& X, const MatrixXd& Y, double ridge_mm2) {
  if (X.rows() == 0 || Y.cols() % 3 != 0 || Y.rows() != X.rows())
    throw Error("", "prior", "the face metric needs one face motion per control frame");
  MatrixXd S = X.transpose() * X;
  S.diagonal().array() += ridge_mm2 * static_cast<double>(X.rows());
  const MatrixXd J = S.ldlt().solve(X.transpose() * Y);  // 3·controls by 3·vertices: the map's transpose
  const double vertices = static_cast<double>(Y.cols()) / 3;
  return J * J.transpose() / vertices;
}

PriorFit learn_control_prior(const MatrixXd& X, const std::vector<int>& fold, const std::vector<std::string>& labels,
                             const std::vector<int>& mirror, double noise_mm, int threads, const MatrixXd& metric,
                             const std::vector<int>& take, const std::atomic<bool>* cancel) {
  if (static_cast<Eigen::Index>(fold.size()) != X.rows() || (!labels.empty() && static_cast<Eigen::Index>(labels.size()) != X.rows()) ||
      (!take.empty() && static_cast<Eigen::Index>(take.size()) != X.rows()))
    throw Error("", "prior", "one fold, one label and one take per training frame are needed");
  std::vector<int> label(X.rows(), 0);
  std::vector<std::string> names;
  for (size_t i = 0; i < labels.size(); ++i) {
    const auto it = std::find(names.begin(), names.end(), labels[i]);
    label[i] = static_cast<int>(it - names.begin());
    if (it == names.end()) names.push_back(labels[i]);
  }
  const int nl = std::max<int>(1, static_cast<int>(names.size()));
  const auto probes = prior_probe_sets(static_cast<int>(X.cols() / 3), mirror);
  PriorFit fit;
  const std::vector<PriorParams> candidates = prior_candidates(noise_mm);
  fit.tried.resize(candidates.size());
  std::vector<ProbeErrors> errors(candidates.size());
  parallel_for(
      static_cast<int>(candidates.size()), threads,
      [&](int k) {
        errors[k] = probe_errors(X, fold, label, nl, candidates[k], probes, metric);
        fit.tried[k] = score_candidate(candidates[k], errors[k], probes.size(), nl);
      },
      cancel);
  throw_if_cancelled(cancel, "training");
  for (size_t k = 0; k < fit.tried.size(); ++k)
    if (fit.tried[k].score < fit.tried[fit.chosen].score) fit.chosen = k;
  const PriorParams chosen = fit.tried[fit.chosen].params;
  fit.prior = ControlPrior(X, chosen);
  mark_quiet(fit.prior, static_cast<int>(X.cols() / 3), errors[fit.chosen], probes, nl);
  const std::vector<uint8_t> scored = take.empty() ? std::vector<uint8_t>{} : shown_elsewhere(labels, take);
  if (std::find(scored.begin(), scored.end(), 1) != scored.end())
    mark_untold(fit.prior, static_cast<int>(X.cols() / 3), probe_errors(X, take, label, nl, chosen, probes, metric, scored), probes,
                mirror);
  return fit;
}

}  // namespace facerig
