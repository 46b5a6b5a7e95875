#include "core/io/png.h"

#include <libdeflate.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <vector>

#include "core/error.h"

namespace facerig {

namespace {

constexpr unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};

uint32_t big_endian(const unsigned char* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | uint32_t(p[3]);
}

struct PngHeader {
  uint32_t width = 0, height = 0;
  int depth = 0, colour = 0, interlace = 0;
  bool palette_or_key = false;  // a PLTE or tRNS chunk was seen
  // Samples a pixel: grey 1, grey and alpha 2, RGB 3, RGBA 4; 0 for a palette.
  int channels() const { return colour == 0 ? 1 : colour == 4 ? 2 : colour == 2 ? 3 : colour == 6 ? 4 : 0; }
  bool decodable() const {
    return channels() > 0 && (depth == 8 || depth == 16) && interlace == 0 && !palette_or_key && width > 0 && height > 0;
  }
};

PngHeader parse_header(const unsigned char* data, uint32_t length, const std::string& name) {
  if (length != 13) throw Error(name, "PNG chunk IHDR", "is " + std::to_string(length) + " bytes long, not 13");
  PngHeader h;
  h.width = big_endian(data);
  h.height = big_endian(data + 4);
  h.depth = data[8];
  h.colour = data[9];
  h.interlace = data[12];
  return h;
}

// Walks the file's chunks up to IEND, checking each one's CRC, and joins the IDAT chunks'
// data into `stream` (one zlib stream, split across chunks by the writer).
PngHeader read_chunks(const std::string& bytes, const std::string& name, std::vector<unsigned char>& stream) {
  const auto* p = reinterpret_cast<const unsigned char*>(bytes.data());
  PngHeader h;
  bool header = false;
  for (size_t at = sizeof kSignature;;) {
    if (at + 12 > bytes.size()) throw Error(name, "PNG chunks", "the file ends before its IEND chunk");
    const uint32_t length = big_endian(p + at);
    const std::string type(reinterpret_cast<const char*>(p + at + 4), 4);
    if (length > bytes.size() - at - 12) throw Error(name, "PNG chunk " + type, "is longer than the rest of the file");
    const unsigned char* data = p + at + 8;
    if (libdeflate_crc32(0, p + at + 4, length + 4) != big_endian(data + length))
      throw Error(name, "PNG chunk " + type, "its checksum does not match its contents: the file is damaged");
    if (type == "IHDR") {
      h = parse_header(data, length, name);
      header = true;
    } else if (type == "IDAT") {
      stream.insert(stream.end(), data, data + length);
    } else if (type == "PLTE" || type == "tRNS") {
      h.palette_or_key = true;
    } else if (type == "IEND") {
      break;
    }
    at += 12 + size_t(length);
  }
  if (!header) throw Error(name, "PNG chunk IHDR", "is missing");
  h.palette_or_key = h.palette_or_key || h.colour == 3;
  return h;
}

// The rows' bytes, each led by its filter type byte. False when the stream holds more than
// the rows (libpng reads past such a tail; OpenCV is left to).
bool inflate_rows(const std::vector<unsigned char>& stream, unsigned char* raw, size_t size, const std::string& name) {
  const std::unique_ptr<libdeflate_decompressor, decltype(&libdeflate_free_decompressor)> d(
      libdeflate_alloc_decompressor(), &libdeflate_free_decompressor);
  if (!d) throw Error(name, "", "out of memory for the PNG decompressor");
  const libdeflate_result r = libdeflate_zlib_decompress(d.get(), stream.data(), stream.size(), raw, size, nullptr);
  if (r == LIBDEFLATE_INSUFFICIENT_SPACE) return false;
  if (r == LIBDEFLATE_SHORT_OUTPUT) throw Error(name, "PNG image data", "end before the image's last row");
  if (r != LIBDEFLATE_SUCCESS) throw Error(name, "PNG image data", "the compressed image data are damaged");
  return true;
}

unsigned char paeth(int a, int b, int c) {
  const int p = a + b - c, pa = std::abs(p - a), pb = std::abs(p - b), pc = std::abs(p - c);
  return static_cast<unsigned char>(pa <= pb && pa <= pc ? a : pb <= pc ? b : c);
}

// The Sub filter undone for 4-byte pixels (8-bit RGBA, 16-bit grey and alpha), a pixel at a
// time: the four bytes added to the pixel on the left at once, each modulo 256 (the top
// bits added apart so that no carry crosses into the next byte).
void sub_four(unsigned char* r, size_t n) {
  uint32_t left = 0;
  for (size_t x = 0; x + 4 <= n; x += 4) {
    uint32_t v = 0;
    std::memcpy(&v, r + x, 4);
    v = ((v & 0x7f7f7f7fu) + (left & 0x7f7f7f7fu)) ^ ((v ^ left) & 0x80808080u);
    std::memcpy(r + x, &v, 4);
    left = v;
  }
}

// Undoes one row's filter in place (PNG specification, section 9): each byte from its
// filtered value, the unfiltered byte `bpp` to its left and the row above (`up`).
void unfilter_row(int type, unsigned char* r, const unsigned char* up, size_t n, size_t bpp) {
  const auto add = [](unsigned char& x, int v) { x = static_cast<unsigned char>(x + v); };
  switch (type) {
    case 1:
      if (bpp == 4) {
        sub_four(r, n);
      } else {
        for (size_t x = bpp; x < n; ++x) add(r[x], r[x - bpp]);
      }
      break;
    case 2:
      for (size_t x = 0; x < n; ++x) add(r[x], up[x]);
      break;
    case 3:
      for (size_t x = 0; x < n; ++x) add(r[x], ((x >= bpp ? r[x - bpp] : 0) + up[x]) >> 1);
      break;
    case 4:
      for (size_t x = 0; x < bpp && x < n; ++x) add(r[x], up[x]);
      for (size_t x = bpp; x < n; ++x) add(r[x], paeth(r[x - bpp], up[x], up[x - bpp]));
      break;
    default:
      break;
  }
}

void unfilter(unsigned char* raw, const PngHeader& h, const std::string& name) {
  const size_t bpp = size_t(h.channels()) * size_t(h.depth / 8), n = size_t(h.width) * bpp;
  const std::vector<unsigned char> zero(n, 0);
  for (uint32_t y = 0; y < h.height; ++y) {
    unsigned char* row = raw + size_t(y) * (n + 1);
    if (row[0] > 4) throw Error(name, "PNG row " + std::to_string(y), "has filter type " + std::to_string(row[0]) + " (0-4 exist)");
    unfilter_row(row[0], row + 1, y ? row + 1 - (n + 1) : zero.data(), n, bpp);
  }
}

// A pixel's samples as R, G, B, A: grey is spread over R, G and B; no alpha reads opaque.
template <typename T>
void spread(const T* s, int channels, T opaque, T* o) {
  const bool colour = channels >= 3;
  o[0] = s[0];
  o[1] = colour ? s[1] : s[0];
  o[2] = colour ? s[2] : s[0];
  o[3] = channels == 4 ? s[3] : channels == 2 ? s[1] : opaque;
}

void to_rgba(const unsigned char* raw, const PngHeader& h, Image& out) {
  const int c = h.channels();
  const size_t w = h.width, n = w * size_t(c) * size_t(h.depth / 8), pixels = w * h.height;
  out.width = static_cast<int>(h.width);
  out.height = static_cast<int>(h.height);
  out.rgba.resize(pixels * 4);  // every sample is written below
  out.rgba16.clear();
  if (h.depth == 8) {
    for (size_t y = 0; y < h.height; ++y) {
      const unsigned char* row = raw + y * (n + 1) + 1;
      if (c == 4) {
        std::memcpy(&out.rgba[y * w * 4], row, n);
        continue;
      }
      for (size_t x = 0; x < w; ++x) spread<unsigned char>(row + x * c, c, 255, &out.rgba[(y * w + x) * 4]);
    }
    return;
  }
  out.rgba16.resize(pixels * 4);
  uint16_t s[4] = {0, 0, 0, 0};
  for (size_t y = 0; y < h.height; ++y) {
    const unsigned char* row = raw + y * (n + 1) + 1;
    for (size_t x = 0; x < w; ++x) {
      for (int k = 0; k < c; ++k) s[k] = static_cast<uint16_t>((row[(x * c + k) * 2] << 8) | row[(x * c + k) * 2 + 1]);
      spread<uint16_t>(s, c, 65535, &out.rgba16[(y * w + x) * 4]);
    }
  }
  // Rounded to the nearest 8-bit level, as OpenCV's convertTo by 1/257 does.
  for (size_t k = 0; k < out.rgba16.size(); ++k) out.rgba[k] = static_cast<unsigned char>((out.rgba16[k] + 128) / 257);
}

}  // namespace

