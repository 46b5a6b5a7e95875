#include <nlohmann/json.hpp>

#include "core/io/mesh_io.h"
#include "core/io/session.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;
using nlohmann::json;

namespace {

Layout small_layout() {
  Layout l;
  l.markers = {{"ref_a", MarkerRole::Reference, ""}, {"ref_b", MarkerRole::Reference, ""}, {"ref_c", MarkerRole::Reference, ""},
               {"lip_corner_R", MarkerRole::Candidate, "lip_corners"}, {"lip_corner_L", MarkerRole::Candidate, "lip_corners"},
               {"dense_000", MarkerRole::Dense, ""}};
  l.groups = {{"lip_corners", {3, 4}, {"AU12"}}};
  return l;
}

// Writes a complete small session in `units` (lengths below are in mm and converted).
Session make_session(const std::filesystem::path& dir, const std::string& units) {
  Session s;
  s.dir = dir;
  s.units = units;
  s.subject = "S01";
  s.layout = small_layout();
  const double from_mm = 1.0 / units_to_mm(units);
  Mesh base = grid_mesh();
  scale_mesh(base, from_mm);
  write_mesh(dir / s.base_mesh, base);
  MarkerFrame bm = MarkerFrame::unseen(6);
  const MatX3 V = grid_mesh().V;
  for (int i = 0; i < 6; ++i) { bm.P.row(i) = V.row(i * 6 + (i % 3)); bm.seen[i] = 1; }
  write_markers(dir / s.base_markers, s.layout, bm, from_mm);
  Sequence seq;
  seq.name = "take1";
  for (int f = 0; f < 2; ++f) {
    Frame fr;
    const std::string stem = "take1/" + std::to_string(f);
    fr.scan = stem + ".ply";
    fr.markers = stem + ".csv";
    fr.truth = stem + "_truth.ply";
    fr.label = f ? "smile" : "neutral";
    Rigid r = Rigid::Zero();
    r.leftCols<3>().setIdentity();
    r.col(3) << 1.5, -2.0, 600.0 + f;
    fr.rigid = r;
    Mesh scan;
    scan.V = grid_mesh(5, 9.0, 10 + f).V;
    scale_mesh(scan, from_mm);
    write_mesh(dir / fr.scan, scan);
    write_mesh(dir / fr.truth, base);
    MarkerFrame mf = bm;
    if (f == 1) { mf.seen[4] = 0; mf.P.row(4).setConstant(std::nan("")); }
    write_markers(dir / fr.markers, s.layout, mf, from_mm);
    seq.frames.push_back(fr);
  }
  s.sequences.push_back(seq);
  write_session(s);
  return s;
}

void edit_json(const std::filesystem::path& p, const std::function<void(json&)>& fn) {
  json j = json::parse(read_text(p));
  fn(j);
  write_text(p, j.dump(1));
}

}  // namespace

TEST(Session, WrittenAndReadBackIsEqual) {
  TempDir t;
  const Session w = make_session(t.path(), "mm");
  const Session r = read_session(t.path());
  EXPECT_EQ(r.units, "mm");
  EXPECT_EQ(r.subject, "S01");
  ASSERT_EQ(r.sequences.size(), 1u);
  ASSERT_EQ(r.sequences[0].frames.size(), 2u);
  for (int f = 0; f < 2; ++f) {
    const Frame &a = w.sequences[0].frames[f], &b = r.sequences[0].frames[f];
    EXPECT_EQ(a.scan, b.scan);
    EXPECT_EQ(a.markers, b.markers);
    EXPECT_EQ(a.label, b.label);
    EXPECT_EQ(a.truth, b.truth);
    ASSERT_TRUE(b.rigid.has_value());
    EXPECT_TRUE(assert_near(*a.rigid, *b.rigid, 1e-12));
  }
  EXPECT_EQ(r.layout.markers.size(), w.layout.markers.size());
  EXPECT_EQ(r.layout.groups[0].markers, w.layout.groups[0].markers);
  EXPECT_EQ(r.layout.groups[0].action_units, std::vector<std::string>{"AU12"});
  const MarkerFrame m1 = load_markers(r, r.sequences[0].frames[1]);
  EXPECT_EQ(m1.count_seen(), 5);
  EXPECT_FALSE(m1.seen[4]);
  EXPECT_TRUE(assert_near(load_base_mesh(r).V, grid_mesh().V, 1e-5));
}

