#include "core/synth/scanner.h"

#include <cmath>
#include <limits>
#include <random>

namespace facerig {

bool ray_triangle(const Vec3& o, const Vec3& dir, const Vec3& a, const Vec3& b, const Vec3& c, double& t, Vec3& bary) {
  const Vec3 e1 = b - a, e2 = c - a, p = dir.cross(e2);
  const double det = e1.dot(p);
  if (std::abs(det) < 1e-14) return false;
  const double inv = 1.0 / det;
  const Vec3 s = o - a;
  const double b1 = s.dot(p) * inv;
  if (b1 < 0 || b1 > 1) return false;
  const Vec3 q = s.cross(e1);
  const double b2 = dir.dot(q) * inv;
  if (b2 < 0 || b1 + b2 > 1) return false;
  t = e2.dot(q) * inv;
  bary = Vec3(1 - b1 - b2, b1, b2);
  return t > 0;
}

namespace {

// A z-buffer of ray hits over a regular grid seen from `origin`: angular (perspective,
// pitch in radians) or planar (orthographic, pitch in mm, rays along -z).
struct HitBuffer {
  Vec3 origin;
  bool ortho = false;
  double pitch = 0, jitter_u = 0, jitter_v = 0;
  int u0 = 0, v0 = 0, w = 0, h = 0;
  std::vector<double> t;  // distance along the (unnormalised) ray; inf = no hit
  std::vector<int> face;
  std::vector<Vec3> bary;

