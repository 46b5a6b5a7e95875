#include "core/model/regressor.h"

#include <svm.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <thread>
#include <vector>

#include "core/error.h"
#include "core/model/smo.h"
#include "core/parallel.h"

namespace facerig {

using Eigen::MatrixXd;
using Eigen::VectorXd;

const char* to_string(Method m) {
  switch (m) {
    case Method::Svr: return "svr";
    case Method::SvrFast: return "svr-fast";
    case Method::Krr: return "krr";
    case Method::Linear: return "linear";
  }
  return "?";
}

Method method_from_string(const std::string& s) {
  if (s == "svr") return Method::Svr;
  if (s == "svr-fast") return Method::SvrFast;
  if (s == "krr") return Method::Krr;
  if (s == "linear") return Method::Linear;
  throw Error("", "--method", "unknown method '" + s + "' (svr, svr-fast, krr or linear)");
}

MatrixXd Regressor::predict_all(const MatrixXd& X) const {
  MatrixXd out;
  VectorXd y;
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    predict(X.row(i).transpose(), y);
    if (i == 0) out.resize(X.rows(), y.size());
    out.row(i) = y.transpose();
  }
  return out;
}

double median_gamma(const MatrixXd& X) {
  std::vector<double> d;
  const Eigen::Index n = X.rows(), step = std::max<Eigen::Index>(1, n / 200);
  for (Eigen::Index i = 0; i < n; i += step)
    for (Eigen::Index j = i + 1; j < n; j += step) d.push_back((X.row(i) - X.row(j)).squaredNorm());
  if (d.empty()) return 1.0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2] > 0 ? 1.0 / d[d.size() / 2] : 1.0;
}

namespace {

// Centred, scaled inputs (one RMS scale for all input coordinates).
struct InputScaler {
  VectorXd mean;
  double scale = 1;
  void fit(const MatrixXd& X) {
    mean = X.colwise().mean().transpose();
    const double rms = std::sqrt((X.rowwise() - mean.transpose()).squaredNorm() / std::max<Eigen::Index>(1, X.size()));
    scale = rms > 1e-12 ? rms : 1.0;
  }
  MatrixXd apply(const MatrixXd& X) const { return (X.rowwise() - mean.transpose()) / scale; }
  VectorXd apply(const VectorXd& x) const { return (x - mean) / scale; }
  void save(ByteWriter& w) const { w.put_matrix(mean); w.put(scale); }
  void load(ByteReader& r) { mean = r.get_matrix().col(0); scale = r.get<double>(); }
};

// PCA of centred outputs: Y ≈ mean + Z Bᵀ, B orthonormal columns (outputs by rank).
struct OutputBasis {
  VectorXd mean;
  MatrixXd B;  // empty = identity (no PCA)
  void fit(const MatrixXd& Y, int rank) {
    mean = Y.colwise().mean().transpose();
    if (rank < 0) { B.resize(0, 0); return; }
    const MatrixXd Yc = Y.rowwise() - mean.transpose();
    // Through the frames' Gram matrix: cheap when frames << outputs.
    const MatrixXd G = Yc * Yc.transpose();
    Eigen::SelfAdjointEigenSolver<MatrixXd> es(G);
    const VectorXd ev = es.eigenvalues().reverse().cwiseMax(0);
    const MatrixXd U = es.eigenvectors().rowwise().reverse();
    int r = rank;
    if (r == 0) {
      const double total = ev.sum();
      double acc = 0;
      r = 0;
      while (r < ev.size() && (total <= 0 || acc < 0.9999 * total)) acc += ev[r++];
      r = std::clamp(r, 1, 64);  // beyond this the components are registration noise
    }
    r = std::min<int>(r, static_cast<int>(ev.size()));
    B.resize(Y.cols(), r);
    for (int k = 0; k < r; ++k) {
      const double sv = std::sqrt(ev[k]);
      B.col(k) = sv > 1e-12 ? VectorXd(Yc.transpose() * U.col(k) / sv) : VectorXd::Zero(Y.cols());
    }
  }
  MatrixXd coefficients(const MatrixXd& Y) const {
    const MatrixXd Yc = Y.rowwise() - mean.transpose();
    return B.size() ? MatrixXd(Yc * B) : Yc;
  }
  void expand(const VectorXd& z, VectorXd& y) const {
    if (B.size()) y.noalias() = B * z;
    else y = z;
    y += mean;
  }
  void save(ByteWriter& w) const { w.put_matrix(mean); w.put_matrix(B); }
  void load(ByteReader& r) { mean = r.get_matrix().col(0); B = r.get_matrix(); }
};

// Each SVR problem is standardised by its own standard deviation (1 for constant ones).
double problem_scale(const VectorXd& z) {
  const double sd = std::sqrt((z.array() - z.mean()).square().mean());
  return sd > 1e-9 ? sd : 1.0;
}

MatrixXd rbf_kernel(const MatrixXd& A, const MatrixXd& B, double gamma) {
  const VectorXd a2 = A.rowwise().squaredNorm(), b2 = B.rowwise().squaredNorm();
  MatrixXd D = (-2.0 * A * B.transpose()).colwise() + a2;
  D.rowwise() += b2.transpose();
  return (-gamma * D.cwiseMax(0.0)).array().exp();
}

void rbf_vector(const MatrixXd& Xt, const VectorXd& x, double gamma, VectorXd& k) {
  k = (-gamma * (Xt.rowwise() - x.transpose()).rowwise().squaredNorm()).array().exp();
}

// ===== linear

class Linear : public Regressor {
public:
  Linear() : Regressor(Method::Linear) {}
  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    in_.fit(X);
    const MatrixXd Xs = in_.apply(X);
    mean_ = Y.colwise().mean().transpose();
    const MatrixXd A = Xs.transpose() * Xs + hyper.lambda * X.rows() * MatrixXd::Identity(X.cols(), X.cols());
    W_ = A.ldlt().solve(Xs.transpose() * (Y.rowwise() - mean_.transpose()));
  }
  void predict(const VectorXd& x, VectorXd& y) const override { y = mean_ + W_.transpose() * in_.apply(x); }
  void save(ByteWriter& w) const override { in_.save(w); w.put_matrix(mean_); w.put_matrix(W_); }
  void load(ByteReader& r) override { in_.load(r); mean_ = r.get_matrix().col(0); W_ = r.get_matrix(); }

private:
  InputScaler in_;
  VectorXd mean_;
  MatrixXd W_;
};

