#include "core/capture/markers_from_images.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <locale>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <thread>

#include <opencv2/imgproc.hpp>

#include "core/align/global_fit.h"
#include "core/error.h"
#include "core/geom/kdtree.h"
#include "core/io/mesh_io.h"
#include "core/parallel.h"
#include "core/stats.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;

namespace {
constexpr double kFirstGateMm = 1.5;  // tracking's first, tight gate
}  // namespace

CameraImages camera_images(const Session& s) {
  CameraImages c;
  const std::string file = s.path("session.json").string();
  if (!s.extra.contains("camera_images")) return c;
  const auto& j = s.extra["camera_images"];
  if (!j.is_object()) throw Error(file, "camera_images", "must be an object");
  c.version = j.value("version", 0);
  if (c.version < 1) throw Error(file, "camera_images.version", "missing or not a positive number");
  if (c.version > kCameraImagesVersion)
    throw Error(
        file, "camera_images.version",
        "version " + std::to_string(c.version) + " is newer than this facerig reads (" + std::to_string(kCameraImagesVersion) + ")");
  if (!j.contains("rig") || !j["rig"].is_string()) throw Error(file, "camera_images.rig", "missing: the rig file");
  c.rig = j["rig"].get<std::string>();
  if (!j.contains("cameras") || !j["cameras"].is_array() || j["cameras"].empty())
    throw Error(file, "camera_images.cameras", "missing: the camera names");
  for (const auto& n : j["cameras"]) {
    if (!n.is_string()) throw Error(file, "camera_images.cameras", "names must be strings");
    c.cameras.push_back(n.get<std::string>());
  }
  return c;
}

namespace {

// Each camera's spots in a frame: cameras × spots. A spot depends on the camera's lens
// (intrinsics, distortion) and not on where the camera is, so a frame's spots hold for
// the rig as given and as placed on the scans.
using CameraSpots = std::vector<std::vector<Spot>>;

// The frame's points triangulated from its spots.
FrameMarkers frame_points(const CameraRig& rig, CameraSpots spots, const MarkersFromImagesOptions& o, const KdTree* surface = nullptr) {
  FrameMarkers fm;
  fm.spots = std::move(spots);
  fm.spots.resize(rig.cameras.size());
  fm.points = triangulate_spots(rig, fm.spots, o.triangulate, surface);
  return fm;
}

std::vector<Vec3> point_positions(const FrameMarkers& fm) {
  std::vector<Vec3> pts;
  for (const auto& p : fm.points) pts.push_back(p.X);
  return pts;
}

// Names the points: from `predicted` (tracking: a tight gate), or, with none, as a first
// frame (the base markers aligned to the points from any pose); sets the head's pose.
void name_points(FrameMarkers& fm, const MatX3& base_markers, const MatX3* predicted, const MarkersFromImagesOptions& o) {
  const std::vector<Vec3> pts = point_positions(fm);
  const MatX3 pred = predicted ? *predicted : align_base_to_points(base_markers, pts).apply(base_markers);
  // Tracking: a tight gate first; what it leaves gets a second chance (see run_sequence).
  LabelOptions first = o.label;
  if (predicted) first.gate_mm = std::min(o.label.gate_mm, kFirstGateMm);
  fm.labels = label_points(pts, pred, first);
  // The head's pose: the base markers onto the names found.
  std::vector<int> seen;
  for (Eigen::Index m = 0; m < base_markers.rows(); ++m)
    if (fm.labels.markers.seen[m]) seen.push_back(static_cast<int>(m));
  if (seen.size() >= 3) {
    MatX3 A(seen.size(), 3), B(seen.size(), 3);
    for (size_t k = 0; k < seen.size(); ++k) {
      A.row(k) = base_markers.row(seen[k]);
      B.row(k) = fm.labels.markers.P.row(seen[k]);
    }
    fm.labels.head = kabsch(A, B);
  }
}

}  // namespace

FrameMarkers frame_markers(const CameraRig& rig, const std::vector<Image>& images, const MatX3& base_markers, const MatX3* predicted,
                           const MarkersFromImagesOptions& o) {
  CameraSpots spots(rig.cameras.size());
  for (size_t c = 0; c < rig.cameras.size() && c < images.size(); ++c) spots[c] = detect_spots(images[c], rig.cameras[c], o.detect);
  FrameMarkers fm = frame_points(rig, std::move(spots), o);
  name_points(fm, base_markers, predicted, o);
  return fm;
}

Image detection_overlay(const Image& img, const std::vector<Spot>& spots, const FrameMarkers& fm, int camera, const Layout& layout) {
  cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<unsigned char*>(img.rgba.data()));
  cv::Mat draw;
  cv::cvtColor(rgba, draw, cv::COLOR_RGBA2BGR);
  draw *= 2.5;  // the UV-lit skin is dark; brighten for the eye
  // Which marker, if any, each spot of this camera became.
  std::vector<int> marker_of_spot(spots.size(), -1);
  for (size_t m = 0; m < fm.labels.point_of_marker.size(); ++m) {
    const int k = fm.labels.point_of_marker[m];
    if (k < 0) continue;
    for (const View& v : fm.points[k].views)
      if (v.camera == camera) marker_of_spot[v.spot] = static_cast<int>(m);
  }
  for (size_t i = 0; i < spots.size(); ++i) {
    const cv::Point c(static_cast<int>(std::lround(spots[i].px.x())), static_cast<int>(std::lround(spots[i].px.y())));
    const int m = marker_of_spot[i];
    const cv::Scalar colour = m >= 0 ? cv::Scalar(80, 255, 80) : cv::Scalar(60, 60, 255);
    cv::circle(draw, c, 9, colour, 1, cv::LINE_AA);
    if (m >= 0) cv::putText(draw, layout.markers[m].name, c + cv::Point(11, 4), cv::FONT_HERSHEY_SIMPLEX, 0.38, colour, 1, cv::LINE_AA);
  }
  Image out;
  out.width = img.width;
  out.height = img.height;
  out.rgba.resize(img.rgba.size());
  cv::Mat o(img.height, img.width, CV_8UC4, out.rgba.data());
  cv::cvtColor(draw, o, cv::COLOR_BGR2RGBA);
  return out;
}

