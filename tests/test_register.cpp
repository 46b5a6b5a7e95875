// Rigid alignment and template deformation.
#include <csignal>
#include <random>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

#include "core/align/rigid.h"
#include "core/face/face_model.h"
#include "core/report/info.h"
#include "core/parallel.h"
#include <mutex>
#include "core/io/mesh_io.h"
#include "core/model/rig.h"
#include "core/register/session_register.h"
#include "core/synth/synth.h"
#include <nlohmann/json.hpp>
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

void make_session(const std::filesystem::path& dir, int frames, const std::vector<std::string>& labels, uint64_t seed = 5,
                  SynthOptions o = {}) {
  static const FaceModel model = load_face_model(asset_dir() / "ict-face");
  const Layout layout = read_layout(asset_dir() / "layout.json");
  o.seed = seed;
  o.sequences = 1;
  o.frames = frames;
  o.labels = labels;
  synthesize_session(model, layout, read_markers(asset_dir() / "sample_markers.csv", layout), dir, o);
}

double mean_distance(const MatX3& A, const MatX3& B) { return (A - B).rowwise().norm().mean(); }

}  // namespace

TEST(Register, UntangleTurnsFoldedTrianglesBackAndLeavesTheRestAlone) {
  const Mesh base = grid_mesh(7);
  MatX3 X = base.V;
  // A sliver dragged across: one inner vertex pulled past two of its neighbours.
  const int v = 3 * 7 + 3;
  X.row(v) += Vec3(10, 9, 1.5).transpose();
  const size_t folded = flipped_faces(X, base.V, base.F).size();
  ASSERT_GE(folded, 2u);
  const MatX3 before = X;
  const int moved = untangle_faces(X, base.V, base.F, 0.1);
  EXPECT_TRUE(flipped_faces(X, base.V, base.F).empty());
  EXPECT_GT(moved, 0);
  EXPECT_LT(moved, 20);  // a local repair, not a smoothing of the whole grid
  int unchanged = 0;
  for (Eigen::Index i = 0; i < X.rows(); ++i) unchanged += X.row(i) == before.row(i);
  EXPECT_EQ(unchanged, X.rows() - moved);
  // A mesh with nothing turned over is left exactly as it is.
  MatX3 Y = base.V;
  Y.col(2) *= 1.3;
  const MatX3 y0 = Y;
  EXPECT_EQ(untangle_faces(Y, base.V, base.F, 0.1), 0);
  EXPECT_TRUE(Y == y0);
}

TEST(Register, ShortSequenceMeetsTheAccuracyTargets) {
  TempDir t;
  make_session(t.path(), 6, {"open mouth wide", "raise both brows"});
  const Session s = read_session(t.path());
  const SessionRegisterReport rep = register_session(s);
  EXPECT_EQ(rep.done, 6);
  EXPECT_EQ(rep.failed, 0);
  const RegistrationEval ev = evaluate_registration(s);
  ASSERT_EQ(ev.frames.size(), 6u);
  EXPECT_LE(ev.align_mean_mm, 0.3);
  EXPECT_LE(ev.align_worst_mm, 1.5);
  EXPECT_LE(ev.covered_mean_mm, 0.35);
  EXPECT_LE(ev.covered_p95_mm, 1.0);
  EXPECT_LE(ev.all_mean_mm, 0.5);
  EXPECT_EQ(ev.flipped_vs_base, 0);  // the widest frame turned its lip-corner slivers before the untangle
  EXPECT_TRUE(std::filesystem::exists(t / "registered/report.csv"));
  // The record says which parts of the head carried the alignment: in the widest-open
  // mouth the jaw moved and is not trusted, the scalp above the brows is.
  const Mesh base = load_base_mesh(s);
  const MarkerFrame bm = load_base_markers(s);
  int widest = 0;
  double widest_drop = -1;
  const int chin = s.layout.index_of("chin");
  for (int k = 0; k < 6; ++k) {
    const Frame& f = s.sequences[0].frames[k];
    if (f.label != "open mouth wide") continue;
    const double drop = (RigidTransform::from(*f.rigid).to_base(Vec3(load_markers(s, f).P.row(chin))) - Vec3(bm.P.row(chin))).norm();
    if (drop > widest_drop) {
      widest_drop = drop;
      widest = k;
    }
  }
  ASSERT_GT(widest_drop, 5.0);
  const RegisteredFrame reg = load_registered(s, s.sequences[0].name, widest);
  ASSERT_EQ(reg.trusted_scan.size(), static_cast<size_t>(base.num_vertices()));
  const Vec3 brow = 0.5 * (Vec3(bm.P.row(s.layout.index_of("brow_inner_L"))) + Vec3(bm.P.row(s.layout.index_of("brow_inner_R"))));
  auto trusted_share = [&](auto&& inside) {
    int in = 0, tr = 0;
    for (int v = 0; v < base.num_vertices(); ++v)
      if (inside(Vec3(base.V.row(v)))) {
        ++in;
        tr += reg.trusted_scan[v];
      }
    return in ? double(tr) / in : -1.0;
  };
  const double jaw = trusted_share([&](const Vec3& p) { return (p - Vec3(bm.P.row(chin))).norm() < 10; });
  const double scalp = trusted_share([&](const Vec3& p) { return p.y() > brow.y() + 40 && p.z() > brow.z() - 60; });
  EXPECT_LT(jaw, 0.2);
  EXPECT_GT(scalp, 0.5);
  // The registered mesh is in base vertex order: it reads back with the base's size.
  EXPECT_EQ(read_mesh(registered_mesh_path(s, s.sequences[0].name, 3)).num_vertices(), load_base_mesh(s).num_vertices());
}

