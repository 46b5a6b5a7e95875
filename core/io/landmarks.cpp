#include "core/io/landmarks.h"

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;

namespace {

// One data line's fields, trimmed; false for a header.
bool landmark_fields(const std::string& line, std::vector<std::string>& f) {
  f.clear();
  std::stringstream ss(line);
  std::string item;
  while (std::getline(ss, item, ',')) f.push_back(trim(item));
  return !((f.size() == 4 && f[0] == "name") || (f.size() == 3 && f[0] == "x"));
}

}  // namespace

std::vector<Landmark> read_landmark_rows(const fs::path& path) {
  std::istringstream in(read_text_file(path));
  std::vector<Landmark> out;
  std::string line;
  std::vector<std::string> f;
  int no = 0;
  size_t width = 0;  // 4 named, 3 bare: the file's first data line sets it
  while (std::getline(in, line)) {
    ++no;
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (line.empty() || line[0] == '#' || !landmark_fields(line, f)) continue;
    const std::string where = "line " + std::to_string(no);
    if (f.size() != 4 && f.size() != 3)
      throw Error(path.string(), where, "expected name,x,y,z or x,y,z (" + std::to_string(f.size()) + " fields)");
    if (width == 0) width = f.size();
    if (f.size() != width) throw Error(path.string(), where, "rows with and without names mixed in one file");
    Landmark l;
    if (width == 4) l.name = f[0];
    for (int c = 0; c < 3; ++c) {
      double v = 0;
      const std::string& field = f[c + width - 3];
      if (!parse_double(field, v) || !std::isfinite(v)) throw Error(path.string(), where, "'" + field + "' is not a finite number");
      l.p[c] = v;
    }
    for (const auto& o : out)
      if (!l.name.empty() && o.name == l.name) throw Error(path.string(), where, "landmark '" + l.name + "' is named twice");
    out.push_back(l);
  }
  return out;
}

std::vector<Landmark> read_landmarks(const fs::path& path) {
  std::vector<Landmark> rows = read_landmark_rows(path);
  if (!rows.empty() && rows[0].name.empty())
    throw Error(path.string(), "",
                "its " + std::to_string(rows.size()) +
                    " rows have no names: name them in order (a preset meshmonk5, ibug68, ibug51, or a comma list; "
                    "docs/landmarks.md)");
  return rows;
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

const std::vector<LandmarkPreset>& landmark_presets() {
  static const std::vector<LandmarkPreset> presets = [] {
    std::vector<LandmarkPreset> v = {{"meshmonk5", "MeshMonk 5 points", {"ibug39", "ibug42", "ibug30", "ibug48", "ibug54"}},
                                     {"ibug68", "iBUG 68", {}},
                                     {"ibug51", "iBUG 51 (no jaw line)", {}}};
    for (int k = 0; k < 68; ++k) v[1].names.push_back("ibug" + std::to_string(k));
    v[2].names.assign(v[1].names.begin() + 17, v[1].names.end());
    return v;
  }();
  return presets;
}

void name_landmarks(std::vector<Landmark>& rows, const std::string& preset_or_names) {
  std::vector<std::string> names;
  for (const auto& p : landmark_presets())
    if (p.id == preset_or_names) names = p.names;
  if (names.empty()) names = split_list(preset_or_names);
  if (names.size() == 1 && rows.size() != 1) {
    std::string ids;
    for (const auto& p : landmark_presets()) ids += (ids.empty() ? "" : ", ") + p.id + " (" + std::to_string(p.names.size()) + " rows)";
    throw Error("", "landmark names", "'" + preset_or_names + "' is no preset; the presets are " + ids + ", or give a comma list of names");
  }
  if (names.size() != rows.size())
    throw Error("", "landmark names",
                std::to_string(names.size()) + " names for " + std::to_string(rows.size()) + " rows: the counts must agree");
  for (size_t k = 0; k < rows.size(); ++k) rows[k].name = trim(names[k]);
}

namespace {

// The 68-point markup, region by region: first index, the region, and a word per point.
struct Region {
  int first;
  const char* where;
  std::vector<const char*> points;
};

const std::vector<Region>& ibug_regions() {
  static const std::vector<Region> r = {
      {0,
       "jaw line",
       {"at the right ear", "right", "right", "right", "right", "right", "right", "right, beside the chin", "chin, lowest point",
        "left, beside the chin", "left", "left", "left", "left", "left", "left", "at the left ear"}},
      {17, "right brow", {"outer end", "outer third", "middle", "inner third", "inner end"}},
      {22, "left brow", {"inner end", "inner third", "middle", "outer third", "outer end"}},
      {27, "nose", {"bridge, top (between the eyes)", "bridge", "bridge, lower", "tip"}},
      {31,
       "nose base",
       {"right nostril, outer edge", "right nostril", "below the tip (columella)", "left nostril", "left nostril, outer edge"}},
      {36, "right eye", {"outer corner", "upper lid, outer", "upper lid, inner", "inner corner", "lower lid, inner", "lower lid, outer"}},
      {42, "left eye", {"inner corner", "upper lid, inner", "upper lid, outer", "outer corner", "lower lid, outer", "lower lid, inner"}},
      {48,
       "outer lips",
       {"right mouth corner", "upper lip, right", "upper lip, right peak", "top of the upper lip (middle)", "upper lip, left peak",
        "upper lip, left", "left mouth corner", "lower lip, left", "lower lip, left of the middle", "bottom of the lower lip (middle)",
        "lower lip, right of the middle", "lower lip, right"}},
      {60,
       "inner lips",
       {"right corner", "upper, right", "upper, middle", "upper, left", "left corner", "lower, left", "lower, middle", "lower, right"}}};
  return r;
}

}  // namespace

std::string landmark_description(const std::string& name) {
  if (name.rfind("ibug", 0) != 0) return "";
  int k = -1;
  try {
    size_t used = 0;
    k = std::stoi(name.substr(4), &used);
    if (used + 4 != name.size()) return "";
  } catch (const std::exception&) { return ""; }
  for (const Region& r : ibug_regions())
    if (k >= r.first && k < r.first + static_cast<int>(r.points.size())) return std::string(r.where) + ": " + r.points[k - r.first];
  return "";
}

}  // namespace facerig
