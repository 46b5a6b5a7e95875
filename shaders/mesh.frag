#version 330 core
in vec3 v_pos;
in vec3 v_normal;
in float v_scalar;

uniform vec4 u_color;       // base colour (rgb) and opacity
uniform int u_flat;         // 1: facet normals from screen-space derivatives
uniform int u_heatmap;      // 1: colour by v_scalar / u_heat_max
uniform float u_heat_max;   // mm mapped to the top of the colour scale
uniform int u_unlit;        // 1: plain colour (wireframe overlay)

out vec4 frag_color;

// A perceptual blue → cyan → yellow → red ramp (t in [0, 1]).
vec3 heat(float t) {
  t = clamp(t, 0.0, 1.0);
  vec3 c0 = vec3(0.16, 0.24, 0.62), c1 = vec3(0.10, 0.70, 0.80), c2 = vec3(0.98, 0.85, 0.25), c3 = vec3(0.85, 0.15, 0.12);
  if (t < 0.333) return mix(c0, c1, t / 0.333);
  if (t < 0.666) return mix(c1, c2, (t - 0.333) / 0.333);
  return mix(c2, c3, (t - 0.666) / 0.334);
}

void main() {
  if (u_unlit == 1) { frag_color = u_color; return; }
  vec3 n = u_flat == 1 ? normalize(cross(dFdx(v_pos), dFdy(v_pos))) : normalize(v_normal);
  vec3 to_eye = normalize(-v_pos);
  if (dot(n, to_eye) < 0.0) n = -n;  // two-sided: the face has open eyes and mouth
  vec3 key = normalize(vec3(0.35, 0.45, 1.0));
  vec3 fill = normalize(vec3(-0.6, -0.1, 0.6));
  float diff = max(dot(n, key), 0.0) * 0.75 + max(dot(n, fill), 0.0) * 0.25;
  float spec = pow(max(dot(n, normalize(key + to_eye)), 0.0), 40.0) * 0.18;
  vec3 base = u_heatmap == 1 ? heat(v_scalar / max(u_heat_max, 1e-6)) : u_color.rgb;
  frag_color = vec4(base * (0.22 + 0.78 * diff) + vec3(spec), u_color.a);
}
