#include "core/io/session.h"

#include <cmath>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"

namespace facerig {

using nlohmann::json;
namespace fs = std::filesystem;

double units_to_mm(const std::string& units, const std::string& file, const std::string& field) {
  if (units == "mm") return 1.0;
  if (units == "cm") return 10.0;
  if (units == "m") return 1000.0;
  throw Error(file, field, "unknown units '" + units + "' (mm, cm or m)");
}

double Session::to_mm() const { return units_to_mm(units); }

int Session::sequence_index(const std::string& name) const {
  for (size_t i = 0; i < sequences.size(); ++i)
    if (sequences[i].name == name) return static_cast<int>(i);
  return -1;
}

size_t Session::frame_count() const {
  size_t n = 0;
  for (const auto& s : sequences) n += s.frames.size();
  return n;
}

namespace {

// A relative path that stays inside the session folder and names an existing file.
std::string checked_path(const json& j, const std::string& key, const fs::path& dir, const std::string& file, const std::string& field,
                         bool must_exist = true) {
  if (!j.contains(key)) throw Error(file, field, "required key is missing");
  if (!j[key].is_string()) throw Error(file, field, "must be a string path");
  const std::string rel = j[key];
  if (rel.empty()) throw Error(file, field, "empty path");
  const fs::path p(rel);
  if (p.is_absolute()) throw Error(file, field, "path '" + rel + "' is absolute; paths must stay inside the session folder");
  const fs::path norm = p.lexically_normal();
  if (!norm.empty() && *norm.begin() == "..") throw Error(file, field, "path '" + rel + "' leaves the session folder");
  std::error_code ec;
  if (must_exist && !fs::is_regular_file(dir / norm, ec)) throw Error(file, field, "file '" + rel + "' does not exist or is unreadable");
  return norm.generic_string();
}

std::string get_string(const json& j, const std::string& key, const std::string& file, const std::string& field) {
  if (!j.contains(key)) throw Error(file, field, "required key is missing");
  if (!j[key].is_string()) throw Error(file, field, "must be a string");
  return j[key];
}

json without(json j, std::initializer_list<const char*> keys) {
  for (const char* k : keys) j.erase(k);
  return j;
}

}  // namespace

Session read_session(const fs::path& path) {
  return reading_json(path.string(), [&] {
    std::error_code ec;
    const fs::path json_path = fs::is_directory(path, ec) ? path / "session.json" : path;
    const std::string file = json_path.string();
    const json j = read_json_file(json_path);
    if (!j.is_object()) throw Error(file, "", "not a JSON object");
    Session s;
    s.dir = json_path.has_parent_path() ? json_path.parent_path() : fs::path(".");
    if (!j.contains("format")) throw Error(file, "format", "required key is missing");
    if (j["format"] != "facerig-capture") throw Error(file, "format", "must be \"facerig-capture\", found " + j["format"].dump());
    if (!j.contains("version") || !j["version"].is_number_integer()) throw Error(file, "version", "missing or not an integer");
    const int version = j["version"];
    if (version > kSessionFormatVersion)
      throw Error(
          file, "version",
          "version " + std::to_string(version) + " is newer than this facerig reads (" + std::to_string(kSessionFormatVersion) + ")");
    if (version < 1) throw Error(file, "version", "invalid version " + std::to_string(version));
    s.units = get_string(j, "units", file, "units");
    units_to_mm(s.units, file, "units");
    if (j.contains("subject") && j["subject"].is_string()) s.subject = j["subject"];
    s.layout_file = checked_path(j, "layout", s.dir, file, "layout");
    if (!j.contains("base") || !j["base"].is_object()) throw Error(file, "base", "required object is missing");
    s.base_mesh = checked_path(j["base"], "mesh", s.dir, file, "base.mesh");
    s.base_markers = checked_path(j["base"], "markers", s.dir, file, "base.markers");
    if (!j.contains("sequences") || !j["sequences"].is_array()) throw Error(file, "sequences", "required array is missing");
    const double to_mm = s.to_mm();
    for (size_t si = 0; si < j["sequences"].size(); ++si) {
      const json& js = j["sequences"][si];
      const std::string sf = "sequences[" + std::to_string(si) + "]";
      if (!js.is_object()) throw Error(file, sf, "must be an object");
      Sequence seq;
      seq.name = get_string(js, "name", file, sf + ".name");
      if (s.sequence_index(seq.name) >= 0) throw Error(file, sf + ".name", "sequence name '" + seq.name + "' appears twice");
      if (!js.contains("frames") || !js["frames"].is_array()) throw Error(file, sf + ".frames", "required array is missing");
      for (size_t fi = 0; fi < js["frames"].size(); ++fi) {
        const json& jf = js["frames"][fi];
        const std::string ff = sf + ".frames[" + std::to_string(fi) + "]";
        if (!jf.is_object()) throw Error(file, ff, "must be an object");
        Frame fr;
        fr.scan = checked_path(jf, "scan", s.dir, file, ff + ".scan");
        fr.markers = checked_path(jf, "markers", s.dir, file, ff + ".markers");
        if (jf.contains("label")) {
          if (!jf["label"].is_string()) throw Error(file, ff + ".label", "must be a string");
          fr.label = jf["label"];
        }
        if (jf.contains("truth")) fr.truth = checked_path(jf, "truth", s.dir, file, ff + ".truth");
        if (jf.contains("rigid")) {
          const json& r = jf["rigid"];
          if (!r.is_array() || r.size() != 12) throw Error(file, ff + ".rigid", "must be 12 numbers (3x4 row-major [R|T])");
          Rigid m;
          for (int k = 0; k < 12; ++k) {
            if (!r[k].is_number()) throw Error(file, ff + ".rigid", "must be 12 numbers");
            m(k / 4, k % 4) = r[k].get<double>();
          }
          m.col(3) *= to_mm;
          if (!m.allFinite()) throw Error(file, ff + ".rigid", "non-finite value");
          fr.rigid = m;
        }
        fr.extra = without(jf, {"scan", "markers", "label", "truth", "rigid"});
        seq.frames.push_back(std::move(fr));
      }
      seq.extra = without(js, {"name", "frames"});
      s.sequences.push_back(std::move(seq));
    }
    s.extra = without(j, {"format", "version", "units", "subject", "layout", "base", "sequences"});
    if (j["base"].size() > 2) s.extra["base"] = without(j["base"], {"mesh", "markers"});
    s.layout = read_layout(s.path(s.layout_file));
    return s;
  });
}

void write_session(const Session& s) {
  const double from_mm = 1.0 / s.to_mm();
  json j = s.extra;
  json base = j.contains("base") && j["base"].is_object() ? j["base"] : json::object();
  j.erase("base");
  j["format"] = "facerig-capture";
  j["version"] = kSessionFormatVersion;
  j["units"] = s.units;
  j["subject"] = s.subject;
  j["layout"] = s.layout_file;
  base["mesh"] = s.base_mesh;
  base["markers"] = s.base_markers;
  j["base"] = base;
  j["sequences"] = json::array();
  for (const auto& seq : s.sequences) {
    json js = seq.extra;
    js["name"] = seq.name;
    js["frames"] = json::array();
    for (const auto& f : seq.frames) {
      json jf = f.extra;
      jf["scan"] = f.scan;
      jf["markers"] = f.markers;
      if (!f.label.empty()) jf["label"] = f.label;
      if (!f.truth.empty()) jf["truth"] = f.truth;
      if (f.rigid) {
        json r = json::array();
        for (int k = 0; k < 12; ++k) r.push_back((*f.rigid)(k / 4, k % 4) * (k % 4 == 3 ? from_mm : 1.0));
        jf["rigid"] = r;
      }
      js["frames"].push_back(jf);
    }
    j["sequences"].push_back(js);
  }
  write_layout(s.path(s.layout_file), s.layout);
  write_file_atomically(s.path("session.json"), j.dump(1) + "\n");
}

static Mesh load_scaled(const Session& s, const std::string& rel) {
  Mesh m = read_mesh(s.path(rel));
  const double k = s.to_mm();
  if (k != 1.0) scale_mesh(m, k);
  return m;
}

Mesh load_base_mesh(const Session& s) {
  Mesh m = load_scaled(s, s.base_mesh);
  if (m.is_point_cloud())
    throw Error(s.path(s.base_mesh).string(), "base.mesh", "the base mesh must be a triangle mesh, not a point cloud");
  return m;
}

MarkerFrame load_base_markers(const Session& s) {
  const fs::path p = s.path(s.base_markers);
  MarkerFrame f = read_markers(p, s.layout, s.to_mm());
  for (size_t i = 0; i < s.layout.markers.size(); ++i)
    if (!f.seen[i]) throw Error(p.string(), s.layout.markers[i].name, "the base markers must hold every layout marker");
  // The reference markers must span a plane for alignment to be defined.
  const auto refs = s.layout.with_role(MarkerRole::Reference);
  double best = 0;
  for (size_t a = 0; a < refs.size(); ++a)
    for (size_t b = a + 1; b < refs.size(); ++b)
      for (size_t c = b + 1; c < refs.size(); ++c) {
        const Vec3 u = f.P.row(refs[b]) - f.P.row(refs[a]), v = f.P.row(refs[c]) - f.P.row(refs[a]);
        best = std::max(best, u.cross(v).norm() / std::max(1e-12, u.norm() * v.norm()));
      }
  if (best < 1e-3) throw Error(p.string(), "reference markers", "the reference markers are collinear");
  return f;
}

Mesh load_scan(const Session& s, const Frame& f) { return load_scaled(s, f.scan); }

MarkerFrame load_markers(const Session& s, const Frame& f) { return read_markers(s.path(f.markers), s.layout, s.to_mm()); }

Mesh load_truth(const Session& s, const Frame& f) {
  if (f.truth.empty()) throw Error(s.path("session.json").string(), "truth", "this frame has no truth mesh");
  return load_scaled(s, f.truth);
}

}  // namespace facerig
