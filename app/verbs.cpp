// The verb table: each verb parses its options and calls core/ (or ui/ for the editor).
#include <unistd.h>

#include <optional>

#include <Eigen/Geometry>
#include <cstdio>

#include "app/cli.h"
#include "core/capture/calibrate.h"
#include "core/capture/markers_from_images.h"
#include "core/error.h"
#include "core/strings.h"
#include "core/face/face_model.h"
#include "core/report/info.h"
#include "core/eval/evaluate.h"
#include "core/model/arkit.h"
#include "core/io/livelink.h"
#include <chrono>
#include "core/model/posing.h"
#include "core/model/rig.h"
#include "core/model/rig_export.h"
#include "core/register/fit_base.h"
#include "core/pipeline/build_rig.h"
#include "core/register/session_register.h"
#include "core/search/search.h"
#include "core/synth/expressions.h"
#include "core/synth/synth.h"
#include "core/io/image.h"
#include "core/io/mesh_io.h"
#include "ui/editor.h"
#include "ui/render/scene.h"

namespace facerig::cli {

namespace {

int run_info(const Args& a) {
  a.allow_only({});
  if (a.positional().empty()) throw Error("", "FILE", "name at least one file (see 'facerig info --help')");
  for (const auto& p : a.positional()) std::printf("%s", describe_file(p).c_str());
  return 0;
}

int run_make_sample(const Args& a) {
  a.allow_only({"ict", "out", "identity-modes"});
  if (!a.has("ict")) throw Error("", "--ict", "required: the ICT-FaceKit folder (face_expressions.glb, ...)");
  SampleAssetOptions o;
  o.identity_modes = static_cast<int>(a.get_int("identity-modes", o.identity_modes));
  build_sample_assets(a.get("ict"), a.get("out", "assets"), o, [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); });
  return 0;
}

// TAKE.csv[:START:END] (seconds into the take).
SynthOptions::Performance parse_performance(const std::string& spec) {
  SynthOptions::Performance p;
  const size_t c2 = spec.rfind(':'), c1 = c2 == std::string::npos || c2 == 0 ? std::string::npos : spec.rfind(':', c2 - 1);
  double a = 0, b = -1;
  if (c1 != std::string::npos && parse_double(spec.substr(c1 + 1, c2 - c1 - 1), a) && parse_double(spec.substr(c2 + 1), b)) {
    if (a < 0 || b <= a) throw Error("", "--performance", "'" + spec + "': START and END are seconds into the take, START < END");
    p.take = spec.substr(0, c1);
    p.start_s = a;
    p.end_s = b;
  } else {
    p.take = spec;
  }
  return p;
}

// synth's camera-image options (--images and what goes with it).
void synth_image_options(const Args& a, SynthOptions& o) {
  o.images = a.has("images");
  o.image_cameras = static_cast<int>(a.get_int("cameras", o.image_cameras));
  o.calibration_views = static_cast<int>(a.get_int("calibration-views", o.calibration_views));
  if (o.calibration_views < 0) throw Error("", "--calibration-views", "must be 0 or more");
  o.image.noise = a.get_double("image-noise", o.image.noise);
  o.image.blur_px = a.get_double("image-blur", o.image.blur_px);
  o.image.dot_brightness_min = a.get_double("dim-dots", o.image.dot_brightness_min);
  if (!(o.image.dot_brightness_min > 0 && o.image.dot_brightness_min <= 1)) throw Error("", "--dim-dots", "must be in (0, 1]");
  o.image.dot_seed = o.seed;
  o.image.bayer = a.has("bayer");
  if (a.has("image-size")) {
    const std::string sz = a.get("image-size");
    const auto x = sz.find('x');
    if (x == std::string::npos || !parse_int(sz.substr(0, x), o.image_width) || !parse_int(sz.substr(x + 1), o.image_height))
      throw Error("", "--image-size", "'" + sz + "' is not WIDTHxHEIGHT (e.g. 1280x1024)");
  }
}

int run_synth(const Args& a) {
  a.allow_only({"out",
                "seed",
                "sequences",
                "frames",
                "fps",
                "identity-scale",
                "head-rotation",
                "head-translation",
                "head-jerk",
                "marker-noise",
                "miss-rate",
                "spacing",
                "noise",
                "holes",
                "outliers",
                "distance",
                "max-angle",
                "grid-mesh",
                "no-truth",
                "labels",
                "layout",
                "layout-markers",
                "hole-size",
                "intensity",
                "camera-position",
                "camera-direction",
                "camera-up",
                "projection",
                "images",
                "cameras",
                "image-size",
                "calibration-views",
                "image-noise",
                "image-blur",
                "dim-dots",
                "bayer",
                "performance"});
  if (!a.has("out")) throw Error("", "--out", "required: the session folder to write");
  SynthOptions o;
  o.seed = static_cast<uint64_t>(a.get_int("seed", static_cast<long>(o.seed)));
  o.sequences = static_cast<int>(a.get_int("sequences", o.sequences));
  o.frames = static_cast<int>(a.get_int("frames", o.frames));
  o.fps = a.get_double("fps", o.fps);
  o.identity_scale = a.get_double("identity-scale", o.identity_scale);
  o.head_rotation_deg = a.get_double("head-rotation", o.head_rotation_deg);
  o.head_translation_mm = a.get_double("head-translation", o.head_translation_mm);
  o.head_jerk_mm = a.get_double("head-jerk", o.head_jerk_mm);
  o.marker_noise_mm = a.get_double("marker-noise", o.marker_noise_mm);
  o.marker_miss_rate = a.get_double("miss-rate", o.marker_miss_rate);
  o.scanner.spacing_mm = a.get_double("spacing", o.scanner.spacing_mm);
  o.scanner.noise_mm = a.get_double("noise", o.scanner.noise_mm);
  o.scanner.holes_per_frame = a.get_double("holes", o.scanner.holes_per_frame);
  o.scanner.outlier_fraction = a.get_double("outliers", o.scanner.outlier_fraction);
  o.scanner.hole_radius_max_mm = a.get_double("hole-size", o.scanner.hole_radius_max_mm);
  if (o.scanner.hole_radius_max_mm < o.scanner.hole_radius_min_mm) o.scanner.hole_radius_min_mm = o.scanner.hole_radius_max_mm;
  o.scanner.distance_mm = a.get_double("distance", o.scanner.distance_mm);
  o.scanner.max_angle_deg = a.get_double("max-angle", o.scanner.max_angle_deg);
  o.scanner.grid_mesh = a.has("grid-mesh");
  o.intensity = a.get_double("intensity", o.intensity);
  o.camera_position = a.get_vec3("camera-position", o.camera_position);
  o.camera_direction = a.get_vec3("camera-direction", o.camera_direction);
  o.camera_up = a.get_vec3("camera-up", o.camera_up);
  const std::string proj = a.get("projection", "perspective");
  if (proj != "perspective" && proj != "orthographic")
    throw Error("", "--projection", "'" + proj + "' is not a projection (perspective or orthographic)");
  o.scanner.orthographic = proj == "orthographic";
  o.truth = !a.has("no-truth");
  synth_image_options(a, o);
  if (a.has("labels")) o.labels = split_list(a.get("labels"));
  for (const auto& l : o.labels) expression_preset(l);  // unknown labels fail before any work
  for (const std::string& spec : a.get_all("performance")) o.performances.push_back(parse_performance(spec));
  if (!a.has("sequences")) o.sequences = std::max(o.sequences, static_cast<int>(o.performances.size()));

  const auto assets = find_asset_dir();
  const FaceModel model = load_face_model(assets / "ict-face");
  const Layout layout = read_layout(a.get("layout", (assets / "layout.json").string()));
  const MarkerFrame markers = read_markers(a.get("layout-markers", (assets / "sample_markers.csv").string()), layout);
  const SynthReport r =
      synthesize_session(model, layout, markers, a.get("out"), o, [](int done, int total) { progress("synth frames", done, total); });
  std::fprintf(stderr, "wrote %s: %d frames, %.0f points a frame on average, %d missed candidate markers\n", a.get("out").c_str(), r.frames,
               double(r.points) / std::max(1, r.frames), r.missed_markers);
  return 0;
}

// ===== a new person's base mesh

int run_fit_base(const Args& a) {
  a.allow_only({"landmarks", "landmark-names", "out", "units", "template", "layout", "layout-markers", "subject"});
  if (a.positional().empty()) throw Error("", "SCAN", "name the neutral scan (see 'facerig fit-base --help')");
  if (!a.has("landmarks")) throw Error("", "--landmarks", "required: a CSV name,x,y,z of at least 5 landmarks (docs/landmarks.md)");
  if (!a.has("out")) throw Error("", "--out", "required: the session folder to write");
  const auto assets = find_asset_dir();
  const FaceModel model = load_face_model(a.get("template", (assets / "ict-face").string()));
  const Layout layout = read_layout(a.get("layout", (assets / "layout.json").string()));
  const MarkerFrame lm = read_markers(a.get("layout-markers", (assets / "sample_markers.csv").string()), layout);
  FitBaseOptions o;
  o.units = a.get("units");
  const std::string scan_path = a.positional()[0];
  const Mesh scan = read_mesh(scan_path);
  std::vector<Landmark> landmarks;
  if (a.has("landmark-names")) {
    landmarks = read_landmark_rows(a.get("landmarks"));
    name_landmarks(landmarks, a.get("landmark-names"));
  } else {
    landmarks = read_landmarks(a.get("landmarks"));
  }
  const FitBaseResult r = fit_base(
      scan, landmarks, model, layout, lm, o,
      [](const std::string& stage, double f) { progress(stage, static_cast<size_t>(f * 100), 100); }, scan_path);
  write_base_session(a.get("out"), r, layout, a.get("subject"));
  for (const auto& n : r.notes) std::fprintf(stderr, "%s\n", n.c_str());
  std::printf("fitted %s in %.1f s: scale %.3f, %zu identity modes\n", scan_path.c_str(), r.seconds, r.scale, r.identity.size());
  std::printf("scan to face where they overlap: median %.3f mm, p95 %.3f mm (%d points); face covered %.0f %%\n", r.scan_median_mm,
              r.scan_p95_mm, r.overlap_points, 100 * r.coverage);
  std::printf("landmarks: RMS %.2f mm;", r.landmark_rms_mm);
  for (const auto& [n, e] : r.landmark_error_mm) std::printf(" %s %.2f", n.c_str(), e);
  if (!r.contour_landmark_mm.empty()) std::printf("\njaw line (a contour), to the face's surface:");
  for (const auto& [n, e] : r.contour_landmark_mm) std::printf(" %s %.2f", n.c_str(), e);
  std::printf(
      "\ntriangles turned over against the template: %d (%d vertices moved to turn folds back)\nwrote %s (base.ply, base_markers.csv, "
      "layout.json, fit.json, session.json)\n",
      r.flipped, r.untangled, a.get("out").c_str());
  return 0;
}

// ===== register

SessionRegisterOptions register_options(const Args& a) {
  SessionRegisterOptions o;
  o.jobs = static_cast<int>(a.get_int("jobs", 0));
  if (a.has("sequences")) o.sequences = split_list(a.get("sequences"));
  o.frames = a.get("frames");
  if (a.has("stiffness")) {
    o.fit.stiffness = a.get_doubles("stiffness");
    if (o.fit.stiffness.empty()) throw Error("", "--stiffness", "give one weight a level, coarse to fine, e.g. 40,15,8,6,4");
    for (double v : o.fit.stiffness)
      if (!(v > 0)) throw Error("", "--stiffness", "every weight must be positive");
  }
  if (a.has("shard")) {
    int k = 0, n = 0;
    char tail = 0;
    if (std::sscanf(a.get("shard").c_str(), "%d/%d%c", &k, &n, &tail) != 2 || n < 1 || k < 1 || k > n)
      throw Error("", "--shard", "'" + a.get("shard") + "' is not K/N with 1 <= K <= N (e.g. 3/16)");
    o.shard = k - 1;
    o.shards = n;
  }
  const std::string mode = a.get("align", "robust");
  if (mode == "references")
    o.align.mode = AlignMode::References;
  else if (mode != "robust")
    throw Error("", "--align", "'" + mode + "' is not an alignment mode (robust or references)");
  return o;
}

int run_register(const Args& a) {
  a.allow_only({"jobs", "sequences", "frames", "align", "stiffness", "shard"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder (see 'facerig register --help')");
  const Session s = read_session(a.positional()[0]);
  const SessionRegisterOptions o = register_options(a);
  const SessionRegisterReport r = register_session(s, o, [](int d, int t) { progress("register frames", d, t); });
  const std::string report =
      o.shards > 1 ? "report-" + std::to_string(o.shard + 1) + "-of-" + std::to_string(o.shards) + ".csv" : "report.csv";
  std::fprintf(stderr, "%s", describe_register_report(r).c_str());
  if (r.redone > 0) std::fprintf(stderr, "%d frame(s) finished earlier with other options were registered again with these\n", r.redone);
  std::fprintf(stderr, "registered %d frame(s), kept %d finished earlier, %d refused; report: %s\n", r.done, r.kept, r.failed,
               (s.dir / "registered" / report).string().c_str());
  if (!r.trusted_markers.empty()) std::fprintf(stderr, "alignment trusted %zu rigid markers\n", r.trusted_markers.size());
  return r.failed > 0 && r.done + r.kept == 0 ? 1 : 0;
}

int run_register_eval(const Args& a) {
  a.allow_only({"sequences", "frames", "out"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder");
  const Session s = read_session(a.positional()[0]);
  const RegistrationEval ev = evaluate_registration(s, register_options(a));
  if (ev.frames.empty()) throw Error(s.dir.string(), "", "no registered frame with truth to compare (run facerig register first)");
  std::printf("frames compared: %zu\n", ev.frames.size());
  std::printf("alignment error (mean over base vertices): robust mean %.3f mm, worst %.3f mm\n", ev.align_mean_mm, ev.align_worst_mm);
  std::printf("                        paper's 3 reference markers: mean %.3f mm, worst %.3f mm\n", ev.refs_mean_mm, ev.refs_worst_mm);
  std::printf("vertex error, covered by the scan (true head frame): mean %.3f mm, p95 %.3f mm\n", ev.covered_mean_mm, ev.covered_p95_mm);
  std::printf("vertex error, all base vertices: mean %.3f mm (unseen only: %.3f mm)\n", ev.all_mean_mm, ev.unseen_mean_mm);
  std::printf("flipped triangles: %d against the base, %d against the truth (the truth itself folds %d against the base)\n",
              ev.flipped_vs_base, ev.flipped_triangles, ev.truth_flipped_vs_base);
  if (a.has("out")) {
    std::string csv = "sequence,frame,label,align_mm,align_refs_mm,covered_mean_mm,covered_p95_mm,all_mean_mm,unseen_mean_mm,flipped\n";
    for (const auto& f : ev.frames) {
      char buf[256];
      std::snprintf(buf, sizeof buf, ",%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%d\n", f.align_error_mm, f.align_error_refs_mm, f.covered_mean_mm,
                    f.covered_p95_mm, f.all_mean_mm, f.unseen_mean_mm, f.flipped_triangles);
      csv += f.sequence + "," + std::to_string(f.frame) + ",\"" + f.label + "\"" + buf;
    }
    write_file_atomically(a.get("out"), csv);
  }
  return 0;
}

// ===== markers from camera images

int run_markers(const Args& a) {
  a.allow_only({"sequences", "jobs", "use", "overlay", "keep-rig-frame"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder (see 'facerig markers --help')");
  Session s = read_session(a.positional()[0]);
  MarkersFromImagesOptions o;
  if (a.has("sequences")) o.sequences = split_list(a.get("sequences"));
  o.threads = static_cast<int>(a.get_int("jobs", 0));
  o.use = a.has("use");
  o.overlay_every = static_cast<int>(a.get_int("overlay", 0));
  if (o.overlay_every < 0) throw Error("", "--overlay", "must be a number of frames (every n-th frame drawn)");
  o.keep_rig_frame = a.has("keep-rig-frame");
  const MarkersFromImagesResult res = markers_from_images(s, o, [](int d, int t) { progress("markers frames", d, t); });
  const auto& reps = res.frames;
  const RigPlacement& pl = res.placement;
  if (pl.moved) {
    std::fprintf(stderr,
                 "the rig's frame is not the scans': its markers lay %.1f mm (median) from the scans of %d frame(s); placed it "
                 "by the motion that puts them on the scans (turned %.1f deg, moved %.1f mm; now %.2f mm median, %.0f %% within "
                 "1.5 mm) and wrote %s\n",
                 pl.median_before_mm, pl.frames, Eigen::AngleAxisd(pl.session_from_rig.R).angle() * 180 / M_PI,
                 pl.session_from_rig.T.norm(), pl.median_after_mm, 100 * pl.inlier_fraction, pl.rig_file.c_str());
    if (pl.runner_up_fraction > 0.9 * pl.inlier_fraction)
      std::fprintf(stderr, "warning: another placement fits almost as well (%.0f %% within 1.5 mm): check the overlays (--overlay)\n",
                   100 * pl.runner_up_fraction);
  } else if (pl.frames > 0) {
    std::fprintf(stderr, "the rig is in the scans' frame: %d of %d points within 1.5 mm of the scans of %d frame(s), %.2f mm median\n",
                 pl.points_on_scans, pl.points, pl.frames, pl.median_before_mm);
  } else if (!o.keep_rig_frame) {
    std::fprintf(stderr, "warning: no scans to check the rig's frame against; the rig is taken to be in the session's frame\n");
  }
  long found = 0, missing = 0, ambiguous = 0, lost = 0;
  double reproj = 0;
  for (const auto& r : reps) {
    found += r.found;
    missing += r.missing;
    ambiguous += r.ambiguous;
    lost += !r.flags.empty() && r.flags.front() == "lost";
    reproj += r.mean_reprojection_px;
  }
  std::fprintf(stderr, "%zu frame(s): %ld markers found, %ld missing (%ld left missing as unsure), mean reprojection %.3f px%s\n",
               reps.size(), found, missing, ambiguous, reps.empty() ? 0.0 : reproj / reps.size(),
               lost ? (", " + std::to_string(lost) + " frame(s) lost").c_str() : "");
  if (!reps.empty())
    std::fprintf(stderr, "%zu frames in %.1f s (%.2f s a frame, %d sequence(s) at once); checking the rig %.1f s\n", reps.size(),
                 res.frames_seconds, res.frames_seconds * std::max(1, res.threads) / reps.size(), std::max(1, res.threads),
                 res.placement_seconds);
  std::fprintf(stderr, "wrote %s/markers-from-images/SEQ/FRAME.csv (FRAME: the scan's file name) and report.csv%s\n", s.dir.string().c_str(),
               o.use ? "; the session's frames now point to them" : "");
  return 0;
}

int run_calibrate(const Args& a) {
  a.allow_only({"board", "square", "out"});
  if (a.positional().empty()) throw Error("", "IMAGES_DIR", "name the folder of board images (one subfolder per camera)");
  if (!a.has("out")) throw Error("", "--out", "required: the rig file to write (e.g. rig.yml)");
  Checkerboard b;
  if (a.has("board")) {
    const std::string s = a.get("board");
    const auto x = s.find('x');
    if (x == std::string::npos || !parse_int(s.substr(0, x), b.cols) || !parse_int(s.substr(x + 1), b.rows))
      throw Error("", "--board", "'" + s + "' is not COLSxROWS of inner corners (e.g. 9x6)");
  }
  b.square_mm = a.get_double("square", b.square_mm);
  const CalibrationResult r = calibrate_rig(a.positional()[0], b, [](const std::string& l) { std::fprintf(stderr, "%s\n", l.c_str()); });
  write_rig(a.get("out"), r.rig);
  std::printf("camera  views  reprojection (px): rig, camera alone\n");
  for (const auto& c : r.cameras)
    std::printf("%-7s %2d/%-3d %.3f  %.3f%s\n", c.name.c_str(), c.views, c.images, c.reprojection_px, c.single_camera_px,
                c.dropped ? ("  (" + std::to_string(c.dropped) + " misdetected view(s) left out)").c_str() : "");
  std::printf("rig as a whole (every view through the adjusted rig): %.3f px%s\n", r.rig_reprojection_px,
              r.converged ? "" : " (the adjustment stopped at its iteration cap)");
  std::printf("wrote %s (in %s's frame)\n", a.get("out").c_str(), r.rig.cameras.front().name.c_str());
  return 0;
}

// ===== model: select, train, evaluate, pose

void write_text_file(const std::filesystem::path& p, const std::string& s) { write_file_atomically(p, s); }

// The search options the CLI shares between select, train and evaluate.
SearchOptions search_options(const Args& a) {
  SearchOptions so;
  so.tolerance = a.get_double("tolerance", 5) / 100;
  if (!(so.tolerance >= 0)) throw Error("", "--tolerance", "must be a percentage >= 0");
  so.max_points = static_cast<int>(a.get_int("max-points", so.max_points));
  if (so.max_points < 0) throw Error("", "--max-points", "must be 0 (no limit) or a number of points");
  so.jobs = static_cast<int>(a.get_int("jobs", 0));
  so.use_truth = a.has("use-truth");
  return so;
}

// checkpoint: where a finished search is kept until the model is saved ("" = nowhere), so
// that a killed train resumes after the search.
std::vector<int> parse_controls(const Args& a, const Session& s, bool allow_auto, const std::filesystem::path& checkpoint = {}) {
  const std::string c = a.get("controls", "auto");
  if (c == "auto") {
    if (!allow_auto) throw Error("", "--controls", "name the groups (auto is for train)");
    SearchOptions so = search_options(a);
    const auto excluded = a.has("exclude") ? split_list(a.get("exclude")) : std::vector<std::string>{};
    for (const auto& q : s.sequences)
      if (std::find(excluded.begin(), excluded.end(), q.name) == excluded.end()) so.sequences.push_back(q.name);
    std::string fingerprint;
    if (!checkpoint.empty()) {
      std::string opts = "v1";
      for (const char* k : {"exclude", "use-truth", "tolerance", "max-points"})
        opts += std::string(" ") + k + "=" + (a.has(k) ? a.get(k, "on") : "-");
      fingerprint = search_fingerprint(s, opts);
      const auto kept = load_search_checkpoint(checkpoint, fingerprint);
      if (!kept.empty()) {
        std::fprintf(stderr, "resuming: the control-point search of an earlier run of this training chose %zu groups (%s)\n", kept.size(),
                     checkpoint.string().c_str());
        return controls_from_groups(s.layout, kept);
      }
    }
    std::fprintf(stderr, "choosing control points by the 511-combination search...\n");
    const SearchResult r = search_controls(s, so, [](int d, int t) { progress("search combinations", d, t); });
    const auto names = group_names(s.layout, r.recommended.groups);
    if (!checkpoint.empty()) save_search_checkpoint(checkpoint, fingerprint, names);
    std::string joined;
    for (const auto& n : names) joined += (joined.empty() ? "" : ",") + n;
    std::fprintf(stderr,
                 "search chose %d points: %s (E(H) %.3f mm: the fewest points within %.0f %% of the best with at most %d, %.3f mm with %d "
                 "points overall)\n",
                 r.recommended.points, joined.c_str(), r.recommended.error_mm, 100 * so.tolerance, so.max_points, r.best.error_mm,
                 r.best.points);
    return controls_from_groups(s.layout, names);
  }
  return controls_from_groups(s.layout, split_list(c));
}

TrainOptions train_options(const Args& a) {
  TrainOptions o;
  o.method = method_from_string(a.get("method", "svr-fast"));
  o.data.use_truth = a.has("use-truth");
  if (a.has("exclude")) o.data.exclude = split_list(a.get("exclude"));
  o.threads = static_cast<int>(a.get_int("jobs", 0));
  o.denoise_controls = !a.has("raw-controls");
  o.reach = !a.has("without-reach");
  for (const char* k : {"C", "epsilon", "gamma", "lambda", "rank"})
    if (a.has(k)) o.choose_hyper = false;
  o.hyper.C = a.get_double("C", o.hyper.C);
  o.hyper.epsilon = a.get_double("epsilon", o.hyper.epsilon);
  o.hyper.gamma = a.get_double("gamma", o.hyper.gamma);
  o.hyper.lambda = a.get_double("lambda", o.hyper.lambda);
  o.hyper.pca_rank = static_cast<int>(a.get_int("rank", o.hyper.pca_rank));
  return o;
}

int run_train(const Args& a) {
  a.allow_only({"controls", "method", "exclude", "use-truth", "out", "jobs", "C", "epsilon", "gamma", "lambda", "rank", "tolerance",
                "max-points", "raw-controls", "without-reach"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder");
  if (!a.has("out")) throw Error("", "--out", "required: the model file to write (e.g. person.facerig)");
  const Session s = read_session(a.positional()[0]);
  if (a.has("exclude")) require_sequences(s, split_list(a.get("exclude")), "--exclude");  // before the search, not after it
  const std::filesystem::path checkpoint = a.get("out") + ".search.json";
  const TrainOptions to = train_options(a);
  require_training_frames(s, to.data);  // before the search, not after it
  const auto controls = parse_controls(a, s, true, checkpoint);
  const RigModel m = train_model(s, controls, to, [](const std::string& l) { std::fprintf(stderr, "%s\n", l.c_str()); });
  save_model(a.get("out"), m);
  std::error_code ec;
  std::filesystem::remove(checkpoint, ec);  // the model holds it all now
  std::printf("%s", describe_model(a.get("out")).c_str());
  std::printf("trained in %.1f s\n", m.summary.seconds);
  return 0;
}

// ===== build: capture to rig in one command

int run_build(const Args& a) {
  a.allow_only({"out", "jobs", "shard", "sequences", "align", "controls", "method", "use-truth", "tolerance", "max-points", "keep-rig-frame"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder (see 'facerig build --help')");
  BuildOptions o;
  o.reg = register_options(a);
  if (!a.has("out") && o.reg.shards <= 1) throw Error("", "--out", "required: the model file to write (e.g. person.facerig)");
  o.out = a.get("out");
  o.markers.threads = o.reg.jobs;
  o.markers.keep_rig_frame = a.has("keep-rig-frame");
  o.search = search_options(a);
  o.train = train_options(a);
  if (a.get("controls", "auto") != "auto") o.controls = split_list(a.get("controls"));
  // One line for the whole build: its share done, the stage, the stage's own count.
  const bool tty = ::isatty(2);
  std::string last_stage;
  int last_tenth = -1;
  const BuildReport r = build_rig(a.positional()[0], o, [&](const std::string& stage, double f, const std::string& detail) {
    const int tenth = static_cast<int>(f * 10);
    if (tty)
      std::fprintf(stderr, "\r\033[Kbuild %3.0f %%  %s  %s", 100 * f, stage.c_str(), detail.c_str());
    else if (stage != last_stage || tenth != last_tenth)
      std::fprintf(stderr, "build %3.0f %%  %s  %s\n", 100 * f, stage.c_str(), detail.c_str());
    last_stage = stage;
    last_tenth = tenth;
  });
  if (tty) std::fprintf(stderr, "\n");
  std::printf("%s", describe_build(r).c_str());
  return 0;
}

int run_select(const Args& a) {
  a.allow_only({"train", "test", "out", "method", "jobs", "use-truth", "tolerance", "max-points", "blocks"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder");
  const Session s = read_session(a.positional()[0]);
  SearchOptions o = search_options(a);
  if (a.has("train")) o.train = split_list(a.get("train"));
  if (a.has("test")) o.test = split_list(a.get("test"));
  o.method = method_from_string(a.get("method", "krr"));
  o.blocks = static_cast<int>(a.get_int("blocks", o.blocks));
  if (o.blocks < 2) throw Error("", "--blocks", "must be 2 or more");
  const SearchResult r = search_controls(s, o, [](int d, int t) { progress("search combinations", d, t); });
  const std::filesystem::path out = a.get("out", (s.dir / "search").string());
  std::filesystem::create_directories(out);
  write_text_file(out / "combinations.csv", search_csv(s.layout, r));
  write_text_file(out / "best_by_points.svg", search_chart_svg(r));
  std::printf("train frames %d, test frames %d\n%-7s %-9s %s\n", r.train_frames, r.test_frames, "points", "E(H) mm", "groups");
  for (const auto& c : r.best_per_points) {
    std::string g;
    for (const auto& n : group_names(s.layout, c.groups)) g += (g.empty() ? "" : ",") + n;
    std::printf("%-7d %-9.3f %s%s\n", c.points, c.error_mm, g.c_str(), c.groups == r.recommended.groups ? "   <- recommended" : "");
  }
  std::printf("wrote %s and %s\n", (out / "combinations.csv").c_str(), (out / "best_by_points.svg").c_str());
  return 0;
}

// With --only: the prior's completion beside its two bounds, per label.
void print_completion_table(const EvalReport& rep, const std::string& spec) {
  const bool truth = std::isfinite(rep.overall.model.truth_mean_mm);
  std::printf("\ngiven only %s (%s, mm): the others completed by the prior, at rest, and every control given\n", spec.c_str(),
              truth ? "mean vertex error to the truth" : "median scan error E(t)");
  std::printf("%-24s %10s %10s %12s %s\n", "label", "completed", "at rest", "every given", "share of the gap closed");
  auto row = [&](const EvalSummary& e) {
    const double c = truth ? e.model.truth_mean_mm : e.model.scan_median_mm;
    const double r = truth ? e.at_rest.truth_mean_mm : e.at_rest.scan_median_mm;
    const double g = truth ? e.all_given.truth_mean_mm : e.all_given.scan_median_mm;
    char gap[48] = "-";
    if (r - g > 1e-3) std::snprintf(gap, sizeof gap, "%.0f%%", 100 * (r - c) / (r - g));
    std::printf("%-24s %10.3f %10.3f %12.3f %s%s\n", e.label.empty() ? "(all)" : e.label.c_str(), c, r, g, gap,
                c > r + 1e-4 ? "   <- worse than at rest" : "");
  };
  for (const auto& e : rep.per_label) row(e);
  row(rep.overall);
}

// An evaluation's files in out: frames, labels, regions, the chart, and with --only the controls.
void write_evaluation(const std::filesystem::path& out, const EvalReport& rep) {
  std::filesystem::create_directories(out);
  write_text_file(out / "frames.csv", eval_csv(rep));
  write_text_file(out / "labels.csv", eval_labels_csv(rep));
  write_text_file(out / "regions.csv", eval_regions_csv(rep));
  write_text_file(out / "labels.svg", eval_chart_svg(rep));
  if (rep.only) write_text_file(out / "controls.csv", eval_controls_csv(rep));
}

// evaluate MODEL SESSION: the trained model on the named sequences (out: where the tables go).
EvalReport evaluate_trained_model(const Args& a, EvalOptions& eo, std::filesystem::path& out) {
  RigModel m = load_model(a.positional()[0]);
  if (a.has("without-skin-correction")) {  // the model alone: what the correction costs or gains
    m.skin_basis.resize(0, 0);
    m.skin_follows_handles = false;
  }
  if (a.has("without-reach")) {  // the motion everywhere: what the reach costs or gains
    m.reach.resize(0);
    m.prepare_posing();
  }
  const Session s = read_session(a.positional()[1]);
  if (!a.has("sequences")) throw Error("", "--sequences", "name the sequences to reconstruct");
  if (a.has("only")) {
    eo.only = parse_given_controls(m, a.get("only"));
    m.complete(ControlConstraints{});  // a model without a prior says so before any work
  }
  eo.own_take_prior = a.has("own-take-prior");
  const auto seqs = split_list(a.get("sequences"));
  const auto overlap = training_overlap(m, s, seqs);
  if (!overlap.empty() && !eo.allow_training_data) {
    std::string names;
    for (const auto& q : overlap) names += (names.empty() ? "" : ", ") + q;
    throw Error(
        a.positional()[0], "--sequences",
        "the model was trained on " + names +
            ": a figure there says how well it remembers, not how it holds on a new take (--allow-training-data to measure it anyway)");
  }
  out = a.get("out", (s.dir / "evaluation").string());
  return evaluate_model(m, s, seqs, eo);
}

int run_evaluate(const Args& a) {
  a.allow_only({"method",
                "controls",
                "out",
                "sequences",
                "use-truth",
                "exclude",
                "jobs",
                "C",
                "epsilon",
                "gamma",
                "lambda",
                "rank",
                "tolerance",
                "max-points",
                "allow-training-data",
                "without-skin-correction",
                "without-reach",
                "raw-controls",
                "only",
                "own-take-prior"});
  if (a.positional().empty()) throw Error("", "SESSION", "name the session folder (or MODEL SESSION)");
  if (a.has("own-take-prior") && !a.has("only"))
    throw Error("", "--own-take-prior",
                "completes what --only leaves out: facerig evaluate MODEL SESSION --sequences S --only SPEC --own-take-prior");
  EvalOptions eo;
  eo.train = train_options(a);
  eo.allow_training_data = a.has("allow-training-data");
  EvalReport rep;
  std::filesystem::path out;
  auto log = [](const std::string& l) { std::fprintf(stderr, "%s\n", l.c_str()); };
  if (a.positional().size() >= 2) {
    rep = evaluate_trained_model(a, eo, out);
  } else {
    if (a.has("only")) throw Error("", "--only", "needs a trained model: facerig evaluate MODEL SESSION --sequences S --only SPEC");
    const Session s = read_session(a.positional()[0]);
    if (a.has("exclude")) require_sequences(s, split_list(a.get("exclude")), "--exclude");
    eo.search = search_options(a);
    if (a.get("controls", "auto") == "auto") {
      eo.choose_controls = true;
      log("cross validation: each fold chooses its control points and hyperparameters on its training sequences only");
    } else {
      eo.controls = controls_from_groups(s.layout, split_list(a.get("controls")));
    }
    rep = evaluate_cross_validation(s, eo, log);
    out = a.get("out", (s.dir / "evaluation").string());
  }
  write_evaluation(out, rep);
  std::printf("%-24s %6s  %-28s %-28s %s\n", "label", "frames", "model scan/truth(mean) mm", "biharmonic scan/truth mm",
              "no motion scan/truth mm");
  auto row = [](const EvalSummary& e) {
    std::printf("%-24s %6d  %7.3f / %-18.3f %7.3f / %-18.3f %7.3f / %.3f\n", e.label.empty() ? "(all)" : e.label.c_str(), e.frames,
                e.model.scan_median_mm, e.model.truth_mean_mm, e.biharmonic.scan_median_mm, e.biharmonic.truth_mean_mm,
                e.no_motion.scan_median_mm, e.no_motion.truth_mean_mm);
  };
  for (const auto& e : rep.per_label) row(e);
  row(rep.overall);
  if (rep.only) print_completion_table(rep, a.get("only"));
  if (std::isfinite(rep.overall.model.truth_mean_mm)) {
    std::printf("\n%-24s %8s  %-10s %-10s %-10s %s\n", "region (truth, mean mm)", "vertices", "model", "biharmonic", "no motion",
                "registration");
    for (const auto& g : rep.per_region)
      std::printf("%-24s %8d  %-10.3f %-10.3f %-10.3f %-12.3f%s\n", g.name.c_str(), g.vertices, g.model_mm, g.biharmonic_mm,
                  g.no_motion_mm, g.registration_mm, g.model_mm > g.no_motion_mm ? "   <- worse than no motion" : "");
    std::printf("p95 vertex error (mean over frames): model %.3f mm\n", rep.overall.model.truth_p95_mm);
    if (rep.registered_frames)
      std::printf("the frames' own registration (a reference: posing never reads it), %d frame(s): %.3f mm\n", rep.registered_frames,
                  rep.registration_mm);
  }
  if (!rep.unposable.empty()) {
    std::fprintf(stderr, "warning: %zu frame(s) could not be posed from their markers (as facerig pose would refuse them):\n",
                 rep.unposable.size());
    for (const auto& u : rep.unposable) std::fprintf(stderr, "  %s\n", u.c_str());
  }
  if (!rep.flagged.empty()) {
    std::fprintf(stderr, "warning: %zu frame(s) posed with a flag (counted in the figures above; as facerig pose warns):\n",
                 rep.flagged.size());
    for (const auto& u : rep.flagged) std::fprintf(stderr, "  %s\n", u.c_str());
  }
  std::printf("wrote %s/{frames.csv,labels.csv,regions.csv,labels.svg%s}\n", out.c_str(), rep.only ? ",controls.csv" : "");
  return 0;
}

int run_pose(const Args& a) {
  a.allow_only({"markers", "out", "session", "sequence", "out-dir", "pose", "name", "only"});
  if (a.positional().empty()) throw Error("", "MODEL", "name the model file");
  const RigModel m = load_model(a.positional()[0]);
  const std::string model_name = std::filesystem::path(a.positional()[0]).filename().string();
  std::vector<GivenAxes> only;
  if (a.has("only")) {
    if (a.has("pose")) throw Error("", "--only", "a pose document says what is given by its pins: use --only with --markers or --session");
    only = parse_given_controls(m, a.get("only"));
    try {
      m.complete(ControlConstraints{});  // a model without a prior refuses before anything is written
    } catch (const Error& e) { throw Error(a.positional()[0], "--only", e.reason()); }
  }
  // From markers: every control, or only the given ones with the others completed.
  auto from_markers = [&](const MarkerFrame& mk) { return only.empty() ? m.pose_markers(mk) : m.pose_markers_given(mk, only); };
  if (a.has("pose")) {  // handle positions, as the editor saves them: exact, as the editor poses
    if (!a.has("out")) throw Error("", "--out", "required with --pose");
    const PoseDocument doc = load_pose_document(a.get("pose"), m);
    Eigen::VectorXd d = doc.current;
    const std::vector<int>* exact = &doc.pins;  // free handles ride the skin, as in the editor
    std::string what = "the current pose of " + std::filesystem::path(a.get("pose")).filename().string();
    if (a.has("name")) {
      const auto it = std::find_if(doc.poses.begin(), doc.poses.end(), [&](const NamedPose& p) { return p.name == a.get("name"); });
      if (it == doc.poses.end()) throw Error(a.get("pose"), "--name", "no pose named '" + a.get("name") + "'");
      d = it->d;
      exact = nullptr;  // a named pose is every handle where it was saved
      what = "pose '" + it->name + "' of " + std::filesystem::path(a.get("pose")).filename().string();
    } else {
      try {
        d = complete_pins(m, d, doc.pins);  // free handles follow the pinned ones, as in the editor
      } catch (const Error& e) { throw Error(a.get("pose"), "pins", e.reason()); }
    }
    export_pose(a.get("out"), m, m.pose(d, 0, exact), model_name, what);
    std::fprintf(stderr, "wrote %s\n", a.get("out").c_str());
    return 0;
  }
  if (a.has("markers")) {
    if (!a.has("out")) throw Error("", "--out", "required with --markers");
    const MarkerFrame mk = read_markers(a.get("markers"), m.layout);
    MarkerPose p;
    try {
      p = from_markers(mk);
    } catch (const Error& e) { throw Error(a.get("markers"), e.field(), e.reason()); }
    if (!p.warning.empty()) std::fprintf(stderr, "warning: %s: %s\n", a.get("markers").c_str(), p.warning.c_str());
    export_pose(a.get("out"), m, p.V, model_name, "from the markers of " + std::filesystem::path(a.get("markers")).filename().string());
    std::fprintf(stderr, "wrote %s\n", a.get("out").c_str());
    return 0;
  }
  if (!a.has("session") || !a.has("sequence") || !a.has("out-dir"))
    throw Error("", "--session", "use --markers FRAME.csv --out MESH, or --session S --sequence SEQ --out-dir DIR");
  const Session s = read_session(a.get("session"));
  const int si = s.sequence_index(a.get("sequence"));
  if (si < 0) throw Error(s.path("session.json").string(), "--sequence", "no sequence named '" + a.get("sequence") + "'");
  const std::filesystem::path dir = a.get("out-dir");
  std::filesystem::create_directories(dir);
  const auto& frames = s.sequences[si].frames;
  // A frame that cannot be posed is reported and the others are written.
  std::vector<std::string> failed, flagged;
  for (size_t k = 0; k < frames.size(); ++k) {
    char name[32];
    std::snprintf(name, sizeof name, "%04zu.ply", k);
    const std::string what = a.get("sequence") + " frame " + std::to_string(k);
    try {
      const MarkerPose p = from_markers(load_markers(s, frames[k]));
      if (!p.warning.empty()) flagged.push_back(what + ": " + p.warning);
      export_pose(dir / name, m, p.V, model_name, "from the markers of " + what);
    } catch (const Error& e) { failed.push_back(what + " (" + s.path(frames[k].markers).string() + "): " + e.reason()); }
    progress("pose frames", k + 1, frames.size());
  }
  for (const auto& f : flagged) std::fprintf(stderr, "warning: %s\n", f.c_str());
  for (const auto& f : failed) std::fprintf(stderr, "error: %s\n", f.c_str());
  std::fprintf(stderr, "posed %zu of %zu frame(s) into %s (%zu flagged, %zu not posed)\n", frames.size() - failed.size(), frames.size(),
               dir.string().c_str(), flagged.size(), failed.size());
  return failed.empty() ? 0 : 1;
}

// ===== drive: a performance's ARKit curves through the person's rig

// The take's tracked rows to use: between --start and --end (seconds), every --every-th.
std::vector<int> take_rows(const Args& a, const LiveLinkTake& take, const std::string& file) {
  const double t0 = a.get_double("start", 0), t1 = a.get_double("end", take.seconds.empty() ? 0 : take.seconds.back());
  const long every = a.get_int("every", 1);
  if (every < 1) throw Error("", "--every", "must be 1 or more (every row, every second row, ...)");
  if (!(t0 >= 0) || !(t1 >= t0)) throw Error("", "--start", "give 0 <= start <= end, in seconds of the take");
  std::vector<int> rows;
  for (int r = 0; r < static_cast<int>(take.seconds.size()); ++r)
    if (take.seconds[r] >= t0 - 1e-9 && take.seconds[r] <= t1 + 1e-9 && (rows.empty() || r - rows.front() >= every * static_cast<long>(rows.size())))
      rows.push_back(r);
  if (rows.size() < 2) throw Error(file, "", "fewer than two tracked rows between " + std::to_string(t0) + " s and " + std::to_string(t1) + " s");
  return rows;
}

int run_drive(const Args& a) {
  a.allow_only({"out", "out-dir", "every", "start", "end", "rate"});
  if (a.positional().size() < 2) throw Error("", "MODEL TAKE", "name the model and the Live Link Face take (see 'facerig drive --help')");
  if (!a.has("out") && !a.has("out-dir")) throw Error("", "--out", "required: the animation to write (ANIM.glb), or --out-dir DIR");
  const auto t_start = std::chrono::steady_clock::now();
  const RigModel m = load_model(a.positional()[0]);
  const std::string file = a.positional()[1];
  const LiveLinkTake take = read_livelink_take(file);
  const std::vector<int> rows = take_rows(a, take, file);
  ArkitControls ac;
  Eigen::MatrixXd D;
  try {  // what the mapping refuses is the model's or the take's: name that file
    ac = arkit_controls(m, find_asset_dir(), take.shapes);
  } catch (const Error& e) { throw Error(a.positional()[0], e.field(), e.reason()); }
  try {
    D = take_controls(ac, take);
  } catch (const Error& e) { throw Error(file, e.field(), e.reason()); }
  if (!ac.silent.empty()) std::fprintf(stderr, "no control of this model moves with %s: the face does not show them\n", join(ac.silent, ", ").c_str());
  if (!ac.unknown.empty()) std::fprintf(stderr, "the face kit has no shape for %s: left out\n", join(ac.unknown, ", ").c_str());
  std::vector<Keyframe> keys;
  for (int r : rows) keys.push_back({take.seconds[r] - take.seconds[rows.front()], D.row(r).transpose()});
  if (a.has("out-dir")) {
    const std::filesystem::path dir = a.get("out-dir");
    std::filesystem::create_directories(dir);
    Mesh out;
    out.F = m.base.F;
    char name[32];
    for (size_t k = 0; k < rows.size(); ++k) {
      out.V = m.pose(keys[k].d);
      std::snprintf(name, sizeof name, "%05d.ply", rows[k]);  // the row's index among the take's tracked rows
      write_mesh(dir / name, out);
      progress("drive meshes", k + 1, rows.size());
    }
  }
  if (a.has("out")) export_timeline_gltf(a.get("out"), m, keys, static_cast<int>(a.get_int("rate", 10)));
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  const std::string rate =
      take.timecode_fps == 60 ? "" : ", its timecode at " + std::to_string(static_cast<int>(take.timecode_fps)) + " fps";
  std::printf(
      "drove %s by %zu rows of %s (%.1f s of the take%s; %d tracking-lost rows skipped; the kit placed at scale %.3f, %.2f mm RMS) in %.1f "
      "s\n",
      a.positional()[0].c_str(), rows.size(), file.c_str(), keys.back().time, rate.c_str(), take.lost, ac.scale, ac.fit_rms_mm, secs);
  return 0;
}

int run_export_rig(const Args& a) {
  a.allow_only({"out", "arkit"});
  if (a.positional().empty()) throw Error("", "MODEL", "name the model file");
  if (!a.has("out")) throw Error("", "--out", "required: the rig file to write (e.g. person-rig.glb)");
  const RigModel m = load_model(a.positional()[0]);
  std::optional<ArkitControls> arkit;
  if (a.has("arkit")) {
    arkit = arkit_controls(m, find_asset_dir(), arkit_shape_names());
    if (!arkit->silent.empty())
      std::fprintf(stderr, "no control of this model moves with %s: their shape keys are the rest pose\n", join(arkit->silent, ", ").c_str());
  }
  const auto data = export_rig(a.get("out"), m, std::filesystem::path(a.positional()[0]).filename().string(), arkit ? &*arkit : nullptr);
  std::fprintf(stderr, "wrote %s and %s\n", a.get("out").c_str(), data.string().c_str());
  return 0;
}

// ===== render

int parse_size(const Args& a, int& w, int& h) {
  if (a.has("size") && (std::sscanf(a.get("size").c_str(), "%dx%d", &w, &h) != 2 || w <= 0 || h <= 0))
    throw Error("", "--size", "expected WIDTHxHEIGHT, e.g. 800x800");
  return 0;
}

int run_render(const Args& a) {
  a.allow_only({"out", "view", "size", "heatmap", "handles", "scan", "sequence", "frame", "heat-max", "wireframe", "flat", "pose"});
  if (!a.has("out")) throw Error("", "--out", "required: the PNG file to write");
  int w = 800, h = 800;
  parse_size(a, w, h);
  ui::RenderOptions ro;
  ro.wireframe = a.has("wireframe");
  ro.flat = a.has("flat");
  ro.heat_max_mm = static_cast<float>(a.get_double("heat-max", ro.heat_max_mm));
  const std::string heat = a.get("heatmap");
  if (!heat.empty() && heat != "displacement" && heat != "error" && heat != "trusted")
    throw Error("", "--heatmap", "'" + heat + "' is not a heatmap (displacement, error or trusted)");
  ui::SceneOptions so;
  so.handles = a.has("handles");
  so.scan = a.has("scan");
  so.displacement = heat == "displacement";
  so.error = heat == "error";
  so.trusted = heat == "trusted";
  ro.heatmap = so.displacement || so.error || so.trusted;
  if (so.trusted) ro.heat_max_mm = 1;  // a mask: 1 trusted, 0 not
  const std::string input = a.positional().empty() ? "" : a.positional()[0];
  std::error_code ec;
  ui::Scene scene;
  if (input.empty()) {
    scene = ui::sample_face_scene(so);
  } else if (is_model_file(input)) {
    const RigModel m = load_model(input);
    Eigen::VectorXd d;
    if (a.has("pose")) d = load_pose_document(a.get("pose"), m).current;
    scene = ui::model_scene(m, d, so);
  } else if (std::filesystem::is_directory(input, ec) || std::filesystem::path(input).filename() == "session.json") {
    const Session s = read_session(input);
    const int si = s.sequence_index(a.get("sequence"));
    if (si < 0) throw Error(s.path("session.json").string(), "--sequence", "no sequence named '" + a.get("sequence") + "'");
    scene = ui::session_frame_scene(s, si, static_cast<int>(a.get_int("frame", 0)), so);
  } else {
    if (ro.heatmap) throw Error(input, "--heatmap", "heatmaps need a session frame (or a model pose)");
    scene = ui::mesh_scene(read_mesh(input));
  }
  const Image img = ui::render_offscreen(scene, w, h, a.get("view", "front"), ro);
  write_png(a.get("out"), img);
  std::fprintf(stderr, "wrote %s (%dx%d)\n", a.get("out").c_str(), w, h);
  return 0;
}

int run_edit(const Args& a) {
  a.allow_only({"size", "screenshot", "frames", "script", "ui-scale", "file-dialog"});
  ui::EditorOptions o;
  if (a.has("ui-scale")) {
    o.ui_scale = static_cast<float>(a.get_double("ui-scale", 1));
    if (!(o.ui_scale >= 0.5f && o.ui_scale <= 4.0f)) throw Error("", "--ui-scale", "must be between 0.5 and 4 (e.g. 2 on a HiDPI monitor)");
  }
  if (!a.positional().empty()) o.model_path = a.positional()[0];
  if (a.has("size") && std::sscanf(a.get("size").c_str(), "%dx%d", &o.width, &o.height) != 2)
    throw Error("", "--size", "expected WIDTHxHEIGHT, e.g. 1280x800");
  o.screenshot = a.get("screenshot");
  o.max_frames = static_cast<int>(a.get_int("frames", 0));
  o.script = a.get("script");
  o.file_dialog = a.get("file-dialog", o.script.empty() ? "auto" : "builtin");
  if (o.file_dialog != "auto" && o.file_dialog != "native" && o.file_dialog != "builtin")
    throw Error("", "--file-dialog", "'" + o.file_dialog + "': expected auto, native or builtin");
  return ui::run_editor(o);
}

}  // namespace

// house: table
const std::vector<Verb>& verbs() {  // NOLINT(readability-function-size): the verb table literal
  static const std::vector<Verb> table = {
      {"edit",
       "open the editor (default: the bundled sample person)",
       "usage: facerig edit [MODEL] [--size WxH] [--ui-scale S] [--screenshot FILE.png --frames N]\n\n"
       "Text and panels follow the monitor's content scale (HiDPI); --ui-scale S overrides it.\n"
       "Opens the face editor. Without MODEL it opens the bundled sample person, whose model\n"
       "is trained by facerig's own pipeline on first start (about 15 s, with progress) and\n"
       "cached in ~/.cache/facerig. Drag a handle to pose the face (Shift: in depth); drag\n"
       "elsewhere to orbit, right button to pan, wheel to zoom; F frames all, 1 front, 3 side,\n"
       "W wireframe, Ctrl+Z / Ctrl+Shift+Z undo and redo. Panels: model, pose (mirror, soft\n"
       "limits, out-of-range), pose library and presets, timeline, export (glb/obj/ply, glTF\n"
       "animation), capture (browse, register) and training (search, train, evaluate).\n"
       "Every path field has a \"...\" button that opens a file dialog; each kind of file\n"
       "remembers its last folder (~/.config/facerig/folders.json).\n\n"
       "  --size WxH          window size in pixels (default 1280x800)\n"
       "  --screenshot FILE   save the window as PNG after --frames frames, then quit (tests, docs)\n"
       "  --frames N          frames to draw before quitting (default: run until closed)\n"
       "  --script FILE       scripted input for tests (see ui/editor.cpp)\n"
       "  --file-dialog D     auto (default: the desktop's own dialog where there is a desktop,\n"
       "                      else one drawn in the window), native, or builtin (in the window;\n"
       "                      the default with --script)\n",
       run_edit,
       {}},
      {"drive",
       "a Live Link Face performance through the person's rig, as a glTF animation",
       "usage: facerig drive MODEL TAKE.csv --out ANIM.glb [--out-dir DIR] [--start S --end E]\n"
       "                     [--every K] [--rate HZ]\n\n"
       "Poses the model from a performance's ARKit curves (a Live Link Face CSV). Each ARKit\n"
       "shape's motion at the model's control points is the face kit's shape of that name, read\n"
       "at each control's point and carried onto the person by the similarity that takes the\n"
       "kit's layout markers onto the model's; a row's controls are the weighted sum, and the\n"
       "model poses the whole face from them. Shapes no control moves with (blinks, eye looks)\n"
       "are named: the face does not show them.\n\n"
       "  --out ANIM.glb      the take as a glTF animation (the editor's timeline export)\n"
       "  --out-dir DIR       also one mesh a row, DIR/NNNNN.ply (the row's index among the take's\n"
       "                      tracked rows, from 0)\n"
       "  --start S, --end E  the part of the take to use, in seconds (default: all of it)\n"
       "  --every K           every K-th tracked row (default 1)\n"
       "  --rate HZ           samples a second in the animation (default 10)\n",
       run_drive,
       {}},
      {"build",
       "capture to rig in one command: markers, registration, search, training",
       "usage: facerig build SESSION --out MODEL [--jobs N] [--shard K/N] [--controls auto|G,...]\n"
       "                     [--method M] [--use-truth]\n\n"
       "Runs the whole pipeline on a capture session with one progress line: markers from the\n"
       "camera images (when the session has them; the frames then point to them), registration\n"
       "of every frame, the 511-combination control-point search, and training. Every stage is\n"
       "resumable: run the same command again after a kill and finished frames, markers and the\n"
       "search's choice (MODEL.search.json until the model is written) are kept. Ends with a\n"
       "summary: seconds a stage, flagged and refused frames, the controls, the model's\n"
       "cross-validation error.\n\n"
       "  --out MODEL         the model file to write\n"
       "  --jobs N            threads (default: all cores)\n"
       "  --shard K/N         markers and registration of the K-th of N shares of the frames only\n"
       "                      (job arrays); then one run without --shard keeps them and trains\n"
       "  --controls G,...    the groups to train on, or single candidate markers (default auto:\n"
       "                      the search chooses)\n"
       "  --method M          svr-fast (default), svr, krr or linear\n"
       "  --use-truth         synthetic sessions: search and train on the truth meshes\n"
       "  --sequences A,B     register these sequences only\n"
       "  --align MODE        robust (default) or references (the paper's 3 markers)\n"
       "  --tolerance PCT, --max-points N   the search's choice (as in 'facerig train')\n"
       "  --keep-rig-frame    trust the camera rig to be in the scans' frame\n",
       run_build,
       {"use-truth", "keep-rig-frame"}},
      {"synth",
       "write a synthetic capture session of a virtual person (known truth)",
       "usage: facerig synth --out DIR [options]\n\n"
       "Writes a capture session (docs/capture-format.md) of a new person sampled from the\n"
       "bundled face's identity modes, performing the paper's expressions (raise brows, knit\n"
       "brows, raise cheeks, open mouth wide, pucker, eyes wide/shut, smile, mixtures) with\n"
       "smooth onsets and releases, small head motion, and scans as a frontal structured-light\n"
       "camera/projector pair sees them. Truth meshes (base vertex order, rigid motion removed)\n"
       "and the rigid motion itself are written for evaluation. Same seed, same bytes.\n\n"
       "  --out DIR             session folder to create (must be empty or absent)\n"
       "  --seed N              random seed (default 1)\n"
       "  --sequences N         sequences (default 4)      --frames N  frames each (default 100)\n"
       "  --fps F               capture rate (default 7.5)\n"
       "  --labels A,B,...      expressions to cycle through instead of the default plan\n"
       "  --identity-scale S    sigma of the identity weights (default 0.8)\n"
       "  --head-rotation DEG   head rotation amplitude (default 3)\n"
       "  --head-translation MM head translation amplitude (default 3)\n"
       "  --head-jerk MM        a seated person's sudden moves: each frame's head also moved at\n"
       "                        random by MM (sigma a axis) and turned as much at 100 mm (default 0)\n"
       "  --marker-noise MM     marker position sigma (default 0.15)\n"
       "  --miss-rate P         chance a candidate marker is missed in a frame (default 0.01)\n"
       "  --distance MM         scanner to face (default 600)\n"
       "  --spacing MM          scan sample spacing (default 1.0)\n"
       "  --noise MM            scan noise sigma along the viewing ray (default 0.3)\n"
       "  --max-angle DEG       grazing limit (default 75)\n"
       "  --holes N             mean random holes a frame (default 3)\n"
       "  --hole-size MM        largest hole radius (default 8; radii from 3)\n"
       "  --outliers F          outlier fraction (default 0.002)\n"
       "  --grid-mesh           also write the scanner grid's triangles (default: bare point clouds)\n"
       "  --intensity K         expression strength (default 1; 1.4 is stronger, weights past 1 extrapolate)\n"
       "  --projection P        perspective (default) or orthographic (parallel rays, as from far away)\n"
       "  --camera-position X,Y,Z   where the scanner sits in the session's frame (default 0,0,0)\n"
       "  --camera-direction X,Y,Z  where it looks (default 0,0,-1); --camera-up X,Y,Z (default 0,1,0)\n"
       "  --no-truth            leave out truth meshes and rigid motion\n"
       "  --layout F --layout-markers F   another layout and its positions on the sample face\n"
       "  --performance TAKE.csv[:START:END]  a sequence driven by a real performance: a Live Link\n"
       "                        Face take's ARKit curves on the kit's shapes of the same names,\n"
       "                        FRAMES of its tracked rows spread over START..END seconds (default:\n"
       "                        all of it), labels from the strongest shape; repeatable, one\n"
       "                        sequence each, the first sequences of the session\n"
       "  --images              also camera images as the paper's rig takes them (capture-format.md,\n"
       "                        camera images): --cameras N (default 8) on an arc around the scanner,\n"
       "                        --image-size WxH (default 1280x1024), the face under UV light with\n"
       "                        green dots at the markers' true positions; rig.yml holds the cameras;\n"
       "                        calibration/CAM/NN.png: --calibration-views N (default 12) views of a\n"
       "                        9x6 checkerboard of 20 mm squares, for facerig calibrate\n"
       "  --image-noise S       sensor noise sigma, grey levels (default 2)\n"
       "  --image-blur PX       optical blur sigma, pixels (default 0.7)\n"
       "  --dim-dots F          each dot glows between F and 1 of the brightest (default 1: alike)\n"
       "  --bayer               a single-sensor camera: RGGB mosaic, noise on it, demosaiced\n",
       run_synth,
       {"grid-mesh", "no-truth", "images", "bayer"}},
      {"markers",
       "markers from the rig's camera images: detection, triangulation, naming",
       "usage: facerig markers SESSION [--sequences A,B] [--jobs N] [--use] [--overlay N] [--keep-rig-frame]\n\n"
       "For a session with camera images (capture-format.md, camera images: rig.yml and one\n"
       "image per camera a frame), as the paper's capture has them: green marker dots found in\n"
       "every image (by their contrast with the skin around them, in the image's own noise, so\n"
       "neither exposure nor a brighter dot elsewhere matters, nor a bright neighbour whose rim\n"
       "touches a dim dot: each dot is cut at its own peak; what a dot adds to the skin must\n"
       "be green, not grey or white; area and shape limits; sub-pixel centres; lens\n"
       "distortion removed), matched across views along epipolar lines and triangulated (DLT,\n"
       "then least reprojection error; views that disagree are dropped; 2 views at least), then\n"
       "named: the first frame by aligning the base markers to the points, every later one by\n"
       "tracking from the frame before, as an optimal assignment within a gate. A name that two\n"
       "points could carry, or a point two markers could take, is left missing, never\n"
       "swapped (markers the layout puts on one dot share its point). Writes\n"
       "SESSION/markers-from-images/SEQ/FRAME.csv (FRAME the frame's scan file name) and SEQ/report.csv (per frame: spots, points,\n"
       "found, missing, unsure, mean reprojection error, flags). --use points the session's\n"
       "frames to the new files (the old ones stay). Sequences run in parallel (--jobs).\n"
       "--overlay N draws every N-th frame's detections over its images (SEQ/overlay/CAM/):\n"
       "named spots green with their names, spots no marker took red.\n\n"
       "The rig must be in the session's frame (capture-format.md). First the markers of a few\n"
       "frames are checked against their scans; a rig in another frame (one from facerig\n"
       "calibrate is in its first camera's) is placed by the rigid motion that puts its markers\n"
       "on the scans, searched over all rotations, and written to markers-from-images/rig.yml\n"
       "(the session's rig.yml is left as it is). --keep-rig-frame skips the check.\n",
       run_markers,
       {"use", "keep-rig-frame"}},
      {"calibrate",
       "the camera rig from checkerboard views: intrinsics, distortion, relative poses",
       "usage: facerig calibrate IMAGES_DIR --board COLSxROWS --square MM --out rig.yml\n\n"
       "IMAGES_DIR holds one folder per camera (its name), each with views of a checkerboard in\n"
       "any format cameras write (PNG 8 or 16 bits, JPEG, TIFF, BMP, PNM, WebP; 16-bit images are\n"
       "refined at full depth); views with the same file stem (name without its extension) were\n"
       "taken at the same instant, whatever their formats. Per camera:\n"
       "the board's inner corners (findChessboardCorners, cornerSubPix; a view that fits 4 times\n"
       "worse than the camera's median view is left out as misdetected, and named), then intrinsics and\n"
       "lens distortion (calibrateCamera, k1 k2 p1 p2; k3 held at 0); then every camera's pose\n"
       "relative to the first through the views they share (through other cameras where two\n"
       "share none); then a bundle adjustment refines every camera's intrinsics, lens and pose\n"
       "and every view's board pose together on all corners at once (Levenberg-Marquardt,\n"
       "Huber weights past 1 px). Prints each camera's reprojection error through the adjusted\n"
       "rig and alone, and the rig's as a whole, and writes the rig\n"
       "file (capture-format.md, camera images) in the first camera's frame, in mm.\n\n"
       "  --board COLSxROWS   inner corners (default 9x6)\n"
       "  --square MM         side of a square (default 20)\n",
       run_calibrate,
       {}},
      {"fit-base",
       "a new person's base mesh from one neutral scan and a few landmarks",
       "usage: facerig fit-base SCAN --landmarks L.csv --out DIR [--landmark-names N] [--units mm|cm|m]\n"
       "                       [--template FACE_DIR]\n\n"
       "Fits the sample face's topology to one neutral scan (PLY, OBJ or GLB; mesh or point cloud;\n"
       "neck, shoulders, hair and holes allowed; posed and placed anyhow): a similarity from the\n"
       "landmarks, the identity modes fitted to scan and landmarks (regularised, robust to what is\n"
       "not face), then the registration core's non-rigid refinement on the face area. Writes a\n"
       "capture session with the base and no sequences yet: DIR/base.ply (9409 vertices in the\n"
       "sample face's order, mm, in the scan's frame), base_markers.csv (every layout marker),\n"
       "layout.json, fit.json (units, scale, identity, each landmark's error, scan-to-face\n"
       "distances, seconds) and session.json. Add sequences as docs/capture-format.md says.\n\n"
       "  --landmarks L.csv   name,x,y,z in the scan's units; names ibug0..ibug67 (the 68-point\n"
       "                      iBUG/Multi-PIE markup) or layout marker names; at least 5 that fix\n"
       "                      the pose, e.g. ibug39,ibug42 (inner eye corners), ibug30 (nose tip),\n"
       "                      ibug48,ibug54 (mouth corners). See docs/landmarks.md.\n"
       "  --landmark-names N  names for the rows of a file that has none (x,y,z), in order: a\n"
       "                      preset (meshmonk5: MeshMonk's five demo points; ibug68; ibug51,\n"
       "                      the 68 without the jaw line) or a comma list (ibug39,ibug42,...).\n"
       "                      Given, it also replaces the names a file has.\n"
       "  --units U           the scan's units (default: detected from the landmarks' size)\n"
       "  --template DIR      another template face folder (face.glb + face.json)\n"
       "  --subject NAME      the session's subject (default: DIR's name)\n",
       run_fit_base,
       {}},
      {"register",
       "align every frame rigidly and deform the base mesh onto its scan",
       "usage: facerig register SESSION [--jobs N] [--sequences A,B] [--frames 0-9,20] [--align robust|references]\n\n"
       "For each frame: removes the head's rigid motion (default: a robust fit over every marker\n"
       "seen, with the rigid markers learned from the session, refined on the rigid parts of the\n"
       "scan; --align references is the paper's three-marker fit), then deforms the base mesh onto the scan (closest-plane data term with\n"
       "rejection of outliers, boundaries and normal disagreement; markers as constraints; a\n"
       "membrane regulariser relaxed coarse to fine). The scan cannot see skin sliding along\n"
       "itself, so the motion is then fitted again to the deformed mesh, whose markers carried\n"
       "it (robustly, over every vertex), and the base deformed once more from there; skipped\n"
       "while the markers lie over 0.5 mm off the scan's surface. Writes\n"
       "SESSION/registered/SEQ/NNNN.ply (base vertex order, base frame) and NNNN.json (rigid\n"
       "motion, trusted markers, residuals, how far the re-fit moved the head), and\n"
       "SESSION/registered/report.csv. Finished frames are kept: an interrupted run resumes; a\n"
       "frame finished with other options (alignment, stiffness, ...) is registered again.\n"
       "Nothing is assumed about where the scanner was. Every frame that can be aligned is kept;\n"
       "one that deserves a look is flagged (high-marker-residual, no-marker-alignment,\n"
       "scan-unconfirmed, low-scan-agreement, few-rigid-markers, low-coverage). A frame is\n"
       "refused only when it cannot be aligned (other units, no markers and no neighbour frame,\n"
       "markers off the scan's surface, a scan that is not of this head), with the reason. The\n"
       "run ends with a summary per sequence.\n\n"
       "  --jobs N        frames in parallel (default: all cores)\n"
       "  --shard K/N     this job's share of a job array: every N-th frame from the K-th (1-based);\n"
       "                  a plain run afterwards keeps the finished frames and writes report.csv\n"
       "  --stiffness L,..  membrane weight per level, coarse to fine (default 40,15,8,6,4)\n",
       run_register,
       {}},
      {"register-eval",
       "compare registered frames with a synthetic session's truth",
       "usage: facerig register-eval SESSION [--sequences ...] [--frames ...] [--out FILE.csv]\n\n"
       "Alignment error (mean distance of base vertices between the found and the true rigid\n"
       "motion) for the default alignment and the paper's three-marker alignment; vertex error\n"
       "to truth in the true head frame (no re-fit) over the vertices the scan covers (mean,\n"
       "95th percentile), over all vertices and over the unseen ones; flipped triangles.\n",
       run_register_eval,
       {}},
      {"select",
       "choose the control points: score every combination of candidate groups",
       "usage: facerig select SESSION [--train SEQ,... --test SEQ,...] [--blocks N] [--out DIR] [--method krr]\n\n"
       "Paper section 4.4: every non-empty combination of the layout's candidate groups (511 for\n"
       "9 groups) is trained and scored by E(H) (eq. 8), the mean error of the layout's dense\n"
       "markers on frames it was not trained on. By default every sequence is cut into --blocks N\n"
       "(default 5) stretches of time and each stretch is tested by a model trained on the\n"
       "others, so every kind of expression is trained and tested; with --train/--test, the\n"
       "paper's split by sequence (--test default: the last). Writes DIR/combinations.csv and\n"
       "DIR/best_by_points.svg (default DIR: SESSION/search) and prints the best combination for\n"
       "each number of points. The recommendation is the paper's trade-off: the fewest points\n"
       "whose E(H) is within --tolerance PERCENT (default 5) of the lowest, among combinations\n"
       "of at most --max-points N (default 8, the paper's eight handles; 0 for no limit).\n",
       run_select,
       {"use-truth"}},
      {"train",
       "train the face deformation model from a session",
       "usage: facerig train SESSION --controls NAME,...|auto [--method svr|svr-fast|krr|linear]\n"
       "                     [--exclude SEQ,...] [--use-truth] --out MODEL\n\n"
       "Learns M: control displacements (eq. 6) to every vertex displacement (eq. 9) from the\n"
       "registered frames (facerig register) or, with --use-truth, the truth meshes. A control\n"
       "whose marker a frame misses is read off that frame's mesh, where the marker sits on the\n"
       "skin, so the frame still trains the model (counted). Hyperparameters are chosen by\n"
       "leave-one-sequence-out cross validation unless given (--C --epsilon --gamma --lambda --rank).\n"
       "--controls names layout groups (every candidate marker in one) or single candidate\n"
       "markers, mixed freely (lip_corners,chin: three points); auto runs the control-point\n"
       "search first and takes its recommendation\n"
       "(the fewest points within --tolerance PERCENT, default 5, of the lowest E(H), with at\n"
       "most --max-points N, default 8). Posing aligns the head on the markers that training\n"
       "found riding rigidly with it. The search's choice is kept in MODEL.search.json until the\n"
       "model is saved: a killed run started again with the same session and options resumes\n"
       "after the search. A control that moves no more than the markers' noise (learned from\n"
       "the markers riding rigidly with the head) counts as at rest, in training and when\n"
       "posing from markers, so a face at rest poses as the base mesh; --raw-controls takes\n"
       "the displacements as measured. A vertex more than 50 mm from every marker that moves\n"
       "within the markers' noise over the training poses (the neck, the mesh's back edge) has\n"
       "its motion faded out, to none past 70 mm: there the capture measures no sliding of the\n"
       "skin, and the registration it learns from is worse than no motion. --without-reach\n"
       "keeps the model's motion everywhere.\n",
       run_train,
       {"use-truth", "raw-controls", "without-reach"}},
      {"evaluate",
       "leave-one-sequence-out evaluation beside two baselines",
       "usage: facerig evaluate SESSION [--method M] [--controls G,...|auto] [--out DIR]\n"
       "       facerig evaluate MODEL SESSION --sequences SEQ,... [--only SPEC [--own-take-prior]] [--allow-training-data] [--out DIR]\n\n"
       "Every test frame is reconstructed exactly as facerig pose does it: head motion from its\n"
       "markers alone, never from the registration of the test scan. Measures E(t)_i (eq. 10:\n"
       "each scan point's distance to the nearest point of the reconstruction), its median per\n"
       "frame and per label, and where truth exists the vertex error per label and per head\n"
       "region, for the model, the biharmonic handle deformation of the same control points,\n"
       "and no motion. Regions: each candidate group's face (within 20 mm of its markers), around\n"
       "and beyond the face, and the head in thirds by height (up: from the jaw's markers to the\n"
       "brows'). Beside them, where the frames are registered, the registration's own error in\n"
       "the true head frame: what training learns from, never read by posing. The first form\n"
       "is leave-one-sequence-out: each fold chooses its control points (--controls auto, the\n"
       "default) and hyperparameters on its own training sequences. The second refuses\n"
       "sequences the model was trained on unless --allow-training-data. Writes DIR/frames.csv,\n"
       "labels.csv, regions.csv and labels.svg (default DIR: SESSION/evaluation).\n"
       "--without-skin-correction measures a model without the correction that makes the\n"
       "skin follow each handle (the model alone);\n"
       "--without-reach lets the model move vertices far from every marker that it would keep\n"
       "still (see train --help); --raw-controls trains each fold on the control displacements\n"
       "as measured. --only SPEC (the second form) reads only the named controls off each\n"
       "frame's markers, as facerig pose --only does, lets the model's prior complete the\n"
       "rest, and reports the completion beside the others left at rest and every control\n"
       "given (labels.csv gains those columns), and writes DIR/controls.csv: per frame and\n"
       "control, the axes given, the completed displacement and what every marker says (mm).\n"
       "--own-take-prior (with --only) completes each frame instead by the model's prior family\n"
       "learnt on the other frames of its own take: a reference for what a prior that knew\n"
       "this performer's habits would give, not a way to pose (bench/prior_bound.sh).\n",
       run_evaluate,
       {"use-truth", "allow-training-data", "without-skin-correction", "without-reach", "raw-controls", "own-take-prior"}},
      {"pose",
       "reconstruct meshes from marker positions with a trained model",
       "usage: facerig pose MODEL --markers FRAME.csv [--only SPEC] --out MESH\n"
       "       facerig pose MODEL --session SESSION --sequence SEQ [--only SPEC] --out-dir DIR\n"
       "       facerig pose MODEL --pose POSES.json [--name NAME] --out MESH\n\n"
       "--pose takes handle positions as the editor saves them (its current pose, or the named\n"
       "one) and poses exactly as the editor does: handles the document leaves free (its pins)\n"
       "follow the pinned ones through the model's prior and ride the skin, which follows the\n"
       "pinned axes exactly (a named pose: every handle, as saved).\n"
       "--only SPEC reads only some coordinates off the markers and completes everything else\n"
       "with the prior the model learnt over its controls (the skin holds only the coordinates\n"
       "read): SPEC is a comma list of NAME (all three axes) or NAME:AXES with AXES among\n"
       "x, y, z in the head frame, e.g.\n"
       "--only lip_corner_L:xy,lip_corner_R:xy for a drag in the front view.\n"
       "Markers in scanner coordinates are aligned rigidly as in training; the mesh comes out in\n"
       "the base frame and base vertex order (by extension: GLB in metres, glTF's unit, saying\n"
       "in asset.extras what it holds; PLY and OBJ in mm, saying so in a comment). Missing control\n"
       "markers are filled with the mean of the 5 training frames nearest in the others.\n"
       "Markers that fit a rigid motion poorly (residual over 4 mm, up to 10: a very strong\n"
       "expression) are posed with a warning; with --session a frame that cannot be posed is\n"
       "named with its file and skipped, the others are written, and the exit status is 1.\n",
       run_pose,
       {}},
      {"export-rig",
       "write the rig for Blender: the base mesh with shape keys, and the data that drives them",
       "usage: facerig export-rig MODEL --out RIG.glb [--arkit]\n\n"
       "Writes RIG.glb (the base mesh in metres with the model's output basis and its skin\n"
       "correction as morph targets) and RIG.rig.json beside it (mm: the controls' rest points\n"
       "and the small model that turns handle positions into the morph weights). In Blender,\n"
       "tools/blender/facerig_rig.py imports both and drives the shape keys live from one empty\n"
       "per control. docs/rig-format.md documents the two files. Needs a model with an output\n"
       "basis (svr-fast, krr or linear; the default).\n\n"
       "  --arkit   also the person's own ARKit shapes: 52 shape keys named as ARKit names them\n"
       "            (jawOpen, eyeBlinkLeft, ...), each this model's pose for that shape's control\n"
       "            displacements (as 'facerig drive' poses a take), so that an ARKit-driven tool\n"
       "            drives this person's face; shapes no control moves with stay at rest.\n",
       run_export_rig,
       {"arkit"}},
      {"render",
       "render a face, mesh, or session frame to PNG off-screen (OSMesa)",
       "usage: facerig render [MODEL [--pose POSE.json] | MESH | SESSION --sequence SEQ --frame K] --out FILE.png [options]\n\n"
       "Renders without a display through OSMesa, with the same renderer and shaders as the\n"
       "editor. Without an input it renders the bundled sample face.\n\n"
       "  --view V            front (default), left, right, three-quarter\n"
       "  --size WxH          image size (default 800x800)\n"
       "  --handles           draw the layout's markers (candidates by group, references white)\n"
       "  --scan              draw the frame's scan points over its mesh\n"
       "  --heatmap displacement   colour by distance from the base mesh (mm)\n"
       "  --heatmap error     colour a registered frame by its distance to the truth (mm)\n"
       "  --heatmap trusted   a registered frame's parts that the rigid alignment trusted (red)\n"
       "  --heat-max MM       top of the colour scale (default 5)\n"
       "  --wireframe, --flat shading options\n",
       run_render,
       {"handles", "scan", "wireframe", "flat"}},
      {"info",
       "summarise a mesh, point cloud, capture session or layout file",
       "usage: facerig info FILE...\n\n"
       "Prints what each file holds: for meshes and point clouds (PLY, OBJ, GLB/glTF) the counts,\n"
       "topology (components, boundary loops), normals, morph targets and bounding box; for a\n"
       "capture session (its folder or session.json) the units, layout, base mesh, sequences,\n"
       "frames, labels and missing markers; for a layout.json its groups and action units.\n",
       run_info,
       {}},
      {"make-sample",
       "rebuild assets/ from the original ICT-FaceKit files",
       "usage: facerig make-sample --ict DIR [--out assets] [--identity-modes 100]\n\n"
       "Converts the ICT-FaceKit GLBs (centimetres) into the shipped sample face in mm:\n"
       "assets/ict-face/face.glb (neutral head, 53 expressions, the first identity modes),\n"
       "face.json (face area, landmarks), the kit's LICENSE and CREDITS.md, and the default\n"
       "marker layout assets/layout.json with its positions assets/sample_markers.csv.\n"
       "The output is the same bytes for the same input.\n\n"
       "  --ict DIR              folder with face_expressions.glb, face_identities.glb, vertex_indices.json\n"
       "  --out DIR              assets folder to write (default: assets)\n"
       "  --identity-modes K     identity modes kept (default 100, all of the kit's)\n",
       run_make_sample,
       {}},
  };
  return table;
}

}  // namespace facerig::cli
