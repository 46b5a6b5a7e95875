// Small string helpers shared by the CLI and the editor.
#pragma once
#include <string>
#include <vector>

namespace facerig {

// "a,b,,c" -> {"a", "b", "c"}: comma-separated items, empty ones dropped.
std::vector<std::string> split_list(const std::string& s);

// Leading and trailing blanks (spaces, tabs, CR) removed.
std::string trim(const std::string& s);
// The whole string as a number, whatever the locale (from_chars); false when it is not one.
bool parse_double(const std::string& s, double& v);
bool parse_int(const std::string& s, int& v);

}  // namespace facerig
