// Regressors from control-point displacements to vertex displacements (paper eq. 3-4),
// behind one interface.
//   svr       ε-SVR with an RBF kernel per output coordinate, 3N independent problems,
//             trained with libsvm (the paper's model; the reference).
//   svr-fast  the same ε-SVR per output, but every problem shares one precomputed kernel
//             matrix and one kernel vector per evaluation, solved by facerig's own SMO, on
//             the PCA coefficients of the outputs instead of on each coordinate (rank r
//             keeps 99.99 % of the training variance, at most 64, unless given); threads
//             over problems.
//   krr       kernel ridge regression, closed form, all outputs at once (on the same PCA).
//   linear    ridge regression.
// The kernel methods fit a linear trend first (ridge regression of the outputs on the
// inputs) and the kernel model on what the trend leaves.
// Inputs are centred and divided by one RMS scale; outputs are centred, and each SVR
// problem is standardised by its own standard deviation (C and ε are in those units).
#pragma once
#include <Eigen/Core>
#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "core/io/binary.h"

namespace facerig {

enum class Method { Svr, SvrFast, Krr, Linear };
const char* to_string(Method m);
Method method_from_string(const std::string& s);  // throws Error for unknown names

struct Hyper {
  double C = 3.0;            // SVR box constraint (standardised outputs)
  double epsilon = 0.05;     // SVR insensitive tube (standardised outputs)
  double gamma = 0.0;        // RBF width on scaled inputs; 0 = the median heuristic
  double lambda = 1e-3;      // ridge (krr, linear), relative to the number of frames
  int pca_rank = 0;          // svr-fast, krr: 0 = 99.99 % of the variance (at most 64); -1 = no PCA
  bool linear_trend = true;  // kernel methods: a ridge-regression trend under the kernel model, so
                             // that combinations of motions add up and, far from the training
                             // inputs, the motion continues instead of falling back to the mean
};

// A trained model written as y(x) = constant + basis · w(x), for programs outside facerig
// (the rig export, docs/rig-format.md): w(x) needs only the small data below. With
// xs = (x - in_mean) / in_scale:
//   kind "rbf":    w = (Aᵀ k + offset) ∘ zscale + trendᵀ xs, k_i = exp(-gamma |support_i - xs|²)
//   kind "linear": w = xs
struct OutputTerms {
  std::string kind;
  Eigen::VectorXd constant;  // outputs
  Eigen::MatrixXd basis;     // outputs by weights
  Eigen::VectorXd in_mean;
  double in_scale = 1;
  double gamma = 0;
  Eigen::MatrixXd support, A, trend;  // rbf: frames by inputs, frames by weights, inputs by weights (or empty)
  Eigen::VectorXd offset, zscale;     // rbf: per weight
};
// w(x) exactly as the formulas above say (the reference for other programs).
Eigen::VectorXd output_weights(const OutputTerms& t, const Eigen::VectorXd& x);

class Regressor {
 public:
  // The model as OutputTerms; throws Error for one without a small output basis (svr per
  // coordinate, or no PCA).
  virtual OutputTerms output_terms() const;
  virtual ~Regressor() = default;
  // X: frames by inputs; Y: frames by outputs.
  virtual void fit(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y) = 0;
  // One evaluation: y (outputs) from x (inputs). Safe to call from several threads.
  virtual void predict(const Eigen::VectorXd& x, Eigen::VectorXd& y) const = 0;
  Eigen::MatrixXd predict_all(const Eigen::MatrixXd& X) const;
  virtual void save(ByteWriter& w) const = 0;
  // version: the model file's format version (older files lack later parts).
  virtual void load(ByteReader& r, int version) = 0;
  Method method() const { return method_; }
  Hyper hyper;
  int threads = 1;  // for training
  // Training (fit, and the cross validation's solves) stops with Error "cancelled" once
  // *cancel is set; null: runs to the end.
  const std::atomic<bool>* cancel = nullptr;
  // After fit(): how many SVR problems were solved and how many stopped at the solver's
  // iteration cap before reaching its tolerance (0 for closed-form methods).
  int problems = 0, unconverged = 0;

 protected:
  explicit Regressor(Method m) : method_(m) {}
  Method method_;
};

std::unique_ptr<Regressor> make_regressor(Method m, const Hyper& h = {});

// Hyperparameters by cross validation over folds (fold[i]: the fold of frame i), on a
// small grid around the median-heuristic γ (svr: γ, C and ε). Returns the best and its
// CV RMS error.
struct CvResult {
  Hyper best;
  double rms = 0;
};
CvResult choose_hyperparameters(Method m, const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y, const std::vector<int>& fold,
                                const Hyper& start = {}, int threads = 0,  // threads: 0 = all cores
                                const std::atomic<bool>* cancel = nullptr);

// Each frame predicted by a model (method m, hyperparameters h) trained on the other folds.
Eigen::MatrixXd out_of_fold_predictions(Method m, const Hyper& h, const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y,
                                        const std::vector<int>& fold, int threads = 0, const std::atomic<bool>* cancel = nullptr);

// The median heuristic: 1 / median squared distance between the rows of X.
double median_gamma(const Eigen::MatrixXd& X);

// Outputs as a few coefficients: Y ≈ mean + Z Bᵀ with orthonormal columns B (outputs by
// rank), Z = (Y - mean) B. rank 0: enough components for 99.99 % of the variance (1 to
// 64); rank < 0: none (B empty, the outputs themselves).
struct PrincipalOutputs {
  Eigen::VectorXd mean;
  Eigen::MatrixXd B;
};
PrincipalOutputs principal_outputs(const Eigen::MatrixXd& Y, int rank);

}  // namespace facerig
