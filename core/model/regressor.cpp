#include "core/model/regressor.h"

#include <svm.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <cstring>
#include <cmath>
#include <functional>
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
    case Method::Svr:
      return "svr";
    case Method::SvrFast:
      return "svr-fast";
    case Method::Krr:
      return "krr";
    case Method::Linear:
      return "linear";
  }
  return "?";
}

Method method_from_string(const std::string& s) {
  if (s == "svr") return Method::Svr;
  if (s == "svr-fast") return Method::SvrFast;
  if (s == "krr") return Method::Krr;
  if (s == "linear") return Method::Linear;
  throw Error("", "method", "unknown method '" + s + "' (svr, svr-fast, krr or linear)");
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
  const MatrixXd T = X.transpose();  // a frame a column: contiguous
  d.reserve(static_cast<size_t>((n / step + 1) * (n / step + 1) / 2));
  for (Eigen::Index i = 0; i < n; i += step)
    for (Eigen::Index j = i + 1; j < n; j += step) d.push_back((T.col(i) - T.col(j)).squaredNorm());
  if (d.empty()) return 1.0;
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  return d[d.size() / 2] > 0 ? 1.0 / d[d.size() / 2] : 1.0;
}

PrincipalOutputs principal_outputs(const MatrixXd& Y, int rank) {
  PrincipalOutputs p;
  p.mean = Y.colwise().mean().transpose();
  if (rank < 0) return p;
  const MatrixXd Yc = Y.rowwise() - p.mean.transpose();
  // Through the frames' Gram matrix: cheap when frames << outputs.
  const MatrixXd G = Yc * Yc.transpose();
  Eigen::SelfAdjointEigenSolver<MatrixXd> es(G);
  const VectorXd ev = es.eigenvalues().reverse().cwiseMax(0);
  const MatrixXd U = es.eigenvectors().rowwise().reverse();
  int r = rank;
  if (r == 0) {
    const double total = ev.sum();
    double acc = 0;
    while (r < ev.size() && (total <= 0 || acc < 0.9999 * total)) acc += ev[r++];
    r = std::clamp(r, 1, 64);  // beyond this the components are registration noise
  }
  r = std::min<int>(r, static_cast<int>(ev.size()));
  p.B.resize(Y.cols(), r);
  for (int k = 0; k < r; ++k) {
    const double sv = std::sqrt(ev[k]);
    p.B.col(k) = sv > 1e-12 ? VectorXd(Yc.transpose() * U.col(k) / sv) : VectorXd::Zero(Y.cols());
  }
  return p;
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
  void save(ByteWriter& w) const {
    w.put_matrix(mean);
    w.put(scale);
  }
  void load(ByteReader& r) {
    mean = r.get_matrix().col(0);
    scale = r.get<double>();
  }
};

