// `facerig fit-base`: a new person's base mesh from one neutral scan and a few landmarks.
#include <nlohmann/json.hpp>
#include <random>

#include "core/face/face_model.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/register/fit_base.h"
#include "core/synth/synth.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

class FitBase : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = &sample_assets().model;
    layout_ = &sample_assets().layout;
    markers_ = &sample_assets().markers;
  }
  // A person the fit has not seen (a held-out seed), scanned from the front with head,
  // neck and holes, then placed anyhow (turned, moved far off in a rig frame).
  static NeutralScan make_case(uint64_t seed) {
    NeutralScanOptions o;
    o.placement.R = Eigen::AngleAxisd(2.0, Vec3(0.3, -1, 0.5).normalized()).toRotationMatrix();
    o.placement.T = Vec3(420, -1300, 75);
    return synthesize_neutral_scan(*model_, seed, o);
  }
  static const FaceModel* model_;
  static const Layout* layout_;
  static const MarkerFrame* markers_;
};
const FaceModel* FitBase::model_ = nullptr;
const Layout* FitBase::layout_ = nullptr;
const MarkerFrame* FitBase::markers_ = nullptr;

}  // namespace

TEST_F(FitBase, ANewPersonPlacedAnyhowIsFittedWithinTheTargets) {
  // People drawn from all 100 identity modes; the 0.5 mm is a mean over people
  // (bench BM_FitBaseNewPeople: 0.31 mm over 8), a single person may reach 0.6 mm.
  double covered_sum = 0;
  for (uint64_t seed : {4242u, 77u, 5u}) {
    const NeutralScan c = make_case(seed);
    const FitBaseResult r = fit_base(c.scan, c.landmarks, *model_, *layout_, *markers_);
    ASSERT_EQ(r.base.num_vertices(), model_->face_vertices);
    EXPECT_EQ(r.units, "mm");
    EXPECT_TRUE(r.units_detected);
    const Eigen::VectorXd err = (r.base.V - c.truth).rowwise().norm();
    const KdTree scan_tree(c.scan.V);
    double covered = 0;
    int n = 0;
    for (Eigen::Index i = 0; i < err.size(); ++i) {
      double d2;
      scan_tree.nearest(c.truth.row(i), &d2);
      if (d2 < 4) {
        covered += err[i];
        ++n;
      }
    }
    ASSERT_GT(n, 2000);
    EXPECT_LE(covered / n, 0.7) << "seed " << seed;
    covered_sum += covered / n / 3;
    EXPECT_LE(err.mean(), 1.5) << "seed " << seed;
    EXPECT_LE(r.scan_median_mm, 0.5);
    EXPECT_LE(r.landmark_rms_mm, 3.0);
    EXPECT_EQ(r.flipped, 0);
  }
  EXPECT_LE(covered_sum, 0.5);
  const NeutralScan c = make_case(4242);
  const FitBaseResult r = fit_base(c.scan, c.landmarks, *model_, *layout_, *markers_);
  // Every layout marker lies on the fitted surface.
  EXPECT_EQ(r.markers.count_seen(), static_cast<int>(layout_->markers.size()));

  // The same scan in centimetres: detected, and the same face in mm.
  NeutralScan cm = c;
  cm.scan.V /= 10;
  for (auto& l : cm.landmarks) l.p /= 10;
  const FitBaseResult rc = fit_base(cm.scan, cm.landmarks, *model_, *layout_, *markers_);
  EXPECT_EQ(rc.units, "cm");
  EXPECT_LE((rc.base.V - r.base.V).rowwise().norm().mean(), 0.05);
}

