// Human-readable summaries of facerig files, for `facerig info`. It sits above io/ and
// model/ (it reads meshes, sessions, layouts and model files), so readers stay at the bottom.
#pragma once
#include <filesystem>
#include <string>

#include "core/mesh.h"

namespace facerig {

// Topology of a triangle mesh, computed with OpenMesh's half-edge structure.
struct MeshTopology {
  int boundary_loops = 0;
  int boundary_edges = 0;
  int components = 0;
  int faces_rejected = 0;  // faces OpenMesh could not add (non-manifold or degenerate)
};
MeshTopology mesh_topology(const Mesh& mesh);

// What a mesh, point cloud, session folder or session.json, or layout file holds.
// Throws Error for unreadable or unknown files.
std::string describe_file(const std::filesystem::path& path);

}  // namespace facerig
