#include <charconv>
#include <cmath>
#include <set>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"
#include "core/io/session.h"
#include "core/strings.h"

namespace facerig {

using nlohmann::json;

const char* to_string(MarkerRole role) {
  switch (role) {
    case MarkerRole::Candidate:
      return "candidate";
    case MarkerRole::Reference:
      return "reference";
    case MarkerRole::Dense:
      return "dense";
  }
  return "?";
}

int Layout::index_of(const std::string& name) const {
  for (size_t i = 0; i < markers.size(); ++i)
    if (markers[i].name == name) return static_cast<int>(i);
  return -1;
}

int Layout::group_index(const std::string& name) const {
  for (size_t i = 0; i < groups.size(); ++i)
    if (groups[i].name == name) return static_cast<int>(i);
  return -1;
}

std::vector<int> Layout::with_role(MarkerRole role) const {
  std::vector<int> out;
  for (size_t i = 0; i < markers.size(); ++i)
    if (markers[i].role == role) out.push_back(static_cast<int>(i));
  return out;
}

void validate_layout(const Layout& layout, const std::string& file) {
  std::set<std::string> names;
  for (const auto& m : layout.markers) {
    if (m.name.empty()) throw Error(file, "markers", "a marker has an empty name");
    if (!names.insert(m.name).second) throw Error(file, "markers", "marker name '" + m.name + "' appears twice");
  }
  std::vector<int> membership(layout.markers.size(), 0);
  for (const auto& g : layout.groups)
    for (int i : g.markers) {
      if (layout.markers[i].role != MarkerRole::Candidate)
        throw Error(file, "groups." + g.name, "'" + layout.markers[i].name + "' is not a candidate marker");
      ++membership[i];
    }
  for (size_t i = 0; i < layout.markers.size(); ++i) {
    const auto& m = layout.markers[i];
    if (m.role != MarkerRole::Candidate) continue;
    if (membership[i] != 1)
      throw Error(file, "markers." + m.name,
                  "a candidate must belong to exactly one group (it is in " + std::to_string(membership[i]) + ")");
    const int g = layout.group_index(m.group);
    if (g < 0 ||
        std::find(layout.groups[g].markers.begin(), layout.groups[g].markers.end(), static_cast<int>(i)) == layout.groups[g].markers.end())
      throw Error(file, "markers." + m.name, "its group '" + m.group + "' does not list it");
  }
  if (layout.with_role(MarkerRole::Reference).size() < 3)
    throw Error(file, "markers", "at least 3 reference markers are needed for rigid alignment");
}

Layout read_layout(const std::filesystem::path& path) { return parse_layout(read_text_file(path), path.string()); }

Layout parse_layout(const std::string& text, const std::string& file) {
  return reading_json(file, [&] {
    const json j = parse_json(text, file);
    if (!j.is_object()) throw Error(file, "", "not a JSON object");
    if (!j.contains("format") || j["format"] != "facerig-layout") throw Error(file, "format", "must be \"facerig-layout\"");
    if (!j.contains("version") || !j["version"].is_number_integer()) throw Error(file, "version", "missing or not an integer");
    if (j["version"].get<int>() > kLayoutFormatVersion)
      throw Error(file, "version",
                  "version " + std::to_string(j["version"].get<int>()) + " is newer than this facerig reads (" +
                      std::to_string(kLayoutFormatVersion) + ")");
    if (!j.contains("markers") || !j["markers"].is_array()) throw Error(file, "markers", "missing or not an array");
    Layout layout;
    for (size_t i = 0; i < j["markers"].size(); ++i) {
      const auto& m = j["markers"][i];
      const std::string field = "markers[" + std::to_string(i) + "]";
      if (!m.is_object() || !m.contains("name") || !m["name"].is_string()) throw Error(file, field, "needs a string 'name'");
      if (!m.contains("role") || !m["role"].is_string()) throw Error(file, field + ".role", "missing");
      LayoutMarker lm;
      lm.name = m["name"];
      const std::string role = m["role"];
      if (role == "candidate")
        lm.role = MarkerRole::Candidate;
      else if (role == "reference")
        lm.role = MarkerRole::Reference;
      else if (role == "dense")
        lm.role = MarkerRole::Dense;
      else
        throw Error(file, field + ".role", "unknown role '" + role + "' (candidate, reference or dense)");
      if (lm.role == MarkerRole::Candidate) {
        if (!m.contains("group") || !m["group"].is_string()) throw Error(file, field + ".group", "a candidate needs a group");
        lm.group = m["group"];
      }
      layout.markers.push_back(lm);
    }
    if (j.contains("groups")) {
      if (!j["groups"].is_array()) throw Error(file, "groups", "not an array");
      for (size_t gi = 0; gi < j["groups"].size(); ++gi) {
        const auto& g = j["groups"][gi];
        const std::string field = "groups[" + std::to_string(gi) + "]";
        if (!g.is_object() || !g.contains("name") || !g["name"].is_string()) throw Error(file, field, "needs a string 'name'");
        if (!g.contains("markers") || !g["markers"].is_array()) throw Error(file, field + ".markers", "missing or not an array");
        MarkerGroup mg;
        mg.name = g["name"];
        for (const auto& n : g["markers"]) {
          if (!n.is_string()) throw Error(file, field + ".markers", "names must be strings");
          const int idx = layout.index_of(n.get<std::string>());
          if (idx < 0) throw Error(file, field + ".markers", "names marker '" + n.get<std::string>() + "' that the layout lacks");
          mg.markers.push_back(idx);
        }
        if (g.contains("action_units") && g["action_units"].is_array())
          for (const auto& au : g["action_units"])
            if (au.is_string()) mg.action_units.push_back(au);
        if (layout.group_index(mg.name) >= 0) throw Error(file, field, "group name '" + mg.name + "' appears twice");
        layout.groups.push_back(mg);
      }
    }
    validate_layout(layout, file);
    return layout;
  });
}

void write_layout(const std::filesystem::path& path, const Layout& layout) { write_file_atomically(path, layout_json(layout)); }

std::string layout_json(const Layout& layout) {
  json j;
  j["format"] = "facerig-layout";
  j["version"] = kLayoutFormatVersion;
  j["markers"] = json::array();
  for (const auto& m : layout.markers) {
    json jm = {{"name", m.name}, {"role", to_string(m.role)}};
    if (m.role == MarkerRole::Candidate) jm["group"] = m.group;
    j["markers"].push_back(jm);
  }
  j["groups"] = json::array();
  for (const auto& g : layout.groups) {
    json jg = {{"name", g.name}, {"markers", json::array()}, {"action_units", g.action_units}};
    for (int i : g.markers) jg["markers"].push_back(layout.markers[i].name);
    j["groups"].push_back(jg);
  }
  return j.dump(2) + "\n";
}

// ===== marker CSV

int MarkerFrame::count_seen() const {
  int n = 0;
  for (auto s : seen) n += s ? 1 : 0;
  return n;
}

MarkerFrame MarkerFrame::unseen(int n) {
  MarkerFrame f;
  f.P = MatX3::Constant(n, 3, std::nan(""));
  f.seen.assign(n, 0);
  return f;
}

static std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out(1);
  for (char c : line) {
    if (c == ',')
      out.emplace_back();
    else if (c != '\r')
      out.back() += c;
  }
  for (auto& s : out) {  // trim spaces
    size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
    s = a == std::string::npos ? "" : s.substr(a, b - a + 1);
  }
  return out;
}

