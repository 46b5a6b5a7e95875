// The editor in a real window under X (Xvfb in CI, started by scripts/run-tests.sh), driven
// by scripted mouse and key input that goes through ImGui first, as real input does.
#include <cstdlib>

#include "core/capture/camera_rig.h"
#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "core/model/posing.h"
#include "core/io/session.h"
#include "ui/sample_person.h"
#include <nlohmann/json.hpp>
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

// The sample person's model as the editor builds it on first start, built once for every
// GUI test of this build. Only EditorPosesTheSampleModelByDraggingAHandle starts from an
// empty cache, to see the editor build it itself.
std::filesystem::path shared_sample_model() {
  const auto name = ui::sample_model_path().filename();
  return shared_fixture("gui-sample-model", [&](const std::filesystem::path& d) { ui::build_sample_model(asset_dir(), d / name); }) / name;
}

// XDG_CACHE_HOME for an editor run in t that finds the sample model already built.
std::string cache_with_sample_model(const TempDir& t) {
  const auto cache = t / "cache/facerig";
  std::filesystem::create_directories(cache);
  std::filesystem::copy_file(shared_sample_model(), cache / ui::sample_model_path().filename(),
                             std::filesystem::copy_options::overwrite_existing);
  return "XDG_CACHE_HOME=" + (t / "cache").string() + " ";
}

}  // namespace

TEST(Gui, EditorPosesTheSampleModelByDraggingAHandle) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  // A fresh cache: the editor must build the sample person's model itself on first start.
  const std::string env = "XDG_CACHE_HOME=" + (t / "cache").string() + " ";
  const auto out = [&](const char* n) { return (t / n).string(); };
  // Follow off: the drag of one handle alone (ADragInTheFrontViewBringsTheWholeExpression
  // tests what follows it).
  write_text(t / "script.txt",
             "wait 3\n"
             "follow off\n"
             "dump " +
                 out("before.ply") +
                 "\n"
                 "grab lip_corner_L\n"
                 "drag 24 -16\n"
                 "wait 2\n"
                 "dump " +
                 out("after.ply") +
                 "\n"
                 "screenshot " +
                 out("editor.png") +
                 "\n"
                 "key ctrl+z\n"
                 "wait 2\n"
                 "dump " +
                 out("undone.ply") +
                 "\n"
                 "keyframe 0\n"
                 "key ctrl+shift+z\n"
                 "keyframe 1.5\n"
                 "export " +
                 out("pose.glb") +
                 "\n"
                 "export-timeline " +
                 out("timeline.glb") +
                 "\n"
                 "key ctrl+z\n"
                 "wait 2\n"
                 "grab lip_corner_L\n"
                 "drag 160 -110\n"
                 "wait 2\n"
                 "dump " +
                 out("far.ply") +
                 "\n"
                 "save-poses " +
                 out("far.json") +
                 "\n"
                 "quit\n");
  const std::string cmd = env + facerig_exe().string() + " edit --size 1280x800 --script " + out("script.txt");
  ASSERT_EQ(run_shell(cmd), 0) << cmd;
  ASSERT_TRUE(std::filesystem::exists(t / "cache/facerig/sample-v4.facerig"));  // trained and cached

  const Mesh before = read_mesh(t / "before.ply"), after = read_mesh(t / "after.ply"), undone = read_mesh(t / "undone.ply");
  ASSERT_EQ(before.num_vertices(), after.num_vertices());
  const RigModel model = load_model(t / "cache/facerig/sample-v4.facerig");
  int lc = -1;
  for (int k = 0; k < model.num_controls(); ++k)
    if (model.layout.markers[model.controls[k]].name == "lip_corner_L") lc = k;
  ASSERT_GE(lc, 0);
  const Vec3 handle = model.base_markers.P.row(model.controls[lc]);
  const Eigen::VectorXd moved = (after.V - before.V).rowwise().norm();
  double near = 0, back = 0, back_max = 0;
  int n_near = 0, n_back = 0;
  const double zmin = before.V.col(2).minCoeff(), zmax = before.V.col(2).maxCoeff();
  for (int i = 0; i < before.num_vertices(); ++i) {
    if ((Vec3(before.V.row(i)) - handle).norm() < 15) {
      near += moved[i];
      ++n_near;
    }
    // The back of the head: the rear quarter, above the ears' middle (not the neck).
    if (before.V(i, 2) < zmin + 0.25 * (zmax - zmin) && before.V(i, 1) > handle.y() + 60) {
      back += moved[i];
      back_max = std::max(back_max, moved[i]);
      ++n_back;
    }
  }
  ASSERT_GT(n_near, 10);
  ASSERT_GT(n_back, 100);
  EXPECT_GT(near / n_near, 1.0);  // the mesh moved near the dragged handle...
  // ...and little at the back of the head. Not zero: in the kit itself a full smile moves
  // the back of the scalp by 0.9 mm on average.
  EXPECT_LT(back / n_back, 0.1 * near / n_near);
  std::printf("moved near the handle %.2f mm, at the back %.3f mm (max %.3f)\n", near / n_near, back / n_back, back_max);
  EXPECT_LT(back_max, 1.0);
  EXPECT_TRUE(assert_near(undone.V, before.V, 1e-9));  // Ctrl+Z took the drag back

  // A drag far past the training range: the face keeps going and the skin point bound to
  // each handle stays on it (the mirrored partner's too).
  const Mesh far = read_mesh(t / "far.ply");
  const Eigen::VectorXd d = load_pose_document(t / "far.json", model).current;
  Eigen::VectorXd lo, hi;
  model.control_ranges(lo, hi);
  const double range = (hi.segment<3>(3 * lc) - lo.segment<3>(3 * lc)).norm(), dragged = d.segment<3>(3 * lc).norm();
  EXPECT_GT(dragged, range) << "the drag should go past the training range";
  const MatX3 rest = model.bound_points(model.base.V), bound = model.bound_points(far.V);
  double worst = 0;
  for (int k = 0; k < model.num_controls(); ++k)
    worst = std::max(worst, (bound.row(k) - rest.row(k) - d.segment<3>(3 * k).transpose()).norm());
  std::printf("dragged %.1f mm (training range %.1f mm): the skin is at most %.4f mm from its handle\n", dragged, range, worst);
  EXPECT_LT(worst, 0.1);

  // The exported glTF passes the Khronos validator and reads back (in metres).
  const std::string validate =
      "node " + std::string(FACERIG_TEST_SOURCE_DIR) + "/tools/validate-gltf.js " + out("pose.glb") + " " + out("timeline.glb");
  EXPECT_EQ(run_shell(validate), 0) << validate;
  const Mesh pose = read_mesh(t / "pose.glb");
  ASSERT_EQ(pose.num_vertices(), after.num_vertices());
  EXPECT_TRUE(assert_near(MatX3(pose.V * 1000.0), after.V, 1e-3));
  EXPECT_EQ(pose.num_faces(), model.base.num_faces());
  const Mesh timeline = read_mesh(t / "timeline.glb");
  EXPECT_GE(timeline.targets.size(), 10u);

  // The screenshot shows the face in the viewport, right of the panels.
  const Image img = read_image(t / "editor.png");
  ASSERT_EQ(img.width, 1280);
  auto px = [&](int x, int y) { return &img.rgba[(size_t(y) * img.width + x) * 4]; };
  int skin = 0;
  for (int y = 200; y < 600; y += 8)
    for (int x = 650; x < 1000; x += 8) skin += px(x, y)[0] > px(x, y)[2] + 20 && px(x, y)[0] > 90;
  EXPECT_GT(skin, 0.6 * (50 * 44));
  // Kept beside the test outputs (the README shows the Follow-on picture of
  // ADragInTheFrontViewBringsTheWholeExpression instead).
  std::filesystem::copy_file(t / "editor.png", std::filesystem::path(FACERIG_TEST_OUTPUT_DIR).parent_path() / "editor.png",
                             std::filesystem::copy_options::overwrite_existing);
}

