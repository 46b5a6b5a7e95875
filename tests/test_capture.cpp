// Markers from camera images: the rig file, the lens model against OpenCV's, detection,
// assignment, and the whole step on synthetic images against the markers' truth.
#include <opencv2/calib3d.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "core/capture/bundle_adjust.h"
#include "core/capture/calibrate.h"
#include "core/capture/markers_from_images.h"
#include "core/capture/sensor_noise.h"
#include "core/io/mesh_io.h"
#include "core/register/session_register.h"
#include "core/strings.h"
#include "core/synth/synth.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

// An 8-bit render written as a camera would: `ext` picks the format (".jpg", ".tif",
// ".bmp", ...); bits16 writes a 16-bit PNG holding a 12-bit sensor's levels (0-4080).
void write_as_camera(const std::filesystem::path& stem, const Image& img, const std::string& ext, bool bits16 = false) {
  cv::Mat bgr;
  cv::cvtColor(cv::Mat(img.height, img.width, CV_8UC4, const_cast<unsigned char*>(img.rgba.data())), bgr, cv::COLOR_RGBA2BGR);
  if (bits16) bgr.convertTo(bgr, CV_16U, 16);
  std::filesystem::create_directories(stem.parent_path());
  ASSERT_TRUE(cv::imwrite(stem.string() + ext, bgr, {cv::IMWRITE_JPEG_QUALITY, 95}));
}

// How many cameras see each dot (the renderer's own visibility) in a synthetic frame.
std::vector<int> cameras_seeing(const Session& s, const Frame& f, const MatX3& dots, const CameraRig& rig) {
  const Mesh tm = load_truth(s, f);
  const RigidTransform rt = RigidTransform::from(*f.rigid);
  std::vector<int> views(dots.rows(), 0);
  for (const Camera& c : rig.cameras) {
    std::vector<uint8_t> vis;
    MarkerImageOptions mo;
    mo.blur_px = 0;
    render_marker_image(c, rt.apply(tm.V), tm.F, dots, mo, 1, &vis);
    for (size_t m = 0; m < vis.size(); ++m) views[m] += vis[m];
  }
  return views;
}

// Checkerboard views rendered through a known rig come back as that rig: intrinsics,
// distortion's effect and the poses relative to the first camera.
TEST(Capture, CalibrationRecoversTheRig) {
  TempDir t;
  const CameraRig truth = small_rig();
  const Checkerboard board{9, 6, 20};
  const auto poses = board_poses(16, Vec3(0, 0, -600), Vec3(0, 0, 1), board, 11);
  // Each camera writes its own format, as rigs do: 8-bit PNG, a 12-bit sensor's levels in
  // 16-bit PNG, JPEG and TIFF; an instant's views are matched by file stem.
  const char* formats[] = {".png", ".png", ".jpg", ".tif"};
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    const CheckerboardRenderer renderer(truth.cameras[c]);
    for (size_t v = 0; v < poses.size(); ++v)
      write_as_camera(t / truth.cameras[c].name / std::to_string(10 + v), renderer.render(board, poses[v], 100 * v + c), formats[c],
                      c == 1);
  }
  ASSERT_FALSE(read_image(t / "cam1" / "10.png").rgba16.empty());  // read at full depth
  const CalibrationResult r = calibrate_rig(t.path(), board);
  ASSERT_EQ(r.rig.cameras.size(), 4u);
  EXPECT_LE(r.rig_reprojection_px, 0.3);
  const Camera& ref = truth.cameras[0];
  for (size_t c = 0; c < 4; ++c) {
    const Camera &got = r.rig.cameras[c], &want = truth.cameras[c];
    EXPECT_EQ(got.name, want.name);
    EXPECT_GE(r.cameras[c].views, 8) << want.name;  // the board leaves some views
    EXPECT_LE(r.cameras[c].reprojection_px, 0.3) << want.name;
    EXPECT_NEAR(got.K(0, 0), want.K(0, 0), 0.005 * want.K(0, 0)) << want.name;
    EXPECT_NEAR(got.K(0, 2), want.K(0, 2), 6.0) << want.name;
    // Relative to the first camera: x_c = R x_0 + t.
    const Eigen::Matrix3d R = want.R * ref.R.transpose();
    const Vec3 tr = want.t - R * ref.t;
    const double angle = Eigen::AngleAxisd(got.R.transpose() * R).angle() * 180 / M_PI;
    EXPECT_LT(angle, 0.2) << want.name;  // 640 x 512 images, 0.1 px corner noise
    EXPECT_LT((got.t - tr).norm(), 2.0) << want.name;
    std::printf("%s: %.3f px, %d views, fx %.1f (true %.1f), pose %.3f deg %.2f mm\n", want.name.c_str(), r.cameras[c].reprojection_px,
                r.cameras[c].views, got.K(0, 0), want.K(0, 0), angle, (got.t - tr).norm());
    // The lens: a point near the image's corner projects where the true lens puts it.
    const Vec3 X = ref.R.transpose() * (Vec3(-70, 60, 600) - ref.t);  // in the first camera's frame
    Eigen::Vector2d pg, pw;
    ASSERT_TRUE(got.project(ref.to_camera(X), pg));
    ASSERT_TRUE(want.project(X, pw));
    EXPECT_LT((pg - pw).norm(), 3.0) << want.name;
  }
  // Too few views of the board: refused, naming the camera's folder.
  TempDir few;
  std::filesystem::create_directories(few / "lonely_cam");
  std::filesystem::copy_file(t / "cam0" / "10.png", few / "lonely_cam" / "10.png");
  EXPECT_TRUE(throws_error([&] { calibrate_rig(few.path(), board); }, {"lonely_cam", "at least 3"}));
  // A camera folder without any image says so by name, not "found in 0 of 0".
  TempDir none;
  std::filesystem::create_directories(none / "cam_raw");
  write_text(none / "cam_raw" / "notes.txt", "not an image");
  EXPECT_TRUE(throws_error([&] { calibrate_rig(none.path(), board); }, {"cam_raw", "holds no image"}));
  // Two images of one instant in one camera: refused, naming both.
  std::filesystem::copy_file(t / "cam0" / "10.png", few / "lonely_cam" / "11.png");
  std::filesystem::copy_file(t / "cam2" / "10.jpg", few / "lonely_cam" / "10.jpg");
  EXPECT_TRUE(throws_error([&] { calibrate_rig(few.path(), board); }, {"10.jpg", "10.png", "instant"}));
}