// The frame's image files, one a camera in the extension's order.
std::vector<fs::path> frame_image_paths(const Session& s, const Sequence& seq, size_t fi, const CameraImages& ci) {
  const Frame& f = seq.frames[fi];
  if (!f.extra.contains("images") || !f.extra["images"].is_array() || f.extra["images"].size() != ci.cameras.size())
    throw Error(s.path("session.json").string(), seq.name + " frame " + std::to_string(fi) + " images",
                "needs one image per camera (" + std::to_string(ci.cameras.size()) + ")");
  std::vector<fs::path> out;
  for (const auto& p : f.extra["images"]) out.push_back(s.path(p.get<std::string>()));
  return out;
}

std::vector<Image> frame_images(const Session& s, const Sequence& seq, size_t fi, const CameraImages& ci) {
  std::vector<Image> images;
  for (const auto& p : frame_image_paths(s, seq, fi, ci)) images.push_back(read_image(p));
  return images;
}

// A frame's images read and searched for spots, cameras on `threads` threads (decoding
// is most of the work).
CameraSpots detect_frame(const Session& s, const Sequence& seq, size_t fi, const CameraImages& ci, const CameraRig& rig,
                         const DetectOptions& o, int threads) {
  const std::vector<fs::path> paths = frame_image_paths(s, seq, fi, ci);
  CameraSpots spots(rig.cameras.size());
  parallel_for(static_cast<int>(std::min(paths.size(), rig.cameras.size())), threads,
               [&](int c) {
                 thread_local Image img;  // one camera's image after another, in the same buffers
                 read_image(paths[c], img);
                 spots[c] = detect_spots(img, rig.cameras[c], o);
               });
  return spots;
}

// Frames whose spots the rig check found, by (sequence, frame): the run reuses them.
using SpotCache = std::map<std::pair<int, size_t>, CameraSpots>;

std::string frame_stem(const Sequence& seq, size_t frame) {
  const std::string stem = fs::path(seq.frames[frame].scan).stem().string();
  for (size_t k = 0; k < seq.frames.size(); ++k)
    if (k != frame && fs::path(seq.frames[k].scan).stem().string() == stem) return stem + "-" + std::to_string(frame);
  return stem.empty() ? std::to_string(frame) : stem;
}

fs::path image_markers_file(const Session& s, const Sequence& seq, size_t frame) {
  return s.path("markers-from-images") / seq.name / (frame_stem(seq, frame) + ".csv");
}

namespace {

// The rig file's cameras in the order of the frames' images, in mm.
CameraRig ordered_rig(const Session& s, const CameraImages& ci, const fs::path& file) {
  const CameraRig rig = read_rig(file);
  CameraRig ordered;
  for (const auto& name : ci.cameras) {
    if (rig.index(name) < 0) throw Error(file.string(), "cameras", "no camera named '" + name + "' (session.json names it)");
    ordered.cameras.push_back(rig.cameras[rig.index(name)]);
  }
  for (auto& c : ordered.cameras) c.t *= s.to_mm();  // the rig is in the session's units; facerig works in mm
  return ordered;
}

constexpr const char* kPlacedRig = "markers-from-images/rig.yml";

}  // namespace

CameraRig session_camera_rig(const Session& s, const CameraImages& ci) {
  return ordered_rig(s, ci, fs::exists(s.path(kPlacedRig)) ? s.path(kPlacedRig) : s.path(ci.rig));
}

void set_marker_by_hand(MarkerFrame& f, int m, const Vec3& X) {
  for (Eigen::Index j = 0; j < f.P.rows(); ++j)
    if (j != m && f.seen[j] && (Vec3(f.P.row(j)) - X).norm() < 0.5) f.seen[j] = 0;
  f.P.row(m) = X.transpose();
  f.seen[m] = 1;
}

