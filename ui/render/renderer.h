// The one renderer of facerig: draws the face, handles and heatmaps with shaders/ into
// whatever OpenGL 3.3 core context is current (the editor window or OSMesa off-screen).
#pragma once
#include <Eigen/Core>
#include <filesystem>
#include <glm/glm.hpp>
#include <vector>

#include "core/mesh.h"

namespace facerig::ui {

// An orbit camera around `target`; angles in degrees, distance in mm.
struct Camera {
  Vec3 target = Vec3::Zero();
  double yaw = 0;    // about +y; 0 looks at the face from the front (+z)
  double pitch = 0;  // about the camera's x axis
  double distance = 600;
  double fov_deg = 30;
  Vec3 pan = Vec3::Zero();

  glm::mat4 view() const;
  glm::mat4 projection(double aspect) const;
  Vec3 eye() const;
  // Centres on b and backs off so that b fits the view.
  void frame(const Bounds& b);
  // Named views: "front", "left", "right", "three-quarter" (returns false for others).
  bool set_view(const std::string& name);
};

struct RenderOptions {
  Eigen::Vector3f color{0.80f, 0.66f, 0.58f};  // skin tone
  Eigen::Vector3f background{0.16f, 0.17f, 0.19f};
  bool flat = false;
  bool wireframe = false;
  bool heatmap = false;  // needs set_scalar
  float heat_max_mm = 5.0f;
  float point_size_px = 2.0f;  // scan points
  Eigen::Vector3f point_color{0.20f, 0.55f, 0.95f};
};

struct Sphere {
  Vec3 center;
  double radius_mm;
  Eigen::Vector3f color;
};

// Where the GLSL files are: $FACERIG_SHADERS, next to the executable, else the source tree.
std::filesystem::path find_shader_dir();

class Renderer {
 public:
  // Needs a current context with gl::load done. Throws facerig::Error on shader errors.
  explicit Renderer(const std::filesystem::path& shader_dir = find_shader_dir());
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // V: #V by 3 mm, F: #F by 3. Normals are recomputed here and on every update.
  void set_mesh(const MatX3& V, const MatX3i& F);
  void update_positions(const MatX3& V);
  // One value per vertex, shown when RenderOptions::heatmap is on.
  void set_scalar(const Eigen::VectorXd& s);
  // A point cloud drawn over the mesh (scan points); empty to clear.
  void set_points(const MatX3& P);

  // Draws into the viewport (x, 0, width, height) of the framebuffer; clears the whole
  // framebuffer first when clear is set.
  void draw(const Camera& cam, int width, int height, const RenderOptions& opts, const std::vector<Sphere>& spheres = {}, int x = 0,
            bool clear = true);

 private:
  unsigned program_ = 0, vao_ = 0, vbo_pos_ = 0, vbo_nrm_ = 0, vbo_scalar_ = 0, ebo_ = 0;
  unsigned sphere_vao_ = 0, sphere_vbo_ = 0, sphere_ebo_ = 0;
  unsigned points_vao_ = 0, points_vbo_ = 0;
  int index_count_ = 0, sphere_index_count_ = 0, vertex_count_ = 0, point_count_ = 0;
  MatX3i F_;
};

// Reads the current framebuffer as RGBA rows, top row first.
std::vector<unsigned char> read_pixels_rgba(int width, int height);

}  // namespace facerig::ui