// A short synthetic capture with camera images (8 cameras, marker noise 0, nothing
// missed): `Frames` frames of one sequence, rendered once for every test process of the
// build and copied into each process's own folder (the tests write beside it).
template <int Frames>
class CaptureSession : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const auto shared = shared_fixture("capture-session-" + std::to_string(Frames), [](const std::filesystem::path& d) {
      SynthOptions o;
      o.seed = 17;
      o.sequences = 1;
      o.frames = Frames;
      o.marker_noise_mm = 0;
      o.marker_miss_rate = 0;
      o.images = true;
      o.calibration_views = 0;  // calibration has its own test
      const auto& a = sample_assets();
      synthesize_session(a.model, a.layout, a.markers, d, o);
    });
    dir_ = new TempDir;
    std::filesystem::copy(shared, dir_->path(), std::filesystem::copy_options::recursive);
    session_ = new Session(read_session(dir_->path()));
  }
  static void TearDownTestSuite() {
    delete session_;
    delete dir_;
  }
  // The first frame as the renderer drew it: the rig, the face in the session's frame, the dots.
  struct Shot {
    CameraRig rig;
    MatX3 V;
    MatX3i F;
    MarkerFrame dots;
  };
  static Shot first_shot() {
    const Frame& f = session_->sequences[0].frames[0];
    const Mesh tm = load_truth(*session_, f);
    return {read_rig(session_->path(camera_images(*session_).rig)), RigidTransform::from(*f.rigid).apply(tm.V), tm.F,
            load_markers(*session_, f)};
  }
  static inline TempDir* dir_ = nullptr;
  static inline Session* session_ = nullptr;
};
// One frame, for what one frame shows (what synth writes, detection under other exposures).
using CaptureImage = CaptureSession<1>;
// Eight, for the whole step: spots in 8 images, triangulated, named by tracking, against
// the dots' true positions.
using CaptureImages = CaptureSession<8>;

// The rendered images' sensor noise: Gaussian of the given sigma (its moments and tails),
// the same samples for the same seed and others for another.
TEST(SensorNoise, IsGaussianAndDeterministic) {
  SensorNoise a(7, 3.f), b(7, 3.f), c(8, 3.f);
  const int n = 1 << 20;
  double sum = 0, sq = 0, quad = 0;
  int beyond2 = 0, same = 0, differ = 0;
  for (int i = 0; i < n; ++i) {
    const double x = a(), y = b(), z = c();
    same += x == y;
    differ += x != z;
    sum += x;
    sq += x * x;
    quad += x * x * x * x;
    beyond2 += std::abs(x) > 6.0;
  }
  EXPECT_EQ(same, n);
  EXPECT_GT(differ, n * 9 / 10);
  const double mean = sum / n, var = sq / n - mean * mean;
  EXPECT_NEAR(mean, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(var), 3.0, 0.01);
  EXPECT_NEAR(quad / n / (var * var), 3.0, 0.05);   // a normal's kurtosis
  EXPECT_NEAR(double(beyond2) / n, 0.0455, 0.001);  // 4.55 % beyond 2 sigma
  EXPECT_EQ(to_8bit(-3.f), 0);
  EXPECT_EQ(to_8bit(254.5f), 255);
  EXPECT_EQ(to_8bit(300.f), 255);
  EXPECT_EQ(to_8bit(17.49f), 17);
}

TEST_F(CaptureImage, SynthWritesTheExtensionTheRigAndTheImages) {
  const CameraImages ci = camera_images(*session_);
  EXPECT_EQ(ci.version, 1);
  EXPECT_EQ(ci.cameras.size(), 8u);
  const CameraRig rig = read_rig(session_->path(ci.rig));
  EXPECT_EQ(rig.cameras[0].width, 1280);
  const Frame& f = session_->sequences[0].frames[0];
  ASSERT_EQ(f.extra["images"].size(), 8u);
  const Image img = read_image(session_->path(f.extra["images"][5].get<std::string>()));
  EXPECT_EQ(img.width, 1280);
  EXPECT_EQ(img.height, 1024);
  // How many cameras see each dot, as the renderer drew them: what a benchmark scores
  // markers from images against.
  const std::vector<int> views = cameras_seeing(*session_, f, load_markers(*session_, f).P, rig);
  EXPECT_EQ(f.extra["synth"]["cameras_seeing"].get<std::vector<int>>(), views);
  EXPECT_GT(std::count_if(views.begin(), views.end(), [](int v) { return v >= 2; }), 100);
}

