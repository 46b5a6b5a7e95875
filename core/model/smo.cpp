#include "core/model/smo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace facerig {

namespace {

constexpr double kTau = 1e-12;  // stands in for a non-positive curvature

// The dual of ε-SVR with 2l variables: α₁..α_l for y above the tube (s = +1), α_l+1..α_2l
// below it (s = -1). Q(a, b) = s_a s_b K(a mod l, b mod l).
class SvrDual {
 public:
  SvrDual(const Eigen::MatrixXd& K, const Eigen::VectorXd& y, double C, double eps)
      : K_(K), C_(C), eps_(eps), y_(y), l_(static_cast<int>(y.size())), n_(2 * l_), alpha_(n_, 0.0), G_(n_), s_(n_), diag_(K.diagonal()) {
    for (int i = 0; i < l_; ++i) {
      s_[i] = 1;
      s_[i + l_] = -1;
    }
    unshrink_all();  // the gradient of 0.5 αᵀQα + pᵀα at α = 0: p
  }

  // Shrinking (as libsvm does): a variable at a bound whose gradient says it will stay
  // there is set aside, so that selection and the gradient update run over the others
  // only. Once the violation is within 10 tol, or the active ones are optimal, the
  // gradient is made whole again and every variable is back (the stopping test is always
  // on all of them).
  void shrink(double tol) {
    double gmax1 = -std::numeric_limits<double>::infinity(), gmax2 = gmax1;  // I_up's -sG, I_low's sG
    for (int t : active_) {
      if (up(t)) gmax1 = std::max(gmax1, -s_[t] * G_[t]);
      if (low(t)) gmax2 = std::max(gmax2, s_[t] * G_[t]);
    }
    if (!unshrunk_ && gmax1 + gmax2 <= 10 * tol) {
      unshrunk_ = true;
      unshrink_all();
      return;
    }
    std::vector<int> keep;
    keep.reserve(active_.size());
    for (int t : active_) {                                                         // libsvm's be_shrunk
      const bool out = upper(t) ? -G_[t] > (s_[t] > 0 ? gmax1 : gmax2)              // cannot leave C
                                : lower(t) && G_[t] > (s_[t] > 0 ? gmax2 : gmax1);  // cannot leave 0
      if (!out) keep.push_back(t);
    }
    set_active(keep);
  }

  // Every variable active again, with its gradient recomputed from alpha:
  // G_t = eps - s_t y_r + s_t (K beta)_r, r = t mod l.
  void unshrink_all() {
    if (all_active()) return;
    const Eigen::VectorXd Kb = K_ * beta();
    for (int r = 0; r < l_; ++r) {
      G_[r] = eps_ - y_[r] + Kb[r];
      G_[r + l_] = eps_ + y_[r] - Kb[r];
    }
    std::vector<int> all(n_);
    for (int t = 0; t < n_; ++t) all[t] = t;
    set_active(all);
  }
  bool all_active() const { return static_cast<int>(active_.size()) == n_; }

  // Working set: i maximises -s G over I_up; j by the second-order gain over I_low. False
  // when the maximal violation is below tol (or nothing is left to move). Each loop runs
  // over the two halves (s = +1, then s = -1) in index order, so that Q(i, t) = s_i s_t
  // K(i mod l, t mod l) needs no modulo and no sign per element: this is where SMO spends
  // its time.
  bool select(double tol, int& i, int& j) const {
    double gmax = -std::numeric_limits<double>::infinity(), gmax2 = -std::numeric_limits<double>::infinity();
    i = -1;
    j = -1;
    const double* a = alpha_.data();
    const double* G = G_.data();
    for (int t : pos_)  // s = +1: in I_up below C, -s G = -G
      if (a[t] < C_ && -G[t] >= gmax) {
        gmax = -G[t];
        i = t;
      }
    for (int r : neg_)  // s = -1: in I_up above 0, -s G = G
      if (a[r + l_] > 0 && G[r + l_] >= gmax) {
        gmax = G[r + l_];
        i = r + l_;
      }
    if (i < 0) return false;
    double best = std::numeric_limits<double>::infinity();
    const double Qii = Q(i, i);
    const double* ki = K_.col(i % l_).data();  // K(i, t) = K(t, i): down a column, not across a row
    // One candidate t with s_t G_t = sg: its gain -b²/a, a = Q_ii + Q_tt - 2 K(i, t).
    auto consider = [&](int t, int r, double sg) {
      gmax2 = std::max(gmax2, sg);
      const double b = gmax + sg;
      if (b <= 0) return;
      double q = Qii + diag_[r] - 2.0 * ki[r];
      if (q <= 0) q = kTau;
      if (-(b * b) / q <= best) {
        best = -(b * b) / q;
        j = t;
      }
    };
    for (int t : pos_)  // s = +1: in I_low above 0
      if (a[t] > 0) consider(t, t, G[t]);
    for (int r : neg_)  // s = -1: in I_low below C
      if (a[r + l_] < C_) consider(r + l_, r, -G[r + l_]);
    return !(gmax + gmax2 < tol || j < 0);
  }

