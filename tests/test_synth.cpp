// `facerig synth`: sessions read back, and what the scans and markers measure matches the
// options that made them.
#include <nlohmann/json.hpp>

#include "core/face/face_model.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/synth/expressions.h"
#include "core/synth/synth.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

class Synth : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = &sample_assets().model;
    layout_ = &sample_assets().layout;
    markers_ = &sample_assets().markers;
  }
  static SynthOptions small() {
    SynthOptions o;
    o.sequences = 2;
    o.frames = 4;
    return o;
  }
  Session make(const std::filesystem::path& dir, const SynthOptions& o) {
    synthesize_session(*model_, *layout_, *markers_, dir, o);
    return read_session(dir);
  }
  static const FaceModel* model_;
  static const Layout* layout_;
  static const MarkerFrame* markers_;
};
const FaceModel* Synth::model_ = nullptr;
const Layout* Synth::layout_ = nullptr;
const MarkerFrame* Synth::markers_ = nullptr;

Eigen::Matrix3d rot(const Frame& f) { return f.rigid->leftCols<3>(); }
Vec3 trans(const Frame& f) { return f.rigid->col(3); }

}  // namespace

TEST_F(Synth, SessionReadsBackThroughTheReader) {
  TempDir t;
  const Session s = make(t.path(), small());
  ASSERT_EQ(s.sequences.size(), 2u);
  EXPECT_EQ(s.frame_count(), 8u);
  const Mesh base = load_base_mesh(s);
  EXPECT_EQ(base.num_vertices(), model_->face_vertices);
  EXPECT_EQ(load_base_markers(s).count_seen(), static_cast<int>(layout_->markers.size()));
  for (const auto& seq : s.sequences)
    for (const auto& f : seq.frames) {
      EXPECT_FALSE(f.label.empty());
      ASSERT_TRUE(f.rigid.has_value());
      const Mesh scan = load_scan(s, f);
      EXPECT_TRUE(scan.is_point_cloud());
      EXPECT_GT(scan.num_vertices(), 10000);
      EXPECT_EQ(load_truth(s, f).num_vertices(), base.num_vertices());
    }
}

TEST_F(Synth, SameSeedSameBytesOtherSeedOtherBytes) {
  TempDir a, b, c;
  SynthOptions o = small();
  o.frames = 2;
  make(a.path(), o);
  make(b.path(), o);
  o.seed = 2;
  make(c.path(), o);
  int files = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(a.path())) {
    if (!e.is_regular_file()) continue;
    const auto rel = std::filesystem::relative(e.path(), a.path());
    EXPECT_EQ(read_text(e.path()), read_text(b.path() / rel)) << rel;
    ++files;
  }
  EXPECT_GT(files, 10);
  EXPECT_NE(read_text(a / "base.ply"), read_text(c / "base.ply"));
}

TEST_F(Synth, NoiseLiesAlongTheViewingRay) {
  // The noise has its own random stream: the same samples, with and without noise.
  TempDir clean_dir, noisy_dir;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 1;
  o.scanner.noise_mm = 0;
  o.scanner.lateral_noise_mm = 0;
  const Session clean = make(clean_dir.path(), o);
  o.scanner.noise_mm = 0.5;
  const Session noisy = make(noisy_dir.path(), o);
  const MatX3 A = load_scan(clean, clean.sequences[0].frames[0]).V, B = load_scan(noisy, noisy.sequences[0].frames[0]).V;
  ASSERT_EQ(A.rows(), B.rows());
  double along2 = 0, across2 = 0;
  for (Eigen::Index i = 0; i < A.rows(); ++i) {
    const Vec3 ray = Vec3(A.row(i)).normalized(), d = B.row(i) - A.row(i);
    along2 += std::pow(d.dot(ray), 2);
    across2 += (d - d.dot(ray) * ray).squaredNorm();
  }
  EXPECT_NEAR(std::sqrt(along2 / A.rows()), 0.5, 0.025);
  EXPECT_LT(std::sqrt(across2 / A.rows()), 1e-4);  // float rounding only
}