TEST_F(CaptureImages, MarkersFromImagesMatchTheTruthAndRegisterAsTheyDo) {
  Session s = read_session(dir_->path());
  MarkersFromImagesOptions o;
  o.use = true;
  const MarkersFromImagesResult res = markers_from_images(s, o);
  ASSERT_EQ(res.frames.size(), 8u);
  // The true rig is in the session's frame: checked against the scans, left where it is.
  EXPECT_EQ(res.placement.frames, 4);
  EXPECT_FALSE(res.placement.moved);
  EXPECT_LE(res.placement.median_before_mm, 1.0);
  const CameraImages ci = camera_images(s);
  const CameraRig rig = read_rig(s.path(ci.rig));
  const Session truth_session = read_session(dir_->path());  // re-read: frames now point to the new files
  EXPECT_EQ(truth_session.sequences[0].frames[0].markers.rfind("markers-from-images/", 0), 0u);
  double sq = 0;
  long n = 0, visible2 = 0, named_right = 0, wrong = 0;
  for (size_t fi = 0; fi < s.sequences[0].frames.size(); ++fi) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "%04zu.csv", fi);
    const MarkerFrame got = read_markers(s.path("markers-from-images/" + s.sequences[0].name + "/" + stem), s.layout);
    // The truth: the synth's marker file (noise 0), written before --use rewrote the paths.
    const MarkerFrame truth = read_markers(s.path(s.sequences[0].name + "/" + std::string(stem)), s.layout);
    const std::vector<int> views = cameras_seeing(truth_session, truth_session.sequences[0].frames[fi], truth.P, rig);
    for (Eigen::Index m = 0; m < truth.P.rows(); ++m) {
      if (views[m] >= 2) ++visible2;
      if (!got.seen[m]) continue;
      const double e = (Vec3(got.P.row(m)) - Vec3(truth.P.row(m))).norm();
      if (e > 2.0) {
        ++wrong;  // a swapped or misplaced name
        continue;
      }
      sq += e * e;
      ++n;
      if (views[m] >= 2) ++named_right;
    }
  }
  const double rms = std::sqrt(sq / std::max(1L, n));
  std::printf("markers from images: %ld named right of %ld seen by 2+ cameras, %ld wrong, RMS %.3f mm\n", named_right, visible2, wrong,
              rms);
  EXPECT_EQ(wrong, 0);
  EXPECT_LE(rms, 0.3);
  EXPECT_GE(named_right, 0.99 * visible2);

  // Registration from these markers against registration from the true markers where the
  // images found them (the same markers, only their positions differ): within 0.02 mm.
  auto register_all = [&](const Session& ses) {
    register_session(ses);
    std::vector<MatX3> out;
    for (size_t fi = 0; fi < ses.sequences[0].frames.size(); ++fi)
      out.push_back(load_registered(ses, ses.sequences[0].name, static_cast<int>(fi)).V);
    std::filesystem::remove_all(ses.path("registered"));
    return out;
  };
  const auto from_images = register_all(truth_session);
  Session seen = truth_session;
  for (size_t fi = 0; fi < seen.sequences[0].frames.size(); ++fi) {
    char stem[32];
    std::snprintf(stem, sizeof stem, "%04zu.csv", fi);
    const std::string seq = seen.sequences[0].name;
    MarkerFrame truth = read_markers(s.path(seq + "/" + stem), s.layout);
    truth.seen = read_markers(s.path("markers-from-images/" + seq + "/" + stem), s.layout).seen;
    const std::string rel = "true-markers-seen/" + seq + "/" + stem;
    std::filesystem::create_directories(seen.path(rel).parent_path());
    write_markers(seen.path(rel), s.layout, truth);
    seen.sequences[0].frames[fi].markers = rel;
  }
  const auto from_truth = register_all(seen);
  double sum = 0;
  for (size_t fi = 0; fi < from_truth.size(); ++fi) sum += (from_images[fi] - from_truth[fi]).rowwise().norm().mean();
  std::printf("registration from image markers: %.4f mm from registration from the true markers\n", sum / from_truth.size());
  EXPECT_LE(sum / from_truth.size(), 0.02);
}

