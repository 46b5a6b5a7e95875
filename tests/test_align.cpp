// Rigid alignment on markers (Kabsch, the robust fit, rigidity from the markers' own
// noise) and the worker pool: the parts of registration that need no scan.
#include <cstdlib>
#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
#include <malloc.h>
#endif
#include <mutex>
#include <random>
#include <thread>

#include "core/align/rigid.h"
#include "core/error.h"
#include "core/memory.h"
#include "core/parallel.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

RigidTransform known_motion() {
  RigidTransform r;
  r.R = (Eigen::AngleAxisd(0.3, Vec3(0.2, 1, 0.1).normalized())).toRotationMatrix();
  r.T = Vec3(12.5, -40, -610);
  return r;
}

Layout markers_only_layout(int n) {
  Layout l;
  for (int i = 0; i < n; ++i) l.markers.push_back({"m" + std::to_string(i), i < 3 ? MarkerRole::Reference : MarkerRole::Dense, ""});
  return l;
}

}  // namespace

TEST(Align, KabschRecoversAKnownRigidMotion) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 50);
  MatX3 B(20, 3);
  for (int i = 0; i < 20; ++i) B.row(i) << g(rng), g(rng), g(rng);
  const RigidTransform truth = known_motion();
  const RigidTransform r = kabsch(B, truth.apply(B));
  EXPECT_TRUE(assert_near(r.R, truth.R, 1e-9));
  EXPECT_TRUE(assert_near(r.T, truth.T, 1e-6));
  // Millimetres or metres: the same rotation.
  const RigidTransform rm = kabsch(B * 1e-3, truth.apply(B) * 1e-3);
  EXPECT_TRUE(assert_near(rm.R, truth.R, 1e-9));
}

TEST(Align, KabschNeverReflects) {
  // Points mirrored through a plane: the best rotation, not the reflection that fits exactly.
  MatX3 B(4, 3), O(4, 3);
  B << 0, 0, 0, 10, 0, 0, 0, 10, 0, 0, 0, 10;
  O = B;
  O.col(2) *= -1;
  const RigidTransform r = kabsch(B, O);
  EXPECT_NEAR(r.R.determinant(), 1.0, 1e-12);
}

TEST(Align, RobustFitIgnoresMovingMarkers) {
  std::mt19937 rng(4);
  std::normal_distribution<double> g(0, 40);
  const int n = 60;
  const Layout layout = markers_only_layout(n);
  MarkerFrame base = MarkerFrame::unseen(n), frame = MarkerFrame::unseen(n);
  const RigidTransform truth = known_motion();
  for (int i = 0; i < n; ++i) {
    base.P.row(i) << g(rng), g(rng), g(rng);
    base.seen[i] = frame.seen[i] = 1;
    Vec3 p = truth.apply(Vec3(base.P.row(i)));
    if (i % 3 == 0) p += Vec3(0, 8, 3);  // a third of the markers move with an expression
    frame.P.row(i) = p.transpose();
  }
  const AlignResult r = align_markers(layout, base, frame);
  ASSERT_TRUE(r.ok) << r.error;
  EXPECT_TRUE(assert_near(r.rigid.R, truth.R, 1e-9));
  EXPECT_TRUE(assert_near(r.rigid.T, truth.T, 1e-6));
  EXPECT_EQ(r.trusted.size(), 40u);
  for (int t : r.trusted) EXPECT_NE(t % 3, 0);
  // The paper's mode uses the references only: here two of the three moved.
  AlignOptions refs;
  refs.mode = AlignMode::References;
  refs.max_residual_mm = 1e9;
  const AlignResult rr = align_markers(layout, base, frame, refs);
  ASSERT_TRUE(rr.ok);
  EXPECT_GT((rr.rigid.T - truth.T).norm(), 0.5);
}

