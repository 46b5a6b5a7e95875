// Small string helpers shared by the CLI and the editor.
#pragma once
#include <string>
#include <vector>

namespace facerig {

// "a,b,,c" -> {"a", "b", "c"}: comma-separated items, empty ones dropped.
std::vector<std::string> split_list(const std::string& s);

}  // namespace facerig
