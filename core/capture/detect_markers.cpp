#include "core/capture/detect_markers.h"

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "core/align/global_fit.h"
#include "core/geom/kdtree.h"

namespace facerig {

// ===== detection

namespace {

// The green channel, stretched so that the image's brightest sample is 255 (on every
// file's own depth: a 16-bit file of a 10- or 12-bit sensor keeps every level it has, and
// an 8-bit and a 16-bit copy of one picture give the same values); `scale` says by how much.
template <typename T>
void stretched_green(const T* rgba, int rows, int cols, cv::Mat& g, float& scale) {
  const size_t n = size_t(rows) * size_t(cols);
  T hi = 0;
  for (size_t k = 0; k < n; ++k) hi = std::max({hi, rgba[4 * k], rgba[4 * k + 1], rgba[4 * k + 2]});
  scale = static_cast<float>(255.0 / std::max(double(hi), 1.0));
  g.create(rows, cols, CV_32F);
  float* out = g.ptr<float>();
  for (size_t k = 0; k < n; ++k) out[k] = float(rgba[4 * k + 1]) * scale;
}

void green_channel(const Image& img, cv::Mat& g, float& scale) {
  if (img.rgba16.empty())
    stretched_green(img.rgba.data(), img.height, img.width, g, scale);
  else
    stretched_green(img.rgba16.data(), img.height, img.width, g, scale);
}

// What the green is without its dots: its opening (erosion, then dilation) by a square of
// `width` pixels, which takes away every bump narrower than that and follows the face's
// edges (the opening never rises above the image). Worked at a quarter of the resolution:
// the background is smooth.
void background_of(const cv::Mat& e, double width, cv::Mat& bg) {
  const int f = 4;
  cv::Mat small;
  cv::resize(e, small, cv::Size(std::max(1, e.cols / f), std::max(1, e.rows / f)), 0, 0, cv::INTER_AREA);
  const int k = std::max(3, static_cast<int>(std::ceil(width / f)) | 1);
  const cv::Mat square = cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k));
  cv::morphologyEx(small, small, cv::MORPH_OPEN, square, cv::Point(-1, -1), 1, cv::BORDER_REPLICATE);
  cv::resize(small, bg, e.size(), 0, 0, cv::INTER_LINEAR);
}

// The image's noise σ in a - b: from the median absolute deviation over a sample of its
// pixels, which the few dot pixels do not move.
double noise_sigma(const cv::Mat& a, const cv::Mat& b, double floor) {
  std::vector<float> v;
  const size_t n = a.total();
  v.reserve(n / 61 + 1);
  for (size_t k = 0; k < n; k += 61) v.push_back(a.ptr<float>()[k] - b.ptr<float>()[k]);
  if (v.empty()) return floor;
  const auto mid = v.begin() + v.size() / 2;
  std::nth_element(v.begin(), mid, v.end());
  const float med = *mid;
  for (float& x : v) x = std::abs(x - med);
  std::nth_element(v.begin(), mid, v.end());
  return std::max(floor, 1.4826 * *mid);
}

// Full-image buffers, kept by each thread from one image to the next: a camera's images
// are all one size, and allocating them anew (tens of MB a frame) spent a fifth of the
// stage in page faults.
struct Workspace {
  cv::Mat green, smooth, bg, contrast;
  cv::Mat seeds;   // where a blob may start: contrast at its peak level
  cv::Mat labels;  // the blobs' numbers; 0 everywhere between images (see detect_spots)
  std::vector<int> stack, visited;
};
Workspace& workspace() {
  thread_local Workspace w;
  return w;
}

// The samples detection reads.
struct DotImage {
  const Image* img = nullptr;
  float scale = 1;   // the file's samples to the stretched scale (see green_channel)
  cv::Mat contrast;  // the green channel smoothed, minus its background: where the dots are found
  cv::Mat green, bg;  // the green channel and its background: the centres are measured on green - bg
  double sigma = 1, raw_sigma = 1;  // noise σ of contrast and of green - bg
  float grow = 0;                   // a blob's pixels: contrast at or above this (see at_least)
  const cv::Mat* labels = nullptr;  // the blobs that reach a peak, by number (peaked_blobs)
  // The blob a pixel is in: its number, -1 for a blob that reaches no peak (never
  // numbered), 0 outside every blob.
  int blob_at(int x, int y) const {
    const int l = labels->at<int>(y, x);
    return l != 0 ? l : contrast.at<float>(y, x) >= grow ? -1 : 0;
  }
  // Channel ch (0 R, 1 G, 2 B) at a pixel, stretched as the green, at the file's own depth.
  float sample(int x, int y, int ch) const {
    const size_t k = (static_cast<size_t>(y) * img->width + x) * 4 + ch;
    return scale * (img->rgba16.empty() ? float(img->rgba[k]) : float(img->rgba16[k]));
  }
};