// Which markers ride rigidly is read from their residuals over a session. A noisier capture
// (more marker noise, a looser alignment) raises every residual; the relative rule follows
// the steadiest markers' level, so the rigid ones stay rigid and the moving ones stay out.
TEST(Align, RigidityFollowsTheNoiseOfTheSteadiestMarkers) {
  for (const double sigma : {0.12, 0.25}) {
    std::mt19937 rng(11);
    std::normal_distribution<double> g(0, sigma);
    std::uniform_real_distribution<double> u(0, 1);
    const int frames = 200, rigid = 20, moving = 10;
    Eigen::MatrixXd resid(frames, rigid + moving);
    for (int f = 0; f < frames; ++f)
      for (int m = 0; m < rigid + moving; ++m) {
        Vec3 e(g(rng), g(rng), g(rng));
        if (m >= rigid && u(rng) < 0.3) e.x() += 2.5;  // rides an expression in 30 % of the frames
        resid(f, m) = m == 3 && f % 4 == 0 ? std::nan("") : e.norm();
      }
    const Eigen::VectorXd fixed = learn_marker_rigidity(resid), relative = learn_marker_rigidity(resid, 0.6, true);
    for (int m = 0; m < rigid; ++m) EXPECT_GT(relative[m], 0.5) << "rigid marker " << m << ", sigma " << sigma;
    for (int m = rigid; m < rigid + moving; ++m) {
      EXPECT_LT(relative[m], 0.05) << "moving marker " << m << ", sigma " << sigma;
      EXPECT_LT(fixed[m], 0.05);
    }
    if (sigma < 0.2) {  // quiet: both rules agree
      EXPECT_TRUE(assert_near(relative, fixed, 1e-12));
    } else {  // noisy: the fixed 0.6 mm scale loses most of the rigid markers
      EXPECT_LT((fixed.head(rigid).array() > 0.5).count(), rigid / 2);
    }
  }
}

TEST(Align, RefusesFramesItCannotAlign) {
  const Layout layout = markers_only_layout(5);
  MarkerFrame base = MarkerFrame::unseen(5), frame = MarkerFrame::unseen(5);
  for (int i = 0; i < 5; ++i) {
    base.P.row(i) << i * 10.0, i * 20.0, i * 30.0;  // collinear
    base.seen[i] = frame.seen[i] = 1;
  }
  frame.P = base.P;
  AlignResult r = align_markers(layout, base, frame);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("collinear"), std::string::npos);
  frame.seen = {1, 1, 0, 0, 0};
  r = align_markers(layout, base, frame);
  EXPECT_FALSE(r.ok);
  EXPECT_NE(r.error.find("fewer than 3"), std::string::npos);
}

// The worker pool hands an exception on any thread back to the caller, not to std::terminate.
TEST(Parallel, AnErrorOnAWorkerComesBackAsTheError) {
  std::atomic<int> ran{0};
  try {
    parallel_for(200, 2, [&](int k) {
      ++ran;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
      if (k == 57) throw Error("frame 57", "", "bad frame");
    });
    FAIL() << "no exception";
  } catch (const Error& e) { EXPECT_NE(std::string(e.what()).find("bad frame"), std::string::npos); }
  EXPECT_LT(ran.load(), 200);  // the rest stopped
  int sum = 0;
  std::mutex mu;
  parallel_for(50, 3, [&](int k) {
    std::lock_guard<std::mutex> l(mu);
    sum += k;
  });
  EXPECT_EQ(sum, 49 * 50 / 2);
}

#if defined(__GLIBC__) && !defined(__SANITIZE_ADDRESS__)
// A block of megabytes, freed, stays in the process for the next one: it comes from the
// heap (not a mapping of its own, each page faulted in afresh) and its memory is still
// there once freed (glibc's default hands both back to the system).
TEST(Memory, AFreedBlockOfMegabytesStaysForTheNext) {
  keep_freed_memory();
  const size_t bytes = 16u << 20;
  const size_t mapped = mallinfo2().hblks;
  auto* p = static_cast<volatile char*>(std::malloc(bytes));
  ASSERT_NE(p, nullptr);
  p[0] = 1;
  p[bytes - 1] = 1;
  EXPECT_EQ(mallinfo2().hblks, mapped);  // from the heap
  const size_t free_before = mallinfo2().fordblks;
  std::free(const_cast<char*>(p));
  EXPECT_GE(mallinfo2().fordblks, free_before + bytes);  // still the process's, free for the next
}
#endif