bool is_png(const std::string& bytes) {
  return bytes.size() >= sizeof kSignature && std::memcmp(bytes.data(), kSignature, sizeof kSignature) == 0;
}

bool decode_png(const std::string& bytes, const std::string& name, Image& out) {
  if (!is_png(bytes)) return false;
  // Kept by each thread from one file to the next, as read_image keeps the file's bytes.
  thread_local std::vector<unsigned char> stream, raw;
  stream.clear();
  const PngHeader h = read_chunks(bytes, name, stream);
  if (!h.decodable()) return false;
  const size_t row_bytes = size_t(h.width) * size_t(h.channels()) * size_t(h.depth / 8);
  if (row_bytes + 1 > (size_t(1) << 32) / h.height) throw Error(name, "PNG chunk IHDR", "the image is too large to decode (4 GB or more)");
  // Deflate packs at most 1032 bytes into one: a header larger than its data can hold is
  // refused before anything is allocated for it.
  if (size_t(h.height) * (row_bytes + 1) / 1032 > stream.size() + 64)
    throw Error(name, "PNG image data", "end before the image's last row (" + std::to_string(stream.size()) + " bytes for " +
                                            std::to_string(h.width) + " x " + std::to_string(h.height) + " pixels)");
  raw.resize(size_t(h.height) * (row_bytes + 1));
  if (!inflate_rows(stream, raw.data(), raw.size(), name)) return false;
  unfilter(raw.data(), h, name);
  to_rgba(raw.data(), h, out);
  return true;
}

}  // namespace facerig