// The sample person's lip corners pulled 13.8 mm up and out in the front view with every
// other handle held (Follow off: a combination no training frame came near, its depth at
// rest). The linear trend ran that out into a muzzle, the mouth and nose 28.6 mm forward;
// past twice the training range the model's input grows as the square root of the
// overshoot (RigModel::bounded_input), and the mouth stays a mouth. The skin still
// follows the handles.
TEST(SamplePerson, HandlesPulledWhereNoFrameWentMakeNoMuzzle) {
  RigModel m = load_model(shared_sample_model());
  Eigen::VectorXd d = Eigen::VectorXd::Zero(3 * m.num_controls());
  for (int k = 0; k < m.num_controls(); ++k) {
    const std::string& name = m.layout.markers[m.controls[k]].name;
    if (name == "lip_corner_L") d.segment<3>(3 * k) << 11.46, 7.64, 0;
    if (name == "lip_corner_R") d.segment<3>(3 * k) << -11.46, 7.64, 0;
  }
  ASSERT_NEAR(d.norm(), std::sqrt(2.0) * 13.77, 0.01);
  auto forward = [&](const MatX3& V) {  // the farthest a vertex near the midline came forward
    double f = 0;
    for (Eigen::Index i = 0; i < V.rows(); ++i)
      if (std::abs(m.base.V(i, 0)) < 8) f = std::max(f, V(i, 2) - m.base.V(i, 2));
    return f;
  };
  const MatX3 kept = m.pose(d);
  Eigen::MatrixXd axes;
  std::swap(axes, m.input_axes);  // the model without the bound, as before it
  const MatX3 unbounded = m.pose(d);
  std::swap(axes, m.input_axes);
  std::printf("midline forward: %.1f mm (%.1f mm without the bound)\n", forward(kept), forward(unbounded));
  EXPECT_LT(forward(kept), 20.0);
  EXPECT_LT(forward(kept), 0.75 * forward(unbounded));
  const MatX3 skin = m.bound_points(kept) - m.bound_points(m.base.V);
  for (int k = 0; k < m.num_controls(); ++k) EXPECT_LT((skin.row(k).transpose() - d.segment<3>(3 * k)).norm(), 1e-6) << k;
}

