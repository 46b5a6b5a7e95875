// select, train, evaluate and pose from the command line on a small synthetic session:
// what each writes, that evaluate refuses a model's own training takes, and that
// evaluate's figures are what pose plus a comparison with the truth gives.
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/face/face_model.h"
#include "core/io/livelink.h"
#include "core/io/mesh_io.h"
#include "core/model/arkit.h"
#include "core/io/session.h"
#include "core/model/posing.h"
#include "core/model/rig.h"
#include "core/model/rig_export.h"
#include "core/search/search.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

struct CliRun {
  int rc = -1;
  std::string out;  // stdout and stderr together
};

CliRun run(const std::string& args) {
  CliRun r;
  const std::string cmd = facerig_exe().string() + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = ::pclose(p);
  r.rc = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// Rows of a CSV file as maps from the header's names (quotes stripped; no commas in fields).
std::vector<std::map<std::string, std::string>> read_csv(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::string line;
  std::vector<std::string> head;
  std::vector<std::map<std::string, std::string>> rows;
  auto split = [](const std::string& l) {
    std::vector<std::string> f;
    std::stringstream ss(l);
    std::string x;
    while (std::getline(ss, x, ',')) {
      if (x.size() >= 2 && x.front() == '"' && x.back() == '"') x = x.substr(1, x.size() - 2);
      f.push_back(x);
    }
    return f;
  };
  if (std::getline(in, line)) head = split(line);
  while (std::getline(in, line)) {
    const auto f = split(line);
    std::map<std::string, std::string> row;
    for (size_t i = 0; i < head.size() && i < f.size(); ++i) row[head[i]] = f[i];
    rows.push_back(row);
  }
  return rows;
}

class CliModel : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    // The session and its model, made once for every test process of this build.
    const auto shared = shared_fixture("cli-model", [](const std::filesystem::path& d) {
      // Three takes, every expression family in each (the default plan cycles per take).
      const CliRun s = run("synth --out " + (d / "session").string() + " --seed 31 --sequences 3 --frames 40 --miss-rate 0.02 " +
                           "--labels \"raise both brows,smile,open mouth wide,pucker,raise left cheek\"");
      ASSERT_EQ(s.rc, 0) << s.out;
      const CliRun t = run("train " + (d / "session").string() + " --controls auto --use-truth --exclude mouth --jobs 2 --out " +
                           (d / "m.facerig").string());
      ASSERT_EQ(t.rc, 0) << t.out;
      write_text(d / "train.log", t.out);
    });
    session_ = (shared / "session").string();
    model_ = (shared / "m.facerig").string();
    train_log_ = new std::string(read_text(shared / "train.log"));
  }
  static void TearDownTestSuite() {
    delete train_log_;
    delete dir_;
  }
  static TempDir* dir_;
  static std::string session_, model_;
  static std::string* train_log_;
};
TempDir* CliModel::dir_ = nullptr;
std::string CliModel::session_, CliModel::model_;
std::string* CliModel::train_log_ = nullptr;

TEST_F(CliModel, SelectWritesEveryCombinationAndARecommendation) {
  const std::string out = (dir_->path() / "search").string();
  const CliRun r = run("select " + session_ + " --use-truth --max-points 6 --out " + out);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("<- recommended"), std::string::npos) << r.out;
  const auto rows = read_csv(std::filesystem::path(out) / "combinations.csv");
  EXPECT_EQ(rows.size(), 511u);
  EXPECT_TRUE(std::filesystem::file_size(std::filesystem::path(out) / "best_by_points.svg") > 200);
  // The recommended line names a combination of at most 6 points.
  const auto at = r.out.find("<- recommended");
  const auto line_start = r.out.rfind('\n', at) + 1;
  EXPECT_LE(std::stoi(r.out.substr(line_start, at - line_start)), 6) << r.out.substr(line_start, at - line_start);
  // Bad options name themselves.
  const CliRun bad = run("select " + session_ + " --use-truth --blocks 1");
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--blocks"), std::string::npos) << bad.out;
}