TEST(Session, CentimetreSessionReadsAsMillimetres) {
  TempDir mm_dir, cm_dir;
  make_session(mm_dir.path(), "mm");
  make_session(cm_dir.path(), "cm");
  EXPECT_NE(read_text(mm_dir / "base_markers.csv"), read_text(cm_dir / "base_markers.csv"));  // really stored in cm
  const Session a = read_session(mm_dir.path()), b = read_session(cm_dir.path());
  EXPECT_DOUBLE_EQ(b.to_mm(), 10.0);
  EXPECT_TRUE(assert_near(load_base_mesh(b).V, load_base_mesh(a).V, 1e-4));
  EXPECT_TRUE(assert_near(load_base_markers(b).P, load_base_markers(a).P, 1e-4));
  EXPECT_TRUE(assert_near(load_scan(b, b.sequences[0].frames[0]).V, load_scan(a, a.sequences[0].frames[0]).V, 1e-4));
  EXPECT_TRUE(assert_near(*b.sequences[0].frames[0].rigid, *a.sequences[0].frames[0].rigid, 1e-9));
}

TEST(Session, UnknownKeysAreKept) {
  TempDir t;
  make_session(t.path(), "mm");
  edit_json(t / "session.json", [](json& j) {
    j["scanner"] = {{"vendor", "acme"}};
    j["sequences"][0]["frames"][0]["exposure_ms"] = 4;
  });
  Session s = read_session(t.path());
  write_session(s);
  const json j = json::parse(read_text(t / "session.json"));
  EXPECT_EQ(j["scanner"]["vendor"], "acme");
  EXPECT_EQ(j["sequences"][0]["frames"][0]["exposure_ms"], 4);
}

// ===== refusals listed in capture-format.md

class BadSession : public ::testing::Test {
protected:
  TempDir t;
  void SetUp() override { make_session(t.path(), "mm"); }
  std::filesystem::path json_path() const { return t / "session.json"; }
  ::testing::AssertionResult refused(std::initializer_list<std::string> parts) {
    return throws_error([&] { read_session(t.path()); }, parts);
  }
};

TEST_F(BadSession, MissingRequiredKey) {
  edit_json(json_path(), [](json& j) { j.erase("units"); });
  EXPECT_TRUE(refused({"session.json", "units", "missing"}));
}

TEST_F(BadSession, MissingFrameKey) {
  edit_json(json_path(), [](json& j) { j["sequences"][0]["frames"][1].erase("markers"); });
  EXPECT_TRUE(refused({"session.json", "sequences[0].frames[1].markers", "missing"}));
}

TEST_F(BadSession, WrongFormat) {
  edit_json(json_path(), [](json& j) { j["format"] = "other-capture"; });
  EXPECT_TRUE(refused({"session.json", "format", "facerig-capture"}));
}

TEST_F(BadSession, NewerVersion) {
  edit_json(json_path(), [](json& j) { j["version"] = 2; });
  EXPECT_TRUE(refused({"session.json", "version", "newer"}));
}

TEST_F(BadSession, PathLeavingTheFolder) {
  edit_json(json_path(), [](json& j) { j["sequences"][0]["frames"][0]["scan"] = "../../etc/passwd"; });
  EXPECT_TRUE(refused({"session.json", "sequences[0].frames[0].scan", "leaves the session folder"}));
  edit_json(json_path(), [](json& j) { j["sequences"][0]["frames"][0]["scan"] = "/etc/passwd"; });
  EXPECT_TRUE(refused({"frames[0].scan", "absolute"}));
  edit_json(json_path(), [](json& j) { j["sequences"][0]["frames"][0]["scan"] = "take1/../../x.ply"; });
  EXPECT_TRUE(refused({"frames[0].scan", "leaves the session folder"}));
}