// Lip corners dragged in the front view past the sample person's cheek handles (30 mm up
// and out, mirror on, every other handle free): held at the prior's guesses, the skin
// between a lip corner and the cheek handle it passed folds (273 triangles turned over
// against the base); with the free handles riding the dragged ones' field it is a big
// closed smile (65, about what the regressor alone turns). The dragged axes stay exact.
TEST(SamplePerson, LipCornersDraggedPastTheCheeksLiftThemInsteadOfFoldingTheSkin) {
  const RigModel m = load_model(shared_sample_model());
  const int nc = m.num_controls();
  Eigen::VectorXd given = Eigen::VectorXd::Zero(3 * nc);
  std::vector<GivenAxes> drag;
  std::vector<int> exact(static_cast<size_t>(nc), 0);
  for (int k = 0; k < nc; ++k) {
    const std::string& name = m.layout.markers[m.controls[k]].name;
    if (name != "lip_corner_L" && name != "lip_corner_R") continue;
    given.segment<3>(3 * k) << (name == "lip_corner_L" ? 25 : -25), 25, 0;
    drag.push_back({k, 3});
    exact[static_cast<size_t>(k)] = 3;
  }
  ASSERT_EQ(drag.size(), 2u);
  const Eigen::VectorXd d = m.complete(given_constraints(drag, given));
  const MatX3 held = m.pose(d), riding = m.pose(d, 0, &exact);
  const size_t folds_held = flipped_faces(held, m.base.V, m.base.F).size();
  const size_t folds_riding = flipped_faces(riding, m.base.V, m.base.F).size();
  std::printf("triangles turned over: %zu held at the guesses, %zu riding\n", folds_held, folds_riding);
  EXPECT_LT(folds_riding * 2, folds_held);
  const MatX3 moved = m.bound_points(riding) - m.bound_points(m.base.V);
  double off_guess = 0;
  for (int k = 0; k < nc; ++k)
    for (int a = 0; a < 3; ++a) {
      const double off = std::abs(moved(k, a) - d[3 * k + a]);
      if (exact[static_cast<size_t>(k)] >> a & 1)
        EXPECT_LT(off, 1e-6) << "control " << k << " axis " << a;
      else
        off_guess = std::max(off_guess, off);
    }
  EXPECT_GT(off_guess, 1.0);  // the free handles are not held where the prior guessed
  // Every axis followed is the pose as it always was, to the bit.
  const std::vector<int> all(static_cast<size_t>(nc), 7);
  EXPECT_TRUE((m.pose(d, 0, &all).array() == held.array()).all());
}

// The New person panel: open a real scan, load its landmarks, take one away and place it
// again by clicking on the rendered scan, fit, save; the session it writes is whole.
TEST(Gui, NewPersonFromAScanWithAClickedLandmark) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const std::string env = cache_with_sample_model(t);
  const auto data = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/meshmonk";
  const Vec3 nose(15.981, 29.622, 119.73);  // ibug30 in the landmark file
  char move[96];
  std::snprintf(move, sizeof move, "move-to %.3f %.3f %.3f\n", nose.x(), nose.y(), nose.z());
  write_text(t / "script.txt",
             "wait 2\n"
             "person-open " +
                 (data / "DemoFace_10K.obj").string() +
                 "\n"
                 "person-landmarks " +
                 (data / "DemoFaceLandmarks.csv").string() +
                 "\n"
                 "person-remove ibug30\n"
                 "person-place ibug30\n" +
                 std::string(move) +
                 "click\n"
                 "wait 2\n"
                 "person-fit\n"
                 "wait 3\n"
                 "screenshot " +
                 (t / "person.png").string() +
                 "\n"
                 "person-save " +
                 (t / "S01").string() +
                 "\n"
                 // The session just saved has no sequence yet: the Capture panel opens it
                 // without a crash (it once read sequence 0 of none).
                 "capture-open " +
                 (t / "S01").string() +
                 "\n"
                 "wait 3\n"
                 "screenshot " +
                 (t / "opened.png").string() +
                 "\n"
                 "quit\n");
  const std::string cmd = env + facerig_exe().string() + " edit --size 1280x800 --script " + (t / "script.txt").string();
  ASSERT_EQ(run_shell(cmd), 0) << cmd;
  const Session s = read_session(t / "S01");
  EXPECT_EQ(load_base_mesh(s).num_vertices(), 9409);
  const nlohmann::json fit = nlohmann::json::parse(read_text(t / "S01/fit.json"));
  ASSERT_TRUE(fit["landmarks"].contains("ibug30")) << fit.dump();
  const auto& p = fit["landmarks"]["ibug30"];
  const Vec3 clicked(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  EXPECT_LT((clicked - nose).norm(), 4.0) << "the click landed at " << clicked.transpose();  // a scan vertex near the tip
  EXPECT_EQ(fit["landmarks"].size(), 5u);
  EXPECT_LT(fit["scan_to_face_median_mm"].get<double>(), 0.5);
  EXPECT_EQ(read_image(t / "opened.png").width, 1280);  // the editor lived on after opening it
  const Image img = read_image(t / "person.png");
  EXPECT_EQ(img.width, 1280);
  // Kept for the README (docs/images/new-person.png is this picture).
  std::filesystem::copy_file(t / "person.png", std::filesystem::path(FACERIG_TEST_OUTPUT_DIR).parent_path() / "new-person.png",
                             std::filesystem::copy_options::overwrite_existing);
}

