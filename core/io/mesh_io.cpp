#include "core/io/mesh_io.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/strings.h"

namespace facerig {

MeshFormat mesh_format_from_path(const std::filesystem::path& path) {
  const std::string ext = ascii_lower(path.extension().string());
  if (ext == ".ply") return MeshFormat::Ply;
  if (ext == ".obj") return MeshFormat::Obj;
  if (ext == ".glb") return MeshFormat::Glb;
  if (ext == ".gltf") return MeshFormat::Gltf;
  throw Error(path.string(), "", "unknown mesh format '" + ext + "' (use .ply, .obj, .glb or .gltf)");
}

Mesh read_mesh(const std::filesystem::path& path) {
  switch (mesh_format_from_path(path)) {
    case MeshFormat::Ply:
      return read_ply(path);
    case MeshFormat::Obj:
      return read_obj(path);
    case MeshFormat::Glb:
    case MeshFormat::Gltf:
      return read_gltf(path);
  }
  return {};
}

void write_mesh(const std::filesystem::path& path, const Mesh& mesh, const MeshWriteOptions& opts) {
  switch (mesh_format_from_path(path)) {
    case MeshFormat::Ply:
      return write_ply(path, mesh, opts);
    case MeshFormat::Obj:
      return write_obj(path, mesh, opts);
    case MeshFormat::Glb:
      return write_glb(path, mesh, opts);
    case MeshFormat::Gltf:
      throw Error(path.string(), "", "writing .gltf text is not supported; write .glb");
  }
}

void validate_mesh(const Mesh& mesh, const std::filesystem::path& path) {
  const std::string file = path.string();
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i)
    if (!mesh.V.row(i).allFinite()) throw Error(file, "vertex " + std::to_string(i), "non-finite coordinate (NaN or Inf)");
  for (Eigen::Index i = 0; i < mesh.N.rows(); ++i)
    if (!mesh.N.row(i).allFinite()) throw Error(file, "normal " + std::to_string(i), "non-finite component (NaN or Inf)");
  const int n = mesh.num_vertices();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
    for (int c = 0; c < 3; ++c)
      if (mesh.F(f, c) < 0 || mesh.F(f, c) >= n)
        throw Error(file, "face " + std::to_string(f),
                    "vertex index " + std::to_string(mesh.F(f, c)) + " out of range (" + std::to_string(n) + " vertices)");
  for (const auto& t : mesh.targets) {
    if (t.delta.rows() != mesh.V.rows()) throw Error(file, "morph target " + t.name, "vertex count differs from the mesh");
    if (!t.delta.allFinite()) throw Error(file, "morph target " + t.name, "non-finite delta (NaN or Inf)");
  }
}

}  // namespace facerig