// ===== kernel methods sharing inputs, kernel and output basis

class KernelModel : public Regressor {
public:
  using Regressor::Regressor;
  void predict(const VectorXd& x, VectorXd& y) const override {
    VectorXd k;
    rbf_vector(Xt_, in_.apply(x), gamma_, k);
    const VectorXd z = (A_.transpose() * k + offset_).cwiseProduct(zscale_);
    out_.expand(z, y);
  }
  void save(ByteWriter& w) const override {
    in_.save(w);
    out_.save(w);
    w.put(gamma_);
    w.put_matrix(Xt_);
    w.put_matrix(A_);
    w.put_matrix(offset_);
    w.put_matrix(zscale_);
  }
  void load(ByteReader& r) override {
    in_.load(r);
    out_.load(r);
    gamma_ = r.get<double>();
    Xt_ = r.get_matrix();
    A_ = r.get_matrix();
    offset_ = r.get_matrix().col(0);
    zscale_ = r.get_matrix().col(0);
    if (A_.rows() != Xt_.rows() || offset_.size() != A_.cols() || zscale_.size() != A_.cols())
      throw Error("", "model", "inconsistent kernel model sizes");
  }

protected:
  // Shared by fit(): scaled inputs, γ, output coefficients Z.
  MatrixXd prepare(const MatrixXd& X, const MatrixXd& Y, int rank) {
    in_.fit(X);
    Xt_ = in_.apply(X);
    gamma_ = hyper.gamma > 0 ? hyper.gamma : median_gamma(Xt_);
    out_.fit(Y, rank);
    return out_.coefficients(Y);
  }
  InputScaler in_;
  OutputBasis out_;
  double gamma_ = 1;
  MatrixXd Xt_;      // training inputs, scaled (frames by inputs)
  MatrixXd A_;       // frames by problems: the dual coefficients
  VectorXd offset_;  // per problem: -rho (svr) or 0 (krr)
  VectorXd zscale_;  // per problem: the standardisation scale
};

class Krr : public KernelModel {
public:
  Krr() : KernelModel(Method::Krr) {}
  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    const MatrixXd Z = prepare(X, Y, hyper.pca_rank);
    MatrixXd K = rbf_kernel(Xt_, Xt_, gamma_);
    K.diagonal().array() += hyper.lambda * X.rows();
    A_ = K.ldlt().solve(Z);
    offset_ = VectorXd::Zero(Z.cols());
    zscale_ = VectorXd::Ones(Z.cols());
  }
};

class SvrFast : public KernelModel {
public:
  SvrFast() : KernelModel(Method::SvrFast) {}
  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    const MatrixXd Z = prepare(X, Y, hyper.pca_rank);
    const MatrixXd K = rbf_kernel(Xt_, Xt_, gamma_);  // once, for every problem
    const int m = static_cast<int>(Z.cols());
    A_.resize(Z.rows(), m);
    offset_.resize(m);
    zscale_.resize(m);
    parallel_for(m, threads, [&](int k) {
      const VectorXd z = Z.col(k);
      const double s = problem_scale(z);
      const SvrSolution sol = solve_epsilon_svr(K, z / s, hyper.C, hyper.epsilon);
      A_.col(k) = sol.beta;
      offset_[k] = -sol.rho;
      zscale_[k] = s;
    });
  }
};

// ===== libsvm, one model per output coordinate