namespace {

// The rig moved by `m`: a point the old rig saw at X is seen by the new one at m(X).
CameraRig moved_rig(const CameraRig& rig, const RigidTransform& m) {
  CameraRig out = rig;
  for (auto& c : out.cameras) {
    c.R = c.R * m.R.transpose();
    c.t = c.t - c.R * m.T;
  }
  return out;
}

double median_distance(const std::vector<MatX3>& pts, const std::vector<const KdTree*>& trees) {
  std::vector<double> d;
  for (size_t k = 0; k < pts.size(); ++k)
    for (Eigen::Index i = 0; i < pts[k].rows(); ++i) {
      double d2 = 0;
      if (trees[k]->nearest(pts[k].row(i), &d2) >= 0) d.push_back(std::sqrt(d2));
    }
  return median(d);
}

// Checks the rig against the scans of up to four frames (the first of each sequence, then
// more of the first) and places it on them when its markers lie off them.
constexpr int kAgreeingPoints = 20;      // points on the scans that keep a rig as given
constexpr double kAgreeingShare = 0.10;  // and their share of every point (stray crossings rarely meet the skin)

// How many of the points lie within 1.5 mm of their frame's scan, the rig as given.
void count_on_scans(const std::vector<MatX3>& pts, const std::vector<const KdTree*>& trees, RigPlacement& pl) {
  pl.points = pl.points_on_scans = 0;
  for (size_t f = 0; f < pts.size(); ++f)
    for (Eigen::Index k = 0; k < pts[f].rows(); ++k) {
      double d2 = 0;
      trees[f]->nearest(pts[f].row(k), &d2);
      ++pl.points;
      pl.points_on_scans += d2 <= 1.5 * 1.5;
    }
  pl.inlier_fraction = pl.points ? static_cast<double>(pl.points_on_scans) / pl.points : 0;
}

RigPlacement place_rig(const Session& s, const std::vector<int>& seqs, const CameraImages& ci, CameraRig& rig,
                       const MarkersFromImagesOptions& o, SpotCache& cache) {
  constexpr double kOnScanMm = 1.0;  // markers are dots on the skin the scan sees
  std::vector<std::pair<int, size_t>> picks;
  for (int i : seqs)
    if (!s.sequences[i].frames.empty() && picks.size() < 4) picks.push_back({i, 0});
  if (!seqs.empty()) {
    const size_t n = s.sequences[seqs[0]].frames.size();
    for (size_t k = 1; picks.size() < 4 && k < 4 && n > 3; ++k) picks.push_back({seqs[0], k * n / 4});
  }
  std::vector<MatX3> pts;
  std::vector<std::unique_ptr<KdTree>> trees;
  for (const auto& [si, fi] : picks) {
    const Sequence& seq = s.sequences[si];
    if (seq.frames[fi].scan.empty() || !fs::exists(s.path(seq.frames[fi].scan))) continue;
    CameraSpots& spots = cache[{si, fi}] = detect_frame(s, seq, fi, ci, rig, o.detect, o.threads);
    const auto points = frame_points(rig, spots, o).points;
    if (points.size() < 6) continue;
    MatX3 P(points.size(), 3);
    for (size_t k = 0; k < points.size(); ++k) P.row(k) = points[k].X.transpose();
    const Mesh scan = load_scan(s, seq.frames[fi]);
    if (scan.V.rows() < 6) continue;
    pts.push_back(std::move(P));
    trees.push_back(std::make_unique<KdTree>(scan.V));
  }
  RigPlacement pl;
  pl.frames = static_cast<int>(pts.size());
  if (pts.empty()) return pl;
  std::vector<const KdTree*> tp;
  for (const auto& t : trees) tp.push_back(t.get());
  pl.median_before_mm = pl.median_after_mm = median_distance(pts, tp);
  count_on_scans(pts, tp, pl);
  if (pl.median_before_mm <= kOnScanMm) return pl;
  const CloudFit fit = fit_points_to_clouds(pts, tp);
  // Sparse or noisy detections (dim dots, few cameras, stray points): the rig as given
  // still holds when enough of its points lie on the scans and no placement does better.
  if (!fit.ok && pl.points_on_scans >= kAgreeingPoints && pl.inlier_fraction >= kAgreeingShare) return pl;
  if (!fit.ok) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "the markers triangulated with this rig lie %.1f mm (median) from the scans, and no rigid motion puts "
                  "them on the scans (at best %.0f %% within 1.5 mm): the rig, the images and the scans do not belong "
                  "together (or the rig is in other units than the session)",
                  pl.median_before_mm, 100 * fit.inlier_fraction);
    throw Error(s.path(ci.rig).string(), "", buf);
  }
  if (pl.median_before_mm - fit.median_mm < 0.25 || fit.inlier_fraction <= pl.inlier_fraction)
    return pl;  // no better than as given: the markers stand off the skin, not the rig
  pl.moved = true;
  pl.session_from_rig = fit.T;
  pl.median_after_mm = fit.median_mm;
  pl.inlier_fraction = fit.inlier_fraction;
  pl.points_on_scans = static_cast<int>(std::lround(fit.inlier_fraction * pl.points));
  pl.runner_up_fraction = fit.runner_up_fraction;
  rig = moved_rig(rig, fit.T);
  // The placed rig, in the session's units, for other tools and later runs.
  CameraRig out = rig;
  for (auto& c : out.cameras) c.t /= s.to_mm();
  fs::create_directories(s.path("markers-from-images"));
  pl.rig_file = kPlacedRig;
  write_rig(s.path(pl.rig_file), out);
  return pl;
}

// How the named markers near marker m moved against their predictions (a Gaussian of
// 15 mm over the base), for a marker whose own point is not known.
Vec3 neighbour_shift(const MarkerFrame& named, const MatX3& pred, const MatX3& base, int m) {
  Vec3 shift = Vec3::Zero();
  double wsum = 0;
  for (Eigen::Index j = 0; j < base.rows(); ++j) {
    if (!named.seen[j] || !pred.row(j).allFinite()) continue;
    const double w = std::exp(-(base.row(j) - base.row(m)).squaredNorm() / (2 * 15.0 * 15.0));
    shift += w * (named.P.row(j) - pred.row(j)).transpose();
    wsum += w;
  }
  return wsum > 1e-6 ? Vec3(shift / wsum) : Vec3::Zero();
}

// A point nothing but its own two spots vouches for: two views only, and no scan sample
// within 1 mm of it (nine in ten true dots lie that close to one where the scan reaches;
// a wrong name 2.5 mm from its dot lay 1.96 mm from the scan). Any two spots on an
// epipolar line make such a point, so a dot's spot paired with another dot's makes one on
// the marker's ray a few mm from its dot.
constexpr double kOnScanMm = 1.0;
bool unconfirmed(const TriangulatedPoint& p, const KdTree* scan) {
  if (p.views.size() > 2) return false;
  double d2 = 0;
  return !scan || scan->nearest(p.X, &d2) < 0 || std::sqrt(d2) > kOnScanMm;
}

// The layout's own spacing: the median distance from a marker to its nearest neighbour on
// the base (12.7 mm on the bundled layout; a denser rig's is smaller).
double layout_spacing(const MatX3& base) {
  std::vector<double> nearest;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index j = 0; j < base.rows(); ++j) {
      const double d = (base.row(m) - base.row(j)).norm();
      if (j != m && d > kSameDotMm) best = std::min(best, d);
    }
    if (std::isfinite(best)) nearest.push_back(best);
  }
  if (nearest.empty()) return 0;
  std::nth_element(nearest.begin(), nearest.begin() + nearest.size() / 2, nearest.end());
  return nearest[nearest.size() / 2];
}

