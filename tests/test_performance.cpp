// Real performances: Live Link Face takes read as their app writes them (two real takes in
// tests/data/livelink), mapped onto the kit's shapes, and driving a synthetic capture.
#include "core/io/livelink.h"
#include "core/io/session.h"
#include "core/synth/synth.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

namespace {

std::filesystem::path take(const char* name) { return std::filesystem::path(FACERIG_TEST_SOURCE_DIR) / "tests/data/livelink" / name; }

}  // namespace

TEST(LiveLink, RealTakesReadByColumnNameWithTheirTimecodes) {
  const LiveLinkTake a = read_livelink_take(take("MySlate_3_Jason_Millers_iPhone.csv"));
  EXPECT_EQ(a.shapes.size(), 52u);  // the head and eye rotations are not shapes
  EXPECT_EQ(a.weights.rows(), 328);
  EXPECT_EQ(a.lost, 0);
  EXPECT_EQ(a.seconds.front(), 0.0);
  EXPECT_NEAR(a.seconds.back(), 327.0 / 60, 0.05);  // 60 Hz rows on a 60 fps timecode
  for (size_t r = 1; r < a.seconds.size(); ++r) ASSERT_GT(a.seconds[r], a.seconds[r - 1]);
  EXPECT_GE(a.weights.minCoeff(), 0.0);
  EXPECT_LE(a.weights.maxCoeff(), 1.0);
  const auto jaw = std::find(a.shapes.begin(), a.shapes.end(), "JawOpen") - a.shapes.begin();
  ASSERT_LT(jaw, static_cast<long>(a.shapes.size()));
  EXPECT_GT(a.weights.col(jaw).maxCoeff(), 0.1);  // the performer opens the mouth
  // Tracking-lost rows (`<timecode>,0`) are skipped and counted, never the end of the take.
  const LiveLinkTake b = read_livelink_take(take("S88-001-first450.csv"));
  EXPECT_EQ(b.lost, 68);
  EXPECT_EQ(b.weights.rows(), 450 - 68);
  EXPECT_NEAR(b.seconds.back(), 12.7315, 1e-3);  // ~30 Hz rows, every second frame of the timecode; lost rows take none
}

// A take on a studio's timecode (synced to cameras at 24, 25 or 30 fps) keeps its time: the
// rate is told by the frame numbers it shows once it spans two seconds; 60 (the app's own)
// otherwise, and for the real takes.
TEST(LiveLink, ATakeOnAStudioTimecodeKeepsItsTime) {
  TempDir t;
  const std::string good = read_text(take("MySlate_3_Jason_Millers_iPhone.csv"));
  const size_t head_end = good.find('\n') + 1, row_end = good.find('\n', head_end) + 1;
  const std::string values = good.substr(good.find(',', head_end), row_end - good.find(',', head_end));  // ",count,shapes...\n"
  auto write_take = [&](const char* name, int fps, int rows, int step) {
    std::string text = good.substr(0, head_end);
    for (int k = 0; k < rows; ++k) {
      const int f = k * step;
      char tc[48];
      std::snprintf(tc, sizeof tc, "10:20:%02d:%02d.000", 30 + f / fps, f % fps);
      text += tc + values;
    }
    write_text(t / name, text);
    return read_livelink_take(t / name);
  };
  for (int fps : {24, 25, 30}) {
    const LiveLinkTake a = write_take("studio.csv", fps, 3 * fps, 1);  // every frame for three seconds
    EXPECT_EQ(a.timecode_fps, fps);
    EXPECT_NEAR(a.seconds.back(), (3.0 * fps - 1) / fps, 1e-9) << fps;
    for (size_t r = 1; r < a.seconds.size(); ++r) ASSERT_NEAR(a.seconds[r] - a.seconds[r - 1], 1.0 / fps, 1e-9) << fps << " " << r;
  }
  const LiveLinkTake app = write_take("app.csv", 60, 150, 2);  // the app's 60 fps timecode, every second frame
  EXPECT_EQ(app.timecode_fps, 60);
  EXPECT_NEAR(app.seconds.back(), 149 * 2 / 60.0, 1e-9);
  EXPECT_EQ(write_take("short.csv", 30, 40, 1).timecode_fps, 60);  // 1.3 s: too short to tell, the app's rate
  EXPECT_EQ(read_livelink_take(take("MySlate_3_Jason_Millers_iPhone.csv")).timecode_fps, 60);
  EXPECT_EQ(read_livelink_take(take("S88-001-first450.csv")).timecode_fps, 60);
}

