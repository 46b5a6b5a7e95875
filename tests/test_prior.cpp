// The prior over the controls (core/model/prior.h): what is given stays given, rest
// completes to rest, a relation the data holds is learnt (a non-linear one by the local
// family, chosen by the cross validation), and a drag past the data keeps growing, slower
// than the drag.
#include <algorithm>
#include <random>

#include "core/model/prior.h"
#include "test_util.h"

using namespace facerig;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

// Two controls (6 coordinates). Expressions of strength t in [0, 10] mm: a "smile" lifts
// control 0 (+y) and moves control 1 out (+x) by 0.8 t; a "frown" lowers control 0 (-y)
// and moves control 1 out by 0.3 t. No straight line through rest holds both: the
// smile's and the frown's control 1 move the same way while control 0 moves opposite ways.
MatrixXd two_expressions(int frames, unsigned seed, std::vector<int>* fold, std::vector<std::string>* labels) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 10);
  std::normal_distribution<double> noise(0, 0.05);
  MatrixXd X = MatrixXd::Zero(frames, 6);
  for (int i = 0; i < frames; ++i) {
    const bool smile = i % 2 == 0;
    const double t = u(rng);
    X(i, 1) = smile ? t : -t;
    X(i, 3) = (smile ? 0.8 : 0.3) * t;
    for (int j = 0; j < 6; ++j) X(i, j) += noise(rng);
    if (fold) fold->push_back(i % 5);
    if (labels) labels->push_back(smile ? "smile" : "frown");
  }
  return X;
}

ControlConstraints given_y0(double y) {
  ControlConstraints c;
  c.add_axis(2, 0, 1, y);
  return c;
}

// Three takes of 100 frames, one label ("open") and five folds across them, as the whole-take
// cross validation sees a session whose takes share an expression. Each frame draws a
// strength s uniformly in [lo, hi); fill(X, frame, take, s, draw) sets its coordinates (draw()
// gives another such strength), and every coordinate then gets 0.05 mm of noise.
struct ThreeTakes {
  MatrixXd X;
  std::vector<int> fold, take;
  std::vector<std::string> labels;
};

template <class Fill>
ThreeTakes three_takes(unsigned seed, int coordinates, double lo, double hi, Fill fill) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> strength(lo, hi);
  std::normal_distribution<double> noise(0, 0.05);
  const int per_take = 100;
  ThreeTakes out{MatrixXd::Zero(3 * per_take, coordinates), {}, {}, {}};
  for (Eigen::Index i = 0; i < out.X.rows(); ++i) {
    const int t = static_cast<int>(i / per_take);
    const double s = strength(rng);
    fill(out.X, i, t, s, [&] { return strength(rng); });
    for (int j = 0; j < coordinates; ++j) out.X(i, j) += noise(rng);
    out.fold.push_back(static_cast<int>(i % 5));
    out.take.push_back(t);
    out.labels.emplace_back("open");
  }
  return out;
}

}  // namespace

TEST(Prior, GivenCoordinatesStayExactlyAsGivenAndRestCompletesToRest) {
  const MatrixXd X = two_expressions(200, 1, nullptr, nullptr);
  for (PriorFamily f : {PriorFamily::Linear, PriorFamily::Local}) {
    const ControlPrior prior(X, {f, 1.0, 0.0, 0.01, PriorShrink::Share, 0, {}, {}, {}, {}, {}, {}, {}});
    ControlConstraints c;
    c.add_axis(2, 0, 0, 1.5);
    c.add_direction(2, 1, Eigen::Vector3d(1, 1, 0), -2.0);  // a drag's screen axis, not a head axis
    const VectorXd d = prior.complete(c);
    EXPECT_NEAR(d[0], 1.5, 1e-9) << to_string(f);
    EXPECT_NEAR((d[3] + d[4]) / std::sqrt(2.0), -2.0, 1e-9) << to_string(f);
    EXPECT_LT(prior.complete(given_y0(0.0)).norm(), 1e-9) << to_string(f);  // given at rest: all at rest
  }
  EXPECT_LT(ControlPrior(X, {}).complete(ControlConstraints{}).norm(), 1e-12);  // nothing given: rest
}