TEST_F(BadSession, UnreadableFile) {
  std::filesystem::remove(t / "take1/1.csv");
  EXPECT_TRUE(refused({"session.json", "sequences[0].frames[1].markers", "does not exist"}));
}

TEST_F(BadSession, UnknownUnits) {
  edit_json(json_path(), [](json& j) { j["units"] = "inch"; });
  EXPECT_TRUE(refused({"session.json", "units", "inch"}));
}

TEST_F(BadSession, InvalidJson) {
  write_text(json_path(), "{ \"format\": ");
  EXPECT_TRUE(refused({"session.json", "invalid JSON"}));
}

TEST_F(BadSession, MarkerNameTheLayoutLacks) {
  const Session s = read_session(t.path());
  write_text(t / "take1/0.csv", "name,x,y,z\nref_a,1,2,3\nnose_ring,1,2,3\n");
  EXPECT_TRUE(throws_error([&] { load_markers(s, s.sequences[0].frames[0]); }, {"take1/0.csv", "line 3", "'nose_ring' is not in the layout"}));
}

TEST_F(BadSession, MarkerFileProblems) {
  const Session s = read_session(t.path());
  const Frame& f = s.sequences[0].frames[0];
  write_text(t / f.markers, "id,x,y,z\n");
  EXPECT_TRUE(throws_error([&] { load_markers(s, f); }, {"0.csv", "header"}));
  write_text(t / f.markers, "name,x,y,z\nref_a,1,,3\n");
  EXPECT_TRUE(throws_error([&] { load_markers(s, f); }, {"0.csv", "line 2", "not all three"}));
  write_text(t / f.markers, "name,x,y,z\nref_a,1,2\n");
  EXPECT_TRUE(throws_error([&] { load_markers(s, f); }, {"0.csv", "line 2", "4 fields"}));
  write_text(t / f.markers, "name,x,y,z\nref_a,1,2,3\nref_a,1,2,3\n");
  EXPECT_TRUE(throws_error([&] { load_markers(s, f); }, {"0.csv", "listed twice"}));
  write_text(t / f.markers, "name,x,y,z\nref_a,nan,nan,nan\nref_b,,,\n");
  const MarkerFrame mf = load_markers(s, f);  // both spellings of "not seen" are fine
  EXPECT_EQ(mf.count_seen(), 0);
}

TEST_F(BadSession, LayoutRefusals) {
  const auto lp = t / "layout.json";
  edit_json(lp, [](json& j) { j["version"] = 9; });
  EXPECT_TRUE(refused({"layout.json", "version", "newer"}));
  make_session(t.path(), "mm");
  edit_json(lp, [](json& j) { j["groups"][0]["markers"] = {"lip_corner_R"}; });
  EXPECT_TRUE(refused({"layout.json", "lip_corner_L", "exactly one group"}));
  make_session(t.path(), "mm");
  edit_json(lp, [](json& j) { j["markers"][0]["role"] = "dense"; });
  EXPECT_TRUE(refused({"layout.json", "at least 3 reference"}));
  make_session(t.path(), "mm");
  edit_json(lp, [](json& j) { j["groups"][0]["markers"].push_back("ghost"); });
  EXPECT_TRUE(refused({"layout.json", "ghost"}));
}

TEST_F(BadSession, CollinearReferences) {
  const Session s = read_session(t.path());
  write_text(t / "base_markers.csv", "name,x,y,z\nref_a,0,0,0\nref_b,1,1,1\nref_c,2,2,2\nlip_corner_R,0,0,1\nlip_corner_L,0,1,1\ndense_000,1,0,0\n");
  EXPECT_TRUE(throws_error([&] { load_base_markers(s); }, {"base_markers.csv", "collinear"}));
}

TEST_F(BadSession, BaseMarkersMustBeComplete) {
  const Session s = read_session(t.path());
  write_text(t / "base_markers.csv", "name,x,y,z\nref_a,0,0,0\nref_b,1,0,1\nref_c,2,3,2\n");
  EXPECT_TRUE(throws_error([&] { load_base_markers(s); }, {"base_markers.csv", "lip_corner_R", "every layout marker"}));
}