// The UI follows the content scale (HiDPI): at --ui-scale 2 the side panel is twice as wide
// as at 1 (and its font twice as tall), measured on the window's own pixels.
TEST(Gui, TheInterfaceScalesWithTheContentScale) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const std::string env = cache_with_sample_model(t);
  auto panel_edge = [&](const char* scale) {
    const std::string png = (t / (std::string("s") + scale + ".png")).string();
    const std::string cmd =
        env + facerig_exe().string() + " edit --size 1280x800 --ui-scale " + scale + " --screenshot " + png + " --frames 10";
    EXPECT_EQ(run_shell(cmd), 0) << cmd;
    const Image im = read_image(png);
    // Along the top row, the panel's title bar is dark; the 3D view's background
    // (0.16, 0.17, 0.19) starts where the panel ends.
    for (int x = 0; x < im.width; ++x) {
      const unsigned char* p = &im.rgba[4 * (3 * im.width + x)];
      if (std::abs(p[0] - 41) <= 6 && std::abs(p[1] - 43) <= 6 && std::abs(p[2] - 48) <= 6) return x;
    }
    return -1;
  };
  const int one = panel_edge("1"), two = panel_edge("2");
  EXPECT_NEAR(one, 360, 12);
  EXPECT_NEAR(two, 720, 12);
  EXPECT_EQ(run_shell(facerig_exe().string() + " edit --ui-scale 9 --frames 1 > /dev/null 2>&1"), 1);  // refused with a message
}

// A name fixed by hand over the camera images, as the paper's capture has a person correct
// detection: in a frame whose file names the wrong point brow_inner_R (the spot of
// brow_inner_L) and leaves brow_inner_L missing, a click on brow_inner_L's dot in one
// camera's image and the right name put it back; the point loses its wrong name, and the
// file is saved in the session's units, every other marker as it was.
TEST(Gui, ANameFixedByHandOverTheCameraImages) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const std::string env = cache_with_sample_model(t);
  const std::string S = (t / "S").string();
  ASSERT_EQ(run_shell(facerig_exe().string() + " synth --out " + S +
                      " --seed 17 --sequences 1 --frames 2 --images --cameras 4 --image-size 640x512 --calibration-views 0"
                      " --marker-noise 0 --miss-rate 0 2>/dev/null"),
            0);
  ASSERT_EQ(run_shell(facerig_exe().string() + " markers " + S + " 2>/dev/null"), 0);
  const Session s = read_session(S);
  const auto file = t / "S/markers-from-images" / s.sequences[0].name / "0001.csv";
  const MarkerFrame found = read_markers(file, s.layout);
  const MarkerFrame truth = read_markers(s.path(s.sequences[0].frames[1].markers), s.layout);
  const int right = s.layout.index_of("brow_inner_R"), left = s.layout.index_of("brow_inner_L");
  ASSERT_TRUE(found.seen[left] && found.seen[right]);
  MarkerFrame wrong = found;  // the left brow's point named as the right one; the left one missing
  wrong.P.row(right) = found.P.row(left);
  wrong.seen[left] = 0;
  write_markers(file, s.layout, wrong);
  // Where the left brow's dot is in the image of cam1 (the true rig, the true position).
  const CameraRig rig = read_rig(s.path("rig.yml"));
  Eigen::Vector2d px;
  ASSERT_TRUE(rig.cameras[1].project(truth.P.row(left).transpose(), px));
  char click[64];
  std::snprintf(click, sizeof click, "images-click %.2f %.2f\n", px.x(), px.y());
  write_text(t / "script.txt", "wait 2\ncapture-open " + S + "\ncapture-frame 0 1\nimages-camera cam1\nwait 3\n" + click +
                                   "wait 2\nimages-name brow_inner_L\nscreenshot " + (t / "images.png").string() + "\nimages-save\nquit\n");
  const std::string cmd = env + facerig_exe().string() + " edit --size 1280x800 --script " + (t / "script.txt").string();
  ASSERT_EQ(run_shell(cmd), 0) << cmd;
  const MarkerFrame fixed = read_markers(file, s.layout);
  ASSERT_TRUE(fixed.seen[left]) << "the click selected no point";
  EXPECT_LT((Vec3(fixed.P.row(left)) - Vec3(truth.P.row(left))).norm(), 0.1);
  EXPECT_FALSE(fixed.seen[right]);  // the point's wrong name is gone: one point, one name
  for (Eigen::Index m = 0; m < fixed.P.rows(); ++m) {
    if (m == left || m == right) continue;
    EXPECT_EQ(fixed.seen[m], found.seen[m]) << s.layout.markers[m].name;
    if (fixed.seen[m]) { EXPECT_LT((Vec3(fixed.P.row(m)) - Vec3(found.P.row(m))).norm(), 1e-4) << s.layout.markers[m].name; }
  }
  EXPECT_EQ(read_image(t / "images.png").width, 1280);
  std::filesystem::copy_file(t / "images.png", std::filesystem::path(FACERIG_TEST_OUTPUT_DIR).parent_path() / "camera-images.png",
                             std::filesystem::copy_options::overwrite_existing);
}

