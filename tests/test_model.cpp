// The face deformation model: regressors, the model file, the control-point search and
// the evaluation's error measure.
#include <atomic>
#include <csignal>
#include <functional>
#include <random>
#include <sys/wait.h>
#include <unistd.h>

#include "core/eval/evaluate.h"
#include "core/face/face_model.h"
#include "core/io/mesh_io.h"
#include "core/model/regressor.h"
#include "core/model/posing.h"
#include "core/model/rig.h"
#include "core/model/rig_export.h"
#include "core/model/smo.h"
#include "core/register/registered.h"
#include "core/search/search.h"
#include "core/synth/synth.h"
#include <bit>
#include <cstring>
#include <libdeflate.h>
#include <nlohmann/json.hpp>
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

MatrixXd random_matrix(int r, int c, unsigned seed, double sd = 1.0) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g(0, sd);
  MatrixXd M(r, c);
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < c; ++j) M(i, j) = g(rng);
  return M;
}

// A smooth non-linear map from 6 inputs to 10 outputs.
MatrixXd nonlinear(const MatrixXd& X) {
  MatrixXd Y(X.rows(), 10);
  for (int i = 0; i < X.rows(); ++i)
    for (int k = 0; k < 10; ++k) Y(i, k) = std::sin(X(i, k % 6) + 0.3 * k) * (2 + k) + 0.5 * X(i, (k + 1) % 6) * X(i, (k + 2) % 6);
  return Y;
}

}  // namespace

TEST(Regressor, SvrFastAgreesWithLibsvm) {
  const MatrixXd X = random_matrix(80, 6, 1), Xt = random_matrix(20, 6, 2);
  const MatrixXd Y = nonlinear(X);
  Hyper h;
  h.C = 3;
  h.epsilon = 0.05;
  h.gamma = 0.08;
  h.pca_rank = -1;  // per output, exactly the libsvm problems
  auto ref = make_regressor(Method::Svr, h), fast = make_regressor(Method::SvrFast, h);
  ref->fit(X, Y);
  fast->fit(X, Y);
  const MatrixXd a = ref->predict_all(Xt), b = fast->predict_all(Xt);
  for (int k = 0; k < Y.cols(); ++k) {
    const double sd = std::sqrt((Y.col(k).array() - Y.col(k).mean()).square().mean());
    // Both stop at a KKT tolerance of 1e-3 in standardised units: predictions agree to 1 % of σ.
    EXPECT_LT((a.col(k) - b.col(k)).cwiseAbs().maxCoeff(), 0.01 * sd) << "output " << k;
  }
  // And they really learned something: far better than predicting the mean.
  const MatrixXd Yt = nonlinear(Xt);
  EXPECT_LT((b - Yt).norm(), 0.5 * (Yt.rowwise() - Y.colwise().mean()).norm());
}

TEST(Regressor, PlantedLinearMapIsRecoveredByLinearAndKrr) {
  const MatrixXd X = random_matrix(300, 4, 3), Xt = random_matrix(30, 4, 4, 0.5);
  const MatrixXd A = random_matrix(4, 7, 5);
  const VectorXd c = random_matrix(7, 1, 6).col(0);
  const MatrixXd Y = (X * A).rowwise() + c.transpose(), Yt = (Xt * A).rowwise() + c.transpose();
  Hyper h;
  h.lambda = 1e-12;
  auto lin = make_regressor(Method::Linear, h);
  lin->fit(X, Y);
  EXPECT_TRUE(assert_near(lin->predict_all(Xt), Yt, 1e-8));
  h.lambda = 1e-9;
  h.gamma = 0.005;  // a wide kernel: locally linear
  h.pca_rank = -1;
  auto krr = make_regressor(Method::Krr, h);
  krr->fit(X, Y);
  EXPECT_LT((krr->predict_all(Xt) - Yt).cwiseAbs().maxCoeff(), 0.02 * Y.cwiseAbs().maxCoeff());
}

TEST(Regressor, CrossValidationPrefersTheBetterSetting) {
  const MatrixXd X = random_matrix(60, 3, 7);
  const MatrixXd Y = nonlinear(MatrixXd(X.replicate(1, 2)));
  std::vector<int> fold(60);
  for (int i = 0; i < 60; ++i) fold[i] = i % 3;
  const CvResult cv = choose_hyperparameters(Method::Krr, X, Y, fold);
  EXPECT_TRUE(std::isfinite(cv.rms));
  EXPECT_GT(cv.best.gamma, 0);
  // The chosen setting beats a deliberately bad one on the same folds.
  Hyper bad = cv.best;
  bad.lambda = 10;
  auto r = make_regressor(Method::Krr, bad);
  double sq = 0;
  for (int f = 0; f < 3; ++f) {
    std::vector<int> tr, te;
    for (int i = 0; i < 60; ++i) (fold[i] == f ? te : tr).push_back(i);
    MatrixXd a(tr.size(), 3), b(tr.size(), Y.cols()), c(te.size(), 3), d(te.size(), Y.cols());
    for (size_t i = 0; i < tr.size(); ++i) {
      a.row(i) = X.row(tr[i]);
      b.row(i) = Y.row(tr[i]);
    }
    for (size_t i = 0; i < te.size(); ++i) {
      c.row(i) = X.row(te[i]);
      d.row(i) = Y.row(te[i]);
    }
    r->fit(a, b);
    sq += (r->predict_all(c) - d).squaredNorm();
  }
  EXPECT_LT(cv.rms, std::sqrt(sq / Y.size()));
}

// The grid search shares each fold's basis, trend and kernels: its figure for the chosen
// setting is what fitting that setting alone on each fold gives.
TEST(Regressor, SharedGridCrossValidationMatchesSeparateFits) {
  const MatrixXd X = random_matrix(90, 4, 17);
  const MatrixXd Y = nonlinear(MatrixXd(X.replicate(1, 2).leftCols(6)));
  std::vector<int> fold(90);
  for (int i = 0; i < 90; ++i) fold[i] = i * 3 / 90;  // three stretches
  for (Method m : {Method::SvrFast, Method::Krr}) {
    const CvResult cv = choose_hyperparameters(m, X, Y, fold, {}, 1);
    const MatrixXd P = out_of_fold_predictions(m, cv.best, X, Y, fold, 1);
    EXPECT_NEAR(cv.rms, std::sqrt((P - Y).squaredNorm() / Y.size()), 1e-9 * (1 + cv.rms)) << to_string(m);
  }
}

// Under the kernel model a linear trend: far outside the training inputs the motion goes
// on (as the data's trend does) instead of falling back to the mean.
TEST(Regressor, KernelModelsContinueTheTrendPastTheirData) {
  const MatrixXd X = random_matrix(120, 2, 21, 0.5);
  MatrixXd Y(X.rows(), 3);
  for (int i = 0; i < X.rows(); ++i) Y.row(i) << 3 * X(i, 0), -2 * X(i, 1) + 0.3 * std::sin(4 * X(i, 0)), X(i, 0) + X(i, 1);
  MatrixXd far(1, 2);
  far << 3.0, -3.0;  // six standard deviations out
  const Eigen::RowVector3d expect(9.0, 6.0, 0.0);
  for (Method m : {Method::SvrFast, Method::Krr}) {
    Hyper h;
    h.epsilon = 0.02;
    auto with = make_regressor(m, h);
    with->fit(X, Y);
    EXPECT_LT((with->predict_all(far).row(0) - expect).norm(), 1.0) << to_string(m);
    h.linear_trend = false;
    auto without = make_regressor(m, h);
    without->fit(X, Y);
    EXPECT_GT((without->predict_all(far).row(0) - expect).norm(), 5.0) << to_string(m);  // the mean, near 0
  }
}

TEST(Regressor, SmoReportsItsIterationCap) {
  const MatrixXd X = random_matrix(60, 3, 23);
  MatrixXd G(60, 60);
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) G(i, j) = std::exp(-0.3 * (X.row(i) - X.row(j)).squaredNorm());
  const VectorXd y = nonlinear(X.replicate(1, 2)).col(0);
  EXPECT_TRUE(solve_epsilon_svr(G, y, 3.0, 0.05).converged);
  const SvrSolution capped = solve_epsilon_svr(G, y, 3.0, 0.05, 1e-3, 3);
  EXPECT_FALSE(capped.converged);
  EXPECT_EQ(capped.iterations, 3);
}

// Past a thousand iterations the solver sets aside variables stuck at a bound (shrinking);
// the solution it returns still meets the optimality conditions on every sample, not just
// the ones left active: inside the tube beta = 0, on its edge 0 < |beta| < C, outside
// |beta| = C (to the solver's tolerance), the same as libsvm's to 1 % of sigma.
TEST(Regressor, SmoMeetsTheConditionsOnEverySampleAfterShrinking) {
  const MatrixXd X = random_matrix(600, 4, 31);
  MatrixXd K(600, 600);
  for (int i = 0; i < 600; ++i)
    for (int j = 0; j < 600; ++j) K(i, j) = std::exp(-0.5 * (X.row(i) - X.row(j)).squaredNorm());
  VectorXd y = nonlinear(X.replicate(1, 2)).col(3);
  y /= std::sqrt((y.array() - y.mean()).square().mean());
  const double C = 30, eps = 0.05, tol = 1e-3;
  const SvrSolution sol = solve_epsilon_svr(K, y, C, eps, tol);
  ASSERT_TRUE(sol.converged);
  EXPECT_GT(sol.iterations, 600);  // past the first shrinking (every 600 iterations here)
  const VectorXd f = K * sol.beta - VectorXd::Constant(600, sol.rho);
  int inside = 0, edge = 0, bound = 0;
  for (int r = 0; r < 600; ++r) {
    const double res = y[r] - f[r], b = sol.beta[r];
    if (b == 0) {
      EXPECT_LE(std::abs(res), eps + 2 * tol) << r;
      ++inside;
    } else if (std::abs(b) < C) {
      EXPECT_NEAR(res, std::copysign(eps, b), 2 * tol) << r;
      ++edge;
    } else {
      EXPECT_GE(res * std::copysign(1.0, b), eps - 2 * tol) << r;
      ++bound;
    }
  }
  EXPECT_GT(inside, 0);
  EXPECT_GT(edge, 0);
}

