// 8-bit RGBA images as PNG (OpenCV's codecs), for renders, screenshots and golden tests.
#pragma once
#include <filesystem>
#include <vector>

namespace facerig {

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgba;  // rows top to bottom, 4 bytes a pixel
};

void write_png(const std::filesystem::path& path, const Image& img);
Image read_png(const std::filesystem::path& path);  // throws Error for unreadable files

// How two images of the same size differ: pixels whose largest channel difference
// exceeds `threshold` (0-255) count as differing.
struct ImageDiff {
  bool same_size = false;
  double differing_fraction = 1.0;
  int max_difference = 255;
};
ImageDiff compare_images(const Image& a, const Image& b, int threshold = 24);
// A picture of the difference: differing pixels red over a faded copy of `a`.
Image diff_image(const Image& a, const Image& b, int threshold = 24);

}  // namespace facerig