// One drag, a whole expression: in the front view a drag of the left lip corner gives the
// screen's two axes; its depth, its mirrored partner's and every free handle follow the
// model's prior. With Follow off the others stay at rest, as before the prior. A Ctrl+click
// frees a handle again; Shift+drag moves in depth as many mm per pixel as in the plane.
TEST(Gui, ADragInTheFrontViewBringsTheWholeExpression) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const std::string env = cache_with_sample_model(t);
  const auto out = [&](const char* n) { return (t / n).string(); };
  write_text(t / "script.txt", "wait 3\ngrab lip_corner_L\ndrag 30 -20\nwait 2\nkeyframe 0\nsave-poses " + out("follow.json") + "\ndump " +
                                   out("follow.ply") + "\nscreenshot " + out("follow.png") +
                                   "\nkey ctrl+z\nwait 2\nfollow off\ngrab lip_corner_L\ndrag 30 -20\nwait 2\n" + "save-poses " +
                                   out("still.json") + "\nscreenshot " + out("still.png") +
                                   "\nkey ctrl+z\nwait 2\nfollow on\ngrab lip_corner_L\ndrag 0 -40\n" + "wait 2\nsave-poses " +
                                   out("plane.json") + "\nkey ctrl+z\nwait 2\ngrab lip_corner_L\n" +
                                   "drag-shift 0 40\nwait 2\nsave-poses " + out("depth.json") + "\ngrab cheek_L\nctrl-click\nwait 2\n" +
                                   "save-poses " + out("toggled.json") + "\nquit\n");
  const std::string cmd = env + facerig_exe().string() + " edit --size 1280x800 --script " + out("script.txt");
  ASSERT_EQ(run_shell(cmd), 0) << cmd;
  const RigModel model = load_model(t / "cache/facerig/sample-v4.facerig");
  ASSERT_FALSE(model.prior.empty());
  int lc = -1, rc = -1, cheek = -1;
  for (int k = 0; k < model.num_controls(); ++k) {
    const std::string& n = model.layout.markers[model.controls[k]].name;
    if (n == "lip_corner_L") lc = k;
    if (n == "lip_corner_R") rc = k;
    if (n == "cheek_L") cheek = k;
  }
  ASSERT_TRUE(lc >= 0 && rc >= 0 && cheek >= 0);
  const PoseDocument follow = load_pose_document(t / "follow.json", model), still = load_pose_document(t / "still.json", model);
  const Eigen::Vector3d dl = follow.current.segment<3>(3 * lc);
  EXPECT_GT(dl.x(), 2.0);  // out and up, as dragged
  EXPECT_GT(dl.y(), 1.0);
  EXPECT_NEAR(follow.current[3 * rc], -dl.x(), 1e-9);  // the partner mirrors the drag
  EXPECT_GT(std::abs(dl.z()), 0.3) << "the lip corner's depth should follow what the face learnt";
  EXPECT_EQ(follow.pins[lc], 3);  // the screen axes are pinned, the depth follows
  EXPECT_EQ(follow.pins[cheek], 0);
  EXPECT_GT(follow.current.segment<3>(3 * cheek).norm(), 0.3) << "the free cheek should follow the smile";
  // Follow off: the lip corner's depth and every other handle stay at rest, as before.
  EXPECT_NEAR(still.current[3 * lc + 2], 0.0, 1e-9);
  EXPECT_EQ(still.current.segment<3>(3 * cheek).norm(), 0.0);
  // Shift+drag: 40 px in depth moves as far as 40 px in the plane (within 20 %).
  const PoseDocument plane = load_pose_document(t / "plane.json", model), depth = load_pose_document(t / "depth.json", model);
  const double in_plane = plane.current[3 * lc + 1], in_depth = depth.current[3 * lc + 2] - plane.current[3 * lc + 2];
  EXPECT_NEAR(std::abs(in_depth), std::abs(in_plane), 0.2 * std::abs(in_plane)) << in_depth << " vs " << in_plane;
  EXPECT_EQ(depth.pins[lc], 7);  // a drag in depth pins every axis
  // The editor poses as the model does with the document's pins: the free handles ride the
  // skin (RigModel::pose's exact), and `pose --pose` gives the same mesh.
  const MatX3 shown = read_mesh(t / "follow.ply").V;
  EXPECT_TRUE(assert_near(shown, model.pose(follow.current, 0, &follow.pins), 1e-6));
  const std::string pose_cmd = facerig_exe().string() + " pose " + (t / "cache/facerig/sample-v4.facerig").string() + " --pose " +
                               out("follow.json") + " --out " + out("follow-cli.ply");
  ASSERT_EQ(run_shell(pose_cmd), 0) << pose_cmd;
  EXPECT_TRUE(assert_near(read_mesh(t / "follow-cli.ply").V, shown, 1e-3));
  // A keyframe keeps the handles where they are drawn (free ones on the skin), so that the
  // timeline, which holds every handle, plays what the artist saw.
  ASSERT_EQ(follow.keys.size(), 1u);
  const MatX3 on_skin = model.bound_points(shown) - model.bound_points(model.base.V);
  EXPECT_TRUE(assert_near(Eigen::VectorXd(follow.keys[0].d.segment<3>(3 * cheek)), Eigen::VectorXd(on_skin.row(cheek).transpose()), 1e-6));
  EXPECT_TRUE(assert_near(Eigen::VectorXd(follow.keys[0].d.segment<2>(3 * lc)), Eigen::VectorXd(dl.head<2>()), 1e-9));
  // Ctrl+click on the free cheek pins it (its partner too) where it is drawn, on the skin;
  // nothing else moves.
  const PoseDocument toggled = load_pose_document(t / "toggled.json", model);
  EXPECT_EQ(toggled.pins[cheek], 7);
  const MatX3 drawn = model.bound_points(model.pose(depth.current, 0, &depth.pins)) - model.bound_points(model.base.V);
  EXPECT_TRUE(assert_near(Eigen::VectorXd(toggled.current.segment<3>(3 * cheek)), Eigen::VectorXd(drawn.row(cheek).transpose()), 1e-6));
  EXPECT_GT((depth.current.segment<3>(3 * cheek) - drawn.row(cheek).transpose()).norm(), 1e-3) << "the free cheek should ride the skin";
  for (int k = 0; k < model.num_controls(); ++k) {
    if (toggled.pins[k] == depth.pins[k]) {  // not toggled: kept to the bit
      EXPECT_TRUE(assert_near(Eigen::VectorXd(toggled.current.segment<3>(3 * k)), Eigen::VectorXd(depth.current.segment<3>(3 * k)), 1e-9))
          << k;
    }
  }
  // Kept for the README (docs/images/one-drag.png and one-drag-alone.png are these pictures).
  for (const char* n : {"follow", "still"})
    std::filesystem::copy_file(t / (std::string(n) + ".png"),
                               std::filesystem::path(FACERIG_TEST_OUTPUT_DIR).parent_path() /
                                   (std::string("one-drag") + (n == std::string("still") ? "-alone" : "") + ".png"),
                               std::filesystem::copy_options::overwrite_existing);
}