TEST_F(CliModel, TrainChoosesAtMostEightPointsAndRecordsItsTakes) {
  EXPECT_NE(train_log_->find("search chose"), std::string::npos) << *train_log_;
  const CliRun info = run("info " + model_);
  ASSERT_EQ(info.rc, 0) << info.out;
  EXPECT_NE(info.out.find("sequences: brows_eyes cheeks_nose\n"), std::string::npos) << info.out;
  const auto c = info.out.find("controls:  ");
  ASSERT_NE(c, std::string::npos);
  const int points = std::stoi(info.out.substr(c + 11));
  EXPECT_GE(points, 1);
  EXPECT_LE(points, 8);
}

// A held-out take misspelt in --exclude would train the model on it, unsaid: refused
// before the search runs, naming the session's takes; nothing written. Controls typed with
// spaces after the commas, groups and single markers mixed, train.
TEST_F(CliModel, TrainRefusesAMisspeltExcludeAndTakesSingleMarkers) {
  const std::string out = (dir_->path() / "typo.facerig").string();
  for (const char* controls : {"auto", "lip_corners"}) {
    const CliRun r = run("train " + session_ + " --use-truth --controls " + controls + " --exclude mouht --out " + out);
    EXPECT_NE(r.rc, 0) << controls;
    EXPECT_NE(r.out.find("--exclude: no sequence named 'mouht' (sequences: brows_eyes, cheeks_nose, mouth)"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("search"), std::string::npos) << r.out;  // refused first
    EXPECT_FALSE(std::filesystem::exists(out));
  }
  const CliRun ok = run("train " + session_ + " --use-truth --controls \"lip_corners, chin\" --exclude mouth --out " + out);
  ASSERT_EQ(ok.rc, 0) << ok.out;
  EXPECT_NE(ok.out.find("controls:  3: lip_corner_R lip_corner_L chin"), std::string::npos) << ok.out;
}

// A session not yet registered cannot train on its scans: train --controls auto and the
// leave-one-sequence-out evaluation say so at once, instead of after a search that takes
// about a minute on 1000 frames; nothing written.
TEST_F(CliModel, AnUnregisteredSessionIsRefusedBeforeTheSearch) {
  const std::string out = (dir_->path() / "unregistered.facerig").string();
  const CliRun t = run("train " + session_ + " --controls auto --out " + out);
  EXPECT_NE(t.rc, 0);
  EXPECT_NE(t.out.find("usable training frames"), std::string::npos) << t.out;
  EXPECT_NE(t.out.find("register the session first, or train on the truth meshes"), std::string::npos) << t.out;
  EXPECT_EQ(t.out.find("search"), std::string::npos) << t.out;  // refused first
  EXPECT_FALSE(std::filesystem::exists(out));
  const CliRun e = run("evaluate " + session_ + " --out " + (dir_->path() / "ev_unregistered").string());
  EXPECT_NE(e.rc, 0);
  EXPECT_NE(e.out.find("register the session first"), std::string::npos) << e.out;
  EXPECT_FALSE(std::filesystem::exists(dir_->path() / "ev_unregistered" / "frames.csv"));
}

TEST_F(CliModel, EvaluateRefusesTheModelsOwnTakesUnlessAsked) {
  const CliRun r = run("evaluate " + model_ + " " + session_ + " --sequences cheeks_nose --out " + (dir_->path() / "ev_own").string());
  EXPECT_NE(r.rc, 0);
  EXPECT_NE(r.out.find("trained on cheeks_nose"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--allow-training-data"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(dir_->path() / "ev_own" / "frames.csv"));
  const CliRun ok = run("evaluate " + model_ + " " + session_ + " --sequences cheeks_nose --allow-training-data --out " +
                        (dir_->path() / "ev_own").string());
  EXPECT_EQ(ok.rc, 0) << ok.out;
  EXPECT_EQ(read_csv(dir_->path() / "ev_own" / "frames.csv").size(), 40u);
}

TEST_F(CliModel, EvaluateGivesWhatPoseAndTheTruthGive) {
  const auto ev = dir_->path() / "ev";
  const CliRun e = run("evaluate " + model_ + " " + session_ + " --sequences mouth --out " + ev.string());
  ASSERT_EQ(e.rc, 0) << e.out;
  const auto pd = dir_->path() / "posed";
  const CliRun p = run("pose " + model_ + " --session " + session_ + " --sequence mouth --out-dir " + pd.string());
  ASSERT_EQ(p.rc, 0) << p.out;
  const Session s = read_session(session_);
  const auto rows = read_csv(ev / "frames.csv");
  ASSERT_EQ(rows.size(), 40u);  // every frame, also those missing a control (imputed, as pose does)
  double model_sum = 0, none_sum = 0;
  for (const auto& row : rows) {
    const int f = std::stoi(row.at("frame"));
    char name[32];
    std::snprintf(name, sizeof name, "%04d.ply", f);
    const Mesh posed = read_mesh(pd / name);
    const MatX3 truth = load_truth(s, s.sequences[2].frames[f]).V;
    const double err = (posed.V - truth).rowwise().norm().mean();
    EXPECT_NEAR(std::stod(row.at("model_truth_mean_mm")), err, 1e-4 * (1 + err)) << "frame " << f;
    model_sum += err;
    none_sum += std::stod(row.at("no_motion_truth_mean_mm"));
  }
  EXPECT_LT(model_sum, 0.6 * none_sum);  // the model explains most of the motion
  const auto regions = read_csv(ev / "regions.csv");
  ASSERT_GE(regions.size(), 3u);
  EXPECT_EQ(regions[1].at("region"), "beyond the face");
  EXPECT_NE(e.out.find("region (truth, mean mm)"), std::string::npos) << e.out;
}

// One writer for the CLI and the editor: glTF in metres saying so, PLY in mm saying so.
TEST_F(CliModel, PoseWritesGltfInMetresAndPlyInMillimetres) {
  const Session s = read_session(session_);
  const std::string markers = s.path(s.sequences[2].frames[9].markers).string();
  const auto glb = dir_->path() / "pose.glb", ply = dir_->path() / "pose.ply";
  ASSERT_EQ(run("pose " + model_ + " --markers " + markers + " --out " + glb.string()).rc, 0);
  ASSERT_EQ(run("pose " + model_ + " --markers " + markers + " --out " + ply.string()).rc, 0);
  const Mesh g = read_mesh(glb), p = read_mesh(ply);
  ASSERT_EQ(g.num_vertices(), p.num_vertices());
  EXPECT_LT((g.V * 1000.0 - p.V).cwiseAbs().maxCoeff(), 1e-3);  // same pose, metres against mm
  const double extent = (g.V.colwise().maxCoeff() - g.V.colwise().minCoeff()).maxCoeff();
  EXPECT_GT(extent, 0.1);  // a head, in metres: 0.1 to 0.5
  EXPECT_LT(extent, 0.5);
  EXPECT_EQ(g.N.rows(), g.V.rows());  // with normals
  const std::string gbytes = read_text(glb), pbytes = read_text(ply);
  EXPECT_NE(gbytes.find("\"units\":\"metres\""), std::string::npos);
  EXPECT_NE(gbytes.find("\"model\":\"m.facerig\""), std::string::npos);
  EXPECT_NE(pbytes.find("comment units: mm"), std::string::npos);
}

// `pose --session` writes every frame it can: a frame whose markers file is broken is
// reported by name and skipped (exit status 1), a frame whose markers fit poorly is posed
// with a warning, and the frames after them are written.
TEST_F(CliModel, PoseGoesOnPastAFrameItCannotPoseAndFlagsAPoorFit) {
  const auto copy = dir_->path() / "pose-session";
  std::filesystem::copy(session_, copy, std::filesystem::copy_options::recursive);
  const Session s = read_session(copy);
  const auto& frames = s.sequences[0].frames;
  write_text(s.path(frames[3].markers), "name,x,y,z\nbrow_inner_R,not-a-number,1,2\n");
  MarkerFrame mk = load_markers(s, frames[5]);
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0, 4.0);
  for (Eigen::Index m = 0; m < mk.P.rows(); ++m) mk.P.row(m) += Eigen::RowVector3d(g(rng), g(rng), g(rng));
  write_markers(s.path(frames[5].markers), s.layout, mk);
  const auto out = dir_->path() / "posed-past-failures";
  const CliRun r =
      run("pose " + model_ + " --session " + copy.string() + " --sequence " + s.sequences[0].name + " --out-dir " + out.string());
  EXPECT_EQ(r.rc, 1) << r.out;
  EXPECT_NE(r.out.find("error: " + s.sequences[0].name + " frame 3 (" + s.path(frames[3].markers).string()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("warning: " + s.sequences[0].name + " frame 5: the markers fit a rigid motion poorly"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("(1 flagged, 1 not posed)"), std::string::npos) << r.out;
  EXPECT_FALSE(std::filesystem::exists(out / "0003.ply"));
  for (const char* name : {"0000.ply", "0004.ply", "0005.ply"}) EXPECT_TRUE(std::filesystem::exists(out / name)) << name;
  char last[32];
  std::snprintf(last, sizeof last, "%04zu.ply", frames.size() - 1);
  EXPECT_TRUE(std::filesystem::exists(out / last));
}

TEST_F(CliModel, CrossValidationChoosesInsideEachFold) {
  const auto ev = dir_->path() / "cv";
  const CliRun e = run("evaluate " + session_ + " --use-truth --method krr --jobs 2 --out " + ev.string());
  ASSERT_EQ(e.rc, 0) << e.out;
  // Each fold says what it chose, from its own training takes.
  EXPECT_NE(e.out.find("brows_eyes: trained on cheeks_nose,mouth"), std::string::npos) << e.out;
  EXPECT_NE(e.out.find("mouth: trained on brows_eyes,cheeks_nose"), std::string::npos) << e.out;
  const auto labels = read_csv(ev / "labels.csv");
  ASSERT_FALSE(labels.empty());
  const auto& all = labels.back();
  EXPECT_EQ(all.at("label"), "(all)");
  EXPECT_EQ(std::stoi(all.at("frames")), 120);
  EXPECT_LT(std::stod(all.at("model_truth_mean_mm")), std::stod(all.at("no_motion_truth_mean_mm")));
}

}  // namespace

// The rig in Blender: `facerig export-rig` writes it, Blender (in the background, Debian's
// 3.4) imports it with tools/blender/facerig_rig.py, the handle empties are moved to a pose
// and the add-on drives the shape keys; the mesh must match `facerig pose` for the same
// handles within 0.05 mm, in the training range and at three times it (past the model's
// input bound, which the add-on applies as docs/rig-format.md says).
TEST_F(CliModel, TheRigInBlenderPosesAsFacerigPoseDoes) {
  ASSERT_EQ(std::system("command -v blender >/dev/null 2>&1"), 0) << "Blender is missing (scripts/install-deps.sh installs it)";
  const RigModel m = load_model(model_);
  const auto rig = dir_->path() / "rig.glb";
  // With the person's ARKit shapes too: the add-on loads them and leaves them at rest.
  const CliRun e = run("export-rig " + model_ + " --arkit --out " + rig.string());
  ASSERT_EQ(e.rc, 0) << e.out;
  ASSERT_TRUE(std::filesystem::exists(dir_->path() / "rig.rig.json"));
  Eigen::Index far = 0;
  m.train_inputs.rowwise().norm().maxCoeff(&far);
  EXPECT_FALSE((m.bounded_input(3 * m.train_inputs.row(far).transpose()).array() == 3 * m.train_inputs.row(far).transpose().array()).all());
  for (double k : {1.0, 3.0}) {
    PoseDocument doc;
    doc.controls = control_names(m);
    doc.current = k * m.train_inputs.row(far).transpose();
    const std::string tag = std::to_string(static_cast<int>(k));
    const auto poses = dir_->path() / ("blender-" + tag + ".json"), expected = dir_->path() / ("blender-" + tag + ".obj");
    save_pose_document(poses, doc);
    const CliRun p = run("pose " + model_ + " --pose " + poses.string() + " --out " + expected.string());
    ASSERT_EQ(p.rc, 0) << p.out;
    const std::string cmd = "blender --background --factory-startup --python-exit-code 1 --python " + std::string(FACERIG_TEST_SOURCE_DIR) +
                            "/tests/blender/check_rig.py -- " + rig.string() + " " + poses.string() + " " + expected.string() + " 2>&1";
    CliRun b;
    FILE* pipe = ::popen(cmd.c_str(), "r");
    ASSERT_TRUE(pipe);
    char buf[4096];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) b.out.append(buf, n);
    const int status = ::pclose(pipe);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << b.out;
    EXPECT_NE(b.out.find("check_rig: OK"), std::string::npos) << b.out;
    std::printf("%s x training range:\n", tag.c_str());
    std::istringstream lines(b.out);
    for (std::string l; std::getline(lines, l);)
      if (l.rfind("check_rig:", 0) == 0) std::printf("  %s\n", l.c_str());
  }
}

// A killed `train --controls auto` resumes after its search and ends with the same model
// as a run that was never killed; the checkpoint goes once the model is saved.
TEST_F(CliModel, AKilledTrainingResumesAfterItsSearch) {
  const std::string out = (dir_->path() / "killed.facerig").string(), checkpoint = out + ".search.json";
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl(facerig_exe().c_str(), "facerig", "train", session_.c_str(), "--controls", "auto", "--use-truth", "--exclude", "mouth",
            "--jobs", "2", "--out", out.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  for (int i = 0; i < 1200 && !std::filesystem::exists(checkpoint); ++i) ::usleep(50000);
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status)) << "the run finished before it could be killed";
  ASSERT_TRUE(std::filesystem::exists(checkpoint));
  EXPECT_FALSE(std::filesystem::exists(out));
  EXPECT_TRUE(load_search_checkpoint(checkpoint, "another fingerprint").empty());  // other data or options: ignored
  const CliRun r = run("train " + session_ + " --controls auto --use-truth --exclude mouth --jobs 2 --out " + out);
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("resuming: the control-point search"), std::string::npos) << r.out;
  EXPECT_EQ(r.out.find("search combinations"), std::string::npos) << r.out;  // no second search
  // The same model as the one trained in one go (the files differ only in the training time they record).
  const RigModel resumed = load_model(out), once = load_model(model_);
  EXPECT_EQ(resumed.controls, once.controls);
  EXPECT_DOUBLE_EQ(resumed.hyper.C, once.hyper.C);
  EXPECT_DOUBLE_EQ(resumed.hyper.gamma, once.hyper.gamma);
  for (Eigen::Index i = 0; i < once.train_inputs.rows(); i += 7)
    EXPECT_TRUE(assert_near(resumed.pose(once.train_inputs.row(i).transpose()), once.pose(once.train_inputs.row(i).transpose()), 1e-12))
        << i;
  EXPECT_FALSE(std::filesystem::exists(checkpoint));
}