  // The two-variable update, clipped to the box (as in libsvm's Solver::Solve), and the
  // gradient after it. False when neither variable moved.
  bool update(int i, int j) {
    const double oi = alpha_[i], oj = alpha_[j];
    const double Qii = Q(i, i), Qij = Q(i, j), Qjj = Q(j, j);
    if (s_[i] != s_[j])
      update_opposite(i, j, Qii + Qjj + 2 * Qij);
    else
      update_same(i, j, Qii + Qjj - 2 * Qij);
    const double di = alpha_[i] - oi, dj = alpha_[j] - oj;
    if (di == 0 && dj == 0) return false;
    // G_t += Q(t, i) di + Q(t, j) dj, Q(t, x) = s_t s_x K(t mod l, x mod l): the same
    // change for t and t + l with opposite signs.
    const double* ki = K_.col(i % l_).data();
    const double* kj = K_.col(j % l_).data();
    const double si = s_[i], sj = s_[j];
    double* G = G_.data();
    for (int r : pos_) G[r] += (si * ki[r]) * di + (sj * kj[r]) * dj;
    for (int r : neg_) G[r + l_] -= (si * ki[r]) * di + (sj * kj[r]) * dj;
    return true;
  }

  // rho: the mean of s G over free variables, else the middle of the feasible interval.
  double rho() const {
    double ub = std::numeric_limits<double>::infinity(), lb = -ub, sum = 0;
    int free = 0;
    for (int t = 0; t < n_; ++t) {
      const double yg = s_[t] * G_[t];
      if (upper(t)) {
        if (s_[t] < 0)
          ub = std::min(ub, yg);
        else
          lb = std::max(lb, yg);
      } else if (lower(t)) {
        if (s_[t] > 0)
          ub = std::min(ub, yg);
        else
          lb = std::max(lb, yg);
      } else {
        ++free;
        sum += yg;
      }
    }
    return free > 0 ? sum / free : 0.5 * (ub + lb);
  }

  Eigen::VectorXd beta() const {
    Eigen::VectorXd b(l_);
    for (int i = 0; i < l_; ++i) b[i] = alpha_[i] - alpha_[i + l_];
    return b;
  }

 private:
  double Q(int a, int b) const { return s_[a] * s_[b] * K_(a % l_, b % l_); }
  bool upper(int t) const { return alpha_[t] >= C_; }
  bool lower(int t) const { return alpha_[t] <= 0; }
  bool up(int t) const { return s_[t] > 0 ? !upper(t) : !lower(t); }   // in I_up
  bool low(int t) const { return s_[t] > 0 ? !lower(t) : !upper(t); }  // in I_low
  // The active variables, in index order, and their rows in each half.
  void set_active(std::vector<int> act) {
    active_ = std::move(act);
    pos_.clear();
    neg_.clear();
    for (int t : active_) (t < l_ ? pos_ : neg_).push_back(t < l_ ? t : t - l_);
  }

  // s_i ≠ s_j: α_i - α_j stays fixed.
  void update_opposite(int i, int j, double quad) {
    double* a = alpha_.data();
    if (quad <= 0) quad = kTau;
    const double delta = (-G_[i] - G_[j]) / quad, diff = a[i] - a[j];
    a[i] += delta;
    a[j] += delta;
    if (diff > 0) {
      if (a[j] < 0) {
        a[j] = 0;
        a[i] = diff;
      }
    } else if (a[i] < 0) {
      a[i] = 0;
      a[j] = -diff;
    }
    if (diff > 0) {
      if (a[i] > C_) {
        a[i] = C_;
        a[j] = C_ - diff;
      }
    } else if (a[j] > C_) {
      a[j] = C_;
      a[i] = C_ + diff;
    }
  }

  // s_i = s_j: α_i + α_j stays fixed.
  void update_same(int i, int j, double quad) {
    double* a = alpha_.data();
    if (quad <= 0) quad = kTau;
    const double delta = (G_[i] - G_[j]) / quad, sum = a[i] + a[j];
    a[i] -= delta;
    a[j] += delta;
    if (sum > C_) {
      if (a[i] > C_) {
        a[i] = C_;
        a[j] = sum - C_;
      }
    } else if (a[j] < 0) {
      a[j] = 0;
      a[i] = sum;
    }
    if (sum > C_) {
      if (a[j] > C_) {
        a[j] = C_;
        a[i] = sum - C_;
      }
    } else if (a[i] < 0) {
      a[i] = 0;
      a[j] = sum;
    }
  }

  const Eigen::MatrixXd& K_;
  const double C_, eps_;
  const Eigen::VectorXd y_;
  const int l_, n_;
  std::vector<double> alpha_, G_;
  std::vector<int> active_, pos_, neg_;
  bool unshrunk_ = false;
  std::vector<signed char> s_;
  Eigen::VectorXd diag_;  // K's diagonal: Q(t, t) for both halves
};

}  // namespace

SvrSolution solve_epsilon_svr(const Eigen::MatrixXd& K, const Eigen::VectorXd& y, double C, double eps, double tol, int max_iterations) {
  SvrDual dual(K, y, C, eps);
  const int every = std::min(static_cast<int>(y.size()), 1000);  // iterations between shrinkings
  int it = 0;
  for (int i, j, next = every; it < max_iterations; ++it) {
    if (--next == 0) {
      dual.shrink(tol);
      next = every;
    }
    if (!dual.select(tol, i, j)) {
      if (dual.all_active()) break;
      dual.unshrink_all();  // optimal over the active ones: check every variable
      next = 1;
      if (!dual.select(tol, i, j)) break;
    }
    if (!dual.update(i, j)) break;
  }
  dual.unshrink_all();  // rho reads every gradient
  SvrSolution sol;
  sol.iterations = it;
  sol.converged = it < max_iterations;
  sol.rho = dual.rho();
  sol.beta = dual.beta();
  return sol;
}

}  // namespace facerig
