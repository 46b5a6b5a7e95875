#include "core/geom/closest.h"

#include <limits>

namespace facerig {

// Region-based closest point (Ericson, Real-Time Collision Detection, 5.1.5).
Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c, Vec3* bary) {
  auto done = [&](double u, double v, double w) {
    if (bary) *bary = Vec3(u, v, w);
    return Vec3(u * a + v * b + w * c);
  };
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return done(1, 0, 0);
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return done(0, 1, 0);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) {
    const double v = d1 / (d1 - d3);
    return done(1 - v, v, 0);
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return done(0, 0, 1);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) {
    const double w = d2 / (d2 - d6);
    return done(1 - w, 0, w);
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return done(0, 1 - w, w);
  }
  const double denom = 1.0 / (va + vb + vc);
  const double v = vb * denom, w = vc * denom;
  return done(1 - v - w, v, w);
}

std::vector<SurfacePoint> bind_to_surface(const MatX3& V, const MatX3i& F, const MatX3& P) {
  std::vector<SurfacePoint> out(P.rows());
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const Vec3 p = P.row(i);
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index f = 0; f < F.rows(); ++f) {
      const Vec3 a = V.row(F(f, 0)), b = V.row(F(f, 1)), c = V.row(F(f, 2));
      // Cull: the triangle cannot be closer than its nearest vertex minus its longest edge.
      const double near = std::min({(a - p).norm(), (b - p).norm(), (c - p).norm()});
      const double edge = std::max({(b - a).norm(), (c - b).norm(), (a - c).norm()});
      if (near - edge > best) continue;
      Vec3 bary;
      const double d = (closest_point_on_triangle(p, a, b, c, &bary) - p).norm();
      if (d < best) {
        best = d;
        out[i] = {static_cast<int>(f), bary};
      }
    }
  }
  return out;
}

MatX3 surface_positions(const MatX3& V, const MatX3i& F, const std::vector<SurfacePoint>& points) {
  MatX3 out(points.size(), 3);
  for (size_t i = 0; i < points.size(); ++i) {
    const auto& sp = points[i];
    out.row(i) = sp.bary[0] * V.row(F(sp.face, 0)) + sp.bary[1] * V.row(F(sp.face, 1)) + sp.bary[2] * V.row(F(sp.face, 2));
  }
  return out;
}

}  // namespace facerig
