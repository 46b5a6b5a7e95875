#include "core/synth/synth.h"

#include "core/io/livelink.h"

#include "core/capture/markers_from_images.h"

#include <cmath>
#include <limits>
#include <random>

#include "core/error.h"
#include "core/geom/closest.h"
#include "core/geom/openmesh.h"
#include "core/io/mesh_io.h"
#include "core/synth/expressions.h"

namespace facerig {

namespace fs = std::filesystem;

namespace {

uint64_t splitmix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}
uint64_t mix(uint64_t a, uint64_t b, uint64_t c = 0) { return splitmix(splitmix(splitmix(a) ^ b) ^ c); }

double smoothstep(double x) {
  x = std::clamp(x, 0.0, 1.0);
  return x * x * (3 - 2 * x);
}

struct PlannedFrame {
  std::string label;
  ShapeWeights weights;
};

// Rest, onset, hold, release, in turn, for each expression of the sequence (cycled).
std::vector<PlannedFrame> plan_sequence(const std::vector<std::string>& labels, int frames, const ShapeWeights& base, double strength,
                                        std::mt19937_64& rng) {
  const double cap = std::max(1.0, strength);
  std::uniform_int_distribution<int> rest(1, 3), ramp(4, 6), hold(3, 7);
  std::uniform_real_distribution<double> intensity(0.7, 1.0);
  std::vector<PlannedFrame> out;
  size_t next = 0;
  while (static_cast<int>(out.size()) < frames) {
    for (int r = rest(rng); r > 0; --r) out.push_back({"neutral", base});
    const ExpressionPreset& e = expression_preset(labels[next++ % labels.size()]);
    const double k = strength * intensity(rng);
    const int on = ramp(rng), hd = hold(rng), off = ramp(rng);
    const int n = on + hd + off;
    for (int f = 0; f < n; ++f) {
      const double env = f < on ? smoothstep((f + 1.0) / (on + 1)) : f < on + hd ? 1.0 : smoothstep((n - f) / (off + 1.0));
      ShapeWeights w = base;
      for (const auto& [name, v] : e.weights) w[name] = std::min(cap, w[name] + env * k * v);
      out.push_back({e.label, w});
    }
  }
  out.resize(frames);
  return out;
}

// A sequence from a real performance: `frames` of the take's tracked rows in [start, end],
// spread evenly, each the rest pose plus the take's weights (scaled by strength) on the
// kit's shapes of the same ARKit names.
std::vector<PlannedFrame> plan_from_take(const SynthOptions::Performance& p, int frames, const ShapeWeights& base, double strength) {
  const LiveLinkTake take = read_livelink_take(p.take);
  std::vector<Eigen::Index> rows;
  for (Eigen::Index r = 0; r < take.weights.rows(); ++r)
    if (take.seconds[r] >= p.start_s && (p.end_s < 0 || take.seconds[r] <= p.end_s)) rows.push_back(r);
  if (rows.empty())
    throw Error(p.take.string(), "performance",
                "no tracked row between " + std::to_string(p.start_s) + " and " + std::to_string(p.end_s) + " s");
  const double cap = std::max(1.0, strength);
  std::vector<PlannedFrame> out;
  for (int f = 0; f < frames; ++f) {
    const Eigen::Index r = rows[frames > 1 ? static_cast<size_t>(std::lround(double(f) * (rows.size() - 1) / (frames - 1))) : 0];
    PlannedFrame pf{"neutral", base};
    double strongest = 0.15;
    for (size_t k = 0; k < take.shapes.size(); ++k)
      for (const std::string& kit : kit_shapes_of(take.shapes[k])) {
        const double v = strength * take.weights(r, static_cast<Eigen::Index>(k));
        pf.weights[kit] = std::clamp(pf.weights[kit] + v, 0.0, cap);
        if (v > strongest) {
          strongest = v;
          pf.label = kit;
        }
      }
    out.push_back(std::move(pf));
  }
  return out;
}

// A sequence's name from its take's file name: letters, digits, _ and -.
std::string take_sequence_name(const SynthOptions::Performance& p, int si) {
  std::string n = "take_" + p.take.stem().string();
  for (char& c : n)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-') c = '_';
  return n + "_" + std::to_string(si + 1);
}

// Smooth head motion: a sum of two slow sinusoids per axis with random phases.
struct HeadMotion {
  double phase[6][2];
  double freq[2] = {0.07, 0.19};  // Hz
  explicit HeadMotion(uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> u(0, 2 * M_PI);
    for (auto& p : phase) {
      p[0] = u(rng);
      p[1] = u(rng);
    }
  }
  double wave(int axis, double t) const {
    return 0.65 * std::sin(2 * M_PI * freq[0] * t + phase[axis][0]) + 0.35 * std::sin(2 * M_PI * freq[1] * t + phase[axis][1]);
  }
};

const char* kSequenceNames[] = {"brows_eyes", "cheeks_nose", "mouth", "mixed"};

// The head's pose at time t (scanner frame): the smooth motion about the pose T0, and the
// frame's sudden move (head_jerk_mm; its own random stream, `global` the frame's index).
void head_pose(const HeadMotion& motion, const SynthOptions& o, double t, int global, const Vec3& T0, Eigen::Matrix3d& R, Vec3& T) {
  const double deg = M_PI / 180 * o.head_rotation_deg;
  R = (Eigen::AngleAxisd(deg * motion.wave(0, t), Vec3::UnitY()) * Eigen::AngleAxisd(deg * motion.wave(1, t), Vec3::UnitX()) *
       Eigen::AngleAxisd(0.5 * deg * motion.wave(2, t), Vec3::UnitZ()))
          .toRotationMatrix();
  T = T0 + o.head_translation_mm * Vec3(motion.wave(3, t), motion.wave(4, t), motion.wave(5, t));
  if (o.head_jerk_mm <= 0) return;
  std::mt19937_64 rng(mix(o.seed, 7, static_cast<uint64_t>(global)));
  std::normal_distribution<double> n(0, o.head_jerk_mm);
  const Vec3 turn = Vec3(n(rng), n(rng), n(rng)) / 100.0;  // radians: the move at 100 mm
  const Vec3 shift(n(rng), n(rng), n(rng));
  if (turn.norm() > 1e-12) R = Eigen::AngleAxisd(turn.norm(), turn.normalized()).toRotationMatrix() * R;
  T += shift;
}

// The frame's truth mesh (base vertex order) at `rel`, and its rigid motion (session frame).
void write_truth(Frame& fr, const MatX3& truth_face, const MatX3i& faceF, const Eigen::Matrix3d& R, const Vec3& T, const fs::path& out,
                 const std::string& rel, const MeshWriteOptions& exact) {
  fr.truth = rel;
  Mesh tm;
  tm.V = truth_face;
  tm.F = faceF;
  write_mesh(out / fr.truth, tm, exact);
  Rigid rg;
  rg.leftCols<3>() = R;  // session frame = placement of the scanner frame
  rg.col(3) = T;
  fr.rigid = rg;
}

// What synthesize_session refuses before it writes anything.
void check_synth_options(const fs::path& out, const SynthOptions& o) {
  std::error_code ec;
  if (fs::exists(out, ec) && !fs::is_empty(out, ec))
    throw Error(out.string(), "out", "folder is not empty; synth writes a new session (choose another folder)");
  if (o.sequences < 1 || o.frames < 1) throw Error("", "sequences", "need at least one sequence of one frame");
  if (static_cast<int>(o.performances.size()) > o.sequences)
    throw Error("", "sequences", "fewer sequences than performances (one sequence a performance)");
  for (const auto& p : o.performances) read_livelink_take(p.take);  // a bad take fails before any work
  if (o.fps <= 0) throw Error("", "fps", "must be positive");
  if (!(o.intensity > 0) || o.intensity > 3) throw Error("", "intensity", "must be in (0, 3]");
}

// The base mesh (the face at rest) and its markers.
void write_base(const MatX3& V, const MatX3i& faceF, const std::vector<SurfacePoint>& binding, const fs::path& out, const Session& s,
                const MeshWriteOptions& exact) {
  Mesh base;
  base.V = V;
  base.F = faceF;
  write_mesh(out / s.base_mesh, base, exact);
  MarkerFrame bm = MarkerFrame::unseen(static_cast<int>(s.layout.markers.size()));
  bm.P = surface_positions(base.V, faceF, binding);
  bm.seen.assign(s.layout.markers.size(), 1);
  write_markers(out / s.base_markers, s.layout, bm);
}

// The camera rig around the scanner (rig.yml, in session.json) and its checkerboard views
// for calibration, held where the face will be.
CameraRig write_camera_rig(const SynthOptions& o, const RigidTransform& place, const fs::path& out, Session& s) {
  if (o.image_cameras < 2 || o.image_width < 64 || o.image_height < 64)
    throw Error("", "image_cameras", "camera images need at least 2 cameras of at least 64 x 64 pixels");
  CameraRig rig = ring_rig(o.image_cameras, place.apply(Vec3(0, 0, -o.scanner.distance_mm)), place.R * Vec3(0, 0, -1),
                                 o.scanner.distance_mm, 100, o.image_width, o.image_height, 260);
  write_rig(out / "rig.yml", rig);
  nlohmann::json names = nlohmann::json::array();
  for (const auto& c : rig.cameras) names.push_back(c.name);
  s.extra["camera_images"] = {{"version", kCameraImagesVersion}, {"rig", "rig.yml"}, {"cameras", names}};
  const auto poses =
      board_poses(o.calibration_views, place.apply(Vec3(0, 0, -o.scanner.distance_mm)), place.R * Vec3(0, 0, 1), o.board, mix(o.seed, 7));
  for (size_t c = 0; c < rig.cameras.size() && !poses.empty(); ++c) {
    const CheckerboardRenderer renderer(rig.cameras[c]);
    for (size_t v = 0; v < poses.size(); ++v) {
      char name[32];
      std::snprintf(name, sizeof name, "%02zu.png", v);
      const fs::path p = out / "calibration" / rig.cameras[c].name / name;
      fs::create_directories(p.parent_path());
      write_png(p, renderer.render(o.board, poses[v], mix(o.seed, 8, v * 64 + c)));
    }
  }
  return rig;
}

// Sequence si: its name and what it records, and its planned frames (a take's or the plan's).
Sequence start_sequence(const SynthOptions& o, int si, const std::vector<std::vector<std::string>>& plan, const ShapeWeights& base_w,
                        std::vector<PlannedFrame>& frames) {
  Sequence seq;
  const bool performed = si < static_cast<int>(o.performances.size());
  seq.name = performed ? take_sequence_name(o.performances[si], si) : si < 4 ? kSequenceNames[si] : "mixed_" + std::to_string(si + 1);
  seq.extra["fps"] = o.fps;
  if (performed)
    seq.extra["performance"] = {{"take", o.performances[si].take.filename().string()},
                                {"start_s", o.performances[si].start_s},
                                {"end_s", o.performances[si].end_s}};
  std::mt19937_64 rng_plan(mix(o.seed, 3, si));
  frames = performed ? plan_from_take(o.performances[si], o.frames, base_w, o.intensity)
                     : plan_sequence(o.labels.empty() ? plan[si] : o.labels, o.frames, base_w, o.intensity, rng_plan);
  return seq;
}

// Markers: the bound surface points P (base frame), moved rigidly by (R, T) and placed in
// the session's frame, plus tracking noise; now and then a candidate is missed.
MarkerFrame synth_markers(const MatX3& P, const Eigen::Matrix3d& R, const Vec3& T, const RigidTransform& place, const SynthOptions& o,
                          const Layout& layout, const std::vector<int>& candidates, uint64_t fseed, SynthReport& report) {
  std::mt19937_64 rng_mk(mix(fseed, 5));
  std::normal_distribution<double> mk_noise(0, o.marker_noise_mm);
  std::uniform_real_distribution<double> u01(0, 1);
  MarkerFrame mf = MarkerFrame::unseen(static_cast<int>(layout.markers.size()));
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 q = R * Vec3(P.row(i)) + T;
    mf.P.row(i) = place.apply(Vec3(q + Vec3(mk_noise(rng_mk), mk_noise(rng_mk), mk_noise(rng_mk)))).transpose();
    mf.seen[i] = 1;
  }
  for (int c : candidates)
    if (u01(rng_mk) < o.marker_miss_rate) {
      mf.seen[c] = 0;
      mf.P.row(c).setConstant(std::nan(""));
      ++report.missed_markers;
    }
  return mf;
}

