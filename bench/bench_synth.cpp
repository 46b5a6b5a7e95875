// facerig synth: one frame of a default session (shape, scan simulation, files written).
// The README's 400-frame figure is 400 times this, measured whole with `time facerig synth`.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "core/face/face_model.h"
#include "core/synth/synth.h"

using namespace facerig;

static void BM_SynthFrames(benchmark::State& st) {
  const auto assets = find_asset_dir();
  const FaceModel model = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(assets / "layout.json");
  const MarkerFrame markers = read_markers(assets / "sample_markers.csv", layout);
  SynthOptions o;
  o.sequences = 1;
  o.frames = 10;
  const auto dir = std::filesystem::temp_directory_path() / "facerig_bench_synth";
  for (auto _ : st) {
    std::filesystem::remove_all(dir);
    synthesize_session(model, layout, markers, dir, o);
  }
  std::filesystem::remove_all(dir);
  st.SetItemsProcessed(st.iterations() * o.frames);
}
BENCHMARK(BM_SynthFrames)->Unit(benchmark::kMillisecond)->Iterations(3);