// A rig in another frame (as calibrate writes it: its first camera's, turned 50° and half
// a metre away from the scanner's) is placed on the scans, and the markers come out where
// the true rig puts them.
TEST_F(CaptureImages, ARigInItsFirstCamerasFrameIsPlacedOnTheScans) {
  TempDir t;
  std::filesystem::copy(dir_->path(), t.path(), std::filesystem::copy_options::recursive);
  Session s = read_session(t.path());
  const CameraImages ci = camera_images(s);
  const CameraRig truth = read_rig(s.path(ci.rig));
  CameraRig in_cam0 = truth;
  const Camera c0 = truth.cameras[0];
  for (auto& c : in_cam0.cameras) {  // x = R X + t with X = c0.R^T (Y - c0.t), Y in cam0's frame
    c.R = c.R * c0.R.transpose();
    c.t = c.t - c.R * c0.t;
  }
  write_rig(s.path(ci.rig), in_cam0);
  // Scans named by another tool: the markers found keep the frame's own name.
  // (The markers the other test found are set aside: the frames read the true ones.)
  std::filesystem::remove_all(s.path("markers-from-images"));
  Sequence& seq = s.sequences[0];
  for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
    const std::string scan = seq.name + "/shot_" + std::to_string(117 + fi) + ".ply";
    std::filesystem::rename(s.path(seq.frames[fi].scan), s.path(scan));
    seq.frames[fi].scan = scan;
    char truth_markers[32];
    std::snprintf(truth_markers, sizeof truth_markers, "%04zu.csv", fi);
    seq.frames[fi].markers = seq.name + "/" + truth_markers;
  }
  write_session(s);
  MarkersFromImagesOptions o;
  const MarkersFromImagesResult res = markers_from_images(s, o);
  const RigPlacement& pl = res.placement;
  ASSERT_TRUE(pl.moved);
  EXPECT_GT(pl.median_before_mm, 50.0);
  EXPECT_LE(pl.median_after_mm, 1.0);
  EXPECT_GE(pl.inlier_fraction, 0.6);  // markers where the scanner sees no skin (grazing) count out
  EXPECT_LT(pl.runner_up_fraction, 0.7 * pl.inlier_fraction);
  // The placed rig is the true one.
  const CameraRig placed = read_rig(t / pl.rig_file);
  for (size_t c = 0; c < truth.cameras.size(); ++c) {
    EXPECT_LT((placed.cameras[c].center() - truth.cameras[c].center()).norm(), 0.5) << c;
    EXPECT_LT(Eigen::AngleAxisd(placed.cameras[c].R.transpose() * truth.cameras[c].R).angle() * 180 / M_PI, 0.05) << c;
  }
  // And so are the markers.
  long wrong = 0, n = 0, found = 0;
  double sq = 0;
  EXPECT_FALSE(std::filesystem::exists(s.path("markers-from-images/" + seq.name + "/0000.csv")));
  for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
    const std::string stem = "shot_" + std::to_string(117 + fi);
    EXPECT_EQ(frame_stem(seq, fi), stem);
    const MarkerFrame got = read_markers(s.path("markers-from-images/" + seq.name + "/" + stem + ".csv"), s.layout);
    const MarkerFrame want = read_markers(s.path(seq.frames[fi].markers), s.layout);
    for (Eigen::Index m = 0; m < want.P.rows(); ++m) {
      if (!got.seen[m]) continue;
      ++found;
      const double e = (Vec3(got.P.row(m)) - Vec3(want.P.row(m))).norm();
      if (e > 2.0)
        ++wrong;
      else
        sq += e * e, ++n;
    }
  }
  EXPECT_EQ(wrong, 0);
  EXPECT_GE(found, 0.95 * 8 * s.layout.markers.size());
  EXPECT_LE(std::sqrt(sq / std::max(1L, n)), 0.3);
  // A rig in other units (cm where the session has mm: every marker ten times as far
  // apart) fits the scans in no pose: refused, naming the file and the likely cause.
  CameraRig cm = in_cam0;
  for (auto& c : cm.cameras) c.t *= 10;
  write_rig(s.path(ci.rig), cm);
  EXPECT_TRUE(throws_error([&] { markers_from_images(s, o); }, {"rig.yml", "no rigid motion", "units"}));
}

// Dots glowing between 20 % and all of the brightest, small, under noise 5: found by their
// contrast with the skin around them, not by a level the bright dots set. Grey and white
// spots on the skin (a highlight, a fleck of paint), brighter than the skin in every
// channel, are not dots: what they add is not green.
TEST_F(CaptureImage, DimDotsAreFoundAndGreySpotsAreNot) {
  const Shot shot = first_shot();
  const CameraRig& rig = shot.rig;
  const MarkerFrame& truth = shot.dots;
  // The rig's first camera at half its resolution: dots of 2-4 px across, as on a small rig.
  Camera cam = rig.cameras[0];
  cam.K.topRows(2) *= 0.5;
  cam.width /= 2;
  cam.height /= 2;
  MarkerImageOptions mo;
  mo.noise = 5;
  mo.dot_brightness_min = 0.2;
  std::vector<uint8_t> visible;
  Image img = render_marker_image(cam, shot.V, shot.F, truth.P, mo, 3, &visible);
  std::vector<Eigen::Vector2d> dots;
  for (Eigen::Index m = 0; m < truth.P.rows(); ++m) {
    Eigen::Vector2d p;
    if (visible[m] && cam.project(Vec3(truth.P.row(m)), p)) dots.push_back(p);
  }
  // Spots of 2 px radius painted on lit skin, at least 10 px from every dot.
  std::vector<Eigen::Vector2d> flecks;
  std::mt19937 rng(5);
  const unsigned char colours[][3] = {{150, 150, 150}, {230, 230, 230}, {170, 160, 210}};
  for (int tries = 0; tries < 20000 && flecks.size() < 30; ++tries) {
    const Eigen::Vector2d c(std::uniform_int_distribution<int>(10, img.width - 11)(rng), std::uniform_int_distribution<int>(10, img.height - 11)(rng));
    const unsigned char* q = &img.rgba[(static_cast<size_t>(c.y()) * img.width + static_cast<int>(c.x())) * 4];
    if (q[2] < 40) continue;  // background or dark skin
    if (std::any_of(dots.begin(), dots.end(), [&](const Eigen::Vector2d& d) { return (d - c).norm() < 10; })) continue;
    if (std::any_of(flecks.begin(), flecks.end(), [&](const Eigen::Vector2d& d) { return (d - c).norm() < 10; })) continue;
    const auto& col = colours[flecks.size() % 3];
    for (int dy = -2; dy <= 2; ++dy)
      for (int dx = -2; dx <= 2; ++dx)
        if (dx * dx + dy * dy <= 4)
          std::copy(col, col + 3, &img.rgba[(static_cast<size_t>(c.y() + dy) * img.width + static_cast<int>(c.x() + dx)) * 4]);
    flecks.push_back(c);
  }
  ASSERT_EQ(flecks.size(), 30u);
  const std::vector<Spot> spots = detect_spots(img, cam);
  auto near = [&](const std::vector<Eigen::Vector2d>& at, const Spot& s, double r) {
    return std::any_of(at.begin(), at.end(), [&](const Eigen::Vector2d& d) { return (d - s.px).norm() < r; });
  };
  int found = 0, on_flecks = 0, elsewhere = 0;
  for (const auto& d : dots) found += std::any_of(spots.begin(), spots.end(), [&](const Spot& s) { return (s.px - d).norm() < 1.0; });
  for (const Spot& s : spots) {
    on_flecks += near(flecks, s, 4.0);
    elsewhere += !near(flecks, s, 4.0) && !near(dots, s, 2.0);
  }
  std::printf("%d of %zu dots found (dots at 20-100 %%, noise 5), %d spots on grey flecks, %d elsewhere\n", found, dots.size(),
              on_flecks, elsewhere);
  EXPECT_GT(dots.size(), 60u);
  EXPECT_GE(found, 0.8 * dots.size());  // 87 %; a cut relative to the brightest dots found 64 %
  EXPECT_EQ(on_flecks, 0);
  EXPECT_LE(elsewhere, 0.02 * dots.size());
}