MarkerFrame read_markers(const std::filesystem::path& path, const Layout& layout, double to_mm) {
  const std::string file = path.string();
  const std::string text = read_text_file(path);
  MarkerFrame frame = MarkerFrame::unseen(static_cast<int>(layout.markers.size()));
  std::vector<uint8_t> listed(layout.markers.size(), 0);
  size_t pos = 0;
  int line_no = 0;
  bool header = false;
  while (pos < text.size()) {
    size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    const std::string line = text.substr(pos, end - pos);
    pos = end + 1;
    ++line_no;
    const std::string where = "line " + std::to_string(line_no);
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    const auto cols = split_csv(line);
    if (!header) {
      if (cols.size() != 4 || cols[0] != "name" || cols[1] != "x" || cols[2] != "y" || cols[3] != "z")
        throw Error(file, where, "header must be 'name,x,y,z'");
      header = true;
      continue;
    }
    if (cols.size() != 4) throw Error(file, where, "expected 4 fields (name,x,y,z), found " + std::to_string(cols.size()));
    const int idx = layout.index_of(cols[0]);
    if (idx < 0) throw Error(file, where, "marker '" + cols[0] + "' is not in the layout");
    if (listed[idx]) throw Error(file, where, "marker '" + cols[0] + "' is listed twice");
    listed[idx] = 1;
    int empty = 0;
    Vec3 p;
    for (int c = 0; c < 3; ++c) {
      const std::string& s = cols[c + 1];
      if (s.empty() || s == "nan" || s == "NaN" || s == "NAN") {
        ++empty;
        continue;
      }
      double v = 0;
      auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec != std::errc() || ptr != s.data() + s.size()) throw Error(file, where, "'" + s + "' is not a number");
      if (!std::isfinite(v)) throw Error(file, where, "coordinate '" + s + "' is infinite");
      p[c] = v * to_mm;
    }
    if (empty == 3) continue;  // not seen in this frame
    if (empty != 0) throw Error(file, where, "marker '" + cols[0] + "' has some coordinates but not all three");
    frame.P.row(idx) = p.transpose();
    frame.seen[idx] = 1;
  }
  if (!header) throw Error(file, "", "empty marker file (no 'name,x,y,z' header)");
  return frame;
}

void write_markers(const std::filesystem::path& path, const Layout& layout, const MarkerFrame& frame, double from_mm) {
  const CNumbersInThisThread c_numbers;
  std::string out = "name,x,y,z\n";
  char buf[160];
  for (size_t i = 0; i < layout.markers.size(); ++i) {
    if (i < frame.seen.size() && frame.seen[i]) {
      std::snprintf(buf, sizeof buf, ",%.6f,%.6f,%.6f\n", frame.P(i, 0) * from_mm, frame.P(i, 1) * from_mm, frame.P(i, 2) * from_mm);
      out += layout.markers[i].name + buf;
    } else {
      out += layout.markers[i].name + ",,,\n";
    }
  }
  write_file_atomically(path, out);
}

}  // namespace facerig
