// The shipped sample face and default layout.
#include "core/face/face_model.h"
#include "core/io/session.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

class SampleFace : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { model_ = new FaceModel(load_face_model(asset_dir() / "ict-face")); }
  static void TearDownTestSuite() { delete model_; }
  static FaceModel* model_;
};
FaceModel* SampleFace::model_ = nullptr;

TEST_F(SampleFace, HoldsTheKitInMillimetres) {
  const FaceModel& m = *model_;
  EXPECT_EQ(m.head.num_vertices(), 11248);
  EXPECT_EQ(m.head.num_faces(), 22288);
  EXPECT_EQ(m.expressions.size(), 53u);
  EXPECT_GE(m.identities.size(), 20u);
  EXPECT_EQ(m.face_vertices, 9409);
  const Bounds b = bounds(m.head.V);
  EXPECT_GT(b.size().x(), 200.0);  // a head is ~25 cm wide in mm, not 25
  EXPECT_LT(b.size().x(), 300.0);
  // jawOpen moves the chin down by centimetres, not fractions of a millimetre.
  const MorphTarget& jaw = m.expression("jawOpen");
  EXPECT_GT(jaw.delta.rowwise().norm().maxCoeff(), 10.0);
  EXPECT_TRUE(std::filesystem::exists(asset_dir() / "ict-face/LICENSE"));
  EXPECT_NE(read_text(asset_dir() / "ict-face/LICENSE").find("MIT"), std::string::npos);
}

TEST_F(SampleFace, DefaultLayoutFollowsTheOrgans) {
  const Layout l = read_layout(asset_dir() / "layout.json");
  EXPECT_EQ(l.with_role(MarkerRole::Candidate).size(), 29u);
  EXPECT_EQ(l.groups.size(), 9u);
  EXPECT_EQ(l.with_role(MarkerRole::Reference).size(), 3u);
  EXPECT_EQ(l.with_role(MarkerRole::Dense).size(), 171u);
  for (const auto& g : l.groups) EXPECT_FALSE(g.action_units.empty()) << g.name;
  const MarkerFrame mk = read_markers(asset_dir() / "sample_markers.csv", l);
  ASSERT_EQ(mk.count_seen(), static_cast<int>(l.markers.size()));
  auto p = [&](const char* n) -> Vec3 { return mk.P.row(l.index_of(n)); };
  // Left/right pairs mirror across x = 0 (+x is the subject's left) within a few mm.
  for (const char* side : {"brow_inner", "brow_outer", "lid_upper", "cheek", "nose_wing", "lip_corner", "jaw"}) {
    const Vec3 r = p((std::string(side) + "_R").c_str()), lft = p((std::string(side) + "_L").c_str());
    EXPECT_LT(r.x(), 0) << side;
    EXPECT_NEAR(r.x(), -lft.x(), 4.0) << side;
    EXPECT_NEAR(r.y(), lft.y(), 4.0) << side;
  }
  // Organs in their vertical order.
  EXPECT_GT(p("brow_inner_R").y(), p("lid_upper_R").y());
  EXPECT_GT(p("lid_upper_R").y(), p("lid_lower_R").y());
  EXPECT_GT(p("lid_lower_R").y(), p("ref_cheekbone_R").y());
  EXPECT_GT(p("ref_nose_tip").z(), p("lip_upper_C").z());
  EXPECT_GT(p("lip_upper_C").y(), p("lip_lower_C").y());
  EXPECT_GT(p("lip_lower_C").y(), p("chin").y());
  // Dense markers are spread: no two closer than 5 mm.
  const auto dense = l.with_role(MarkerRole::Dense);
  double closest = 1e9;
  for (size_t a = 0; a < dense.size(); ++a)
    for (size_t b = a + 1; b < dense.size(); ++b) closest = std::min(closest, (mk.P.row(dense[a]) - mk.P.row(dense[b])).norm());
  EXPECT_GT(closest, 5.0);
}

TEST_F(SampleFace, AssetsRebuildToTheSameBytes) {
  // make-sample is deterministic: rebuilding the layout from the shipped face gives the
  // shipped layout and positions back exactly.
  TempDir t;
  const DefaultLayout dl = make_default_layout(*model_);
  write_layout(t / "layout.json", dl.layout);
  write_markers(t / "sample_markers.csv", dl.layout, dl.markers);
  EXPECT_EQ(read_text(t / "layout.json"), read_text(asset_dir() / "layout.json"));
  EXPECT_EQ(read_text(t / "sample_markers.csv"), read_text(asset_dir() / "sample_markers.csv"));
}