namespace {

// An editor run over `script` (one command a line) with HOME and the config in t, the
// sample model already built.
void run_editor_script(const TempDir& t, const std::string& script) {
  write_text(t / "script.txt", script);
  const std::string cmd = cache_with_sample_model(t) + "HOME=" + (t / "home").string() + " XDG_CONFIG_HOME=" + (t / "config").string() +
                          " " + facerig_exe().string() + " edit --size 1280x800 --script " + (t / "script.txt").string();
  ASSERT_EQ(run_shell(cmd), 0) << cmd << "\n" << script;
}

}  // namespace

// The in-window file browser, driven by clicks as an artist drives it: a pose saved through
// "Save as...", loaded back through "...", an export that asks before it replaces a file,
// and each kind's last folder remembered into the next run.
TEST(Gui, FileDialogsBrowseSaveOpenAndRememberTheirFolder) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const auto home = t / "home";
  std::filesystem::create_directories(home / "poses");
  std::filesystem::create_directories(home / "S01");
  write_text(home / "S01/session.json", "{}");
  write_text(home / "poses/notes.txt", "not a pose file");
  const auto p = [&](const char* n) { return (t / n).string(); };
  run_editor_script(t,
                    "wait 3\n"
                    "follow off\n"
                    "grab lip_corner_L\n"
                    "drag 24 -16\n"
                    "wait 2\n"
                    "dump " +
                        p("posed.ply") +
                        "\n"
                        "click-at header:Pose library\n"
                        "wait 2\n"
                        "click-at save-as:poses\n"
                        "wait 2\n"
                        "browser-list " +
                        p("home.txt") +
                        "\n"
                        "click-at poses\n"  // a folder: selected, then OK goes into it
                        "click-at OK\n"
                        "wait 2\n"
                        "browser-list " +
                        p("poses.txt") +
                        "\n"
                        "browser-name smile\n"  // the extension is added
                        "click-at OK\n"
                        "wait 2\n"
                        "click-at Reset pose\n"
                        "wait 2\n"
                        "dump " +
                        p("rest.ply") +
                        "\n"
                        "click-at browse:poses\n"
                        "wait 2\n"
                        "click-at smile.json\n"
                        "click-at OK\n"
                        "wait 2\n"
                        "dump " +
                        p("loaded.ply") +
                        "\n"
                        "click-at header:Export\n"
                        "wait 2\n"
                        "click-at browse:export\n"
                        "wait 2\n"
                        "browser-name face\n"
                        "click-at OK\n"
                        "wait 2\n"
                        "click-at browse:export\n"
                        "wait 2\n"
                        "browser-name face.glb\n"
                        "click-at OK\n"
                        "wait 2\n"
                        "browser-list " +
                        p("replace.txt") +
                        "\n"
                        "click-at OK\n"
                        "wait 2\n"
                        "quit\n");
  // The browser lists folders first, marks a session, and shows only the kind's files.
  EXPECT_EQ(read_text(t / "home.txt"), home.string() + "\nposes/\nS01/ session\n");
  EXPECT_EQ(read_text(t / "poses.txt"), (home / "poses").string() + "\n");  // notes.txt is no pose file
  ASSERT_TRUE(std::filesystem::exists(home / "poses/smile.json"));
  const Mesh posed = read_mesh(t / "posed.ply"), rest = read_mesh(t / "rest.ply"), loaded = read_mesh(t / "loaded.ply");
  EXPECT_GT((posed.V - rest.V).rowwise().norm().maxCoeff(), 1.0);     // the drag moved the face
  EXPECT_LT((loaded.V - posed.V).rowwise().norm().maxCoeff(), 1e-6);  // and the file brought it back
  EXPECT_NE(read_text(t / "replace.txt").find("face.glb exists"), std::string::npos) << read_text(t / "replace.txt");
  ASSERT_TRUE(std::filesystem::exists(home / "face.glb"));
  EXPECT_EQ(read_text(home / "face.glb").substr(0, 4), "glTF");
  const nlohmann::json folders = nlohmann::json::parse(read_text(t / "config/facerig/folders.json"));
  EXPECT_EQ(folders["poses"], (home / "poses").string()) << folders.dump();
  EXPECT_EQ(folders["export"], home.string()) << folders.dump();

  // The next run opens the pose browser where the last one left it; Cancel changes nothing.
  run_editor_script(t,
                    "wait 3\n"
                    "click-at header:Pose library\n"
                    "wait 2\n"
                    "click-at browse:poses\n"
                    "wait 2\n"
                    "browser-list " +
                        p("again.txt") +
                        "\n"
                        "click-at Cancel\n"
                        "wait 2\n"
                        "dump " +
                        p("cancelled.ply") +
                        "\n"
                        "quit\n");
  EXPECT_EQ(read_text(t / "again.txt"), (home / "poses").string() + "\nsmile.json\n");
  EXPECT_LT((read_mesh(t / "cancelled.ply").V - rest.V).rowwise().norm().maxCoeff(), 1e-6);
}

