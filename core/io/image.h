// RGBA images (OpenCV's codecs): written as PNG (renders, screenshots, golden tests), read
// from every format a camera writes (PNG 8 or 16 bits, JPEG, TIFF, BMP, PNM, WebP).
#pragma once
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace facerig {

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgba;  // rows top to bottom, 4 bytes a pixel
  // A 16-bit file's own samples, in the same order (empty for 8-bit files); rgba then
  // holds them scaled to 8 bits, for display. Detection reads these at full depth.
  std::vector<uint16_t> rgba16;
};

void write_png(const std::filesystem::path& path, const Image& img);
// Any image OpenCV decodes, grey, colour or with alpha, 8 or 16 bits a channel (deeper or
// floating-point samples are scaled to 16 bits). Throws Error naming the file when it is
// not an image.
// PNGs of 8 or 16 bits go through decode_png (core/io/png.h); every other file through
// decode_image_opencv.
Image read_image(const std::filesystem::path& path);
// The same into `into`, reusing its buffers (a camera's images one after another, without
// allocating and faulting in megabytes each time).
void read_image(const std::filesystem::path& path, Image& into);
// OpenCV's decoding of a whole image file's bytes; `name` names it in errors.
Image decode_image_opencv(const std::string& bytes, const std::string& name);
// Whether the file's extension is one of an image format read_image takes (any case).
bool is_image_file(const std::filesystem::path& path);
// The image files of a folder, sorted by name; throws Error naming the folder when it has none.
std::vector<std::filesystem::path> image_files(const std::filesystem::path& dir);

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
