#include "core/io/json.h"

#include "core/error.h"
#include "core/io/mesh_io.h"

namespace facerig {

nlohmann::json parse_json(const std::string& text, const std::string& file, const std::string& field) {
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) { throw Error(file, field, std::string("invalid JSON: ") + e.what()); }
}

nlohmann::json read_json_file(const std::filesystem::path& path) { return parse_json(read_text_file(path), path.string()); }

}  // namespace facerig