// The frame's camera images: the face and its dots (session frame) seen by every camera.
// Returns how many cameras see each dot (the renderer's own visibility).
std::vector<int> write_frame_images(Frame& fr, const CameraRig& rig, const MatX3& face_V, const MatX3& dots, const MatX3i& faceF,
                                    const SynthOptions& o, const fs::path& out, const std::string& seq_name, const char* stem,
                                    uint64_t fseed) {
  nlohmann::json images = nlohmann::json::array();
  std::vector<int> seen_by(dots.rows(), 0);
  for (size_t c = 0; c < rig.cameras.size(); ++c) {
    const std::string rel = seq_name + "/" + rig.cameras[c].name + "/" + stem + ".png";
    fs::create_directories((out / rel).parent_path());
    std::vector<uint8_t> visible;
    write_png(out / rel, render_marker_image(rig.cameras[c], face_V, faceF, dots, o.image, mix(fseed, 6, c), &visible));
    for (size_t m = 0; m < visible.size(); ++m) seen_by[m] += visible[m];
    images.push_back(rel);
  }
  fr.extra["images"] = images;
  return seen_by;
}

// The first surface of `scan` the camera's ray through p meets, as a multiple of p
// (the camera at the origin); infinity if none.
double first_hit(const Mesh& scan, const Vec3& p) {
  double nearest = std::numeric_limits<double>::infinity();
  for (Eigen::Index f = 0; f < scan.F.rows(); ++f) {
    double t;
    Vec3 bary;
    if (ray_triangle(Vec3::Zero(), p, scan.V.row(scan.F(f, 0)), scan.V.row(scan.F(f, 1)), scan.V.row(scan.F(f, 2)), t, bary))
      nearest = std::min(nearest, t);
  }
  return nearest;
}

