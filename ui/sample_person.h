// The editor's side of things that are not the model's business: the bundled sample
// person, trained on first start, and the folder where the editor keeps it, its autosave
// and its crash marker.
#pragma once
#include <filesystem>
#include <functional>
#include <string>

#include "core/model/rig.h"

namespace facerig::ui {

// $XDG_CACHE_HOME/facerig, else ~/.cache/facerig.
std::filesystem::path cache_dir();
// $XDG_CONFIG_HOME/facerig, else ~/.config/facerig: what the editor remembers (folders).
std::filesystem::path config_dir();
// The cached sample model: cache_dir()/sample-v4.facerig (the number moves when training
// changes what the model holds, so an older cache is trained anew: v4, the prior on the face).
std::filesystem::path sample_model_path();
// Where the editor autosaves the current pose, poses and timeline.
std::filesystem::path autosave_path();

// The bundled sample person's model: trained by the project's own pipeline (synth of the
// sample identity, then train on its truth) and saved at `path`. Deterministic.
RigModel build_sample_model(const std::filesystem::path& assets, const std::filesystem::path& path,
                            const std::function<void(double, const std::string&)>& progress = {});

}  // namespace facerig::ui