// PCA of centred outputs: Y ≈ mean + Z Bᵀ, B orthonormal columns (outputs by rank).
struct OutputBasis {
  VectorXd mean;
  MatrixXd B;  // empty = identity (no PCA)
  void fit(const MatrixXd& Y, int rank) {
    PrincipalOutputs p = principal_outputs(Y, rank);
    mean = std::move(p.mean);
    B = std::move(p.B);
  }
  MatrixXd coefficients(const MatrixXd& Y) const {
    const MatrixXd Yc = Y.rowwise() - mean.transpose();
    return B.size() ? MatrixXd(Yc * B) : Yc;
  }
  void expand(const VectorXd& z, VectorXd& y) const {
    if (B.size())
      y.noalias() = B * z;
    else
      y = z;
    y += mean;
  }
  void save(ByteWriter& w) const {
    w.put_matrix(mean);
    w.put_matrix(B);
  }
  void load(ByteReader& r) {
    mean = r.get_matrix().col(0);
    B = r.get_matrix();
  }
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
  OutputTerms output_terms() const override {
    OutputTerms t;
    t.kind = "linear";
    t.constant = mean_;
    t.basis = W_.transpose();
    t.in_mean = in_.mean;
    t.in_scale = in_.scale;
    return t;
  }
  void save(ByteWriter& w) const override {
    in_.save(w);
    w.put_matrix(mean_);
    w.put_matrix(W_);
  }
  void load(ByteReader& r, int) override {
    in_.load(r);
    mean_ = r.get_matrix().col(0);
    W_ = r.get_matrix();
  }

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
    const VectorXd xs = in_.apply(x);
    VectorXd k;
    rbf_vector(Xt_, xs, gamma_, k);
    VectorXd z = (A_.transpose() * k + offset_).cwiseProduct(zscale_);
    if (trend_.size()) z.noalias() += trend_.transpose() * xs;
    out_.expand(z, y);
  }
  OutputTerms output_terms() const override {
    if (!out_.B.size()) return Regressor::output_terms();
    OutputTerms t;
    t.kind = "rbf";
    t.constant = out_.mean;
    t.basis = out_.B;
    t.in_mean = in_.mean;
    t.in_scale = in_.scale;
    t.gamma = gamma_;
    t.support = Xt_;
    t.A = A_;
    t.offset = offset_;
    t.zscale = zscale_;
    t.trend = trend_;
    return t;
  }
  void save(ByteWriter& w) const override {
    in_.save(w);
    out_.save(w);
    w.put(gamma_);
    w.put_matrix(Xt_);
    w.put_matrix(A_);
    w.put_matrix(offset_);
    w.put_matrix(zscale_);
    w.put_matrix(trend_);
  }
  void load(ByteReader& r, int version) override {
    in_.load(r);
    out_.load(r);
    gamma_ = r.get<double>();
    Xt_ = r.get_matrix();
    A_ = r.get_matrix();
    offset_ = r.get_matrix().col(0);
    zscale_ = r.get_matrix().col(0);
    if (version >= 2) trend_ = r.get_matrix();
    if (trend_.size() && (trend_.rows() != Xt_.cols() || trend_.cols() != A_.cols()))
      throw Error("", "model", "inconsistent linear trend size");
    if (A_.rows() != Xt_.rows() || offset_.size() != A_.cols() || zscale_.size() != A_.cols())
      throw Error("", "model", "inconsistent kernel model sizes");
  }

  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    const MatrixXd Z = prepare(X, Y, hyper.pca_rank);
    solve(rbf_kernel(Xt_, Xt_, gamma_), Z, hyper);
  }

  // Cross validation of one fold over grids that share the fold's scaling, output basis
  // and trend (computed once, by prepare_fold) and each γ's kernel matrices: the squared
  // error of the test outputs for every grid entry. (The part of the test outputs outside
  // the training basis is the same for every entry and included.)
  void prepare_fold(const MatrixXd& Xtr, const MatrixXd& Ytr, const MatrixXd& Xte, const MatrixXd& Yte, const Hyper& h) {
    hyper = h;
    cv_.Z = prepare(Xtr, Ytr, hyper.pca_rank);
    cv_.Xs = in_.apply(Xte);
    cv_.Zte = out_.coefficients(Yte);
    cv_.outside = 0;
    if (out_.B.size()) cv_.outside = ((Yte.rowwise() - out_.mean.transpose()) - cv_.Zte * out_.B.transpose()).squaredNorm();
    cv_.base = MatrixXd::Zero(Xte.rows(), cv_.Z.cols());
    if (trend_.size()) cv_.base = cv_.Xs * trend_;
  }
  std::vector<double> fold_errors(const std::vector<Hyper>& grid) {
    std::vector<double> err(grid.size(), 0.0);
    std::vector<uint8_t> done(grid.size(), 0);
    for (size_t g = 0; g < grid.size(); ++g) {
      if (done[g]) continue;
      const double gamma = grid[g].gamma > 0 ? grid[g].gamma : median_gamma(Xt_);
      const MatrixXd K = rbf_kernel(Xt_, Xt_, gamma), Kte = rbf_kernel(cv_.Xs, Xt_, gamma);
      for (size_t h = g; h < grid.size(); ++h) {
        if (done[h] || grid[h].gamma != grid[g].gamma) continue;
        solve(K, cv_.Z, grid[h]);
        MatrixXd P = (Kte * A_).rowwise() + offset_.transpose();
        P = P * zscale_.asDiagonal();
        err[h] = (P + cv_.base - cv_.Zte).squaredNorm() + cv_.outside;
        done[h] = 1;
      }
    }
    return err;
  }

 protected:
  // From the kernel matrix K and the targets Z (frames by problems): A_, offset_, zscale_.
  virtual void solve(const MatrixXd& K, const MatrixXd& Z, const Hyper& h) = 0;
  // Shared by fit(): scaled inputs, γ, output coefficients Z, the linear trend; returns
  // what the kernel model has to fit (Z less the trend).
  MatrixXd prepare(const MatrixXd& X, const MatrixXd& Y, int rank) {
    in_.fit(X);
    Xt_ = in_.apply(X);
    gamma_ = hyper.gamma > 0 ? hyper.gamma : median_gamma(Xt_);
    out_.fit(Y, rank);
    MatrixXd Z = out_.coefficients(Y);
    trend_.resize(0, 0);
    if (hyper.linear_trend) {
      const Eigen::Index n = Xt_.rows(), d = Xt_.cols();
      const MatrixXd A = Xt_.transpose() * Xt_ + kTrendRidge * n * MatrixXd::Identity(d, d);
      const MatrixXd Zc = Z.rowwise() - Z.colwise().mean();
      trend_ = A.ldlt().solve(Xt_.transpose() * Zc);
      Z -= Xt_ * trend_;
    }
    return Z;
  }
  static constexpr double kTrendRidge = 1e-3;  // relative to the number of frames
  struct FoldCv {
    MatrixXd Z, Xs, Zte, base;
    double outside = 0;
  } cv_;            // prepare_fold's: the fold's targets, scaled test inputs, test targets, trend
  MatrixXd trend_;  // inputs by problems (empty: no trend)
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

 protected:
  void solve(const MatrixXd& K, const MatrixXd& Z, const Hyper& h) override {
    MatrixXd Kr = K;
    Kr.diagonal().array() += h.lambda * K.rows();
    // K + λnI is positive definite: Cholesky, blocked (a few times the speed of the
    // unblocked LDLᵀ on the search's 800-frame kernels), LDLᵀ only where rounding says not.
    const Eigen::LLT<MatrixXd> llt(Kr);
    A_ = llt.info() == Eigen::Success ? MatrixXd(llt.solve(Z)) : MatrixXd(Kr.ldlt().solve(Z));
    offset_ = VectorXd::Zero(Z.cols());
    zscale_ = VectorXd::Ones(Z.cols());
  }
};

