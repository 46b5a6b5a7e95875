// The camera rig file, projection as OpenCV has it, the naming of triangulated points
// (optimal assignment, unsure names left missing) and bundle adjustment of a rig from
// checkerboard sightings: the capture steps that need no image.
#include <opencv2/calib3d.hpp>
#include <random>

#include "core/capture/bundle_adjust.h"
#include "core/capture/checkerboard.h"
#include "core/capture/detect_markers.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

TEST(Capture, TheRigFileIsOpenCvYamlAndRoundTrips) {
  TempDir t;
  const CameraRig rig = small_rig();
  write_rig(t / "rig.yml", rig);
  const std::string text = read_text(t / "rig.yml");
  EXPECT_EQ(text.rfind("%YAML:1.0", 0), 0u) << text.substr(0, 40);
  // Any OpenCV program reads it.
  cv::FileStorage fs((t / "rig.yml").string(), cv::FileStorage::READ);
  ASSERT_TRUE(fs.isOpened());
  EXPECT_EQ(static_cast<int>(fs["camera_count"]), 4);
  cv::Mat K;
  fs["camera_2_K"] >> K;
  EXPECT_NEAR(K.at<double>(0, 0), rig.cameras[2].K(0, 0), 1e-9);
  const CameraRig back = read_rig(t / "rig.yml");
  ASSERT_EQ(back.cameras.size(), 4u);
  for (size_t c = 0; c < 4; ++c) {
    EXPECT_EQ(back.cameras[c].name, rig.cameras[c].name);
    EXPECT_TRUE(assert_near(back.cameras[c].K, rig.cameras[c].K, 1e-9));
    EXPECT_TRUE(assert_near(back.cameras[c].R, rig.cameras[c].R, 1e-9));
    EXPECT_TRUE(assert_near(back.cameras[c].t, rig.cameras[c].t, 1e-9));
    EXPECT_TRUE(assert_near(back.cameras[c].dist, rig.cameras[c].dist, 1e-12));
    EXPECT_EQ(back.cameras[c].width, 640);
  }
  // A missing key is named, with the file.
  std::string broken = text;
  broken.replace(broken.find("camera_1_R"), 10, "camera_1_Q");
  write_text(t / "broken.yml", broken);
  EXPECT_TRUE(throws_error([&] { read_rig(t / "broken.yml"); }, {"broken.yml", "camera_1_R", "missing"}));
}

// Our projection (used to render and to triangulate) is OpenCV's, distortion included.
TEST(Capture, ProjectionIsOpenCvs) {
  const CameraRig rig = small_rig();
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-80, 80);
  for (const Camera& c : rig.cameras) {
    std::vector<cv::Point3d> X;
    for (int i = 0; i < 50; ++i) X.emplace_back(u(rng), u(rng), -600 + u(rng));
    cv::Mat K(3, 3, CV_64F), R(3, 3, CV_64F), D(1, 5, CV_64F), rvec, t(3, 1, CV_64F);
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) {
        K.at<double>(r, k) = c.K(r, k);
        R.at<double>(r, k) = c.R(r, k);
      }
      t.at<double>(r) = c.t[r];
    }
    for (int k = 0; k < 5; ++k) D.at<double>(k) = c.dist[k];
    cv::Rodrigues(R, rvec);
    std::vector<cv::Point2d> px;
    cv::projectPoints(X, rvec, t, K, D, px);
    for (size_t i = 0; i < X.size(); ++i) {
      Eigen::Vector2d p;
      ASSERT_TRUE(c.project(Vec3(X[i].x, X[i].y, X[i].z), p));
      EXPECT_NEAR(p.x(), px[i].x, 1e-6);
      EXPECT_NEAR(p.y(), px[i].y, 1e-6);
    }
  }
}

TEST(Capture, AssignmentIsOptimal) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 10);
  for (int trial = 0; trial < 30; ++trial) {
    const int n = 1 + trial % 5, m = n + trial % 3;
    Eigen::MatrixXd C(n, m);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < m; ++j) C(i, j) = u(rng);
    const std::vector<int> a = min_cost_assignment(C);
    double got = 0;
    std::vector<int> used(m, 0);
    for (int i = 0; i < n; ++i) {
      ASSERT_GE(a[i], 0);
      EXPECT_EQ(used[a[i]]++, 0);
      got += C(i, a[i]);
    }
    // Brute force over every injective choice.
    std::vector<int> cols(m);
    for (int j = 0; j < m; ++j) cols[j] = j;
    double best = 1e300;
    do {
      double s = 0;
      for (int i = 0; i < n; ++i) s += C(i, cols[i]);
      best = std::min(best, s);
    } while (std::next_permutation(cols.begin(), cols.end()));
    EXPECT_NEAR(got, best, 1e-9) << "trial " << trial;
  }
}

