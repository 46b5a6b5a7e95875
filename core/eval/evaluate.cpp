#include "core/eval/evaluate.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <locale>
#include <map>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "core/strings.h"
#include "core/geom/biharmonic.h"
#include "core/geom/closest.h"
#include "core/geom/kdtree.h"
#include "core/parallel.h"
#include "core/register/registered.h"
#include "core/register/session_register.h"
#include "core/report/svg.h"
#include "core/stats.h"

namespace facerig {

using Eigen::MatrixXd;
using Eigen::VectorXd;

static double median_of(std::vector<double> v) { return median(std::move(v), NAN); }  // NaN: nothing to measure

namespace {

// Faces with an edge that no other face shares: the mesh's border, where a scan point past
// the edge would find its closest point and count as an error that is not one.
std::vector<uint8_t> boundary_faces(const MatX3i& F) {
  std::vector<std::array<int, 3>> edges;  // (low vertex, high vertex, face)
  edges.reserve(3 * F.rows());
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = F(f, k), b = F(f, (k + 1) % 3);
      edges.push_back({std::min(a, b), std::max(a, b), static_cast<int>(f)});
    }
  std::sort(edges.begin(), edges.end());
  std::vector<uint8_t> boundary(F.rows(), 0);
  for (size_t i = 0; i < edges.size();) {
    size_t j = i;
    while (j < edges.size() && edges[j][0] == edges[i][0] && edges[j][1] == edges[i][1]) ++j;
    if (j - i == 1) boundary[edges[i][2]] = 1;
    i = j;
  }
  return boundary;
}

std::vector<double> scan_errors_off(const MatX3& scan, const MatX3& V, const MatX3i& F, const std::vector<uint8_t>& boundary, double max_mm,
                                    int stride) {
  const MeshDistance md(V, F);
  std::vector<double> out;
  for (Eigen::Index i = 0; i < scan.rows(); i += std::max(1, stride)) {
    const auto hit = md.closest(scan.row(i));
    if (hit.face < 0 || boundary[hit.face] || hit.distance > max_mm) continue;
    out.push_back(hit.distance);
  }
  return out;
}

}  // namespace

std::vector<double> scan_errors(const MatX3& scan, const MatX3& V, const MatX3i& F, double max_mm, int stride) {
  return scan_errors_off(scan, V, F, boundary_faces(F), max_mm, stride);
}

namespace {

Reconstruction measure(const MatX3& V, const MatX3i& F, const std::vector<uint8_t>& boundary, const MatX3& scan_base, const MatX3* truth,
                       int stride) {
  Reconstruction r;
  r.scan_median_mm = median_of(scan_errors_off(scan_base, V, F, boundary, 15.0, stride));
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
      if (std::isfinite(r.truth_mean_mm)) {
        tm.push_back(r.truth_mean_mm);
        tmed.push_back(r.truth_median_mm);
        tp.push_back(r.truth_p95_mm);
      }
    }
    out.scan_median_mm = median_of(scan);
    auto mean = [](const std::vector<double>& v) {
      double t = 0;
      for (double x : v) t += x;
      return v.empty() ? NAN : t / v.size();
    };
    out.truth_mean_mm = mean(tm);
    out.truth_median_mm = mean(tmed);
    out.truth_p95_mm = mean(tp);
  };
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.model; }, s.model);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.biharmonic; }, s.biharmonic);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.no_motion; }, s.no_motion);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.at_rest; }, s.at_rest);
  agg([](const EvalFrame& f) -> const Reconstruction& { return f.all_given; }, s.all_given);
  return s;
}

// The mean over frames of each region's mean error, for the model, the baselines and the
// frames' own registration (over the frames that have one).
RegionSummary summarise_region(const std::vector<EvalFrame>& frames, const std::string& name, int vertices, size_t g, size_t regions) {
  RegionSummary rs;
  rs.name = name;
  rs.vertices = vertices;
  double m = 0, b = 0, n = 0, reg = 0;
  int cnt = 0, nreg = 0;
  for (const auto& f : frames) {
    if (f.model_region.size() != regions) continue;
    m += f.model_region[g];
    b += f.biharmonic_region[g];
    n += f.no_motion_region[g];
    ++cnt;
    if (f.registration_region.size() == regions) {
      reg += f.registration_region[g];
      ++nreg;
    }
  }
  if (cnt) {
    rs.model_mm = m / cnt;
    rs.biharmonic_mm = b / cnt;
    rs.no_motion_mm = n / cnt;
  }
  if (nreg) rs.registration_mm = reg / nreg;
  return rs;
}

