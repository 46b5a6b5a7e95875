// A simulated one-shot structured-light scanner: a camera at the scanner origin looking
// down -z (perspective, or orthographic: parallel rays along -z, as from far away) and a
// projector beside it. What it returns is what such a pair sees: samples of
// the surface that both see, at a near-regular spacing, with noise along the viewing ray,
// holes, a few outliers, and nothing at grazing angles or in shadow.
#pragma once
#include <cstdint>

#include "core/mesh.h"

namespace facerig {

struct ScannerOptions {
  double distance_mm = 600;        // camera to the face (sets the angular pitch below)
  double spacing_mm = 1.0;         // sample spacing at distance_mm
  double baseline_mm = 150;        // projector offset from the camera along +x
  double noise_mm = 0.3;           // σ of the noise along the viewing ray
  double lateral_noise_mm = 0.05;  // σ across the ray
  double max_angle_deg = 75;       // steeper views of the surface (camera or projector) drop out
  double holes_per_frame = 3;      // mean count of random holes (Poisson)
  double hole_radius_min_mm = 3;   // hole radius range
  double hole_radius_max_mm = 8;
  double outlier_fraction = 0.002;  // share of samples thrown along the ray by 5-40 mm
  bool grid_mesh = false;           // also return the grid's triangles
  bool orthographic = false;        // parallel viewing rays along -z (spacing_mm apart)
};

struct ScanStats {
  int points = 0;
  int holes = 0;
  int outliers = 0;
  int shadowed = 0;  // seen by the camera but not lit by the projector
  int grazing = 0;   // dropped for a grazing angle
};

// Möller–Trumbore ray/triangle intersection: the hit at o + t dir (t > 0) with barycentrics
// (1-b1-b2, b1, b2) on (a, b, c).
bool ray_triangle(const Vec3& o, const Vec3& dir, const Vec3& a, const Vec3& b, const Vec3& c, double& t, Vec3& bary);

// V: #V by 3 surface positions in the scanner frame (mm); F: its triangles. The same seed
// gives the same scan; noise has its own random stream, so changing noise_mm moves the
// same samples along their rays and changes nothing else.
Mesh simulate_scan(const MatX3& V, const MatX3i& F, const ScannerOptions& opts, uint64_t seed, ScanStats* stats = nullptr);

}  // namespace facerig
