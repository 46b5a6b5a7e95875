// Off-screen rendering (OSMesa llvmpipe): an 800x800 picture of the sample face, context
// creation and PNG readback included, as `facerig render` does it.
#include <benchmark/benchmark.h>

#include "ui/render/scene.h"

using namespace facerig;

static void BM_Render800SampleFace(benchmark::State& st) {
  const ui::Scene scene = ui::sample_face_scene();
  for (auto _ : st) benchmark::DoNotOptimize(ui::render_offscreen(scene, 800, 800, "front"));
}
BENCHMARK(BM_Render800SampleFace)->Unit(benchmark::kMillisecond)->Iterations(5);
