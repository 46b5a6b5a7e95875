// What a picture shows (mesh, heatmap, markers, scan points) and the one function that
// renders it off-screen; the window draws the same Scene through the same Renderer.
#pragma once
#include <optional>
#include <vector>

#include "core/io/image.h"
#include "core/io/session.h"
#include "core/model/rig.h"
#include "ui/render/renderer.h"

namespace facerig::ui {

struct Scene {
  MatX3 V;                                // #V by 3 mm
  MatX3i F;                               // #F by 3
  std::optional<Eigen::VectorXd> scalar;  // per-vertex heatmap values (mm)
  MatX3 points;                           // scan points drawn over the mesh
  std::vector<Sphere> spheres;            // markers and handles
};

// Scenes the CLI, the tests and the editor all show.
struct SceneOptions {
  bool handles = false;       // the layout's markers as spheres
  bool scan = false;          // the frame's scan points (moved into the base frame)
  bool displacement = false;  // heatmap of the distance from the base mesh
  bool error = false;         // heatmap of the registered mesh's distance to truth
  bool trusted = false;       // heatmap (1/0) of the vertices the scan's rigid alignment trusted
};
// The bundled sample face (face area of the neutral head).
Scene sample_face_scene(const SceneOptions& o = {});
// One frame of a session: its registered mesh where `facerig register` made one, else its
// truth mesh, else the base mesh; markers and scan moved into the base frame by the
// registration's rigid motion, else the recorded one, else the markers' robust fit.
Scene session_frame_scene(const Session& s, int sequence, int frame, const SceneOptions& o = {});
// A trained model in pose d (empty: the base pose), its control points as handles.
Scene model_scene(const RigModel& m, const Eigen::VectorXd& d, const SceneOptions& o = {});
// A mesh or point cloud file as it is.
Scene mesh_scene(const Mesh& m);

// Spheres for a layout's markers: candidates coloured by group, references white,
// dense markers small and grey. radius_mm sizes the candidates.
std::vector<Sphere> marker_spheres(const Layout& layout, const MarkerFrame& markers, double radius_mm = 2.2, bool with_dense = true);

// A colour per group index (stable, distinct).
Eigen::Vector3f group_color(int group);

// Renders the scene into an image through OSMesa. `view`: front, left, right, three-quarter.
Image render_offscreen(const Scene& scene, int width, int height, const std::string& view, const RenderOptions& opts = {});

}  // namespace facerig::ui
