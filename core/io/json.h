// JSON text and files: the one place facerig parses JSON, so that every error names the
// file (and the field) and no nlohmann exception (a syntax error, a number that overflows)
// escapes as anything but facerig::Error.
#pragma once
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "core/error.h"

namespace facerig {

nlohmann::json parse_json(const std::string& text, const std::string& file, const std::string& field = "");
// read_text_file (a byte-order mark is dropped) and parse_json.
nlohmann::json read_json_file(const std::filesystem::path& path);

// Runs fn, which reads the fields of parsed JSON; a nlohmann exception it lets through (a
// field of the wrong type, a list where an object belongs) comes back as Error naming the file.
template <typename Fn>
auto reading_json(const std::string& file, Fn&& fn) -> decltype(fn()) {
  try {
    return fn();
  } catch (const nlohmann::json::exception& e) { throw Error(file, "", std::string("unexpected JSON: ") + e.what()); }
}

}  // namespace facerig
