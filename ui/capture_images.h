// The capture frame's camera images in the editor: the detections over each image, and
// names fixed by hand (the paper's capture has a person correct what detection got wrong).
#pragma once
#include "ui/editor_state.h"

namespace facerig::ui {

// In the Capture panel: camera, the selected point, its name, save.
void camera_images_section(EditorState& s);
// The image window: the camera's image with every spot circled (named ones green with
// their names, the others red); a click selects a spot's point.
void camera_images_window(EditorState& s);

}  // namespace facerig::ui