// A dim dot beside a bright one (30-45 % of its glow, 5-6.5 px apart, their rims touching):
// each dot is cut at its own peak, so both are found at their centres; a lone dot under
// noise stays one spot. (Cut at the pair's brightest peak, every dim dot of a pair was lost.
// Nearer, at 4.5 px, a dim dot can be a mere shoulder of the bright one's rim, 2 noise σ
// over the saddle between them: not told from noise on a dot.)
TEST(CaptureDetect, ADimDotBesideABrightOneIsFoundToo) {
  Camera cam;
  cam.width = 480, cam.height = 360;
  cam.K << 1000, 0, 240, 0, 1000, 180, 0, 0, 1;
  Image img;
  img.width = cam.width, img.height = cam.height;
  std::vector<double> glow[3];  // skin, then each dot's Gaussian glow added (mostly green)
  for (auto& g : glow) g.assign(size_t(img.width) * img.height, 0);
  std::vector<Eigen::Vector2d> dots;
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  const auto add_dot = [&](const Eigen::Vector2d& c, double amplitude) {
    dots.push_back(c);
    for (int y = std::max(0, int(c.y()) - 6); y <= std::min(img.height - 1, int(c.y()) + 6); ++y)
      for (int x = std::max(0, int(c.x()) - 6); x <= std::min(img.width - 1, int(c.x()) + 6); ++x) {
        const double v = amplitude * std::exp(-(Eigen::Vector2d(x, y) - c).squaredNorm() / 2.0);
        glow[1][size_t(y) * img.width + x] += v;
        glow[0][size_t(y) * img.width + x] += 0.1 * v, glow[2][size_t(y) * img.width + x] += 0.1 * v;
      }
  };
  int pairs = 0;
  for (int gy = 0; gy < 4; ++gy)
    for (int gx = 0; gx < 6; ++gx) {
      const Eigen::Vector2d c(40 + 80 * gx + 10 * u(rng), 45 + 85 * gy + 10 * u(rng));
      add_dot(c, 120);
      if (gy == 3) continue;  // a lone dot
      const double angle = 2 * M_PI * u(rng), gap = 5.0 + 1.5 * u(rng), share = 0.3 + 0.15 * u(rng);
      add_dot(c + gap * Eigen::Vector2d(std::cos(angle), std::sin(angle)), share * 120);
      ++pairs;
    }
  std::normal_distribution<double> noise(0, 5);
  img.rgba.resize(size_t(img.width) * img.height * 4);
  const double skin[3] = {150, 105, 90};
  for (size_t k = 0; k < size_t(img.width) * img.height; ++k) {
    for (int ch = 0; ch < 3; ++ch) img.rgba[4 * k + ch] = uint8_t(std::clamp(skin[ch] + glow[ch][k] + noise(rng), 0.0, 255.0));
    img.rgba[4 * k + 3] = 255;
  }
  const std::vector<Spot> spots = detect_spots(img, cam);
  int found = 0;
  double worst = 0;
  for (const auto& d : dots) {
    double best = 1e9;
    for (const Spot& s : spots) best = std::min(best, (s.px - d).norm());
    found += best < 0.5;
    worst = std::max(worst, best);
  }
  std::printf("%d of %zu dots found (%d dim beside a bright one), %zu spots, worst centre %.2f px\n", found, dots.size(), pairs,
              spots.size(), worst);
  EXPECT_EQ(found, int(dots.size()));
  EXPECT_EQ(spots.size(), dots.size());  // no dot split, no spot between two
}

TEST_F(CaptureImage, DetectionDoesNotDependOnExposure) {
  const Shot shot = first_shot();
  std::vector<size_t> counts;
  for (double exposure : {0.5, 1.0, 1.8}) {
    MarkerImageOptions mo;
    mo.exposure = exposure;
    const Image img = render_marker_image(shot.rig.cameras[0], shot.V, shot.F, shot.dots.P, mo, 7);
    counts.push_back(detect_spots(img, shot.rig.cameras[0]).size());
  }
  EXPECT_GT(counts[1], 60u);
  for (size_t c : counts) EXPECT_NEAR(double(c), double(counts[1]), 0.02 * counts[1]);
}

}  // namespace

// A 16-bit camera image (a 12-bit sensor's levels, 0-4080) finds the dots the 8-bit one
// does, at the same places: detection reads its samples, not a copy cut to 8 bits (which
// would leave it 0-15 grey levels and no dot).
TEST_F(CaptureImage, DetectionReadsSixteenBitImagesAtFullDepth) {
  const CameraImages ci = camera_images(*session_);
  const CameraRig rig = read_rig(session_->path(ci.rig));
  const Frame& f = session_->sequences[0].frames[0];
  const Image eight = read_image(session_->path(f.extra["images"][3].get<std::string>()));
  TempDir t;
  write_as_camera(t / "deep", eight, ".png", true);
  const Image deep = read_image(t / "deep.png");
  ASSERT_EQ(deep.rgba16.size(), eight.rgba.size());
  int top = 0;
  for (size_t k = 0; k < deep.rgba16.size(); ++k)
    if (k % 4 != 3) top = std::max(top, int(deep.rgba16[k]));  // colour, not alpha
  EXPECT_LE(top, 4080);
  EXPECT_GT(top, 255);
  const auto a = detect_spots(eight, rig.cameras[3]), b = detect_spots(deep, rig.cameras[3]);
  ASSERT_GT(a.size(), 60u);
  ASSERT_EQ(a.size(), b.size());
  double worst = 0;
  for (size_t k = 0; k < a.size(); ++k) worst = std::max(worst, (a[k].px - b[k].px).norm());
  EXPECT_LT(worst, 0.05);
  std::printf("%zu dots in 8 and 16 bits, centres within %.4f px\n", a.size(), worst);
}