// How many predicted markers have a point within `gate` that has no nearer prediction (mutual
// nearest neighbours); with pairs, the pairs themselves.
int mutual_pairs(const MatX3& pred, const std::vector<Vec3>& pts, double gate, std::vector<std::pair<int, int>>* pairs = nullptr) {
  const int nm = static_cast<int>(pred.rows()), np = static_cast<int>(pts.size());
  std::vector<int> near_m(nm, -1), near_p(np, -1);
  std::vector<double> dm(nm, gate), dp(np, gate);
  for (int m = 0; m < nm; ++m) {
    if (!pred.row(m).allFinite()) continue;
    for (int k = 0; k < np; ++k) {
      const double d = (pts[k] - Vec3(pred.row(m))).norm();
      if (d < dm[m]) dm[m] = d, near_m[m] = k;
      if (d < dp[k]) dp[k] = d, near_p[k] = m;
    }
  }
  int n = 0;
  for (int m = 0; m < nm; ++m)
    if (near_m[m] >= 0 && near_p[near_m[m]] == m) {
      ++n;
      if (pairs) pairs->emplace_back(m, near_m[m]);
    }
  return n;
}

// A name from follow_face's field: its point within this of the field at the marker (on a
// real take's jaw that dropped 10 mm in a frame, 2 mm let no neighbour's dot through, 3 mm one).
constexpr double kFollowGateMm = 2.0;
// follow_face's soft matches: a Gaussian whose width shrinks from half the spacing to 1 mm
// (by 0.85 a round), a point no prediction lies within 3 widths of counted as no marker's.
constexpr double kFollowStartShare = 0.5, kFollowEndMm = 1.0;
constexpr int kFollowRounds = 30;
const double kFollowStray = std::exp(-4.5);
// The field's rounds run where the tight gate named at least this share of what the last
// frame named, and a name they give needs another named marker within this many spacings.
constexpr double kFollowAnchorShare = 0.25;
constexpr double kIsolatedShare = 1.6;
}  // namespace

MatX3 follow_face(const MatX3& pred, const MatX3& base, const MarkerFrame& named, const std::vector<Vec3>& pts,
                  const std::vector<int>& missing) {
  const double spacing = layout_spacing(base), sigma = 0.8 * spacing;
  const auto nm = static_cast<Eigen::Index>(missing.size()), np = static_cast<Eigen::Index>(pts.size());
  MatX3 own(nm, 3), X(np, 3);
  for (Eigen::Index i = 0; i < nm; ++i) own.row(i) = pred.row(missing[i]);
  if (!(spacing > 0)) return own;  // a layout of one marker (or all on one dot): no neighbours
  for (Eigen::Index k = 0; k < np; ++k) X.row(k) = pts[k].transpose();
  Eigen::MatrixXd W(nm, base.rows());
  for (Eigen::Index i = 0; i < nm; ++i)
    for (Eigen::Index j = 0; j < base.rows(); ++j)
      W(i, j) = std::exp(-(base.row(j) - base.row(missing[i])).squaredNorm() / (2 * sigma * sigma));
  MatX3 moved_by = MatX3::Zero(base.rows(), 3);  // each marker's point less its prediction, where known
  Eigen::VectorXd weight = Eigen::VectorXd::Zero(base.rows());
  for (Eigen::Index m = 0; m < base.rows(); ++m)
    if (named.seen[m] && pred.row(m).allFinite()) {
      moved_by.row(m) = named.P.row(m) - pred.row(m);
      weight(m) = 1;
    }
  const auto field = [&](bool leave_out) {
    Eigen::MatrixXd w = W * weight.asDiagonal();
    if (leave_out)
      for (Eigen::Index i = 0; i < nm; ++i) w(i, missing[i]) = 0;
    const Eigen::VectorXd sum = w.rowwise().sum();
    MatX3 f = w * moved_by;
    for (Eigen::Index i = 0; i < nm; ++i) f.row(i) = sum(i) > 1e-6 ? Eigen::RowVector3d(f.row(i) / sum(i)) : Eigen::RowVector3d::Zero();
    return MatX3(own + f);
  };
  double s = kFollowStartShare * spacing;
  for (int it = 0; it < kFollowRounds && np > 0; ++it, s = std::max(kFollowEndMm, 0.85 * s)) {
    const MatX3 at = field(false);
    Eigen::MatrixXd R(nm, np);  // how much point k is marker i's: Gaussian of s, shared among the markers near it
    for (Eigen::Index i = 0; i < nm; ++i)
      for (Eigen::Index k = 0; k < np; ++k)
        R(i, k) = at.row(i).allFinite() ? std::exp(-(at.row(i) - X.row(k)).squaredNorm() / (2 * s * s)) : 0;
    const Eigen::RowVectorXd share = R.colwise().sum().array() + kFollowStray;
    R = R.array().rowwise() / share.array();
    for (Eigen::Index i = 0; i < nm; ++i) {
      const double mass = R.row(i).sum();
      weight(missing[i]) = std::min(1.0, mass);
      if (mass > 1e-12) moved_by.row(missing[i]) = R.row(i) * X / mass - own.row(i);
    }
  }
  return field(true);
}

