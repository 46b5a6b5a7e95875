// Our Mesh (plain matrices) as an OpenMesh triangle mesh and back, for the tools OpenMesh
// has (topology walks, decimation).
#pragma once
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "core/mesh.h"

namespace facerig {

using OMesh = OpenMesh::TriMesh_ArrayKernelT<>;

// Every vertex of `mesh`, and each face OpenMesh can take (a face naming a vertex twice or
// one that would make an edge non-manifold is left out and counted in *rejected).
OMesh to_openmesh(const Mesh& mesh, int* rejected = nullptr);

// The vertices and faces of `om` left after garbage collection (positions only).
Mesh from_openmesh(OMesh om);

// The mesh reduced to about target_vertices by quadric-error edge collapses (Garland &
// Heckbert), as a scanner's or an exporter's low-resolution mesh is: irregular triangles,
// the shape kept. A point cloud, or a mesh already as small, comes back as it is.
Mesh decimate(const Mesh& mesh, int target_vertices);

}  // namespace facerig