// The names markers_from_images wrote for every frame of the session's first sequence,
// against the true marker files: of the markers 2+ cameras see, how many were named on
// their dot; names more than 2 mm from it (wrong) and 1-2 mm off; the largest true move
// of a marker between two frames.
struct ImageNames {
  long seen2 = 0, named = 0, wrong = 0, off = 0, n = 0;
  double rms = 0, largest_move = 0;
};
ImageNames score_image_names(const Session& s) {
  const CameraRig rig = read_rig(s.path(camera_images(s).rig));
  const Sequence& seq = s.sequences[0];
  ImageNames r;
  double sq = 0;
  MatX3 last;
  for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
    const MarkerFrame truth = read_markers(s.path(seq.frames[fi].markers), s.layout);
    const MarkerFrame got = read_markers(image_markers_file(s, seq, fi), s.layout);
    const std::vector<int> views = cameras_seeing(s, seq.frames[fi], truth.P, rig);
    if (fi > 0) r.largest_move = std::max(r.largest_move, (truth.P - last).rowwise().norm().maxCoeff());
    last = truth.P;
    for (Eigen::Index m = 0; m < truth.P.rows(); ++m) {
      r.seen2 += views[m] >= 2;
      if (!got.seen[m]) continue;
      const double e = (Vec3(got.P.row(m)) - Vec3(truth.P.row(m))).norm();
      if (e > 2.0) {  // a point that is not its dot
        std::printf("frame %zu: %s named %.2f mm from its dot\n", fi, s.layout.markers[m].name.c_str(), e);
        ++r.wrong;
        continue;
      }
      sq += e * e, ++r.n;
      r.off += e > 1.0;
      r.named += views[m] >= 2;
    }
  }
  r.rms = std::sqrt(sq / std::max(1L, r.n));
  return r;
}

// 4 cameras at 800x600 with noise 4, dots glowing between 30 % and all of the brightest.
SynthOptions four_small_cameras(int seed, int frames) {
  SynthOptions o;
  o.seed = seed;
  o.sequences = 1;
  o.frames = frames;
  o.marker_noise_mm = 0;
  o.marker_miss_rate = 0;
  o.images = true;
  o.image_cameras = 4;
  o.image_width = 800;
  o.image_height = 600;
  o.image.noise = 4;
  o.image.dot_brightness_min = 0.3;
  o.calibration_views = 0;
  return o;
}

// A seated person's head moving up to ~20 mm between frames on the small rig: every frame
// after the first is named by following the head from the points (tracking from the last
// pose alone named a handful of markers a frame, some wrongly), each dot cut at its own
// brightness (a cut at the image's brightest green dropped the dim half).
TEST(CaptureMotion, MarkersFollowAMovingHeadWithDimDots) {
  TempDir t;
  SynthOptions o = four_small_cameras(29, 6);
  o.head_jerk_mm = 6;
  const auto& a = sample_assets();
  synthesize_session(a.model, a.layout, a.markers, t.path(), o);
  Session s = read_session(t.path());
  const MarkersFromImagesResult res = markers_from_images(s, MarkersFromImagesOptions{});
  const ImageNames r = score_image_names(s);
  std::printf("moving head (largest move %.1f mm a frame): %ld named of %ld seen by 2+ cameras, %ld wrong, %ld 1-2 mm off, RMS %.3f mm\n",
              r.largest_move, r.named, r.seen2, r.wrong, r.off, r.rms);
  EXPECT_GT(r.largest_move, 10.0);  // the session does move the head that far
  // None. An earlier version named 1 of 925 (in the first frame) on a point 2.9 mm from its
  // dot that only two views made; such points are now checked against the marker's named
  // neighbours.
  EXPECT_EQ(r.wrong, 0);
  EXPECT_LE(r.off, 0.01 * r.n);
  // The 90 % (93 % here): dim dots are found by their contrast with the skin
  // around them (a cut relative to the brightest dots named 79 %).
  EXPECT_GE(r.named, 0.9 * r.seen2);
  EXPECT_LE(r.rms, 0.15);
  for (const auto& f : res.frames) EXPECT_GE(f.found, 0.8 * res.frames[0].found) << "frame " << f.frame;
  // Markers the layout puts on one dot (brow_mid_R and dense_097 on the bundled one) are
  // named together, on one point: the assignment gave the dot to one, the other was missing.
  const MatX3& base = a.markers.P;
  int pairs = 0, together = 0;
  for (const Sequence& seq : s.sequences)
    for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
      const MarkerFrame got = read_markers(image_markers_file(s, seq, fi), s.layout);
      for (Eigen::Index m = 0; m < base.rows(); ++m)
        for (Eigen::Index j = m + 1; j < base.rows(); ++j) {
          if ((base.row(m) - base.row(j)).norm() > kSameDotMm || !(got.seen[m] || got.seen[j])) continue;
          ++pairs;
          together += got.seen[m] && got.seen[j] && (got.P.row(m) - got.P.row(j)).norm() < 1e-9;
        }
    }
  EXPECT_GT(pairs, 0);
  EXPECT_EQ(together, pairs);
}

