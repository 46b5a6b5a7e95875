#include "core/search/search.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "core/model/rig.h"
#include "core/parallel.h"
#include "core/report/svg.h"

namespace facerig {

using Eigen::MatrixXd;

std::vector<std::string> group_names(const Layout& layout, uint32_t mask) {
  std::vector<std::string> out;
  for (size_t g = 0; g < layout.groups.size(); ++g)
    if (mask & (1u << g)) out.push_back(layout.groups[g].name);
  return out;
}

SearchResult search_controls(const Session& s, const SearchOptions& o, const std::function<void(int, int)>& progress,
                             const std::atomic<bool>* cancel) {
  const Layout& L = s.layout;
  const int ng = static_cast<int>(L.groups.size());
  if (ng == 0 || ng > 16) throw Error(s.path(s.layout_file).string(), "groups", "the search needs 1 to 16 candidate groups");
  std::vector<std::string> train = o.train, test = o.test;
  if (test.empty()) {
    if (s.sequences.size() < 2) throw Error(s.path("session.json").string(), "sequences", "the search needs two sequences (train and test)");
    test = {s.sequences.back().name};
  }
  for (const auto& n : train) if (s.sequence_index(n) < 0) throw Error(s.path("session.json").string(), "--train", "no sequence '" + n + "'");
  for (const auto& n : test) if (s.sequence_index(n) < 0) throw Error(s.path("session.json").string(), "--test", "no sequence '" + n + "'");
  if (train.empty())
    for (const auto& seq : s.sequences)
      if (std::find(test.begin(), test.end(), seq.name) == test.end()) train.push_back(seq.name);

  const std::vector<int> cand = L.with_role(MarkerRole::Candidate);
  if (L.with_role(MarkerRole::Dense).empty())
    throw Error(s.path(s.layout_file).string(), "markers", "the layout has no dense markers: the search scores each combination by "
                                                           "E(H) on them (eq. 8), so it cannot rank any");
  // Every frame is kept: one that misses a candidate is left out only of the combinations
  // that use it (at a 1 % miss rate a quarter of the frames miss one of 29).
  DatasetOptions d;
  d.vertices = false;
  d.use_truth = o.use_truth;
  d.keep_missing_controls = true;
  d.only = train;
  const TrainingSet tr = build_training_set(s, cand, d);
  d.only = test;
  const TrainingSet te = build_training_set(s, cand, d);
  if (tr.X.rows() < 5 || te.X.rows() < 1) throw Error(s.dir.string(), "frames", "too few usable frames for the search");
  // Training targets need every dense marker; a test frame scores the ones it saw.
  std::vector<int> rtr, rte;
  for (Eigen::Index i = 0; i < tr.dense.rows(); ++i)
    if (tr.dense.row(i).allFinite()) rtr.push_back(static_cast<int>(i));
  for (Eigen::Index i = 0; i < te.dense.rows(); ++i) rte.push_back(static_cast<int>(i));
  // Column of each candidate within the X matrices.
  std::vector<int> col_of(L.markers.size(), -1);
  for (size_t k = 0; k < cand.size(); ++k) col_of[cand[k]] = static_cast<int>(k);

  SearchResult res;
  res.train_frames = static_cast<int>(rtr.size());
  res.test_frames = static_cast<int>(rte.size());
  const int total = (1 << ng) - 1;
  res.all.resize(total);
  std::atomic<int> done{0};
  parallel_for(total, o.jobs, [&](int k) {
    {
      const int mask = k + 1;
      std::vector<int> cols;
      for (int g = 0; g < ng; ++g)
        if (mask & (1 << g))
          for (int m : L.groups[g].markers)
            for (int c = 0; c < 3; ++c) cols.push_back(3 * col_of[m] + c);
      auto seen = [&](const MatrixXd& X, int row) {
        for (int c : cols)
          if (!std::isfinite(X(row, c))) return false;
        return true;
      };
      std::vector<int> use_tr, use_te;
      for (int i : rtr) if (seen(tr.X, i)) use_tr.push_back(i);
      for (int i : rte) if (seen(te.X, i)) use_te.push_back(i);
      Combination& c = res.all[mask - 1];
      c.groups = static_cast<uint32_t>(mask);
      c.points = static_cast<int>(cols.size() / 3);
      c.train_frames = static_cast<int>(use_tr.size());
      c.test_frames = static_cast<int>(use_te.size());
      c.error_mm = std::numeric_limits<double>::infinity();  // unless enough frames saw its markers
      if (use_tr.size() >= 5 && !use_te.empty()) {
        MatrixXd Xtr(use_tr.size(), cols.size()), Ytr(use_tr.size(), tr.dense.cols()), Xte(use_te.size(), cols.size());
        for (size_t i = 0; i < use_tr.size(); ++i) {
          for (size_t q = 0; q < cols.size(); ++q) Xtr(i, q) = tr.X(use_tr[i], cols[q]);
          Ytr.row(i) = tr.dense.row(use_tr[i]);
        }
        for (size_t i = 0; i < use_te.size(); ++i)
          for (size_t q = 0; q < cols.size(); ++q) Xte(i, q) = te.X(use_te[i], cols[q]);
        auto reg = make_regressor(o.method, o.hyper);
        reg->fit(Xtr, Ytr);
        const MatrixXd P = reg->predict_all(Xte);
        double sum = 0;
        long n = 0;
        for (size_t i = 0; i < use_te.size(); ++i)
          for (Eigen::Index q = 0; q < P.cols() / 3; ++q) {
            const Eigen::Vector3d truth = te.dense.row(use_te[i]).segment<3>(3 * q).transpose();
            if (!truth.allFinite()) continue;  // a dense marker this frame missed
            sum += (P.row(i).segment<3>(3 * q).transpose() - truth).norm();  // eq. 8
            ++n;
          }
        if (n) c.error_mm = sum / n;
      }
      const int d_ = ++done;
      if (progress) progress(d_, total);
    }
  }, cancel);
  if (cancel && *cancel) throw Error("", "search", "cancelled");

  std::map<int, Combination> best;
  for (const auto& c : res.all)
    if (std::isfinite(c.error_mm) && (!best.count(c.points) || c.error_mm < best[c.points].error_mm)) best[c.points] = c;
  for (const auto& [n, c] : best) res.best_per_points.push_back(c);
  res.best = *std::min_element(res.all.begin(), res.all.end(), [](const Combination& a, const Combination& b) { return a.error_mm < b.error_mm; });
  res.recommended = recommend(res.best_per_points, o.tolerance);
  return res;
}

Combination recommend(const std::vector<Combination>& best_per_points, double tolerance) {
  if (best_per_points.empty()) throw Error("", "search", "no combination to recommend");
  double lowest = best_per_points[0].error_mm;
  for (const auto& c : best_per_points) lowest = std::min(lowest, c.error_mm);
  Combination pick = best_per_points[0];
  bool found = false;
  for (const auto& c : best_per_points)  // ascending by points
    if (c.error_mm <= (1 + tolerance) * lowest && (!found || c.points < pick.points)) { pick = c; found = true; }
  return pick;
}

std::string search_csv(const Layout& layout, const SearchResult& r) {
  std::ostringstream o;
  o << "mask,points,error_mm,groups\n";
  for (const auto& c : r.all) {
    o << c.groups << "," << c.points << "," << c.error_mm << ",\"";
    const auto names = group_names(layout, c.groups);
    for (size_t i = 0; i < names.size(); ++i) o << (i ? " " : "") << names[i];
    o << "\"\n";
  }
  return o.str();
}

std::string search_chart_svg(const SearchResult& r) {
  std::vector<double> x;
  Series s{"best combination", {}};
  for (const auto& c : r.best_per_points) {
    x.push_back(c.points);
    s.values.push_back(c.error_mm);
  }
  return line_chart_svg("Control-point search: best E(H) for each number of points", "control points",
                        "mean dense-marker error (mm)", x, {s});
}

}  // namespace facerig
