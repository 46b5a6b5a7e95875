#include "core/io/landmarks.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;

std::vector<Landmark> read_landmarks(const fs::path& path) {
  std::istringstream in(read_text_file(path));
  std::vector<Landmark> out;
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string item;
    while (std::getline(ss, item, ',')) f.push_back(trim(item));
    if (f.size() == 4 && f[0] == "name") continue;  // header
    if (f.size() != 4)
      throw Error(path.string(), "line " + std::to_string(no), "expected name,x,y,z (" + std::to_string(f.size()) + " fields)");
    Landmark l;
    l.name = f[0];
    for (int c = 0; c < 3; ++c) {
      double v = 0;
      if (!parse_double(f[c + 1], v) || !std::isfinite(v))
        throw Error(path.string(), "line " + std::to_string(no), "'" + f[c + 1] + "' is not a finite number");
      l.p[c] = v;
    }
    for (const auto& o : out)
      if (o.name == l.name) throw Error(path.string(), "line " + std::to_string(no), "landmark '" + l.name + "' is named twice");
    out.push_back(l);
  }
  return out;
}

void write_landmarks(const fs::path& path, const std::vector<Landmark>& landmarks) {
  const CNumbersInThisThread c_numbers;
  std::string out = "name,x,y,z\n";
  char buf[128];
  for (const auto& l : landmarks) {
    std::snprintf(buf, sizeof buf, ",%.6f,%.6f,%.6f\n", l.p.x(), l.p.y(), l.p.z());
    out += l.name + buf;
  }
  write_file_atomically(path, out);
}

}  // namespace facerig