namespace {

// Markers the first assignment left missing while points stay unclaimed (a brow that rose
// faster than the last frame's offset predicts): predicted again by how their named
// neighbours moved against their own predictions, and assigned among what is left. An
// unconfirmed point is named only within the tight gate of the marker's own prediction:
// farther, it is as likely a point made of two dots' spots (the wrong names this round gave
// on the 4-camera moving-head benches were such points, 1.8-2.8 mm from the prediction).
// Markers `skip` marks are left out of the round. With `follow`, the markers are predicted
// by the field follow_face finds instead.
void second_chance(FrameMarkers& fm, const MatX3& pred, const MatX3& base, const KdTree* scan, const LabelOptions& o,
                   const std::vector<uint8_t>* skip = nullptr, bool follow = false) {
  LabelResult& L = fm.labels;
  if (L.unassigned_points == 0) return;
  std::vector<uint8_t> taken(fm.points.size(), 0);
  for (int k : L.point_of_marker)
    if (k >= 0) taken[k] = 1;
  std::vector<int> missing, free_points;
  for (Eigen::Index m = 0; m < base.rows(); ++m)
    if (!L.markers.seen[m] && !(skip && (*skip)[m])) missing.push_back(static_cast<int>(m));
  for (size_t k = 0; k < taken.size(); ++k)
    if (!taken[k]) free_points.push_back(static_cast<int>(k));
  if (missing.empty()) return;
  std::vector<Vec3> pts;
  for (int k : free_points) pts.push_back(fm.points[k].X);
  MatX3 repred(missing.size(), 3);
  if (follow)
    repred = follow_face(pred, base, L.markers, pts, missing);
  else
    for (size_t i = 0; i < missing.size(); ++i)
      repred.row(i) = pred.row(missing[i]) + neighbour_shift(L.markers, pred, base, missing[i]).transpose();
  // The markers already named, where they were named: a point as near one of them as to
  // the missing marker's prediction is not given to it.
  MatX3 named = MatX3::Constant(base.rows(), 3, std::numeric_limits<double>::quiet_NaN());
  for (Eigen::Index m = 0; m < base.rows(); ++m)
    if (L.markers.seen[m]) named.row(m) = L.markers.P.row(m);
  const LabelResult second = label_points(pts, repred, o, &named);
  for (size_t i = 0; i < missing.size(); ++i) {
    if (!second.markers.seen[i]) continue;
    const int m = missing[i];
    const int k = free_points[second.point_of_marker[i]];
    if (unconfirmed(fm.points[k], scan) && (fm.points[k].X - Vec3(pred.row(m))).norm() > kFirstGateMm) continue;
    L.markers.P.row(m) = second.markers.P.row(i);
    L.markers.seen[m] = 1;
    L.point_of_marker[m] = k;
    --L.unassigned_points;
    if (L.unsure[m]) {
      L.unsure[m] = 0;
      --L.ambiguous;
    }
  }
}

// Marker m left unnamed, its point free again.
void take_back_name(LabelResult& L, int m) {
  L.markers.seen[m] = 0;
  L.markers.P.row(m).setConstant(std::numeric_limits<double>::quiet_NaN());
  L.point_of_marker[m] = -1;
  ++L.unassigned_points;
}

// Names the field gave (markers `before` did not name) with no other named marker within
// 1.6 spacings on the base (20 mm on the bundled layout) are taken back: the field there was
// drawn from soft matches alone, and a jaw's patch shifted by a row of dots fits it as well
// (on a real take, a chin marker on its neighbour's dot 12.6 mm away, named alone, carried
// into the next frame's prediction; of the field's right names 0.3-1.4 % were so alone).
void drop_isolated(LabelResult& L, const MatX3& base, const std::vector<uint8_t>& before) {
  const double reach = kIsolatedShare * layout_spacing(base);
  std::vector<int> drop;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    if (!L.markers.seen[m] || before[m]) continue;
    bool vouched = false;
    for (Eigen::Index j = 0; j < base.rows() && !vouched; ++j)
      vouched = j != m && L.markers.seen[j] && (base.row(j) - base.row(m)).norm() < reach;
    if (!vouched) drop.push_back(static_cast<int>(m));
  }
  for (int m : drop) take_back_name(L, m);
}

// Names on unconfirmed points checked against where the marker's named neighbours put it
// (its prediction moved as they moved against theirs, itself left out): farther than 1 mm,
// the name is taken back. A first frame's prediction is the rigid head alone, 4 mm wide;
// there such points 2.1-2.9 mm from their dots were named, and one 1.45 mm from a tracked
// prediction was 2.5 mm from its dot.
constexpr double kUnconfirmedGateMm = 1.0;
void check_unconfirmed(FrameMarkers& fm, const MatX3& pred, const MatX3& base, const KdTree* scan) {
  LabelResult& L = fm.labels;
  MarkerFrame others = L.markers;
  std::vector<int> drop;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    const int k = L.point_of_marker[m];
    if (k < 0 || !unconfirmed(fm.points[k], scan)) continue;
    others.seen[m] = 0;
    const Vec3 at = Vec3(pred.row(m)) + neighbour_shift(others, pred, base, static_cast<int>(m));
    others.seen[m] = 1;
    if ((fm.points[k].X - at).norm() > kUnconfirmedGateMm) drop.push_back(static_cast<int>(m));
  }
  for (int m : drop) take_back_name(L, m);
}

// Two markers the layout puts close together (not on one dot) are named together or not
// at all: a lone point near them is either one's. Under 2.5 mm apart a blurred or small
// image shows both dots as one spot (a lone eyelid marker took its partner's dot 2.1 mm
// away on the Bayer rig); up to 7 mm apart a prediction off by the pair's distance puts
// one on the other's dot (a mouth that opened 12-16 mm since the last frame: on a real
// performance mouth and jaw markers took their partner's dot 3.5-6.6 mm away, with the
// partner's prediction 6 mm and more from the point, so no check on predictions caught
// them). On a layout denser than the bundled one (12.7 mm spacing) the 7 mm shrinks to
// 0.6 of its spacing: were every marker one of a pair, no lone dot would be named.
// A partner too dim for two cameras is told from one that moved away by its spot: a spot
// no point took, within kPartnerDotShare of the pair's distance (on the face, across the
// camera's line of sight) of where the partner would be had it moved as the named marker
// did, in any camera.
constexpr double kPartnerMm = 7.0;
constexpr double kPartnerShare = 0.6;
constexpr double kPartnerDotShare = 0.2;

// Spots no triangulated point took, per camera.
std::vector<std::vector<uint8_t>> free_spots(const FrameMarkers& fm) {
  std::vector<std::vector<uint8_t>> free(fm.spots.size());
  for (size_t c = 0; c < fm.spots.size(); ++c) free[c].assign(fm.spots[c].size(), 1);
  for (const TriangulatedPoint& p : fm.points)
    for (const View& v : p.views)
      if (v.camera >= 0 && static_cast<size_t>(v.camera) < free.size() && v.spot >= 0 &&
          static_cast<size_t>(v.spot) < free[v.camera].size())
        free[v.camera][v.spot] = 0;
  return free;
}