// 8-connected pixels, as one component of a labelling: its box, its area, and its first
// pixel in raster order (y * width + x).
struct Component {
  cv::Rect box;
  int area = 0;
  size_t first = 0;
};

// Labels `id` into `labels` (continuous CV_32S, 0 where nothing is labelled yet) every pixel
// 8-connected to `seed` through pixels where in(x, y) holds; `visited` (optional) gets each
// one's index (y * cols + x).
template <typename In>
Component flood(cv::Mat& labels, int id, cv::Point seed, const In& in, std::vector<int>& stack, std::vector<int>* visited) {
  const int cols = labels.cols, rows = labels.rows;
  int* lab = labels.ptr<int>();
  Component c;
  int x0 = seed.x, x1 = seed.x, y0 = seed.y, y1 = seed.y, first = seed.y * cols + seed.x;
  lab[first] = id;
  stack.assign(1, first);
  while (!stack.empty()) {
    const int p = stack.back(), y = p / cols, x = p - y * cols;
    stack.pop_back();
    ++c.area;
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    first = std::min(first, p);
    if (visited) visited->push_back(p);
    for (int ny = std::max(0, y - 1); ny <= std::min(rows - 1, y + 1); ++ny)
      for (int nx = std::max(0, x - 1); nx <= std::min(cols - 1, x + 1); ++nx) {
        const int q = ny * cols + nx;
        if (lab[q] != 0 || !in(nx, ny)) continue;
        lab[q] = id;
        stack.push_back(q);
      }
  }
  c.box = cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1);
  c.first = static_cast<size_t>(first);
  return c;
}

// The least float whose value is at least v: a float compared with it says what the
// float's value compared with v would.
float at_least(double v) {
  float f = static_cast<float>(v);
  if (double(f) < v) f = std::nextafter(f, std::numeric_limits<float>::infinity());
  return f;
}

// The blobs of pixels whose contrast is at least `grow` (8-connected) that reach `seed`,
// numbered 1, 2, ... into w.labels in the raster order of their first pixels, as OpenCV's
// connectedComponents numbers them. Only they are visited: the noise's thousands of small
// blobs that reach no peak are never labelled (a full labelling was most of the time).
std::vector<Component> peaked_blobs(const cv::Mat& contrast, float grow, float seed, Workspace& w) {
  std::vector<Component> blobs;
  const auto in = [&](int x, int y) { return contrast.ptr<float>(y)[x] >= grow; };
  cv::compare(contrast, std::max(grow, seed), w.seeds, cv::CMP_GE);
  for (int y = 0; y < contrast.rows; ++y) {
    const uint8_t* row = w.seeds.ptr<uint8_t>(y);
    for (int x = 0; x < contrast.cols; ++x) {
      if (x % 8 == 0 && x + 8 <= contrast.cols && std::all_of(row + x, row + x + 8, [](uint8_t v) { return v == 0; })) {
        x += 7;  // eight pixels with no seed
        continue;
      }
      if (row[x] != 0 && w.labels.at<int>(y, x) == 0)
        blobs.push_back(flood(w.labels, static_cast<int>(blobs.size()) + 1, {x, y}, in, w.stack, &w.visited));
    }
  }
  std::vector<int> order(blobs.size()), number(blobs.size() + 1, 0);
  for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
  std::sort(order.begin(), order.end(), [&](int a, int b) { return blobs[a].first < blobs[b].first; });
  std::vector<Component> sorted;
  for (size_t k = 0; k < order.size(); ++k) {
    number[order[k] + 1] = static_cast<int>(k) + 1;
    sorted.push_back(blobs[order[k]]);
  }
  int* lab = w.labels.ptr<int>();
  for (const int p : w.visited) lab[p] = number[lab[p]];
  return sorted;
}

// One blob split into its dots (see dot_basins and blob_dots), over the blob's box: each
// pixel's dot (basins, 1-based, 0 outside the blob) and, where it is above its dot's cut,
// the part it is in (parts, the same numbers, 0 below every cut).
struct BlobCut {
  int blob = 0;
  cv::Rect box;
  cv::Mat basins, parts;
  // Whether image pixel (x, y), in the box, belongs to another of the blob's dots than `part`
  // (its part, or below the cut but in its basin: a bright neighbour's rim).
  bool other_dot(int x, int y, int part) const {
    if (!box.contains(cv::Point(x, y))) return false;
    const int b = basins.at<int>(y - box.y, x - box.x);
    return b != 0 && b != part;
  }
};