// MeshMonk's landmarks as it ships them (x,y,z rows, no names) in the New person panel: the
// fit is refused until the rows have names, the preset names them, the fit runs; a scan
// that fails to open leaves the panel saying which scan it still shows.
TEST(Gui, UnnamedLandmarksAreNamedByAPresetInTheNewPersonPanel) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  std::filesystem::create_directories(t / "home");
  const auto data = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/meshmonk";
  const auto p = [&](const char* n) { return (t / n).string(); };
  run_editor_script(t,
                    "wait 2\n"
                    "click-at header:New person\n"
                    "wait 2\n"
                    "set-field scan " +
                        (data / "DemoFace_10K.obj").string() +
                        "\n"
                        "click-at Open scan\n"
                        "wait 2\n"
                        "set-field landmarks " +
                        (data / "DemoFaceLandmarks-as-shipped.csv").string() +
                        "\n"
                        "click-at Load landmarks\n"
                        "wait 2\n"
                        "log-panel " +
                        p("unnamed.txt") +
                        "\n"
                        "click-at Fit base mesh\n"
                        "wait 2\n"
                        "error-text " +
                        p("refused.txt") +
                        "\n"
                        "click-at error:OK\n"
                        "wait 2\n"
                        "click-at preset:meshmonk5\n"
                        "wait 2\n"
                        "click-at Fit base mesh\n"
                        "wait 3\n"
                        "set-field scan " +
                        p("missing.ply") +
                        "\n"
                        "click-at Open scan\n"
                        "wait 2\n"
                        "error-text " +
                        p("missing.txt") +
                        "\n"
                        "click-at error:OK\n"
                        "wait 2\n"
                        "log-panel " +
                        p("fitted.txt") +
                        "\n"
                        "quit\n");
  const std::string unnamed = read_text(t / "unnamed.txt"), fitted = read_text(t / "fitted.txt");
  EXPECT_NE(unnamed.find("5 of 5 rows have no name"), std::string::npos) << unnamed;
  EXPECT_NE(unnamed.find("MeshMonk 5 points"), std::string::npos) << unnamed;
  EXPECT_NE(unnamed.find("ibug39  right eye: inner corner"), std::string::npos) << unnamed;  // the next name, described
  EXPECT_NE(read_text(t / "refused.txt").find("have no name"), std::string::npos) << read_text(t / "refused.txt");
  for (const char* n : {"ibug39", "ibug42", "ibug30", "ibug48", "ibug54"})
    EXPECT_NE(fitted.find(std::string("{ ") + n + " }"), std::string::npos) << n << "\n" << fitted;
  EXPECT_NE(fitted.find("scan to face median 0.3"), std::string::npos) << fitted;  // the fit ran: 0.38 mm
  EXPECT_NE(read_text(t / "missing.txt").find("missing.ply"), std::string::npos);
  EXPECT_NE(fitted.find("Showing " + (data / "DemoFace_10K.obj").string()), std::string::npos) << fitted;
}

// A real Live Link Face take imported into the Timeline: its curves become keyframes
// (thinned), Play runs them and the face moves with the performance.
TEST(Gui, ATakeImportedIntoTheTimelinePlays) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  std::filesystem::create_directories(t / "home");
  const auto take = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv";
  const auto p = [&](const char* n) { return (t / n).string(); };
  run_editor_script(t,
                    "wait 2\n"
                    "dump " +
                        p("rest.ply") +
                        "\n"
                        "click-at header:Timeline\n"
                        "wait 2\n"
                        "set-field take " +
                        take.string() +
                        "\n"
                        "click-at Import take as keyframes\n"
                        "move 900 400\n"  // off the button: its tooltip would end ImGui's log of the panel
                        "wait 2\n"
                        "log-panel " +
                        p("panel.txt") +
                        "\n"
                        "click-at Play\n"
                        "wait 40\n"
                        "dump " +
                        p("playing.ply") +
                        "\n"
                        "screenshot " +
                        p("playing.png") +
                        "\n"
                        "quit\n");
  const std::string panel = read_text(t / "panel.txt");
  const auto at = panel.find("328 tracked rows (0 lost) as ");
  ASSERT_NE(at, std::string::npos) << panel;
  const int keys = std::stoi(panel.substr(at + 29));
  EXPECT_GT(keys, 10);   // the performance's shape
  EXPECT_LT(keys, 328);  // thinned
  EXPECT_NE(panel.find(std::to_string(keys) + " keyframes"), std::string::npos) << panel;
  const double moved = (read_mesh(t / "playing.ply").V - read_mesh(t / "rest.ply").V).rowwise().norm().maxCoeff();
  EXPECT_GT(moved, 1.0);  // playing: the face moves with the take
  std::filesystem::copy_file(t / "playing.png", std::filesystem::path(FACERIG_TEST_OUTPUT_DIR).parent_path() / "take-playing.png",
                             std::filesystem::copy_options::overwrite_existing);
}

