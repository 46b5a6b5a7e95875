#include "core/model/smo.h"

#include <cmath>
#include <limits>
#include <vector>

namespace facerig {

SvrSolution solve_epsilon_svr(const Eigen::MatrixXd& K, const Eigen::VectorXd& y, double C, double eps, double tol, int max_iterations) {
  const int l = static_cast<int>(y.size()), n = 2 * l;
  std::vector<double> alpha(n, 0.0), G(n), p(n);
  std::vector<signed char> s(n);
  for (int i = 0; i < l; ++i) {
    s[i] = 1;
    s[i + l] = -1;
    p[i] = eps - y[i];
    p[i + l] = eps + y[i];
  }
  G = p;  // gradient of 0.5 αᵀQα + pᵀα at α = 0
  auto Q = [&](int a, int b) { return s[a] * s[b] * K(a % l, b % l); };
  auto upper = [&](int t) { return alpha[t] >= C; };
  auto lower = [&](int t) { return alpha[t] <= 0; };
  auto in_up = [&](int t) { return s[t] > 0 ? !upper(t) : !lower(t); };
  auto in_low = [&](int t) { return s[t] > 0 ? !lower(t) : !upper(t); };
  constexpr double kTau = 1e-12;
  SvrSolution sol;
  int it = 0;
  for (; it < max_iterations; ++it) {
    // Working set: i maximises -s G over I_up; j by the second-order gain over I_low.
    double gmax = -std::numeric_limits<double>::infinity(), gmax2 = -std::numeric_limits<double>::infinity();
    int i = -1, j = -1;
    for (int t = 0; t < n; ++t)
      if (in_up(t) && -s[t] * G[t] >= gmax) {
        gmax = -s[t] * G[t];
        i = t;
      }
    if (i < 0) break;
    double best = std::numeric_limits<double>::infinity();
    const double Qii = Q(i, i);
    for (int t = 0; t < n; ++t) {
      if (!in_low(t)) continue;
      gmax2 = std::max(gmax2, s[t] * G[t]);
      const double b = gmax + s[t] * G[t];
      if (b <= 0) continue;
      double a = Qii + Q(t, t) - 2.0 * s[i] * s[t] * Q(i, t);
      if (a <= 0) a = kTau;
      if (-(b * b) / a <= best) {
        best = -(b * b) / a;
        j = t;
      }
    }
    if (gmax + gmax2 < tol || j < 0) break;
    // Two-variable update, clipped to the box (as in libsvm's Solver::Solve).
    const double oi = alpha[i], oj = alpha[j];
    const double Qij = Q(i, j), Qjj = Q(j, j);
    if (s[i] != s[j]) {
      double quad = Qii + Qjj + 2 * Qij;
      if (quad <= 0) quad = kTau;
      const double delta = (-G[i] - G[j]) / quad, diff = alpha[i] - alpha[j];
      alpha[i] += delta;
      alpha[j] += delta;
      if (diff > 0) {
        if (alpha[j] < 0) {
          alpha[j] = 0;
          alpha[i] = diff;
        }
      } else if (alpha[i] < 0) {
        alpha[i] = 0;
        alpha[j] = -diff;
      }
      if (diff > 0) {
        if (alpha[i] > C) {
          alpha[i] = C;
          alpha[j] = C - diff;
        }
      } else if (alpha[j] > C) {
        alpha[j] = C;
        alpha[i] = C + diff;
      }
    } else {
      double quad = Qii + Qjj - 2 * Qij;
      if (quad <= 0) quad = kTau;
      const double delta = (G[i] - G[j]) / quad, sum = alpha[i] + alpha[j];
      alpha[i] -= delta;
      alpha[j] += delta;
      if (sum > C) {
        if (alpha[i] > C) {
          alpha[i] = C;
          alpha[j] = sum - C;
        }
      } else if (alpha[j] < 0) {
        alpha[j] = 0;
        alpha[i] = sum;
      }
      if (sum > C) {
        if (alpha[j] > C) {
          alpha[j] = C;
          alpha[i] = sum - C;
        }
      } else if (alpha[i] < 0) {
        alpha[i] = 0;
        alpha[j] = sum;
      }
    }
    const double di = alpha[i] - oi, dj = alpha[j] - oj;
    if (di == 0 && dj == 0) break;
    for (int t = 0; t < n; ++t) G[t] += Q(t, i) * di + Q(t, j) * dj;
  }
  sol.iterations = it;
  sol.converged = it < max_iterations;
  // rho: the mean of s G over free variables, else the middle of the feasible interval.
  double ub = std::numeric_limits<double>::infinity(), lb = -ub, sum = 0;
  int free = 0;
  for (int t = 0; t < n; ++t) {
    const double yg = s[t] * G[t];
    if (upper(t)) {
      if (s[t] < 0)
        ub = std::min(ub, yg);
      else
        lb = std::max(lb, yg);
    } else if (lower(t)) {
      if (s[t] > 0)
        ub = std::min(ub, yg);
      else
        lb = std::max(lb, yg);
    } else {
      ++free;
      sum += yg;
    }
  }
  sol.rho = free > 0 ? sum / free : 0.5 * (ub + lb);
  sol.beta.resize(l);
  for (int i = 0; i < l; ++i) sol.beta[i] = alpha[i] - alpha[i + l];
  return sol;
}

}  // namespace facerig