// Whether what a part adds to its surroundings is green: its mean colour less the median
// colour of the pixels around it that are in no dot's part, at least `min_green` in green
// and mostly green. A green dot over any skin adds mostly green; a white or grey spot, as
// bright in green, adds as much red and blue; skin beside a darker hole (an eye, the
// mouth) adds more blue. (Leaving a bright neighbour's rim out of the surroundings too
// named 0.3 % fewer markers on the 4-camera rig.)
bool adds_green(const DotImage& di, const BlobCut& cut, int part, const cv::Rect& part_box, double share, double min_green) {
  const cv::Mat& parts = cut.parts;
  const cv::Rect& box = cut.box;
  double mean[3] = {0, 0, 0};
  int n = 0;
  for (int y = part_box.y; y < part_box.y + part_box.height; ++y)
    for (int x = part_box.x; x < part_box.x + part_box.width; ++x)
      if (parts.at<int>(y - box.y, x - box.x) == part) {
        for (int ch = 0; ch < 3; ++ch) mean[ch] += di.sample(x, y, ch);
        ++n;
      }
  const cv::Rect ring =
      cv::Rect(part_box.x - 3, part_box.y - 3, part_box.width + 6, part_box.height + 6) & cv::Rect(0, 0, di.contrast.cols, di.contrast.rows);
  std::vector<float> around[3];
  for (int y = ring.y; y < ring.y + ring.height; ++y)
    for (int x = ring.x; x < ring.x + ring.width; ++x) {
      const int l = di.blob_at(x, y);
      const bool in_box = box.contains(cv::Point(x, y));
      if ((l == 0 || l == cut.blob) && !(in_box && parts.at<int>(y - box.y, x - box.x) != 0))
        for (int ch = 0; ch < 3; ++ch) around[ch].push_back(di.sample(x, y, ch));
    }
  if (n == 0 || around[0].empty()) return false;  // nothing around it to tell it from
  double d[3];
  for (int ch = 0; ch < 3; ++ch) {
    auto mid = around[ch].begin() + around[ch].size() / 2;
    std::nth_element(around[ch].begin(), mid, around[ch].end());
    d[ch] = mean[ch] / n - *mid;
  }
  return d[1] >= min_green && d[1] - std::max(d[0], d[2]) >= share * d[1];
}

// A part's centre: its green over the background (unsmoothed: smoothing pulls near dots
// together), less `weight_sigmas` of noise, over its box grown by a pixel (the rim counts
// too; other dots' pixels, their rims in their basins included, do not). False when
// nothing is left to weigh.
bool part_centre(const DotImage& di, const BlobCut& cut, int part, const cv::Rect& part_box, double weight_sigmas, cv::Point2d& centre) {
  const int x0 = std::max(0, part_box.x - 1), y0 = std::max(0, part_box.y - 1);
  const int x1 = std::min(di.contrast.cols - 1, part_box.x + part_box.width);
  const int y1 = std::min(di.contrast.rows - 1, part_box.y + part_box.height);
  double sw = 0, sx = 0, sy = 0;
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) {
      const int l = di.blob_at(x, y);
      if (l != 0 && l != cut.blob) continue;    // another blob's pixels
      if (cut.other_dot(x, y, part)) continue;  // another dot of this blob
      const double g = std::max(0.0, di.green.at<float>(y, x) - di.bg.at<float>(y, x) - weight_sigmas * di.raw_sigma);
      sw += g;
      sx += g * x;  // pixel centres at whole numbers, as OpenCV has them
      sy += g * y;
    }
  if (sw <= 0) return false;
  centre = {sx / sw, sy / sw};
  return true;
}

