// The deformation model at the size of the issue: the bundled face (9409 face vertices,
// 28227 outputs), 400 training frames, 8 control points (inner brows, cheeks, lip
// corners). Training frames come straight from the synthetic face (random mixtures of the
// catalogue's expressions), so the benchmark needs no capture on disk.
//
// libsvm's figures for all 3N outputs are measured on a subset of outputs and scaled by
// 3N / subset: its per-output work is independent of the others.
#include <benchmark/benchmark.h>
#include <svm.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>

#include "core/face/face_model.h"
#include "core/geom/closest.h"
#include "core/model/regressor.h"
#include "core/model/rig.h"
#include "core/synth/expressions.h"

using namespace facerig;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

struct Data {
  MatrixXd X, Y, Xt, Yt;  // train and held-out
};

const Data& data() {
  static const Data d = [] {
    const FaceModel face = load_face_model(find_asset_dir() / "ict-face");
    const Layout layout = read_layout(find_asset_dir() / "layout.json");
    const MarkerFrame mk = read_markers(find_asset_dir() / "sample_markers.csv", layout);
    const PosedFace pf(face, face.head.V);
    const int nv = face.face_vertices;
    const MatX3i F = face.face_faces();
    const auto controls = controls_from_groups(layout, {"inner_brows", "cheeks", "lip_corners"});
    MatX3 P(controls.size(), 3);
    for (size_t k = 0; k < controls.size(); ++k) P.row(k) = mk.P.row(controls[k]);
    const auto bind = bind_to_surface(face.head.V.topRows(nv), F, P);
    const MatX3 base = face.head.V.topRows(nv);
    const MatX3 bp = surface_positions(base, F, bind);
    std::mt19937 rng(1);
    std::uniform_real_distribution<double> u(0, 1);
    const auto& cat = expression_catalogue();
    auto sample = [&](int n, MatrixXd& X, MatrixXd& Y) {
      X.resize(n, 3 * controls.size());
      Y.resize(n, 3 * nv);
      for (int i = 0; i < n; ++i) {
        ShapeWeights w;
        for (int e = 0; e < 2; ++e) {
          const double k = u(rng);
          for (const auto& [name, v] : cat[static_cast<size_t>(u(rng) * cat.size()) % cat.size()].weights)
            w[name] = std::min(1.0, w[name] + k * v);
        }
        const MatX3 V = pf.shape(w).topRows(nv);
        const MatX3 D = V - base, Dp = surface_positions(V, F, bind) - bp;
        for (Eigen::Index k = 0; k < Dp.rows(); ++k) X.row(i).segment<3>(3 * k) = Dp.row(k);
        Y.row(i) = Eigen::Map<const VectorXd>(D.data(), D.size()).transpose();
      }
    };
    Data dd;
    sample(400, dd.X, dd.Y);
    sample(100, dd.Xt, dd.Yt);
    return dd;
  }();
  return d;
}

Hyper hyper() {
  Hyper h;
  h.C = 30;
  h.epsilon = 0.05;
  if (const char* r = std::getenv("FACERIG_BENCH_RANK")) h.pca_rank = std::atoi(r);
  return h;
}

std::unique_ptr<Regressor>& trained(Method m) {
  static std::map<Method, std::unique_ptr<Regressor>> cache;
  auto& r = cache[m];
  if (!r) {
    r = make_regressor(m, hyper());
    r->fit(data().X, data().Y);
  }
  return r;
}

constexpr int kSubset = 200;  // libsvm outputs actually trained (every 3N/kSubset-th coordinate)

struct LibsvmSubset {
  std::vector<svm_model*> models;
  std::vector<int> outputs;
  std::vector<std::vector<svm_node>> train_nodes;
  double train_seconds = 0;
  double gamma = 0;
};

