#include "core/io/image.h"

#include <algorithm>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/io/png.h"
#include "core/strings.h"

namespace facerig {

void write_png(const std::filesystem::path& path, const Image& img) {
  if (img.width <= 0 || img.height <= 0 || img.rgba.size() != size_t(img.width) * img.height * 4)
    throw Error(path.string(), "", "image has no pixels or the wrong size");
  cv::Mat rgba(img.height, img.width, CV_8UC4, const_cast<unsigned char*>(img.rgba.data())), bgra;
  cv::cvtColor(rgba, bgra, cv::COLOR_RGBA2BGRA);
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", bgra, bytes)) throw Error(path.string(), "", "PNG encoding failed");
  write_file_atomically(path, std::string(bytes.begin(), bytes.end()));
}

namespace {

// OpenCV's decoded samples (grey, BGR or BGRA, any depth) as RGBA of the same depth,
// 8 or 16 bits (deeper or floating-point samples scaled to 16 bits).
cv::Mat to_rgba(const cv::Mat& m) {
  cv::Mat src = m;
  if (m.depth() != CV_8U && m.depth() != CV_16U) {
    double lo = 0, hi = 0;
    cv::minMaxLoc(m.reshape(1), &lo, &hi);
    const double scale = m.depth() == CV_32F || m.depth() == CV_64F ? (hi <= 1.0 ? 65535.0 : 65535.0 / hi) : 65535.0 / std::max(hi, 1.0);
    m.convertTo(src, CV_16U, scale);
  }
  cv::Mat rgba;
  if (src.channels() == 4)
    cv::cvtColor(src, rgba, cv::COLOR_BGRA2RGBA);
  else if (src.channels() == 3)
    cv::cvtColor(src, rgba, cv::COLOR_BGR2RGBA);
  else
    cv::cvtColor(src, rgba, cv::COLOR_GRAY2RGBA);
  return rgba;
}

}  // namespace

bool is_image_file(const std::filesystem::path& path) {
  static const char* const kExtensions[] = {".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".pgm", ".ppm", ".pnm", ".webp"};
  const std::string ext = ascii_lower(path.extension().string());
  return std::any_of(std::begin(kExtensions), std::end(kExtensions), [&](const char* e) { return ext == e; });
}

std::vector<std::filesystem::path> image_files(const std::filesystem::path& dir) {
  std::vector<std::filesystem::path> files;
  std::error_code ec;
  for (const auto& e : std::filesystem::directory_iterator(dir, ec))
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
  if (ec) throw Error(dir.string(), "", "cannot list the folder: " + ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) throw Error(dir.string(), "", "holds no image (PNG, JPEG, TIFF, BMP, PNM or WebP)");
  return files;
}

Image decode_image_opencv(const std::string& bytes, const std::string& name) {
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  const cv::Mat m = cv::imdecode(raw, cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
  if (m.empty()) throw Error(name, "", "not an image this build reads (PNG, JPEG, TIFF, BMP, PNM or WebP)");
  const cv::Mat rgba = to_rgba(m);
  Image img{rgba.cols, rgba.rows, {}, {}};
  if (rgba.depth() == CV_16U) {
    img.rgba16.assign(rgba.ptr<uint16_t>(), rgba.ptr<uint16_t>() + rgba.total() * 4);
    cv::Mat eight;
    rgba.convertTo(eight, CV_8U, 1.0 / 257);
    img.rgba.assign(eight.data, eight.data + eight.total() * 4);
  } else {
    img.rgba.assign(rgba.data, rgba.data + rgba.total() * 4);
  }
  return img;
}

void read_image(const std::filesystem::path& path, Image& into) {
  thread_local std::string bytes;  // a camera's files, one after another, in one buffer
  read_file_bytes(path, bytes);
  if (!decode_png(bytes, path.string(), into)) into = decode_image_opencv(bytes, path.string());
}

Image read_image(const std::filesystem::path& path) {
  Image img;
  read_image(path, img);
  return img;
}

static int pixel_difference(const Image& a, const Image& b, size_t p) {
  int d = 0;
  for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(int(a.rgba[p * 4 + c]) - int(b.rgba[p * 4 + c])));
  return d;
}

ImageDiff compare_images(const Image& a, const Image& b, int threshold) {
  ImageDiff r;
  r.same_size = a.width == b.width && a.height == b.height && a.rgba.size() == b.rgba.size();
  if (!r.same_size || a.rgba.empty()) return r;
  const size_t n = a.rgba.size() / 4;
  size_t differing = 0;
  r.max_difference = 0;
  for (size_t p = 0; p < n; ++p) {
    const int d = pixel_difference(a, b, p);
    r.max_difference = std::max(r.max_difference, d);
    differing += d > threshold;
  }
  r.differing_fraction = double(differing) / n;
  return r;
}

Image diff_image(const Image& a, const Image& b, int threshold) {
  Image out = a;
  if (a.rgba.size() != b.rgba.size()) return out;
  for (size_t p = 0; p < a.rgba.size() / 4; ++p) {
    const bool bad = pixel_difference(a, b, p) > threshold;
    for (int c = 0; c < 3; ++c) out.rgba[p * 4 + c] = bad ? (c == 0 ? 255 : 0) : static_cast<unsigned char>(a.rgba[p * 4 + c] / 3 + 150);
    out.rgba[p * 4 + 3] = 255;
  }
  return out;
}

}  // namespace facerig
