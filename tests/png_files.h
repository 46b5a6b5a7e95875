// PNG files written byte by byte for the decoder's tests and fuzz seeds: every filter type
// (row y uses type y % 5), every colour type, the image data split over many IDAT chunks,
// which OpenCV's writer never does.
#pragma once
#include <libdeflate.h>

#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

namespace facerig::test {

struct PngSpec {
  int width = 0, height = 0;
  int depth = 8;   // 8 or 16 bits a sample
  int colour = 2;  // PNG colour type: 0 grey, 2 RGB, 3 palette, 4 grey and alpha, 6 RGBA
  int idat_bytes = 700;  // the compressed stream cut into chunks of this size
  int interlace = 0;     // written into IHDR only (the rows are not interlaced)
};

inline int png_channels(int colour) { return colour == 0 || colour == 3 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : 4; }

inline void put_be32(std::string& s, uint32_t v) {
  for (int k = 3; k >= 0; --k) s += static_cast<char>((v >> (8 * k)) & 0xff);
}

inline void put_chunk(std::string& s, const std::string& type, const std::string& data) {
  put_be32(s, static_cast<uint32_t>(data.size()));
  const std::string body = type + data;
  s += body;
  put_be32(s, libdeflate_crc32(0, body.data(), body.size()));
}

inline int png_paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return pa <= pb && pa <= pc ? a : pb <= pc ? b : c;
}

// Row `y`'s bytes filtered with type y % 5 against the row above (`up`, zeros for row 0).
inline std::string filtered_row(const std::vector<uint8_t>& row, const std::vector<uint8_t>& up, int y, size_t bpp) {
  const int type = y % 5;
  std::string out(1, static_cast<char>(type));
  for (size_t x = 0; x < row.size(); ++x) {
    const int a = x >= bpp ? row[x - bpp] : 0, b = up[x], c = x >= bpp ? up[x - bpp] : 0;
    const int predict = type == 0 ? 0 : type == 1 ? a : type == 2 ? b : type == 3 ? (a + b) / 2 : png_paeth(a, b, c);
    out += static_cast<char>((row[x] - predict) & 0xff);
  }
  return out;
}

// A whole PNG file of `samples` (row-major, png_channels(colour) a pixel; 16-bit values
// for depth 16); `palette` (RGB triples) goes into a PLTE chunk for colour type 3.
inline std::string png_file(const PngSpec& p, const std::vector<uint16_t>& samples, const std::vector<uint8_t>& palette = {}) {
  const size_t channels = size_t(png_channels(p.colour)), bytes = size_t(p.depth / 8), bpp = channels * bytes;
  const size_t row_bytes = size_t(p.width) * bpp;
  if (samples.size() != size_t(p.width) * size_t(p.height) * channels) throw std::invalid_argument("png_file: wrong sample count");
  std::string rows;
  std::vector<uint8_t> up(row_bytes, 0), row(row_bytes);
  for (int y = 0; y < p.height; ++y) {
    for (size_t k = 0; k < size_t(p.width) * channels; ++k) {
      const uint16_t v = samples[size_t(y) * size_t(p.width) * channels + k];
      if (bytes == 2) {
        row[2 * k] = static_cast<uint8_t>(v >> 8);
        row[2 * k + 1] = static_cast<uint8_t>(v & 0xff);
      } else {
        row[k] = static_cast<uint8_t>(v);
      }
    }
    rows += filtered_row(row, up, y, bpp);
    up = row;
  }
  libdeflate_compressor* c = libdeflate_alloc_compressor(6);
  std::string z(libdeflate_zlib_compress_bound(c, rows.size()), '\0');
  z.resize(libdeflate_zlib_compress(c, rows.data(), rows.size(), z.data(), z.size()));
  libdeflate_free_compressor(c);
  std::string s = "\x89PNG\r\n\x1a\n";
  std::string header;
  put_be32(header, static_cast<uint32_t>(p.width));
  put_be32(header, static_cast<uint32_t>(p.height));
  header += {static_cast<char>(p.depth), static_cast<char>(p.colour), 0, 0, static_cast<char>(p.interlace)};
  put_chunk(s, "IHDR", header);
  if (!palette.empty()) put_chunk(s, "PLTE", std::string(palette.begin(), palette.end()));
  for (size_t at = 0; at < z.size(); at += size_t(p.idat_bytes)) put_chunk(s, "IDAT", z.substr(at, size_t(p.idat_bytes)));
  put_chunk(s, "IEND", "");
  return s;
}

}  // namespace facerig::test
