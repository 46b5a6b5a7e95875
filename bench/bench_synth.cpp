// facerig synth: one frame of a default session (shape, scan simulation, files written).
// The README's 400-frame figure is 400 times this, measured whole with `time facerig synth`.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "core/capture/detect_markers.h"
#include "core/face/face_model.h"
#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "core/io/png.h"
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

// Reading one camera image of a synthetic capture (8 cameras, 1280x1024, the default
// images): facerig's PNG decoder (read_image) and OpenCV's (libpng), on the same files.
// Decoding is most of `facerig markers`' time a frame.
static std::vector<std::string> camera_pngs() {
  static const std::vector<std::string> files = [] {
    const auto assets = find_asset_dir();
    const auto dir = std::filesystem::temp_directory_path() / "facerig_bench_images";
    std::filesystem::remove_all(dir);
    SynthOptions o;
    o.sequences = 1;
    o.frames = 1;
    o.images = true;
    o.calibration_views = 0;
    const Layout layout = read_layout(assets / "layout.json");
    synthesize_session(load_face_model(assets / "ict-face"), layout, read_markers(assets / "sample_markers.csv", layout), dir, o);
    std::vector<std::string> bytes;
    for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
      if (e.path().extension() == ".png") bytes.push_back(read_file_bytes(e.path()));
    std::filesystem::remove_all(dir);
    return bytes;
  }();
  return files;
}

static void BM_ReadCameraPng(benchmark::State& st) {
  const auto files = camera_pngs();
  size_t k = 0;
  for (auto _ : st) {
    Image img;
    if (st.range(0) == 0)
      decode_png(files[k++ % files.size()], "camera.png", img);
    else
      img = decode_image_opencv(files[k++ % files.size()], "camera.png");
    benchmark::DoNotOptimize(img.rgba.data());
  }
}
// Arg 0: facerig's decoder; 1: OpenCV's.
BENCHMARK(BM_ReadCameraPng)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// Finding the dots in one such image (detect_spots), decoded beforehand.
static void BM_DetectSpotsCameraImage(benchmark::State& st) {
  const auto files = camera_pngs();
  std::vector<Image> images(files.size());
  for (size_t k = 0; k < files.size(); ++k) decode_png(files[k], "camera.png", images[k]);
  const Camera cam = ring_rig(1, Vec3(0, 0, -600), Vec3(0, 0, -1), 600, 0, images[0].width, images[0].height, 260).cameras[0];
  size_t k = 0, spots = 0;
  for (auto _ : st) spots += detect_spots(images[k++ % images.size()], cam, DetectOptions{}).size();
  st.counters["spots"] = benchmark::Counter(double(spots) / double(k));
}
BENCHMARK(BM_DetectSpotsCameraImage)->Unit(benchmark::kMillisecond);
