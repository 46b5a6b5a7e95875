#include "error.h"

namespace facerig {

static std::string compose(const std::string& file, const std::string& field, const std::string& reason) {
  std::string s;
  if (!file.empty()) s += file + ": ";
  if (!field.empty()) s += field + ": ";
  return s + reason;
}

Error::Error(std::string file, std::string field, std::string reason)
    : std::runtime_error(compose(file, field, reason)), file_(std::move(file)), field_(std::move(field)), reason_(std::move(reason)) {}

}  // namespace facerig
