#include "core/register/session_register.h"

#include <chrono>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/parallel.h"

namespace facerig {

namespace fs = std::filesystem;
using nlohmann::json;

static std::string stem(int frame) {
  char b[16];
  std::snprintf(b, sizeof b, "%04d", frame);
  return b;
}

fs::path registered_mesh_path(const Session& s, const std::string& seq, int frame) {
  return s.dir / "registered" / seq / (stem(frame) + ".ply");
}
fs::path registered_record_path(const Session& s, const std::string& seq, int frame) {
  return s.dir / "registered" / seq / (stem(frame) + ".json");
}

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
    if (!(is >> a)) throw Error("", "--frames", "'" + item + "' is not a frame number or range");
    b = a;
    if (is >> dash) {
      if (dash != '-' || !(is >> b)) throw Error("", "--frames", "'" + item + "' is not a range like 0-9");
    }
    for (int f = a; f <= b; ++f)
      if (f >= 0 && f < count) out.push_back(f);
  }
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

bool has_registered(const Session& s, const std::string& seq, int frame) {
  std::error_code ec;
  return fs::exists(registered_record_path(s, seq, frame), ec) && fs::exists(registered_mesh_path(s, seq, frame), ec);
}

RegisteredFrame load_registered(const Session& s, const std::string& seq, int frame) {
  const fs::path rp = registered_record_path(s, seq, frame);
  json j;
  try {
    j = json::parse(read_file_bytes(rp));
  } catch (const json::parse_error& e) {
    throw Error(rp.string(), "", std::string("invalid JSON: ") + e.what());
  }
  if (!j.contains("rigid") || !j["rigid"].is_array() || j["rigid"].size() != 12) throw Error(rp.string(), "rigid", "missing or not 12 numbers");
  RegisteredFrame r;
  Rigid m;
  for (int k = 0; k < 12; ++k) m(k / 4, k % 4) = j["rigid"][k].get<double>();
  r.rigid = RigidTransform::from(m);
  r.V = read_mesh(registered_mesh_path(s, seq, frame)).V;
  if (j.contains("trusted_scan_vertices")) {
    r.trusted_scan.assign(r.V.rows(), 0);
    for (const auto& range : j["trusted_scan_vertices"]) {
      if (!range.is_array() || range.size() != 2) throw Error(rp.string(), "trusted_scan_vertices", "not a list of [first, last] ranges");
      const long a = range[0].get<long>(), b = range[1].get<long>();
      if (a < 0 || b < a || b >= r.V.rows()) throw Error(rp.string(), "trusted_scan_vertices", "range out of the mesh's vertices");
      std::fill(r.trusted_scan.begin() + a, r.trusted_scan.begin() + b + 1, 1);
    }
  }
  return r;
}

namespace {

struct Job {
  int seq, frame;
};

std::vector<Job> select_jobs(const Session& s, const SessionRegisterOptions& o) {
  for (const auto& name : o.sequences)
    if (s.sequence_index(name) < 0) throw Error(s.path("session.json").string(), "--sequences", "no sequence named '" + name + "'");
  std::vector<Job> jobs;
  for (size_t si = 0; si < s.sequences.size(); ++si) {
    const auto& seq = s.sequences[si];
    if (!o.sequences.empty() && std::find(o.sequences.begin(), o.sequences.end(), seq.name) == o.sequences.end()) continue;
    for (int f : parse_frame_selection(o.frames, static_cast<int>(seq.frames.size()))) jobs.push_back({static_cast<int>(si), f});
  }
  return jobs;
}

}  // namespace