// A set cancel flag stops every SVR training path with Error "cancelled" (the editor's
// Cancel), and a clear one leaves the result as without it.
TEST(Regressor, TrainingStopsOnceCancelled) {
  const MatrixXd X = random_matrix(40, 6, 29);
  const MatrixXd Y = nonlinear(X);
  std::vector<int> fold(40);
  for (int i = 0; i < 40; ++i) fold[i] = i % 4;
  std::atomic<bool> stop{true};
  auto cancelled = [](const std::function<void()>& f) {
    try {
      f();
    } catch (const Error& e) { return std::string(e.what()).find("cancelled") != std::string::npos; }
    return false;
  };
  for (Method m : {Method::SvrFast, Method::Svr}) {
    auto r = make_regressor(m);
    r->cancel = &stop;
    EXPECT_TRUE(cancelled([&] { r->fit(X, Y); })) << to_string(m);
    EXPECT_TRUE(cancelled([&] { choose_hyperparameters(m, X, Y, fold, {}, 1, &stop); })) << to_string(m);
  }
  EXPECT_TRUE(cancelled([&] { out_of_fold_predictions(Method::SvrFast, {}, X, Y, fold, 1, &stop); }));
  std::atomic<bool> go{false};
  auto a = make_regressor(Method::SvrFast), b = make_regressor(Method::SvrFast);
  a->cancel = &go;
  a->fit(X, Y);
  b->fit(X, Y);
  EXPECT_EQ(a->predict_all(X), b->predict_all(X));
}

// ===== a hand-computed E(t)_i

TEST(Evaluate, ScanErrorMatchesAHandComputedExample) {
  // A flat 4x4 grid at z = 0 (spacing 10 mm): only its centre cell has no boundary edge.
  Mesh m;
  m.V.resize(16, 3);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) m.V.row(y * 4 + x) << 10.0 * x, 10.0 * y, 0;
  m.F.resize(18, 3);
  int f = 0;
  for (int y = 0; y < 3; ++y)
    for (int x = 0; x < 3; ++x) {
      const int a = y * 4 + x;
      m.F.row(f++) << a, a + 1, a + 5;
      m.F.row(f++) << a, a + 5, a + 4;
    }
  MatX3 scan(4, 3);
  scan << 15, 15, 2.0,  // over the centre cell: 2 mm
      12, 17, -0.5,     // under it: 0.5 mm
      2, 2, 1.0,        // over a boundary cell: left out
      15, 15, 40.0;     // farther than 15 mm: left out
  const auto e = scan_errors(scan, m.V, m.F);
  ASSERT_EQ(e.size(), 2u);
  EXPECT_NEAR(e[0], 2.0, 1e-12);
  EXPECT_NEAR(e[1], 0.5, 1e-12);
}

// A frame's registration written as register_session writes it: the truth moved by
// `offset` (base frame), with the record's head motion the truth's followed by `frame_shift`
// (base frame) and the mesh shifted back by it, so the same surface in the scanner's frame.
void write_registration(const Session& s, const std::string& seq, int f, const Vec3& offset = Vec3::Zero(),
                        const Vec3& frame_shift = Vec3::Zero()) {
  const Frame& fr = s.sequences[s.sequence_index(seq)].frames[f];
  Mesh m = load_truth(s, fr);
  m.V = (m.V.rowwise() + (offset - frame_shift).transpose()).eval();
  std::filesystem::create_directories(registered_mesh_path(s, seq, f).parent_path());
  write_mesh(registered_mesh_path(s, seq, f), m);
  Rigid r = *fr.rigid;
  r.col(3) += r.leftCols<3>() * frame_shift;
  nlohmann::json j;
  for (int k = 0; k < 12; ++k) j["rigid"].push_back(r(k / 4, k % 4));
  write_text(registered_record_path(s, seq, f), j.dump());
}

// ===== the model file and training end to end

class ModelFile : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const FaceModel face = load_face_model(asset_dir() / "ict-face");
    const Layout layout = read_layout(asset_dir() / "layout.json");
    SynthOptions o;
    o.seed = 9;
    o.sequences = 2;
    o.frames = 10;
    o.marker_miss_rate = 0;
    synthesize_session(face, layout, read_markers(asset_dir() / "sample_markers.csv", layout), dir_->path(), o);
    session_ = new Session(read_session(dir_->path()));
    TrainOptions to;
    to.method = Method::Krr;
    to.data.use_truth = true;
    to.choose_hyper = false;
    model_ = new RigModel(train_model(*session_, controls_from_groups(session_->layout, {"inner_brows", "cheeks", "lip_corners"}), to));
  }
  // The model on the second take with only spec read off its markers, the rest completed
  // (own: by the prior learnt on the take's other frames).
  static EvalReport evaluate_given(const std::string& spec, bool own = false) {
    EvalOptions eo;
    eo.allow_training_data = true;
    eo.only = parse_given_controls(*model_, spec);
    eo.own_take_prior = own;
    return evaluate_model(*model_, *session_, {session_->sequences[1].name}, eo);
  }
  static void TearDownTestSuite() {
    delete model_;
    delete session_;
    delete dir_;
  }
  static TempDir* dir_;
  static Session* session_;
  static RigModel* model_;
};
TempDir* ModelFile::dir_ = nullptr;
Session* ModelFile::session_ = nullptr;
RigModel* ModelFile::model_ = nullptr;

// Determinism: the same training on the same session writes the same bytes (the file keeps
// nothing of the run itself, such as how long it took).
TEST_F(ModelFile, TheSameTrainingWritesTheSameBytes) {
  TrainOptions to;
  to.method = Method::Krr;
  to.data.use_truth = true;
  to.choose_hyper = false;
  const std::vector<int> controls = controls_from_groups(session_->layout, {"inner_brows", "cheeks", "lip_corners"});
  TempDir t;
  save_model(t / "a.facerig", train_model(*session_, controls, to));
  save_model(t / "b.facerig", train_model(*session_, controls, to));
  EXPECT_TRUE(read_text(t / "a.facerig") == read_text(t / "b.facerig"));
}

TEST_F(ModelFile, RoundTripKeepsPredictions) {
  TempDir t;
  save_model(t / "m.facerig", *model_);
  const RigModel r = load_model(t / "m.facerig");
  EXPECT_EQ(r.controls, model_->controls);
  EXPECT_EQ(r.method(), Method::Krr);
  const VectorXd d = model_->train_inputs.row(3).transpose();
  EXPECT_TRUE(assert_near(r.pose(d), model_->pose(d), 1e-12));
  EXPECT_NE(describe_model(t / "m.facerig").find("controls:  8"), std::string::npos);
  EXPECT_EQ(r.train_sequences, model_->train_sequences);
  EXPECT_EQ(r.train_sequences.size(), 2u);
  EXPECT_EQ(r.marker_prior.size(), model_->marker_prior.size());
  EXPECT_EQ(model_->reach.size(), 0);  // trained on the truth: its motion is real everywhere
  EXPECT_TRUE(r.hyper.linear_trend);
}

// Motion fades out with the distance to the nearest seen marker (full within 50 mm, none
// past 70), except where the vertex clearly moves over the training poses.
TEST(Posing, MotionFadesFarFromEveryMarkerUnlessTheVertexClearlyMoves) {
  MatX3 V(6, 3);
  V << 0, 0, 0, 40, 0, 0, 60, 0, 0, 80, 0, 0, 0, 90, 0, 0, -90, 0;
  MarkerFrame bm;
  bm.P.resize(2, 3);
  bm.P << 0, 0, 0, 0, 90, 0;
  bm.seen = {1, 0};  // the second marker is not seen: it counts for nothing
  const VectorXd d = distance_to_markers(V, bm);
  EXPECT_NEAR(d[1], 40, 1e-12);
  EXPECT_NEAR(d[4], 90, 1e-12);
  const double noise = 0.5;
  VectorXd rms = VectorXd::Constant(6, 0.1);  // every vertex at the noise level...
  rms[5] = 2 * noise;                         // ...but one, which clearly moves
  const VectorXd g = motion_reach(d, rms, noise);
  EXPECT_EQ(g[0], 1.0);
  EXPECT_EQ(g[1], 1.0);
  EXPECT_NEAR(g[2], 0.5, 1e-12);  // half way through the fade
  EXPECT_EQ(g[3], 0.0);
  EXPECT_EQ(g[4], 0.0);
  EXPECT_EQ(g[5], 1.0);
  rms[5] = 1.5 * noise;
  EXPECT_NEAR(motion_reach(d, rms, noise)[5], 0.5, 1e-12);
}

