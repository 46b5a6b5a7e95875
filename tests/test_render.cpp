// Screenshot tests of the off-screen renderer (OSMesa/llvmpipe) against golden PNGs.
// Regenerate on purpose with: make goldens   (FACERIG_UPDATE_GOLDENS=1)
#include <cstdlib>

#include "core/face/face_model.h"
#include "core/io/image.h"
#include "core/model/rig.h"
#include "core/register/session_register.h"
#include "core/synth/synth.h"
#include "test_util.h"
#include "ui/render/scene.h"

using namespace facerig;
using namespace facerig::test;

namespace {

constexpr int kSize = 256;
constexpr int kThreshold = 24;      // per-pixel largest channel difference (0-255)
constexpr double kAllowed = 0.005;  // fraction of pixels allowed to differ

std::filesystem::path golden_dir() { return FACERIG_TEST_GOLDEN_DIR; }
std::filesystem::path output_dir() { return FACERIG_TEST_OUTPUT_DIR; }

// Compares with the golden; on failure writes NAME.actual.png and NAME.diff.png beside
// the test output. With FACERIG_UPDATE_GOLDENS set, writes the golden instead.
::testing::AssertionResult matches_golden(const Image& img, const std::string& name) {
  const auto golden = golden_dir() / (name + ".png");
  if (std::getenv("FACERIG_UPDATE_GOLDENS")) {
    write_png(golden, img);
    return ::testing::AssertionSuccess() << "updated " << golden;
  }
  if (!std::filesystem::exists(golden)) return ::testing::AssertionFailure() << "no golden " << golden << " (make goldens)";
  const Image want = read_image(golden);
  const ImageDiff d = compare_images(img, want, kThreshold);
  if (d.same_size && d.differing_fraction <= kAllowed) return ::testing::AssertionSuccess();
  std::filesystem::create_directories(output_dir());
  write_png(output_dir() / (name + ".actual.png"), img);
  if (d.same_size) write_png(output_dir() / (name + ".diff.png"), diff_image(img, want, kThreshold));
  return ::testing::AssertionFailure() << name << ": " << d.differing_fraction * 100 << "% of pixels differ (allowed " << kAllowed * 100
                                       << "%), largest difference " << d.max_difference << "; wrote "
                                       << (output_dir() / (name + ".actual.png")) << " and .diff.png";
}

class Render : public ::testing::Test {
 protected:
  // One small synthetic session (fixed seed) for the posed, heatmap and scan pictures.
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    const FaceModel model = load_face_model(asset_dir() / "ict-face");
    const Layout layout = read_layout(asset_dir() / "layout.json");
    SynthOptions o;
    o.seed = 3;
    o.sequences = 1;
    o.frames = 8;
    o.labels = {"smile with open mouth"};
    synthesize_session(model, layout, read_markers(asset_dir() / "sample_markers.csv", layout), dir_->path(), o);
    session_ = new Session(read_session(dir_->path()));
  }
  // The scan picture shows the scan over its registered mesh: registered in a copy, so
  // the other pictures keep showing the truth whatever order the tests run in.
  static Session registered_copy(const std::filesystem::path& dir) {
    std::filesystem::copy(dir_->path(), dir, std::filesystem::copy_options::recursive);
    const Session s = read_session(dir);
    SessionRegisterOptions ro;
    ro.frames = std::to_string(kPosedFrame);
    register_session(s, ro);
    return s;
  }
  static void TearDownTestSuite() {
    delete session_;
    delete dir_;
  }
  static constexpr int kPosedFrame = 7;  // in the expression's hold
  static TempDir* dir_;
  static Session* session_;
};
TempDir* Render::dir_ = nullptr;
Session* Render::session_ = nullptr;

}  // namespace

TEST_F(Render, SampleFaceNeutral) {
  EXPECT_TRUE(matches_golden(ui::render_offscreen(ui::sample_face_scene(), kSize, kSize, "front"), "sample_neutral"));
}

TEST_F(Render, PosedFaceWithHandles) {
  ui::SceneOptions so;
  so.handles = true;
  const auto scene = ui::session_frame_scene(*session_, 0, kPosedFrame, so);
  EXPECT_TRUE(matches_golden(ui::render_offscreen(scene, kSize, kSize, "three-quarter"), "posed_handles"));
}

TEST_F(Render, ModelPosedWithHandles) {
  // A model trained on the session's truth, posed at its frame's control displacements.
  TrainOptions to;
  to.method = Method::Krr;
  to.data.use_truth = true;
  to.choose_hyper = false;
  const RigModel m = train_model(*session_, controls_from_groups(session_->layout, {"inner_brows", "cheeks", "lip_corners"}), to);
  ui::SceneOptions so;
  so.handles = true;
  // The last training frame (frames with a missed control marker are not in the model).
  ASSERT_GE(m.train_inputs.rows(), 5);
  const auto scene = ui::model_scene(m, m.train_inputs.row(m.train_inputs.rows() - 1).transpose(), so);
  EXPECT_TRUE(matches_golden(ui::render_offscreen(scene, kSize, kSize, "three-quarter"), "model_posed_handles"));
}