void finish(EvalReport& r, const HeadRegions& hr) {
  std::map<std::string, std::vector<const EvalFrame*>> by;
  std::vector<const EvalFrame*> all;
  double reg = 0;
  r.registered_frames = 0;
  for (const auto& f : r.frames) {
    by[f.label].push_back(&f);
    all.push_back(&f);
    if (std::isfinite(f.registration_mm)) {
      reg += f.registration_mm;
      ++r.registered_frames;
    }
  }
  if (r.registered_frames) r.registration_mm = reg / r.registered_frames;
  for (const auto& [l, v] : by) r.per_label.push_back(summarise(l, v));
  r.overall = summarise("", all);
  for (size_t g = 0; g < hr.names.size(); ++g)
    r.per_region.push_back(summarise_region(r.frames, hr.names[g], static_cast<int>(hr.members[g].size()), g, hr.names.size()));
}

std::vector<double> region_means(const MatX3& V, const MatX3& truth, const HeadRegions& hr) {
  const VectorXd err = (V - truth).rowwise().norm();
  std::vector<double> out(hr.names.size(), NAN);
  for (size_t g = 0; g < hr.members.size(); ++g) {
    if (hr.members[g].empty()) continue;
    double sum = 0;
    for (int v : hr.members[g]) sum += err[v];
    out[g] = sum / hr.members[g].size();
  }
  return out;
}

// Mean position of the seen base markers of the groups acting any of `aus`; false if none.
bool groups_centre(const Layout& layout, const MarkerFrame& bm, const std::vector<std::string>& aus, Vec3& centre) {
  centre.setZero();
  int n = 0;
  for (const auto& g : layout.groups) {
    const bool acts = std::any_of(g.action_units.begin(), g.action_units.end(),
                                  [&](const std::string& au) { return std::find(aus.begin(), aus.end(), au) != aus.end(); });
    if (!acts) continue;
    for (int m : g.markers)
      if (m < static_cast<int>(bm.seen.size()) && bm.seen[m]) {
        centre += Vec3(bm.P.row(m));
        ++n;
      }
  }
  if (n) centre /= n;
  return n > 0;
}

// Adds the three regions "top third", "middle third", "bottom third" (see HeadRegions).
void add_thirds(HeadRegions& hr, const Mesh& base, const Layout& layout, const MarkerFrame& bm) {
  const Vec3 up = head_up(layout, bm);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (Eigen::Index m = 0; m < bm.P.rows(); ++m)
    if (m < static_cast<Eigen::Index>(bm.seen.size()) && bm.seen[m]) {
      const double h = up.dot(Vec3(bm.P.row(m)));
      lo = std::min(lo, h);
      hi = std::max(hi, h);
    }
  if (!(hi > lo)) {  // no markers: the mesh's own extent
    const Eigen::VectorXd h = base.V * up;
    lo = h.minCoeff();
    hi = h.maxCoeff();
  }
  const size_t first = hr.names.size();
  hr.names.insert(hr.names.end(), {"top third", "middle third", "bottom third"});
  hr.members.resize(first + 3);
  for (int v = 0; v < base.num_vertices(); ++v) {
    const double t = (up.dot(Vec3(base.V.row(v))) - lo) / std::max(1e-9, hi - lo);
    const int third = t >= 2.0 / 3 ? 0 : t >= 1.0 / 3 ? 1 : 2;
    hr.members[first + third].push_back(v);
  }
}

}  // namespace

Vec3 head_up(const Layout& layout, const MarkerFrame& bm) {
  Vec3 brows, jaw;
  if (groups_centre(layout, bm, {"AU1", "AU2", "AU4"}, brows) && groups_centre(layout, bm, {"AU17", "AU26", "AU27"}, jaw) &&
      (brows - jaw).norm() > 1e-6)
    return (brows - jaw).normalized();
  return Vec3::UnitY();
}

