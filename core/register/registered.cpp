#include "core/register/registered.h"

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"

namespace facerig {

namespace fs = std::filesystem;
using nlohmann::json;

static std::string stem(int frame) {
  char b[16];
  std::snprintf(b, sizeof b, "%04d", frame);
  return b;
}

fs::path registered_mesh_path(const Session& s, const std::string& seq, int frame) {
  return s.dir / "registered" / seq / (stem(frame) + ".ply");
}
fs::path registered_record_path(const Session& s, const std::string& seq, int frame) {
  return s.dir / "registered" / seq / (stem(frame) + ".json");
}

bool has_registered(const Session& s, const std::string& seq, int frame) {
  std::error_code ec;
  return fs::exists(registered_record_path(s, seq, frame), ec) && fs::exists(registered_mesh_path(s, seq, frame), ec);
}

RegisteredFrame load_registered(const Session& s, const std::string& seq, int frame) {
  const fs::path rp = registered_record_path(s, seq, frame);
  const json j = read_json_file(rp);
  if (!j.contains("rigid") || !j["rigid"].is_array() || j["rigid"].size() != 12)
    throw Error(rp.string(), "rigid", "missing or not 12 numbers");
  RegisteredFrame r;
  Rigid m;
  for (int k = 0; k < 12; ++k) m(k / 4, k % 4) = j["rigid"][k].get<double>();
  r.rigid = RigidTransform::from(m);
  r.V = read_mesh(registered_mesh_path(s, seq, frame)).V;
  if (j.contains("trusted_scan_vertices")) {
    r.trusted_scan.assign(r.V.rows(), 0);
    for (const auto& range : j["trusted_scan_vertices"]) {
      if (!range.is_array() || range.size() != 2) throw Error(rp.string(), "trusted_scan_vertices", "not a list of [first, last] ranges");
      const long a = range[0].get<long>(), b = range[1].get<long>();
      if (a < 0 || b < a || b >= r.V.rows()) throw Error(rp.string(), "trusted_scan_vertices", "range out of the mesh's vertices");
      std::fill(r.trusted_scan.begin() + a, r.trusted_scan.begin() + b + 1, 1);
    }
  }
  return r;
}

MatX3 in_true_head_frame(const RegisteredFrame& reg, const Frame& f) {
  return f.rigid ? RigidTransform::from(*f.rigid).to_base(reg.rigid.apply(reg.V)) : reg.V;
}

}  // namespace facerig
