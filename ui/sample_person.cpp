#include "ui/sample_person.h"

#include <unistd.h>

#include <cstdlib>

#include "core/face/face_model.h"
#include "core/io/session.h"
#include "core/synth/synth.h"

namespace facerig::ui {
namespace fs = std::filesystem;

fs::path cache_dir() {
  if (const char* x = std::getenv("XDG_CACHE_HOME"); x && *x) return fs::path(x) / "facerig";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".cache" / "facerig";
  return fs::temp_directory_path() / "facerig";
}

fs::path config_dir() {
  if (const char* x = std::getenv("XDG_CONFIG_HOME"); x && *x) return fs::path(x) / "facerig";
  if (const char* h = std::getenv("HOME"); h && *h) return fs::path(h) / ".config" / "facerig";
  return fs::temp_directory_path() / "facerig-config";
}

RigModel build_sample_model(const fs::path& assets, const fs::path& path, const std::function<void(double, const std::string&)>& progress) {
  auto say = [&](double f, const std::string& s) {
    if (progress) progress(f, s);
  };
  const FaceModel face = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(assets / "layout.json");
  const MarkerFrame markers = read_markers(assets / "sample_markers.csv", layout);
  const fs::path tmp = fs::temp_directory_path() / ("facerig_sample_" + std::to_string(::getpid()));
  fs::remove_all(tmp);
  SynthOptions so;
  so.identity_scale = 0;  // the sample person is the bundled face itself
  so.sequences = 4;
  so.frames = 40;
  so.marker_miss_rate = 0;
  // The model learns from the truth meshes and the markers: the scans are never read, so a
  // coarse scanner without holes (a quarter of the first start's time) will do.
  so.scanner.spacing_mm = 6;
  so.scanner.holes_per_frame = 0;
  synthesize_session(face, layout, markers, tmp, so, [&](int d, int t) { say(0.8 * d / t, "recording the sample person"); });
  const Session s = read_session(tmp);
  TrainOptions to;
  to.method = Method::SvrFast;
  to.data.use_truth = true;
  to.choose_hyper = false;
  to.hyper.C = 30;
  to.hyper.epsilon = 0.05;
  say(0.85, "training the model");
  RigModel m = train_model(s, controls_from_groups(layout, {"inner_brows", "cheeks", "lip_corners"}), to);
  fs::create_directories(path.parent_path());
  save_model(path, m);
  fs::remove_all(tmp);
  say(1.0, "done");
  return m;
}

fs::path sample_model_path() { return cache_dir() / "sample-v4.facerig"; }

fs::path autosave_path() { return cache_dir() / "autosave.json"; }

}  // namespace facerig::ui