// The blob's dots: each of its peaks that stands out from the saddle where its flood meets a
// brighter one (prominence) by `min_prominence` and by `prominence_share` of its own height
// is a dot; a lower bump (noise on a dot's top, a shoulder) is part of the brighter dot.
// Pixels are flooded brightest first (a watershed by persistence), each into the brightest
// dot it touches. Returns each dot's peak; basins (box-sized, 0 outside the blob) gets each
// pixel's dot, 1-based, in the order of the dots' peaks (brightest first).
std::vector<float> dot_basins(const cv::Mat& lab, const cv::Mat& con, int blob, float min_prominence, double prominence_share,
                              cv::Mat& basins) {
  const int w = con.cols, h = con.rows;
  std::vector<int> order;
  std::vector<float> val(w * h);  // the box's contrast, row by row (the sort reads it often)
  for (int k = 0; k < w * h; ++k) {
    val[k] = con.at<float>(k / w, k % w);
    if (lab.at<int>(k / w, k % w) == blob) order.push_back(k);
  }
  const auto value = [&](int k) { return val[k]; };
  std::sort(order.begin(), order.end(), [&](int a, int b) { return value(a) != value(b) ? value(a) > value(b) : a < b; });
  std::vector<int> root(w * h, -1);  // a flooded pixel's component (union-find parent), -1 unflooded
  std::vector<float> peak(w * h, 0);
  std::vector<uint8_t> dot(w * h, 0);  // a component that outstood its first saddle
  const auto find = [&](int k) {
    while (root[k] != k) k = root[k] = root[root[k]];
    return k;
  };
  for (const int k : order) {
    const int y = k / w, x = k % w;
    std::array<int, 8> near;
    int nn = 0;
    for (int ny = std::max(0, y - 1); ny <= std::min(h - 1, y + 1); ++ny)
      for (int nx = std::max(0, x - 1); nx <= std::min(w - 1, x + 1); ++nx)
        if (root[ny * w + nx] >= 0) near[nn++] = find(ny * w + nx);
    const auto brighter = [&](int a, int b) { return peak[a] != peak[b] ? peak[a] > peak[b] : a < b; };
    for (int i = 1; i < nn; ++i)  // at most 8: by insertion, brightest first
      for (int j = i; j > 0 && brighter(near[j], near[j - 1]); --j) std::swap(near[j], near[j - 1]);
    nn = static_cast<int>(std::unique(near.begin(), near.begin() + nn) - near.begin());
    if (nn == 0) {
      root[k] = k, peak[k] = value(k);
      continue;
    }
    root[k] = near[0];  // into the brightest dot it touches
    for (int i = 1; i < nn; ++i) {
      const int r = near[i];
      if (dot[r]) continue;
      const float prominence = peak[r] - value(k);
      if (prominence >= min_prominence && prominence >= prominence_share * peak[r])
        dot[r] = 1;
      else
        root[r] = near[0];
    }
  }
  std::vector<int> roots;
  for (const int k : order)
    if (find(k) == k) roots.push_back(k);  // brightest first: a root is its component's first pixel
  basins = cv::Mat(con.size(), CV_32S, cv::Scalar(0));
  std::vector<float> peaks;
  for (const int r : roots) peaks.push_back(peak[r]);
  for (const int k : order)
    basins.at<int>(k / w, k % w) = 1 + static_cast<int>(std::find(roots.begin(), roots.end(), find(k)) - roots.begin());
  return peaks;
}

// The dots in one blob of pixels above the background (a dot with its blurred rim, two dots
// whose rims touch, or a few noisy pixels): the blob split into its dots (dot_basins), each
// cut at `value_fraction` of its own peak, so that a dim dot beside a bright one is cut at
// its own level (cut at the blob's brightest peak, a dot at a quarter of its neighbour's
// glow vanished); each part that is green and passes the shape tests, at its centre
// (part_centre, over its own basin).
void blob_dots(const DotImage& di, int blob, const cv::Rect& box, const DetectOptions& o, std::vector<cv::Point2d>& px,
               std::vector<int>& areas) {
  const cv::Mat lab = (*di.labels)(box), con = di.contrast(box);
  BlobCut cut;
  cut.blob = blob, cut.box = box;
  const std::vector<float> peaks =
      dot_basins(lab, con, blob, static_cast<float>(o.prominence_sigmas * di.sigma), o.prominence_share, cut.basins);
  cut.parts = cv::Mat(box.size(), CV_32S, cv::Scalar(0));
  std::vector<Component> found(peaks.size());
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const int b = cut.basins.at<int>(y, x);
      if (b == 0 || con.at<float>(y, x) < std::max(o.grow_sigmas * di.sigma, o.value_fraction * peaks[b - 1])) continue;
      cut.parts.at<int>(y, x) = b;
      Component& c = found[b - 1];
      c.box = c.area == 0 ? cv::Rect(x, y, 1, 1) : (c.box | cv::Rect(x, y, 1, 1));
      ++c.area;
    }
  for (size_t k = 0; k < found.size(); ++k) {
    if (peaks[k] < o.peak_sigmas * di.sigma) continue;
    const int i = static_cast<int>(k) + 1, area = found[k].area, w = found[k].box.width, h = found[k].box.height;
    if (area < o.min_area || area > o.max_area) continue;
    if (double(area) / (w * h) < o.min_fill || std::max(w, h) > o.max_aspect * std::min(w, h)) continue;
    const cv::Rect part_box = found[k].box + box.tl();
    if (!adds_green(di, cut, i, part_box, o.green_share, o.peak_sigmas * di.sigma)) continue;  // grey, white or skin: not a dot
    cv::Point2d c;
    if (!part_centre(di, cut, i, part_box, o.weight_sigmas, c)) continue;
    px.push_back(c);
    areas.push_back(area);
  }
}

