// A small argument parser and the verb table of the facerig command line.
#pragma once
#include <Eigen/Core>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"

namespace facerig::cli {

// Parsed "--name value", "--flag" and positional arguments. Flags must be declared so that
// "--flag POSITIONAL" is not mistaken for an option with a value.
class Args {
 public:
  Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags);

  bool has(const std::string& name) const { return opts_.count(name) > 0; }
  std::string get(const std::string& name, const std::string& fallback = "") const;
  // Every value of an option given more than once, in order (get() gives the last).
  std::vector<std::string> get_all(const std::string& name) const;
  double get_double(const std::string& name, double fallback) const;
  long get_int(const std::string& name, long fallback) const;
  // "a,b,c": every item a finite number, or Error naming the option and the item.
  std::vector<double> get_doubles(const std::string& name) const;
  Eigen::Vector3d get_vec3(const std::string& name, const Eigen::Vector3d& fallback) const;
  const std::vector<std::string>& positional() const { return pos_; }
  bool help() const { return has("help") || has("h"); }
  // Throws facerig::Error for options not in `known`.
  void allow_only(const std::vector<std::string>& known) const;

 private:
  std::map<std::string, std::string> opts_;
  std::map<std::string, std::vector<std::string>> all_;
  std::vector<std::string> pos_;
};

struct Verb {
  std::string name;
  std::string summary;  // one line for `facerig --help`
  std::string help;     // the verb's own --help text
  std::function<int(const Args&)> run;
  std::vector<std::string> flags;  // options that take no value
};

const std::vector<Verb>& verbs();

// An error as the command line says it: core names the option it refuses by its field
// ("controls", "frames", "intensity"); on the command line that is the flag "--controls".
std::string cli_message(const Error& e);

// Prints progress "label: done/total" on stderr, overwriting the line on a terminal.
void progress(const std::string& label, size_t done, size_t total);

}  // namespace facerig::cli
