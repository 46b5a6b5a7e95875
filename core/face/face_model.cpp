#include "core/face/face_model.h"

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <unistd.h>

#include "core/error.h"
#include "core/io/json.h"
#include "core/io/mesh_io.h"

#ifndef FACERIG_SOURCE_ASSET_DIR
#define FACERIG_SOURCE_ASSET_DIR ""
#endif

namespace facerig {

namespace fs = std::filesystem;
using nlohmann::json;

static const char* kIdentityPrefix = "identity";
static const char* kIctCopyright = "ICT-FaceKit (c) 2020 USC Institute for Creative Technologies, MIT License";

int FaceModel::expression_index(const std::string& name) const {
  for (size_t i = 0; i < expressions.size(); ++i)
    if (expressions[i].name == name) return static_cast<int>(i);
  return -1;
}

const MorphTarget& FaceModel::expression(const std::string& name) const {
  const int i = expression_index(name);
  if (i < 0) throw Error("", "expression", "the face model has no expression '" + name + "'");
  return expressions[i];
}

MatX3 FaceModel::identity_shape(const std::vector<double>& w) const {
  MatX3 V = head.V;
  for (size_t k = 0; k < w.size() && k < identities.size(); ++k) V += w[k] * identities[k].delta;
  return V;
}

MatX3i FaceModel::face_faces() const { return faces_within(head.F, face_vertices); }

FaceModel load_face_model(const fs::path& dir) {
  const fs::path meta_path = dir / "face.json";
  if (!fs::exists(meta_path)) throw Error(meta_path.string(), "", "cannot be opened (is the assets folder complete?)");
  const json meta = read_json_file(meta_path);
  FaceModel m;
  Mesh mesh = read_mesh(dir / "face.glb");
  const double to_mm = units_to_mm(meta.value("units", "mm"), meta_path.string());
  scale_mesh(mesh, to_mm);
  for (auto& t : mesh.targets) {
    if (t.name.rfind(kIdentityPrefix, 0) == 0)
      m.identities.push_back(std::move(t));
    else
      m.expressions.push_back(std::move(t));
  }
  mesh.targets.clear();
  mesh.N.resize(0, 3);
  m.head = std::move(mesh);
  m.face_vertices = meta.value("face_vertices", m.head.num_vertices());
  m.narrow_face_vertices = meta.value("narrow_face_vertices", m.face_vertices);
  m.landmarks = meta.value("landmarks", std::vector<int>{});
  if (m.landmarks.size() != 68) throw Error(meta_path.string(), "landmarks", "expected 68 landmark vertices");
  for (int v : m.landmarks)
    if (v < 0 || v >= m.face_vertices) throw Error(meta_path.string(), "landmarks", "landmark vertex out of range");
  return m;
}

fs::path find_asset_dir() {
  return find_data_dir("FACERIG_ASSETS", "assets", fs::path("ict-face") / "face.json", FACERIG_SOURCE_ASSET_DIR);
}

// ===== building the shipped assets from the original kit

void build_sample_assets(const fs::path& ict_dir, const fs::path& out_dir, const SampleAssetOptions& opts,
                         const std::function<void(const std::string&)>& log) {
  auto say = [&](const std::string& s) {
    if (log) log(s);
  };
  say("reading " + (ict_dir / "face_expressions.glb").string());
  Mesh expr = read_mesh(ict_dir / "face_expressions.glb");
  say("reading " + (ict_dir / "face_identities.glb").string());
  Mesh ident = read_mesh(ict_dir / "face_identities.glb");
  if (expr.V.rows() != ident.V.rows())
    throw Error((ict_dir / "face_identities.glb").string(), "", "vertex count differs from face_expressions.glb");
  constexpr double kCmToMm = 10.0;  // the kit is in centimetres
  Mesh out;
  out.V = expr.V * kCmToMm;
  out.F = expr.F;
  for (auto& t : expr.targets) out.targets.push_back({t.name, t.delta * kCmToMm});
  const int k = std::min<int>(opts.identity_modes, static_cast<int>(ident.targets.size()));
  for (int i = 0; i < k; ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "%s%03d", kIdentityPrefix, i);
    out.targets.push_back({name, ident.targets[i].delta * kCmToMm});
  }

  const json idx = read_json_file(ict_dir / "vertex_indices.json");
  std::vector<int> landmarks = idx.at("idx_to_landmark_verts").get<std::vector<int>>();
  const fs::path face_dir = out_dir / "ict-face";
  fs::create_directories(face_dir);
  MeshWriteOptions wo;
  wo.write_normals = false;
  wo.copyright = kIctCopyright;
  say("writing " + (face_dir / "face.glb").string());
  write_glb(face_dir / "face.glb", out, wo);
  json meta = {{"source", "ICT-FaceKit (USC Institute for Creative Technologies), MIT License; see LICENSE"},
               {"units", "mm"},
               {"face_vertices", 9409},
               {"narrow_face_vertices", 6706},
               {"expressions", static_cast<int>(expr.targets.size())},
               {"identity_modes", k},
               {"landmarks", landmarks}};
  write_file_atomically(face_dir / "face.json", meta.dump(1) + "\n");
  for (const char* f : {"LICENSE", "CREDITS.md"}) {
    fs::remove(face_dir / f);
    fs::copy_file(ict_dir / f, face_dir / f);
    fs::permissions(face_dir / f, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read | fs::perms::others_read);
  }

  const FaceModel model = load_face_model(face_dir);
  const DefaultLayout dl = make_default_layout(model);
  write_layout(out_dir / "layout.json", dl.layout);
  write_markers(out_dir / "sample_markers.csv", dl.layout, dl.markers);
  say("wrote layout.json and sample_markers.csv (" + std::to_string(dl.layout.markers.size()) + " markers)");
}

}  // namespace facerig