// A face driven by a real Live Link Face take, 8 frames spread over it: between two frames
// the mouth opens or closes by more than the layout's spacing, so a mouth marker's last
// offset carries its prediction onto a neighbour's dot. Markers up to 7 mm apart are named
// only as a pair (before: 8 wrong names, jaw and lip markers on their partner's dot), and
// markers lost since such a frame are looked for again from their rest pose (1076 named
// before that round, 1136 with it). Markers the tight gate leaves are predicted by the
// field of their neighbours' motion: 1237 (1136 by their named neighbours' mean shift).
TEST(CaptureMotion, AMouthThatMovedFarIsNotNamedOnANeighboursDot) {
  TempDir t;
  SynthOptions o = four_small_cameras(29, 8);
  o.performances = {{std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv"}};
  const auto& a = sample_assets();
  synthesize_session(a.model, a.layout, a.markers, t.path(), o);
  Session s = read_session(t.path());
  markers_from_images(s, MarkersFromImagesOptions{});
  const ImageNames r = score_image_names(s);
  std::printf("real performance (largest move %.1f mm a frame): %ld named of %ld seen by 2+ cameras, %ld wrong\n", r.largest_move, r.named,
              r.seen2, r.wrong);
  EXPECT_GT(r.largest_move, 8.0);  // the mouth does move farther than the spacing
  EXPECT_EQ(r.wrong, 0);
  EXPECT_GE(r.named, 0.76 * r.seen2);
}

// A jaw that dropped farther since the last frame than the layout's spacing (turned 8
// degrees about its hinge, the chin 14 mm down and back, the cheeks stretching over 30 mm),
// the face above the mouth named: many of the jaw's markers lie nearer another marker's dot
// than their own, and the field followed from the named edge inwards puts nearly every
// marker nearest its own dot (hard nearest-neighbour matches with a closing gate: 25 of 70).
TEST(CaptureMotion, AJawThatMovedFartherThanTheSpacingIsFollowedFromItsNamedEdge) {
  const MatX3& base = sample_assets().markers.P;
  const Vec3 hinge(0, -5, 30);
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(8 * M_PI / 180, Vec3::UnitX()).toRotationMatrix();
  MarkerFrame named = MarkerFrame::unseen(static_cast<int>(base.rows()));
  std::vector<int> missing;
  std::vector<Vec3> points;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    const Vec3 b = base.row(m).transpose();
    const double share = std::clamp((-20 - b.y()) / 30, 0.0, 1.0);
    const Vec3 at = b + share * (turn * (b - hinge) + hinge - b);
    if (share == 0) {
      set_marker_by_hand(named, static_cast<int>(m), at);
    } else {
      missing.push_back(static_cast<int>(m));
      points.push_back(at);  // point i is missing marker i's dot
    }
  }
  points.emplace_back(200, 0, 100);  // a stray point off the face
  const MatX3 at = follow_face(base, base, named, points, missing);
  ASSERT_EQ(at.rows(), static_cast<Eigen::Index>(missing.size()));
  const auto nearest = [&](const Vec3& x) {
    size_t best = 0;
    for (size_t k = 1; k < points.size(); ++k)
      if ((points[k] - x).norm() < (points[best] - x).norm()) best = k;
    return best;
  };
  int nearer_other = 0, own = 0, other = 0;
  double farthest = 0;
  for (size_t i = 0; i < missing.size(); ++i) {
    const Vec3 b = base.row(missing[i]).transpose();
    farthest = std::max(farthest, (points[i] - b).norm());
    nearer_other += nearest(b) != i;
    const size_t k = nearest(at.row(i).transpose());
    (k == i ? own : other) += (points[k] - Vec3(at.row(i))).norm() < 2.0;
  }
  std::printf("jaw: %zu markers moved up to %.1f mm, %d nearer another's dot at rest; followed: %d on their own dot, %d on another's\n",
              missing.size(), farthest, nearer_other, own, other);
  EXPECT_GT(farthest, 12.0);
  EXPECT_GT(nearer_other, static_cast<int>(missing.size()) / 4);  // a prediction left at rest names neighbours
  EXPECT_GE(own, 0.9 * missing.size());
  EXPECT_EQ(other, 0);
}

// Stray green spots in every view (another rig's dots, reflections): most points the rig
// triangulates are crossings of stray rays, off the skin, and the median point lies far
// from the scans. The true rig is still kept as given, on the points that agree (and
// how many is said); a rig in other units is still refused.
TEST_F(CaptureImages, ATrueRigIsKeptOnThePointsThatAgreeAmongStraySpots) {
  TempDir t;
  std::filesystem::copy(dir_->path(), t.path(), std::filesystem::copy_options::recursive);
  Session s = read_session(t.path());
  std::mt19937_64 rng(5);
  for (auto& f : s.sequences[0].frames)
    for (const auto& rel : f.extra["images"]) {
      const auto p = s.path(rel.get<std::string>());
      cv::Mat img = cv::imread(p.string());
      std::uniform_int_distribution<int> x(0, img.cols - 1), y(0, img.rows - 1);
      for (int k = 0; k < 150; ++k) cv::circle(img, cv::Point(x(rng), y(rng)), 2, cv::Scalar(60, 235, 90), cv::FILLED);
      ASSERT_TRUE(cv::imwrite(p.string(), img));
    }
  MarkersFromImagesOptions o;
  const MarkersFromImagesResult res = markers_from_images(s, o);
  const RigPlacement& pl = res.placement;
  std::printf("stray spots: %d of %d points on the scans, median %.2f mm\n", pl.points_on_scans, pl.points, pl.median_before_mm);
  EXPECT_GT(pl.median_before_mm, 1.0);  // the median alone would not keep the rig
  EXPECT_FALSE(pl.moved);
  EXPECT_GE(pl.points_on_scans, 20);
  CameraRig cm = read_rig(s.path(camera_images(s).rig));
  for (auto& c : cm.cameras) c.t *= 10;
  write_rig(s.path(camera_images(s).rig), cm);
  EXPECT_TRUE(throws_error([&] { markers_from_images(s, o); }, {"rig.yml", "no rigid motion"}));
}

// One frame's images listed in the wrong camera order (cables swapped, a capture tool's
// bug): its spots pair into points that are no dot, and no head pose puts the markers on
// them. That frame is left unnamed and says why; the frames after it are named from their
// own points as before, and no name anywhere is wrong (before: it named 3 markers, all on
// points that were not their dots).
TEST_F(CaptureImages, AFrameWhoseImagesAreInTheWrongOrderIsLeftUnnamed) {
  TempDir t;
  std::filesystem::copy(dir_->path(), t.path(), std::filesystem::copy_options::recursive);
  Session s = read_session(t.path());
  const Session truth = read_session(t.path());
  constexpr size_t kSwapped = 3;
  auto& images = s.sequences[0].frames[kSwapped].extra["images"];
  for (size_t c = 0; c + 1 < images.size(); c += 2) std::swap(images[c], images[c + 1]);
  write_session(s);
  s = read_session(t.path());
  const MarkersFromImagesResult res = markers_from_images(s, MarkersFromImagesOptions{});
  ASSERT_EQ(res.frames.size(), 8u);
  const Sequence& seq = s.sequences[0];
  long wrong = 0;
  for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
    const MarkerFrame got = read_markers(image_markers_file(s, seq, fi), s.layout);
    const MarkerFrame dots = load_markers(truth, truth.sequences[0].frames[fi]);
    for (Eigen::Index m = 0; m < got.P.rows(); ++m) wrong += got.seen[m] && (Vec3(got.P.row(m)) - Vec3(dots.P.row(m))).norm() > 2.0;
  }
  const FrameMarkersReport& bad = res.frames[kSwapped];
  std::printf("swapped images: frame %zu names %d (flags: %s), frame %zu after it %d, frame 0 %d; %ld wrong names\n", kSwapped, bad.found,
              join(bad.flags, "; ").c_str(), kSwapped + 1, res.frames[kSwapped + 1].found, res.frames[0].found, wrong);
  EXPECT_EQ(wrong, 0);
  EXPECT_EQ(bad.found, 0);
  EXPECT_NE(join(bad.flags, ";").find("no head pose explains the points"), std::string::npos);
  for (size_t fi = kSwapped + 1; fi < res.frames.size(); ++fi)
    EXPECT_GE(res.frames[fi].found, 0.95 * res.frames[0].found) << "frame " << fi;
}

