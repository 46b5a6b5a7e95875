// `facerig register`: rigid alignment and template deformation for every frame of a
// session, in parallel, resumable, with a per-frame report; and its evaluation against
// synthetic truth.
#pragma once
#include <atomic>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/align/rigid.h"
#include "core/register/registered.h"
#include "core/io/session.h"
#include "core/register/template_fit.h"

namespace facerig {

struct SessionRegisterOptions {
  AlignOptions align;             // mode Robust (default) or References (the paper)
  bool learn_rigidity = true;     // robust mode: learn which markers are rigid from the session
  bool refine_on_scan = true;     // robust mode: refine on the rigid parts of the scan (ICP)
  ScanRefineOptions scan_refine;  // its limits
  // robust mode: the head's motion fitted again to the deformed mesh (robustly, over every
  // vertex: the skin that moved is left out, the sliding the markers carried counted), and
  // the base deformed once more from there when that moves it by refit_min_mm or more
  bool refit_on_mesh = true;
  double refit_tukey_c = 2.0;
  double refit_min_mm = 0.02;
  double refit_marker_plane_mm = 0.5;  // and only while the markers lie on the scan (median off its surface)
  RegisterOptions fit;
  double rigid_marker_mm = 1.5;        // a marker within this of its rigid position is rigid in that frame
  double marker_scan_mm = 2.0;         // median distance of the markers to the scan above which the two
                                       // are out of step (a scan of another frame, a shifted calibration)
  double agreement_flag = 0.5;         // a frame whose scan agrees on the motion less than this is flagged
  double coverage_flag = 0.5;          // a frame below this share of the session's median coverage is flagged
  int jobs = 0;                        // worker threads (0 = all cores)
  std::vector<std::string> sequences;  // empty = all
  std::string frames;                  // e.g. "0-9,20" (empty = all)
  int shard = 0, shards = 1;           // this run does the selected frames k with k % shards == shard
};

// Why a registered frame deserves a look. None of them drops the frame.
namespace flag {
inline constexpr const char* kHighMarkerResidual = "high-marker-residual";  // the markers' own fit was poor
inline constexpr const char* kNoMarkerAlignment = "no-marker-alignment";    // too few markers: started from a neighbour frame
inline constexpr const char* kScanUnconfirmed = "scan-unconfirmed";         // the scan's rigid fit failed: markers alone
inline constexpr const char* kLowScanAgreement = "low-scan-agreement";      // most of the scan moved with the expression
inline constexpr const char* kFewRigidMarkers = "few-rigid-markers";        // under 3 markers stayed rigid in this frame
inline constexpr const char* kLowCoverage = "low-coverage";                 // far below the session's median coverage
}  // namespace flag

struct FrameReport {
  std::string sequence, label;
  int frame = 0;
  std::string status;                 // "done", "kept" (finished earlier, with the same options), "failed"
  bool redone = false;                // finished earlier with other options, registered again
  std::string error;                  // why it failed
  std::vector<std::string> flags;     // see namespace flag
  std::vector<std::string> warnings;  // what the flags mean for this frame, in words
  double align_residual_mm = 0;       // the markers' own fit (RMS over the markers it trusted)
  int trusted_markers = 0;            // markers that fit trusted
  int rigid_markers = 0;              // markers that stayed rigid under the final motion
  double marker_scan_mm = 0;          // median distance of the seen markers to the scan
  double marker_plane_mm = 0;         // and to its surface (the plane of the nearest scan points)
  double scan_residual_mm = 0;        // robust ICP residual on the rigid parts of the scan
  double refit_mm = 0;                // how far the re-fit on the deformed mesh moved the base (mean)
  double trusted_scan = 0;            // share of the scan that the rigid refinement trusted
  double data_residual_mm = 0;
  double coverage = 0;
  int iterations = 0;
  int flipped_triangles = 0;
  int untangled_vertices = 0;  // vertices moved to turn triangles back over
  double seconds = 0;
};

struct SequenceSummary {
  std::string sequence;
  int frames = 0, registered = 0, failed = 0;
  std::vector<int> flagged, refused;  // frame numbers
};

struct SessionRegisterReport {
  std::vector<FrameReport> frames;
  int done = 0, kept = 0, failed = 0;
  int redone = 0;                            // of done: finished earlier with other options (alignment, stiffness, ...)
  std::vector<std::string> trusted_markers;  // markers the learned rigidity trusts
  std::vector<SequenceSummary> sequences;
  double median_coverage = 0;
  std::vector<std::string> warnings;  // about the whole session (e.g. scans that barely meet the base)
};

// The summary that `facerig register` prints: per sequence, what was registered, flagged
// and refused, and the session's warnings.
std::string describe_register_report(const SessionRegisterReport& r);

// ===== one frame

// What a frame's alignment starts from: the markers' fit, and the motion of the nearest
// frame of its sequence that the markers could align (for a frame with too few markers).
struct FrameAlignInput {
  AlignResult marker_fit;
  std::optional<RigidTransform> neighbour;
};

struct FrameResult {
  FrameReport report;                     // status "done" or "failed", flags, figures
  RigidTransform rigid;                   // scanner = R · base + T
  MatX3 V;                                // registered mesh, base frame
  std::vector<uint8_t> trusted_vertices;  // base vertices the scan's rigid fit trusted (empty without it)
  int scan_outliers = 0;
};

// Registers one frame of a session whose base is `base`: checks units and consistency,
// aligns (markers, then the rigid parts of the scan), and deforms the base onto the scan.
// Thread-safe; what register_session runs for every frame and what the benchmark times.
class FrameRegistrar {
 public:
  FrameRegistrar(const Mesh& base, const MarkerFrame& base_markers, const SessionRegisterOptions& opts = {});
  ~FrameRegistrar();
  // scan: the frame's scan as read (scanner frame, mm); markers: its markers (same frame);
  // scan_name: for messages. Never throws for bad data: status "failed" and the error.
  FrameResult run(const Mesh& scan, const MarkerFrame& markers, const FrameAlignInput& align, const std::string& scan_name = "scan") const;
  const Mesh& base() const { return base_; }

