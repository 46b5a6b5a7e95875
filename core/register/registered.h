// What a registration leaves in the session folder, read back by training, the search
// and the editor: each frame's mesh in the base frame and its record (head motion, the
// vertices the scan's rigid fit trusted). register_session writes them.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/io/session.h"
#include "core/mesh.h"

namespace facerig {

// Where a frame's registered mesh and its record go: DIR/registered/SEQ/NNNN.{ply,json}.
std::filesystem::path registered_mesh_path(const Session& s, const std::string& seq, int frame);
std::filesystem::path registered_record_path(const Session& s, const std::string& seq, int frame);

// A registered frame read back: mesh in the base frame and the head motion found for it.
struct RegisteredFrame {
  MatX3 V;
  RigidTransform rigid;
  // Per base vertex: 1 where the scan's rigid refinement trusted it (the parts that stayed
  // rigid in this frame); empty when the frame was aligned without the scan.
  std::vector<uint8_t> trusted_scan;
};
bool has_registered(const Session& s, const std::string& seq, int frame);
RegisteredFrame load_registered(const Session& s, const std::string& seq, int frame);

// The registered surface in the frame's true head frame where the session knows it
// (Frame::rigid, synthetic sessions), so that it compares with the truth without the
// alignment's own error; as registered otherwise.
MatX3 in_true_head_frame(const RegisteredFrame& reg, const Frame& f);

}  // namespace facerig
