// Little-endian binary buffers for model files: scalars, strings and Eigen matrices.
#pragma once
#include <Eigen/Core>
#include <cstring>
#include <string>

#include "core/error.h"

namespace facerig {

class ByteWriter {
 public:
  template <typename T>
  void put(const T& v) {
    bytes_.append(reinterpret_cast<const char*>(&v), sizeof(T));
  }
  void put_string(const std::string& s) {
    put<uint64_t>(s.size());
    bytes_ += s;
  }
  template <typename M>
  void put_matrix(const M& m) {
    put<uint64_t>(static_cast<uint64_t>(m.rows()));
    put<uint64_t>(static_cast<uint64_t>(m.cols()));
    for (Eigen::Index j = 0; j < m.cols(); ++j)
      for (Eigen::Index i = 0; i < m.rows(); ++i) put<double>(static_cast<double>(m(i, j)));
  }
  const std::string& bytes() const { return bytes_; }

 private:
  std::string bytes_;
};

class ByteReader {
 public:
  ByteReader(const std::string& bytes, size_t pos, size_t end, std::string file)
      : b_(bytes), pos_(pos), end_(end), file_(std::move(file)) {}
  template <typename T>
  T get() {
    need(sizeof(T));
    T v;
    std::memcpy(&v, b_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  std::string get_string() {
    const uint64_t n = get<uint64_t>();
    need(n);
    std::string s = b_.substr(pos_, n);
    pos_ += n;
    return s;
  }
  Eigen::MatrixXd get_matrix() {
    const uint64_t r = get<uint64_t>(), c = get<uint64_t>();
    if (r > (1u << 28) || c > (1u << 28) || (r && c > (end_ - pos_) / 8 / r + 1)) throw Error(file_, "payload", "matrix size is corrupt");
    need(r * c * 8);
    Eigen::MatrixXd m(r, c);
    if (r && c) std::memcpy(m.data(), b_.data() + pos_, r * c * 8);  // an empty matrix has no data pointer
    pos_ += r * c * 8;
    return m;
  }
  size_t position() const { return pos_; }

 private:
  void need(size_t n) const {
    if (pos_ + n > end_ || pos_ + n < pos_) throw Error(file_, "payload", "ends early (truncated or damaged)");
  }
  const std::string& b_;
  size_t pos_, end_;
  std::string file_;
};

}  // namespace facerig
