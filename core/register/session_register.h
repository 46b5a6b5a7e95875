// `facerig register`: rigid alignment and template deformation for every frame of a
// session, in parallel, resumable, with a per-frame report; and its evaluation against
// synthetic truth.
#pragma once
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/io/session.h"
#include "core/register/template_fit.h"

namespace facerig {

struct SessionRegisterOptions {
  AlignOptions align;                  // mode Robust (default) or References (the paper)
  bool learn_rigidity = true;          // robust mode: learn which markers are rigid from the session
  bool refine_on_scan = true;          // robust mode: refine on the rigid parts of the scan (ICP)
  ScanRefineOptions scan_refine;       // its limits, and align.max_residual_mm for the markers
                                       // under the scan's fit, decide whether a frame is aligned
  RegisterOptions fit;
  int jobs = 0;                        // worker threads (0 = all cores)
  std::vector<std::string> sequences;  // empty = all
  std::string frames;                  // e.g. "0-9,20" (empty = all)
};

struct FrameReport {
  std::string sequence, label;
  int frame = 0;
  std::string status;  // "done", "kept" (finished earlier), "failed"
  std::string error;
  double align_residual_mm = 0;
  int trusted_markers = 0;
  double scan_residual_mm = 0;    // robust ICP residual on the rigid parts of the scan
  double trusted_scan = 0;        // share of the scan that the rigid refinement trusted
  double data_residual_mm = 0;
  double coverage = 0;
  int iterations = 0;
  int flipped_triangles = 0;
  int untangled_vertices = 0;     // vertices moved to turn triangles back over
  double seconds = 0;
};

struct SessionRegisterReport {
  std::vector<FrameReport> frames;
  int done = 0, kept = 0, failed = 0;
  std::vector<std::string> trusted_markers;  // markers the learned rigidity trusts
};

// Where a frame's registered mesh and its record go: DIR/registered/SEQ/NNNN.{ply,json}.
std::filesystem::path registered_mesh_path(const Session& s, const std::string& seq, int frame);
std::filesystem::path registered_record_path(const Session& s, const std::string& seq, int frame);

// Registers the selected frames. Frames already finished (record present) are kept, so an
// interrupted run resumes; each file is written atomically. A frame that cannot be aligned
// or registered is reported with its error and the others go on. progress(done, total)
// after each frame; cancel stops between frames.
SessionRegisterReport register_session(const Session& s, const SessionRegisterOptions& opts = {},
                                       const std::function<void(int, int)>& progress = {},
                                       const std::atomic<bool>* cancel = nullptr);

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

// Frame selection "0-9,20" against a sequence length (throws Error for a bad spec).
std::vector<int> parse_frame_selection(const std::string& spec, int count);

// ===== evaluation against synthetic truth

struct FrameEval {
  std::string sequence, label;
  int frame = 0;
  double align_error_mm = 0;        // mean over base vertices, the default alignment
  double align_error_refs_mm = 0;   // the same for the paper's three-marker alignment
  double covered_mean_mm = 0, covered_p95_mm = 0;  // vertices the scan covers, true head frame
  double all_mean_mm = 0;           // every base vertex
  double unseen_mean_mm = 0;        // vertices no scan point sees
  int flipped_triangles = 0;       // registered against truth
  int flipped_vs_base = 0;         // registered against the base mesh
  int truth_flipped_vs_base = 0;   // the truth's own folds against the base
};

struct RegistrationEval {
  std::vector<FrameEval> frames;
  double align_mean_mm = 0, align_worst_mm = 0, refs_mean_mm = 0, refs_worst_mm = 0;
  double covered_mean_mm = 0, covered_p95_mm = 0, all_mean_mm = 0, unseen_mean_mm = 0;
  int flipped_triangles = 0, flipped_vs_base = 0, truth_flipped_vs_base = 0;
};

// Compares registered frames with the truth meshes and recorded rigid motion (frames
// without both, or not registered, are skipped).
RegistrationEval evaluate_registration(const Session& s, const SessionRegisterOptions& opts = {});

}  // namespace facerig