// One libsvm model per output on the subset, as the reference `svr` method trains them.
LibsvmSubset& libsvm_subset() {
  static LibsvmSubset s = [] {
    LibsvmSubset L;
    svm_set_print_string_function([](const char*) {});
    const Data& d = data();
    const VectorXd mean = d.X.colwise().mean();
    const double scale = std::sqrt((d.X.rowwise() - mean.transpose()).squaredNorm() / d.X.size());
    const MatrixXd Xs = (d.X.rowwise() - mean.transpose()) / scale;
    L.gamma = median_gamma(Xs);
    const int l = static_cast<int>(Xs.rows()), dim = static_cast<int>(Xs.cols());
    L.train_nodes.resize(l);
    std::vector<svm_node*> rows(l);
    for (int i = 0; i < l; ++i) {
      for (int c = 0; c < dim; ++c) L.train_nodes[i].push_back({c + 1, Xs(i, c)});
      L.train_nodes[i].push_back({-1, 0});
      rows[i] = L.train_nodes[i].data();
    }
    const int step = static_cast<int>(d.Y.cols() / kSubset);
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < kSubset; ++k) {
      const int o = k * step;
      L.outputs.push_back(o);
      std::vector<double> y(l);
      const double m = d.Y.col(o).mean();
      const double sd = std::max(1e-9, std::sqrt((d.Y.col(o).array() - m).square().mean()));
      for (int i = 0; i < l; ++i) y[i] = (d.Y(i, o) - m) / sd;
      svm_problem prob{l, y.data(), rows.data()};
      svm_parameter p{};
      p.svm_type = EPSILON_SVR;
      p.kernel_type = RBF;
      p.gamma = L.gamma;
      p.C = hyper().C;
      p.p = hyper().epsilon;
      p.eps = 1e-3;
      p.cache_size = 50;
      p.shrinking = 1;
      L.models.push_back(svm_train(&prob, &p));
    }
    L.train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return L;
  }();
  return s;
}

}  // namespace