// Pixel centres (distorted image) to undistorted normalised coordinates.
std::vector<cv::Point2d> undistorted(const std::vector<cv::Point2d>& px, const Camera& cam) {
  cv::Mat K, D;
  cv::Mat(3, 3, CV_64F, const_cast<double*>(Eigen::Matrix3d(cam.K.transpose()).data())).copyTo(K);
  D = (cv::Mat_<double>(1, 5) << cam.dist[0], cam.dist[1], cam.dist[2], cam.dist[3], cam.dist[4]);
  std::vector<cv::Point2d> und;
  cv::undistortPoints(px, und, K, D, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 30, 1e-10));
  return und;
}

}  // namespace

std::vector<Spot> detect_spots(const Image& img, const Camera& cam, const DetectOptions& o) {
  std::vector<Spot> out;
  if (img.width <= 0 || img.height <= 0) return out;
  DotImage di;
  di.img = &img;
  Workspace& w = workspace();
  green_channel(img, w.green, di.scale);
  cv::GaussianBlur(w.green, w.smooth, cv::Size(0, 0), o.smooth_px);
  background_of(w.smooth, o.background_px, w.bg);
  cv::subtract(w.smooth, w.bg, w.contrast);
  di.green = w.green;
  di.bg = w.bg;
  di.contrast = w.contrast;
  di.sigma = noise_sigma(w.smooth, w.bg, o.min_noise);
  di.raw_sigma = noise_sigma(w.green, w.bg, o.min_noise);
  // Pixels above the background, in blobs; each blob that reaches a peak cut at its own.
  di.grow = at_least(o.grow_sigmas * di.sigma);
  if (w.labels.size() != w.contrast.size() || w.labels.type() != CV_32S) w.labels = cv::Mat::zeros(w.contrast.size(), CV_32S);
  di.labels = &w.labels;
  const std::vector<Component> blobs = peaked_blobs(w.contrast, di.grow, at_least(o.peak_sigmas * di.sigma), w);
  std::vector<cv::Point2d> px;
  std::vector<int> areas;
  for (size_t i = 0; i < blobs.size(); ++i)
    if (blobs[i].area >= o.min_area) blob_dots(di, static_cast<int>(i) + 1, blobs[i].box, o, px, areas);
  for (const int p : w.visited) w.labels.ptr<int>()[p] = 0;  // all 0 again, for the next image
  w.visited.clear();
  if (px.empty()) return out;
  const std::vector<cv::Point2d> und = undistorted(px, cam);
  for (size_t i = 0; i < px.size(); ++i) out.push_back({{px[i].x, px[i].y}, {und[i].x, und[i].y}, areas[i]});
  return out;
}

// ===== triangulation

namespace {

// Pixel residual of X in camera c against a spot.
double reprojection_px(const Camera& cam, const Vec3& X, const Spot& s) {
  Eigen::Vector2d p;
  if (!cam.project(X, p)) return std::numeric_limits<double>::infinity();
  return (p - s.px).norm();
}

// How far past surface_mm a point lies from the scan (0 within it, or with no scan point).
double off_surface(const KdTree& surface, const Vec3& X, const TriangulateOptions& o) {
  double d2 = 0;
  if (surface.nearest(X, &d2) < 0) return 0;
  return std::max(0.0, std::sqrt(d2) - o.surface_mm);
}

double rms_of(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots, const Vec3& X, const std::vector<View>& views) {
  double s = 0;
  for (const View& v : views) s += std::pow(reprojection_px(rig.cameras[v.camera], X, spots[v.camera][v.spot]), 2);
  return std::sqrt(s / views.size());
}

}  // namespace