class SvrFast : public KernelModel {
 public:
  SvrFast() : KernelModel(Method::SvrFast) {}

 protected:
  // One kernel matrix for every problem.
  void solve(const MatrixXd& K, const MatrixXd& Z, const Hyper& h) override {
    const int m = static_cast<int>(Z.cols());
    A_.resize(Z.rows(), m);
    offset_.resize(m);
    zscale_.resize(m);
    std::atomic<int> unconverged_count{0};
    parallel_for(
        m, threads,
        [&](int k) {
          const VectorXd z = Z.col(k);
          const double s = problem_scale(z);
          const SvrSolution sol = solve_epsilon_svr(K, z / s, h.C, h.epsilon);
          if (!sol.converged) unconverged_count.fetch_add(1);
          A_.col(k) = sol.beta;
          offset_[k] = -sol.rho;
          zscale_[k] = s;
        },
        cancel);
    throw_if_cancelled(cancel, "training");
    problems = m;
    unconverged = unconverged_count.load();
  }
};

// ===== libsvm, one model per output coordinate

thread_local bool libsvm_hit_cap = false;

class SvrLibsvm : public KernelModel {
 public:
  SvrLibsvm() : KernelModel(Method::Svr) {}

 protected:
  void solve(const MatrixXd&, const MatrixXd&, const Hyper&) override {
    throw Error("", "svr", "libsvm computes its own kernel (cross validation runs svr-fast)");
  }

 public:
  void fit(const MatrixXd& X, const MatrixXd& Y) override {
    // libsvm reports its iteration cap only through its print function, on the thread
    // that trains: a per-thread flag catches it.
    svm_set_print_string_function([](const char* msg) {
      if (std::strstr(msg, "max number of iterations")) libsvm_hit_cap = true;
    });
    std::atomic<int> unconverged_count{0};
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
    parallel_for(
        m, threads,
        [&](int k) {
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
          libsvm_hit_cap = false;
          svm_model* model = svm_train(&prob, &par);
          if (libsvm_hit_cap) unconverged_count.fetch_add(1);
          for (int t = 0; t < model->l; ++t) A_(model->sv_indices[t] - 1, k) = model->sv_coef[0][t];
          offset_[k] = -model->rho[0];
          zscale_[k] = s;
          svm_free_and_destroy_model(&model);
        },
        cancel);
    throw_if_cancelled(cancel, "training");
    problems = m;
    unconverged = unconverged_count.load();
  }
};

}  // namespace

