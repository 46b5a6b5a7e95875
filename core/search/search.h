// Choosing the control points (paper section 4.4): every non-empty combination of the
// layout's candidate groups (2^9 - 1 = 511) scored by E(H), eq. 8, on the dense markers,
// trained on some frames and tested on others.
#pragma once
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "core/io/session.h"
#include "core/model/regressor.h"

namespace facerig {

struct SearchOptions {
  // Which frames train and which test: with train or test given, those sequences (test
  // default: the last; train default: the rest), the paper's split. Otherwise every
  // sequence of `sequences` (default: all) is cut into `blocks` stretches of time and each
  // stretch is tested by a model trained on the others, so that every kind of expression
  // is both trained and tested.
  std::vector<std::string> train, test;
  std::vector<std::string> sequences;
  int blocks = 5;
  Method method = Method::Krr;  // closed form: the whole search in seconds
  Hyper hyper;                  // γ: median heuristic per combination
  int jobs = 0;                 // threads (0 = all cores)
  bool use_truth = false;       // rigid motion from the truth (else registration or markers)
  double tolerance = 0.05;      // recommend the fewest points within this share of the best E(H)
  int max_points = 8;           // ... among combinations of at most this many (the paper's 8 handles; 0: any)
};

struct Combination {
  uint32_t groups = 0;                    // bit g set: layout group g used
  int points = 0;                         // control points in the combination
  double error_mm = 0;                    // E(H) per dense marker and test frame (mean distance, mm)
  int train_frames = 0, test_frames = 0;  // frames that had every marker of the combination
};

struct SearchResult {
  std::vector<Combination> all;              // every combination, in mask order
  std::vector<Combination> best_per_points;  // the best for each number of points, ascending
  Combination recommended;                   // the fewest points within the tolerance of the best
  Combination best;                          // the lowest error overall
  int train_frames = 0, test_frames = 0;     // frames in the training and test sequences (a
                                             // combination uses those where its markers were seen)
};

// The paper's trade-off: of the best combination for each number of points, the one with
// the fewest points whose E(H) is within `tolerance` (a share) of the lowest; with
// max_points > 0 only combinations of at most that many points count (unless none has
// so few, then all do).
Combination recommend(const std::vector<Combination>& best_per_points, double tolerance, int max_points = 0);

// cancel: checked between combinations; a cancelled search throws Error("cancelled").
SearchResult search_controls(const Session& s, const SearchOptions& opts = {}, const std::function<void(int, int)>& progress = {},
                             const std::atomic<bool>* cancel = nullptr);

std::vector<std::string> group_names(const Layout& layout, uint32_t mask);

// A finished search kept on disk so that a killed `train --controls auto` resumes after it.
// The fingerprint covers what the search result depends on: session.json, every frame's
// registration record (rewritten whenever the frame is registered again) and `options`
// (the caller's description of the search options). A checkpoint whose fingerprint
// differs is ignored.
std::string search_fingerprint(const Session& s, const std::string& options);
void save_search_checkpoint(const std::filesystem::path& p, const std::string& fingerprint, const std::vector<std::string>& groups);
// The groups of a matching checkpoint; empty when there is none, it does not match or
// it cannot be read.
std::vector<std::string> load_search_checkpoint(const std::filesystem::path& p, const std::string& fingerprint);

// CSV of every combination and an SVG chart of the best error against number of points.
std::string search_csv(const Layout& layout, const SearchResult& r);
std::string search_chart_svg(const SearchResult& r);

}  // namespace facerig
