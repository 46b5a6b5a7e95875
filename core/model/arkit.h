// From a performance's ARKit curves to a model's controls. Each ARKit shape's motion at
// every control point comes from the face kit's shape of that name (core/io/livelink's
// kit_shapes_of), read at the control's point on the kit's skin and carried onto the
// person by the similarity that takes the kit's layout markers onto the model's base
// markers (its scale is the person's size against the kit's). A frame's controls are the
// weighted sum over the shapes: what `facerig drive` poses.
#pragma once
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/face/face_model.h"
#include "core/io/livelink.h"
#include "core/model/posing.h"
#include "core/model/rig.h"

namespace facerig {

struct ArkitControls {
  std::vector<std::string> shapes;   // ARKit names, as a take's header has them (PascalCase)
  Eigen::MatrixXd D;                 // 3·controls by shapes: each shape at weight 1 (mm, the model's head frame)
  std::vector<std::string> silent;   // shapes that move no control by 0.1 mm (blinks, eye looks): the model cannot show them
  std::vector<std::string> unknown;  // shapes the kit lacks (TongueOut, a column no ARKit shape names)
  double scale = 1;                  // the person's size against the kit's
  double fit_rms_mm = 0;             // the kit's markers against the model's after the similarity
};

// `shapes`: ARKit names (a take's columns). kit_markers: the kit's layout markers on its
// neutral head (assets/sample_markers.csv). Throws Error when the model's controls are not
// markers of the kit's layout, or fewer than 4 markers are shared to place the kit.
ArkitControls arkit_controls(const RigModel& m, const FaceModel& kit, const Layout& kit_layout, const MarkerFrame& kit_markers,
                             const std::vector<std::string>& shapes);

// The same with the kit as shipped: assets/ict-face, its layout.json and sample_markers.csv.
ArkitControls arkit_controls(const RigModel& m, const std::filesystem::path& assets, const std::vector<std::string>& shapes);

// A take's tracked rows as the model's controls, one row a frame (rows by 3·controls).
Eigen::MatrixXd take_controls(const ArkitControls& a, const LiveLinkTake& take);

// The take as keyframes, thinned: from each key, the next is the farthest row such that
// the straight line between the two keeps every row in between within `tolerance_mm` at
// every control; the first and last rows always. Times from the first row, in seconds.
std::vector<Keyframe> take_keyframes(const ArkitControls& a, const LiveLinkTake& take, double tolerance_mm);

}  // namespace facerig
