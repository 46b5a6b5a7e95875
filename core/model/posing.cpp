#include "core/model/posing.h"

#include <cmath>
#include <map>
#include <sstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"
#include "core/strings.h"

namespace facerig {

namespace fs = std::filesystem;
using Eigen::VectorXd;
using nlohmann::json;

std::vector<int> mirror_partners(const RigModel& m) {
  const int n = m.num_controls();
  std::vector<int> out(n, -1);
  const MatX3 P = m.control_base_positions();
  for (int a = 0; a < n; ++a) {
    const std::string& na = m.layout.markers[m.controls[a]].name;
    std::string want;
    if (na.size() > 2 && na.compare(na.size() - 2, 2, "_L") == 0) want = na.substr(0, na.size() - 2) + "_R";
    if (na.size() > 2 && na.compare(na.size() - 2, 2, "_R") == 0) want = na.substr(0, na.size() - 2) + "_L";
    for (int b = 0; b < n && !want.empty(); ++b)
      if (m.layout.markers[m.controls[b]].name == want) out[a] = b;
    if (out[a] >= 0 || std::abs(P(a, 0)) < 3) continue;
    const Vec3 mirror(-P(a, 0), P(a, 1), P(a, 2));
    double best = 5;
    for (int b = 0; b < n; ++b)
      if (b != a && (Vec3(P.row(b)) - mirror).norm() < best) {
        best = (Vec3(P.row(b)) - mirror).norm();
        out[a] = b;
      }
  }
  return out;
}

Extrapolation extrapolation(const RigModel& m, const VectorXd& d) {
  Extrapolation e;
  VectorXd lo, hi;
  m.control_ranges(lo, hi);
  for (int k = 0; k < m.num_controls(); ++k) {
    Vec3 out = Vec3::Zero();
    for (int c = 0; c < 3; ++c) {
      const int i = 3 * k + c;
      out[c] = d[i] < lo[i] ? lo[i] - d[i] : d[i] > hi[i] ? d[i] - hi[i] : 0.0;
    }
    e.per_control_mm.push_back(out.norm());
    e.outside |= out.norm() > 1e-9;
  }
  double best = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < m.train_inputs.rows(); ++i) best = std::min(best, (m.train_inputs.row(i).transpose() - d).squaredNorm());
  e.nearest_frame_mm = m.train_inputs.rows() ? std::sqrt(best / std::max(1, m.num_controls())) : 0;
  return e;
}

VectorXd clamp_to_training(const RigModel& m, const VectorXd& d, double margin) {
  VectorXd lo, hi;
  m.control_ranges(lo, hi);
  return d.array().max(lo.array() - margin).min(hi.array() + margin).matrix();
}

namespace {

// Per coordinate, the slope of the timeline at key k (units a second): 0 at the ends and
// where the slopes on either side differ in sign or one is 0; else their weighted harmonic
// mean (Fritsch and Butland 1984), which keeps every segment monotone.
VectorXd key_tangent(const std::vector<Keyframe>& keys, size_t k) {
  VectorXd m = VectorXd::Zero(keys[k].d.size());
  if (k == 0 || k + 1 >= keys.size()) return m;
  const double h0 = std::max(1e-9, keys[k].time - keys[k - 1].time), h1 = std::max(1e-9, keys[k + 1].time - keys[k].time);
  for (Eigen::Index c = 0; c < m.size(); ++c) {
    const double s0 = (keys[k].d[c] - keys[k - 1].d[c]) / h0, s1 = (keys[k + 1].d[c] - keys[k].d[c]) / h1;
    if (s0 * s1 <= 0) continue;
    m[c] = 3 * (h0 + h1) / ((2 * h1 + h0) / s0 + (h1 + 2 * h0) / s1);
  }
  return m;
}

}  // namespace

VectorXd sample_timeline(const std::vector<Keyframe>& keys, double t) {
  if (keys.empty()) return {};
  if (keys.size() == 1 || t <= keys.front().time) return keys.front().d;
  if (t >= keys.back().time) return keys.back().d;
  size_t i = 0;
  while (i + 1 < keys.size() && keys[i + 1].time <= t) ++i;
  const Keyframe &k1 = keys[i], &k2 = keys[i + 1];
  const double h = std::max(1e-9, k2.time - k1.time), u = (t - k1.time) / h;
  const VectorXd m1 = key_tangent(keys, i), m2 = key_tangent(keys, i + 1);
  const double h00 = (1 + 2 * u) * (1 - u) * (1 - u), h10 = u * (1 - u) * (1 - u), h01 = u * u * (3 - 2 * u), h11 = u * u * (u - 1);
  return h00 * k1.d + h01 * k2.d + (h * h10) * m1 + (h * h11) * m2;
}

std::vector<std::string> control_names(const RigModel& m) {
  std::vector<std::string> out;
  for (int c : m.controls) out.push_back(m.layout.markers[c].name);
  return out;
}