// The skin follows the handles: each control's bound point moves by exactly its control
// displacement, inside the training range and at twice it, and the face keeps moving
// past the range instead of falling back.
TEST_F(ModelFile, TheSkinFollowsEveryHandleInAndPastTheRange) {
  ASSERT_TRUE(model_->skin_follows_handles);
  const MatX3 rest = model_->bound_points(model_->base.V);
  Eigen::Index far = 0;
  model_->train_inputs.rowwise().norm().maxCoeff(&far);
  const VectorXd d = model_->train_inputs.row(far).transpose();
  for (double k : {0.5, 1.0, 2.0}) {
    const VectorXd dk = k * d;
    const MatX3 moved = model_->bound_points(model_->pose(dk)) - rest;
    for (int c = 0; c < model_->num_controls(); ++c)
      EXPECT_LT((moved.row(c).transpose() - dk.segment<3>(3 * c)).norm(), 0.1) << "control " << c << " at " << k << "x";
  }
  const double at1 = (model_->pose(d) - model_->base.V).rowwise().norm().mean();
  const double at2 = (model_->pose(2 * d) - model_->base.V).rowwise().norm().mean();
  EXPECT_GT(at2, 1.6 * at1);  // it keeps going
  // A measured marker is known only to its noise and the head frame the markers alone give:
  // posing from markers pulls the skin by what kMarkerSkinTolerance times the noise cannot
  // explain, so the bound point stays within that of the marker, and a model that meets
  // every marker within it poses as without the correction.
  const MarkerFrame mk = load_markers(*session_, session_->sequences[1].frames[6]);
  const MarkerPose p = model_->pose_markers(mk);
  const MatX3 got = model_->bound_points(p.V) - rest;
  const double tolerance = RigModel::kMarkerSkinTolerance * model_->marker_noise_mm;
  double worst = 0;
  for (int c = 0; c < model_->num_controls(); ++c) worst = std::max(worst, (got.row(c).transpose() - p.d.segment<3>(3 * c)).norm());
  std::printf("the skin %.2f mm from its marker at most (tolerance %.2f mm)\n", worst, tolerance);
  ASSERT_LT(worst, tolerance);
  model_->skin_follows_handles = false;
  model_->prepare_posing();
  EXPECT_TRUE(assert_near(model_->pose_markers(mk).V, p.V, 1e-9));
  model_->skin_follows_handles = true;
  model_->prepare_posing();
}

// Pose documents: a round trip keeps everything; bad keyframe times and values are
// refused naming the field; an absurd span is refused by the export, not allocated.
TEST_F(ModelFile, PoseDocumentsRoundTripAndRefuseBadTimes) {
  TempDir t;
  PoseDocument doc;
  doc.controls = control_names(*model_);
  const VectorXd d = model_->train_inputs.row(4).transpose();
  doc.current = d;
  doc.poses.push_back({"smile-ish", 0.5 * d});
  doc.keys = {{0.0, VectorXd::Zero(d.size())}, {1.5, d}};
  save_pose_document(t / "p.json", doc);
  const PoseDocument r = load_pose_document(t / "p.json", *model_);
  EXPECT_TRUE(assert_near(r.current, d, 1e-12));
  ASSERT_EQ(r.keys.size(), 2u);
  EXPECT_DOUBLE_EQ(r.keys[1].time, 1.5);
  EXPECT_TRUE(assert_near(sample_timeline(r.keys, 0.75), 0.5 * d, 1e-9));  // halfway
  std::string text = read_text(t / "p.json");
  const std::string key = "\"time\": 1.5";  // the second key's time, not a digit string inside a displacement
  const auto at = text.find(key);
  ASSERT_NE(at, std::string::npos) << text;
  for (const char* bad : {"-2", "1e12"}) {
    std::string b = text;
    b.replace(at + key.size() - 3, 3, bad);
    write_text(t / "bad.json", b);
    EXPECT_TRUE(throws_error([&] { load_pose_document(t / "bad.json", *model_); }, {"bad.json", "keyframes[1].time"})) << bad;
  }
  std::string s = text;
  s.replace(at + key.size() - 3, 3, "\"soon\"");
  write_text(t / "str.json", s);
  EXPECT_TRUE(throws_error([&] { load_pose_document(t / "str.json", *model_); }, {"str.json", "keyframes[1].time", "not a number"}));
  std::vector<Keyframe> far = {{0.0, d}, {3599.0, d}};
  EXPECT_TRUE(throws_error([&] { export_timeline_gltf(t / "far.glb", *model_, far, 240); }, {"far.glb", "GB"}));
  EXPECT_FALSE(std::filesystem::exists(t / "far.glb"));
  far[1].time = 1e9;
  EXPECT_TRUE(throws_error([&] { export_timeline_gltf(t / "huge.glb", *model_, far, 30); }, {"huge.glb", "at most an hour"}));
}

// A comma-decimal locale changes neither the model file nor the pose document, and both
// read back in it.
TEST_F(ModelFile, ACommaDecimalLocaleChangesNoFile) {
  TempDir t;
  PoseDocument doc;
  doc.controls = control_names(*model_);
  const VectorXd d = model_->train_inputs.row(4).transpose() / 3.0;
  doc.current = d;
  doc.poses.push_back({"third", d});
  doc.keys = {{0.0, VectorXd::Zero(d.size())}, {1.25, d}};
  save_model(t / "c.facerig", *model_);
  save_pose_document(t / "c.json", doc);
  {
    CommaLocale de;
    ASSERT_TRUE(de.ok) << "the de_DE.UTF-8 locale is missing (scripts/install-deps.sh generates it)";
    save_model(t / "de.facerig", *model_);
    save_pose_document(t / "de.json", doc);
    EXPECT_TRUE(assert_near(load_model(t / "de.facerig").pose(d), model_->pose(d), 1e-12));
    const PoseDocument r = load_pose_document(t / "de.json", *model_);
    EXPECT_TRUE(assert_near(r.current, d, 1e-12));
    EXPECT_DOUBLE_EQ(r.keys[1].time, 1.25);
  }
  EXPECT_TRUE(read_text(t / "c.facerig") == read_text(t / "de.facerig"));
  EXPECT_EQ(read_text(t / "c.json"), read_text(t / "de.json"));
}

// Nothing lost: a writer killed with SIGKILL in the middle of saving leaves the previous
// file intact (temporary file in the same folder, flushed, renamed): the model, the pose
// document, the timeline export and a posed mesh.
TEST_F(ModelFile, AWriterKilledMidSaveLeavesTheLastGoodFile) {
  TempDir t;
  const auto path = t / "m.facerig";
  save_model(path, *model_);
  const VectorXd d = model_->train_inputs.row(2).transpose();
  const MatX3 expect = model_->pose(d);
  kill_mid_save(
      6, [&](int) { save_model(path, *model_); },
      [&] {
        const RigModel r = load_model(path);  // never half a file
        EXPECT_TRUE(assert_near(r.pose(d), expect, 1e-9));
      });
  // A killed writer leaves at most its own temporary file, never under the final name,
  // and the next save is unaffected by it.
  save_model(path, *model_);
  EXPECT_NO_THROW(load_model(path));

  PoseDocument doc;
  doc.controls = control_names(*model_);
  doc.current = d;
  for (int k = 0; k < 400; ++k) doc.poses.push_back({"pose " + std::to_string(k), d * (k / 400.0)});
  doc.keys = {{0.0, VectorXd::Zero(d.size())}, {2.0, d}};
  save_pose_document(t / "p.json", doc);
  kill_mid_save(
      4, [&](int) { save_pose_document(t / "p.json", doc); },
      [&] { EXPECT_EQ(load_pose_document(t / "p.json", *model_).poses.size(), 400u); });

  export_timeline_gltf(t / "tl.glb", *model_, doc.keys, 10);
  const int frames = read_mesh(t / "tl.glb").targets.size();
  kill_mid_save(
      4, [&](int) { export_timeline_gltf(t / "tl.glb", *model_, doc.keys, 10); },
      [&] { EXPECT_EQ(static_cast<int>(read_mesh(t / "tl.glb").targets.size()), frames); });

  export_pose(t / "pose.glb", *model_, expect, "m", "a pose");
  kill_mid_save(
      4, [&](int) { export_pose(t / "pose.glb", *model_, expect, "m", "a pose"); },
      [&] { EXPECT_TRUE(assert_near(MatX3(read_mesh(t / "pose.glb").V * 1000.0), expect, 1e-3)); });
}

// The rig for Blender says what the model says: its morph targets and weights rebuild
// RigModel::pose (tolerance 0, as the editor poses) in range, at twice the range and past
// its input bound, and the files hold what docs/rig-format.md promises.
TEST_F(ModelFile, TheExportedRigPosesAsTheModelDoes) {
  Eigen::Index far = 0;
  model_->train_inputs.rowwise().norm().maxCoeff(&far);
  const VectorXd d = model_->train_inputs.row(far).transpose();
  EXPECT_FALSE((model_->bounded_input(3 * d).array() == 3 * d.array()).all());  // 3x: past the bound
  for (double k : {0.0, 0.5, 1.0, 2.0, 3.0})
    EXPECT_TRUE(assert_near(pose_from_rig_terms(*model_, k * d), model_->pose(k * d), 1e-9)) << k << "x";
  TempDir t;
  const auto data = export_rig(t / "rig.glb", *model_, "m.facerig");
  EXPECT_EQ(data, t / "rig.rig.json");
  const Mesh g = read_mesh(t / "rig.glb");
  EXPECT_TRUE(assert_near(MatX3(g.V * 1000.0), model_->base.V, 1e-3));  // metres
  const nlohmann::json j = nlohmann::json::parse(read_text(data));
  EXPECT_EQ(j["format"], "facerig-rig");
  EXPECT_EQ(j["controls"].size(), static_cast<size_t>(model_->num_controls()));
  ASSERT_EQ(j["targets"].size(), g.targets.size());
  EXPECT_EQ(g.targets.size(), 1 + j["controls"][0]["bound_weights"].size() + 3 * model_->num_controls());
  for (size_t i = 0; i < g.targets.size(); ++i) { EXPECT_EQ(j["targets"][i]["name"], g.targets[i].name); }
  const auto& bound = j["weights"]["input_bound"];
  ASSERT_EQ(bound["axes"].size(), static_cast<size_t>(3 * model_->num_controls()));
  ASSERT_EQ(bound["edges"].size(), 2u);
  EXPECT_DOUBLE_EQ(bound["edges"][1][0].get<double>(), model_->input_edges(1, 0));
  // Shape-key values (weight / scale) stay inside Blender's slider range of ±10 at twice the training range.
  const OutputTerms terms = model_->regressor->output_terms();
  const VectorXd w2 = output_weights(terms, 2 * d);
  for (Eigen::Index q = 0; q < w2.size(); ++q) EXPECT_LE(std::abs(w2[q]) / j["targets"][q + 1]["scale"].get<double>(), 10.0) << q;
}