TEST(Prior, TheLocalFamilyLearnsWhatNoStraightLineHoldsAndTheSearchPicksIt) {
  std::vector<int> fold;
  std::vector<std::string> labels;
  const MatrixXd X = two_expressions(300, 2, &fold, &labels);
  const ControlPrior linear(X, {PriorFamily::Linear, 0, 1, 0.01, PriorShrink::None, 0, {}, {}, {}, {}, {}, {}, {}});
  const ControlPrior local(X, {PriorFamily::Local, 1.0, 0.0, 0.01, PriorShrink::None, 0, {}, {}, {}, {}, {}, {}, {}});
  // Smile at 6 mm: control 1 out by 4.8 mm; frown at 6 mm: out by 1.8 mm.
  EXPECT_NEAR(local.complete(given_y0(6))[3], 4.8, 0.3);
  EXPECT_NEAR(local.complete(given_y0(-6))[3], 1.8, 0.3);
  const double linear_err = std::abs(linear.complete(given_y0(6))[3] - 4.8) + std::abs(linear.complete(given_y0(-6))[3] - 1.8);
  EXPECT_GT(linear_err, 2.0);  // one line through rest cannot send both out
  const PriorFit fit = learn_control_prior(X, fold, labels, {-1, -1}, 0.05);
  ASSERT_EQ(fit.tried.front().params.family, PriorFamily::Linear);  // the floor is always measured
  EXPECT_NE(fit.prior.params().family, PriorFamily::Linear);
  EXPECT_LT(fit.tried[fit.chosen].relative_error, 0.5 * fit.tried.front().relative_error);
  EXPECT_NEAR(fit.prior.complete(given_y0(6))[3], 4.8, 0.4);
}

// Learning stops between candidates once cancelled (the editor's Cancel during training),
// and learns as before with the flag clear.
TEST(Prior, LearningStopsOnceCancelled) {
  std::vector<int> fold;
  std::vector<std::string> labels;
  const MatrixXd X = two_expressions(300, 2, &fold, &labels);
  std::atomic<bool> stop{true};
  try {
    learn_control_prior(X, fold, labels, {-1, -1}, 0.05, 0, {}, {}, &stop);
    ADD_FAILURE() << "the prior was learnt to the end";
  } catch (const Error& e) { EXPECT_NE(std::string(e.what()).find("cancelled"), std::string::npos) << e.what(); }
  stop = false;
  const PriorFit plain = learn_control_prior(X, fold, labels, {-1, -1}, 0.05);
  const PriorFit flagged = learn_control_prior(X, fold, labels, {-1, -1}, 0.05, 0, {}, {}, &stop);
  EXPECT_EQ(flagged.chosen, plain.chosen);
  EXPECT_EQ(flagged.tried.size(), plain.tried.size());
}

TEST(Prior, ADragPastTheTrainingRangeKeepsGrowingAlongWhatWasLearnt) {
  std::vector<int> fold;
  std::vector<std::string> labels;
  const MatrixXd X = two_expressions(300, 3, &fold, &labels);
  const PriorFit fit = learn_control_prior(X, fold, labels, {-1, -1}, 0.05);
  double last = 0;
  for (double y : {5.0, 10.0, 15.0, 20.0, 30.0}) {  // the data ends at 10 mm
    const double out = fit.prior.complete(given_y0(y))[3];
    EXPECT_GT(out, last + 1.0) << "at " << y << " mm";  // grows with the drag, never stops at the last frame
    // Along the smile's direction: as learnt within the data; past its edge (10 mm) as the
    // square root of the overshoot, slower than the drag.
    const double expect = y <= 10 ? 0.8 * y : 8.0 * std::sqrt(y / 10);
    EXPECT_NEAR(out, expect, 0.12 * expect) << "at " << y << " mm";
    last = out;
  }
}

TEST(Prior, GivenAxesParseAndTheProbesCoverEveryControlAndPair) {
  const auto probes = prior_probe_sets(4, {1, 0, -1, -1});
  EXPECT_EQ(probes.size(), 2u * (4 + 1));  // 3D and front view: 4 alone, 1 pair
  VectorXd d(12);
  for (int i = 0; i < 12; ++i) d[i] = i + 1;
  const std::vector<GivenAxes> given = {{1, 3}, {3, 4}};  // control 1 x y; control 3 z
  const ControlConstraints c = given_constraints(given, d);
  ASSERT_EQ(c.rows(), 3);
  EXPECT_DOUBLE_EQ(c.z[0], 4);
  EXPECT_DOUBLE_EQ(c.z[1], 5);
  EXPECT_DOUBLE_EQ(c.z[2], 12);
  const VectorXd only = only_given(given, d);
  EXPECT_DOUBLE_EQ(only.sum(), 4 + 5 + 12);
}

