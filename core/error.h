// The one error type of facerig's core: every refusal names the file, the field and why.
#pragma once
#include <filesystem>
#include <stdexcept>
#include <string>

namespace facerig {

class Error : public std::runtime_error {
 public:
  // file: the file at fault ("" when none); field: the key, line or element ("" when none).
  Error(std::string file, std::string field, std::string reason);

  const std::string& file() const { return file_; }
  const std::string& field() const { return field_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_, field_, reason_;
};

// Throws Error(file, field, reason) when cond is false.
inline void require(bool cond, const std::filesystem::path& file, const std::string& field, const std::string& reason) {
  if (!cond) throw Error(file.string(), field, reason);
}

}  // namespace facerig