Vec3 triangulate_views(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots, const std::vector<View>& views) {
  // DLT on undistorted normalised coordinates: x × (R X + t) = 0, two rows a view.
  Eigen::MatrixXd A(2 * views.size(), 4);
  for (size_t i = 0; i < views.size(); ++i) {
    const Camera& c = rig.cameras[views[i].camera];
    const Eigen::Vector2d x = spots[views[i].camera][views[i].spot].xn;
    Eigen::Matrix<double, 3, 4> P;
    P << c.R, c.t;
    A.row(2 * i) = x.x() * P.row(2) - P.row(0);
    A.row(2 * i + 1) = x.y() * P.row(2) - P.row(1);
  }
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
  const Eigen::Vector4d h = svd.matrixV().col(3);
  Vec3 X = h.head<3>() / h[3];
  // Gauss-Newton on the normalised residuals, each weighted by its camera's focal length
  // (so it is the pixel error, the distortion's local scale aside).
  for (int it = 0; it < 8; ++it) {
    Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
    Vec3 g = Vec3::Zero();
    for (const View& v : views) {
      const Camera& c = rig.cameras[v.camera];
      const Vec3 q = c.to_camera(X);
      if (q.z() <= 1e-9) continue;
      const Eigen::Vector2d x = spots[v.camera][v.spot].xn;
      const double f = c.K(0, 0);
      const Eigen::Vector2d r = f * (Eigen::Vector2d(q.x() / q.z(), q.y() / q.z()) - x);
      Eigen::Matrix<double, 2, 3> dq;
      dq << 1 / q.z(), 0, -q.x() / (q.z() * q.z()), 0, 1 / q.z(), -q.y() / (q.z() * q.z());
      const Eigen::Matrix<double, 2, 3> J = f * dq * c.R;
      H += J.transpose() * J;
      g += J.transpose() * r;
    }
    const Vec3 step = H.ldlt().solve(-g);
    if (!step.allFinite()) break;
    X += step;
    if (step.norm() < 1e-7) break;
  }
  return X;
}

namespace {

struct Hypothesis {
  std::vector<View> views;
  Vec3 X;
  double rms;
  double off = 0;  // beyond surface_mm from the scan (mm; 0 within it or without a scan)
};

// Every other view with a spot at the hypothesis's projection (support_px) joins it.
void add_support(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots, const TriangulateOptions& o, Hypothesis& h) {
  for (int c = 0; c < static_cast<int>(rig.cameras.size()); ++c) {
    if (c == h.views[0].camera || c == h.views[1].camera) continue;
    Eigen::Vector2d p;
    if (!rig.cameras[c].project(h.X, p)) continue;
    int best = -1;
    double bd = o.support_px;
    for (size_t k = 0; k < spots[c].size(); ++k) {
      const double dk = (spots[c][k].px - p).norm();
      if (dk < bd) {
        bd = dk;
        best = static_cast<int>(k);
      }
    }
    if (best >= 0) h.views.push_back({c, best});
  }
}

// Hypotheses from every pair of views whose spots lie on each other's epipolar line,
// each grown by every other view with a spot at its projection.
std::vector<Hypothesis> pair_hypotheses(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots, const TriangulateOptions& o,
                                        const KdTree* surface) {
  const int nc = static_cast<int>(rig.cameras.size());
  std::vector<Hypothesis> hyp;
  for (int a = 0; a < nc; ++a)
    for (int b = a + 1; b < nc; ++b) {
      const Camera &ca = rig.cameras[a], &cb = rig.cameras[b];
      const Eigen::Matrix3d Rab = cb.R * ca.R.transpose();
      const Vec3 tab = cb.t - Rab * ca.t;
      Eigen::Matrix3d tx;
      tx << 0, -tab.z(), tab.y(), tab.z(), 0, -tab.x(), -tab.y(), tab.x(), 0;
      const Eigen::Matrix3d E = tx * Rab;  // x_bᵀ E x_a = 0
      for (size_t i = 0; i < spots[a].size(); ++i) {
        const Vec3 l = E * Vec3(spots[a][i].xn.x(), spots[a][i].xn.y(), 1);
        const double ln = l.head<2>().norm();
        if (ln < 1e-12) continue;
        for (size_t j = 0; j < spots[b].size(); ++j) {
          const double d = std::abs(l.dot(Vec3(spots[b][j].xn.x(), spots[b][j].xn.y(), 1))) / ln * cb.K(0, 0);
          if (d > o.epipolar_px) continue;
          Hypothesis h;
          h.views = {{a, static_cast<int>(i)}, {b, static_cast<int>(j)}};
          h.X = triangulate_views(rig, spots, h.views);
          if (ca.to_camera(h.X).z() <= 0 || cb.to_camera(h.X).z() <= 0) continue;
          add_support(rig, spots, o, h);
          if (h.views.size() > 2) h.X = triangulate_views(rig, spots, h.views);
          h.off = surface ? off_surface(*surface, h.X, o) : 0;
          h.rms = rms_of(rig, spots, h.X, h.views);
          hyp.push_back(std::move(h));
        }
      }
    }
  return hyp;
}

}  // namespace

