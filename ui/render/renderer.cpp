#include "ui/render/renderer.h"

#include <cmath>
#include <fstream>
#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <sstream>
#include <stdexcept>

#include "core/error.h"
#include "core/io/mesh_io.h"
#include "ui/render/gl.h"

#ifndef FACERIG_SOURCE_SHADER_DIR
#define FACERIG_SOURCE_SHADER_DIR ""
#endif

namespace facerig::ui {

namespace fs = std::filesystem;

// ===== camera

Vec3 Camera::eye() const {
  const double y = yaw * M_PI / 180, p = pitch * M_PI / 180;
  const Vec3 dir(std::sin(y) * std::cos(p), std::sin(p), std::cos(y) * std::cos(p));
  return target + pan + distance * dir;
}

glm::mat4 Camera::view() const {
  const Vec3 e = eye(), t = target + pan;
  return glm::lookAt(glm::vec3(e.x(), e.y(), e.z()), glm::vec3(t.x(), t.y(), t.z()), glm::vec3(0, 1, 0));
}

glm::mat4 Camera::projection(double aspect) const {
  const double near = std::max(1.0, distance * 0.05), far = distance * 10 + 1000;
  return glm::perspective(static_cast<float>(fov_deg * M_PI / 180), static_cast<float>(aspect), static_cast<float>(near),
                          static_cast<float>(far));
}

void Camera::frame(const Bounds& b) {
  target = b.center();
  pan.setZero();
  const double radius = 0.5 * b.size().norm();
  distance = radius / std::sin(0.5 * fov_deg * M_PI / 180) * 0.85;
}

bool Camera::set_view(const std::string& name) {
  pitch = 0;
  if (name == "front")
    yaw = 0;
  else if (name == "left")
    yaw = 90;  // the subject's left side (+x)
  else if (name == "right")
    yaw = -90;
  else if (name == "three-quarter") {
    yaw = 35;
    pitch = 10;
  } else
    return false;
  return true;
}

// ===== shaders

fs::path find_shader_dir() { return find_data_dir("FACERIG_SHADERS", "shaders", "mesh.vert", FACERIG_SOURCE_SHADER_DIR); }

static std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw Error(p.string(), "", "cannot read the shader");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

static unsigned compile(GLenum type, const fs::path& path) {
  const std::string src = read_text(path);
  const char* s = src.c_str();
  const unsigned sh = gl::CreateShader(type);
  gl::ShaderSource(sh, 1, &s, nullptr);
  gl::CompileShader(sh);
  GLint ok = 0;
  gl::GetShaderiv(sh, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[4096];
    gl::GetShaderInfoLog(sh, sizeof log, nullptr, log);
    throw Error(path.string(), "", std::string("shader does not compile: ") + log);
  }
  return sh;
}

// A unit icosphere (2 subdivisions) for handles.
static void icosphere(std::vector<float>& pos, std::vector<unsigned>& idx) {
  const float t = (1.0f + std::sqrt(5.0f)) / 2.0f;
  std::vector<Eigen::Vector3f> v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                                    {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<Eigen::Vector3i> f = {{0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
                                    {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
                                    {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int level = 0; level < 2; ++level) {
    std::vector<Eigen::Vector3i> nf;
    auto midpoint = [&](int a, int b) {
      v.push_back((v[a] + v[b]).normalized());
      return static_cast<int>(v.size() - 1);
    };
    for (auto& tri : f) {
      const int a = midpoint(tri[0], tri[1]), b = midpoint(tri[1], tri[2]), c = midpoint(tri[2], tri[0]);
      nf.insert(nf.end(), {{tri[0], a, c}, {tri[1], b, a}, {tri[2], c, b}, {a, b, c}});
    }
    f = nf;
  }
  for (auto& p : v) pos.insert(pos.end(), {p.x(), p.y(), p.z()});
  for (auto& tri : f) idx.insert(idx.end(), {unsigned(tri[0]), unsigned(tri[1]), unsigned(tri[2])});
}

Renderer::Renderer(const fs::path& shader_dir) {
  const unsigned vs = compile(GL_VERTEX_SHADER, shader_dir / "mesh.vert");
  const unsigned fs_ = compile(GL_FRAGMENT_SHADER, shader_dir / "mesh.frag");
  program_ = gl::CreateProgram();
  gl::AttachShader(program_, vs);
  gl::AttachShader(program_, fs_);
  gl::LinkProgram(program_);
  gl::DeleteShader(vs);
  gl::DeleteShader(fs_);
  GLint ok = 0;
  gl::GetProgramiv(program_, GL_LINK_STATUS, &ok);
  if (!ok) {
    char log[4096];
    gl::GetProgramInfoLog(program_, sizeof log, nullptr, log);
    throw Error("", "shaders", std::string("the shader program does not link: ") + log);
  }
  gl::GenVertexArrays(1, &vao_);
  gl::GenBuffers(1, &vbo_pos_);
  gl::GenBuffers(1, &vbo_nrm_);
  gl::GenBuffers(1, &vbo_scalar_);
  gl::GenBuffers(1, &ebo_);

  std::vector<float> sp;
  std::vector<unsigned> si;
  icosphere(sp, si);
  sphere_index_count_ = static_cast<int>(si.size());
  gl::GenVertexArrays(1, &sphere_vao_);
  gl::GenBuffers(1, &sphere_vbo_);
  gl::GenBuffers(1, &sphere_ebo_);
  gl::BindVertexArray(sphere_vao_);
  gl::BindBuffer(GL_ARRAY_BUFFER, sphere_vbo_);
  gl::BufferData(GL_ARRAY_BUFFER, sp.size() * 4, sp.data(), GL_STATIC_DRAW);
  gl::VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  gl::EnableVertexAttribArray(0);
  gl::VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);  // unit sphere: normal = position
  gl::EnableVertexAttribArray(1);
  gl::BindBuffer(GL_ELEMENT_ARRAY_BUFFER, sphere_ebo_);
  gl::BufferData(GL_ELEMENT_ARRAY_BUFFER, si.size() * 4, si.data(), GL_STATIC_DRAW);
  gl::BindVertexArray(0);
  gl::GenVertexArrays(1, &points_vao_);
  gl::GenBuffers(1, &points_vbo_);
}

Renderer::~Renderer() {
  if (!gl::DeleteProgram) return;
  gl::DeleteProgram(program_);
  const unsigned bufs[] = {vbo_pos_, vbo_nrm_, vbo_scalar_, ebo_, sphere_vbo_, sphere_ebo_, points_vbo_};
  gl::DeleteBuffers(7, bufs);
  const unsigned vaos[] = {vao_, sphere_vao_, points_vao_};
  gl::DeleteVertexArrays(3, vaos);
}

static std::vector<float> to_float(const MatX3& M) {
  std::vector<float> f(M.size());
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (int c = 0; c < 3; ++c) f[i * 3 + c] = static_cast<float>(M(i, c));
  return f;
}

void Renderer::set_mesh(const MatX3& V, const MatX3i& F) {
  F_ = F;
  vertex_count_ = static_cast<int>(V.rows());
  index_count_ = static_cast<int>(F.size());
  std::vector<unsigned> idx(F.size());
  for (Eigen::Index f = 0; f < F.rows(); ++f)
    for (int c = 0; c < 3; ++c) idx[f * 3 + c] = static_cast<unsigned>(F(f, c));
  gl::BindVertexArray(vao_);
  gl::BindBuffer(GL_ELEMENT_ARRAY_BUFFER, ebo_);
  gl::BufferData(GL_ELEMENT_ARRAY_BUFFER, idx.size() * 4, idx.data(), GL_STATIC_DRAW);
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_pos_);
  gl::BufferData(GL_ARRAY_BUFFER, V.size() * 4, nullptr, GL_DYNAMIC_DRAW);
  gl::VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  gl::EnableVertexAttribArray(0);
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_nrm_);
  gl::BufferData(GL_ARRAY_BUFFER, V.size() * 4, nullptr, GL_DYNAMIC_DRAW);
  gl::VertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  gl::EnableVertexAttribArray(1);
  std::vector<float> zeros(V.rows(), 0.0f);
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_scalar_);
  gl::BufferData(GL_ARRAY_BUFFER, zeros.size() * 4, zeros.data(), GL_DYNAMIC_DRAW);
  gl::VertexAttribPointer(2, 1, GL_FLOAT, GL_FALSE, 0, nullptr);
  gl::EnableVertexAttribArray(2);
  gl::BindVertexArray(0);
  update_positions(V);
}

void Renderer::update_positions(const MatX3& V) {
  const auto p = to_float(V);
  const auto n = to_float(vertex_normals(V, F_));
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_pos_);
  gl::BufferSubData(GL_ARRAY_BUFFER, 0, p.size() * 4, p.data());
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_nrm_);
  gl::BufferSubData(GL_ARRAY_BUFFER, 0, n.size() * 4, n.data());
}

