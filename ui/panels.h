// The editor's ImGui panels: model, pose, poses, timeline, export, capture, training,
// the status bar and the job, error and recovery pop-ups. Algorithms stay in core/.
#pragma once
#include "ui/editor_state.h"

namespace facerig::ui {

void draw_panels(EditorState& s);

}  // namespace facerig::ui
