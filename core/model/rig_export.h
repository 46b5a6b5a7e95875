// The rig for other programs (Blender): the base mesh with the model's output basis and
// skin correction as morph targets (shape keys), and beside it the small data that turns
// handle positions into their weights. docs/rig-format.md describes both files;
// tools/blender/facerig_rig.py reads them.
#pragma once
#include <filesystem>
#include <string>

#include "core/model/arkit.h"
#include "core/model/rig.h"

namespace facerig {

// Writes GLB (metres, glTF's unit) and its rig data, RIG.rig.json beside it (mm). Returns
// the rig data's path. Throws Error for a model that has no small output basis. With
// `arkit`, the person's own ARKit shapes as well: a shape key per shape, named as ARKit
// names it (jawOpen), each the model's pose for that shape's control displacements at
// weight 1 minus the base (role "arkit" in the rig data; the handles leave them alone).
std::filesystem::path export_rig(const std::filesystem::path& glb, const RigModel& m, const std::string& model_name = "",
                                 const ArkitControls* arkit = nullptr);

// The rig data's path for a GLB: NAME.rig.json in the same folder.
std::filesystem::path rig_data_path(const std::filesystem::path& glb);

// What the rig file computes for handle displacements d (mm, 3 per control): the mesh
// (mm) from the exported targets and weights, as another program would (the check that
// the export says the same as RigModel::pose with tolerance 0).
MatX3 pose_from_rig_terms(const RigModel& m, const Eigen::VectorXd& d);

}  // namespace facerig