// Cancel in the Working box while the editor evaluates a model (a training a fold): the
// job stops, no error box opens (a cancelled job's "cancelled" is no error) and nothing
// of the run lands in the panel.
TEST(Gui, AnEvaluationCancelledMidwayLeavesNoErrorAndNoResult) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  std::filesystem::create_directories(t / "home");
  const std::string S = (t / "S").string();
  ASSERT_EQ(run_shell(facerig_exe().string() + " synth --out " + S + " --seed 23 --sequences 4 --frames 40 --spacing 4 2>/dev/null"), 0);
  const auto p = [&](const char* n) { return (t / n).string(); };
  run_editor_script(t, "wait 2\ncapture-open " + S +
                           "\nwait 3\nclick-at header:Training\nwait 3\n"
                           "while-busy\nclick-at Evaluate (leave one sequence out)\nwait 3\nclick-at Cancel\nwait 5\n"
                           "log-panel " +
                           p("panel.txt") + "\nerror-text " + p("error.txt") + "\nwait 2\n");
  EXPECT_EQ(read_text(t / "error.txt"), "");
  const std::string panel = read_text(t / "panel.txt");
  EXPECT_NE(panel.find("Evaluate (leave one sequence out)"), std::string::npos) << panel;  // the panel was logged
  EXPECT_EQ(panel.find("leave one sequence out:"), std::string::npos) << panel;            // no evaluation table
}

namespace {

// Share of pixels that differ between a and b in the 3D view: right of the side panel
// (400 px at the test's UI scale) and above the status bar.
double view_difference(const Image& a, const Image& b) {
  const auto view = [](const Image& im) {
    Image v{im.width - 400, im.height - 80, {}, {}};
    for (int y = 0; y < v.height; ++y) {
      const auto row = im.rgba.begin() + 4 * (y * im.width + 400);
      v.rgba.insert(v.rgba.end(), row, row + 4 * v.width);
    }
    return v;
  };
  return compare_images(view(a), view(b)).differing_fraction;
}

int brightness(const Image& im, int x, int y) {
  const unsigned char* p = &im.rgba[4 * (static_cast<size_t>(y) * static_cast<size_t>(im.width) + static_cast<size_t>(x))];
  return (p[0] + p[1] + p[2]) / 3;
}

}  // namespace

// The keys an artist presses reach the view through ImGui, scripted as real ones are (1
// front, 3 side, W wireframe); a key a script cannot press is refused by name. A status too
// long for one line (a long export path) wraps onto more instead of running off the window.
TEST(Gui, KeysChangeTheViewAndALongStatusStaysReadable) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const auto p = [&](const std::string& n) { return (t / n).string(); };
  const std::string long_name = std::string(120, 'x') + ".glb";
  run_editor_script(t, "wait 3\nscreenshot " + p("front.png") + "\nclick-at header:Export\nwait 2\nset-field export " + p(long_name) +
                           "\nclick-at Export pose (.glb/.obj/.ply)\nwait 2\nscreenshot " + p("status.png") + "\nkey 3\nscreenshot " +
                           p("side.png") + "\nkey w\nscreenshot " + p("wire.png") + "\nkey w\nkey 1\nscreenshot " + p("again.png") +
                           "\nquit\n");
  ASSERT_TRUE(std::filesystem::exists(t / long_name));  // the export ran, and said so in the status bar
  const Image front = read_image(t / "front.png"), status = read_image(t / "status.png"), side = read_image(t / "side.png"),
              wire = read_image(t / "wire.png"), again = read_image(t / "again.png");
  EXPECT_GT(view_difference(status, side), 0.05);  // 3: the side view
  EXPECT_GT(view_difference(side, wire), 0.05);    // W: the wireframe
  EXPECT_LT(view_difference(front, again), 0.02);  // W again, 1: the front view as it started
  // 40 px above the bottom, past a one-line status bar: the view's background before the
  // long status, the status bar's darker one with it.
  const int x = front.width - 12, y = front.height - 40;
  EXPECT_GT(brightness(front, x, y) - brightness(status, x, y), 10) << brightness(front, x, y) << " vs " << brightness(status, x, y);

  write_text(t / "bad.txt", "wait 2\nkey ctrl+F5\nquit\n");
  const std::string cmd = cache_with_sample_model(t) + "HOME=" + p("home") + " XDG_CONFIG_HOME=" + p("config") + " " +
                          facerig_exe().string() + " edit --size 1280x800 --script " + p("bad.txt") + " 2>" + p("bad.err");
  EXPECT_NE(run_shell(cmd), 0);
  EXPECT_NE(read_text(t / "bad.err").find("unknown key 'ctrl+F5'"), std::string::npos) << read_text(t / "bad.err");
}