static void BM_ModelEvaluate_SvrFast(benchmark::State& st) {
  const auto& r = trained(Method::SvrFast);
  VectorXd y;
  const VectorXd x = data().Xt.row(0).transpose();
  for (auto _ : st) {
    r->predict(x, y);
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BM_ModelEvaluate_SvrFast)->Unit(benchmark::kMicrosecond);

static void BM_ModelEvaluate_Krr(benchmark::State& st) {
  const auto& r = trained(Method::Krr);
  VectorXd y;
  const VectorXd x = data().Xt.row(0).transpose();
  for (auto _ : st) {
    r->predict(x, y);
    benchmark::DoNotOptimize(y.data());
  }
}
BENCHMARK(BM_ModelEvaluate_Krr)->Unit(benchmark::kMicrosecond);

// svm_predict on every libsvm model of the subset, scaled to all 3N outputs.
static void BM_ModelEvaluate_LibsvmOneByOne_All3N(benchmark::State& st) {
  auto& L = libsvm_subset();
  const Data& d = data();
  const VectorXd mean = d.X.colwise().mean();
  const double scale = std::sqrt((d.X.rowwise() - mean.transpose()).squaredNorm() / d.X.size());
  std::vector<svm_node> x;
  for (int c = 0; c < d.Xt.cols(); ++c) x.push_back({c + 1, (d.Xt(0, c) - mean[c]) / scale});
  x.push_back({-1, 0});
  for (auto _ : st) {
    const auto t0 = std::chrono::steady_clock::now();
    double s = 0;
    for (auto* m : L.models) s += svm_predict(m, x.data());
    benchmark::DoNotOptimize(s);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    st.SetIterationTime(sec * d.Y.cols() / kSubset);
  }
}
BENCHMARK(BM_ModelEvaluate_LibsvmOneByOne_All3N)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(20);

// The prior over the controls as the editor asks it while a handle is dragged: the left
// lip corner's two screen axes (and its partner's) given, the other 6 controls free.
// Its cross validation, as training runs it, is the second benchmark.
static void BM_PriorCompleteADrag(benchmark::State& st) {
  const Data& d = data();
  std::vector<int> fold;
  for (Eigen::Index i = 0; i < d.X.rows(); ++i) fold.push_back(static_cast<int>(i % 5));
  static const PriorFit fit = learn_control_prior(d.X, fold, {}, {1, 0, 3, 2, 5, 4, 7, 6}, 0.2);
  const std::vector<GivenAxes> given = {{6, 3}, {7, 3}};
  size_t i = 0;
  for (auto _ : st) {
    const VectorXd x = d.Xt.row(i++ % d.Xt.rows()).transpose();
    benchmark::DoNotOptimize(fit.prior.complete(given_constraints(given, x)));
  }
}
BENCHMARK(BM_PriorCompleteADrag)->Unit(benchmark::kMicrosecond);

static void BM_PriorLearn(benchmark::State& st) {
  const Data& d = data();
  std::vector<int> fold;
  for (Eigen::Index i = 0; i < d.X.rows(); ++i) fold.push_back(static_cast<int>(i % 5));
  for (auto _ : st) benchmark::DoNotOptimize(learn_control_prior(d.X, fold, {}, {1, 0, 3, 2, 5, 4, 7, 6}, 0.2));
}
BENCHMARK(BM_PriorLearn)->Unit(benchmark::kMillisecond)->Iterations(1);

static void BM_ModelTrain_SvrFast(benchmark::State& st) {
  for (auto _ : st) {
    auto r = make_regressor(Method::SvrFast, hyper());
    r->threads = 1;
    r->fit(data().X, data().Y);
  }
}
BENCHMARK(BM_ModelTrain_SvrFast)->Unit(benchmark::kMillisecond)->Iterations(1);

static void BM_ModelTrain_Libsvm_All3N(benchmark::State& st) {
  for (auto _ : st) st.SetIterationTime(libsvm_subset().train_seconds * data().Y.cols() / kSubset);
  // Accuracy on held-out frames, over the subset's coordinates: libsvm against svr-fast.
  auto& L = libsvm_subset();
  const Data& d = data();
  const VectorXd mean = d.X.colwise().mean();
  const double scale = std::sqrt((d.X.rowwise() - mean.transpose()).squaredNorm() / d.X.size());
  const MatrixXd fast = trained(Method::SvrFast)->predict_all(d.Xt);
  double e_lib = 0, e_fast = 0;
  for (int i = 0; i < d.Xt.rows(); ++i) {
    std::vector<svm_node> x;
    for (int c = 0; c < d.Xt.cols(); ++c) x.push_back({c + 1, (d.Xt(i, c) - mean[c]) / scale});
    x.push_back({-1, 0});
    for (size_t k = 0; k < L.models.size(); ++k) {
      const int o = L.outputs[k];
      const double m = d.Y.col(o).mean();
      const double sd = std::max(1e-9, std::sqrt((d.Y.col(o).array() - m).square().mean()));
      e_lib += std::abs(svm_predict(L.models[k], x.data()) * sd + m - d.Yt(i, o));
      e_fast += std::abs(fast(i, o) - d.Yt(i, o));
    }
  }
  st.counters["heldout_err_libsvm_mm"] = e_lib / (d.Xt.rows() * L.models.size());
  st.counters["heldout_err_svrfast_mm"] = e_fast / (d.Xt.rows() * L.models.size());
}
BENCHMARK(BM_ModelTrain_Libsvm_All3N)->UseManualTime()->Unit(benchmark::kMillisecond)->Iterations(1);

static void BM_ModelFileSaveLoad(benchmark::State& st) {
  // A model file of the size: the svr-fast regressor on the sample face's base.
  RigModel m;
  const FaceModel face = load_face_model(find_asset_dir() / "ict-face");
  m.base.V = face.head.V.topRows(face.face_vertices);
  m.base.F = face.face_faces();
  m.layout = read_layout(find_asset_dir() / "layout.json");
  m.base_markers = read_markers(find_asset_dir() / "sample_markers.csv", m.layout);
  m.controls = controls_from_groups(m.layout, {"inner_brows", "cheeks", "lip_corners"});
  m.train_inputs = data().X;
  m.regressor = make_regressor(Method::SvrFast, hyper());
  m.regressor->fit(data().X, data().Y);
  const auto p = std::filesystem::temp_directory_path() / "facerig_bench_model.facerig";
  save_model(p, m);
  for (auto _ : st) benchmark::DoNotOptimize(load_model(p));
  st.counters["file_MB"] = std::filesystem::file_size(p) / 1e6;
  std::filesystem::remove(p);
}
BENCHMARK(BM_ModelFileSaveLoad)->Unit(benchmark::kMillisecond)->Iterations(3);