TEST_F(Synth, SpacingVisibilityAndRigidMotionMatchTheOptions) {
  TempDir t;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 2;
  o.scanner.noise_mm = 0;
  o.scanner.lateral_noise_mm = 0;
  o.scanner.outlier_fraction = 0;
  o.scanner.holes_per_frame = 0;
  o.scanner.spacing_mm = 1.3;
  const Session s = make(t.path(), o);
  const Frame& f = s.sequences[0].frames[1];
  const MatX3 P = load_scan(s, f).V;
  // Spacing: the median nearest-neighbour distance is the grid pitch at the face.
  // Rigid motion: undoing the recorded [R|T] puts noise-free samples on the truth surface.
  const Mesh truth = load_truth(s, f);
  const MeshDistance dist(truth.V, truth.F);
  // Spacing: on the face, the nearest-neighbour distance is the pitch at that depth.
  const KdTree tree(P);
  std::vector<double> nn;
  std::vector<int> idx;
  std::vector<double> d2;
  for (Eigen::Index i = 0; i < P.rows(); i += 7) {
    const Vec3 q = rot(f).transpose() * (Vec3(P.row(i)) - trans(f));
    if (dist.closest(q).distance > 0.5 || q.y() < model_->head.V(model_->landmarks[8], 1)) continue;  // face only
    tree.knn(P.row(i), 2, idx, d2);
    nn.push_back(std::sqrt(d2[1]) * o.scanner.distance_mm / P.row(i).norm());
  }
  std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
  EXPECT_NEAR(nn[nn.size() / 2], 1.3, 0.1);
  std::vector<double> res;
  int beyond = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 q = rot(f).transpose() * (Vec3(P.row(i)) - trans(f));
    const double d = dist.closest(q).distance;
    if (d < 3)
      res.push_back(d);
    else
      ++beyond;
  }
  std::nth_element(res.begin(), res.begin() + res.size() * 95 / 100, res.end());
  EXPECT_LT(res[res.size() * 95 / 100], 0.01);
  // Scans reach beyond the base mesh (neck, shoulders) as real ones do.
  EXPECT_GT(beyond, P.rows() / 50);
  // Visible fraction: a frontal pair sees the front of the face, not its sides or back.
  KdTree scan_in_base([&] {
    MatX3 Q = (P.rowwise() - trans(f).transpose()) * rot(f);
    return Q;
  }());
  int seen = 0, front = 0, front_seen = 0;
  const MatX3 N = vertex_normals(truth.V, truth.F);
  for (Eigen::Index v = 0; v < truth.V.rows(); ++v) {
    double dd;
    scan_in_base.nearest(truth.V.row(v), &dd);
    const bool hit = dd < 1.5 * 1.5;
    seen += hit;
    if (N(v, 2) > 0.7) {
      ++front;
      front_seen += hit;
    }
  }
  const double visible = double(seen) / truth.V.rows();
  EXPECT_GT(visible, 0.35);
  EXPECT_LT(visible, 0.9);
  EXPECT_GT(double(front_seen) / front, 0.9);  // shadows of the nose and brows, eye and mouth openings
}

TEST_F(Synth, GrazingLimitAndHolesAndOutliers) {
  TempDir wide_dir, narrow_dir, holes_dir;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 3;
  o.scanner.noise_mm = 0;
  o.scanner.lateral_noise_mm = 0;
  o.scanner.holes_per_frame = 0;
  o.scanner.outlier_fraction = 0;
  const Session wide = make(wide_dir.path(), o);
  o.scanner.max_angle_deg = 45;
  const Session narrow = make(narrow_dir.path(), o);
  o.scanner.max_angle_deg = 75;
  o.scanner.holes_per_frame = 4;
  o.scanner.outlier_fraction = 0.01;
  const Session holed = make(holes_dir.path(), o);
  long wide_n = 0, narrow_n = 0;
  double holes_measured = 0, holes_recorded = 0;
  for (int k = 0; k < 3; ++k) {
    const MatX3 A = load_scan(wide, wide.sequences[0].frames[k]).V;
    wide_n += A.rows();
    narrow_n += load_scan(narrow, narrow.sequences[0].frames[k]).V.rows();
    const MatX3 B = load_scan(holed, holed.sequences[0].frames[k]).V;
    // Holes: the samples missing from B, grouped by 3 mm proximity, are the holes.
    const KdTree tb(B);
    std::vector<int> missing;
    for (Eigen::Index i = 0; i < A.rows(); ++i) {
      double d2;
      tb.nearest(A.row(i), &d2);
      if (d2 > 1e-6) missing.push_back(static_cast<int>(i));
    }
    MatX3 M(missing.size(), 3);
    for (size_t i = 0; i < missing.size(); ++i) M.row(i) = A.row(missing[i]);
    const KdTree tm(M);
    std::vector<int> comp(missing.size(), -1), stack, nb;
    int clusters = 0;
    for (size_t i = 0; i < missing.size(); ++i) {
      if (comp[i] >= 0) continue;
      int size = 0;
      stack = {static_cast<int>(i)};
      comp[i] = clusters;
      while (!stack.empty()) {
        const int c = stack.back();
        stack.pop_back();
        ++size;
        tm.radius(M.row(c), 3.0, nb);
        for (int n : nb)
          if (comp[n] < 0) {
            comp[n] = clusters;
            stack.push_back(n);
          }
      }
      clusters += size >= 10;  // outliers leave single gaps, holes leave disks
    }
    holes_measured += clusters;
    const auto j = nlohmann::json::parse(read_text(holes_dir / "session.json"));
    holes_recorded += j["sequences"][0]["frames"][k]["synth"]["holes"].get<int>();
    // Outliers: about 1% of the points lie far off the clean surface.
    int far = 0;
    const KdTree ta(A);
    for (Eigen::Index i = 0; i < B.rows(); ++i) {
      double d2;
      ta.nearest(B.row(i), &d2);
      far += d2 > 4.0 * 4.0;
    }
    EXPECT_NEAR(double(far) / B.rows(), 0.01, 0.004);
  }
  EXPECT_LT(narrow_n, 0.9 * wide_n);  // a stricter grazing limit drops more
  EXPECT_GT(holes_recorded, 0);
  EXPECT_LE(holes_measured, holes_recorded);  // overlapping holes merge
  EXPECT_GE(holes_measured, 0.6 * holes_recorded);
}

