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
  if (m.channels() == 4) cv::cvtColor(m, rgba, cv::COLOR_BGRA2RGBA);
  else if (m.channels() == 3) cv::cvtColor(m, rgba, cv::COLOR_BGR2RGBA);
  else cv::cvtColor(m, rgba, cv::COLOR_GRAY2RGBA);
  Image img{rgba.cols, rgba.rows, {}};
  img.rgba.assign(rgba.data, rgba.data + rgba.total() * 4);
  return img;
}

}  // namespace facerig
