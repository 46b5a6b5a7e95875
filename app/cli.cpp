#include "app/cli.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <unistd.h>

#include "core/error.h"

namespace facerig::cli {

Args::Args(const std::vector<std::string>& argv, const std::vector<std::string>& flags) {
  auto is_flag = [&](const std::string& n) { return n == "help" || n == "h" || std::find(flags.begin(), flags.end(), n) != flags.end(); };
  for (size_t i = 0; i < argv.size(); ++i) {
    const std::string& a = argv[i];
    if (a.size() > 1 && a[0] == '-' && !(a.size() > 1 && (std::isdigit(static_cast<unsigned char>(a[1])) || a[1] == '.'))) {
      std::string name = a.substr(a[1] == '-' ? 2 : 1);
      const size_t eq = name.find('=');
      if (eq != std::string::npos) {
        opts_[name.substr(0, eq)] = name.substr(eq + 1);
        all_[name.substr(0, eq)].push_back(name.substr(eq + 1));
      } else if (is_flag(name)) {
        opts_[name] = "1";
      } else {
        if (i + 1 >= argv.size()) throw Error("", "--" + name, "needs a value");
        opts_[name] = argv[++i];
        all_[name].push_back(argv[i]);
      }
    } else {
      pos_.push_back(a);
    }
  }
}

std::string Args::get(const std::string& name, const std::string& fallback) const {
  auto it = opts_.find(name);
  return it == opts_.end() ? fallback : it->second;
}

std::vector<std::string> Args::get_all(const std::string& name) const {
  auto it = all_.find(name);
  return it == all_.end() ? std::vector<std::string>{} : it->second;
}

double Args::get_double(const std::string& name, double fallback) const {
  if (!has(name)) return fallback;
  const std::string s = get(name);
  double v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) throw Error("", "--" + name, "'" + s + "' is not a number");
  return v;
}

std::vector<double> Args::get_doubles(const std::string& name) const {
  std::vector<double> out;
  const std::string s = get(name);
  size_t at = 0;
  while (at <= s.size()) {
    const size_t comma = std::min(s.find(',', at), s.size());
    const std::string item = s.substr(at, comma - at);
    double v = 0;
    auto [p, ec] = std::from_chars(item.data(), item.data() + item.size(), v);
    if (item.empty() || ec != std::errc() || p != item.data() + item.size() || !std::isfinite(v))
      throw Error("", "--" + name, "'" + item + "' is not a number (in '" + s + "')");
    out.push_back(v);
    at = comma + 1;
  }
  return out;
}

Eigen::Vector3d Args::get_vec3(const std::string& name, const Eigen::Vector3d& fallback) const {
  if (!has(name)) return fallback;
  const std::vector<double> v = get_doubles(name);
  if (v.size() != 3) throw Error("", "--" + name, "expected three numbers x,y,z (got '" + get(name) + "')");
  return {v[0], v[1], v[2]};
}

long Args::get_int(const std::string& name, long fallback) const {
  if (!has(name)) return fallback;
  const std::string s = get(name);
  long v = 0;
  auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || p != s.data() + s.size()) throw Error("", "--" + name, "'" + s + "' is not an integer");
  return v;
}

void Args::allow_only(const std::vector<std::string>& known) const {
  for (const auto& [k, v] : opts_) {
    if (k == "help" || k == "h") continue;
    if (std::find(known.begin(), known.end(), k) == known.end()) throw Error("", "--" + k, "unknown option (see --help)");
  }
}

void progress(const std::string& label, size_t done, size_t total) {
  static const bool tty = ::isatty(2);
  if (tty) {
    std::fprintf(stderr, "\r%s: %zu/%zu", label.c_str(), done, total);
    if (done == total) std::fprintf(stderr, "\n");
  } else if (done == total || total < 20 || done % (total / 10) == 0) {
    std::fprintf(stderr, "%s: %zu/%zu\n", label.c_str(), done, total);
  }
  std::fflush(stderr);
}

std::string cli_message(const Error& e) {
  // The core's names of the options the command line has as flags.
  static const std::map<std::string, std::string> flags = {{"controls", "--controls"},
                                                           {"method", "--method"},
                                                           {"frames", "--frames"},
                                                           {"sequences", "--sequences"},
                                                           {"fps", "--fps"},
                                                           {"intensity", "--intensity"},
                                                           {"out", "--out"},
                                                           {"use_truth", "--use-truth"},
                                                           {"stiffness", "--stiffness"},
                                                           {"units", "--units"},
                                                           {"size", "--size"},
                                                           {"view", "--view"},
                                                           {"only", "--only"}};
  const auto it = flags.find(e.field());
  if (it == flags.end()) return e.what();
  return (e.file().empty() ? std::string() : e.file() + ": ") + it->second + ": " + e.reason();
}

}  // namespace facerig::cli