std::unique_ptr<Regressor> make_regressor(Method m, const Hyper& h) {
  std::unique_ptr<Regressor> r;
  switch (m) {
    case Method::Svr:
      r = std::make_unique<SvrLibsvm>();
      break;
    case Method::SvrFast:
      r = std::make_unique<SvrFast>();
      break;
    case Method::Krr:
      r = std::make_unique<Krr>();
      break;
    case Method::Linear:
      r = std::make_unique<Linear>();
      break;
  }
  r->hyper = h;
  return r;
}

namespace {

// Fold f's training and test rows; unusable when it leaves fewer than 3 training frames
// or tests none.
struct FoldSplit {
  std::vector<int> test;
  MatrixXd Xtr, Ytr, Xte, Yte;
  bool usable = false;
};
FoldSplit split_fold(const MatrixXd& X, const MatrixXd& Y, const std::vector<int>& fold, int f) {
  FoldSplit sp;
  std::vector<int> tr;
  for (size_t i = 0; i < fold.size(); ++i) (fold[i] == f ? sp.test : tr).push_back(static_cast<int>(i));
  sp.usable = tr.size() >= 3 && !sp.test.empty();
  if (!sp.usable) return sp;
  sp.Xtr.resize(tr.size(), X.cols());
  sp.Ytr.resize(tr.size(), Y.cols());
  sp.Xte.resize(sp.test.size(), X.cols());
  sp.Yte.resize(sp.test.size(), Y.cols());
  for (size_t i = 0; i < tr.size(); ++i) {
    sp.Xtr.row(i) = X.row(tr[i]);
    sp.Ytr.row(i) = Y.row(tr[i]);
  }
  for (size_t i = 0; i < sp.test.size(); ++i) {
    sp.Xte.row(i) = X.row(sp.test[i]);
    sp.Yte.row(i) = Y.row(sp.test[i]);
  }
  return sp;
}

}  // namespace

// The settings cross validation tries: λ for linear; γ around the median heuristic g0
// and λ for krr; γ, C and ε for the SVRs.
static std::vector<Hyper> hyper_grid(Method m, const Hyper& start, double g0) {
  std::vector<Hyper> grid;
  if (m == Method::Linear) {
    for (double l : {1e-4, 1e-3, 1e-2, 1e-1}) {
      Hyper h = start;
      h.lambda = l;
      grid.push_back(h);
    }
  } else if (m == Method::Krr) {
    for (double g : {0.25, 0.5, 1.0, 2.0})
      for (double l : {1e-5, 1e-4, 1e-3, 1e-2}) {
        Hyper h = start;
        h.gamma = g * g0;
        h.lambda = l;
        grid.push_back(h);
      }
  } else {
    // svr and svr-fast share the model family: the grid is searched with svr-fast.
    for (double g : {0.25, 0.5, 1.0, 2.0})
      for (double c : {3.0, 10.0, 30.0, 100.0})
        for (double e : {0.02, 0.05, 0.1}) {
          Hyper h = start;
          h.gamma = g * g0;
          h.C = c;
          h.epsilon = e;
          grid.push_back(h);
        }
  }
  return grid;
}

