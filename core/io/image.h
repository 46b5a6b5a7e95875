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

}  // namespace facerig