std::vector<TriangulatedPoint> triangulate_spots(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots,
                                                 const TriangulateOptions& o, const KdTree* surface) {
  const int nc = static_cast<int>(rig.cameras.size());
  std::vector<Hypothesis> hyp = pair_hypotheses(rig, spots, o, surface);
  // Of points as well supported, the ones on the scan first (a dot, not two dots' rays
  // crossing), then the ones that fit their views best.
  std::sort(hyp.begin(), hyp.end(), [](const Hypothesis& x, const Hypothesis& y) {
    if (x.views.size() != y.views.size()) return x.views.size() > y.views.size();
    return x.off != y.off ? x.off < y.off : x.rms < y.rms;
  });
  std::vector<std::vector<uint8_t>> used(nc);
  for (int c = 0; c < nc; ++c) used[c].assign(spots[c].size(), 0);
  std::vector<TriangulatedPoint> out;
  for (auto& h : hyp) {
    std::vector<View> free_views;
    for (const View& v : h.views)
      if (!used[v.camera][v.spot]) free_views.push_back(v);
    if (free_views.size() < 2) continue;
    // The two views the hypothesis came from must both be free: otherwise it is a ghost
    // made of another point's spot.
    if (used[h.views[0].camera][h.views[0].spot] || used[h.views[1].camera][h.views[1].spot]) continue;
    Vec3 X = free_views.size() == h.views.size() ? h.X : triangulate_views(rig, spots, free_views);
    // Outlier views: dropped one at a time, worst first, while the rest keep two views.
    while (true) {
      double worst = 0;
      size_t wi = 0;
      for (size_t k = 0; k < free_views.size(); ++k) {
        const double e = reprojection_px(rig.cameras[free_views[k].camera], X, spots[free_views[k].camera][free_views[k].spot]);
        if (e > worst) {
          worst = e;
          wi = k;
        }
      }
      if (worst <= o.max_rms_px || free_views.size() <= 2) break;
      free_views.erase(free_views.begin() + wi);
      X = triangulate_views(rig, spots, free_views);
    }
    const double rms = rms_of(rig, spots, X, free_views);
    if (rms > o.max_rms_px) continue;
    for (const View& v : free_views) used[v.camera][v.spot] = 1;
    out.push_back({X, free_views, rms});
  }
  return out;
}

// ===== naming