TEST(Capture, AnUnsureNameIsLeftMissingNotGuessed) {
  MatX3 pred(2, 3);
  pred << 0, 0, 0, 20, 0, 0;
  // Two points equally near the first marker's prediction; the second marker's is clear.
  const std::vector<Vec3> pts = {Vec3(1, 0, 0), Vec3(-1, 0, 0), Vec3(20.5, 0, 0)};
  const LabelResult r = label_points(pts, pred);
  EXPECT_EQ(r.markers.seen[0], 0);
  EXPECT_EQ(r.markers.seen[1], 1);
  EXPECT_EQ(r.point_of_marker[1], 2);
  EXPECT_EQ(r.ambiguous, 1);
  // Nothing within the gate: missing, not the nearest far point.
  const LabelResult far = label_points({Vec3(30, 0, 0)}, pred);
  EXPECT_EQ(far.markers.count_seen(), 0);
}

// A point two markers could take (two dots 2 mm apart seen as one, or a point made of two
// dots' spots) gets neither name; nor one beside a marker named already. A point at its
// own marker stays named beside a marker 2 mm away, and two markers the layout puts on one
// dot are no rivals.
TEST(Capture, APointTwoMarkersCouldTakeIsLeftUnnamed) {
  MatX3 pred(3, 3);
  pred << 0, 0, 0, 2, 0, 0, 20, 0, 0;
  const LabelResult between = label_points({Vec3(1.1, 0, 0), Vec3(20.1, 0, 0)}, pred);
  EXPECT_EQ(between.markers.seen[0] + between.markers.seen[1], 0);
  EXPECT_EQ(between.markers.seen[2], 1);
  EXPECT_GE(between.ambiguous, 1);
  const LabelResult own = label_points({Vec3(0.1, 0, 0), Vec3(2.05, 0, 0)}, pred);
  EXPECT_EQ(own.markers.count_seen(), 2);
  EXPECT_EQ(own.point_of_marker[0], 0);
  EXPECT_EQ(own.point_of_marker[1], 1);
  // Marker 1 named already (at 2, 0, 0): a point 1.3 mm from it is not given to marker 0,
  // whose prediction is 0.9 mm away.
  MatX3 named = MatX3::Constant(1, 3, std::numeric_limits<double>::quiet_NaN());
  named.row(0) << 2, 0, 0;
  MatX3 missing(1, 3);
  missing << 0, 0, 0;
  EXPECT_EQ(label_points({Vec3(0.9, 0, 0)}, missing, {}, &named).markers.count_seen(), 0);
  EXPECT_EQ(label_points({Vec3(0.9, 0, 0)}, missing).markers.count_seen(), 1);
  // One dot under two names (a dense marker on a candidate's spot): named, not unsure.
  MatX3 twice(2, 3);
  twice << 0, 0, 0, 0.2, 0, 0;
  EXPECT_EQ(label_points({Vec3(0.1, 0, 0)}, twice).ambiguous, 0);
}