HeadRegions head_regions(const Mesh& base, const Layout& layout, const MarkerFrame& bm) {
  HeadRegions hr;
  std::vector<int> group_region(layout.groups.size(), -1);
  const int around = 0, beyond = 1;
  hr.names = {"around the face", "beyond the face"};
  for (size_t g = 0; g < layout.groups.size(); ++g) {
    group_region[g] = static_cast<int>(hr.names.size());
    hr.names.push_back(layout.groups[g].name);
  }
  hr.members.resize(hr.names.size());
  std::vector<int> candidate_group(layout.markers.size(), -1);
  for (size_t g = 0; g < layout.groups.size(); ++g)
    for (int m : layout.groups[g].markers) candidate_group[m] = static_cast<int>(g);
  const Eigen::VectorXd nearest = distance_to_markers(base.V, bm);  // the same distance the model's reach uses
  for (int v = 0; v < base.num_vertices(); ++v) {
    const Vec3 p = base.V.row(v);
    const double dmin = nearest[v];
    double dcand = std::numeric_limits<double>::infinity();
    int gbest = -1;
    for (size_t m = 0; m < layout.markers.size(); ++m) {
      if (m >= bm.seen.size() || !bm.seen[m] || candidate_group[m] < 0) continue;
      const double d = (Vec3(bm.P.row(m)) - p).norm();
      if (d < dcand) {
        dcand = d;
        gbest = candidate_group[m];
      }
    }
    const int region = dmin <= 20.0 && gbest >= 0 ? group_region[gbest] : dmin <= 60.0 ? around : beyond;
    hr.members[region].push_back(v);
  }
  add_thirds(hr, base, layout, bm);
  return hr;
}

std::vector<std::string> training_overlap(const RigModel& model, const Session& s, const std::vector<std::string>& sequences) {
  std::vector<std::string> out;
  if (model.train_sequences.empty()) return out;
  const Mesh base = load_base_mesh(s);
  const bool same_person = base.num_vertices() == model.base.num_vertices() && (base.V - model.base.V).cwiseAbs().maxCoeff() < 1e-4;
  if (!same_person) return out;
  for (const auto& q : sequences)
    if (std::find(model.train_sequences.begin(), model.train_sequences.end(), q) != model.train_sequences.end()) out.push_back(q);
  return out;
}

