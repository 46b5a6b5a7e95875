// File I/O throughput: a 50k-point scan (the size of one synthetic frame) and the sample face.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <random>

#include "core/face/face_model.h"
#include "core/io/mesh_io.h"

using namespace facerig;

static Mesh cloud(int n) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g(0, 50);
  Mesh m;
  m.V.resize(n, 3);
  for (int i = 0; i < n; ++i) m.V.row(i) << g(rng), g(rng), 600 + g(rng);
  return m;
}

static void BM_PlyWriteRead50k(benchmark::State& st) {
  const auto p = std::filesystem::temp_directory_path() / "facerig_bench_scan.ply";
  const Mesh m = cloud(50000);
  for (auto _ : st) {
    write_mesh(p, m);
    benchmark::DoNotOptimize(read_mesh(p));
  }
  std::filesystem::remove(p);
}
BENCHMARK(BM_PlyWriteRead50k)->Unit(benchmark::kMillisecond);

static void BM_LoadSampleFace(benchmark::State& st) {
  for (auto _ : st) benchmark::DoNotOptimize(load_face_model(std::filesystem::path(FACERIG_BENCH_ASSET_DIR) / "ict-face"));
}
BENCHMARK(BM_LoadSampleFace)->Unit(benchmark::kMillisecond);