// A model trained on the registration keeps still what no marker reaches and the training
// barely moves (the registration there is worse than no motion), however far the handles
// go; near the markers it moves as the model says. Trained on the truth, it moves everywhere.
TEST(Register, AModelTrainedOnTheRegistrationKeepsStillWhereNoMarkerReaches) {
  TempDir t;
  make_session(t.path(), 6, {"open mouth wide", "smile"}, 8);
  const Session s = read_session(t.path());
  ASSERT_EQ(register_session(s).done, 6);
  TrainOptions to;
  to.method = Method::Krr;
  to.choose_hyper = false;
  const auto controls = controls_from_groups(s.layout, {"inner_brows", "cheeks", "lip_corners"});
  RigModel m = train_model(s, controls, to);
  ASSERT_EQ(m.reach.size(), m.base.V.rows());
  const Eigen::VectorXd dist = distance_to_markers(m.base.V, m.base_markers);
  const auto still = (m.reach.array() == 0).count();
  EXPECT_GT(still, 0);
  EXPECT_LT(still, m.base.V.rows() / 20);
  for (Eigen::Index v = 0; v < dist.size(); ++v) {
    if (dist[v] <= kReachFullMm) { EXPECT_EQ(m.reach[v], 1.0) << v; }
    if (m.reach[v] == 0) { EXPECT_GE(dist[v], kReachNoneMm) << v; }
  }
  Eigen::Index far = 0;
  m.train_inputs.rowwise().norm().maxCoeff(&far);
  const Eigen::VectorXd d = 2 * m.train_inputs.row(far).transpose();
  const MatX3 moved = m.pose(d) - m.base.V;
  const Eigen::VectorXd kept = m.reach;
  m.reach.resize(0);  // the same model, its motion everywhere
  m.prepare_posing();
  const MatX3 everywhere = m.pose(d) - m.base.V;
  double far_motion = 0, far_everywhere = 0;
  for (Eigen::Index v = 0; v < moved.rows(); ++v) {
    if (kept[v] == 0) {
      far_motion = std::max(far_motion, moved.row(v).norm());
      far_everywhere = std::max(far_everywhere, everywhere.row(v).norm());
    }
    if (dist[v] < 20) { EXPECT_LT((moved.row(v) - everywhere.row(v)).norm(), 1e-6) << v; }
  }
  EXPECT_EQ(far_motion, 0.0);
  EXPECT_GT(far_everywhere, 1e-3);
  to.data.use_truth = true;
  EXPECT_EQ(train_model(s, controls, to).reach.size(), 0);
}