bool partner_dot_seen(const FrameMarkers& fm, const CameraRig& rig, const std::vector<std::vector<uint8_t>>& free, const MatX3& base,
                      Eigen::Index m, Eigen::Index j) {
  const LabelResult& L = fm.labels;
  const Vec3 at = Vec3(L.markers.P.row(m)) + L.head.R * Vec3(base.row(j) - base.row(m));
  const double radius_mm = kPartnerDotShare * (base.row(j) - base.row(m)).norm();
  for (size_t c = 0; c < rig.cameras.size() && c < fm.spots.size(); ++c) {
    const Vec3 x = rig.cameras[c].to_camera(at);
    if (x.z() <= 0) continue;
    const Eigen::Vector2d xn = x.head<2>() / x.z();
    for (size_t i = 0; i < fm.spots[c].size(); ++i)
      if (free[c][i] && (fm.spots[c][i].xn - xn).norm() * x.z() < radius_mm) return true;
  }
  return false;
}

}  // namespace

void drop_lone_close_pairs(FrameMarkers& fm, const CameraRig& rig, const MatX3& base) {
  LabelResult& L = fm.labels;
  const double partner_mm = std::min(kPartnerMm, kPartnerShare * layout_spacing(base));
  const auto free = free_spots(fm);
  std::vector<int> drop;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    if (!L.markers.seen[m]) continue;
    for (Eigen::Index j = 0; j < base.rows(); ++j) {
      const double d = (base.row(m) - base.row(j)).norm();
      if (j != m && d > kSameDotMm && d < partner_mm && !L.markers.seen[j] && !partner_dot_seen(fm, rig, free, base, m, j)) {
        drop.push_back(static_cast<int>(m));
        break;
      }
    }
  }
  for (int m : drop) {
    take_back_name(L, m);
    L.unsure[m] = 1;
    ++L.ambiguous;
  }
}

namespace {

// Markers the layout puts on one dot (under kSameDotMm apart on the base) are named on one
// point: the assignment gives a point to one marker, so where it named one of them the other
// takes that point too (on the bundled layout brow_mid_R and dense_097 share a dot, and one
// of the two was left missing in every frame).
void name_shared_dots(LabelResult& L, const MatX3& base) {
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    if (L.markers.seen[m]) continue;
    for (Eigen::Index j = 0; j < base.rows(); ++j) {
      if (j == m || !L.markers.seen[j] || (base.row(j) - base.row(m)).norm() > kSameDotMm) continue;
      L.markers.P.row(m) = L.markers.P.row(j);
      L.markers.seen[m] = 1;
      L.point_of_marker[m] = L.point_of_marker[j];
      if (L.unsure[m]) L.unsure[m] = 0, --L.ambiguous;
      break;
    }
  }
}

// The prediction moved rigidly onto the frame's points (ICP on mutual nearest neighbours,
// the gate closing from `start_gate` to the tight one), so that a head that moved since
// the last frame is followed before any name is given. Left as it is where too few pair.
MatX3 follow_head(const MatX3& pred, const std::vector<Vec3>& pts, double start_gate) {
  MatX3 moved = pred;
  for (double gate = start_gate; gate >= kFirstGateMm; gate *= 0.7) {
    std::vector<std::pair<int, int>> pairs;
    if (mutual_pairs(moved, pts, gate, &pairs) < 6) break;
    MatX3 A(pairs.size(), 3), B(pairs.size(), 3);
    for (size_t k = 0; k < pairs.size(); ++k) {
      A.row(k) = moved.row(pairs[k].first);
      B.row(k) = pts[pairs[k].second].transpose();
    }
    moved = kabsch(A, B).apply(moved);
  }
  return moved;
}

// The frame's prediction: the last frame's (constant velocity) followed onto the points;
// where that leaves many fewer markers on a point than the last frame named (the head
// moved too far, or tracking went astray), the markers as the first frame names them
// (the base aligned to the points from any pose, with each marker's last offset) when
// they explain more; where the base's alignment explains few too, the last frame's shape
// aligned instead (a head that turned 12.8 degrees in a frame with the brows raised: the
// rest pose's best alignment put 5 markers on a point, the last shape's 169). Never a
// stale prediction.
MatX3 predict_frame(const MatX3& tracked, const std::vector<Vec3>& pts, const MatX3& base, const MatX3& offset_in_base, int named_last,
                    bool* fresh) {
  MatX3 pred = follow_head(tracked, pts, 12.0);
  const int score = mutual_pairs(pred, pts, kFirstGateMm);
  *fresh = false;
  if (score >= 0.8 * named_last) return pred;
  const MatX3 last_shape = base + offset_in_base;
  MatX3 anew = follow_head(align_base_to_points(base, pts).apply(last_shape), pts, 4.0);
  int explained = mutual_pairs(anew, pts, kFirstGateMm);
  if (explained < 0.8 * named_last) {  // the last frame's shape aligned instead of the rest pose's
    MatX3 other = follow_head(align_base_to_points(last_shape, pts).apply(last_shape), pts, 4.0);
    const int n = mutual_pairs(other, pts, kFirstGateMm);
    if (n > explained) anew = std::move(other), explained = n;
  }
  if (explained <= score) return pred;
  *fresh = true;
  return anew;
}

// What tracking carries from frame to frame: the head's last pose, and each marker's
// offset from the rigid base in the head's frame with its last change (constant velocity).
struct Track {
  bool have = false;
  RigidTransform head;
  MatX3 offset, velocity;  // base frame, per marker
  int named = 0;           // markers the last frame named
  std::vector<uint8_t> named_last;  // per marker: named in the last frame
};

// How a frame's naming went beyond its names: named afresh (tracking unsure), or left
// unnamed because no head pose explained its points.
struct FrameNaming {
  bool fresh = false, unexplained = false;
};