// Capture to rig in one command, shards first: two shard runs register their halves and
// stop; the run over the whole session keeps every frame, searches, trains and sums up.
TEST(CliBuild, ShardsThenOneRunOverTheSessionMakeTheRig) {
  TempDir t;
  const std::string S = (t / "S").string(), M = (t / "m.facerig").string();
  ASSERT_EQ(run("synth --out " + S + " --seed 41 --sequences 3 --frames 12").rc, 0);
  const CliRun first = run("build " + S + " --shard 1/2 --jobs 2");
  ASSERT_EQ(first.rc, 0) << first.out;
  EXPECT_NE(first.out.find("this shard is registered"), std::string::npos) << first.out;
  EXPECT_FALSE(std::filesystem::exists(M));
  ASSERT_EQ(run("build " + S + " --shard 2/2 --jobs 2").rc, 0);
  const CliRun whole = run("build " + S + " --out " + M + " --jobs 2");
  ASSERT_EQ(whole.rc, 0) << whole.out;
  EXPECT_NE(whole.out.find("0 frames registered, 36 kept from an earlier run"), std::string::npos) << whole.out;
  EXPECT_NE(whole.out.find("search:"), std::string::npos) << whole.out;
  EXPECT_NE(whole.out.find("cross-validation RMS"), std::string::npos) << whole.out;
  EXPECT_NE(whole.out.find("build 100 %"), std::string::npos) << whole.out;  // one progress over the stages
  const RigModel m = load_model(M);
  EXPECT_EQ(m.summary.frames, 36);
  EXPECT_EQ(m.summary.source, "registered");
  EXPECT_FALSE(std::filesystem::exists(M + ".search.json"));  // the model holds it all now
  // Without --out (and no shard) it is refused before anything runs.
  const CliRun bad = run("build " + S);
  EXPECT_NE(bad.rc, 0);
  EXPECT_NE(bad.out.find("--out"), std::string::npos) << bad.out;
}