TEST(Register, BadFramesGetTheirOwnErrorAndTheOthersComplete) {
  TempDir t;
  make_session(t.path(), 5, {"smile"});
  const Session s = read_session(t.path());
  const auto& fr = s.sequences[0].frames;
  // Frame 1: reference markers missing (fatal only for the paper's alignment).
  std::string csv = read_text(t / fr[1].markers);
  for (const char* ref : {"ref_cheekbone_R", "ref_cheekbone_L", "ref_nose_tip"}) {
    const size_t at = csv.find(std::string("\n") + ref + ",");
    const size_t end = csv.find('\n', at + 1);
    csv.replace(at + 1, end - at - 1, std::string(ref) + ",,,");
  }
  write_text(t / fr[1].markers, csv);
  // Frame 2: an empty scan. Frame 3: a NaN point.
  write_text(t / fr[2].scan, "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\nproperty float z\nend_header\n");
  write_text(
      t / fr[3].scan,
      "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nend_header\n0 0 -600\nnan 1 -600\n");
  SessionRegisterOptions paper;
  paper.align.mode = AlignMode::References;
  const SessionRegisterReport rep = register_session(s, paper);
  ASSERT_EQ(rep.frames.size(), 5u);
  EXPECT_EQ(rep.frames[0].status, "done");
  EXPECT_EQ(rep.frames[4].status, "done");
  EXPECT_EQ(rep.frames[1].status, "failed");
  EXPECT_NE(rep.frames[1].error.find("fewer than 3 usable markers"), std::string::npos) << rep.frames[1].error;
  EXPECT_EQ(rep.frames[2].status, "failed");
  EXPECT_NE(rep.frames[2].error.find("empty"), std::string::npos) << rep.frames[2].error;
  EXPECT_EQ(rep.frames[3].status, "failed");
  EXPECT_NE(rep.frames[3].error.find("non-finite"), std::string::npos) << rep.frames[3].error;
  EXPECT_NE(rep.frames[3].error.find("0003.ply"), std::string::npos) << rep.frames[3].error;
  // The robust default aligns frame 1 from the other markers.
  std::filesystem::remove_all(t / "registered");
  const SessionRegisterReport robust = register_session(s);
  EXPECT_EQ(robust.frames[1].status, "done") << robust.frames[1].error;
  const std::string report = read_text(t / "registered/report.csv");
  EXPECT_NE(report.find("failed"), std::string::npos);
}

TEST(Register, TheScanDecidesWhetherAFrameIsAligned) {
  TempDir t;
  make_session(t.path(), 5, {"smile"});
  const Session s = read_session(t.path());
  const auto& fr = s.sequences[0].frames;
  // Frame 1: every marker jittered by ~2 mm, as when most of them ride a strong expression:
  // the markers' fit is poor (over 1.5 mm) but usable, and the scan's rigid parts mend it.
  MarkerFrame mk = load_markers(s, fr[1]);
  std::mt19937 rng(3);
  std::normal_distribution<double> jitter(0, 1.2);
  for (Eigen::Index m = 0; m < mk.P.rows(); ++m)
    for (int c = 0; c < 3; ++c) mk.P(m, c) += jitter(rng);
  write_markers(t / fr[1].markers, s.layout, mk);
  // Frame 2: the scan moved 8 mm away from where its markers put the head.
  Mesh scan = load_scan(s, fr[2]);
  scan.V.col(2).array() -= 8.0;
  write_mesh(t / fr[2].scan, scan);
  // Frame 3: a scan of something else, a flat board half a metre off.
  Mesh board;
  board.V.resize(400, 3);
  for (int i = 0; i < 400; ++i) board.V.row(i) << (i % 20) * 5.0, static_cast<double>(i - i % 20) / 20 * 5.0, -500.0 - 0.01 * i;
  write_mesh(t / fr[3].scan, board);
  // Frame 4: markers written in cm into a session in mm.
  MarkerFrame cm = load_markers(s, fr[4]);
  cm.P /= 10;
  write_markers(t / fr[4].markers, s.layout, cm);

  SessionRegisterOptions markers_only;
  markers_only.refine_on_scan = false;
  const SessionRegisterReport a = register_session(s, markers_only);
  EXPECT_EQ(a.frames[1].status, "done") << a.frames[1].error;
  EXPECT_GT(a.frames[1].align_residual_mm, 1.5);
  // Even without the scan's rigid fit, markers that do not lie on their scan tell.
  EXPECT_EQ(a.frames[2].status, "failed");
  EXPECT_NE(a.frames[2].error.find("off the scan's surface"), std::string::npos) << a.frames[2].error;
  EXPECT_EQ(a.frames[4].status, "failed");
  EXPECT_NE(a.frames[4].error.find("units"), std::string::npos) << a.frames[4].error;
  SessionRegisterOptions one;
  one.frames = "1";
  const double markers_error = evaluate_registration(s, one).frames.at(0).align_error_mm;

  std::filesystem::remove_all(t / "registered");
  const SessionRegisterReport b = register_session(s);
  EXPECT_EQ(b.frames[0].status, "done") << b.frames[0].error;
  EXPECT_EQ(b.frames[1].status, "done") << b.frames[1].error;
  EXPECT_EQ(b.frames[2].status, "failed");
  EXPECT_NE(b.frames[2].error.find("disagree on the head's motion"), std::string::npos) << b.frames[2].error;
  EXPECT_NE(b.frames[2].error.find("0002.ply"), std::string::npos) << b.frames[2].error;
  EXPECT_EQ(b.frames[3].status, "failed");
  EXPECT_NE(b.frames[3].error.find("hardly meets the base mesh"), std::string::npos) << b.frames[3].error;
  EXPECT_EQ(b.frames[4].status, "failed");
  EXPECT_NE(b.frames[4].error.find("not in the session's units"), std::string::npos) << b.frames[4].error;
  const double scan_error = evaluate_registration(s, one).frames.at(0).align_error_mm;
  EXPECT_LE(scan_error, 0.3);
  EXPECT_LT(scan_error, 0.5 * markers_error);
}