CvResult choose_hyperparameters(Method m, const MatrixXd& X, const MatrixXd& Y, const std::vector<int>& fold, const Hyper& start,
                                int threads, const std::atomic<bool>* cancel) {
  const int nf = fold.empty() ? 0 : *std::max_element(fold.begin(), fold.end()) + 1;
  InputScaler sc;
  sc.fit(X);
  const double g0 = median_gamma(sc.apply(X));
  const std::vector<Hyper> grid = hyper_grid(m, start, g0);
  CvResult best;
  best.rms = std::numeric_limits<double>::infinity();
  if (nf < 2) {
    best.best = grid[grid.size() / 2];
    best.rms = std::nan("");
    return best;
  }
  const Method cv_method = m == Method::Svr ? Method::SvrFast : m;
  if (cv_method == Method::SvrFast || cv_method == Method::Krr) {
    std::vector<std::unique_ptr<Regressor>> folds;
    for (int f = 0; f < nf; ++f) {
      const FoldSplit sp = split_fold(X, Y, fold, f);
      if (!sp.usable) continue;
      folds.push_back(make_regressor(cv_method, grid.front()));
      folds.back()->threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
      folds.back()->cancel = cancel;
      static_cast<KernelModel&>(*folds.back()).prepare_fold(sp.Xtr, sp.Ytr, sp.Xte, sp.Yte, grid.front());
    }
    std::vector<double> sq(grid.size(), std::numeric_limits<double>::infinity());
    auto score = [&](const std::function<bool(const Hyper&)>& which) {
      std::vector<size_t> idx;
      std::vector<Hyper> part;
      for (size_t g = 0; g < grid.size(); ++g)
        if (!std::isfinite(sq[g]) && which(grid[g])) {
          idx.push_back(g);
          part.push_back(grid[g]);
        }
      std::vector<double> e(part.size(), 0.0);
      for (auto& r : folds) {
        const auto fe = static_cast<KernelModel&>(*r).fold_errors(part);
        for (size_t k = 0; k < part.size(); ++k) e[k] += fe[k];
      }
      for (size_t k = 0; k < part.size(); ++k) sq[idx[k]] = e[k];
    };
    auto best_entry = [&] { return static_cast<size_t>(std::min_element(sq.begin(), sq.end()) - sq.begin()); };
    if (cv_method == Method::SvrFast) {
      // Coarse to fine: γ and C at the middle ε, then every C and ε at the best γ
      // (24 of the 48 settings; on registered captures the grid's best is among them).
      score([](const Hyper& h) { return h.epsilon == 0.05; });
      const double g_best = grid[best_entry()].gamma;
      score([&](const Hyper& h) { return h.gamma == g_best; });
    } else {
      score([](const Hyper&) { return true; });
    }
    const size_t b = best_entry();
    best.best = grid[b];
    best.rms = std::sqrt(sq[b] / std::max<Eigen::Index>(1, Y.size()));
    return best;
  }
  for (const Hyper& h : grid) {
    const MatrixXd pred = out_of_fold_predictions(cv_method, h, X, Y, fold, threads, cancel);
    const double rms = std::sqrt((pred - Y).squaredNorm() / std::max<Eigen::Index>(1, Y.size()));
    if (rms < best.rms) {
      best.rms = rms;
      best.best = h;
    }
  }
  return best;
}

MatrixXd out_of_fold_predictions(Method m, const Hyper& h, const MatrixXd& X, const MatrixXd& Y, const std::vector<int>& fold, int threads,
                                 const std::atomic<bool>* cancel) {
  const int nf = fold.empty() ? 0 : *std::max_element(fold.begin(), fold.end()) + 1;
  // A frame whose fold leaves fewer than 3 training frames is predicted by the mean.
  MatrixXd pred = Y.colwise().mean().replicate(Y.rows(), 1);
  for (int f = 0; f < nf; ++f) {
    const FoldSplit sp = split_fold(X, Y, fold, f);
    if (!sp.usable) continue;
    auto r = make_regressor(m, h);
    r->threads = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    r->cancel = cancel;
    r->fit(sp.Xtr, sp.Ytr);
    const MatrixXd P = r->predict_all(sp.Xte);
    for (size_t i = 0; i < sp.test.size(); ++i) pred.row(sp.test[i]) = P.row(i);
  }
  return pred;
}

OutputTerms Regressor::output_terms() const {
  throw Error("", "method",
              std::string("a ") + to_string(method_) +
                  " model without an output basis cannot be written as shape keys (train it with svr-fast, krr or linear)");
}

VectorXd output_weights(const OutputTerms& t, const VectorXd& x) {
  VectorXd xs = (x - t.in_mean) / t.in_scale;
  if (t.kind == "linear") return xs;
  VectorXd k;
  rbf_vector(t.support, xs, t.gamma, k);
  VectorXd w = (t.A.transpose() * k + t.offset).cwiseProduct(t.zscale);
  if (t.trend.size()) w.noalias() += t.trend.transpose() * xs;
  return w;
}

}  // namespace facerig
