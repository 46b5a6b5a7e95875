// The editor in a real window under X (Xvfb in CI, started by scripts/run-tests.sh).
#include <cstdlib>

#include "core/io/image.h"
#include "test_util.h"

using namespace facerig;
using namespace facerig::test;

TEST(Gui, EditorOpensOnTheSampleFace) {
  if (!std::getenv("DISPLAY")) GTEST_FAIL() << "no DISPLAY: run through scripts/run-tests.sh, which starts Xvfb";
  TempDir t;
  const auto png = t / "editor.png";
  const std::string cmd = facerig_exe().string() + " edit --size 640x480 --frames 3 --screenshot " + png.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const Image img = read_png(png);
  ASSERT_EQ(img.width, 640);
  ASSERT_EQ(img.height, 480);
  // The face fills the middle of the view: skin-coloured (red > blue) pixels there, the
  // dark background at the bottom corners.
  auto px = [&](int x, int y) { return &img.rgba[(size_t(y) * img.width + x) * 4]; };
  int skin = 0;
  for (int y = 150; y < 330; y += 4)
    for (int x = 250; x < 390; x += 4) skin += px(x, y)[0] > px(x, y)[2] + 20 && px(x, y)[0] > 90;
  EXPECT_GT(skin, 0.8 * (45 * 35));
  const unsigned char* corner = px(635, 475);
  EXPECT_LT(corner[0], 70);
  EXPECT_LT(corner[2], 70);
}