// Posing helpers the editor relies on: mirror partners pair _L with _R both ways, and the
// soft limits bring any pose back inside the training ranges (plus their margin).
TEST_F(ModelFile, MirrorPartnersAndSoftLimits) {
  const auto names = control_names(*model_);
  const auto partner = mirror_partners(*model_);
  ASSERT_EQ(partner.size(), names.size());
  for (size_t k = 0; k < names.size(); ++k) {
    const std::string& n = names[k];
    const bool left = n.size() > 2 && n.compare(n.size() - 2, 2, "_L") == 0;
    const bool right = n.size() > 2 && n.compare(n.size() - 2, 2, "_R") == 0;
    if (!left && !right) continue;
    ASSERT_GE(partner[k], 0) << n;
    EXPECT_EQ(names[partner[k]], n.substr(0, n.size() - 2) + (left ? "_R" : "_L"));
    EXPECT_EQ(partner[partner[k]], static_cast<int>(k));
  }
  const VectorXd inside = model_->train_inputs.row(3).transpose();
  EXPECT_FALSE(extrapolation(*model_, inside).outside);
  EXPECT_TRUE(assert_near(clamp_to_training(*model_, inside, 0), inside, 1e-12));
  const VectorXd far = 10 * inside + VectorXd::Constant(inside.size(), 5.0);
  ASSERT_TRUE(extrapolation(*model_, far).outside);
  for (double margin : {0.0, 2.0}) {
    const Extrapolation e = extrapolation(*model_, clamp_to_training(*model_, far, margin));
    for (double x : e.per_control_mm) EXPECT_LE(x, margin * std::sqrt(3.0) + 1e-9) << margin;  // the margin is per axis
  }
}

// The timeline passes through its keyframes, follows a steady motion exactly between them
// and holds the first and last pose outside its span. (Catmull-Rom: between two equal
// keys it dips by under 1 % when the next key differs; see the README's known limits.)
// Controls are named by group (every candidate in it) or by one candidate marker, mixed
// freely, and come out once each in layout order; a marker that is no candidate is refused.
TEST_F(ModelFile, ControlsAreNamedByGroupOrByOneCandidate) {
  const Layout& L = session_->layout;
  const std::vector<int> lips = controls_from_groups(L, {"lip_corners"});
  ASSERT_EQ(lips.size(), 2u);
  const std::vector<int> mixed = controls_from_groups(L, {"chin", "lip_corners", "lip_corner_L"});
  ASSERT_EQ(mixed.size(), 3u);
  EXPECT_TRUE(std::is_sorted(mixed.begin(), mixed.end()));
  EXPECT_NE(std::find(mixed.begin(), mixed.end(), L.index_of("chin")), mixed.end());
  for (int m : lips) EXPECT_NE(std::find(mixed.begin(), mixed.end(), m), mixed.end());
  EXPECT_EQ(controls_from_groups(L, {"brow_inner_L"}), std::vector<int>{L.index_of("brow_inner_L")});
  for (const std::string bad : {"dense_000", "ref_nose_tip", "no_such"}) {
    ASSERT_GE(bad == "no_such" ? 0 : L.index_of(bad), 0) << bad;
    try {
      controls_from_groups(L, {"lip_corners", bad});
      ADD_FAILURE() << bad << " was taken as a control";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(bad), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("candidate"), std::string::npos) << e.what();
    }
  }
}

TEST(Posing, TimelineThroughItsKeysClampedAtTheEnds) {
  const VectorXd v = (VectorXd(6) << 1, -2, 0.5, 0, 3, -1).finished();
  std::vector<Keyframe> keys;
  for (double t : {0.0, 1.0, 2.0, 3.0}) keys.push_back({t, t * v});
  for (const auto& k : keys) { EXPECT_TRUE(assert_near(sample_timeline(keys, k.time), k.d, 1e-12)) << k.time; }
  EXPECT_TRUE(assert_near(sample_timeline(keys, 1.5), 1.5 * v, 1e-12));  // a steady motion stays steady
  EXPECT_TRUE(assert_near(sample_timeline(keys, -4.0), keys.front().d, 1e-12));
  EXPECT_TRUE(assert_near(sample_timeline(keys, 9.0), keys.back().d, 1e-12));
}

// An animator's hold: two equal keys keep the pose between them exactly, whatever comes
// next, and no segment overshoots its two keys (keys at uneven times, random values).
TEST(Posing, TimelineHoldsBetweenEqualKeysAndNeverOvershoots) {
  const VectorXd a = (VectorXd(3) << 0, 0, 0).finished(), b = (VectorXd(3) << 4, -2, 1).finished();
  const std::vector<Keyframe> hold{{0.0, a}, {1.0, b}, {1.7, b}, {2.0, a}, {4.0, b}};
  for (double t = 1.0; t <= 1.7; t += 0.05) EXPECT_TRUE(assert_near(sample_timeline(hold, t), b, 1e-12)) << t;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> val(-5, 5), gap(0.1, 2.0);
  std::vector<Keyframe> keys;
  double t = 0;
  for (int k = 0; k < 12; ++k, t += gap(rng)) keys.push_back({t, (VectorXd(2) << val(rng), val(rng)).finished()});
  keys[5].d = keys[4].d;  // a hold among them
  for (size_t k = 0; k + 1 < keys.size(); ++k)
    for (double u = 0; u <= 1.0; u += 0.01) {
      const VectorXd x = sample_timeline(keys, keys[k].time + u * (keys[k + 1].time - keys[k].time));
      for (int c = 0; c < 2; ++c) {
        EXPECT_GE(x[c], std::min(keys[k].d[c], keys[k + 1].d[c]) - 1e-9) << k << " " << u;
        EXPECT_LE(x[c], std::max(keys[k].d[c], keys[k + 1].d[c]) + 1e-9) << k << " " << u;
      }
    }
}

// Training stops at its next step once the flag is set (here as it reports its first),
// and a model trained beside a flag keeps no pointer to it.
TEST_F(ModelFile, TrainingStopsAtItsNextStepOnceCancelled) {
  TrainOptions to;
  to.method = Method::SvrFast;
  to.data.use_truth = true;
  std::atomic<bool> stop{false};
  to.cancel = &stop;
  std::vector<std::string> lines;
  const auto controls = controls_from_groups(session_->layout, {"lip_corners"});
  try {
    train_model(*session_, controls, to, [&](const std::string& l) {
      lines.push_back(l);
      stop = true;
    });
    ADD_FAILURE() << "training ran to the end";
  } catch (const Error& e) { EXPECT_NE(std::string(e.what()).find("cancelled"), std::string::npos) << e.what(); }
  EXPECT_EQ(lines.size(), 1u);
  stop = false;
  const RigModel m = train_model(*session_, controls, to);
  EXPECT_EQ(m.regressor->cancel, nullptr);
}

// An evaluation stops between frames once cancelled (the editor's Cancel during a fold's
// posing), and the same options without the flag set evaluate every frame.
TEST_F(ModelFile, AnEvaluationStopsBetweenFramesOnceCancelled) {
  const Sequence& q = session_->sequences[1];
  std::atomic<bool> stop{true};
  EvalOptions eo;
  eo.allow_training_data = true;
  eo.train.cancel = &stop;
  try {
    evaluate_model(*model_, *session_, {q.name}, eo);
    ADD_FAILURE() << "the evaluation ran to the end";
  } catch (const Error& e) { EXPECT_NE(std::string(e.what()).find("cancelled"), std::string::npos) << e.what(); }
  stop = false;
  EXPECT_EQ(evaluate_model(*model_, *session_, {q.name}, eo).frames.size(), q.frames.size());
}

// Past twice the training range along a principal direction of the training inputs, the
// regressor's input grows as the square root of the overshoot; within it, the input is
// taken as given, to the bit, and the skin follows every handle either way (the sample
// person's muzzle: SamplePerson.HandlesPulledWhereNoFrameWentMakeNoMuzzle).
TEST_F(ModelFile, PastTwiceTheTrainingRangeTheModelsInputGrowsAsTheSquareRoot) {
  const RigModel& m = *model_;
  const Eigen::Index n = 3 * m.num_controls();
  ASSERT_EQ(m.input_axes.rows(), n);
  ASSERT_EQ(m.input_edges.cols(), n);
  for (Eigen::Index i = 0; i < m.train_inputs.rows(); ++i) {
    const Eigen::VectorXd d = 1.9 * m.train_inputs.row(i).transpose();
    EXPECT_TRUE((m.bounded_input(d).array() == d.array()).all()) << "frame " << i;
  }
  Eigen::VectorXd d = Eigen::VectorXd::Zero(n);
  for (int k = 0; k < m.num_controls(); ++k) {
    const std::string& name = m.layout.markers[m.controls[k]].name;
    if (name == "lip_corner_L") d.segment<3>(3 * k) << 10, 10, 0;
    if (name == "lip_corner_R") d.segment<3>(3 * k) << -10, 10, 0;
  }
  ASSERT_NEAR(d.norm(), 20, 1e-9);
  // Along each direction: as given within its edge, past it the edge times the square root.
  const Eigen::VectorXd p = m.input_axes.transpose() * d, q = m.input_axes.transpose() * m.bounded_input(d);
  int bounded = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    const double e = m.input_edges(p[k] > 0 ? 0 : 1, k);
    const double want = std::abs(p[k]) <= e ? p[k] : std::copysign(e * std::sqrt(std::abs(p[k]) / e), p[k]);
    EXPECT_NEAR(q[k], want, 1e-9) << "direction " << k;
    bounded += std::abs(p[k]) > e;
  }
  EXPECT_GT(bounded, 0);
  const MatX3 skin = m.bound_points(m.pose(d)) - m.bound_points(m.base.V);
  for (int k = 0; k < m.num_controls(); ++k) EXPECT_LT((skin.row(k).transpose() - d.segment<3>(3 * k)).norm(), 1e-6) << k;
}

