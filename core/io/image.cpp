#include "core/io/image.h"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "core/io/mesh_io.h"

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

Image read_png(const std::filesystem::path& path) {
  const std::string bytes = read_file_bytes(path);
  const cv::Mat raw(1, static_cast<int>(bytes.size()), CV_8UC1, const_cast<char*>(bytes.data()));
  cv::Mat m = cv::imdecode(raw, cv::IMREAD_UNCHANGED);
  if (m.empty()) throw Error(path.string(), "", "not a readable PNG image");
  cv::Mat rgba;
  if (m.channels() == 4)
    cv::cvtColor(m, rgba, cv::COLOR_BGRA2RGBA);
  else if (m.channels() == 3)
    cv::cvtColor(m, rgba, cv::COLOR_BGR2RGBA);
  else
    cv::cvtColor(m, rgba, cv::COLOR_GRAY2RGBA);
  Image img{rgba.cols, rgba.rows, {}};
  img.rgba.assign(rgba.data, rgba.data + rgba.total() * 4);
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