// A contour point (the jaw line) as a 2D annotator marks it, lifted onto the scan. A point
// the camera sees stays; one the face hides is marked on the face's outline: walking its
// image outward from the nose tip's, the last surface seen before the view leaves the face
// or jumps behind it. Camera frame (the camera at the origin).
Vec3 annotated_on_outline(const Mesh& scan, const Vec3& p, const Vec3& nose) {
  const double t0 = first_hit(scan, p);
  if (!std::isfinite(t0) || t0 > 1 - 2 / p.norm()) return p;      // seen (or nothing to lift it onto)
  const Vec3 step = 0.004 * (p / p.norm() - nose / nose.norm());  // a few tenths of a mm in the image
  Vec3 last = t0 * p;
  for (int k = 1; k < 400; ++k) {
    const Vec3 ray = p / p.norm() + k * step;
    const double t = first_hit(scan, ray);
    if (!std::isfinite(t) || (t * ray - last).norm() > 8) return last;
    last = t * ray;
  }
  return last;
}

}  // namespace

std::vector<std::vector<std::string>> default_sequence_plan(int sequences) {
  const std::vector<std::vector<std::string>> base = {
      {"raise both brows", "raise left brow", "raise right brow", "knit brows", "open eyes wide", "shut eyes tight"},
      {"raise left cheek", "raise right cheek", "raise both cheeks", "smile", "wrinkle nose"},
      {"open mouth wide", "pucker", "smile with open mouth", "frown"},
      {"surprise", "pucker", "raise left cheek", "shut eyes tight", "open mouth wide", "smile", "raise both brows"},
  };
  std::vector<std::vector<std::string>> plan;
  for (int s = 0; s < sequences; ++s) {
    if (s < 4) {
      plan.push_back(base[s]);
      continue;
    }
    std::vector<std::string> all;
    for (const auto& e : expression_catalogue()) all.push_back(e.label);
    std::mt19937_64 rng(static_cast<uint64_t>(s));
    std::shuffle(all.begin(), all.end(), rng);
    plan.push_back(all);
  }
  return plan;
}