namespace {

// What evaluating one frame gives: its figures, or why it could not be posed; and the
// posing's warning, if any.
struct FrameOutcome {
  std::optional<EvalFrame> frame;
  std::string unposable, flagged;
};

// Everything one frame's evaluation reads, shared by every frame.
struct EvalContext {
  const RigModel& model;
  const Session& s;
  const EvalOptions& o;
  const HeadRegions& hr;
  const BiharmonicInterpolator& bih;
  const std::vector<uint8_t>& boundary;
};

// prior: completes the controls not given instead of the model's (EvalOptions::own_take_prior).
FrameOutcome evaluate_frame(const EvalContext& c, const std::string& q, int fi, const ControlPrior* prior) {
  const RigModel& model = c.model;
  const Frame& f = c.s.sequences[c.s.sequence_index(q)].frames[fi];
  FrameOutcome out;
  MarkerPose p, rest, all;
  const MarkerFrame mk = load_markers(c.s, f);
  try {
    p = c.o.only.empty() ? model.pose_markers(mk) : model.pose_markers_given(mk, c.o.only, true, prior);
    if (!c.o.only.empty()) {
      rest = model.pose_markers_given(mk, c.o.only, false);
      all = model.pose_markers(mk);
    }
  } catch (const Error& e) {
    if (e.field() == "prior") throw;  // the model's, not the frame's
    out.unposable = q + " " + std::to_string(fi) + ": " + e.reason();
    return out;
  }
  if (!p.warning.empty()) out.flagged = q + " " + std::to_string(fi) + ": " + p.warning;
  EvalFrame ef;
  ef.sequence = q;
  ef.frame = fi;
  ef.label = f.label;
  const MatX3 scan = p.rigid.to_base(load_scan(c.s, f).V);
  MatX3 truth;
  const bool has_truth = !f.truth.empty();
  if (has_truth) truth = load_truth(c.s, f).V;
  MarkerFrame handles = MarkerFrame::unseen(model.num_controls());
  for (int k = 0; k < model.num_controls(); ++k) {
    handles.P.row(k) = model.base_markers.P.row(model.controls[k]) + p.d.segment<3>(3 * k).transpose();
    handles.seen[k] = 1;
  }
  const MatX3 Vb = model.base.V + c.bih.displacement(handles);
  const MatX3* t = has_truth ? &truth : nullptr;
  const MatX3i& F = model.base.F;
  const int stride = c.o.scan_stride;
  ef.model = measure(p.V, F, c.boundary, scan, t, stride);
  ef.biharmonic = measure(Vb, F, c.boundary, scan, t, stride);
  ef.no_motion = measure(model.base.V, F, c.boundary, scan, t, stride);
  if (!c.o.only.empty()) {
    ef.at_rest = measure(rest.V, F, c.boundary, scan, t, stride);
    ef.all_given = measure(all.V, F, c.boundary, scan, t, stride);
    ef.completed_d = p.d;
    ef.markers_d = all.d;
  }
  if (has_truth) {
    ef.model_region = region_means(p.V, truth, c.hr);
    ef.biharmonic_region = region_means(Vb, truth, c.hr);
    ef.no_motion_region = region_means(model.base.V, truth, c.hr);
    if (has_registered(c.s, q, fi)) {
      const RegisteredFrame reg = load_registered(c.s, q, fi);
      const MatX3 Vr = in_true_head_frame(reg, f);  // as register-eval measures it
      if (Vr.rows() == truth.rows()) {
        ef.registration_mm = (Vr - truth).rowwise().norm().mean();
        ef.registration_region = region_means(Vr, truth, c.hr);
      }
    }
  }
  out.frame = std::move(ef);
  return out;
}

using FrameList = std::vector<std::pair<std::string, int>>;

// EvalOptions::own_take_prior: per frame of todo, the model's prior family learnt on the
// other frames of its take, from the controls every marker gives (as posing reads them).
// A frame that cannot be posed is left out of its take's samples.
std::vector<ControlPrior> own_take_priors(const RigModel& model, const Session& s, const FrameList& todo, const EvalOptions& o) {
  if (model.prior.empty()) model.complete(ControlConstraints{});  // the model's error: no family to learn
  std::vector<VectorXd> d(todo.size());
  parallel_for(
      static_cast<int>(todo.size()), o.train.threads,
      [&](int k) {
        const auto& [q, fi] = todo[k];
        try {
          d[k] = model.pose_markers(load_markers(s, s.sequences[s.sequence_index(q)].frames[fi])).d;
        } catch (const Error&) {
          d[k].resize(0);  // not posable: evaluate_frame says why
        }
      },
      o.train.cancel);
  throw_if_cancelled(o.train.cancel, "evaluation");
  PriorParams params = model.prior.params();
  params.quiet_3d = params.quiet_plane = params.untold_3d = params.untold_plane = {};  // what the training takes said
  params.untold_pair_3d = params.untold_pair_plane = {};
  std::vector<ControlPrior> out(todo.size());
  for (size_t k = 0; k < todo.size(); ++k) {
    std::vector<size_t> rows;
    for (size_t j = 0; j < todo.size(); ++j)
      if (j != k && todo[j].first == todo[k].first && d[j].size() > 0) rows.push_back(j);
    if (rows.empty()) continue;  // a take of one frame: nothing to learn, the model's prior
    MatrixXd X(static_cast<Eigen::Index>(rows.size()), d[rows[0]].size());
    for (size_t r = 0; r < rows.size(); ++r) X.row(static_cast<Eigen::Index>(r)) = d[rows[r]].transpose();
    out[k] = ControlPrior(std::move(X), params);
  }
  return out;
}

}  // namespace

EvalReport evaluate_model(const RigModel& model, const Session& s, const std::vector<std::string>& sequences, const EvalOptions& o) {
  for (const auto& q : sequences)
    if (s.sequence_index(q) < 0) throw Error(s.path("session.json").string(), "sequences", "no sequence named '" + q + "'");
  const auto overlap = training_overlap(model, s, sequences);
  if (!overlap.empty() && !o.allow_training_data)
    throw Error(s.path("session.json").string(), "sequences",
                "the model was trained on " + join(overlap, ", ") + ": an evaluation there measures recall, not how it holds on new takes");
  const Mesh base = load_base_mesh(s);
  if (base.num_vertices() != model.base.num_vertices()) throw Error(s.dir.string(), "base", "the session's base mesh is not the model's");
  const HeadRegions hr = head_regions(model.base, model.layout, model.base_markers);
  // The baseline without training: biharmonic interpolation of the control displacements.
  const std::vector<SurfacePoint> binding = bind_to_surface(model.base.V, model.base.F, model.control_base_positions());
  const BiharmonicInterpolator bih(model.base, binding);
  const std::vector<uint8_t> boundary = boundary_faces(model.base.F);
  const EvalContext ctx{model, s, o, hr, bih, boundary};
  FrameList todo;
  for (const auto& q : sequences)
    for (size_t fi = 0; fi < s.sequences[s.sequence_index(q)].frames.size(); ++fi) todo.emplace_back(q, static_cast<int>(fi));
  const std::vector<ControlPrior> own =
      o.own_take_prior && !o.only.empty() ? own_take_priors(model, s, todo, o) : std::vector<ControlPrior>{};
  // Frames in parallel, kept in order: the same report on any number of threads.
  std::vector<FrameOutcome> outcomes(todo.size());
  parallel_for(
      static_cast<int>(todo.size()), o.train.threads,
      [&](int k) {
        const ControlPrior* prior = own.empty() || own[k].empty() ? nullptr : &own[k];
        outcomes[k] = evaluate_frame(ctx, todo[k].first, todo[k].second, prior);
      },
      o.train.cancel);
  throw_if_cancelled(o.train.cancel, "evaluation");
  EvalReport rep;
  for (auto& oc : outcomes) {
    if (!oc.unposable.empty()) rep.unposable.push_back(oc.unposable);
    if (!oc.flagged.empty()) rep.flagged.push_back(oc.flagged);
    if (oc.frame) rep.frames.push_back(std::move(*oc.frame));
  }
  finish(rep, hr);
  rep.only = !o.only.empty();
  if (rep.only) {
    rep.given_axes.assign(model.controls.size(), 0);
    for (const GivenAxes& g : o.only)
      if (g.control >= 0 && g.control < model.num_controls()) rep.given_axes[g.control] |= g.axes;
    for (int c : model.controls) rep.control_names.push_back(model.layout.markers[c].name);
  }
  return rep;
}

