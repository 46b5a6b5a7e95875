// `facerig fit-base` on new people: the shipped template (30 identity modes) fitted to
// neutral scans of people drawn from every identity mode the kit has. With FACERIG_ICT
// set to the ICT-FaceKit folder (make assets reads the same one) the people use all 100
// modes, 70 of which the template does not hold; without it, the shipped 30.
// Counters: vertex error where the scan covers and over the face area, landmark RMS, and
// seconds a fit (one core), mean over the people.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>

#include "core/face/face_model.h"
#include "core/geom/kdtree.h"
#include "core/register/fit_base.h"
#include "core/synth/synth.h"

using namespace facerig;

static void BM_FitBaseNewPeople(benchmark::State& st) {
  const auto assets = find_asset_dir();
  const FaceModel tmpl = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(assets / "layout.json");
  const MarkerFrame markers = read_markers(assets / "sample_markers.csv", layout);
  FaceModel people = tmpl;
  const char* ict = std::getenv("FACERIG_ICT");
  const auto dir = std::filesystem::temp_directory_path() / "facerig_bench_fit_base";
  if (ict) {
    std::filesystem::remove_all(dir);
    SampleAssetOptions ao;
    ao.identity_modes = 100;
    build_sample_assets(ict, dir, ao);
    people = load_face_model(dir / "ict-face");
  }
  const int n = static_cast<int>(st.range(0));
  double covered = 0, all = 0, lm = 0, secs = 0;
  for (auto _ : st) {
    covered = all = lm = secs = 0;
    for (int k = 0; k < n; ++k) {
      NeutralScanOptions o;
      o.placement.R = Eigen::AngleAxisd(0.7 * k, Vec3(0.2, 1, -0.4).normalized()).toRotationMatrix();
      o.placement.T = Vec3(100.0 * k, -250, 900);
      const NeutralScan c = synthesize_neutral_scan(people, 9000 + k, o);  // seeds no test uses
      const FitBaseResult r = fit_base(c.scan, c.landmarks, tmpl, layout, markers);
      const Eigen::VectorXd err = (r.base.V - c.truth).rowwise().norm();
      const KdTree tree(c.scan.V);
      double cv = 0;
      int m = 0;
      for (Eigen::Index i = 0; i < err.size(); ++i) {
        double d2;
        tree.nearest(c.truth.row(i), &d2);
        if (d2 < 4) {
          cv += err[i];
          ++m;
        }
      }
      covered += cv / std::max(1, m) / n;
      all += err.mean() / n;
      lm += r.landmark_rms_mm / n;
      secs += r.seconds / n;
    }
  }
  st.counters["identity_modes"] = static_cast<double>(people.identities.size());
  st.counters["covered_mm"] = covered;
  st.counters["all_mm"] = all;
  st.counters["landmark_rms_mm"] = lm;
  st.counters["seconds_a_fit"] = secs;
  if (ict) std::filesystem::remove_all(dir);
}
BENCHMARK(BM_FitBaseNewPeople)->Arg(8)->Unit(benchmark::kSecond)->Iterations(1);