TEST_F(Synth, MarkersLieWithinTheirNoiseOfTheTruthSurface) {
  TempDir t;
  SynthOptions o = small();
  o.marker_miss_rate = 0.2;
  const Session s = make(t.path(), o);
  int missed = 0, total = 0;
  double sq = 0;
  int n = 0;
  for (const auto& seq : s.sequences)
    for (const auto& f : seq.frames) {
      const Mesh truth = load_truth(s, f);
      const MeshDistance dist(truth.V, truth.F);
      const MarkerFrame m = load_markers(s, f);
      for (size_t i = 0; i < m.seen.size(); ++i) {
        if (s.layout.markers[i].role == MarkerRole::Candidate) {
          ++total;
          missed += !m.seen[i];
        }
        if (!m.seen[i]) continue;
        const Vec3 q = rot(f).transpose() * (Vec3(m.P.row(i)) - trans(f));
        const double d = dist.closest(q).distance;
        EXPECT_LT(d, 5 * 0.15) << s.layout.markers[i].name;
        sq += d * d;
        ++n;
      }
      for (int r : s.layout.with_role(MarkerRole::Reference)) EXPECT_TRUE(m.seen[r]);  // only candidates go missing
    }
  EXPECT_LT(std::sqrt(sq / n), 0.15);  // the off-surface part of isotropic 0.15 mm noise
  EXPECT_GT(std::sqrt(sq / n), 0.03);
  EXPECT_NEAR(double(missed) / total, 0.2, 0.07);
}

TEST_F(Synth, JawRotatesAboutItsJointSoTheMapIsNotLinear) {
  const PosedFace face(*model_, model_->head.V);
  const int chin = model_->landmarks[8];
  const MatX3 open = face.shape({{"jawOpen", 1.0}}), half = face.shape({{"jawOpen", 0.5}});
  const Vec3 d1 = open.row(chin) - model_->head.V.row(chin), dh = half.row(chin) - model_->head.V.row(chin);
  EXPECT_NEAR(d1.norm(), model_->expression("jawOpen").delta.row(chin).norm(), 0.5);  // the kit's full opening
  EXPECT_GT((dh - 0.5 * d1).norm(), 0.3);                                             // an arc, not a straight blend
  // Interactions: pucker under an open jaw is not pucker plus jaw.
  const MatX3 both = face.shape({{"jawOpen", 0.8}, {"mouthPucker", 1.0}});
  const MatX3 sum = face.shape({{"jawOpen", 0.8}}) + face.shape({{"mouthPucker", 1.0}}) - model_->head.V;
  EXPECT_GT((both - sum).rowwise().norm().maxCoeff(), 1.0);
}

TEST_F(Synth, ExpressionsRiseAndFallSmoothly) {
  TempDir t;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 30;
  o.scanner.holes_per_frame = 0;
  const Session s = make(t.path(), o);
  double worst = 0;
  std::set<std::string> labels;
  MatX3 prev = load_truth(s, s.sequences[0].frames[0]).V;
  for (const auto& f : s.sequences[0].frames) {
    labels.insert(f.label);
    const MatX3 cur = load_truth(s, f).V;
    worst = std::max(worst, (cur - prev).rowwise().norm().maxCoeff());
    prev = cur;
  }
  EXPECT_GE(labels.size(), 3u);  // neutral and at least two expressions
  EXPECT_LT(worst, 6.0);         // mm per frame at 7.5 fps: no jumps
}