// A frame that misses a control's marker still trains the model: that control is read off
// the frame's mesh where the marker sits on the skin, close to what the marker would have said.
TEST_F(ModelFile, AFrameMissingAControlMarkerStillTrains) {
  TempDir t;
  std::filesystem::copy(dir_->path(), t.path(), std::filesystem::copy_options::recursive);
  const Session s = read_session(t.path());
  const auto controls = controls_from_groups(s.layout, {"inner_brows", "cheeks", "lip_corners"});
  DatasetOptions o;
  o.use_truth = true;
  const TrainingSet full = build_training_set(s, controls, o);
  int f = 0, k = 0;  // the control that moves most in a frame of the first take
  for (int i = 0; i < static_cast<int>(s.sequences[0].frames.size()); ++i)
    for (int c = 0; c < static_cast<int>(controls.size()); ++c)
      if (full.X.row(i).segment<3>(3 * c).norm() > full.X.row(f).segment<3>(3 * k).norm()) f = i, k = c;
  MarkerFrame mk = load_markers(s, s.sequences[0].frames[f]);
  mk.seen[controls[k]] = 0;
  write_markers(s.path(s.sequences[0].frames[f].markers), s.layout, mk);
  const TrainingSet ts = build_training_set(s, controls, o);
  ASSERT_EQ(ts.X.rows(), full.X.rows());  // nothing dropped
  EXPECT_EQ(ts.filled_missing, 1);
  EXPECT_EQ(ts.dropped_missing, 0);
  const Eigen::Vector3d marker = full.X.row(f).segment<3>(3 * k), skin = ts.X.row(f).segment<3>(3 * k);
  ASSERT_GT(marker.norm(), 1.0);  // the control moves in that frame
  std::printf("marker %.2f mm, read off the mesh %.2f mm apart\n", marker.norm(), (skin - marker).norm());
  EXPECT_LT((skin - marker).norm(), 0.05 * marker.norm() + 0.4) << skin.transpose() << " against " << marker.transpose();
  for (int c = 0; c < static_cast<int>(controls.size()); ++c)
    if (c != k) { EXPECT_TRUE(ts.X.row(f).segment<3>(3 * c) == full.X.row(f).segment<3>(3 * c)) << c; }
}

// The base mesh is the face at rest: controls at rest give it exactly.
TEST_F(ModelFile, ControlsAtRestGiveTheBase) {
  ASSERT_TRUE(model_->anchored_at_rest);
  const MatX3 V = model_->pose(VectorXd::Zero(3 * model_->num_controls()));
  EXPECT_LT((V - model_->base.V).cwiseAbs().maxCoeff(), 1e-9);
  // And rest is not where every pose goes.
  EXPECT_GT((model_->pose(model_->train_inputs.row(5).transpose()) - model_->base.V).cwiseAbs().maxCoeff(), 0.5);
}

TEST(Posing, AFaceWithinTheNoiseSnapsToRestAndAMovingOneIsLeftAlone) {
  const double tau = 0.4;
  VectorXd still(6), moving(6), between(6);
  still << 0.3, 0.1, 0, -0.2, 0.2, 0.1;  // every control within tau
  moving << 0.3, 0.1, 0, 0, 0.9, 0;      // one past 2 tau: all kept, the small one too
  between << 0.3, 0.1, 0, 0.6, 0, 0;     // the largest at 1.5 tau: scaled by one half
  EXPECT_EQ(snap_to_rest(still, tau).norm(), 0.0);
  EXPECT_TRUE(snap_to_rest(moving, tau) == moving);
  EXPECT_TRUE(assert_near(snap_to_rest(between, tau), VectorXd(0.5 * between), 1e-12));
  // Continuous at both ends of the ramp, and off for tau 0.
  VectorXd a = VectorXd::Zero(3), b = VectorXd::Zero(3);
  a[0] = tau * (1 + 1e-9);
  b[0] = 2 * tau * (1 - 1e-9);
  EXPECT_LT(snap_to_rest(a, tau).norm(), 1e-8);
  EXPECT_NEAR(snap_to_rest(b, tau).norm(), 2 * tau, 1e-8);
  EXPECT_TRUE(snap_to_rest(still, 0.0) == still);
}

// A face at rest poses as the base mesh from its noisy markers (the truth there is the
// base), and a model that takes the controls as measured does not: it adds their noise.
TEST_F(ModelFile, AFaceAtRestPosesAsTheBaseFromItsMarkers) {
  ASSERT_TRUE(model_->denoise_controls);
  ASSERT_GT(model_->marker_noise_mm, 0.1);
  TempDir t;
  save_model(t / "m.facerig", *model_);
  RigModel raw = load_model(t / "m.facerig");
  ASSERT_TRUE(raw.denoise_controls);  // kept in the file
  raw.denoise_controls = false;
  int rest_frames = 0;
  double denoised = 0, measured = 0;
  for (const auto& seq : session_->sequences)
    for (const auto& f : seq.frames) {
      if (f.label != "neutral") continue;
      const MarkerFrame mk = load_markers(*session_, f);
      const MatX3 truth = load_truth(*session_, f).V;
      denoised += (model_->pose_from_markers(mk) - truth).rowwise().norm().mean();
      measured += (raw.pose_from_markers(mk) - truth).rowwise().norm().mean();
      ++rest_frames;
    }
  ASSERT_GE(rest_frames, 2);
  EXPECT_LT(denoised / rest_frames, 0.01);
  EXPECT_GT(measured / rest_frames, 2 * denoised / rest_frames + 0.01);
}

// The regressor learns from the control displacements as pose_markers measures them (head
// frame from the markers alone), not in the head frame training had (here the truth's):
// the same inputs at training and at posing.
TEST_F(ModelFile, TrainsOnTheControlsAsPosingMeasuresThem) {
  ASSERT_EQ(model_->train_inputs.rows(), 20);  // 2 takes x 10 frames, none missing a control
  const MarkerFrame bm = load_base_markers(*session_);
  int i = 0;
  double head_frame_shift = 0;
  for (const auto& seq : session_->sequences)
    for (const auto& f : seq.frames) {
      const MarkerFrame mk = load_markers(*session_, f);
      RigidTransform rigid;
      std::vector<uint8_t> seen;
      const VectorXd d = model_->measure_controls(mk, &rigid, &seen);
      EXPECT_TRUE(assert_near(VectorXd(model_->train_inputs.row(i).transpose()), d, 1e-9)) << seq.name << " frame " << i;
      const RigidTransform truth = RigidTransform::from(*f.rigid);
      for (size_t k = 0; k < model_->controls.size(); ++k) {
        const int c = model_->controls[k];
        const Vec3 in_true_frame = truth.to_base(Vec3(mk.P.row(c))) - Vec3(bm.P.row(c));
        head_frame_shift = std::max(head_frame_shift, (in_true_frame - d.segment<3>(3 * k)).norm());
      }
      ++i;
    }
  EXPECT_GT(head_frame_shift, 1e-3);  // the two frames differ, so the test can tell them apart
}

// Markers that fit a rigid motion worse than the aligner's 4 mm limit (a very strong
// expression) are posed with a warning, not refused; markers in other units are refused.
TEST_F(ModelFile, MarkersPastTheAlignersLimitArePosedWithAWarning) {
  const Frame& f = session_->sequences[0].frames[5];
  const MarkerFrame clean = load_markers(*session_, f);
  const MarkerPose good = model_->pose_markers(clean);
  EXPECT_TRUE(good.warning.empty()) << good.warning;
  MarkerFrame noisy = clean;
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 4.0);
  for (Eigen::Index m = 0; m < noisy.P.rows(); ++m) noisy.P.row(m) += Eigen::RowVector3d(g(rng), g(rng), g(rng));
  AlignResult strict = align_markers(model_->layout, model_->base_markers, noisy, {}, model_->marker_prior);
  ASSERT_FALSE(strict.ok);  // the aligner alone refuses it
  const MarkerPose p = model_->pose_markers(noisy);
  EXPECT_NE(p.warning.find("fit a rigid motion poorly"), std::string::npos) << p.warning;
  EXPECT_TRUE(p.V.allFinite());
  EXPECT_LT((p.rigid.T - good.rigid.T).norm(), 5.0);  // still this head, roughly where it was
  MarkerFrame metres = clean;
  metres.P *= 0.001;
  EXPECT_TRUE(throws_error([&] { model_->pose_markers(metres); }, {"cannot align the markers"}));
}

TEST_F(ModelFile, DamagedTruncatedAndForeignFilesAreRefused) {
  TempDir t;
  save_model(t / "m.facerig", *model_);
  const std::string good = read_text(t / "m.facerig");
  std::string bad = good;
  bad[bad.size() / 2] ^= 0x5A;
  write_text(t / "flip.facerig", bad);
  EXPECT_TRUE(throws_error([&] { load_model(t / "flip.facerig"); }, {"flip.facerig", "checksum"}));
  write_text(t / "cut.facerig", good.substr(0, good.size() / 3));
  EXPECT_TRUE(throws_error([&] { load_model(t / "cut.facerig"); }, {"cut.facerig"}));
  write_mesh(t / "mesh.ply", grid_mesh());
  std::filesystem::copy_file(t / "mesh.ply", t / "foreign.facerig");
  EXPECT_TRUE(throws_error([&] { load_model(t / "foreign.facerig"); }, {"foreign.facerig", "wrong magic"}));
  std::string newer = good;
  newer[12] = 9;
  write_text(t / "newer.facerig", newer);
  EXPECT_TRUE(throws_error([&] { load_model(t / "newer.facerig"); }, {"newer.facerig", "newer"}));
}