std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost) {
  // Shortest augmenting paths with potentials (Kuhn-Munkres), O(rows² cols).
  const int n = static_cast<int>(cost.rows()), m = static_cast<int>(cost.cols());
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> u(n + 1, 0), v(m + 1, 0);
  std::vector<int> match(m + 1, 0), way(m + 1, 0);  // match[j]: row (1-based) holding column j
  for (int i = 1; i <= n; ++i) {
    match[0] = i;
    int j0 = 0;
    std::vector<double> minv(m + 1, inf);
    std::vector<uint8_t> done(m + 1, 0);
    do {
      done[j0] = 1;
      const int i0 = match[j0];
      double delta = inf;
      int j1 = 0;
      for (int j = 1; j <= m; ++j) {
        if (done[j]) continue;
        const double cur = cost(i0 - 1, j - 1) - u[i0] - v[j];
        if (cur < minv[j]) {
          minv[j] = cur;
          way[j] = j0;
        }
        if (minv[j] < delta) {
          delta = minv[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= m; ++j)
        if (done[j]) {
          u[match[j]] += delta;
          v[j] -= delta;
        } else {
          minv[j] -= delta;
        }
      j0 = j1;
    } while (match[j0] != 0);
    do {
      const int j1 = way[j0];
      match[j0] = match[j1];
      j0 = j1;
    } while (j0);
  }
  std::vector<int> col(n, -1);
  for (int j = 1; j <= m; ++j)
    if (match[j] > 0) col[match[j] - 1] = j - 1;
  return col;
}

LabelResult label_points(const std::vector<Vec3>& points, const MatX3& predicted, const LabelOptions& o, const MatX3* rivals) {
  const int nm = static_cast<int>(predicted.rows()), np = static_cast<int>(points.size());
  LabelResult r;
  r.markers = MarkerFrame::unseen(nm);
  r.point_of_marker.assign(nm, -1);
  r.unsure.assign(nm, 0);
  if (np == 0 || nm == 0) {
    r.unassigned_points = np;
    return r;
  }
  // Markers by points plus one "missing" column per marker, each at the gate's cost: a
  // marker takes a point only when it is nearer than the gate.
  const double big = 1e6;
  Eigen::MatrixXd cost = Eigen::MatrixXd::Constant(nm, np + nm, big);
  for (int m = 0; m < nm; ++m) {
    const Vec3 p = predicted.row(m);
    if (p.allFinite())
      for (int k = 0; k < np; ++k) {
        const double d = (points[k] - p).norm();
        if (d <= o.gate_mm) cost(m, k) = d;
      }
    cost(m, np + m) = o.gate_mm;
  }
  const std::vector<int> col = min_cost_assignment(cost);
  std::vector<uint8_t> taken(np, 0);
  for (int m = 0; m < nm; ++m) {
    const int k = col[m];
    if (k < 0 || k >= np || cost(m, k) >= big) continue;
    // Unsure: another point nearly as near as the one taken.
    const double d = cost(m, k);
    bool unsure = false;
    const double near = o.ambiguity_ratio * d + 0.5;
    for (int q = 0; q < np && !unsure; ++q)
      if (q != k && (points[q] - Vec3(predicted.row(m))).norm() < near) unsure = true;
    // Or another marker nearly as near the point: two markers could take it (not one the
    // layout puts on the same dot).
    const Vec3 own = predicted.row(m);
    const auto rival = [&](const Eigen::RowVector3d& at) {
      return at.allFinite() && (Vec3(at) - own).norm() > kSameDotMm && (points[k] - Vec3(at)).norm() < near;
    };
    for (int j = 0; j < nm && !unsure; ++j)
      if (j != m && rival(predicted.row(j))) unsure = true;
    for (Eigen::Index j = 0; rivals && j < rivals->rows() && !unsure; ++j)
      if (rival(rivals->row(j))) unsure = true;
    if (unsure) {
      ++r.ambiguous;
      r.unsure[m] = 1;
      continue;
    }
    r.point_of_marker[m] = k;
    r.markers.P.row(m) = points[k].transpose();
    r.markers.seen[m] = 1;
    taken[k] = 1;
  }
  for (int k = 0; k < np; ++k) r.unassigned_points += !taken[k];
  return r;
}

RigidTransform align_base_to_points(const MatX3& base, const std::vector<Vec3>& points) {
  if (points.size() < 3 || base.rows() < 3) return {};
  MatX3 Q(points.size(), 3);
  for (size_t k = 0; k < points.size(); ++k) Q.row(k) = points[k].transpose();
  const Vec3 cb = base.colwise().mean(), cq = Q.colwise().mean();
  const KdTree tree(Q);  // the ICP's nearest points (a brute-force search was a third of the frames' time)
  struct Start {
    RigidTransform T;
    int inliers = 0;
    double err = std::numeric_limits<double>::infinity();
  };
  // ICP through a schedule of gates: every base marker to its nearest point within the gate.
  auto icp = [&](Start& st, std::initializer_list<double> gates) {
    for (double gate : gates) {
      std::vector<int> bi, qi;
      for (Eigen::Index m = 0; m < base.rows(); ++m) {
        double d2 = 0;
        const int k = tree.nearest(st.T.apply(Vec3(base.row(m))), &d2);
        if (d2 <= gate * gate) {
          bi.push_back(static_cast<int>(m));
          qi.push_back(static_cast<int>(k));
        }
      }
      if (bi.size() < 3) return;
      MatX3 A(bi.size(), 3), B(bi.size(), 3);
      for (size_t k = 0; k < bi.size(); ++k) {
        A.row(k) = base.row(bi[k]);
        B.row(k) = Q.row(qi[k]);
      }
      st.T = kabsch(A, B);
      st.inliers = static_cast<int>(bi.size());
      st.err = (st.T.apply(A) - B).rowwise().norm().mean();
    }
  };
  auto better = [](const Start& a, const Start& b) { return a.inliers > b.inliers || (a.inliers == b.inliers && a.err < b.err); };
  // Coarse: rotations over all of SO(3) (the points may be in any frame), a few wide steps.
  std::vector<Start> coarse;
  for (const auto& R0 : rotation_samples()) {
    Start st;
    st.T.R = R0;
    st.T.T = cq - R0 * cb;
    icp(st, {30.0, 20.0, 12.0, 8.0});
    coarse.push_back(st);
  }
  std::sort(coarse.begin(), coarse.end(), better);
  // Fine: the best eight starts at least 15° apart, down to a 4 mm gate.
  Start best;
  std::vector<RigidTransform> tried;
  for (const auto& c : coarse) {
    if (tried.size() >= 8) break;
    if (std::any_of(tried.begin(), tried.end(),
                    [&](const RigidTransform& t) { return Eigen::AngleAxisd(t.R.transpose() * c.T.R).angle() < 15 * M_PI / 180; }))
      continue;
    tried.push_back(c.T);
    Start st = c;
    icp(st, {8.0, 6.0, 5.0, 4.0, 4.0, 4.0, 4.0});
    if (better(st, best)) best = st;
  }
  return best.T;
}

}  // namespace facerig
