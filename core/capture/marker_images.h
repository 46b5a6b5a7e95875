// Camera images of a face with fluorescent marker dots, as the paper's rig takes them under
// UV light (section 4.3): dim skin, bright green dots of about 1 mm. Synthetic test data for
// marker detection; a software rasteriser, so the same seed gives the same bytes anywhere.
#pragma once
#include <cstdint>
#include <vector>

#include "core/capture/camera_rig.h"
#include "core/io/image.h"
#include "core/mesh.h"

namespace facerig {

struct MarkerImageOptions {
  double dot_radius_mm = 0.6;  // the dots' radius
  double exposure = 1.0;       // scales every intensity (detection must not depend on it)
  double noise = 2.0;          // sensor noise σ, grey levels
  double blur_px = 0.7;        // optical blur σ, pixels
  // Dots of uneven glow (paint, size, wear): each dot's brightness a share drawn between
  // this and 1, the same in every camera and frame (1: every dot alike).
  double dot_brightness_min = 1.0;
  uint64_t dot_seed = 1;  // which dot is how bright
  // A single-sensor colour camera: the light sampled through an RGGB Bayer mosaic (noise on
  // the mosaic) and demosaiced by OpenCV, as such cameras deliver it.
  bool bayer = false;
};

// One camera's image of the mesh (V, F in the session's frame, mm) with a dot at every
// point of `dots`. visible (optional): per dot, whether the camera sees it (in front of
// the camera, facing it, not hidden by the face, inside the image).
Image render_marker_image(const Camera& cam, const MatX3& V, const MatX3i& F, const MatX3& dots, const MarkerImageOptions& o, uint64_t seed,
                          std::vector<uint8_t>* visible = nullptr);

}  // namespace facerig
