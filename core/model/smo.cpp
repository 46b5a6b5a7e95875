#include "core/model/smo.h"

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
      : K_(K), C_(C), l_(static_cast<int>(y.size())), n_(2 * l_), alpha_(n_, 0.0), G_(n_), s_(n_), diag_(K.diagonal()) {
    for (int i = 0; i < l_; ++i) {
      s_[i] = 1;
      s_[i + l_] = -1;
      G_[i] = eps - y[i];  // the gradient of 0.5 αᵀQα + pᵀα at α = 0 is p
      G_[i + l_] = eps + y[i];
    }
  }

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
    for (int t = 0; t < l_; ++t)  // s = +1: in I_up below C, -s G = -G
      if (a[t] < C_ && -G[t] >= gmax) {
        gmax = -G[t];
        i = t;
      }
    for (int t = l_; t < n_; ++t)  // s = -1: in I_up above 0, -s G = G
      if (a[t] > 0 && G[t] >= gmax) {
        gmax = G[t];
        i = t;
      }
    if (i < 0) return false;
    double best = std::numeric_limits<double>::infinity();
    const double Qii = Q(i, i);
    const int ri = i % l_;
    // One candidate t with s_t G_t = sg: its gain -b²/a, a = Q_ii + Q_tt - 2 K(i, t).
    auto consider = [&](int t, int r, double sg) {
      gmax2 = std::max(gmax2, sg);
      const double b = gmax + sg;
      if (b <= 0) return;
      double q = Qii + diag_[r] - 2.0 * K_(ri, r);
      if (q <= 0) q = kTau;
      if (-(b * b) / q <= best) {
        best = -(b * b) / q;
        j = t;
      }
    };
    for (int t = 0; t < l_; ++t)  // s = +1: in I_low above 0
      if (a[t] > 0) consider(t, t, G[t]);
    for (int t = l_; t < n_; ++t)  // s = -1: in I_low below C
      if (a[t] < C_) consider(t, t - l_, -G[t]);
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
    for (int t = 0; t < l_; ++t) {
      const double g = (si * ki[t]) * di + (sj * kj[t]) * dj;
      G[t] += g;
      G[t + l_] -= g;
    }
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
  const double C_;
  const int l_, n_;
  std::vector<double> alpha_, G_;
  std::vector<signed char> s_;
  Eigen::VectorXd diag_;  // K's diagonal: Q(t, t) for both halves
};

}  // namespace

SvrSolution solve_epsilon_svr(const Eigen::MatrixXd& K, const Eigen::VectorXd& y, double C, double eps, double tol, int max_iterations) {
  SvrDual dual(K, y, C, eps);
  int it = 0;
  for (int i, j; it < max_iterations; ++it)
    if (!dual.select(tol, i, j) || !dual.update(i, j)) break;
  SvrSolution sol;
  sol.iterations = it;
  sol.converged = it < max_iterations;
  sol.rho = dual.rho();
  sol.beta = dual.beta();
  return sol;
}

}  // namespace facerig
