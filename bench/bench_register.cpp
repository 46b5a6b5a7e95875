// One frame of registration on one core, as `facerig register` runs it (FrameRegistrar):
// robust marker alignment, the rigid refinement on the scan, the consistency checks and
// the template fit of the 9409-vertex base onto a ~37k-point (spacing 1.0 mm, arg 100) and
// a ~50k-point scan (0.85 mm, arg 85).
#include <benchmark/benchmark.h>

#include <filesystem>

#include "core/face/face_model.h"
#include "core/geom/kdtree.h"
#include "core/register/session_register.h"
#include "core/synth/synth.h"

using namespace facerig;

static void BM_RegisterFrame(benchmark::State& st) {
  const auto dir = std::filesystem::temp_directory_path() / "facerig_bench_register";
  std::filesystem::remove_all(dir);
  const auto assets = find_asset_dir();
  const FaceModel face = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(assets / "layout.json");
  SynthOptions so;
  so.scanner.spacing_mm = st.range(0) / 100.0;  // 1.0 mm: ~37k points; 0.85 mm: ~50k
  so.sequences = 1;
  so.frames = 8;
  so.labels = {"smile with open mouth"};
  synthesize_session(face, layout, read_markers(assets / "sample_markers.csv", layout), dir, so);
  const Session s = read_session(dir);
  const Mesh base = load_base_mesh(s);
  const MarkerFrame bm = load_base_markers(s);
  const Frame& f = s.sequences[0].frames[7];
  const MatX3 scan = load_scan(s, f).V;
  const MarkerFrame mk = load_markers(s, f);
  const FrameRegistrar registrar(base, bm);
  Mesh scan_mesh;
  scan_mesh.V = scan;
  for (auto _ : st) {
    FrameAlignInput in;
    in.marker_fit = align_markers(s.layout, bm, mk);
    const FrameResult r = registrar.run(scan_mesh, mk, in);
    if (r.report.status != "done") st.SkipWithError(r.report.error.c_str());
    benchmark::DoNotOptimize(r.V.data());
  }
  st.counters["scan_points"] = static_cast<double>(scan.rows());
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_RegisterFrame)->Arg(100)->Arg(85)->Unit(benchmark::kMillisecond)->Iterations(5);