void Renderer::set_scalar(const Eigen::VectorXd& s) {
  std::vector<float> f(vertex_count_, 0.0f);
  for (int i = 0; i < vertex_count_ && i < s.size(); ++i) f[i] = static_cast<float>(s[i]);
  gl::BindBuffer(GL_ARRAY_BUFFER, vbo_scalar_);
  gl::BufferSubData(GL_ARRAY_BUFFER, 0, f.size() * 4, f.data());
}

void Renderer::set_points(const MatX3& P) {
  point_count_ = static_cast<int>(P.rows());
  const auto p = to_float(P);
  gl::BindVertexArray(points_vao_);
  gl::BindBuffer(GL_ARRAY_BUFFER, points_vbo_);
  gl::BufferData(GL_ARRAY_BUFFER, p.size() * 4, p.data(), GL_DYNAMIC_DRAW);
  gl::VertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
  gl::EnableVertexAttribArray(0);
  gl::BindVertexArray(0);
}

void Renderer::draw(const Camera& cam, int width, int height, const RenderOptions& o, const std::vector<Sphere>& spheres, int x,
                    bool clear) {
  if (clear) {
    gl::ClearColor(o.background.x(), o.background.y(), o.background.z(), 1.0f);
    gl::Clear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  }
  gl::Viewport(x, 0, width, height);
  gl::Enable(GL_DEPTH_TEST);
  gl::DepthFunc(GL_LEQUAL);
  gl::UseProgram(program_);
  const glm::mat4 view = cam.view(), proj = cam.projection(double(width) / std::max(1, height));
  gl::UniformMatrix4fv(gl::GetUniformLocation(program_, "u_view"), 1, GL_FALSE, glm::value_ptr(view));
  gl::UniformMatrix4fv(gl::GetUniformLocation(program_, "u_proj"), 1, GL_FALSE, glm::value_ptr(proj));
  const int loc_color = gl::GetUniformLocation(program_, "u_color"), loc_offset = gl::GetUniformLocation(program_, "u_offset"),
            loc_scale = gl::GetUniformLocation(program_, "u_scale"), loc_unlit = gl::GetUniformLocation(program_, "u_unlit"),
            loc_heat = gl::GetUniformLocation(program_, "u_heatmap");
  const float zero[3] = {0, 0, 0};
  gl::Uniform3fv(loc_offset, 1, zero);
  gl::Uniform1f(loc_scale, 1.0f);
  gl::Uniform1i(gl::GetUniformLocation(program_, "u_flat"), o.flat ? 1 : 0);
  gl::Uniform1i(loc_heat, o.heatmap ? 1 : 0);
  gl::Uniform1f(gl::GetUniformLocation(program_, "u_heat_max"), o.heat_max_mm);
  gl::Uniform1i(loc_unlit, 0);
  gl::Uniform1f(gl::GetUniformLocation(program_, "u_point_size"), o.point_size_px);
  const float color[4] = {o.color.x(), o.color.y(), o.color.z(), 1.0f};
  gl::Uniform4fv(loc_color, 1, color);

  if (index_count_ > 0) {
    gl::BindVertexArray(vao_);
    gl::Enable(GL_POLYGON_OFFSET_FILL);
    gl::PolygonOffset(1.0f, 1.0f);
    gl::DrawElements(GL_TRIANGLES, index_count_, GL_UNSIGNED_INT, nullptr);
    gl::Disable(GL_POLYGON_OFFSET_FILL);
    if (o.wireframe) {
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_LINE);
      gl::Uniform1i(loc_unlit, 1);
      const float wire[4] = {0.1f, 0.1f, 0.12f, 1.0f};
      gl::Uniform4fv(loc_color, 1, wire);
      gl::DrawElements(GL_TRIANGLES, index_count_, GL_UNSIGNED_INT, nullptr);
      gl::PolygonMode(GL_FRONT_AND_BACK, GL_FILL);
      gl::Uniform1i(loc_unlit, 0);
    }
  }
  if (point_count_ > 0) {
    gl::Enable(GL_PROGRAM_POINT_SIZE);
    gl::BindVertexArray(points_vao_);
    gl::Uniform1i(loc_unlit, 1);
    const float pc[4] = {o.point_color.x(), o.point_color.y(), o.point_color.z(), 1.0f};
    gl::Uniform4fv(loc_color, 1, pc);
    gl::DrawArrays(GL_POINTS, 0, point_count_);
    gl::Uniform1i(loc_unlit, 0);
    gl::Disable(GL_PROGRAM_POINT_SIZE);
  }
  if (!spheres.empty()) {
    gl::BindVertexArray(sphere_vao_);
    gl::DisableVertexAttribArray(2);
    gl::VertexAttrib1f(2, 0.0f);
    gl::Uniform1i(loc_heat, 0);
    gl::Uniform1i(gl::GetUniformLocation(program_, "u_flat"), 0);
    for (const auto& s : spheres) {
      const float c[3] = {float(s.center.x()), float(s.center.y()), float(s.center.z())};
      const float col[4] = {s.color.x(), s.color.y(), s.color.z(), 1.0f};
      gl::Uniform3fv(loc_offset, 1, c);
      gl::Uniform1f(loc_scale, static_cast<float>(s.radius_mm));
      gl::Uniform4fv(loc_color, 1, col);
      gl::DrawElements(GL_TRIANGLES, sphere_index_count_, GL_UNSIGNED_INT, nullptr);
    }
  }
  gl::BindVertexArray(0);
  gl::UseProgram(0);
}

std::vector<unsigned char> read_pixels_rgba(int width, int height) {
  std::vector<unsigned char> px(static_cast<size_t>(width) * height * 4), out(px.size());
  gl::PixelStorei(GL_PACK_ALIGNMENT, 1);
  gl::ReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  const size_t row = static_cast<size_t>(width) * 4;
  for (int y = 0; y < height; ++y) std::copy_n(px.data() + (height - 1 - y) * row, row, out.data() + y * row);
  return out;
}

}  // namespace facerig::ui
