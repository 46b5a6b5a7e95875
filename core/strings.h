// Small string helpers shared by the CLI and the editor.
#pragma once
#include <string>
#include <vector>

namespace facerig {

// "a, b,,c " -> {"a", "b", "c"}: comma-separated items, spaces and tabs around each
// trimmed (one typed "lip_corners, chin"), empty ones dropped.
std::vector<std::string> split_list(const std::string& s);

// The items with `sep` between them.
std::string join(const std::vector<std::string>& items, const std::string& sep);

// The string with ASCII letters in lower case (file extensions, keywords); other bytes kept.
std::string ascii_lower(std::string s);

// Leading and trailing blanks (spaces, tabs, CR) removed.
std::string trim(const std::string& s);
// The whole string as a number, whatever the locale (from_chars); false when it is not one.
bool parse_double(const std::string& s, double& v);
bool parse_int(const std::string& s, int& v);

// While it lives, this thread formats and reads numbers the C way ('.' decimals, no digit
// grouping) whatever locale the process is in (POSIX uselocale): every text writer holds
// one, so a host program's or a user's LC_NUMERIC never changes a file. C++ streams that
// write files take std::locale::classic() instead (imbue).
class CNumbersInThisThread {
 public:
  CNumbersInThisThread();
  ~CNumbersInThisThread();
  CNumbersInThisThread(const CNumbersInThisThread&) = delete;
  CNumbersInThisThread& operator=(const CNumbersInThisThread&) = delete;

 private:
  void* previous_;
};

}  // namespace facerig