// The head in thirds by height follows the layout's own up (brows over the jaw), whatever
// axis the base frame has; every vertex is in one of the marker regions and in one third.
TEST_F(ModelFile, HeadThirdsFollowTheLayoutsUpAndCoverEveryVertexOnce) {
  const Mesh base = load_base_mesh(*session_);
  const MarkerFrame bm = load_base_markers(*session_);
  const Vec3 up = head_up(session_->layout, bm);
  EXPECT_GT(up.y(), 0.95);  // the kit's face is y-up
  const Eigen::Matrix3d R = Eigen::AngleAxisd(1.2, Vec3(0.3, 0.2, 0.9).normalized()).toRotationMatrix();
  MarkerFrame turned = bm;
  turned.P = bm.P * R.transpose();
  EXPECT_LT((head_up(session_->layout, turned) - R * up).norm(), 1e-9);
  Layout no_aus = session_->layout;
  for (auto& g : no_aus.groups) g.action_units.clear();
  EXPECT_EQ(head_up(no_aus, bm), Vec3::UnitY());

  Mesh turned_base = base;
  turned_base.V = base.V * R.transpose();
  for (const Mesh* m : std::vector<const Mesh*>{&base, &turned_base}) {
    const HeadRegions hr = head_regions(*m, session_->layout, m == &base ? bm : turned);
    ASSERT_EQ(hr.names.size(), hr.members.size());
    ASSERT_GE(hr.names.size(), 3u);
    const size_t thirds = hr.names.size() - 3;
    EXPECT_EQ(hr.names[thirds], "top third");
    EXPECT_EQ(hr.names[thirds + 2], "bottom third");
    std::vector<int> in_region(m->num_vertices(), 0), in_third(m->num_vertices(), 0);
    for (size_t g = 0; g < hr.members.size(); ++g)
      for (int v : hr.members[g]) (g < thirds ? in_region : in_third)[v]++;
    for (int v = 0; v < m->num_vertices(); ++v) {
      ASSERT_EQ(in_region[v], 1) << v;
      ASSERT_EQ(in_third[v], 1) << v;
    }
    const Vec3 u = m == &base ? up : Vec3(R * up);
    auto mean_height = [&](size_t g) {
      double h = 0;
      for (int v : hr.members[g]) h += u.dot(Vec3(m->V.row(v)));
      return h / hr.members[g].size();
    };
    EXPECT_GT(mean_height(thirds), mean_height(thirds + 1) + 20);
    EXPECT_GT(mean_height(thirds + 1), mean_height(thirds + 2) + 20);
  }
  // The same vertices in each third, turned or not.
  EXPECT_EQ(head_regions(base, session_->layout, bm).members, head_regions(turned_base, session_->layout, turned).members);
}

// Beside the model, the evaluation measures each frame's own registration in the true head
// frame: a registration that found another head frame but the same surface is exact.
TEST_F(ModelFile, EvaluationMeasuresTheFramesOwnRegistrationInTheTrueHeadFrame) {
  const Sequence& q = session_->sequences[1];
  for (int f = 0; f < static_cast<int>(q.frames.size()); ++f)
    if (f % 2 == 0)
      write_registration(*session_, q.name, f, Vec3::Zero(), Vec3(1.5, -2, 0.7));  // another head frame, the same surface
    else
      write_registration(*session_, q.name, f, Vec3(0.5, 0, 0));  // 0.5 mm off everywhere
  EvalOptions eo;
  eo.allow_training_data = true;
  const EvalReport r = evaluate_model(*model_, *session_, {q.name}, eo);
  std::filesystem::remove_all(session_->dir / "registered");
  ASSERT_EQ(r.registered_frames, static_cast<int>(q.frames.size()));
  const double tol = 1e-4;  // the mesh file keeps single precision
  EXPECT_NEAR(r.registration_mm, 0.25, tol);
  for (const auto& f : r.frames) EXPECT_NEAR(f.registration_mm, f.frame % 2 ? 0.5 : 0.0, tol) << f.frame;
  for (const auto& g : r.per_region) EXPECT_NEAR(g.registration_mm, 0.25, tol) << g.name;
  EXPECT_NE(eval_regions_csv(r).find("registration_truth_mean_mm"), std::string::npos);
  // Without registrations the column is empty, not zero.
  const EvalReport none = evaluate_model(*model_, *session_, {q.name}, eo);
  EXPECT_EQ(none.registered_frames, 0);
  EXPECT_TRUE(std::isnan(none.per_region[0].registration_mm));
}

TEST_F(ModelFile, PosesFromMarkersReproduceTheFace) {
  const Frame& f = session_->sequences[0].frames[7];
  const MatX3 V = model_->pose_from_markers(load_markers(*session_, f));
  const MatX3 truth = load_truth(*session_, f).V;
  const MatX3 base = load_base_mesh(*session_).V;
  const double err = (V - truth).rowwise().norm().mean(), none = (base - truth).rowwise().norm().mean();
  EXPECT_LT(err, 0.5 * none);
  // A missing control is filled in, not a crash and not a collapse.
  MarkerFrame mk = load_markers(*session_, f);
  mk.seen[model_->controls[0]] = 0;
  const MatX3 V2 = model_->pose_from_markers(mk);
  EXPECT_LT((V2 - truth).rowwise().norm().mean(), none);
}

// ===== the control-point search ranks a planted best group first

TEST(Search, RanksThePlantedGroupFirst) {
  TempDir t;
  // Three groups of two candidates. Group "informative" moves with a hidden expression u;
  // the dense markers follow u non-linearly; the other groups move at random.
  Session s;
  s.dir = t.path();
  s.units = "mm";
  Layout& L = s.layout;
  for (const char* r : {"ref_a", "ref_b", "ref_c"}) L.markers.push_back({r, MarkerRole::Reference, ""});
  const char* groups[] = {"noise_a", "informative", "noise_b"};
  for (int g = 0; g < 3; ++g) {
    MarkerGroup mg{groups[g], {}, {}};
    for (int k = 0; k < 2; ++k) {
      mg.markers.push_back(static_cast<int>(L.markers.size()));
      L.markers.push_back({std::string(groups[g]) + "_" + std::to_string(k), MarkerRole::Candidate, groups[g]});
    }
    L.groups.push_back(mg);
  }
  const int nd = 12;
  for (int k = 0; k < nd; ++k) L.markers.push_back({"dense_" + std::to_string(k), MarkerRole::Dense, ""});
  const int nm = static_cast<int>(L.markers.size());
  Mesh base = grid_mesh(8, 10.0);
  write_mesh(t / s.base_mesh, base);
  MarkerFrame bm = MarkerFrame::unseen(nm);
  for (int i = 0; i < nm; ++i) {
    bm.P.row(i) = base.V.row((i * 5) % base.num_vertices());
    bm.seen[i] = 1;
  }
  write_markers(t / s.base_markers, L, bm);
  std::mt19937 rng(12);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int q = 0; q < 2; ++q) {
    Sequence seq;
    seq.name = q ? "test" : "train";
    for (int f = 0; f < (q ? 30 : 80); ++f) {
      const double a = u(rng), b = u(rng);
      MarkerFrame m = bm;
      for (int i = 3; i < nm; ++i) {
        Vec3 d = Vec3::Zero();
        const std::string& g = L.markers[i].group;
        if (g == "informative")
          d = Vec3(3 * a, 3 * b, 0) * (L.markers[i].name.back() == '0' ? 1.0 : -1.0);
        else if (!g.empty())
          d = Vec3(3 * u(rng), 3 * u(rng), 3 * u(rng));
        else
          d = Vec3(2 * std::sin(2 * a + i), 2 * std::cos(1.5 * b - i), a * b);
        m.P.row(i) += d.transpose();
      }
      Frame fr;
      fr.scan = fr.truth = s.base_mesh;
      fr.markers = seq.name + "/" + std::to_string(f) + ".csv";
      Rigid r = Rigid::Zero();
      r.leftCols<3>().setIdentity();
      fr.rigid = r;
      write_markers(t / fr.markers, L, m);
      seq.frames.push_back(fr);
    }
    s.sequences.push_back(seq);
  }
  write_session(s);
  const Session rs = read_session(t.path());
  SearchOptions o;
  o.use_truth = true;
  // The default: stretches of every sequence, each tested by a model trained on the rest.
  const SearchResult blocks = search_controls(rs, o);
  EXPECT_EQ(group_names(rs.layout, blocks.recommended.groups), std::vector<std::string>{"informative"});
  EXPECT_EQ(blocks.test_frames, 110);  // every frame tested once
  // The paper's split by sequence.
  o.train = {"train"};
  o.test = {"test"};
  const SearchResult r = search_controls(rs, o);
  ASSERT_EQ(r.all.size(), 7u);
  EXPECT_EQ(group_names(rs.layout, r.recommended.groups), std::vector<std::string>{"informative"});
  EXPECT_EQ(r.test_frames, 30);
  const std::string csv = search_csv(rs.layout, r);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 8);
  EXPECT_NE(search_chart_svg(r).find("<svg"), std::string::npos);
}

// The paper's trade-off: the fewest points near the minimum, not the minimum itself.
TEST(Search, RecommendsTheFewestPointsWithinTheTolerance) {
  std::vector<Combination> best = {{1, 2, 1.00}, {3, 4, 0.70}, {7, 6, 0.52}, {15, 8, 0.505}, {31, 17, 0.50}, {63, 19, 0.51}};
  EXPECT_EQ(recommend(best, 0.05).points, 6);  // 0.52 <= 1.05 x 0.50
  EXPECT_EQ(recommend(best, 0.0).points, 17);  // the minimum itself
  EXPECT_EQ(recommend(best, 0.5).points, 4);   // 0.70 <= 0.75
  EXPECT_THROW(recommend({}, 0.05), Error);
  // At most 8 points: the best under the cap is 0.505 (8 points), and 6 points are within 5 %.
  EXPECT_EQ(recommend(best, 0.05, 8).points, 6);
  EXPECT_EQ(recommend(best, 0.0, 8).points, 8);
  EXPECT_EQ(recommend(best, 0.0, 1).points, 17);  // nothing fits under the cap: it does not apply
}

namespace {

// Two 12-frame takes (smile, raise both brows) that miss a fifth of their candidate markers.
Session two_takes_missing_markers(const std::filesystem::path& dir) {
  SynthOptions o;
  o.sequences = 2;
  o.frames = 12;
  o.marker_miss_rate = 0.2;
  o.labels = {"smile", "raise both brows"};
  const auto& a = sample_assets();
  synthesize_session(a.model, a.layout, a.markers, dir, o);
  return read_session(dir);
}

}  // namespace