// What the takes' performers did by habit (the brows drop as the lower lip does in two takes
// and rise in the third) is not what the face does: with whole takes held out, completing that control
// from the given one leaves over kUntoldLoss times the error of rest, so it stays at rest; what every take
// agrees on (control 1 follows control 0) is still completed, and without takes nothing
// is marked.
TEST(Prior, WhatATakesHabitTellsStaysAtRest) {
  const auto [X, fold, take, labels] = three_takes(21, 9, 0, 6, [](MatrixXd& X, Eigen::Index i, int t, double s, auto&&) {
    X(i, 0) = s;
    X(i, 3) = 0.8 * s;                    // every take: control 1 follows control 0
    X(i, 6) = (t == 2 ? 0.6 : -0.6) * s;  // each take's habit: control 2 drops with it, or rises
  });
  const PriorFit fit = learn_control_prior(X, fold, labels, {-1, -1, -1}, 0.05, 0, {}, take);
  const PriorParams& p = fit.prior.params();
  ASSERT_EQ(p.untold_3d.size(), 27u);  // a control by a coordinate
  ASSERT_EQ(p.untold_plane.size(), 27u);
  EXPECT_TRUE(p.untold_3d[0 * 9 + 6]);  // control 0 given: control 2's x untold
  EXPECT_TRUE(p.untold_plane[0 * 9 + 6]);
  EXPECT_FALSE(p.untold_3d[0 * 9 + 3]);  // control 1's x told
  EXPECT_FALSE(p.untold_plane[0 * 9 + 3]);
  ControlConstraints c;
  for (int a = 0; a < 3; ++a) c.add_axis(3, 0, a, a == 0 ? 4.0 : 0.0);
  const VectorXd d = fit.prior.complete(c);
  EXPECT_NEAR(d[3], 3.2, 0.4);  // told: completed
  EXPECT_EQ(d[6], 0.0);         // untold: at rest
  // The same prior without what the takes said guesses the habit.
  PriorParams told = p;
  told.untold_3d.clear();
  told.untold_plane.clear();
  EXPECT_GT(std::abs(ControlPrior(X, told).complete(c)[6]), 0.3);
  EXPECT_TRUE(learn_control_prior(X, fold, labels, {-1, -1, -1}, 0.05).prior.params().untold_3d.empty());  // no takes: none
  // A take per expression (a scripted session): no take shows another's, so holding one out
  // says only that its expression is unseen, and nothing is marked.
  std::vector<std::string> own(labels.size());
  for (size_t i = 0; i < own.size(); ++i) own[i] = "family " + std::to_string(take[i]);
  const PriorParams q = learn_control_prior(X, fold, own, {-1, -1, -1}, 0.05, 0, {}, take).prior.params();
  EXPECT_EQ(std::count(q.untold_3d.begin(), q.untold_3d.end(), 1) + std::count(q.untold_plane.begin(), q.untold_plane.end(), 1), 0);
  // Unlabelled frames (the capture format's labels are optional) do not say whether the
  // takes share their expressions: nothing is marked either.
  const std::vector<std::string> none(labels.size());
  EXPECT_TRUE(learn_control_prior(X, fold, none, {-1, -1, -1}, 0.05, 0, {}, take).prior.params().untold_3d.empty());
}