TEST(Register, AKilledRunResumes) {
  TempDir t, straight;
  make_session(t.path(), 6, {"pucker"});
  std::filesystem::copy(t.path(), straight.path(), std::filesystem::copy_options::recursive);
  const pid_t pid = fork();
  if (pid == 0) {
    execl(facerig_exe().c_str(), "facerig", "register", t.path().c_str(), "--jobs", "1", static_cast<char*>(nullptr));
    _exit(127);
  }
  const Session s = read_session(t.path());
  // Kill it as soon as the first frames are finished, mid-way through the next.
  for (int i = 0; i < 600 && !has_registered(s, s.sequences[0].name, 1); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  kill(pid, SIGKILL);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be killed";
  int finished = 0;
  for (int f = 0; f < 6; ++f) finished += has_registered(s, s.sequences[0].name, f);
  ASSERT_GE(finished, 2);
  ASSERT_LT(finished, 6);
  const SessionRegisterReport rep = register_session(s);
  EXPECT_EQ(rep.kept, finished);
  EXPECT_EQ(rep.done, 6 - finished);
  EXPECT_EQ(rep.failed, 0);
  // The same result as a run that was never killed.
  const Session u = read_session(straight.path());
  EXPECT_EQ(register_session(u).done, 6);
  for (int f = 0; f < 6; ++f)
    EXPECT_TRUE(assert_near(load_registered(s, s.sequences[0].name, f).V, load_registered(u, u.sequences[0].name, f).V, 1e-9)) << f;
  for (const auto& e : std::filesystem::directory_iterator(t / "registered" / s.sequences[0].name))
    EXPECT_EQ(e.path().filename().string().find("facerig-tmp"), std::string::npos) << e.path();
}

// Nothing may depend on where the scanner was: the same capture written in another frame
// (the camera 600 mm up the z axis, turned 90 degrees about the vertical, both) registers
// to the same meshes in the base frame. synth places the scanner after simulating, so the
// three sessions hold exactly the first one's scans and markers moved rigidly.
TEST(Register, TheSameCaptureInAnyScannerFrameRegistersTheSame) {
  TempDir t;
  const std::vector<std::string> labels = {"smile with open mouth"};
  make_session(t / "own", 4, labels);
  struct Placement {
    Vec3 position, direction;
  };
  const std::vector<Placement> placements = {
      {Vec3(0, 0, 600), Vec3(0, 0, -1)},  // translated: the head at the frame's origin
      {Vec3::Zero(), Vec3(-1, 0, 0)},     // turned 90 degrees about the vertical
      {Vec3(600, 0, 0), Vec3(-1, 0, 0)},  // both
  };
  const Session own = read_session(t / "own");
  register_session(own);
  for (size_t p = 0; p < placements.size(); ++p) {
    SynthOptions o;
    o.camera_position = placements[p].position;
    o.camera_direction = placements[p].direction;
    const auto dir = t / ("placed" + std::to_string(p));
    make_session(dir, 4, labels, 5, o);
    const Session s = read_session(dir);
    // The scans really are elsewhere: the first point moved by the placement.
    EXPECT_GT((load_scan(s, s.sequences[0].frames[0]).V.row(0) - load_scan(own, own.sequences[0].frames[0]).V.row(0)).norm(), 100);
    const SessionRegisterReport rep = register_session(s);
    ASSERT_EQ(rep.done, 4) << describe_register_report(rep);
    for (int f = 0; f < 4; ++f) {
      const RegisteredFrame a = load_registered(own, own.sequences[0].name, f), b = load_registered(s, s.sequences[0].name, f);
      EXPECT_LE(mean_distance(a.V, b.V), 0.02) << "placement " << p << " frame " << f;
    }
    const RegistrationEval ev = evaluate_registration(s);
    EXPECT_LE(ev.covered_mean_mm, 0.35) << "placement " << p;
  }
}

// The peaks of the strongest expressions are what a rig needs most: none is refused, and
// they meet the accuracy targets. Markers that ride the expression are decided per frame.
TEST(Register, StrongExpressionsAreKeptAndAccurate) {
  TempDir t;
  SynthOptions o;
  o.intensity = 1.4;
  o.camera_position = Vec3(250, -400, 1800);
  o.camera_direction = Vec3(0.1, 0.2, -1);
  make_session(t.path(), 10, {"smile", "wrinkle nose", "raise both cheeks"}, 9, o);
  const Session s = read_session(t.path());
  const SessionRegisterReport rep = register_session(s);
  EXPECT_EQ(rep.failed, 0) << describe_register_report(rep);
  EXPECT_EQ(rep.done, 10);
  ASSERT_EQ(rep.sequences.size(), 1u);
  EXPECT_EQ(rep.sequences[0].registered, 10);
  const RegistrationEval ev = evaluate_registration(s);
  EXPECT_LE(ev.align_mean_mm, 0.25);
  EXPECT_LE(ev.covered_mean_mm, 0.30);
  EXPECT_LE(ev.covered_p95_mm, 0.8);
  EXPECT_LE(ev.all_mean_mm, 0.35);
  EXPECT_EQ(ev.flipped_vs_base, 0);
  // Every record carries its quality figures.
  const nlohmann::json j = nlohmann::json::parse(read_text(registered_record_path(s, s.sequences[0].name, 5)));
  EXPECT_TRUE(j.contains("flags"));
  EXPECT_GT(j.at("rigid_markers").get<int>(), 0);
  EXPECT_LT(j.at("marker_scan_mm").get<double>(), 1.0);
}

// Refuse only what cannot be aligned; flag what deserves a look.
TEST(Register, FramesWithTooFewMarkersOrOtherUnitsAreHandledAndSaySo) {
  TempDir t;
  make_session(t.path(), 5, {"raise both brows"});
  const Session s = read_session(t.path());
  const auto& fr = s.sequences[0].frames;
  // Frame 1: every marker lost; the scan still shows the head.
  write_markers(t / fr[1].markers, s.layout, MarkerFrame::unseen(static_cast<int>(s.layout.markers.size())));
  // Frame 3: the scan written in cm in a session in mm.
  Mesh scan = load_scan(s, fr[3]);
  scan.V /= 10;
  write_mesh(t / fr[3].scan, scan);
  const SessionRegisterReport rep = register_session(s);
  EXPECT_EQ(rep.frames[1].status, "done") << rep.frames[1].error;
  EXPECT_NE(std::find(rep.frames[1].flags.begin(), rep.frames[1].flags.end(), std::string(flag::kNoMarkerAlignment)),
            rep.frames[1].flags.end());
  EXPECT_EQ(rep.frames[3].status, "failed");
  EXPECT_NE(rep.frames[3].error.find("units"), std::string::npos) << rep.frames[3].error;
  EXPECT_NE(rep.frames[3].error.find("0003.ply"), std::string::npos) << rep.frames[3].error;
  const std::string summary = describe_register_report(rep);
  EXPECT_NE(summary.find("REFUSED 3"), std::string::npos) << summary;
  EXPECT_NE(summary.find("flagged 1"), std::string::npos) << summary;
  SessionRegisterOptions one;
  one.frames = "1";
  EXPECT_LE(evaluate_registration(s, one).frames.at(0).align_error_mm, 0.3);
  EXPECT_NE(read_text(t / "registered/report.csv").find(flag::kNoMarkerAlignment), std::string::npos);
}

// A scan that is a mesh from another tool: holes, a non-manifold fan, unreferenced
// vertices, degenerate and inconsistently wound triangles. It registers like the cloud.
TEST(Register, MeshScansWithDefectsRegister) {
  TempDir t;
  SynthOptions o;
  o.scanner.grid_mesh = true;
  make_session(t.path(), 2, {"smile"}, 5, o);
  const Session s = read_session(t.path());
  Mesh scan = load_scan(s, s.sequences[0].frames[1]);
  ASSERT_GT(scan.num_faces(), 1000);
  const Eigen::Index nv = scan.V.rows(), nf = scan.F.rows();
  scan.V.conservativeResize(nv + 3, 3);
  scan.V.row(nv) << 0, 0, 0;  // unreferenced, at the scanner's origin
  scan.V.row(nv + 1) = scan.V.row(10);
  scan.V.row(nv + 2) = scan.V.row(10);
  scan.F.conservativeResize(nf + 4, 3);
  scan.F.row(nf) << scan.F(0, 0), scan.F(0, 1), scan.F(0, 1);                  // degenerate
  scan.F.row(nf + 1) << scan.F(5, 0), scan.F(5, 1), static_cast<int>(nv + 1);  // a third face on edge 5
  scan.F.row(nf + 2) << scan.F(5, 1), scan.F(5, 0), static_cast<int>(nv + 2);  // and a fourth
  scan.F.row(nf + 3) << scan.F(7, 0), scan.F(7, 0), scan.F(7, 0);
  for (Eigen::Index f = 0; f < nf; f += 2) std::swap(scan.F(f, 1), scan.F(f, 2));  // half the faces wound the other way
  write_mesh(t / s.sequences[0].frames[1].scan, scan);
  // facerig info reads it too, and counts what OpenMesh could not take.
  const std::string info = describe_file(t / s.sequences[0].frames[1].scan);
  EXPECT_NE(info.find("rejected"), std::string::npos) << info;
  const SessionRegisterReport rep = register_session(s);
  EXPECT_EQ(rep.failed, 0) << describe_register_report(rep);
  const RegistrationEval ev = evaluate_registration(s);
  EXPECT_LE(ev.frames.at(1).covered_mean_mm, 0.35);
  EXPECT_LE(ev.frames.at(1).align_error_mm, 0.3);
}

// A job array: each shard does its share, and together they write what one run writes.
TEST(Register, ShardsTogetherMatchOneRun) {
  TempDir t;
  make_session(t / "one", 5, {"pucker"});
  std::filesystem::copy(t / "one", t / "sharded", std::filesystem::copy_options::recursive);
  const Session one = read_session(t / "one"), sh = read_session(t / "sharded");
  register_session(one);
  int total = 0;
  for (int k = 0; k < 3; ++k) {
    SessionRegisterOptions o;
    o.shard = k;
    o.shards = 3;
    const SessionRegisterReport r = register_session(sh, o);
    EXPECT_EQ(r.failed, 0);
    total += r.done;
    EXPECT_TRUE(std::filesystem::exists(t / "sharded/registered" / ("report-" + std::to_string(k + 1) + "-of-3.csv")));
  }
  EXPECT_EQ(total, 5);
  const SessionRegisterReport final_run = register_session(sh);
  EXPECT_EQ(final_run.kept, 5);
  for (int f = 0; f < 5; ++f)
    EXPECT_EQ(read_text(registered_mesh_path(one, one.sequences[0].name, f)), read_text(registered_mesh_path(sh, sh.sequences[0].name, f)))
        << "frame " << f;
  SessionRegisterOptions bad;
  bad.shard = 3;
  bad.shards = 3;
  EXPECT_THROW(register_session(sh, bad), Error);
}

TEST(Register, FrameSelectionsThatSelectNothingAreRefused) {
  EXPECT_EQ(parse_frame_selection("2-4,7", 10), (std::vector<int>{2, 3, 4, 7}));
  EXPECT_EQ(parse_frame_selection("8-20", 10), (std::vector<int>{8, 9}));
  EXPECT_THROW(parse_frame_selection("100-120", 100), Error);
  EXPECT_THROW(parse_frame_selection("5-2", 10), Error);
  EXPECT_THROW(parse_frame_selection("x", 10), Error);
  EXPECT_THROW(parse_frame_selection("3-", 10), Error);
}

// A resumed run never mixes frames registered with other options into its own: those are
// registered again, and come out as a fresh run with the new options gives them.
TEST(Register, AResumedRunWithOtherOptionsRedoesItsFrames) {
  TempDir t;
  make_session(t / "a", 3, {"pucker"});
  const Session s = read_session(t / "a");
  SessionRegisterOptions first;
  first.frames = "0-1";
  EXPECT_EQ(register_session(s, first).done, 2);
  SessionRegisterOptions stiffer;
  stiffer.fit.stiffness = {60, 25, 12, 9, 6};
  const SessionRegisterReport r = register_session(s, stiffer);
  EXPECT_EQ(r.kept, 0);
  EXPECT_EQ(r.done, 3);
  EXPECT_EQ(r.redone, 2);
  EXPECT_EQ(register_session(s, stiffer).kept, 3);  // same options: kept
  // The same frames registered from scratch with the new options.
  std::filesystem::copy(t / "a", t / "b", std::filesystem::copy_options::recursive);
  std::filesystem::remove_all(t / "b" / "registered");
  const Session b = read_session(t / "b");
  EXPECT_EQ(register_session(b, stiffer).done, 3);
  for (int f = 0; f < 3; ++f)
    EXPECT_TRUE(assert_near(load_registered(s, s.sequences[0].name, f).V, load_registered(b, b.sequences[0].name, f).V, 1e-9)) << f;
  // The alignment mode counts too.
  SessionRegisterOptions refs = stiffer;
  refs.align.mode = AlignMode::References;
  EXPECT_EQ(register_session(s, refs).redone, 3);
}

// A real performance moves the skin everywhere at once (the kit's sneer and brow shapes
// slide the scalp too), so the scan's rigid fit, blind to skin sliding along itself, leaves
// the head frame off and the unseen back of the head and inside of the lips with it. The
// motion fitted again to the deformed mesh, and the base deformed from there, is closer.
TEST(Register, TheMotionRefitOnTheDeformedMeshHelpsUnderARealPerformance) {
  TempDir t;
  SynthOptions o;
  o.performances = {{std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv", 1.8, 4.0}};
  make_session(t / "a", 6, {}, 31, o);
  std::filesystem::copy(t / "a", t / "b", std::filesystem::copy_options::recursive);
  const Session with = read_session(t / "a"), without = read_session(t / "b");
  SessionRegisterOptions off;
  off.refit_on_mesh = false;
  ASSERT_EQ(register_session(with).done, 6);
  ASSERT_EQ(register_session(without, off).done, 6);
  const RegistrationEval a = evaluate_registration(with), b = evaluate_registration(without, off);
  EXPECT_LT(a.all_mean_mm, b.all_mean_mm - 0.02) << a.all_mean_mm << " vs " << b.all_mean_mm;
  EXPECT_LT(a.unseen_mean_mm, b.unseen_mean_mm - 0.03) << a.unseen_mean_mm << " vs " << b.unseen_mean_mm;
  EXPECT_LE(a.covered_mean_mm, b.covered_mean_mm + 0.005);
  // Each record says how far the re-fit moved the head.
  const nlohmann::json j = nlohmann::json::parse(read_text(registered_record_path(with, with.sequences[0].name, 2)));
  EXPECT_GT(j.at("refit_mm").get<double>(), 0.02);
}
