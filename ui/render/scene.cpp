#include "ui/render/scene.h"

#include "core/error.h"
#include "core/face/face_model.h"
#include "core/register/session_register.h"
#include "ui/render/offscreen.h"

namespace facerig::ui {

// Group colours: no red or orange, which mean "outside the training range" (drawn with
// an outline as well), and apart for the common colour-blindnesses (after Okabe and Ito,
// plus lighter and darker steps of its blues and greens).
Eigen::Vector3f group_color(int g) {
  static const Eigen::Vector3f palette[] = {{0.00f, 0.45f, 0.70f}, {0.34f, 0.71f, 0.91f}, {0.00f, 0.62f, 0.45f},
                                            {0.94f, 0.89f, 0.26f}, {0.80f, 0.60f, 0.70f}, {0.55f, 0.40f, 0.85f},
                                            {0.60f, 0.85f, 0.55f}, {0.10f, 0.25f, 0.55f}, {0.55f, 0.45f, 0.35f}};
  return palette[((g % 9) + 9) % 9];
}

std::vector<Sphere> marker_spheres(const Layout& layout, const MarkerFrame& markers, double r, bool with_dense) {
  std::vector<Sphere> out;
  for (size_t i = 0; i < layout.markers.size(); ++i) {
    if (i >= markers.seen.size() || !markers.seen[i]) continue;
    const auto& m = layout.markers[i];
    const Vec3 c = markers.P.row(i);
    switch (m.role) {
      case MarkerRole::Candidate:
        out.push_back({c, r, group_color(layout.group_index(m.group))});
        break;
      case MarkerRole::Reference:
        out.push_back({c, r * 1.1, {0.97f, 0.97f, 0.97f}});
        break;
      case MarkerRole::Dense:
        if (with_dense) out.push_back({c, r * 0.45, {0.35f, 0.35f, 0.38f}});
        break;
    }
  }
  return out;
}

Scene sample_face_scene(const SceneOptions& o) {
  const auto assets = find_asset_dir();
  const FaceModel face = load_face_model(assets / "ict-face");
  Scene scene;
  scene.V = face.head.V.topRows(face.face_vertices);
  scene.F = face.face_faces();
  if (o.handles) {
    const Layout layout = read_layout(assets / "layout.json");
    scene.spheres = marker_spheres(layout, read_markers(assets / "sample_markers.csv", layout));
  }
  return scene;
}

Scene session_frame_scene(const Session& s, int si, int fi, const SceneOptions& o) {
  const std::string file = s.path("session.json").string();
  if (si < 0 || si >= static_cast<int>(s.sequences.size())) throw Error(file, "sequence", "no such sequence");
  if (fi < 0 || fi >= static_cast<int>(s.sequences[si].frames.size()))
    throw Error(file, "frame",
                "frame " + std::to_string(fi) + " is out of range (" + std::to_string(s.sequences[si].frames.size()) + " frames)");
  const Frame& f = s.sequences[si].frames[fi];
  const Mesh base = load_base_mesh(s);
  Scene scene;
  scene.F = base.F;
  std::optional<RigidTransform> rigid;
  if (f.rigid) rigid = RigidTransform::from(*f.rigid);
  const bool registered = has_registered(s, s.sequences[si].name, fi);
  if (registered) {
    const RegisteredFrame reg = load_registered(s, s.sequences[si].name, fi);
    scene.V = reg.V;
    if (o.error) {
      if (f.truth.empty() || !f.rigid) throw Error(file, "truth", "an error heatmap needs the frame's truth and rigid motion");
      // In the true head frame, with no re-fit: alignment error counts too.
      const MatX3 V = rigid->to_base(reg.rigid.apply(reg.V));
      scene.scalar = (V - load_truth(s, f).V).rowwise().norm();
    }
    if (o.trusted) {
      if (reg.trusted_scan.empty()) throw Error(file, "registered", "this frame was aligned without the scan: nothing to show as trusted");
      scene.scalar =
          Eigen::Map<const Eigen::Matrix<uint8_t, Eigen::Dynamic, 1>>(reg.trusted_scan.data(), reg.trusted_scan.size()).cast<double>();
    }
    rigid = reg.rigid;
  } else {
    if (o.error || o.trusted) throw Error(file, "registered", "this heatmap needs a registered frame (run facerig register)");
    scene.V = f.truth.empty() ? base.V : load_truth(s, f).V;
    if (!rigid && (o.handles || o.scan)) {  // a real capture, not yet registered: the markers' fit
      const AlignResult a = align_markers(s.layout, load_base_markers(s), load_markers(s, f));
      if (a.ok) rigid = a.rigid;
    }
  }
  auto to_base = [&](const MatX3& P) { return rigid ? rigid->to_base(P) : P; };
  if (o.handles) {
    MarkerFrame m = load_markers(s, f);
    m.P = to_base(m.P);
    scene.spheres = marker_spheres(s.layout, m);
  }
  if (o.scan) scene.points = to_base(load_scan(s, f).V);
  if (o.displacement && !o.error) scene.scalar = (scene.V - base.V).rowwise().norm();
  return scene;
}

Scene model_scene(const RigModel& m, const Eigen::VectorXd& d_in, const SceneOptions& o) {
  const Eigen::VectorXd d = d_in.size() ? d_in : Eigen::VectorXd::Zero(3 * m.num_controls());
  Scene scene;
  scene.V = m.pose(d);
  scene.F = m.base.F;
  if (o.displacement) scene.scalar = (scene.V - m.base.V).rowwise().norm();
  if (o.handles) {
    for (int k = 0; k < m.num_controls(); ++k) {
      const Vec3 p = Vec3(m.base_markers.P.row(m.controls[k])) + d.segment<3>(3 * k);
      scene.spheres.push_back({p, 2.4, group_color(m.layout.group_index(m.layout.markers[m.controls[k]].group))});
    }
    for (int r : m.layout.with_role(MarkerRole::Reference))
      scene.spheres.push_back({Vec3(m.base_markers.P.row(r)), 1.5, {0.97f, 0.97f, 0.97f}});
  }
  return scene;
}

Scene mesh_scene(const Mesh& m) {
  Scene scene;
  scene.V = m.V;
  scene.F = m.F;
  if (m.is_point_cloud()) scene.points = m.V;
  return scene;
}

Image render_offscreen(const Scene& scene, int width, int height, const std::string& view, const RenderOptions& opts) {
  OffscreenContext ctx(width, height);
  Image img;
  {
    Renderer r;
    Camera cam;
    cam.frame(bounds(scene.V.rows() ? scene.V : scene.points));
    if (!cam.set_view(view)) throw Error("", "view", "unknown view '" + view + "' (front, left, right, three-quarter)");
    if (scene.V.rows() && scene.F.rows()) r.set_mesh(scene.V, scene.F);
    if (scene.scalar) r.set_scalar(*scene.scalar);
    if (scene.points.rows()) r.set_points(scene.points);
    RenderOptions o = opts;
    o.heatmap = o.heatmap && scene.scalar.has_value();
    r.draw(cam, width, height, o, scene.spheres);
    img = ctx.read();
  }
  return img;
}

}  // namespace facerig::ui