TEST(LiveLink, WhatIsNotATakeIsRefusedWithTheFileAndTheRow) {
  TempDir t;
  write_text(t / "layout.csv", "name,x,y,z\nnose,1,2,3\n");
  EXPECT_TRUE(throws_error([&] { read_livelink_take(t / "layout.csv"); }, {"layout.csv", "not a Live Link Face take"}));
  const std::string good = read_text(take("S88-001-first450.csv"));
  const size_t row3 = good.find('\n', good.find('\n', good.find('\n') + 1) + 1);  // after row 3
  std::string bad = good;
  const size_t comma = bad.find(',', bad.find(',', row3 + 1) + 1);
  bad.insert(comma + 1, "x");
  write_text(t / "bad.csv", bad);
  EXPECT_TRUE(throws_error([&] { read_livelink_take(t / "bad.csv"); }, {"bad.csv", "row 4", "not a number"}));
  write_text(t / "short.csv", good.substr(0, row3 + 40) + "\n");
  EXPECT_TRUE(throws_error([&] { read_livelink_take(t / "short.csv"); }, {"short.csv", "row 4", "fields"}));
  write_text(t / "time.csv", good.substr(0, row3 + 1) + "16:48:xx," + good.substr(good.find(',', row3 + 1) + 1));
  EXPECT_TRUE(throws_error([&] { read_livelink_take(t / "time.csv"); }, {"time.csv", "row 4", "timecode"}));
  // A BOM and a comma-decimal locale change nothing.
  write_text(t / "bom.csv", "\xEF\xBB\xBF" + good);
  const CommaLocale comma_locale;
  const LiveLinkTake b = read_livelink_take(t / "bom.csv");
  EXPECT_EQ(b.weights.rows(), 450 - 68);
  EXPECT_TRUE(assert_near(b.weights, read_livelink_take(take("S88-001-first450.csv")).weights, 0));
}

TEST(LiveLink, ArkitNamesMapOntoTheKitsShapes) {
  EXPECT_EQ(kit_shapes_of("EyeBlinkLeft"), std::vector<std::string>{"eyeBlink_L"});
  EXPECT_EQ(kit_shapes_of("MouthSmileRight"), std::vector<std::string>{"mouthSmile_R"});
  EXPECT_EQ(kit_shapes_of("JawOpen"), std::vector<std::string>{"jawOpen"});
  EXPECT_EQ(kit_shapes_of("JawLeft"), std::vector<std::string>{"jawLeft"});  // a direction, not a side
  EXPECT_EQ(kit_shapes_of("MouthRight"), std::vector<std::string>{"mouthRight"});
  EXPECT_EQ(kit_shapes_of("BrowInnerUp"), (std::vector<std::string>{"browInnerUp_L", "browInnerUp_R"}));
  EXPECT_EQ(kit_shapes_of("CheekPuff"), (std::vector<std::string>{"cheekPuff_L", "cheekPuff_R"}));
  EXPECT_TRUE(kit_shapes_of("TongueOut").empty());
  // Every shape of a real take lands on a shape the kit has.
  const FaceModel& kit = sample_assets().model;
  for (const auto& s : read_livelink_take(take("MySlate_3_Jason_Millers_iPhone.csv")).shapes)
    for (const auto& k : kit_shapes_of(s)) EXPECT_GE(kit.expression_index(k), 0) << s << " -> " << k;
}

TEST(LiveLink, ATakeDrivesASynthesizedSequenceTheSameWayEveryTime) {
  TempDir t;
  const auto& a = sample_assets();
  SynthOptions o;
  o.seed = 5;
  o.sequences = 1;
  o.frames = 6;
  o.performances = {{take("MySlate_3_Jason_Millers_iPhone.csv"), 1.0, 4.0}};
  synthesize_session(a.model, a.layout, a.markers, t / "one", o);
  synthesize_session(a.model, a.layout, a.markers, t / "two", o);
  const Session s = read_session(t / "one");
  ASSERT_EQ(s.sequences.size(), 1u);
  EXPECT_EQ(s.sequences[0].name.rfind("take_MySlate_3", 0), 0u) << s.sequences[0].name;
  ASSERT_EQ(s.sequences[0].frames.size(), 6u);
  const Mesh base = load_base_mesh(s);
  double moved = 0;
  int labelled = 0;
  for (const Frame& f : s.sequences[0].frames) {
    moved = std::max(moved, (load_truth(s, f).V - base.V).rowwise().norm().maxCoeff());
    labelled += f.label != "neutral";
  }
  EXPECT_GT(moved, 2.0);  // the performance moves the face
  EXPECT_GT(labelled, 0);
  EXPECT_EQ(read_text(t / "one/session.json"), read_text(t / "two/session.json"));
  const Frame& f = s.sequences[0].frames[3];
  EXPECT_EQ(read_text(t / "one" / f.truth), read_text(t / "two" / f.truth));  // same options, same bytes
  o.performances[0].start_s = 30;                                             // past the take's end
  EXPECT_TRUE(throws_error([&] { synthesize_session(a.model, a.layout, a.markers, t / "three", o); }, {"MySlate_3", "no tracked row"}));
}