TEST_F(FitBase, TheRealMeshMonkScanFitsAndWritesASession) {
  const auto dir = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/meshmonk";
  const Mesh scan = read_mesh(dir / "DemoFace_10K.obj");
  const auto lms = read_landmarks(dir / "DemoFaceLandmarks.csv");
  ASSERT_EQ(lms.size(), 5u);
  const FitBaseResult r = fit_base(scan, lms, *model_, *layout_, *markers_);
  EXPECT_LE(r.scan_median_mm, 0.5);
  EXPECT_GT(r.overlap_points, 2000);
  EXPECT_LE(r.landmark_rms_mm, 3.0);
  for (const auto& [name, e] : r.landmark_error_mm) EXPECT_LE(e, 4.5) << name;  // see README: the mouth corner
  EXPECT_EQ(r.flipped, 0);
  TempDir t;
  write_base_session(t / "person", r, *layout_);
  const Session s = read_session(t / "person");
  EXPECT_TRUE(s.sequences.empty());
  EXPECT_EQ(load_base_mesh(s).num_vertices(), model_->face_vertices);
  EXPECT_EQ(load_base_markers(s).count_seen(), static_cast<int>(layout_->markers.size()));
  EXPECT_TRUE(std::filesystem::exists(t / "person/fit.json"));
  // A second write into the same, now full, folder is refused and leaves it as it was.
  const std::string before = read_text(t / "person/base.ply");
  EXPECT_THROW(write_base_session(t / "person", r, *layout_), Error);
  EXPECT_EQ(read_text(t / "person/base.ply"), before);
  // Killed mid-write, fit-base leaves a whole session or none: each folder the killed
  // writer got to is complete (what it leaves besides is under a temporary name only).
  kill_mid_save(
      4, [&](int k) { write_base_session(t / ("killed" + std::to_string(k)), r, *layout_); },
      [&] {
        for (const auto& e : std::filesystem::directory_iterator(t.path())) {
          const std::string n = e.path().filename().string();
          if (n.rfind("killed", 0) != 0) continue;
          const Session k = read_session(e.path());
          EXPECT_EQ(load_base_mesh(k).num_vertices(), model_->face_vertices) << n;
          EXPECT_TRUE(std::filesystem::exists(e.path() / "fit.json")) << n;
        }
      });
}

TEST_F(FitBase, BadLandmarksAreRefusedWithTheReason) {
  const NeutralScan c = make_case(77);
  auto message = [&](std::vector<Landmark> lms) {
    try {
      fit_base(c.scan, lms, *model_, *layout_, *markers_, {}, {}, "neutral.ply");
    } catch (const Error& e) { return std::string(e.what()); }
    return std::string("no error");
  };
  std::vector<Landmark> four(c.landmarks.begin(), c.landmarks.begin() + 4);
  EXPECT_NE(message(four).find("at least 5"), std::string::npos) << message(four);
  std::vector<Landmark> unknown = c.landmarks;
  unknown[2].name = "nose_tipp";
  EXPECT_NE(message(unknown).find("nose_tipp"), std::string::npos) << message(unknown);
  std::vector<Landmark> far = c.landmarks;
  for (auto& l : far) l.p += Vec3(0, 0, 40);
  EXPECT_NE(message(far).find("from the scan"), std::string::npos) << message(far);
  std::vector<Landmark> line = c.landmarks;
  for (size_t k = 0; k < line.size(); ++k) line[k].p = c.landmarks[0].p + double(k) * Vec3(5, 0, 0);
  EXPECT_NE(message(line).find("one line"), std::string::npos) << message(line);
  EXPECT_NE(message(far).find("neutral.ply"), std::string::npos);
  // A layout marker name is as good as an iBUG one.
  std::vector<Landmark> mixed = c.landmarks;
  mixed[2].name = "ref_nose_tip";
  EXPECT_EQ(message(mixed).find("unknown"), std::string::npos) << message(mixed);
}

// The CLI takes the same presets: the file as MeshMonk ships it fits with --landmark-names.
TEST(FitBaseCli, AFileWithoutNamesFitsWithAPreset) {
  const auto dir = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/meshmonk";
  TempDir t;
  const std::string base = facerig_exe().string() + " fit-base " + (dir / "DemoFace_10K.obj").string() + " --landmarks " +
                           (dir / "DemoFaceLandmarks-as-shipped.csv").string();
  EXPECT_NE(run_shell(base + " --out " + (t / "refused").string() + " 2>" + (t / "err.txt").string()), 0);
  EXPECT_NE(read_text(t / "err.txt").find("no names"), std::string::npos) << read_text(t / "err.txt");
  EXPECT_FALSE(std::filesystem::exists(t / "refused"));
  ASSERT_EQ(run_shell(base + " --landmark-names meshmonk5 --out " + (t / "S01").string() + " >/dev/null 2>&1"), 0);
  const nlohmann::json fit = nlohmann::json::parse(read_text(t / "S01/fit.json"));
  EXPECT_TRUE(fit["landmarks"].contains("ibug30")) << fit.dump();
  EXPECT_LT(fit["scan_to_face_median_mm"].get<double>(), 0.5);
}