 private:
  // The starting motion refined on the scan's rigid parts; where the scan cannot confirm a
  // motion the markers gave, that motion is kept (scan_problem says why).
  RigidTransform refine_motion(const MatX3& raw, const FrameAlignInput& in, RigidTransform rigid, FrameResult& res,
                               std::string& scan_problem, const std::string& scan_name) const;
  // Are the markers and the scan of one moment? Markers sit on the skin, so the seen ones
  // lie on the scan's surface wherever it covers them, whatever the expression.
  void check_one_moment(const MatX3& raw, const MarkerFrame& markers, const RigidTransform& rigid, const std::string& scan_problem,
                        FrameReport& fr, const std::string& scan_name) const;
  // The template deformed onto the scan in the base frame; scan_normals: the scan's own
  // (scanner frame; empty for a bare point cloud), computed once a frame.
  void deform(const Mesh& scan_mesh, const MatX3& scan_normals, const MarkerFrame& markers, const RigidTransform& rigid,
              FrameResult& res) const;
  // The motion fitted again to the deformed mesh and the base deformed once more from it.
  void refit_on_mesh(const Mesh& scan_mesh, const MatX3& scan_normals, const MarkerFrame& markers, FrameResult& res) const;
  Mesh base_;
  MarkerFrame base_markers_;
  SessionRegisterOptions opts_;
  MatX3 base_N_;
  std::unique_ptr<KdTree> base_tree_;
  std::unique_ptr<TemplateRegistration> solver_;
  double base_diagonal_ = 1;
};

// Registers the selected frames. Frames already finished (record present) with the same
// options are kept, so an interrupted run resumes; one finished with other options is
// registered again (never mixed in); each file is written atomically. A frame that cannot be aligned
// or registered is reported with its error and the others go on. progress(done, total)
// after each frame; cancel stops between frames. With shards > 1 the run does its share
// of the frames and writes registered/report-K-of-N.csv; a later run over the whole
// session keeps every finished frame and writes registered/report.csv.
SessionRegisterReport register_session(const Session& s, const SessionRegisterOptions& opts = {},
                                       const std::function<void(int, int)>& progress = {}, const std::atomic<bool>* cancel = nullptr);

// Frame selection "0-9,20" against a sequence length (throws Error for a bad spec).
std::vector<int> parse_frame_selection(const std::string& spec, int count);

// ===== evaluation against synthetic truth

struct FrameEval {
  std::string sequence, label;
  int frame = 0;
  double align_error_mm = 0;                       // mean over base vertices, the default alignment
  double align_error_refs_mm = 0;                  // the same for the paper's three-marker alignment
  double covered_mean_mm = 0, covered_p95_mm = 0;  // vertices the scan covers, true head frame
  double all_mean_mm = 0;                          // every base vertex
  double unseen_mean_mm = 0;                       // vertices no scan point sees
  int flipped_triangles = 0;                       // registered against truth
  int flipped_vs_base = 0;                         // registered against the base mesh
  int truth_flipped_vs_base = 0;                   // the truth's own folds against the base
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
