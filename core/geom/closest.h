// Closest points on triangle meshes and surface bindings (triangle + barycentric).
#pragma once
#include <vector>

#include "core/mesh.h"

namespace facerig {

// Closest point to p on triangle (a, b, c); bary receives its barycentric coordinates.
Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, Vec3* bary = nullptr);

// A point bound to a mesh surface: face index and barycentric weights.
struct SurfacePoint {
  int face = -1;
  Vec3 bary = Vec3::Zero();
};

// Binds each row of P (#P by 3) to its nearest surface point on (V, F). Brute force over
// faces with a vertex-distance cull; fine for the few hundred markers of a layout.
std::vector<SurfacePoint> bind_to_surface(const MatX3& V, const MatX3i& F, const MatX3& P);

// Positions of bound points on a mesh with the same faces (another pose or identity).
MatX3 surface_positions(const MatX3& V, const MatX3i& F, const std::vector<SurfacePoint>& points);

}  // namespace facerig