namespace {

std::string describe_fold(const RigModel& m) {
  std::vector<std::string> names;
  for (int c : m.controls) names.push_back(m.layout.markers[c].name);
  char buf[160];
  std::snprintf(buf, sizeof buf, "; C %.3g, epsilon %.3g, gamma %.3g", m.hyper.C, m.hyper.epsilon, m.hyper.gamma);
  return "trained on " + join(m.train_sequences, ",") + "; " + std::to_string(m.controls.size()) + " controls: " + join(names, " ") + buf;
}

}  // namespace

EvalReport evaluate_cross_validation(const Session& s, const EvalOptions& o, const std::function<void(const std::string&)>& log) {
  if (s.sequences.size() < 2) throw Error(s.path("session.json").string(), "sequences", "cross validation needs at least two sequences");
  auto excluded = [&](const std::string& q) {
    return std::find(o.train.data.exclude.begin(), o.train.data.exclude.end(), q) != o.train.data.exclude.end();
  };
  EvalReport all;
  HeadRegions hr;
  for (const auto& seq : s.sequences) {
    if (excluded(seq.name)) continue;
    if (log) log("leaving out " + seq.name);
    TrainOptions to = o.train;
    to.data.exclude.push_back(seq.name);
    std::vector<int> controls = o.controls;
    require_training_frames(s, to.data);  // before the fold's search
    if (o.choose_controls) {
      SearchOptions so = o.search;
      so.use_truth = o.train.data.use_truth;
      so.train.clear();
      so.test.clear();
      so.sequences.clear();
      for (const auto& other : s.sequences)
        if (other.name != seq.name && !excluded(other.name)) so.sequences.push_back(other.name);
      const SearchResult sr = search_controls(s, so, {}, o.train.cancel);
      controls = controls_from_groups(s.layout, group_names(s.layout, sr.recommended.groups));
    }
    const RigModel m = train_model(s, controls, to);
    all.folds.push_back(seq.name + ": " + describe_fold(m));
    if (log) log("  " + all.folds.back());
    EvalReport r = evaluate_model(m, s, {seq.name}, o);
    all.frames.insert(all.frames.end(), r.frames.begin(), r.frames.end());
    all.unposable.insert(all.unposable.end(), r.unposable.begin(), r.unposable.end());
    all.flagged.insert(all.flagged.end(), r.flagged.begin(), r.flagged.end());
    if (hr.names.empty()) hr = head_regions(m.base, m.layout, m.base_markers);
  }
  finish(all, hr);
  return all;
}

std::string eval_csv(const EvalReport& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "sequence,frame,label,model_scan_median_mm,biharmonic_scan_median_mm,no_motion_scan_median_mm,"
       "model_truth_mean_mm,model_truth_median_mm,model_truth_p95_mm,biharmonic_truth_mean_mm,no_motion_truth_mean_mm\n";
  for (const auto& f : r.frames)
    o << f.sequence << "," << f.frame << ",\"" << f.label << "\"," << f.model.scan_median_mm << "," << f.biharmonic.scan_median_mm << ","
      << f.no_motion.scan_median_mm << "," << f.model.truth_mean_mm << "," << f.model.truth_median_mm << "," << f.model.truth_p95_mm << ","
      << f.biharmonic.truth_mean_mm << "," << f.no_motion.truth_mean_mm << "\n";
  return o.str();
}