FrameMarkersReport frame_report(const Sequence& seq, size_t fi, const FrameMarkers& fm, Eigen::Index markers, const FrameNaming& how) {
  FrameMarkersReport r;
  r.sequence = seq.name;
  r.frame = static_cast<int>(fi);
  for (const auto& sp : fm.spots) r.spots += static_cast<int>(sp.size());
  r.points = static_cast<int>(fm.points.size());
  r.found = fm.labels.markers.count_seen();
  r.missing = static_cast<int>(markers) - r.found;
  r.ambiguous = fm.labels.ambiguous;
  r.unassigned_points = fm.labels.unassigned_points;
  double e = 0;
  for (const auto& p : fm.points) e += p.rms_px;
  r.mean_reprojection_px = fm.points.empty() ? 0 : e / fm.points.size();
  if (r.found < 3 && !how.unexplained) r.flags.push_back("lost");
  if (r.ambiguous > 0) r.flags.push_back("ambiguous names left missing");
  if (how.fresh && !how.unexplained) r.flags.push_back("named afresh (tracking unsure)");
  if (how.unexplained) r.flags.push_back("left unnamed: no head pose explains the points");
  return r;
}

// The scan of the frame's instant, against points that are no dot (they lie off it); none
// where the scan is missing or nearly empty (registration reports that scan).
std::unique_ptr<KdTree> scan_surface(const Session& s, const Frame& f) {
  try {
    const Mesh scan = load_scan(s, f);
    if (scan.V.rows() >= 100) return std::make_unique<KdTree>(scan.V);
  } catch (const Error&) {}
  return nullptr;
}

// No names at all, the head's pose kept: every point left unassigned.
LabelResult unnamed(const LabelResult& was, Eigen::Index markers, size_t points) {
  LabelResult r;
  r.markers = MarkerFrame::unseen(static_cast<int>(markers));
  r.point_of_marker.assign(markers, -1);
  r.unsure.assign(markers, 0);
  r.unassigned_points = static_cast<int>(points);
  r.head = was.head;
  return r;
}

// Names one frame's points from the track (or as a first frame), then moves the track on.
FrameMarkers track_frame(const CameraRig& rig, CameraSpots spots, const KdTree* scan, const MatX3& base, const MarkersFromImagesOptions& o,
                         Track& tr, FrameNaming& how) {
  FrameMarkers fm = frame_points(rig, std::move(spots), o, scan);
  how = {};
  MatX3 pred;
  if (tr.have)
    pred = predict_frame(tr.head.apply(MatX3(base + tr.offset + tr.velocity)), point_positions(fm), base, tr.offset, tr.named, &how.fresh);
  name_points(fm, base, tr.have ? &pred : nullptr, o);
  // Markers the tight gate left: predicted again by the field of their neighbours' motion
  // (follow_face), in three rounds, so that a fast region is named from its edges inwards,
  // within 2 mm of the field. Not where the tight gate named under a quarter of what the last
  // frame named: a field grown from a handful of names on a doubtful pose locked onto the
  // next row of dots (6-8 names 12-19 mm off in a frame that named 5-6). Before the field,
  // rounds predicted each marker by its named neighbours' mean shift within 2.75 mm: on real
  // takes they put mouth and lid markers on a neighbour's dot 4.7-6.8 mm away.
  // Then a round from the rest pose for markers the last frame did not name either, whose
  // offsets may be stale (lost in a frame that moved them farther than the gates): each at
  // its rest position moved as its named neighbours moved from theirs, within 1 mm (the
  // check on unconfirmed points' tolerance; at 2.75 mm a mouth marker was named on a dot 8
  // mm from its own), so that they are named again once the face allows (on a real
  // performance with the head still, 60 markers stayed lost for the last 30 of 40 frames
  // after the mouth opened 12 mm in one frame).
  if (tr.have) {
    if (fm.labels.markers.count_seen() >= kFollowAnchorShare * tr.named) {
      const std::vector<uint8_t> named_first = fm.labels.markers.seen;
      LabelOptions near = o.label;
      near.gate_mm = kFollowGateMm;
      for (int round = 0; round < 3; ++round) second_chance(fm, pred, base, scan, near, nullptr, true);
      drop_isolated(fm.labels, base, named_first);
    }
    LabelOptions rest = o.label;
    rest.gate_mm = kUnconfirmedGateMm;
    second_chance(fm, MatX3(fm.labels.head.apply(base)), base, scan, rest, &tr.named_last);
  }
  const MatX3 expected = tr.have ? pred : MatX3(fm.labels.head.apply(base));
  check_unconfirmed(fm, expected, base, scan);
  drop_lone_close_pairs(fm, rig, base);
  name_shared_dots(fm.labels, base);
  // A pose that puts markers on under half of both the points and the last frame's names
  // (the search settled on a wrong head pose: such a frame gave 15 names, 14 on other
  // markers' dots) names nothing and leaves the track as the last frame left it: the next
  // frame is named from the last trusted frame's pose and offsets, afresh where they do not
  // follow (with no offsets, as a first frame, a raised brow took its neighbour's dot for 14
  // frames). A hand or a turn that hides half the face leaves fewer points as well, and is
  // still named.
  const int named_now = fm.labels.markers.count_seen();
  if (tr.have && named_now < 0.5 * tr.named && named_now < 0.5 * fm.points.size()) {
    how.unexplained = true;
    fm.labels = unnamed(fm.labels, base.rows(), fm.points.size());
    return fm;
  }
  const MarkerFrame& named = fm.labels.markers;
  if (named.count_seen() < 3) {  // lost: the next frame is named afresh, not from this track
    tr.have = false;
    tr.offset.setZero();
    tr.velocity.setZero();
    return fm;
  }
  const bool had = tr.have;
  tr.have = true;
  tr.head = fm.labels.head;
  tr.named = named.count_seen();
  tr.named_last = named.seen;
  for (Eigen::Index m = 0; m < base.rows(); ++m) {
    if (named.seen[m]) {
      const Vec3 now = tr.head.to_base(Vec3(named.P.row(m))) - Vec3(base.row(m));
      tr.velocity.row(m) = had ? Eigen::RowVector3d((now - Vec3(tr.offset.row(m))).transpose()) : Eigen::RowVector3d::Zero();
      tr.offset.row(m) = now.transpose();
    } else if (had) {  // not found: carried along with its named neighbours, no momentum of its own
      const Vec3 at = Vec3(pred.row(m)) + neighbour_shift(named, pred, base, static_cast<int>(m));
      tr.offset.row(m) = (tr.head.to_base(at) - Vec3(base.row(m))).transpose();
      tr.velocity.row(m).setZero();
    }
  }
  return fm;
}

