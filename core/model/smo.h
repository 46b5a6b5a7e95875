// ε-SVR dual solved by SMO over a precomputed kernel matrix (the formulation libsvm uses:
// 2l variables, second-order working-set selection, shrinking), so that many output problems share
// one kernel matrix.
#pragma once
#include <Eigen/Core>

namespace facerig {

struct SvrSolution {
  Eigen::VectorXd beta;  // α - α*, one per training sample; f(x) = Σ β_i K(x_i, x) - rho
  double rho = 0;
  int iterations = 0;
  bool converged = true;  // false: stopped at max_iterations before the KKT tolerance
};

// K: l by l kernel matrix; y: l targets. Stops when the maximal KKT violation < tol.
SvrSolution solve_epsilon_svr(const Eigen::MatrixXd& K, const Eigen::VectorXd& y, double C, double epsilon, double tol = 1e-3,
                              int max_iterations = 200000);

}  // namespace facerig
