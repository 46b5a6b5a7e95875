#include "core/register/session_register.h"

#include <chrono>
#include <locale>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "core/io/json.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/parallel.h"
#include "core/stats.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;
using nlohmann::json;

std::vector<int> parse_frame_selection(const std::string& spec, int count) {
  std::vector<int> out;
  if (spec.empty()) {
    for (int i = 0; i < count; ++i) out.push_back(i);
    return out;
  }
  std::stringstream ss(spec);
  std::string item;
  while (std::getline(ss, item, ',')) {
    int a = 0, b = 0;
    char dash = 0;
    std::stringstream is(item);
    if (!(is >> a)) throw Error("", "frames", "'" + item + "' is not a frame number or range");
    b = a;
    if (is >> dash) {
      if (dash != '-' || !(is >> b)) throw Error("", "frames", "'" + item + "' is not a range like 0-9");
    }
    if (b < a) throw Error("", "frames", "'" + item + "' is a reversed range (write " + std::to_string(b) + "-" + std::to_string(a) + ")");
    if (a < 0 || a >= count)
      throw Error(
          "", "frames",
          "'" + item + "' is past the end: the sequence has " + std::to_string(count) + " frames (0-" + std::to_string(count - 1) + ")");
    for (int f = a; f <= std::min(b, count - 1); ++f) out.push_back(f);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

namespace {

struct Job {
  int seq, frame;
};

std::vector<Job> select_jobs(const Session& s, const SessionRegisterOptions& o) {
  for (const auto& name : o.sequences)
    if (s.sequence_index(name) < 0) throw Error(s.path("session.json").string(), "sequences", "no sequence named '" + name + "'");
  if (o.shards < 1 || o.shard < 0 || o.shard >= o.shards)
    throw Error("", "shard", "shard " + std::to_string(o.shard + 1) + " of " + std::to_string(o.shards) + " does not exist");
  std::vector<Job> jobs;
  for (size_t si = 0; si < s.sequences.size(); ++si) {
    const auto& seq = s.sequences[si];
    if (!o.sequences.empty() && std::find(o.sequences.begin(), o.sequences.end(), seq.name) == o.sequences.end()) continue;
    for (int f : parse_frame_selection(o.frames, static_cast<int>(seq.frames.size()))) jobs.push_back({static_cast<int>(si), f});
  }
  std::vector<Job> mine;  // every shards-th frame: each shard gets some of every sequence
  for (size_t k = 0; k < jobs.size(); ++k)
    if (static_cast<int>(k % o.shards) == o.shard) mine.push_back(jobs[k]);
  return mine;
}

// A seed per frame of the session, whatever the selection: the same frame aligns the same
// way in a full run, a --frames run and any shard.
uint64_t frame_seed(const Session& s, const SessionRegisterOptions& o, int seq, int frame) {
  uint64_t k = 0;
  for (int q = 0; q < seq; ++q) k += s.sequences[q].frames.size();
  return o.align.seed + k + static_cast<uint64_t>(frame);
}

// The marker pass: every frame of the session aligned from its markers alone, and in the
// robust mode the markers that stay rigid over the session (which then weigh the fits).
struct MarkerPass {
  std::vector<std::vector<MarkerFrame>> markers;  // [sequence][frame]
  std::vector<std::vector<std::string>> load_error;
  std::vector<std::vector<AlignResult>> fit;
  Eigen::VectorXd prior;  // per layout marker (empty: none learned)
  std::vector<std::string> trusted;
};

MarkerPass marker_pass(const Session& s, const MarkerFrame& base_markers, const SessionRegisterOptions& o) {
  MarkerPass mp;
  const int nm = static_cast<int>(s.layout.markers.size());
  mp.markers.resize(s.sequences.size());
  mp.load_error.resize(s.sequences.size());
  mp.fit.resize(s.sequences.size());
  for (size_t q = 0; q < s.sequences.size(); ++q) {
    const auto& frames = s.sequences[q].frames;
    mp.markers[q].resize(frames.size());
    mp.load_error[q].resize(frames.size());
    for (size_t f = 0; f < frames.size(); ++f) {
      try {
        mp.markers[q][f] = load_markers(s, frames[f]);
      } catch (const Error& e) {
        mp.load_error[q][f] = e.what();
        mp.markers[q][f] = MarkerFrame::unseen(nm);
      }
    }
  }
  auto align_all = [&](const Eigen::VectorXd& prior) {
    for (size_t q = 0; q < s.sequences.size(); ++q) {
      mp.fit[q].resize(mp.markers[q].size());
      for (size_t f = 0; f < mp.markers[q].size(); ++f) {
        AlignOptions ao = o.align;
        ao.seed = frame_seed(s, o, static_cast<int>(q), static_cast<int>(f));
        mp.fit[q][f] = align_markers(s.layout, base_markers, mp.markers[q][f], ao, prior);
      }
    }
  };
  align_all({});
  if (o.align.mode != AlignMode::Robust || !o.learn_rigidity) return mp;
  std::vector<Eigen::VectorXd> rows;
  for (size_t q = 0; q < s.sequences.size(); ++q)
    for (size_t f = 0; f < mp.markers[q].size(); ++f) {
      const AlignResult& a = mp.fit[q][f];
      const MarkerFrame& mk = mp.markers[q][f];
      if (!a.ok) continue;
      Eigen::VectorXd r = Eigen::VectorXd::Constant(nm, std::nan(""));
      for (int m = 0; m < nm; ++m)
        if (mk.seen[m]) r[m] = (a.rigid.apply(Vec3(base_markers.P.row(m))) - Vec3(mk.P.row(m))).norm();
      rows.push_back(r);
    }
  if (rows.size() < 5) return mp;
  Eigen::MatrixXd resid(rows.size(), nm);
  for (size_t i = 0; i < rows.size(); ++i) resid.row(i) = rows[i].transpose();
  Eigen::VectorXd prior = learn_marker_rigidity(resid);
  if ((prior.array() > 0.5).count() < 6) return mp;
  for (int m = 0; m < nm; ++m)
    if (prior[m] < 0.05) prior[m] = 0;  // clearly moving: left out
  align_all(prior);
  mp.prior = prior;
  for (int m = 0; m < nm; ++m)
    if (prior[m] > 0.5) mp.trusted.push_back(s.layout.markers[m].name);
  return mp;
}

// The nearest frame of the sequence (either side) whose markers aligned: where a frame
// with too few markers starts its alignment on the scan.
std::optional<RigidTransform> neighbour_motion(const MarkerPass& mp, int q, int f) {
  const int n = static_cast<int>(mp.fit[q].size());
  for (int d = 1; d < n; ++d)
    for (int g : {f - d, f + d})
      if (g >= 0 && g < n && mp.fit[q][g].ok) return mp.fit[q][g].rigid;
  return std::nullopt;
}

// RMS distance of the seen rows of P from their centroid (the size of a marker set).
double spread(const MatX3& P, const std::vector<uint8_t>& seen) {
  Vec3 c = Vec3::Zero();
  int n = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (seen[i]) {
      c += Vec3(P.row(i));
      ++n;
    }
  if (n < 2) return 0;
  c /= n;
  double sq = 0;
  for (Eigen::Index i = 0; i < P.rows(); ++i)
    if (seen[i]) sq += (Vec3(P.row(i)) - c).squaredNorm();
  return std::sqrt(sq / n);
}

std::string fmt(const char* f, double a, double b = 0, double c = 0) {
  char buf[320];
  std::snprintf(buf, sizeof buf, f, a, b, c);
  return buf;
}

void add_flag(FrameReport& r, const char* flag, const std::string& why) {
  if (std::find(r.flags.begin(), r.flags.end(), flag) == r.flags.end()) r.flags.push_back(flag);
  r.warnings.push_back(why);
}

}  // namespace

FrameRegistrar::FrameRegistrar(const Mesh& base, const MarkerFrame& base_markers, const SessionRegisterOptions& o)
    : base_(base), base_markers_(base_markers), opts_(o) {
  base_N_ = vertex_normals(base.V, base.F);
  base_tree_ = std::make_unique<KdTree>(base.V);
  solver_ = std::make_unique<TemplateRegistration>(base, base_markers, o.fit);
  base_diagonal_ = std::max(1e-9, bounds(base.V).size().norm());
}

FrameRegistrar::~FrameRegistrar() = default;

namespace {

// What cannot be registered at all: an empty scan, a non-finite point, a scan or markers
// in other units than the base mesh's. Throws Error naming the scan.
void check_registrable(const MatX3& raw, const MarkerFrame& markers, const MarkerFrame& base_markers, double base_diagonal,
                       const std::string& scan_name) {
  if (raw.rows() == 0) throw Error(scan_name, "scan", "the scan is empty");
  for (Eigen::Index i = 0; i < raw.rows(); ++i)
    if (!raw.row(i).allFinite()) throw Error(scan_name, "point " + std::to_string(i), "non-finite coordinate");
  const double size_ratio = bounds(raw).size().norm() / base_diagonal;
  if (raw.rows() >= 100 && (size_ratio < 0.15 || size_ratio > 15))
    throw Error(scan_name, "units",
                fmt("the scan is %.3g times the size of the base mesh: it is not in the session's "
                    "units (a scan in cm or m in a session in mm?), or not a scan of this head",
                    size_ratio));
  const double base_spread = spread(base_markers.P, markers.seen), frame_spread = spread(markers.P, markers.seen);
  if (markers.count_seen() >= 3 && base_spread > 0 && (frame_spread < base_spread / 3 || frame_spread > 3 * base_spread))
    throw Error(scan_name, "markers",
                fmt("the markers spread %.3g times as far as the base markers: they are not in the "
                    "session's units (cm or m in a session in mm?), or of another layout",
                    frame_spread / base_spread));
}

// The head's motion to start from: the markers' fit; where it failed, a poor fit the scan
// will judge, or the nearest aligned frame's motion (refine: the scan will refine it).
RigidTransform starting_motion(const FrameAlignInput& in, bool refine, FrameReport& fr, const std::string& scan_name) {
  const AlignResult& a = in.marker_fit;
  fr.align_residual_mm = a.residual_mm;
  fr.trusted_markers = static_cast<int>(a.trusted.size());
  if (a.ok) return a.rigid;
  if (!refine) throw Error(scan_name, "alignment", a.error);
  if (a.trusted.size() >= 3) {  // a fit, only a poor one: the scan will judge it
    add_flag(fr, flag::kHighMarkerResidual, "the markers fit a rigid motion poorly (" + a.error + "); the scan's rigid parts carried it");
    return a.rigid;
  }
  if (in.neighbour) {
    add_flag(fr, flag::kNoMarkerAlignment, "the markers cannot be aligned (" + a.error + "); started from the nearest aligned frame");
    return *in.neighbour;
  }
  throw Error(scan_name, "alignment", a.error + ", and no frame of the sequence to start from");
}

// How far q lies off the scan's surface: from the plane through its 10 nearest scan points
// (their centroid, local PCA normal), which the scan's noise and spacing hardly move.
double distance_to_scan_plane(const MatX3& raw, const KdTree& tree, const Vec3& q) {
  std::vector<int> idx;
  std::vector<double> d2;
  tree.knn(q, 10, idx, d2);
  Vec3 centroid = Vec3::Zero();
  for (int i : idx) centroid += Vec3(raw.row(i));
  centroid /= std::max<size_t>(1, idx.size());
  return std::abs(pca_normal(tree, q, 10).dot(q - centroid));
}

}  // namespace

RigidTransform FrameRegistrar::refine_motion(const MatX3& raw, const FrameAlignInput& in, RigidTransform rigid, FrameResult& res,
                                             std::string& scan_problem, const std::string& scan_name) const {
  const AlignResult& a = in.marker_fit;
  FrameReport& fr = res.report;
  ScanRefineOptions so = opts_.scan_refine;
  if (!a.ok) so.max_distance_mm = std::max(so.max_distance_mm, 10.0);  // a poorer start
  ScanRefineResult sr = refine_on_scan(base_.V, base_N_, *base_tree_, raw, rigid, so);
  if (sr.ok && so.max_distance_mm > opts_.scan_refine.max_distance_mm)  // close in again from the found motion
    sr = refine_on_scan(base_.V, base_N_, *base_tree_, raw, sr.rigid, opts_.scan_refine);
  if (sr.ok) {
    fr.scan_residual_mm = sr.residual_mm;
    fr.trusted_scan = sr.trusted_fraction;
    res.trusted_vertices = std::move(sr.trusted_vertices);
    if (sr.trusted_fraction < opts_.agreement_flag)
      add_flag(fr, flag::kLowScanAgreement, fmt("only %.0f %% of the scan agreed on the rigid motion", 100 * sr.trusted_fraction));
    return sr.rigid;
  }
  if (!a.ok) throw Error(scan_name, "alignment", sr.error + fmt(" (the markers: residual %.2f mm)", a.residual_mm));
  scan_problem = sr.error;
  add_flag(fr, flag::kScanUnconfirmed, "the scan did not confirm the markers' motion (" + sr.error + "); aligned by the markers alone");
  return rigid;
}

void FrameRegistrar::check_one_moment(const MatX3& raw, const MarkerFrame& markers, const RigidTransform& rigid, const std::string& scan_problem,
                                      FrameReport& fr, const std::string& scan_name) const {
  const KdTree scan_tree(raw);
  std::vector<double> on_scan, off_plane;
  int rigid_markers = 0;
  for (Eigen::Index m = 0; m < markers.P.rows(); ++m) {
    if (!markers.seen[m]) continue;
    double d2;
    const Vec3 q = markers.P.row(m);
    scan_tree.nearest(q, &d2);
    if (d2 < 10.0 * 10.0) {
      on_scan.push_back(std::sqrt(d2));
      off_plane.push_back(distance_to_scan_plane(raw, scan_tree, q));
    }
    rigid_markers += (rigid.apply(Vec3(base_markers_.P.row(m))) - Vec3(markers.P.row(m))).norm() < opts_.rigid_marker_mm;
  }
  fr.rigid_markers = rigid_markers;
  fr.marker_scan_mm = median(on_scan);
  fr.marker_plane_mm = median(off_plane);
  if (on_scan.size() >= 5 && fr.marker_scan_mm > opts_.marker_scan_mm)
    throw Error(scan_name, "alignment",
                fmt("the scan and the markers disagree on the head's motion: the markers lie %.2f mm "
                    "(median) off the scan's surface (limit %.2f mm); a scan of another moment, or a "
                    "shifted calibration",
                    fr.marker_scan_mm, opts_.marker_scan_mm));
  if (on_scan.size() < 5 && !scan_problem.empty())
    throw Error(scan_name, "alignment", "the scan is not where its markers put the head: " + scan_problem);
  if (on_scan.size() < 5 && rigid_markers == 0 && markers.count_seen() >= 3)
    throw Error(scan_name, "alignment",
                "the scan and the markers disagree on the head's motion: no marker lies near the scan "
                "and none stays rigid under its motion");
  if (rigid_markers < 3)
    add_flag(fr, flag::kFewRigidMarkers, std::to_string(rigid_markers) + " markers stayed rigid in this frame; the scan carried the alignment");
}

void FrameRegistrar::deform(const Mesh& scan_mesh, const MatX3& scan_normals, const MarkerFrame& markers, const RigidTransform& rigid,
                            FrameResult& res) const {
  MarkerFrame mb = markers;
  mb.P = rigid.to_base(mb.P);
  RegisterResult r = solver_->fit(rigid.to_base(scan_mesh.V), mb, scan_normals.rows() ? MatX3(scan_normals * rigid.R) : MatX3());
  FrameReport& fr = res.report;
  res.rigid = rigid;
  res.V = std::move(r.V);
  res.scan_outliers = r.scan_outliers;
  fr.data_residual_mm = r.data_residual_mm;
  fr.coverage = r.coverage;
  fr.iterations = r.iterations;
  fr.flipped_triangles = r.flipped_triangles;
  fr.untangled_vertices = r.untangled;
}

// The scan's rigid fit is blind to skin sliding along itself, and where no scan point
// reaches (the back of the head, the inside of the lips) the deformation rests on the
// base in the frame it was given: the motion is fitted again to the deformed mesh, whose
// markers carried the sliding, and the base deformed from there.
void FrameRegistrar::refit_on_mesh(const Mesh& scan_mesh, const MatX3& scan_normals, const MarkerFrame& markers, FrameResult& res) const {
  // Markers off the skin (a poor triangulation, a jittered set) drag the deformed mesh with
  // them: what it carried is then no better than they are.
  if (res.report.marker_plane_mm > opts_.refit_marker_plane_mm) return;
  const RigidTransform c = robust_kabsch(base_.V, res.V, opts_.refit_tukey_c, opts_.scan_refine.min_scale_mm);
  const double moved = (c.apply(base_.V) - base_.V).rowwise().norm().mean();
  res.report.refit_mm = moved;
  if (moved < opts_.refit_min_mm) return;
  const int first_iterations = res.report.iterations;
  deform(scan_mesh, scan_normals, markers, res.rigid * c, res);
  res.report.iterations += first_iterations;
}

FrameResult FrameRegistrar::run(const Mesh& scan_mesh, const MarkerFrame& markers, const FrameAlignInput& in,
                                const std::string& scan_name) const {
  FrameResult res;
  FrameReport& fr = res.report;
  fr.status = "failed";
  const auto t0 = std::chrono::steady_clock::now();
  try {
    check_registrable(scan_mesh.V, markers, base_markers_, base_diagonal_, scan_name);
    // Rigid alignment: the markers' fit, then the rigid parts of the scan.
    const bool refine = opts_.align.mode == AlignMode::Robust && opts_.refine_on_scan;
    RigidTransform rigid = starting_motion(in, refine, fr, scan_name);
    std::string scan_problem;  // why the scan's rigid fit failed, when the markers' was kept
    if (refine) rigid = refine_motion(scan_mesh.V, in, rigid, res, scan_problem, scan_name);
    check_one_moment(scan_mesh.V, markers, rigid, scan_problem, fr, scan_name);
    const MatX3 scan_normals = scan_mesh.F.rows() ? vertex_normals(scan_mesh.V, scan_mesh.F) : MatX3();  // scanner frame
    deform(scan_mesh, scan_normals, markers, rigid, res);
    if (opts_.align.mode == AlignMode::Robust && opts_.refit_on_mesh) refit_on_mesh(scan_mesh, scan_normals, markers, res);
    fr.status = "done";
  } catch (const std::exception& e) {
    fr.status = "failed";
    fr.error = e.what();
  }
  fr.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

namespace {

// Every option that changes a frame's result, as JSON: a frame registered with other
// options is redone on resume, never mixed with this run's frames. Threads, the frame
// selection and sharding change nothing in a frame and are left out.
json result_options(const SessionRegisterOptions& o) {
  const AlignOptions& a = o.align;
  const ScanRefineOptions& r = o.scan_refine;
  const RegisterOptions& f = o.fit;
  return {{"align",
           {a.mode == AlignMode::Robust ? "robust" : "references", a.inlier_mm, a.ransac_trials, a.tukey_c, a.min_scale_mm,
            a.max_residual_mm, a.seed}},
          {"learn_rigidity", o.learn_rigidity},
          {"refine_on_scan", o.refine_on_scan},
          {"refit_on_mesh", {o.refit_on_mesh, o.refit_tukey_c, o.refit_min_mm, o.refit_marker_plane_mm}},
          {"scan_refine",
           {r.iterations, r.stride, r.max_points, r.max_distance_mm, r.min_scale_mm, r.tukey_c, r.max_residual_mm, r.min_trusted_fraction}},
          {"fit",
           {f.stiffness, f.max_distance_mm, f.iterations_per_level, f.marker_weight, f.rest_length_mm, f.guide_length_mm, f.marker_patch_mm,
            f.neighbours, f.max_normal_angle_deg, f.boundary_ratio, f.outlier_radius_mm, f.outlier_min_neighbours, f.untangle_margin,
            f.crop_mm}},
          {"frame", {o.rigid_marker_mm, o.marker_scan_mm, o.agreement_flag, o.coverage_flag}}};
}

json frame_record(const Layout& layout, const SessionRegisterOptions& o, const FrameResult& fr, const AlignResult& a) {
  json j;
  j["options"] = result_options(o);
  j["rigid"] = json::array();
  const Rigid m = fr.rigid.matrix();
  for (int q = 0; q < 12; ++q) j["rigid"].push_back(m(q / 4, q % 4));
  const FrameReport& r = fr.report;
  j["align_mode"] = o.align.mode == AlignMode::Robust ? "robust" : "references";
  j["align_residual_mm"] = r.align_residual_mm;
  j["scan_residual_mm"] = r.scan_residual_mm;
  j["refit_mm"] = r.refit_mm;
  j["trusted_scan_fraction"] = r.trusted_scan;
  if (!fr.trusted_vertices.empty()) {  // which parts of the head carried the alignment, as vertex ranges
    json ranges = json::array();
    const auto& t = fr.trusted_vertices;
    for (size_t v = 0; v < t.size(); ++v)
      if (t[v] && (v == 0 || !t[v - 1])) {
        size_t e = v;
        while (e + 1 < t.size() && t[e + 1]) ++e;
        ranges.push_back({v, e});
      }
    j["trusted_scan_vertices"] = ranges;
  }
  j["trusted"] = json::array();
  for (int t : a.trusted) j["trusted"].push_back(layout.markers[t].name);
  j["rigid_markers"] = r.rigid_markers;
  j["marker_scan_mm"] = r.marker_scan_mm;
  j["marker_plane_mm"] = r.marker_plane_mm;
  j["flags"] = r.flags;
  j["warnings"] = r.warnings;
  j["data_residual_mm"] = r.data_residual_mm;
  j["coverage"] = r.coverage;
  j["iterations"] = r.iterations;
  j["flipped_triangles"] = r.flipped_triangles;
  j["untangled_vertices"] = r.untangled_vertices;
  j["scan_outliers"] = fr.scan_outliers;
  j["seconds"] = r.seconds;
  return j;
}

// Whether the finished frame at `p` was registered with these options (a record from
// before options were recorded was not, as far as anyone can tell).
bool same_options(const fs::path& p, const json& options) {
  try {
    const json j = read_json_file(p);
    return j.contains("options") && j["options"] == options;
  } catch (const Error&) {
    return false;  // unreadable: register it again
  }
}

void read_frame_record(const fs::path& p, FrameReport& fr) {
  const json j = read_json_file(p);
  fr.align_residual_mm = j.value("align_residual_mm", 0.0);
  fr.trusted_markers = static_cast<int>(j.value("trusted", json::array()).size());
  fr.rigid_markers = j.value("rigid_markers", 0);
  fr.marker_scan_mm = j.value("marker_scan_mm", 0.0);
  fr.marker_plane_mm = j.value("marker_plane_mm", 0.0);
  fr.flags = j.value("flags", std::vector<std::string>{});
  fr.warnings = j.value("warnings", std::vector<std::string>{});
  fr.data_residual_mm = j.value("data_residual_mm", 0.0);
  fr.scan_residual_mm = j.value("scan_residual_mm", 0.0);
  fr.refit_mm = j.value("refit_mm", 0.0);
  fr.trusted_scan = j.value("trusted_scan_fraction", 0.0);
  fr.coverage = j.value("coverage", 0.0);
  fr.iterations = j.value("iterations", 0);
  fr.flipped_triangles = j.value("flipped_triangles", 0);
  fr.untangled_vertices = j.value("untangled_vertices", 0);
  fr.seconds = j.value("seconds", 0.0);
}

std::string csv_quoted(std::string s) {
  std::replace(s.begin(), s.end(), '"', '\'');
  return "\"" + s + "\"";
}

std::string report_csv(const SessionRegisterReport& rep) {
  const CNumbersInThisThread c_numbers;
  std::ostringstream csv;
  csv.imbue(std::locale::classic());
  csv << "sequence,frame,label,status,flags,align_residual_mm,trusted_markers,rigid_markers,marker_scan_mm,scan_residual_mm,"
         "trusted_scan_fraction,refit_mm,data_residual_mm,coverage,iterations,flipped_triangles,untangled_vertices,seconds,error\n";
  for (const auto& fr : rep.frames) {
    if (fr.status.empty()) continue;  // cancelled before it started
    std::string flags;
    for (const auto& f : fr.flags) flags += (flags.empty() ? "" : " ") + f;
    char buf[256];
    std::snprintf(buf, sizeof buf, "%.4f,%d,%d,%.4f,%.4f,%.3f,%.4f,%.4f,%.4f,%d,%d,%d,%.3f,", fr.align_residual_mm, fr.trusted_markers,
                  fr.rigid_markers, fr.marker_scan_mm, fr.scan_residual_mm, fr.trusted_scan, fr.refit_mm, fr.data_residual_mm, fr.coverage,
                  fr.iterations, fr.flipped_triangles, fr.untangled_vertices, fr.seconds);
    csv << fr.sequence << "," << fr.frame << "," << csv_quoted(fr.label) << "," << fr.status << "," << flags << "," << buf
        << csv_quoted(fr.error) << "\n";
  }
  return csv.str();
}

// Counts, the session-relative coverage flag, the per-sequence summary and the warnings.
void summarise(SessionRegisterReport& rep, const SessionRegisterOptions& o) {
  std::vector<double> cov;
  for (const auto& fr : rep.frames) {
    rep.done += fr.status == "done";
    rep.kept += fr.status == "kept";
    rep.redone += fr.redone && fr.status == "done";
    rep.failed += fr.status == "failed";
    if (fr.status == "done" || fr.status == "kept") cov.push_back(fr.coverage);
  }
  rep.median_coverage = median(cov);
  for (auto& fr : rep.frames)
    if ((fr.status == "done" || fr.status == "kept") && cov.size() >= 3 && fr.coverage < o.coverage_flag * rep.median_coverage)
      add_flag(fr, flag::kLowCoverage,
               fmt("the scan covers %.0f %% of the base mesh, far below the session's median %.0f %%: "
                   "a partial or misplaced scan?",
                   100 * fr.coverage, 100 * rep.median_coverage));
  if (!cov.empty() && rep.median_coverage < 0.25)
    rep.warnings.push_back(
        fmt("the scans barely meet the base mesh: the median frame covers %.0f %% of it. Check the session's "
            "units against the scans, that the scans are of this person and this base mesh, and that the "
            "base mesh is a clean surface of the face",
            100 * rep.median_coverage));
  int unaligned_reason = 0;
  for (const auto& fr : rep.frames) unaligned_reason += fr.status == "failed" && fr.error.find("units") != std::string::npos;
  if (unaligned_reason) rep.warnings.push_back(std::to_string(unaligned_reason) + " frame(s) refused for their units");
  for (const auto& fr : rep.frames) {
    if (fr.status.empty()) continue;
    auto it = std::find_if(rep.sequences.begin(), rep.sequences.end(), [&](const SequenceSummary& q) { return q.sequence == fr.sequence; });
    if (it == rep.sequences.end()) {
      SequenceSummary q;
      q.sequence = fr.sequence;
      rep.sequences.push_back(q);
      it = rep.sequences.end() - 1;
    }
    ++it->frames;
    if (fr.status == "failed") {
      ++it->failed;
      it->refused.push_back(fr.frame);
    } else {
      ++it->registered;
      if (!fr.flags.empty()) it->flagged.push_back(fr.frame);
    }
  }
}

std::string frame_list(const std::vector<int>& v) {
  std::string s;
  for (size_t i = 0; i < v.size(); ++i) {
    size_t j = i;
    while (j + 1 < v.size() && v[j + 1] == v[j] + 1) ++j;
    s += (s.empty() ? "" : ",") + std::to_string(v[i]) + (j > i ? "-" + std::to_string(v[j]) : "");
    i = j;
  }
  return s;
}

}  // namespace

std::string describe_register_report(const SessionRegisterReport& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  for (const auto& q : r.sequences) {
    o << "  " << q.sequence << ": " << q.registered << " of " << q.frames << " registered";
    if (!q.flagged.empty()) o << ", flagged " << frame_list(q.flagged);
    if (!q.refused.empty()) o << ", REFUSED " << frame_list(q.refused);
    o << "\n";
  }
  for (const auto& fr : r.frames) {
    if (fr.status == "failed")
      o << "  " << fr.sequence << " frame " << fr.frame << " refused: " << fr.error << "\n";
    else if (!fr.flags.empty()) {
      std::string f;
      for (const auto& x : fr.flags) f += (f.empty() ? "" : ", ") + x;
      o << "  " << fr.sequence << " frame " << fr.frame << " flagged (" << f << ")"
        << (fr.warnings.empty() ? "" : ": " + fr.warnings.back()) << "\n";
    }
  }
  for (const auto& w : r.warnings) o << "WARNING: " << w << "\n";
  return o.str();
}

SessionRegisterReport register_session(const Session& s, const SessionRegisterOptions& o, const std::function<void(int, int)>& progress,
                                       const std::atomic<bool>* cancel) {
  const Mesh base = load_base_mesh(s);
  const MarkerFrame base_markers = load_base_markers(s);
  const std::vector<Job> jobs = select_jobs(s, o);
  const int n = static_cast<int>(jobs.size());
  SessionRegisterReport report;
  report.frames.resize(n);
  const MarkerPass mp = marker_pass(s, base_markers, o);
  report.trusted_markers = mp.trusted;

  // Temporary files left by a killed run are debris: the finished files are whole.
  remove_stale_temporaries(s.dir / "registered");
  for (const auto& seq : s.sequences) remove_stale_temporaries(s.dir / "registered" / seq.name);

  const FrameRegistrar registrar(base, base_markers, o);
  const json options = result_options(o);
  std::mutex mu;
  int finished = 0;
  parallel_for(
      n, o.jobs,
      [&](int k) {
        const Job& jb = jobs[k];
        std::error_code ec;
        const auto& seq = s.sequences[jb.seq];
        const Frame& f = seq.frames[jb.frame];
        FrameReport& fr = report.frames[k];
        try {
          const bool finished = has_registered(s, seq.name, jb.frame);
          if (finished && same_options(registered_record_path(s, seq.name, jb.frame), options)) {
            read_frame_record(registered_record_path(s, seq.name, jb.frame), fr);
            fr.status = "kept";
          } else if (finished && !fs::remove(registered_record_path(s, seq.name, jb.frame), ec)) {
            // The old frame would stay marked finished and be mixed in with this run's.
            throw Error(registered_record_path(s, seq.name, jb.frame).string(), "",
                        "was registered with other options and cannot be removed to redo it");
          } else if (!mp.load_error[jb.seq][jb.frame].empty()) {
            fr.status = "failed";
            fr.error = mp.load_error[jb.seq][jb.frame];
          } else {
            FrameAlignInput in;
            in.marker_fit = mp.fit[jb.seq][jb.frame];
            if (!in.marker_fit.ok) in.neighbour = neighbour_motion(mp, jb.seq, jb.frame);
            FrameResult r = registrar.run(load_scan(s, f), mp.markers[jb.seq][jb.frame], in, s.path(f.scan).string());
            fr = r.report;
            fr.redone = finished;
            if (fr.status == "done") {
              Mesh out;
              out.V = r.V;
              out.F = base.F;
              MeshWriteOptions wo;
              wo.double_precision = true;
              write_mesh(registered_mesh_path(s, seq.name, jb.frame), out, wo);
              // The record last: its presence marks the frame finished.
              write_file_atomically(registered_record_path(s, seq.name, jb.frame),
                                    frame_record(s.layout, o, r, in.marker_fit).dump(1) + "\n");
            }
          }
        } catch (const std::exception& e) {
          fr.status = "failed";
          fr.error = e.what();
        }
        fr.sequence = seq.name;
        fr.frame = jb.frame;
        fr.label = f.label;
        std::lock_guard<std::mutex> lock(mu);
        ++finished;
        if (progress) progress(finished, n);
      },
      cancel);

  summarise(report, o);
  const std::string name =
      o.shards > 1 ? "report-" + std::to_string(o.shard + 1) + "-of-" + std::to_string(o.shards) + ".csv" : "report.csv";
  write_file_atomically(s.dir / "registered" / name, report_csv(report));
  return report;
}

// ===== evaluation

static double mean_vertex_distance(const MatX3& A, const MatX3& B) { return (A - B).rowwise().norm().mean(); }

RegistrationEval evaluate_registration(const Session& s, const SessionRegisterOptions& o) {
  const Mesh base = load_base_mesh(s);
  const MarkerFrame base_markers = load_base_markers(s);
  const std::vector<Job> jobs = select_jobs(s, o);
  RegistrationEval ev;
  std::vector<double> covered_all;
  double sum_all = 0, sum_unseen = 0;
  long n_all = 0, n_unseen = 0;
  for (const auto& jb : jobs) {
    const auto& seq = s.sequences[jb.seq];
    const Frame& f = seq.frames[jb.frame];
    if (f.truth.empty() || !f.rigid || !has_registered(s, seq.name, jb.frame)) continue;
    const RigidTransform truth_rigid = RigidTransform::from(*f.rigid);
    const RegisteredFrame reg = load_registered(s, seq.name, jb.frame);
    const MatX3 truth = load_truth(s, f).V;
    FrameEval fe;
    fe.sequence = seq.name;
    fe.frame = jb.frame;
    fe.label = f.label;
    fe.align_error_mm = mean_vertex_distance(reg.rigid.apply(base.V), truth_rigid.apply(base.V));
    AlignOptions refs = o.align;
    refs.mode = AlignMode::References;
    refs.max_residual_mm = 1e9;
    const AlignResult ar = align_markers(s.layout, base_markers, load_markers(s, f), refs);
    fe.align_error_refs_mm = ar.ok ? mean_vertex_distance(ar.rigid.apply(base.V), truth_rigid.apply(base.V)) : std::nan("");
    // The registered mesh in the true head frame, without any re-fit.
    const MatX3 V = in_true_head_frame(reg, f);
    const Eigen::VectorXd err = (V - truth).rowwise().norm();
    const KdTree scan_tree(truth_rigid.to_base(load_scan(s, f).V));
    std::vector<double> cov;
    double unseen = 0;
    int nu = 0;
    for (Eigen::Index i = 0; i < truth.rows(); ++i) {
      double d2;
      scan_tree.nearest(truth.row(i), &d2);
      if (d2 < 2.0 * 2.0)
        cov.push_back(err[i]);
      else {
        unseen += err[i];
        ++nu;
      }
    }
    fe.all_mean_mm = err.mean();
    fe.unseen_mean_mm = nu ? unseen / nu : 0;
    if (!cov.empty()) {
      double sum = 0;
      for (double e : cov) sum += e;
      fe.covered_mean_mm = sum / cov.size();
      std::vector<double> c2 = cov;
      std::nth_element(c2.begin(), c2.begin() + c2.size() * 95 / 100, c2.end());
      fe.covered_p95_mm = c2[c2.size() * 95 / 100];
    }
    fe.flipped_triangles = static_cast<int>(flipped_faces(reg.V, truth, base.F).size());
    fe.flipped_vs_base = static_cast<int>(flipped_faces(reg.V, base.V, base.F).size());
    fe.truth_flipped_vs_base = static_cast<int>(flipped_faces(truth, base.V, base.F).size());
    covered_all.insert(covered_all.end(), cov.begin(), cov.end());
    sum_all += err.sum();
    n_all += err.size();
    sum_unseen += unseen;
    n_unseen += nu;
    ev.frames.push_back(fe);
  }
  if (ev.frames.empty()) return ev;
  for (const auto& fe : ev.frames) {
    ev.align_mean_mm += fe.align_error_mm / ev.frames.size();
    ev.align_worst_mm = std::max(ev.align_worst_mm, fe.align_error_mm);
    ev.refs_mean_mm += fe.align_error_refs_mm / ev.frames.size();
    ev.refs_worst_mm = std::max(ev.refs_worst_mm, fe.align_error_refs_mm);
    ev.flipped_triangles += fe.flipped_triangles;
    ev.flipped_vs_base += fe.flipped_vs_base;
    ev.truth_flipped_vs_base += fe.truth_flipped_vs_base;
  }
  double sum = 0;
  for (double e : covered_all) sum += e;
  ev.covered_mean_mm = covered_all.empty() ? 0 : sum / covered_all.size();
  if (!covered_all.empty()) {
    std::nth_element(covered_all.begin(), covered_all.begin() + covered_all.size() * 95 / 100, covered_all.end());
    ev.covered_p95_mm = covered_all[covered_all.size() * 95 / 100];
  }
  ev.all_mean_mm = n_all ? sum_all / n_all : 0;
  ev.unseen_mean_mm = n_unseen ? sum_unseen / n_unseen : 0;
  return ev;
}

}  // namespace facerig