// ARKit curves to controls: the kit's own shapes at the control points, carried onto the
// person. The jaw opens the lips, a smile pulls the lip corners up and out, a blink moves
// no control of a lips-and-brows rig, and a take poses as the sum of its shapes.
TEST_F(CliModel, ArkitShapesMoveTheControlsAsTheKitsShapesDo) {
  const RigModel m = load_model(model_);
  const auto assets = asset_dir();
  const FaceModel kit = load_face_model(assets / "ict-face");
  const Layout kl = read_layout(assets / "layout.json");
  const MarkerFrame km = read_markers(assets / "sample_markers.csv", kl);
  const ArkitControls a = arkit_controls(m, kit, kl, km, {"JawOpen", "MouthSmileLeft", "EyeBlinkLeft", "TongueOut"});
  EXPECT_NEAR(a.scale, 1.0, 0.2);  // a person of the kit's own identity modes
  EXPECT_LT(a.fit_rms_mm, 5.0);
  ASSERT_EQ(a.D.cols(), 4);
  double jaw = 0, smile_up = 0;
  for (int c = 0; c < m.num_controls(); ++c) {
    const std::string& name = m.layout.markers[m.controls[c]].name;
    jaw = std::max(jaw, a.D.col(0).segment<3>(3 * c).norm());
    if (name == "lip_corner_L") smile_up = a.D(3 * c + 1, 1);
  }
  EXPECT_GT(jaw, 2.0);
  if (std::find_if(m.controls.begin(), m.controls.end(), [&](int k) { return m.layout.markers[k].name == "lip_corner_L"; }) !=
      m.controls.end()) {
    EXPECT_GT(smile_up, 1.0);  // up: +y in the head frame
  }
  EXPECT_EQ(a.unknown, std::vector<std::string>{"TongueOut"});
  LiveLinkTake take;
  take.shapes = {"EyeBlinkLeft", "JawOpen"};  // another order than the mapping's
  take.seconds = {0, 0.1};
  take.weights = Eigen::MatrixXd{{0, 0.5}, {1, 0}};
  const Eigen::MatrixXd D = take_controls(a, take);
  EXPECT_TRUE(assert_near(D.row(0).transpose(), 0.5 * a.D.col(0), 1e-12));
  EXPECT_TRUE(assert_near(D.row(1).transpose(), a.D.col(2), 1e-12));
  take.shapes = {"NoSuchShape", "Nope"};
  EXPECT_THROW(take_controls(a, take), Error);
}