static json vec_json(const VectorXd& v) { return std::vector<double>(v.data(), v.data() + v.size()); }

namespace {

// Pins as the file has them: per control, the pinned axes as a string of x, y, z.
json pins_json(const std::vector<int>& pins) {
  json a = json::array();
  for (int m : pins) a.push_back(std::string(m & 1 ? "x" : "") + (m & 2 ? "y" : "") + (m & 4 ? "z" : ""));
  return a;
}

int parse_axes(const std::string& axes, const std::string& file, const std::string& field) {
  int mask = 0;
  for (char c : axes) {
    if (c != 'x' && c != 'y' && c != 'z') throw Error(file, field, "axes are among x, y and z, not '" + axes + "'");
    mask |= 1 << (c - 'x');
  }
  return mask;
}

std::vector<int> read_pins(const json& a, size_t controls, const std::string& file) {
  if (!a.is_array() || a.size() != controls) throw Error(file, "pins", "expected one entry per control (" + std::to_string(controls) + ")");
  std::vector<int> pins;
  for (const auto& x : a) {
    if (!x.is_string()) throw Error(file, "pins", "expected strings of the pinned axes (\"xyz\", \"xy\", \"\")");
    pins.push_back(parse_axes(x.get<std::string>(), file, "pins"));
  }
  return pins;
}

}  // namespace

void save_pose_document(const fs::path& p, const PoseDocument& doc) {
  json j = {{"format", "facerig-poses"}, {"version", 1}, {"units", "mm"}, {"controls", doc.controls}, {"current", vec_json(doc.current)}};
  if (!doc.pins.empty()) j["pins"] = pins_json(doc.pins);
  j["poses"] = json::array();
  for (const auto& np : doc.poses) j["poses"].push_back({{"name", np.name}, {"d", vec_json(np.d)}});
  j["keyframes"] = json::array();
  for (const auto& k : doc.keys) j["keyframes"].push_back({{"time", k.time}, {"d", vec_json(k.d)}});
  write_file_atomically(p, j.dump(1) + "\n");
}

PoseDocument load_pose_document(const fs::path& p, const RigModel& m) {
  return reading_json(p.string(), [&] {
    const std::string file = p.string();
    const json j = read_json_file(p);
    if (j.value("format", "") != "facerig-poses") throw Error(file, "format", "not a facerig pose file");
    PoseDocument doc;
    doc.controls = j.value("controls", std::vector<std::string>{});
    if (doc.controls != control_names(m)) throw Error(file, "controls", "the poses are for other control points than this model's");
    const size_t n = 3 * m.controls.size();
    auto vec = [&](const json& a, const std::string& field) {
      if (!a.is_array()) throw Error(file, field, "expected an array of " + std::to_string(n) + " numbers");
      std::vector<double> v;
      for (const auto& x : a) {
        if (!x.is_number()) throw Error(file, field, "expected numbers, found " + std::string(x.type_name()));
        v.push_back(x.get<double>());
      }
      if (v.size() != n) throw Error(file, field, "expected " + std::to_string(n) + " numbers");
      for (double x : v)
        if (!std::isfinite(x)) throw Error(file, field, "non-finite value");
      return VectorXd(Eigen::Map<const VectorXd>(v.data(), v.size()));
    };
    try {
      doc.current = j.contains("current") ? vec(j["current"], "current") : VectorXd::Zero(n);
      doc.pins = j.contains("pins") ? read_pins(j["pins"], m.controls.size(), file) : std::vector<int>(m.controls.size(), 7);
      for (const auto& pj : j.value("poses", json::array()))
        doc.poses.push_back({pj.value("name", ""), vec(pj.value("d", json()), "poses")});
      int k = 0;
      for (const auto& kj : j.value("keyframes", json::array())) {
        const std::string field = "keyframes[" + std::to_string(k++) + "]";
        const json t = kj.value("time", json());
        if (!t.is_number()) throw Error(file, field + ".time", "missing or not a number");
        const double time = t.get<double>();
        // A timeline is seconds to minutes long; an hour is the limit (an absurd time would
        // ask the glTF export for billions of frames).
        if (!std::isfinite(time) || time < 0 || time > kMaxTimelineSeconds)
          throw Error(file, field + ".time", "must be between 0 and " + std::to_string(static_cast<int>(kMaxTimelineSeconds)) + " seconds");
        doc.keys.push_back({time, vec(kj.value("d", json()), field + ".d")});
      }
    } catch (const json::exception& e) { throw Error(file, "", std::string("unexpected JSON structure: ") + e.what()); }
    std::sort(doc.keys.begin(), doc.keys.end(), [](const Keyframe& a, const Keyframe& b) { return a.time < b.time; });
    return doc;
  });
}

