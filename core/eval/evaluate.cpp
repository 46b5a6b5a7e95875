#include "core/eval/evaluate.h"

#include <cmath>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/geom/closest.h"
#include "core/geom/kdtree.h"
#include "core/register/session_register.h"
#include "core/register/template_fit.h"
#include "core/report/svg.h"
#include "core/stats.h"

namespace facerig {

using Eigen::MatrixXd;
using Eigen::VectorXd;

static double median_of(std::vector<double> v) { return median(std::move(v), NAN); }  // NaN: nothing to measure

std::vector<double> scan_errors(const MatX3& scan, const MatX3& V, const MatX3i& F, double max_mm, int stride) {
  // Boundary triangles: those with an edge used once.
  std::map<std::pair<int, int>, int> edges;
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      edges[{std::min(a, b), std::max(a, b)}]++;
    }
  std::vector<uint8_t> boundary(F.rows(), 0);
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      if (edges[{std::min(a, b), std::max(a, b)}] == 1) boundary[f] = 1;
    }
  const MeshDistance md(V, F);
  std::vector<double> out;
  for (Eigen::Index i = 0; i < scan.rows(); i += std::max(1, stride)) {
    const auto hit = md.closest(scan.row(i));
    if (hit.face < 0 || boundary[hit.face] || hit.distance > max_mm) continue;
    out.push_back(hit.distance);
  }
  return out;
}

namespace {

Reconstruction measure(const MatX3& V, const MatX3i& F, const MatX3& scan_base, const MatX3* truth, int stride) {
  Reconstruction r;
  r.scan_median_mm = median_of(scan_errors(scan_base, V, F, 15.0, stride));
  if (truth) {
    const VectorXd e = (V - *truth).rowwise().norm();
    std::vector<double> v(e.data(), e.data() + e.size());
    r.truth_mean_mm = e.mean();
    r.truth_median_mm = median_of(v);
    std::nth_element(v.begin(), v.begin() + v.size() * 95 / 100, v.end());
    r.truth_p95_mm = v[v.size() * 95 / 100];
  }
  return r;
}

EvalSummary summarise(const std::string& label, const std::vector<const EvalFrame*>& fs) {
  EvalSummary s;
  s.label = label;
  s.frames = static_cast<int>(fs.size());
  auto agg = [&](auto get, Reconstruction& out) {
    std::vector<double> scan, tm, tmed, tp;
    for (const EvalFrame* f : fs) {
      const Reconstruction& r = get(*f);
      scan.push_back(r.scan_median_mm);
      if (std::isfinite(r.truth_mean_mm)) { tm.push_back(r.truth_mean_mm); tmed.push_back(r.truth_median_mm); tp.push_back(r.truth_p95_mm); }
    }
    out.scan_median_mm = median_of(scan);
    auto mean = [](const std::vector<double>& v) { double t = 0; for (double x : v) t += x; return v.empty() ? NAN : t / v.size(); };
    out.truth_mean_mm = mean(tm);
    out.truth_median_mm = mean(tmed);
    out.truth_p95_mm = mean(tp);
  };
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.model; }, s.model);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.biharmonic; }, s.biharmonic);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.no_motion; }, s.no_motion);
  return s;
}

void finish(EvalReport& r) {
  std::map<std::string, std::vector<const EvalFrame*>> by;
  std::vector<const EvalFrame*> all;
  for (const auto& f : r.frames) { by[f.label].push_back(&f); all.push_back(&f); }
  for (const auto& [l, v] : by) r.per_label.push_back(summarise(l, v));
  r.overall = summarise("", all);
}

}  // namespace

