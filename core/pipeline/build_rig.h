// Capture to rig in one call: markers from the camera images (when the session has them),
// registration, the control-point search and training, each stage resumable, with one
// progress over them all. `facerig build` and the editor's Build button run it.
#pragma once
#include <atomic>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/capture/markers_from_images.h"
#include "core/model/rig.h"
#include "core/register/session_register.h"
#include "core/search/search.h"

namespace facerig {

struct BuildOptions {
  MarkersFromImagesOptions markers;  // `use` is set: the frames then point to the new markers
  SessionRegisterOptions reg;        // shards > 1: register this shard only, then stop
  SearchOptions search;
  TrainOptions train;
  std::vector<std::string> controls;  // groups; empty: chosen by the search
  std::filesystem::path out;          // the model file; its search checkpoint sits beside it
};

struct BuildStage {
  std::string name;  // "markers", "registration", "search", "training"
  double seconds = 0;
  std::string summary;  // one line: what it did, or why it was skipped
};

struct BuildReport {
  std::vector<BuildStage> stages;
  SessionRegisterReport registration;
  std::vector<std::string> controls;  // the groups trained on
  bool searched = false;              // chosen by the search (not given, not resumed)
  bool trained = false;               // false: a shard's run, which stops after registration
  TrainingSummary model;
};

// The stages run in order: progress(stage, fraction of the whole build, detail). A stage a
// killed run finished is not redone: markers already in use, frames registered with the
// same options, a search whose checkpoint matches. cancel stops between frames,
// combinations and training's steps (Error "cancelled"). Throws Error when a stage cannot go on (no frame
// could be registered), naming the session.
BuildReport build_rig(const std::filesystem::path& session_dir, const BuildOptions& o,
                      const std::function<void(const std::string&, double, const std::string&)>& progress = {},
                      const std::atomic<bool>* cancel = nullptr);

// The summary `facerig build` prints: a line a stage (seconds and what it did), the
// flagged and refused frames, the controls and the model's cross-validation error.
std::string describe_build(const BuildReport& r);

}  // namespace facerig