RigidTransform scanner_placement(const Vec3& position, const Vec3& direction, const Vec3& up) {
  if (!(direction.norm() > 1e-9)) throw Error("", "camera direction", "must not be zero");
  const Vec3 z = -direction.normalized();  // the camera looks down its -z
  Vec3 x = up.cross(z);
  if (x.norm() < 1e-6 * std::max(1.0, up.norm())) throw Error("", "camera up", "must not be parallel to the viewing direction");
  x.normalize();
  RigidTransform w;
  w.R.col(0) = x;
  w.R.col(1) = z.cross(x);
  w.R.col(2) = z;
  w.T = position;
  return w;
}

NeutralScan synthesize_neutral_scan(const FaceModel& model, uint64_t seed, const NeutralScanOptions& o) {
  std::mt19937_64 rng(mix(seed, 11));
  std::normal_distribution<double> g(0, 1);
  std::vector<double> w(model.identities.size());
  for (auto& x : w) x = o.identity_scale * g(rng);
  const MatX3 id = model.identity_shape(w);
  const double deg = M_PI / 180;
  const Eigen::Matrix3d turn = (Eigen::AngleAxisd(o.yaw_deg * deg + o.yaw_sigma_deg * deg * g(rng), Vec3::UnitY()) *
                                Eigen::AngleAxisd(o.pitch_sigma_deg * deg * g(rng), Vec3::UnitX()))
                                   .toRotationMatrix();
  const Vec3 nose = id.row(model.landmarks[30]);
  // The scanner's frame: the nose tip distance_mm in front of the camera.
  const MatX3 cam = ((id.rowwise() - nose.transpose()) * turn.transpose()).rowwise() + Vec3(0, 0, -o.scanner.distance_mm).transpose();
  NeutralScan out;
  if (o.whole_head) {
    out.scan.V = cam;
    out.scan.F = model.head.F;
  } else {
    out.scan = simulate_scan(cam, model.head.F, o.scanner, mix(seed, 12));
  }
  if (o.decimate_to > 0) out.scan = decimate(out.scan, o.decimate_to);
  if (out.scan.F.rows() == 0) out.scan.F.resize(0, 3);
  const MatX3 placed = o.placement.apply(cam);
  out.truth = placed.topRows(model.face_vertices);
  for (int k : o.landmarks) {
    if (k < 0 || k >= static_cast<int>(model.landmarks.size())) throw Error("", "landmarks", "no iBUG landmark " + std::to_string(k));
    Vec3 at = placed.row(model.landmarks[k]);
    if (o.jaw_on_outline && k <= 16)
      at = o.placement.apply(annotated_on_outline(out.scan, cam.row(model.landmarks[k]), cam.row(model.landmarks[30])));
    const Vec3 p = at + o.landmark_noise_mm * Vec3(g(rng), g(rng), g(rng));
    out.landmarks.push_back({"ibug" + std::to_string(k), p});
  }
  out.scan.V = o.placement.apply(out.scan.V);  // after the annotation, made in the camera's frame
  return out;
}

