#pragma once
// A PNG decoder for the files camera rigs and facerig write, about twice as fast as
// OpenCV's: the whole image stream inflated at once by libdeflate, rows unfiltered into the
// RGBA samples read_image returns. Decoding is most of the markers stage.
#include <string>

#include "core/io/image.h"

namespace facerig {

// Decodes `bytes` (a whole PNG file; `name` only names it in errors) into `out` when it is
// 8 or 16 bits a sample, grey, grey with alpha, RGB or RGBA, not interlaced and with no
// transparent colour: `out` is then what read_image gives for it (16-bit samples in
// rgba16, rgba scaled to 8 bits). Returns false, `out` untouched, for any other PNG (a
// palette, 1-4 bits, interlaced), which OpenCV reads instead. Throws Error naming the file
// and the chunk when the file is damaged (a checksum, a length, a stream that ends early).
bool decode_png(const std::string& bytes, const std::string& name, Image& out);

// Whether `bytes` start with the PNG signature.
bool is_png(const std::string& bytes);

}  // namespace facerig