// Of two layout markers 5 mm apart, one named while the other is not keeps its name only
// when a spot no point took lies where the other would be had it moved with it (a partner
// too dim for a second camera); with no such spot, or with that spot in a point, the lone
// name is taken back and the marker left unsure.
TEST(CaptureMotion, ALoneNameOfACloseMarkerNeedsItsPartnersSpot) {
  CameraRig rig;
  rig.cameras.resize(2);  // both at the origin looking down +z; camera 1 sees nothing here
  MatX3 base(6, 3);       // 0 and 1 a close pair; the others 15 mm apart, the layout's spacing
  base << 0, 0, 500, 5, 0, 500, 30, 0, 500, 45, 0, 500, 60, 0, 500, 75, 0, 500;
  auto frame = [&](const Vec3& spot_at, bool spot_in_a_point) {
    FrameMarkers fm;
    fm.spots.resize(2);
    Spot own, other;
    own.px = other.px = Eigen::Vector2d::Zero();  // pixels: not read here
    own.xn = Eigen::Vector2d(0.5, 0.2) / 500;  // marker 0's, in its point
    other.xn = spot_at.head<2>() / spot_at.z();
    fm.spots[0] = {own, other};
    TriangulatedPoint p;
    p.X = Vec3(0.5, 0.2, 500);
    p.views = {{0, 0}};
    if (spot_in_a_point) p.views.push_back({0, 1});
    fm.points = {p};
    LabelResult& L = fm.labels;
    L.markers = MarkerFrame::unseen(6);
    set_marker_by_hand(L.markers, 0, p.X);  // moved 0.5 mm right, 0.2 mm up
    set_marker_by_hand(L.markers, 2, Vec3(30, 0, 500));
    L.point_of_marker = {0, -1, -1, -1, -1, -1};
    L.unsure.assign(6, 0);
    drop_lone_close_pairs(fm, rig, base);
    return fm.labels;
  };
  const Vec3 partner(5.5, 0.2, 500);  // where marker 1 is had it moved as marker 0 did
  const LabelResult dim = frame(partner + Vec3(0.3, -0.2, 0), false);
  EXPECT_TRUE(dim.markers.seen[0]);
  EXPECT_EQ(dim.unsure[0], 0);
  EXPECT_TRUE(dim.markers.seen[2]);
  const LabelResult moved = frame(partner + Vec3(2.5, 0, 0), false);  // no spot within a fifth of 5 mm
  EXPECT_FALSE(moved.markers.seen[0]);
  EXPECT_EQ(moved.unsure[0], 1);
  EXPECT_EQ(moved.point_of_marker[0], -1);
  EXPECT_TRUE(moved.markers.seen[2]);              // no partner: kept
  const LabelResult taken = frame(partner, true);  // the spot is in a point: not the partner's alone
  EXPECT_FALSE(taken.markers.seen[0]);
}