std::vector<GivenAxes> parse_given_controls(const RigModel& m, const std::string& spec) {
  const std::vector<std::string> names = control_names(m);
  std::vector<GivenAxes> out;
  std::stringstream ss(spec);
  for (std::string item; std::getline(ss, item, ',');) {
    item = trim(item);
    if (item.empty()) continue;
    const size_t colon = item.find(':');
    const std::string name = item.substr(0, colon);
    const auto it = std::find(names.begin(), names.end(), name);
    if (it == names.end()) throw Error("", "only", "the model has no control '" + name + "' (its controls: " + join(names, ", ") + ")");
    const int axes = colon == std::string::npos ? 7 : parse_axes(item.substr(colon + 1), "", "only");
    if (axes == 0) throw Error("", "only", "'" + item + "' names no axis (x, y, z)");
    const int k = static_cast<int>(it - names.begin());
    auto g = std::find_if(out.begin(), out.end(), [&](const GivenAxes& a) { return a.control == k; });
    if (g == out.end())
      out.push_back({k, axes});
    else
      g->axes |= axes;
  }
  if (out.empty()) throw Error("", "only", "name at least one control (NAME or NAME:AXES, comma separated)");
  return out;
}

std::vector<GivenAxes> pinned_axes(const std::vector<int>& pins) {
  std::vector<GivenAxes> g;
  for (size_t k = 0; k < pins.size(); ++k)
    if (pins[k]) g.push_back({static_cast<int>(k), pins[k]});
  return g;
}

VectorXd complete_pins(const RigModel& m, const VectorXd& d, const std::vector<int>& pins) {
  if (std::all_of(pins.begin(), pins.end(), [](int p) { return p == 7; })) return d;
  return m.complete(given_constraints(pinned_axes(pins), d));
}

std::vector<NamedPose> training_presets(const RigModel& m) {
  std::map<std::string, std::pair<double, int>> best;
  for (size_t i = 0; i < m.train_labels.size() && static_cast<Eigen::Index>(i) < m.train_inputs.rows(); ++i) {
    const double norm = m.train_inputs.row(i).norm();
    auto it = best.find(m.train_labels[i]);
    if (it == best.end() || norm > it->second.first) best[m.train_labels[i]] = {norm, static_cast<int>(i)};
  }
  std::vector<NamedPose> out;
  for (const auto& [label, b] : best) out.push_back({label, m.train_inputs.row(b.second).transpose()});
  return out;
}

void export_pose(const fs::path& p, const RigModel& m, const MatX3& V, const std::string& model_name, const std::string& pose) {
  Mesh out;
  out.V = V;
  out.F = m.base.F;
  const MeshFormat f = mesh_format_from_path(p);
  MeshWriteOptions o;
  if (f == MeshFormat::Glb) {
    out.V *= 1e-3;  // glTF is in metres
    o.asset_extras = {{"units", "metres"}, {"content", "a face posed by a facerig model (base vertex order)"}};
    if (!model_name.empty()) o.asset_extras.emplace_back("model", model_name);
    if (!pose.empty()) o.asset_extras.emplace_back("pose", pose);
  } else {
    o.comment = "units: mm\nfacerig pose" + (model_name.empty() ? std::string() : " of model " + model_name) +
                (pose.empty() ? std::string() : "\npose: " + pose);
  }
  write_mesh(p, out, o);
}

void export_timeline_gltf(const fs::path& p, const RigModel& m, const std::vector<Keyframe>& keys, int per_second) {
  if (keys.size() < 2) throw Error(p.string(), "timeline", "the timeline needs at least two keyframes");
  const double t0 = keys.front().time, t1 = keys.back().time;
  if (!(t1 - t0 <= kMaxTimelineSeconds) || per_second < 1 || per_second > 240)
    throw Error(p.string(), "timeline",
                "keyframes span " + std::to_string(t1 - t0) + " s at " + std::to_string(per_second) +
                    " samples a second: at most an hour, 1 to 240 a second");
  const int n = std::max(2, static_cast<int>(std::ceil((t1 - t0) * per_second)) + 1);
  // Every sample is a morph target of the whole mesh: hold the file to about a gigabyte.
  const double bytes = 12.0 * n * m.base.num_vertices();
  if (bytes > 1e9)
    throw Error(p.string(), "timeline",
                "would write " + std::to_string(n) + " frames (" + std::to_string(static_cast<int>(bytes / 1e9)) +
                    " GB): fewer samples a second or a shorter timeline");
  Mesh out;
  out.V = m.base.V * 1e-3;
  out.F = m.base.F;
  MorphAnimation an;
  for (int k = 0; k < n; ++k) {
    const double t = t0 + (t1 - t0) * k / (n - 1);
    char name[32];
    std::snprintf(name, sizeof name, "frame_%03d", k);
    out.targets.push_back({name, (m.pose(sample_timeline(keys, t)) - m.base.V) * 1e-3});
    an.times.push_back(static_cast<float>(t - t0));
  }
  for (int k = 0; k < n; ++k)
    for (int j = 0; j < n; ++j) an.weights.push_back(j == k ? 1.0f : 0.0f);
  MeshWriteOptions o;
  o.animation = &an;
  write_glb(p, out, o);
}

}  // namespace facerig