// One sequence, in order: each frame named from the last one's track (see predict_frame).
std::vector<FrameMarkersReport> run_sequence(const Session& s, int si, const CameraRig& rig, const CameraImages& ci, const MatX3& base,
                                             const MarkersFromImagesOptions& o, const SpotCache& cache, int threads,
                                             const std::function<void()>& tick) {
  const Sequence& seq = s.sequences[si];
  const fs::path out_dir = s.path("markers-from-images") / seq.name;
  fs::create_directories(out_dir);
  std::vector<FrameMarkersReport> reps;
  Track tr;
  tr.offset = tr.velocity = MatX3::Zero(base.rows(), 3);
  for (size_t fi = 0; fi < seq.frames.size(); ++fi) {
    const auto hit = cache.find({si, fi});
    CameraSpots spots = hit != cache.end() ? hit->second : detect_frame(s, seq, fi, ci, rig, o.detect, threads);
    const std::unique_ptr<KdTree> surface = scan_surface(s, seq.frames[fi]);
    FrameNaming how;
    const FrameMarkers fm = track_frame(rig, std::move(spots), surface.get(), base, o, tr, how);
    write_markers(image_markers_file(s, seq, fi), s.layout, fm.labels.markers, 1.0 / s.to_mm());
    if (o.overlay_every > 0 && fi % o.overlay_every == 0) {
      const std::vector<Image> images = frame_images(s, seq, fi, ci);
      for (size_t c = 0; c < rig.cameras.size(); ++c) {
        const fs::path p = out_dir / "overlay" / rig.cameras[c].name / (frame_stem(seq, fi) + ".png");
        fs::create_directories(p.parent_path());
        write_png(p, detection_overlay(images[c], fm.spots[c], fm, static_cast<int>(c), s.layout));
      }
    }
    reps.push_back(frame_report(seq, fi, fm, base.rows(), how));
    if (tick) tick();
  }
  // The per-frame report.
  const CNumbersInThisThread c_numbers;
  std::ostringstream csv;
  csv.imbue(std::locale::classic());
  csv << "frame,spots,points,found,missing,ambiguous,unassigned_points,mean_reprojection_px,flags\n";
  for (const auto& r : reps) {
    csv << r.frame << "," << r.spots << "," << r.points << "," << r.found << "," << r.missing << "," << r.ambiguous << ","
        << r.unassigned_points << "," << r.mean_reprojection_px << ",\"" << join(r.flags, "; ") << "\"\n";
  }
  write_file_atomically(out_dir / "report.csv", csv.str());
  return reps;
}

}  // namespace

MarkersFromImagesResult markers_from_images(Session& s, const MarkersFromImagesOptions& o, const std::function<void(int, int)>& progress) {
  const CameraImages ci = camera_images(s);
  if (ci.version == 0)
    throw Error(s.path("session.json").string(), "camera_images",
                "the session has no camera images (the camera-images extension of the capture format)");
  CameraRig ordered = ordered_rig(s, ci, s.path(ci.rig));  // the session's own; checked against the scans below
  const MatX3 base = load_base_markers(s).P;
  std::vector<int> seqs;
  for (size_t i = 0; i < s.sequences.size(); ++i)
    if (o.sequences.empty() || std::find(o.sequences.begin(), o.sequences.end(), s.sequences[i].name) != o.sequences.end())
      seqs.push_back(static_cast<int>(i));
  for (const auto& q : o.sequences)
    if (s.sequence_index(q) < 0) throw Error(s.path("session.json").string(), "sequences", "no sequence named '" + q + "'");
  MarkersFromImagesResult res;
  const auto t0 = std::chrono::steady_clock::now();
  SpotCache cache;
  if (!o.keep_rig_frame) res.placement = place_rig(s, seqs, ci, ordered, o, cache);
  const auto t1 = std::chrono::steady_clock::now();
  res.placement_seconds = std::chrono::duration<double>(t1 - t0).count();
  std::error_code ec;
  if (!res.placement.moved) fs::remove(s.path(kPlacedRig), ec);  // an earlier run's placement no longer holds
  int total = 0;
  for (int i : seqs) total += static_cast<int>(s.sequences[i].frames.size());
  std::atomic<int> done{0};
  std::mutex mu;
  std::vector<std::vector<FrameMarkersReport>> per(seqs.size());
  // Sequences in parallel, and each sequence's cameras on the threads left over (a
  // sequence's frames go in order: each is named from the last).
  const int threads = o.threads > 0 ? o.threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  const int per_sequence = std::max(1, threads / std::max(1, static_cast<int>(seqs.size())));
  parallel_for(static_cast<int>(seqs.size()), o.threads, [&](int k) {
    per[k] = run_sequence(s, seqs[k], ordered, ci, base, o, cache, per_sequence, [&] {
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(mu);
        progress(d, total);
      }
    });
  });
  res.frames_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  res.threads = std::min(static_cast<int>(seqs.size()), o.threads > 0 ? o.threads : static_cast<int>(std::thread::hardware_concurrency()));
  for (auto& p : per) res.frames.insert(res.frames.end(), p.begin(), p.end());
  if (o.use) {
    for (int i : seqs)
      for (size_t fi = 0; fi < s.sequences[i].frames.size(); ++fi)
        s.sequences[i].frames[fi].markers = "markers-from-images/" + s.sequences[i].name + "/" + frame_stem(s.sequences[i], fi) + ".csv";
    write_session(s);
  }
  return res;
}

}  // namespace facerig