// A frame that misses a candidate is left out only of the combinations that use it, and a
// layout without dense markers cannot be searched (E(H) is measured on them).
TEST(Search, FramesMissingACandidateStayForTheOtherCombinations) {
  TempDir t;
  const Session s = two_takes_missing_markers(t / "s");
  SearchOptions so;
  so.use_truth = true;
  so.train = {s.sequences[0].name};
  so.test = {s.sequences[1].name};
  const SearchResult r = search_controls(s, so);
  EXPECT_EQ(r.train_frames, 12);  // none dropped up front
  const Combination& all = r.all.back();
  int best_single = 0;
  for (const auto& c : r.all)
    if (std::popcount(c.groups) == 1) best_single = std::max(best_single, c.train_frames);
  EXPECT_LT(all.train_frames, best_single);
  // Dense markers turned into references: nothing left to score.
  std::string layout = read_text(t / "s/layout.json");
  for (size_t at; (at = layout.find("\"dense\"")) != std::string::npos;) layout.replace(at, 7, "\"reference\"");
  write_text(t / "s/layout.json", layout);
  EXPECT_THROW(search_controls(read_session(t / "s"), so), Error);
}

// Markers from images miss a few dense markers in nearly every frame. A registered frame
// still trains the search: its unseen dense markers are read off its mesh, and only the
// seen ones score. (Before, no frame had them all and the search refused the session.)
TEST(Search, RegisteredFramesMissingDenseMarkersStillTrain) {
  TempDir t;
  const Session s = two_takes_missing_markers(t / "s");
  // Registrations as register_session writes them, here the truth itself.
  for (const auto& q : s.sequences)
    for (int f = 0; f < static_cast<int>(q.frames.size()); ++f) write_registration(s, q.name, f);
  // Three dense markers lost in every frame, others each time, as cameras lose them.
  const std::vector<int> dense = s.layout.with_role(MarkerRole::Dense);
  std::mt19937 rng(7);
  for (const auto& q : s.sequences)
    for (const auto& f : q.frames) {
      MarkerFrame mk = load_markers(s, f);
      for (int k = 0; k < 3; ++k) mk.seen[dense[rng() % dense.size()]] = 0;
      write_markers(s.path(f.markers), s.layout, mk);
    }
  SearchOptions so;
  so.train = {s.sequences[0].name};
  so.test = {s.sequences[1].name};
  const SearchResult r = search_controls(s, so);
  EXPECT_EQ(r.train_frames, 12);
  int most = 0;  // a frame is left out only of combinations with a candidate it missed
  for (const auto& c : r.all) most = std::max(most, c.train_frames);
  EXPECT_GE(most, 8);
  EXPECT_TRUE(std::isfinite(r.recommended.error_mm));
  EXPECT_LT(r.recommended.error_mm, 1.0);
}

// ===== the prior over the controls, in the model and its files

// The saved model file `saved` with its first `from` replaced by `to` (of the same length:
// the header's size stays), as format `version`, its CRC made good, written to `out`.
static std::filesystem::path rewritten_model(const std::string& saved, const std::string& from, const std::string& to, uint32_t version,
                                             const std::filesystem::path& out) {
  std::string b = saved;
  const size_t at = b.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  EXPECT_EQ(from.size(), to.size());
  if (at != std::string::npos) b.replace(at, from.size(), to);
  std::memcpy(&b[12], &version, 4);
  const uint32_t crc = libdeflate_crc32(0, b.data(), b.size() - 4);
  std::memcpy(&b[b.size() - 4], &crc, 4);
  write_text(out, b);
  return out;
}

TEST_F(ModelFile, ThePriorRoundTripsAndEveryControlGivenPosesAsToday) {
  ASSERT_FALSE(model_->prior.empty());
  ASSERT_FALSE(model_->prior_tried.empty());
  TempDir t;
  save_model(t / "m.facerig", *model_);
  const RigModel r = load_model(t / "m.facerig");
  ASSERT_FALSE(r.prior.empty());
  EXPECT_EQ(r.prior.params().family, model_->prior.params().family);
  EXPECT_EQ(r.prior.params().shrink, model_->prior.params().shrink);
  EXPECT_GT(model_->prior.params().novelty_poses, 0.0);  // how a novel query is pulled back, kept
  EXPECT_EQ(r.prior.params().novelty_poses, model_->prior.params().novelty_poses);
  EXPECT_EQ(r.prior.params().quiet_3d, model_->prior.params().quiet_3d);  // which controls tell too little, kept
  EXPECT_EQ(r.prior.params().quiet_plane, model_->prior.params().quiet_plane);
  EXPECT_EQ(r.prior.params().quiet_3d.size(), model_->controls.size());
  // What each control does not tell the others across takes (the session has several), kept.
  EXPECT_EQ(model_->prior.params().untold_3d.size(), 3 * model_->controls.size() * model_->controls.size());  // a coordinate each
  EXPECT_EQ(r.prior.params().untold_3d, model_->prior.params().untold_3d);
  EXPECT_EQ(r.prior.params().untold_plane, model_->prior.params().untold_plane);
  EXPECT_EQ(model_->prior.params().untold_pair_3d.size(), 3 * model_->controls.size() * model_->controls.size());  // and the pairs'
  EXPECT_EQ(r.prior.params().untold_pair_3d, model_->prior.params().untold_pair_3d);
  EXPECT_EQ(r.prior.params().untold_pair_plane, model_->prior.params().untold_pair_plane);
  EXPECT_EQ(r.prior.params().mirror, model_->prior.params().mirror);
  const auto given = parse_given_controls(r, "lip_corner_L:xy,lip_corner_R");
  const VectorXd x = model_->train_inputs.row(5).transpose();
  EXPECT_TRUE(assert_near(r.complete(given_constraints(given, x)), model_->complete(given_constraints(given, x)), 1e-12));
  EXPECT_NE(describe_model(t / "m.facerig").find("prior:"), std::string::npos);
  ASSERT_NE(r.prior.params().family, PriorFamily::Linear);  // a local family, whose pull-back info names
  EXPECT_NE(describe_model(t / "m.facerig").find("nearer rest far from every training pose"), std::string::npos);
  // Every control given in 3D: exactly what posing from all the markers gives.
  std::vector<GivenAxes> all;
  for (int k = 0; k < model_->num_controls(); ++k) all.push_back({k, 7});
  const MarkerFrame mk = load_markers(*session_, session_->sequences[1].frames[6]);
  EXPECT_TRUE(assert_near(model_->pose_markers_given(mk, all).V, model_->pose_markers(mk).V, 1e-9));
  // Some given, the others at rest: the others are exactly at rest.
  const MarkerPose rest = model_->pose_markers_given(mk, given, false);
  for (int k = 0; k < model_->num_controls(); ++k) {
    if (model_->layout.markers[model_->controls[k]].name.rfind("lip_corner", 0) != 0) { EXPECT_EQ(rest.d.segment<3>(3 * k).norm(), 0.0); }
  }
}

// An evaluation given some controls says, per frame and control, what was given, what the
// prior completed, and what every marker says: the given axes are the markers' own, the
// others the completion's.
TEST_F(ModelFile, AnEvaluationGivenSomeControlsWritesWhatTheCompletionGuessed) {
  const Sequence& q = session_->sequences[1];
  const EvalReport r = evaluate_given("lip_corner_L:xy,lip_corner_R");
  const int nc = model_->num_controls();
  ASSERT_EQ(r.control_names.size(), static_cast<size_t>(nc));
  ASSERT_EQ(r.given_axes.size(), static_cast<size_t>(nc));
  ASSERT_FALSE(r.frames.empty());
  int moved_others = 0, given_checked = 0;
  for (int k = 0; k < nc; ++k) {
    const std::string& name = r.control_names[k];
    EXPECT_EQ(name, model_->layout.markers[model_->controls[k]].name);
    EXPECT_EQ(r.given_axes[k], name == "lip_corner_L" ? 3 : name == "lip_corner_R" ? 7 : 0) << name;
    for (const EvalFrame& f : r.frames) {
      ASSERT_EQ(f.completed_d.size(), 3 * nc);
      ASSERT_EQ(f.markers_d.size(), 3 * nc);
      // Motions within twice the markers' noise ramp towards rest, by the largest control
      // of what is read (the given ones, or all): past that both read the markers as they are.
      double largest_given = 0;
      for (int g = 0; g < nc; ++g)
        if (r.given_axes[g]) largest_given = std::max(largest_given, f.markers_d.segment<3>(3 * g).norm());
      for (int a = 0; a < 3; ++a) {
        const double c = f.completed_d[3 * k + a], m = f.markers_d[3 * k + a];
        if (r.given_axes[k] & (1 << a)) {
          if (largest_given >= 2 * model_->control_noise_mm()) {
            EXPECT_NEAR(c, m, 1e-9) << name << " axis " << a << " frame " << f.frame;
            ++given_checked;
          }
        } else if (std::abs(c) > 1e-6) {
          ++moved_others;
        }
      }
    }
  }
  EXPECT_GT(given_checked, 0);
  EXPECT_GT(moved_others, 0);  // the completion moved what was not given
  const std::string csv = eval_controls_csv(r);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + static_cast<long>(r.frames.size()) * nc);
  EXPECT_NE(csv.find(",lip_corner_L,xy,"), std::string::npos);
  EXPECT_NE(csv.find(",lip_corner_R,xyz,"), std::string::npos);
  // Without --only there is nothing to say: the header alone.
  EvalOptions plain_options;
  plain_options.allow_training_data = true;
  const EvalReport plain = evaluate_model(*model_, *session_, {q.name}, plain_options);
  const std::string header_only = eval_controls_csv(plain);
  EXPECT_EQ(std::count(header_only.begin(), header_only.end(), '\n'), 1);
}

