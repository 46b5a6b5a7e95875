#include "ui/scene.h"

#include "ui/offscreen.h"

namespace facerig::ui {

Eigen::Vector3f group_color(int g) {
  static const Eigen::Vector3f palette[] = {{0.90f, 0.30f, 0.25f}, {0.95f, 0.60f, 0.15f}, {0.95f, 0.90f, 0.20f},
                                            {0.45f, 0.80f, 0.30f}, {0.20f, 0.75f, 0.70f}, {0.25f, 0.50f, 0.95f},
                                            {0.60f, 0.40f, 0.90f}, {0.90f, 0.40f, 0.75f}, {0.55f, 0.35f, 0.20f}};
  return palette[((g % 9) + 9) % 9];
}

std::vector<Sphere> marker_spheres(const Layout& layout, const MarkerFrame& markers, double r, bool with_dense) {
  std::vector<Sphere> out;
  for (size_t i = 0; i < layout.markers.size(); ++i) {
    if (i >= markers.seen.size() || !markers.seen[i]) continue;
    const auto& m = layout.markers[i];
    const Vec3 c = markers.P.row(i);
    switch (m.role) {
      case MarkerRole::Candidate: out.push_back({c, r, group_color(layout.group_index(m.group))}); break;
      case MarkerRole::Reference: out.push_back({c, r * 1.1, {0.97f, 0.97f, 0.97f}}); break;
      case MarkerRole::Dense:
        if (with_dense) out.push_back({c, r * 0.45, {0.35f, 0.35f, 0.38f}});
        break;
    }
  }
  return out;
}

Image render_offscreen(const Scene& scene, int width, int height, const std::string& view, const RenderOptions& opts) {
  OffscreenContext ctx(width, height);
  Image img;
  {
    Renderer r;
    Camera cam;
    cam.frame(bounds(scene.V.rows() ? scene.V : scene.points));
    if (!cam.set_view(view)) throw std::runtime_error("unknown view '" + view + "' (front, left, right, three-quarter)");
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
