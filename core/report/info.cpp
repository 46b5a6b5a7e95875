#include "core/report/info.h"

#include <map>
#include <sstream>

#include "core/error.h"
#include "core/geom/openmesh.h"
#include "core/io/mesh_io.h"
#include "core/io/session.h"
#include "core/model/rig.h"

namespace facerig {

namespace fs = std::filesystem;

MeshTopology mesh_topology(const Mesh& mesh) {
  MeshTopology t;
  if (mesh.is_point_cloud()) return t;
  OMesh om = to_openmesh(mesh, &t.faces_rejected);
  OpenMesh::HPropHandleT<bool> seen;
  om.add_property(seen);
  for (auto h : om.halfedges()) om.property(seen, h) = false;
  for (auto h : om.halfedges()) {
    if (!om.is_boundary(h) || om.property(seen, h)) continue;
    ++t.boundary_loops;
    auto c = h;
    do {
      om.property(seen, c) = true;
      ++t.boundary_edges;
      c = om.next_halfedge_handle(c);
    } while (c != h && !om.property(seen, c));
  }
  // Components by flood fill over faces.
  std::vector<int> comp(om.n_faces(), -1);
  for (auto f : om.faces()) {
    if (comp[f.idx()] >= 0) continue;
    std::vector<OMesh::FaceHandle> stack{f};
    comp[f.idx()] = t.components;
    while (!stack.empty()) {
      auto g = stack.back();
      stack.pop_back();
      for (auto n : om.ff_range(g))
        if (comp[n.idx()] < 0) {
          comp[n.idx()] = t.components;
          stack.push_back(n);
        }
    }
    ++t.components;
  }
  return t;
}

static std::string fmt_bounds(const MatX3& V, const std::string& unit) {
  const Bounds b = bounds(V);
  char buf[256];
  std::snprintf(buf, sizeof buf, "[%.2f, %.2f, %.2f] .. [%.2f, %.2f, %.2f] %s (size %.2f x %.2f x %.2f)", b.min.x(), b.min.y(), b.min.z(),
                b.max.x(), b.max.y(), b.max.z(), unit.c_str(), b.size().x(), b.size().y(), b.size().z());
  return buf;
}

static std::string describe_mesh(const fs::path& path) {
  const Mesh m = read_mesh(path);
  std::ostringstream o;
  o << path.string() << ": " << (m.is_point_cloud() ? "point cloud" : "triangle mesh") << "\n"
    << "  vertices:  " << m.num_vertices() << "\n";
  if (!m.is_point_cloud()) {
    const MeshTopology t = mesh_topology(m);
    o << "  triangles: " << m.num_faces() << "\n"
      << "  topology:  " << t.components << " component(s), " << t.boundary_loops << " boundary loop(s) (" << t.boundary_edges << " edges)";
    if (t.faces_rejected) o << ", " << t.faces_rejected << " non-manifold or degenerate face(s) rejected";
    o << "\n";
  }
  o << "  normals:   " << (m.N.rows() ? "yes" : "no") << "\n"
    << "  bounds:    " << fmt_bounds(m.V, "(file units)") << "\n";
  if (!m.targets.empty()) {
    o << "  morph targets: " << m.targets.size() << " (";
    for (size_t i = 0; i < m.targets.size() && i < 8; ++i) o << (i ? ", " : "") << m.targets[i].name;
    if (m.targets.size() > 8) o << ", ...";
    o << ")\n";
  }
  for (const auto& n : m.notes) o << "  note:      " << n << "\n";
  return o.str();
}

static std::string describe_layout_counts(const Layout& l) {
  std::ostringstream o;
  o << l.with_role(MarkerRole::Candidate).size() << " candidates in " << l.groups.size() << " groups, "
    << l.with_role(MarkerRole::Reference).size() << " reference, " << l.with_role(MarkerRole::Dense).size() << " dense";
  return o.str();
}

static std::string describe_layout(const fs::path& path) {
  const Layout l = read_layout(path);
  std::ostringstream o;
  o << path.string() << ": marker layout\n  markers: " << describe_layout_counts(l) << "\n";
  for (const auto& g : l.groups) {
    o << "  group " << g.name << ":";
    for (int i : g.markers) o << " " << l.markers[i].name;
    if (!g.action_units.empty()) {
      o << "  [";
      for (size_t k = 0; k < g.action_units.size(); ++k) o << (k ? " " : "") << g.action_units[k];
      o << "]";
    }
    o << "\n";
  }
  return o.str();
}

static std::string describe_session(const fs::path& path) {
  const Session s = read_session(path);
  std::ostringstream o;
  o << s.dir.string() << ": capture session (format version " << kSessionFormatVersion << ")\n"
    << "  subject:  " << (s.subject.empty() ? "(none)" : s.subject) << "\n"
    << "  units:    " << s.units << " (read as mm)\n"
    << "  layout:   " << describe_layout_counts(s.layout) << "\n";
  const Mesh base = load_base_mesh(s);
  o << "  base:     " << base.num_vertices() << " vertices, " << base.num_faces() << " triangles, bounds " << fmt_bounds(base.V, "mm")
    << "\n"
    << "  sequences: " << s.sequences.size() << ", frames: " << s.frame_count() << "\n";
  const auto cand = s.layout.with_role(MarkerRole::Candidate);
  for (const auto& seq : s.sequences) {
    std::map<std::string, int> labels;
    int truth = 0, rigid = 0, frames_missing = 0, missing_total = 0;
    for (const auto& f : seq.frames) {
      labels[f.label.empty() ? "(no label)" : f.label]++;
      truth += !f.truth.empty();
      rigid += f.rigid.has_value();
      const MarkerFrame mf = load_markers(s, f);
      int miss = 0;
      for (int i : cand) miss += !mf.seen[i];
      for (int i : s.layout.with_role(MarkerRole::Reference)) miss += !mf.seen[i];
      frames_missing += miss > 0;
      missing_total += miss;
    }
    o << "  - " << seq.name << ": " << seq.frames.size() << " frames";
    if (truth) o << ", truth " << truth;
    if (rigid) o << ", rigid " << rigid;
    o << "; missing candidate/reference markers: " << missing_total << " in " << frames_missing << " frame(s)\n    labels:";
    for (const auto& [l, n] : labels) o << " " << l << " (" << n << ");";
    o << "\n";
  }
  return o.str();
}

std::string describe_file(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw Error(path.string(), "", "does not exist");
  if (fs::is_directory(path, ec)) {
    if (fs::exists(path / "session.json", ec)) return describe_session(path);
    throw Error(path.string(), "", "a folder without session.json is not a capture session");
  }
  const std::string name = path.filename().string();
  if (is_model_file(path)) return describe_model(path);
  const std::string ext = path.extension().string();
  if (ext == ".json") {
    const std::string text = read_file_bytes(path);
    if (text.find("\"facerig-layout\"") != std::string::npos) return describe_layout(path);
    if (text.find("\"facerig-capture\"") != std::string::npos) return describe_session(path);
    throw Error(path.string(), "format", "not a facerig session or layout file");
  }
  return describe_mesh(path);  // throws for unknown extensions
}

}  // namespace facerig