// The own take's prior (a reference, bench/prior_bound.sh) completes each frame by the
// model's prior family learnt on every other frame of the evaluated take, from what every
// marker gives, without the training takes' flags; the frame itself is not among them.
TEST_F(ModelFile, AnOwnTakePriorCompletesEachFrameFromTheTakesOtherFrames) {
  const Sequence& q = session_->sequences[1];
  const std::string spec = "lip_corner_L:xy,lip_corner_R:xy";
  const EvalReport model_prior = evaluate_given(spec), own = evaluate_given(spec, true);
  ASSERT_EQ(own.frames.size(), q.frames.size());
  ASSERT_EQ(model_prior.frames.size(), q.frames.size());
  PriorParams params = model_->prior.params();
  params.quiet_3d = params.quiet_plane = params.untold_3d = params.untold_plane = {};
  params.untold_pair_3d = params.untold_pair_plane = {};
  double apart = 0;
  for (size_t k = 0; k < own.frames.size(); ++k) {
    MatrixXd others(static_cast<Eigen::Index>(own.frames.size() - 1), 3 * model_->num_controls());
    for (size_t j = 0, r = 0; j < own.frames.size(); ++j)
      if (j != k) others.row(static_cast<Eigen::Index>(r++)) = own.frames[j].markers_d.transpose();
    const ControlPrior prior(others, params);
    const MarkerFrame mk = load_markers(*session_, q.frames[own.frames[k].frame]);
    EXPECT_TRUE(
        assert_near(own.frames[k].completed_d, model_->pose_markers_given(mk, parse_given_controls(*model_, spec), true, &prior).d, 1e-9))
        << "frame " << k;
    apart = std::max(apart, (own.frames[k].completed_d - model_prior.frames[k].completed_d).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(apart, 0.01);  // not the model's own prior
  // The references beside it are the model's: the others at rest and every control given.
  EXPECT_DOUBLE_EQ(own.overall.at_rest.scan_median_mm, model_prior.overall.at_rest.scan_median_mm);
  EXPECT_DOUBLE_EQ(own.overall.all_given.scan_median_mm, model_prior.overall.all_given.scan_median_mm);
}

// Format 7 kept what a control does not tell the others a control by a control, and nothing
// for pairs given together: such a file loads with each flag on every coordinate of its
// control and no pair flags (a pair given together told what either of it told). Format 8
// with flags a control by a control is refused, naming them.
TEST_F(ModelFile, AFormat7PriorLoadsItsFlagsOnEveryCoordinateAndNoPairFlags) {
  const ControlPrior kept = model_->prior;
  const size_t n = model_->controls.size();
  const MatrixXd samples = snap_to_rest(model_->train_inputs, model_->control_noise_mm());
  PriorParams none = kept.params();
  none.untold_3d.clear();
  none.untold_plane.clear();
  none.untold_pair_3d.clear();
  none.untold_pair_plane.clear();
  none.mirror.clear();
  // A control that tells another something: given in 3D at a training frame, it completes it.
  const VectorXd x = model_->train_inputs.row(9).transpose();
  size_t k0 = n, j0 = n;
  for (size_t k = 0; k < n && k0 == n; ++k)
    for (size_t j = 0; j < n && k0 == n; ++j)
      if (j != k && ControlPrior(samples, none).complete(given_constraints({{static_cast<int>(k), 7}}, x)).segment<3>(3 * j).norm() > 0.05)
        k0 = k, j0 = j;
  ASSERT_LT(k0, n);
  PriorParams p7 = none;
  p7.untold_3d.assign(n * n, 0);
  p7.untold_3d[k0 * n + j0] = 1;
  p7.untold_plane = p7.untold_3d;
  model_->prior = ControlPrior(samples, p7);
  TempDir t;
  save_model(t / "m8.facerig", *model_);
  model_->prior = kept;
  const std::string saved = read_text(t / "m8.facerig");
  const RigModel old = load_model(rewritten_model(saved, "\"untold_3d\"", "\"untold_3d\"", 7, t / "v7.facerig"));
  EXPECT_EQ(old.file_format, 7);
  const PriorParams& q = old.prior.params();
  ASSERT_EQ(q.untold_3d.size(), 3 * n * n);
  for (size_t k = 0; k < n; ++k)
    for (size_t c = 0; c < 3 * n; ++c) EXPECT_EQ(q.untold_3d[k * 3 * n + c], k == k0 && c / 3 == j0) << k << " " << c;
  EXPECT_EQ(q.untold_plane, q.untold_3d);
  EXPECT_TRUE(q.untold_pair_3d.empty());
  EXPECT_EQ(old.complete(given_constraints({{static_cast<int>(k0), 7}}, x)).segment<3>(3 * j0).norm(), 0.0);
  EXPECT_TRUE(throws_error([&] { load_model(t / "m8.facerig"); }, {"m8.facerig", "prior.untold_3d"}));
}

// Format 4 said only whether the guess is shrunk (true: by the share explained); such a
// file loads with that shrink, and a shrink this facerig does not know is refused.
TEST_F(ModelFile, APriorsShrinkFromAnOlderFileLoadsAndAnUnknownOneIsRefused) {
  const ControlPrior kept = model_->prior;
  PriorParams p = kept.params();
  p.family = PriorFamily::Local;
  p.bandwidth_mm = 0.75;
  p.shrink = PriorShrink::Share;
  p.untold_3d.clear();  // formats 4 and 5 had no word of what a control does not tell
  p.untold_plane.clear();
  p.untold_pair_3d.clear();
  p.untold_pair_plane.clear();
  const ControlPrior share(snap_to_rest(model_->train_inputs, model_->control_noise_mm()), p);
  model_->prior = share;
  TempDir t;
  save_model(t / "m.facerig", *model_);
  model_->prior = kept;
  const std::string saved = read_text(t / "m.facerig");
  auto rewrite = [&](const std::string& shrink, uint32_t version, const std::string& name) {
    return rewritten_model(saved, "\"shrink\":\"share\"", "\"shrink\":" + shrink, version, t / name);
  };
  const RigModel old = load_model(rewrite("true   ", 4, "v4.facerig"));
  EXPECT_EQ(old.prior.params().shrink, PriorShrink::Share);
  EXPECT_EQ(old.file_format, 4);  // info says the file's own format, not this facerig's
  EXPECT_NE(describe_model(t / "v4.facerig").find("(format 4,"), std::string::npos);
  EXPECT_NE(describe_model(t / "m.facerig").find("(format " + std::to_string(kModelFormatVersion) + ","), std::string::npos);
  const auto given = parse_given_controls(old, "cheek_L,cheek_R");
  const VectorXd x = model_->train_inputs.row(7).transpose();
  EXPECT_TRUE(assert_near(old.complete(given_constraints(given, x)), share.complete(given_constraints(given, x)), 1e-12));
  EXPECT_TRUE(throws_error([&] { load_model(rewrite("\"shave\"", 5, "bad.facerig")); }, {"bad.facerig", "prior.shrink", "shave"}));
}

TEST_F(ModelFile, BadGivenControlsAndAModelWithoutAPriorAreRefused) {
  EXPECT_TRUE(throws_error([&] { parse_given_controls(*model_, "lip_corner_L,nose_tip_X"); }, {"only", "nose_tip_X"}));
  EXPECT_TRUE(throws_error([&] { parse_given_controls(*model_, "lip_corner_L:xw"); }, {"only", "x, y and z"}));
  EXPECT_TRUE(throws_error([&] { parse_given_controls(*model_, " , "); }, {"only", "at least one"}));
  EXPECT_TRUE(throws_error([&] { parse_given_controls(*model_, "lip_corner_L:"); }, {"only", "no axis"}));
  TempDir t;
  save_model(t / "m.facerig", *model_);
  RigModel old = load_model(t / "m.facerig");
  old.prior = ControlPrior();  // as models trained before the prior have it
  save_model(t / "old.facerig", old);
  const RigModel r = load_model(t / "old.facerig");
  EXPECT_TRUE(r.prior.empty());
  EXPECT_TRUE(throws_error([&] { r.complete(ControlConstraints{}); }, {"prior", "retrain"}));
  const MarkerFrame mk = load_markers(*session_, session_->sequences[0].frames[3]);
  EXPECT_TRUE(throws_error([&] { r.pose_markers_given(mk, parse_given_controls(r, "lip_corner_L")); }, {"prior"}));
  EXPECT_TRUE(assert_near(r.pose_markers(mk).V, model_->pose_markers(mk).V, 1e-9));  // otherwise as today
}

TEST_F(ModelFile, PoseDocumentsKeepPinsAndOlderOnesLoadPinned) {
  TempDir t;
  PoseDocument doc;
  doc.controls = control_names(*model_);
  doc.current = model_->train_inputs.row(4).transpose();
  doc.pins.assign(model_->num_controls(), 0);
  doc.pins[0] = 7;
  doc.pins[1] = 3;
  save_pose_document(t / "p.json", doc);
  EXPECT_EQ(load_pose_document(t / "p.json", *model_).pins, doc.pins);
  // Pinned axes stay; the free ones follow the prior over the pinned.
  const VectorXd d = complete_pins(*model_, doc.current, doc.pins);
  EXPECT_TRUE(assert_near(VectorXd(d.head<5>()), VectorXd(doc.current.head<5>()), 1e-9));
  EXPECT_TRUE(assert_near(d, model_->complete(given_constraints(pinned_axes(doc.pins), doc.current)), 1e-12));
  nlohmann::json j = nlohmann::json::parse(read_text(t / "p.json"));
  j.erase("pins");
  write_text(t / "old.json", j.dump());
  const PoseDocument old = load_pose_document(t / "old.json", *model_);
  EXPECT_EQ(old.pins, std::vector<int>(model_->num_controls(), 7));
  EXPECT_TRUE(assert_near(complete_pins(*model_, old.current, old.pins), old.current, 0));  // all pinned: as saved
  j["pins"] = {"xq"};
  write_text(t / "bad.json", j.dump());
  EXPECT_TRUE(throws_error([&] { load_pose_document(t / "bad.json", *model_); }, {"bad.json", "pins"}));
}