// Each of a mirrored pair alone can tell a control that the pair together does not: here
// only control 0 carries the takes' habit (control 2 drops with it, or rises), and its
// partner 1 moves on its own, so 1 alone leaves 2 near rest and is not marked. Given
// together, the pair completes 2 from 0's habit: the pair's own probes mark it, and it stays
// at rest, where "told when either tells" guessed the habit. A pair given unalike (one in
// 3D, one in x, y) is counted control by control.
TEST(Prior, WhatAMirroredPairGivenTogetherDoesNotTellStaysAtRest) {
  // Strengths either way: what 1 alone says of 2 averages out.
  const auto [X, fold, take, labels] = three_takes(22, 12, -6, 6, [](MatrixXd& X, Eigen::Index i, int t, double s, auto&& draw) {
    X(i, 0) = s;
    X(i, 3) = draw();                     // the partner: on its own
    X(i, 6) = (t == 2 ? 0.6 : -0.6) * s;  // each take's habit, with control 0
    X(i, 9) = 0.8 * s;                    // every take: control 3 follows control 0
  });
  const PriorFit fit = learn_control_prior(X, fold, labels, {1, 0, -1, -1}, 0.05, 0, {}, take);
  const PriorParams& p = fit.prior.params();
  ASSERT_EQ(p.untold_pair_3d.size(), 48u);
  ASSERT_EQ(p.mirror, (std::vector<int>{1, 0, -1, -1}));
  EXPECT_TRUE(p.untold_3d[0 * 12 + 6]);   // control 2's x
  EXPECT_FALSE(p.untold_3d[1 * 12 + 6]);  // the partner alone: told (it tells nothing wrong)
  EXPECT_TRUE(p.untold_pair_3d[0 * 12 + 6]);
  const auto pair = [](int mask1) {
    ControlConstraints c;
    for (int a = 0; a < 3; ++a) c.add_axis(4, 0, a, a == 0 ? 4.0 : 0.0);
    for (int a = 0; a < 3; ++a)
      if (mask1 & (1 << a)) c.add_axis(4, 1, a, a == 0 ? 2.0 : 0.0);
    return c;
  };
  EXPECT_EQ(fit.prior.complete(pair(7))[6], 0.0);                    // together: at rest
  PriorParams either = p;                                            // as files before format 8 read: told where either tells
  either.untold_pair_3d.clear();
  either.untold_pair_plane.clear();
  EXPECT_GT(std::abs(ControlPrior(X, either).complete(pair(7))[6]), 0.3);
  EXPECT_GT(std::abs(fit.prior.complete(pair(3))[6]), 0.3);  // unalike: control by control, 1 in x, y tells it
}

// A control that moves on its own (uncorrelated with the others, as brows in takes that
// never raise them with the mouth) tells the others nothing: the cross validation marks it
// quiet, and given alone it leaves them at rest instead of a guess; given with one that
// tells, the others are completed as before.
TEST(Prior, AControlThatTellsNothingLeavesTheOthersAtRest) {
  std::vector<int> fold;
  std::vector<std::string> labels;
  const MatrixXd two = two_expressions(300, 4, &fold, &labels);
  MatrixXd X(two.rows(), 9);
  std::mt19937 rng(9);
  std::normal_distribution<double> alone(0, 3.0);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    X.row(i).head(6) = two.row(i);
    for (int j = 6; j < 9; ++j) X(i, j) = alone(rng);
  }
  const PriorFit fit = learn_control_prior(X, fold, labels, {-1, -1, -1}, 0.05);
  const PriorParams& p = fit.prior.params();
  ASSERT_EQ(p.quiet_3d.size(), 3u);
  ASSERT_EQ(p.quiet_plane.size(), 3u);
  EXPECT_FALSE(p.quiet_3d[0]);
  EXPECT_FALSE(p.quiet_plane[0]);
  EXPECT_TRUE(p.quiet_3d[2]);
  EXPECT_TRUE(p.quiet_plane[2]);
  ControlConstraints quiet;
  quiet.add_axis(3, 2, 0, 2.0);
  quiet.add_axis(3, 2, 1, -1.0);
  const VectorXd d = fit.prior.complete(quiet);
  EXPECT_NEAR(d[6], 2.0, 1e-12);
  EXPECT_NEAR(d[7], -1.0, 1e-12);
  EXPECT_EQ((d.head(6).array() == 0).count(), 6);  // the others exactly at rest
  EXPECT_NEAR(d[8], 0.0, 1e-12);
  ControlConstraints with_one_that_tells = quiet;
  with_one_that_tells.add_axis(3, 0, 1, 6.0);  // a smile
  EXPECT_NEAR(fit.prior.complete(with_one_that_tells)[3], 4.8, 0.5);
  // Without the marks (a model file from before they were kept) it guesses as before.
  PriorParams unmarked = p;
  unmarked.quiet_3d.clear();
  unmarked.quiet_plane.clear();
  EXPECT_GT(ControlPrior(X, unmarked).complete(quiet).head(6).norm(), 0.0);
}