// A detector's 68 points on a turned head: the hidden side's jaw-line points lie off the
// scan (left out, and said so), three others are 6 mm wrong (a mis-click): the fit
// outvotes them and stays within the targets.
TEST_F(FitBase, SixtyEightLandmarksWithOutliersAreOutvoted) {
  NeutralScanOptions o;
  o.landmarks.clear();
  for (int k = 0; k < 68; ++k) o.landmarks.push_back(k);
  o.placement.T = Vec3(0, 0, 800);
  NeutralScan c = synthesize_neutral_scan(*model_, 4242, o);
  for (int k : {8, 33, 57}) c.landmarks[k].p += Vec3(5, -3, 0);
  const FitBaseResult r = fit_base(c.scan, c.landmarks, *model_, *layout_, *markers_);
  const Eigen::VectorXd err = (r.base.V - c.truth).rowwise().norm();
  EXPECT_LE(err.mean(), 1.0);
  EXPECT_LE(r.scan_median_mm, 0.5);
  double bad = 0;
  for (const auto& [name, e] : r.landmark_error_mm)
    if (name == "ibug33") bad = e;
  EXPECT_GT(bad, 3.0);  // the wrong one is reported, not fitted
  EXPECT_LE(r.landmark_error_mm.size(), 68u);
  // Landmarks the face passes far from are named in a warning: the moved ones, not the
  // 65 placed where they belong.
  std::vector<std::string> warned;
  for (const auto& n : r.notes)
    if (n.rfind("warning: landmark ", 0) == 0) warned.push_back(n.substr(18, n.find(' ', 18) - 18));
  EXPECT_LE(warned.size(), 3u);
  for (const auto& w : warned) EXPECT_TRUE(w == "ibug8" || w == "ibug33" || w == "ibug57") << w;
  std::printf("the moved ibug33 lies %.1f mm from the fitted face; %zu landmark(s) warned about\n", bad, warned.size());
  if (bad > 5.0) { EXPECT_NE(std::find(warned.begin(), warned.end(), "ibug33"), warned.end()); }
}

// A low-resolution mesh (the whole head decimated to 6400 vertices, irregular triangles)
// of a head turned well away from the camera, with a detector's 68 landmarks whose jaw line
// was marked on the face's outline in the camera's image and lifted onto the mesh (7-50 mm
// from the jaw's skin points on the hidden side). The fitted face has no triangle turned
// over against the template (the person's own identity turns 9 slivers over against it,
// which the fit turns back), and the jaw line is a contour the face passes through, never
// pulled to as fixed points.
TEST_F(FitBase, ALowResolutionTurnedScanFitsWithoutFolds) {
  const MatX3i F = model_->face_faces();
  const MatX3 T0 = model_->head.V.topRows(model_->face_vertices);
  for (double yaw : {25.0, -30.0}) {
    NeutralScanOptions o;
    o.landmarks.clear();
    for (int k = 0; k < 68; ++k) o.landmarks.push_back(k);
    o.yaw_deg = yaw;
    o.yaw_sigma_deg = 0;
    o.jaw_on_outline = true;
    o.whole_head = true;
    o.decimate_to = 6400;
    o.placement.T = Vec3(0, 0, 800);
    const NeutralScan c = synthesize_neutral_scan(*model_, 31, o);
    ASSERT_EQ(c.scan.num_vertices(), 6400);
    double jaw_off = 0;  // the case is what it says: the jaw line is not on the jaw's skin points
    for (int k = 0; k <= 16; ++k) jaw_off = std::max(jaw_off, (c.landmarks[k].p - Vec3(c.truth.row(model_->landmarks[k]))).norm());
    EXPECT_GT(jaw_off, 15.0);

    const FitBaseResult r = fit_base(c.scan, c.landmarks, *model_, *layout_, *markers_);
    const MatX3 posed = (T0 * r.rigid.R.transpose()).rowwise() + r.rigid.T.transpose();
    EXPECT_EQ(r.flipped, 0) << "yaw " << yaw;
    EXPECT_EQ(flipped_faces(r.base.V, posed, F).size(), 0u);
    const Eigen::VectorXd err = (r.base.V - c.truth).rowwise().norm();
    EXPECT_LE(err.mean(), 0.5) << "yaw " << yaw;
    EXPECT_LE(r.scan_median_mm, 0.5);
    EXPECT_LE(r.landmark_rms_mm, 3.0);
    // The jaw line is a contour: not among the landmark errors, each on the fitted surface.
    for (const auto& [n, e] : r.landmark_error_mm) EXPECT_FALSE(n.size() <= 6 && std::stoi(n.substr(4)) <= 16) << n;
    EXPECT_GE(r.contour_landmark_mm.size(), 10u);
    for (const auto& [n, e] : r.contour_landmark_mm) EXPECT_LE(e, 3.0) << n;
    std::printf("yaw %+.0f: %d scan vertices, jaw line up to %.0f mm off its skin points; mean error %.3f mm, %d vertices untangled\n", yaw,
                c.scan.num_vertices(), jaw_off, err.mean(), r.untangled);
  }
}