  Vec3 ray_origin(int i, int j) const {
    return ortho ? Vec3(origin + Vec3((u0 + i + jitter_u) * pitch, (v0 + j + jitter_v) * pitch, 0)) : origin;
  }
  Vec3 ray(int i, int j) const { return ortho ? Vec3(0, 0, -1) : Vec3((u0 + i + jitter_u) * pitch, (v0 + j + jitter_v) * pitch, -1.0); }
  bool project(const Vec3& p, double& u, double& v) const {
    const Vec3 d = p - origin;
    if (d.z() > -1.0) return false;
    const double s = ortho ? 1.0 : -d.z();
    u = (d.x() / s) / pitch - jitter_u;
    v = (d.y() / s) / pitch - jitter_v;
    return true;
  }
};

HitBuffer rasterize(const MatX3& V, const MatX3i& F, const Vec3& origin, bool ortho, double pitch, double ju, double jv) {
  HitBuffer hb;
  hb.origin = origin;
  hb.ortho = ortho;
  hb.pitch = pitch;
  hb.jitter_u = ju;
  hb.jitter_v = jv;
  double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
  std::vector<Eigen::Vector2d> uv(V.rows());
  std::vector<uint8_t> ok(V.rows());
  for (Eigen::Index i = 0; i < V.rows(); ++i) {
    double u = 0, v = 0;
    ok[i] = hb.project(V.row(i), u, v);
    uv[i] = {u, v};
    if (!ok[i]) continue;
    umin = std::min(umin, u);
    umax = std::max(umax, u);
    vmin = std::min(vmin, v);
    vmax = std::max(vmax, v);
  }
  if (umin > umax) return hb;
  hb.u0 = static_cast<int>(std::floor(umin)) - 1;
  hb.v0 = static_cast<int>(std::floor(vmin)) - 1;
  hb.w = static_cast<int>(std::ceil(umax)) - hb.u0 + 2;
  hb.h = static_cast<int>(std::ceil(vmax)) - hb.v0 + 2;
  const size_t n = static_cast<size_t>(hb.w) * hb.h;
  hb.t.assign(n, std::numeric_limits<double>::infinity());
  hb.face.assign(n, -1);
  hb.bary.assign(n, Vec3::Zero());
  for (Eigen::Index f = 0; f < F.rows(); ++f) {
    const int a = F(f, 0), b = F(f, 1), c = F(f, 2);
    if (!ok[a] || !ok[b] || !ok[c]) continue;
    const int i0 = std::max(0, static_cast<int>(std::floor(std::min({uv[a].x(), uv[b].x(), uv[c].x()}))) - hb.u0);
    const int i1 = std::min(hb.w - 1, static_cast<int>(std::ceil(std::max({uv[a].x(), uv[b].x(), uv[c].x()}))) - hb.u0);
    const int j0 = std::max(0, static_cast<int>(std::floor(std::min({uv[a].y(), uv[b].y(), uv[c].y()}))) - hb.v0);
    const int j1 = std::min(hb.h - 1, static_cast<int>(std::ceil(std::max({uv[a].y(), uv[b].y(), uv[c].y()}))) - hb.v0);
    const Vec3 pa = V.row(a), pb = V.row(b), pc = V.row(c);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        double t;
        Vec3 bary;
        if (!ray_triangle(hb.ray_origin(i, j), hb.ray(i, j), pa, pb, pc, t, bary)) continue;
        const size_t k = static_cast<size_t>(j) * hb.w + i;
        if (t < hb.t[k]) {
          hb.t[k] = t;
          hb.face[k] = static_cast<int>(f);
          hb.bary[k] = bary;
        }
      }
  }
  return hb;
}

// A camera pixel that sees lit, front-facing skin.
struct Sample {
  Vec3 p, ray;  // ray: unit viewing direction
  int i, j;     // pixel in the camera's hit buffer
};

// The camera pixels whose surface point faces both camera and projector closely enough
// and lies in the projector's light (not shadowed by the nose, say).
std::vector<Sample> lit_samples(const MatX3& V, const MatX3i& F, const HitBuffer& cam, const HitBuffer& proj, double cos_max,
                                ScanStats& st) {
  std::vector<Sample> samples;
  samples.reserve(cam.t.size() / 2);
  for (int j = 0; j < cam.h; ++j)
    for (int i = 0; i < cam.w; ++i) {
      const size_t k = static_cast<size_t>(j) * cam.w + i;
      if (cam.face[k] < 0) continue;
      const int f = cam.face[k];
      const Vec3 a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
      const Vec3 n = (b - a).cross(c - a).normalized();
      const Vec3 p = cam.ray_origin(i, j) + cam.t[k] * cam.ray(i, j);
      const Vec3 ray = cam.ray(i, j).normalized();
      const Vec3 to_cam = -ray, to_proj = (proj.origin - p).normalized();
      // Back faces (seen through the open mouth or eyes) return nothing, like dark cavities.
      if (n.dot(to_cam) <= 0) continue;
      if (n.dot(to_cam) < cos_max || n.dot(to_proj) < cos_max) {
        ++st.grazing;
        continue;
      }
      double u = 0, v = 0;
      bool lit = false;
      if (proj.w > 0 && proj.project(p, u, v)) {
        const int pi = static_cast<int>(std::lround(u)) - proj.u0, pj = static_cast<int>(std::lround(v)) - proj.v0;
        if (pi >= 0 && pj >= 0 && pi < proj.w && pj < proj.h) {
          const size_t pk = static_cast<size_t>(pj) * proj.w + pi;
          const Vec3 pr = proj.ray(pi, pj);
          lit = proj.face[pk] >= 0 && (p - proj.origin).norm() <= proj.t[pk] * pr.norm() + 1.0;
        }
      }
      if (!lit) {
        ++st.shadowed;
        continue;
      }
      samples.push_back({p, ray, i, j});
    }
  return samples;
}

// Holes: Poisson-many disks around random samples. Returns which samples stay.
std::vector<uint8_t> punch_holes(const std::vector<Sample>& samples, const ScannerOptions& o, std::mt19937_64& rng, ScanStats& st) {
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<uint8_t> keep(samples.size(), 1);
  if (samples.empty() || o.holes_per_frame <= 0) return keep;
  std::poisson_distribution<int> count(o.holes_per_frame);
  st.holes = count(rng);
  for (int h = 0; h < st.holes; ++h) {
    const Vec3 c = samples[std::min(samples.size() - 1, static_cast<size_t>(unit(rng) * samples.size()))].p;
    const double r = o.hole_radius_min_mm + unit(rng) * (o.hole_radius_max_mm - o.hole_radius_min_mm);
    for (size_t s = 0; s < samples.size(); ++s)
      if ((samples[s].p - c).squaredNorm() < r * r) keep[s] = 0;
  }
  return keep;
}

// The triangles of the camera grid between neighbouring points, none longer than 4 grid
// spacings (so depth jumps stay open).
MatX3i grid_triangles(const HitBuffer& cam, const std::vector<int>& index_of, const std::vector<Vec3>& pts, double max_edge) {
  std::vector<Eigen::Vector3i> tris;
  auto idx = [&](int i, int j) { return (i < 0 || j < 0 || i >= cam.w || j >= cam.h) ? -1 : index_of[static_cast<size_t>(j) * cam.w + i]; };
  auto add = [&](int a, int b, int c) {
    if (a < 0 || b < 0 || c < 0) return;
    const Vec3 &pa = pts[a], &pb = pts[b], &pc = pts[c];
    if ((pa - pb).norm() > max_edge || (pb - pc).norm() > max_edge || (pc - pa).norm() > max_edge) return;
    tris.emplace_back(a, b, c);  // counter-clockwise in the image: facing the camera
  };
  for (int j = 0; j + 1 < cam.h; ++j)
    for (int i = 0; i + 1 < cam.w; ++i) {
      add(idx(i, j), idx(i + 1, j), idx(i, j + 1));
      add(idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
    }
  MatX3i F(tris.size(), 3);
  for (size_t t = 0; t < tris.size(); ++t) F.row(t) = tris[t].transpose();
  return F;
}

}  // namespace

Mesh simulate_scan(const MatX3& V, const MatX3i& F, const ScannerOptions& o, uint64_t seed, ScanStats* stats) {
  // Separate streams: geometry (jitter, holes), noise, outliers.
  std::mt19937_64 rng_geom(seed * 0x9E3779B97F4A7C15ull + 1), rng_noise(seed * 0x9E3779B97F4A7C15ull + 2),
      rng_out(seed * 0x9E3779B97F4A7C15ull + 3);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const double pitch = o.spacing_mm / o.distance_mm;
  const double ju = unit(rng_geom), jv = unit(rng_geom);
  const HitBuffer cam = rasterize(V, F, Vec3::Zero(), o.orthographic, o.orthographic ? o.spacing_mm : pitch, ju, jv);
  // The projector grid is twice as fine, so the shadow test does not alias.
  const HitBuffer proj = rasterize(V, F, Vec3(o.baseline_mm, 0, 0), false, pitch / 2, 0.5, 0.5);

  ScanStats st;
  const std::vector<Sample> samples = lit_samples(V, F, cam, proj, std::cos(o.max_angle_deg * M_PI / 180), st);
  const std::vector<uint8_t> keep = punch_holes(samples, o, rng_geom, st);

  // Noise along and across each ray.
  std::vector<int> index_of(static_cast<size_t>(cam.w) * cam.h, -1);
  std::vector<Vec3> pts, rays;
  pts.reserve(samples.size());
  rays.reserve(samples.size());
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (size_t s = 0; s < samples.size(); ++s) {
    if (!keep[s]) continue;
    const Vec3 d = samples[s].ray;
    Vec3 e1 = d.cross(Vec3::UnitY()).normalized(), e2 = d.cross(e1);
    const double along = gauss(rng_noise) * o.noise_mm, l1 = gauss(rng_noise) * o.lateral_noise_mm,
                 l2 = gauss(rng_noise) * o.lateral_noise_mm;
    index_of[static_cast<size_t>(samples[s].j) * cam.w + samples[s].i] = static_cast<int>(pts.size());
    pts.push_back(samples[s].p + along * d + l1 * e1 + l2 * e2);
    rays.push_back(d);
  }
  // Outliers: decoding errors throw a sample far along its ray.
  if (!pts.empty() && o.outlier_fraction > 0) {
    st.outliers = static_cast<int>(std::lround(o.outlier_fraction * pts.size()));
    for (int k = 0; k < st.outliers; ++k) {
      const size_t s = std::min(pts.size() - 1, static_cast<size_t>(unit(rng_out) * pts.size()));
      const double jump = (5 + 35 * unit(rng_out)) * (unit(rng_out) < 0.5 ? -1 : 1);
      pts[s] += jump * rays[s];
    }
  }
  Mesh scan;
  scan.V.resize(pts.size(), 3);
  for (size_t k = 0; k < pts.size(); ++k) scan.V.row(k) = pts[k].transpose();
  st.points = static_cast<int>(pts.size());
  if (o.grid_mesh) scan.F = grid_triangles(cam, index_of, pts, 4 * o.spacing_mm);
  if (stats) *stats = st;
  return scan;
}

}  // namespace facerig