EvalReport evaluate_model(const RigModel& model, const Session& s, const std::vector<std::string>& sequences, const EvalOptions& o) {
  EvalReport rep;
  DatasetOptions d = o.train.data;
  d.only = sequences;
  d.vertices = false;
  const TrainingSet ts = build_training_set(s, model.controls, d);
  const Mesh base = load_base_mesh(s);
  if (base.num_vertices() != model.base.num_vertices()) throw Error(s.dir.string(), "base", "the session's base mesh is not the model's");
  // The baseline without training: biharmonic interpolation of the control displacements.
  std::vector<SurfacePoint> binding = bind_to_surface(base.V, base.F, model.control_base_positions());
  const BiharmonicInterpolator bih(base, binding);
  for (Eigen::Index i = 0; i < ts.X.rows(); ++i) {
    const auto [si, fi] = ts.frames[i];
    const Frame& f = s.sequences[si].frames[fi];
    EvalFrame ef;
    ef.sequence = s.sequences[si].name;
    ef.frame = fi;
    ef.label = f.label;
    const MatX3 scan = ts.rigid[i].to_base(load_scan(s, f).V);
    MatX3 truth;
    const bool has_truth = !f.truth.empty();
    if (has_truth) truth = load_truth(s, f).V;
    const MatX3 Vm = model.pose(ts.X.row(i).transpose());
    MarkerFrame handles = MarkerFrame::unseen(model.num_controls());
    for (int k = 0; k < model.num_controls(); ++k) {
      handles.P.row(k) = model.base_markers.P.row(model.controls[k]) + ts.X.row(i).segment<3>(3 * k);
      handles.seen[k] = 1;
    }
    const MatX3 Vb = base.V + bih.displacement(handles);
    ef.model = measure(Vm, base.F, scan, has_truth ? &truth : nullptr, o.scan_stride);
    ef.biharmonic = measure(Vb, base.F, scan, has_truth ? &truth : nullptr, o.scan_stride);
    ef.no_motion = measure(base.V, base.F, scan, has_truth ? &truth : nullptr, o.scan_stride);
    rep.frames.push_back(ef);
  }
  finish(rep);
  return rep;
}

EvalReport evaluate_cross_validation(const Session& s, const EvalOptions& o, const std::function<void(const std::string&)>& log) {
  if (s.sequences.size() < 2) throw Error(s.path("session.json").string(), "sequences", "cross validation needs at least two sequences");
  EvalReport all;
  for (const auto& seq : s.sequences) {
    if (std::find(o.train.data.exclude.begin(), o.train.data.exclude.end(), seq.name) != o.train.data.exclude.end()) continue;
    if (log) log("leaving out " + seq.name);
    TrainOptions to = o.train;
    to.data.exclude.push_back(seq.name);
    const RigModel m = train_model(s, o.controls, to);
    const EvalReport r = evaluate_model(m, s, {seq.name}, o);
    all.frames.insert(all.frames.end(), r.frames.begin(), r.frames.end());
  }
  finish(all);
  return all;
}

std::string eval_csv(const EvalReport& r) {
  std::ostringstream o;
  o << "sequence,frame,label,model_scan_median_mm,biharmonic_scan_median_mm,no_motion_scan_median_mm,"
       "model_truth_mean_mm,model_truth_median_mm,model_truth_p95_mm,biharmonic_truth_mean_mm,no_motion_truth_mean_mm\n";
  for (const auto& f : r.frames)
    o << f.sequence << "," << f.frame << ",\"" << f.label << "\"," << f.model.scan_median_mm << "," << f.biharmonic.scan_median_mm
      << "," << f.no_motion.scan_median_mm << "," << f.model.truth_mean_mm << "," << f.model.truth_median_mm << ","
      << f.model.truth_p95_mm << "," << f.biharmonic.truth_mean_mm << "," << f.no_motion.truth_mean_mm << "\n";
  return o.str();
}

std::string eval_labels_csv(const EvalReport& r) {
  std::ostringstream o;
  o << "label,frames,model_scan_median_mm,biharmonic_scan_median_mm,no_motion_scan_median_mm,model_truth_mean_mm,"
       "model_truth_median_mm,model_truth_p95_mm,biharmonic_truth_mean_mm,no_motion_truth_mean_mm\n";
  auto row = [&](const EvalSummary& s) {
    o << "\"" << (s.label.empty() ? "(all)" : s.label) << "\"," << s.frames << "," << s.model.scan_median_mm << ","
      << s.biharmonic.scan_median_mm << "," << s.no_motion.scan_median_mm << "," << s.model.truth_mean_mm << ","
      << s.model.truth_median_mm << "," << s.model.truth_p95_mm << "," << s.biharmonic.truth_mean_mm << ","
      << s.no_motion.truth_mean_mm << "\n";
  };
  for (const auto& s : r.per_label) row(s);
  row(r.overall);
  return o.str();
}

std::string eval_chart_svg(const EvalReport& r) {
  std::vector<std::string> cats;
  Series m{"model", {}}, b{"biharmonic handles", {}}, n{"no motion", {}};
  for (const auto& s : r.per_label) {
    cats.push_back(s.label);
    m.values.push_back(s.model.scan_median_mm);
    b.values.push_back(s.biharmonic.scan_median_mm);
    n.values.push_back(s.no_motion.scan_median_mm);
  }
  return bar_chart_svg("Median scan error E(t) per expression (eq. 10), leave-one-sequence-out", "median error (mm)", cats, {m, b, n});
}

}  // namespace facerig