// The cross validation counts an error in the controls as it shows on the face: through
// the training's own linear map from the controls to the face's motion, eᵀ M e is the mean
// squared vertex error of e. A coordinate that moves many vertices weighs more than one
// that moves few.
TEST(Prior, TheFaceMetricWeighsAControlErrorByTheVerticesItMoves) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g(0, 2.0);
  const int frames = 120, controls = 6, vertices = 40;
  MatrixXd X(frames, controls), J(3 * vertices, controls);
  for (Eigen::Index i = 0; i < X.size(); ++i) X.data()[i] = g(rng);
  for (Eigen::Index i = 0; i < J.size(); ++i) J.data()[i] = g(rng) * 0.1;
  J.col(2) *= 10;  // coordinate 2 moves the face ten times as much
  const MatrixXd M = face_metric(X, X * J.transpose(), 1e-6);
  ASSERT_EQ(M.rows(), controls);
  VectorXd e(controls);
  for (int trial = 0; trial < 5; ++trial) {
    for (int j = 0; j < controls; ++j) e[j] = g(rng);
    const VectorXd moved = J * e;
    double mean_sq = 0;
    for (int v = 0; v < vertices; ++v) mean_sq += moved.segment<3>(3 * v).squaredNorm();
    mean_sq /= vertices;
    EXPECT_NEAR(e.dot(M * e), mean_sq, 1e-4 * mean_sq);
  }
  EXPECT_GT(M(2, 2), 20 * M(0, 0));
  EXPECT_THROW(face_metric(X, MatrixXd::Zero(frames - 1, 30), 1e-6), Error);
}

// Spread: a guess the near poses disagree on (a smile and a squint both lift control 0;
// only the smile moves control 1 out) is pulled back towards rest; one they agree on (the
// frown's) is kept.
TEST(Prior, AGuessTheNearPosesDisagreeOnIsPulledBackTowardsRest) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(0, 10);
  std::normal_distribution<double> noise(0, 0.05);
  MatrixXd X = MatrixXd::Zero(300, 6);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    const int kind = static_cast<int>(i % 3);  // smile, squint, frown
    const double t = u(rng);
    X(i, 1) = kind == 2 ? -t : t;
    X(i, 3) = kind == 0 ? 0.8 * t : kind == 1 ? 0.0 : 0.3 * t;
    for (int j = 0; j < 6; ++j) X(i, j) += noise(rng);
  }
  PriorParams p{PriorFamily::Local, 1.0, 0.0, 0.01, PriorShrink::None, 0, {}, {}, {}, {}, {}, {}, {}};
  const ControlPrior plain(X, p);
  p.shrink = PriorShrink::Spread;
  const ControlPrior spread(X, p);
  // Lifted by 6 mm: half the near poses say 4.8 mm out, half 0; the plain guess is their mean.
  EXPECT_NEAR(plain.complete(given_y0(6))[3], 2.4, 0.3);
  // The guess is as large as the spread about it (2.4 mm either way): kept by half.
  EXPECT_NEAR(spread.complete(given_y0(6))[3], 1.2, 0.3);
  // Lowered by 6 mm: every near pose says 1.8 mm out: kept.
  EXPECT_NEAR(spread.complete(given_y0(-6))[3], 1.8, 0.1);
  EXPECT_NEAR(spread.complete(given_y0(-6))[3], plain.complete(given_y0(-6))[3], 0.05);
}

// A query unlike every training pose (control 1 moved in, which no frame did, with control 0
// lifted) stays near rest instead of following the trend of the nearest poses, which the
// prior without the pull-back does; among the training poses nothing changes.
TEST(Prior, ANovelQueryIsPulledBackTowardsRest) {
  MatrixXd X = two_expressions(300, 5, nullptr, nullptr);
  X.col(5) = 0.6 * X.col(3);  // control 1 also moves forward as it moves out
  const PriorParams plain{PriorFamily::Local, 0.75, 0.0, 0.01, PriorShrink::None, 0, {}, {}, {}, {}, {}, {}, {}};
  PriorParams novel = plain;
  novel.novelty_poses = 0.25;
  const ControlPrior p(X, plain), n(X, novel);
  ControlConstraints odd = given_y0(5);
  odd.add_axis(2, 1, 0, -4.0);  // control 1 in by 4 mm: no frame moved it in
  const VectorXd dp = p.complete(odd), dn = n.complete(odd);
  EXPECT_LT(dp[5], -0.25) << dp.transpose();           // without: follows the trend into the face
  EXPECT_LT(std::abs(dn[5]), 0.03) << dn.transpose();  // with: stays near rest
  EXPECT_NEAR(dn[3], -4.0, 1e-9);                      // the given stay given
  EXPECT_NEAR(n.complete(given_y0(6))[3], 4.8, 0.3);   // among the training poses: as without
  EXPECT_NEAR(n.complete(given_y0(6))[3], p.complete(given_y0(6))[3], 0.05);
  EXPECT_NEAR(n.complete(given_y0(6))[5], 0.6 * 4.8, 0.3);
}
