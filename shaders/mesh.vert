#version 330 core
// Face mesh and handle spheres. Positions in mm; lighting in view space.
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in float a_scalar;

uniform mat4 u_view;
uniform mat4 u_proj;
uniform vec3 u_offset;   // sphere centre (0 for the mesh)
uniform float u_scale;   // sphere radius (1 for the mesh)
uniform float u_point_size;  // pixels, for scan points

out vec3 v_pos;
out vec3 v_normal;
out float v_scalar;

void main() {
  vec4 p = u_view * vec4(a_position * u_scale + u_offset, 1.0);
  v_pos = p.xyz;
  v_normal = mat3(u_view) * a_normal;  // the view matrix is a rigid motion
  v_scalar = a_scalar;
  gl_Position = u_proj * p;
  gl_PointSize = u_point_size;
}