SynthReport synthesize_session(const FaceModel& model, const Layout& layout, const MarkerFrame& layout_markers, const fs::path& out,
                               const SynthOptions& o, const std::function<void(int, int)>& progress) {
  check_synth_options(out, o);
  const RigidTransform place = scanner_placement(o.camera_position, o.camera_direction, o.camera_up);
  fs::create_directories(out);

  // ---- the person
  std::mt19937_64 rng_id(mix(o.seed, 1));
  std::normal_distribution<double> gauss(0, 1);
  std::vector<double> idw(std::min<int>(o.identity_modes, static_cast<int>(model.identities.size())));
  for (auto& w : idw) w = o.identity_scale * gauss(rng_id);
  const PosedFace face(model, model.identity_shape(idw));
  const ShapeWeights base_w = {{"jawOpen", o.base_jaw}, {"eyeWide_L", o.base_eyes}, {"eyeWide_R", o.base_eyes}};
  const int nf = model.face_vertices;
  const MatX3i faceF = model.face_faces();

  // Markers are bound to the face surface once, by position on the sample face.
  const std::vector<SurfacePoint> binding = bind_to_surface(model.head.V.topRows(nf), faceF, layout_markers.P);

  Session s;
  s.dir = out;
  s.units = "mm";
  s.subject = "synthetic-" + std::to_string(o.seed);
  s.layout = layout;
  s.extra["generator"] = {{"tool", "facerig synth"}, {"seed", o.seed}, {"fps", o.fps}};
  MeshWriteOptions exact;
  exact.double_precision = true;  // base and truth meshes keep full precision
  write_base(face.shape(base_w).topRows(nf), faceF, binding, out, s, exact);

  const auto plan = default_sequence_plan(o.sequences);
  const HeadMotion motion(mix(o.seed, 2));
  // The head faces the scanner with its nose tip distance_mm straight ahead.
  const Vec3 nose = face.identity().row(model.landmarks[30]);
  const Vec3 T0 = Vec3(0, 0, -o.scanner.distance_mm) - nose;
  const auto candidates = layout.with_role(MarkerRole::Candidate);

  // The camera rig around the scanner, looking at the face.
  const CameraRig rig = o.images ? write_camera_rig(o, place, out, s) : CameraRig{};

  SynthReport report;
  const int total = o.sequences * o.frames;
  int global = 0;
  for (int si = 0; si < o.sequences; ++si) {
    std::vector<PlannedFrame> frames;
    Sequence seq = start_sequence(o, si, plan, base_w, frames);
    fs::create_directories(out / seq.name);
    for (int fi = 0; fi < o.frames; ++fi, ++global) {
      const double t = global / o.fps;
      Eigen::Matrix3d R;
      Vec3 T;
      head_pose(motion, o, t, global, T0, R, T);

      const MatX3 full = face.shape(frames[fi].weights);
      MatX3 scanner_V = (full * R.transpose()).rowwise() + T.transpose();
      const uint64_t fseed = mix(o.seed, 4, static_cast<uint64_t>(global));
      ScanStats st;
      Mesh scan = simulate_scan(scanner_V, model.head.F, o.scanner, fseed, &st);
      scan.V = place.apply(scan.V);  // into the session's frame

      const MatX3 truth_face = full.topRows(nf);
      const MatX3 P = surface_positions(truth_face, faceF, binding);
      const MarkerFrame mf = synth_markers(P, R, T, place, o, layout, candidates, fseed, report);

      char stem[32];
      std::snprintf(stem, sizeof stem, "%04d", fi);
      Frame fr;
      fr.scan = seq.name + "/" + stem + ".ply";
      fr.markers = seq.name + "/" + stem + ".csv";
      fr.label = frames[fi].label;
      write_mesh(out / fr.scan, scan);
      write_markers(out / fr.markers, layout, mf);
      if (o.truth) write_truth(fr, truth_face, faceF, place.R * R, place.apply(T), out, seq.name + "/" + stem + "_truth.ply", exact);
      fr.extra["synth"] = {{"points", st.points}, {"holes", st.holes}, {"outliers", st.outliers}};
      if (o.images)  // per layout marker, how many cameras see its dot: what markers from images can find
        fr.extra["synth"]["cameras_seeing"] =
            write_frame_images(fr, rig, place.apply(MatX3((truth_face * R.transpose()).rowwise() + T.transpose())),
                               place.apply(MatX3((P * R.transpose()).rowwise() + T.transpose())), faceF, o, out, seq.name, stem, fseed);
      seq.frames.push_back(std::move(fr));
      report.points += st.points;
      ++report.frames;
      if (progress) progress(global + 1, total);
    }
    s.sequences.push_back(std::move(seq));
  }
  // session.json last: an interrupted run leaves no session that claims missing frames.
  write_session(s);
  return report;
}

}  // namespace facerig