// The joint adjustment from a rig and board poses put off by up to 1° and 10 mm (and the
// intrinsics by 1 %, 4 px and 0.02 in k1): on exact corners, back to the truth; on corners
// with 0.05 px noise, one of them misdetected by 36 px, where the same corners without it
// lead (the corner is found and dropped).
TEST(Capture, BundleAdjustmentRecoversAPerturbedRig) {
  const CameraRig truth = small_rig();
  const Checkerboard board{9, 6, 20};
  const auto poses = board_poses(10, Vec3(0, 0, -600), Vec3(0, 0, 1), board, 5);
  std::vector<Vec3> target;
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c) target.emplace_back(c * board.square_mm, r * board.square_mm, 0);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  auto sightings_with = [&](double noise_px) {
    std::normal_distribution<double> noise(0, noise_px);
    std::vector<TargetSighting> out;
    for (int c = 0; c < 4; ++c)
      for (int v = 0; v < static_cast<int>(poses.size()); ++v) {
        TargetSighting s;
        s.camera = c;
        s.view = v;
        bool inside = true;
        for (const auto& p : target) {
          Eigen::Vector2d px;
          inside = inside && truth.cameras[c].project(poses[v].R * p + poses[v].t, px) && px.x() > 0 && px.y() > 0 &&
                   px.x() < truth.cameras[c].width && px.y() < truth.cameras[c].height;
          s.pixels.push_back(px + Eigen::Vector2d(noise(rng), noise(rng)));
        }
        if (inside) out.push_back(std::move(s));
      }
    return out;
  };
  // The truth relative to camera 0 (the gauge), then a start put off from it.
  const Camera ref = truth.cameras[0];
  std::vector<Camera> want;
  for (const auto& c : truth.cameras) {
    Camera o = c;
    o.R = c.R * ref.R.transpose();
    o.t = c.t - o.R * ref.t;
    want.push_back(o);
  }
  std::vector<TargetPose> views_want;
  for (const auto& p : poses) views_want.push_back({ref.R * p.R, ref.R * p.t + ref.t});
  auto turn = [&](double deg) { return Eigen::AngleAxisd(deg * M_PI / 180, Vec3(u(rng), u(rng), u(rng)).normalized()).toRotationMatrix(); };
  std::vector<Camera> start = want;
  for (size_t c = 0; c < start.size(); ++c) {
    if (c > 0) {
      start[c].R = turn(1.0) * start[c].R;
      start[c].t += 10 * Vec3(u(rng), u(rng), u(rng)).normalized();
    }
    start[c].K(0, 0) *= 1.01;
    start[c].K(1, 2) += 4;
    start[c].dist[0] += 0.02;
  }
  std::vector<TargetPose> views_start = views_want;
  for (auto& v : views_start) {
    v.R = turn(1.0) * v.R;
    v.t += 10 * Vec3(u(rng), u(rng), u(rng)).normalized();
  }
  auto angle = [](const Camera& a, const Camera& b) { return Eigen::AngleAxisd(a.R.transpose() * b.R).angle() * 180 / M_PI; };

  const auto exact = sightings_with(1e-12);
  ASSERT_GT(exact.size(), 20u);
  std::vector<Camera> cams = start;
  std::vector<TargetPose> views = views_start;
  const BundleReport rep = adjust_rig(cams, views, target, exact);
  EXPECT_TRUE(rep.converged);
  EXPECT_LT(rep.rms_px, 1e-4);
  for (size_t c = 0; c < cams.size(); ++c) {
    EXPECT_LT(angle(cams[c], want[c]), 1e-4) << c;
    EXPECT_LT((cams[c].center() - want[c].center()).norm(), 1e-3) << c;
    EXPECT_NEAR(cams[c].K(0, 0), want[c].K(0, 0), 1e-3) << c;
    EXPECT_NEAR(cams[c].dist[0], want[c].dist[0], 1e-6) << c;
  }
  EXPECT_LT((views[0].t - views_want[0].t).norm(), 1e-3);

  const auto noisy = sightings_with(0.05);
  auto spoiled = noisy;
  spoiled[3].pixels[10] += Eigen::Vector2d(30, -20);
  std::vector<Camera> clean_cams = start, spoiled_cams = start;
  std::vector<TargetPose> clean_views = views_start, spoiled_views = views_start;
  const BundleReport clean = adjust_rig(clean_cams, clean_views, target, noisy);
  const BundleReport bad = adjust_rig(spoiled_cams, spoiled_views, target, spoiled);
  EXPECT_NEAR(clean.rms_px, 0.05 * std::sqrt(2.0), 0.01);
  EXPECT_EQ(clean.rejected, 0);
  EXPECT_EQ(bad.rejected, 1);  // the misdetected corner, found and dropped
  for (size_t c = 0; c < cams.size(); ++c) {
    EXPECT_LT(angle(spoiled_cams[c], clean_cams[c]), 0.01) << c;
    EXPECT_LT((spoiled_cams[c].center() - clean_cams[c].center()).norm(), 0.1) << c;
    EXPECT_LT(angle(clean_cams[c], want[c]), 0.25) << c;
    EXPECT_LT((clean_cams[c].center() - want[c].center()).norm(), 1.5) << c;
  }
}