// The scanner's placement in the session's frame: the same capture, moved rigidly, with
// the recorded motion moved with it; and an orthographic scanner's noise along its axis.
TEST_F(Synth, ScannerPlacementMovesTheWholeCaptureRigidly) {
  TempDir own_dir, placed_dir;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 2;
  const Session own = make(own_dir.path(), o);
  o.camera_position = Vec3(250, -400, 1800);
  o.camera_direction = Vec3(0.2, 0.3, -1);
  o.camera_up = Vec3(0.1, 1, 0);
  const Session placed = make(placed_dir.path(), o);
  const RigidTransform w = scanner_placement(o.camera_position, o.camera_direction, o.camera_up);
  EXPECT_NEAR((w.R * Vec3(0, 0, -1) - o.camera_direction.normalized()).norm(), 0, 1e-12);  // looks where asked
  EXPECT_NEAR((w.R.transpose() * w.R - Eigen::Matrix3d::Identity()).norm(), 0, 1e-12);
  for (int f = 0; f < 2; ++f) {
    const Frame &a = own.sequences[0].frames[f], &b = placed.sequences[0].frames[f];
    const MatX3 A = load_scan(own, a).V, B = load_scan(placed, b).V;
    ASSERT_EQ(A.rows(), B.rows());
    EXPECT_LT((w.apply(A) - B).cwiseAbs().maxCoeff(), 1e-3);  // float storage
    const MarkerFrame ma = load_markers(own, a), mb = load_markers(placed, b);
    for (Eigen::Index m = 0; m < ma.P.rows(); ++m)
      if (ma.seen[m]) { EXPECT_LT((w.apply(Vec3(ma.P.row(m))) - Vec3(mb.P.row(m))).norm(), 1e-3); }
    const RigidTransform ra = RigidTransform::from(*a.rigid), rb = RigidTransform::from(*b.rigid);
    EXPECT_LT((w.R * ra.R - rb.R).norm(), 1e-9);
    EXPECT_LT((w.apply(ra.T) - rb.T).norm(), 1e-6);
  }
  EXPECT_THROW(scanner_placement(Vec3::Zero(), Vec3(0, 1, 0), Vec3(0, 1, 0)), Error);
}

TEST_F(Synth, OrthographicScannerAndStrongerExpressions) {
  TempDir clean_dir, noisy_dir, strong_dir;
  SynthOptions o = small();
  o.sequences = 1;
  o.frames = 1;
  o.scanner.orthographic = true;
  o.scanner.noise_mm = 0;
  o.scanner.lateral_noise_mm = 0;
  const Session clean = make(clean_dir.path(), o);
  o.scanner.noise_mm = 0.5;
  const Session noisy = make(noisy_dir.path(), o);
  const MatX3 A = load_scan(clean, clean.sequences[0].frames[0]).V, B = load_scan(noisy, noisy.sequences[0].frames[0]).V;
  ASSERT_EQ(A.rows(), B.rows());
  const MatX3 d = B - A;
  EXPECT_NEAR(std::sqrt(d.col(2).squaredNorm() / A.rows()), 0.5, 0.025);  // along the axis
  EXPECT_LT(std::sqrt(d.leftCols<2>().squaredNorm() / A.rows()), 1e-4);
  // Parallel rays: samples lie on a regular grid in x (1 mm), whatever their depth.
  std::vector<double> fx;
  for (Eigen::Index i = 0; i < A.rows(); i += 97) fx.push_back(A(i, 0) - std::floor(A(i, 0)));
  for (double v : fx) EXPECT_NEAR(v, fx[0], 1e-3);
  // --intensity 1.4 moves the face 1.4 times as far from the base (linear shapes; the jaw
  // is not in this one).
  SynthOptions k = small();
  k.sequences = 1;
  k.frames = 12;
  k.labels = {"raise both brows"};
  k.scanner.noise_mm = 0;
  TempDir base_dir;
  const Session one = make(base_dir.path(), k);
  k.intensity = 1.4;
  const Session strong = make(strong_dir.path(), k);
  const MatX3 base = load_base_mesh(one).V;
  double moved1 = 0, moved14 = 0;
  for (int f = 0; f < 12; ++f) {
    moved1 += (load_truth(one, one.sequences[0].frames[f]).V - base).rowwise().norm().maxCoeff();
    moved14 += (load_truth(strong, strong.sequences[0].frames[f]).V - base).rowwise().norm().maxCoeff();
  }
  EXPECT_NEAR(moved14 / moved1, 1.4, 0.05);
}
