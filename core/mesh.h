// Triangle meshes and point clouds as plain Eigen matrices (libigl style).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace facerig {

using MatX3 = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
using MatX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;
using Vec3 = Eigen::Vector3d;

// A named per-vertex position offset (glTF morph target). delta: #V by 3.
struct MorphTarget {
  std::string name;
  MatX3 delta;
};

// V: #V by 3 positions; F: #F by 3 vertex indices (empty for a point cloud);
// N: #V by 3 unit normals or empty; targets: morph targets, each #V by 3.
// Units are whatever the source used; core converts to mm at the session boundary.
struct Mesh {
  MatX3 V;
  MatX3i F;
  MatX3 N;
  std::vector<MorphTarget> targets;
  // What a reader did with an unusual but readable file (a header line it skipped,
  // normals it left out, a node transform it applied), for the user to see.
  std::vector<std::string> notes;

  bool is_point_cloud() const { return F.rows() == 0; }
  int num_vertices() const { return static_cast<int>(V.rows()); }
  int num_faces() const { return static_cast<int>(F.rows()); }
};

// Area-weighted per-vertex normals of a triangle mesh (#V by 3, unit; zero rows for
// vertices on no face).
MatX3 vertex_normals(const MatX3& V, const MatX3i& F);

// Axis-aligned bounds of V (rows min, max).
struct Bounds {
  Vec3 min = Vec3::Zero(), max = Vec3::Zero();
  Vec3 size() const { return max - min; }
  Vec3 center() const { return 0.5 * (min + max); }
};
Bounds bounds(const MatX3& V);

// The faces of F whose three vertices are all < n (a leading vertex range, e.g. the face
// area of the ICT head).
MatX3i faces_within(const MatX3i& F, int n);

// Faces of F whose normal on V points against their normal on `reference` (the same
// faces on another pose): triangles turned over.
std::vector<int> flipped_faces(const MatX3& V, const MatX3& reference, const MatX3i& F);

// Scales positions (and translation-like data) in place: mesh units → mm and back.
void scale_mesh(Mesh& mesh, double factor);

}  // namespace facerig
