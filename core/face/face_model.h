// The bundled sample face (ICT-FaceKit, MIT): neutral head, FACS-mapped expression shapes
// and identity modes, in mm. Also builds the shipped assets from the original kit.
#pragma once
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/io/session.h"
#include "core/mesh.h"

namespace facerig {

struct FaceModel {
  Mesh head;                             // neutral head and neck, mm, no targets
  std::vector<MorphTarget> expressions;  // ARKit-named expression deltas (mm)
  std::vector<MorphTarget> identities;   // identity PCA modes (mm per unit weight)
  int face_vertices = 0;                 // vertices [0, face_vertices) are the face area
  int narrow_face_vertices = 0;          // vertices [0, narrow) are the narrow face area
  std::vector<int> landmarks;            // 68 Multi-PIE landmark vertices

  const MorphTarget& expression(const std::string& name) const;  // throws if absent
  int expression_index(const std::string& name) const;           // -1 if absent
  // Neutral + Σ identity_weights[k]·mode_k (fewer weights than modes: the rest are 0).
  MatX3 identity_shape(const std::vector<double>& identity_weights) const;
  MatX3i face_faces() const;  // triangles of the face area only
};

// Reads dir/face.glb and dir/face.json (as written by build_sample_assets).
FaceModel load_face_model(const std::filesystem::path& dir);

// Where the shipped assets live: $FACERIG_ASSETS, else next to the executable
// (../assets, ../../assets, ../share/facerig/assets), else the source tree's assets/.
std::filesystem::path find_asset_dir();

// Builds assets from the original ICT kit folder (face_expressions.glb,
// face_identities.glb, vertex_indices.json, LICENSE, CREDITS.md): writes
// out/ict-face/{face.glb, face.json, LICENSE, CREDITS.md} and out/{layout.json,
// sample_markers.csv}. Deterministic.
struct SampleAssetOptions {
  int identity_modes = 100;  // identity modes kept (all of the kit's; fit-base needs them for people beyond the first 30)
};
void build_sample_assets(const std::filesystem::path& ict_dir, const std::filesystem::path& out_dir, const SampleAssetOptions& opts = {},
                         const std::function<void(const std::string&)>& log = {});

// The default marker layout bound to a face: 29 candidates in 9 groups, 3 references,
// `dense` evenly spread dense markers. Returns the layout and the markers' positions on
// the given vertex positions V (same topology as model.head).
struct DefaultLayout {
  Layout layout;
  MarkerFrame markers;
};
DefaultLayout make_default_layout(const FaceModel& model, int dense = 171);

}  // namespace facerig