TEST_F(Render, DisplacementHeatmap) {
  ui::SceneOptions so;
  so.displacement = true;
  ui::RenderOptions ro;
  ro.heatmap = true;
  ro.heat_max_mm = 10;
  const auto scene = ui::session_frame_scene(*session_, 0, kPosedFrame, so);
  EXPECT_TRUE(matches_golden(ui::render_offscreen(scene, kSize, kSize, "front", ro), "heatmap_displacement"));
}

TEST_F(Render, ScanOverItsRegisteredMesh) {
  TempDir t;
  const Session reg = registered_copy(t / "s");
  ASSERT_TRUE(has_registered(reg, reg.sequences[0].name, kPosedFrame));
  ui::SceneOptions so;
  so.scan = true;
  ui::RenderOptions ro;
  ro.point_size_px = 1.0f;
  const auto scene = ui::session_frame_scene(reg, 0, kPosedFrame, so);
  EXPECT_TRUE(matches_golden(ui::render_offscreen(scene, kSize, kSize, "left", ro), "scan_over_registered"));
}

TEST_F(Render, TrustedHeatmapIsTheRegistrationsMask) {
  TempDir t;
  const Session reg = registered_copy(t / "s");
  ui::SceneOptions so;
  so.trusted = true;
  const auto scene = ui::session_frame_scene(reg, 0, kPosedFrame, so);
  ASSERT_TRUE(scene.scalar.has_value());
  const std::vector<uint8_t> mask = load_registered(reg, reg.sequences[0].name, kPosedFrame).trusted_scan;
  ASSERT_EQ(static_cast<size_t>(scene.scalar->size()), mask.size());
  int ones = 0;
  for (size_t v = 0; v < mask.size(); ++v) {
    EXPECT_EQ((*scene.scalar)[v], mask[v] ? 1.0 : 0.0);
    ones += mask[v];
  }
  EXPECT_GT(ones, 0);
  EXPECT_LT(ones, static_cast<int>(mask.size()));
  // A frame nobody registered has nothing to show.
  EXPECT_TRUE(throws_error([&] { ui::session_frame_scene(*session_, 0, kPosedFrame, so); }, {"needs a registered frame"}));
}

// The comparison must catch what goes wrong: another pose, another camera, broken shading.
TEST_F(Render, ComparisonCatchesPoseCameraAndShadingChanges) {
  if (std::getenv("FACERIG_UPDATE_GOLDENS")) GTEST_SKIP() << "updating goldens";
  const Image golden = read_image(golden_dir() / "sample_neutral.png");
  auto fails = [&](const Image& img) {
    const ImageDiff d = compare_images(img, golden, kThreshold);
    return !d.same_size || d.differing_fraction > kAllowed;
  };
  EXPECT_FALSE(fails(ui::render_offscreen(ui::sample_face_scene(), kSize, kSize, "front")));  // itself passes
  ui::Scene posed = ui::session_frame_scene(*session_, 0, kPosedFrame);
  EXPECT_TRUE(fails(ui::render_offscreen(posed, kSize, kSize, "front")));                    // another pose
  EXPECT_TRUE(fails(ui::render_offscreen(ui::sample_face_scene(), kSize, kSize, "right")));  // another camera
  ui::RenderOptions wire;
  wire.wireframe = true;
  EXPECT_TRUE(fails(ui::render_offscreen(ui::sample_face_scene(), kSize, kSize, "front", wire)));  // drawn otherwise
  // A broken fragment shader (lighting gone) read from another shader folder.
  TempDir t;
  for (const char* f : {"mesh.vert", "mesh.frag"}) std::filesystem::copy_file(std::filesystem::path(FACERIG_TEST_SHADER_DIR) / f, t / f);
  std::string frag = read_text(t / "mesh.frag");
  const std::string lit = "frag_color = vec4(base * (0.22 + 0.78 * diff) + vec3(spec), u_color.a);";
  ASSERT_NE(frag.find(lit), std::string::npos);
  frag.replace(frag.find(lit), lit.size(), "frag_color = vec4(base, u_color.a);");
  write_text(t / "mesh.frag", frag);
  setenv("FACERIG_SHADERS", t.path().c_str(), 1);
  const Image broken = ui::render_offscreen(ui::sample_face_scene(), kSize, kSize, "front");
  unsetenv("FACERIG_SHADERS");
  EXPECT_TRUE(fails(broken));
}