std::string eval_labels_csv(const EvalReport& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "label,frames,model_scan_median_mm,biharmonic_scan_median_mm,no_motion_scan_median_mm,model_truth_mean_mm,"
       "model_truth_median_mm,model_truth_p95_mm,biharmonic_truth_mean_mm,no_motion_truth_mean_mm"
    << (r.only ? ",at_rest_truth_mean_mm,all_given_truth_mean_mm,at_rest_scan_median_mm,all_given_scan_median_mm" : "") << "\n";
  auto row = [&](const EvalSummary& s) {
    o << "\"" << (s.label.empty() ? "(all)" : s.label) << "\"," << s.frames << "," << s.model.scan_median_mm << ","
      << s.biharmonic.scan_median_mm << "," << s.no_motion.scan_median_mm << "," << s.model.truth_mean_mm << "," << s.model.truth_median_mm
      << "," << s.model.truth_p95_mm << "," << s.biharmonic.truth_mean_mm << "," << s.no_motion.truth_mean_mm;
    if (r.only)
      o << "," << s.at_rest.truth_mean_mm << "," << s.all_given.truth_mean_mm << "," << s.at_rest.scan_median_mm << ","
        << s.all_given.scan_median_mm;
    o << "\n";
  };
  for (const auto& s : r.per_label) row(s);
  row(r.overall);
  return o.str();
}

std::string eval_regions_csv(const EvalReport& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "region,vertices,model_truth_mean_mm,biharmonic_truth_mean_mm,no_motion_truth_mean_mm,registration_truth_mean_mm\n";
  for (const auto& g : r.per_region)
    o << "\"" << g.name << "\"," << g.vertices << "," << g.model_mm << "," << g.biharmonic_mm << "," << g.no_motion_mm << ","
      << g.registration_mm << "\n";
  return o.str();
}

std::string eval_controls_csv(const EvalReport& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
  o << "sequence,frame,label,control,given,completed_x_mm,completed_y_mm,completed_z_mm,markers_x_mm,markers_y_mm,markers_z_mm,"
       "difference_mm\n";
  for (const auto& f : r.frames) {
    if (f.completed_d.size() != 3 * static_cast<Eigen::Index>(r.control_names.size()) || f.markers_d.size() != f.completed_d.size())
      continue;
    for (size_t k = 0; k < r.control_names.size(); ++k) {
      std::string axes;
      for (int a = 0; a < 3; ++a)
        if (r.given_axes[k] & (1 << a)) axes += "xyz"[a];
      const Eigen::Vector3d c = f.completed_d.segment<3>(3 * static_cast<Eigen::Index>(k));
      const Eigen::Vector3d m = f.markers_d.segment<3>(3 * static_cast<Eigen::Index>(k));
      o << f.sequence << "," << f.frame << ",\"" << f.label << "\"," << r.control_names[k] << "," << axes << "," << c.x() << "," << c.y()
        << "," << c.z() << "," << m.x() << "," << m.y() << "," << m.z() << "," << (c - m).norm() << "\n";
    }
  }
  return o.str();
}

std::string eval_chart_svg(const EvalReport& r) {
  // Vertex error to the truth where there is one (synthetic sessions), else E(t).
  const bool truth = std::isfinite(r.overall.model.truth_mean_mm);
  std::vector<std::string> cats;
  Series m{"model", {}}, b{"biharmonic handles", {}}, n{"no motion", {}};
  for (const auto& s : r.per_label) {
    cats.push_back(s.label);
    m.values.push_back(truth ? s.model.truth_mean_mm : s.model.scan_median_mm);
    b.values.push_back(truth ? s.biharmonic.truth_mean_mm : s.biharmonic.scan_median_mm);
    n.values.push_back(truth ? s.no_motion.truth_mean_mm : s.no_motion.scan_median_mm);
  }
  if (truth)
    return bar_chart_svg("Mean vertex error to the truth per expression, as facerig pose reconstructs", "mean error (mm)", cats, {m, b, n});
  return bar_chart_svg("Median scan error E(t) per expression (eq. 10), as facerig pose reconstructs", "median error (mm)", cats,
                       {m, b, n});
}

}  // namespace facerig