class SvrLibsvm : public KernelModel {
public:
  SvrLibsvm() : KernelModel(Method::Svr) {}
  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    svm_set_print_string_function([](const char*) {});
    const MatrixXd Z = prepare(X, Y, -1);  // every coordinate its own problem
    const int l = static_cast<int>(Xt_.rows()), d = static_cast<int>(Xt_.cols()), m = static_cast<int>(Z.cols());
    std::vector<svm_node> nodes(static_cast<size_t>(l) * (d + 1));
    std::vector<svm_node*> rows(l);
    for (int i = 0; i < l; ++i) {
      for (int c = 0; c < d; ++c) nodes[i * (d + 1) + c] = {c + 1, Xt_(i, c)};
      nodes[i * (d + 1) + d] = {-1, 0};
      rows[i] = &nodes[i * (d + 1)];
    }
    A_ = MatrixXd::Zero(l, m);
    offset_.resize(m);
    zscale_.resize(m);
    parallel_for(m, threads, [&](int k) {
      const VectorXd z = Z.col(k);
      const double s = problem_scale(z);
      std::vector<double> yy(l);
      for (int i = 0; i < l; ++i) yy[i] = z[i] / s;
      svm_problem prob{l, yy.data(), rows.data()};
      svm_parameter par{};
      par.svm_type = EPSILON_SVR;
      par.kernel_type = RBF;
      par.gamma = gamma_;
      par.C = hyper.C;
      par.p = hyper.epsilon;
      par.eps = 1e-3;
      par.cache_size = 50;
      par.shrinking = 1;
      svm_model* model = svm_train(&prob, &par);
      for (int t = 0; t < model->l; ++t) A_(model->sv_indices[t] - 1, k) = model->sv_coef[0][t];
      offset_[k] = -model->rho[0];
      zscale_[k] = s;
      svm_free_and_destroy_model(&model);
    });
  }
};

}  // namespace

std::unique_ptr<Regressor> make_regressor(Method m, const Hyper& h) {
  std::unique_ptr<Regressor> r;
  switch (m) {
    case Method::Svr: r = std::make_unique<SvrLibsvm>(); break;
    case Method::SvrFast: r = std::make_unique<SvrFast>(); break;
    case Method::Krr: r = std::make_unique<Krr>(); break;
    case Method::Linear: r = std::make_unique<Linear>(); break;
  }
  r->hyper = h;
  return r;
}

CvResult choose_hyperparameters(Method m, const MatrixXd& X, const MatrixXd& Y, const std::vector<int>& fold, const Hyper& start,
                                int threads) {
  const int nf = fold.empty() ? 0 : *std::max_element(fold.begin(), fold.end()) + 1;
  InputScaler sc;
  sc.fit(X);
  const double g0 = median_gamma(sc.apply(X));
  std::vector<Hyper> grid;
  if (m == Method::Linear) {
    for (double l : {1e-4, 1e-3, 1e-2, 1e-1}) { Hyper h = start; h.lambda = l; grid.push_back(h); }
  } else if (m == Method::Krr) {
    for (double g : {0.25, 0.5, 1.0, 2.0})
      for (double l : {1e-5, 1e-4, 1e-3, 1e-2}) { Hyper h = start; h.gamma = g * g0; h.lambda = l; grid.push_back(h); }
  } else {
    // svr and svr-fast share the model family: the grid is searched with svr-fast.
    for (double g : {0.25, 0.5, 1.0, 2.0})
      for (double c : {1.0, 3.0, 10.0, 30.0}) { Hyper h = start; h.gamma = g * g0; h.C = c; grid.push_back(h); }
  }
  CvResult best;
  best.rms = std::numeric_limits<double>::infinity();
  if (nf < 2) { best.best = grid[grid.size() / 2]; best.rms = std::nan(""); return best; }
  const Method cv_method = m == Method::Svr ? Method::SvrFast : m;
  for (const Hyper& h : grid) {
    double sq = 0;
    long cnt = 0;
    for (int f = 0; f < nf; ++f) {
      std::vector<int> tr, te;
      for (size_t i = 0; i < fold.size(); ++i) (fold[i] == f ? te : tr).push_back(static_cast<int>(i));
      if (tr.size() < 3 || te.empty()) continue;
      MatrixXd Xtr(tr.size(), X.cols()), Ytr(tr.size(), Y.cols()), Xte(te.size(), X.cols()), Yte(te.size(), Y.cols());
      for (size_t i = 0; i < tr.size(); ++i) { Xtr.row(i) = X.row(tr[i]); Ytr.row(i) = Y.row(tr[i]); }
      for (size_t i = 0; i < te.size(); ++i) { Xte.row(i) = X.row(te[i]); Yte.row(i) = Y.row(te[i]); }
      auto r = make_regressor(cv_method, h);
      r->threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      r->fit(Xtr, Ytr);
      sq += (r->predict_all(Xte) - Yte).squaredNorm();
      cnt += Yte.size();
    }
    const double rms = std::sqrt(sq / std::max<long>(1, cnt));
    if (rms < best.rms) { best.rms = rms; best.best = h; }
  }
  return best;
}

}  // namespace facerig
