#include "core/search/search.h"

#include <atomic>
#include <cmath>
#include <limits>
#include <locale>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"
#include "core/model/rig.h"
#include "core/parallel.h"
#include "core/register/registered.h"
#include "core/report/svg.h"

namespace facerig {

using Eigen::MatrixXd;

std::vector<std::string> group_names(const Layout& layout, uint32_t mask) {
  std::vector<std::string> out;
  for (size_t g = 0; g < layout.groups.size(); ++g)
    if (mask & (1u << g)) out.push_back(layout.groups[g].name);
  return out;
}

namespace {

// Which frames train and which test: one split of the given train and test sequences, or
// each sequence cut into `blocks` stretches of time, every stretch tested once by a model
// trained on the others.
struct Split {
  std::vector<int> train, test;
  // The training frames' dense targets as a few principal coefficients (every frame's row;
  // the test rows unused): one basis for every combination, which then fits and predicts
  // those few numbers instead of every dense coordinate.
  PrincipalOutputs out;
  MatrixXd coeffs;
};

void add_output_basis(Split& sp, const TrainingSet& ts) {
  if (sp.train.empty()) return;
  MatrixXd Y(sp.train.size(), ts.dense_targets.cols());
  for (size_t i = 0; i < sp.train.size(); ++i) Y.row(i) = ts.dense_targets.row(sp.train[i]);
  sp.out = principal_outputs(Y, 0);
  sp.coeffs = MatrixXd::Zero(ts.dense_targets.rows(), sp.out.B.cols());
  for (int i : sp.train) sp.coeffs.row(i) = (ts.dense_targets.row(i) - sp.out.mean.transpose()) * sp.out.B;
}

std::vector<Split> make_splits(const Session& s, const TrainingSet& ts, const SearchOptions& o, bool explicit_split,
                               const std::vector<std::string>& test) {
  std::vector<Split> splits;
  if (explicit_split) {
    splits.resize(1);
    for (Eigen::Index i = 0; i < ts.X.rows(); ++i) {
      const std::string& name = s.sequences[ts.frames[i].first].name;
      const bool is_test = std::find(test.begin(), test.end(), name) != test.end();
      // Training targets need every dense marker (seen, or read off a registered frame's
      // mesh); a test frame scores the ones it saw.
      if (is_test)
        splits[0].test.push_back(static_cast<int>(i));
      else if (ts.dense_targets.row(i).allFinite())
        splits[0].train.push_back(static_cast<int>(i));
    }
    return splits;
  }
  const int k = std::max(2, o.blocks);
  splits.resize(k);
  for (Eigen::Index i = 0; i < ts.X.rows(); ++i) {
    const auto [si, fi] = ts.frames[i];
    const int b = time_block(fi, static_cast<int>(s.sequences[si].frames.size()), k);
    for (int f = 0; f < k; ++f) {
      if (f == b)
        splits[f].test.push_back(static_cast<int>(i));
      else if (ts.dense_targets.row(i).allFinite())
        splits[f].train.push_back(static_cast<int>(i));
    }
  }
  return splits;
}

// E(H) of one combination of groups (eq. 8) over every split, on the frames that saw its
// markers; infinite unless every split had at least 5 of them to train on.
Combination score_combination(uint32_t mask, const Layout& L, const TrainingSet& ts, const std::vector<int>& col_of,
                              const std::vector<Split>& splits, const SearchOptions& o) {
  const int ng = static_cast<int>(L.groups.size());
  std::vector<int> cols;
  for (int g = 0; g < ng; ++g)
    if (mask & (1 << g))
      for (int m : L.groups[g].markers)
        for (int c = 0; c < 3; ++c) cols.push_back(3 * col_of[m] + c);
  auto seen = [&](int row) {
    for (int c : cols)
      if (!std::isfinite(ts.X(row, c))) return false;
    return true;
  };
  Combination c;
  c.groups = mask;
  c.points = static_cast<int>(cols.size() / 3);
  c.error_mm = std::numeric_limits<double>::infinity();  // unless enough frames saw its markers
  double sum = 0;
  long n = 0;
  bool every_split = true;
  for (const auto& sp : splits) {
    std::vector<int> use_tr, use_te;
    for (int i : sp.train)
      if (seen(i)) use_tr.push_back(i);
    for (int i : sp.test)
      if (seen(i)) use_te.push_back(i);
    c.train_frames = std::max(c.train_frames, static_cast<int>(use_tr.size()));
    c.test_frames += static_cast<int>(use_te.size());
    if (use_tr.size() < 5) {
      every_split = false;
      continue;
    }
    if (use_te.empty()) continue;
    MatrixXd Xtr(use_tr.size(), cols.size()), Ztr(use_tr.size(), sp.coeffs.cols()), Xte(use_te.size(), cols.size());
    for (size_t i = 0; i < use_tr.size(); ++i) {
      for (size_t q = 0; q < cols.size(); ++q) Xtr(i, q) = ts.X(use_tr[i], cols[q]);
      Ztr.row(i) = sp.coeffs.row(use_tr[i]);
    }
    for (size_t i = 0; i < use_te.size(); ++i)
      for (size_t q = 0; q < cols.size(); ++q) Xte(i, q) = ts.X(use_te[i], cols[q]);
    Hyper h = o.hyper;
    h.pca_rank = -1;  // the coefficients are the split's own basis already
    auto reg = make_regressor(o.method, h);
    reg->fit(Xtr, Ztr);
    const MatrixXd P = (reg->predict_all(Xte) * sp.out.B.transpose()).rowwise() + sp.out.mean.transpose();
    for (size_t i = 0; i < use_te.size(); ++i)
      for (Eigen::Index q = 0; q < P.cols() / 3; ++q) {
        const Eigen::Vector3d truth = ts.dense.row(use_te[i]).segment<3>(3 * q).transpose();
        if (!truth.allFinite()) continue;                                // a dense marker this frame missed
        sum += (P.row(i).segment<3>(3 * q).transpose() - truth).norm();  // eq. 8
        ++n;
      }
  }
  if (every_split && n) c.error_mm = sum / n;
  return c;
}

}  // namespace

SearchResult search_controls(const Session& s, const SearchOptions& o, const std::function<void(int, int)>& progress,
                             const std::atomic<bool>* cancel) {
  const Layout& L = s.layout;
  const int ng = static_cast<int>(L.groups.size());
  if (ng == 0 || ng > 16) throw Error(s.path(s.layout_file).string(), "groups", "the search needs 1 to 16 candidate groups");
  const std::string session_file = s.path("session.json").string();
  for (const auto& n : o.train)
    if (s.sequence_index(n) < 0) throw Error(session_file, "train", "no sequence '" + n + "'");
  for (const auto& n : o.test)
    if (s.sequence_index(n) < 0) throw Error(session_file, "test", "no sequence '" + n + "'");
  for (const auto& n : o.sequences)
    if (s.sequence_index(n) < 0) throw Error(session_file, "sequences", "no sequence '" + n + "'");
  const bool explicit_split = !o.train.empty() || !o.test.empty();
  std::vector<std::string> use = o.sequences;
  if (use.empty())
    for (const auto& seq : s.sequences) use.push_back(seq.name);
  std::vector<std::string> train = o.train, test = o.test;
  if (explicit_split) {
    if (test.empty()) {
      if (use.size() < 2) throw Error(session_file, "sequences", "the search needs two sequences (train and test)");
      test = {use.back()};
    }
    if (train.empty())
      for (const auto& n : use)
        if (std::find(test.begin(), test.end(), n) == test.end()) train.push_back(n);
    use = train;
    use.insert(use.end(), test.begin(), test.end());
  }

  const std::vector<int> cand = L.with_role(MarkerRole::Candidate);
  if (L.with_role(MarkerRole::Dense).empty())
    throw Error(s.path(s.layout_file).string(), "markers",
                "the layout has no dense markers: the search scores each combination by "
                "E(H) on them (eq. 8), so it cannot rank any");
  // Every frame is kept: one that misses a candidate is left out only of the combinations
  // that use it (at a 1 % miss rate a quarter of the frames miss one of 29).
  DatasetOptions d;
  d.vertices = false;
  d.use_truth = o.use_truth;
  d.keep_missing_controls = true;
  d.fill_dense_from_mesh = true;  // markers from images miss a few dense markers in most frames
  d.only = use;
  const TrainingSet ts = build_training_set(s, cand, d);
  std::vector<Split> splits = make_splits(s, ts, o, explicit_split, test);
  for (auto& sp : splits) add_output_basis(sp, ts);
  size_t min_train = ts.X.rows();
  for (const auto& sp : splits) min_train = std::min(min_train, sp.train.size());
  if (min_train < 5 || ts.X.rows() < 2) {
    Eigen::Index complete = 0;
    for (Eigen::Index i = 0; i < ts.dense_targets.rows(); ++i) complete += ts.dense_targets.row(i).allFinite();
    throw Error(s.dir.string(), "frames",
                "too few usable frames for the search: " + std::to_string(ts.X.rows()) + " frames have the candidates, " +
                    std::to_string(complete) + " of them every dense marker a training frame needs, and a fold trained on " +
                    std::to_string(min_train) + " (at least 5): capture more frames, or name the controls");
  }
  // Column of each candidate within the X matrices.
  std::vector<int> col_of(L.markers.size(), -1);
  for (size_t k = 0; k < cand.size(); ++k) col_of[cand[k]] = static_cast<int>(k);

  SearchResult res;
  res.train_frames = static_cast<int>(explicit_split ? splits[0].train.size() : min_train);
  res.test_frames = 0;
  for (const auto& sp : splits) res.test_frames += static_cast<int>(sp.test.size());
  const int total = (1 << ng) - 1;
  res.all.resize(total);
  std::atomic<int> done{0};
  parallel_for(
      total, o.jobs,
      [&](int k) {
        {
          res.all[k] = score_combination(static_cast<uint32_t>(k + 1), L, ts, col_of, splits, o);
          const int d_ = ++done;
          if (progress) progress(d_, total);
        }
      },
      cancel);
  throw_if_cancelled(cancel, "search");

  std::map<int, Combination> best;
  for (const auto& c : res.all)
    if (std::isfinite(c.error_mm) && (!best.count(c.points) || c.error_mm < best[c.points].error_mm)) best[c.points] = c;
  for (const auto& [n, c] : best) res.best_per_points.push_back(c);
  res.best =
      *std::min_element(res.all.begin(), res.all.end(), [](const Combination& a, const Combination& b) { return a.error_mm < b.error_mm; });
  res.recommended = recommend(res.best_per_points, o.tolerance, o.max_points);
  return res;
}

Combination recommend(const std::vector<Combination>& best_per_points, double tolerance, int max_points) {
  if (best_per_points.empty()) throw Error("", "search", "no combination to recommend");
  // The cap applies unless no combination fits under it (a layout of big groups).
  bool any_under = false;
  for (const auto& c : best_per_points) any_under |= max_points <= 0 || c.points <= max_points;
  auto allowed = [&](const Combination& c) { return !any_under || max_points <= 0 || c.points <= max_points; };
  double lowest = std::numeric_limits<double>::infinity();
  for (const auto& c : best_per_points)
    if (allowed(c)) lowest = std::min(lowest, c.error_mm);
  Combination pick = best_per_points[0];
  bool found = false;
  for (const auto& c : best_per_points)  // ascending by points
    if (allowed(c) && c.error_mm <= (1 + tolerance) * lowest && (!found || c.points < pick.points)) {
      pick = c;
      found = true;
    }
  return pick;
}

std::string search_csv(const Layout& layout, const SearchResult& r) {
  std::ostringstream o;
  o.imbue(std::locale::classic());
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
  return line_chart_svg("Control-point search: best E(H) for each number of points", "control points", "mean dense-marker error (mm)", x,
                        {s});
}

std::string search_fingerprint(const Session& s, const std::string& options) {
  uint64_t h = 1469598103934665603ull;  // FNV-1a, 64 bits
  auto mix = [&h](const std::string& bytes) {
    for (unsigned char c : bytes) h = (h ^ c) * 1099511628211ull;
    h = (h ^ 0xFF) * 1099511628211ull;  // a separator: "ab"+"c" is not "a"+"bc"
  };
  mix(options);
  mix(read_file_bytes(s.path("session.json")));
  std::error_code ec;
  for (const auto& q : s.sequences)
    for (size_t f = 0; f < q.frames.size(); ++f) {
      const auto r = registered_record_path(s, q.name, static_cast<int>(f));
      mix(std::filesystem::exists(r, ec) ? read_file_bytes(r) : std::string("-"));
    }
  char b[24];
  std::snprintf(b, sizeof b, "%016llx", static_cast<unsigned long long>(h));
  return b;
}

void save_search_checkpoint(const std::filesystem::path& p, const std::string& fingerprint, const std::vector<std::string>& groups) {
  const nlohmann::json j = {{"format", "facerig-search-checkpoint"}, {"fingerprint", fingerprint}, {"groups", groups}};
  write_file_atomically(p, j.dump(1) + "\n");
}

std::vector<std::string> load_search_checkpoint(const std::filesystem::path& p, const std::string& fingerprint) {
  std::error_code ec;
  if (!std::filesystem::exists(p, ec)) return {};
  try {
    const nlohmann::json j = read_json_file(p);
    if (j.value("format", "") != "facerig-search-checkpoint" || j.value("fingerprint", "") != fingerprint) return {};
    return j.value("groups", std::vector<std::string>{});
  } catch (const std::exception&) { return {}; }
}

}  // namespace facerig