SessionRegisterReport register_session(const Session& s, const SessionRegisterOptions& o,
                                       const std::function<void(int, int)>& progress, const std::atomic<bool>* cancel) {
  const Mesh base = load_base_mesh(s);
  const MarkerFrame base_markers = load_base_markers(s);
  const std::vector<Job> jobs = select_jobs(s, o);
  const int n = static_cast<int>(jobs.size());
  SessionRegisterReport report;
  report.frames.resize(n);

  // ---- rigid alignment of every selected frame (markers only: fast)
  std::vector<MarkerFrame> markers(n);
  std::vector<std::string> load_error(n);
  for (int k = 0; k < n; ++k) {
    try {
      markers[k] = load_markers(s, s.sequences[jobs[k].seq].frames[jobs[k].frame]);
    } catch (const Error& e) {
      load_error[k] = e.what();
      markers[k] = MarkerFrame::unseen(static_cast<int>(s.layout.markers.size()));
    }
  }
  auto align_all = [&](const Eigen::VectorXd& prior) {
    std::vector<AlignResult> out(n);
    for (int k = 0; k < n; ++k) {
      AlignOptions ao = o.align;
      ao.seed = o.align.seed + static_cast<uint64_t>(k);
      out[k] = align_markers(s.layout, base_markers, markers[k], ao, prior);
    }
    return out;
  };
  std::vector<AlignResult> align = align_all({});
  if (o.align.mode == AlignMode::Robust && o.learn_rigidity) {
    // Which markers stay rigid is learned from every frame of the session, whatever the
    // selection, so that registering a few frames aligns them as the whole run would.
    const int nm = static_cast<int>(s.layout.markers.size());
    std::vector<Eigen::VectorXd> rows;
    int k = 0;
    for (const auto& seq : s.sequences)
      for (const auto& f : seq.frames) {
        MarkerFrame mk;
        try {
          mk = load_markers(s, f);
        } catch (const Error&) {
          continue;  // reported per frame below when selected
        }
        AlignOptions ao = o.align;
        ao.seed = o.align.seed + static_cast<uint64_t>(k++);
        const AlignResult a = align_markers(s.layout, base_markers, mk, ao);
        if (!a.ok) continue;
        Eigen::VectorXd r = Eigen::VectorXd::Constant(nm, std::nan(""));
        for (int m = 0; m < nm; ++m)
          if (mk.seen[m]) r[m] = (a.rigid.apply(Vec3(base_markers.P.row(m))) - Vec3(mk.P.row(m))).norm();
        rows.push_back(r);
      }
    if (rows.size() >= 5) {
      Eigen::MatrixXd resid(rows.size(), nm);
      for (size_t i = 0; i < rows.size(); ++i) resid.row(i) = rows[i].transpose();
      Eigen::VectorXd prior = learn_marker_rigidity(resid);
      if ((prior.array() > 0.5).count() >= 6) {
        for (int m = 0; m < nm; ++m)
          if (prior[m] < 0.05) prior[m] = 0;  // clearly moving: left out
        align = align_all(prior);
        for (int m = 0; m < nm; ++m)
          if (prior[m] > 0.5) report.trusted_markers.push_back(s.layout.markers[m].name);
      }
    }
  }

  // Temporary files left by a killed run are debris: the finished files are whole.
  std::error_code ec;
  for (const auto& seq : s.sequences) {
    const fs::path d = s.dir / "registered" / seq.name;
    if (!fs::is_directory(d, ec)) continue;
    for (const auto& e : fs::directory_iterator(d, ec))
      if (e.path().filename().string().find(".tmp") != std::string::npos) fs::remove(e.path(), ec);
  }

  // ---- template deformation, frames in parallel
  const TemplateRegistration solver(base, base_markers, o.fit);
  const MatX3 base_N = vertex_normals(base.V, base.F);
  const KdTree base_tree(base.V);
  const bool refine = o.align.mode == AlignMode::Robust && o.refine_on_scan;
  std::mutex mu;
  int finished = 0;
  parallel_for(n, o.jobs, [&](int k) {
    const auto& seq = s.sequences[jobs[k].seq];
    const Frame& f = seq.frames[jobs[k].frame];
    FrameReport& fr = report.frames[k];
    fr.sequence = seq.name;
    fr.frame = jobs[k].frame;
    fr.label = f.label;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      if (has_registered(s, seq.name, fr.frame)) {
        const json j = json::parse(read_file_bytes(registered_record_path(s, seq.name, fr.frame)));
        fr.status = "kept";
        fr.align_residual_mm = j.value("align_residual_mm", 0.0);
        fr.trusted_markers = static_cast<int>(j.value("trusted", json::array()).size());
        fr.data_residual_mm = j.value("data_residual_mm", 0.0);
        fr.scan_residual_mm = j.value("scan_residual_mm", 0.0);
        fr.trusted_scan = j.value("trusted_scan_fraction", 0.0);
        fr.coverage = j.value("coverage", 0.0);
        fr.iterations = j.value("iterations", 0);
        fr.flipped_triangles = j.value("flipped_triangles", 0);
        fr.untangled_vertices = j.value("untangled_vertices", 0);
      } else {
        if (!load_error[k].empty()) throw Error("", "", load_error[k]);
        AlignResult a = align[k];
        if (!a.ok) throw Error(s.path(f.markers).string(), "alignment", a.error);
        const MatX3 raw = load_scan(s, f).V;
        std::vector<uint8_t> trusted_vertices;
        if (raw.rows() == 0) throw Error(s.path(f.scan).string(), "scan", "the scan is empty");
        for (Eigen::Index i = 0; i < raw.rows(); ++i)
          if (!raw.row(i).allFinite()) throw Error(s.path(f.scan).string(), "point " + std::to_string(i), "non-finite coordinate");
        if (refine) {
          const ScanRefineResult sr = refine_on_scan(base.V, base_N, base_tree, raw, a.rigid, o.scan_refine);
          if (!sr.ok) {
            char buf[96];
            std::snprintf(buf, sizeof buf, " (the markers' fit: residual %.2f mm)", a.residual_mm);
            throw Error(s.path(f.scan).string(), "alignment", sr.error + buf);
          }
          // The scan's motion must still carry the markers it started from: a scan out of
          // step with its markers (another frame, a shifted calibration) is not aligned.
          double sq = 0;
          for (int m : a.trusted) sq += (sr.rigid.apply(Vec3(base_markers.P.row(m))) - Vec3(markers[k].P.row(m))).squaredNorm();
          const double off = std::sqrt(sq / std::max<size_t>(1, a.trusted.size()));
          if (off > o.align.max_residual_mm) {
            char buf[200];
            std::snprintf(buf, sizeof buf, "the scan and the markers disagree on the head's motion: under the scan's fit the "
                          "trusted markers are %.2f mm off (limit %.2f mm)", off, o.align.max_residual_mm);
            throw Error(s.path(f.scan).string(), "alignment", buf);
          }
          a.rigid = sr.rigid;
          fr.scan_residual_mm = sr.residual_mm;
          fr.trusted_scan = sr.trusted_fraction;
          trusted_vertices = sr.trusted_vertices;
        }
        const MatX3 scan = a.rigid.to_base(raw);
        MarkerFrame mb = markers[k];
        mb.P = a.rigid.to_base(mb.P);
        const RegisterResult r = solver.fit(scan, a.rigid.to_base(Vec3(Vec3::Zero())), mb);
        Mesh out;
        out.V = r.V;
        out.F = base.F;
        MeshWriteOptions wo;
        wo.double_precision = true;
        write_mesh(registered_mesh_path(s, seq.name, fr.frame), out, wo);
        fr.status = "done";
        fr.align_residual_mm = a.residual_mm;
        fr.trusted_markers = static_cast<int>(a.trusted.size());
        fr.data_residual_mm = r.data_residual_mm;
        fr.coverage = r.coverage;
        fr.iterations = r.iterations;
        fr.flipped_triangles = r.flipped_triangles;
        fr.untangled_vertices = r.untangled;
        fr.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        json j;
        j["rigid"] = json::array();
        const Rigid m = a.rigid.matrix();
        for (int q = 0; q < 12; ++q) j["rigid"].push_back(m(q / 4, q % 4));
        j["align_mode"] = o.align.mode == AlignMode::Robust ? "robust" : "references";
        j["align_residual_mm"] = a.residual_mm;
        j["scan_residual_mm"] = fr.scan_residual_mm;
        j["trusted_scan_fraction"] = fr.trusted_scan;
        if (!trusted_vertices.empty()) {  // which parts of the head carried the alignment, as vertex ranges
          json ranges = json::array();
          for (size_t v = 0; v < trusted_vertices.size(); ++v)
            if (trusted_vertices[v] && (v == 0 || !trusted_vertices[v - 1])) {
              size_t e = v;
              while (e + 1 < trusted_vertices.size() && trusted_vertices[e + 1]) ++e;
              ranges.push_back({v, e});
            }
          j["trusted_scan_vertices"] = ranges;
        }
        j["trusted"] = json::array();
        for (int t : a.trusted) j["trusted"].push_back(s.layout.markers[t].name);
        j["data_residual_mm"] = r.data_residual_mm;
        j["coverage"] = r.coverage;
        j["iterations"] = r.iterations;
        j["flipped_triangles"] = r.flipped_triangles;
        j["untangled_vertices"] = r.untangled;
        j["scan_outliers"] = r.scan_outliers;
        j["seconds"] = fr.seconds;
        // The record last: its presence marks the frame finished.
        write_file_atomically(registered_record_path(s, seq.name, fr.frame), j.dump(1) + "\n");
      }
    } catch (const std::exception& e) {
      fr.status = "failed";
      fr.error = e.what();
    }
    std::lock_guard<std::mutex> lock(mu);
    ++finished;
    if (progress) progress(finished, n);
  }, cancel);

  std::ostringstream csv;
  csv << "sequence,frame,label,status,align_residual_mm,trusted_markers,scan_residual_mm,trusted_scan_fraction,"
         "data_residual_mm,coverage,iterations,flipped_triangles,untangled_vertices,seconds,error\n";
  for (const auto& fr : report.frames) {
    if (fr.status.empty()) continue;  // cancelled before it started
    report.done += fr.status == "done";
    report.kept += fr.status == "kept";
    report.failed += fr.status == "failed";
    std::string err = fr.error;
    std::replace(err.begin(), err.end(), '"', '\'');
    char buf[256];
    std::snprintf(buf, sizeof buf, "%.4f,%d,%.4f,%.3f,%.4f,%.4f,%d,%d,%d,%.3f,", fr.align_residual_mm, fr.trusted_markers,
                  fr.scan_residual_mm, fr.trusted_scan, fr.data_residual_mm, fr.coverage, fr.iterations, fr.flipped_triangles,
                  fr.untangled_vertices, fr.seconds);
    csv << fr.sequence << "," << fr.frame << ",\"" << fr.label << "\"," << fr.status << "," << buf << "\"" << err << "\"\n";
  }
  write_file_atomically(s.dir / "registered" / "report.csv", csv.str());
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
    const MatX3 V = truth_rigid.to_base(reg.rigid.apply(reg.V));
    const Eigen::VectorXd err = (V - truth).rowwise().norm();
    const KdTree scan_tree(truth_rigid.to_base(load_scan(s, f).V));
    std::vector<double> cov;
    double unseen = 0;
    int nu = 0;
    for (Eigen::Index i = 0; i < truth.rows(); ++i) {
      double d2;
      scan_tree.nearest(truth.row(i), &d2);
      if (d2 < 2.0 * 2.0) cov.push_back(err[i]);
      else { unseen += err[i]; ++nu; }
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
