#include <map>

#include <nlohmann/json.hpp>

#include "core/io/landmarks.h"
#include "core/io/mesh_io.h"
#include "core/io/session.h"
#include "core/strings.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;
using nlohmann::json;

namespace {

Layout small_layout() {
  Layout l;
  l.markers = {{"ref_a", MarkerRole::Reference, ""},
               {"ref_b", MarkerRole::Reference, ""},
               {"ref_c", MarkerRole::Reference, ""},
               {"lip_corner_R", MarkerRole::Candidate, "lip_corners"},
               {"lip_corner_L", MarkerRole::Candidate, "lip_corners"},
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
  for (int i = 0; i < 6; ++i) {
    bm.P.row(i) = V.row(i * 6 + (i % 3));
    bm.seen[i] = 1;
  }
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
    if (f == 1) {
      mf.seen[4] = 0;
      mf.P.row(4).setConstant(std::nan(""));
    }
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
  EXPECT_TRUE(
      throws_error([&] { load_markers(s, s.sequences[0].frames[0]); }, {"take1/0.csv", "line 3", "'nose_ring' is not in the layout"}));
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
  write_text(t / "base_markers.csv",
             "name,x,y,z\nref_a,0,0,0\nref_b,1,1,1\nref_c,2,2,2\nlip_corner_R,0,0,1\nlip_corner_L,0,1,1\ndense_000,1,0,0\n");
  EXPECT_TRUE(throws_error([&] { load_base_markers(s); }, {"base_markers.csv", "collinear"}));
}

TEST_F(BadSession, BaseMarkersMustBeComplete) {
  const Session s = read_session(t.path());
  write_text(t / "base_markers.csv", "name,x,y,z\nref_a,0,0,0\nref_b,1,0,1\nref_c,2,3,2\n");
  EXPECT_TRUE(throws_error([&] { load_base_markers(s); }, {"base_markers.csv", "lip_corner_R", "every layout marker"}));
}

// ===== text encodings and locales

namespace {

// Every text file a session holds, with its bytes.
std::map<std::string, std::string> text_files(const std::filesystem::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    if (e.is_regular_file()) out[std::filesystem::relative(e.path(), dir).string()] = read_text(e.path());
  return out;
}

}  // namespace

// A UTF-8 byte-order mark (what Windows editors put first) is ignored by every text reader.
// A list option as one types it: the spaces after the commas are not part of the names,
// the spaces inside a name are.
TEST(TextFiles, AListTrimsTheSpacesAroundEachItem) {
  EXPECT_EQ(split_list(" lip_corners, chin ,,\tjaw_chin "), (std::vector<std::string>{"lip_corners", "chin", "jaw_chin"}));
  EXPECT_EQ(split_list("raise both brows, smile"), (std::vector<std::string>{"raise both brows", "smile"}));
  EXPECT_TRUE(split_list(" , \t,").empty());
}

TEST(TextFiles, AByteOrderMarkIsIgnoredByEveryTextReader) {
  TempDir t;
  make_session(t.path(), "cm");
  const std::string bom = "\xEF\xBB\xBF";
  const Session plain = read_session(t.path());
  const MarkerFrame m0 = load_markers(plain, plain.sequences[0].frames[0]);
  Mesh tri;
  tri.V = grid_mesh().V;
  tri.F = grid_mesh().F;
  MeshWriteOptions ascii;
  ascii.binary = false;
  write_mesh(t / "a.ply", tri, ascii);
  write_mesh(t / "a.obj", tri);
  const std::vector<std::string> files = {"session.json", "layout.json", plain.sequences[0].frames[0].markers, "a.ply", "a.obj"};
  for (const auto& f : files) write_text(t / f, bom + read_text(t / f));
  const Session s = read_session(t.path());
  EXPECT_EQ(s.layout.markers.size(), plain.layout.markers.size());
  EXPECT_EQ(s.sequences[0].frames.size(), 2u);
  const MarkerFrame m = load_markers(s, s.sequences[0].frames[0]);
  EXPECT_EQ(m.count_seen(), m0.count_seen());
  EXPECT_TRUE(assert_near(m.P, m0.P, 1e-12));
  for (const char* f : {"a.ply", "a.obj"}) {
    const Mesh r = read_mesh(t / f);
    EXPECT_EQ(r.num_vertices(), tri.num_vertices()) << f;  // the first vertex is not lost
    EXPECT_TRUE(assert_near(r.V, tri.V, 1e-5)) << f;
  }
}

// In a comma-decimal locale (LC_NUMERIC=de_DE.UTF-8, as a host program or a user's
// setlocale leaves it), every writer writes the same bytes and every reader reads them.
TEST(TextFiles, ACommaDecimalLocaleChangesNoFile) {
  TempDir c_dir, de_dir;
  make_session(c_dir.path(), "cm");
  Mesh m = grid_mesh();
  m.V *= 1.0 / 3.0;  // digits after the point
  MeshWriteOptions ascii;
  ascii.binary = false;
  auto write_meshes = [&](const std::filesystem::path& d) {
    write_mesh(d / "m.ply", m, ascii);
    write_mesh(d / "m.obj", m);
    write_mesh(d / "m.glb", m);
  };
  write_meshes(c_dir.path());
  const auto expect = text_files(c_dir.path());
  {
    CommaLocale de;
    ASSERT_TRUE(de.ok) << "the de_DE.UTF-8 locale is missing (scripts/install-deps.sh generates it)";
    char buf[16];
    std::snprintf(buf, sizeof buf, "%.1f", 0.5);
    ASSERT_STREQ(buf, "0,5");  // the locale is in force
    make_session(de_dir.path(), "cm");
    write_meshes(de_dir.path());
    const Session s = read_session(de_dir.path());
    EXPECT_DOUBLE_EQ(s.to_mm(), 10.0);
    EXPECT_TRUE(assert_near(load_base_mesh(s).V, grid_mesh().V, 1e-5));
    const MarkerFrame mk = load_markers(s, s.sequences[0].frames[1]);
    EXPECT_EQ(mk.count_seen(), 5);
    for (const char* f : {"m.ply", "m.obj", "m.glb"}) EXPECT_TRUE(assert_near(read_mesh(de_dir / f).V, m.V, 1e-5)) << f;
    EXPECT_TRUE(assert_near(*s.sequences[0].frames[1].rigid, *read_session(c_dir.path()).sequences[0].frames[1].rigid, 1e-12));
  }
  const auto got = text_files(de_dir.path());
  ASSERT_EQ(got.size(), expect.size());
  for (const auto& [name, bytes] : expect) EXPECT_TRUE(got.at(name) == bytes) << name << " differs in the comma locale";
}

// Very long names (a 64 KiB marker name, a 1 MiB comment line, a file name past the
// system's limit) are read, or refused with a message naming the file: never a crash.
TEST(TextFiles, VeryLongNames) {
  TempDir t;
  Layout l = small_layout();
  const std::string longname(65536, 'm');
  l.markers[5].name = longname;
  write_layout(t / "layout.json", l);
  const Layout r = read_layout(t / "layout.json");
  EXPECT_EQ(r.markers[5].name, longname);
  MarkerFrame f = MarkerFrame::unseen(6);
  f.P.row(5) << 1, 2, 3;
  f.seen[5] = 1;
  write_markers(t / "m.csv", r, f);
  EXPECT_TRUE(assert_near(read_markers(t / "m.csv", r).P.row(5), f.P.row(5), 1e-9));
  write_text(t / "c.obj", "# " + std::string(1 << 20, 'c') + "\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n");
  EXPECT_EQ(read_mesh(t / "c.obj").num_vertices(), 3);
  write_text(t / "p.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float " + std::string(1 << 16, 'x') +
                              "\nproperty float y\nproperty float z\nend_header\n0 0 0\n");
  EXPECT_TRUE(throws_error([&] { read_mesh(t / "p.ply"); }, {"p.ply"}));  // no x: named in the message
  const std::string too_long = std::string(300, 'n') + ".ply";
  EXPECT_TRUE(throws_error([&] { write_mesh(t / too_long, grid_mesh()); }, {"file name too long"}));
}

// ===== landmark files (fit-base's input)

TEST(Landmarks, CsvWithOrWithoutHeaderAndCommentsReads) {
  TempDir t;
  write_text(t / "a.csv", "\xEF\xBB\xBFname,x,y,z\r\nibug30,1.5,2,3\r\n# a comment\n\nchin , -4e1 ,0,0\n");
  const auto l = read_landmarks(t / "a.csv");
  ASSERT_EQ(l.size(), 2u);
  EXPECT_EQ(l[1].name, "chin");
  EXPECT_DOUBLE_EQ(l[1].p.x(), -40);
  write_text(t / "b.csv", "ibug30,1,2\n");
  EXPECT_THROW(read_landmarks(t / "b.csv"), Error);
  write_text(t / "c.csv", "ibug30,1,2,nan\n");
  EXPECT_THROW(read_landmarks(t / "c.csv"), Error);
  write_text(t / "d.csv", "ibug30,1,2,3\nibug30,1,2,3\n");
  EXPECT_THROW(read_landmarks(t / "d.csv"), Error);
}

// MeshMonk ships its demo landmarks as bare x,y,z rows: they read unnamed, are refused by
// the named reader with a way out, and a preset names them as the annotated copy does.
TEST(Landmarks, RowsWithoutNamesAreNamedByAPresetOrAList) {
  const auto dir = std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/meshmonk";
  const auto shipped = dir / "DemoFaceLandmarks-as-shipped.csv";
  std::vector<Landmark> rows = read_landmark_rows(shipped);
  ASSERT_EQ(rows.size(), 5u);
  for (const auto& r : rows) EXPECT_TRUE(r.name.empty());
  try {
    read_landmarks(shipped);
    ADD_FAILURE() << "unnamed rows read as named";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("meshmonk5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("DemoFaceLandmarks-as-shipped.csv"), std::string::npos) << e.what();
  }
  name_landmarks(rows, "meshmonk5");
  const auto named = read_landmarks(dir / "DemoFaceLandmarks.csv");
  for (size_t k = 0; k < rows.size(); ++k) {
    EXPECT_EQ(rows[k].name, named[k].name);
    EXPECT_EQ(rows[k].p, named[k].p);
  }
  std::vector<Landmark> listed = read_landmark_rows(shipped);
  name_landmarks(listed, "ibug36, ibug45,ibug30,ibug48,ibug54");
  EXPECT_EQ(listed[1].name, "ibug45");
  EXPECT_THROW(name_landmarks(listed, "ibug68"), Error);        // 68 names for 5 rows
  EXPECT_THROW(name_landmarks(listed, "meshmonk"), Error);      // no such preset
  EXPECT_THROW(name_landmarks(listed, "ibug1,ibug2"), Error);  // too few
  TempDir t;
  write_text(t / "mixed.csv", "1,2,3\nibug30,1,2,3\n");
  EXPECT_THROW(read_landmark_rows(t / "mixed.csv"), Error);
  write_text(t / "header.csv", "x,y,z\n1,2,3\n");
  EXPECT_EQ(read_landmark_rows(t / "header.csv").size(), 1u);
  for (const auto& p : landmark_presets()) EXPECT_FALSE(p.names.empty()) << p.id;
}

TEST(Landmarks, EveryIbugPointSaysWhereItIs) {
  EXPECT_NE(landmark_description("ibug30").find("tip"), std::string::npos);
  EXPECT_NE(landmark_description("ibug39").find("right eye: inner corner"), std::string::npos);
  EXPECT_NE(landmark_description("ibug54").find("left mouth corner"), std::string::npos);
  EXPECT_NE(landmark_description("ibug8").find("chin"), std::string::npos);
  for (int k = 0; k < 68; ++k) EXPECT_FALSE(landmark_description("ibug" + std::to_string(k)).empty()) << k;
  EXPECT_TRUE(landmark_description("ibug68").empty());
  EXPECT_TRUE(landmark_description("ibug3x").empty());
  EXPECT_TRUE(landmark_description("brow_inner_R").empty());
}