// drive: a real Live Link Face take through the rig, as an animation the Khronos validator
// passes and as one mesh a tracked row; a bad range is refused before anything is written.
TEST_F(CliModel, DriveWritesATakeAsAnAnimationAndMeshes) {
  TempDir t;
  const std::string take = (std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv").string();
  const CliRun r = run("drive " + model_ + " " + take + " --out " + (t / "a.glb").string() + " --out-dir " + (t / "m").string() +
                       " --start 3 --end 4 --every 2");
  ASSERT_EQ(r.rc, 0) << r.out;
  EXPECT_NE(r.out.find("drove"), std::string::npos) << r.out;
  const std::string glb = read_text(t / "a.glb");
  EXPECT_EQ(glb.substr(0, 4), "glTF");
  int meshes = 0;
  for (const auto& e : std::filesystem::directory_iterator(t / "m")) meshes += e.path().extension() == ".ply";
  EXPECT_GE(meshes, 25);  // about 60 rows a second over 1 s, every second one
  EXPECT_LE(meshes, 35);
  // The jaw opens in this part of the take: some mesh moved from the base.
  const RigModel m = load_model(model_);
  double moved = 0;
  for (const auto& e : std::filesystem::directory_iterator(t / "m"))
    moved = std::max(moved, (read_mesh(e.path()).V - m.base.V).rowwise().norm().maxCoeff());
  EXPECT_GT(moved, 1.0);
  const CliRun bad = run("drive " + model_ + " " + take + " --out " + (t / "b.glb").string() + " --start 4 --end 3");
  EXPECT_NE(bad.rc, 0);
  EXPECT_FALSE(std::filesystem::exists(t / "b.glb"));
  // A take with no shape the kit knows: refused, naming the file; nothing written.
  write_text(t / "odd.csv", "Timecode,BlendShapeCount,Frobnicate\n00:00:00:00.000,1,0.5\n00:00:00:01.000,1,0.7\n");
  const CliRun odd = run("drive " + model_ + " " + (t / "odd.csv").string() + " --out " + (t / "c.glb").string());
  EXPECT_NE(odd.rc, 0);
  EXPECT_NE(odd.out.find("odd.csv"), std::string::npos) << odd.out;
  EXPECT_FALSE(std::filesystem::exists(t / "c.glb"));
}

// export-rig --arkit: 52 shape keys named as ARKit names them, each the model's pose for
// that shape's control displacements, marked in the rig data so the handles leave them be.
TEST_F(CliModel, TheRigCarriesThePersonsOwnArkitShapes) {
  TempDir t;
  const CliRun e = run("export-rig " + model_ + " --arkit --out " + (t / "rig.glb").string());
  ASSERT_EQ(e.rc, 0) << e.out;
  const nlohmann::json rig = nlohmann::json::parse(read_text(t / "rig.rig.json"));
  int arkit = 0;
  for (const auto& tg : rig["targets"]) arkit += tg["role"] == "arkit";
  EXPECT_EQ(arkit, 52);
  EXPECT_EQ(arkit_shape_names().size(), 52u);
  const Mesh glb = read_mesh(t / "rig.glb");
  const RigModel m = load_model(model_);
  const ArkitControls a = arkit_controls(m, asset_dir(), {"JawOpen"});
  const auto it = std::find_if(glb.targets.begin(), glb.targets.end(), [](const MorphTarget& x) { return x.name == "jawOpen"; });
  ASSERT_NE(it, glb.targets.end());
  const MatX3 expected = m.pose(a.D.col(0)) - m.base.V;
  EXPECT_GT(expected.rowwise().norm().maxCoeff(), 2.0);                        // the jaw opens
  EXPECT_TRUE(assert_near(it->delta * 1e3, expected, 1e-3)) << "in metres in the file";  // float precision
  // Every name of a real take's header is one of ARKit's 52.
  const LiveLinkTake take =
      read_livelink_take(std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink/MySlate_3_Jason_Millers_iPhone.csv");
  for (const auto& n : take.shapes)
    EXPECT_NE(std::find(arkit_shape_names().begin(), arkit_shape_names().end(), n), arkit_shape_names().end()) << n;
}
