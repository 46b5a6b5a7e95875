#include "core/geom/openmesh.h"

#include <OpenMesh/Tools/Decimater/DecimaterT.hh>
#include <OpenMesh/Tools/Decimater/ModNormalFlippingT.hh>
#include <OpenMesh/Tools/Decimater/ModQuadricT.hh>

namespace facerig {

OMesh to_openmesh(const Mesh& mesh, int* rejected) {
  OMesh om;
  std::vector<OMesh::VertexHandle> vh(mesh.V.rows());
  for (Eigen::Index i = 0; i < mesh.V.rows(); ++i) vh[i] = om.add_vertex(OMesh::Point(mesh.V(i, 0), mesh.V(i, 1), mesh.V(i, 2)));
  int bad = 0;
  // OpenMesh reports non-manifold faces on its error stream; we count them instead.
  omerr().disable();
  for (Eigen::Index f = 0; f < mesh.F.rows(); ++f) {
    const int a = mesh.F(f, 0), b = mesh.F(f, 1), c = mesh.F(f, 2);
    // A face naming a vertex twice is degenerate; OpenMesh asserts on it, so it never sees one.
    if (a == b || b == c || a == c) {
      ++bad;
      continue;
    }
    if (!om.add_face(vh[a], vh[b], vh[c]).is_valid()) ++bad;
  }
  omerr().enable();
  if (rejected) *rejected = bad;
  return om;
}

Mesh from_openmesh(OMesh om) {
  om.garbage_collection();
  Mesh m;
  m.V.resize(static_cast<Eigen::Index>(om.n_vertices()), 3);
  for (auto v : om.vertices()) {
    const auto& p = om.point(v);
    m.V.row(v.idx()) << p[0], p[1], p[2];
  }
  m.F.resize(static_cast<Eigen::Index>(om.n_faces()), 3);
  for (auto f : om.faces()) {
    int k = 0;
    for (auto v : om.fv_range(f)) m.F(f.idx(), k++) = v.idx();
  }
  return m;
}

Mesh decimate(const Mesh& mesh, int target_vertices) {
  if (mesh.is_point_cloud() || mesh.num_vertices() <= target_vertices) return mesh;
  OMesh om = to_openmesh(mesh);
  om.request_vertex_status();
  om.request_edge_status();
  om.request_face_status();
  om.request_face_normals();
  om.update_face_normals();
  OpenMesh::Decimater::DecimaterT<OMesh> dec(om);
  OpenMesh::Decimater::ModQuadricT<OMesh>::Handle quadric;
  OpenMesh::Decimater::ModNormalFlippingT<OMesh>::Handle no_flips;  // a collapse never turns a face over
  dec.add(quadric);
  dec.add(no_flips);
  dec.module(quadric).unset_max_err();
  dec.initialize();
  dec.decimate_to(static_cast<size_t>(std::max(target_vertices, 3)));
  return from_openmesh(std::move(om));
}

}  // namespace facerig
