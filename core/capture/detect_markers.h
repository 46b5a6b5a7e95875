// From camera images to 3D markers (the paper's section 4.3): green spots found in every
// image, matched across the calibrated views, triangulated, then named by tracking.
#pragma once
#include <Eigen/Core>
#include <string>
#include <vector>

#include "core/capture/camera_rig.h"
#include "core/io/image.h"
#include "core/align/rigid.h"
#include "core/io/session.h"

namespace facerig {

// ---- detection in one image

struct Spot {
  Eigen::Vector2d px;  // sub-pixel centroid, distorted image
  Eigen::Vector2d xn;  // undistorted normalised coordinates (x/z, y/z in the camera)
  int area = 0;        // pixels
};

struct DetectOptions {
  // A dot is green against its surroundings: its green channel stands out from the local
  // background by a multiple of the image's own noise, and what it adds to its
  // surroundings is mostly green (not grey or white). Nothing is relative to the image's
  // brightest green, so a dim dot beside a bright one, a darker exposure or a 16-bit
  // sensor's levels find the same spots.
  double smooth_px = 0.7;         // σ of the smoothing the dots are found on (pixels; more joins near dots)
  double background_px = 36;      // wider features are background (the green's opening at this width, pixels)
  double peak_sigmas = 6.0;       // a dot's peak over the background, in noise σ
  double grow_sigmas = 3.0;       // a dot's pixels over the background, in noise σ
  double green_share = 0.4;       // of the green a dot adds to its surroundings, at least this share over its red and blue
  double min_noise = 1.0;         // the noise σ is never taken below this (levels of the image stretched to 255; noise-free renders)
  double value_fraction = 0.45;   // each dot cut at this share of its own peak (two dots whose rims touch part)
  double prominence_sigmas = 3.0;  // a peak of a blob is a dot of its own when it stands this many noise σ over
  double prominence_share = 0.2;   // its saddle with a brighter one, and this share of its own height (else a bump of it)
  double weight_sigmas = 3.0;     // a centre weighs each pixel by its green over the background less this many noise σ
  int min_area = 3, max_area = 900;  // pixels of a dot, as cut
  double min_fill = 0.25;   // area / bounding box
  double max_aspect = 6.0;  // bounding box sides (a dot seen at 80° is 5 times longer than wide)
};

std::vector<Spot> detect_spots(const Image& img, const Camera& cam, const DetectOptions& o = {});

// ---- matching and triangulation over the views

struct View {
  int camera = -1, spot = -1;
};
struct TriangulatedPoint {
  Vec3 X = Vec3::Zero();
  std::vector<View> views;  // at least 2
  double rms_px = 0;        // reprojection error over its views
};
struct TriangulateOptions {
  // Gates: several times a calibrated rig's reprojection error (0.1-0.2 px) and a dim dot's
  // centre noise (0.2-0.3 px); wider ones let spots of other dots into a point (2 px
  // named 90 % where 1.25 px names 91.5 % of the markers two of 4 cameras see).
  double epipolar_px = 1.25;  // a pair's match: the spot within this of the epipolar line
  double support_px = 1.25;   // a further view supports a point when a spot is this close to its projection
  double max_rms_px = 1.5;   // views farther off are rejected and the point solved again
  // With the frame's scan: of points as well supported that compete for a spot, the one
  // nearer the scan wins (markers sit on the skin; the crossing of two dots' rays does
  // not); within surface_mm of it they count as on it.
  double surface_mm = 2.0;
};
class KdTree;
// spots[c]: the spots of camera c. surface (optional): the frame's scan, in the rig's
// frame and mm, against points made of spots of two dots.
std::vector<TriangulatedPoint> triangulate_spots(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots,
                                                 const TriangulateOptions& o = {}, const KdTree* surface = nullptr);

// Multi-view DLT, then Gauss-Newton on the reprojection error in pixels.
Vec3 triangulate_views(const CameraRig& rig, const std::vector<std::vector<Spot>>& spots, const std::vector<View>& views);

// ---- naming: which layout marker each point is

inline constexpr double kSameDotMm = 0.5;  // two markers predicted this near are one dot
struct LabelOptions {
  double gate_mm = 4.0;          // a point farther than this from a marker's prediction is not it
  double ambiguity_ratio = 1.6;  // a second point this close (relative) makes the name unsure: missing
};
struct LabelResult {
  MarkerFrame markers;               // layout order; unseen where not found or unsure
  std::vector<int> point_of_marker;  // -1 where unseen
  std::vector<uint8_t> unsure;       // per marker: left missing because two points were close
  int ambiguous = 0;                 // how many are unsure
  int unassigned_points = 0;         // points no marker took (ghosts, stray spots)
  RigidTransform head;               // base markers -> these points
};
// predicted: every marker's expected position (the previous frame's, or the base markers
// aligned rigidly to the points); optimal one-to-one assignment within the gate. A name is
// unsure, and left missing, when another point is nearly as near the prediction, or when
// another marker (of `predicted`, or of `rivals`: markers already named elsewhere, NaN
// rows none) is nearly as near the point: two markers could take it.
LabelResult label_points(const std::vector<Vec3>& points, const MatX3& predicted, const LabelOptions& o = {}, const MatX3* rivals = nullptr);

// The base markers aligned rigidly to unlabelled points, from no prior pose (the points
// may be in any frame): ICP from 512 rotations spread over SO(3), the best eight refined,
// the pose most points agree on.
RigidTransform align_base_to_points(const MatX3& base, const std::vector<Vec3>& points);

// Optimal assignment (Hungarian method) for a rows <= cols cost matrix: the column of each
// row, minimising the total cost.
std::vector<int> min_cost_assignment(const Eigen::MatrixXd& cost);

}  // namespace facerig
